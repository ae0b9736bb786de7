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


def test_targets_judge_wall_times_only_from_a_cold_compile():
    from codesign_jax.bench.optim import targets

    profile, hardware = {"total_s": 25.0}, {"total_s": 70.0}
    comparison = {"paper": {"speedup": 120.0, "jax_cost_equal_or_lower": 4, "problems": 5}}
    cold = targets(profile, hardware, None, comparison, "cpu")
    assert cold["profile_total_s_cpu"]["pass"] is True and cold["hardware_total_s"]["pass"] is False
    assert cold["speedup_vs_ipopt_paper"]["pass"] is True and cold["cost_equal_or_lower_vs_paper"]["pass"] is False
    warm = targets(profile, hardware, None, comparison, "cpu", cold=False)
    assert warm["profile_total_s_cpu"]["pass"] is None and warm["hardware_total_s"]["pass"] is None
    assert warm["profile_total_s_cpu"]["value"] == 25.0
    # Ratios and costs do not depend on the compile: still judged.
    assert warm["speedup_vs_ipopt_paper"]["pass"] is True and warm["cost_equal_or_lower_vs_paper"]["pass"] is False


def test_bench_parts_come_from_the_environment(monkeypatch):
    from codesign_jax.bench.optim import PARTS, parts
    from codesign_jax.errors import CodesignError

    monkeypatch.delenv("CODESIGN_BENCH_PARTS", raising=False)
    assert parts() == set(PARTS)
    monkeypatch.setenv("CODESIGN_BENCH_PARTS", " hardware, genetic ")
    assert parts() == {"hardware", "genetic"}
    for bad in ("hardwear", ",", "profile,walking"):
        monkeypatch.setenv("CODESIGN_BENCH_PARTS", bad)
        with pytest.raises(CodesignError, match="CODESIGN_BENCH_PARTS"):
            parts()


def test_report_of_a_run_of_one_part_names_the_parts_left_out():
    from codesign_jax.bench._optim_report import markdown

    hardware = dict(heights=[0.8, 1.0], converged=[True, False], compile_s=2.0, run_s=1.0, total_s=3.0, cost=12.5)
    run = dict(
        device="gpu: test card",
        jax="0.0",
        time="t",
        humans_source="generated",
        compile_cache_entries=7,
        parts=["hardware"],
        profile=None,
        comparison={},
        targets={"hardware_total_s": {"value": 3.0, "limit": 10.0, "pass": None}},
        hardware=hardware,
        genetic=None,
        reference=None,
    )
    md = markdown([run])
    assert "| (b) hardware | 2 heights | 2 | 1 | 3 |" in md
    assert "| (a), (c) | - | - | - | - | - | not run (not in CODESIGN_BENCH_PARTS) |" in md
    assert "(a) profile" not in md and "CasADi is not installed" not in md
    assert "7 files at the start" in md
    assert "target hardware_total_s: not judged, warm compile cache (3 <= 10)" in md
    # A full run stopped after (a): the rest reads as stopped, not as left out.
    stopped = dict(run, parts=None, hardware=None)
    assert "| (b), (c) | - | - | - | - | - | not run (run stopped before this part) |" in markdown([stopped]).replace(
        "(a), ", ""
    )
