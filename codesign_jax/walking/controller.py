"""Walking controller: DCM feedback (trajectory adjustment) and whole-body IK + PD (trajectory control).

Layer 2, trajectory adjustment: the DCM ``xi = x + x_dot / omega`` measured in
simulation corrects the desired ZMP, ``r_des = r_ref + k_dcm (xi - xi_ref)``
(``k_dcm > 1`` makes the DCM error decay), and a LIPM driven by ``r_des``
(``x'' = omega^2 (x - r_des)``) gives the CoM the robot is asked to follow.

Layer 3, trajectory control: one damped Gauss-Newton step per control tick of
a whole-body inverse kinematics on the project's own kinematics (tasks: both
sole poses, CoM position, base orientation, a posture regulariser) moves a
kinematic reference configuration ``q_ik``; joint torques are
``tau = tau_ff + Kp (s_ik - s) + Kd s_ik_dot - Kd s_dot``, where the last term
is MuJoCo's joint damping (implicit in the Euler integrator, so stiff gains stay
stable) and ``tau_ff`` is the contact-consistent gravity compensation: the
weight is shared between the stance feet in proportion to where the ZMP
reference lies between them (``B tau + J_c^T f = g``, minimum weighted-norm ``f``).

Gains come from the design, not from tuning per design: the leg stiffness is a
multiple of the gravity stiffness ``M g z_c`` of the whole robot, the upper-body
stiffness a multiple of each joint's own subtree gravity stiffness, and every
damping gives damping ratio ``zeta`` against the joint's subtree inertia.
"""

from __future__ import annotations

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np

from ..dynamics import gravity_from_kinematics
from ..kinematics import center_of_mass, com_jacobian, forward_kinematics, frame_jacobians
from ..model import Model
from ..spatial import quat_exp, quat_multiply, quat_normalize
from . import gait as gait_lib

G = 9.81


@dataclasses.dataclass(frozen=True)
class ControllerConfig:
    """Dimensionless controller settings shared by every design (hashable).

    Attributes:
        crouch: hip lowering while walking, as a fraction of the leg length.
        kp_ratio: joint stiffness / gravity stiffness (legs: ``M g z_c``).
        zeta: damping ratio of each joint against its subtree inertia.
        k_dcm: DCM feedback gain (> 1).
        control_substeps: physics steps per control tick.
        ik_damping: Levenberg damping of the IK step.
        w_com, w_feet, w_base, w_posture: IK task weights.
        sole_frames: left and right sole frames; hip_joints: left and right hip pitch joints.
        leg_keywords: joints whose name contains one of these carry the whole body.
    """

    crouch: float = 0.06
    kp_ratio: float = 15.0
    zeta: float = 1.0
    k_dcm: float = 2.0
    k_com: float = 0.5
    control_substeps: int = 2
    ik_damping: float = 1e-6
    w_com: float = 1.0
    w_feet: float = 10.0
    w_base: float = 0.3
    w_posture: float = 1e-3
    sole_frames: tuple[str, str] = ("l_sole", "r_sole")
    hip_joints: tuple[str, str] = ("l_hip_pitch", "r_hip_pitch")
    leg_keywords: tuple[str, ...] = ("hip", "knee", "ankle")


@jax.tree_util.register_dataclass
@dataclasses.dataclass(frozen=True)
class DesignReference:
    """Per-design quantities the controller needs (arrays; batch over designs).

    Attributes:
        q0: (nq,) standing configuration (soles flat on z = 0, CoM over the feet centre).
        posture: (D,) joint posture regularising the IK.
        kp, kd: (D,) joint stiffness (N m / rad) and damping (N m s / rad).
        com_height: walking CoM height above the soles (m).
        leg_length: hip-to-sole length at the zero posture (m).
        foot_y: (2,) lateral sole positions (m).
        base_height: base height when standing (m).
    """

    q0: jax.Array
    posture: jax.Array
    kp: jax.Array
    kd: jax.Array
    com_height: jax.Array
    leg_length: jax.Array
    foot_y: jax.Array
    base_height: jax.Array


def _rotation_error(R_des, R):
    # world-frame rotation vector taking R to R_des (small-angle vee of the skew part)
    E = R_des @ R.T
    return 0.5 * jnp.stack([E[2, 1] - E[1, 2], E[0, 2] - E[2, 0], E[1, 0] - E[0, 1]])


def integrate(model: Model, q, dq):
    """``q (+) dq`` for the mixed velocity layout (world-frame base angular velocity)."""
    pos = q[:3] + dq[:3]
    quat = quat_normalize(quat_multiply(quat_exp(dq[3:6]), q[3:7]))
    s = jnp.clip(q[7:] + dq[6:], model.params.lower, model.params.upper)
    return jnp.concatenate([pos, quat, s])


def ik_step(model: Model, cfg: ControllerConfig, q, com_des, feet_des, posture, kin=None):
    """One damped Gauss-Newton step of the whole-body IK; returns (q_new, kin at q).

    Args:
        com_des: (3,) CoM target (m); feet_des: (2, 3) sole targets (flat, facing +x).
        posture: (D,) joint posture target.
    """
    kin = forward_kinematics(model, q) if kin is None else kin
    topo = model.topology
    soles = [topo.link_index(f) for f in cfg.sole_frames]
    J_feet = frame_jacobians(model, kin, cfg.sole_frames).reshape(12, -1)
    J_com = com_jacobian(model, kin)
    nv = topo.nv
    eye = jnp.eye(3, dtype=q.dtype)
    e_feet = jnp.concatenate(
        [jnp.concatenate([feet_des[i] - kin.p[k], _rotation_error(eye, kin.R[k])]) for i, k in enumerate(soles)]
    )
    e_com = com_des - center_of_mass(model, kin)
    e_base = _rotation_error(eye, kin.R[0])
    # the posture regularises the upper body only: the legs are set by the feet and CoM tasks
    leg = np.array([any(k in n for k in cfg.leg_keywords) for n in topo.dof_names])
    w_post = jnp.asarray(np.where(leg, 0.0, cfg.w_posture), q.dtype)
    J_base = jnp.zeros((3, nv), q.dtype).at[:, 3:6].set(eye)
    A = (
        cfg.w_feet * J_feet.T @ J_feet
        + cfg.w_com * J_com.T @ J_com
        + cfg.w_base * J_base.T @ J_base
        + jnp.diag(jnp.concatenate([jnp.full(6, cfg.ik_damping, q.dtype), w_post + cfg.ik_damping]))
    )
    b = cfg.w_feet * J_feet.T @ e_feet + cfg.w_com * J_com.T @ e_com + cfg.w_base * J_base.T @ e_base
    b = b.at[6:].add(w_post * (posture - q[7:]))
    dq = jnp.linalg.solve(A, b)
    return integrate(model, q, dq), kin


def stance_torques(model: Model, cfg: ControllerConfig, kin, w_left):
    """Joint torques (D,) holding the robot statically on its feet, weight share ``w_left`` on the left.

    Solves ``B tau + J_c^T f = g`` with the minimum of ``sum_i |f_i|^2 / w_i``
    (the swing foot gets a tiny weight, so it carries almost nothing).
    """
    g = gravity_from_kinematics(model, kin)
    J = frame_jacobians(model, kin, cfg.sole_frames).reshape(12, -1)
    w = jnp.clip(jnp.stack([w_left, 1.0 - w_left]), 1e-3, 1.0)
    Winv = jnp.repeat(w, 6)
    Ju = J[:, :6]
    S = (Ju.T * Winv) @ Ju
    f = Winv * (Ju @ jnp.linalg.solve(S, g[:6]))
    return g[6:] - J[:, 6:].T @ f


# ---- per-design reference (host side builds gains; standing pose in JAX) ------------------


def design_reference(model: Model, cfg: ControllerConfig, armature: float, ik_iterations: int = 40) -> DesignReference:
    """Standing pose, posture and design-scaled gains of one design (jit-able; vmap over designs)."""
    topo = model.topology
    p = model.params
    q_zero = model.neutral()
    kin0 = forward_kinematics(model, q_zero)
    soles = [topo.link_index(f) for f in cfg.sole_frames]
    hips = [int(topo.dof_links[topo.dof_index(h)]) for h in cfg.hip_joints]
    sole_z = kin0.p[soles[0], 2]
    leg_length = jnp.mean(kin0.p[jnp.asarray(hips), 2]) - sole_z
    com0 = center_of_mass(model, kin0)
    com_height = com0[2] - sole_z - cfg.crouch * leg_length
    foot_y = kin0.p[jnp.asarray(soles), 1] - jnp.mean(kin0.p[jnp.asarray(soles), 1])
    margin = 0.05 * (p.upper - p.lower)
    posture = jnp.clip(
        jnp.zeros_like(p.lower),
        p.lower + jnp.where(jnp.isfinite(margin), margin, 0.0),
        p.upper - jnp.where(jnp.isfinite(margin), margin, 0.0),
    )
    # knees bent a little so the IK starts away from the straight-leg singularity
    knee = np.array(["knee" in n for n in topo.dof_names])
    posture_start = jnp.where(jnp.asarray(knee), jnp.clip(-0.3 * jnp.ones_like(p.lower), p.lower, p.upper), posture)
    q = q_zero.at[2].set(-sole_z - cfg.crouch * leg_length).at[7:].set(posture_start)
    feet_des = jnp.stack(
        [jnp.array([0.0, 0.0, 0.0], q.dtype).at[1].set(foot_y[0]), jnp.zeros(3, q.dtype).at[1].set(foot_y[1])]
    )
    com_des = jnp.stack([jnp.zeros((), q.dtype), jnp.zeros((), q.dtype), com_height])

    def body(_, q):
        return ik_step(model, cfg, q, com_des, feet_des, posture)[0]

    q0 = jax.lax.fori_loop(0, ik_iterations, body, q)
    kp, kd = joint_gains(model, cfg, armature, kin0, com_height)
    return DesignReference(
        q0=q0,
        posture=posture,
        kp=kp,
        kd=kd,
        com_height=com_height,
        leg_length=leg_length,
        foot_y=foot_y,
        base_height=q0[2],
    )


def joint_gains(model: Model, cfg: ControllerConfig, armature: float, kin, com_height):
    """Design-scaled (kp (D,), kd (D,)) from subtree masses, lever arms and inertias at ``kin``."""
    topo = model.topology
    p = model.params
    dl = topo.dof_links
    A = jnp.asarray(topo.ancestors[dl], p.mass.dtype)  # (D, L): link in the joint's subtree
    a = kin.axes[dl]  # (D, 3)
    r = kin.com[None, :, :] - kin.p[dl][:, None, :]  # (D, L, 3) lever of each link CoM
    r_perp = r - jnp.sum(r * a[:, None, :], -1, keepdims=True) * a[:, None, :]
    I_world = kin.R @ p.inertia @ jnp.swapaxes(kin.R, -1, -2)  # (L, 3, 3)
    I_axis = jnp.sum(A * (jnp.einsum("di,lij,dj->dl", a, I_world, a) + p.mass[None] * jnp.sum(r_perp**2, -1)), 1)
    m_sub = A @ p.mass
    lever = jnp.sqrt(jnp.sum((A[..., None] * p.mass[None, :, None] * r_perp).sum(1) ** 2, -1)) / jnp.maximum(
        m_sub, 1e-9
    )
    leg = jnp.asarray(np.array([any(k in n for k in cfg.leg_keywords) for n in topo.dof_names]))
    total = jnp.sum(p.mass)
    # upper-body joints: their own subtree's gravity stiffness, at least that of a 1 kg, 0.1 m arm
    stiff = jnp.where(leg, total * G * com_height, jnp.maximum(m_sub * G * jnp.maximum(lever, 0.1), 1.0 * G * 0.1))
    kp = cfg.kp_ratio * stiff
    kd = 2.0 * cfg.zeta * jnp.sqrt(kp * (I_axis + armature))
    return kp, kd


# ---- one control tick -------------------------------------------------------------------


@jax.tree_util.register_dataclass
@dataclasses.dataclass(frozen=True)
class ControllerState:
    """Controller memory carried through the rollout.

    Attributes:
        q_ik: (nq,) kinematic reference configuration.
        x_cmd, xd_cmd: (2,) CoM position and velocity of the commanded LIPM.
        x_plan: (2,) CoM of the plain plan (DCM reference filtered by the CoM dynamics).
        com_prev: (3,) measured CoM at the previous tick (for its velocity).
    """

    q_ik: jax.Array
    x_cmd: jax.Array
    xd_cmd: jax.Array
    x_plan: jax.Array
    com_prev: jax.Array


def init_state(model: Model, ref: DesignReference) -> ControllerState:
    kin = forward_kinematics(model, ref.q0)
    c = center_of_mass(model, kin)
    return ControllerState(q_ik=ref.q0, x_cmd=c[:2], xd_cmd=jnp.zeros(2, c.dtype), x_plan=c[:2], com_prev=c)


def control(
    model: Model, cfg: ControllerConfig, ref: DesignReference, plan: gait_lib.Plan, state: ControllerState, com, t, dt
):
    """One control tick.

    Args:
        com: (3,) measured CoM (m); t: time (s); dt: control period (s).

    Returns:
        (new state, s_des (D,), sd_des (D,), tau_ff (D,), info dict of references).
    """
    w = plan.omega
    com_vel = (com - state.com_prev) / dt
    xi = com[:2] + com_vel[:2] / w
    xi_ref, _, r_ref = gait_lib.dcm_reference(plan, t)
    r_des = r_ref + cfg.k_dcm * (xi - xi_ref)
    xdd = w**2 * (state.x_cmd - r_des)
    xd_cmd = state.xd_cmd + dt * xdd
    x_cmd = state.x_cmd + dt * xd_cmd
    x_plan = state.x_plan + dt * w * (xi_ref - state.x_plan)
    if cfg.k_com > 0:  # CoM position feedback around the plan instead of the commanded LIPM
        x_cmd = x_plan + cfg.k_com * (x_plan - com[:2]) - cfg.k_com * (com_vel[:2] - w * (xi_ref - x_plan)) / w
        xd_cmd = jnp.zeros_like(xd_cmd)
    feet, _, swing = gait_lib.foot_references(plan, t)
    com_des = jnp.concatenate([x_cmd, ref.com_height[None]])
    q_new, kin = ik_step(model, cfg, state.q_ik, com_des, feet, ref.posture)
    # weight share from where the ZMP reference sits between the feet
    d = feet[0, :2] - feet[1, :2]
    w_left = jnp.clip(jnp.dot(r_ref - feet[1, :2], d) / jnp.maximum(jnp.dot(d, d), 1e-9), 0.0, 1.0)
    w_left = jnp.where(swing[0] > 0, 0.0, jnp.where(swing[1] > 0, 1.0, w_left))
    tau_ff = stance_torques(model, cfg, kin, w_left)
    sd_des = (q_new[7:] - state.q_ik[7:]) / dt
    new = ControllerState(q_ik=q_new, x_cmd=x_cmd, xd_cmd=xd_cmd, x_plan=x_plan, com_prev=com)
    info = {
        "x_plan": x_plan,
        "feet": feet,
        "swing": swing,
        "com_ik": center_of_mass(model, kin),
        "feet_ik": kin.p[
            jnp.asarray([topo_idx for topo_idx in (model.topology.link_index(f) for f in cfg.sole_frames)])
        ],
    }
    return new, q_new[7:], sd_des, tau_ff, info
