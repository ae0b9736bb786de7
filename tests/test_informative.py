"""The informative co-design problem: the setting read off a map, its preset configuration, the verdicts,
the page, and one small search whose scores equal direct ``score`` / ``score_model`` calls."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import reference_path

from codesign_jax.config import loads_config
from codesign_jax.sensitivity.informative import verdicts
from codesign_jax.sensitivity.preset import informative_setting, preset_toml


def _summary(ratios: dict[str, list[list[float | None]]]):
    """A map of 3 heights x 2 load masses with the given |L5-S1| ratios per effort model."""

    def maps(r):
        q = {"mean": {"ratio": r}}
        return {"l5s1": q}

    return {
        "heights": [0.8, 1.2, 1.6],
        "load_masses": [5.0, 10.0],
        "humans": ["s04", "s05"],
        "efforts": list(ratios),
        "maps": {e: maps(r) for e, r in ratios.items()},
        "config": {
            "run": {"chunk_size": 8, "seed": 0, "precision": "float64"},
            "design": {
                "space": "stickbot",
                "parameters": ["upper_arm", "thigh"],
                "bounds": {"upper_arm": [0.6, 1.8], "thigh": [0.7, 1.5]},
            },
            "task": {"weights": {"W1": 1e5, "W2": 1e10, "W3": 1.0}},
            "solver": {
                "outer_iterations": 8,
                "inner_iterations": 8,
                "restarts": 1,
                "tol": 1e-4,
                "broyden": True,
                "jacobian_every": 1,
            },
        },
    }


def test_the_setting_with_most_informative_heights_is_kept():
    s = _summary(
        {
            "torque": [[1.0, 2.0], [3.0, 11.0], [None, 12.0]],  # 10 kg: 1.2 and 1.6 m
            "discomfort": [[15.0, 1.0], [20.0, 1.0], [1.0, 1.0]],  # 5 kg: 0.8 and 1.2 m, larger least ratio
        }
    )
    got = informative_setting(s)
    assert (got["effort"], got["load_mass"], got["heights"]) == ("discomfort", 5.0, [0.8, 1.2])
    assert got["ratios"] == [15.0, 20.0]
    assert informative_setting(_summary({"torque": [[1.0, 2.0], [9.9, None], [None, 0.1]]})) is None


def test_preset_is_a_valid_configuration_of_the_setting():
    s = _summary({"strength": [[1.0, 1.0], [12.0, 1.0], [1.0, 1.0]]})
    setting = informative_setting(s)
    text = preset_toml(s, setting, "results/sensitivity/x/summary.json", subjects=[1, 4, 8])
    cfg = loads_config(text, source="preset.toml")
    assert cfg.task.kind == "lifting" and cfg.task.effort == "strength"
    assert cfg.task.heights == (1.2,) and cfg.task.load_masses == (5.0,)
    assert cfg.humans.subjects == (1, 4, 8) and cfg.design.bounds == ((0.6, 1.8), (0.7, 1.5))
    assert cfg.solver.broyden and cfg.solver.outer_iterations == 8
    default = loads_config(preset_toml(s, setting, "m.json"), source="p.toml")
    assert default.humans.subjects == (4, 5)  # the map's humans


def _record(l5: list[list[float | None]]):
    return {"l5s1_mean": l5}


def test_verdicts_need_ten_noise_floors_at_every_height():
    result = {
        "heights": [1.0, 1.2],
        "designs": {
            "original": _record([[5.0, 5.1, 5.0], [6.0, 6.0, 6.19]]),
            "optimized a": _record([[3.0, 3.05, 3.0], [4.0, 4.0, 4.0]]),  # margins 2 / 2, noise 0.1 / 0.19
            "optimized b": _record([[1.0, 1.0, 1.0], [None, None, None]]),
            "B_file": _record([[0.0, 0.0, 0.0], [0.0, 0.0, 0.0]]),
        },
    }
    v = verdicts(result)
    assert set(v) == {"optimized a", "optimized b"}
    a = v["optimized a"]["per_height"]
    assert a[0]["margin"] == pytest.approx(2.0) and a[0]["noise"] == pytest.approx(0.1) and a[0]["beyond"]
    assert a[1]["noise"] == pytest.approx(0.19) and a[1]["beyond"]  # 2.0 >= 10 x 0.19
    assert v["optimized a"]["every_height"]
    assert not v["optimized b"]["every_height"] and v["optimized b"]["per_height"][1]["margin"] is None
    assert not verdicts(result, least=11.0)["optimized a"]["every_height"]


PRESET = """
[run]
name = "tiny_informative"
output = "unused"
precision = "float64"
[design]
parameters = ["upper_arm", "thigh"]
[sampler]
kind = "sobol"
n = 4
[humans]
generated = [4]
[task]
kind = "lifting"
heights = [1.0]
load_masses = [5.0]
effort = "discomfort"
[solver]
outer_iterations = 8
inner_iterations = 8
restarts = 1
tol = 1e-4
broyden = true
"""


def test_a_small_search_scores_equal_direct_calls(tmp_path):
    import jax

    jax.config.update("jax_enable_x64", True)
    from codesign_jax.paper import paper_design_model
    from codesign_jax.problem import build_problem, score, score_model, warm_starts
    from codesign_jax.sensitivity.informative import run_informative
    from codesign_jax.sensitivity.informative_report import _result_lines, plot_comparison

    reference = reference_path("robot", "model_C.urdf").parents[1]
    config = loads_config(PRESET, source="preset.toml")
    result = run_informative(
        config,
        reference,
        methods=("genetic",),
        aggregations=("mean",),
        population=2,
        generations=1,
        seeds=2,
        walk=False,
        progress=False,
    )
    assert set(result["designs"]) == {"original", "optimized genetic/mean", "B_file", "C_file"}
    problem = build_problem(config)
    warm = warm_starts(problem)
    # both seed sets in one call of the run's batch (population 2): the program the run scored with, compiled once
    s = score(problem, np.stack([problem.original] * 2), warm, [0, 1])
    for salt in (0, 1):
        want = float(np.abs(s.l5s1[salt, 0, 0, 0])) if s.converged[salt, 0, 0, 0] else None
        got = result["designs"]["original"]["l5s1_mean"][0][salt]
        assert (got is None and want is None) or got == pytest.approx(want, rel=1e-9)
    c = score_model(problem, paper_design_model(reference, "C"), warm, 1)
    got = result["designs"]["C_file"]["robot_torque_mean"][0][1]
    assert got is None or got == pytest.approx(float(c.robot_torque_norm[0, 0, 0, 0]), rel=1e-9)
    assert "optimized genetic/mean" in result["verdicts"]
    assert plot_comparison(result, tmp_path / "c.png").stat().st_size > 5000
    text = "\n".join(_result_lines(result | {"device": "test"}, "results/x"))
    assert "| original | 1 |" in text and "every height" in text


def test_from_map_writes_the_preset_or_says_there_is_none(tmp_path, capsys):
    import json

    from codesign_jax.cli import main

    rich, poor = tmp_path / "rich.json", tmp_path / "poor.json"
    rich.write_text(json.dumps(_summary({"torque": [[1.0, 1.0], [12.0, 1.0], [1.0, 1.0]]})))
    poor.write_text(json.dumps(_summary({"torque": [[1.0, 1.0], [2.0, 1.0], [1.0, 1.0]]})))
    out = tmp_path / "preset.toml"
    assert main(["informative", "--from-map", str(poor), "--write", str(out)]) == 0
    assert not out.exists() and "no setting reaches the need" in capsys.readouterr().out
    assert main(["informative", "--from-map", str(rich), "--write", str(out), "--subjects", "4,5"]) == 0
    cfg = loads_config(out.read_text(), source="preset.toml")
    assert cfg.humans.subjects == (4, 5) and cfg.task.heights == (1.2,) and cfg.task.effort == "torque"
    assert main(["informative", "--from-map", str(rich), "--write", str(out), "--subjects", "9"]) == 2
    assert "--subjects: reference subjects are 1..8" in capsys.readouterr().err


def test_committed_comparison_figure_equals_its_rendering_from_json(tmp_path):
    import json

    from PIL import Image

    from codesign_jax.reports import ROOT
    from codesign_jax.sensitivity.informative_report import FIGURE, RESULT, plot_comparison

    folder = ROOT / "results/sensitivity/informative"
    if not (folder / RESULT).is_file():
        pytest.skip("no informative result committed")
    plot_comparison(json.loads((folder / RESULT).read_text()), tmp_path / FIGURE)
    committed = np.asarray(Image.open(folder / FIGURE).convert("RGB"), float)
    drawn = np.asarray(Image.open(tmp_path / FIGURE).convert("RGB"), float)
    assert committed.shape == drawn.shape and np.mean(np.abs(committed - drawn)) < 0.5
