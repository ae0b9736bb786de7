"""Independent reference: the coupled N_Lambda statics with pinocchio (mass matrix, gravity, Jacobians) and numpy.

Each agent's model is written to URDF (:func:`~codesign_jax.urdf.write_urdf`)
and read by pinocchio with a free-flyer root. Pinocchio's base velocity is
expressed in the base frame, ours in world axes: the two differ by the
orthogonal map ``T = diag(R, R, I)``, which leaves the joint rows, and hence
the joint torques and the contact wrenches (Jacobians taken
LOCAL_WORLD_ALIGNED), unchanged. Needs the ``pin`` package (a test extra).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping

import numpy as np

from ..model import Model
from ..urdf import write_urdf
from .scene import GraspContact, Scene


@dataclasses.dataclass
class _PinAgent:
    model: object
    data: object
    q_index: np.ndarray  # pin q index of each of our joints
    q_size: np.ndarray  # pin nq of each of our joints (2 for continuous: cos, sin)
    v_index: np.ndarray  # pin v index of each of our joints
    floating: bool


class PinocchioScene:
    """Pinocchio models of a scene's agents, for :meth:`solve` at any configurations."""

    def __init__(self, scene: Scene, models: Mapping[str, Model]) -> None:
        import pinocchio as pin

        self.pin = pin
        self.scene = scene
        self.agents: dict[str, _PinAgent] = {}
        for a in scene.agents:
            m = models[a.name]
            xml = write_urdf(m)
            if a.topology.floating_base:
                pm = pin.buildModelFromXML(xml, pin.JointModelFreeFlyer())
            else:
                pm = pin.buildModelFromXML(xml)
            qi, vi, qn = [], [], []
            for name in a.topology.dof_names:
                jid = pm.getJointId(name)
                qi.append(pm.joints[jid].idx_q)
                qn.append(pm.joints[jid].nq)
                vi.append(pm.joints[jid].idx_v)
            if pm.nv != a.topology.nv:
                raise RuntimeError(f"pinocchio model of '{a.name}' has nv={pm.nv}, ours {a.topology.nv}")
            self.agents[a.name] = _PinAgent(
                pm,
                pm.createData(),
                np.asarray(qi, dtype=int),
                np.asarray(qn, dtype=int),
                np.asarray(vi, dtype=int),
                a.topology.floating_base,
            )
        self._frame_ids = {}
        for c in scene.contacts:
            self._frame_ids[c.agent, c.frame] = self.agents[c.agent].model.getFrameId(c.frame)
            if isinstance(c, GraspContact):
                self._frame_ids[c.load, c.load_frame] = self.agents[c.load].model.getFrameId(c.load_frame)

    def configuration(self, agent: str, q) -> np.ndarray:
        """Pinocchio configuration of one of our configurations (quaternion (w,x,y,z) -> (x,y,z,w))."""
        pa = self.agents[agent]
        q = np.asarray(q, dtype=float)
        out = np.zeros(pa.model.nq)
        off = 0
        if pa.floating:
            out[:3] = q[:3]
            out[3:7] = [q[4], q[5], q[6], q[3]]
            off = 7
        s = q[off:]
        out[pa.q_index] = np.where(pa.q_size == 2, np.cos(s), s)
        two = pa.q_size == 2
        out[pa.q_index[two] + 1] = np.sin(s[two])
        return out

    def terms(self, qs: Mapping[str, np.ndarray]):
        """(M, g, Q, v_perm): block-diagonal pinocchio M, g, Q, and each agent's joint v indices (global)."""
        pin = self.pin
        Ms, gs, jac, joint_cols = [], [], {}, {}
        off = 0
        for a in self.scene.agents:
            pa = self.agents[a.name]
            q = self.configuration(a.name, qs[a.name])
            M = pin.crba(pa.model, pa.data, q)
            Ms.append(np.triu(M) + np.triu(M, 1).T)
            gs.append(pin.computeGeneralizedGravity(pa.model, pa.data, q).copy())
            pin.computeJointJacobians(pa.model, pa.data, q)
            pin.updateFramePlacements(pa.model, pa.data)
            for (agent, frame), fid in self._frame_ids.items():
                if agent == a.name:
                    jac[agent, frame] = pin.getFrameJacobian(pa.model, pa.data, fid, pin.LOCAL_WORLD_ALIGNED).copy()
            joint_cols[a.name] = off + pa.v_index
            off += pa.model.nv
        offsets = {}
        o = 0
        for a in self.scene.agents:
            offsets[a.name] = o
            o += self.agents[a.name].model.nv
        rows = []
        for c in self.scene.contacts:
            r = np.zeros((c.dim, o))
            na = self.agents[c.agent].model.nv
            r[:, offsets[c.agent] : offsets[c.agent] + na] = jac[c.agent, c.frame][: c.dim]
            if isinstance(c, GraspContact):
                nl = self.agents[c.load].model.nv
                r[:, offsets[c.load] : offsets[c.load] + nl] -= jac[c.load, c.load_frame][: c.dim]
            rows.append(r)
        M = np.zeros((o, o))
        i = 0
        for Mi in Ms:
            k = Mi.shape[0]
            M[i : i + k, i : i + k] = Mi
            i += k
        Q = np.concatenate(rows, 0) if rows else np.zeros((0, o))
        return M, np.concatenate(gs), Q, joint_cols

    def solve(self, qs: Mapping[str, np.ndarray], rcond: float = 1e-10) -> tuple[dict[str, np.ndarray], np.ndarray]:
        """({agent: joint torques in our dof order}, contact wrenches f) by the N_Lambda formula in numpy."""
        M, g, Q, joint_cols = self.terms(qs)
        act = np.concatenate([joint_cols[a.name] for a in self.scene.agents if a.actuated])
        Minv_QT = np.linalg.solve(M, Q.T)
        N = np.eye(len(g)) - Q.T @ np.linalg.pinv(Q @ Minv_QT, rcond=rcond, hermitian=True) @ Minv_QT.T
        tau = np.linalg.pinv(N[:, act], rcond=rcond) @ (N @ g)
        r = g.copy()
        r[act] -= tau
        f = np.linalg.pinv(Q.T, rcond=rcond) @ r
        out, k = {}, 0
        for a in self.scene.agents:
            if a.actuated:
                n = a.topology.num_dofs
                out[a.name] = tau[k : k + n]
                k += n
        return out, f
