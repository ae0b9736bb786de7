"""Bound- and equality-constrained nonlinear least squares, pure JAX.

Problem::

    minimize    ||r(x)||^2
    subject to  c(x) = 0,   lower <= x <= upper

Method: augmented Lagrangian outer loop; each subproblem
``||r||^2 + rho ||c + lam / rho||^2`` is itself a least-squares problem, solved
by projected Levenberg-Marquardt steps (variables at an active bound whose
gradient pushes outwards are frozen for the step, then the step is clipped to
the box). Fixed iteration counts keep the solver ``vmap``-able: many restarts
and problems run as one batched program.

The returned Lagrange multipliers satisfy ``grad ||r||^2 + J_c^T lam ~= 0`` on the
free variables at a converged point, which gives design gradients by the
envelope theorem (:func:`lagrangian`).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from typing import Any, NamedTuple

import jax
import jax.numpy as jnp
from jax import lax

Array = jax.Array


@dataclasses.dataclass(frozen=True)
class SolverSettings:
    """Iteration counts and tolerances of :func:`solve`.

    Attributes:
        outer_iterations: augmented-Lagrangian multiplier updates.
        inner_iterations: Levenberg-Marquardt steps per multiplier update.
        rho0: initial penalty weight (relative to the cost's scale).
        rho_growth: penalty growth when the violation does not drop 4x.
        rho_max: penalty cap.
        damping0: initial Levenberg-Marquardt damping (relative to diag(J^T J)).
        tol: constraint tolerance (max |c|) for ``converged``, in the constraints' units.
    """

    outer_iterations: int = 12
    inner_iterations: int = 15
    rho0: float = 10.0
    rho_growth: float = 10.0
    rho_max: float = 1e9
    damping0: float = 1e-3
    tol: float = 1e-5

    def __post_init__(self) -> None:
        from ..errors import CodesignError

        if self.outer_iterations < 1 or self.inner_iterations < 1:
            raise CodesignError("solver iteration counts must be >= 1")
        if not (self.rho0 > 0 and self.rho_growth >= 1 and self.rho_max >= self.rho0):
            raise CodesignError("solver penalty settings must satisfy rho0 > 0, rho_growth >= 1, rho_max >= rho0")
        if not self.tol > 0:
            raise CodesignError("solver tolerance must be positive")


class SolveResult(NamedTuple):
    """Outcome of one solve (leading axes = batch axes when vmapped).

    Attributes:
        x: (n,) solution.
        cost: ``||r(x)||^2``.
        violation: ``max |c(x)|``.
        converged: violation <= tol and finite.
        multipliers: (p,) Lagrange multipliers of ``c``.
    """

    x: Array
    cost: Array
    violation: Array
    converged: Array
    multipliers: Array


def _sq(v: Array) -> Array:
    return jnp.sum(v * v)


def solve(
    residual: Callable[[Array, Any], Array],
    constraint: Callable[[Array, Any], Array],
    x0: Array,
    lower: Array,
    upper: Array,
    args: Any = None,
    settings: SolverSettings = SolverSettings(),
) -> SolveResult:
    """Solve one problem from ``x0``; ``residual(x, args)`` (m,), ``constraint(x, args)`` (p,).

    Pure and traceable: ``jax.vmap(solve, in_axes=(None, None, 0, ...))`` runs restarts.
    Non-finite trial points are rejected, so the iterate stays finite.
    """
    dtype = x0.dtype
    lower = jnp.asarray(lower, dtype)
    upper = jnp.asarray(upper, dtype)
    x0 = jnp.clip(x0, lower, upper)
    p = constraint(x0, args).shape[0]

    def merit_residual(x, lam, rho):
        return jnp.concatenate([residual(x, args), jnp.sqrt(rho) * (constraint(x, args) + lam / rho)])

    def lm_step(carry, _unused, lam, rho):
        x, mu = carry
        F = merit_residual(x, lam, rho)
        J = jax.jacfwd(merit_residual)(x, lam, rho)
        g = J.T @ F
        at_low = (x <= lower) & (g > 0)
        at_high = (x >= upper) & (g < 0)
        free = ~(at_low | at_high)
        Jf = J * free[None, :]
        H = Jf.T @ Jf
        diag = jnp.diagonal(H)
        # Marquardt scaling plus a small absolute floor keeps H + D positive definite.
        D = mu * (diag + 1e-9 * (1.0 + jnp.max(diag)))
        A = H + jnp.diag(D + (~free).astype(dtype))
        step = -jnp.linalg.solve(A, Jf.T @ F)
        step = jnp.where(free & jnp.isfinite(step), step, 0.0)
        x_new = jnp.clip(x + step, lower, upper)
        f_old = _sq(F)
        f_new = _sq(merit_residual(x_new, lam, rho))
        ok = jnp.isfinite(f_new) & (f_new < f_old)
        x = jnp.where(ok, x_new, x)
        mu = jnp.clip(jnp.where(ok, mu * 0.3, mu * 5.0), 1e-12, 1e12)
        return (x, mu), None

    def outer(carry, _unused):
        x, lam, rho, mu, viol_prev = carry
        (x, mu), _ = lax.scan(lambda c, u: lm_step(c, u, lam, rho), (x, mu), None, length=settings.inner_iterations)
        c = constraint(x, args)
        viol = jnp.max(jnp.abs(c)) if p else jnp.zeros((), dtype)
        lam = lam + rho * c
        grow = viol > 0.25 * viol_prev
        rho = jnp.where(grow, jnp.minimum(rho * settings.rho_growth, settings.rho_max), rho)
        # A fresh damping after each multiplier update: the subproblem changed.
        mu = jnp.asarray(settings.damping0, dtype)
        return (x, lam, rho, mu, viol), None

    init = (
        x0,
        jnp.zeros(p, dtype),
        jnp.asarray(settings.rho0, dtype),
        jnp.asarray(settings.damping0, dtype),
        jnp.asarray(jnp.inf, dtype),
    )
    (x, lam, _rho, _mu, _v), _ = lax.scan(outer, init, None, length=settings.outer_iterations)
    cost = _sq(residual(x, args))
    c = constraint(x, args)
    viol = jnp.max(jnp.abs(c)) if p else jnp.zeros((), dtype)
    converged = (viol <= settings.tol) & jnp.isfinite(cost) & jnp.all(jnp.isfinite(x))
    # The merit's multiplier estimate lam is half the multiplier of ||r||^2 + nu . c.
    return SolveResult(x=x, cost=cost, violation=viol, converged=converged, multipliers=2.0 * lam)


def best_of(results: SolveResult, axis: int = 0) -> SolveResult:
    """Pick, along ``axis`` (the restarts), the lowest-cost converged solution.

    When no restart converged, the one with the smallest violation is returned
    (its ``converged`` flag stays False).
    """
    big = jnp.asarray(jnp.inf, results.cost.dtype)
    cost = jnp.where(jnp.isfinite(results.cost), results.cost, big)
    key = jnp.where(results.converged, cost, big)
    any_ok = jnp.any(results.converged, axis=axis, keepdims=True)
    viol = jnp.where(jnp.isfinite(results.violation), results.violation, big)
    idx = jnp.where(any_ok, jnp.argmin(key, axis=axis, keepdims=True), jnp.argmin(viol, axis=axis, keepdims=True))

    def take(leaf):
        ix = idx.reshape(idx.shape + (1,) * (leaf.ndim - idx.ndim))
        return jnp.squeeze(jnp.take_along_axis(leaf, ix, axis=axis), axis=axis)

    return jax.tree_util.tree_map(take, results)


def lagrangian(residual: Callable, constraint: Callable, x: Array, multipliers: Array, args: Any) -> Array:
    """``||r(x)||^2 + lam . c(x)``: its derivative w.r.t. problem data at a solution is the
    derivative of the optimal cost (envelope theorem), valid when the active bounds do not change."""
    return _sq(residual(x, args)) + jnp.dot(multipliers, constraint(x, args))
