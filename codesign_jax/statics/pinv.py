"""Pseudo-inverse of a general matrix from one symmetric eigen-decomposition (the N_Lambda path's
:func:`jw_pinv`): JAX's GPU ``eigh`` is batched for any size, its SVD of matrices above 32 x 32 runs one
matrix at a time."""

from __future__ import annotations

import functools

import jax
import jax.numpy as jnp


def _jw_eigh(A):
    """Eigenvalues (ascending) and eigenvectors of the Jordan-Wielandt matrix ``[[0, A], [A^T, 0]]``."""
    r, c = A.shape
    J = jnp.block([[jnp.zeros((r, r), A.dtype), A], [A.T, jnp.zeros((c, c), A.dtype)]])
    return jnp.linalg.eigh(J, symmetrize_input=False)


def _jw_pinv_primal(A, rtol):
    r, c = A.shape
    k = min(r, c)
    if k == 0:
        return jnp.zeros((c, r), A.dtype), jnp.zeros((0,), A.dtype), None
    w, V = _jw_eigh(A)
    # The k largest eigenvalues are the singular values (the rest: their negatives and
    # |r - c| zeros); keep those above the relative cut-off, as jnp.linalg.pinv does.
    w, V = w[-k:], V[:, -k:]
    keep = w > rtol * w[-1]  # all False for A = 0 (w = 0): pinv(0) = 0, no NaN
    scale = jnp.where(keep, 2.0 / jnp.where(keep, w, 1.0), 0.0)
    top, bot = V[:r], V[r:]  # eigenvector of +sigma: [u; v] / sqrt(2)
    P = (bot * scale) @ top.T
    return P, jnp.maximum(w[::-1], 0.0), (top, bot)


@functools.partial(jax.custom_jvp, nondiff_argnums=(1,))
def jw_pinv(A, rtol: float) -> tuple[jax.Array, jax.Array]:
    """Pseudo-inverse and singular values of a general matrix from one symmetric eigen-decomposition.

    The Jordan-Wielandt matrix ``J = [[0, A], [A^T, 0]]`` ((r + c) square,
    symmetric) has the eigenvalues ``+-sigma_i`` and ``|r - c|`` zeros; the
    eigenvector of ``+sigma_i`` is ``[u_i; v_i] / sqrt(2)``. Hence
    ``A^+ = sum_{lambda_i > rtol * lambda_max} 2 w_bot w_top^T / lambda_i``: the
    cut-off of ``jnp.linalg.pinv(A, rtol=rtol)``, unchanged by the choice of basis
    within repeated eigenvalues, and the condition number is not squared (as it
    would be through ``A^T A``). Why: JAX's GPU ``eigh`` is batched for any size,
    its SVD of matrices above 32 x 32 runs one matrix at a time.

    Args:
        A: (r, c) any matrix; r or c may be 0.
        rtol: relative singular-value cut-off (static).

    Returns:
        ``(A^+, s)``: (c, r) pseudo-inverse (zeros for ``A = 0``) and the
        (min(r, c),) singular values in descending order (rounding-level values
        of zero singular values are clipped at 0). Differentiable: the
        pseudo-inverse's tangent is Golub and Pereyra's formula (as in
        ``jnp.linalg.pinv``), the singular values' ``u_i^T dA v_i``.
    """
    P, s, _ = _jw_pinv_primal(A, rtol)
    return P, s


@jw_pinv.defjvp
def _jw_pinv_jvp(rtol, primals, tangents):
    (A,), (dA,) = primals, tangents
    P, s, vecs = _jw_pinv_primal(A, rtol)
    if vecs is None:
        return (P, s), (jnp.zeros_like(P), jnp.zeros_like(s))
    top, bot = vecs
    # d(A^+) (Golub & Pereyra 1973), for A^+ of constant rank.
    PPt, PtP = P @ P.T, P.T @ P
    dP = -P @ dA @ P + PPt @ dA.T @ (jnp.eye(A.shape[0], dtype=A.dtype) - A @ P)
    dP = dP + (jnp.eye(A.shape[1], dtype=A.dtype) - P @ A) @ dA.T @ PtP
    ds = 2.0 * jnp.sum(top * (dA @ bot), axis=0)[::-1]  # u_i^T dA v_i
    return (P, s), (dP, ds)
