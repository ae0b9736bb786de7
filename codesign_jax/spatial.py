"""Rotations, quaternions and spatial-vector algebra used by every algorithm.

Conventions (used across the package):

* Quaternions are ``(w, x, y, z)``, scalar first, and need not be normalized on
  input: functions that consume them normalize with a safe norm.
* Rotation matrices ``R_a_b`` map coordinates in frame ``b`` to frame ``a``.
* Spatial motion vectors are ``[angular; linear]`` internally (Featherstone order),
  expressed at the world origin. Public Jacobians use ``[linear; angular]`` rows.
"""

from __future__ import annotations

import jax.numpy as jnp
import numpy as np


def skew(v: jnp.ndarray) -> jnp.ndarray:
    """Cross-product matrix ``[v]x`` of shape (..., 3, 3) such that ``[v]x u = v x u``."""
    x, y, z = v[..., 0], v[..., 1], v[..., 2]
    zero = jnp.zeros_like(x)
    return jnp.stack(
        [
            jnp.stack([zero, -z, y], -1),
            jnp.stack([z, zero, -x], -1),
            jnp.stack([-y, x, zero], -1),
        ],
        -2,
    )


def matmul3(a: jnp.ndarray, b: jnp.ndarray) -> jnp.ndarray:
    """Batched product of 3x3 (or 3xk) matrices (batch axes broadcast), as elementwise products.

    Written without ``dot_general`` on purpose: with jaxlib 0.10.2, an einsum or
    matmul here fails XLA's HLO verifier under nested ``vmap`` (designs x
    configurations) with gathers of tree levels; the unrolled sum fuses into
    elementwise code and compiles everywhere.
    """
    return a[..., :, 0:1] * b[..., 0:1, :] + a[..., :, 1:2] * b[..., 1:2, :] + a[..., :, 2:3] * b[..., 2:3, :]


def matvec3(a: jnp.ndarray, v: jnp.ndarray) -> jnp.ndarray:
    """Batched matrix-vector product ``a @ v`` of shape (..., 3), as elementwise products."""
    return a[..., :, 0] * v[..., 0:1] + a[..., :, 1] * v[..., 1:2] + a[..., :, 2] * v[..., 2:3]


def safe_norm(v: jnp.ndarray, axis: int = -1, eps: float = 1e-12) -> jnp.ndarray:
    """Euclidean norm whose gradient stays finite at zero (plain norm: NaN gradient)."""
    sq = jnp.sum(v * v, axis=axis)
    safe_sq = jnp.where(sq > eps * eps, sq, 1.0)
    return jnp.where(sq > eps * eps, jnp.sqrt(safe_sq), 0.0)


def quat_normalize(quat: jnp.ndarray) -> jnp.ndarray:
    """Unit quaternion; a zero input maps to the identity instead of NaN."""
    n = safe_norm(quat)
    identity = jnp.zeros_like(quat).at[..., 0].set(1.0)
    # Guard the division: a zero quaternion has no direction.
    return jnp.where(n[..., None] > 0, quat / jnp.where(n > 0, n, 1.0)[..., None], identity)


def quat_to_matrix(quat: jnp.ndarray) -> jnp.ndarray:
    """Rotation matrix (..., 3, 3) of a (w, x, y, z) quaternion (normalized here)."""
    w, x, y, z = jnp.moveaxis(quat_normalize(quat), -1, 0)
    return jnp.stack(
        [
            jnp.stack([1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)], -1),
            jnp.stack([2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)], -1),
            jnp.stack([2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)], -1),
        ],
        -2,
    )


def matrix_to_quat(R: np.ndarray) -> np.ndarray:
    """(w, x, y, z) quaternion of a rotation matrix (NumPy, host side, w >= 0)."""
    R = np.asarray(R, dtype=float)
    t = np.trace(R)
    if t > 0:
        s = 2.0 * np.sqrt(1.0 + t)
        q = [0.25 * s, (R[2, 1] - R[1, 2]) / s, (R[0, 2] - R[2, 0]) / s, (R[1, 0] - R[0, 1]) / s]
    else:
        i = int(np.argmax(np.diag(R)))
        j, k = (i + 1) % 3, (i + 2) % 3
        s = 2.0 * np.sqrt(1.0 + R[i, i] - R[j, j] - R[k, k])
        q = np.zeros(4)
        q[0] = (R[k, j] - R[j, k]) / s
        q[1 + i] = 0.25 * s
        q[1 + j] = (R[j, i] + R[i, j]) / s
        q[1 + k] = (R[k, i] + R[i, k]) / s
    q = np.asarray(q, dtype=float)
    return q if q[0] >= 0 else -q


def quat_multiply(a: jnp.ndarray, b: jnp.ndarray) -> jnp.ndarray:
    """Hamilton product ``a * b`` of (w, x, y, z) quaternions."""
    aw, ax, ay, az = jnp.moveaxis(a, -1, 0)
    bw, bx, by, bz = jnp.moveaxis(b, -1, 0)
    return jnp.stack(
        [
            aw * bw - ax * bx - ay * by - az * bz,
            aw * bx + ax * bw + ay * bz - az * by,
            aw * by - ax * bz + ay * bw + az * bx,
            aw * bz + ax * by - ay * bx + az * bw,
        ],
        -1,
    )


def quat_exp(omega: jnp.ndarray) -> jnp.ndarray:
    """Quaternion of the rotation vector ``omega`` (axis * angle), safe at zero."""
    theta = safe_norm(omega)
    half = 0.5 * theta
    # sin(x)/x -> 1 at zero; use the Taylor series there so gradients stay finite.
    small = theta < 1e-6
    safe_theta = jnp.where(small, 1.0, theta)
    k = jnp.where(small, 0.5 - theta**2 / 48.0, jnp.sin(half) / safe_theta)
    return jnp.concatenate([jnp.cos(half)[..., None], k[..., None] * omega], -1)


def axis_angle_to_matrix(axis: jnp.ndarray, angle: jnp.ndarray) -> jnp.ndarray:
    """Rodrigues' formula for unit ``axis`` (..., 3) and ``angle`` (...,)."""
    K = skew(axis)
    s = jnp.sin(angle)[..., None, None]
    c = jnp.cos(angle)[..., None, None]
    eye = jnp.eye(3, dtype=K.dtype)
    return eye + s * K + (1.0 - c) * matmul3(K, K)


def rpy_to_matrix(rpy: np.ndarray) -> np.ndarray:
    """URDF roll-pitch-yaw (fixed X, Y, Z axes) to a rotation matrix (NumPy)."""
    r, p, y = (float(v) for v in rpy)
    cr, sr, cp, sp, cy, sy = np.cos(r), np.sin(r), np.cos(p), np.sin(p), np.cos(y), np.sin(y)
    return np.array(
        [
            [cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
            [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
            [-sp, cp * sr, cp * cr],
        ]
    )


def matrix_to_rpy(R: np.ndarray) -> np.ndarray:
    """Inverse of :func:`rpy_to_matrix` (NumPy); pitch in [-pi/2, pi/2]."""
    R = np.asarray(R, dtype=float)
    sp = -R[2, 0]
    if abs(sp) < 1.0 - 1e-12:
        p = np.arcsin(sp)
        r = np.arctan2(R[2, 1], R[2, 2])
        y = np.arctan2(R[1, 0], R[0, 0])
    else:  # gimbal lock: roll and yaw share one degree of freedom; put it in yaw
        p = np.pi / 2 * np.sign(sp)
        r = 0.0
        y = np.arctan2(-R[0, 1], R[1, 1])
    return np.array([r, p, y])


def spatial_cross_motion(v: jnp.ndarray, u: jnp.ndarray) -> jnp.ndarray:
    """Motion cross product ``v x u`` of [angular; linear] 6-vectors."""
    w, vl = v[..., :3], v[..., 3:]
    ua, ul = u[..., :3], u[..., 3:]
    return jnp.concatenate([jnp.cross(w, ua), jnp.cross(w, ul) + jnp.cross(vl, ua)], -1)


def spatial_cross_force(v: jnp.ndarray, f: jnp.ndarray) -> jnp.ndarray:
    """Force cross product ``v x* f`` of a motion and a [moment; force] 6-vector."""
    w, vl = v[..., :3], v[..., 3:]
    n, fl = f[..., :3], f[..., 3:]
    return jnp.concatenate([jnp.cross(w, n) + jnp.cross(vl, fl), jnp.cross(w, fl)], -1)
