"""A lifting sweep's noise floor (``[task] noise_seeds``): the spread of each objective over independent
restart sets of its first candidates, set against the spread across candidates in its summary."""

from __future__ import annotations

import json

import numpy as np
import pytest

from codesign_jax.config import loads_config
from codesign_jax.errors import ConfigError
from codesign_jax.sweep.noise import noise_lines, objective_noise

TINY = """
[run]
name = "noisy"
output = "{out}"
chunk_size = 4
precision = "float64"
[design]
parameters = ["upper_arm", "thigh"]
[sampler]
kind = "sobol"
n = 4
[humans]
generated = [4]
[task]
kind = "lifting"
heights = [1.0]
objectives = ["human_l5s1_torque", "robot_torque_norm", "z_com0"]
noise_seeds = 2
noise_candidates = 2
[solver]
outer_iterations = 8
inner_iterations = 8
restarts = 1
tol = 1e-4
broyden = true
"""


def test_objective_noise_by_hand():
    values = np.array([[1.0, 1.5, 1.2], [2.0, np.nan, 2.1], [np.nan, np.nan, 5.0]])
    column = np.array([1.0, 2.0, 3.0, 4.0, np.inf, np.nan])
    o = objective_noise(values, column)
    assert o["noise"] == pytest.approx(0.5) and o["candidates"] == 4
    assert o["spread"] == pytest.approx(np.percentile([1, 2, 3, 4], 95) - np.percentile([1, 2, 3, 4], 5))
    assert o["ratio"] == pytest.approx(o["spread"] / 0.5) and o["exceeds"]
    flat = objective_noise(np.ones((2, 2)), column)
    assert flat["noise"] == 0.0 and flat["ratio"] is None and flat["exceeds"]
    assert objective_noise(np.full((2, 2), np.nan), column)["noise"] is None


def test_noise_keys_are_checked_and_hashed_only_when_set(tmp_path):
    text = TINY.format(out=tmp_path)
    with pytest.raises(ConfigError, match="task.noise_seeds: 0 .no noise floor. or >= 2 seed sets, got 1"):
        loads_config(text.replace("noise_seeds = 2", "noise_seeds = 1"))
    with pytest.raises(ConfigError, match="task.noise_candidates: must be >= 1"):
        loads_config(text.replace("noise_candidates = 2", "noise_candidates = 0"))
    default = loads_config(text.replace("noise_seeds = 2\nnoise_candidates = 2\n", ""))
    assert "noise_seeds" not in default.to_dict()["task"]  # older configurations keep their hash
    assert default.task.noise_seeds == 3 and loads_config(text).hash() != default.hash()


@pytest.fixture(scope="module")
def swept(tmp_path_factory):
    import jax

    jax.config.update("jax_enable_x64", True)
    from codesign_jax.sweep import run_sweep

    out = tmp_path_factory.mktemp("noise")
    config = loads_config(TINY.format(out=out))
    return config, run_sweep(config, progress=False)


def test_noise_floor_is_the_spread_of_direct_scores_over_seed_sets(swept):
    import pandas as pd

    from codesign_jax.problem import aggregate, build_problem, score, warm_starts

    config, summary = swept
    meta = json.loads((summary.path / "metadata.json").read_text())
    assert meta["noise"] == summary.noise and summary.noise["candidate_ids"] == [0, 1]
    table = pd.read_parquet(summary.path / "candidates.parquet")
    problem = build_problem(config)
    warm = warm_starts(problem)
    designs = table[list(config.design.names)].to_numpy()[:2]
    per = {}
    for salt in (0, 1):
        a = aggregate(
            score(problem, designs, np.broadcast_to(warm, (2, *warm.shape)), [salt, salt]), problem.aggregation
        )
        per[salt] = {
            "human_l5s1_torque": np.asarray(a["l5s1"]),
            "robot_torque_norm": np.asarray(a["robot_torque_norm"]),
        }
    np.testing.assert_allclose(per[0]["human_l5s1_torque"], table["human_l5s1_torque"][:2], rtol=1e-9)
    for name in ("human_l5s1_torque", "robot_torque_norm"):
        spreads = np.abs(per[1][name] - per[0][name])
        want = np.nanmax(spreads) if np.isfinite(spreads).any() else None
        got = summary.noise["objectives"][name]["noise"]
        # rows of another batch composition agree to ~1e-9 N m, not bit for bit (the solver's rounding)
        assert (got is None and want is None) or got == pytest.approx(want, rel=1e-6, abs=1e-6), name
        col = table[name].to_numpy(float)
        col = col[np.isfinite(col)]
        assert summary.noise["objectives"][name]["spread"] == pytest.approx(
            np.percentile(col, 95) - np.percentile(col, 5)
        )
    assert summary.noise["objectives"]["z_com0"]["noise"] == 0.0  # no restarts in the robot's CoM height


def test_summary_lines_say_whether_each_objective_ranks(swept):
    _, summary = swept
    lines = noise_lines(summary.noise)
    assert lines[0].startswith("signal vs noise") and len(lines) == 4
    assert "z_com0" in lines[3] and "no restart noise" in lines[3]
    for line, (name, o) in zip(lines[1:], summary.noise["objectives"].items()):
        assert line.startswith(f"  {name}:")
        if o["noise"] is None:
            assert "not enough finite" in line
        elif o["noise"] == 0:
            assert "no restart noise" in line
        else:
            assert ("exceeds the noise" in line) == bool(o["exceeds"]) and ("within the noise" in line) != bool(
                o["exceeds"]
            )
    # One restart per problem is the warm start itself (no random restart): every seed set gives the
    # same posture, so the posture objectives carry no restart noise either.
    assert summary.noise["objectives"]["human_l5s1_torque"]["noise"] == 0
    assert noise_lines(None)[0].startswith("noise floor: not measured")


def test_new_noise_settings_keep_the_rows_and_measure_the_noise_again(swept, tmp_path):
    """task.noise_* change what the summary measures, not the rows: a finished folder is kept (no chunk
    computed, the same rows) and its noise section is measured again with the new settings."""
    import shutil

    import pyarrow.parquet as pq

    from codesign_jax.sweep import run_sweep

    config, summary = swept
    folder = tmp_path / "noisy"
    shutil.copytree(summary.path, folder)
    wider = loads_config(TINY.format(out=tmp_path).replace("noise_candidates = 2", "noise_candidates = 3"))
    assert wider.rows_hash() == config.rows_hash() and wider.hash() != config.hash()
    again = run_sweep(wider, progress=False)
    assert again.computed_chunks == 0 and again.noise["candidate_ids"] == [0, 1, 2]
    assert any("noise floor is measured again" in n for n in again.notes), again.notes
    assert pq.read_table(folder / "candidates.parquet").equals(pq.read_table(summary.path / "candidates.parquet"))
    meta = json.loads((folder / "metadata.json").read_text())
    assert meta["noise"] == again.noise and meta["config"]["task"]["noise_candidates"] == 3
    # The same settings again: the folder is complete, its noise section read back.
    assert run_sweep(wider, progress=False).noise == again.noise
    # A damaged metadata.json: rebuilt around the valid chunks, and the noise measured again.
    (folder / "metadata.json").write_text("{}")
    repaired = run_sweep(wider, progress=False)
    assert repaired.computed_chunks == 0 and repaired.noise["candidate_ids"] == [0, 1, 2]
    assert json.loads((folder / "metadata.json").read_text())["noise"] == repaired.noise
