"""A plausible lifting posture of the paper's scene and its torques (a small IK until the posture solver lands).

Robot (facing -x) and human (facing +x) stand on either side of the box at
height ``h``; a damped Gauss-Newton fit puts the feet flat on the ground at
fixed spots, the box horizontal at ``h`` and the hands on the handles, with a
small pull of the joints toward zero. The fit is approximate: its residual is
returned with the torques.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np

from ..kinematics import forward_kinematics
from .evaluate import evaluate
from .scenes import lifting_scene


def _yaw_quat(yaw: float) -> np.ndarray:
    return np.array([np.cos(yaw / 2), 0.0, 0.0, np.sin(yaw / 2)])


def lifting_posture(scene, models, height: float = 1.0, iterations: int = 40, stance: float = 0.45):
    """(configurations {agent: q}, kinematic residual norm) of a symmetric lift at box height ``height`` (m)."""
    sizes = {a.name: a.topology.nq for a in scene.agents}
    yaw = {"robot": np.pi, "human": 0.0}
    x0 = {"robot": stance + 0.1, "human": -stance - 0.1}
    feet = {c.agent: [] for c in scene.ground_contacts}
    for c in scene.ground_contacts:
        feet[c.agent].append(c.frame)
    guess = {}
    for name, m in models.items():
        q = np.array(m.neutral(), dtype=float)
        if name == "load":
            q[:3] = [0.0, 0.0, height]
        else:
            kin = forward_kinematics(m, m.neutral())
            sole_z = float(kin.p[m.topology.link_index(feet[name][0]), 2])
            q[:3] = [x0[name], 0.0, -sole_z]
            q[3:7] = _yaw_quat(yaw[name])
        guess[name] = q
    names = [a.name for a in scene.agents]
    offs = np.cumsum([0] + [sizes[n] for n in names])

    def unpack(x):
        qs = {}
        for i, n in enumerate(names):
            q = x[offs[i] : offs[i + 1]]
            if models[n].topology.floating_base:
                q = q.at[3:7].set(q[3:7] / jnp.linalg.norm(q[3:7]))
            qs[n] = q
        return qs

    def residual(x):
        qs = unpack(x)
        kins = {n: forward_kinematics(models[n], qs[n]) for n in names}
        r = []
        for c in scene.contacts:
            kin = kins[c.agent]
            i = models[c.agent].topology.link_index(c.frame)
            if hasattr(c, "load_frame"):
                j = models[c.load].topology.link_index(c.load_frame)
                r.append(kin.p[i] - kins[c.load].p[j])
            else:
                side = 1.0 if "left" in c.name else -1.0
                facing = 1.0 if c.agent == "human" else -1.0
                target = jnp.array([x0[c.agent] - facing * 0.05, side * facing * 0.12, scene.ground_height])
                R = kin.R[i]
                r += [kin.p[i] - target, R[:2, 2], 3.0 * R[1, 0] * facing]
        if "load" in qs:
            qb = qs["load"]
            r += [10 * (qb[:3] - jnp.array([0.0, 0.0, height])), 10 * (qb[4:7])]
        reg = [0.03 * x[offs[i] + 7 : offs[i + 1]] for i, n in enumerate(names) if n != "load"]
        return jnp.concatenate([jnp.ravel(jnp.asarray(v)) for v in r] + reg)

    f = jax.jit(lambda x: (residual(x), jax.jacfwd(residual)(x)))
    x = jnp.concatenate([jnp.asarray(guess[n]) for n in names])
    lam = 1e-2
    for _ in range(iterations):
        r, J = f(x)
        step = jnp.linalg.solve(J.T @ J + lam * jnp.eye(J.shape[1]), -J.T @ r)
        x = x + step
    qs = unpack(x)
    return qs, float(jnp.linalg.norm(residual(x)[: -sum(sizes[n] - 7 for n in names if n != "load")]))


def demo_lifting_torques(height: float = 1.0) -> dict:
    """Robot and human joint torques (N m, by joint name) at one plausible lift of the 5 kg box at ``height``.

    Returns {"robot": {joint: torque}, "human": {joint: torque}, "l5s1_torque",
    "robot_torque_norm", "human_torque_norm", "residual" (static),
    "posture_error" (norm of the kinematic residual of the approximate posture, m)}.
    """
    from ..robots import stickbot
    from ..robots.box import box_load
    from ..robots.human import generate_human

    models = {"robot": stickbot(), "human": generate_human(1.82, 72.7), "load": box_load()}
    scene = lifting_scene(models["robot"], models["human"], models["load"])
    qs, err = lifting_posture(scene, models, height)
    res = jax.jit(lambda q: evaluate(scene, models, q))(qs)
    out = {a: {k: float(v) for k, v in res.torque_dict(a).items()} for a in ("robot", "human")}
    out.update(res.summary())
    out["posture_error"] = err
    return out
