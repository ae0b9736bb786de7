"""Jacobians of the fast-path torques w.r.t. agent postures, without the tangent of ``Q``.

Forward mode through :func:`~codesign_jax.statics.torques.fast_torques` pushes
every posture direction through the whole coupling matrix: ``P`` tangents of
the dense ``(m, n)`` matrix ``Q``, multiplied by the KKT factors one small
matrix at a time. The implicit-function tangent of the KKT system only needs
``Q``'s tangent applied to a few fixed vectors, though::

    r1 = dQ g + Q dg - dQ (Q^T f) - Q (dQ^T f) - dQ_u lam
    r2 = dg_u - (dQ^T f)_u
    [df; dlam] = K^-1 [r1; r2]          (the primal's factors, one multi-RHS solve)
    dtau = dg_a - (dQ^T f)_a - Q_a^T df

Here the products ``dQ V`` (``V = [g, Q^T f, lam]``, fixed at the primal) and
``dQ^T f`` come from forward mode over each agent's own posture only: its
frame Jacobians times those vectors, so only the agent's ``P_A`` directions
enter its kinematics, and nothing of size ``m n P`` is formed. Loads (agents
without posture variables) are held fixed.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from ..dynamics import gravity_from_kinematics
from ..kinematics import Kinematics, frame_jacobians
from ..model import Model
from .scene import Scene
from .torques import default_tolerances, kkt_apply, kkt_primal


class Primal(NamedTuple):
    """Fast-path solution at the primal point with what its tangents need (one instance)."""

    tau: jax.Array  # (n_a,)
    f: jax.Array  # (m,)
    lam: jax.Array  # (n_u,) multipliers of the unactuated rows
    fact: object  # the KKT factors
    V: jax.Array  # (n, 3) fixed vectors [g, Q^T f, lam scattered onto the unactuated rows]


def fast_primal(
    scene: Scene,
    g: jax.Array,
    Q: jax.Array,
    *,
    reg: float | None = None,
    refine: int = 0,
    inverse: bool = True,
) -> Primal:
    """The fast path's torques and wrenches (as :func:`fast_torques` with ``refine``) and the KKT factors.

    ``inverse`` defaults to True on every backend: the tangents solve with one
    right-hand side per posture variable, where products with the explicit
    inverses beat triangular solves on the CPU too.
    """
    lay = scene.layout
    reg = default_tolerances(g.dtype)[0] if reg is None else reg
    u = tuple(int(i) for i in lay.unactuated)
    f, lam, _ratio, fact = kkt_primal(g, Q, u, float(reg), int(refine), bool(inverse))
    tau = g[lay.actuated] - Q[:, lay.actuated].T @ f
    lam_full = jnp.zeros_like(g) if lam is None else jnp.zeros_like(g).at[lay.unactuated].set(lam)
    V = jnp.stack([g, Q.T @ f, lam_full], 1)
    return Primal(tau, f, lam, fact, V)


class AgentProducts(NamedTuple):
    """One agent's share of the tangent products (tangent axis last after ``jacfwd``)."""

    g: jax.Array  # (nv_A,) gravity rows of the agent
    QV: jax.Array  # (rows_A, 3) rows of Q V for the agent's own contacts
    Qtf: jax.Array  # (nv_A,) the agent's columns of Q^T f


def agent_contacts(scene: Scene, agent: str) -> tuple:
    """The contacts whose ``agent`` is ``agent`` (the frames that move with its posture), in scene order."""
    return tuple(c for c in scene.contacts if c.agent == agent)


def agent_products(
    scene: Scene, agent: str, model: Model, kin: Kinematics, V: jax.Array, f: jax.Array, gravity=None
) -> AgentProducts:
    """``g_A``, the agent's rows of ``Q V`` and its columns of ``Q^T f`` from its kinematics.

    Only the agent's own frame Jacobians enter (a grasp row's load part is fixed),
    so forward mode over the agent's posture gives its blocks of ``dg``, ``dQ V`` and ``dQ^T f``.
    """
    lay = scene.layout
    sa = lay.velocity_slices[agent]
    contacts = agent_contacts(scene, agent)
    g = gravity_from_kinematics(model, kin, gravity)
    names = list(dict.fromkeys(c.frame for c in contacts))
    J = frame_jacobians(model, kin, names) if names else None
    rows, qtf = [], jnp.zeros_like(g)
    for c in contacts:
        Jc = J[names.index(c.frame)][: c.dim]  # (dim, nv_A)
        rows.append(Jc @ V[sa])
        qtf = qtf + Jc.T @ f[lay.contact_slices[c.name]]
    QV = jnp.concatenate(rows, 0) if rows else jnp.zeros((0, V.shape[1]), g.dtype)
    return AgentProducts(g, QV, qtf)


def torque_tangents(
    scene: Scene, Q: jax.Array, primal: Primal, blocks: Mapping[str, AgentProducts], sizes: Mapping[str, int]
) -> jax.Array:
    """Jacobian ``d tau / d z`` (n_a, P) from each agent's product tangents.

    Args:
        scene: the scene.
        Q: (m, n) coupling matrix at the primal point.
        primal: :func:`fast_primal` at that point.
        blocks: {agent: AgentProducts whose leaves carry a trailing tangent axis of
            length ``sizes[agent]``}, in the order of the posture vector's blocks.
        sizes: {agent: number of its posture variables}.
    """
    lay = scene.layout
    n, m = lay.nv, lay.num_rows
    P = int(sum(sizes[a] for a in blocks))
    dtype = Q.dtype
    dg = jnp.zeros((n, P), dtype)
    dQtf = jnp.zeros((n, P), dtype)
    dQV = jnp.zeros((m, 3, P), dtype)
    off = 0
    for agent, b in blocks.items():
        cols = slice(off, off + sizes[agent])
        sa = lay.velocity_slices[agent]
        dg = dg.at[sa, cols].set(b.g)
        dQtf = dQtf.at[sa, cols].set(b.Qtf)
        rows = np.concatenate(
            [
                np.arange(lay.contact_slices[c.name].start, lay.contact_slices[c.name].stop)
                for c in agent_contacts(scene, agent)
            ]
            or [np.zeros(0, np.int64)]
        )
        dQV = dQV.at[rows, :, cols].set(b.QV)
        off += sizes[agent]
    u, a = lay.unactuated, lay.actuated
    r1 = dQV[:, 0] + Q @ dg - dQV[:, 1] - Q @ dQtf - dQV[:, 2]
    if len(u):
        df, _ = kkt_apply(primal.fact, Q[:, u], r1, dg[u] - dQtf[u])
    else:
        df, _ = kkt_apply(primal.fact, None, r1, None)
    return dg[a] - dQtf[a] - Q[:, a].T @ df


def posture_jacobian(
    scene: Scene,
    Q: jax.Array,
    primal: Primal,
    agent_terms: Mapping[str, Callable[[jax.Array], tuple[AgentProducts, jax.Array]]],
    postures: Mapping[str, jax.Array],
) -> tuple[jax.Array, dict[str, tuple[jax.Array, jax.Array]]]:
    """``d tau / d z`` and each agent's extra outputs with their Jacobians.

    ``agent_terms[A](z_A) -> (AgentProducts, extra)`` computes agent ``A``'s products
    (from its kinematics at ``z_A``) and any extra vector of its own (e.g. its
    constraint residuals); one forward-mode pass over ``z_A`` gives both tangents.

    Returns:
        (dtau (n_a, P), {agent: (extra (k,), d extra / d z_A (k, P_A))}).
    """
    blocks, extras = {}, {}
    for agent, fn in agent_terms.items():

        def with_aux(z, fn=fn):
            out = fn(z)
            return out, out

        jac, (_prod, extra) = jax.jacfwd(with_aux, has_aux=True)(postures[agent])
        blocks[agent] = jac[0]
        extras[agent] = (extra, jac[1])
    sizes = {a: int(postures[a].shape[0]) for a in agent_terms}
    return torque_tangents(scene, Q, primal, blocks, sizes), extras
