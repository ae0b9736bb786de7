"""The paper's hardware comparison: verdicts and report on hand-made rows, and the committed README
re-rendered from its JSON (the solves are covered in test_problem.py and test_tasks.py; the full
comparison is `codesign hardware`, minutes long)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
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
    assert a["cost_not_above_paper"] and a["pass"] and a["reasons"] == []
    assert a["l5s1_lower_than_original"] == {"0.8": True, "1": True, "1.2": True}
    assert a["original_unreachable_heights"] == [1.5]
    assert a["constraints"]["original"] == {"0.8": True, "1": True, "1.2": True, "1.5": False}
    rows["optimized"] = _row(2.1e12, (0.1, 0.03, -0.15, 0.0))  # worse than the original at 1.0 m
    a = acceptance(rows, HEIGHTS)
    assert a["cost_not_above_paper"] and not a["pass"] and not a["l5s1_lower_than_original"]["1"]
    assert a["reasons"] == ["1 m: |L5-S1| 0.03 N m vs original 0.02 N m"]
    text = markdown(_result(rows, a))
    assert "fail: 1 m: |L5-S1| 0.03 N m vs original 0.02 N m" in text
    assert screen_lines(_result(rows, a)) == [
        "f: checks FAIL",
        "  the optimized design's paper cost not above design C's: pass",
        "  the optimized |L5-S1| below the original's at every height the original reaches (0.8, 1, 1.2 m): FAIL",
        "    1 m: |L5-S1| 0.03 N m vs original 0.02 N m",
        "  (the original design cannot reach 1.5 m: not compared there)",
    ]
    rows["optimized"] = _row(5e12, (0.1, 0.01, -0.15, 0.0))  # above design C's cost
    a = acceptance(rows, HEIGHTS)
    assert not a["cost_not_above_paper"] and a["reasons"] == ["paper cost: optimized 5e+12 vs design C 4.3e+12"]
    rows["optimized"] = _row(None, (0.1, 0.01, -0.15, 0.0), converged=(True, True, True, False))
    a = acceptance(rows, HEIGHTS)
    assert not a["pass"] and "paper cost: optimized infeasible" in a["reasons"]  # an infeasible optimum never passes
    text = markdown(_result(rows, a))
    assert (
        "| original | infeasible |" in text
        and "| 1.5 | optimized | infeasible | n/a | infeasible | n/a | infeasible |" in text
    )
    assert "| 0.8 | optimized | 1e+11 | n/a | 0.1000 | n/a | 50.00 |" in text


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
    # the penalty's residue (here 2e-4 N m above the bound) is within the slack; 2e-3 N m (above) is not
    rows["optimized"] = _row(2.1e12, (0.2, 0.0182, -0.14, 0.3))
    assert acceptance(rows, HEIGHTS, limits)["pass"]


def test_bad_margin_is_refused():
    with pytest.raises(ConfigError, match="margin"):
        compare_designs(".", margin=1.0)


def test_committed_readme_is_rendered_from_its_json():
    result = json.loads((RESULTS / "paper_problem.json").read_text())
    assert (RESULTS / "README.md").read_text() == markdown(result, folder="results/hardware")


def test_bad_problem_and_formulations_are_refused():
    with pytest.raises(ConfigError, match="--problem must be one of blue, green"):
        compare_designs(".", problem="red")
    with pytest.raises(ConfigError, match="needs 'paper' first"):
        compare_designs(".", formulations=("l5s1_requirement",))


def _effort_run(tmp_path, problem, effort, orig, opt, spread):
    hs = [0.8, 1.0, 1.2]
    label = {"blue": "B", "green": "C"}[problem]
    rows = {"original": _row(1e12, orig), label: _row(1e12, orig), f"{label}_file": _row(1e12, orig)}
    rows["optimized"] = _row(9e11, opt)
    for r in rows.values():
        r["human_torque_norm"] = [3.0 if c else None for c in r["converged"]]
        for k in ("converged", "l5s1", "robot_torque_norm", "human_torque_norm", "paper_cost_per_height"):
            r[k] = r[k][:3]
    result = _result(rows, acceptance(rows, hs, paper=label))
    result.update(
        problem=problem,
        paper_design=label,
        effort=effort,
        heights=hs,
        budget={"restarts": 2, "joint_outer_iterations": 8, "joint_inner_iterations": 20, "noise_seeds": 3},
    )
    result["formulations"] = {"paper": {**result["formulations"]["f"], "noise": {"spread": spread}}}
    path = tmp_path / "hardware" / problem / effort / "paper_problem.json"
    path.parent.mkdir(parents=True)
    path.write_text(json.dumps(result))
    return result


def test_effort_comparison_verdict_against_the_noise_and_missing_runs(tmp_path):
    from codesign_jax.paper_report import effort_comparison, lowers_beyond_noise

    # Lower by 0.5, 0.5, 0.05 N m; noise 0.1 N m at 1.2 m: not beyond the noise there.
    r = _effort_run(tmp_path, "blue", "strength", (-2.0, 1.5, 1.0), (-1.5, 1.0, 0.95), [0.01, 0.01, 0.1])
    v = lowers_beyond_noise(r["formulations"]["paper"]["rows"], [0.01, 0.01, 0.1], r["heights"])
    assert not v["every_reachable_height"]
    np.testing.assert_allclose([v["margins"][h] for h in ("0.8", "1", "1.2")], [0.5, 0.5, 0.05])
    assert lowers_beyond_noise(r["formulations"]["paper"]["rows"], [0.01, 0.01, 0.01], r["heights"])[
        "every_reachable_height"
    ]
    _effort_run(tmp_path, "green", "torque", (-2.0, 1.5, 1.0), (-1.0, 1.0, 0.5), [0.01, 0.01, 0.1])
    text = effort_comparison(tmp_path / "hardware")
    assert "| blue | strength | no |" in text and "| green | torque | yes |" in text
    assert "# Runs: small budget" in text and "# Runs: default budget" not in text
    assert "| blue | torque | not run |" in text and "| green | discomfort | not run |" in text
    assert "| 1.2 | optimized | 0.9500 | 3.00 | 50.00 | 1e+11 |" in text
    assert "design B as built in model_B.urdf: the file's own geometry and masses" in text
