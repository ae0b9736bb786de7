"""One coupled statics evaluation: assemble the scene, solve for torques and wrenches, package the result."""

from __future__ import annotations

from collections.abc import Mapping

import jax
import jax.numpy as jnp

from ..model import Model
from .result import StaticsResult
from .scene import Scene, SceneError, assemble
from .torques import TorqueSolution, fast_torques, nlambda_torques

METHODS = ("fast", "nlambda")


def solve_assembly(scene: Scene, g, Q, M=None, *, method: str = "fast", **options) -> TorqueSolution:
    """Solve assembled statics arrays with ``method`` ("fast" or "nlambda"); options go to the solver."""
    lay = scene.layout
    if method == "fast":
        return fast_torques(g, Q, lay.unactuated, lay.actuated, **options)
    if method == "nlambda":
        if M is None:
            raise SceneError("method 'nlambda' needs the mass matrix")
        return nlambda_torques(g, Q, M, lay.unactuated, lay.actuated, **options)
    raise SceneError(f"unknown statics method '{method}' (known: {METHODS})")


def evaluate(
    scene: Scene,
    models: Mapping[str, Model],
    qs: Mapping[str, jax.Array],
    *,
    method: str = "fast",
    gravity=None,
    kinematics=None,
    **options,
) -> StaticsResult:
    """Static torques and wrenches of a scene at one set of configurations.

    A pure function of (models, qs): ``jit``, ``vmap`` (over any leading axes of
    the models' params and the configurations) and ``grad`` apply. Postures need
    not close the kinematic loops (feet on the ground, hands on the handles)
    for the formulas to hold; they are simply evaluated at the given frames.

    Args:
        scene: the static scene.
        models: {agent name: unbatched Model}.
        qs: {agent name: configuration (nq,)}.
        method: "fast" (KKT without mass matrix, default) or "nlambda" (the
            paper's projection, for reference).
        gravity: (3,) gravity acceleration, default (0, 0, -9.81) m/s^2.
        kinematics: optional {agent: Kinematics at qs} to reuse (see :func:`assemble`).
        **options: solver options (``reg``, ``rank_tol``, ``refine``, ``inverse`` for
            "fast"; ``rcond``, ``rank_tol``, ``decomposition`` for "nlambda").

    Raises:
        SceneError: missing or unknown agents, topologies or configuration
            sizes that do not match the scene, an unknown method.
    """
    if method not in METHODS:
        raise SceneError(f"unknown statics method '{method}' (known: {METHODS})")
    asm = assemble(scene, models, qs, gravity=gravity, mass_matrix=method == "nlambda", kinematics=kinematics)
    sol = solve_assembly(scene, asm.g, asm.Q, asm.M, method=method, **options)
    rows = scene.layout.ground_rows
    if len(rows):
        w = sol.f[rows]  # (n_ground, 6) world axes
        Rt = jnp.swapaxes(asm.ground_R, -1, -2)
        foot = jnp.concatenate([jnp.einsum("kij,kj->ki", Rt, w[:, :3]), jnp.einsum("kij,kj->ki", Rt, w[:, 3:])], -1)
    else:
        foot = jnp.zeros((0, 6), sol.f.dtype)
    return StaticsResult(
        tau=sol.tau,
        f=sol.f,
        foot_wrench=foot,
        residual=sol.residual,
        rank_ratio=sol.rank_ratio,
        rank_deficient=sol.rank_deficient,
        scene=scene,
    )
