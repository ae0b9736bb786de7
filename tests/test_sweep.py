"""Sweep engine: samplers, the screen evaluator against pinocchio/cvxpy, sharding, chunking, refusing, results."""

from __future__ import annotations

import json
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
import pandas as pd
import pytest

from codesign_jax.config import load_config, loads_config
from codesign_jax.errors import ConfigError
from codesign_jax.sweep import Evaluator, Sampler, load_results, make_evaluator, registered_kinds, run_sweep
from codesign_jax.sweep.engine import process_chunk_range
from codesign_jax.sweep.results import ResultsError, validate_results
from codesign_jax.sweep.store import Chunk, chunk_is_valid

SWEEPS = Path(__file__).resolve().parents[1] / "sweeps"
CHUNK = 16  # every screen run in this file uses one batch size, so each device set compiles once


def _config(tmp_path, **run):
    cfg = load_config(SWEEPS / "screen_small.toml")
    return cfg.replace_run(output=str(tmp_path), **run)


@pytest.fixture(scope="module")
def screen_run(tmp_path_factory):
    """The shipped screen config, first 64 candidates, sharded over the 4 forced host devices."""
    out = tmp_path_factory.mktemp("screen")
    cfg = _config(out)
    summary = run_sweep(cfg, max_candidates=64, chunk_size=CHUNK, progress=False)
    return cfg, summary


# ---- samplers ------------------------------------------------------------------------
@pytest.mark.parametrize("kind", ["uniform", "sobol", "latin", "grid"])
def test_samplers_are_deterministic_per_index(kind):
    extra = "points = { thigh = 3, shin = 4, chest = 5 }" if kind == "grid" else "n = 5000"
    cfg = loads_config(
        f'[run]\nname = "s"\n[design]\nparameters = ["thigh", "shin", "chest"]\n[design.bounds]\nshin = [0.8, 1.2]\n'
        f'[design.fixed]\nforearm = 1.3\n[sampler]\nkind = "{kind}"\nseed = 7\n{extra}\n'
    )
    s = Sampler(cfg.design, cfg.sampler)
    n = cfg.sampler.n
    full = s.designs(np.arange(n))
    again = Sampler(cfg.design, cfg.sampler)
    idx = np.random.default_rng(0).permutation(n)[: n // 3]
    np.testing.assert_array_equal(again.designs(idx), full[idx])  # any subset, any order, a fresh sampler
    np.testing.assert_array_equal(
        np.concatenate([s.designs(np.arange(a, min(a + 999, n))) for a in range(0, n, 999)]), full
    )
    names = cfg.design.names
    assert np.all(full[:, names.index("forearm")] == 1.3) and np.all(full[:, names.index("upper_arm")] == 1.0)
    shin = full[:, names.index("shin")]
    assert shin.min() >= 0.8 and shin.max() <= 1.2
    if kind == "grid":
        assert len(np.unique(full[:, names.index("chest")])) == 5 and len(np.unique(shin)) == 4
        assert np.unique(full[:, [names.index(p) for p in ("thigh", "shin", "chest")]], axis=0).shape[0] == 60
    if kind == "latin":
        u = s.unit(np.arange(n))
        for j in range(3):  # one point per stratum in every dimension
            np.testing.assert_array_equal(np.sort(np.floor(u[:, j] * n)), np.arange(n))
    if kind == "sobol":
        from scipy.stats import qmc

        np.testing.assert_allclose(s.unit(np.arange(64)), qmc.Sobol(3, scramble=True, seed=7).random(64))


def test_sampler_seed_changes_random_samples():
    base = '[run]\nname = "s"\n[sampler]\nkind = "uniform"\nn = 10\nseed = {}\n'
    a, b = (loads_config(base.format(s)) for s in (1, 2))
    assert not np.allclose(
        Sampler(a.design, a.sampler).designs(np.arange(10)), Sampler(b.design, b.sampler).designs(np.arange(10))
    )


def test_process_chunk_ranges_partition():
    for n, p in [(10, 3), (7, 7), (3, 5), (1000, 8)]:
        ranges = [process_chunk_range(n, i, p) for i in range(p)]
        assert [k for r in ranges for k in r] == list(range(n))
        assert max(len(r) for r in ranges) - min(len(r) for r in ranges) <= 1


# ---- the screen evaluator against independent references ----------------------------
def test_screen_evaluator_against_pinocchio_and_cvxpy(screen_run):
    import cvxpy as cp
    import pinocchio as pin

    from codesign_jax.sweep.evaluators import design_space
    from codesign_jax.urdf import write_urdf

    cfg, summary = screen_run
    df = load_results(summary.path)
    space = design_space(cfg.design, "float64")
    for cid in (0, 37):
        row = df.loc[df.candidate == cid].iloc[0]
        pi = row[list(space.names)].to_numpy(float)
        model = pin.buildModelFromXML(write_urdf(space.apply_model(pi)), pin.JointModelFreeFlyer())
        data = model.createData()
        q = pin.neutral(model)
        pin.forwardKinematics(model, data, q)
        pin.updateFramePlacements(model, data)
        com = pin.centerOfMass(model, data, q)
        z_sole = data.oMf[model.getFrameId("l_sole")].translation[2]
        assert row.robot_mass == pytest.approx(sum(i.mass for i in model.inertias), rel=1e-12)
        assert row.z_com0 == pytest.approx(com[2] - z_sole, abs=1e-12)
        shoulder = data.oMf[model.getFrameId("l_shoulder_1")].translation
        hand = data.oMf[model.getFrameId("l_hand_frame")].translation
        assert row.arm_reach == pytest.approx(np.linalg.norm(hand - shoulder), abs=1e-12)
        # Standing torques: min ||tau|| s.t. B tau + J^T f = g with both soles fixed (pinocchio's g and J).
        g = pin.computeGeneralizedGravity(model, data, q)
        pin.computeJointJacobians(model, data, q)
        J = np.vstack(
            [
                pin.getFrameJacobian(model, data, model.getFrameId(f), pin.LOCAL_WORLD_ALIGNED)
                for f in ("l_sole", "r_sole")
            ]
        )
        # pinocchio keeps locked joints out of the URDF's movable set only if fixed; compare on its actuated rows.
        tau, f = cp.Variable(model.nv - 6), cp.Variable(12)
        B = np.vstack([np.zeros((6, model.nv - 6)), np.eye(model.nv - 6)])
        cp.Problem(cp.Minimize(cp.sum_squares(tau)), [B @ tau + J.T @ f == g]).solve()
        assert row.gravity_torque_norm == pytest.approx(np.linalg.norm(tau.value), rel=1e-5)
        assert row.gravity_torque_max == pytest.approx(np.abs(tau.value).max(), rel=1e-4)


def test_screen_robot_height_by_surface_points(screen_run):
    import pinocchio as pin

    from codesign_jax.sweep.evaluators import design_space
    from codesign_jax.urdf import write_urdf

    cfg, summary = screen_run
    row = load_results(summary.path).iloc[5]
    space = design_space(cfg.design, "float64")
    model = space.apply_model(row[list(space.names)].to_numpy(float))
    pm = pin.buildModelFromXML(write_urdf(model), pin.JointModelFreeFlyer())
    data = pm.createData()
    pin.framesForwardKinematics(pm, data, pin.neutral(pm))
    prm, topo = jax.tree_util.tree_map(np.asarray, model.params), model.topology
    t = np.linspace(0, 2 * np.pi, 721)
    top = -np.inf
    for i, shape in enumerate(topo.visual_shapes):
        size = prm.visual_size[i]
        if shape == "box":
            local = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)]) * size / 2
        elif shape == "cylinder":
            rim = np.stack([size[0] * np.cos(t), size[0] * np.sin(t), np.zeros_like(t)], 1)
            local = np.concatenate([rim + [0, 0, size[1] / 2], rim - [0, 0, size[1] / 2]])
        elif shape == "sphere":
            local = np.zeros((1, 3))
        else:
            continue
        link = data.oMf[pm.getFrameId(topo.link_names[i])]
        world = link.translation + (link.rotation @ (prm.visual_pos[i] + local @ prm.visual_rot[i].T).T).T
        top = max(top, world[:, 2].max() + (size[0] if shape == "sphere" else 0.0))  # a sphere's top: centre + r
    z_sole = data.oMf[pm.getFrameId("l_sole")].translation[2]
    assert row.robot_height == pytest.approx(top - z_sole, abs=1e-5)
    assert row.robot_height >= top - z_sole - 1e-12  # the closed form is the supremum of the sampled points


# ---- engine --------------------------------------------------------------------------
def test_sharded_equals_unsharded(screen_run, tmp_path):
    cfg, summary = screen_run
    assert len(jax.devices()) == 4
    one = run_sweep(_config(tmp_path), max_candidates=64, chunk_size=CHUNK, devices=jax.devices()[:1], progress=False)
    a, b = load_results(summary.path), load_results(one.path)
    assert list(a.columns) == list(b.columns) and len(a) == 64
    pd.testing.assert_frame_equal(
        a[["candidate", *cfg.design.names]], b[["candidate", *cfg.design.names]], check_exact=True
    )
    pd.testing.assert_frame_equal(a, b, check_exact=False, rtol=1e-12, atol=1e-12)
    assert np.all(np.isfinite(a.drop(columns="candidate").to_numpy()))


def test_evaluator_that_must_not_shard_cpu_devices_runs_on_one(screen_run, tmp_path):
    """An evaluator with shard_cpu_devices=False runs on the first of the forced CPU devices, with a warning."""
    import dataclasses

    cfg, summary = screen_run
    evaluator = dataclasses.replace(make_evaluator(cfg), shard_cpu_devices=False)
    with pytest.warns(UserWarning, match="one CPU device"):
        one = run_sweep(_config(tmp_path), max_candidates=16, chunk_size=CHUNK, evaluator=evaluator, progress=False)
    meta = json.loads((one.path / "metadata.json").read_text())
    assert len(meta["devices"]) == 1 and len(jax.devices()) == 4
    a, b = load_results(summary.path).iloc[:16].reset_index(drop=True), load_results(one.path)
    pd.testing.assert_frame_equal(a, b, check_exact=False, rtol=1e-12, atol=1e-12)


def _toy_evaluator(names):
    def fn(x):
        return {"s": jnp.sum(x, -1), "per": x[:, :2, None] * jnp.array([1.0, -1.0]), "big": jnp.max(x, -1) > 1.2}

    return Evaluator(names, ("s", "per", "big"), fn, labels={"per": (("a", "b"), ("plus", "minus"))}, dtype="float64")


def test_rows_do_not_depend_on_chunking_or_padding(tmp_path):
    cfg = _config(tmp_path)
    ev = _toy_evaluator(cfg.design.names)
    full = load_results(
        run_sweep(cfg.replace_run(name="full"), evaluator=ev, chunk_size=64, max_candidates=50, progress=False).path
    )
    odd = load_results(
        run_sweep(cfg.replace_run(name="odd"), evaluator=ev, chunk_size=7, max_candidates=50, progress=False).path
    )
    pd.testing.assert_frame_equal(full, odd, check_exact=True)
    assert list(full.columns) == [
        "candidate",
        *cfg.design.names,
        "s",
        "per__a__plus",
        "per__a__minus",
        "per__b__plus",
        "per__b__minus",
        "big",
    ]
    assert full["big"].dtype == bool
    np.testing.assert_allclose(full["s"], full[list(cfg.design.names)].sum(axis=1), rtol=1e-14)
    np.testing.assert_array_equal(full["per__b__minus"], -full[cfg.design.names[1]])
    # The rows of a sweep are its first rows of a longer one.
    longer = load_results(
        run_sweep(cfg.replace_run(name="odd"), evaluator=ev, chunk_size=7, max_candidates=60, progress=False).path
    )
    pd.testing.assert_frame_equal(longer.iloc[:50], full, check_exact=True)


def test_corrupt_chunk_is_recomputed(tmp_path):
    cfg = _config(tmp_path, name="corrupt")
    ev = _toy_evaluator(cfg.design.names)
    first = run_sweep(cfg, evaluator=ev, chunk_size=8, max_candidates=40, progress=False)
    ref = load_results(first.path)
    chunk = first.path / "chunks" / "chunk_000000016.parquet"
    chunk.write_bytes(chunk.read_bytes()[:100])  # truncated
    (first.path / "chunks" / "chunk_000000024.json").unlink()  # killed between data and sidecar
    (first.path / "candidates.parquet").unlink()  # ... before the merge (else its rows would be reused)
    assert not chunk_is_valid(first.path, Chunk(16, 8, "chunk_000000016"), frozenset({cfg.hash()}), cfg.rows_hash())
    again = run_sweep(cfg, evaluator=ev, chunk_size=8, max_candidates=40, progress=False)
    assert (again.computed_chunks, again.reused_chunks) == (2, 3)
    pd.testing.assert_frame_equal(load_results(again.path), ref, check_exact=True)


def test_refuses_a_different_config(tmp_path):
    cfg = _config(tmp_path, name="shared")
    ev = _toy_evaluator(cfg.design.names)
    run_sweep(cfg, evaluator=ev, chunk_size=8, max_candidates=16, progress=False)
    other = cfg.replace_run(seed=99)
    other = type(other)(**{**other.__dict__, "sampler": type(other.sampler)(**{**other.sampler.__dict__, "seed": 99})})
    with pytest.raises(ResultsError, match="different configuration"):
        run_sweep(other, evaluator=ev, chunk_size=8, max_candidates=16, progress=False)
    res = run_sweep(other, evaluator=ev, chunk_size=8, max_candidates=16, progress=False, overwrite=True)
    meta = json.loads((res.path / "metadata.json").read_text())
    assert meta["config_hash"] == other.hash() and meta["status"] == "complete"
    stranger = tmp_path / "stranger"
    stranger.mkdir()
    (stranger / "notes.txt").write_text("mine")
    with pytest.raises(ResultsError, match="not a results folder"):
        run_sweep(cfg.replace_run(name="stranger"), evaluator=ev, chunk_size=8, max_candidates=16, progress=False)
    assert (stranger / "notes.txt").exists()


def test_results_pandas_polars_and_metadata(screen_run, tmp_path):
    import polars as pl

    cfg, summary = screen_run
    a, b = load_results(summary.path), load_results(summary.path, backend="polars")
    assert isinstance(b, pl.DataFrame) and b.columns == list(a.columns)
    np.testing.assert_array_equal(b.to_pandas().to_numpy(), a.to_numpy())
    meta = validate_results(summary.path)
    for key in ("config", "config_hash", "versions", "git_commit", "devices", "timings", "columns"):
        assert key in meta
    assert meta["config_hash"] == cfg.hash() and len(meta["devices"]) == 4 and meta["n_candidates"] == 64
    assert meta["timings"]["candidates_per_s"] > 0
    with pytest.raises(ResultsError, match="no such results folder"):
        load_results(tmp_path / "nothing")
    (tmp_path / "half").mkdir()
    (tmp_path / "half" / "metadata.json").write_text(json.dumps({**meta, "status": "running"}))
    with pytest.raises(ResultsError, match="has not finished"):
        load_results(tmp_path / "half")


def test_unregistered_task_kind_says_so(monkeypatch):
    from codesign_jax.sweep import registry

    cfg = load_config(SWEEPS / "ergocub.toml")
    assert "lifting" in registered_kinds()  # the sweep registers its lifting adapter
    # Without it, the kind is unknown and the message says how to register one.
    monkeypatch.delitem(registry._REGISTRY, "lifting")
    with pytest.raises(ConfigError, match="no evaluator is registered for task kind 'lifting'"):
        make_evaluator(cfg)


def test_cli_pareto_and_export(screen_run, tmp_path, capsys):
    from codesign_jax.cli import main
    from codesign_jax.sweep.evaluators import design_space
    from codesign_jax.urdf import read_urdf

    cfg, summary = screen_run
    assert main(["pareto", str(summary.path), "--out", str(tmp_path / "p")]) == 0
    front = pd.read_parquet(tmp_path / "p" / "front.parquet")
    assert (tmp_path / "p" / "front.png").stat().st_size > 1000 and len(
        pd.read_csv(tmp_path / "p" / "front.csv")
    ) == len(front)
    assert "Pareto front" in capsys.readouterr().out
    cid = int(front.candidate.iloc[0])
    assert (
        main(
            [
                "export",
                str(summary.path),
                "--candidate",
                str(cid),
                "--format",
                "urdf",
                "--out",
                str(tmp_path / "c.urdf"),
            ]
        )
        == 0
    )
    df = load_results(summary.path)
    pi = df.loc[df.candidate == cid, list(cfg.design.names)].to_numpy(float)[0]
    expected = design_space(cfg.design, "float64").apply_model(pi)
    back = read_urdf(tmp_path / "c.urdf")
    assert float(back.total_mass()) == pytest.approx(float(expected.total_mass()), rel=1e-12)
    assert main(["export", str(summary.path), "--candidate", "99999", "--out", str(tmp_path / "x.urdf")]) == 2
    assert "no candidate 99999" in capsys.readouterr().err
    import mujoco  # a dependency: the MJCF export must run

    assert (
        main(
            ["export", str(summary.path), "--candidate", str(cid), "--format", "mjcf", "--out", str(tmp_path / "c.xml")]
        )
        == 0
    )
    mj = mujoco.MjModel.from_xml_path(str(tmp_path / "c.xml"))
    assert mj.nbody > 10


def test_batch_halves_until_it_fits_memory(tmp_path, monkeypatch):
    from codesign_jax.sweep import engine

    cfg = _config(tmp_path, name="oom")
    ev = _toy_evaluator(cfg.design.names)
    ref = load_results(
        run_sweep(cfg.replace_run(name="oom_ref"), evaluator=ev, chunk_size=32, max_candidates=40, progress=False).path
    )
    real = engine._Runner._compile

    def small_device(self, size):
        if size > 8:  # what XLA raises when a program does not fit the device
            raise RuntimeError(f"RESOURCE_EXHAUSTED: Out of memory while trying to allocate the batch of {size}")
        return real(self, size)

    monkeypatch.setattr(engine._Runner, "_compile", small_device)
    for key in [k for k, (e, _) in engine._RUNNERS.items() if e is ev]:
        del engine._RUNNERS[key]  # forget the runner compiled above, so this run compiles again
    res = run_sweep(cfg, evaluator=ev, chunk_size=32, max_candidates=40, progress=False)
    assert json.loads((res.path / "metadata.json").read_text())["batch"] == 8
    pd.testing.assert_frame_equal(load_results(res.path), ref, check_exact=True)


def test_host_batch_shrinks_to_the_available_memory(tmp_path, monkeypatch):
    """On the CPU the batch is sized from the compiled program's memory figures (no OOM error to catch)."""
    from codesign_jax.sweep import engine

    cfg = _config(tmp_path, name="host_mem")
    ev = _toy_evaluator(cfg.design.names)
    ref = load_results(
        run_sweep(cfg.replace_run(name="host_ref"), evaluator=ev, chunk_size=32, max_candidates=40, progress=False).path
    )
    sizes = []
    real = engine._Runner._compile

    def recording(self, size):
        sizes.append(size)
        return real(self, size)

    monkeypatch.setattr(engine._Runner, "_compile", recording)
    monkeypatch.setattr(engine, "_available_host_memory", lambda: 1)  # nothing fits: the smallest batch
    for key in [k for k, (e, _) in engine._RUNNERS.items() if e is ev]:
        del engine._RUNNERS[key]
    res = run_sweep(cfg, evaluator=ev, chunk_size=32, max_candidates=40, progress=False)
    nd = len(jax.local_devices())
    assert sizes == [32, nd]  # one recompile at the scaled size, not a halving cascade
    assert json.loads((res.path / "metadata.json").read_text())["batch"] == nd
    pd.testing.assert_frame_equal(load_results(res.path), ref, check_exact=True)


def test_accelerator_batch_fits_its_free_memory():
    """On an accelerator the batch shrinks to the free memory the compiled program's figures ask for."""
    from types import SimpleNamespace

    from codesign_jax.sweep import engine

    def compiled(need):
        stats = SimpleNamespace(temp_size_in_bytes=need, argument_size_in_bytes=0, output_size_in_bytes=0)
        return SimpleNamespace(memory_analysis=lambda: stats)

    gpu = SimpleNamespace(platform="gpu", memory_stats=lambda: {"bytes_limit": 1000, "bytes_in_use": 200})
    share = engine.DEVICE_MEMORY_SHARE
    assert engine._batch_that_fits(compiled(int(800 * share)), 2048, [gpu]) == 2048  # fits as it is
    fit = engine._batch_that_fits(compiled(4 * 800), 2048, [gpu, gpu])  # four times too large
    assert fit == int(2048 * share / 4) // 2 * 2 and fit % 2 == 0
    nostats = SimpleNamespace(platform="gpu", memory_stats=lambda: None)
    assert engine._batch_that_fits(compiled(10**12), 2048, [nostats]) == 2048  # unknown: unchanged
