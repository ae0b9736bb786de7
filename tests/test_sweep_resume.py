"""Kill-and-resume: a sweep killed with SIGKILL mid-run, with a truncated chunk, resumes to the exact table."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pandas as pd

from codesign_jax.config import load_config
from codesign_jax.sweep import load_results, run_sweep

CONFIG = Path(__file__).resolve().parents[1] / "sweeps" / "screen_small.toml"
ARGS = ["--max-candidates", "128", "--chunk-size", "16", "--no-progress"]


def _env(tmp_path, **extra) -> dict:
    env = dict(os.environ)
    # A persistent compilation cache shared by the two runs keeps the second one from compiling again.
    env.update(
        JAX_COMPILATION_CACHE_DIR=str(tmp_path / "jax_cache"),
        JAX_PERSISTENT_CACHE_MIN_COMPILE_TIME_SECS="0",
        JAX_PERSISTENT_CACHE_MIN_ENTRY_SIZE_BYTES="0",
        **extra,
    )
    return env


def _sweep(tmp_path, env):
    cmd = [sys.executable, "-m", "codesign_jax", "sweep", str(CONFIG), *ARGS]
    return subprocess.Popen(cmd, cwd=tmp_path, env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)


def test_kill_and_resume_gives_the_uninterrupted_table(tmp_path):
    chunks = tmp_path / "results" / "screen_small" / "chunks"
    # Each finished chunk is followed by a pause, so the kill lands mid-run.
    proc = _sweep(tmp_path, _env(tmp_path, CODESIGN_SWEEP_THROTTLE_S="0.4"))
    deadline = time.monotonic() + 240
    while len(list(chunks.glob("chunk_*.json"))) < 3:
        assert proc.poll() is None, proc.communicate()[0]
        assert time.monotonic() < deadline, "the sweep wrote no chunks in time"
        time.sleep(0.05)
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    done = sorted(chunks.glob("chunk_*.json"))
    assert 3 <= len(done) < 8, "the kill should land before the last of the 8 chunks"
    assert not (tmp_path / "results" / "screen_small" / "candidates.parquet").exists()
    victim = chunks / "chunk_000000016.parquet"
    victim.write_bytes(victim.read_bytes()[: victim.stat().st_size // 2])  # truncate one finished chunk

    proc = _sweep(tmp_path, _env(tmp_path))
    out = proc.communicate(timeout=240)[0]
    assert proc.returncode == 0, out
    meta = json.loads((tmp_path / "results" / "screen_small" / "metadata.json").read_text())
    timings = meta["timings"]
    assert timings["reused_chunks"] == len(done) - 1  # the truncated one was recomputed, not read
    assert timings["computed_chunks"] == 8 - len(done) + 1
    resumed = load_results(tmp_path / "results" / "screen_small")

    # The uninterrupted run, in this process (same devices, precision and chunking).
    cfg = load_config(CONFIG).replace_run(output=str(tmp_path / "reference"))
    ref = load_results(run_sweep(cfg, max_candidates=128, chunk_size=16, progress=False).path)
    assert len(resumed) == 128
    pd.testing.assert_frame_equal(resumed, ref, check_exact=True)
