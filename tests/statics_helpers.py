"""Shared models and postures of the statics tests."""

from __future__ import annotations

import functools

import jax
import jax.numpy as jnp
import numpy as np

from codesign_jax.model import Model


@functools.cache
def paper_models():
    """(robot, human, box, design space) of the paper's scene, float64."""
    from codesign_jax.robots import stickbot, stickbot_design_space
    from codesign_jax.robots.box import box_load
    from codesign_jax.robots.human import generate_human

    robot = stickbot(dtype=np.float64)
    return robot, generate_human(1.82, 72.7, dtype=np.float64), box_load(dtype=np.float64), stickbot_design_space(robot)


def random_configuration(model: Model, rng: np.random.Generator, shape=(), spread: float = 1.0) -> jax.Array:
    """Random base pose and joint angles in [-spread, spread] rad (no closed kinematic loops needed)."""
    topo = model.topology
    q = np.zeros(shape + (topo.nq,))
    q[..., :3] = rng.normal(size=shape + (3,)) * 0.3
    quat = rng.normal(size=shape + (4,))
    q[..., 3:7] = quat / np.linalg.norm(quat, axis=-1, keepdims=True)
    q[..., 7:] = rng.uniform(-spread, spread, size=shape + (topo.num_dofs,))
    return jnp.asarray(q)


def random_designs(space, rng: np.random.Generator, n: int) -> jax.Array:
    return jnp.asarray(rng.uniform(0.7, 1.5, size=(n, space.size)))


def mirror_pairs(topo):
    """[(left dof, right dof, sign)] with ``tau_right = sign * tau_left`` under a left-right mirror (y -> -y)."""
    S = np.diag([1.0, -1.0, 1.0])
    pairs = []
    for d, name in enumerate(topo.dof_names):
        if "Left" not in name:
            continue
        r = topo.dof_index(name.replace("Left", "Right"))
        a_l = topo.axes_array[topo.dof_links[d]]
        a_r = topo.axes_array[topo.dof_links[r]]
        # Rot(a, t) mirrored is Rot(-S a, t): the right joint moves alike when its axis is -S a_left.
        sign = float(np.round(a_r @ (-S @ a_l)))
        assert abs(sign) == 1.0
        pairs.append((d, r, sign))
    return pairs


def mirror_symmetric_configuration(model: Model, rng: np.random.Generator, spread: float = 0.5) -> jax.Array:
    """Random posture that is its own left-right mirror image (base in the x-z plane, pitched only)."""
    topo = model.topology
    s = rng.uniform(-spread, spread, size=topo.num_dofs)
    for d, r, sign in mirror_pairs(topo):
        s[r] = sign * s[d]
    pitch = rng.uniform(-0.3, 0.3)
    q = np.concatenate([[0.1, 0.0, 1.0], [np.cos(pitch / 2), 0.0, np.sin(pitch / 2), 0.0], s])
    return jnp.asarray(q)


def forward_mode(fn):
    """Jitted ``x -> (r, c, J_r, J_c)`` of ``fn(x) -> (r, c)`` by ``jax.jacfwd`` (one program:
    eager calls of the model would compile every primitive on its own)."""
    import jax

    def both(x):
        rc = fn(x)
        return rc, rc

    def run(x):
        (Jr, Jc), (r, c) = jax.jacfwd(both, has_aux=True)(x)
        return r, c, Jr, Jc

    return jax.jit(run)


def check_structured_jacobian(task, data, zs):
    """Assert a posture task's structured ``residual_jacobian`` (per-agent tangents, implicit KKT tangent)
    equals ``jax.jacfwd`` of its residuals at the postures ``zs`` (k, n_z); returns its (r, c, J_r, J_c).

    The fast path's shift (1e-9 relative) meets rounding differences of the two programs amplified
    by a human-only scene's conditioning: residuals and their Jacobian agree to 1e-6, not 1e-12.
    """
    r, c, Jr, Jc = jax.jit(jax.vmap(lambda z: task.residual_jacobian(z, data)))(zs)
    r_d, c_d, Jr_d, Jc_d = jax.vmap(forward_mode(lambda z: task.residual_and_constraint(z, data)))(zs)
    np.testing.assert_allclose(r, r_d, rtol=1e-6, atol=1e-9)
    np.testing.assert_allclose(c, c_d, rtol=1e-12, atol=1e-14)
    np.testing.assert_allclose(Jr, Jr_d, rtol=1e-6, atol=1e-7 * float(jnp.max(jnp.abs(Jr_d))))
    np.testing.assert_allclose(Jc, Jc_d, rtol=1e-9, atol=1e-12)
    return r, c, Jr, Jc
