"""The sensitivity map (``codesign sensitivity``): configuration errors, the row plan, the statistics against
plain loops, rows equal to direct ``score`` calls, resuming after a kill, and the committed maps' figures
re-rendered from their JSON."""

from __future__ import annotations

import json
import shutil

import numpy as np
import pandas as pd
import pytest

from codesign_jax.errors import ConfigError
from codesign_jax.reports import ROOT
from codesign_jax.sensitivity.config import parse_sensitivity
from codesign_jax.sensitivity.stats import NOISE_RESOLUTION, cell_stats, informative_cells, value_array, with_noise


def _data(**sens):
    return {
        "run": {"name": "tiny", "output": "unused", "chunk_size": 3, "seed": 0, "precision": "float64"},
        "design": {"space": "stickbot"},
        "sampler": {"kind": "sobol", "n": 2},
        "humans": {"generated": [4]},
        "task": {"kind": "lifting", "heights": [1.0, 1.2], "load_masses": [0.0, 5.0]},
        "solver": {"outer_iterations": 8, "inner_iterations": 8, "restarts": 1, "tol": 1e-4, "broyden": True},
        "sensitivity": {"efforts": ["torque"], "seeds": 2, "noise_designs": 2, **sens},
    }


@pytest.mark.parametrize(
    "change, message",
    [
        ({"sensitivity": {"seed": 2}}, "sensitivity: unknown keys ['seed']"),
        ({"sensitivity": {"efforts": ["comfort"]}}, "sensitivity.efforts: a non-empty list of torque"),
        ({"sensitivity": {"efforts": ["torque", "torque"]}}, "lists an effort model twice"),
        ({"sensitivity": {"seeds": 1}}, "sensitivity.seeds: an integer >= 2, got 1"),
        ({"sensitivity": {"noise_designs": 4}}, "noise_designs: 4 is more than the map's 3 designs"),
        ({"task": {"kind": "lifting", "heights": [1.0], "effort": "strength"}}, "takes its effort models from"),
        ({"task": {"kind": "screen"}}, "task.kind: a sensitivity map scores lifting postures"),
    ],
)
def test_configuration_errors_name_the_key(change, message):
    data = _data()
    for table, value in change.items():
        data[table] = {**data[table], **value} if table == "sensitivity" else value
    with pytest.raises(ConfigError, match=message.replace("[", r"\[").replace("]", r"\]")):
        parse_sensitivity(data, source="s.toml")


def test_row_plan_and_hash():
    from codesign_jax.sensitivity.run import row_plan

    cfg = parse_sensitivity(_data(seeds=3))
    assert row_plan(cfg).tolist() == [[0, 0], [1, 0], [2, 0], [0, 1], [1, 1], [0, 2], [1, 2]]
    # Where and in which pieces the rows are computed does not change the hash; what they hold does.
    moved = _data(seeds=3)
    moved["run"] = {**moved["run"], "output": "elsewhere", "chunk_size": 7}
    assert parse_sensitivity(moved).hash() == cfg.hash() != parse_sensitivity(_data(seeds=2)).hash()


def _loop_stats(v: np.ndarray, k: int) -> dict[str, np.ndarray]:
    """The statistics of stats.cell_stats, one cell at a time with plain Python."""
    D, S, *cells = v.shape
    out = {name: np.full(cells, np.nan) for name in ("p5", "p95", "best", "noise", "ratio", "converged_share")}
    for idx in np.ndindex(*cells):
        col = [v[(d, 0, *idx)] for d in range(D)]
        fin = [x for x in col if np.isfinite(x)]
        out["converged_share"][idx] = len(fin) / D
        if fin:
            out["p5"][idx], out["p95"][idx] = np.percentile(fin, 5), np.percentile(fin, 95)
            out["best"][idx] = min(fin)
        spreads = []
        for d in range(k):
            seeds = [v[(d, s, *idx)] for s in range(S) if np.isfinite(v[(d, s, *idx)])]
            if len(seeds) >= 2:
                spreads.append(max(seeds) - min(seeds))
        if len(spreads) >= 2:  # stats.MIN_NOISE_DESIGNS
            out["noise"][idx] = max(spreads)
            out["ratio"][idx] = (out["p95"][idx] - out["p5"][idx]) / max(max(spreads), NOISE_RESOLUTION)
    return out


def test_cell_statistics_equal_plain_loops():
    rng = np.random.default_rng(3)
    v = rng.gamma(2.0, 3.0, (9, 3, 4, 2))
    v[:, 1:, :, :][:, :, 0, 0] = np.nan  # no seed pairs at one cell: no noise floor
    v[rng.random(v.shape) < 0.15] = np.nan
    v[3:, 1:] = np.nan  # only the first 3 designs have seed sets
    got, want = cell_stats(v, 3), _loop_stats(v, 3)
    for name, w in want.items():
        np.testing.assert_allclose(got[name], w, rtol=1e-12, equal_nan=True, err_msg=name)
    assert np.isnan(got["ratio"][0, 0]) and np.isfinite(got["ratio"]).sum() >= 6


def test_value_array_places_rows_and_blanks_unconverged():
    t = pd.DataFrame(
        {
            "effort": ["torque"] * 3 + ["strength"],
            "design": [0, 1, 1, 0],
            "salt": [0, 0, 1, 0],
            "height": [1.2, 0.8, 1.2, 0.8],
            "human": ["a", "b", "a", "a"],
            "load": [5.0, 0.0, 0.0, 0.0],
            "l5s1": [1.0, 2.0, 3.0, 4.0],
            "converged": [True, True, False, True],
        }
    )
    v = value_array(t, "torque", "l5s1", (2, 2, 2, 2, 2), ((0.8, 1.2), ("a", "b"), (0.0, 5.0)))
    assert v[0, 0, 1, 0, 1] == 1.0 and v[1, 0, 0, 1, 0] == 2.0
    assert np.isnan(v[1, 1, 1, 0, 0]) and np.isfinite(v).sum() == 2
    reversed_heights = value_array(t, "torque", "l5s1", (2, 2, 2, 2, 2), ((1.2, 0.8), ("b", "a"), (5.0, 0.0)))
    assert reversed_heights[0, 0, 0, 1, 0] == 1.0 and reversed_heights[1, 0, 1, 0, 1] == 2.0


def test_informative_cells_and_page_state_the_finding():
    from codesign_jax.sensitivity.report import _map_section

    def summary(ratio):
        cell = {k: [[1.0, 1.0]] for k in ("p5", "p50", "p95", "spread", "original", "best", "best_vs_original")}
        cell |= {"noise": [[0.1, 0.1]], "converged_share": [[1.0, 1.0]], "ratio": [ratio]}
        q = {"mean": cell}
        return {
            "heights": [1.0],
            "load_masses": [0.0, 20.0],
            "maps": {"torque": {"l5s1": q, "human_torque_norm": q, "robot_torque_norm": q}},
            "efforts": ["torque"],
            "config": {
                "solver": _data()["solver"],
                "run": _data()["run"],
                "design": {"parameters": ["a"], "bounds": {"a": [0.6, 1.8]}},
            },
            "device": "cpu",
            "status": "complete",
            "source": "s.toml",
            "designs": [[1.0]] * 3,
            "humans": ["gs04"],
            "restarts": 1,
            "seeds": 2,
            "noise_designs": 2,
            "seconds": {},
        }

    rich = summary([2.0, 12.0])
    assert informative_cells(rich) == [(12.0, "torque", 1.0, 20.0)]
    assert "- effort `torque`, 1 m, 20 kg: 12.0x" in "\n".join(_map_section(rich, "results/sensitivity/x"))
    poor = "\n".join(_map_section(summary([2.0, None]), "results/sensitivity/x"))
    assert "No cell's |L5-S1| spread across designs reaches 10 noise floors" in poor and "1 m, 0 kg: 2.00x" in poor


# ---- the map computed end to end on a tiny problem ------------------------------------------
@pytest.fixture(scope="module")
def tiny_map(tmp_path_factory):
    import jax

    jax.config.update("jax_enable_x64", True)
    from codesign_jax.sensitivity.run import run_sensitivity

    cfg = parse_sensitivity(_data())
    out = tmp_path_factory.mktemp("map")
    summary = run_sensitivity(cfg, out, progress=False, device="test")
    return cfg, out, summary


def test_rows_equal_direct_scores_of_the_same_design_and_seed_set(tiny_map):
    from codesign_jax.problem import build_problem, score
    from codesign_jax.sensitivity.run import design_vectors

    cfg, out, _ = tiny_map
    table = pd.read_parquet(out / "scores.parquet")
    assert len(table) == 5 * 2 * 1 * 2 and table["converged"].mean() > 0.5
    problem = build_problem(cfg.for_effort("torque"))
    warm = np.load(out / "warm_torque.npy")
    designs = design_vectors(cfg, problem)
    np.testing.assert_array_equal(designs[0], np.ones(8))
    for d, salt in ((1, 0), (0, 1)):
        s = score(problem, designs[d], warm, [salt])
        rows = table[(table.design == d) & (table.salt == salt)].sort_values(["height", "load"])
        np.testing.assert_allclose(rows["l5s1"], np.abs(s.l5s1[0, :, 0, :]).reshape(-1), rtol=1e-9)
        np.testing.assert_allclose(rows["robot_torque_norm"], s.robot_torque_norm[0, :, 0, :].reshape(-1), rtol=1e-9)
        np.testing.assert_array_equal(rows["converged"], s.converged[0, :, 0, :].reshape(-1))


def test_summary_is_the_statistics_of_the_written_rows(tiny_map):
    from codesign_jax.problem import build_problem
    from codesign_jax.sensitivity.stats import summarize

    cfg, out, summary = tiny_map
    assert summary == json.loads((out / "summary.json").read_text()) and summary["status"] == "complete"
    problem = build_problem(cfg.for_effort("torque"))
    again = summarize(
        cfg,
        problem,
        np.asarray(summary["designs"]),
        pd.read_parquet(out / "scores.parquet"),
        device="test",
        seconds=summary["seconds"],
    )
    assert again == summary
    v = pd.read_parquet(out / "scores.parquet").query("salt == 0 and converged and height == 1.2 and load == 5.0")[
        "l5s1"
    ]
    got = summary["maps"]["torque"]["l5s1"]["mean"]
    if len(v):
        np.testing.assert_allclose(got["p95"][1][1], np.percentile(v, 95), rtol=1e-4)


def test_a_killed_run_resumes_and_recomputes_only_missing_chunks(tiny_map, tmp_path):
    from codesign_jax.sensitivity.run import SensitivityError, run_sensitivity

    cfg, out, summary = tiny_map
    folder = tmp_path / "resumed"
    shutil.copytree(out, folder)
    (folder / "chunks" / "torque_00001.json").unlink()  # killed before chunk 1's sidecar was written
    (folder / "scores.parquet").unlink()
    again = run_sensitivity(cfg, folder, progress=False, device="test")
    assert again["seconds"]["torque"]["chunks_computed"] == 1
    assert again["maps"] == summary["maps"]
    pd.testing.assert_frame_equal(pd.read_parquet(folder / "scores.parquet"), pd.read_parquet(out / "scores.parquet"))
    other = parse_sensitivity(_data(seeds=3))
    with pytest.raises(SensitivityError, match="another configuration"):
        run_sensitivity(other, folder, progress=False)


def test_a_committed_map_without_its_chunks_is_complete_without_solving(tiny_map, tmp_path, monkeypatch):
    """Chunks are not committed: the merged scores.parquet seeds them, so the command rewrites the same files."""
    import codesign_jax.problem as problem_layer
    from codesign_jax.sensitivity.run import run_sensitivity

    cfg, out, summary = tiny_map
    folder = tmp_path / "committed"
    shutil.copytree(out, folder, ignore=shutil.ignore_patterns("chunks", "warm_*"))

    def no_solve(*args, **kwargs):
        raise AssertionError("solved although scores.parquet holds every row")

    monkeypatch.setattr(problem_layer, "score", no_solve)
    again = run_sensitivity(cfg, folder, progress=False, device="test")
    assert again == summary  # the timings of the run that computed the rows are kept
    assert (folder / "scores.parquet").read_bytes() == (out / "scores.parquet").read_bytes()


def test_heatmap_drawn_from_a_summary(tiny_map, tmp_path):
    from codesign_jax.sensitivity.report import write_heatmaps

    _, _, summary = tiny_map
    (path,) = write_heatmaps(summary, tmp_path)
    assert path.name == "heatmap_torque.png" and path.stat().st_size > 5000


# ---- the committed maps -----------------------------------------------------------------
COMMITTED = sorted((ROOT / "results/sensitivity").glob("*/summary.json"))


@pytest.mark.parametrize("path", COMMITTED, ids=lambda p: p.parent.name)
def test_committed_heatmaps_equal_their_rendering_from_json(path, tmp_path):
    from PIL import Image

    from codesign_jax.sensitivity.report import heatmap_name, write_heatmaps

    summary = json.loads(path.read_text())
    write_heatmaps(summary, tmp_path)
    for e in summary["efforts"]:
        committed = np.asarray(Image.open(path.parent / heatmap_name(e)).convert("RGB"), float)
        drawn = np.asarray(Image.open(tmp_path / heatmap_name(e)).convert("RGB"), float)
        assert committed.shape == drawn.shape, e
        assert np.mean(np.abs(committed - drawn)) < 0.5, f"{path.parent.name}/{heatmap_name(e)} differs from its JSON"


@pytest.mark.parametrize("path", COMMITTED, ids=lambda p: p.parent.name)
def test_committed_summary_is_the_statistics_of_its_parquet(path):
    from codesign_jax.sensitivity.stats import cell_stats

    summary = json.loads(path.read_text())
    table = pd.read_parquet(path.parent / "scores.parquet")
    hs, humans, loads = summary["heights"], summary["humans"], summary["load_masses"]
    shape = (len(summary["designs"]), summary["seeds"], len(hs), len(humans), len(loads))
    for e in summary["efforts"]:
        v = value_array(table, e, "l5s1", shape, (hs, humans, loads))
        got = cell_stats(v.mean(axis=3), summary["noise_designs"])
        # the mean's noise floor: the mean of the humans' floors
        floors = [cell_stats(v[:, :, :, i], summary["noise_designs"])["noise"] for i in range(len(humans))]
        got = with_noise(got, np.mean(floors, axis=0))
        for stat in ("spread", "noise", "ratio"):
            want = np.asarray(summary["maps"][e]["l5s1"]["mean"][stat], float)
            np.testing.assert_allclose(got[stat], want, rtol=1e-4, equal_nan=True, err_msg=f"{e} {stat}")
