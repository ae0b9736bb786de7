"""The pure-JAX optimizers against closed forms and scipy's SLSQP."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from scipy.optimize import minimize

from codesign_jax.errors import CodesignError
from codesign_jax.optim import (
    AdamSettings,
    GeneticSettings,
    SolverSettings,
    adam_minimize,
    best_of,
    genetic_search,
    lagrangian,
    solve,
)
from codesign_jax.optim.least_squares import chunked_under_vmap

INF = np.inf


def _sphere_residual(x, a):
    return x - a


def _sphere_constraint(x, a):
    return jnp.array([x @ x - 1.0])


_solve_sphere = jax.jit(lambda x0, a, lo, hi: solve(_sphere_residual, _sphere_constraint, x0, lo, hi, a))


def test_projection_on_sphere_closed_form():
    a = jnp.array([3.0, 4.0, 1.0])
    r = _solve_sphere(jnp.full(3, 0.1), a, jnp.full(3, -INF), jnp.full(3, INF))
    assert bool(r.converged)
    np.testing.assert_allclose(r.x, a / jnp.linalg.norm(a), atol=1e-8)
    # KKT multiplier of ||x - a||^2 + nu (x.x - 1): nu = |a| - 1
    np.testing.assert_allclose(r.multipliers[0], jnp.linalg.norm(a) - 1.0, rtol=1e-6)


def test_infeasible_box_reports_not_converged_without_nan():
    a = jnp.array([3.0, 4.0, 1.0])
    r = _solve_sphere(jnp.full(3, 0.1), a, jnp.full(3, -0.5), jnp.full(3, 0.5))
    assert not bool(r.converged)
    assert np.isfinite(float(r.violation)) and float(r.violation) > 0.2
    assert np.all(np.isfinite(np.asarray(r.x)))


@pytest.mark.parametrize("broyden", [False, True])
def test_residuals_never_finite_do_not_report_convergence(broyden):
    """A problem whose residuals are NaN everywhere (e.g. a broken model) is not reported as
    solved: no zero cost or zero violation from the solver's initial placeholders."""
    residual = lambda x, _a: jnp.sqrt(-1.0 - x**2)  # noqa: E731 (NaN for every x)
    constraint = lambda x, _a: x[:1] - 0.5  # noqa: E731
    r = solve(residual, constraint, jnp.zeros(2), -np.ones(2), np.ones(2), None, SolverSettings(broyden=broyden))
    assert not bool(r.converged)
    assert not np.isfinite(float(r.cost))
    assert np.all(np.isfinite(np.asarray(r.x)))


# Planar 3-link chain: reach a target with the end effector, stay close to a preferred posture.
LINKS = np.array([0.5, 0.4, 0.3])
Q_REF = np.array([0.3, 0.6, -0.2])


def _tip(q, xp=jnp):
    angles = xp.cumsum(q)
    return xp.stack([xp.sum(LINKS * xp.cos(angles)), xp.sum(LINKS * xp.sin(angles))])


def _chain_residual(q, target):
    return q - Q_REF


def _chain_constraint(q, target):
    return _tip(q) - target


def test_planar_chain_matches_slsqp():
    target = jnp.array([0.6, 0.7])
    lo, hi = np.full(3, -2.5), np.full(3, 2.5)
    r = jax.jit(lambda x0: solve(_chain_residual, _chain_constraint, x0, lo, hi, target))(jnp.zeros(3))
    ref = minimize(
        lambda q: np.sum((q - Q_REF) ** 2),
        np.zeros(3),
        method="SLSQP",
        bounds=list(zip(lo, hi)),
        constraints={"type": "eq", "fun": lambda q: _tip(q, np) - np.asarray(target)},
        options={"ftol": 1e-14, "maxiter": 500},
    )
    assert ref.success and bool(r.converged)
    np.testing.assert_allclose(r.x, ref.x, atol=1e-5)
    np.testing.assert_allclose(r.cost, ref.fun, rtol=1e-6)
    # The reported residual is the residual at the reported solution.
    np.testing.assert_allclose(r.residual, _chain_residual(r.x, target), rtol=1e-12, atol=1e-15)
    assert float(r.cost) == pytest.approx(float(jnp.sum(r.residual**2)), rel=1e-12)


def test_broyden_inner_steps_reach_the_same_optimum():
    """Quasi-Newton inner steps (exact Jacobian once per multiplier update) find SLSQP's answer too."""
    target = jnp.array([0.6, 0.7])
    lo, hi = np.full(3, -2.5), np.full(3, 2.5)
    settings = SolverSettings(outer_iterations=12, inner_iterations=15, broyden=True)
    r = jax.jit(lambda x0: solve(_chain_residual, _chain_constraint, x0, lo, hi, target, settings))(jnp.zeros(3))
    exact = jax.jit(lambda x0: solve(_chain_residual, _chain_constraint, x0, lo, hi, target))(jnp.zeros(3))
    assert bool(r.converged)
    np.testing.assert_allclose(r.x, exact.x, atol=1e-5)
    np.testing.assert_allclose(r.cost, exact.cost, rtol=1e-6)
    a = jnp.array([3.0, 4.0, 1.0])
    s = solve(_sphere_residual, _sphere_constraint, jnp.full(3, 0.1), jnp.full(3, -INF), jnp.full(3, INF), a, settings)
    assert bool(s.converged)
    np.testing.assert_allclose(s.x, a / jnp.linalg.norm(a), atol=1e-7)


def test_traced_iteration_counts_match_static_ones_under_vmap():
    """One compiled solve with traced (outer, inner) counts reproduces the static-count solves,
    batched, for several counts (exact and Broyden inner steps)."""
    lo, hi = np.full(3, -2.5), np.full(3, 2.5)
    targets = jnp.array([[0.6, 0.7], [0.2, -0.8], [0.9, 0.1]])
    for broyden in (False, True):
        base = SolverSettings(outer_iterations=1, inner_iterations=1, broyden=broyden)
        traced = jax.jit(
            jax.vmap(
                lambda t, o, i, s=base: solve(
                    _chain_residual, _chain_constraint, jnp.zeros(3), lo, hi, t, s, iterations=(o, i)
                ),
                in_axes=(0, None, None),
            )
        )
        for outer, inner in ((2, 3), (6, 8)):
            settings = SolverSettings(outer_iterations=outer, inner_iterations=inner, broyden=broyden)
            static = jax.vmap(
                lambda t, s=settings: solve(_chain_residual, _chain_constraint, jnp.zeros(3), lo, hi, t, s)
            )
            a, b = traced(targets, outer, inner), static(targets)
            np.testing.assert_allclose(a.x, b.x, rtol=1e-12, atol=1e-12)
            np.testing.assert_allclose(a.violation, b.violation, rtol=1e-10, atol=1e-14)
        # fewer iterations leave a larger violation than many: the counts are honoured
        assert float(jnp.max(traced(targets, 1, 1).violation)) > 10 * float(jnp.max(traced(targets, 6, 8).violation))


def test_envelope_gradient_matches_finite_differences():
    """d(optimal cost)/d(target) from the Lagrangian equals finite differences of re-solves."""
    lo, hi = np.full(3, -2.5), np.full(3, 2.5)
    # Re-solves converge the cost to about 1e-9 (violation ~1e-10 times the multiplier), so
    # the step must be large for the solves' error divided by it to stay small: a
    # fourth-order central difference with eps = 1e-3 keeps both that error (~1e-6) and
    # the truncation error (~eps^4) below 1e-5 relative.
    tight = SolverSettings(outer_iterations=30, inner_iterations=30)
    solve_t = jax.jit(lambda t: solve(_chain_residual, _chain_constraint, jnp.zeros(3), lo, hi, t, tight))
    target = jnp.array([0.6, 0.7])
    r = solve_t(target)
    grad = jax.grad(lambda t: lagrangian(_chain_residual, _chain_constraint, r.x, r.multipliers, t))(target)
    eps = 1e-3

    def cost_at(i, k):
        return float(solve_t(target.at[i].add(k * eps)).cost)

    fd = [(-cost_at(i, 2) + 8 * cost_at(i, 1) - 8 * cost_at(i, -1) + cost_at(i, -2)) / (12 * eps) for i in range(2)]
    np.testing.assert_allclose(grad, np.asarray(fd), rtol=1e-5, atol=1e-7)


def test_best_of_restarts_prefers_converged_lowest_cost():
    a = jnp.array([3.0, 4.0, 1.0])
    starts = jnp.array([[0.1, 0.1, 0.1], [-1.0, -1.0, -1.0], [0.2, -0.3, 0.5]])
    R = jax.vmap(lambda x0: _solve_sphere(x0, a, jnp.full(3, -INF), jnp.full(3, INF)))(starts)
    b = best_of(R)
    assert bool(b.converged)
    assert float(b.cost) == pytest.approx(float(jnp.min(jnp.where(R.converged, R.cost, jnp.inf))))


def test_solver_settings_validate():
    with pytest.raises(CodesignError):
        SolverSettings(outer_iterations=0)
    with pytest.raises(CodesignError):
        SolverSettings(tol=0.0)
    with pytest.raises(CodesignError, match="jacobian_chunk"):
        SolverSettings(jacobian_chunk=-1)
    with pytest.raises(CodesignError, match="jacobian_every"):
        SolverSettings(jacobian_every=0)
    assert SolverSettings(jacobian_chunk=0).chunk() == 0 and SolverSettings(jacobian_chunk=5).chunk() == 5


def _chunk_probe(x, args):
    """Output pytree of mixed shapes from batched and unbatched inputs."""
    scale, offset = args
    return {"outer": jnp.outer(x, scale) + offset, "sum": jnp.sum(jnp.sin(x) * scale[: x.shape[0]])}


@pytest.mark.parametrize("batch", [1, 3, 4, 7, 9])
def test_chunked_vmap_equals_plain_vmap(batch):
    """Chunked evaluation under vmap (batch below, at and above the chunk, with a remainder,
    unbatched arguments, nested vmaps) gives exactly the plain vmap's numbers and shapes."""
    rng = np.random.default_rng(batch)
    x = jnp.asarray(rng.normal(size=(batch, 3)))
    scale = jnp.asarray(rng.normal(size=(batch, 4)))
    offset = jnp.asarray(rng.normal(size=()))
    fn = chunked_under_vmap(_chunk_probe, 4)
    assert chunked_under_vmap(_chunk_probe, 0) is _chunk_probe
    axes = (0, (0, None))
    got = jax.jit(jax.vmap(fn, in_axes=axes))(x, (scale, offset))
    want = jax.vmap(_chunk_probe, in_axes=axes)(x, (scale, offset))
    for k in want:
        assert got[k].shape == want[k].shape
        np.testing.assert_allclose(got[k], want[k], rtol=1e-14, atol=1e-14)
    # x unbatched, scale batched; then an outer vmap over two copies with a shifted offset
    got = jax.vmap(fn, in_axes=(None, (0, None)))(x[0], (scale, offset))
    want = jax.vmap(_chunk_probe, in_axes=(None, (0, None)))(x[0], (scale, offset))
    np.testing.assert_allclose(got["outer"], want["outer"], rtol=1e-14, atol=1e-14)
    offsets = jnp.stack([offset, offset + 1.0])
    nested = jax.vmap(lambda o: jax.vmap(fn, in_axes=axes)(x, (scale, o)))(offsets)
    plain = jax.vmap(lambda o: jax.vmap(_chunk_probe, in_axes=axes)(x, (scale, o)))(offsets)
    np.testing.assert_allclose(nested["outer"], plain["outer"], rtol=1e-14, atol=1e-14)
    np.testing.assert_allclose(nested["sum"], plain["sum"], rtol=1e-14, atol=1e-14)
    # a function closing over a value traced by an enclosing jit
    closing = jax.jit(lambda o: jax.vmap(chunked_under_vmap(lambda x_, s_: _chunk_probe(x_, (s_, o)), 4))(x, scale))(
        offset
    )
    np.testing.assert_allclose(
        closing["sum"], jax.vmap(_chunk_probe, in_axes=axes)(x, (scale, offset))["sum"], rtol=1e-14
    )
    # unbatched: the function itself
    np.testing.assert_allclose(fn(x[0], (scale[0], offset))["sum"], _chunk_probe(x[0], (scale[0], offset))["sum"])


def test_chunked_jacobians_give_the_same_batched_solve():
    """A batched solve whose Jacobians are evaluated 2 problems at a time (5 problems: a
    padded remainder) reproduces the all-at-once solve, exact and Broyden inner steps."""
    lo, hi = np.full(3, -2.5), np.full(3, 2.5)
    targets = jnp.array([[0.6, 0.7], [0.2, -0.8], [0.9, 0.1], [-0.5, 0.5], [0.3, 0.3]])
    for broyden in (False, True):
        out = []
        for chunk in (0, 2):
            s = SolverSettings(outer_iterations=12, inner_iterations=15, broyden=broyden, jacobian_chunk=chunk)
            run = jax.jit(
                jax.vmap(lambda t, s=s: solve(_chain_residual, _chain_constraint, jnp.zeros(3), lo, hi, t, s))
            )
            out.append(run(targets))
        np.testing.assert_allclose(out[1].x, out[0].x, rtol=1e-10, atol=1e-12)
        np.testing.assert_allclose(out[1].cost, out[0].cost, rtol=1e-10, atol=1e-14)
        assert bool(jnp.all(out[0].converged))


def _rastrigin(P):
    return jnp.sum(P**2 - 2.0 * jnp.cos(2 * jnp.pi * P), axis=-1) + 2.0 * P.shape[-1]


_rastrigin_jit = jax.jit(_rastrigin)


def test_genetic_monotone_reproducible_and_improving():
    s = GeneticSettings(population=32, generations=25, seed=3, elite=2)
    lo, hi = -np.ones(4) * 3, np.ones(4) * 3
    a = genetic_search(_rastrigin_jit, lo, hi, s)
    b = genetic_search(_rastrigin_jit, lo, hi, s)
    assert np.all(np.diff(a.history) <= 0)
    np.testing.assert_array_equal(a.best, b.best)
    np.testing.assert_array_equal(a.history, b.history)
    assert a.history[-1] < a.history[0]
    assert a.best_fitness == pytest.approx(float(_rastrigin(jnp.asarray(a.best))))
    c = genetic_search(_rastrigin_jit, lo, hi, GeneticSettings(population=32, generations=25, seed=4))
    assert not np.array_equal(a.best, c.best)


def test_hybrid_refinement_never_worse():
    lo, hi = -np.ones(3) * 3, np.ones(3) * 3
    ga = genetic_search(
        _rastrigin_jit, lo, hi, GeneticSettings(population=16, generations=5, seed=0, crossover="blend")
    )
    refined = adam_minimize(
        lambda x: _rastrigin(x), jnp.asarray(ga.best), lo, hi, AdamSettings(steps=100, learning_rate=0.01)
    )
    assert float(refined.value) <= ga.best_fitness + 1e-12


@pytest.mark.parametrize(
    "kwargs",
    [dict(population=1), dict(tournament=0), dict(crossover="uniformish"), dict(elite=64), dict(mutation_rate=1.5)],
)
def test_genetic_settings_errors(kwargs):
    with pytest.raises(CodesignError):
        GeneticSettings(**kwargs)


def test_genetic_bad_bounds_named():
    with pytest.raises(CodesignError, match="lower > upper"):
        genetic_search(_rastrigin_jit, [0.0, 1.0], [1.0, 0.5], GeneticSettings(population=4, generations=1))


def test_reverse_mode_through_a_chunked_batched_solve():
    """jax.grad through a batched solve whose Jacobians take the CPU's chunked path (3 problems,
    chunks of 2: a padded remainder) equals the all-at-once solve's gradient and central finite
    differences of the same (fixed-iteration) solve."""
    lo, hi = np.full(3, -2.5), np.full(3, 2.5)
    targets = jnp.array([[0.6, 0.7], [0.2, -0.8], [0.9, 0.1]])

    def total_cost(chunk):
        s = SolverSettings(outer_iterations=4, inner_iterations=5, jacobian_chunk=chunk)
        return jax.jit(
            lambda t: jnp.sum(
                jax.vmap(lambda tt: solve(_chain_residual, _chain_constraint, jnp.zeros(3), lo, hi, tt, s).cost)(t)
            )
        )

    chunked, whole = total_cost(2), total_cost(0)
    g_chunked, g_whole = jax.grad(chunked)(targets), jax.grad(whole)(targets)
    np.testing.assert_allclose(g_chunked, g_whole, rtol=1e-10, atol=1e-12)
    eps = 1e-6
    e = jnp.zeros_like(targets).at[1, 0].set(eps)
    fd = (whole(targets + e) - whole(targets - e)) / (2 * eps)
    assert float(g_chunked[1, 0]) == pytest.approx(float(fd), rel=1e-5)
    assert float(jnp.max(jnp.abs(g_chunked))) > 0.1  # a gradient that is there


@pytest.mark.parametrize("every", [2, 3])
def test_jacobian_every_reaches_the_same_optimum_with_fewer_exact_jacobians(every):
    """Exact Jacobians at every k-th multiplier update only: SLSQP's answer still, and the
    exact Jacobian is evaluated ceil(outer / k) times (counted by a host callback)."""
    target = jnp.array([0.6, 0.7])
    lo, hi = np.full(3, -2.5), np.full(3, 2.5)
    calls = []

    def jacobian(x, a):
        jax.debug.callback(lambda: calls.append(1))

        def f(x):
            rc = (_chain_residual(x, a), _chain_constraint(x, a))
            return rc, rc

        (Jr, Jc), (r, c) = jax.jacfwd(f, has_aux=True)(x)
        return r, c, Jr, Jc

    settings = SolverSettings(outer_iterations=13, inner_iterations=15, broyden=True, jacobian_every=every)
    r = solve(_chain_residual, _chain_constraint, jnp.zeros(3), lo, hi, target, settings, jacobian=jacobian)
    jax.effects_barrier()
    assert len(calls) == -(-13 // every)
    exact = jax.jit(lambda x0: solve(_chain_residual, _chain_constraint, x0, lo, hi, target))(jnp.zeros(3))
    assert bool(r.converged)
    np.testing.assert_allclose(r.x, exact.x, atol=1e-5)
    np.testing.assert_allclose(r.cost, exact.cost, rtol=1e-6)
