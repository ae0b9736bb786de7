"""Trajectory planning: the robot's joint configurations s1, s2 at the two ends of the collaboration range.

Both ends are solved together as one posture problem of the project's solver
(:mod:`codesign_jax.tasks.lifting`): at each end load height the robot (and,
when given, the human) stands with its feet flat and its hands on the box
handles, and the weighted torque cost is minimized; extra constraints tie
the robot's soles to the same ground pose at both heights, because the feet
stay put during the collaboration (the simulation welds them to the floor),
and keep each robot hand's orientation the same at both heights, because the
grasp is rigid (the simulation welds the box to the hands: a grasp that turned
between the ends would twist the box against the arms along the path).

The human's own postures along the motion come from the human-only problem
(the human lifting the box alone, both hands gripping its handles) solved on a
grid of load heights (:func:`human_postures`).
"""

from __future__ import annotations

import dataclasses
import functools
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from ..errors import CodesignError
from ..kinematics import forward_kinematics
from ..model import Model
from ..optim.least_squares import SolverSettings, best_of, solve
from ..precision import precise_jit
from ..tasks.lifting import LiftingWeights, PostureData, lifting_task, nominal_posture
from ..tasks.posture import posture_to_q
from ..tasks.posture_solve import perturbed_starts, solve_postures
from ..tasks.symmetry import concatenate

SOLES = ("l_sole", "r_sole")


class CollabError(CodesignError):
    """Bad input of the collaboration simulation (range, gains, motions) or an unreachable plan."""


@dataclasses.dataclass(frozen=True)
class HeightRange:
    """Load heights (m, box centre above the floor) between which the robot follows the human."""

    low: float = 0.8
    high: float = 1.2

    def __post_init__(self) -> None:
        if not (np.isfinite(self.low) and np.isfinite(self.high) and 0 < self.low < self.high):
            raise CollabError(f"height range must satisfy 0 < low < high, got low={self.low}, high={self.high}")


class Plan(NamedTuple):
    """The robot's planned range ends (arrays; a leading axis when several humans are planned).

    Attributes:
        s: (2, D) robot joint positions at the low and high end (rad).
        q: (2, nq) robot configurations (feet on the same ground pose at both ends).
        sole_p: (3,) left sole position shared by both ends (m); sole_R: (3, 3) its rotation.
        heights: (2,) load heights of the two ends (m).
        hand_heights: (2,) mean robot hand height at the two ends (m).
        violation: max constraint residual of the joint problem; converged: bool.
    """

    s: jax.Array
    q: jax.Array
    sole_p: jax.Array
    sole_R: jax.Array
    heights: jax.Array
    hand_heights: jax.Array
    violation: jax.Array
    converged: jax.Array


def _two_end_problem(task, data_lo: PostureData, data_hi: PostureData):
    """Residual/constraint function of both ends with the robot's soles shared."""
    n = task.size
    robot = data_lo.robot
    soles = np.asarray([robot.topology.link_index(f) for f in SOLES])

    hands = np.asarray([robot.topology.link_index(h) for h in task.hands["robot"]])

    def sole_and_grasp(z, height):
        kin = forward_kinematics(robot, task.configurations(z, height)["robot"])
        # ground position and heading of each sole; the hands' orientation (the load is level and unrotated
        # at both ends, so this is the grasp relative to the load: the simulation welds it)
        return kin.p[soles, :2], kin.R[soles][:, :2, 0], kin.R[hands][:, :, :2]

    def fun(zz, data):
        lo, hi = data
        r1, c1 = task.residual_and_constraint(zz[:n], lo)
        r2, c2 = task.residual_and_constraint(zz[n:], hi)
        p1, h1, g1 = sole_and_grasp(zz[:n], lo.height)
        p2, h2, g2 = sole_and_grasp(zz[n:], hi.height)
        link = jnp.concatenate([(p1 - p2).reshape(-1), (h1 - h2).reshape(-1), (g1 - g2).reshape(-1)])
        return jnp.concatenate([r1, r2]), jnp.concatenate([c1, c2, link])

    return fun


@functools.partial(precise_jit, static_argnames=("task", "restarts", "settings"))
def _solve_two_ends(task, data_lo, data_hi, key, restarts: int, settings: SolverSettings):
    fun = _two_end_problem(task, data_lo, data_hi)
    z0 = jnp.concatenate([nominal_posture(task, data_lo), nominal_posture(task, data_hi)])
    lo, hi = np.concatenate([task.lower, task.lower]), np.concatenate([task.upper, task.upper])
    mirror = None if task.mirror is None else concatenate([task.mirror, task.mirror])  # each end on its own
    starts = perturbed_starts(z0, lo, hi, key, restarts, 0.3, mirror)
    res = jax.vmap(lambda s: solve(fun, None, s, lo, hi, (data_lo, data_hi), settings))(starts)
    return best_of(res)


def plan_endpoints(
    robot: Model,
    human: Model | None,
    load: Model,
    heights: HeightRange = HeightRange(),
    *,
    key: jax.Array | None = None,
    restarts: int = 2,
    settings: SolverSettings = SolverSettings(),
    check: bool = True,
) -> Plan:
    """Solve s1, s2 for one design (and one human, or the robot alone with ``human=None``).

    With a human, the cost is the paper's ``W1 ||tau_R||^2 + W2 ||tau_H||^2`` of
    the coupled scene and hands hold the handles with point contacts; the robot
    alone grips its handles (6D contacts, it carries the whole box in the plan).

    Raises:
        CollabError: ``check`` and the solver did not converge (the range is
            outside the robot's reach, or the problem is infeasible for this design).
    """
    if not isinstance(heights, HeightRange):
        raise CollabError(f"heights must be a HeightRange, got {heights!r}")
    key = jax.random.PRNGKey(0) if key is None else key
    task = _task(robot, human, load, 3 if human is not None else 6)
    dtype = robot.params.mass.dtype
    data_lo = PostureData(robot, human, load, jnp.asarray(heights.low, dtype))
    data_hi = PostureData(robot, human, load, jnp.asarray(heights.high, dtype))
    best = _solve_two_ends(task, data_lo, data_hi, key, restarts, settings)
    n = task.size
    q = jnp.stack(
        [
            task.configurations(best.x[:n], data_lo.height)["robot"],
            task.configurations(best.x[n:], data_hi.height)["robot"],
        ]
    )
    kin = jax.vmap(lambda qi: forward_kinematics(robot, qi))(q)
    ls = robot.topology.link_index(SOLES[0])
    hands = np.asarray([robot.topology.link_index(h) for h in task.hands["robot"]])
    plan = Plan(
        s=q[:, 7:],
        q=q,
        sole_p=kin.p[0, ls],
        sole_R=kin.R[0, ls],
        heights=jnp.stack([data_lo.height, data_hi.height]),
        hand_heights=jnp.mean(kin.p[:, hands, 2], axis=1),
        violation=best.violation,
        converged=best.converged,
    )
    if check and not bool(plan.converged):
        raise CollabError(
            f"no feasible robot posture for the collaboration range [{heights.low}, {heights.high}] m "
            f"(posture solver did not converge, constraint violation {float(plan.violation):.3g}): "
            "the range is outside the robot's reach"
        )
    return plan


_TASKS: dict = {}


def _signature(model: Model | None):
    if model is None:
        return None
    p = model.params
    return model.topology, np.asarray(p.lower).tobytes(), np.asarray(p.upper).tobytes(), str(p.mass.dtype)


def _task(robot, human, load, hand_dim: int, weights: LiftingWeights = LiftingWeights()):
    """One lifting task per structure (topologies, joint limits, dtype), so that its jitted solvers are reused
    across designs and humans of one structure (tasks hash by identity)."""
    key = (_signature(robot), _signature(human), _signature(load), hand_dim, weights)
    if key not in _TASKS:
        _TASKS[key] = lifting_task(robot, human, load, weights=weights, hand_dim=hand_dim)
    return _TASKS[key]


class HumanPostures(NamedTuple):
    """The human lifting the box alone on a grid of load heights.

    Attributes:
        heights: (G,) load heights (m, increasing); z: (G, n) posture vectors;
        converged: (G,) bool; quat0: (4,) the human's reference base orientation.
    """

    heights: jax.Array
    z: jax.Array
    converged: jax.Array
    quat0: jax.Array


def human_postures(
    human: Model,
    load: Model,
    heights,
    *,
    key: jax.Array | None = None,
    restarts: int = 4,
    settings: SolverSettings = SolverSettings(outer_iterations=10, inner_iterations=12),
) -> HumanPostures:
    """Human-only lifting postures (both hands gripping the human-side handles, 6D) at each load height.

    The human's torque cost alone is minimized (Appendix B of the paper).

    Raises:
        CollabError: heights not increasing, or a posture that did not converge.
    """
    hs = np.asarray(heights, dtype=float)
    if hs.ndim != 1 or hs.size < 2 or np.any(np.diff(hs) <= 0):
        raise CollabError(f"human posture heights must be >= 2 increasing values, got {hs}")
    task = _task(None, human, load, 6, LiftingWeights(robot=0.0, human=1.0, com=0.0))
    key = jax.random.PRNGKey(1) if key is None else key
    dtype = human.params.mass.dtype
    keys = jax.random.split(key, hs.size)
    sol = _solve_human(task, human, load, jnp.asarray(hs, dtype), keys, restarts, settings, None)
    for _ in range(2):  # continuation: a height that failed restarts from its nearest converged neighbour
        ok = np.asarray(sol.converged)
        if ok.all() or not ok.any():
            break
        good = np.flatnonzero(ok)
        nearest = good[np.argmin(np.abs(hs[:, None] - hs[good][None]), axis=1)]
        retry = _solve_human(task, human, load, jnp.asarray(hs, dtype), keys, restarts, settings, sol.z[nearest])
        take = jnp.asarray(~ok & np.asarray(retry.converged))
        sol = jax.tree_util.tree_map(
            lambda a, b, t=take: jnp.where(t.reshape((-1,) + (1,) * (a.ndim - 1)), b, a), sol, retry
        )
    if not bool(jnp.all(sol.converged)):
        bad = hs[~np.asarray(sol.converged)]
        raise CollabError(f"human-only lifting posture did not converge at load heights {bad.tolist()} m")
    return HumanPostures(jnp.asarray(hs, dtype), sol.z, sol.converged, jnp.asarray(task.quat0[0], dtype))


@functools.partial(precise_jit, static_argnames=("task", "restarts", "settings"))
def _solve_human(task, human, load, hs, keys, restarts, settings, starts):
    """All heights in one vmap; ``starts`` (G, n) warm starts or None for the nominal posture."""

    def one(h, k, z0):
        data = PostureData(None, human, load, h)
        return solve_postures(task, data, k, restarts=restarts, settings=settings, start=z0)

    return jax.vmap(one, in_axes=(0, 0, None if starts is None else 0))(hs, keys, starts)


def human_configuration(post: HumanPostures, load_height: jax.Array) -> jax.Array:
    """Human configuration (nq,) at a load height: postures linearly interpolated on the grid (clamped)."""
    z = jax.vmap(lambda col: jnp.interp(load_height, post.heights, col), in_axes=1)(post.z)
    return posture_to_q(z, post.quat0)
