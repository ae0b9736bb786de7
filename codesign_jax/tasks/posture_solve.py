"""Solving lifting postures: restarts, batched solves, the best restart and the torque metrics.

The problems are those of :mod:`codesign_jax.tasks.lifting` (a :class:`LiftingTask` and its
:class:`PostureData`); every function here is pure JAX, and a batch of problems is one flat
``vmap`` (:func:`solve_posture_batch`).
"""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from ..batching import blocked_vmap
from ..optim.least_squares import SolveResult, SolverSettings, best_of, solve
from ..statics import StaticsResult
from ..statics.result import L5S1_JOINT
from .lifting import LiftingTask, PostureData, nominal_posture
from .symmetry import Mirror, symmetric_part


class PostureSolution(NamedTuple):
    """Best posture over restarts for one problem (fields may carry batch axes).

    Attributes:
        z: (n,) posture vector of the agents in ``task.agents`` order.
        cost: weighted torque cost ``W1 ||tau_R||^2 + W2 ||tau_H||^2``.
        violation: max constraint residual (m or unitless rotation entries).
        converged: True when the violation is below the solver tolerance.
        restarts_converged: number of restarts that converged.
        hand_gap: largest hand constraint residual at ``z`` (m): how far the hands stop short
            of their handles (or height) where no restart converged.
    """

    z: jax.Array
    cost: jax.Array
    violation: jax.Array
    converged: jax.Array
    restarts_converged: jax.Array
    hand_gap: jax.Array | None = None


def posture_starts(
    task: LiftingTask,
    data: PostureData,
    key: jax.Array,
    restarts: int,
    spread: float = 0.3,
    start: jax.Array | None = None,
    symmetric: bool = True,
) -> jax.Array:
    """(restarts, n) starting postures: ``start`` (default: the nominal posture) and
    ``restarts - 1`` uniform perturbations of it by ``spread`` of each bounded range.

    ``symmetric``: where the task's agents are left-right symmetric (``task.mirror``),
    the perturbations are mirror symmetric (:mod:`codesign_jax.tasks.symmetry`): from the
    symmetric nominal posture they sample the symmetric postures, where the good local
    minima are found far more often than from asymmetric perturbations."""
    z0 = nominal_posture(task, data) if start is None else start
    return perturbed_starts(z0, task.lower, task.upper, key, restarts, spread, task.mirror if symmetric else None)


def perturbed_starts(
    z0: jax.Array,
    lower: np.ndarray,
    upper: np.ndarray,
    key: jax.Array,
    restarts: int,
    spread: float,
    mirror: Mirror | None = None,
) -> jax.Array:
    """(restarts, n): ``z0`` and ``restarts - 1`` uniform perturbations of it by ``spread`` of
    each bounded range (a range of 2 where unbounded), clipped to the bounds; with ``mirror``,
    the perturbations are made mirror symmetric."""
    lo = jnp.asarray(lower, z0.dtype)
    hi = jnp.asarray(upper, z0.dtype)
    noise = jax.random.uniform(key, (restarts, z0.shape[0]), z0.dtype, -1.0, 1.0)
    width = jnp.where(jnp.isfinite(hi - lo), hi - lo, 2.0)
    step = noise * spread * width / 2
    if mirror is not None:
        step = symmetric_part(step, mirror)
    return jnp.clip(z0[None] + step, lo, hi).at[0].set(jnp.clip(z0, lo, hi))


def solve_posture_from(
    task: LiftingTask,
    data: PostureData,
    start: jax.Array,
    settings: SolverSettings = SolverSettings(),
    iterations: tuple[jax.Array, jax.Array] | None = None,
) -> SolveResult:
    """One solve of the posture problem from ``start`` (n,); raw solver result (unscaled cost).

    ``iterations = (outer, inner)`` traced counts override the settings' (see
    :func:`codesign_jax.optim.least_squares.solve`).
    """
    lo = jnp.asarray(task.lower, start.dtype)
    hi = jnp.asarray(task.upper, start.dtype)
    return solve(
        task.residual_and_constraint,
        None,
        start,
        lo,
        hi,
        data,
        settings,
        jacobian=task.residual_jacobian,
        iterations=iterations,
    )


def solve_postures(
    task: LiftingTask,
    data: PostureData,
    key: jax.Array,
    *,
    restarts: int = 4,
    spread: float = 0.3,
    settings: SolverSettings = SolverSettings(),
    start: jax.Array | None = None,
) -> PostureSolution:
    """Solve one posture problem from ``restarts`` starts (the first is ``start`` or the nominal one).

    Pure and traceable; vmap over ``data`` (and ``key``/``start``) for batches.
    """
    starts = posture_starts(task, data, key, restarts, spread, start)
    return best_posture(task, jax.vmap(lambda s: solve_posture_from(task, data, s, settings))(starts))


def solve_posture_batch(
    task: LiftingTask,
    data: PostureData,
    axes: PostureData,
    keys: jax.Array,
    *,
    restarts: int = 4,
    spread: float = 0.3,
    settings: SolverSettings = SolverSettings(),
    starts: jax.Array | None = None,
) -> tuple[PostureSolution, dict[str, jax.Array]]:
    """B posture problems, each from ``restarts`` starts: (PostureSolution (B,), metrics (B,)).

    The fields of ``data`` mapped by ``axes`` (a :class:`PostureData` of 0 or None per
    field) carry a leading axis of size B; ``keys`` is (B, 2), ``starts`` (B, n) or None
    (nominal postures). Equal to ``vmap`` of :func:`solve_postures` and the torque entries
    of :func:`posture_metrics`, but the B x restarts solves are one flat ``vmap``: each
    nesting level of ``vmap`` traces the solver's loops again, so nested batches of
    heights x humans x restarts compile much more slowly. The metrics come from the best
    restart's cost residual (:func:`residual_metrics`) where the cost weighs every agent's
    torques, else from a statics evaluation.
    """
    B = keys.shape[0]
    z0 = jax.vmap(
        lambda d, k, s: posture_starts(task, d, k, restarts, spread, s),
        in_axes=(axes, 0, None if starts is None else 0),
    )(data, keys, starts)  # (B, restarts, n)
    of = np.repeat(np.arange(B), restarts)
    flat = PostureData(
        *(f if ax is None or f is None else jax.tree_util.tree_map(lambda x: x[of], f) for f, ax in zip(data, axes))
    )
    R = blocked_vmap(lambda d, z: solve_posture_from(task, d, z, settings), settings.solve_block(), (axes, 0))(
        flat, z0.reshape(B * restarts, -1)
    )
    R = jax.tree_util.tree_map(lambda a: a.reshape((B, restarts) + a.shape[1:]), R)
    best = best_of(R, 1)
    block = settings.solve_block()
    if task.weighs_every_agent:
        metrics = blocked_vmap(lambda d, r: residual_metrics(task, r, d), block, (axes, 0))(data, best.residual)
    else:
        torques = lambda d, z: _torque_metrics(task, _agent_torques(task, task.statics(z, d)))  # noqa: E731
        metrics = blocked_vmap(torques, block, (axes, 0))(data, best.x)
    hand_gap = jnp.max(jnp.abs(best.constraint[:, task.hand_rows()]), axis=1, initial=0.0)
    return _solution(task, best, jnp.sum(R.converged, axis=1))._replace(hand_gap=hand_gap), metrics


def best_posture(task: LiftingTask, restarts: SolveResult, axis: int = 0) -> PostureSolution:
    """The best restart along ``axis`` of raw solver results (:func:`best_of`), cost scaled."""
    return _solution(task, best_of(restarts, axis), jnp.sum(restarts.converged, axis=axis))


def _solution(task: LiftingTask, best: SolveResult, restarts_converged: jax.Array) -> PostureSolution:
    return PostureSolution(
        z=best.x,
        cost=task.scale * best.cost,
        violation=best.violation,
        converged=best.converged,
        restarts_converged=restarts_converged,
    )


def posture_metrics(task: LiftingTask, z: jax.Array, data: PostureData) -> dict[str, jax.Array]:
    """Named scalar metrics of a solved posture: torque norms, L5-S1 torque, static residual."""
    res = task.statics(z, data)
    return {"static_residual": res.residual, **_torque_metrics(task, _agent_torques(task, res))}


def _agent_torques(task: LiftingTask, res: StaticsResult) -> dict[str, jax.Array]:
    return {name: res.torques(name) for name in task.agents}


def _torque_metrics(task: LiftingTask, tau: dict[str, jax.Array]) -> dict[str, jax.Array]:
    """Torque norms of the agents and the human's L5-S1 torque, from each agent's joint torques."""
    out = {}
    if "robot" in tau:
        out["robot_torque_norm"] = jnp.linalg.norm(tau["robot"])
    if "human" in tau:
        out["human_torque_norm"] = jnp.linalg.norm(tau["human"])
        out["l5s1_torque"] = tau["human"][task.scene.agent("human").topology.dof_index(L5S1_JOINT)]
    return out


def residual_metrics(task: LiftingTask, r: jax.Array, data: PostureData | None = None) -> dict[str, jax.Array]:
    """The torque entries of :func:`posture_metrics` from a solve's final cost residual ``r``
    (:attr:`SolveResult.residual`) instead of a second statics evaluation.

    The optimizer's statics skip the iterative refinement: in float64 the torques stay within
    about 3e-8 N m of the refined ones (tests/test_tasks.py, the coupled lift; 3e-9 relative
    on the profile's torque norms). A batched solve that reports its metrics this way
    compiles one statics evaluation fewer (the profile's solve: about 2 s of a 13 s compile
    on the CPU).
    """
    return _torque_metrics(task, task.residual_torques(r, data))
