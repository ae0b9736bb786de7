"""Viewer: results folder reading, scene nodes against kinematics, GUI selection, exports, safety, a real browser."""

from __future__ import annotations

import json
import os
import shutil
import tempfile
import time
import urllib.request
from pathlib import Path

import jax
import numpy as np
import pandas as pd
import pytest

from codesign_jax.config import parse_config
from codesign_jax.dynamics import gravity_vector
from codesign_jax.kinematics import forward_kinematics, frame_jacobians
from codesign_jax.robots import stickbot_design_space
from codesign_jax.viewer import Results, ResultsError, ViewerApp, feet_statics, is_loopback, safe_path
from codesign_jax.viewer.postures import (
    HUMAN,
    ROBOT,
    NeutralPostures,
    humans_from_config,
    torque_vector,
)
from codesign_jax.viewer.results import front_ranks
from codesign_jax.viewer.scene import colormap, convex_hull, link_torques
from codesign_jax.viewer.solved import default_provider

# Jitted core functions (the viewer computes the same quantities through its own combined jitted function).
fk = jax.jit(forward_kinematics)
gravity = jax.jit(gravity_vector)
sole_jacobians = jax.jit(
    lambda model, q, soles: frame_jacobians(model, forward_kinematics(model, q), soles), static_argnums=2
)

OBJECTIVES = ["l5s1_worst", "robot_tau_norm", "com_height"]


def sweep_config(**task) -> dict:
    """A lifting sweep's configuration as its metadata.json holds it (``to_dict``)."""
    config = {
        "run": {"name": "tiny"},
        "sampler": {"kind": "uniform", "n": 5},
        "task": {"kind": "lifting", "heights": [0.8, 1.2], "objectives": OBJECTIVES, "maximize": ["com_height"]} | task,
        "humans": {"subjects": [4, 1]},
    }
    return parse_config(config).to_dict()


def write_results(root: Path, designs: np.ndarray, metrics: dict[str, np.ndarray], names, **task) -> Path:
    root.mkdir(parents=True, exist_ok=True)
    table = {n: designs[:, i] for i, n in enumerate(names)} | metrics
    pd.DataFrame(table).to_parquet(root / "candidates.parquet")
    (root / "metadata.json").write_text(json.dumps({"config": sweep_config(**task)}))
    return root


@pytest.fixture(scope="module")
def space():
    return stickbot_design_space()


@pytest.fixture(scope="module")
def results_dir(tmp_path_factory, space):
    root = tmp_path_factory.mktemp("results") / "tiny"
    rng = np.random.default_rng(3)
    designs = rng.uniform(0.7, 1.4, (5, len(space.names)))
    designs[0] = space.default
    metrics = {
        "l5s1_worst": np.array([30.0, 20.0, 25.0, 40.0, 10.0]),
        "robot_tau_norm": np.array([100.0, 120.0, 90.0, 80.0, 200.0]),
        "com_height": np.array([0.6, 0.7, 0.5, 0.55, 0.65]),
    }
    write_results(root, designs, metrics, space.names)
    # A walking rollout of candidate 2: the robot slides 0.2 m forward over 11 frames.
    nq = space.model.topology.nq
    q = np.zeros((11, nq))
    q[:, 3] = 1.0
    q[:, 0] = np.linspace(0.0, 0.2, 11)
    q[:, 2] = 0.6
    (root / "walking").mkdir()
    np.savez(root / "walking" / "candidate_2.npz", q=q, dt=0.01, candidate=2)
    np.savez(root / "walking" / "broken.npz", q=np.zeros((3, 5)))
    outside = tmp_path_factory.mktemp("outside") / "secret.npz"
    np.savez(outside, q=q)
    os.symlink(outside, root / "walking" / "escape.npz")
    return root


@pytest.fixture(scope="module")
def app(results_dir, space):
    # Neutral postures keep the tests fast (the lifting solver compiles for minutes on a CPU).
    config = parse_config(json.loads((results_dir / "metadata.json").read_text())["config"])
    app = ViewerApp(results_dir, port=0, provider=NeutralPostures(space, humans_from_config(config)[1]))
    app.start(verbose=False)
    yield app
    app.stop()


def node(app, name):
    return app.server.scene._handle_from_node_name[name]


# ---- server and scene ------------------------------------------------------------------------
def test_serves_page_on_loopback(app):
    assert app.server.get_host() == "127.0.0.1"
    assert app.url.startswith("http://127.0.0.1:")
    with urllib.request.urlopen(app.url, timeout=30) as r:
        assert r.status == 200 and b"<html" in r.read().lower()


def test_scene_holds_candidate_robot_human_box(app, space):
    app.select(1)
    names = set(app.server.scene._handle_from_node_name)
    robot = jax.jit(space.apply_model)(app.results.designs[1])
    topo = robot.topology
    for i, link in enumerate(topo.link_names):
        assert f"/robot/links/{link}" in names and f"/ghost/links/{link}" in names
        assert (f"/robot/links/{link}/visual" in names) == (topo.visual_shapes[i] != "none")
    for extra in (
        "/human/links/Pelvis/visual",
        "/box/links/box/visual",
        "/markers/robot/com",
        "/markers/robot/support_polygon",
        "/markers/human/foot_wrenches",
    ):
        assert extra in names
    # Link poses are the candidate's forward kinematics at the provider's q.
    kin = fk(robot, app.postures["robot"])
    for link in ("r_hand", "l_sole", "chest", "r_lower_leg"):
        i = topo.link_index(link)
        np.testing.assert_allclose(node(app, f"/robot/links/{link}").position, np.asarray(kin.p[i]), atol=1e-9)
        R = np.asarray(kin.R[i])
        w, x, y, z = node(app, f"/robot/links/{link}").wxyz
        R_node = np.array(
            [
                [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
                [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
                [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
            ]
        )
        np.testing.assert_allclose(R_node, R, atol=1e-9)
    # Feet on the ground, box centre at the load height, robot on the robot-handle side.
    for sole in ROBOT.soles:
        assert abs(node(app, f"/robot/links/{sole}").position[2]) < 1e-9
    np.testing.assert_allclose(node(app, "/box/links/box").position, [0.0, 0.0, app.height], atol=1e-12)
    assert node(app, "/robot/links/root_link").position[0] > 0.25 > -0.25 > node(app, "/human/links/Pelvis").position[0]
    # Real sizes: the chest box's principal length is the nominal one times the chest multiplier.
    chest = space.names.index("chest")
    nominal = np.asarray(space.model.params.visual_size[space.model.topology.link_index("chest")])
    assert node(app, "/robot/links/chest/visual").dimensions[2] == pytest.approx(
        nominal[2] * app.results.designs[1][chest], rel=1e-12
    )


def test_selecting_another_candidate_changes_the_scene(app):
    app.select(0)
    count = len(app.server.scene._handle_from_node_name)
    before = {n: np.array(node(app, n).position) for n in ("/robot/links/r_hand", "/robot/links/head")}
    dims = node(app, "/robot/links/chest/visual").dimensions
    label = next(lab for lab, row in app.gui.labels.items() if row == 3)
    app.gui.picker.value = label  # as a browser user would
    assert app.row == 3
    assert node(app, "/robot/links/chest/visual").dimensions != dims
    assert any(np.linalg.norm(node(app, n).position - p) > 1e-3 for n, p in before.items())
    assert len(app.server.scene._handle_from_node_name) == count  # updated in place, not rebuilt
    # The ghost stays the original design with its soles on the ground.
    assert abs(node(app, "/ghost/links/l_sole").position[2]) < 1e-9


def test_height_and_human_selectors(app):
    app.gui.height.value = "1.20 m"
    assert node(app, "/box/links/box").position[2] == pytest.approx(1.2)
    pelvis = np.array(node(app, "/human/links/Pelvis").position)
    app.gui.human.value = app.humans[1].label  # subject 01 is shorter than subject 04
    assert node(app, "/human/links/Pelvis").position[2] < pelvis[2] - 0.02
    app.gui.human.value = app.humans[0].label
    app.gui.height.value = "0.80 m"


def test_torque_colours_and_feet_statics(app):
    post, models = app.postures, app.postures["models"]
    for spec in (ROBOT, HUMAN):
        model, q = models[spec.name], post[spec.name]
        tau, f = feet_statics(model, q, spec.soles)
        # Check of the statics: B tau + J^T f = g with g and J from the core functions directly.
        g = np.asarray(gravity(model, q))
        J = np.asarray(sole_jacobians(model, q, spec.soles)).reshape(-1, model.topology.nv)
        residual = np.concatenate([np.zeros(6), tau]) + J.T @ f.reshape(-1) - g
        assert np.abs(residual).max() < 1e-8 * np.abs(g).max()
        assert f[:, 2].sum() == pytest.approx(float(model.total_mass()) * 9.81, rel=1e-9)
        topo = model.topology
        expected = colormap(link_torques(topo, tau), app.vmax)
        for i, link in enumerate(topo.link_names):
            if topo.visual_shapes[i] != "none":
                assert tuple(node(app, f"/{spec.name}/links/{link}/visual").color) == tuple(int(c) for c in expected[i])
    assert app.vmax == pytest.approx(
        max(np.abs(feet_statics(models[s.name], post[s.name], s.soles)[0]).max() for s in (ROBOT, HUMAN))
    )
    assert "not solved" in app.gui.posture_note.content
    assert "N m" in app.gui.legend.content


def test_filters_and_pareto_ranking(app):
    res = app.results
    F = res.objective_matrix()
    ranks = front_ranks(F, len(F))
    for i in range(len(F)):  # rank 0 exactly when no row dominates it (brute force)
        dominated = any(np.all(F[j] <= F[i]) and np.any(F[j] < F[i]) for j in range(len(F)))
        assert (ranks[i] == 0) == (not dominated)
    app.gui.filters["l5s1_worst"].value = 26.0
    assert set(app.gui.labels.values()) == {1, 2, 4}
    app.gui.filters["l5s1_worst"].value = app.gui.filters["l5s1_worst"].max
    assert len(app.gui.labels) == 5


def test_large_table_ranks_top_n_quickly(tmp_path, space):
    n = 100_000
    rng = np.random.default_rng(0)
    metrics = {c: rng.uniform(0, 1, n) for c in OBJECTIVES}
    root = write_results(tmp_path / "large", rng.uniform(0.8, 1.2, (n, len(space.names))), metrics, space.names)
    t = time.perf_counter()
    res = Results(root, space.names, space.default)
    rows, ranks = res.ranked(res.filter_rows({"l5s1_worst": 0.5}), 50)
    elapsed = time.perf_counter() - t
    assert len(rows) == 50 and np.all(np.diff(ranks) >= 0) and elapsed < 30
    F = res.objective_matrix()
    keep = res.table["l5s1_worst"].to_numpy() <= 0.5
    for r in rows[ranks == 0]:  # listed front members are not dominated by any filtered row
        assert not np.any(np.all(F[keep] <= F[r], axis=1) & np.any(F[keep] < F[r], axis=1))


def test_exports_write_into_results_folder(app, results_dir):
    import mujoco

    from codesign_jax.urdf import read_urdf

    app.select(2)
    app.gui.urdf.value = True  # a click
    path = results_dir / "exports" / "tiny_candidate_2.urdf"
    assert path.is_file() and "exports/tiny_candidate_2.urdf" in app.gui.export_note.content
    model = app.robot_model(app.results.designs[2])
    assert float(read_urdf(path).total_mass()) == pytest.approx(float(model.total_mass()), rel=1e-9)
    mj = mujoco.MjModel.from_xml_path(str(app.export("mjcf")))
    assert float(mj.body_mass.sum()) == pytest.approx(float(model.total_mass()), rel=1e-6)


def test_walking_playback(app, space):
    assert app.rollouts == ["broken.npz", "candidate_2.npz"]  # the symlink leading outside is not listed
    app.gui.walking.value = "broken.npz"
    assert "cannot play" in app.gui.walk_note.content
    app.gui.walking.value = "candidate_2.npz"
    app.gui.show_walk.value = True
    app.gui.frame.value = 10
    robot = jax.jit(space.apply_model)(app.results.designs[2])
    kin = fk(robot, app.rollout.q[10])
    i = robot.topology.link_index("head")
    np.testing.assert_allclose(node(app, "/walking/links/head").position, np.asarray(kin.p[i]), atol=1e-9)
    assert not app.nodes["robot"].visible
    app.gui.show_walk.value = False
    assert app.nodes["robot"].visible and not app.nodes["walking"].visible


# ---- bad input and security ------------------------------------------------------------------
def test_bad_results_paths_raise(tmp_path, results_dir, space):
    with pytest.raises(ResultsError, match="does not exist"):
        ViewerApp(tmp_path / "nope")
    (tmp_path / "file.txt").write_text("x")
    with pytest.raises(ResultsError, match="not a folder"):
        ViewerApp(tmp_path / "file.txt")
    (tmp_path / "empty").mkdir()
    with pytest.raises(ResultsError, match="missing candidates.parquet, metadata.json"):
        ViewerApp(tmp_path / "empty")
    bad = tmp_path / "bad"
    shutil.copytree(results_dir, bad, symlinks=True)
    (bad / "candidates.parquet").write_bytes(b"not parquet")
    with pytest.raises(ResultsError, match="cannot read the candidates table"):
        Results(bad, space.names, space.default)
    (bad / "metadata.json").write_text(json.dumps({"config": {"run": {"name": "x"}}}))
    with pytest.raises(ResultsError, match="the sweep configuration does not read: .*sampler"):
        Results(bad, space.names, space.default)
    (bad / "metadata.json").write_text(json.dumps({"run": {"name": "x"}}))
    with pytest.raises(ResultsError, match="no sweep configuration under 'config'"):
        Results(bad, space.names, space.default)
    with pytest.raises(ResultsError, match="outside the results folder"):
        safe_path(results_dir, "..", "secret")
    with pytest.raises(ResultsError, match="outside the results folder"):
        safe_path(results_dir, "walking", "escape.npz")
    with pytest.raises(ResultsError, match="absolute"):
        safe_path(results_dir, "/etc/passwd")


def test_export_refuses_a_folder_linked_outside(tmp_path, results_dir):
    root = tmp_path / "linked"
    shutil.copytree(results_dir, root, symlinks=True, ignore=shutil.ignore_patterns("exports"))
    outside = tmp_path / "elsewhere"
    outside.mkdir()
    os.symlink(outside, root / "exports")
    viewer = ViewerApp(root, port=0)
    with pytest.raises(ResultsError, match="outside the results folder"):
        viewer.export("urdf")
    assert list(outside.iterdir()) == []


def test_public_host_warns_and_loopback_is_default(results_dir, monkeypatch):
    import viser

    assert is_loopback("127.0.0.1") and is_loopback("::1") and is_loopback("localhost")
    assert not is_loopback("0.0.0.0") and not is_loopback("192.168.1.2")
    assert ViewerApp(results_dir).host == "127.0.0.1"

    def refuse(*args, **kwargs):
        raise RuntimeError("not binding in tests")

    monkeypatch.setattr(viser, "ViserServer", refuse)
    with pytest.warns(UserWarning, match="binds 0.0.0.0"), pytest.raises(RuntimeError):
        ViewerApp(results_dir, host="0.0.0.0").start()
    with pytest.raises(Exception, match="port"):
        ViewerApp(results_dir, port=70000)


def test_cli_reports_bad_results_path(tmp_path, capsys):
    from codesign_jax.cli import main

    assert main(["view", str(tmp_path / "missing")]) == 2
    assert "does not exist" in capsys.readouterr().err


def test_helpers():
    hull = convex_hull(np.array([[0, 0], [1, 0], [1, 1], [0, 1], [0.5, 0.5], [1, 0.5]]))
    assert sorted(map(tuple, hull)) == [(0, 0), (0, 1), (1, 0), (1, 1)]
    from codesign_jax.robots import stickbot

    robot = stickbot()
    tau = torque_vector(robot, {"r_knee": -3.0, "unknown": 1.0})
    assert tau[robot.topology.dof_index("r_knee")] == -3.0 and np.isnan(tau[0])
    assert link_torques(robot.topology, tau)[robot.topology.link_index("r_lower_leg")] == 3.0
    assert torque_vector(robot, np.zeros(3)) is None


def test_background_provider_answers_at_once_and_redraws_when_solved(space):
    import threading

    from codesign_jax.viewer.solved import Background, SolvedPostures

    gate, redraws = threading.Event(), []

    def slow(design, height, human):
        gate.wait(30)
        if height > 1.0:
            raise RuntimeError("no posture")
        return {"robot": np.zeros(3), "label": "solved here", "solved": True}

    def fast(design, height, human):
        return {"robot": np.ones(3), "label": "neutral", "solved": False}

    bg = Background(slow, fast)
    bg.on_ready = lambda: redraws.append(1)
    first = bg(space.default, 0.8, 0)
    assert first["label"] == "solving in the background; meanwhile neutral" and not first["solved"]
    gate.set()
    bg.wait(30)
    assert redraws == [1] and bg(space.default, 0.8, 0)["label"] == "solved here"
    bg(space.default, 1.5, 0)
    bg.wait(30)
    assert "posture solver failed (RuntimeError: no posture)" in bg(space.default, 1.5, 0)["label"]
    bg.close()
    provider, name = default_provider(*humans_from_config(parse_config(sweep_config())))
    assert isinstance(provider, Background) and isinstance(provider.provider, SolvedPostures)
    provider.close()


# ---- a real browser ------------------------------------------------------------------------------
@pytest.mark.browser
def test_browser_renders_scene(app, tmp_path):
    chromium, driver = (
        shutil.which("chromium") or "/usr/bin/chromium",
        shutil.which("chromedriver") or "/usr/bin/chromedriver",
    )
    if not (os.path.exists(chromium) and os.path.exists(driver)):
        pytest.skip("headless Chromium not installed (apt-get install chromium chromium-driver)")
    from PIL import Image
    from selenium import webdriver
    from selenium.webdriver.chrome.service import Service
    from selenium.webdriver.common.by import By

    app.select(1)
    opts = webdriver.ChromeOptions()
    opts.binary_location = chromium
    flags = [
        "--headless",
        "--no-sandbox",
        "--disable-gpu",
        "--disable-quic",
        "--no-first-run",
        "--disable-background-networking",
        "--disable-component-update",
        "--disable-sync",
        "--enable-unsafe-swiftshader",
        "--use-angle=swiftshader",
        "--window-size=1200,800",
    ]
    for flag in flags + [f"--user-data-dir={tempfile.mkdtemp(dir=tmp_path)}"]:
        opts.add_argument(flag)
    browser = webdriver.Chrome(service=Service(driver), options=opts)
    try:
        browser.get(app.url)
        deadline = time.time() + 60
        while not browser.find_elements(By.TAG_NAME, "canvas") and time.time() < deadline:
            time.sleep(0.5)
        assert browser.find_elements(By.TAG_NAME, "canvas"), "no canvas after 60 s"
        deadline = time.time() + 60
        while not app.server.get_clients() and time.time() < deadline:
            time.sleep(0.5)
        assert app.server.get_clients(), "the page did not connect to the server"
        time.sleep(6)  # scene messages arrive and render (software WebGL)
        shot = tmp_path / "viewer.png"
        browser.save_screenshot(str(shot))
    finally:
        browser.quit()
    pixels = np.asarray(Image.open(shot).convert("RGB"), dtype=float)
    if os.environ.get("CODESIGN_VIEWER_SCREENSHOT"):
        shutil.copy(shot, os.environ["CODESIGN_VIEWER_SCREENSHOT"])
    # The scene area: left of the GUI panel, below the notification corner.
    scene = pixels[int(pixels.shape[0] * 0.25) :, : int(pixels.shape[1] * 0.7)]
    assert scene.std() > 10, f"the scene area is blank (pixel std {scene.std():.1f})"
    # Torque-coloured robot and skin-coloured human are saturated; background, grid and ghost are grey.
    saturated = (scene.max(axis=2) - scene.min(axis=2)) > 40
    assert saturated.mean() > 0.005, f"no coloured shapes rendered ({saturated.mean():.4f} of the pixels)"


def test_solved_provider_gets_the_sweeps_effort_model(tmp_path, space):
    """The viewer's posture solver uses the sweep's ``task.effort`` (torque when not named)."""
    from codesign_jax.viewer.results import Results

    root = write_results(tmp_path / "e", np.ones((1, len(space.names))), {"l5s1_worst": np.ones(1)}, space.names)
    assert Results(root, space.names, space.default).config.task.effort == "torque"
    root = write_results(
        tmp_path / "s", np.ones((1, len(space.names))), {"l5s1_worst": np.ones(1)}, space.names, effort="strength"
    )
    results = Results(root, space.names, space.default)
    assert results.config.task.effort == "strength"
    provider, _ = default_provider(*humans_from_config(results.config))
    assert provider.provider.effort == "strength"
    problem, _ = provider.provider.problem(0.8)  # builds the task only; no solve
    assert problem.task.posture.effort.kind == "strength"
