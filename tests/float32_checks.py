"""Production precision, run as its own process by test_float32.py: x64 off (JAX's default).

Computes on the same designs: a float32 lifting sweep end to end (two chunk sizes), the
float32 lifting evaluator (``float32`` mode; the search's GA fitness is the same
``codesign_jax.problem.score``, tests/test_problem.py), or their float64 counterparts
(``float64`` mode, a second process started with JAX_ENABLE_X64=1); writes JSON to argv[1].
Two processes, not ``jax.enable_x64(True)`` after float32 work in one: that switch fails
inside forward kinematics (an int32 index meets int64 sizes).
"""

from __future__ import annotations

import json
import os
import sys
from pathlib import Path

import jax
import numpy as np
from configs import lifting_toml  # beside this script, which Python puts first on the path

CONFIG = lifting_toml(
    name="{name}",
    precision="{precision}",
    seed=3,
    default_bounds=(0.9, 1.1),
    n=3,
    outer_iterations=8,
    inner_iterations=10,
    noise_seeds=0,  # no noise floor: compared here are the rows, not their spread over seed sets
)
METRICS = ("cost", "human_l5s1_torque", "robot_torque_norm", "feasible", "converged")


def config(out: Path, precision: str, name: str):
    from codesign_jax.config import loads_config

    return loads_config(CONFIG.format(out=out, precision=precision, name=name))


def lifting(out: Path, precision: str, designs=None, ev=None):
    """(designs, {metric: rows}, evaluator) of the lifting evaluator (``ev``, built when None); float32 through
    run_sweep at two chunk sizes when ``designs`` is None."""
    from codesign_jax.sweep import load_results, make_evaluator, run_sweep

    cfg = config(out, precision, f"lift_{precision}")
    ev = make_evaluator(cfg) if ev is None else ev
    res = {}
    if designs is None:
        for chunk in (2, 3):
            path = run_sweep(cfg.replace_run(name=f"lift_{chunk}"), evaluator=ev, chunk_size=chunk, progress=False).path
            df = load_results(path)
            res[chunk] = {m: df[m].to_numpy().tolist() for m in METRICS if m in df}
            res[chunk]["converged"] = df["converged__h1__gs04"].to_numpy().tolist()
            designs = df[list(cfg.design.names)].to_numpy()
        return designs, res, ev
    rows = jax.jit(ev.fn)(np.asarray(designs, precision))
    out = {m: np.asarray(rows[m]).tolist() for m in METRICS if m != "converged"}
    out["converged"] = np.asarray(rows["converged"])[:, 0, 0].tolist()
    return designs, out, ev


def main(out: str, mode: str) -> None:
    """``mode`` float32: x64 must be off; sweeps and evaluator in float32, designs saved.
    ``mode`` float64 (x64 on, set by the caller): the float32 run's designs in float64."""
    from codesign_jax.compile_cache import enable_compile_cache

    if os.environ.get("CODESIGN_TEST_XLA_CACHE"):
        enable_compile_cache(Path(os.environ["CODESIGN_TEST_XLA_CACHE"]))
    work = Path(out).parent / "runs"
    if mode == "float32":
        assert not jax.config.jax_enable_x64, "this process must start with x64 off"
        designs, sweeps, evaluator = lifting(work, "float32")
        _, ev, _ = lifting(work, "float32", designs, evaluator)  # the sweeps' evaluator, built once
        extra = {"designs": designs.tolist(), "sweep_chunks": {str(k): v for k, v in sweeps.items()}}
    else:
        assert jax.config.jax_enable_x64, "the float64 half runs with JAX_ENABLE_X64=1"
        designs = np.asarray(json.loads((Path(out).parent / "float32.json").read_text())["designs"], np.float64)
        _, ev, _ = lifting(work, "float64", designs)
        extra = {}
    Path(out).write_text(json.dumps({"evaluator": ev, **extra}))


if __name__ == "__main__":
    main(sys.argv[1], sys.argv[2])
