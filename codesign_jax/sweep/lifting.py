"""The sweep's ``lifting`` evaluator: a thin adapter of :func:`codesign_jax.problem.score` to sweep rows.

Registered as ``[task] kind = "lifting"``. Per candidate, each (height, human, load
mass) posture problem is solved from the nominal design's solution (:func:`~codesign_jax.problem.warm_starts`,
computed once when the evaluator is built) plus random restarts. Metrics (per
height x human, worst case over load masses): L5-S1 torque, robot torque norm,
convergence and reach (``reachable``: no posture failed with the hands short of the handles by
more than :data:`~codesign_jax.problem.aggregate.REACH_GAP`); aggregates
(:func:`codesign_jax.problem.aggregate`) over humans and heights as configured; robot mass,
height and ``z_com0``; the paper's cost. An infeasible candidate is ``unreachable`` (some height
is out of its reach) or ``solver_failed`` (a posture within reach that no restart converged),
or both.
"""

from __future__ import annotations

import jax.numpy as jnp
import numpy as np

from ..config import SweepConfig
from ..problem import aggregate, build_problem, reference_scores, warm_starts
from ..problem.core import design_keys, score_traced
from .registry import Evaluator, ReferenceCheck, register_evaluator

#: Tolerances of the reference check of a folder's first batch: the original design, re-solved
#: from its float64 solution with the sweep's solver, against that solution. The solver stops
#: after its iterations, not at a stationary point, so the re-solve moves on (float64 as well as
#: float32); these bounds catch a device whose answers are broken (reduced-precision products,
#: a miscompiled kernel), not that. Later batches must reproduce the first one's rows
#: (engine.REPRODUCE_RTOL).
REFERENCE_L5S1_ATOL = 5.0  # N m
REFERENCE_TORQUE_RTOL = 0.25  # robot torque norm, relative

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
    "unreachable",
    "solver_failed",
    "reachable",
)


def lifting_factory(config: SweepConfig) -> Evaluator:
    """The ``lifting`` evaluator of a sweep configuration (see module docstring)."""
    problem = build_problem(config)
    H, N, L = problem.shape
    # Warm starts: the original design's solutions, found once (problem.warm_starts).
    starts = jnp.asarray(warm_starts(problem))  # (H, N, L, n_z)
    reference = lifting_reference_check(problem)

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
            "unreachable": a["unreachable"],
            "solver_failed": a["solver_failed"],
            "reachable": ~a["unreachable_hn"],
        }

    def fn(designs):
        return salted(designs, jnp.zeros(designs.shape[0], jnp.int32))

    hl = tuple(f"h{h:g}" for h in problem.heights)
    labels = problem.human_labels
    return Evaluator(
        design_names=problem.space.names,
        metric_names=LIFTING_METRICS,
        fn=fn,
        labels={
            "l5s1_torque": (hl, labels),
            "robot_torque": (hl, labels),
            "converged": (hl, labels),
            "reachable": (hl, labels),
        },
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
        reference=reference,
        # Independent restart sets of the same candidates: the sweep's noise floor (sweep.noise).
        salted=salted,
    )


def lifting_reference_check(problem) -> ReferenceCheck:
    """The original design re-solved in every batch, checked against its reference solution
    (:func:`~codesign_jax.problem.reference_scores`: float64 where 64-bit JAX is on): the
    same converged flags where the reference converged, |L5-S1| within
    :data:`REFERENCE_L5S1_ATOL` and robot torque norms within :data:`REFERENCE_TORQUE_RTOL`."""
    ref = reference_scores(problem)
    known = {k: np.asarray(v)[0] for k, v in aggregate(ref, problem.aggregation).items()}
    conv, l5, rt = known["converged_hn"], known["l5s1_hn"], known["robot_torque_hn"]
    labels = [(h, n) for h in problem.heights for n in problem.human_labels]

    def check(outputs) -> list[str]:
        got_conv, got_l5, got_rt = (np.asarray(outputs[k])[0] for k in ("converged", "l5s1_torque", "robot_torque"))
        out = []
        for i, (h, n) in enumerate(labels):
            j = np.unravel_index(i, conv.shape)
            if conv[j] and not got_conv[j]:
                out.append(f"h {h:g} m, {n}: not converged (the reference converged)")
            elif conv[j]:
                if not abs(got_l5[j] - l5[j]) <= REFERENCE_L5S1_ATOL:
                    out.append(f"h {h:g} m, {n}: |L5-S1| {got_l5[j]:.4g} N m against {l5[j]:.4g}")
                if not abs(got_rt[j] - rt[j]) <= REFERENCE_TORQUE_RTOL * abs(rt[j]):
                    out.append(f"h {h:g} m, {n}: robot torque norm {got_rt[j]:.4g} N m against {rt[j]:.4g}")
        return out

    return ReferenceCheck(
        designs=np.asarray(problem.original, float)[None],
        check=check,
        description=f"the original design at {len(labels)} height x human problems, "
        f"reference in {np.asarray(ref.cost).dtype}",
    )


register_evaluator("lifting", lifting_factory, replace=True)
