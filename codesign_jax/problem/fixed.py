"""Scoring a fixed robot model (e.g. a published URDF) at a problem's humans, loads and heights.

The design space builds every robot it scores from a design vector; a robot given as a
model (another geometry, other masses) is scored here through the same traced core
(:func:`.core.score_traced` with ``robots``), so its numbers compare directly with any
design's.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np

from ..errors import ConfigError
from ..model import Model
from ..precision import precise_jit
from .core import Problem, Scores, design_keys, score_traced, warm_starts
from .programs import PROGRAMS


def as_space_model(problem: Problem, model: Model) -> Model:
    """``model`` (e.g. a URDF robot reduced to the space's joints) on the space's topology,
    its own parameters (geometry, masses) kept; a clear error where the structure differs."""
    ref = problem.space.model.topology
    topo = model.topology
    for what in ("link_names", "joint_names", "parents", "joint_types", "visual_shapes"):
        if getattr(topo, what) != getattr(ref, what):
            raise ConfigError(f"robot model '{topo.name}': its {what} differ from the design space's robot")
    if not np.allclose(np.asarray(topo.joint_axes), np.asarray(ref.joint_axes), atol=1e-9):
        raise ConfigError(f"robot model '{topo.name}': its joint axes differ from the design space's robot")
    params = jax.tree_util.tree_map(lambda v: jnp.asarray(v, problem.dtype), model.params)
    return Model(ref, params)


def score_model(problem: Problem, model: Model, starts=None, salt: int = 0, *, restarts=None) -> Scores:
    """Score a fixed robot model (not a design vector of the space: e.g. a published URDF) at
    the problem's humans, loads and heights, exactly like :func:`score` scores a design.

    Args:
        model: a robot with the space's links and joints (:func:`as_space_model`).
        starts: warm-start postures (H, N, L, n_z); None: the problem's :func:`warm_starts`.
        salt: nonzero: other random restarts.

    Returns:
        :class:`Scores` of one row; its ``design`` is the space's multipliers nearest the
        model (:meth:`DesignSpace.multipliers_between`), which also key its restarts.
    """
    robot = as_space_model(problem, model)
    pi = np.array(problem.space.default, float)
    m = problem.space.multipliers_between(robot)
    pi[: m.shape[0]] = m  # the length multipliers lead the design vector
    pi = pi[None]
    st = warm_starts(problem) if starts is None else np.asarray(starts, float)
    restarts = problem.restarts if restarts is None else max(int(restarts), 1)

    def build():
        def run(robot, designs, salts, starts):
            keys = design_keys(problem, designs, salts)
            robots = jax.tree_util.tree_map(lambda v: v[None], robot)
            return score_traced(problem, designs, keys, starts, restarts, robots=robots)

        return precise_jit(run)

    res = PROGRAMS.get(problem, ("model", restarts), build)(
        robot, jnp.asarray(pi, problem.dtype), jnp.asarray([salt], jnp.int32), jnp.asarray(st[None], problem.dtype)
    )
    out = Scores(*(np.asarray(v) for v in res))
    assert out.cost.shape == (1, *problem.shape) and out.z_com0.shape == (1,), (out.cost.shape, out.z_com0.shape)
    return out


__all__ = ["as_space_model", "score_model"]
