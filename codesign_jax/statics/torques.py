"""Static joint torques of a coupled scene: the paper's N_Lambda projection and a fast equivalent.

Both solve ``B tau + Q^T f = g`` for the minimum-norm ``tau`` (see
``docs/statics.md`` for the derivation):

* :func:`nlambda_torques` — the reference formula
  ``tau = (N_Lambda B)^+ N_Lambda g`` with
  ``N_Lambda = I - Q^T (Q M^-1 Q^T)^+ Q M^-1``. ``N_Lambda`` is a projector whose
  null space is ``range(Q^T)``, so ``N_Lambda (B tau - g) = 0`` holds exactly
  when some ``f`` balances ``B tau - g``: the solution set is the same affine set
  of torques, and the pseudo-inverse picks its minimum-norm point.
* :func:`fast_torques` — no mass matrix: with the unactuated (base / load) rows
  ``u`` and the actuated rows ``a``, ``tau = g_a - Q_a^T f`` where ``f``
  minimizes ``||g_a - Q_a^T f||^2`` subject to ``Q_u^T f = g_u``. Its KKT system,
  with the harmless term ``Q_u (Q_u^T f - g_u) = 0`` added to the stationarity
  row, reads ``[[Q Q^T, Q_u], [Q_u^T, 0]] [f; lam] = [Q g; g_u]``: one Cholesky
  of the (m, m) matrix ``Q Q^T`` and one of an (n_u, n_u) Schur complement.

The two agree (to rounding) whenever the statics are consistent, i.e. some
``(tau, f)`` satisfies them exactly; they differ by construction only when
``g_u`` is outside ``range(Q_u^T)`` (the contacts cannot hold some agent's base
or the load, e.g. a load held at one point): then no static solution exists,
``N_Lambda`` returns an oblique least-squares torque and the fast path the
torque of the ``f`` that balances the base rows best in the regularized sense;
both report a non-zero ``residual``.
"""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
from jax import lax
from jax.scipy.linalg import cho_solve

from .pinv import jw_pinv


class TorqueSolution(NamedTuple):
    """Solution of the coupled statics (shapes for one instance).

    Attributes:
        tau: (n_a,) joint torques of the actuated coordinates (N m).
        f: (m,) contact wrenches in contact-row order (N, N m).
        residual: () ``||B tau + Q^T f - g||`` (N, N m).
        rank_ratio: () smallest squared Cholesky pivot of ``Q Q^T`` (fast path)
            or smallest kept singular value ratio (N_Lambda path), relative;
            near 0 when contact rows are (nearly) dependent.
        rank_deficient: () True when the contact rows or the base rows are
            (numerically) dependent: duplicated contacts, or contacts that do
            not fix some free body. Answers are then minimum-norm, never NaN.
    """

    tau: jax.Array
    f: jax.Array
    residual: jax.Array
    rank_ratio: jax.Array
    rank_deficient: jax.Array


def default_tolerances(dtype) -> tuple[float, float]:
    """(regularization, rank tolerance), both relative, for float64 or float32."""
    # The shift bounds how much rounding noise the solve can add along dependent
    # rows (noise / shift); refinement removes its bias on the independent ones.
    if jnp.finfo(dtype).bits >= 64:
        return 1e-9, 1e-7
    return 1e-5, 1e-4


def default_refine(dtype) -> int:
    """Iterative-refinement steps of the fast path: as many as reach the dtype's rounding floor.

    Against the float64 N_Lambda formula on the paper's scene, float32 torques reach a
    median relative error of 2e-6 after one step (3e-4 with none) and gain nothing from
    more; float64 keeps three (the 1e-8 agreement the tests ask for, with margin).
    """
    return 3 if jnp.finfo(dtype).bits >= 64 else 1


def default_rcond(dtype) -> float:
    """Relative singular-value cut-off of the N_Lambda pseudo-inverses (DESIGN: ``N_Lambda B`` is rank-deficient)."""
    return 1e-10 if jnp.finfo(dtype).bits >= 64 else 1e-5


def default_inverse() -> bool:
    """Whether the fast path forms explicit inverses of its Cholesky factors on the default backend.

    On GPUs batched triangular solves are slow and matrix products fast; on the
    CPU the triangular solves of these small (36 x 36) systems are cheaper than
    forming the inverses (``codesign bench statics``, breakdown rows).
    """
    return jax.default_backend() != "cpu"


DECOMPOSITIONS = ("svd", "eigh")


def default_decomposition() -> str:
    """How the N_Lambda path computes its general pseudo-inverses on the default backend.

    ``"eigh"`` (:func:`jw_pinv`) on accelerators: there JAX runs batched SVDs of
    matrices larger than 32 x 32 one matrix at a time (~330 evaluations/s on an
    H200 whatever the batch), while ``eigh`` is batched for any size. ``"svd"``
    (``jnp.linalg.pinv``) on the CPU, where LAPACK's SVD of the (76, 58) and
    (76, 36) matrices is about twice as fast as the symmetric eigen-decomposition
    of their (134, 134) and (112, 112) Jordan-Wielandt matrices (paper inputs,
    batch 256, a shared 2-core CPU, two runs: svd 833-860 vs eigh 369-425
    evaluations/s in float32, 478-718 vs 229-359 in float64). Both give the same
    answer to rounding (8e-15 relative in float64).
    """
    return "svd" if jax.default_backend() == "cpu" else "eigh"


def _residual(g, Q, a, tau, f) -> jax.Array:
    r = Q.T @ f - g
    return jnp.linalg.norm(r.at[a].add(tau))


def _shifted(A, rel):
    """``A + rel * mean(diag A) * I`` and the scale ``mean(diag A)`` (SPD A stays so in rounding)."""
    n = A.shape[-1]
    scale = jnp.trace(A) / n
    # An all-zero A (no contacts, zero gravity) must not give a zero pivot.
    scale = jnp.where(scale > 0, scale, 1.0)
    return A + (rel * scale) * jnp.eye(n, dtype=A.dtype), scale


def sweep_inverse(A) -> tuple[jax.Array, jax.Array]:
    """Inverse of an SPD matrix by Gauss-Jordan sweeps, and its pivots.

    No pivoting is needed for SPD matrices. The ``k``-th pivot equals the squared
    ``k``-th diagonal entry of the Cholesky factor. Each sweep is one rank-one update
    of the whole matrix, i.e. elementwise work over the batch. On a GPU that work runs
    at full width, where a batched LAPACK-style factorization of many small matrices
    does not.

    Args:
        A: (n, n) symmetric positive definite.

    Returns:
        ``(A^-1, pivots)``: (n, n) and (n,).
    """
    n = A.shape[-1]
    idx = jnp.arange(n)

    def sweep(k, carry):
        A, piv = carry
        e = idx == k
        col = lax.dynamic_index_in_dim(A, k, axis=1, keepdims=False)
        p = col[k]
        row = jnp.where(e, 1.0, lax.dynamic_index_in_dim(A, k, axis=0, keepdims=False)) / p
        A = jnp.where(e[None, :], 0.0, A) - jnp.where(e, 0.0, col)[:, None] * row[None, :]
        A = jnp.where(e[:, None], row[None, :], A)
        return A, piv.at[k].set(p)

    return lax.fori_loop(0, n, sweep, (A, jnp.zeros((n,), A.dtype)))


def fast_torques(
    g,
    Q,
    unactuated,
    actuated,
    *,
    reg: float | None = None,
    rank_tol: float | None = None,
    refine: int | None = None,
    inverse: bool | str | None = None,
) -> TorqueSolution:
    """Minimum-norm static torques without the mass matrix (see module docstring).

    Args:
        g: (n,) stacked gravity vector.
        Q: (m, n) coupling matrix.
        unactuated: (n_u,) static indices of the unactuated coordinates.
        actuated: (n_a,) static indices of the actuated coordinates.
        reg: relative Tikhonov shift of both Cholesky factorizations (default
            by dtype); iterative refinement on the exact system removes its bias.
        rank_tol: relative pivot below which the rows count as dependent.
        refine: iterative-refinement steps (default by dtype: :func:`default_refine`).
        inverse: True forms the explicit inverses of the two Cholesky-factorized
            blocks once, so that every later solve is a matrix product (faster
            in batch on GPUs); ``"sweep"`` forms them by Gauss-Jordan sweeps
            (:func:`sweep_inverse`) with no factorization call; False solves with
            the triangular factors each time (faster on the CPU).
            Default: :func:`default_inverse`.

    Returns:
        TorqueSolution; with dependent contact rows ``f`` is the minimum-norm
        wrench (the regularized iterates stay in ``range(Q)``).
    """
    dreg, dtol = default_tolerances(g.dtype)
    reg = dreg if reg is None else reg
    rank_tol = dtol if rank_tol is None else rank_tol
    inverse = default_inverse() if inverse is None else inverse
    if not (isinstance(inverse, bool) or inverse == "sweep"):
        raise ValueError(f"inverse must be True, False or 'sweep', got {inverse!r}")
    refine = default_refine(g.dtype) if refine is None else refine
    u, a = tuple(int(i) for i in unactuated), tuple(int(i) for i in actuated)
    f, rank_ratio = _kkt_wrench(g, Q, u, float(reg), int(refine), inverse)
    ai = np.asarray(a, dtype=np.int32)
    tau = g[ai] - Q[:, ai].T @ f
    rank_ratio = jax.lax.stop_gradient(rank_ratio)
    return TorqueSolution(tau, f, _residual(g, Q, ai, tau, f), rank_ratio, rank_ratio < rank_tol)


class KKTFactors(NamedTuple):
    """The fast path's KKT system, factorized once per evaluation.

    ``Hinv`` and ``Sinv`` are the explicit inverses of the shifted ``H = Q Q^T``
    and of its Schur complement: every later solve (the refinement steps and the
    JVP's many right-hand sides) is then a matrix product, which batches far
    better than repeated triangular solves on GPUs. Refinement against the exact
    system removes the inverses' rounding.
    """

    H: jax.Array  # (m, m)
    L: jax.Array | None  # (m, m) Cholesky factor of the shifted H; None with sweep inverses
    h_scale: jax.Array
    h_pivots: jax.Array  # (m,) squared Cholesky pivots of the shifted H
    Hinv: jax.Array | None  # (m, m); None: solves use the Cholesky factors
    Y: jax.Array | None  # (m, n_u) H^-1 Q_u
    Ls: jax.Array | None  # (n_u, n_u) Cholesky factor of the shifted Schur complement
    s_scale: jax.Array | None
    s_pivots: jax.Array | None  # (n_u,)
    Sinv: jax.Array | None  # (n_u, n_u) or None


def _chol_inverse(L):
    eye = jnp.eye(L.shape[-1], dtype=L.dtype)
    return cho_solve((L, True), eye)


def _factor_block(A, reg, inverse):
    """(L, scale, squared pivots, inverse or None) of the shifted SPD block ``A``."""
    As, scale = _shifted(A, reg)
    if inverse == "sweep":
        Ainv, piv = sweep_inverse(As)
        return None, scale, piv, Ainv
    L = jnp.linalg.cholesky(As)
    return L, scale, jnp.diagonal(L) ** 2, _chol_inverse(L) if inverse else None


def _kkt_factor(g, Q, u, reg, inverse) -> KKTFactors:
    """Factorizations of the fast path's KKT system (with explicit inverses unless ``inverse`` is False)."""
    ui = np.asarray(u, dtype=np.int32)
    H = Q @ Q.T
    L, h_scale, h_piv, Hinv = _factor_block(H, reg, inverse)
    if not len(u):
        return KKTFactors(H, L, h_scale, h_piv, Hinv, None, None, None, None, None)
    Qu = Q[:, ui]
    Y = Hinv @ Qu if Hinv is not None else cho_solve((L, True), Qu)  # H^-1 Q_u (m, n_u)
    Ls, s_scale, s_piv, Sinv = _factor_block(Qu.T @ Y, reg, inverse)
    return KKTFactors(H, L, h_scale, h_piv, Hinv, Y, Ls, s_scale, s_piv, Sinv)


def _solve_with(inv, L, r):
    return inv @ r if inv is not None else cho_solve((L, True), r)


def kkt_apply(fact: KKTFactors, Qu, r1, r2):
    """Solve the regularized ``[[H + eps, Q_u], [Q_u^T, -delta]] [f; lam] = [r1; r2]`` (Schur complement)."""
    z = _solve_with(fact.Hinv, fact.L, r1)
    if fact.Y is None:
        return z, None
    lam = _solve_with(fact.Sinv, fact.Ls, Qu.T @ z - r2)
    return z - fact.Y @ lam, lam


def kkt_primal(g, Q, u, reg, refine, inverse):
    """The fast path's KKT solution: ``(f, lam, refinement ratio, KKTFactors)`` (the factors serve its tangents)."""
    ui = np.asarray(u, dtype=np.int32)
    fact = _kkt_factor(g, Q, u, reg, inverse)
    H, Y = fact.H, fact.Y
    Qu = Q[:, ui] if len(u) else None
    b1 = Q @ g
    gu = g[ui] if len(u) else None
    f, lam = kkt_apply(fact, Qu, b1, gu)
    for _ in range(refine):
        if Y is None:
            df, _ = kkt_apply(fact, Qu, b1 - H @ f, None)
            f = f + df
        else:
            df, dlam = kkt_apply(fact, Qu, b1 - H @ f - Qu @ lam, gu - Qu.T @ f)
            f, lam = f + df, lam + dlam
    m = Q.shape[0]
    ratio = jnp.min(fact.h_pivots) / fact.h_scale if m else jnp.ones((), g.dtype)
    if Y is not None:
        ratio = jnp.minimum(ratio, jnp.min(fact.s_pivots) / fact.s_scale)
    return f, lam, ratio, fact


def _kkt_wrench(g, Q, u, reg, refine, inverse):
    """Wrench ``f`` (m,) of the fast path and the rank ratio, with an implicit-function JVP."""
    return _kkt_wrench_jvp(u, reg, refine, inverse)(g, Q)


_JVP_CACHE: dict = {}


def _kkt_wrench_jvp(u, reg, refine, inverse):
    """A custom-JVP solve for static (u, reg, refine).

    Differentiating the factorizations directly makes forward mode (``jacfwd``)
    push every tangent through batched Cholesky and triangular-solve JVPs,
    which is orders of magnitude slower on CPU. Instead, tangents come from the
    KKT system itself: ``K dy = db - dK y``, solved with the primal's factors as
    one multi-right-hand-side solve.
    """
    key = (u, reg, refine, inverse)
    if key in _JVP_CACHE:
        return _JVP_CACHE[key]
    ui = np.asarray(u, dtype=np.int32)

    @jax.custom_jvp
    def core(g, Q):
        f, _lam, ratio, _fact = kkt_primal(g, Q, u, reg, refine, inverse)
        return f, ratio

    @core.defjvp
    def core_jvp(primals, tangents):
        g, Q = primals
        dg, dQ = tangents
        f, lam, ratio, fact = kkt_primal(g, Q, u, reg, refine, inverse)
        dH_f = dQ @ (Q.T @ f) + Q @ (dQ.T @ f)
        r1 = dQ @ g + Q @ dg - dH_f
        if len(u):
            Qu, dQu = Q[:, ui], dQ[:, ui]
            r1 = r1 - dQu @ lam
            r2 = dg[ui] - dQu.T @ f
            df, _ = kkt_apply(fact, Qu, r1, r2)
        else:
            df, _ = kkt_apply(fact, None, r1, None)
        return (f, ratio), (df, jnp.zeros_like(ratio))

    _JVP_CACHE[key] = core
    return core


def nullspace_projector(Q, M, rcond: float | None = None) -> jax.Array:
    """``N_Lambda = I - Q^T (Q M^-1 Q^T)^+ Q M^-1`` (n, n); the pseudo-inverse tolerates dependent rows."""
    rcond = default_rcond(Q.dtype) if rcond is None else rcond
    n = M.shape[0]
    Minv_QT = cho_solve(jax.scipy.linalg.cho_factor(M, lower=True), Q.T)  # (n, m)
    Lam = jnp.linalg.pinv(Q @ Minv_QT, rtol=rcond, hermitian=True)
    return jnp.eye(n, dtype=M.dtype) - Q.T @ Lam @ Minv_QT.T


def nlambda_torques(
    g,
    Q,
    M,
    unactuated,
    actuated,
    *,
    rcond: float | None = None,
    rank_tol: float | None = None,
    decomposition: str | None = None,
) -> TorqueSolution:
    """The paper's reference formula ``tau = (N_Lambda B)^+ N_Lambda g`` (see module docstring).

    Args:
        g, Q: as in :func:`fast_torques`.
        M: (n, n) block-diagonal mass matrix (symmetric positive definite).
        unactuated, actuated: static index arrays.
        rcond: relative singular-value cut-off of both pseudo-inverses (default
            1e-10 in float64, 1e-5 in float32: ``N_Lambda B`` is rank-deficient
            by construction and numpy's 1e-15 keeps rounding noise).
        rank_tol: relative singular value of ``Q`` below which rows count as dependent.
        decomposition: how the pseudo-inverses of ``N_Lambda B`` and ``Q^T`` and the
            singular values of ``Q`` are computed: ``"eigh"`` (:func:`jw_pinv`, the
            symmetric eigen-decomposition of the Jordan-Wielandt matrix) or ``"svd"``
            (``jnp.linalg.pinv`` and ``jnp.linalg.svd``). Same cut-off, same answer
            to rounding. Default: :func:`default_decomposition`.

    Returns:
        TorqueSolution; ``f`` is the minimum-norm least-squares wrench
        ``(Q^T)^+ (g - B tau)``.
    """
    rcond = default_rcond(g.dtype) if rcond is None else rcond
    rank_tol = default_tolerances(g.dtype)[1] if rank_tol is None else rank_tol
    decomposition = default_decomposition() if decomposition is None else decomposition
    if decomposition not in DECOMPOSITIONS:
        raise ValueError(f"decomposition must be one of {DECOMPOSITIONS}, got {decomposition!r}")
    a = np.asarray(actuated)
    del unactuated  # B selects the actuated coordinates; the base rows are implied
    N = nullspace_projector(Q, M, rcond)
    r_g = N @ g
    if decomposition == "eigh":
        tau = jw_pinv(N[:, a], float(rcond))[0] @ r_g
        QT_pinv, sv = jw_pinv(Q.T, float(rcond))  # the singular values of Q^T are those of Q
    else:
        tau = jnp.linalg.pinv(N[:, a], rtol=rcond) @ r_g
        QT_pinv = jnp.linalg.pinv(Q.T, rtol=rcond)
        sv = jnp.linalg.svd(Q, compute_uv=False) if Q.shape[0] else None
    r = g.at[a].add(-tau)
    f = QT_pinv @ r
    if Q.shape[0]:
        ratio = (sv[-1] / jnp.where(sv[0] > 0, sv[0], 1.0)) ** 2
    else:
        ratio = jnp.ones((), g.dtype)
    ratio = jax.lax.stop_gradient(ratio)
    return TorqueSolution(tau, f, _residual(g, Q, a, tau, f), ratio, ratio < rank_tol)
