"""Evaluators: jittable batched functions designs (B, n) -> {metric: (B, ...)}, and their registry.

A task kind (``[task] kind`` of a configuration) names an evaluator factory
``factory(config) -> Evaluator``. The sweep engine asks :func:`make_evaluator`
for the configured kind, so new tasks plug in with :func:`register_evaluator`
and no change to the engine. The built-in ``screen`` evaluator needs no inner
optimization; the posture-optimizing ``lifting`` evaluator
(:mod:`codesign_jax.sweep.lifting`) scores candidates through :mod:`codesign_jax.problem`.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np

from ..config import SweepConfig
from ..errors import ConfigError

# Re-exported: the configuration's models live in the problem layer.
from ..problem.builders import build_humans as build_humans
from ..problem.builders import design_space as design_space
from ..problem.builders import human_specs as human_specs

# Registers the 'lifting' evaluator.
from . import lifting as lifting
from .registry import _REGISTRY
from .registry import Evaluator as Evaluator
from .registry import EvaluatorFactory as EvaluatorFactory
from .registry import register_evaluator as register_evaluator


def registered_kinds() -> tuple[str, ...]:
    """Task kinds with an evaluator (the built-in ones and those registered since)."""
    return tuple(sorted(_REGISTRY))


def make_evaluator(config: SweepConfig) -> Evaluator:
    """The evaluator of ``config.task.kind``.

    Raises:
        ConfigError: no evaluator is registered for the kind.
    """
    kind = config.task.kind
    if kind not in _REGISTRY:
        raise ConfigError(
            f"task.kind: no evaluator is registered for task kind '{kind}' (registered: {', '.join(sorted(_REGISTRY))}); "
            f"register one with "
            f"codesign_jax.sweep.register_evaluator('{kind}', factory)"
        )
    ev = _REGISTRY[kind](config)
    if tuple(ev.design_names) != tuple(config.design.names):
        raise ConfigError(
            f"evaluator of task kind '{kind}' expects design parameters {ev.design_names}, the configuration has {config.design.names}"
        )
    return ev


# ---- the built-in screen evaluator ---------------------------------------------------
SCREEN_METRICS = ("robot_mass", "robot_height", "z_com0", "arm_reach", "gravity_torque_norm", "gravity_torque_max")


def _safe_sqrt(x: jax.Array) -> jax.Array:
    # sqrt at 0 has an infinite derivative; the where keeps gradients finite.
    pos = x > 0
    return jnp.where(pos, jnp.sqrt(jnp.where(pos, x, 1.0)), 0.0)


def standing_torques(model, kin, soles: tuple[str, str] = ("l_sole", "r_sole")) -> jax.Array:
    """Minimum-norm joint torques (D,) holding the posture of ``kin`` with both soles fixed to the ground.

    Solves ``min ||tau||`` over ``tau, f`` with ``B tau + J^T f = g`` (``J`` the
    stacked 6-D sole Jacobians, ``B = [0; I]``): ``f = f0 + N z`` spans the sole
    wrenches that balance the base rows ``J_u^T f = g_u``, and ``z`` minimizes
    ``||g_a - J_a^T f||`` by least squares.
    """
    from ..dynamics import gravity_from_kinematics
    from ..kinematics import frame_jacobians

    g = gravity_from_kinematics(model, kin)
    J = frame_jacobians(model, kin, list(soles)).reshape(-1, g.shape[0])  # (12, nv)
    Ju_T, Ja_T = J[:, :6].T, J[:, 6:].T
    g_u, g_a = g[:6], g[6:]
    U, S, Vt = jnp.linalg.svd(Ju_T, full_matrices=True)  # Ju_T (6, 12) has full row rank 6
    f0 = Vt[:6].T @ ((U.T @ g_u) / S)
    N = Vt[6:].T
    r0 = g_a - Ja_T @ f0
    A = Ja_T @ N
    z = jnp.linalg.lstsq(A, r0)[0]
    return r0 - A @ z


def _highest_and_sole(model, kin, sole: str):
    """Highest point of all visual shapes and the sole height, world z (m)."""
    from ..spatial import matmul3, matvec3

    topo, prm = model.topology, model.params
    idx = np.asarray([i for i, s in enumerate(topo.visual_shapes) if s != "none"])
    kinds = np.asarray(topo.visual_shapes)[idx]
    Rv = matmul3(kin.R[idx], prm.visual_rot[idx])
    centre = kin.p[idx] + matvec3(kin.R[idx], prm.visual_pos[idx])
    size = prm.visual_size[idx]
    box = jnp.sum(jnp.abs(Rv[:, 2, :]) * size / 2.0, axis=-1)
    az = Rv[:, 2, 2]  # z component of the cylinder axis (visual z)
    cyl = jnp.abs(az) * size[:, 1] / 2.0 + size[:, 0] * _safe_sqrt(1.0 - az**2)
    extent = jnp.where(jnp.asarray(kinds == "box"), box, jnp.where(jnp.asarray(kinds == "cylinder"), cyl, size[:, 0]))
    return jnp.max(centre[:, 2] + extent), kin.p[topo.link_index(sole), 2]


def screen_factory(config: SweepConfig) -> Evaluator:
    """The ``screen`` evaluator: robot properties at the zero posture, no inner optimization.

    Metrics per candidate: ``robot_mass`` (kg), ``robot_height`` (m, highest point of
    the shapes above the sole plane), ``z_com0`` (m, CoM above the sole plane at zero
    joints), ``arm_reach`` (m, left shoulder-pitch joint to hand frame at zero joints),
    ``gravity_torque_norm`` / ``gravity_torque_max`` (N m, 2-norm / largest magnitude of
    the minimum-norm joint torques standing on both feet at the zero posture).
    """
    from ..kinematics import center_of_mass, forward_kinematics

    space = design_space(config.design, config.run.precision)
    topo = space.model.topology
    shoulder, hand = topo.link_index("l_shoulder_1"), topo.link_index("l_hand_frame")

    def one(pi: jax.Array) -> dict[str, jax.Array]:
        model = space.apply_model(pi)
        kin = forward_kinematics(model, model.neutral())
        top, z_sole = _highest_and_sole(model, kin, "l_sole")
        tau = standing_torques(model, kin)
        return {
            "robot_mass": model.total_mass(),
            "robot_height": top - z_sole,
            "z_com0": center_of_mass(model, kin)[2] - z_sole,
            "arm_reach": jnp.linalg.norm(kin.p[hand] - kin.p[shoulder]),
            "gravity_torque_norm": jnp.linalg.norm(tau),
            "gravity_torque_max": jnp.max(jnp.abs(tau)),
        }

    return Evaluator(
        design_names=space.names,
        metric_names=SCREEN_METRICS,
        fn=jax.vmap(one),
        dtype=config.run.precision,
        description="robot mass, height, z_com0, arm reach and standing gravity torques at the zero posture",
    )


register_evaluator("screen", screen_factory)
