"""No flag shrinks, overwrites or discards finished sweep rows; non-positive sizes are errors."""

from __future__ import annotations

import dataclasses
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


def test_other_chunk_size_of_an_unfinished_run_keeps_every_chunk(tmp_path, toy):
    cfg = _config(tmp_path)
    ref = load_results(_run(cfg, toy, max_candidates=40, chunk_size=8).path)
    chunks = cfg.output_dir / "chunks"
    (cfg.output_dir / "candidates.parquet").unlink()  # as if stopped before the merge ...
    for stem in ("chunk_000000024", "chunk_000000032"):  # ... with chunks 3 and 4 not written
        for suffix in (".parquet", ".json"):
            (chunks / f"{stem}{suffix}").unlink()
    before = {p.name: p.read_bytes() for p in chunks.iterdir()}
    again = _run(cfg, toy, max_candidates=40, chunk_size=16)
    # The three finished chunks of 8 are kept byte for byte; rows 24..39 are one new chunk of 16.
    assert (again.computed_chunks, again.reused_chunks) == (1, 3)
    assert {p.name: p.read_bytes() for p in chunks.iterdir() if p.name in before} == before
    assert any("remaining rows are cut into chunks of 16" in note for note in again.notes)
    pd.testing.assert_frame_equal(load_results(again.path), ref, check_exact=True)
    replaced = _run(cfg, toy, max_candidates=40, chunk_size=16, overwrite=True)
    assert replaced.computed_chunks == 3


def _cli_sweep(config: Path, *flags: str) -> None:
    assert main(["sweep", str(config), "--no-progress", *flags]) == 0


@pytest.fixture
def screen_reference(tmp_path_factory):
    """The uninterrupted CLI run of screen_small's first 64 candidates (the table to match)."""
    folder = tmp_path_factory.mktemp("reference")
    cfg = load_config(SWEEPS / "screen_small.toml").replace_run(output=str(folder))
    return load_results(run_sweep(cfg, max_candidates=64, chunk_size=16, progress=False).path)


def test_cli_resume_with_a_larger_chunk_size_keeps_the_finished_chunk(tmp_path, monkeypatch, capsys, screen_reference):
    """The issue's case: chunk 0 finished, killed, resumed with a larger --chunk-size: chunk 0 is not rewritten."""
    monkeypatch.chdir(tmp_path)
    out = tmp_path / "results" / "screen_small"
    _cli_sweep(SWEEPS / "screen_small.toml", "--chunk-size", "16", "--max-candidates", "64")
    (out / "candidates.parquet").unlink()  # killed after chunk 0: only it is on disk
    for p in (out / "chunks").iterdir():
        if not p.name.startswith("chunk_000000000."):
            p.unlink()
    first = {p.name: p.read_bytes() for p in (out / "chunks").iterdir()}
    capsys.readouterr()
    _cli_sweep(SWEEPS / "screen_small.toml", "--chunk-size", "32", "--max-candidates", "64")
    printed = capsys.readouterr()
    assert "2 computed now, 1 kept from before" in printed.out  # rows 16..47 and 48..63
    assert {p.name: p.read_bytes() for p in (out / "chunks").iterdir() if p.name in first} == first
    pd.testing.assert_frame_equal(load_results(out), screen_reference, check_exact=True)


def _with_n(tmp_path: Path, kind: str, n: int) -> Path:
    text = (SWEEPS / "screen_small.toml").read_text().replace('kind = "sobol"', f'kind = "{kind}"')
    path = tmp_path / f"{kind}_{n}.toml"
    path.write_text(text.replace("n = 512", f"n = {n}"))
    return path


def test_cli_larger_sampler_n_extends_the_folder(tmp_path, monkeypatch, capsys, screen_reference):
    """sampler.n 32 -> 64 with the same Sobol' seed: the first 32 rows are kept, 32 are computed."""
    monkeypatch.chdir(tmp_path)
    out = tmp_path / "results" / "screen_small"
    _cli_sweep(_with_n(tmp_path, "sobol", 32), "--chunk-size", "16")
    chunk0 = (out / "chunks" / "chunk_000000000.parquet").read_bytes()
    capsys.readouterr()
    _cli_sweep(_with_n(tmp_path, "sobol", 64), "--chunk-size", "16")
    printed = capsys.readouterr()
    assert "the folder is extended to sampler.n = 64" in printed.err
    assert "2 computed now" in printed.out
    assert (out / "chunks" / "chunk_000000000.parquet").read_bytes() == chunk0
    pd.testing.assert_frame_equal(load_results(out), screen_reference, check_exact=True)


def test_cli_larger_n_of_a_latin_hypercube_is_another_configuration(tmp_path, monkeypatch, capsys):
    """A Latin hypercube of 64 points is not 32 points plus 32: refused, naming the key that differs."""
    monkeypatch.chdir(tmp_path)
    _cli_sweep(_with_n(tmp_path, "latin", 32), "--chunk-size", "16")
    capsys.readouterr()
    assert main(["sweep", str(_with_n(tmp_path, "latin", 64)), "--no-progress"]) == 2
    err = capsys.readouterr().err
    assert "different configuration" in err and "sampler.n (32 -> 64)" in err and "change run.name" in err
    assert "overwrite=True" not in err  # the flag's name, not the Python argument


@pytest.mark.parametrize("damage", ["truncated", "empty", "missing"])
def test_cli_damaged_metadata_is_repaired_keeping_valid_chunks(damage, tmp_path, monkeypatch, capsys, screen_reference):
    monkeypatch.chdir(tmp_path)
    out = tmp_path / "results" / "screen_small"
    _cli_sweep(SWEEPS / "screen_small.toml", "--chunk-size", "16", "--max-candidates", "64")
    meta = out / "metadata.json"
    if damage == "truncated":
        meta.write_bytes(meta.read_bytes()[:200])
    elif damage == "empty":
        meta.write_text("{}")
    else:
        meta.unlink()
    victim = out / "chunks" / "chunk_000000032.parquet"
    victim.write_bytes(victim.read_bytes()[:50])  # one chunk damaged too
    capsys.readouterr()
    _cli_sweep(SWEEPS / "screen_small.toml", "--chunk-size", "16", "--max-candidates", "64")
    printed = capsys.readouterr()
    assert "rebuilt from" in printed.err and "kept 3 chunk(s) whose checksums hold (48 candidates)" in printed.err
    assert "chunk_000000032: its checksum does not match" in printed.err
    assert "moved to candidates.unverified.parquet" in printed.err  # set aside, not deleted
    assert "1 computed now, 3 kept from before" in printed.out
    pd.testing.assert_frame_equal(load_results(out), screen_reference, check_exact=True)


def test_damaged_metadata_with_only_foreign_chunks_is_refused(tmp_path, toy):
    cfg = _config(tmp_path)
    _run(cfg, toy, max_candidates=16, chunk_size=8)
    (cfg.output_dir / "metadata.json").write_text("{}")
    (cfg.output_dir / "candidates.parquet").unlink()
    other = dataclasses.replace(cfg, sampler=dataclasses.replace(cfg.sampler, seed=99))
    with pytest.raises(ResultsError, match=r"2 chunk\(s\) are of another configuration.*--overwrite"):
        _run(other, toy, max_candidates=16, chunk_size=8)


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
