"""Human effort models: how the modelled person picks a posture (docs/ergonomics.md).

The posture solver is a least-squares solver, so every effort model is a vector of
residual rows ``e`` whose squared norm is the effort:

* ``torque`` (the paper's): ``e_i = tau_i`` (N m), effort ``sum tau_i^2``;
* ``strength``: ``e_i = tau_i / tau_max,i`` with each joint's (and, where the
  literature gives it, each direction's) strength ``tau_max,i`` of a reference
  adult (:data:`STRENGTH_TABLE`), scaled to the subject by
  ``(m / M_REF) (H / H_REF)`` (body mass and stature); effort
  ``sum (tau_i / tau_max,i)^2``;
* ``discomfort``: the rows of ``torque`` or ``strength`` plus one row
  ``sqrt(w_i) (q_i - q_neutral,i) / range_i`` per weighted joint, effort
  ``sum (...)^2 + sum w_i ((q_i - q_neutral,i) / range_i)^2`` (the weights are in
  the base effort's units: N^2 m^2 for ``torque``, unitless for ``strength``).

An :class:`EffortModel` holds only static numbers (hashable, so a task holding one
can be a static argument of ``jax.jit``); the subject's mass and stature are read
from the traced model, so one model serves a stacked population. Every function
is pure JAX (vmap over the model and the torques for batches).
"""

from __future__ import annotations

import dataclasses
import re

import jax
import jax.numpy as jnp
import numpy as np

from ..choices import EFFORT_MODELS as EFFORT_REGISTRY
from ..errors import CodesignError
from ..model import Model

#: The effort models' names (the registry :data:`codesign_jax.choices.EFFORT_MODELS`).
EFFORT_MODELS = tuple(EFFORT_REGISTRY)
#: The reference adult the strength table is for: body mass (kg) and stature (m).
M_REF, H_REF = 75.0, 1.75

# Strength of the reference adult per joint (N m): (pattern of the joint name,
# strength against tau > 0, strength against tau < 0, source key of docs/ergonomics.md).
# Sign conventions of the human models (every axis +x, +y or +z of its parent): spine
# roty > 0 bends the trunk forward, so tau < 0 is a trunk extension torque; hip roty < 0
# flexes the hip (tau > 0 extends it); knee roty > 0 flexes the knee (tau < 0 extends it);
# ankle roty > 0 is plantar flexion (tau > 0 a plantar-flexion torque).
STRENGTH_TABLE = (
    (r"j(L5S1|L4L3|L1T12|T9T8|T1C7)_roty", 145.0, 232.0, "trunk"),
    (r"j(Left|Right)C7Shoulder_rotx", 48.0, 48.0, "shoulder-add"),
    (r"j(Left|Right)Shoulder_roty", 70.0, 70.0, "shoulder-flex"),
    (r"j(Left|Right)Shoulder_rot[xz]", 48.0, 48.0, "shoulder-add"),
    (r"j(Left|Right)Elbow_roty", 70.0, 70.0, "elbow"),
    (r"j(Left|Right)Elbow_rotz", 10.0, 10.0, "forearm"),
    (r"j(Left|Right)Wrist_rot[xz]", 10.0, 10.0, "wrist"),
    (r"j(Left|Right)Hip_roty", 200.0, 150.0, "hip"),
    (r"j(Left|Right)Hip_rot[xz]", 150.0, 150.0, "hip"),
    (r"j(Left|Right)Knee_roty", 105.0, 240.0, "knee"),
    (r"j(Left|Right)Ankle_roty", 150.0, 40.0, "ankle"),
    (r"j(Left|Right)Ankle_rot[xz]", 30.0, 30.0, "ankle"),
)
#: Fallback strength (N m) of a joint no pattern of :data:`STRENGTH_TABLE` names.
DEFAULT_STRENGTH = 50.0

#: Discomfort stiffness (N m per rad of deviation from neutral) of the trunk and leg joints:
#: leaving the neutral posture by 1 rad costs as much effort as ``DISCOMFORT_STIFFNESS`` N m
#: of torque at that joint (arms, wrists and neck-free joints are not weighted).
DISCOMFORT_STIFFNESS = 150.0
DISCOMFORT_JOINTS = r"j(L5S1|L4L3|L1T12|T9T8|T1C7)_roty|j(Left|Right)(Hip|Knee|Ankle)_rot[xyz]"


@dataclasses.dataclass(frozen=True)
class EffortModel:
    """Static description of an effort model over an agent's ``D`` joints.

    Attributes:
        kind: one of :data:`EFFORT_MODELS`.
        strength: ``"none"`` (rows are torques, N m) or ``"scaled"`` (rows are
            ``tau / tau_max``); ``torque`` is ``none``, ``strength`` is ``scaled``,
            ``discomfort`` either (its base).
        tau_pos, tau_neg: (D,) reference-adult strengths (N m) against positive and
            negative torques; all ones with ``strength="none"``.
        scale_to_subject: multiply the strengths by ``(m / M_REF) (H / H_REF)`` of the
            traced model (False: use them as given, e.g. all ones in tests).
        weights: (D,) discomfort weights ``w_i`` in the base effort's units (zeros: no row).
        neutral: (D,) neutral joint positions (rad).
        ranges: (D,) joint ranges (rad) the deviations are divided by.
    """

    kind: str
    strength: str
    tau_pos: tuple[float, ...]
    tau_neg: tuple[float, ...]
    scale_to_subject: bool = True
    weights: tuple[float, ...] = ()
    neutral: tuple[float, ...] = ()
    ranges: tuple[float, ...] = ()

    def __post_init__(self) -> None:
        if self.kind not in EFFORT_MODELS:
            raise CodesignError(f"unknown effort model '{self.kind}'; choose one of {', '.join(EFFORT_MODELS)}")
        if self.strength not in ("none", "scaled"):
            raise CodesignError(f"effort strength must be 'none' or 'scaled', got '{self.strength}'")
        D = len(self.tau_pos)
        if len(self.tau_neg) != D or any(not t > 0 for t in self.tau_pos + self.tau_neg):
            raise CodesignError("effort strengths must be positive, one per joint and direction")
        for name in ("weights", "neutral", "ranges"):
            if len(getattr(self, name)) not in (0, D):
                raise CodesignError(f"effort {name}: {len(getattr(self, name))} values for {D} joints")
        if any(w < 0 for w in self.weights) or any(not r > 0 for r in self.ranges):
            raise CodesignError("discomfort weights must be >= 0 and joint ranges > 0")

    @property
    def size(self) -> int:
        return len(self.tau_pos)

    @property
    def rows_of_posture(self) -> np.ndarray:
        """Indices of the joints with a discomfort row (static)."""
        return np.flatnonzero(np.asarray(self.weights, float) > 0) if self.weights else np.zeros(0, int)

    @property
    def unit(self) -> float:
        """Typical size of one torque row: N m-sized for ``none``, ~1 for ``scaled`` (solver scaling only)."""
        return 100.0 if self.strength == "none" else 1.0


def torque_effort(D: int) -> EffortModel:
    """The paper's effort ``sum tau_i^2`` over ``D`` joints."""
    return EffortModel("torque", "none", (1.0,) * D, (1.0,) * D, scale_to_subject=False)


def strength_table(dof_names) -> tuple[tuple[float, ...], tuple[float, ...]]:
    """Reference-adult strengths (tau_pos, tau_neg) in N m for each joint name."""
    pos, neg = [], []
    for name in dof_names:
        for pattern, p, n, _ in STRENGTH_TABLE:
            if re.fullmatch(pattern, name):
                pos.append(p)
                neg.append(n)
                break
        else:
            pos.append(DEFAULT_STRENGTH)
            neg.append(DEFAULT_STRENGTH)
    return tuple(pos), tuple(neg)


def human_effort(kind: str, model: Model, *, base: str = "strength", stiffness: float = DISCOMFORT_STIFFNESS):
    """The effort model ``kind`` for a human model's joints (static numbers read from ``model``).

    ``base`` (``"torque"`` or ``"strength"``) is the torque part of ``discomfort``.
    Discomfort: neutral posture ``q = 0`` (upright stance, arms hanging, the models'
    zero configuration), ranges from ``model``'s joint limits, weights
    ``w_i = (stiffness range_i / tau_bar,i)^2`` on the trunk and leg joints
    (:data:`DISCOMFORT_JOINTS`), with ``tau_bar,i`` the mean of the joint's two
    reference strengths under a ``strength`` base and 1 N m under ``torque``: a
    deviation of ``d`` rad costs as much as ``stiffness * d`` N m at that joint.
    """
    topo = model.topology
    D = topo.num_dofs
    if kind not in EFFORT_MODELS:
        raise CodesignError(f"unknown effort model '{kind}'; choose one of {', '.join(EFFORT_MODELS)}")
    if base not in ("torque", "strength"):
        raise CodesignError(f"discomfort base must be 'torque' or 'strength', got '{base}'")
    if kind == "torque":
        return torque_effort(D)
    pos, neg = strength_table(topo.dof_names)
    if kind == "strength":
        return EffortModel("strength", "scaled", pos, neg)
    lower = np.asarray(model.params.lower, float).reshape(-1, D)[0]
    upper = np.asarray(model.params.upper, float).reshape(-1, D)[0]
    ranges = np.where(np.isfinite(upper - lower) & (upper > lower), upper - lower, 2 * np.pi)
    weighted = np.array([bool(re.fullmatch(DISCOMFORT_JOINTS, n)) for n in topo.dof_names])
    tau_bar = 0.5 * (np.asarray(pos) + np.asarray(neg)) if base == "strength" else np.ones(D)
    w = np.where(weighted, (stiffness * ranges / tau_bar) ** 2, 0.0)
    strength = "scaled" if base == "strength" else "none"
    if base == "torque":
        pos = neg = (1.0,) * D
    return EffortModel(
        "discomfort",
        strength,
        pos,
        neg,
        scale_to_subject=base == "strength",
        weights=tuple(float(v) for v in w),
        neutral=(0.0,) * D,
        ranges=tuple(float(v) for v in ranges),
    )


def subject_scale(model: Model) -> jax.Array:
    """``(m / M_REF) (H / H_REF)`` of a human model: body mass (sum of link masses, kg) and
    stature (sole to head top at the zero posture, m), traced from its parameters."""
    topo, p = model.topology, model.params
    mass = jnp.sum(p.mass)
    head, foot = topo.link_index("Head"), topo.link_index("LeftFoot")

    def chain(i):  # links from the base to i (static)
        out = []
        while i > 0:
            out.append(i)
            i = topo.parents[i]
        return np.asarray(out, int)

    # At the zero posture joint frames are unrotated: a link's height is the sum of its
    # ancestors' joint offsets (the same rule as the human generator's stature).
    z_head = jnp.sum(p.joint_pos[chain(head), 2]) + p.visual_pos[head, 2] + p.visual_size[head, 0]
    z_sole = jnp.sum(p.joint_pos[chain(foot), 2]) + p.visual_pos[foot, 2] - 0.5 * p.visual_size[foot, 2]
    return (mass / M_REF) * ((z_head - z_sole) / H_REF)


def strengths(effort: EffortModel, model: Model | None, tau: jax.Array) -> jax.Array:
    """(D,) strength ``tau_max,i`` (N m) that divides each torque: the direction's figure
    (``tau >= 0``: ``tau_pos``), scaled to the subject where the model says so."""
    pos = jnp.asarray(effort.tau_pos, tau.dtype)
    neg = jnp.asarray(effort.tau_neg, tau.dtype)
    t = jnp.where(tau >= 0, pos, neg)
    if effort.strength == "scaled" and effort.scale_to_subject:
        if model is None:
            raise CodesignError("a subject-scaled effort model needs the human model")
        t = t * subject_scale(model).astype(tau.dtype)
    return t


def torque_rows(effort: EffortModel, model: Model | None, tau: jax.Array, dtau: jax.Array | None = None):
    """The torque rows ``tau / tau_max`` (D,) and, given ``dtau`` (D, P), their Jacobian (D, P).

    The strength depends on the sign of ``tau`` only, so the row is continuous and its
    derivative is ``dtau / tau_max`` on each side of 0."""
    if effort.strength == "none":
        return tau, dtau
    s = strengths(effort, model, tau)
    return tau / s, None if dtau is None else dtau / s[:, None]


def torques_from_rows(effort: EffortModel, model: Model | None, rows: jax.Array) -> jax.Array:
    """Inverse of :func:`torque_rows` (the rows keep the torques' signs)."""
    if effort.strength == "none":
        return rows
    return rows * strengths(effort, model, rows)


def posture_rows(effort: EffortModel, q: jax.Array) -> jax.Array:
    """Discomfort rows ``sqrt(w_i) (q_i - q_neutral,i) / range_i`` (K,) of the weighted joints
    (K = 0 for ``torque`` and ``strength``); ``q`` (D,) joint positions (rad)."""
    idx = effort.rows_of_posture
    if idx.size == 0:
        return jnp.zeros((0,), q.dtype)
    return _posture_gain(effort, q.dtype) * (q[idx] - jnp.asarray(np.asarray(effort.neutral)[idx], q.dtype))


def posture_rows_jacobian(effort: EffortModel, dtype) -> jax.Array:
    """(K, D) constant Jacobian of :func:`posture_rows` w.r.t. the joint positions."""
    idx = effort.rows_of_posture
    J = jnp.zeros((idx.size, effort.size), dtype)
    return J.at[jnp.arange(idx.size), idx].set(_posture_gain(effort, dtype))


def _posture_gain(effort: EffortModel, dtype) -> jax.Array:
    idx = effort.rows_of_posture
    w, r = np.asarray(effort.weights)[idx], np.asarray(effort.ranges)[idx]
    return jnp.asarray(np.sqrt(w) / r, dtype)


def effort_value(effort: EffortModel, model: Model | None, tau: jax.Array, q: jax.Array) -> jax.Array:
    """The effort (scalar) of joint torques ``tau`` (D,) at joint positions ``q`` (D,)."""
    e = torque_rows(effort, model, tau)[0]
    p = posture_rows(effort, q)
    return jnp.sum(e * e) + jnp.sum(p * p)
