"""``codesign bench processes``: one sweep in one process, then split over two (``--distributed``), wall times.

The two processes run on this machine under JAX's distributed runtime (coordinator on
127.0.0.1, a free port, CPU backend), each on its half of the chunks, into a shared
results folder; the merged table is checked equal to the one-process run's. Wall time
includes each process's start (JAX import, compile), as a job on a cluster pays it.
"""

from __future__ import annotations

import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from . import _common

CONFIG = """\
[run]
name = "bench_processes"
chunk_size = {chunk}
seed = 0
output = "{out}"
precision = "float32"
[design]
space = "stickbot"
default_bounds = [0.6, 1.8]
[sampler]
kind = "uniform"
n = {n}
[task]
kind = "lifting"
heights = [1.0]
load_masses = [5.0]
[humans]
generated = [4]
[solver]
outer_iterations = 10
inner_iterations = 6
restarts = 1
tol = 1e-4
broyden = true
"""


def _run(config: Path, count: int, env: dict) -> float:
    from ..sweep.distributed import free_port

    address = f"127.0.0.1:{free_port()}"
    t0 = time.perf_counter()
    procs = []
    for i in range(count):
        extra = {
            "CODESIGN_COORDINATOR_ADDRESS": address,
            "CODESIGN_NUM_PROCESSES": str(count),
            "CODESIGN_PROCESS_ID": str(i),
        }
        flags = ["--distributed"] if count > 1 else []
        cmd = [sys.executable, "-m", "codesign_jax", "sweep", str(config), "--no-progress", "--overwrite", *flags]
        procs.append(
            subprocess.Popen(cmd, env={**env, **extra}, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
        )
    for p in procs:
        _, err = p.communicate()
        if p.returncode != 0:
            raise RuntimeError(f"sweep process failed: {err[-2000:]}")
    return time.perf_counter() - t0


def main(args) -> dict:
    import pyarrow.parquet as pq

    quick = bool(getattr(args, "quick", False))
    n, chunk = (16, 4) if quick else (1024, 128)
    root = str(Path(__file__).resolve().parents[2])
    env = dict(os.environ, JAX_PLATFORMS="cpu", PYTHONPATH=os.pathsep.join([root, os.environ.get("PYTHONPATH", "")]))
    env.pop("XLA_FLAGS", None)
    load_before = _common.load_average()
    with tempfile.TemporaryDirectory(prefix="codesign_bench_processes_") as tmp:
        tables, walls = {}, {}
        for count in (1, 2):
            out = Path(tmp) / f"p{count}"
            config = Path(tmp) / f"p{count}.toml"
            config.write_text(CONFIG.format(chunk=chunk, out=out, n=n))
            walls[count] = _run(config, count, env)
            tables[count] = pq.read_table(out / "bench_processes" / "candidates.parquet")
            print(f"{count} process(es): {walls[count]:.1f} s", flush=True)
    equal = tables[1].equals(tables[2])
    payload = {
        "benchmark": "processes",
        "quick": quick,
        "sweep": f"lifting, 1 height x 1 generated human, {n} candidates in chunks of {chunk}, float32, CPU backend",
        "wall_s": {str(k): v for k, v in walls.items()},
        "speedup_2_over_1": walls[1] / walls[2],
        "merged_table_equal": equal,
        "cpu_count": os.cpu_count(),
        "load_average_1min": {"before": load_before, "after": _common.load_average()},
    }
    if not equal:
        raise RuntimeError("the two-process table differs from the one-process table")
    _common.write_json(args.out, "processes", payload)
    return payload
