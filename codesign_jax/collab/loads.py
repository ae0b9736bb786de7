"""Joint torques of an agent standing on its feet while known forces act on its hands (the project's statics).

An external wrench ``F_i`` on hand frame ``i`` enters the static balance
``B tau + J_c^T f = g - sum_i J_i^T F_i`` (``g = dV/dq``), so the torques
follow from the scene's own solver with a shifted gravity vector: the ground
wrenches ``f`` of the feet are the minimum-norm ones that balance the base,
exactly as :func:`codesign_jax.statics.evaluate` resolves them.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np

from ..kinematics import forward_kinematics, frame_jacobians
from ..model import Model
from ..robots.stickbot import SOLE_SIZE
from ..statics import Scene, lifting_scene
from ..statics.evaluate import solve_assembly
from ..statics.result import L5S1_JOINT
from ..statics.scene import Agent, GroundContact, assemble
from ..statics.scenes import HUMAN_HANDS, ROBOT_FEET, ROBOT_HANDS


def standing_scene(model: Model, agent: str) -> Scene:
    """The agent alone with both feet on the ground (the robot's soles or the human's, by ``agent``)."""
    if agent == "robot":
        contacts = tuple(
            GroundContact(f"robot_{s}_foot", "robot", f, SOLE_SIZE) for s, f in zip(("left", "right"), ROBOT_FEET)
        )
        return Scene((Agent("robot", model.topology),), contacts)
    return lifting_scene(None, model, None)


def torques_with_hand_wrenches(
    scene: Scene, model: Model, q: jax.Array, hands: tuple[str, ...], wrenches: jax.Array, agent: str, kin=None
) -> jax.Array:
    """Joint torques (D,) of ``agent`` at ``q`` with wrenches (K, 3 | 6) on its hand frames (world axes).

    Each wrench is ``[force; moment]`` acting *on* the hand, about the hand frame origin (N, N m);
    3 columns mean forces only.
    """
    kin = forward_kinematics(model, q) if kin is None else kin
    asm = assemble(scene, {agent: model}, {agent: q}, kinematics={agent: kin})
    J = frame_jacobians(model, kin, hands)[:, : wrenches.shape[-1]]  # (K, 3|6, nv)
    g = asm.g - jnp.einsum("kiv,ki->v", J, wrenches)
    return solve_assembly(scene, g, asm.Q).tau


def human_l5s1_with_forces(scene: Scene, human: Model, q: jax.Array, forces: jax.Array) -> jax.Array:
    """Human L5-S1 flexion torque (N m) at ``q`` with forces (2, 3) on the hands (left, right)."""
    tau = torques_with_hand_wrenches(scene, human, q, HUMAN_HANDS, forces, "human")
    return tau[human.topology.dof_index(L5S1_JOINT)]


def robot_feedforward(scene: Scene, robot: Model, q: jax.Array, hand_load: jax.Array, kin=None) -> jax.Array:
    """Robot gravity compensation (D,) on both feet with a downward force ``hand_load`` (N) on each hand."""
    f = jnp.zeros((2, 3), q.dtype).at[:, 2].set(-hand_load)
    return torques_with_hand_wrenches(scene, robot, q, ROBOT_HANDS, f, "robot", kin=kin)


def hand_indices(model: Model, hands=ROBOT_HANDS) -> np.ndarray:
    return np.asarray([model.topology.link_index(h) for h in hands])
