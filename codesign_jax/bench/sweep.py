"""``codesign bench sweep``: candidates per second of the sweep engine and its scaling.

Times whole sweeps (sampling, sharded evaluation, Parquet chunk writes, merge)
of the ``screen`` evaluator at growing candidate counts, with compile time
reported apart, next to the bare compiled evaluation of one chunk (the
engine's overhead is the difference). When a ``lifting`` evaluator is
registered, it also times sweeps over humans x heights; otherwise that part
is skipped with a note.
"""

from __future__ import annotations

import os
import shutil
import tempfile
import time

import numpy as np

from ._common import write_json

SCREEN = """\
[run]
name = "bench_screen"
chunk_size = {chunk}
precision = "{precision}"
output = "{out}"
[sampler]
kind = "uniform"
n = {n}
[task]
kind = "screen"
"""

LIFTING = """\
[run]
name = "bench_lifting"
chunk_size = {chunk}
precision = "float32"
output = "{out}"
[sampler]
kind = "uniform"
n = {n}
[humans]
subjects = {subjects}
[task]
kind = "lifting"
heights = {heights}
[solver]
outer_iterations = {outer}
inner_iterations = {inner}
restarts = {restarts}
tol = {tol}
broyden = {broyden_toml}
"""
# Posture solver of the timed lifting sweeps, warm-started from the nominal design's
# solutions: 10 multiplier updates x 6 quasi-Newton steps (one exact Jacobian per update).
# Chosen from one-off measurements on the 2-core CPU (docs/sweeps.md, "Posture solver
# settings"): frequent multiplier updates pay off, and Broyden steps converge more of the
# problems than exact ones at less than half the time.
LIFTING_SOLVER = {"outer": 10, "inner": 6, "restarts": 1, "tol": 1e-4, "broyden": True}


def lifting_template(**values) -> str:
    """The LIFTING sweep text with ``values`` and the solver settings of ``LIFTING_SOLVER``."""
    solver = {**LIFTING_SOLVER, **{k: v for k, v in values.items() if k in LIFTING_SOLVER}}
    rest = {k: v for k, v in values.items() if k not in LIFTING_SOLVER}
    return LIFTING.format(**rest, **solver, broyden_toml=str(bool(solver["broyden"])).lower())


def _sweep_rate(text: str, n: int, chunk: int) -> dict:
    from ..config import loads_config
    from ..sweep import run_sweep

    cfg = loads_config(text)
    t0 = time.perf_counter()
    s = run_sweep(cfg, overwrite=True, max_candidates=n, chunk_size=chunk, progress=False)
    wall = time.perf_counter() - t0
    row = {
        "candidates": n,
        "chunk_size": chunk,
        "compile_s": s.compile_s,
        "evaluate_s": s.evaluate_s,
        "wall_s": wall,
        "candidates_per_s": s.candidates_per_s,
    }
    if cfg.task.kind == "lifting":
        # Solve quality beside the speed: the share of (height, human) problems that converged.
        from ..sweep.results import load_results

        df = load_results(s.path)
        conv = df[[c for c in df.columns if c.startswith("converged")]].to_numpy(bool)
        row.update(
            problems_converged_fraction=float(conv.mean()),
            feasible_candidates_fraction=float(df["feasible"].to_numpy(bool).mean()),
            posture_solver={**LIFTING_SOLVER, "warm_start": "nominal design's solutions"},
        )
    return row


def main(args) -> None:
    import jax

    from ..config import loads_config
    from ..sweep import make_evaluator, registered_kinds
    from ..sweep.engine import cached_evaluator, cached_runner

    precision = "float64" if jax.config.jax_enable_x64 else "float32"
    quick = bool(getattr(args, "quick", False))
    max_batch = getattr(args, "max_batch", None)
    counts = [256, 1024] if quick else [1024, 4096, 16384, 65536]
    if max_batch:
        counts = [c for c in counts if c <= max_batch] or [max_batch]
    chunk = min(counts[-1], 256 if quick else 4096)
    tmp = tempfile.mkdtemp(prefix="codesign_bench_sweep_")
    payload: dict = {"devices": [str(d) for d in jax.devices()], "precision": precision}
    try:
        screen = []
        for n in counts:
            text = SCREEN.format(chunk=chunk, precision=precision, out=tmp, n=max(counts))
            row = _sweep_rate(text, n, chunk)
            screen.append(row)
            print(
                f"screen sweep: {n:>7} candidates  {row['candidates_per_s']:>10,.0f} cand/s  (compile {row['compile_s']:.2f} s, evaluate {row['evaluate_s']:.3f} s)"
            )
        # The bare compiled evaluator on one chunk (already on the devices): the engine's overhead is the rest.
        cfg = loads_config(SCREEN.format(chunk=chunk, precision=precision, out=tmp, n=max(counts)))
        runner = cached_runner(cached_evaluator(cfg), chunk, list(jax.local_devices()))
        x = jax.device_put(np.ones((runner.batch, len(cfg.design.names)), runner.dtype), runner.sharding)
        times = []
        for _ in range(5):
            t0 = time.perf_counter()
            jax.block_until_ready(runner.compiled(x))
            times.append(time.perf_counter() - t0)
        bare = {
            "batch": runner.batch,
            "run_s": float(np.median(times)),
            "candidates_per_s": runner.batch / float(np.median(times)),
        }
        print(f"bare screen evaluator, batch {runner.batch}: {bare['candidates_per_s']:,.0f} cand/s")
        payload["screen"] = {
            "sweeps": screen,
            "bare_evaluator": bare,
            "engine_efficiency": screen[-1]["candidates_per_s"] / bare["candidates_per_s"],
        }

        if "lifting" in registered_kinds():
            rows = []
            # Each candidate solves heights x humans posture problems: on the 2-core CPU 128
            # candidates of the full 4 x 8 grid already take minutes.
            n = 64 if quick else (1024 if jax.default_backend() != "cpu" else 128)
            grid = [(1, 1, n), (4, 1, n), (4, 8, n)] if quick else [(1, 1, n), (4, 1, n), (1, 8, n), (4, 8, n)]
            if not quick and jax.default_backend() != "cpu":
                grid.append((4, 8, 8 * n))  # scaling with candidates on an accelerator
            if os.environ.get("CODESIGN_BENCH_LIFTING"):  # e.g. "4x8x4096,1x1x256": heights x humans x candidates
                grid = [tuple(int(v) for v in g.split("x")) for g in os.environ["CODESIGN_BENCH_LIFTING"].split(",")]
            out = getattr(args, "out", "results/bench")
            # candidates per chunk; on an H100 a chunk of 2048 needed about 60 GiB, so stay well below
            lchunk = 256 if jax.default_backend() == "cpu" else 512
            for n_heights, n_humans, n in grid:
                heights = [0.8, 1.0, 1.2, 1.5][:n_heights]
                text = lifting_template(
                    chunk=min(n, lchunk), out=tmp, n=n, subjects=list(range(1, n_humans + 1)), heights=heights
                )
                make_evaluator(loads_config(text))  # fail early with the registry's message if it breaks
                row = _sweep_rate(text, n, min(n, lchunk))
                row.update(heights=n_heights, humans=n_humans)
                rows.append(row)
                print(
                    f"lifting sweep: {n} candidates x {n_heights} heights x {n_humans} humans: {row['candidates_per_s']:,.1f} cand/s",
                    flush=True,
                )
                payload["lifting"] = rows
                write_json(out, "sweep", payload)  # a run cut by a time limit keeps the rows done
        else:
            payload["lifting"] = None
            payload["note"] = "no 'lifting' evaluator registered: scaling with humans and heights skipped"
            print(payload["note"])
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    write_json(getattr(args, "out", "results/bench"), "sweep", payload)
