"""Bad input fails before any compilation, with one message per kind of mistake, in every command."""

from __future__ import annotations

from pathlib import Path

import pytest

import codesign_jax.collab
import codesign_jax.collab.pipeline
import codesign_jax.paper
import codesign_jax.walking
from codesign_jax.cli import main

SWEEPS = Path(__file__).resolve().parents[1] / "sweeps"
NEGATIVE = "1,1,1,1,1,1,1,-1"
NEGATIVE_MSG = f"--design '{NEGATIVE}': design parameter 'chest' must be positive and finite"


@pytest.fixture(autouse=True)
def no_compilation(monkeypatch):
    """The work of each command raises: reaching it means the input was not checked first."""

    def fail(*a, **k):
        raise AssertionError("the command started work on bad input")

    monkeypatch.setattr(codesign_jax.collab, "prepare", fail)
    monkeypatch.setattr(codesign_jax.collab.pipeline, "run_study", fail)
    monkeypatch.setattr(codesign_jax.walking, "walk_candidates", fail)
    monkeypatch.setattr(codesign_jax.walking, "gait_search", fail)
    monkeypatch.setattr(codesign_jax.paper, "compare_designs", fail)


def _err(capsys, argv) -> str:
    assert main(argv) == 2
    return capsys.readouterr().err


@pytest.mark.parametrize("command", ["collab", "walk"])
def test_same_design_message_in_collab_and_walk(command, capsys):
    assert NEGATIVE_MSG in _err(capsys, [command, "--design", NEGATIVE])


@pytest.mark.parametrize("command", ["collab", "walk"])
@pytest.mark.parametrize(
    "design, message",
    [
        ("1,1", "expected 8 multipliers"),
        ("a,b", "comma-separated numbers"),
        ("1,1,1,1,1,1,1,nan", "positive and finite"),
    ],
)
def test_malformed_designs(command, design, message, capsys):
    assert message in _err(capsys, [command, "--design", design])


@pytest.mark.parametrize(
    "argv, message",
    [
        (["walk", "--design", "1,1,1,1,1,1,1,2"], "outside its bounds [0.6, 1.8]"),
        (["walk", "--lower", "1.5", "--upper", "1.2"], "--lower 1.5 must be below --upper 1.2"),
        (["walk", "--step-length", "-0.1"], "--step-length"),
        (["walk", "--search", "--durations", "1.0,0"], "--durations '1.0,0': every value must be > 0"),
        (["collab", "--low", "1.2", "--high", "0.8"], "0 < low < high"),
        (["collab", "--speeds", "0.2,x"], "--speeds '0.2,x'"),
        (["collab", "--payloads", "-1"], "--payloads '-1': every value must be >= 0"),
        (["collab", "--human-height", "3.5"], "height"),
        (["hardware", "--margin", "1.5"], "--margin must be in [0, 1)"),
    ],
)
def test_bad_values_exit_2_naming_the_flag(argv, message, capsys):
    assert message in _err(capsys, argv)


@pytest.mark.parametrize(
    "argv",
    [
        ["collab", "--population", "0"],
        ["collab", "--generations", "-1"],
        ["optimize", str(SWEEPS / "quickstart.toml"), "--population", "0"],
        ["walk", "--steps", "0"],
        ["view", "results/screen_small", "--top", "0"],
        ["hardware", "--restarts", "0"],
    ],
)
def test_non_positive_counts_are_usage_errors(argv, capsys):
    with pytest.raises(SystemExit) as e:
        main(argv)
    assert e.value.code == 2 and "must be a positive integer" in capsys.readouterr().err


def test_view_checks_the_designs_of_the_folder(tmp_path, capsys, monkeypatch):
    import pyarrow.parquet as pq

    import codesign_jax.viewer

    monkeypatch.setattr(codesign_jax.viewer, "ViewerApp", lambda *a, **k: pytest.fail("viewer started"))
    src = Path(__file__).resolve().parents[1] / "results" / "screen_small"
    dst = tmp_path / "screen_small"
    dst.mkdir()
    (dst / "metadata.json").write_bytes((src / "metadata.json").read_bytes())
    table = pq.read_table(src / "candidates.parquet").to_pandas().iloc[:4]
    table.loc[2, "chest"] = -0.5
    table.to_parquet(dst / "candidates.parquet")
    err = _err(capsys, ["view", str(dst)])
    assert "design parameter 'chest' must be positive and finite" in err


@pytest.mark.parametrize("argv", [["walk", "--design", "C"], ["collab", "--subject", "4"], ["hardware"]])
def test_commands_needing_reference_models_say_where_they_looked(argv, capsys, monkeypatch, tmp_path):
    from codesign_jax import reference

    monkeypatch.delenv(reference.ENV_VAR, raising=False)
    monkeypatch.setattr(reference, "default_dirs", lambda: [tmp_path / "none"])
    err = _err(capsys, argv)
    assert "reference models not found" in err and str(tmp_path / "none") in err and "--reference-dir DIR" in err


def test_walk_finds_design_c_in_the_default_location(monkeypatch):
    """Without flag or variable, ../shared/reference is found (skipped where it is absent)."""
    import numpy as np

    from codesign_jax import reference
    from codesign_jax.cli.walk import designs_from_args
    from codesign_jax.robots import stickbot_design_space

    monkeypatch.delenv(reference.ENV_VAR, raising=False)
    if reference.find_reference_dir(None, "robot") is None:
        pytest.skip("no reference folder in the default locations")
    _, rows = designs_from_args(stickbot_design_space(lower=0.5), ["C"], None)
    assert rows.shape == (1, 8) and np.all(rows > 0.5) and not np.allclose(rows, 1.0)


def _collab_args(*argv):
    from codesign_jax.cli import build_parser

    return build_parser().parse_args(["collab", *argv])


def test_collab_finds_the_papers_human_like_every_command_and_compares_only_with_it(monkeypatch, tmp_path):
    """Without flags: reference subject 04 where the folder is found (the paper's figures shown), else a
    generated human of its size (no paper figures); --human-height/--human-mass: generated."""
    from codesign_jax import reference
    from codesign_jax.cli.collab import resolve_human

    monkeypatch.delenv(reference.ENV_VAR, raising=False)
    if reference.find_reference_dir(None, "human") is not None:
        found = resolve_human(_collab_args())
        assert found.subject == 4 and found.label == "subject 04" and "the paper's" in found.note
    monkeypatch.setattr(reference, "default_dirs", lambda: [tmp_path / "none"])
    missing = resolve_human(_collab_args())
    assert missing.subject is None and missing.generated == (1.82, 72.7)
    assert "no reference folder found" in missing.note and "not shown" in missing.note
    tall = resolve_human(_collab_args("--human-height", "1.9"))
    assert tall.subject is None and tall.generated == (1.9, 72.7) and tall.label == "1.9 m, 72.7 kg"


def test_collab_refuses_subject_with_a_generated_size(capsys):
    assert "not both" in _err(capsys, ["collab", "--subject", "4", "--human-mass", "80"])
    assert "reference subject 1..8" in _err(capsys, ["collab", "--subject", "9"])


def test_collab_report_of_another_human_shows_no_paper_figures():
    import json

    from codesign_jax.collab.report import render

    run = json.loads((Path(__file__).resolve().parents[1] / "results" / "collab" / "collab.json").read_text())
    page = render(run)  # the committed run is subject 04's: the paper's figures beside it
    assert run["humans"] == ["subject 04"] and "43.95 -> 24.88" in page and "paper (design C, hardware)" in page
    other = {**run, "humans": ["1.82 m, 72.7 kg"], "paper": None}
    text = render(other)
    assert "paper (design C, hardware)" not in text and "Not compared with the paper" in text
    assert "43.95" not in text  # the paper's subject-04 peak


def test_viewer_humans_are_the_sweeps_found_like_every_command(monkeypatch, tmp_path):
    from codesign_jax import reference
    from codesign_jax.config import parse_config
    from codesign_jax.viewer.postures import humans_from_config

    def labels(humans: dict | None) -> list[str]:
        cfg = {"run": {"name": "v"}, "sampler": {"kind": "uniform", "n": 1}}
        if humans is not None:
            cfg |= {"humans": humans, "task": {"kind": "lifting", "heights": [1.0]}}
        return [h.label for h in humans_from_config(parse_config(cfg))[1]]

    monkeypatch.delenv(reference.ENV_VAR, raising=False)
    assert labels({"generated": [4]}) == ["gs04 (generated, 1.82 m, 72.7 kg)"]
    if reference.find_reference_dir(None, "human") is not None:
        assert labels({"subjects": [4]}) == ["subject 04 (reference)"]
    monkeypatch.setattr(reference, "default_dirs", lambda: [tmp_path / "none"])
    (label,) = labels(None)
    assert "generated" in label and "no reference folder" in label and "the sweep has no humans" in label
    assert labels({"subjects": [4], "generated": [1]}) == [
        "gs01 (generated, 1.68 m, 62.2 kg)",
        "subject 04's size, generated (1.82 m, 72.7 kg; no reference folder)",
    ]


def test_view_of_a_screen_says_its_heights_and_human_are_not_the_sweeps(capsys, monkeypatch):
    import codesign_jax.viewer

    class Stop(Exception):
        pass

    def fake_app(*a, **k):
        raise Stop

    monkeypatch.setattr(codesign_jax.viewer, "ViewerApp", fake_app)
    with pytest.raises(Stop):
        main(["view", str(Path(__file__).resolve().parents[1] / "results" / "screen_small")])
    out = capsys.readouterr().out
    assert (
        "the sweep has no humans" in out
        and "load heights: the paper's [0.8, 1.0, 1.2, 1.5] m (the sweep has none)" in out
    )


def test_collab_report_of_several_humans_sets_the_paper_beside_its_human_only():
    """Eight humans, the paper's among them: the per-motion means carry no paper column; subject 04's
    own rollouts get a table beside the paper's peaks (the payload carries them once subject 04 is there)."""
    import json

    from codesign_jax.collab.compare import PAPER
    from codesign_jax.collab.report import render

    root = Path(__file__).resolve().parents[1] / "results" / "collab"
    run = json.loads((root / "gpu_search" / "collab.json").read_text()) | {
        "render_command": "python -m codesign_jax.reports"
    }
    assert "subject 04" in run["humans"] and len(run["humans"]) == 8
    assert "43.95" not in render(run)  # written without the paper's figures: none shown
    page = render({**run, "paper": PAPER})
    head = next(line for line in page.splitlines() if line.startswith("| design | speed m/s | payload kg | alone mean"))
    assert "paper" not in head
    table = page.split("The paper's human (subject 04) alone, beside the paper's figures:")[1].split("\n\n")[1]
    rows = [r for r in table.splitlines() if r.startswith(("| original", "| C"))]
    mine = [r for r in run["comparison"]["rollouts"] if r["human"] == "subject 04"]
    assert len(rows) == len(mine) == 12
    for line, r in zip(rows, mine):
        cells = [c.strip() for c in line.strip("|").split("|")]
        assert cells[3] == f"{r['l5s1_peak_without']:.1f}" and cells[4] == f"{r['l5s1_peak_with']:.1f}"
        ref = PAPER["l5s1_peak"].get(f"{r['payload']:g}")
        assert cells[7].startswith(f"{ref[0]} -> {ref[1]}") if ref else cells[7] == ""
