"""Benchmark: N designs x 10 s of simulated walking in MJX (compile apart), controller cost, MuJoCo C reference.

Host preparation is timed apart and by stage: the standing pose and gains of every design
(``prepare_reference_s``, its jit compile included), the MuJoCo models (``prepare_build_s``, in
``--workers`` processes) and the stacked MJX model on the device (``prepare_transfer_s``);
``total_s`` = preparation + compile + run.
"""

from __future__ import annotations

import os
import time

import jax
import jax.numpy as jnp
import numpy as np

from ._common import block, env_sizes, time_compile_and_run, write_json


def _designs(ds, n: int, seed: int = 0) -> np.ndarray:
    # candidates within +-10 % of the nominal design, inside the bounds
    rng = np.random.default_rng(seed)
    return np.clip(ds.default * rng.uniform(0.9, 1.1, (n, ds.size)), ds.lower, ds.upper)


def _mujoco_c_steps_per_s(mj, ref, lay, steps: int) -> float:
    """Plain MuJoCo C: mj_step loop with the same joint PD (fixed targets), one design."""
    import mujoco

    d = mujoco.MjData(mj)
    qj, aj = np.asarray(lay.qpos_joint), np.asarray(lay.actuator_joint)
    q0, kp = np.asarray(ref.q0), np.asarray(ref.kp)
    d.qpos[:7], d.qpos[qj] = q0[:7], q0[7:]
    t0 = time.perf_counter()
    for _ in range(steps):
        d.ctrl[aj] = kp * (q0[7:] - d.qpos[qj])
        mujoco.mj_step(mj, d)
    return steps / (time.perf_counter() - t0)


def main(args) -> None:
    from ..robots import stickbot_design_space
    from ..walking import rollout
    from ..walking.controller import control, init_state
    from ..walking.gait import make_plan

    ds = stickbot_design_space()
    cfg = rollout.WalkConfig()
    sim_time = 2.0 if args.quick else 10.0
    sizes = [2, 8] if args.quick else [64, 256, 1024, 4096]
    sizes = env_sizes(sizes)  # e.g. CODESIGN_BENCH_SIZES=1024: time only these batch sizes
    if args.max_batch:
        sizes = [n for n in sizes if n <= args.max_batch] or [args.max_batch]
    dt_phys = cfg.sim.timestep
    n_ticks = rollout.n_ticks_for(cfg, sim_time)
    phys_steps = n_ticks * cfg.controller.control_substeps
    workers = getattr(args, "workers", None) or os.cpu_count() or 1
    rows = []
    for n in sizes:
        models = ds.apply_model(_designs(ds, n))
        stages: dict = {}
        t0 = time.perf_counter()
        batch = rollout.prepare(models, cfg, workers=workers, timings=stages)
        prepare_s = time.perf_counter() - t0
        fn = rollout.simulator(cfg, batch.layout, n_ticks, False)
        dtype = batch.ref.com_height.dtype
        sim_args = (
            batch.model,
            batch.ref,
            batch.mx,
            jnp.arange(n, dtype=jnp.int32),
            jnp.full(n, 0.15, dtype),
            jnp.full(n, 0.8, dtype),
        )
        timing = time_compile_and_run(fn, *sim_args, repeats=1, min_time=0.0)
        out = jax.device_get(fn(*sim_args))
        # controller alone: one tick for all designs
        plan = jax.vmap(lambda r: make_plan(cfg.gait, 0.15, 0.8, r.foot_y, r.com_height, r.leg_length))(batch.ref)
        state = jax.vmap(init_state)(batch.model, batch.ref)
        ctl = jax.jit(
            jax.vmap(
                lambda m, r, p, s: control(
                    m, cfg.controller, r, p, s, s.com_prev, 1.5, dt_phys * cfg.controller.control_substeps
                )[1:4]
            )
        )
        ctl_timing = time_compile_and_run(ctl, batch.model, batch.ref, plan, state, repeats=3, min_time=0.1)
        row = {
            "designs": n,
            "simulated_s": sim_time,
            "physics_steps": phys_steps,
            "prepare_s": prepare_s,
            **{f"prepare_{k}": v for k, v in stages.items()},  # reference_s (jit included), build_s, transfer_s
            "prepare_per_design_s": (stages["build_s"] + stages["transfer_s"]) / n,
            "workers": workers,
            "compile_s": timing["compile_s"],
            "run_s": timing["run_s"],
            "total_s": prepare_s + timing["compile_s"] + timing["run_s"],
            "physics_steps_per_s": n * phys_steps / timing["run_s"],
            "controller_tick_s": ctl_timing["run_s"],
            "controller_share": ctl_timing["run_s"] * n_ticks / timing["run_s"],
            "fell_fraction": float(np.mean(out["fell"])),
        }
        rows.append(row)
        print(row)
        # a run cut by a time limit keeps the rows done (the MuJoCo C reference comes after the last)
        write_json(args.out, "walking", {"gait": {"step_length": 0.15, "step_duration": 0.8}, "timestep": dt_phys,
                                         "rows": rows, "partial": True})  # fmt: skip
    ref_rate = _mujoco_c_steps_per_s(
        batch.mj_models[0],
        jax.tree_util.tree_map(lambda x: x[0], batch.ref),
        batch.layout,
        2000 if args.quick else 10000,
    )
    for row in rows:
        row["mujoco_c_steps_per_s"] = ref_rate
        row["ratio_vs_mujoco_c_1core"] = row["physics_steps_per_s"] / ref_rate
    block(out["fell"])
    write_json(args.out, "walking", {"gait": {"step_length": 0.15, "step_duration": 0.8}, "timestep": dt_phys, "rows": rows,
                                     "note": "MuJoCo C: one design, one core, PD only (no walking controller)"})  # fmt: skip
