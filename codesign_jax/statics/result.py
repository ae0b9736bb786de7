"""Result of a coupled statics evaluation: a pytree with accessors by agent, joint and contact name.

Every array field may carry leading batch axes (from ``vmap``); accessors
index the last axis, so they work on one evaluation and on batches alike.
"""

from __future__ import annotations

import dataclasses

import jax
import jax.numpy as jnp

from .scene import GroundContact, Scene, SceneError

L5S1_JOINT = "jL5S1_roty"


@jax.tree_util.register_dataclass
@dataclasses.dataclass(frozen=True)
class StaticsResult:
    """Joint torques and contact wrenches of a scene at static postures.

    Attributes:
        tau: (..., n_a) torques of every actuated joint, agents in scene order (N m).
        f: (..., m) contact wrenches in contact order: the force (and moment) on
            the agent, world axes, at the agent's contact frame origin (N, N m).
        foot_wrench: (..., n_ground, 6) ground wrenches in each foot frame's axes
            ``[force; moment about the frame origin]``.
        residual: (...,) ``||B tau + Q^T f - g||``.
        rank_ratio: (...,) relative conditioning of the contact rows (small = dependent).
        rank_deficient: (...,) bool, dependent contact or base rows (minimum-norm answer).
        scene: the static scene (metadata, not traced).
    """

    tau: jax.Array
    f: jax.Array
    foot_wrench: jax.Array
    residual: jax.Array
    rank_ratio: jax.Array
    rank_deficient: jax.Array
    scene: Scene = dataclasses.field(metadata=dict(static=True))

    # ---- torques ---------------------------------------------------------------------
    def torques(self, agent: str) -> jax.Array:
        """Joint torques (..., num_dofs) of an actuated agent, in its model's dof order."""
        sl = self.scene.layout.torque_slices
        if agent not in sl:
            raise SceneError(f"agent '{agent}' has no joint torques (actuated agents: {list(sl)})")
        return self.tau[..., sl[agent]]

    def torque(self, agent: str, joint: str) -> jax.Array:
        """Torque (...,) of one named joint of an agent."""
        topo = self.scene.agent(agent).topology
        return self.torques(agent)[..., topo.dof_index(joint)]

    def torque_norm(self, agent: str) -> jax.Array:
        """Euclidean norm (...,) of an agent's joint torques."""
        return jnp.linalg.norm(self.torques(agent), axis=-1)

    def torque_dict(self, agent: str) -> dict[str, jax.Array]:
        """{joint name: torque (...,)} of an agent."""
        t = self.torques(agent)
        return {n: t[..., i] for i, n in enumerate(self.scene.agent(agent).topology.dof_names)}

    @property
    def l5s1_torque(self) -> jax.Array:
        """Lumbosacral flexion torque (...,) of the human (the actuated agent with joint ``jL5S1_roty``)."""
        owners = [a.name for a in self.scene.agents if a.actuated and L5S1_JOINT in a.topology.dof_names]
        if len(owners) != 1:
            raise SceneError(f"l5s1_torque needs exactly one actuated agent with joint '{L5S1_JOINT}', found {owners}")
        return self.torque(owners[0], L5S1_JOINT)

    # ---- wrenches --------------------------------------------------------------------
    def wrench(self, contact: str) -> jax.Array:
        """Wrench (..., 3 | 6) of a contact on its agent (world axes, at the agent frame)."""
        self.scene.contact(contact)
        return self.f[..., self.scene.layout.contact_slices[contact]]

    def _ground_index(self, contact: str) -> int:
        c = self.scene.contact(contact)
        if not isinstance(c, GroundContact):
            raise SceneError(f"contact '{contact}' is not a ground contact")
        return [g.name for g in self.scene.ground_contacts].index(contact)

    def foot_wrench_local(self, contact: str) -> jax.Array:
        """Ground wrench (..., 6) of a foot in its own frame axes [force; moment]."""
        return self.foot_wrench[..., self._ground_index(contact), :]

    def normal_force(self, contact: str) -> jax.Array:
        """Normal ground force (...,) on a foot along its sole normal (N)."""
        return self.foot_wrench_local(contact)[..., 2]

    def cop(self, contact: str) -> jax.Array:
        """Centre of pressure (..., 2) of a foot in its frame (x, y), m.

        ``x = -M_y / F_z``, ``y = M_x / F_z``. For an unloaded foot (``|F_z|``
        below 1e-9 N) the division uses 1e-9 N with the moment's sign, so the CoP
        is far away but finite; check :meth:`normal_force` first.
        """
        w = self.foot_wrench_local(contact)
        fz = w[..., 2]
        # Guard the division: an unloaded foot has no centre of pressure (NaN otherwise).
        safe = jnp.where(jnp.abs(fz) > 1e-9, fz, 1e-9)
        return jnp.stack([-w[..., 4] / safe, w[..., 3] / safe], -1)

    def summary(self) -> dict[str, float]:
        """Scalar figures of an unbatched result (torque norms, L5-S1, residual) as floats."""
        if self.residual.ndim:
            raise SceneError(f"summary() takes one evaluation, got a batch of shape {self.residual.shape}")
        out = {f"{a}_torque_norm": float(self.torque_norm(a)) for a in self.scene.layout.torque_slices}
        try:
            out["l5s1_torque"] = float(self.l5s1_torque)
        except SceneError:
            pass
        out["residual"] = float(self.residual)
        return out
