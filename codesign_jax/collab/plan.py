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

Every (design, human) pair of a batch is solved in one flat ``vmap``
(:func:`plan_batch`). The human's own postures along the motion are in
:mod:`codesign_jax.collab.postures`.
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
from ..model import Model, index_model
from ..optim.least_squares import SolverSettings, best_of, solve
from ..precision import precise_jit
from ..tasks.lifting import LiftingWeights, PostureData, lifting_task, nominal_posture
from ..tasks.posture_solve import perturbed_starts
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
        level: bool: the hands' orientation is also held at the path's :data:`LEVEL_POINTS` (else the
            plan is the ends-only one: the level solve, started from it, did not converge).
    """

    s: jax.Array
    q: jax.Array
    sole_p: jax.Array
    sole_R: jax.Array
    heights: jax.Array
    hand_heights: jax.Array
    violation: jax.Array
    converged: jax.Array
    level: jax.Array


#: Points of the joint path ``s1 + psi (s2 - s1)`` (besides its ends) where the plan keeps the box from
#: tipping toward the human: the human-side handles of the box, carried rigidly by the robot's hands from
#: the low end, at the height of the robot's hands (their mean, relative to the soles; one row per hand
#: and point).
#: Without it the path tipped the box: mid-path the original design's hands turned by 7-9 degrees and the
#: human's handles sat up to 3.2 cm below the robot's hands (design C: 1.0 cm), so the human's arms
#: (500 N/m) took up to 65 % more of the box than their half. Holding the hands' whole orientation at
#: the midpoint instead (12 rows) converged from some restarts only.
LEVEL_POINTS = (0.25, 0.5, 0.75)
#: Largest constraint residual (m, or unitless rotation entries) at which a level plan is accepted.
LEVEL_TOLERANCE = 2e-3
HANDLES = ("handle_robot_left", "handle_robot_right", "handle_human_left", "handle_human_right")


def _two_end_problem(task, level_points=LEVEL_POINTS):
    """Residual/constraint function of both ends with the robot's soles shared (data: both ends' PostureData)."""
    n = task.size
    topo = task.scene.agent("robot").topology
    soles = np.asarray([topo.link_index(f) for f in SOLES])
    hands = np.asarray([topo.link_index(h) for h in task.hands["robot"]])
    q_base = np.array([0.0, 0, 0, 1, 0, 0, 0])

    def hands_on_sole(robot, s):
        """The hands' rotations (2, 3, 3) and positions (2, 3) in the left sole's frame at joints ``s``."""
        kin = forward_kinematics(robot, jnp.concatenate([jnp.asarray(q_base, s.dtype), s]))
        Rs, ps = kin.R[soles[0]], kin.p[soles[0]]
        return jnp.einsum("ji,kjl->kil", Rs, kin.R[hands]), (kin.p[hands] - ps) @ Rs

    def tip(robot, load, R_sole, s0, s):
        """Height (2,) (m, along the sole's normal) of the box's human-side handles above the robot's hands at
        joints ``s``, the box carried rigidly by each hand from its pose at ``s0`` (per hand, mean over the
        handles; each hand on its own, so that the two hands cannot trade a tip for a roll of the box);
        ``R_sole``: the left sole's world rotation (the box starts level with the world axes)."""
        lk = forward_kinematics(load, jnp.asarray(q_base, s.dtype))
        off = lk.p[np.asarray([load.topology.link_index(h) for h in HANDLES])] @ R_sole  # in the sole's frame
        R0, p0 = hands_on_sole(robot, s0)
        R, p = hands_on_sole(robot, s)
        box0 = jnp.mean(p0, 0) - jnp.mean(off[:2], 0)
        rel = jnp.einsum("kij,klj->kil", R, R0)  # R_k R0_k^T
        handles = p[:, None] + jnp.einsum("kij,kmj->kmi", rel, box0 + off[None, 2:] - p0[:, None])
        return jnp.mean(handles[..., 2], 1) - jnp.mean(p[:, 2])

    def sole_and_grasp(robot, z, height):
        kin = forward_kinematics(robot, task.configurations(z, height)["robot"])
        # ground position and heading of each sole; the hands' orientation (the load is level and unrotated
        # at both ends, so this is the grasp relative to the load: the simulation welds it)
        return kin.p[soles, :2], kin.R[soles][:, :2, 0], kin.R[hands][:, :, :2]

    def fun(zz, data):
        # both ends as one vmap of the task (the data differ in height only): one trace of the statics, and
        # one batched LAPACK call per step instead of two concurrent ones (two concurrent batched triangular
        # solves of jaxlib's CPU LAPACK, each waiting on the other's share of the small host thread pool,
        # deadlocked the plan on the 2-core CPU)
        lo, hi = data
        z2 = zz.reshape(2, n)
        h2 = jnp.stack([lo.height, hi.height])
        r, c = jax.vmap(lambda z, h: task.residual_and_constraint(z, lo._replace(height=h)))(z2, h2)
        p, hd, g = jax.vmap(lambda z, h: sole_and_grasp(lo.robot, z, h))(z2, h2)
        link = [(p[0] - p[1]).reshape(-1), (hd[0] - hd[1]).reshape(-1), (g[0] - g[1]).reshape(-1)]
        if level_points:
            qs = jax.vmap(lambda z, h: task.configurations(z, h)["robot"][7:])(z2, h2)
            psi = jnp.asarray(level_points, zz.dtype)[:, None]
            R_sole = forward_kinematics(lo.robot, task.configurations(z2[0], lo.height)["robot"]).R[soles[0]]
            along = qs[0] + psi * (qs[1] - qs[0])
            link.append(jax.vmap(lambda s_: tip(lo.robot, lo.load, R_sole, qs[0], s_))(along).reshape(-1))
        return r.reshape(-1), jnp.concatenate([c.reshape(-1), *link])

    return fun


@functools.partial(precise_jit, static_argnames=("task", "restarts", "settings", "level_points"))
def _solve_two_ends(
    task, robots, humans, load, heights, didx, hidx, keys, restarts: int, settings: SolverSettings, level_points
):
    """Best two-end solve of each (design didx[i], human hidx[i]) pair: one flat vmap of pairs x restarts of the
    ends-only problem, then, from each pair's best, the problem with the box also held level at
    ``level_points`` (a continuation: started cold, the level problem converged from some restarts' keys only)."""
    fun = _two_end_problem(task, ())
    n = task.size
    lo, hi = np.concatenate([task.lower, task.lower]), np.concatenate([task.upper, task.upper])
    mirror = None if task.mirror is None else concatenate([task.mirror, task.mirror])  # each end on its own
    take = lambda m, i: None if m is None else index_model(m, i)  # noqa: E731

    def ends(d, h):
        robot, human = take(robots, d), take(humans, h)
        return PostureData(robot, human, load, heights[0]), PostureData(robot, human, load, heights[1])

    def starts(d, h, k):
        a, b = ends(d, h)
        z0 = jnp.concatenate([nominal_posture(task, a), nominal_posture(task, b)])
        return perturbed_starts(z0, lo, hi, k, restarts, 0.3, mirror)

    P = didx.shape[0]
    z0 = jax.vmap(starts)(didx, hidx, keys).reshape(P * restarts, 2 * n)
    rd, rh = jnp.repeat(didx, restarts), jnp.repeat(hidx, restarts)
    res = jax.vmap(lambda d, h, s: solve(fun, None, s, lo, hi, ends(d, h), settings))(rd, rh, z0)
    best = best_of(jax.tree_util.tree_map(lambda a: a.reshape((P, restarts) + a.shape[1:]), res), 1)
    x, violation, converged = best.x, best.violation, best.converged
    level = jnp.zeros(P, bool)
    if level_points:
        # from the ends-only plan and from the same restarts' starts: the best that converges
        level_fun = _two_end_problem(task, level_points)
        z1 = jnp.concatenate([best.x[:, None], z0.reshape(P, restarts, 2 * n)], 1).reshape(P * (restarts + 1), -1)
        rd1, rh1 = jnp.repeat(didx, restarts + 1), jnp.repeat(hidx, restarts + 1)
        more = dataclasses.replace(settings, outer_iterations=2 * settings.outer_iterations)
        lev = jax.vmap(lambda d, h, s: solve(level_fun, None, s, lo, hi, ends(d, h), more))(rd1, rh1, z1)
        lev = best_of(jax.tree_util.tree_map(lambda a: a.reshape((P, restarts + 1) + a.shape[1:]), lev), 1)
        # accepted within LEVEL_TOLERANCE: the added rows make the feasible set thin, and the solver's own
        # tolerance (1e-5) was not reached in 24 multiplier updates where 0.3-1 mm was (original design)
        lev = lev._replace(converged=lev.converged | (lev.violation <= LEVEL_TOLERANCE))
        keep = lev.converged | ~best.converged
        x = jnp.where(keep[:, None], lev.x, x)
        violation, converged = jnp.where(keep, lev.violation, violation), jnp.where(keep, lev.converged, converged)
        level = keep & lev.converged

    def plan_of(d, h, x, violation, converged, level):
        a, b = ends(d, h)
        q = jnp.stack([task.configurations(x[:n], a.height)["robot"], task.configurations(x[n:], b.height)["robot"]])
        kin = jax.vmap(lambda qi: forward_kinematics(a.robot, qi))(q)
        ls = a.robot.topology.link_index(SOLES[0])
        hands = np.asarray([a.robot.topology.link_index(f) for f in task.hands["robot"]])
        hand_z = jnp.mean(kin.p[:, hands, 2], 1)
        return Plan(q[:, 7:], q, kin.p[0, ls], kin.R[0, ls], heights, hand_z, violation, converged, level)

    return jax.vmap(plan_of)(didx, hidx, x, violation, converged, level)


def plan_batch(
    robots: Model,
    humans: Model | None,
    load: Model,
    heights: HeightRange = HeightRange(),
    *,
    pairs: tuple[np.ndarray, np.ndarray] | None = None,
    key: jax.Array | None = None,
    restarts: int = 2,
    settings: SolverSettings = SolverSettings(),
    check: bool = True,
    level_points: tuple[float, ...] = LEVEL_POINTS,
) -> Plan:
    """Plans of (design, human) pairs in one batched solve: Plan with a leading (P,) axis.

    Args:
        robots: stacked designs (R,) of one topology; humans: stacked humans (H,), or None to
            plan the robot alone (then ``pairs`` indexes designs only).
        pairs: (design indices (P,), human indices (P,)); default every design x human
            (design-major).
        level_points: path points where the hands' orientation is held at the ends' (:data:`LEVEL_POINTS`).

    Raises:
        CollabError: ``check`` and a pair did not converge (named by its indices).
    """
    if not isinstance(heights, HeightRange):
        raise CollabError(f"heights must be a HeightRange, got {heights!r}")
    R = robots.batch_shape[0]
    H = 1 if humans is None else humans.batch_shape[0]
    if pairs is None:
        d, h = np.meshgrid(np.arange(R), np.arange(H), indexing="ij")
        pairs = (d.ravel(), h.ravel())
    didx, hidx = (np.asarray(p, np.int32) for p in pairs)
    key = jax.random.PRNGKey(0) if key is None else key
    task = _task(robots, humans, load, 3 if humans is not None else 6)
    dtype = robots.params.mass.dtype
    keys = jax.vmap(lambda i: jax.random.fold_in(key, i))(jnp.arange(didx.size))
    hs = jnp.asarray([heights.low, heights.high], dtype)
    plan = _solve_two_ends(
        task, robots, humans, load, hs, jnp.asarray(didx), jnp.asarray(hidx), keys, restarts, settings,
        tuple(float(v) for v in level_points),
    )  # fmt: skip
    if check and not bool(jnp.all(plan.converged)):
        bad = [(int(a), int(b)) for a, b, c in zip(didx, hidx, np.asarray(plan.converged)) if not c]
        raise CollabError(
            f"no feasible robot posture for the collaboration range [{heights.low}, {heights.high}] m "
            f"for (design, human) {bad} (posture solver did not converge, constraint violation "
            f"{float(jnp.max(plan.violation)):.3g}): the range is outside the robot's reach"
        )
    return plan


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
    One pair of :func:`plan_batch`.

    Raises:
        CollabError: ``check`` and the solver did not converge (the range is outside the robot's reach,
            or the problem is infeasible for this design).
    """
    one = lambda m: None if m is None else jax.tree_util.tree_map(lambda x: x[None], m)  # noqa: E731
    plan = plan_batch(one(robot), one(human), load, heights, key=key, restarts=restarts, settings=settings, check=check)
    return jax.tree_util.tree_map(lambda x: x[0], plan)


_TASKS: dict = {}


def model_signature(model: Model | None):
    """What a compiled posture task depends on (hashable): topology, joint limits of the first member, dtype."""
    if model is None:
        return None
    p = model.params
    D = model.topology.num_dofs
    first = lambda a: np.asarray(a).reshape(-1, D)[0].tobytes() if D else b""  # noqa: E731
    return model.topology, first(p.lower), first(p.upper), str(p.mass.dtype)


def _task(robot, human, load, hand_dim: int, weights: LiftingWeights = LiftingWeights()):
    """One lifting task per structure (topologies, joint limits, dtype), so that its jitted solvers are reused
    across designs and humans of one structure (tasks hash by identity)."""
    key = (model_signature(robot), model_signature(human), model_signature(load), hand_dim, weights)
    if key not in _TASKS:
        _TASKS[key] = lifting_task(robot, human, load, weights=weights, hand_dim=hand_dim)
    return _TASKS[key]
