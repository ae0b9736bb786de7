"""Gradient design refinement: the joint design + postures problem, seeded and re-scored through :func:`score`."""

from __future__ import annotations

import time
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from ..optim.least_squares import SolverSettings
from ..tasks.hardware import solve_joint
from .core import Problem, Scores, score


class JointResult(NamedTuple):
    """Outcome of :func:`optimize_hardware`.

    Attributes:
        scores: the optimized design's :class:`Scores` (batch of 1), scored like any other design.
        joint_converged, joint_violation: the joint solve's convergence and constraint violation.
        seconds: wall time of the whole refinement (s).
    """

    scores: Scores
    joint_converged: bool
    joint_violation: float
    seconds: float

    @property
    def design(self) -> np.ndarray:
        return np.asarray(self.scores.design[0])


def optimize_hardware(
    problem: Problem,
    initial_design=None,
    *,
    starts=None,
    joint_settings: SolverSettings = SolverSettings(outer_iterations=15, inner_iterations=20),
) -> JointResult:
    """Joint optimization of the design and the postures at every height (first human, first load mass).

    The postures are seeded by :func:`score` at ``initial_design`` (default: the space's
    default, the original robot), from ``starts`` (H, N, L, n_z) or the nominal postures;
    where a height is out of reach the best-effort posture still seeds the joint problem,
    whose design variables can then grow the robot until it reaches. The final design is
    re-scored by :func:`score` for every human and load mass, from the joint solution's
    postures, so the reported numbers are those any other design gets.
    """
    t0 = time.perf_counter()
    space = problem.space
    pi0 = np.asarray(space.default if initial_design is None else space.validate(initial_design), float)
    seed = score(problem, pi0[None], starts=None if starts is None else np.asarray(starts)[None], salts=[1])
    x0 = np.concatenate([pi0, seed.z[0, :, 0, 0].reshape(-1)])
    human = jax.tree_util.tree_map(lambda x: x[0], problem.humans)
    load = jax.tree_util.tree_map(lambda x: x[0], problem.loads)
    res, (pi, zs) = solve_joint(problem.task, jnp.asarray(x0, problem.dtype), human, load, joint_settings)
    H, N, L = problem.shape
    own = np.broadcast_to(np.asarray(zs)[:, None, None], (H, N, L, zs.shape[-1]))
    out = score(problem, np.asarray(pi)[None], starts=own[None], salts=[2])
    return JointResult(
        scores=out,
        joint_converged=bool(res.converged),
        joint_violation=float(res.violation),
        seconds=time.perf_counter() - t0,
    )


__all__ = ["JointResult", "optimize_hardware"]
