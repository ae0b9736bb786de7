"""Sweep evaluators of the lifting task: every candidate's postures solved at heights x humans x loads.

Registered as ``[task] kind = "lifting"`` with the sweep engine. Per candidate
design, each (height, human, load mass) posture problem is solved from the
nominal design's solution (computed once when the evaluator is built) plus
random restarts, so a candidate costs ``restarts`` short warm-started solves
per problem. Metrics (per height x human, worst case over load masses):
L5-S1 torque, robot and human torque norms, convergence; aggregates over
humans and heights as configured (mean or worst); robot mass, height and
``z_com0``; the paper's cost.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np

from ..config import SweepConfig
from ..model import index_model, stack_models
from ..optim.least_squares import SolverSettings
from ..robots.box import box_load
from ..statics.batch import with_load_mass
from ..sweep.evaluators import Evaluator, build_humans, design_space, register_evaluator
from .hardware import com_height_zero, hardware_task, standing_height
from .keys import candidate_key
from .lifting import LiftingWeights, PostureData, solve_posture_batch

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


def _aggregate(x: jax.Array, how: str, axis) -> jax.Array:
    return jnp.max(x, axis=axis) if how == "worst" else jnp.mean(x, axis=axis)


def lifting_factory(config: SweepConfig) -> Evaluator:
    """The ``lifting`` evaluator of a sweep configuration (see module docstring)."""
    dtype = config.run.precision
    space = design_space(config.design, dtype)
    humans = build_humans(config.humans, dtype=np.dtype(dtype))
    labels = tuple(label for label, _ in humans)
    human = stack_models([m for _, m in humans])
    w1, w2, w3 = config.task.weights
    weights = LiftingWeights(robot=w1, human=w2, com=w3)
    heights = tuple(config.task.heights)
    masses = jnp.asarray(config.task.load_masses, dtype)
    base_load = box_load(dtype=np.dtype(dtype))
    first_human = jax.tree_util.tree_map(lambda x: x[0], human)
    task = hardware_task(space, first_human, base_load, heights, weights)
    posture = task.posture
    s = config.solver
    settings = SolverSettings.from_config(s)
    restarts = max(int(s.restarts), 1)
    hs = jnp.asarray(heights, dtype)
    agg_h, agg_t = config.task.aggregation_humans, config.task.aggregation_heights

    H, N, L = len(heights), human.batch_shape[0], masses.shape[0]
    # The (height, human, mass) problems flat, height-major: one vmap for all of them.
    of_h, of_n, of_m = (a.reshape(-1) for a in np.indices((H, N, L)))
    axes = PostureData(robot=None, human=0, load=0, height=0)

    def problems(robot, key, starts, n_restarts):
        """Solve every (height, human, mass) problem for one robot: arrays (H, N, L, ...)."""
        loads = jax.vmap(lambda m: with_load_mass(base_load, m))(masses[of_m])
        data = PostureData(robot, index_model(human, of_n), loads, hs[of_h])
        keys = jax.random.split(key, H * N * L)
        flat_starts = None if starts is None else starts.reshape(H * N * L, -1)
        out = solve_posture_batch(posture, data, axes, keys, restarts=n_restarts, settings=settings, starts=flat_starts)
        return jax.tree_util.tree_map(lambda a: a.reshape((H, N, L) + a.shape[1:]), out)

    # Warm starts: the nominal design's solutions, found once with more restarts.
    nominal_robot = space.apply_model(jnp.asarray(space.default, dtype))
    nominal_sol, _ = jax.jit(lambda k: problems(nominal_robot, k, None, max(4, restarts)))(
        jax.random.PRNGKey(config.run.seed)
    )
    starts = nominal_sol.z

    def one_candidate(pi):
        robot = space.apply_model(pi)
        # Candidate-specific randomness comes from its design vector, so a row never
        # depends on its chunk, padding or device.
        key = candidate_key(jax.random.PRNGKey(config.run.seed), pi)
        sol, met = problems(robot, key, starts, restarts)
        conv_hn = jnp.all(sol.converged, axis=-1)  # (H, N): every load mass converged
        l5 = jnp.max(jnp.abs(met["l5s1_torque"]), axis=-1)  # worst over load masses
        rt = jnp.max(met["robot_torque_norm"], axis=-1)
        ht = jnp.max(met["human_torque_norm"], axis=-1)
        cost_hn = jnp.max(sol.cost, axis=-1)  # (H, N)
        zc = com_height_zero(robot)
        cost = jnp.sum(_aggregate(cost_hn, agg_h, axis=1)) + weights.com / zc**2
        feasible = jnp.all(conv_hn)
        nan = jnp.asarray(jnp.nan, l5.dtype)
        return {
            "cost": jnp.where(feasible, cost, jnp.inf),
            "feasible": feasible,
            "human_l5s1_torque": jnp.where(feasible, _aggregate(_aggregate(l5, agg_h, 1), agg_t, 0), nan),
            "robot_torque_norm": jnp.where(feasible, _aggregate(_aggregate(rt, agg_h, 1), agg_t, 0), nan),
            "human_torque_norm": jnp.where(feasible, _aggregate(_aggregate(ht, agg_h, 1), agg_t, 0), nan),
            "z_com0": zc,
            "robot_mass": jnp.sum(robot.params.mass),
            "robot_height": standing_height(robot),
            "l5s1_torque": jnp.where(conv_hn, l5, nan),
            "robot_torque": jnp.where(conv_hn, rt, nan),
            "converged": conv_hn,
        }

    hl = tuple(f"h{h:g}" for h in heights)
    return Evaluator(
        design_names=space.names,
        metric_names=LIFTING_METRICS,
        fn=jax.vmap(one_candidate),
        labels={"l5s1_torque": (hl, labels), "robot_torque": (hl, labels), "converged": (hl, labels)},
        dtype=dtype,
        description=f"lifting postures solved at {len(heights)} heights x {len(labels)} humans x {masses.shape[0]} load masses",
        # Each row solves heights x humans x masses posture problems: 256 rows already keep
        # the CPU busy (sweep_cpu.json), and 1000 rows of the 4 x 8 grid needed 13 GB.
        host_batch=256,
        # On an H200, 512 rows of the 4 x 8 grid ran at 307 candidates/s; on an H100 a batch
        # of 2048 compiled to about 60 GiB with XLA rematerializing (results/bench/README.md).
        device_batch=512,
        # The posture solves and the statics call LAPACK: one CPU device (docs/sweeps.md).
        shard_cpu_devices=False,
    )


register_evaluator("lifting", lifting_factory, replace=True)
