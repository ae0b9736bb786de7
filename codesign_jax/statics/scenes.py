"""Ready-made scenes: the paper's robot-human-box lift, a human alone, a robot alone."""

from __future__ import annotations

import numpy as np

from ..model import Model, index_model
from ..robots.stickbot import SOLE_SIZE
from .scene import Agent, GraspContact, GroundContact, Scene, SceneError

#: Default frame names: feet (sole frames), hands (grasp frames) and the load's handles.
ROBOT_FEET = ("l_sole", "r_sole")
ROBOT_HANDS = ("l_hand_frame", "r_hand_frame")
HUMAN_FEET = ("LeftSole", "RightSole")
HUMAN_HANDS = ("LeftHandCOM", "RightHandCOM")
# The robot faces the human across the box (towards -x), so its left hand holds the handle at box -y,
# which the box names "right" (its names follow the box frame: left = +y).
ROBOT_HANDLES = ("handle_robot_right", "handle_robot_left")
HUMAN_HANDLES = ("handle_human_left", "handle_human_right")


def foot_size(model: Model, sole_frame: str) -> tuple[float, float]:
    """(length, width) of the box visual of the link that carries ``sole_frame`` (e.g. a human foot)."""
    topo = model.topology
    i = topo.link_index(sole_frame)
    link = topo.parents[i] if topo.visual_shapes[i] != "box" else i
    if link < 0 or topo.visual_shapes[link] != "box":
        raise SceneError(
            f"model '{topo.name}': the link carrying frame '{sole_frame}' has no box visual to read a foot size from"
        )
    p = model.params
    size = np.asarray(p.visual_size[link], dtype=float)
    # Project the box onto the sole frame's x-y plane (foot boxes are axis-aligned with it).
    R = (
        np.asarray(p.joint_rot[i], dtype=float).T @ np.asarray(p.visual_rot[link], dtype=float)
        if link != i
        else np.eye(3)
    )
    ext = np.abs(R) @ size
    return float(ext[0]), float(ext[1])


def _feet(agent: str, frames, sizes) -> list[GroundContact]:
    sides = ("left", "right")
    return [GroundContact(f"{agent}_{s}_foot", agent, fr, sz) for s, fr, sz in zip(sides, frames, sizes)]


def _hands(agent: str, frames, load: str, handles, dim: int) -> list[GraspContact]:
    sides = ("left", "right")
    return [GraspContact(f"{agent}_{s}_hand", agent, fr, load, h, dim) for s, fr, h in zip(sides, frames, handles)]


def lifting_scene(
    robot: Model | None,
    human: Model | None,
    load: Model | None,
    *,
    hand_dim: int = 3,
    ground_height: float = 0.0,
    robot_feet=ROBOT_FEET,
    robot_hands=ROBOT_HANDS,
    human_feet=HUMAN_FEET,
    human_hands=HUMAN_HANDS,
    robot_handles=ROBOT_HANDLES,
    human_handles=HUMAN_HANDLES,
    human_foot_size: tuple[float, float] | None = None,
) -> Scene:
    """The paper's scene: robot and human stand on the ground and hold a shared load.

    Any of the three may be None: ``lifting_scene(None, human, box)`` is the human
    lifting alone (Appendix B), ``lifting_scene(None, human, None)`` a human
    standing. Agents are named ``"robot"``, ``"human"`` and ``"load"``; contacts
    ``"<agent>_<left|right>_<foot|hand>"``, 4 per agent (2 feet, 6D; 2 hands,
    3D or 6D with ``hand_dim``). Foot rectangles: the robot's ``SOLE_SIZE``, the
    human's foot box (or ``human_foot_size``).

    Models (unbatched) are needed only for their topologies and foot sizes.
    """
    if robot is None and human is None:
        raise SceneError("a lifting scene needs a robot, a human or both")
    agents, contacts = [], []
    for name, model, feet, hands, handles in (
        ("robot", robot, robot_feet, robot_hands, robot_handles),
        ("human", human, human_feet, human_hands, human_handles),
    ):
        if model is None:
            continue
        if model.batch_shape:
            # A stacked population shares one topology; sizes come from its first member.
            model = index_model(model, (0,) * len(model.batch_shape))
        agents.append(Agent(name, model.topology, actuated=True))
        if name == "robot":
            sizes = (SOLE_SIZE, SOLE_SIZE)
        else:
            sizes = tuple(
                human_foot_size or (foot_size(model, fr) if fr in model.topology.link_names else None) for fr in feet
            )
        contacts += _feet(name, feet, sizes)
        if load is not None:
            contacts += _hands(name, hands, "load", handles, hand_dim)
    if load is not None:
        agents.append(Agent("load", load.topology, actuated=False))
    return Scene(tuple(agents), tuple(contacts), ground_height)
