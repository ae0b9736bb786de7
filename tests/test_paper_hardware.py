"""The paper's hardware comparison: verdicts and report on hand-made rows, and the committed README
re-rendered from its JSON (the solves are covered in test_problem.py and test_tasks.py; the full
comparison is `codesign hardware`, minutes long)."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from codesign_jax.errors import ConfigError
from codesign_jax.paper import acceptance, compare_designs, markdown, screen_lines

HEIGHTS = (0.8, 1.0, 1.2, 1.5)
RESULTS = Path(__file__).resolve().parents[1] / "results" / "hardware"


def _row(cost, l5s1, converged=(True, True, True, True)):
    return {
        "design": {"upper_arm": 1.0, "forearm": 1.1},
        "converged": list(converged),
        "paper_cost": cost if all(converged) else None,
        "paper_cost_per_height": [1e11 if c else None for c in converged],
        "l5s1": [v if c else None for v, c in zip(l5s1, converged)],
        "robot_torque_norm": [50.0 if c else None for c in converged],
        "z_com0": 0.6,
        "robot_height": 1.2,
        "robot_mass": 60.0,
    }


def _result(rows, a, limits=None):
    return {
        "heights": list(HEIGHTS),
        "subject": 4,
        "margin": 0.1,
        "device": "cpu",
        "formulations": {"f": {"l5s1_limits": limits, "rows": rows, "acceptance": a, "seconds": 1.0}},
    }


def test_paper_formulation_checks_cost_against_c_and_l5s1_against_the_original_where_it_reaches():
    rows = {
        "original": _row(None, (-0.3, -0.02, -0.16, 0.0), converged=(True, True, True, False)),
        "C": _row(4.3e12, (0.02, 0.5, -0.1, 1.0)),
        "optimized": _row(2.1e12, (0.1, 0.01, -0.15, 5.0)),  # 1.5 m: no bound, the original cannot reach
    }
    a = acceptance(rows, HEIGHTS)
    assert a["cost_not_above_C"] and a["pass"] and a["reasons"] == []
    assert a["l5s1_lower_than_original"] == {"0.8": True, "1": True, "1.2": True}
    assert a["original_unreachable_heights"] == [1.5]
    assert a["constraints"]["original"] == {"0.8": True, "1": True, "1.2": True, "1.5": False}
    rows["optimized"] = _row(2.1e12, (0.1, 0.03, -0.15, 0.0))  # worse than the original at 1.0 m
    a = acceptance(rows, HEIGHTS)
    assert a["cost_not_above_C"] and not a["pass"] and not a["l5s1_lower_than_original"]["1"]
    assert a["reasons"] == ["1 m: |L5-S1| 0.03 N m vs original 0.02 N m"]
    text = markdown(_result(rows, a))
    assert "fail: 1 m: |L5-S1| 0.03 N m vs original 0.02 N m" in text
    assert screen_lines(_result(rows, a)) == ["f: checks fail", "  1 m: |L5-S1| 0.03 N m vs original 0.02 N m"]
    rows["optimized"] = _row(5e12, (0.1, 0.01, -0.15, 0.0))  # above design C's cost
    a = acceptance(rows, HEIGHTS)
    assert not a["cost_not_above_C"] and a["reasons"] == ["paper cost: optimized 5e+12 vs design C 4.3e+12"]
    rows["optimized"] = _row(None, (0.1, 0.01, -0.15, 0.0), converged=(True, True, True, False))
    a = acceptance(rows, HEIGHTS)
    assert not a["pass"] and "paper cost: optimized infeasible" in a["reasons"]  # an infeasible optimum never passes
    text = markdown(_result(rows, a))
    assert "| original | infeasible |" in text and "| 1.5 | optimized | infeasible | infeasible | infeasible |" in text
    assert "| 0.8 | optimized | 1e+11 | 0.1000 | 50.00 |" in text


def test_requirement_is_constraint_satisfaction_not_a_finding():
    """Under the requirement |L5-S1| is bounded by construction: no L5-S1 finding; each design's
    bounds are reported as constraint satisfaction, and the optimized design must meet its own."""
    limits = [0.27, 0.018, 0.144, None]
    rows = {
        "original": _row(None, (0.1, 0.01, 0.1, 0.0), converged=(True, True, True, False)),
        "C": _row(4.3e12, (0.02, 0.5, -0.1, 1.0)),  # above its bound at 1.0 m
        "optimized": _row(2.1e12, (0.2, 0.018, -0.14, 0.3)),  # on the 1.0 m bound, free at 1.5 m
    }
    a = acceptance(rows, HEIGHTS, limits)
    assert "l5s1_lower_than_original" not in a and a["pass"], a
    assert a["constraints"]["C"] == {"0.8": True, "1": False, "1.2": True, "1.5": True}
    assert all(a["constraints"]["optimized"].values())
    text = markdown(_result(rows, a, limits))
    assert "- Constraints met (postures converged, |L5-S1| within its bound), C: 0.8 m: yes, 1 m: no" in text
    assert "below the original's" not in text
    rows["optimized"] = _row(2.1e12, (0.2, 0.02, -0.14, 0.3))
    a = acceptance(rows, HEIGHTS, limits)
    assert not a["pass"] and a["reasons"] == ["1 m: |L5-S1| 0.02 N m above the bound 0.018 N m"]


def test_bad_margin_is_refused():
    with pytest.raises(ConfigError, match="margin"):
        compare_designs(".", margin=1.0)


def test_committed_readme_is_rendered_from_its_json():
    result = json.loads((RESULTS / "paper_problem.json").read_text())
    assert (RESULTS / "README.md").read_text() == markdown(result)
