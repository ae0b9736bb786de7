"""Benchmark: batched gain evaluation (gain sets x humans x motions per second), compile apart; MuJoCo C reference."""

from __future__ import annotations

import time

import jax
import numpy as np

from ._common import time_compile_and_run, write_json


def _mujoco_c_steps_per_s(mj, steps: int) -> float:
    """Plain MuJoCo C stepping of the same model (zero torques, welds at their compiled poses)."""
    import mujoco

    d = mujoco.MjData(mj)
    mujoco.mj_forward(mj, d)
    t0 = time.perf_counter()
    for _ in range(steps):
        mujoco.mj_step(mj, d)
    return steps / (time.perf_counter() - t0)


def main(args) -> None:
    from ..collab import ObjectiveWeights, prepare
    from ..collab.controller import GAIN_NAMES, Gains
    from ..collab.optimize import GainBounds, batched_fitness
    from ..collab.run import motions
    from ..robots import box_load, generate_human, stickbot

    quick = args.quick
    humans = [generate_human(1.82, 72.7)] if quick else [generate_human(h, m) for h, m in ((1.82, 72.7), (1.68, 55.0))]
    t0 = time.perf_counter()
    prep = prepare(stickbot(), box_load(), humans, plan_with_human=not quick, restarts=1)
    prepare_s = time.perf_counter() - t0
    speeds = [0.2] if quick else [0.1, 0.2, 0.3]
    payloads = [0.0, 2.0] if quick else [0.0, 1.0, 2.0]
    sp, pl = np.meshgrid(speeds, payloads, indexing="ij")
    mo = motions(1.15, sp.ravel(), pl.ravel(), 1.0)
    duration = 0.5 if quick else 4.0
    sizes = [2, 4] if quick else [16, 64, 256]
    if args.max_batch:
        sizes = [n for n in sizes if n <= args.max_batch] or [args.max_batch]
    lo, hi = GainBounds().arrays()
    f = jax.jit(batched_fitness(prep, mo, duration, ObjectiveWeights()))
    rows = []
    steps_per_rollout = int(np.ceil(duration / prep.cfg.dt)) * prep.cfg.substeps
    for n in sizes:
        rng = np.random.default_rng(0)
        pop = lo + rng.uniform(size=(n, len(GAIN_NAMES))) * (hi - lo)
        pop[0] = np.asarray(Gains.default().vector())
        timing = time_compile_and_run(f, pop, repeats=1, min_time=0.0)
        rollouts = n * len(humans) * len(mo.top)
        rows.append(
            {
                "gain_sets": n,
                "rollouts": rollouts,
                "simulated_s": duration,
                **timing,
                "gain_sets_per_s": n / timing["run_s"],
                "rollouts_per_s": rollouts / timing["run_s"],
                "physics_steps_per_s": rollouts * steps_per_rollout / timing["run_s"],
                "finite_fitness": int(np.isfinite(np.asarray(f(pop))).sum()),
            }
        )
        print(rows[-1])
    from ..collab.sim import build_mj

    mj, _ = build_mj(prep.scenario.robot, prep.scenario.box, prep.cfg)
    mj_ref = _mujoco_c_steps_per_s(mj, 2000 if quick else 20000)
    for r in rows:
        r["ratio_vs_mujoco_c_one_core"] = r["physics_steps_per_s"] / mj_ref
    write_json(
        args.out,
        "collab",
        {
            "benchmark": "batched gain evaluation: gain sets x humans x motions in one vmapped MJX rollout + human statics",
            "humans": len(humans),
            "motions": len(mo.top),
            "prepare_s": prepare_s,
            "mujoco_c_steps_per_s": mj_ref,
            "rows": rows,
        },
    )
