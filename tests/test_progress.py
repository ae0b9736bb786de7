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


def test_long_step_heartbeat_estimate_and_record(tmp_path, monkeypatch):
    """A step announces itself, beats with the time so far and the time left, and records its time."""
    import time

    from codesign_jax import progress

    monkeypatch.setattr(progress, "_times_path", lambda: tmp_path / progress.TIMES_FILE)
    lines: list[str] = []
    with progress.long_step("compiling", lines.append, key="k", every=0.05):
        time.sleep(0.18)
    assert lines[0] == "compiling (no earlier run to estimate its time from)"
    assert len(lines) >= 3 and all("compiling: 0 s so far" in line for line in lines[1:])
    recorded = progress.last_time("k")
    assert 0.18 <= recorded < 5.0
    lines.clear()
    with progress.long_step("compiling", lines.append, key="k", every=0.05):
        time.sleep(0.08)
    assert lines[0] == "compiling (about 0 s, from the last run)" and "left" in lines[1]
    lines.clear()
    with progress.long_step("quick", lines.append, every=0.05, quiet_under=1.0):
        pass
    assert lines == []  # a fast step stays silent
    with progress.long_step("off", lines.append, key="k2", every=0.01, enabled=False):
        time.sleep(0.03)
    assert lines == [] and progress.last_time("k2") is not None


def test_remaining_time_wording():
    from codesign_jax.progress import remaining

    assert remaining(10, 70) == ", about 60 s left"
    assert remaining(80, 70) == " (longer than the estimate of 70 s)"
    assert remaining(5, None) == ""


def test_a_second_sweep_of_the_same_shapes_estimates_before_its_first_chunk(tmp_path, capsys):
    cfg = load_config(ROOT / "sweeps" / "screen_small.toml").replace_run(output=str(tmp_path))
    ev = Evaluator(cfg.design.names, ("s",), lambda x: {"s": jnp.sum(x, -1)}, dtype="float64")
    run_sweep(cfg.replace_run(name="a"), evaluator=ev, max_candidates=24, chunk_size=8, progress=True)
    first = capsys.readouterr().err
    assert "the first chunk gives the estimate of the total" in first or "at the last run's rate" in first
    run_sweep(cfg.replace_run(name="b"), evaluator=ev, max_candidates=24, chunk_size=8, progress=True)
    err = capsys.readouterr().err
    assert err.index("estimated total:") < err.index("first chunk (8 candidates) in")
    assert "(at the last run's rate)" in err


def test_runner_reports_every_compiled_batch_of_a_chunk():
    """A chunk larger than the compiled batch moves the bar once per batch, not once per chunk."""
    import jax
    import numpy as np

    from codesign_jax.sweep.engine import _Runner

    names = tuple(f"p{i}" for i in range(3))
    ev = Evaluator(names, ("s",), lambda x: {"s": jnp.sum(x, -1)}, dtype="float64", host_batch=4)
    runner = _Runner(ev, 16, jax.local_devices()[:1])
    assert runner.batch == 4
    parts: list[int] = []
    out = runner.fetch(runner.submit(np.ones((10, 3))), parts.append)
    assert parts == [4, 4, 2] and out["s"].shape == (10,)
