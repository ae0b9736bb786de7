"""cvxpy contact feasibility: equals the closed form when no inequality binds, names binding and violated ones."""

from __future__ import annotations

import cvxpy  # noqa: F401
import jax
import jax.numpy as jnp
import numpy as np
import pytest
from statics_helpers import paper_models

from codesign_jax.statics import SceneError, evaluate, lifting_scene
from codesign_jax.statics.feasibility import check_feasibility


@pytest.fixture(scope="module")
def standing():
    _, human, _, _ = paper_models()
    scene = lifting_scene(None, human, None)
    q = human.neutral()
    q = (
        q.at[7 + human.topology.dof_index("jLeftShoulder_roty")]
        .set(0.4)
        .at[7 + human.topology.dof_index("jRightShoulder_roty")]
        .set(0.4)
    )
    res = jax.jit(lambda q: evaluate(scene, {"human": human}, {"human": q}))(q)
    return human, scene, {"human": q}, res


def test_inactive_constraints_give_the_closed_form(standing):
    human, scene, qs, res = standing
    # Precondition: the closed-form distribution satisfies every contact inequality with margin.
    for foot in ("human_left_foot", "human_right_foot"):
        w = np.asarray(res.foot_wrench_local(foot))
        assert w[2] > 10 and np.all(np.abs(w[:2]) < 0.5 * w[2])
        length, width = scene.contact(foot).size
        cop = np.asarray(res.cop(foot))
        assert abs(cop[0]) < 0.45 * length and abs(cop[1]) < 0.45 * width
    out = check_feasibility(scene, {"human": human}, qs, mu=0.8, torque_limits={"human": 1e4})
    assert out.feasible and out.binding == () and out.violated == ()
    tau = np.asarray(res.torques("human"))
    np.testing.assert_allclose(out.torques("human"), tau, rtol=0, atol=1e-6 * np.abs(tau).max())
    np.testing.assert_allclose(out.f, np.asarray(res.f), rtol=0, atol=1e-6 * np.abs(np.asarray(res.f)).max())


def test_binding_torque_limit_is_named():
    """Knees bent: the two feet can share the weight unevenly, so a limit of 0.9 x the left
    knee's closed-form torque is met by shifting load to the right foot; the limit binds."""
    _, human, _, _ = paper_models()
    scene = lifting_scene(None, human, None)
    names = human.topology.dof_names
    q = human.neutral()
    for side in ("Left", "Right"):
        for joint, angle in (("Knee", 0.3), ("Hip", -0.15), ("Ankle", -0.15)):
            q = q.at[7 + names.index(f"j{side}{joint}_roty")].set(angle)
    res = evaluate(scene, {"human": human}, {"human": q})
    tau = np.asarray(res.torques("human"))
    j, right = names.index("jLeftKnee_roty"), names.index("jRightKnee_roty")
    assert abs(tau[j]) > 10.0  # precondition: a torque well above the binding tolerance
    limits = np.full(len(tau), 1e4)
    limits[j] = 0.9 * abs(tau[j])
    out = check_feasibility(scene, {"human": human}, {"human": q}, mu=0.8, torque_limits={"human": limits})
    assert out.feasible and out.violated == ()
    sign = "<=" if tau[j] > 0 else ">="
    assert out.binding == (f"human.jLeftKnee_roty: torque {sign} {'' if tau[j] > 0 else '-'}{limits[j]:g} N m",)
    assert abs(out.torques("human")[j]) == pytest.approx(limits[j], rel=1e-6)
    # the right knee takes what the left one gives up
    assert abs(out.torques("human")[right]) > abs(tau[right]) + 0.05 * abs(tau[j])


def test_unreachable_torque_limit_is_violated_and_named(standing):
    """An arm hangs free of every contact: its shoulder torque is fixed by gravity, so a limit
    of 0.9 x that torque cannot be met and is the one violated constraint."""
    human, scene, qs, res = standing
    tau = np.asarray(res.torques("human"))
    j = int(np.argmax(np.abs(tau)))
    name = human.topology.dof_names[j]
    assert "Shoulder" in name  # precondition: the largest torque is an arm's
    limits = np.full(len(tau), 1e4)
    limits[j] = 0.9 * abs(tau[j])
    out = check_feasibility(scene, {"human": human}, qs, mu=0.8, torque_limits={"human": limits})
    sign = "<=" if tau[j] > 0 else ">="
    assert not out.feasible and out.binding == ()
    assert out.violated == (f"human.{name}: torque {sign} {'' if tau[j] > 0 else '-'}{limits[j]:g} N m",)


def test_cop_outside_the_foot_is_infeasible_and_named():
    robot, *_ = paper_models()
    from codesign_jax.statics import GroundContact, Scene
    from codesign_jax.statics.scene import Agent

    scene = Scene((Agent("robot", robot.topology),), (GroundContact("foot", "robot", "l_sole", (0.2, 0.117)),))
    pitch = 0.5  # the whole robot tilted about y: the CoM's vertical leaves the foot rectangle
    q = robot.neutral().at[3:7].set(jnp.array([np.cos(pitch / 2), 0.0, np.sin(pitch / 2), 0.0]))
    res = evaluate(scene, {"robot": robot}, {"robot": q})
    cop_x = float(res.cop("foot")[0])
    assert abs(cop_x) > 0.1
    out = check_feasibility(scene, {"robot": robot}, {"robot": q}, mu=None)
    assert not out.feasible
    # One foot fixes the wrench: the violated set is what the closed-form CoP breaks.
    cop = np.asarray(res.cop("foot"))
    expected = []
    for value, half, axis in ((cop[0], 0.1, "x"), (cop[1], 0.0585, "y")):
        if value > half:
            expected.append(f"foot: CoP {axis} <= +{half:g} m")
        elif value < -half:
            expected.append(f"foot: CoP {axis} >= -{half:g} m")
    assert len(expected) >= 1
    assert sorted(out.violated) == sorted(expected)
    with_friction = check_feasibility(scene, {"robot": robot}, {"robot": q}, mu=0.5)
    # tan(0.5 rad) = 0.55 > mu: the tilted sole also slips.
    assert any("friction" in v for v in with_friction.violated)


def test_feasibility_bad_input(standing):
    human, scene, qs, _ = standing
    with pytest.raises(SceneError, match="mu must be >= 0"):
        check_feasibility(scene, {"human": human}, qs, mu=-1.0)
    with pytest.raises(SceneError, match="torque limits given for 'robot'"):
        check_feasibility(scene, {"human": human}, qs, torque_limits={"robot": 10.0})
    with pytest.raises(SceneError, match="torque_limits must be"):
        check_feasibility(scene, {"human": human}, qs, torque_limits="effort")
