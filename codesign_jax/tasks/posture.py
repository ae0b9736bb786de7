"""Posture variables of floating-base agents and the kinematic constraints of lifting tasks.

An agent's posture is optimized in Euclidean coordinates
``z = [p_base (3), phi (3), s (D)]``: the base orientation is
``quat = exp(phi) * quat0`` with a fixed reference ``quat0`` (the agent's
initial heading), so unit quaternions are kept exactly and no normalization
constraint is needed; ``phi`` is bounded to |phi_i| <= pi/2 about the
reference, far from the exponential map's singularity.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np

from ..kinematics import Kinematics
from ..model import Model
from ..spatial import quat_exp, quat_multiply


def yaw_quaternion(yaw: float) -> np.ndarray:
    """(w, x, y, z) quaternion of a rotation by ``yaw`` (rad) about the world z axis."""
    return np.array([np.cos(yaw / 2), 0.0, 0.0, np.sin(yaw / 2)])


def posture_size(model: Model) -> int:
    """Length of an agent's posture vector ``z``."""
    return 6 + model.topology.num_dofs


def posture_to_q(z: jax.Array, quat0: jax.Array) -> jax.Array:
    """Configuration ``q`` (7 + D,) of posture ``z`` (6 + D,) about reference ``quat0``."""
    quat = quat_multiply(quat_exp(z[3:6]), quat0)
    return jnp.concatenate([z[:3], quat, z[6:]])


def q_to_posture(q: np.ndarray, quat0: np.ndarray) -> np.ndarray:
    """Inverse of :func:`posture_to_q` (host side) for orientations near ``quat0``."""
    q = np.asarray(q, float)
    w0, v0 = quat0[0], -np.asarray(quat0[1:])
    w, v = q[3], q[4:7]
    # relative rotation exp(phi) = quat * conj(quat0)
    rw = w * w0 - v @ v0
    rv = w * v0 + w0 * v + np.cross(v, v0)
    if rw < 0:
        rw, rv = -rw, -rv
    n = np.linalg.norm(rv)
    phi = np.zeros(3) if n < 1e-12 else rv / n * 2 * np.arctan2(n, rw)
    return np.concatenate([q[:3], phi, q[7:]])


def posture_bounds(model: Model, joint_limits: bool = True, base_box: float = 5.0) -> tuple[np.ndarray, np.ndarray]:
    """Bounds (lower, upper) of ``z``: base position within +-base_box m, phi within +-pi/2,
    joints within their limits (or unbounded with ``joint_limits=False``)."""
    D = model.topology.num_dofs
    lo = np.concatenate([np.full(3, -base_box), np.full(3, -np.pi / 2), np.full(D, -np.inf)])
    hi = np.concatenate([np.full(3, base_box), np.full(3, np.pi / 2), np.full(D, np.inf)])
    if joint_limits:
        lo[6:] = np.asarray(model.params.lower, float)
        hi[6:] = np.asarray(model.params.upper, float)
    return lo, hi


def feet_flat_residual(model: Model, kin: Kinematics, soles: tuple[str, ...], ground: float = 0.0) -> jax.Array:
    """Per sole: the horizontal components of its z axis and its height above ``ground``.

    ``R[0:2, 2] = 0`` is used rather than ``e_z^T R e_z = 1``, whose gradient
    vanishes at every feasible point.
    """
    idx = np.asarray([model.topology.link_index(s) for s in soles])
    R = kin.R[idx]
    return jnp.concatenate([R[:, 0, 2], R[:, 1, 2], kin.p[idx, 2] - ground])


def frame_positions(model: Model, kin: Kinematics, frames: tuple[str, ...]) -> jax.Array:
    """World positions (K, 3) of named frames."""
    idx = np.asarray([model.topology.link_index(f) for f in frames])
    return kin.p[idx]
