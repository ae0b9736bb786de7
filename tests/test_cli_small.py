"""Small CLI fixes: messages, help texts, summaries, export names, piped tables, doc links."""

from __future__ import annotations

import argparse
import re
import warnings
from pathlib import Path

import jax.numpy as jnp
import numpy as np
import pytest

from codesign_jax.cli import build_parser, main
from codesign_jax.config import load_config, loads_config
from codesign_jax.errors import ConfigError

ROOT = Path(__file__).resolve().parents[1]
QUICK = (ROOT / "sweeps" / "quickstart.toml").read_text()


@pytest.mark.parametrize(
    "value, message",
    [
        ("1.4:0.6:0.1", "start 1.4 is above stop 0.6; write the range from low to high, e.g. 0.6:1.4:0.1"),
        ("0.4:1.8", "three numbers"),
        ("0.4:1.8:0", "the step must be positive"),
        ("0,1.0", "positive finite numbers (m), got 0"),
        ("a,b", "expected start:stop:step or comma-separated numbers"),
    ],
)
def test_heights_flag_says_what_is_wrong(value, message, capsys):
    with pytest.raises(SystemExit):
        main(["ergonomics", "--heights", value])
    err = capsys.readouterr().err
    assert message in err and "invalid parse_heights value" not in err


def _config_error(text: str) -> str:
    with pytest.raises(ConfigError) as e:
        loads_config(text, source="c.toml")
    return str(e.value)


def _line(text: str, needle: str) -> int:
    return next(i + 1 for i, line in enumerate(text.splitlines()) if line.startswith(needle))


def test_humans_errors_point_at_the_key_not_the_header():
    text = QUICK.replace("generated = [4]", "generated = [4, 9]")
    msg = _config_error(text)
    assert msg.startswith("c.toml: humans.generated[1]:") and f"(line {_line(text, 'generated =')})" in msg


def test_misspelt_tables_and_keys_get_a_suggestion():
    text = QUICK.replace("[sampler]", "[samplr]")
    msg = _config_error(text)
    assert "did you mean [sampler]?" in msg and f"(line {_line(text, '[samplr]')})" in msg
    assert "did you mean 'solver'?" in _config_error(QUICK.replace("[solver]", "[solvr]"))
    assert "did you mean 'seed'?" in _config_error(QUICK.replace("n = 16", "n = 16\nseeed = 1"))


def test_every_option_of_every_command_has_help():
    parser = build_parser()
    sub = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    for name, p in sub.choices.items():
        assert p.description, f"codesign {name} has no description"
        for action in p._actions:
            assert action.help, f"codesign {name} {action.option_strings or action.dest} has no help"


def test_summary_counts_inf_and_reads_slow_rates(tmp_path, capsys):
    from codesign_jax.cli.sweep import _print_summary, _rate
    from codesign_jax.sweep import Evaluator, run_sweep

    cfg = load_config(ROOT / "sweeps" / "screen_small.toml").replace_run(output=str(tmp_path))

    def fn(x):
        s = jnp.sum(x, -1)
        return {"s": jnp.where(s > 8.0, jnp.inf, s), "n": jnp.where(s > 8.0, jnp.nan, s)}

    ev = Evaluator(cfg.design.names, ("s", "n"), fn, dtype="float64")
    summary = run_sweep(cfg, evaluator=ev, max_candidates=32, chunk_size=32, progress=False)
    from codesign_jax.sweep import load_results

    df = load_results(summary.path)
    expect = int((df[list(cfg.design.names)].sum(axis=1) > 8.0).sum())
    assert 0 < expect < 32
    _print_summary(summary)
    out = capsys.readouterr().out
    rows = {line.split("│")[1].strip(): line for line in out.splitlines() if line.count("│") >= 6}
    assert rows["s"].rstrip(" │").split("│")[-1].strip() == str(expect)  # inf counts as non-finite
    assert rows["n"].rstrip(" │").split("│")[-1].strip() == str(expect)
    assert (
        _rate(0.02) == "50.0 s per candidate"
        and _rate(2.5) == "2.5 candidates/s"
        and _rate(1234) == "1,234 candidates/s"
    )


def test_export_names_the_robot_after_the_candidate_in_float64(tmp_path):
    from codesign_jax.cli.export import export_candidate
    from codesign_jax.sweep import load_results
    from codesign_jax.urdf import read_urdf

    results = ROOT / "results" / "screen_small"
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # no float64 -> float32 truncation warning with x64 off
        path = export_candidate(results, 17, "urdf", tmp_path / "r.urdf")
    text = Path(path).read_text()
    assert re.search(r'<robot name="screen_small_candidate_17"', text)
    # The masses in the file are the sweep's (float64 there): full precision, not float32.
    robot = read_urdf(path)
    want = float(load_results(results).set_index("candidate").loc[17, "robot_mass"])
    np.testing.assert_allclose(float(np.sum(np.asarray(robot.params.mass, np.float64))), want, rtol=1e-12)


def test_piped_tables_are_not_cut(capsys):
    from rich.table import Table

    from codesign_jax.cli._common import console

    t = Table()
    for c in ("design", "walks", "distance (m)", "planned (m)", "CoM RMS (m)", "foot err (m)", "mean |tau| (N m)",
              "peak |tau| (N m)", "J/m", "L5-S1 peak alone", "L5-S1 peak with robot", "paper peak alone→with"):  # fmt: skip
        t.add_column(c)
    t.add_row(*["1,1,1,1,1,1,1,1"] + ["tracking"] * 11)
    console().print(t)
    out = capsys.readouterr().out  # not a terminal under pytest
    assert "…" not in out and "L5-S1 peak with robot" in out and "1,1,1,1,1,1,1,1" in out


def test_docs_name_only_files_that_exist():
    for doc in ("collab.md", "viewer.md"):
        text = (ROOT / "docs" / doc).read_text()
        for path in re.findall(r"`(results/[A-Za-z0-9_./-]+\.(?:md|json|parquet))`", text):
            assert (ROOT / path).exists(), f"docs/{doc} names {path}, which does not exist"
        for folder in re.findall(r"codesign view (results/[A-Za-z0-9_.-]+)", text):
            assert (ROOT / folder / "candidates.parquet").exists(), f"docs/{doc}: {folder} is not committed"


def test_optimize_verdicts_say_what_they_compare_and_why_they_failed():
    from codesign_jax.cli.optimize import verdict_lines

    rep = {
        "checks": {"cost_not_above_original": True, "l5s1_below_original_where_reachable": False},
        "compared": {
            "cost_not_above_original": "the optimized design's fitness 2.6e+12 <= the original's 2.63e+12",
            "l5s1_below_original_where_reachable": "the optimized |L5-S1| below the original's at (0.8, 1 m)",
        },
        "reasons": ["1 m: optimized |L5-S1| 0.0507 N m, not below the original's 0.00471 N m"],
    }
    assert verdict_lines(rep) == [
        "cost not above original: pass: the optimized design's fitness 2.6e+12 <= the original's 2.63e+12",
        "l5s1 below original where reachable: FAIL: the optimized |L5-S1| below the original's at (0.8, 1 m)",
        "  1 m: optimized |L5-S1| 0.0507 N m, not below the original's 0.00471 N m",
    ]


def test_optimize_table_shows_the_digits_its_verdict_compares():
    from codesign_jax.cli.optimize import summary_rows

    design = {
        "multipliers": {"chest": 1.0},
        "robot_height_m": 1.2,
        "robot_mass_kg": 58.0,
        "z_com0_m": 0.57,
        "cost": 1.0,
    }
    rep = {
        "heights_m": [1.0],
        "designs": {
            "original": {**design, "l5s1_per_height": [0.00471]},
            "optimized": {**design, "l5s1_per_height": [0.0507]},
        },
    }
    _, rows = summary_rows(rep)
    assert ["|L5-S1| at 1 m (N m)", "0.00471", "0.0507"] in rows


def test_hardware_screen_lines_name_each_check():
    import json

    from codesign_jax.paper import screen_lines

    lines = screen_lines(json.loads((ROOT / "results" / "hardware" / "paper_problem.json").read_text()))
    assert lines[0] == "paper: checks FAIL"
    assert "  the optimized design's paper cost not above design C's: pass" in lines
    assert any(
        line.startswith(
            "  the optimized |L5-S1| below the original's at every height the original reaches (0.8, 1, 1.2 m): FAIL"
        )
        for line in lines
    )
    assert "    1 m: |L5-S1| 0.103 N m vs original 0.0598 N m" in lines
    assert "  (the original design cannot reach 1.5 m: not compared there)" in lines


@pytest.mark.parametrize(
    "column, label",
    [
        ("human_l5s1_torque", "human |L5-S1| torque, aggregated (N m)"),
        ("z_com0", "CoM height at zero joints (m)"),
        ("gravity_torque_norm", "standing gravity torque, 2-norm (N m)"),
        ("l5s1_torque__h0.8__gs04", "L5-S1 torque at 0.8 m, gs04 (N m)"),
        ("thigh", "thigh length multiplier (-)"),
        ("chest_density", "chest density multiplier (-)"),
        ("my_metric", "my metric"),
    ],
)
def test_columns_read_with_their_units(column, label):
    from codesign_jax.columns import column_label

    assert column_label(column) == label


def test_pareto_prints_units_and_explains_the_hypervolume(tmp_path, capsys):
    from codesign_jax.columns import hypervolume_unit

    assert hypervolume_unit(["gravity_torque_norm", "z_com0"]) == "N m x m"
    assert main(["pareto", str(ROOT / "results" / "screen_small"), "--out", str(tmp_path), "--show", "2"]) == 0
    out = capsys.readouterr().out
    assert "standing gravity torque, 2-norm (N m)" in out and "CoM height at zero joints (m), maximized" in out
    assert "the volume of objective space the front dominates" in out and "larger is better" in out
    assert (tmp_path / "front.png").stat().st_size > 1000


def test_optimize_report_figure(tmp_path):
    from codesign_jax.search_report import plot_report

    d = {"l5s1_per_height": [0.05, None], "cost": 2.6e12}
    rep = {
        "name": "q", "method": "genetic", "kept": "genetic_best", "heights_m": [0.8, 1.5],
        "weights": {"W1": 1e5, "W2": 1e10, "W3": 1.0},
        "designs": {"original": {**d, "cost": None}, "optimized": d},
    }  # fmt: skip
    assert plot_report(rep, tmp_path / "o.png").stat().st_size > 1000


def test_every_command_is_in_the_readme_and_the_cli_docs():
    readme, cli_doc = (ROOT / "README.md").read_text(), (ROOT / "docs" / "cli.md").read_text()
    sub = next(a for a in build_parser()._actions if a.dest == "command")
    for name in sub.choices:
        assert f"| `codesign {name}" in readme, name
        assert f"| `codesign {name}" in cli_doc, name


def test_top_level_help_starts_with_the_quick_commands(capsys):
    with pytest.raises(SystemExit):
        main(["--help"])
    out = capsys.readouterr().out
    session = out.split("Typical session")[1]
    assert session.index("sweeps/quickstart.toml") < session.index("sweeps/screen_small.toml")
    assert "optimize sweeps/ergocub.toml" not in out


def test_usage_errors_are_one_line_and_a_pointer_to_help(capsys):
    with pytest.raises(SystemExit) as e:
        main(["ergonomics", "--heights", "1.4:0.6:0.1"])
    err = capsys.readouterr().err
    assert e.value.code == 2 and "usage:" not in err
    assert err.splitlines() == [
        "codesign ergonomics: error: argument --heights: --heights '1.4:0.6:0.1': start 1.4 is above stop 0.6; "
        "write the range from low to high, e.g. 0.6:1.4:0.1",
        "(run 'codesign ergonomics --help' for the options)",
    ]


@pytest.mark.parametrize(
    "command, flag, default", [("collab", "--speeds", "0.1,0.2"), ("walk", "--step-duration", "1.0")]
)
def test_collab_and_walk_help_state_the_defaults(command, flag, default, capsys):
    with pytest.raises(SystemExit):
        main([command, "--help"])
    out = " ".join(capsys.readouterr().out.split())
    assert f"(default: {default})" in out.split(flag, 2)[2][:300]


def test_optimize_help_lists_the_methods(capsys):
    with pytest.raises(SystemExit):
        main(["optimize", "--help"])
    assert "--method {genetic,gradient,hybrid}" in capsys.readouterr().out


def test_bench_line_without_pinocchio_says_why():
    from codesign_jax.bench.dynamics import _vs_pinocchio

    assert _vs_pinocchio(None).startswith("pinocchio not measured") and _vs_pinocchio(3.2) == "x3.20 pinocchio"


def test_sweep_progress_counts_whole_candidates(tmp_path, capsys):
    from codesign_jax.sweep import Evaluator, run_sweep

    cfg = load_config(ROOT / "sweeps" / "screen_small.toml").replace_run(output=str(tmp_path))
    ev = Evaluator(cfg.design.names, ("s",), lambda x: {"s": jnp.sum(x, -1)}, dtype="float64")
    run_sweep(cfg, evaluator=ev, max_candidates=24, chunk_size=8, progress=True)
    err = capsys.readouterr().err
    assert "24/24" in err and ".0/24" not in err
