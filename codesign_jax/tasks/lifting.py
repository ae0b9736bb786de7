"""Static lifting postures: robot and/or human holding a level load at a height, torques from statics.

The posture problem at one load height ``h`` (DESIGN.md §4):

* variables: each agent's posture ``z`` (:mod:`codesign_jax.tasks.posture`);
  the load is fixed level at ``(0, 0, h)`` (this fixes the scene's horizontal
  position and heading, which the physics does not care about);
* constraints: each sole flat on the ground, each hand on its handle;
  joint limits as bounds (switchable);
* cost: ``W1 ||tau_R||^2 + W2 ||tau_H||^2`` from the coupled statics;
* optionally an ergonomic requirement ``|tau_L5S1| <= limit`` on the human's
  lumbosacral torque, as an exact penalty ``W_L (max(0, |tau_L5S1| - limit))^2``
  (zero wherever the requirement holds, so it leaves such postures' cost alone).

The robot stands on the +x side of the load facing -x, the human on the -x
side facing +x. Every function here is pure JAX: postures for designs x
heights x humans x load masses are one ``vmap`` of
:func:`~codesign_jax.tasks.posture_solve.solve_postures` (the solves live there).
"""

from __future__ import annotations

import dataclasses
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from ..errors import CodesignError
from ..kinematics import forward_kinematics
from ..model import Model
from ..statics import StaticsResult, evaluate, lifting_scene
from ..statics.result import L5S1_JOINT
from ..statics.scene import assemble
from ..statics.scenes import HUMAN_FEET, HUMAN_HANDLES, HUMAN_HANDS, ROBOT_FEET, ROBOT_HANDLES, ROBOT_HANDS
from ..statics.tangents import agent_products, fast_primal, posture_jacobian
from .effort import EffortModel, posture_rows, posture_rows_jacobian, torque_rows, torques_from_rows
from .posture import (
    feet_flat_residual,
    frame_positions,
    posture_bounds,
    posture_size,
    posture_to_q,
    yaw_quaternion,
)
from .symmetry import Mirror, posture_mirror

TORQUE_SCALE = 100.0  # N m: torque unit seen by the posture solver
HAND_MODES = ("grasp", "height", "position")


@dataclasses.dataclass(frozen=True)
class LiftingWeights:
    """Cost weights of the paper: ``W1 ||tau_R||^2 + W2 ||tau_H||^2 + W3 (1 / z_CoM0)^2``."""

    robot: float = 1e5
    human: float = 1e10
    com: float = 1.0

    def __post_init__(self) -> None:
        for k in ("robot", "human", "com"):
            if not getattr(self, k) >= 0:
                raise CodesignError(f"lifting weight '{k}' must be >= 0, got {getattr(self, k)}")

    @property
    def scale(self) -> float:
        """Internal normalization of the cost: the largest weight times ``TORQUE_SCALE**2``,
        so that the solver sees torques in units of ``TORQUE_SCALE`` (residuals of order 1,
        comparable with constraint residuals in m)."""
        return max(self.robot, self.human, self.com, 1e-300) * TORQUE_SCALE**2


class PostureData(NamedTuple):
    """Traced inputs of one posture problem (any field may carry batch axes under vmap).

    ``l5s1_limit`` (N m) bounds the human's |L5-S1 torque| where the task has an
    ``l5s1_weight``; None or +inf: no bound.
    """

    robot: Model | None
    human: Model | None
    load: Model
    height: jax.Array
    l5s1_limit: jax.Array | None = None


@dataclasses.dataclass(frozen=True, eq=False)
class LiftingTask:
    """Static structure of a lifting posture problem (closed over by jitted solvers).

    Build with :func:`lifting_task`. ``agents`` lists the agents with postures, in
    the order their ``z`` blocks are concatenated. Compared and hashed by identity,
    so a task can be a static argument of ``jax.jit``.
    """

    scene: object
    agents: tuple[str, ...]
    sizes: tuple[int, ...]
    quat0: tuple[tuple[float, float, float, float], ...]
    lower: np.ndarray
    upper: np.ndarray
    weights: LiftingWeights
    feet: dict
    hands: dict
    handles: dict
    #: Weight W_L (same units as W1, W2) of the L5-S1 requirement's penalty; 0: no requirement
    #: (the residual then has no extra row).
    l5s1_weight: float = 0.0
    #: Left-right mirror map of ``z`` when every agent is symmetric (:mod:`.symmetry`), else None.
    mirror: Mirror | None = None
    #: The human's effort model (:mod:`.effort`); None: the paper's ``sum tau^2``.
    effort: EffortModel | None = None
    #: Gravity acceleration (m/s^2, magnitude, along -z); None: the statics' default.
    gravity: float | None = None
    #: How hands meet the load: ``grasp`` (on the load's handles, with contact forces),
    #: ``height`` (each hand frame at world height h, no other constraint on it, no load agent)
    #: or ``position`` (each hand at ``hand_points[agent][k] + (0, 0, h)``, no load agent).
    hand_mode: str = "grasp"
    #: {agent: ((x, y, z offset), ...)} per hand, for ``hand_mode="position"``.
    hand_points: dict | None = None
    #: {agent: height (m) of its foot frames}; None: the scene's ground height.
    foot_heights: dict | None = None

    @property
    def size(self) -> int:
        return int(sum(self.sizes))

    @property
    def scale(self) -> float:
        """Internal normalization of the cost (:attr:`LiftingWeights.scale` under the torque
        effort): the largest weight times the squared typical size of its rows, so that the
        solver sees residuals of order 1 whichever effort model weighs the human."""
        w = self.weights
        if self.effort is None or "human" not in self.agents:
            return w.scale
        return max(w.robot * TORQUE_SCALE**2, w.human * self.effort.unit**2, w.com, 1e-300)

    @property
    def has_load(self) -> bool:
        """True when the load is an agent of the scene (hands grasp it)."""
        return any(a.name == "load" for a in self.scene.agents)

    def _gravity(self, dtype):
        return None if self.gravity is None else jnp.asarray([0.0, 0.0, -self.gravity], dtype)

    def _effort_rows(self, name: str, tau, dtau, model):
        """An agent's torque rows (unweighted) and their Jacobian: the effort model's for the human."""
        if name != "human" or self.effort is None:
            return tau, dtau
        return torque_rows(self.effort, model, tau, dtau)

    def _posture_rows(self, qs) -> list:
        if self.effort is None or "human" not in self.agents or self.effort.rows_of_posture.size == 0:
            return []
        return [self._torque_weight("human") * posture_rows(self.effort, qs["human"][7:])]

    @property
    def limits_l5s1(self) -> bool:
        return self.l5s1_weight > 0 and "human" in self.agents

    def _l5s1_row(self, tau_l5s1, dtau_l5s1, data: PostureData):
        """The requirement's scaled residual row ``sqrt(W_L / scale) max(0, |t| - limit)`` and its gradient."""
        limit = jnp.inf if data.l5s1_limit is None else data.l5s1_limit
        k = float(np.sqrt(self.l5s1_weight / self.scale))
        excess = jnp.abs(tau_l5s1) - limit
        active = excess > 0
        row = k * jnp.where(active, excess, 0.0)
        grad = None if dtau_l5s1 is None else k * jnp.where(active, jnp.sign(tau_l5s1), 0.0) * dtau_l5s1
        return row[None], grad

    def split(self, z: jax.Array) -> dict[str, jax.Array]:
        """Per-agent posture blocks of ``z``."""
        out, off = {}, 0
        for name, n in zip(self.agents, self.sizes):
            out[name] = z[off : off + n]
            off += n
        return out

    def configurations(self, z: jax.Array, height: jax.Array) -> dict[str, jax.Array]:
        """{agent: q} for posture ``z`` with the load level at ``(0, 0, height)``."""
        qs = {
            name: posture_to_q(zi, jnp.asarray(q0, z.dtype))
            for (name, zi), q0 in zip(self.split(z).items(), self.quat0)
        }
        if self.has_load:
            one = jnp.ones((), z.dtype)
            zero = jnp.zeros((), z.dtype)
            qs["load"] = jnp.stack([zero, zero, height * one, one, zero, zero, zero])
        return qs

    def models(self, data: PostureData) -> dict[str, Model]:
        m = {"load": data.load} if self.has_load else {}
        if "robot" in self.agents:
            m["robot"] = data.robot
        if "human" in self.agents:
            m["human"] = data.human
        return m

    def statics(self, z: jax.Array, data: PostureData) -> StaticsResult:
        """Coupled statics at posture ``z``."""
        return evaluate(
            self.scene, self.models(data), self.configurations(z, data.height), gravity=self._gravity(z.dtype)
        )

    def residual_and_constraint(self, z: jax.Array, data: PostureData):
        """Scaled cost residual (n_tau,) and constraint residual (p,) of posture ``z``."""
        qs = self.configurations(z, data.height)
        models = self.models(data)
        kins = {name: forward_kinematics(models[name], qs[name]) for name in models}
        # No iterative refinement inside the optimizer: its regularization bias (torques
        # within about 1e-8 N m of the refined ones in float64) is far below the tolerance.
        res = evaluate(self.scene, models, qs, kinematics=kins, refine=0, gravity=self._gravity(z.dtype))
        r = [
            self._torque_weight(name) * self._effort_rows(name, res.torques(name), None, models[name])[0]
            for name in self.agents
        ]
        if self.limits_l5s1:
            r.append(self._l5s1_row(res.l5s1_torque, None, data)[0])
        r += self._posture_rows(qs)
        c = [
            self._agent_constraints(name, models[name], kins[name], data.load, kins.get("load"), data.height)
            for name in self.agents
        ]
        return jnp.concatenate(r), jnp.concatenate(c)

    def residual_torques(self, r: jax.Array, data: PostureData | None = None) -> dict[str, jax.Array]:
        """Each agent's joint torques (N m) read back from the scaled cost residual ``r`` of
        :meth:`residual_and_constraint` (its leading rows, one block per agent); ``data``
        (the problem's) is needed where the human's rows are strength-scaled."""
        tsl = self.scene.layout.torque_slices
        out, off = {}, 0
        for name in self.agents:
            n = tsl[name].stop - tsl[name].start
            w = self._torque_weight(name)
            if w == 0:
                raise CodesignError(f"the cost does not weigh the {name}'s torques: they cannot be read from it")
            rows = r[off : off + n] / w
            if name == "human" and self.effort is not None:
                rows = torques_from_rows(self.effort, None if data is None else data.human, rows)
            out[name] = rows
            off += n
        return out

    @property
    def weighs_every_agent(self) -> bool:
        """True when the cost weighs every agent's torques (:meth:`residual_torques` then works)."""
        return all(self._torque_weight(name) > 0 for name in self.agents)

    def _torque_weight(self, name: str) -> float:
        """Factor of an agent's torques in the scaled cost residual: ``sqrt(W / scale)``."""
        w = self.weights
        return float(np.sqrt((w.robot if name == "robot" else w.human) / self.scale))

    def _agent_constraints(self, name: str, model: Model, kin, load: Model | None, load_kin, height) -> jax.Array:
        """One agent's constraint residuals: soles flat on the ground, hands on their handles
        (or, per :attr:`hand_mode`, at height ``height`` or at their fixed points)."""
        ground = self.scene.ground_height if self.foot_heights is None else self.foot_heights[name]
        flat = feet_flat_residual(model, kin, self.feet[name], ground)
        hand = frame_positions(model, kin, self.hands[name])
        if self.hand_mode == "height":
            return jnp.concatenate([flat, hand[:, 2] - height])
        if self.hand_mode == "position":
            target = jnp.asarray(self.hand_points[name], hand.dtype) + jnp.stack(
                [jnp.zeros_like(height), jnp.zeros_like(height), height]
            ).astype(hand.dtype)
            return jnp.concatenate([flat, (hand - target).reshape(-1)])
        handle = frame_positions(load, load_kin, self.handles[name])
        return jnp.concatenate([flat, (hand - handle).reshape(-1)])

    def hand_rows(self) -> np.ndarray:
        """Indices of the hand constraints (hands on handles, at height h, or at their points) in
        the constraint residual of :meth:`residual_and_constraint`; the others keep the feet
        flat on the ground."""
        rows, off = [], 0
        for name in self.agents:
            n_feet = len(self.feet[name])
            n_hands = len(self.hands[name]) * (1 if self.hand_mode == "height" else 3)
            rows.append(np.arange(off + 3 * n_feet, off + 3 * n_feet + n_hands))
            off += 3 * n_feet + n_hands
        return np.concatenate(rows) if rows else np.zeros(0, np.int64)

    def residual_jacobian(self, z: jax.Array, data: PostureData, design=None):
        """``(r, c, J_r, J_c)`` of :meth:`residual_and_constraint`, structured (the solver's ``jacobian``).

        Each agent's kinematics is differentiated w.r.t. its own posture only, and the
        torques' tangents come from the KKT system with ``Q``'s tangent applied to fixed
        vectors (:mod:`codesign_jax.statics.tangents`) instead of forward mode through the
        whole statics: the same numbers as ``jax.jacfwd`` (test), several times cheaper.

        ``design = (pi, build)`` also differentiates w.r.t. the robot's design vector ``pi``
        (``build(pi)`` is the robot model; ``data.robot`` is then not used): the Jacobians'
        columns are ``[pi, z]``.
        """
        qs = self.configurations(z, data.height)
        models = self.models(data)
        if design is not None:
            pi, build = design
            models["robot"] = build(pi)
        kins = {name: forward_kinematics(models[name], qs[name]) for name in models}
        asm = assemble(self.scene, models, qs, kinematics=kins, gravity=self._gravity(z.dtype))
        primal = fast_primal(self.scene, asm.g, asm.Q, refine=0)
        variables = self.split(z)
        if design is not None:
            variables["robot"] = jnp.concatenate([pi, variables["robot"]])

        def terms(name, quat0):
            def fn(v):
                if design is not None and name == "robot":
                    model, z_agent = build(v[: pi.shape[0]]), v[pi.shape[0] :]
                else:
                    model, z_agent = models[name], v
                kin = forward_kinematics(model, posture_to_q(z_agent, jnp.asarray(quat0, z.dtype)))
                products = agent_products(self.scene, name, model, kin, primal.V, primal.f, self._gravity(z.dtype))
                return products, self._agent_constraints(name, model, kin, data.load, kins.get("load"), data.height)

            return fn

        fns = {name: terms(name, q0) for name, q0 in zip(self.agents, self.quat0)}
        dtau, extras = posture_jacobian(self.scene, asm.Q, primal, fns, variables)
        tsl = self.scene.layout.torque_slices
        r, Jr = [], []
        for name in self.agents:
            e, de = self._effort_rows(name, primal.tau[tsl[name]], dtau[tsl[name]], models[name])
            r.append(self._torque_weight(name) * e)
            Jr.append(self._torque_weight(name) * de)
        if self.limits_l5s1:
            i = tsl["human"].start + models["human"].topology.dof_index(L5S1_JOINT)
            row, grad = self._l5s1_row(primal.tau[i], dtau[i], data)
            r.append(row)
            Jr.append(grad[None])
        total = sum(int(v.shape[0]) for v in variables.values())
        posture = self._posture_rows(qs)
        if posture:
            # Rows linear in the human's joint positions z_H[6:]: a constant Jacobian block.
            col = sum(int(variables[a].shape[0]) for a in self.agents[: self.agents.index("human")]) + 6
            Jp = self._torque_weight("human") * posture_rows_jacobian(self.effort, z.dtype)
            r += posture
            Jr.append(jnp.zeros((Jp.shape[0], total), z.dtype).at[:, col : col + Jp.shape[1]].set(Jp))
        c, Jc, off = [], [], 0
        for name in self.agents:
            ci, Ji = extras[name]
            size = int(variables[name].shape[0])
            c.append(ci)
            Jc.append(jnp.zeros((ci.shape[0], total), z.dtype).at[:, off : off + size].set(Ji))
            off += size
        return jnp.concatenate(r), jnp.concatenate(c), jnp.concatenate(Jr, 0), jnp.concatenate(Jc, 0)

    def cost(self, z: jax.Array, data: PostureData) -> jax.Array:
        """The weighted torque cost ``W1 ||tau_R||^2 + W2 ||tau_H||^2`` (unscaled), plus the L5-S1
        requirement's penalty where the task has one."""
        return self.cost_and_constraint(z, data)[0]

    def cost_and_constraint(self, z: jax.Array, data: PostureData) -> tuple[jax.Array, jax.Array]:
        """:meth:`cost` and the constraint residual (p,) from one evaluation of the statics."""
        r, c = self.residual_and_constraint(z, data)
        return self.scale * jnp.sum(r * r), c


def lifting_task(
    robot: Model | None,
    human: Model | None,
    load: Model,
    *,
    weights: LiftingWeights = LiftingWeights(),
    joint_limits: bool = True,
    hand_dim: int = 3,
    l5s1_weight: float = 0.0,
    effort: str | EffortModel = "torque",
    gravity: float | None = None,
    hand_mode: str = "grasp",
    hand_points: tuple | None = None,
    human_hands: tuple[str, str] = HUMAN_HANDS,
    human_feet: tuple[str, str] | None = None,
    human_foot_height: float | None = None,
    human_limits: dict[str, tuple[float, float]] | None = None,
) -> LiftingTask:
    """The lifting posture task of a robot and/or a human holding ``load``.

    Models are used for their topologies and joint limits (batched models: the first member).
    ``l5s1_weight`` > 0 adds the requirement ``|tau_L5S1| <= PostureData.l5s1_limit`` as a
    penalty of that weight (N^-2 m^-2, like W1 and W2; 1e4 x W2 makes it all but exact).

    Human options (defaults: the paper's lifting problem, today's behaviour):

    * ``effort``: the human's effort model, a name of :data:`.effort.EFFORT_MODELS`
      (``torque``, the paper's ``sum tau^2``; ``strength``; ``discomfort``) or an
      :class:`.effort.EffortModel`. Under ``strength`` the human term of the cost is
      ``W2 sum (tau_i / tau_max,i)^2`` (unitless squares), so W2 weighs it against the
      robot's ``W1 ||tau_R||^2`` on another scale than under ``torque``.
    * ``gravity`` (m/s^2): gravity's magnitude; None: the statics' default (9.81).
    * ``hand_mode``: ``grasp`` (hands on the load's handles, with contact forces);
      ``height`` (each hand frame at world height h only; no load agent, ``load`` is
      ignored and may be None); ``position`` (hand k of each agent at
      ``hand_points[k] + (0, 0, h)``, no load agent). Only a human-only task may leave
      ``grasp``.
    * ``human_hands``: the human's grasp frames (``LeftHandCOM``/``RightHandCOM`` or the
      wrist frames ``LeftHand``/``RightHand``).
    * ``human_feet``, ``human_foot_height``: frames held flat at that height (m) instead
      of the soles on the ground (the paper's toe frames at -0.065 m).
    * ``human_limits``: {joint name: (lower, upper)} rad replacing the model's limits.
    """
    from .effort import human_effort

    _check_task_options(robot, human, l5s1_weight, hand_mode, hand_points, gravity)
    feet_h = human_feet or HUMAN_FEET
    scene = lifting_scene(
        robot, human, load if hand_mode == "grasp" else None, hand_dim=hand_dim, human_hands=tuple(human_hands)
    )
    agents, sizes, quat0, lows, highs, members = [], [], [], [], [], []
    for name, model, yaw in (("robot", robot, np.pi), ("human", human, 0.0)):
        if model is None:
            continue
        if model.batch_shape:
            from ..model import index_model

            model = index_model(model, (0,) * len(model.batch_shape))
        agents.append(name)
        members.append(model)
        sizes.append(posture_size(model))
        quat0.append(tuple(float(v) for v in yaw_quaternion(yaw)))
        lo, hi = posture_bounds(model, joint_limits)
        if name == "human" and human_limits:
            _replace_limits(lo, hi, model.topology.dof_names, human_limits, joint_limits)
        lows.append(lo)
        highs.append(hi)
    return LiftingTask(
        scene=scene,
        agents=tuple(agents),
        sizes=tuple(sizes),
        quat0=tuple(quat0),
        lower=np.concatenate(lows),
        upper=np.concatenate(highs),
        weights=weights,
        feet={"robot": ROBOT_FEET, "human": tuple(feet_h)},
        hands={"robot": ROBOT_HANDS, "human": tuple(human_hands)},
        handles={"robot": ROBOT_HANDLES, "human": HUMAN_HANDLES},
        l5s1_weight=float(l5s1_weight),
        mirror=posture_mirror(members),
        effort=_effort_model(effort, human, human_effort),
        gravity=None if gravity is None else float(gravity),
        hand_mode=hand_mode,
        hand_points=None if hand_points is None else {"human": tuple(tuple(map(float, p)) for p in hand_points)},
        foot_heights=None if human_foot_height is None else {"human": float(human_foot_height), "robot": 0.0},
    )


def _check_task_options(robot, human, l5s1_weight, hand_mode, hand_points, gravity) -> None:
    from ..errors import CodesignError

    if not l5s1_weight >= 0:
        raise CodesignError(f"l5s1_weight must be >= 0, got {l5s1_weight}")
    if l5s1_weight > 0 and human is None:
        raise CodesignError("l5s1_weight needs a human in the task")
    if hand_mode not in HAND_MODES:
        raise CodesignError(f"hand_mode must be one of {', '.join(HAND_MODES)}, got '{hand_mode}'")
    if hand_mode != "grasp" and (robot is not None or human is None):
        raise CodesignError(f"hand_mode '{hand_mode}' is for a human-only task")
    if hand_mode == "position" and (hand_points is None or np.shape(hand_points) != (2, 3)):
        raise CodesignError("hand_mode 'position' needs hand_points: two (x, y, z offset) points (m)")
    if gravity is not None and not (np.isfinite(gravity) and gravity > 0):
        raise CodesignError(f"gravity must be a positive number (m/s^2), got {gravity}")


def _replace_limits(lo, hi, dof_names, limits: dict, apply: bool) -> None:
    """Write ``limits`` ({joint: (lower, upper)} rad) into a posture's bounds (in place, when ``apply``)."""
    from ..errors import CodesignError

    for joint, (a, b) in limits.items():
        if joint not in dof_names:
            raise CodesignError(f"joint limits given for '{joint}', which is not a joint of the human model")
        if not a <= b:
            raise CodesignError(f"joint '{joint}': lower limit {a} above upper limit {b}")
        if apply:
            lo[6 + dof_names.index(joint)], hi[6 + dof_names.index(joint)] = a, b


def _effort_model(effort, human, build):
    """The task's effort model: None for the paper's torque effort (today's residual, bit for bit)."""
    if isinstance(effort, EffortModel):
        return None if effort == build("torque", _member(human)) else effort
    if human is None:
        if effort != "torque":
            raise CodesignError(f"effort model '{effort}' needs a human in the task")
        return None
    model = build(effort, _member(human))
    return None if model.kind == "torque" else model


def _member(model: Model) -> Model:
    if model.batch_shape:
        from ..model import index_model

        return index_model(model, (0,) * len(model.batch_shape))
    return model


def nominal_posture(task: LiftingTask, data: PostureData) -> jax.Array:
    """A starting posture: each agent upright at the neutral joints, feet on the ground,
    standing an arm's length from its side of the load (traced; works under vmap)."""
    blocks = []
    for name in task.agents:
        model = data.robot if name == "robot" else data.human
        q = model.neutral()
        kin = forward_kinematics(model, q)
        sole = kin.p[model.topology.link_index(task.feet[name][0]), 2]
        hand = kin.p[model.topology.link_index(task.hands[name][0])]
        reach = jnp.abs(hand[2] - kin.p[0, 2]) * 0.6 + 0.05
        side = 1.0 if name == "robot" else -1.0
        z = jnp.zeros(posture_size(model), q.dtype)
        ground = 0.0 if task.foot_heights is None else task.foot_heights[name]
        z = z.at[0].set(side * (0.25 + reach)).at[2].set(ground - sole)
        blocks.append(z)
    return jnp.concatenate(blocks)
