"""The sweep's ``lifting`` evaluator: a thin adapter of :func:`codesign_jax.problem.score` to sweep rows.

Registered as ``[task] kind = "lifting"``. Per candidate, each (height, human, load
mass) posture problem is solved from the nominal design's solution (:func:`~codesign_jax.problem.warm_starts`,
computed once when the evaluator is built) plus random restarts. Metrics (per
height x human, worst case over load masses): L5-S1 torque, robot torque norm,
convergence; aggregates (:func:`codesign_jax.problem.aggregate`) over humans and heights
as configured; robot mass, height and ``z_com0``; the paper's cost.
"""

from __future__ import annotations

import jax.numpy as jnp

from ..config import SweepConfig
from ..problem import aggregate, build_problem, warm_starts
from ..problem.core import design_keys, score_traced
from .registry import Evaluator, register_evaluator

LIFTING_METRICS = (
    "cost",
    "feasible",
    "human_l5s1_torque",
    "robot_torque_norm",
    "human_torque_norm",
    "z_com0",
    "robot_mass",
    "robot_height",
    "l5s1_torque",
    "robot_torque",
    "converged",
)


def lifting_factory(config: SweepConfig) -> Evaluator:
    """The ``lifting`` evaluator of a sweep configuration (see module docstring)."""
    problem = build_problem(config)
    H, N, L = problem.shape
    # Warm starts: the original design's solutions, found once (problem.warm_starts).
    starts = jnp.asarray(warm_starts(problem))  # (H, N, L, n_z)

    def salted(designs, salts):
        B = designs.shape[0]
        st = jnp.broadcast_to(starts, (B, *starts.shape))
        s = score_traced(problem, designs, design_keys(problem, designs, salts), st)
        a = aggregate(s, problem.aggregation)
        return {
            "cost": a["cost"],
            "feasible": a["feasible"],
            "human_l5s1_torque": a["l5s1"],
            "robot_torque_norm": a["robot_torque_norm"],
            "human_torque_norm": a["human_torque_norm"],
            "z_com0": s.z_com0,
            "robot_mass": s.robot_mass,
            "robot_height": s.robot_height,
            "l5s1_torque": a["l5s1_hn"],
            "robot_torque": a["robot_torque_hn"],
            "converged": a["converged_hn"],
        }

    def fn(designs):
        return salted(designs, jnp.zeros(designs.shape[0], jnp.int32))

    hl = tuple(f"h{h:g}" for h in problem.heights)
    labels = problem.human_labels
    return Evaluator(
        design_names=problem.space.names,
        metric_names=LIFTING_METRICS,
        fn=fn,
        labels={"l5s1_torque": (hl, labels), "robot_torque": (hl, labels), "converged": (hl, labels)},
        dtype=config.run.precision,
        description=f"lifting postures solved at {H} heights x {N} humans x {L} load masses",
        # Each row solves heights x humans x masses posture problems: a few hundred rows
        # already keep the CPU busy, while compile time and memory keep growing with the
        # batch (results/bench/sweep_cpu.json).
        host_batch=256,
        # A bound known to fit an accelerator's memory saves compiling a batch that does not
        # (results/bench/README.md).
        device_batch=512,
        # The posture solves and the statics call LAPACK: one CPU device (docs/sweeps.md).
        shard_cpu_devices=False,
        # Independent restart sets of the same candidates: the sweep's noise floor (sweep.noise).
        salted=salted,
    )


register_evaluator("lifting", lifting_factory, replace=True)
