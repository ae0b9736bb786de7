"""Properties of a robot model at its zero joint configuration: mass, standing height, CoM height, standing torques.

The one definition of each, used by :class:`~codesign_jax.problem.Scores`, the sweep's
``screen`` evaluator and the viewer, so a design shows the same robot numbers everywhere.
Every function is pure JAX (traceable, ``vmap``-able over stacked models) and takes the
model's forward kinematics where it needs them, so callers computing several of them
share one kinematics pass.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np

from .dynamics import gravity_from_kinematics
from .kinematics import Kinematics, center_of_mass, forward_kinematics, frame_jacobians
from .model import Model
from .spatial import matmul3, matvec3

#: The robot's sole frames, left then right: its height and CoM height are measured from the left sole.
SOLES = ("l_sole", "r_sole")


def zero_kinematics(model: Model) -> Kinematics:
    """Forward kinematics at the zero joint configuration (base at the origin, identity orientation)."""
    return forward_kinematics(model, model.neutral())


def robot_mass(model: Model) -> jax.Array:
    """Total mass (kg), a scalar."""
    return jnp.sum(model.params.mass)


def com_height_zero(model: Model, sole: str = SOLES[0], kin: Kinematics | None = None) -> jax.Array:
    """CoM height above the sole at the zero joint configuration (m), a scalar: the paper's ``z_CoM0``."""
    kin = zero_kinematics(model) if kin is None else kin
    return center_of_mass(model, kin)[2] - kin.p[model.topology.link_index(sole), 2]


def _safe_sqrt(x: jax.Array) -> jax.Array:
    # sqrt at 0 has an infinite derivative; the where keeps gradients finite.
    pos = x > 0
    return jnp.where(pos, jnp.sqrt(jnp.where(pos, x, 1.0)), 0.0)


def standing_height(model: Model, sole: str = SOLES[0], kin: Kinematics | None = None) -> jax.Array:
    """Height of the highest point of the visual shapes above the sole at the zero configuration (m), a scalar.

    Exact extents along world z: a box's half extents projected on z, a cylinder's
    ``|a_z| L / 2 + r sqrt(1 - a_z^2)`` (``a`` its axis, ``L`` its length, ``r`` its
    radius), a sphere's radius.
    """
    kin = zero_kinematics(model) if kin is None else kin
    topo, prm = model.topology, model.params
    idx = np.asarray([i for i, s in enumerate(topo.visual_shapes) if s != "none"])
    kinds = np.asarray(topo.visual_shapes)[idx]
    Rv = matmul3(kin.R[idx], prm.visual_rot[idx])  # (k, 3, 3) world rotation of each shape
    centre = kin.p[idx] + matvec3(kin.R[idx], prm.visual_pos[idx])  # (k, 3)
    size = prm.visual_size[idx]  # (k, 3): box sides; cylinder (radius, length); sphere (radius,)
    box = jnp.sum(jnp.abs(Rv[:, 2, :]) * size / 2.0, axis=-1)
    az = Rv[:, 2, 2]  # z component of the cylinder axis (visual z)
    cyl = jnp.abs(az) * size[:, 1] / 2.0 + size[:, 0] * _safe_sqrt(1.0 - az**2)
    extent = jnp.where(jnp.asarray(kinds == "box"), box, jnp.where(jnp.asarray(kinds == "cylinder"), cyl, size[:, 0]))
    return jnp.max(centre[:, 2] + extent) - kin.p[topo.link_index(sole), 2]


def standing_statics(g: jax.Array, J: jax.Array, base_nv: int = 6) -> tuple[jax.Array, jax.Array]:
    """Minimum-norm joint torques and the contact wrenches holding a posture on its contacts alone.

    Solves ``min ||tau||`` over ``tau, f`` with ``B tau + J^T f = g`` (``B = [0; I]``):
    ``f = f0 + N z`` spans the contact wrenches that balance the base rows
    ``J_u^T f = g_u``, and ``z`` minimizes ``||g_a - J_a^T f||`` by least squares
    (DESIGN.md §3, the fast static formula).

    Args:
        g: (nv,) gravity vector (N, N m).
        J: (6k, nv) stacked 6-D contact Jacobians (``k`` contacts, e.g. both soles).
        base_nv: velocity size of the floating base (6).

    Returns:
        tau (nv - base_nv,) in N m, and f (k, 6), each contact's wrench
        ``[force; torque]`` in the Jacobian's frame (world axes at the frame origin).
    """
    assert g.ndim == 1 and J.shape == (J.shape[0], g.shape[0]) and J.shape[0] % 6 == 0, (g.shape, J.shape)
    Ju_T, Ja_T = J[:, :base_nv].T, J[:, base_nv:].T
    g_u, g_a = g[:base_nv], g[base_nv:]
    U, S, Vt = jnp.linalg.svd(Ju_T, full_matrices=True)  # Ju_T (6, 6k) has full row rank 6
    f0 = Vt[:base_nv].T @ ((U.T @ g_u) / S)
    N = Vt[base_nv:].T
    r0 = g_a - Ja_T @ f0
    A = Ja_T @ N
    z = jnp.linalg.lstsq(A, r0)[0]
    return r0 - A @ z, (f0 + N @ z).reshape(-1, 6)


def standing_torques(model: Model, kin: Kinematics, soles: tuple[str, ...] = SOLES) -> jax.Array:
    """Minimum-norm joint torques (D,) in N m holding the posture of ``kin`` with the soles fixed to the
    ground (:func:`standing_statics`)."""
    g = gravity_from_kinematics(model, kin)
    J = frame_jacobians(model, kin, list(soles)).reshape(-1, g.shape[0])  # (6k, nv)
    return standing_statics(g, J, model.topology.base_nv)[0]


__all__ = [
    "SOLES",
    "com_height_zero",
    "robot_mass",
    "standing_height",
    "standing_statics",
    "standing_torques",
    "zero_kinematics",
]
