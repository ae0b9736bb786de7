"""The paper's hardware problem: link-length multipliers and lifting postures optimized together.

Cost over the load heights ``h_i`` (DESIGN.md §4)::

    sum_i [ W1 ||tau_R(h_i)||^2 + W2 ||tau_H(h_i)||^2 ] + W3 (1 / z_CoM0)^2

with ``z_CoM0`` the robot CoM height above its soles at the zero joint
configuration. :func:`solve_joint` solves one joint constrained least-squares
problem over ``x = [pi, z_1, ..., z_H]`` (design and every height's posture). The
gradient w.r.t. the design flows directly through the joint problem (autodiff of the
statics and kinematics w.r.t. ``pi`` via :meth:`DesignSpace.apply`), so no implicit
differentiation is needed. Fixed designs are scored, and the joint solve is seeded and
re-scored, by :mod:`codesign_jax.problem`.

An ergonomic requirement can join the formulation: ``l5s1_limits`` bounds the
human's |L5-S1 torque| at each height (e.g. "no worse than today's robot"),
as the lifting task's exact penalty (:mod:`codesign_jax.tasks.lifting`).
"""

from __future__ import annotations

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np

from ..design import DesignSpace
from ..errors import CodesignError
from ..model import Model
from ..optim.least_squares import SolverSettings, solve
from ..precision import precise_jit
from ..robot_metrics import com_height_zero, standing_height
from .lifting import LiftingTask, LiftingWeights, PostureData, lifting_task, nominal_posture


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
        com = jnp.sqrt(w.com / self.posture.scale) / com_height_zero(robot)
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
            def build(p):
                return Model(topo, self.space.apply(p))

            return self.posture.residual_jacobian(z, PostureData(None, human, load, h, lim), design=(pi, build))

        r, c, Jr, Jc = jax.vmap(per_height)(zs, hs, limits)  # (H, m), (H, m, n + P)

        def place(J):
            m = J.shape[1]
            out = jnp.zeros((H, m, n + H * P), x.dtype).at[:, :, :n].set(J[:, :, :n])
            for i in range(H):
                out = out.at[i, :, n + i * P : n + (i + 1) * P].set(J[i, :, n:])
            return out.reshape(H * m, n + H * P)

        w = self.posture.weights

        # The posture task's normalization (equal to ``w.scale`` under the torque effort), so the
        # CoM row weighs W3 against the posture rows whichever effort model scales the human's.
        def com_fn(p):
            return jnp.sqrt(w.com / self.posture.scale) / com_height_zero(self.robot(p))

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
    effort: str = "torque",
) -> HardwareTask:
    """The joint problem of ``space`` (the robot's design space) with a human, a load and heights.

    ``l5s1_limits``: (H,) bounds on the human's |L5-S1 torque| (N m) per height (+inf: none),
    enforced by a penalty of weight ``l5s1_weight`` (default ``L5S1_WEIGHT_FACTOR * W2``).
    ``effort``: the human's effort model (:mod:`.effort`; ``torque``, the paper's).
    """
    heights = tuple(float(h) for h in np.atleast_1d(heights))
    if not heights or any(not np.isfinite(h) or h <= 0 for h in heights):
        raise CodesignError(f"load heights must be positive numbers, got {heights}")
    if l5s1_limits is None:
        return HardwareTask(space, lifting_task(space.model, human, load, weights=weights, effort=effort), heights)
    limits = tuple(float(v) for v in np.atleast_1d(l5s1_limits))
    if len(limits) != len(heights):
        raise CodesignError(f"l5s1_limits: one bound per load height ({len(heights)}), got {len(limits)}")
    if any(np.isnan(v) or v < 0 for v in limits):
        raise CodesignError(f"l5s1_limits must be >= 0 (N m; inf for none), got {limits}")
    wl = L5S1_WEIGHT_FACTOR * max(weights.human, 1.0) if l5s1_weight is None else float(l5s1_weight)
    posture = lifting_task(space.model, human, load, weights=weights, l5s1_weight=wl, effort=effort)
    return HardwareTask(space, posture, heights, limits)


def _joint(task: HardwareTask, x0: jax.Array, human: Model, load: Model, settings: SolverSettings):
    lo, hi = task.bounds()
    res = solve(
        task.residual_and_constraint, None, x0, lo, hi, (human, load), settings, jacobian=task.residual_jacobian
    )
    return res, task.split(res.x)


#: Module level, the task and settings static: solving the same task again never recompiles.
_joint_jit = precise_jit(_joint, static_argnames=("task", "settings"))


def solve_joint(task: HardwareTask, x0, human: Model, load: Model, settings: SolverSettings = SolverSettings()):
    """The joint design + postures problem from ``x0 = [pi, z_1, ..., z_H]``: one constrained
    least-squares solve (compiled once per task and settings).

    Returns (SolveResult, (pi (n,), postures (H, n_z))).
    """
    return _joint_jit(task, jnp.asarray(x0), human, load, settings)


__all__ = [
    "HardwareTask",
    "com_height_zero",
    "hardware_task",
    "solve_joint",
    "standing_height",
]
