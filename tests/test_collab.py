"""Collaborative lifting: psi range, tracking, the human alone against with the robot, L5-S1 against pinocchio,
the human's posture grid, batch independence over designs, the gain search's fitness, bad input.

One plan (robot-only cost, two designs, one generated human), one coarse posture grid and one compiled
4-rollout MJX simulation are shared by every test (module fixtures): MJX and posture-solver compiles
dominate the time; every later simulation has the same shapes and reuses the compiled program.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from codesign_jax.collab import (
    CollabError,
    Gains,
    HeightRange,
    PostureGrid,
    collab_design,
    motions,
    plan_batch,
    prepare,
    rollout_metrics,
    simulate,
)
from codesign_jax.collab.metrics import search_fitness
from codesign_jax.collab.postures import human_configuration, interpolation_violation, posture_at

DURATION = 1.5
GRID = PostureGrid(step=0.05, mass_step=2.5)
LONGER = "1.1,1,1,1,1,1,1,1"  # a second design: longer upper arms


def _gains(k_psi):
    n = len(k_psi)
    return Gains(*(jnp.asarray(v) for v in (k_psi, [1.0] * n, [1.0] * n, [0.5] * n, [0.0] * n, [1.0] * n)))


@pytest.fixture(scope="module")
def setup(robot):
    from codesign_jax.robots import box_load, generate_human

    human = generate_human(1.82, 72.7)
    box = box_load()
    designs = [robot, collab_design(LONGER)]
    prep = prepare(
        designs, box, [human], plan_with_human=False, restarts=1, grid=GRID, motion_top=1.45, max_payload=2.0
    )
    # rollouts of design 0: slow and empty, slow with 2 kg, fast beyond the range's top, the slow empty
    # motion with a 3x larger following gain
    g = _gains([5.0, 5.0, 10.0, 15.0])
    mo = motions([0.95, 0.95, 1.45, 0.95], [0.1, 0.1, 0.6, 0.1], [0.0, 2.0, 0.0, 0.0], 1.0)
    out = jax.tree_util.tree_map(np.asarray, simulate(prep, g, mo, duration=DURATION))
    return prep, human, box, out, rollout_metrics(out)


def test_psi_in_range_and_robot_stops_above_it(setup):
    prep, _, _, out, _ = setup
    psi = out["psi"]
    assert np.all(np.isfinite(psi)) and not out["nonfinite"].any()
    assert psi.min() >= 0.0 and psi.max() <= 1.0
    top = float(prep.plans.hand_heights[0, 0, 1])
    above = out["z_h"][2] > top + 0.1  # beyond the range by more than the lag (0.6 m/s / 10 1/s)
    assert above.sum() > 10, "the fast motion must leave the range"
    assert np.all(psi[2][above] == 1.0)
    # the robot's hands stay near the range's top while the human goes higher (the reference stops; the
    # joint PD yields a few cm to the human pulling up)
    assert np.all(out["z_r"][2][above] < top + 0.06)
    assert np.max(out["z_h"][2] - out["z_r"][2]) > 0.08


def test_motion_starts_at_the_range_low_end_for_every_design(setup):
    prep, _, box, out, _ = setup
    hz = float(box.params.joint_pos[box.topology.link_index("handle_human_left"), 2])
    np.testing.assert_allclose(out["z_h"][:, 0], prep.heights.low + hz, atol=1e-12)
    # the robot's hands start where the human's do (the plan's low end is the range's low end)
    np.testing.assert_allclose(out["z_r"][:, 0], out["z_h"][:, 0], atol=1e-4)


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


def test_robot_lowers_the_peak_and_the_flag_says_so(setup):
    _, _, _, out, m = setup
    for i in (0, 1, 3):
        assert float(m["l5s1_peak_with"][i]) < float(m["l5s1_peak_without"][i])
        assert float(m["l5s1_change"][i]) < 0 and not bool(m["worse"][i])
    assert float(m["l5s1_mean_with"][1]) < float(m["l5s1_mean_without"][1])
    # heavier box: more torque when alone
    assert float(m["l5s1_peak_without"][1]) > float(m["l5s1_peak_without"][0])
    # the human carries about its share (half the box) plus what the lag adds
    carried = out["carried"][1] / out["box_mass"][1]
    assert 0.4 < np.median(carried) < 0.7


def test_metrics_flag_and_fitness_on_known_series():
    """The comparison's sign and flag, and the constrained fitness, on hand-made series."""
    out = {
        "z_h": np.zeros((3, 4)), "z_r": np.array([[0.0] * 4, [0.02] * 4, [0.0] * 4]),
        "l5s1_with": np.array([[1.0, -5.0, 2, 0], [3.0, 1, 1, 1], [9.0, 0, 0, 0]]),
        "l5s1_alone": np.array([[6.0, 0, 0, 0], [-4.0, 0, 0, 0], [8.0, 0, 0, 0]]),
        "tau_norm": np.ones((3, 4)), "nonfinite": np.array([False, False, True]),
    }  # fmt: skip
    m = {k: np.asarray(v) for k, v in rollout_metrics(out).items()}
    np.testing.assert_allclose(m["l5s1_change"], [-1.0, -1.0, 1.0])
    np.testing.assert_array_equal(m["worse"], [False, False, True])
    f = np.asarray(search_fitness(out))
    assert f[0] == 5.0 and np.isinf(f[2])
    assert f[1] > 1e3 > f[0]  # 0.02 m > 0.0084 m: behind every feasible rollout, by the excess
    assert np.asarray(search_fitness({**out, "z_r": 2 * out["z_r"]}))[1] > f[1]


@pytest.fixture(scope="module")
def configuration(setup):
    """The rollouts' human configuration at (load height, carried mass), jitted once: (q, residual)."""
    prep, human, box, _, _ = setup
    post = jax.tree_util.tree_map(lambda x: x[0], prep.scenario.postures)
    return jax.jit(lambda h, m: human_configuration(prep.scenes[2], human, box, post, h, m))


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


def test_l5s1_along_motion_matches_pinocchio(setup, configuration):
    """Human L5-S1 with the robot (simulated hand forces, the posture for the load carried) and alone (the whole
    moving box, the posture for the whole box) against pinocchio at the same postures."""
    import pinocchio  # noqa: F401

    prep, human, box, out, _ = setup
    hz = float(box.params.joint_pos[box.topology.link_index("handle_human_left"), 2])
    every, dt = prep.cfg.l5s1_every, prep.cfg.dt
    for b in (1, 2):
        for k in (3, len(out["t_l5s1"]) // 2, len(out["t_l5s1"]) - 2):
            i = k * every
            F = out["force"][b, i]
            # with the robot: where the hands hold the box, for the weight they carry there
            h, m = out["z_hold"][b, i] - hz, F[:, 2].sum() / 9.81
            q, violation = configuration(h, m)
            assert float(violation) < 1e-6  # a lifting posture: hands on the handles, soles flat
            np.testing.assert_allclose(out["l5s1_with"][b, k], _pin_l5s1_with_forces(human, np.asarray(q), -F), rtol=1e-6, atol=1e-6)  # fmt: skip
            # alone: the hands carry the box's weight and inertia along the same motion (acceleration by
            # finite differences of the hand height)
            a_z = (out["z_h"][b, i + 1] - 2 * out["z_h"][b, i] + out["z_h"][b, i - 1]) / dt**2
            m_box = float(out["box_mass"][b])
            F_alone = np.zeros((2, 3))
            F_alone[:, 2] = m_box * (9.81 + a_z) / 2
            q, _ = configuration(out["z_h"][b, i] - hz, m_box)
            ref = _pin_l5s1_with_forces(human, np.asarray(q), -F_alone)
            np.testing.assert_allclose(out["l5s1_alone"][b, k], ref, rtol=1e-4, atol=1e-4)


def test_posture_grid_is_one_branch_and_projection_holds_the_handles(setup, configuration):
    prep, human, box, _, _ = setup
    post = jax.tree_util.tree_map(lambda x: x[0], prep.scenario.postures)
    assert float(jnp.max(post.violation)) < 1e-3
    v = interpolation_violation(human, box, post)
    assert v["projected"] < 1e-6 < v["interpolated"]
    # at a node the projection moves the solved posture by no more than its residual (the solver's tolerance)
    h, m = post.heights[3], post.masses[1]
    q, _ = configuration(h, m)
    np.testing.assert_allclose(np.asarray(q[7:]), np.asarray(post.z[1, 3, 6:]), atol=1e-4)
    np.testing.assert_allclose(posture_at(post, h, m), post.z[1, 3], atol=1e-12)


def test_a_rollout_does_not_depend_on_what_shares_its_batch(setup):
    """The same (design, gains, motion) at another batch position beside other designs: the same numbers;
    another design changes the robot's help but not the human alone."""
    prep, _, _, out, _ = setup
    g = _gains([5.0, 5.0, 5.0, 5.0])
    mo = motions([0.95, 0.95, 0.95, 1.45], [0.1, 0.1, 0.1, 0.6], [2.0, 2.0, 0.0, 0.0], 1.0)
    again = jax.tree_util.tree_map(np.asarray, simulate(prep, g, mo, duration=DURATION, design_index=[1, 0, 1, 0]))
    for k in ("l5s1_with", "l5s1_alone", "z_r", "psi"):
        np.testing.assert_allclose(again[k][1], out[k][1], rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(again["l5s1_alone"][0], out["l5s1_alone"][1], rtol=1e-12)
    # the longer arms need other torques for the same motion
    assert np.max(np.abs(again["tau_norm"][0] - again["tau_norm"][1])) > 1e-3 * np.max(again["tau_norm"][1])


def test_gain_search_lock_step_improves_each_design(setup):
    """Two designs' populations of 2 over one motion: one batched call per generation, the shapes of the
    fixture's simulation (no new compile); the elite never get worse and the default gains are member 0.
    A search continued from its state after generation 1 (through JSON, as another process would read
    it) ends where the uninterrupted search ends, bit for bit."""
    import json

    from codesign_jax.collab.optimize import SearchState, optimize_gains
    from codesign_jax.collab.plan import CollabError
    from codesign_jax.optim.genetic import GeneticSettings

    prep, _, _, _, _ = setup
    mo = motions(0.95, [0.1], [2.0], 1.0)  # 2 designs x 2 gains x 1 motion: the fixture's batch of 4
    seen, states = [], {}
    settings = GeneticSettings(population=2, generations=2, elite=1, tournament=2)

    def keep(gen, r):
        seen.append(gen)
        states[gen] = json.dumps(r.state.to_json())

    res = optimize_gains(prep, mo, duration=DURATION, settings=settings, callback=keep, human_indices=[0])
    assert seen == [0, 1, 2] and res.best.shape == (2, 6) and res.history.shape == (2, 3)
    assert np.all(np.diff(res.history, axis=1) <= 0) and np.all(np.isfinite(res.best_fitness))
    state = SearchState.from_json(json.loads(states[1]))
    resumed = []
    again = optimize_gains(prep, mo, duration=DURATION, settings=settings, human_indices=[0], resume=state,
                           callback=lambda gen, r: resumed.append(gen))  # fmt: skip
    assert resumed == [1, 2]  # first the generation resumed from (its record written again), then the new one
    for name in ("best", "best_fitness", "history", "population", "fitness"):
        np.testing.assert_array_equal(getattr(again, name), getattr(res, name), err_msg=name)
    assert again.evaluations == res.evaluations and again.state.generation == 2
    with pytest.raises(CollabError, match="shape"):  # a state of another population size is refused
        optimize_gains(prep, mo, duration=DURATION, human_indices=[0], resume=state,
                       settings=GeneticSettings(population=3, generations=2, elite=1, tournament=2))  # fmt: skip


def test_plan_holds_the_box_level_along_the_path(setup):
    """The box carried rigidly by each robot hand keeps its human-side handles level with the robot's hands at the
    plan's level points (its constraint, within LEVEL_TOLERANCE) and within a centimetre between them."""
    from codesign_jax.collab import controller as ctl
    from codesign_jax.collab.loads import hand_indices
    from codesign_jax.collab.sim import handle_offsets
    from codesign_jax.kinematics import forward_kinematics
    from codesign_jax.model import index_model

    prep, _, box, _, _ = setup
    off = np.asarray(handle_offsets(box))
    for d in range(prep.num_designs):
        robot = index_model(prep.scenario.robots, d)
        plan = jax.tree_util.tree_map(lambda x, d=d: x[d, 0], prep.plans)
        hands = hand_indices(robot)

        def pose(psi, robot=robot, plan=plan, hands=hands):
            q = ctl.reference_configuration(robot, plan.s[0] + psi * (plan.s[1] - plan.s[0]), plan.sole_p, plan.sole_R)
            kin = forward_kinematics(robot, q)
            return np.asarray(kin.R[hands]), np.asarray(kin.p[hands])

        assert bool(plan.level) and bool(plan.converged)
        R0, p0 = pose(0.0)
        box0 = p0.mean(0) - off[:2].mean(0)  # the box centre in the hands at the start
        for psi, tol in ((0.25, 2e-3), (0.5, 2e-3), (0.75, 2e-3), (0.125, 0.01), (0.625, 0.01)):
            R, p = pose(psi)
            # the human-side handles of the box carried rigidly by each hand, against the robot's hands' height
            for k in range(2):
                handles = [p[k] + (R[k] @ R0[k].T) @ (box0 + o - p0[k]) for o in off[2:]]
                assert abs(np.mean([h[2] for h in handles]) - p[:, 2].mean()) < tol, (d, psi, k)
    from codesign_jax.collab.compare import path_tip

    tips = path_tip(prep)  # what the pages state: the same measure, per hand, at 9 points of the path
    assert tips.shape == (prep.num_designs, prep.num_humans) and np.all(tips < 0.01)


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


def test_design_c_as_built_shares_the_default_topology(robot):
    from conftest import reference_path

    reference_path("robot", "model_C.urdf")
    c = collab_design("C", str(reference_path()))
    assert c.topology == robot.topology
    assert abs(float(c.params.mass.sum()) - 62.57) < 0.01  # the file's own masses (62.6 kg), not recomputed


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
    assert np.all(lo <= hi)
    with pytest.raises(CollabError, match="psi_lo's upper bound"):
        GainBounds(upper=(20.0, 3.0, 3.0, 2.0, 0.5, 1.0)).arrays()
    with pytest.raises(CollabError, match="human_index"):
        simulate(prep, Gains.default(), motions(1.0, 0.1, 0.0), human_index=[3], duration=0.1)
    with pytest.raises(CollabError, match="design_index"):
        simulate(prep, Gains.default(), motions(1.0, 0.1, 0.0), design_index=[2], duration=0.1)
    with pytest.raises(CollabError, match="expected 8 multipliers"):
        collab_design("1,1")
    with pytest.raises(CollabError, match="effort model"):
        PostureGrid(effort="laziness")
    # a range far above the robot's reach: the posture solver does not converge (the fixture's two designs:
    # the same compiled solver)
    with pytest.raises(CollabError, match="outside the robot's reach"):
        plan_batch(prep.scenario.robots, None, box, HeightRange(1.9, 2.1), restarts=1)
