"""Long commands say what they are doing: stage timings, an estimate after the first chunk, no Warp notice."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import jax.numpy as jnp
import pytest

from codesign_jax.config import load_config
from codesign_jax.sweep import Evaluator, run_sweep

ROOT = Path(__file__).resolve().parents[1]


def test_sweep_prints_stages_and_an_estimate_after_the_first_chunk(tmp_path, capsys):
    cfg = load_config(ROOT / "sweeps" / "screen_small.toml").replace_run(output=str(tmp_path))
    ev = Evaluator(cfg.design.names, ("s",), lambda x: {"s": jnp.sum(x, -1)}, dtype="float64")
    run_sweep(cfg, evaluator=ev, max_candidates=24, chunk_size=8, progress=True)
    err = capsys.readouterr().err
    assert "sweep screen_small: compiling the evaluation of a batch of 8" in err
    assert "compiled in" in err and "evaluating 24 candidates in 3 chunk(s)" in err
    assert "first chunk (8 candidates) in" in err and "estimated total for the 3 chunks:" in err
    run_sweep(cfg, evaluator=ev, max_candidates=24, chunk_size=8, progress=False)
    assert capsys.readouterr().err == ""  # --no-progress: silent


def test_format_duration():
    from codesign_jax.sweep.engine import format_duration

    assert [format_duration(s) for s in (5, 89, 600, 7200, 86400)] == ["5 s", "89 s", "10 min", "2.0 h", "24.0 h"]


def test_mjx_is_imported_without_the_warp_notice():
    def run(code: str) -> str:
        res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT, timeout=300)
        assert res.returncode == 0, res.stderr
        return res.stdout + res.stderr

    bare = run("from mujoco import mjx")
    if "Failed to import warp" not in bare:
        pytest.skip("this MuJoCo does not print the Warp notice (Warp installed, or a newer MuJoCo)")
    ours = run("import codesign_jax.walking, codesign_jax.collab; print('imported')")
    assert "Failed to import" not in ours and "imported" in ours
