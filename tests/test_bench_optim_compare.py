"""The side-by-side count of ``codesign bench optim`` (d): who reached the lower cost, how much faster."""

import pytest

from codesign_jax.bench._optim_reference import compare


def _solve(cost, violation=0.0, inside=True, seconds=1.0, success=True):
    return dict(cost=cost, violation=violation, within_jax_bounds=inside, solve_s=seconds, success=success)


def test_compare_counts_costs_feasibility_and_speed():
    jax_rows = [
        dict(cost=1.0, converged=True, per_problem_s=0.01),  # ties IPOPT: counts
        dict(cost=2.0, converged=True, per_problem_s=0.01),  # above IPOPT (outside the bounds)
        dict(cost=3.0, converged=False, per_problem_s=0.01),  # lower, but not converged: does not count
        dict(cost=9.0, converged=True, per_problem_s=0.01),  # IPOPT's answer is infeasible: counts
    ]
    solves = [
        _solve(1.0, seconds=1.0),
        _solve(1.5, inside=False, seconds=2.0),
        _solve(4.0, seconds=3.0, success=False),
        _solve(0.5, violation=1e-2, seconds=4.0, success=False),
    ]
    out = compare(jax_rows, {"paper": {"solves": solves}})["paper"]
    assert out["jax_cost_equal_or_lower"] == 2
    assert out["ipopt_within_jax_bounds"] == 3
    assert out["jax_cost_equal_or_lower_where_ipopt_within_bounds"] == 2
    assert out["ipopt_success"] == 2 and out["ipopt_feasible"] == 3
    assert out["ipopt_median_solve_s"] == pytest.approx(2.5)
    assert out["speedup"] == pytest.approx(250.0)
    assert out["problems"] == 4
