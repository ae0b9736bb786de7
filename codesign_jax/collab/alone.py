"""The human lifting the box alone: the paper's baseline, the same for every design.

The human moves the whole box (and payload) along the motion by itself: at each
instant its hands hold the box at the motion's load height ``h(t)``
(:func:`codesign_jax.collab.motion.trajectory`) and carry its weight and
inertia, ``m (g + a_z(t)) / 2`` upward per hand, in the human's own
least-effort posture for a box of that mass at that height
(:mod:`codesign_jax.collab.postures`). No robot enters: the baseline depends
on the human, the box, the motion and the effort model only, so every design
is compared against the same number.
"""

from __future__ import annotations

import functools

import jax
import jax.numpy as jnp

from ..model import Model, index_model
from ..precision import precise_jit
from .loads import human_l5s1_with_forces
from .motion import Motion, trajectory
from .postures import HumanPostures, human_configuration

G = 9.81


def alone_l5s1(scenes: tuple, human: Model, post: HumanPostures, box: Model, start, motion: Motion, t):
    """Human L5-S1 flexion torque (T,) (N m) alone along one motion at times ``t`` (T,) (s), and the
    largest constraint residual of its postures.

    ``scenes``: :func:`~codesign_jax.collab.sim.make_scenes`; ``box``: the empty box (the motion's payload
    is added); ``start``: the motion's starting load height (m).
    """
    _, scene, task = scenes
    m = jnp.sum(box.params.mass) + motion.payload
    dh, _, a = trajectory(motion, start, t)

    def one(h, acc):
        F = jnp.zeros((2, 3), h.dtype).at[:, 2].set(m * (G + acc) / 2)
        q, violation = human_configuration(task, human, box, post, h, m)
        return human_l5s1_with_forces(scene, human, q, -F), violation

    tau, violation = jax.vmap(one)(start + dh, a)
    return tau, jnp.max(violation)


@functools.partial(precise_jit, static_argnames=("scenes",))
def alone_batch(scenes: tuple, humans: Model, postures: HumanPostures, box: Model, start, hidx, motion: Motion, t):
    """:func:`alone_l5s1` of each (human hidx[i], motion[i]) pair: ((B, T) N m, (B,) residuals)."""

    def one(h, mo):
        post = jax.tree_util.tree_map(lambda x: x[h], postures)
        return alone_l5s1(scenes, index_model(humans, h), post, box, start, mo, t)

    return jax.vmap(one)(hidx, motion)
