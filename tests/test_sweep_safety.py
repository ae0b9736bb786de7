"""No flag shrinks, overwrites or discards finished sweep rows; non-positive sizes are errors."""

from __future__ import annotations

import json
from pathlib import Path

import jax.numpy as jnp
import pandas as pd
import pytest

from codesign_jax.cli import main
from codesign_jax.config import load_config
from codesign_jax.sweep import Evaluator, load_results, run_sweep
from codesign_jax.sweep.results import ResultsError

SWEEPS = Path(__file__).resolve().parents[1] / "sweeps"


def _config(tmp_path, name="safe"):
    return load_config(SWEEPS / "screen_small.toml").replace_run(output=str(tmp_path), name=name)


@pytest.fixture(scope="module")
def toy():
    names = load_config(SWEEPS / "screen_small.toml").design.names

    def fn(x):
        return {"s": jnp.sum(x, -1), "m": jnp.max(x, -1)}

    return Evaluator(names, ("s", "m"), fn, dtype="float64")


def _run(cfg, ev, **kw):
    return run_sweep(cfg, evaluator=ev, progress=False, **kw)


@pytest.mark.parametrize("flag", ["--max-candidates", "--chunk-size"])
@pytest.mark.parametrize("value", ["0", "-5", "two"])
def test_cli_rejects_non_positive_sizes(flag, value, tmp_path, capsys):
    with pytest.raises(SystemExit) as e:
        main(["sweep", str(SWEEPS / "screen_small.toml"), flag, value])
    assert e.value.code == 2
    assert flag in capsys.readouterr().err
    assert not (tmp_path / "results").exists()


@pytest.mark.parametrize("kw", [{"max_candidates": 0}, {"max_candidates": -5}, {"chunk_size": 0}, {"chunk_size": -1}])
def test_api_rejects_non_positive_sizes(kw, tmp_path, toy):
    with pytest.raises(ResultsError, match="positive integer"):
        _run(_config(tmp_path), toy, **kw)
    assert not (tmp_path / "safe").exists()


def test_smaller_max_candidates_keeps_every_row(tmp_path, toy):
    cfg = _config(tmp_path)
    ref = load_results(_run(cfg, toy, max_candidates=40, chunk_size=8).path)
    again = _run(cfg, toy, max_candidates=16, chunk_size=8)
    assert again.n_candidates == 40 and again.computed_chunks == 0
    assert any("kept" in note for note in again.notes)
    pd.testing.assert_frame_equal(load_results(again.path), ref, check_exact=True)


def test_other_chunk_size_after_a_finished_run_keeps_every_row(tmp_path, toy):
    cfg = _config(tmp_path)
    ref = load_results(_run(cfg, toy, max_candidates=40, chunk_size=8).path)
    meta_before = (cfg.output_dir / "metadata.json").read_bytes()
    same = _run(cfg, toy, max_candidates=40, chunk_size=16)
    # The finished table holds every row: nothing computed, nothing rewritten.
    assert same.computed_chunks == 0
    assert (cfg.output_dir / "metadata.json").read_bytes() == meta_before
    pd.testing.assert_frame_equal(load_results(same.path), ref, check_exact=True)
    # Extending under the new size: the covered chunks come from the table, only new rows are computed.
    longer = _run(cfg, toy, max_candidates=64, chunk_size=16)
    assert longer.computed_chunks == 2  # candidates 32..63 (chunk 2 held only 32..39)
    table = load_results(longer.path)
    assert list(table["candidate"]) == list(range(64))
    pd.testing.assert_frame_equal(table.iloc[:40], ref, check_exact=True)
    full = load_results(_run(_config(tmp_path, "full"), toy, max_candidates=64, chunk_size=64).path)
    pd.testing.assert_frame_equal(table, full, check_exact=True)


def test_other_chunk_size_of_an_unfinished_run_refuses_and_keeps_files(tmp_path, toy):
    cfg = _config(tmp_path)
    _run(cfg, toy, max_candidates=40, chunk_size=8)
    (cfg.output_dir / "candidates.parquet").unlink()  # as if stopped before the merge
    before = {p.name: p.read_bytes() for p in (cfg.output_dir / "chunks").iterdir()}
    with pytest.raises(ResultsError, match=r"--chunk-size 8.*--overwrite"):
        _run(cfg, toy, max_candidates=40, chunk_size=16)
    assert {p.name: p.read_bytes() for p in (cfg.output_dir / "chunks").iterdir()} == before
    resumed = _run(cfg, toy, max_candidates=40, chunk_size=8)
    assert resumed.computed_chunks == 0 and resumed.merged
    replaced = _run(cfg, toy, max_candidates=40, chunk_size=16, overwrite=True)
    assert replaced.computed_chunks == 3


def test_a_copied_results_folder_is_not_rewritten(tmp_path, toy):
    """A folder with only candidates.parquet and metadata.json (as committed, no chunks) is complete."""
    cfg = _config(tmp_path)
    _run(cfg, toy, max_candidates=24, chunk_size=8)
    for p in (cfg.output_dir / "chunks").iterdir():
        p.unlink()
    files = {p.name: p.read_bytes() for p in cfg.output_dir.iterdir() if p.is_file()}
    again = _run(cfg, toy, max_candidates=24, chunk_size=8)
    assert again.computed_chunks == 0 and again.merged
    assert {p.name: p.read_bytes() for p in cfg.output_dir.iterdir() if p.is_file()} == files


def test_cli_prints_what_it_kept(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    args = ["sweep", str(SWEEPS / "screen_small.toml"), "--chunk-size", "16", "--no-progress"]
    assert main([*args, "--max-candidates", "32"]) == 0
    capsys.readouterr()
    assert main([*args, "--max-candidates", "16"]) == 0
    captured = capsys.readouterr()
    assert "already holds candidates 0..31: kept" in captured.err
    assert len(load_results(tmp_path / "results" / "screen_small")) == 32
    meta = json.loads((tmp_path / "results" / "screen_small" / "metadata.json").read_text())
    assert meta["n_candidates"] == 32
