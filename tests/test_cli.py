"""The ``codesign`` command line: help texts, optimize and ergonomics on tiny problems, bad input."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from configs import lifting_toml

from codesign_jax import cli
from codesign_jax.config import load_config, loads_config
from codesign_jax.errors import ConfigError
from codesign_jax.tasks.ergonomics_report import NOISE_FLOOR_NM

SWEEPS = Path(__file__).resolve().parents[1] / "sweeps"
COMMANDS = (
    "bench",
    "demo",
    "ergonomics",
    "export",
    "informative",
    "optimize",
    "pareto",
    "sensitivity",
    "sweep",
    "view",
    "walk",
)

TINY = lifting_toml()


def _write(tmp_path, text, name="tiny.toml"):
    path = tmp_path / name
    path.write_text(text.format(out=str(tmp_path / "results")))
    return path


def test_top_level_help_runs_as_a_program():
    out = subprocess.run([sys.executable, "-m", "codesign_jax", "--help"], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    for cmd in ("optimize", "ergonomics", "sweep", "pareto", "export"):
        assert cmd in out.stdout


@pytest.mark.parametrize("command", COMMANDS)
def test_every_subcommand_has_help(command, capsys):
    with pytest.raises(SystemExit) as e:
        cli.main([command, "--help"])
    assert e.value.code == 0
    text = capsys.readouterr().out
    assert text.startswith("usage: codesign " + command)


def test_ergonomics_help_states_the_profile_defaults(capsys):
    """The parser is built without importing JAX, so the help text spells the defaults out."""
    from codesign_jax.tasks.ergonomics import CONTINUATION_OFFSETS, CONTINUATION_PASSES

    with pytest.raises(SystemExit):
        cli.main(["ergonomics", "--help"])
    text = "".join(capsys.readouterr().out.split())  # the wrapping depends on the terminal's width
    assert f"default{CONTINUATION_PASSES},theprofile'sCONTINUATION_PASSES" in text
    assert f"default{','.join(map(str, CONTINUATION_OFFSETS))},theprofile'sCONTINUATION_OFFSETS" in text


def test_generated_humans_of_reference_subjects():
    from codesign_jax.problem.builders import human_specs
    from codesign_jax.robots.human import REFERENCE_SUBJECTS

    cfg = loads_config(
        '[run]\nname = "g"\n[sampler]\nkind = "grid"\n[design]\nparameters = []\n'
        '[humans]\nsubjects = [2]\ngenerated = [4, "07"]\n[task]\nkind = "lifting"\nheights = [1.0]\n'
    )
    assert cfg.humans.generated == (4, 7) and cfg.humans.count == 3
    specs = human_specs(cfg.humans)
    assert [label for label, _ in specs] == ["s02", "gs04", "gs07"]
    assert specs[1][1] == {"height": REFERENCE_SUBJECTS[4].height_m, "mass": REFERENCE_SUBJECTS[4].mass_kg}
    assert loads_config(cfg_text := _roundtrip(cfg)).humans == cfg.humans, cfg_text
    # configurations without the key keep their hash (resumable results stay valid)
    old = load_config(SWEEPS / "ergocub.toml")
    assert "generated" not in old.to_dict()["humans"]
    with pytest.raises(ConfigError, match=r"humans.generated\[0\]"):
        loads_config(
            '[run]\nname = "g"\n[sampler]\nkind = "grid"\n[design]\nparameters = []\n[humans]\ngenerated = [9]\n'
        )


def _roundtrip(cfg) -> str:
    import tomli_w

    return tomli_w.dumps(cfg.to_dict())


def test_shipped_objectives_are_evaluator_metrics():
    from codesign_jax.sweep.evaluators import SCREEN_METRICS
    from codesign_jax.sweep.lifting import LIFTING_METRICS

    known = {"lifting": LIFTING_METRICS, "screen": SCREEN_METRICS, "ergonomics": ("human_l5s1_torque",)}
    from codesign_jax.sensitivity import load_sensitivity_config

    for path in sorted(SWEEPS.glob("*.toml")):
        # a sensitivity map's configuration is a sweep configuration with a [sensitivity] table
        cfg = load_sensitivity_config(path).sweep if "[sensitivity]" in path.read_text() else load_config(path)
        missing = set(cfg.task.objectives) - set(known[cfg.task.kind])
        assert not missing, f"{path.name}: objectives {missing} are not metrics of the '{cfg.task.kind}' evaluator"


@pytest.mark.parametrize(
    "text, args, message",
    [
        (TINY.replace("restarts = 1", "restarts = 0"), [], "solver.restarts"),
        (TINY.replace("heights = [1.0]", "heights = [1.0]\nheightz = [1.0]"), [], "task.heightz"),
        (TINY.replace('kind = "lifting"', 'kind = "screen"'), [], "task.kind"),
        (TINY, ["--method", "newton"], "--method"),
        (TINY, ["--population", "1"], "--population"),
        (
            TINY.replace(
                '[design]\nparameters = ["upper_arm", "thigh"]',
                '[design]\nparameters = ["upper_arm"]\n[design.bounds]\nupper_arm = [1.1, 1.5]',
            ),
            [],
            "design.bounds.upper_arm",
        ),
    ],
)
def test_optimize_bad_input_exits_2_naming_the_key(tmp_path, capsys, text, args, message):
    path = _write(tmp_path, text)
    assert cli.main(["optimize", str(path), *args]) == 2
    err = capsys.readouterr().err
    assert err.startswith("codesign optimize: error:") and message in err, err


def test_optimize_tiny_genetic_writes_its_report(tmp_path):
    path = _write(tmp_path, TINY)
    out = tmp_path / "opt"
    assert (
        cli.main(
            [
                "optimize",
                str(path),
                "--method",
                "genetic",
                "--population",
                "4",
                "--generations",
                "1",
                "--out",
                str(out),
                "--no-progress",
            ]
        )
        == 0
    )
    rep = json.loads((out / "optimize.json").read_text())
    table = pd.read_csv(out / "optimize.csv")
    assert rep["method"] == "genetic" and rep["kept"] == "genetic_best" and rep["humans"] == ["gs04"]
    # Design C is scored wherever the reference folder is found, the default places included.
    from codesign_jax import reference

    with_c = reference.find_reference_dir(None, "robot") is not None
    assert ("design_C" in rep["designs"]) == with_c
    assert set(rep["compared"]) == set(rep["checks"])  # every verdict says what it compares
    assert (out / "optimize.png").stat().st_size > 1000  # the quick start's figure
    orig, opt = rep["designs"]["original"], rep["designs"]["optimized"]
    assert orig["multipliers"] == {n: 1.0 for n in orig["multipliers"]}
    # only the varying parameters moved, within their bounds
    fixed = [n for n in opt["multipliers"] if n not in ("upper_arm", "thigh")]
    assert all(opt["multipliers"][n] == 1.0 for n in fixed)
    assert all(0.6 <= opt["multipliers"][n] <= 1.8 for n in ("upper_arm", "thigh"))
    # elitism with the original design in the first population: never worse than it
    hist = np.asarray(rep["genetic"]["history"])
    assert np.all(np.diff(hist) <= 0) and opt["fitness"] <= orig["fitness"] * (1 + 1e-12)
    # the fitness is the configured aggregation of the per-posture costs (1 human, 1 mass: a sum)
    for d in (orig, opt):
        c, conv, viol = (np.asarray(d[k], float) for k in ("posture_cost", "converged", "violation"))
        expect = np.sum(c + np.where(conv > 0, 0.0, 1e6 * (1 + viol))) + rep["weights"]["W3"] / d["z_com0_m"] ** 2
        assert d["fitness"] == pytest.approx(expect, rel=1e-9)
        assert (d["cost"] is None) == (not conv.all())
        assert (d["l5s1_per_height"][0] is None) == (not conv.all())
    # robot mass and CoM height against the design space applied independently of the scorer
    from codesign_jax.kinematics import center_of_mass, forward_kinematics
    from codesign_jax.problem.builders import design_space

    space = design_space(load_config(path).design)
    model = space.apply_model(np.asarray(list(opt["multipliers"].values())))
    assert opt["robot_mass_kg"] == pytest.approx(float(np.sum(model.params.mass)), rel=1e-12)
    kin = forward_kinematics(model, model.neutral())
    z = float(center_of_mass(model, kin)[2] - kin.p[model.topology.link_index("l_sole"), 2])
    assert opt["z_com0_m"] == pytest.approx(z, rel=1e-9)
    assert list(table.columns) == ["quantity", "original", "optimized"] + (["design_C"] if with_c else [])
    assert "|L5-S1| at 1 m (N m)" in set(table["quantity"])


def test_ergonomics_one_human_two_heights(tmp_path, capsys):
    text = TINY.replace('kind = "lifting"', 'kind = "ergonomics"').replace("[design]\n", "[design]\n#")
    text = text.replace('#parameters = ["upper_arm", "thigh"]', "parameters = []").replace(
        'kind = "uniform"\nn = 4', 'kind = "grid"'
    )
    path = _write(
        tmp_path,
        text.replace("outer_iterations = 4", "outer_iterations = 8").replace(
            "inner_iterations = 5", "inner_iterations = 10"
        ),
    )
    out = tmp_path / "ergo"
    args = ["ergonomics", str(path), "--heights", "0.8:1.2:0.4", "--load-mass", "2", "--out", str(out)]
    assert cli.main([*args, "--continuation", "1", "--continuation-offsets", "1,-1"]) == 0
    printed = " ".join(capsys.readouterr().out.split())  # rich wraps long lines when piped
    # 1 restart + 2 continuation solves + at most POLISH_PASSES (1) polish, each with an estimate after the first
    assert "solve 1 of at most 4 (restarts) done after" in printed and "the first includes the compile" in printed
    assert "solve 3 of at most 4 (continuation)" in printed and "left" in printed.split("solve 2 of")[1]
    table = pd.read_csv(out / "profile.csv")
    rep = json.loads((out / "profile.json").read_text())
    assert rep["continuation_passes"] == 1 and rep["polish_passes"] >= 1
    assert rep["continuation_offsets"] == [1, -1]
    assert "seed_spread" not in rep  # one seed set: nothing measured
    # --seeds 2: the same profile, and its spread over seed sets 0 and 1, the second as its own run gives it
    assert cli.main([*args, "--continuation", "1", "--continuation-offsets", "1,-1", "--seeds", "2"]) == 0
    assert "seed spread of |L5-S1| over 2 seed sets" in " ".join(capsys.readouterr().out.split())
    two = json.loads((out / "profile.json").read_text())
    assert two["l5s1_torque_Nm"] == rep["l5s1_torque_Nm"] and two["seed_spread"]["seeds"] == [0, 1]
    seed1 = _write(tmp_path, path.read_text().replace("[run]\n", "[run]\nseed = 1\n"), name="seed1.toml")
    assert cli.main(["ergonomics", str(seed1), *args[2:], "--continuation", "1", "--continuation-offsets", "1,-1"]) == 0
    other = np.asarray(json.loads((out / "profile.json").read_text())["l5s1_torque_Nm"], dtype=float)
    expect = np.abs(np.abs(np.asarray(rep["l5s1_torque_Nm"], dtype=float)) - np.abs(other))
    got = np.asarray(two["seed_spread"]["l5s1_abs_spread_Nm"], dtype=float)
    np.testing.assert_allclose(got, expect, rtol=0, atol=1e-12)
    assert cli.main([*args, "--seeds", "0"]) == 2
    assert "--seeds must be >= 1" in capsys.readouterr().err
    assert cli.main([*args, "--continuation", "-1"]) == 2
    assert "--continuation must be >= 0" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        cli.main([*args, "--continuation-offsets", "1,0"])
    assert "non-zero integers" in capsys.readouterr().err
    assert (out / "profile.png").stat().st_size > 1000
    assert list(table["height"]) == [0.8, 1.2] and list(table["human"]) == ["gs04", "gs04"]
    assert (
        rep["heights_m"] == [0.8, 1.2] and rep["load_mass_kg"] == 2.0 and rep["humans_note"] == "humans as configured"
    )
    ok = table["converged"].to_numpy()
    assert ok.any(), rep["violation"]
    norm = table.loc[ok, "l5s1_normalized"].to_numpy()
    peak = np.max(np.abs(table.loc[ok, "l5s1_torque"].to_numpy()))
    # Normalized by the human's own maximum, and only where that maximum is above the noise floor.
    if peak >= NOISE_FLOOR_NM:
        np.testing.assert_allclose(norm, np.abs(table.loc[ok, "l5s1_torque"]) / peak)
        np.testing.assert_allclose(table.loc[ok, "normalized_std"], 0.0, atol=1e-12)  # one human: no spread
    else:
        assert np.all(np.isnan(norm)), (peak, norm)
        assert np.all(np.isnan(table.loc[ok, "normalized_std"].to_numpy()))


def test_ergonomics_says_when_it_generates_humans(tmp_path, monkeypatch):
    import codesign_jax.reference as reference
    from codesign_jax.cli.ergonomics import parse_heights
    from codesign_jax.problem.builders import resolve_humans

    monkeypatch.delenv("CODESIGN_REFERENCE_DIR", raising=False)
    cfg = load_config(SWEEPS / "ergonomics_profile.toml")
    # A folder named explicitly must hold the files: the error names it.
    with pytest.raises(reference.ReferenceNotFoundError, match="--reference-dir"):
        resolve_humans(cfg.humans, str(tmp_path))
    # Nothing named and nothing in the default places: generated humans, said once.
    monkeypatch.setattr(reference, "default_dirs", lambda: [tmp_path / "nowhere"])
    humans, note = resolve_humans(cfg.humans, None)
    assert humans.subjects == () and humans.generated == tuple(range(1, 9)) and "generated humans" in note
    assert parse_heights("0.4:1.8:0.05")[-1] == 1.8 and len(parse_heights("0.4:1.8:0.05")) == 29
    with pytest.raises(ConfigError, match="--heights"):
        parse_heights("1.0:0.5:0.1")


def test_sweep_accepts_a_folder_holding_only_an_optimize_report(tmp_path):
    from codesign_jax.sweep.results import ResultsError
    from codesign_jax.sweep.store import prepare_folder

    cfg = load_config(_write(tmp_path, TINY))
    out = cfg.output_dir
    out.mkdir(parents=True)
    (out / "optimize.json").write_text("{}")
    (out / "optimize.csv").write_text("")
    prepare_folder(out, cfg, overwrite=False)  # `codesign optimize` first, `codesign sweep` next
    (out / "notes.txt").write_text("x")
    (out / "chunks").rmdir()
    with pytest.raises(ResultsError, match="not a results folder"):
        prepare_folder(out, cfg, overwrite=False)


def test_compile_cache_choice(monkeypatch, tmp_path):
    from codesign_jax.compile_cache import default_cache_dir, resolve_cache_dir

    monkeypatch.delenv("CODESIGN_COMPILE_CACHE", raising=False)
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path))
    assert default_cache_dir() == tmp_path / "codesign_jax" / "xla"
    assert resolve_cache_dir(None) == tmp_path / "codesign_jax" / "xla"
    assert resolve_cache_dir("off") is None
    assert resolve_cache_dir(str(tmp_path / "c")) == tmp_path / "c"
    monkeypatch.setenv("CODESIGN_COMPILE_CACHE", "off")
    assert resolve_cache_dir(None) is None
    monkeypatch.setenv("CODESIGN_COMPILE_CACHE", str(tmp_path / "env"))
    assert resolve_cache_dir(None) == tmp_path / "env"
    assert resolve_cache_dir("off") is None  # the flag wins over the environment


def test_demo_prints_robot_and_human_torques_at_a_solved_lift(monkeypatch, capsys):
    """`codesign demo` solves the lifting posture and prints both agents' static torques; the
    numbers are the N_Lambda statics (an independent formula) at the posture it returns."""
    from codesign_jax.cli import demo
    from codesign_jax.kinematics import forward_kinematics
    from codesign_jax.robots import stickbot
    from codesign_jax.robots.box import box_load
    from codesign_jax.robots.human import generate_human
    from codesign_jax.statics import evaluate, lifting_scene

    out = demo.lifting_demo(1.0)
    assert out["converged"] and out["violation"] < 1e-4
    models = {"robot": stickbot(), "human": generate_human(1.82, 72.7), "load": box_load()}
    qs = out["configurations"]
    assert qs["load"][2] == pytest.approx(1.0)
    for agent, sole in (("robot", "l_sole"), ("human", "LeftSole")):
        kin = forward_kinematics(models[agent], qs[agent])
        assert abs(float(kin.p[models[agent].topology.link_index(sole), 2])) < 1e-4  # feet on the ground
    ref = evaluate(lifting_scene(models["robot"], models["human"], models["load"]), models, qs, method="nlambda")
    for agent in ("robot", "human"):
        expected = ref.torque_dict(agent)
        assert list(out[agent]) == list(expected)
        np.testing.assert_allclose(list(out[agent].values()), [float(v) for v in expected.values()], atol=1e-6)
    monkeypatch.setattr(demo, "lifting_demo", lambda height: out)
    assert cli.main(["demo"]) == 0
    text = capsys.readouterr().out
    assert "converged" in text and f"human L5-S1 flexion torque: {out['l5s1_torque']:.4f} N m" in text
    for agent in ("robot", "human"):
        for name, value in out[agent].items():
            assert f"  {name:24s} {value:9.3f} N m" in text
    assert cli.main(["demo", "--height", "-1"]) == 2


def test_ergonomics_names_the_heights_that_did_not_converge():
    from codesign_jax.ergonomics_study import convergence_lines

    conv = np.array([[True, True, False], [True, False, False]])
    lines = convergence_lines(conv, np.array([0.8, 1.0, 2.6]), ("s01", "s02"))
    assert lines == [
        "  1 m: not converged for s02 (1 of 2)",
        "  2.6 m: no posture converged for any of the 2 human(s): probably out of reach",
    ]
    assert convergence_lines(conv[:, :1], np.array([0.8]), ("s01", "s02")) == []
