"""Gravity vector, mass matrix (CRBA) and inverse dynamics (RNEA) in world-frame form.

All sums over subtrees or ancestor chains are masked matrix products with the
static ancestor matrix of the topology, so there is no per-link Python loop in
the traced program. Spatial vectors are [angular; linear] at the world origin.

Equation of motion, in the mixed velocity representation of
:mod:`codesign_jax.model`:  ``M(q) nu_dot + h(q, nu) = S^T tau + J^T f``,
``h = C(q, nu) nu + g(q)``.
"""

from __future__ import annotations

import functools

import jax
import jax.numpy as jnp
import numpy as np

from .kinematics import GRAVITY, Kinematics, forward_kinematics, mass_moment_jacobian, split_configuration
from .model import Model, Topology
from .spatial import matmul3, matvec3, skew, spatial_cross_force, spatial_cross_motion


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
    """Generalized gravity vector ``g(q)`` (nv,) at ``q``; ``gravity`` (3,) m/s^2.

    Same result as ``gravity_from_kinematics(model, forward_kinematics(model, q))``
    by a gravity-only path (:func:`_gravity_lumped`) that is several times faster
    when batched.
    """
    if model.topology.num_dofs == 0:
        return gravity_from_kinematics(model, forward_kinematics(model, q), gravity)
    model.check_configuration(q)
    return _gravity_lumped(model, q, gravity)


# ---- gravity on lumped bodies ------------------------------------------------------------
# g(q) needs only each joint's world axis and origin and the subtree mass moments.
# Links hanging on fixed joints are lumped into their nearest movable ancestor
# ("body") from the parameters alone, so the per-configuration work runs over
# bodies (26 for the default robot instead of 48 links). Bodies are composed
# level by level in an order where most levels' parents are a prefix of the
# previous level (a slice, not a gather).


@functools.cache
def _body_plan(topo: Topology) -> dict:
    """Static index arrays of the lumped-body tree (see the comment above)."""
    L, parents = topo.num_links, np.asarray(topo.parents)
    bodies = np.concatenate([[0], topo.dof_links]).astype(np.int32)
    owner = np.zeros(L, np.int32)  # body (position in ``bodies``) that carries each link
    pos = {int(b): k for k, b in enumerate(bodies)}
    for k in range(1, L):
        owner[k] = pos[k] if k in pos else owner[parents[k]]
    nb = len(bodies)
    parent_body = np.array([-1] + [owner[parents[b]] for b in bodies[1:]])
    has_child = np.zeros(nb, bool)
    has_child[parent_body[1:]] = True
    depth = np.zeros(nb, np.int32)
    for i in range(1, nb):
        depth[i] = depth[parent_body[i]] + 1
    # Level order: bodies with children first, by parent position, so the next
    # level's parents are mostly the prefix 0..n-1 of this level.
    at, order, level_parents = {0: 0}, [0], []
    for d in range(1, int(depth.max()) + 1):
        members = sorted(np.nonzero(depth == d)[0], key=lambda i: (not has_child[i], at[parent_body[i]], i))
        at.update({int(i): k for k, i in enumerate(members)})
        order += [int(i) for i in members]
        level_parents.append(np.array([at[parent_body[i]] for i in members], np.int32))
    order = np.asarray(order)
    A = np.zeros((nb, nb), bool)  # A[i, j]: body i is body j or an ancestor, in level order
    rank = np.argsort(order)
    for j in range(nb):
        i = j
        while i >= 0:
            A[rank[i], rank[j]] = True
            i = parent_body[i]
    onehot = np.zeros((nb, L))
    onehot[rank[owner], np.arange(L)] = 1.0
    joint_links = bodies[order[1:]]
    hops = np.zeros(L, np.int32)  # fixed joints between each link and its body
    for k in range(1, L):
        hops[k] = 0 if k in pos else hops[parents[k]] + 1
    fixed_groups = [np.nonzero(hops == h)[0].astype(np.int32) for h in range(int(hops.max()) + 1)]
    at_group = np.zeros(L, np.int32)
    for g in fixed_groups:
        at_group[g] = np.arange(len(g))
    types = np.asarray(topo.joint_types)[joint_links]
    return {
        "fixed_groups": fixed_groups,
        "fixed_parents": [at_group[parents[g]] for g in fixed_groups[1:]],
        "level_parents": level_parents,
        "A": A,
        "onehot": onehot,
        "joint_links": joint_links,  # link of each joint body, level order
        "dofs": topo.link_dof[joint_links],  # dof index of each joint body
        "unorder": np.argsort(topo.link_dof[joint_links]).astype(np.int32),  # level order -> dof order
        "rotating": np.isin(types, ("revolute", "continuous")),
        "sliding": types == "prismatic",
    }


def _take_parent(x: jax.Array, par: np.ndarray) -> jax.Array:
    """``x[par]`` as a slice or broadcast where the static indices allow it."""
    n = len(par)
    if np.array_equal(par, np.arange(n)):
        return x[:n]
    if np.all(par == par[0]):
        return jnp.broadcast_to(x[par[0]], (n, *x.shape[1:]))
    return x[par]


def _lumped_bodies(model: Model, plan: dict):
    """Parameter-only part: body masses and moments, and each joint's fixed transform.

    Returns (mass (B,), first moment in the body frame (B, 3), R0, R1, R2 (J, 3, 3),
    translation (J, 3), axis (J, 3)) in level order, with the joint rotation
    ``R_parent_body = R0 + sin(s) R1 + (1 - cos(s)) R2`` (Rodrigues folded into the fixed rotation).
    """
    topo, prm = model.topology, model.params
    dtype = prm.mass.dtype
    parents = np.asarray(topo.parents, np.int32)
    # Pose of every link in its body's frame, grouped by the number of fixed
    # joints between the link and its body (a few groups, not one per tree level).
    Rs, ps = [jnp.broadcast_to(jnp.eye(3, dtype=dtype), (len(plan["fixed_groups"][0]), 3, 3))], []
    ps.append(jnp.zeros((len(plan["fixed_groups"][0]), 3), dtype))
    for links, par in zip(plan["fixed_groups"][1:], plan["fixed_parents"]):
        R_par, p_par = Rs[-1][par], ps[-1][par]
        Rs.append(matmul3(R_par, prm.joint_rot[links]))
        ps.append(p_par + matvec3(R_par, prm.joint_pos[links]))
    inverse = np.argsort(np.concatenate(plan["fixed_groups"])).astype(np.int32)
    R_in, p_in = jnp.concatenate(Rs)[inverse], jnp.concatenate(ps)[inverse]
    onehot = jnp.asarray(plan["onehot"], dtype)
    mass = onehot @ prm.mass
    moment = onehot @ (prm.mass[:, None] * (p_in + matvec3(R_in, prm.com)))
    jl = plan["joint_links"]
    R_up, p_up = R_in[parents[jl]], p_in[parents[jl]]
    R0 = matmul3(R_up, prm.joint_rot[jl])
    t = p_up + matvec3(R_up, prm.joint_pos[jl])
    axis = jnp.asarray(topo.axes_array[jl], dtype)
    K = skew(axis)
    R1 = matmul3(R0, K)
    return mass, moment, R0, R1, matmul3(R1, K), t, axis


def _gravity_lumped(model: Model, q: jax.Array, gravity=None) -> jax.Array:
    topo = model.topology
    plan = _body_plan(topo)
    mass, moment, R0, R1, R2, t, axis = _lumped_bodies(model, plan)
    R_base, p_base, s = split_configuration(model, q)
    dtype = mass.dtype
    s = s[plan["dofs"]]
    angle = jnp.where(plan["rotating"], s, 0.0)
    sn, cs = jnp.sin(angle)[:, None, None], jnp.cos(angle)[:, None, None]
    R_local = R0 + sn * R1 + (1.0 - cs) * R2
    p_local = t + matvec3(R0, axis) * jnp.where(plan["sliding"], s, 0.0)[:, None]
    R_prev, p_prev = R_base[None], p_base[None]
    mc, ps, axes, start = [mass[:1, None] * p_prev + matvec3(R_prev, moment[:1])], [], [], 0
    for par in plan["level_parents"]:
        sl = slice(start, start + len(par))
        start += len(par)
        R_par = _take_parent(R_prev, par)
        p_prev = _take_parent(p_prev, par) + matvec3(R_par, p_local[sl])
        R_prev = matmul3(R_par, R_local[sl])
        mc.append(mass[1 + sl.start : 1 + sl.stop, None] * p_prev + matvec3(R_prev, moment[1 + sl.start : 1 + sl.stop]))
        ps.append(p_prev)
        axes.append(matvec3(R_prev, axis[sl]))
    A = jnp.asarray(plan["A"], dtype)
    m_sub, mc_sub = A @ mass, A @ jnp.concatenate(mc)
    p, a = jnp.concatenate(ps), jnp.concatenate(axes)
    g_vec = _gravity_array(gravity, dtype)
    lever = mc_sub[1:] - m_sub[1:, None] * p
    g_joint = jnp.where(plan["rotating"], -jnp.cross(a, lever) @ g_vec, -m_sub[1:] * (a @ g_vec))[plan["unorder"]]
    if not topo.floating_base:
        return g_joint
    total = m_sub[0]
    g_base = -jnp.concatenate([total * g_vec, jnp.cross(mc_sub[0] - total * p_base, g_vec)])
    return jnp.concatenate([g_base, g_joint])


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


def inverse_dynamics_from_kinematics(
    model: Model, kin: Kinematics, nu: jax.Array, nu_dot: jax.Array, gravity=None
) -> jax.Array:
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
