"""Gravity vector, mass matrix (CRBA) and inverse dynamics (RNEA) in world-frame form.

All sums over subtrees or ancestor chains are masked matrix products with the
static ancestor matrix of the topology, so there is no per-link Python loop in
the traced program. Spatial vectors are [angular; linear] at the world origin.

Equation of motion, in the mixed velocity representation of
:mod:`codesign_jax.model`:  ``M(q) nu_dot + h(q, nu) = S^T tau + J^T f``,
``h = C(q, nu) nu + g(q)``.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np

from .kinematics import GRAVITY, Kinematics, forward_kinematics, mass_moment_jacobian
from .model import Model
from .spatial import matmul3, skew, spatial_cross_force, spatial_cross_motion


def _gravity_array(gravity, dtype) -> jax.Array:
    return jnp.asarray(GRAVITY if gravity is None else gravity, dtype)


def gravity_from_kinematics(model: Model, kin: Kinematics, gravity=None) -> jax.Array:
    """Generalized gravity vector ``g(q)`` (nv,) from precomputed kinematics.

    ``g = dV/dq`` with ``V = -sum_k m_k gravity . c_k``; base rows are the force
    (N) and the moment about the base origin (N m) in world coordinates.
    """
    g_vec = _gravity_array(gravity, kin.p.dtype)
    return -(mass_moment_jacobian(model, kin).T @ g_vec)


def gravity_vector(model: Model, q: jax.Array, gravity=None) -> jax.Array:
    """Generalized gravity vector ``g(q)`` (nv,) at ``q``; ``gravity`` (3,) m/s^2."""
    return gravity_from_kinematics(model, forward_kinematics(model, q), gravity)


def spatial_inertias(model: Model, kin: Kinematics) -> jax.Array:
    """Spatial inertia (L, 6, 6) of every link about the world origin, world axes."""
    m = model.params.mass
    Ic = matmul3(matmul3(kin.R, model.params.inertia), jnp.swapaxes(kin.R, -1, -2))
    C = skew(kin.com)
    mC = m[:, None, None] * C
    top = jnp.concatenate([Ic + matmul3(mC, jnp.swapaxes(C, -1, -2)), mC], -1)
    bottom = jnp.concatenate([jnp.swapaxes(mC, -1, -2), m[:, None, None] * jnp.eye(3, dtype=m.dtype)], -1)
    return jnp.concatenate([top, bottom], -2)


def motion_subspace(model: Model, kin: Kinematics) -> jax.Array:
    """World-frame motion subspace columns (nv, 6): ``twist_link = sum_j S_j nu_j``."""
    topo = model.topology
    dl = topo.dof_links
    a, p = kin.axes[dl], kin.p[dl]
    sliding = jnp.asarray(np.asarray(topo.joint_types)[dl] == "prismatic")[:, None]
    cols = jnp.where(sliding, jnp.concatenate([jnp.zeros_like(a), a], -1), jnp.concatenate([a, jnp.cross(p, a)], -1))
    if not topo.floating_base:
        return cols
    eye = jnp.eye(3, dtype=a.dtype)
    pb = kin.p[0]
    lin_cols = jnp.concatenate([jnp.zeros((3, 3), a.dtype), eye], -1)  # translation along world axes
    ang_cols = jnp.concatenate([eye, jnp.cross(pb[None], eye)], -1)  # rotation about world axes through p_base
    return jnp.concatenate([lin_cols, ang_cols, cols], 0)


def mass_matrix_from_kinematics(model: Model, kin: Kinematics) -> jax.Array:
    """Joint-space mass matrix (nv, nv) by the composite-rigid-body algorithm.

    ``M[i, j] = S_i^T I^c_{deeper(i, j)} S_j`` when one coordinate's link is an
    ancestor of the other's, else 0; composite inertias are subtree sums.
    """
    topo = model.topology
    A = topo.ancestors
    I6 = spatial_inertias(model, kin)
    Ic = jnp.einsum("ij,jab->iab", jnp.asarray(A, I6.dtype), I6)
    S = motion_subspace(model, kin)
    vl = topo.velocity_links
    F = jnp.einsum("jab,jb->ja", Ic[vl], S)
    U = S @ F.T
    anc = jnp.asarray(A[np.ix_(vl, vl)])
    return jnp.where(anc, U, jnp.where(anc.T, U.T, 0.0))


def mass_matrix(model: Model, q: jax.Array) -> jax.Array:
    """Joint-space mass matrix M(q) (nv, nv)."""
    return mass_matrix_from_kinematics(model, forward_kinematics(model, q))


def inverse_dynamics_from_kinematics(model: Model, kin: Kinematics, nu: jax.Array, nu_dot: jax.Array, gravity=None) -> jax.Array:
    """Recursive Newton-Euler inverse dynamics ``M nu_dot + h(q, nu)`` (nv,)."""
    topo = model.topology
    A = topo.ancestors
    dtype = kin.p.dtype
    vl = topo.velocity_links
    S = motion_subspace(model, kin)
    # reach[k, j] = 1 when velocity coordinate j moves link k.
    reach = jnp.asarray(A[vl].T, dtype)  # (L, nv)
    V = reach @ (S * nu[:, None])  # link twists (L, 6)
    # Time derivative of each column times its rate: body-fixed axes give V x S;
    # the mixed base's rotation columns depend on p_base, giving [0; v_base x omega].
    Sdot_nu = spatial_cross_motion(V[vl], S * nu[:, None])
    if topo.floating_base:
        v_b, w_b = nu[:3], nu[3:6]
        base_term = jnp.concatenate([jnp.zeros(3, dtype), jnp.cross(v_b, w_b)])
        Sdot_nu = Sdot_nu.at[:6].set(0.0).at[0].set(base_term)
    g_vec = _gravity_array(gravity, dtype)
    a_grav = jnp.concatenate([jnp.zeros(3, dtype), -g_vec])
    acc = reach @ (Sdot_nu + S * nu_dot[:, None]) + a_grav[None]
    I6 = spatial_inertias(model, kin)
    f = jnp.einsum("kab,kb->ka", I6, acc) + spatial_cross_force(V, jnp.einsum("kab,kb->ka", I6, V))
    f_sub = jnp.asarray(A, dtype) @ f
    return jnp.sum(S * f_sub[vl], -1)


def inverse_dynamics(model: Model, q: jax.Array, nu: jax.Array, nu_dot: jax.Array, gravity=None) -> jax.Array:
    """Generalized forces ``M(q) nu_dot + h(q, nu)`` (nv,)."""
    return inverse_dynamics_from_kinematics(model, forward_kinematics(model, q), nu, nu_dot, gravity)


def bias_forces(model: Model, q: jax.Array, nu: jax.Array, gravity=None) -> jax.Array:
    """Bias forces ``h(q, nu) = C(q, nu) nu + g(q)`` (nv,)."""
    return inverse_dynamics(model, q, nu, jnp.zeros_like(nu), gravity)
