"""Collaboration controller: the paper's psi trajectory adjustment and a joint PD + feed-forward + integral control.

Trajectory adjustment: the joint reference is ``s_r = s1 + psi (s2 - s1)``;
the robot's hand height is asked to follow the human's with
``z_R_dot = k_psi (z_H - z_R)``, mapped to the path parameter by
``psi_dot = [J^z_s (s2 - s1)]^+ z_R_dot`` (``J^z_s`` the Jacobian of the
reference hand height w.r.t. the joints, evaluated with the left sole held at
its planned pose; a forward-mode directional derivative), and ``psi`` is
clipped to ``[psi_lo, psi_hi]`` (default [0, 1]), so outside the range the
reference stops and ``s_r_dot = 0``.

Trajectory control: ``tau = tau_ff(s_r) + Kp (s_r - s) + Kd (s_r_dot - s_dot)
+ Kp k_i int (s_r - s) dt``. ``tau_ff`` is the statics of the robot on both feet
at ``s_r`` holding its share of the box weight at the hands; ``Kp``/``Kd`` are
the walking controller's design-scaled joint gains times ``kp_scale`` /
``kd_scale`` (the ``-Kd s_dot`` part is MuJoCo's implicit joint damping, so
stiff gains stay stable with the Euler integrator). The integral term removes
the steady error left by load that the feed-forward does not predict (the
human's share varies with how well the robot follows).
"""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from ..kinematics import forward_kinematics
from ..model import Model
from ..walking.controller import ControllerConfig, joint_gains
from .plan import SOLES, CollabError

#: Gain vector layout (genetic search genes).
GAIN_NAMES = ("k_psi", "kp_scale", "kd_scale", "k_i", "psi_lo", "psi_hi")


class Gains(NamedTuple):
    """Controller parameters (scalars, traced; batch them for batched rollouts).

    Attributes:
        k_psi: hand-height following gain (1/s), > 0.
        kp_scale, kd_scale: multipliers of the design-scaled joint stiffness and damping, > 0.
        k_i: integral gain relative to the stiffness (1/s), >= 0.
        psi_lo, psi_hi: the part of the planned range used, 0 <= psi_lo < psi_hi <= 1.
    """

    k_psi: jax.Array
    kp_scale: jax.Array
    kd_scale: jax.Array
    k_i: jax.Array
    psi_lo: jax.Array
    psi_hi: jax.Array

    @classmethod
    def default(cls) -> Gains:
        return cls(*(jnp.asarray(v) for v in (10.0, 1.0, 1.0, 0.5, 0.0, 1.0)))

    def vector(self) -> jax.Array:
        return jnp.stack([jnp.asarray(x) for x in self], -1)

    @classmethod
    def from_vector(cls, v) -> Gains:
        v = jnp.asarray(v)
        return cls(*(v[..., i] for i in range(len(GAIN_NAMES))))


def check_gains(g: Gains) -> None:
    """Raise CollabError on non-positive gains or an empty range (host side, any batch shape)."""
    a = {k: np.asarray(v, float) for k, v in g._asdict().items()}
    for k in ("k_psi", "kp_scale", "kd_scale"):
        if not np.all(np.isfinite(a[k]) & (a[k] > 0)):
            raise CollabError(f"gain '{k}' must be positive and finite, got {a[k].tolist()}")
    if not np.all(np.isfinite(a["k_i"]) & (a["k_i"] >= 0)):
        raise CollabError(f"gain 'k_i' must be >= 0, got {a['k_i'].tolist()}")
    if not np.all((a["psi_lo"] >= 0) & (a["psi_lo"] < a["psi_hi"]) & (a["psi_hi"] <= 1)):
        raise CollabError(f"range fractions need 0 <= psi_lo < psi_hi <= 1, got {a['psi_lo']}, {a['psi_hi']}")


def matrix_to_quat(R: jax.Array) -> jax.Array:
    """(w, x, y, z) of a rotation matrix, traceable (Shepperd's method, w >= 0)."""
    t = jnp.trace(R)
    d = jnp.diagonal(R)
    cands = jnp.stack(
        [
            jnp.stack([1 + t, R[2, 1] - R[1, 2], R[0, 2] - R[2, 0], R[1, 0] - R[0, 1]]),
            jnp.stack([R[2, 1] - R[1, 2], 1 + 2 * d[0] - t, R[0, 1] + R[1, 0], R[0, 2] + R[2, 0]]),
            jnp.stack([R[0, 2] - R[2, 0], R[0, 1] + R[1, 0], 1 + 2 * d[1] - t, R[1, 2] + R[2, 1]]),
            jnp.stack([R[1, 0] - R[0, 1], R[0, 2] + R[2, 0], R[1, 2] + R[2, 1], 1 + 2 * d[2] - t]),
        ]
    )
    # the candidate with the largest diagonal term is well conditioned (its norm is >= 1)
    k = jnp.argmax(jnp.stack([t, d[0], d[1], d[2]]))
    q = cands[k]
    q = q / jnp.linalg.norm(q)
    return jnp.where(q[0] < 0, -q, q)


def reference_configuration(robot: Model, s: jax.Array, sole_p: jax.Array, sole_R: jax.Array) -> jax.Array:
    """Robot configuration (nq,) with joints ``s`` and the left sole at the planned pose (sole_p, sole_R)."""
    dtype = s.dtype
    q0 = jnp.concatenate([jnp.array([0.0, 0, 0, 1, 0, 0, 0], dtype), s])
    kin = forward_kinematics(robot, q0)
    ls = robot.topology.link_index(SOLES[0])
    Rb = sole_R @ kin.R[ls].T
    pb = sole_p - Rb @ kin.p[ls]
    return jnp.concatenate([pb, matrix_to_quat(Rb), s])


def hand_height(robot: Model, s, sole_p, sole_R, hands: np.ndarray) -> jax.Array:
    """Mean hand height (m) of the reference configuration with joints ``s``."""
    kin = forward_kinematics(robot, reference_configuration(robot, s, sole_p, sole_R))
    return jnp.mean(kin.p[hands, 2])


class RobotSetup(NamedTuple):
    """Per-(design, plan) arrays the controller needs (traced).

    Attributes: s1, s2 (D,) planned ends; sole_p (3,), sole_R (3, 3) left sole pose;
    kp, kd (D,) base joint gains (N m/rad, N m s/rad).
    """

    s1: jax.Array
    s2: jax.Array
    sole_p: jax.Array
    sole_R: jax.Array
    kp: jax.Array
    kd: jax.Array


def robot_setup(robot: Model, s1, s2, sole_p, sole_R, armature: float) -> RobotSetup:
    """Design-scaled base gains (the walking controller's rule) at the low end of the plan."""
    cfg = ControllerConfig()
    q = reference_configuration(robot, s1, sole_p, sole_R)
    kin = forward_kinematics(robot, q)
    com = jnp.sum(robot.params.mass[:, None] * kin.com, 0) / jnp.sum(robot.params.mass)
    kp, kd = joint_gains(robot, cfg, armature, kin, com[2] - sole_p[2])
    return RobotSetup(s1, s2, sole_p, sole_R, kp, kd)


class ControlState(NamedTuple):
    psi: jax.Array  # path parameter
    integral: jax.Array  # (D,) int (s_r - s) dt (rad s)


def adjust(robot: Model, setup: RobotSetup, gains: Gains, psi, z_h, z_r, dt, hands):
    """One trajectory-adjustment step: (psi_new, psi_dot_effective, dz/dpsi)."""
    ds = setup.s2 - setup.s1
    s_r = setup.s1 + psi * ds
    _, dz_dpsi = jax.jvp(lambda s: hand_height(robot, s, setup.sole_p, setup.sole_R, hands), (s_r,), (ds,))
    zr_dot = gains.k_psi * (z_h - z_r)
    # pseudo-inverse of the 1x1 map J^z_s (s2 - s1); the tiny floor keeps it finite at a singular path
    psi_dot = dz_dpsi * zr_dot / (dz_dpsi**2 + 1e-12)
    psi_new = jnp.clip(psi + dt * psi_dot, gains.psi_lo, gains.psi_hi)
    return psi_new, (psi_new - psi) / dt, dz_dpsi


def joint_torque(setup: RobotSetup, gains: Gains, s_r, sd_r, tau_ff, integral, s):
    """Motor torque (D,) before MuJoCo's implicit damping ``-Kd s_dot``."""
    kp = gains.kp_scale * setup.kp
    kd = gains.kd_scale * setup.kd
    return tau_ff + kp * (s_r - s) + kd * sd_r + gains.k_i * kp * integral


def damping(setup: RobotSetup, gains: Gains) -> jax.Array:
    return gains.kd_scale * setup.kd
