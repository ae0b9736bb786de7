"""The paper's hardware problem: link-length multipliers and lifting postures optimized together.

Cost over the load heights ``h_i`` (DESIGN.md §4)::

    sum_i [ W1 ||tau_R(h_i)||^2 + W2 ||tau_H(h_i)||^2 ] + W3 (1 / z_CoM0)^2

with ``z_CoM0`` the robot CoM height above its soles at the zero joint
configuration. Two ways to get a design:

* :func:`optimize_hardware` — one joint constrained least-squares problem over
  ``x = [pi, z_1, ..., z_H]`` (design and every height's posture). The gradient
  w.r.t. the design flows directly through the joint problem (autodiff of the
  statics and kinematics w.r.t. ``pi`` via :meth:`DesignSpace.apply`), so no
  implicit differentiation is needed;
* :func:`evaluate_design` — the postures solved height by height for a fixed
  design (what a genetic search evaluates per candidate, and how a given
  design such as the paper's design C is scored).

An ergonomic requirement can join the formulation: ``l5s1_limits`` bounds the
human's |L5-S1 torque| at each height (e.g. "no worse than today's robot"),
as the lifting task's exact penalty (:mod:`codesign_jax.tasks.lifting`).
"""

from __future__ import annotations

import dataclasses
import functools
import time
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from ..design import DesignSpace
from ..errors import CodesignError
from ..kinematics import center_of_mass, forward_kinematics
from ..model import Model
from ..optim.least_squares import SolverSettings, best_of, solve
from .lifting import (
    LiftingTask,
    LiftingWeights,
    PostureData,
    lifting_task,
    nominal_posture,
    solve_posture_batch,
)


def com_height_zero(model: Model, sole: str = "l_sole") -> jax.Array:
    """Robot CoM height above its sole at the zero joint configuration (m)."""
    kin = forward_kinematics(model, model.neutral())
    return center_of_mass(model, kin)[2] - kin.p[model.topology.link_index(sole), 2]


def standing_height(model: Model, sole: str = "l_sole") -> jax.Array:
    """Height of the highest visual point above the sole at the zero configuration (m)."""
    kin = forward_kinematics(model, model.neutral())
    p = model.params
    centre = kin.p + jnp.einsum("lij,lj->li", kin.R, p.visual_pos)
    Rv = jnp.einsum("lij,ljk->lik", kin.R, p.visual_rot)
    s = p.visual_size
    shapes = np.asarray(model.topology.visual_shapes)
    half = jnp.where(
        jnp.asarray(shapes == "box")[:, None],
        s / 2,
        jnp.where(
            jnp.asarray(shapes == "cylinder")[:, None],
            jnp.stack([s[:, 0], s[:, 0], s[:, 1] / 2], -1),
            jnp.where(jnp.asarray(shapes == "sphere")[:, None], jnp.repeat(s[:, :1], 3, -1), 0.0),
        ),
    )
    top = centre[:, 2] + jnp.sum(jnp.abs(Rv[:, 2, :]) * half, -1)
    top = jnp.where(jnp.asarray(shapes != "none"), top, -jnp.inf)
    return jnp.max(top) - kin.p[model.topology.link_index(sole), 2]


@dataclasses.dataclass(frozen=True, eq=False)
class HardwareTask:
    """Static structure of the joint design + postures problem (identity-hashed)."""

    space: DesignSpace
    posture: LiftingTask
    heights: tuple[float, ...]
    #: Bound on the human's |L5-S1 torque| (N m) per height, +inf where free; None: no requirement.
    l5s1_limits: tuple[float, ...] | None = None

    def height_inputs(self, dtype):
        """(heights (H,), limits (H,) or None): the traced per-height inputs of :class:`PostureData`."""
        hs = jnp.asarray(self.heights, dtype)
        return hs, None if self.l5s1_limits is None else jnp.asarray(self.l5s1_limits, dtype)

    @property
    def size(self) -> int:
        return self.space.size + len(self.heights) * self.posture.size

    def split(self, x: jax.Array):
        n = self.space.size
        return x[:n], x[n:].reshape(len(self.heights), self.posture.size)

    def robot(self, pi: jax.Array) -> Model:
        return Model(self.space.model.topology, self.space.apply(pi))

    def nominal_postures(self, pi: jax.Array, human: Model, load: Model) -> jax.Array:
        """(H, n_z) upright starting postures of design ``pi`` at every height (no solve; traced)."""
        robot = self.robot(pi)
        hs = jnp.asarray(self.heights, pi.dtype)
        return jax.vmap(lambda h: nominal_posture(self.posture, PostureData(robot, human, load, h)))(hs)

    def residual_and_constraint(self, x: jax.Array, data: tuple[Model, Model]):
        """Scaled residual and constraints of the joint problem; ``data = (human, load)``."""
        human, load = data
        pi, zs = self.split(x)
        robot = self.robot(pi)
        w = self.posture.weights
        hs, limits = self.height_inputs(x.dtype)
        r, c = jax.vmap(
            lambda z, h, lim: self.posture.residual_and_constraint(z, PostureData(robot, human, load, h, lim))
        )(zs, hs, limits)
        com = jnp.sqrt(w.com / w.scale) / com_height_zero(robot)
        return jnp.concatenate([r.reshape(-1), com[None]]), c.reshape(-1)

    def residual_jacobian(self, x: jax.Array, data: tuple[Model, Model]):
        """(r, c, J_r, J_c) of :meth:`residual_and_constraint`, exploiting its block structure.

        Height ``i``'s residuals depend only on the design and ``z_i``, so each height is
        differentiated w.r.t. ``(pi, z_i)`` alone (``n + P`` tangents instead of
        ``n + H P``) and the blocks are placed into the dense Jacobian.
        """
        human, load = data
        n, P, H = self.space.size, self.posture.size, len(self.heights)
        pi, zs = self.split(x)
        topo = self.space.model.topology
        hs, limits = self.height_inputs(x.dtype)

        def per_height(z, h, lim):
            # Columns [pi, z]: the robot's kinematics sees the design and its own posture,
            # the human's only its posture (LiftingTask.residual_jacobian).
            build = lambda p: Model(topo, self.space.apply(p))  # noqa: E731
            return self.posture.residual_jacobian(z, PostureData(None, human, load, h, lim), design=(pi, build))

        r, c, Jr, Jc = jax.vmap(per_height)(zs, hs, limits)  # (H, m), (H, m, n + P)

        def place(J):
            m = J.shape[1]
            out = jnp.zeros((H, m, n + H * P), x.dtype).at[:, :, :n].set(J[:, :, :n])
            for i in range(H):
                out = out.at[i, :, n + i * P : n + (i + 1) * P].set(J[i, :, n:])
            return out.reshape(H * m, n + H * P)

        w = self.posture.weights
        com_fn = lambda p: jnp.sqrt(w.com / w.scale) / com_height_zero(self.robot(p))  # noqa: E731
        com, com_grad = jax.value_and_grad(com_fn)(pi)
        J_com = jnp.concatenate([com_grad, jnp.zeros(H * P, x.dtype)])[None]
        r_all = jnp.concatenate([r.reshape(-1), com[None]])
        return r_all, c.reshape(-1), jnp.concatenate([place(Jr), J_com], 0), place(Jc)

    def bounds(self) -> tuple[np.ndarray, np.ndarray]:
        lo = np.concatenate([self.space.lower] + [self.posture.lower] * len(self.heights))
        hi = np.concatenate([self.space.upper] + [self.posture.upper] * len(self.heights))
        return lo, hi


#: Default weight of the L5-S1 requirement's penalty, relative to W2: all but exact.
L5S1_WEIGHT_FACTOR = 1e4


def hardware_task(
    space: DesignSpace,
    human: Model,
    load: Model,
    heights,
    weights: LiftingWeights = LiftingWeights(),
    *,
    l5s1_limits=None,
    l5s1_weight: float | None = None,
) -> HardwareTask:
    """The joint problem of ``space`` (the robot's design space) with a human, a load and heights.

    ``l5s1_limits``: (H,) bounds on the human's |L5-S1 torque| (N m) per height (+inf: none),
    enforced by a penalty of weight ``l5s1_weight`` (default ``L5S1_WEIGHT_FACTOR * W2``).
    """
    heights = tuple(float(h) for h in np.atleast_1d(heights))
    if not heights or any(not np.isfinite(h) or h <= 0 for h in heights):
        raise CodesignError(f"load heights must be positive numbers, got {heights}")
    if l5s1_limits is None:
        return HardwareTask(space, lifting_task(space.model, human, load, weights=weights), heights)
    limits = tuple(float(v) for v in np.atleast_1d(l5s1_limits))
    if len(limits) != len(heights):
        raise CodesignError(f"l5s1_limits: one bound per load height ({len(heights)}), got {len(limits)}")
    if any(np.isnan(v) or v < 0 for v in limits):
        raise CodesignError(f"l5s1_limits must be >= 0 (N m; inf for none), got {limits}")
    wl = L5S1_WEIGHT_FACTOR * max(weights.human, 1.0) if l5s1_weight is None else float(l5s1_weight)
    posture = lifting_task(space.model, human, load, weights=weights, l5s1_weight=wl)
    return HardwareTask(space, posture, heights, limits)


class DesignEvaluation(NamedTuple):
    """A fixed design scored under the lifting formulation (numpy, one entry per height).

    Attributes:
        design: (n,) design vector.
        cost: total cost (inf when a height is infeasible).
        height_cost: (H,) ``W1 ||tau_R||^2 + W2 ||tau_H||^2`` per height.
        converged: (H,) posture found with the constraints met.
        violation: (H,) constraint violation.
        l5s1: (H,) human L5-S1 torque (N m), NaN where infeasible.
        robot_torque_norm, human_torque_norm: (H,) N m.
        z_com0: robot CoM height at zero configuration (m).
        robot_height: standing height (m); robot_mass: kg.
        postures: (H, n_z) solved postures.
    """

    design: np.ndarray
    cost: float
    height_cost: np.ndarray
    converged: np.ndarray
    violation: np.ndarray
    l5s1: np.ndarray
    robot_torque_norm: np.ndarray
    human_torque_norm: np.ndarray
    z_com0: float
    robot_height: float
    robot_mass: float
    postures: np.ndarray


def _solve_heights(task: HardwareTask, pi, human, load, keys, restarts, settings, starts=None):
    """Every height's posture from ``restarts`` starts: (PostureSolution (H,), metrics (H,))."""
    hs, limits = task.height_inputs(pi.dtype)
    data = PostureData(task.robot(pi), human, load, hs, limits)
    axes = PostureData(None, None, None, 0, None if limits is None else 0)
    return solve_posture_batch(task.posture, data, axes, keys, restarts=restarts, settings=settings, starts=starts)


def design_fitness(
    task: HardwareTask,
    pi,
    human,
    load,
    key,
    *,
    restarts=2,
    settings=SolverSettings(),
    starts=None,
    infeasible_penalty=1e6,
):
    """Traced fitness of a design: total cost, with ``infeasible_penalty`` x (1 + violation)
    added per unconverged height so that a genetic search ranks infeasible designs last.

    Returns (fitness, PostureSolution per height, metrics per height).
    """
    keys = jax.random.split(key, len(task.heights))
    sol, metrics = _solve_heights(task, pi, human, load, keys, restarts, settings, starts)
    w = task.posture.weights
    com = w.com / com_height_zero(task.robot(pi)) ** 2
    penalty = jnp.where(sol.converged, 0.0, infeasible_penalty * (1.0 + sol.violation))
    return jnp.sum(sol.cost + penalty) + com, sol, metrics


#: One compiled program per (task, restarts, settings) serves every design and every start
#: set: scoring several designs, and optimize_hardware's seeding and re-scoring, compile once.
_fitness = jax.jit(design_fitness, static_argnames=("task", "restarts", "settings", "infeasible_penalty"))


def evaluate_design(
    task: HardwareTask, pi, human: Model, load: Model, *, restarts=4, settings=SolverSettings(), seed=0
) -> DesignEvaluation:
    """Score a fixed design: postures solved per height, cost, L5-S1, feasibility."""
    pi = jnp.asarray(task.space.validate(pi, check_bounds=False), human.params.mass.dtype)
    starts = jax.jit(task.nominal_postures)(pi, human, load)
    _, sol, metrics = _fitness(
        task, pi, human, load, jax.random.PRNGKey(seed), restarts=restarts, settings=settings, starts=starts
    )
    return _evaluation(task, pi, sol, metrics)


@functools.partial(jax.jit, static_argnums=0)
def _design_summary(task: HardwareTask, pi: jax.Array):
    """(z_CoM0 (m), standing height (m), mass (kg)) of design ``pi``: one compiled program
    instead of some two hundred eagerly dispatched (and compiled) small operations."""
    robot = task.robot(pi)
    return com_height_zero(robot), standing_height(robot), jnp.sum(robot.params.mass)


def _evaluation(task, pi, sol, metrics) -> DesignEvaluation:
    conv = np.asarray(sol.converged)
    w = task.posture.weights
    zc, height, mass = (float(v) for v in _design_summary(task, pi))
    hc = np.asarray(sol.cost)
    total = float(np.sum(hc) + w.com / zc**2) if conv.all() else float("inf")
    return DesignEvaluation(
        design=np.asarray(pi),
        cost=total,
        height_cost=hc,
        converged=conv,
        violation=np.asarray(sol.violation),
        l5s1=np.where(conv, np.asarray(metrics["l5s1_torque"]), np.nan),
        robot_torque_norm=np.asarray(metrics["robot_torque_norm"]),
        human_torque_norm=np.asarray(metrics["human_torque_norm"]),
        z_com0=zc,
        robot_height=height,
        robot_mass=mass,
        postures=np.asarray(sol.z),
    )


class HardwareResult(NamedTuple):
    """Outcome of :func:`optimize_hardware`."""

    evaluation: DesignEvaluation
    joint_converged: bool
    joint_violation: float
    seconds: float


def optimize_hardware(
    task: HardwareTask,
    human: Model,
    load: Model,
    *,
    initial_design=None,
    restarts: int = 4,
    posture_settings: SolverSettings = SolverSettings(),
    joint_settings: SolverSettings = SolverSettings(outer_iterations=15, inner_iterations=20),
    seed: int = 0,
) -> HardwareResult:
    """Joint optimization of the design and the postures at every height.

    Postures are first solved height by height at ``initial_design`` (default:
    the space's default, the original robot); where a height is out of reach the
    best-effort posture still seeds the joint problem, whose design variables
    can then grow the robot until it reaches. The final design is re-scored
    with :func:`evaluate_design`'s per-height solve (``restarts`` around the joint
    solution, the first start being that solution itself), so the reported numbers
    use the same formulation as any other design.
    """
    t0 = time.perf_counter()
    space = task.space
    pi0 = jnp.asarray(
        space.default if initial_design is None else space.validate(initial_design), human.params.mass.dtype
    )
    key = jax.random.PRNGKey(seed)
    k1, k2, k3 = jax.random.split(key, 3)

    # One compiled per-height solve serves the seeding (from the nominal postures) and the
    # re-scoring (from the joint solution), and evaluate_design's scoring of other designs.
    def fit(p, k, s):
        return _fitness(task, p, human, load, k, restarts=restarts, settings=posture_settings, starts=s)

    _, sol0, _ = fit(pi0, k1, jax.jit(task.nominal_postures)(pi0, human, load))
    x0 = jnp.concatenate([pi0, sol0.z.reshape(-1)])
    lo, hi = task.bounds()

    @jax.jit
    def joint(x):
        res = solve(
            task.residual_and_constraint,
            None,
            x,
            lo,
            hi,
            (human, load),
            joint_settings,
            jacobian=task.residual_jacobian,
        )
        return res, task.split(res.x)

    res, (pi, zs) = joint(x0)
    _, sol, metrics = fit(pi, k3, zs)
    return HardwareResult(
        evaluation=_evaluation(task, pi, sol, metrics),
        joint_converged=bool(res.converged),
        joint_violation=float(res.violation),
        seconds=time.perf_counter() - t0,
    )


__all__ = [
    "DesignEvaluation",
    "HardwareResult",
    "HardwareTask",
    "best_of",
    "com_height_zero",
    "design_fitness",
    "evaluate_design",
    "hardware_task",
    "optimize_hardware",
    "standing_height",
]
