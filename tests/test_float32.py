"""Production precision: x64 off (JAX's default, what sweeps run on accelerators), in a fresh process.

The suite turns x64 on in conftest.py; ``float32_checks.py`` runs in its own process where
x64 stays off, and computes on the same designs: a float32 lifting sweep end to end at two
chunk sizes, the float32 lifting evaluator (the sweep's adapter over ``codesign_jax.problem.score``, which the
genetic search scores through too); a second process with x64 on
computes the float64 ones. The float32-vs-float64 tolerances are the target; today's gap
is recorded below (KNOWN_GAP). The tolerances below are the claim (docs/sweeps.md, "Precision").
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

HERE = Path(__file__).resolve().parent
# float32 rows of one sweep at two chunk sizes (docs/sweeps.md, "Precision"):
CHUNK_RTOL = 1e-3  # cost and robot torque norm, relative
CHUNK_L5S1_ATOL = 1e-3  # N m
# float32 vs float64, same design, same solver settings:
COST_RTOL = 1e-3  # paper cost (W1 |tau_R|^2 + W2 |tau_H|^2 + W3 / z_com0^2)
L5S1_ATOL = 5e-3  # N m, |L5-S1| of the human (its scale: 0.1-1 N m at these postures)
ROBOT_TORQUE_RTOL = 1e-3  # robot torque norm


def _run(out: Path, mode: str) -> dict:
    env = {k: v for k, v in os.environ.items() if k != "JAX_ENABLE_X64"}
    if mode == "float64":
        env["JAX_ENABLE_X64"] = "1"
    env["PYTHONPATH"] = os.pathsep.join([str(HERE.parent), env.get("PYTHONPATH", "")])
    proc = subprocess.run(
        [sys.executable, str(HERE / "float32_checks.py"), str(out), mode],
        env=env,
        capture_output=True,
        text=True,
        timeout=1800,
    )
    assert proc.returncode == 0, proc.stderr[-4000:]
    return json.loads(out.read_text())


@pytest.fixture(scope="module")
def precision_run(tmp_path_factory):
    folder = tmp_path_factory.mktemp("float32")
    f32 = _run(folder / "float32.json", "float32")
    f64 = _run(folder / "float64.json", "float64")
    return {
        "sweep_chunks": f32["sweep_chunks"],
        "evaluator": {"float32": f32["evaluator"], "float64": f64["evaluator"]},
    }


@pytest.mark.slow
def test_float32_sweep_rows_do_not_depend_on_chunk_size(precision_run):
    """Chunks of 2 (the last one padded) and of 3: the same convergence flags, and values within
    the stated float32 tolerance (XLA compiles each batch size its own way). Measured on the
    2-core CPU: identical with this configuration (1 restart); with 2 restarts, up to 3e-4
    relative in cost, 2.2e-4 N m in |L5-S1|, 3.4e-4 relative in robot torque norm."""
    a, b = precision_run["sweep_chunks"]["2"], precision_run["sweep_chunks"]["3"]
    assert set(a) == set(b)
    assert a["feasible"] == b["feasible"] and a["converged"] == b["converged"]
    assert all(a["feasible"]), "the tiny sweep's designs must solve (otherwise nothing is compared)"
    np.testing.assert_allclose(a["cost"], b["cost"], rtol=CHUNK_RTOL)
    np.testing.assert_allclose(a["human_l5s1_torque"], b["human_l5s1_torque"], rtol=0, atol=CHUNK_L5S1_ATOL)
    np.testing.assert_allclose(a["robot_torque_norm"], b["robot_torque_norm"], rtol=CHUNK_RTOL)


@pytest.mark.slow
def test_float32_sweep_equals_the_float32_evaluator(precision_run):
    """The sweep's rows are the evaluator's on the same designs (the engine adds no rounding)."""
    sweep, ev = precision_run["sweep_chunks"]["3"], precision_run["evaluator"]["float32"]
    for key in ("cost", "human_l5s1_torque", "robot_torque_norm", "feasible"):
        np.testing.assert_array_equal(np.asarray(sweep[key]), np.asarray(ev[key]), err_msg=key)


# Measured on the 2-core CPU with this configuration (the quickstart's 8 x 10 iterations, tol 1e-4,
# 1 restart from the nominal design's solutions): float32 vs float64 differ by 17-18 % in the
# evaluator's cost, 0.06-0.19 N m in |L5-S1| and 18-21 % in robot torque norm (flags equal). The claim above is not
# met yet: strict xfail, so that a fix turns these into failures that ask for the tolerances.
KNOWN_GAP = pytest.mark.xfail(
    strict=True, reason="float32 and float64 solves end in different postures at short solver settings"
)


@pytest.mark.slow
@KNOWN_GAP
def test_lifting_evaluator_float32_vs_float64(precision_run):
    f32, f64 = precision_run["evaluator"]["float32"], precision_run["evaluator"]["float64"]
    assert f32["feasible"] == f64["feasible"] and f32["converged"] == f64["converged"]
    np.testing.assert_allclose(f32["cost"], f64["cost"], rtol=COST_RTOL)
    np.testing.assert_allclose(np.abs(f32["human_l5s1_torque"]), np.abs(f64["human_l5s1_torque"]), atol=L5S1_ATOL)
    np.testing.assert_allclose(f32["robot_torque_norm"], f64["robot_torque_norm"], rtol=ROBOT_TORQUE_RTOL)


def test_the_command_line_restores_the_callers_precision():
    """A command that switches JAX to 64 bits (--x64) leaves the caller's setting as it was."""
    code = (
        "import jax; from codesign_jax.cli import main; "
        "rc = main(['--x64', 'pareto', 'no-such-results-folder']); "
        "assert rc == 2 and not jax.config.jax_enable_x64, (rc, jax.config.jax_enable_x64)"
    )
    env = {k: v for k, v in os.environ.items() if k != "JAX_ENABLE_X64"}
    env["PYTHONPATH"] = os.pathsep.join([str(HERE.parent), env.get("PYTHONPATH", "")])
    proc = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr[-2000:]
