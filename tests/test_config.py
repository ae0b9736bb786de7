"""Sweep configurations: shipped files parse, errors name the key path (and line), round trips."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from codesign_jax.config import load_config, loads_config, parse_config
from codesign_jax.errors import ConfigError

SWEEPS = Path(__file__).resolve().parents[1] / "sweeps"

BASE = """\
[run]
name = "t"

[sampler]
kind = "uniform"
n = 10
"""


@pytest.mark.parametrize("name", ["screen_small", "random_large", "ergocub", "ergonomics_profile"])
def test_shipped_configs_parse_and_round_trip(name):
    cfg = load_config(SWEEPS / f"{name}.toml")
    again = parse_config(cfg.to_dict())
    assert again == cfg
    assert again.hash() == cfg.hash()


def test_shipped_config_contents():
    paper = load_config(SWEEPS / "ergocub.toml")
    assert paper.design.dim == 8 and all(b == (0.6, 1.8) for b in paper.design.bounds)
    assert paper.task.heights == (0.8, 1.0, 1.2, 1.5)
    assert paper.humans.subjects == (4,) and paper.task.load_masses == (5.0,)
    assert paper.task.weights == (1e5, 1e10, 1.0)
    large = load_config(SWEEPS / "random_large.toml")
    assert large.sampler.n == 100_000 and len(large.task.heights) == 4 and large.humans.count == 8
    profile = load_config(SWEEPS / "ergonomics_profile.toml")
    assert profile.task.kind == "ergonomics" and profile.humans.count == 8 and profile.sampler.n == 1
    assert len(profile.task.heights) == 29
    assert profile.task.heights[0] == 0.4 and profile.task.heights[-1] == 1.8 and profile.task.heights[1] == 0.45
    assert load_config(SWEEPS / "screen_small.toml").sampler.n == 512


def _error(text: str) -> str:
    with pytest.raises(ConfigError) as e:
        loads_config(text, source="x.toml")
    return str(e.value)


@pytest.mark.parametrize(
    "extra, path, line",
    [
        ("[design.bounds]\nthigh = [1.2, 0.8]\n", "design.bounds.thigh", 9),
        ("[design.bounds]\nthigh = [-1.0, 0.8]\n", "design.bounds.thigh", 9),
        ("[design]\nbogus = 1\n", "design.bogus", 9),
        ("[design]\nparameters = ['thigh', 'tail']\n", "design.parameters", 9),
        ("[design.fixed]\ntail = 1.0\n", "design.fixed.tail", 9),
        ("[design.bounds]\nshin = 'wide'\n", "design.bounds.shin", 9),
        ("[task]\nkind = 'lifting'\nheights = [0.8]\n", "humans", None),
        ("[task]\nkind = 'walking'\n", "task.kind", 9),
        ("[task]\nkind = 'lifting'\n[humans]\nsubjects = [9]\n", "humans.subjects[0]", None),
        ("[humans.population]\ncount = 3\nheight = [1.9, 1.6]\nmass = [60, 80]\n", "humans.population.height", 10),
        ("[solver]\nrestarts = 0\n", "solver.restarts", 9),
        ("[solver]\nbroyden = 'yes'\n", "solver.broyden", 9),
        ("[task]\nobjectives = ['a', 'b']\nmaximize = ['c']\n", "task.maximize", 10),
        ("[bogus]\nx = 3\n", "bogus", None),
    ],
)
def test_errors_name_the_key(extra, path, line):
    msg = _error(BASE + "\n" + extra)
    assert msg.startswith(f"x.toml: {path}: "), msg
    if line is not None:
        assert f"(line {line})" in msg, msg


def test_type_errors_and_missing():
    assert "run.chunk_size: must be a int" in _error(BASE.replace('name = "t"', 'name = "t"\nchunk_size = "big"'))
    assert "sampler.n: missing" in _error('[run]\nname = "t"\n[sampler]\nkind = "sobol"\n')
    assert "run: missing table" in _error("[sampler]\nn = 3\n")
    assert "sampler.n: a grid sampler takes sampler.points" in _error(
        '[run]\nname = "t"\n[sampler]\nkind = "grid"\nn = 4\n'
    )
    assert "design.fixed.thigh: 'thigh' is both varying" in _error(BASE + "[design.fixed]\nthigh = 1.0\n")


def test_solver_broyden_flag():
    assert loads_config(BASE).solver.broyden is False
    assert loads_config(BASE + "[solver]\nbroyden = true\n").solver.broyden is True
    assert load_config(SWEEPS / "random_large.toml").solver.broyden is True


def test_toml_syntax_error_gives_the_line():
    msg = _error(BASE + "[design\n")
    assert "not valid TOML" in msg and "line 7" in msg


def test_missing_file():
    with pytest.raises(ConfigError, match="cannot read"):
        load_config("no/such/file.toml")


def test_hash_ignores_location_and_chunking_only():
    cfg = loads_config(BASE)
    assert cfg.replace_run(name="other", chunk_size=3, output="elsewhere").hash() == cfg.hash()
    assert cfg.replace_run(seed=1).hash() != cfg.hash()
    assert loads_config(BASE.replace("n = 10", "n = 11")).hash() != cfg.hash()


def test_grid_points_and_population():
    cfg = loads_config(
        '[run]\nname = "g"\nseed = 5\n[design]\nparameters = ["thigh", "shin"]\n[sampler]\nkind = "grid"\npoints = { thigh = 3, shin = 4 }\n'
        "[humans]\nsubjects = ['04', 1]\n[humans.population]\ncount = 2\nheight = [1.6, 1.9]\nmass = [55, 90]\n"
    )
    assert cfg.sampler.n == 12 and cfg.sampler.points == (3, 4) and cfg.sampler.seed == 5
    assert cfg.humans.subjects == (4, 1) and cfg.humans.count == 4 and cfg.humans.population.seed == 5
    assert dict(cfg.design.fixed) == {n: 1.0 for n in cfg.design.names if n not in ("thigh", "shin")}


def test_committed_results_keep_their_config_hash():
    """The shipped reference results still match their configs (a re-run resumes, not refuses)."""
    root = Path(__file__).resolve().parents[1]
    for name in ("screen_small", "quickstart"):
        meta = json.loads((root / "results" / name / "metadata.json").read_text())
        assert load_config(root / "sweeps" / f"{name}.toml").hash() == meta["config_hash"], name


QUICK = (SWEEPS / "quickstart.toml").read_text()
ALL_EIGHT = 'parameters = ["upper_arm", "forearm", "thigh", "shin", "root_link", "torso_1", "torso_2", "chest"]'


@pytest.mark.parametrize(
    "old, new, path",
    [
        (ALL_EIGHT, 'parameters = ["upper_arm"]\nfixed = { chest = nan }', "design.fixed.chest"),
        ("default_bounds = [0.6, 1.8]", "default_bounds = [0.6, inf]", "design.default_bounds[1]"),
        ("heights = [0.8, 1.0, 1.2]", "heights = [0.8, nan]", "task.heights[1]"),
        ("heights = [0.8, 1.0, 1.2]", "heights = { start = 0.8, stop = inf, step = 0.1 }", "task.heights.stop"),
        ("load_masses = [5.0]", "load_masses = [nan]", "task.load_masses[0]"),
        ("W2 = 1e10", "W2 = nan", "task.weights.W2"),
        ("tol = 1e-4", "tol = nan", "solver.tol"),
        ("tol = 1e-4", "tol = -inf", "solver.tol"),
    ],
)
def test_cli_refuses_non_finite_numbers_with_key_and_line(old, new, path, tmp_path, monkeypatch, capsys):
    """nan and inf (valid TOML floats) are refused before anything is built, naming the key and its line."""
    from codesign_jax.cli import main

    assert old in QUICK
    text = QUICK.replace(old, new)
    cfg = tmp_path / "bad.toml"
    cfg.write_text(text)
    line = next(i + 1 for i, row in enumerate(text.splitlines()) if new.split("\n")[-1] in row)
    monkeypatch.chdir(tmp_path)
    for command in ("sweep", "optimize"):
        assert main([command, str(cfg)]) == 2
        err = capsys.readouterr().err
        assert f"{path}: must be a finite number" in err and f"(line {line})" in err, err
    assert not (tmp_path / "results").exists()


@pytest.mark.parametrize(
    "argv",
    [
        ["collab", "--human-mass", "nan"],
        ["collab", "--k-i", "inf"],
        ["walk", "--step-length", "inf"],
        ["ergonomics", "--gravity", "nan"],
        ["ergonomics", "--load-mass", "inf"],
        ["demo", "--height", "nan"],
        ["hardware", "--margin", "nan"],
        ["pareto", "results/screen_small", "--ref", "1,nan"],
        ["bench", "gpu", "--budget-s", "inf"],
    ],
)
def test_cli_refuses_non_finite_flags(argv, capsys):
    from codesign_jax.cli import main

    with pytest.raises(SystemExit) as e:
        main(argv)
    err = capsys.readouterr().err
    assert e.value.code == 2 and "expected a finite number" in err and argv[-2] in err
