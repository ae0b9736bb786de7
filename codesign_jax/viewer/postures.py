"""Agents of the viewer's scene and posture providers: who stands where, at which joint angles.

A *posture provider* is a callable ``(design_vector, height, human_index) -> dict``
returning, per agent name (``"robot"``, ``"human"``, ``"box"``), its configuration
``q``, plus optionally:

* ``"torques"``: ``{agent: (num_dofs,) array or {joint name: N m}}``;
* ``"foot_wrenches"``: ``{agent: {sole frame: (6,) [force (N); torque (N m)]}}``, the
  wrench the ground applies, world axes, about the sole frame's origin;
* ``"models"``: ``{agent: Model}`` when the provider's models differ from the viewer's;
* ``"solved"`` (bool) and ``"label"`` (str), shown in the GUI.

:class:`NeutralPostures` is the fallback when no solver is available: the
neutral postures, robot and human facing each other on either side of the load,
feet on the ground; its torques are each agent's feet-only statics (no load
coupling). It says so in its label.
"""

from __future__ import annotations

import dataclasses
import functools
from collections.abc import Callable, Sequence
from typing import Any

import jax.numpy as jnp
import numpy as np

from ..config import SweepConfig
from ..design import DesignSpace
from ..errors import ModelError
from ..model import Model
from ..precision import precise_jit
from ..robot_metrics import standing_statics
from ..robots.box import box_load

Provider = Callable[[np.ndarray, float, int], dict[str, Any]]
YAW_PI = np.array([0.0, 0.0, 0.0, 1.0])  # (w, x, y, z): half a turn about z


@dataclasses.dataclass(frozen=True)
class AgentSpec:
    """Names the viewer needs to draw an agent's markers.

    Attributes:
        name: agent name (key of the provider's dict).
        soles: sole (foot contact) frames, left then right.
        foot_links: links whose box visuals make up the feet (support polygon).
        color: RGB marker colour (0-255).
    """

    name: str
    soles: tuple[str, ...]
    foot_links: tuple[str, ...]
    color: tuple[int, int, int]


ROBOT = AgentSpec(
    "robot", ("l_sole", "r_sole"), ("l_foot_front", "l_foot_rear", "r_foot_front", "r_foot_rear"), (220, 60, 40)
)
HUMAN = AgentSpec("human", ("LeftSole", "RightSole"), ("LeftFoot", "RightFoot"), (40, 110, 220))


@dataclasses.dataclass(frozen=True)
class HumanChoice:
    """One human of the selector: a label and a builder (called once, then cached)."""

    label: str
    build: Callable[[], Model]


def viewer_config(config: SweepConfig) -> SweepConfig:
    """The lifting problem the viewer solves for a sweep's candidates: the sweep's own configuration
    (task kind ``lifting``), with the paper's load heights where the sweep has none and the paper's
    subject 04 where it has no humans (a robot-only screen)."""
    from ..paper import HEIGHTS, SUBJECT

    humans, task = config.humans, config.task
    if humans.count == 0:
        humans = dataclasses.replace(humans, subjects=(SUBJECT,))
    task = dataclasses.replace(task, kind="lifting", heights=task.heights or HEIGHTS)
    return dataclasses.replace(config, humans=humans, task=task)


def humans_from_config(config: SweepConfig, reference_dir=None) -> tuple[SweepConfig, list[HumanChoice]]:
    """The viewer's lifting configuration (:func:`viewer_config`) with its humans as they can be built
    here, and the human selector's entries: the sweep's humans, built the way the sweep built them.

    Reference subjects (``humans.subjects``) are read from the reference folder, found the way every
    command finds it (``reference_dir``, ``$CODESIGN_REFERENCE_DIR``, the default places); where it is
    not found, they are generated from their height and mass and the label says so
    (:func:`codesign_jax.problem.builders.resolve_humans`). A sweep without humans gets the paper's
    subject 04, labelled as not the sweep's.
    """
    from ..problem.builders import build_human, human_specs, resolve_humans
    from ..robots.human import REFERENCE_SUBJECTS

    none_given = config.humans.count == 0
    config = viewer_config(config)
    configured = config.humans
    humans, _ = resolve_humans(configured, reference_dir)
    config = dataclasses.replace(config, humans=humans)
    suffix = ", the paper's: the sweep has no humans" if none_given else ""
    # Subjects generated because their reference files were not found (not configured as generated).
    from_subjects = set(configured.subjects) - set(humans.subjects) - set(configured.generated)
    out = []
    for label, spec in human_specs(humans):
        # Display models (JAX's default precision); the posture solver scores the problem's own.
        build = functools.partial(build_human, spec, reference_dir)
        if "subject" in spec:
            text = f"subject {spec['subject']:02d} (reference{suffix})"
        elif label.startswith("gs") and int(label[2:]) in from_subjects:
            s = int(label[2:])
            sub = REFERENCE_SUBJECTS[s]
            text = f"subject {s:02d}'s size, generated ({sub.height_m:.2f} m, {sub.mass_kg:.1f} kg; no reference folder{suffix})"
        else:
            text = f"{label} (generated, {spec['height']:.2f} m, {spec['mass']:.1f} kg)"
        out.append(HumanChoice(text, build))
    return config, out


# ---- feet-only statics (fallback torques) ------------------------------------------------
def feet_statics(model: Model, q: np.ndarray, soles: Sequence[str]) -> tuple[np.ndarray, np.ndarray]:
    """Minimum-norm joint torques of an agent standing on its soles (no other contact).

    :func:`codesign_jax.robot_metrics.standing_statics` of the agent's gravity vector and
    6D sole Jacobians at ``q`` (the screen sweep's standing torques at the zero posture).

    Returns:
        tau (num_dofs,) in N m, and the ground wrenches (len(soles), 6)
        ``[force; torque about the sole origin]`` in world axes.
    """
    from .scene import agent_terms, sole_frames

    if tuple(soles) != sole_frames(model.topology):
        raise ModelError(
            f"model '{model.topology.name}': feet statics needs the sole frames {sole_frames(model.topology) or 'l_sole/r_sole or LeftSole/RightSole'}, got {tuple(soles)}"
        )
    _, _, g, Jc = agent_terms(model, q)
    tau, f = _standing_statics(jnp.asarray(g, model.params.mass.dtype), jnp.asarray(Jc, model.params.mass.dtype))
    return np.asarray(tau, float), np.asarray(f, float)


_standing_statics = precise_jit(standing_statics)


# ---- the neutral provider --------------------------------------------------------------------
def _place(model: Model, soles: Sequence[str], quat: np.ndarray, sole_x: float) -> np.ndarray:
    """Neutral q with base orientation ``quat``, soles on z = 0 and their midpoint at x = sole_x, y = 0."""
    from .scene import kinematics

    q = np.zeros(model.topology.nq)
    q[3:7] = quat
    kin = kinematics(model, q)
    idx = [model.topology.link_index(s) for s in soles]
    mid = np.asarray(kin.p, float)[idx].mean(axis=0)
    q[:3] += np.array([sole_x, 0.0, 0.0]) - mid
    q[2] -= float(np.asarray(kin.p, float)[idx, 2].min() - mid[2])
    return q


class NeutralPostures:
    """Fallback provider: neutral postures facing each other around the load (not solved).

    The robot stands on the +x side of the load facing -x (its handles are at
    +x in the box frame), the human on the -x side facing +x, both with their
    soles on the ground ``gap`` metres beyond the handles; the box centre is at
    the chosen height. Torques and foot wrenches are each agent's feet-only
    statics (:func:`feet_statics`), not the coupled lift.
    """

    solved = False
    label = "not solved: neutral postures around the load; torques are feet-only statics without the load"

    def __init__(self, design_space: DesignSpace, humans: Sequence[HumanChoice], gap: float = 0.3) -> None:
        self.design_space = design_space
        self.humans = list(humans)
        self.gap = float(gap)
        self.box = box_load()
        self._human_models: dict[int, Model] = {}
        self._apply = precise_jit(design_space.apply_model)

    def robot_model(self, design: np.ndarray) -> Model:
        return self._apply(jnp.asarray(design, dtype=self.design_space.model.params.mass.dtype))

    def human_model(self, index: int) -> Model:
        if index not in self._human_models:
            self._human_models[index] = self.humans[index].build()
        return self._human_models[index]

    def __call__(self, design: np.ndarray, height: float, human_index: int) -> dict[str, Any]:
        robot, human = self.robot_model(design), self.human_model(human_index)
        handle_x = float(np.asarray(self.box.params.joint_pos)[1, 0])
        q_robot = _place(robot, ROBOT.soles, YAW_PI, handle_x + self.gap)
        q_human = _place(human, HUMAN.soles, np.array([1.0, 0.0, 0.0, 0.0]), -handle_x - self.gap)
        q_box = np.array([0.0, 0.0, float(height), 1.0, 0.0, 0.0, 0.0])
        out: dict[str, Any] = {"robot": q_robot, "human": q_human, "box": q_box, "torques": {}, "foot_wrenches": {}}
        out["models"] = {"robot": robot, "human": human, "box": self.box}
        for spec, model, q in ((ROBOT, robot, q_robot), (HUMAN, human, q_human)):
            tau, f = feet_statics(model, q, spec.soles)
            out["torques"][spec.name] = tau
            out["foot_wrenches"][spec.name] = dict(zip(spec.soles, f))
        out["solved"], out["label"] = self.solved, self.label
        return out


def torque_vector(model: Model, value: Any) -> np.ndarray | None:
    """A provider's torques of one agent as a (num_dofs,) array (None when absent or mismatched)."""
    if value is None:
        return None
    topo = model.topology
    if isinstance(value, dict):
        out = np.full(topo.num_dofs, np.nan)
        for name, v in value.items():
            if name in topo.dof_names:
                out[topo.dof_index(name)] = float(v)
        return out
    arr = np.asarray(value, dtype=float).reshape(-1)
    return arr if arr.shape == (topo.num_dofs,) else None
