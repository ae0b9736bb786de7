"""MJX simulation of the robot and the box with the human's hands as a driven partner; batched rollouts.

Model (built once per design from :func:`codesign_jax.walking.mjcf.build_spec`):
the robot's soles are welded to the floor (weld equality constraints: the base
is fixed for this instance, no contacts are simulated), the box is a free body
welded to both robot hands (a rigid grasp; welds on the links that carry the
hand and sole frames, made near-hard), and the human's hands pull
the box's human-side handles through the human arm's impedance: on each handle
``F = w_H + K (p_target - p) + D (v_target - v)``, with ``w_H`` the human's
intended share of the box weight and ``p_target`` the human's hand following a
lifting motion (up/down cosine cycles at a given peak speed); ``K`` and ``D``
are stiff vertically and soft horizontally. ``F`` is applied
as an external force on the box, so the load the human carries is known
exactly; ``-F`` acts on the human's hands for the human statics.

Per rollout (traced, ``vmap``-ed): its design (an index into the stacked
designs and their stacked MJX models), its human (an index into the stacked
humans and their plans with that design), the gains, the motion and the
payload; the weld poses, box mass and joint damping are replaced per rollout.
The human's L5-S1 torque with the robot is evaluated along the rollout at the
human's own least-effort posture for the load it carries
(:mod:`codesign_jax.collab.postures`); the human alone is
:mod:`codesign_jax.collab.alone`, which needs no simulation.
"""

from __future__ import annotations

import dataclasses
import functools
from typing import NamedTuple

import jax
import jax.numpy as jnp
import mujoco
import numpy as np
from mujoco import mjx

from ..kinematics import forward_kinematics
from ..model import Model, index_model
from ..spatial import quat_to_matrix
from ..walking import batch as batch_lib
from ..walking import mjcf
from . import controller as ctl
from .loads import hand_indices, human_l5s1_with_forces, robot_feedforward, standing_scene
from .motion import Motion, check_motions, motion_duration, trajectory
from .plan import SOLES, CollabError
from .postures import HumanPostures, human_configuration, human_task

G = 9.81
WELDS = ("l_hand", "r_hand", "l_ankle_2", "r_ankle_2")  # body1 of each weld (body2: box, box, world, world)


@dataclasses.dataclass(frozen=True)
class SimConfig:
    """Static simulation settings (hashable).

    Attributes:
        timestep: physics step (s); substeps: physics steps per control tick.
        armature: joint rotor inertia (kg m^2).
        human_stiffness: vertical human arm stiffness per hand (N/m); human_damping: (N s/m).
        human_stiffness_horizontal: horizontal stiffness per hand (N/m): the human leads the
            height and yields sideways (the robot's hands also move forward and back along its path).
        human_share: fraction of the box weight the human means to hold (the robot's
            feed-forward takes the rest).
        l5s1_every: human statics evaluated every this many control ticks.
        solver_iterations, ls_iterations: MuJoCo constraint solver settings.
    """

    timestep: float = 0.002
    substeps: int = 5
    armature: float = 0.05
    human_stiffness: float = 500.0
    human_damping: float = 50.0
    human_stiffness_horizontal: float = 100.0
    human_share: float = 0.5
    l5s1_every: int = 5
    solver_iterations: int = 4
    ls_iterations: int = 8

    def __post_init__(self) -> None:
        for k in ("timestep", "human_stiffness"):
            if not getattr(self, k) > 0:
                raise CollabError(f"SimConfig.{k} must be positive, got {getattr(self, k)}")
        if self.substeps < 1 or self.l5s1_every < 1:
            raise CollabError("SimConfig.substeps and l5s1_every must be >= 1")
        if not 0.0 <= self.human_share <= 1.0 or self.human_damping < 0 or self.human_stiffness_horizontal < 0:
            raise CollabError(
                "SimConfig.human_share must be in [0, 1]; human_damping and human_stiffness_horizontal >= 0"
            )

    @property
    def dt(self) -> float:
        return self.timestep * self.substeps


@dataclasses.dataclass(frozen=True)
class Indices:
    """Static MuJoCo addresses (hashable)."""

    qpos_joint: tuple[int, ...]
    qvel_joint: tuple[int, ...]
    actuator_joint: tuple[int, ...]
    box_qpos: int
    box_body: int
    hand_bodies: tuple[int, ...]


def build_mj(robot: Model, box: Model, cfg: SimConfig = SimConfig()) -> tuple[mujoco.MjModel, Indices]:
    """Compiled MuJoCo model of the design + box with the four welds (their poses are set per rollout)."""
    opts = mjcf.MjcfOptions(
        timestep=cfg.timestep, armature=cfg.armature, damping=0.0,
        solver_iterations=cfg.solver_iterations, ls_iterations=cfg.ls_iterations,
    )  # fmt: skip
    spec = mjcf.build_spec(robot, opts)
    for geom in spec.geoms:  # welded feet: no contact is simulated at all
        geom.contype = geom.conaffinity = 0
    p = box.params
    body = spec.worldbody.add_body(name="box", pos=[0.0, 0.0, 1.0])
    body.add_freejoint(name="box_root")
    body.explicitinertial = True
    body.mass = float(p.mass[0])
    I = np.asarray(p.inertia[0])
    body.fullinertia = [I[0, 0], I[1, 1], I[2, 2], I[0, 1], I[0, 2], I[1, 2]]
    size = np.asarray(p.visual_size[0]) / 2
    g = body.add_geom(type=mujoco.mjtGeom.mjGEOM_BOX, size=size.tolist(), mass=0.0)
    g.contype = g.conaffinity = 0
    for name in WELDS:
        kw = dict(name2="box") if "hand" in name else {}
        eq = spec.add_equality(type=mujoco.mjtEq.mjEQ_WELD, objtype=mujoco.mjtObj.mjOBJ_BODY, name1=name, **kw)
        # near-hard welds: with MuJoCo's default softness (solimp 0.9, timeconst 0.02 s) the feet and the
        # grasp carry only a few N at first and the robot sags by centimetres under its own weight
        eq.solimp = [0.9999, 0.9999, 0.001, 0.5, 2.0]
        eq.solref = [2 * cfg.timestep, 1.0]
    mj = spec.compile()
    lay = mjcf.layout(robot, mj)
    bid = lambda n: int(mujoco.mj_name2id(mj, mujoco.mjtObj.mjOBJ_BODY, n))  # noqa: E731
    jid = int(mujoco.mj_name2id(mj, mujoco.mjtObj.mjOBJ_JOINT, "box_root"))
    idx = Indices(
        qpos_joint=lay.qpos_joint, qvel_joint=lay.qvel_joint, actuator_joint=lay.actuator_joint,
        box_qpos=int(mj.jnt_qposadr[jid]), box_body=bid("box"), hand_bodies=(bid("l_hand_frame"), bid("r_hand_frame")),
    )  # fmt: skip
    return mj, idx


def weld_data(mx_eq_data: jax.Array, robot: Model, q: jax.Array, p_box: jax.Array) -> jax.Array:
    """Weld rows (4, NEQDATA) holding the hands on the box (level at ``p_box``) and the soles where they are at ``q``.

    MuJoCo's weld data: anchor (3), pose of body2 in body1's frame (3 + quat 4), torque scale.
    """
    kin = forward_kinematics(robot, q)
    rows = []
    for i, name in enumerate(WELDS):
        k = robot.topology.link_index(name)
        R1, p1 = kin.R[k], kin.p[k]
        p2 = p_box if "hand" in name else jnp.zeros(3, q.dtype)  # box level (identity) or the world
        row = mx_eq_data[i].at[0:3].set(0.0).at[3:6].set(R1.T @ (p2 - p1)).at[6:10].set(ctl.matrix_to_quat(R1.T))
        rows.append(row.at[10].set(1.0))
    return jnp.stack(rows)


class Scenario(NamedTuple):
    """Everything traced about one batch: the designs, the box, the humans and their plans."""

    robots: Model  # stacked (R,) designs of one topology
    box: Model
    humans: Model  # stacked (H,)
    postures: HumanPostures  # stacked (H,): each human's least-effort postures on heights x carried masses
    setups: ctl.RobotSetup  # stacked (R, H): the plan of each design with each human
    start: jax.Array  # load height (m) where every motion starts: the range's low end


def handle_offsets(box: Model) -> jax.Array:
    """(4, 3) handle offsets in the box frame: robot left, robot right, human left, human right."""
    kin = forward_kinematics(box, jnp.array([0.0, 0, 0, 1, 0, 0, 0], box.params.mass.dtype))
    names = ("handle_robot_left", "handle_robot_right", "handle_human_left", "handle_human_right")
    return kin.p[np.asarray([box.topology.link_index(n) for n in names])]


def _initial_state(
    sc: Scenario, robot: Model, mx: mjx.Model, setup: ctl.RobotSetup, gains: ctl.Gains, motion: Motion,
    psi0, ds, hands, idx: Indices,
):  # fmt: skip
    """A rollout's MJX model and data at its start: psi at ``psi0`` (the low end of the used range), the box
    level in the robot's hands (``hands``: their links), the welds set there, the box's mass with the payload
    and the joint damping. ``ds``: the joint path's extent ``setup.s2 - setup.s1``.

    Returns ``(mx, d, off, z_r0, p_box, m_box)``: the model and data, the (4, 3) handle offsets in the box
    frame, the robot's mean hand height (m), the box position (3,) (m) and the box's mass (kg).
    """
    dtype = setup.s1.dtype
    qj, vj = np.asarray(idx.qpos_joint), np.asarray(idx.qvel_joint)
    q0 = ctl.reference_configuration(robot, setup.s1 + psi0 * ds, setup.sole_p, setup.sole_R)
    kin0 = forward_kinematics(robot, q0)
    off = handle_offsets(sc.box)
    z_r0 = jnp.mean(kin0.p[hands, 2])
    p_box = jnp.mean(kin0.p[hands], 0) - jnp.mean(off[:2], 0)
    m_box = jnp.sum(sc.box.params.mass) + motion.payload
    bi = idx.box_body
    mx = mx.replace(
        eq_data=mx.eq_data.at[:4].set(weld_data(mx.eq_data, robot, q0, p_box)),
        body_mass=mx.body_mass.at[bi].set(m_box),
        body_inertia=mx.body_inertia.at[bi].multiply(m_box / jnp.sum(sc.box.params.mass)),
        dof_damping=mx.dof_damping.at[vj].set(ctl.damping(setup, gains)),
    )
    bq = idx.box_qpos
    qpos = mx.qpos0.at[:7].set(q0[:7]).at[qj].set(q0[7:])
    qpos = qpos.at[bq : bq + 3].set(p_box).at[bq + 3 : bq + 7].set(jnp.array([1.0, 0, 0, 0], dtype))
    d = mjx.make_data(mx).replace(qpos=qpos)
    return mx, d, off, z_r0, p_box, m_box


def _human_statics(rec: dict, sc: Scenario, human: Model, post: HumanPostures, scenes, off, cfg: SimConfig, n_ticks):
    """Human statics with the robot (every ``cfg.l5s1_every`` ticks): the human's own least-effort posture at the
    height where its hands hold the box for the weight it carries there, the simulated forces on its hands.

    Returns ``(l5s1_with, carried, violation)``: per evaluated tick the L5-S1 torque (N m), the mass the human
    carries (kg) and its posture's constraint violation.
    """
    _, hscene, htask = scenes
    sub = slice(0, n_ticks, cfg.l5s1_every)
    load_h = rec["z_hold"][sub] - off[2, 2]
    carried = jnp.sum(rec["force"][sub][:, :, 2], -1) / G

    def l5(h, m, F):
        q, violation = human_configuration(htask, human, sc.box, post, h, m)
        return human_l5s1_with_forces(hscene, human, q, -F), violation

    with_r, violation = jax.vmap(l5)(load_h, carried, rec["force"][sub])
    return with_r, carried, violation


def _rollout(sc: Scenario, mxs: mjx.Model, didx, hidx, gains: ctl.Gains, motion: Motion, *, cfg, idx, n_ticks, scenes):
    """One rollout of design ``didx`` with human ``hidx`` (indices into ``sc``), ``n_ticks`` control ticks:
    per tick the human's and the robot's hand heights, psi, the human's hand forces and the motor torque norm,
    and the human's L5-S1 with the robot (see :func:`simulator`)."""
    robot = index_model(sc.robots, didx)
    mx = batch_lib.take(mxs, didx)
    setup = jax.tree_util.tree_map(lambda x: x[didx, hidx], sc.setups)
    human = index_model(sc.humans, hidx)
    post = jax.tree_util.tree_map(lambda x: x[hidx], sc.postures)
    dtype = setup.s1.dtype
    qj, vj, aj = (np.asarray(x) for x in (idx.qpos_joint, idx.qvel_joint, idx.actuator_joint))
    hands = hand_indices(robot)
    rscene = scenes[0]
    ds = setup.s2 - setup.s1
    psi0 = jnp.asarray(gains.psi_lo, dtype)
    mx, d, off, z_r0, p_box, m_box = _initial_state(sc, robot, mx, setup, gains, motion, psi0, ds, hands, idx)
    bi, bq = idx.box_body, idx.box_qpos
    # the human's hand targets: the human-side handles where the robot holds them at the start, moved
    # vertically along the motion from the range's low end (the same path for every design)
    p_h0 = (p_box + off[2:]).at[:, 2].set(sc.start + off[2:, 2])  # (2, 3)
    w_h = cfg.human_share * m_box * G / 2
    # per-axis stiffness (x, y horizontal; z vertical) and damping (the damping scales with it)
    K = jnp.asarray([cfg.human_stiffness_horizontal] * 2 + [cfg.human_stiffness], dtype)
    D = cfg.human_damping * jnp.sqrt(K / cfg.human_stiffness)

    def human_force(d, t, prev):
        bpos, R = d.qpos[bq : bq + 3], quat_to_matrix(d.qpos[bq + 3 : bq + 7])
        p = bpos + off[2:] @ R.T
        v = (p - prev) / cfg.timestep
        dz, vz, _ = trajectory(motion, sc.start, t)
        p_t = p_h0.at[:, 2].add(dz)
        F = K * (p_t - p) + D * (jnp.zeros_like(p).at[:, 2].set(vz) - v)
        F = F.at[:, 2].add(w_h)
        wrench = jnp.concatenate([F.sum(0), jnp.cross(p - bpos, F).sum(0)])
        return F, wrench, p

    def physics(carry, k, tick, tau_base, kp):
        d, prev, F_acc, tau_acc = carry
        t = (tick * cfg.substeps + k) * cfg.timestep
        F, wrench, p = human_force(d, t, prev)
        tau = tau_base - kp * d.qpos[qj]
        d = d.replace(ctrl=jnp.zeros(mx.nu, dtype).at[aj].set(tau), xfrc_applied=d.xfrc_applied.at[bi].set(wrench))
        d = mjx.step(mx, d)
        tau_motor = tau - ctl.damping(setup, gains) * d.qvel[vj]
        return (d, p, F_acc + F / cfg.substeps, tau_acc + jnp.linalg.norm(tau_motor) / cfg.substeps), None

    def tick(carry, tick_i):
        d, state, prev, bad = carry
        t = tick_i * cfg.dt
        dz, _, _ = trajectory(motion, sc.start, t)
        z_h = jnp.mean(p_h0[:, 2]) + dz
        # MuJoCo's body poses lag the state by one step and are empty before the first one
        z_r = jnp.where(tick_i > 0, jnp.mean(d.xpos[np.asarray(idx.hand_bodies), 2]), z_r0)
        psi, psi_dot, _ = ctl.adjust(robot, setup, gains, state.psi, z_h, z_r, cfg.dt, hands)
        s_r, sd_r = setup.s1 + psi * ds, ds * psi_dot
        q_r = ctl.reference_configuration(robot, s_r, setup.sole_p, setup.sole_R)
        tau_ff = robot_feedforward(rscene, robot, q_r, (1 - cfg.human_share) * m_box * G / 2)
        s = d.qpos[qj]
        integral = state.integral + cfg.dt * (s_r - s)
        kp = gains.kp_scale * setup.kp
        tau_base = ctl.joint_torque(setup, gains, s_r, sd_r, tau_ff, integral, jnp.zeros_like(s))
        zero = jnp.zeros((), dtype)
        (d_new, prev_new, F, tau_n), _ = jax.lax.scan(
            lambda c, k: physics(c, k, tick_i, tau_base, kp), (d, prev, jnp.zeros((2, 3), dtype), zero),
            jnp.arange(cfg.substeps, dtype=dtype),
        )  # fmt: skip
        ok = jnp.isfinite(d_new.qpos).all() & jnp.isfinite(d_new.qvel).all()
        # freeze a rollout whose state went non-finite (its metrics are flagged, others untouched)
        d = jax.tree_util.tree_map(lambda a, b: jnp.where(ok, a, b), d_new, d)
        prev = jnp.where(ok, prev_new, prev)
        rec = dict(
            z_h=z_h, z_r=z_r, z_hold=jnp.mean(prev[:, 2]), psi=psi, force=jnp.where(ok, F, 0.0),
            tau_norm=jnp.where(ok, tau_n, 0.0),
        )  # fmt: skip
        return (d, ctl.ControlState(psi, integral), prev, bad | ~ok), rec

    state0 = ctl.ControlState(psi0, jnp.zeros_like(setup.s1))
    p_start = p_box + off[2:]
    carry0 = (d, state0, p_start, jnp.zeros((), bool))
    (_, _, _, bad), rec = jax.lax.scan(tick, carry0, jnp.arange(n_ticks, dtype=dtype))
    with_r, carried, violation = _human_statics(rec, sc, human, post, scenes, off, cfg, n_ticks)
    return dict(
        **rec, l5s1_with=with_r, carried=carried, posture_violation=jnp.max(violation), nonfinite=bad, box_mass=m_box
    )


def make_scenes(robot: Model, human: Model, box: Model, effort: str = "torque") -> tuple:
    """Static structures (host side, concrete models): the robot standing, the human standing, and the
    human-only lifting task whose constraints the human's interpolated postures are projected on."""
    return standing_scene(robot, "robot"), standing_scene(human, "human"), human_task(human, box, effort)


@functools.lru_cache(maxsize=8)
def simulator(cfg: SimConfig, idx: Indices, n_ticks: int, scenes: tuple):
    """Jitted batched rollout ``(scenario, mxs, design_index (B,), human_index (B,), gains (B,), motions (B,))
    -> dict`` of (B, ...) arrays (``mxs``: the designs' stacked MJX models)."""
    one = functools.partial(_rollout, cfg=cfg, idx=idx, n_ticks=n_ticks, scenes=scenes)
    return jax.jit(jax.vmap(one, in_axes=(None, None, 0, 0, 0, 0)))


def put_models(mjs) -> mjx.Model:
    """The designs' MuJoCo models stacked into one batched MJX model (leading axis: design)."""
    return batch_lib.stack_compiled(list(mjs))


def n_ticks_for(cfg: SimConfig, duration: float) -> int:
    if not duration > 0:
        raise CollabError(f"simulated duration must be positive, got {duration}")
    return int(np.ceil(duration / cfg.dt))


__all__ = ["SimConfig", "Motion", "Scenario", "build_mj", "simulator", "SOLES", "check_motions", "motion_duration"]
