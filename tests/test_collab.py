"""Collaborative lifting: psi range, tracking, with/without-robot L5-S1, L5-S1 against pinocchio, bad input.

One plan (robot-only cost, one generated human) and one compiled 3-rollout MJX
simulation are shared by every test (module fixtures): MJX and posture-solver
compiles dominate the time.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from codesign_jax.collab import CollabError, Gains, HeightRange, motions, prepare, rollout_metrics, simulate
from codesign_jax.collab.plan import human_configuration, plan_endpoints

DURATION = 1.5


@pytest.fixture(scope="module")
def setup(robot):
    from codesign_jax.robots import box_load, generate_human

    human = generate_human(1.82, 72.7)
    box = box_load()
    prep = prepare(robot, box, [human], plan_with_human=False, restarts=1)
    # rollouts: slow and empty, slow with 2 kg, fast beyond the range's top starting high in the range
    # 4th: the slow empty motion with a 3x larger following gain
    g = Gains(
        *(
            jnp.asarray(v)
            for v in ([5.0, 5.0, 5.0, 15.0], [1.0] * 4, [1.0] * 4, [0.5] * 4, [0.0, 0.0, 0.8, 0.0], [1.0] * 4)
        )
    )
    mo = motions([0.95, 0.95, 1.40, 0.95], [0.1, 0.1, 0.3, 0.1], [0.0, 2.0, 0.0, 0.0], 1.0)
    out = simulate(prep, g, mo, duration=DURATION)
    out = jax.tree_util.tree_map(np.asarray, out)
    return prep, human, box, out, rollout_metrics(out)


def test_psi_in_range_and_robot_stops_above_it(setup):
    prep, _, _, out, _ = setup
    psi = out["psi"]
    assert np.all(np.isfinite(psi)) and not out["nonfinite"].any()
    assert psi.min() >= 0.0 and psi.max() <= 1.0
    assert psi[2, 0] >= 0.8  # starts at psi_lo
    top = float(prep.plans[0].hand_heights[1])
    above = out["z_h"][2] > top + 0.05
    assert above.sum() > 10, "the fast motion must leave the range"
    assert np.all(psi[2][above] == 1.0)
    # the robot's hands stay near the range's top while the human goes higher (the reference stops; the
    # joint PD yields a few cm to the human pulling up with up to K * 0.17 m, about 85 N per hand)
    assert np.all(out["z_r"][2][above] < top + 0.05)
    assert np.max(out["z_h"][2] - out["z_r"][2]) > 0.08


def test_tracking_error_small_for_slow_motion(setup):
    _, _, _, out, m = setup
    # first-order following lags by about v / k_psi (0.1 m/s / 5 1/s = 0.02 m) plus the joint PD's own lag
    assert float(m["tracking_max"][0]) < 0.05
    assert float(m["tracking_mean"][0]) < 0.02
    # a larger following gain follows more closely
    assert float(m["tracking_max"][3]) < 0.7 * float(m["tracking_max"][0])
    assert float(m["tracking_mean"][3]) < float(m["tracking_mean"][0])
    # the robot really moved with the human (not a motionless start)
    assert out["z_r"][0, -1] - out["z_r"][0, 0] > 0.05


def test_loaded_box_less_back_torque_with_robot(setup):
    _, _, _, out, m = setup
    assert float(m["l5s1_peak_with"][1]) < float(m["l5s1_peak_without"][1])
    assert float(m["l5s1_mean_with"][1]) < float(m["l5s1_mean_without"][1])
    # heavier box: more torque when alone
    assert float(m["l5s1_peak_without"][1]) > float(m["l5s1_peak_without"][0])


def _pin_l5s1_with_forces(human, q, forces):
    """N_Lambda statics with pinocchio terms and hand forces (independent of the project's kinematics)."""
    import pinocchio as pin

    from codesign_jax.collab.loads import standing_scene
    from codesign_jax.statics.reference import PinocchioScene

    scene = standing_scene(human, "human")
    ps = PinocchioScene(scene, {"human": human})
    M, g, Q, cols = ps.terms({"human": q})
    pa = ps.agents["human"]
    qp = ps.configuration("human", q)
    pin.computeJointJacobians(pa.model, pa.data, qp)
    pin.updateFramePlacements(pa.model, pa.data)
    for hand, F in zip(("LeftHandCOM", "RightHandCOM"), forces):
        J = pin.getFrameJacobian(pa.model, pa.data, pa.model.getFrameId(hand), pin.LOCAL_WORLD_ALIGNED)[:3]
        g = g - J.T @ F
    act = cols["human"]
    Minv_QT = np.linalg.solve(M, Q.T)
    N = np.eye(len(g)) - Q.T @ np.linalg.pinv(Q @ Minv_QT, rcond=1e-10, hermitian=True) @ Minv_QT.T
    tau = np.linalg.pinv(N[:, act], rcond=1e-10) @ (N @ g)
    return tau[human.topology.dof_index("jL5S1_roty")]


def test_l5s1_along_motion_matches_pinocchio(setup):
    """Human L5-S1 with the robot (simulated hand forces) and alone (the whole moving box) vs pinocchio."""
    import pinocchio  # noqa: F401

    prep, human, box, out, _ = setup
    post = jax.tree_util.tree_map(lambda x: x[0], prep.scenario.postures)
    hz = float(box.params.joint_pos[box.topology.link_index("handle_human_left"), 2])  # handle above box centre
    every, dt = prep.cfg.l5s1_every, prep.cfg.dt
    for b in (1, 2):
        for k in (3, len(out["t_l5s1"]) // 2, len(out["t_l5s1"]) - 2):
            i = k * every
            h = out["z_h"][b, i] - hz
            q = np.asarray(human_configuration(post, jnp.asarray(h)))
            ref = _pin_l5s1_with_forces(human, q, -out["force"][b, i])
            np.testing.assert_allclose(out["l5s1_with"][b, k], ref, rtol=1e-6, atol=1e-6)
            # alone: the hands carry the box's weight and inertia along the same motion (acceleration by
            # finite differences of the hand height)
            a_z = (out["z_h"][b, i + 1] - 2 * out["z_h"][b, i] + out["z_h"][b, i - 1]) / dt**2
            F_alone = np.zeros((2, 3))
            F_alone[:, 2] = out["box_mass"][b] * (9.81 + a_z) / 2
            ref = _pin_l5s1_with_forces(human, q, -F_alone)
            np.testing.assert_allclose(out["l5s1_alone"][b, k], ref, rtol=1e-4, atol=1e-4)


def test_feedforward_equals_coupled_statics(robot):
    """Robot feed-forward with hand forces = project statics of a scene whose load applies those forces."""
    from codesign_jax.collab.loads import robot_feedforward, standing_scene
    from codesign_jax.statics.reference import PinocchioScene

    q = robot.neutral().at[2].set(0.6)
    tau = np.asarray(robot_feedforward(standing_scene(robot, "robot"), robot, q, jnp.asarray(12.0)))
    # reference: pinocchio terms with the same forces, N_Lambda formula
    import pinocchio as pin

    ps = PinocchioScene(standing_scene(robot, "robot"), {"robot": robot})
    M, g, Q, cols = ps.terms({"robot": np.asarray(q)})
    pa = ps.agents["robot"]
    pin.computeJointJacobians(pa.model, pa.data, ps.configuration("robot", q))
    pin.updateFramePlacements(pa.model, pa.data)
    for hand in ("l_hand_frame", "r_hand_frame"):
        J = pin.getFrameJacobian(pa.model, pa.data, pa.model.getFrameId(hand), pin.LOCAL_WORLD_ALIGNED)[:3]
        g = g - J.T @ np.array([0.0, 0.0, -12.0])
    Minv_QT = np.linalg.solve(M, Q.T)
    N = np.eye(len(g)) - Q.T @ np.linalg.pinv(Q @ Minv_QT, rcond=1e-10, hermitian=True) @ Minv_QT.T
    ref = np.linalg.pinv(N[:, cols["robot"]], rcond=1e-10) @ (N @ g)
    np.testing.assert_allclose(tau, ref, rtol=1e-7, atol=1e-7)


def test_bad_inputs(setup, robot):
    prep, _, box, _, _ = setup
    with pytest.raises(CollabError, match="0 < low < high"):
        HeightRange(1.2, 0.8)
    with pytest.raises(CollabError, match="k_psi"):
        simulate(prep, Gains(0.0, 1.0, 1.0, 0.5, 0.0, 1.0), motions(1.0, 0.1, 0.0), duration=0.1)
    with pytest.raises(CollabError, match="kp_scale"):
        simulate(prep, Gains(5.0, -1.0, 1.0, 0.5, 0.0, 1.0), motions(1.0, 0.1, 0.0), duration=0.1)
    with pytest.raises(CollabError, match="speed"):
        motions(1.0, 0.0, 0.0)
    from codesign_jax.collab.optimize import GainBounds

    lo, hi = GainBounds().arrays()  # the defaults are a valid search box
    assert np.all(lo < hi)
    with pytest.raises(CollabError, match="psi_lo's upper bound"):
        GainBounds(upper=(20.0, 3.0, 3.0, 2.0, 0.5, 1.0)).arrays()
    with pytest.raises(CollabError, match="human_index"):
        simulate(prep, Gains.default(), motions(1.0, 0.1, 0.0), human_index=[3], duration=0.1)
    # a range far above the robot's reach: the posture solver does not converge (same compiled solver)
    with pytest.raises(CollabError, match="outside the robot's reach"):
        plan_endpoints(robot, None, box, HeightRange(1.9, 2.1), restarts=1)
