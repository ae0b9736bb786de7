"""The ergonomics profile's setup options, the paper preset and the generated comparison table."""

from __future__ import annotations

import json

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from conftest import REFERENCE

from codesign_jax.config import loads_config
from codesign_jax.errors import CodesignError, ConfigError
from codesign_jax.robots.human import generate_human
from codesign_jax.statics import evaluate
from codesign_jax.tasks.ergonomics import human_only_task, setup_problem
from codesign_jax.tasks.ergonomics_report import (
    NOISE_FLOOR_NM,
    measured_floor,
    normalized_profile,
    profile_shape,
    write_comparison,
)
from codesign_jax.tasks.ergonomics_setup import (
    PAPER_TOE_HEIGHT,
    STANDARD_GRAVITY,
    paper_joint_limits,
    paper_setup,
    paper_start,
    setup_from,
    with_hand_loads,
)
from codesign_jax.tasks.lifting import PostureData


@pytest.fixture(scope="module")
def human():
    return generate_human(1.82, 72.7)


def test_default_setup_is_todays_task(human):
    """The default setup builds the same problem as before the options: same bounds, same cost."""
    task, bar, humans, start = setup_problem(human, setup_from("default"), 5.0)
    old, old_bar = human_only_task(human, 5.0)
    assert start is None and humans is human and task.effort is None and task.gravity is None
    np.testing.assert_array_equal(task.lower, old.lower)
    np.testing.assert_array_equal(task.upper, old.upper)
    z = jnp.asarray(np.random.default_rng(0).normal(scale=0.1, size=task.size))
    a = task.cost_and_constraint(z, PostureData(None, human, bar, jnp.asarray(1.0)))
    b = old.cost_and_constraint(z, PostureData(None, human, old_bar, jnp.asarray(1.0)))
    np.testing.assert_array_equal(a[0], b[0])
    np.testing.assert_array_equal(a[1], b[1])


def test_precedence_and_bad_settings_are_named():
    s = setup_from("paper", effort="discomfort", gravity=None)
    assert (s.effort, s.load, s.hands, s.grasp, s.height_reference, s.search) == (
        "discomfort",
        "none",
        "height",
        "wrist",
        "origin",
        "local",
    )
    assert s.gravity == STANDARD_GRAVITY
    with pytest.raises(CodesignError, match="load 'bar' needs hands 'separation'"):
        setup_from("paper", load="bar")
    with pytest.raises(CodesignError, match="unknown ergonomics preset"):
        setup_from("papers")
    text = (
        '[run]\nname = "x"\n[design]\nparameters = []\n[sampler]\nkind = "grid"\n[humans]\nsubjects = [4]\n[task]\nkind = "ergonomics"\n'
        'heights = [1.0]\neffort = "strength"\n[ergonomics]\npreset = "paper"\ngravity = 9.81\n'
    )
    cfg = loads_config(text, "x.toml")
    assert cfg.ergonomics.preset == "paper" and dict(cfg.ergonomics.settings) == {"gravity": 9.81}
    assert cfg.task.effort == "strength" and cfg.to_dict()["task"]["effort"] == "strength"
    from codesign_jax.ergonomics_study import profile_setup

    how = profile_setup(cfg)  # the one effort key: [task] effort, then [ergonomics] keys, then flags
    assert (how.setup.effort, how.setup.gravity, how.setup.load, how.preset) == ("strength", 9.81, "none", "paper")
    assert profile_setup(cfg, overrides={"effort": "discomfort"}).setup.effort == "discomfort"
    with pytest.raises(
        ConfigError, match=r"ergonomics.effort: the human's effort model is \[task\] effort \(one key .*\) \(line 14\)"
    ):
        loads_config(
            text.replace('effort = "strength"\n', "").replace(
                'preset = "paper"', 'preset = "paper"\neffort = "strength"'
            ),
            "x.toml",
        )
    with pytest.raises(ConfigError, match="ergonomics.hands: must be one of height, separation"):
        loads_config(
            '[run]\nname = "x"\n[design]\nparameters = []\n[sampler]\nkind = "grid"\n[ergonomics]\nhands = "free"\n',
            "x.toml",
        )


def test_box_hanging_from_the_hands_is_a_vertical_force_at_each_grasp_frame(human):
    """m kg as point masses at the grasp frames: total mass +m, and the standing human's
    gravity torques equal those of the bare human plus J^T of m g / 2 down at each frame."""
    frames = ("LeftHand", "RightHand")
    loaded = with_hand_loads(human, frames, 10.0)
    np.testing.assert_allclose(float(jnp.sum(loaded.params.mass)), float(jnp.sum(human.params.mass)) + 10.0)
    from codesign_jax.dynamics import gravity_from_kinematics
    from codesign_jax.kinematics import forward_kinematics, frame_jacobians

    q = human.neutral().at[7:].set(jnp.asarray(np.random.default_rng(2).uniform(-0.3, 0.3, human.topology.num_dofs)))
    g0 = gravity_from_kinematics(human, forward_kinematics(human, q))
    g1 = gravity_from_kinematics(loaded, forward_kinematics(loaded, q))
    J = frame_jacobians(human, forward_kinematics(human, q), list(frames))
    force = jnp.asarray([0.0, 0.0, -5.0 * 9.81])
    expected = g0 - sum(J[k][:3].T @ force for k in range(2))
    np.testing.assert_allclose(g1, expected, rtol=1e-9, atol=1e-9)


@pytest.mark.skipif(not (REFERENCE / "paper_setup.json").is_file(), reason="reference folder not found")
def test_paper_setup_is_read_from_the_reference_folder(human):
    figures = paper_setup(REFERENCE)
    limits = paper_joint_limits(figures, human.topology.dof_names)
    assert len(limits) == 33
    assert limits["jLeftHip_roty"] != limits["jRightHip_roty"]  # asymmetric as published
    z = paper_start(figures, human)
    assert z[2] == 1.0 and np.isclose(z[6 + human.topology.dof_index("jLeftKnee_roty")], np.deg2rad(50))
    task, load, _, start = setup_problem(human, setup_from("paper"), 0.0, REFERENCE)
    assert load is None and task.hand_mode == "height" and task.hands["human"] == ("LeftHand", "RightHand")
    i = 6 + human.topology.dof_index("jRightHip_roty")
    assert (task.lower[i], task.upper[i]) == tuple(limits["jRightHip_roty"])
    # toes flat at -0.065 m and each wrist at height h: the constraint rows say so
    data = PostureData(None, human, None, jnp.asarray(1.0))
    _, c = jax.jit(task.residual_and_constraint)(jnp.asarray(start), data)
    kin_q = task.configurations(jnp.asarray(start), data.height)["human"]
    from codesign_jax.kinematics import forward_kinematics

    kin = forward_kinematics(human, kin_q)
    toe = kin.p[human.topology.link_index("LeftToe"), 2]
    wrist = kin.p[human.topology.link_index("RightHand"), 2]
    assert float(c[4]) == pytest.approx(float(toe) - PAPER_TOE_HEIGHT)
    assert float(c[-1]) == pytest.approx(float(wrist) - 1.0)
    # standard gravity scales every torque by 9.80665 / 9.81
    z = jnp.asarray(start)
    t_paper = evaluate(task.scene, task.models(data), task.configurations(z, data.height), gravity=None)
    t_std = task.statics(z, data)
    np.testing.assert_allclose(
        t_std.torques("human"), t_paper.torques("human") * STANDARD_GRAVITY / 9.81, rtol=1e-6, atol=1e-9
    )


def test_profile_shape_and_generated_table(tmp_path):
    """A profile built with known features is read back as such, and rendered in the table."""
    h = np.round(np.arange(0.4, 1.8001, 0.05), 4)
    mean = np.where(h < 0.8, 60 - 60 * (h - 0.4) / 0.4, 2.0) + np.where(h > 1.1, 20 * (h - 1.1), 0.0)
    mean[-1] -= 1.0
    l5 = np.stack([mean * 0.9, mean * 1.1])  # two subjects: mean as built, spread 10 %
    s = profile_shape(h, l5)
    assert s["max_at_m"] == 0.4 and 0.8 <= s["min_at_m"] <= 1.1 and s["rises"]
    assert s["above_peak_at_m"] == pytest.approx(1.75)
    assert s["plateau_spread_Nm"] == pytest.approx(0.2)
    half = l5.copy()
    half[0, 0] = np.nan  # one of two subjects at 0.4 m: still counted
    assert profile_shape(h, half)["max_at_m"] == 0.4
    few = np.vstack([l5, l5[:1]])
    few[:2, 0] = np.nan  # one of three: left out, the maximum moves to 0.45 m
    assert profile_shape(h, few)["max_at_m"] == pytest.approx(0.45)
    noise = np.full((2, h.size), 0.01)
    assert not profile_shape(h, noise + l5 * 0).get("rises")
    assert np.isnan(normalized_profile(noise)).all() and NOISE_FLOOR_NM > 0.01
    for preset, effort, arr in (("default", "torque", noise), ("default", "discomfort", l5)):
        d = tmp_path / preset / effort
        d.mkdir(parents=True)
        payload = dict(
            setup={"preset": preset, "effort": effort},
            heights_m=h.tolist(),
            l5s1_torque_Nm=arr.tolist(),
            seconds_solve=60.0,
        )
        (d / "profile.json").write_text(json.dumps(payload))
    text = write_comparison(tmp_path).read_text()
    rows = [r for r in text.splitlines() if r.startswith("| default")]
    assert rows[0].startswith("| default | torque") and "| no (" in rows[0]
    assert rows[1].startswith("| default | discomfort | 0.40") and "| yes (" in rows[1]
    assert all("| 0.5 (assumed) |" in r for r in rows)
    # a measured floor above the rise (peak 15.0 over the plateau's 2.0 N m) makes it noise
    spread = np.where(h >= 0.8, 13.5, 80.0)  # the largest spread below 0.8 m is not the features' floor
    payload = json.loads((tmp_path / "default" / "discomfort" / "profile.json").read_text())
    payload["seed_spread"] = {"seeds": [0, 1, 2], "l5s1_abs_mean_spread_Nm": [None] + spread[1:].tolist()}
    (tmp_path / "default" / "discomfort" / "profile.json").write_text(json.dumps(payload))
    assert measured_floor(payload) == 13.5 and measured_floor({"heights_m": [1.0]}) is None
    row = [r for r in write_comparison(tmp_path).read_text().splitlines() if r.startswith("| default | discomfort")][0]
    assert "| no (" in row and "| 13.5 (measured, 3 seed sets) |" in row and "2.00†" in row


def test_the_seed_spread_is_the_range_over_seed_sets_where_every_set_converged():
    from types import SimpleNamespace

    from codesign_jax.ergonomics_study import seed_spread

    heights, names = np.array([0.8, 1.0, 1.2]), ("s1", "s2")
    runs = [
        [[1.0, -2.0, 3.0], [0.5, 0.1, np.nan]],
        [[1.5, 2.0, 2.0], [0.5, -0.4, 9.0]],
        [[0.9, -2.5, 3.0], [0.75, 0.1, 9.0]],
    ]
    profiles = [SimpleNamespace(l5s1=np.array(r), converged=np.isfinite(np.array(r)), heights=heights, names=names)
                for r in runs]  # fmt: skip
    out = seed_spread(profiles, [0, 1, 2])
    per = np.array([[v if v is not None else np.nan for v in row] for row in out["l5s1_abs_spread_Nm"]])
    # |L5-S1| ranges: s1 0.9-1.5, 2.0-2.5, 2.0-3.0; s2 0.5-0.75, 0.1-0.4, not converged in the first set
    np.testing.assert_allclose(per, [[0.6, 0.5, 1.0], [0.25, 0.3, np.nan]])
    # the mean over the humans converged in every set: 0.75, 1.0, 0.825 at 0.8 m; 1.05, 1.2, 1.3 at 1.0 m;
    # s1 alone at 1.2 m (s2 did not converge in the first set): 3, 2, 3
    np.testing.assert_allclose(out["l5s1_abs_mean_spread_Nm"], [0.25, 0.25, 1.0])
    assert out["max_Nm"] == pytest.approx(1.0) and out["max_at"] == {"human": "s1", "height_m": 1.2}
    assert out["median_Nm"] == pytest.approx(0.5) and out["seeds"] == [0, 1, 2]
    with pytest.raises(ValueError, match="one per seed"):
        seed_spread(profiles[:1], [0])


def test_cli_renders_the_table_and_rejects_unknown_choices(tmp_path, capsys):
    from codesign_jax.cli import main

    d = tmp_path / "paper" / "strength"
    d.mkdir(parents=True)
    h = [0.4, 0.8, 1.2]
    payload = dict(
        setup={"preset": "paper", "effort": "strength"},
        heights_m=h,
        l5s1_torque_Nm=[[9.0, 1.0, 3.0]],
        seconds_solve=1.0,
    )
    (d / "profile.json").write_text(json.dumps(payload))
    assert main(["ergonomics", "--render-table", str(tmp_path)]) == 0
    assert "| paper | strength | 0.40" in (tmp_path / "comparison.md").read_text()
    with pytest.raises(SystemExit):
        main(["ergonomics", "--effort", "sqrt"])
    assert "invalid choice: 'sqrt'" in capsys.readouterr().err
