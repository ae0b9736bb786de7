"""Parts ``repro`` and ``sweep`` of ``codesign bench gpu``: the same answers from every process, and the engine's sweep.

``repro``: the lifting evaluator of ``sweeps/random_large.toml`` on its first chunk in two
separate processes, one after the other: a cold persistent compilation cache, then the same
cache warm. Each process builds the evaluator (the float64 reference on the host),
compiles and evaluates the chunk; the part compares their rows (bit for bit, and the feasible
and converged shares). A process whose answers differ shows here, not in a sweep.

``sweep``: ``codesign sweep sweeps/random_large.toml`` as a user runs it (the engine, Parquet
chunks, its own reference check) into a scratch folder, as many candidates as the budget lets
finish; the shares and the engine's stage timings are read back from its folder.

Run as ``python -m codesign_jax.bench.repro CHILD OUT.npz CHUNK QUICK REF CACHE`` for one process.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

METRICS = ("cost", "feasible", "converged", "l5s1_torque", "robot_torque")


def child(dest: str, chunk: int, quick: bool, ref: str, cache: str) -> None:
    """One process: build, compile and evaluate the first chunk; the rows and stage times to ``dest``."""
    import jax

    jax.config.update("jax_enable_x64", True)  # the float32 evaluator's float64 reference
    from ..compile_cache import enable_compile_cache

    if cache:
        enable_compile_cache(Path(cache))
    from ..sweep.engine import evaluation_program
    from ..sweep.evaluators import make_evaluator
    from ..sweep.samplers import Sampler
    from ._common import lifting_config

    os.environ.setdefault("CODESIGN_REFERENCE_DIR", str(Path(ref) / "human"))
    cfg, _ = lifting_config(ref, quick)
    t0 = time.perf_counter()
    ev = make_evaluator(cfg)
    build_s = time.perf_counter() - t0
    dtype = np.dtype(ev.dtype)
    designs = Sampler(cfg.design, cfg.sampler).designs(np.arange(chunk)).astype(dtype)
    t0 = time.perf_counter()
    compiled = evaluation_program(ev).lower(jax.ShapeDtypeStruct(designs.shape, dtype)).compile()
    compile_s = time.perf_counter() - t0
    t0 = time.perf_counter()
    res = {k: np.asarray(v) for k, v in jax.device_get(compiled(designs)).items()}
    run_s = time.perf_counter() - t0
    ref_rows = jax.device_get(compiled(np.repeat(ev.reference.designs, chunk, axis=0).astype(dtype)))
    problems = ev.reference.check({k: np.asarray(v)[:1] for k, v in ref_rows.items()})
    # The same candidates in another order: each row at another position of the batch.
    perm = np.random.default_rng(0).permutation(chunk)
    shuffled = {k: np.asarray(v) for k, v in jax.device_get(compiled(designs[perm])).items()}
    inv = np.argsort(perm)
    same = all(np.array_equal(res[k], shuffled[k][inv], equal_nan=True) for k in METRICS)
    l5 = np.abs(res["l5s1_torque"] - shuffled["l5s1_torque"][inv])
    np.savez(dest, **{k: res[k] for k in METRICS}, times=np.array([build_s, compile_s, run_s]))
    Path(dest + ".json").write_text(
        json.dumps(
            {
                "reference_check": problems,
                "same_bits_when_shuffled": bool(same),
                "shuffled_max_abs_diff_l5s1_Nm": float(np.nanmax(l5)) if np.isfinite(l5).any() else None,
                "shuffled_feasible_disagreements": int(np.sum(res["feasible"] != shuffled["feasible"][inv])),
            }
        )
    )


def _shares(res: dict) -> dict:
    conv = np.asarray(res["converged"])
    return {
        "feasible_fraction": float(np.mean(res["feasible"])),
        "problems_converged_fraction": float(conv.mean()),
        "converged_per_height": conv.mean(axis=(0, 2)).tolist(),
    }


def part_repro(out: Path, clock, quick: bool, ref) -> dict:
    """Three processes on the first chunk; their rows compared (module docstring)."""
    import jax

    from . import _common

    chunk = 4 if quick else int(os.environ.get("CODESIGN_BENCH_REPRO_CHUNK", 1024))
    cache = tempfile.mkdtemp(prefix="codesign-repro-cache-")
    payload: dict = {
        "benchmark": "repro",
        "source": "codesign bench gpu",
        "config": "sweeps/random_large.toml",
        "chunk": chunk,
        "device": _common.device_name(),
        "processes": [],
    }
    rows = []
    env = dict(os.environ, PYTHONUNBUFFERED="1")
    for label, folder in (("cold cache", cache), ("warm cache", cache)):
        if rows and not clock.fits(1.3 * payload["processes"][0]["wall_s"]):
            payload["processes"].append({"process": label, "not_measured": "time budget"})
            continue
        dest = str(Path(tempfile.mkdtemp()) / "rows.npz")
        t0 = time.perf_counter()
        cmd = [sys.executable, "-m", "codesign_jax.bench.repro", "child", dest, str(chunk), str(int(quick)), str(ref)]
        rc = subprocess.run(cmd + [folder], env=env, timeout=max(clock.left(), 30)).returncode
        wall = time.perf_counter() - t0
        if rc != 0:
            payload["processes"].append({"process": label, "failed": f"exit status {rc}", "wall_s": wall})
            continue
        got = dict(np.load(dest))
        build_s, compile_s, run_s = (float(v) for v in got.pop("times"))
        extra = json.loads(Path(dest + ".json").read_text())
        check = extra.pop("reference_check")
        rec = {
            **extra,
            "process": label,
            "wall_s": wall,
            "build_s": build_s,
            "compile_s": compile_s,
            "run_s": run_s,
            "reference_check_disagreements": check,
            **_shares(got),
        }
        if rows:
            first = rows[0]
            rec["same_bits_as_first"] = all(np.array_equal(first[k], got[k], equal_nan=True) for k in METRICS)
            l5 = np.abs(first["l5s1_torque"] - got["l5s1_torque"])
            rec["max_abs_diff_l5s1_Nm"] = float(np.nanmax(l5)) if np.isfinite(l5).any() else None
            rec["feasible_disagreements"] = int(np.sum(first["feasible"] != got["feasible"]))
        rows.append(got)
        payload["processes"].append(rec)
        payload["first_feasible"] = [bool(v) for v in rows[0]["feasible"][:256]]
        payload["first_costs"] = [float(v) for v in rows[0]["cost"][:256]]
        _common.write_json(out, "repro", payload)
    payload["backend"] = jax.default_backend()
    _common.write_json(out, "repro", payload)
    return payload


def part_sweep(out: Path, clock, quick: bool, ref) -> dict:
    """The engine's sweep of random_large into a scratch folder (module docstring)."""
    import pyarrow.parquet as pq

    from . import _common

    src = Path(__file__).resolve().parents[2] / "sweeps" / "random_large.toml"
    work = Path(tempfile.mkdtemp(prefix="codesign-bench-sweep-"))
    text = src.read_text().replace('output = "results"', f'output = "{work}"')
    cfg_path = work / "random_large.toml"
    cfg_path.write_text(text)
    n = 8 if quick else int(os.environ.get("CODESIGN_BENCH_SWEEP_N", 100_000))
    cmd = [sys.executable, "-m", "codesign_jax", "sweep", str(cfg_path), "--max-candidates", str(n), "--no-progress"]
    cmd += ["--reference-dir", str(ref)]
    if quick:
        cmd += ["--chunk-size", "4"]
    payload: dict = {
        "benchmark": "sweep_engine",
        "source": "codesign bench gpu",
        "command": "codesign sweep sweeps/random_large.toml" + (f" --max-candidates {n}" if n != 100_000 else ""),
        "device": _common.device_name(),
        "candidates_asked": n,
    }
    t0 = time.perf_counter()
    try:
        proc = subprocess.run(cmd, timeout=max(clock.left() - 10, 30), capture_output=True, text=True)
        payload["exit_status"] = proc.returncode
        payload["stderr_tail"] = proc.stderr[-1500:]
    except subprocess.TimeoutExpired:
        payload["exit_status"] = "killed at the part's time limit (finished chunks kept)"
    payload["wall_s"] = time.perf_counter() - t0
    folder = work / "random_large"
    meta_path = folder / "metadata.json"
    meta = json.loads(meta_path.read_text()) if meta_path.exists() else {}
    payload["timings"] = meta.get("timings")
    files = sorted((folder / "chunks").glob("*.parquet")) if (folder / "chunks").exists() else []
    if (folder / "candidates.parquet").exists():
        table = pq.read_table(folder / "candidates.parquet").to_pandas()
    elif files:
        import pandas as pd

        table = pd.concat([pq.read_table(f).to_pandas() for f in files])
    else:
        table = None
    if table is not None:
        conv = [c for c in table.columns if c.startswith("converged__")]
        heights = sorted({c.split("__")[1] for c in conv})
        payload["candidates_done"] = int(len(table))
        payload["feasible_fraction"] = float(table["feasible"].mean())
        payload["problems_converged_fraction"] = float(table[conv].to_numpy().mean())
        payload["converged_per_height"] = {
            h: float(table[[c for c in conv if c.split("__")[1] == h]].to_numpy().mean()) for h in heights
        }
        payload["full_sweep_run"] = len(table) >= 100_000
    _common.write_json(out, "sweep_engine", payload)
    return payload


if __name__ == "__main__":
    if sys.argv[1] == "child":
        child(sys.argv[2], int(sys.argv[3]), sys.argv[4] == "1", sys.argv[5], sys.argv[6])
