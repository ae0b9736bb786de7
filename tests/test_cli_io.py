"""File-system failures end in one line naming the file and what to do (exit 2), never a traceback;
a resume says what it found unreadable and rebuilt.

A read-only folder and a full disk are simulated (the tests may run as root, who writes anywhere):
``open`` for writing and ``mkdir`` under a folder raise the error the system would.
"""

from __future__ import annotations

import builtins
import errno
import os
import shutil
from pathlib import Path

import pandas as pd
import pytest

from codesign_jax.cli import main
from codesign_jax.config import load_config
from codesign_jax.sweep import load_results, run_sweep

ROOT = Path(__file__).resolve().parents[1]
CONFIG = ROOT / "sweeps" / "screen_small.toml"
COMMITTED = ROOT / "results" / "screen_small"


def _fail_writes_under(monkeypatch, root: Path, code: int, after: int = 0) -> None:
    """Writes (open for writing, mkdir) under ``root`` raise OSError(code) once ``after`` files were written."""
    real_open, real_mkdir = builtins.open, os.mkdir
    root = root.resolve()
    written = [0]

    def under(path) -> bool:
        try:
            return Path(path).resolve().is_relative_to(root)
        except (TypeError, ValueError):
            return False

    def fail(path):
        raise OSError(code, os.strerror(code), str(path))

    def guarded_open(file, mode="r", *args, **kwargs):
        if any(c in mode for c in "wax+") and under(file):
            if written[0] >= after:
                fail(file)
            written[0] += 1
        return real_open(file, mode, *args, **kwargs)

    def guarded_mkdir(path, *args, **kwargs):
        if under(path) and written[0] >= after:
            fail(path)
        return real_mkdir(path, *args, **kwargs)

    monkeypatch.setattr(builtins, "open", guarded_open)
    monkeypatch.setattr(os, "mkdir", guarded_mkdir)


def _copy_committed(tmp_path: Path) -> Path:
    dst = tmp_path / "results" / "screen_small"
    dst.mkdir(parents=True)
    for name in ("candidates.parquet", "metadata.json"):
        shutil.copy(COMMITTED / name, dst / name)
    return dst


def _one_line_error(capsys, argv) -> str:
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert "Traceback" not in err
    lines = [line for line in err.splitlines() if line.startswith("codesign ")]
    assert len(lines) == 1, err
    return lines[0]


@pytest.mark.parametrize(
    "argv, hint",
    [
        (["sweep", str(CONFIG), "--no-progress", "--max-candidates", "16"], "set run.output"),
        (["pareto", "results/screen_small"], "--out DIR"),
        (["export", "results/screen_small", "--candidate", "3"], "--out DIR"),
    ],
)
def test_read_only_results_folder_is_one_line(argv, hint, tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    folder = _copy_committed(tmp_path) if argv[0] != "sweep" else tmp_path / "results"
    folder.mkdir(parents=True, exist_ok=True)
    _fail_writes_under(monkeypatch, folder, errno.EROFS)
    line = _one_line_error(capsys, argv)
    assert "Read-only file system (read-only or not yours)" in line and hint in line and "results/screen_small" in line


def test_full_disk_mid_sweep_is_one_line_and_the_resume_keeps_the_chunks(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    args = ["sweep", str(CONFIG), "--no-progress", "--max-candidates", "48", "--chunk-size", "16"]
    with monkeypatch.context() as m:
        # metadata, then two chunks of two files each, then the disk is full
        _fail_writes_under(m, tmp_path / "results", errno.ENOSPC, after=5)
        line = _one_line_error(capsys, args)
    assert "No space left on device; free some space and run the same command again" in line
    assert "finished chunks are kept" in line and "chunk_000000032" in line
    assert main(args) == 0
    assert "1 computed now, 2 kept from before" in capsys.readouterr().out
    # the uninterrupted run of the same chunking
    cfg = load_config(CONFIG).replace_run(output=str(tmp_path / "reference"))
    ref = load_results(run_sweep(cfg, max_candidates=48, chunk_size=16, progress=False).path)
    pd.testing.assert_frame_equal(load_results(tmp_path / "results" / "screen_small"), ref, check_exact=True)


def test_corrupt_candidates_table_is_one_line_then_rebuilt_by_a_resume(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    folder = _copy_committed(tmp_path)
    table = folder / "candidates.parquet"
    table.write_bytes(table.read_bytes()[: table.stat().st_size // 3])
    for argv in (["pareto", "results/screen_small"], ["export", "results/screen_small", "--candidate", "3"]):
        line = _one_line_error(capsys, argv)
        assert "results/screen_small/candidates.parquet: unreadable Parquet file" in line
        assert "run 'codesign sweep sweeps/screen_small.toml' again to rebuild it" in line
    assert main(["sweep", str(CONFIG)]) == 0  # progress on: notes are shown as found
    err = capsys.readouterr().err
    assert "candidates.parquet is unreadable" in err and "rebuilt" in err
    # recomputed rows: the committed ones up to the rounding of another batch layout (docs/sweeps.md, Precision)
    pd.testing.assert_frame_equal(load_results(folder), load_results(COMMITTED), check_exact=False, rtol=1e-13)
    assert main(["pareto", "results/screen_small", "--no-plot"]) == 0
