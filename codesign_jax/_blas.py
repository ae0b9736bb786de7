"""One OpenBLAS thread per LAPACK call made from inside XLA's CPU threads.

XLA's CPU backend runs its LAPACK operations (Cholesky, triangular solves, SVD, eigh)
through scipy's OpenBLAS, called from XLA's own worker threads, several at a time. A
multi-threaded OpenBLAS called concurrently from several threads can deadlock in its
thread pool (OpenBLAS has had several such reports, all cured by one thread): a float64
batch of lifting posture solves on a 2-core CPU stalled at 0 % CPU, and finished with one
OpenBLAS thread. When the cores are busy, extra OpenBLAS threads also stall each small
factorization (the measurements are in docs/bench_gpu.md). One thread per call is the
right size for these small matrices anyway.

``import codesign_jax`` therefore sets scipy's OpenBLAS (the library XLA's LAPACK calls
use; numpy's own OpenBLAS is left alone) to one thread, unless ``OPENBLAS_NUM_THREADS``
is set in the environment, which then decides.
"""

from __future__ import annotations

import ctypes
import os
from pathlib import Path

_SETTERS = ("scipy_openblas_set_num_threads64_", "scipy_openblas_set_num_threads", "openblas_set_num_threads")


def set_openblas_threads(n: int = 1, lapack_only: bool = True) -> list[str]:
    """Set the thread count of the OpenBLAS libraries loaded in this process.

    ``lapack_only``: only scipy's (the one XLA's CPU LAPACK calls go through), else every
    OpenBLAS loaded (numpy's too). Returns ``"library:setter"`` of each library set; empty
    where ``/proc/self/maps`` cannot be read (not Linux: ``OPENBLAS_NUM_THREADS=1`` at
    start-up does the same).
    """
    import scipy.linalg.cython_lapack  # noqa: F401  loads the library XLA's LAPACK calls use

    try:
        with open("/proc/self/maps") as f:
            paths = sorted({line.split()[-1] for line in f if "openblas" in line.lower() and "/" in line.split()[-1]})
    except OSError:
        return []
    done = []
    for path in paths:
        if lapack_only and "scipy" not in Path(path).parent.name:  # scipy.libs/ (wheels) or a scipy folder
            continue
        try:
            lib = ctypes.CDLL(path)
        except OSError:
            continue
        for name in _SETTERS:
            fn = getattr(lib, name, None)
            if fn is not None:
                fn(int(n))
                done.append(f"{Path(path).name}:{name}")
                break
    return done


def single_threaded_lapack() -> list[str]:
    """:func:`set_openblas_threads` (1, scipy's only), unless ``OPENBLAS_NUM_THREADS`` is set."""
    if os.environ.get("OPENBLAS_NUM_THREADS"):
        return []
    try:
        return set_openblas_threads(1, lapack_only=True)
    except ImportError:  # no scipy: XLA then has no LAPACK from it either
        return []
