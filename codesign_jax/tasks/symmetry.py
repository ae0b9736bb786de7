"""Left-right (sagittal) mirror symmetry of agents and lifting postures.

A humanoid is symmetric under the reflection ``M = diag(1, -1, 1)`` of its base
frame: each joint ``i`` has a mirror joint ``j`` (itself on the midline) whose
position at the zero configuration is ``M p_i`` and whose axis is ``+-M a_i``.
A rotation by ``q`` about ``a`` reflects to a rotation by ``q`` about
``det(M) M a = -M a``, so the mirrored joint angle is ``q_j = +q_i`` when
``a_j = -M a_i`` and ``-q_i`` when ``a_j = M a_i`` (a midline roll or yaw
joint mirrors to minus itself: zero in every symmetric posture). A prismatic
joint's axis is a plain vector: the signs are the other way round.

For a posture ``z = [p_base, phi, s]`` (:mod:`codesign_jax.tasks.posture`) the
base position reflects to ``(x, -y, z)`` and the world rotation vector to
``(-phi_x, phi_y, -phi_z)``; the reference headings of the lifting task (yaw 0
or pi) and its scene (the load level at the origin, handles at +-y) are mirror
invariant, so a posture and its mirror image have the same cost.

Why it matters: the posture problem has many local minima, and random restarts
that break the symmetry waste most of their spread on directions the good
postures do not use. Restarts drawn as symmetric perturbations of a symmetric
nominal posture search the symmetric subspace (half the dimension); the solver
still breaks the symmetry where an asymmetric posture is better. Measured in
results/bench/README.md, optim.
"""

from __future__ import annotations

from typing import NamedTuple

import jax
import numpy as np

from ..model import Model, index_model

#: Reflection of the base frame's y axis.
REFLECTION = np.diag([1.0, -1.0, 1.0])
#: Sign of each base coordinate [x, y, z, phi_x, phi_y, phi_z] under the reflection.
BASE_SIGNS = np.array([1.0, -1.0, 1.0, -1.0, 1.0, -1.0])


class Mirror(NamedTuple):
    """The mirror image of a vector ``v`` is ``sign * v[perm]``.

    Attributes:
        perm: (n,) index of each coordinate's mirror coordinate.
        sign: (n,) +1 or -1.
    """

    perm: np.ndarray
    sign: np.ndarray

    def apply(self, v):
        """Mirror image of ``v`` (..., n): numpy or JAX arrays."""
        return v[..., self.perm] * self.sign.astype(v.dtype)


def joint_mirror(model: Model, position_tol: float = 5e-3, axis_tol: float = 1e-3) -> Mirror | None:
    """The mirror pairing of ``model``'s joints, or None when the model is not symmetric.

    Pairs are found geometrically at the zero configuration (base at the origin,
    identity orientation): the nearest joint within ``position_tol`` (m) of the
    reflected position whose axis is within ``axis_tol`` of ``+-M a``. The position
    tolerance admits models that are symmetric up to millimetres, as real robot
    descriptions often are (the pairing only shapes restarts; it never enters the
    physics). Batched models: the first member.
    """
    if model.batch_shape:
        model = index_model(model, (0,) * len(model.batch_shape))
    topo = model.topology
    D = topo.num_dofs
    R, pos = _zero_configuration_frames(model)
    links = np.asarray(topo.dof_links)
    p = pos[links]
    a = np.einsum("lij,lj->li", R, np.asarray(topo.axes_array, float))[links]
    # A slide along a reflects to a slide along M a (a vector, not a rotation's pseudo-vector).
    slides = np.asarray(topo.joint_types)[links] == "prismatic"
    perm, sign = np.zeros(D, np.int64), np.zeros(D)
    for i in range(D):
        mp, ma = REFLECTION @ p[i], REFLECTION @ a[i]
        dist = np.linalg.norm(p - mp[None], axis=1)
        for j in sorted(np.flatnonzero(dist <= position_tol), key=lambda k: dist[k]):
            if slides[j] != slides[i]:
                continue
            flip = -1.0 if slides[i] else 1.0
            if np.linalg.norm(a[j] + ma) <= axis_tol:
                perm[i], sign[i] = j, flip
                break
            if np.linalg.norm(a[j] - ma) <= axis_tol:
                perm[i], sign[i] = j, -flip
                break
        else:
            return None
    if not np.array_equal(perm[perm], np.arange(D)) or not np.array_equal(sign[perm], sign):
        return None  # not an involution: ambiguous geometry (coincident joints)
    return Mirror(perm, sign)


def _zero_configuration_frames(model: Model) -> tuple[np.ndarray, np.ndarray]:
    """World (R (L, 3, 3), p (L, 3)) of every link at zero joint positions, base at the origin
    (host numpy: at zero the joint motion is the identity, each link sits at its joint origin;
    links are stored parents first, as :class:`~codesign_jax.model.Topology` requires)."""
    prm = model.params
    joint_rot, joint_pos = np.asarray(prm.joint_rot, float), np.asarray(prm.joint_pos, float)
    parents = model.topology.parents
    L = len(parents)
    R, p = np.tile(np.eye(3), (L, 1, 1)), np.zeros((L, 3))
    for i in range(1, L):
        R[i] = R[parents[i]] @ joint_rot[i]
        p[i] = p[parents[i]] + R[parents[i]] @ joint_pos[i]
    return R, p


def posture_mirror(models: list[Model]) -> Mirror | None:
    """The mirror of a concatenated posture vector ``[z_agent0, z_agent1, ...]`` (each ``6 + D``),
    or None when some agent is not symmetric."""
    joints = [joint_mirror(model) for model in models]
    if any(j is None for j in joints):
        return None
    return concatenate(
        [Mirror(np.concatenate([np.arange(6), 6 + j.perm]), np.concatenate([BASE_SIGNS, j.sign])) for j in joints]
    )


def concatenate(mirrors: list[Mirror]) -> Mirror:
    """The mirror of the concatenation of vectors, each mirrored by its own ``mirrors[k]``."""
    offsets = np.cumsum([0] + [len(m.perm) for m in mirrors[:-1]])
    return Mirror(
        np.concatenate([m.perm + off for m, off in zip(mirrors, offsets)]), np.concatenate([m.sign for m in mirrors])
    )


def symmetric_part(v: jax.Array, mirror: Mirror) -> jax.Array:
    """``(v + mirror(v)) / 2``: the mirror-symmetric part of ``v`` (..., n)."""
    return 0.5 * (v + mirror.apply(v))
