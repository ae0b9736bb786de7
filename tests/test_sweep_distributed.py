"""A sweep split over two processes on this machine equals a one-process run (CPU backend).

Both ways of docs/sweeps.md, end to end through the command line: one distributed job
(``--distributed``, coordinator on 127.0.0.1) and independent processes
(``--process-index/--process-count``), one of them killed midway and resumed alone.
"""

from __future__ import annotations

import os
import subprocess
import sys
import time
from pathlib import Path

import pyarrow.parquet as pq
import pytest

from codesign_jax.sweep.distributed import free_port

pytestmark = pytest.mark.slow  # six processes start JAX: minutes on a loaded 2-core CPU

ROOT = Path(__file__).resolve().parents[1]
CONFIG = """\
[run]
name = "{name}"
chunk_size = 16
seed = 3
output = "{out}"
precision = "float32"
[design]
space = "stickbot"
default_bounds = [0.6, 1.8]
[sampler]
kind = "uniform"
n = 96
[task]
kind = "screen"
"""


def _config(tmp: Path, name: str) -> Path:
    path = tmp / f"{name}.toml"
    path.write_text(CONFIG.format(name=name, out=tmp / "results"))
    return path


def _env(**extra) -> dict:
    env = dict(os.environ, JAX_PLATFORMS="cpu", PYTHONPATH=str(ROOT), **extra)
    env.pop("XLA_FLAGS", None)  # one CPU device per process
    return env


def _sweep(config: Path, *flags: str, **env) -> subprocess.Popen:
    cmd = [sys.executable, "-m", "codesign_jax", "sweep", str(config), "--no-progress", *flags]
    return subprocess.Popen(cmd, env=_env(**env), stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)


def _wait(proc: subprocess.Popen, timeout: float = 240) -> str:
    out, _ = proc.communicate(timeout=timeout)
    assert proc.returncode == 0, out
    return out


def _table(tmp: Path, name: str):
    return pq.read_table(tmp / "results" / name / "candidates.parquet")


@pytest.fixture(scope="module")
def single(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("single")
    _wait(_sweep(_config(tmp, "one")))
    return _table(tmp, "one")


def test_a_distributed_job_of_two_processes_equals_one_process(tmp_path, single):
    config = _config(tmp_path, "one")  # same name and configuration, another folder
    address = f"127.0.0.1:{free_port()}"
    procs = [
        _sweep(config, "--distributed", CODESIGN_COORDINATOR_ADDRESS=address, CODESIGN_NUM_PROCESSES="2", CODESIGN_PROCESS_ID=str(i))
        for i in range(2)
    ]  # fmt: skip
    for p in procs:
        _wait(p)
    chunks = sorted(p.name for p in (tmp_path / "results" / "one" / "chunks").glob("*.parquet"))
    assert len(chunks) == 6
    assert _table(tmp_path, "one").equals(single)


def test_a_process_killed_midway_is_resumed_alone(tmp_path, single):
    config = _config(tmp_path, "one")
    chunks = tmp_path / "results" / "one" / "chunks"
    # process 1 (chunks 3-5) writes slowly and is killed after its first chunk
    slow = _sweep(config, "--process-index", "1", "--process-count", "2", CODESIGN_SWEEP_THROTTLE_S="30")
    deadline = time.time() + 180
    while not any(chunks.glob("chunk_000000048.json")) if chunks.is_dir() else True:
        assert time.time() < deadline and slow.poll() is None, "process 1 wrote no chunk"
        time.sleep(0.2)
    slow.kill()
    slow.communicate()
    out0 = _wait(_sweep(config, "--process-index", "0", "--process-count", "2"))
    assert "chunks of other processes still missing" in out0
    assert not (tmp_path / "results" / "one" / "candidates.parquet").exists()
    out1 = _wait(_sweep(config, "--process-index", "1", "--process-count", "2"))
    assert "1 kept from before" in out1  # chunk 3 survived the kill
    assert _table(tmp_path, "one").equals(single)
