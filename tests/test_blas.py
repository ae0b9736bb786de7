"""``import codesign_jax`` leaves XLA's CPU LAPACK (scipy's OpenBLAS) on one thread, unless the environment says otherwise."""

from __future__ import annotations

import os
import subprocess
import sys

import pytest

PROBE = """
import ctypes
import codesign_jax  # noqa: F401
import scipy.linalg.cython_lapack  # noqa: F401  (loaded by the import unless the environment decides)
paths = sorted({l.split()[-1] for l in open('/proc/self/maps') if 'openblas' in l.lower() and 'scipy.libs' in l})
lib = ctypes.CDLL(paths[0])
get = getattr(lib, 'scipy_openblas_get_num_threads', None) or lib.openblas_get_num_threads
print(get())
"""


def _threads(env_threads: str | None) -> int:
    env = {k: v for k, v in os.environ.items() if k != "OPENBLAS_NUM_THREADS"}
    if env_threads is not None:
        env["OPENBLAS_NUM_THREADS"] = env_threads
    out = subprocess.run([sys.executable, "-c", PROBE], env=env, capture_output=True, text=True, check=True)
    return int(out.stdout.strip().splitlines()[-1])


@pytest.mark.skipif(not os.path.exists("/proc/self/maps"), reason="reads the loaded libraries from /proc (Linux)")
def test_import_sets_one_lapack_thread_unless_the_environment_decides():
    if (os.cpu_count() or 1) < 2:
        pytest.skip("one core: OpenBLAS runs one thread anyway")
    assert _threads(None) == 1
    assert _threads("2") == 2
