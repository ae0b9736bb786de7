"""Forward kinematics, frame Jacobians and centre of mass, level-batched in pure JAX.

Links of equal depth are composed in one vectorized step, so the traced program
has one block per tree level (about 10-20) instead of one per link: compile time
stays flat as models grow.

Jacobian representation: rows ``[linear; angular]``; the linear part is the
velocity of the point (frame origin) in world coordinates and the angular part
the angular velocity in world coordinates (pinocchio's LOCAL_WORLD_ALIGNED).
Columns follow ``nu`` in the mixed representation (see :mod:`codesign_jax.model`).
"""

from __future__ import annotations

import contextlib
import functools
from collections.abc import Iterator, Sequence
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from .model import Model, Topology
from .spatial import axis_angle_to_matrix, matmul3, matvec3, quat_to_matrix, skew

GRAVITY = (0.0, 0.0, -9.81)

# Whether forward kinematics materializes each tree level's poses (an optimization barrier between
# levels); None: on accelerators only. Without it XLA's GPU fusion may inline the whole level chain
# into the one loop fusion that concatenates the poses, recomputing every ancestor's product for each
# element it feeds (the statics profile in docs/bench_gpu.md). The CPU keeps its fusion, so CPU answers
# keep their bits. Read when a program is traced; set with :func:`level_barriers`.
_LEVEL_BARRIERS: list[bool | None] = [None]


@contextlib.contextmanager
def level_barriers(on: bool | None) -> Iterator[None]:
    """Trace forward kinematics with (True) or without (False) a barrier between tree levels, or by
    backend (None: the default), inside the ``with`` block; programs traced before keep theirs."""
    old = _LEVEL_BARRIERS[0]
    _LEVEL_BARRIERS[0] = on
    try:
        yield
    finally:
        _LEVEL_BARRIERS[0] = old


def _level_barriers_on() -> bool:
    on = _LEVEL_BARRIERS[0]
    return jax.default_backend() != "cpu" if on is None else bool(on)


class Kinematics(NamedTuple):
    """World poses of every link for one configuration (shapes for one model).

    Attributes:
        R: (L, 3, 3) rotation of each link frame in the world.
        p: (L, 3) position of each link frame origin in the world (m).
        axes: (L, 3) world direction of each link's joint axis.
        com: (L, 3) world position of each link's centre of mass (m).
        s: (D,) joint positions.
    """

    R: jax.Array
    p: jax.Array
    axes: jax.Array
    com: jax.Array
    s: jax.Array


@functools.cache
def _level_plan(topo: Topology):
    """Static index arrays for level-by-level composition."""
    levels = topo.levels
    pos_in_level = np.zeros(topo.num_links, dtype=np.int32)
    for lvl in levels:
        pos_in_level[lvl] = np.arange(len(lvl))
    parent_pos = tuple(pos_in_level[np.asarray(topo.parents)[lvl]] for lvl in levels[1:])
    order = np.concatenate(levels)
    inverse = np.argsort(order)
    return levels, parent_pos, inverse


def split_configuration(model: Model, q: jax.Array):
    """Base rotation (3, 3), base position (3,) and joint positions (D,) of ``q``."""
    topo, prm = model.topology, model.params
    if topo.floating_base:
        return quat_to_matrix(q[3:7]), q[:3], q[7:]
    return prm.base_rot, prm.base_pos, q


def local_transforms(model: Model, s: jax.Array):
    """Pose of each link in its parent's frame at joint positions ``s``: (L,3,3), (L,3)."""
    topo, prm = model.topology, model.params
    dtype = prm.joint_pos.dtype
    axes = jnp.asarray(topo.axes_array, dtype)
    types = np.asarray(topo.joint_types)
    has_dof = topo.link_dof >= 0
    value = jnp.where(has_dof, s[np.maximum(topo.link_dof, 0)] if topo.num_dofs else 0.0, 0.0)
    rotating = jnp.asarray(np.isin(types, ("revolute", "continuous")))
    sliding = jnp.asarray(types == "prismatic")
    R_joint = axis_angle_to_matrix(axes, jnp.where(rotating, value, 0.0))
    R_local = matmul3(prm.joint_rot, R_joint)
    p_local = prm.joint_pos + matvec3(prm.joint_rot, axes * jnp.where(sliding, value, 0.0)[:, None])
    return R_local, p_local


def forward_kinematics(model: Model, q: jax.Array) -> Kinematics:
    """World pose of every link and frame at configuration ``q`` (see module docstring)."""
    topo, prm = model.topology, model.params
    model.check_configuration(q)
    R_base, p_base, s = split_configuration(model, q)
    R_local, p_local = local_transforms(model, s)
    levels, parent_pos, inverse = _level_plan(topo)
    Rs, ps = [R_base[None]], [p_base[None]]
    barrier = _level_barriers_on()
    for lvl, par in zip(levels[1:], parent_pos):
        R_par, p_par = Rs[-1][par], ps[-1][par]
        R_lvl, p_lvl = matmul3(R_par, R_local[lvl]), p_par + matvec3(R_par, p_local[lvl])
        if barrier:
            R_lvl, p_lvl = jax.lax.optimization_barrier((R_lvl, p_lvl))
        Rs.append(R_lvl)
        ps.append(p_lvl)
    R = jnp.concatenate(Rs)[inverse]
    p = jnp.concatenate(ps)[inverse]
    axes = matvec3(R, jnp.asarray(topo.axes_array, p.dtype))
    com = p + matvec3(R, prm.com)
    return Kinematics(R=R, p=p, axes=axes, com=com, s=s)


def frame_indices(topo: Topology, frames: Sequence[str] | str) -> np.ndarray:
    """Static link indices of frame names (raises ModelError naming unknown frames)."""
    if isinstance(frames, str):
        frames = [frames]
    return np.asarray([topo.link_index(f) for f in frames], dtype=np.int32)


def point_jacobians(model: Model, kin: Kinematics, owners: np.ndarray, points: jax.Array) -> jax.Array:
    """Jacobians (K, 6, nv) of world points rigidly attached to links ``owners`` (K,).

    Rows ``[linear; angular]`` in world coordinates; ``points`` (K, 3) in the world.
    """
    topo = model.topology
    owners = np.asarray(owners, dtype=np.int32)
    K = len(owners)
    dl = topo.dof_links
    mask = jnp.asarray(topo.ancestors[dl][:, owners].T, points.dtype)  # (K, D)
    types = np.asarray(topo.joint_types)[dl]
    sliding = jnp.asarray(types == "prismatic")[None, :, None]
    a = kin.axes[dl][None]  # (1, D, 3)
    lever = points[:, None, :] - kin.p[dl][None]
    lin = jnp.where(sliding, a, jnp.cross(a, lever)) * mask[..., None]
    ang = jnp.where(sliding, 0.0, a) * mask[..., None]
    J_dofs = jnp.concatenate([lin, ang], axis=-1).transpose(0, 2, 1)  # (K, 6, D)
    if not topo.floating_base:
        return J_dofs
    eye = jnp.broadcast_to(jnp.eye(3, dtype=points.dtype), (K, 3, 3))
    r = points - kin.p[0][None]
    J_base = jnp.concatenate(
        [jnp.concatenate([eye, -skew(r)], -1), jnp.concatenate([jnp.zeros_like(eye), eye], -1)], -2
    )
    return jnp.concatenate([J_base, J_dofs], axis=-1)


def frame_jacobians(model: Model, kin: Kinematics, frames: Sequence[str] | str) -> jax.Array:
    """Jacobians (K, 6, nv) of named frames' origins (LOCAL_WORLD_ALIGNED rows)."""
    idx = frame_indices(model.topology, frames)
    return point_jacobians(model, kin, idx, kin.p[idx])


def link_jacobians(model: Model, kin: Kinematics) -> jax.Array:
    """Jacobians (L, 6, nv) of every link frame origin."""
    idx = np.arange(model.topology.num_links, dtype=np.int32)
    return point_jacobians(model, kin, idx, kin.p)


def subtree_mass_moments(model: Model, kin: Kinematics):
    """Mass (L,) and first mass moment sum(m c) (L, 3) of every link's subtree."""
    A = jnp.asarray(model.topology.ancestors, kin.p.dtype)
    m = model.params.mass
    return A @ m, A @ (m[:, None] * kin.com)


def center_of_mass(model: Model, kin: Kinematics) -> jax.Array:
    """Whole-body CoM (3,) in the world (m); zero-mass models give the base origin."""
    m = model.params.mass
    total = jnp.sum(m)
    # Guard the division: an all-massless model has no CoM.
    safe_total = jnp.where(total > 0, total, 1.0)
    return jnp.where(total > 0, jnp.sum(m[:, None] * kin.com, 0) / safe_total, kin.p[0])


def mass_moment_jacobian(model: Model, kin: Kinematics) -> jax.Array:
    """Jacobian (3, nv) of ``sum_k m_k c_k`` (total mass times the CoM Jacobian)."""
    topo = model.topology
    dl = topo.dof_links
    M_sub, mc_sub = subtree_mass_moments(model, kin)
    types = np.asarray(topo.joint_types)[dl]
    sliding = jnp.asarray(types == "prismatic")[:, None]
    a = kin.axes[dl]
    cols = jnp.where(sliding, M_sub[dl][:, None] * a, jnp.cross(a, mc_sub[dl] - M_sub[dl][:, None] * kin.p[dl]))
    J = cols.T  # (3, D)
    if not topo.floating_base:
        return J
    total = M_sub[0]
    J_base = jnp.concatenate([total * jnp.eye(3, dtype=J.dtype), -skew(mc_sub[0] - total * kin.p[0])], -1)
    return jnp.concatenate([J_base, J], -1)


def com_jacobian(model: Model, kin: Kinematics) -> jax.Array:
    """CoM Jacobian (3, nv) in world coordinates."""
    total = jnp.sum(model.params.mass)
    return mass_moment_jacobian(model, kin) / jnp.where(total > 0, total, 1.0)
