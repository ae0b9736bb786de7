"""The paper's hardware comparison: acceptance checks and report on hand-made rows (the solves are
covered in test_tasks.py; the full comparison is `codesign hardware`, minutes long)."""

from __future__ import annotations

import pytest

from codesign_jax.errors import ConfigError
from codesign_jax.tasks.paper_hardware import acceptance, compare_designs, markdown

HEIGHTS = (0.8, 1.0, 1.2, 1.5)


def _row(cost, l5s1, converged=(True, True, True, True)):
    return {
        "design": {"upper_arm": 1.0, "forearm": 1.1},
        "converged": list(converged),
        "paper_cost": cost if all(converged) else None,
        "l5s1": [v if c else None for v, c in zip(l5s1, converged)],
        "z_com0": 0.6,
        "robot_height": 1.2,
        "robot_mass": 60.0,
    }


def test_acceptance_checks_cost_against_c_and_l5s1_against_the_original_where_it_reaches():
    rows = {
        "original": _row(None, (-0.3, -0.02, -0.16, 0.0), converged=(True, True, True, False)),
        "C": _row(4.3e12, (0.02, 0.5, -0.1, 1.0)),
        "optimized": _row(2.1e12, (0.1, 0.01, -0.15, 5.0)),  # 1.5 m: no bound, the original cannot reach
    }
    a = acceptance(rows, HEIGHTS)
    assert a["cost_not_above_C"] and a["pass"]
    assert a["l5s1_lower_than_original"] == {"0.8": True, "1": True, "1.2": True}
    assert a["original_unreachable_heights"] == [1.5]
    rows["optimized"] = _row(2.1e12, (0.1, 0.03, -0.15, 0.0))  # worse than the original at 1.0 m
    a = acceptance(rows, HEIGHTS)
    assert a["cost_not_above_C"] and not a["pass"] and not a["l5s1_lower_than_original"]["1"]
    rows["optimized"] = _row(5e12, (0.1, 0.01, -0.15, 0.0))  # above design C's cost
    assert not acceptance(rows, HEIGHTS)["cost_not_above_C"]
    rows["optimized"] = _row(None, (0.1, 0.01, -0.15, 0.0), converged=(True, True, True, False))
    assert not acceptance(rows, HEIGHTS)["pass"]  # an infeasible optimum never passes

    result = {
        "heights": list(HEIGHTS),
        "subject": 4,
        "margin": 0.1,
        "formulations": {"paper": {"l5s1_limits": None, "rows": rows, "acceptance": a, "seconds": 1.0}},
    }
    text = markdown(result, "cpu")
    assert "| original | infeasible |" in text and "| +0.1000 | +0.0100 | -0.1500 | infeasible |" in text


def test_bad_margin_is_refused():
    with pytest.raises(ConfigError, match="margin"):
        compare_designs(".", margin=1.0)


def test_acceptance_against_a_baseline_row():
    """Under the requirement the L5-S1 check compares with the paper formulation's original."""
    rows = {
        "original": _row(None, (0.1, 0.01, 0.1, 0.0), converged=(True, True, True, False)),
        "C": _row(4.3e12, (0.02, 0.5, -0.1, 1.0)),
        "optimized": _row(2.1e12, (0.2, 0.02, -0.14, 0.0)),
    }
    paper_original = _row(None, (-0.3, -0.022, -0.16, 0.0), converged=(True, True, True, False))
    assert not acceptance(rows, HEIGHTS)["pass"]
    assert acceptance(rows, HEIGHTS, paper_original)["pass"]
