"""Lifting posture problems and the hardware problem, checked with pinocchio and finite differences."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import pinocchio as pin
import pytest
from statics_helpers import check_structured_jacobian, forward_mode

from codesign_jax.errors import CodesignError
from codesign_jax.optim import SolverSettings
from codesign_jax.robots import stickbot, stickbot_design_space
from codesign_jax.robots.box import box_load
from codesign_jax.robots.human import generate_human
from codesign_jax.statics import evaluate
from codesign_jax.tasks.hardware import com_height_zero, hardware_task
from codesign_jax.tasks.lifting import LiftingWeights, PostureData, lifting_task
from codesign_jax.tasks.posture_solve import posture_metrics, residual_metrics, solve_posture_batch, solve_postures
from codesign_jax.urdf import write_urdf

SETTINGS = SolverSettings(outer_iterations=10, inner_iterations=10)


@pytest.fixture(scope="module")
def human():
    return generate_human(1.82, 72.7)


@pytest.fixture(scope="module")
def human_task(human):
    bar = box_load(size=(0.05, 0.45, 0.02), mass=2.0, handle_x=0.0, handle_y=0.2, handle_z=0.0)
    task = lifting_task(None, human, bar, weights=LiftingWeights(robot=0.0, human=1.0, com=0.0))

    @jax.jit
    def run(heights, key):
        keys = jax.random.split(key, heights.shape[0])

        def one(h, k):
            data = PostureData(None, human, bar, h)
            sol = solve_postures(task, data, k, restarts=3, settings=SETTINGS)
            return sol, posture_metrics(task, sol.z, data)

        return jax.vmap(one)(heights, keys)

    return task, bar, run


def _pin_frames(model, q, frames):
    """World (R, p) of frames computed by pinocchio from the model's URDF (independent FK)."""
    pm = pin.buildModelFromXML(write_urdf(model), pin.JointModelFreeFlyer())
    pd = pm.createData()
    qp = np.zeros(pm.nq)
    qp[:3] = q[:3]
    qp[3:7] = [q[4], q[5], q[6], q[3]]  # pinocchio stores (x, y, z, w)
    names = model.topology.dof_names
    for i, n in enumerate(names):
        qp[pm.joints[pm.getJointId(n)].idx_q] = q[7 + i]
    pin.framesForwardKinematics(pm, pd, qp)
    return {f: (pd.oMf[pm.getFrameId(f)].rotation.copy(), pd.oMf[pm.getFrameId(f)].translation.copy()) for f in frames}


def test_human_postures_meet_constraints_checked_by_pinocchio(human, human_task):
    task, bar, run = human_task
    heights = jnp.asarray(np.random.default_rng(0).uniform(0.7, 1.4, 3))
    sol, metrics = run(heights, jax.random.PRNGKey(1))
    assert np.all(np.asarray(sol.converged)), (sol.violation, sol.restarts_converged)
    for k, h in enumerate(np.asarray(heights)):
        qs = task.configurations(sol.z[k], heights[k])
        frames = _pin_frames(human, np.asarray(qs["human"]), ["LeftSole", "RightSole", "LeftHandCOM", "RightHandCOM"])
        bar_frames = _pin_frames(bar, np.asarray(qs["load"]), ["handle_human_left", "handle_human_right"])
        for sole in ("LeftSole", "RightSole"):
            R, p = frames[sole]
            assert abs(p[2]) < 1e-4 and np.all(np.abs(R[:2, 2]) < 1e-3)
        for hand, handle in (("LeftHandCOM", "handle_human_left"), ("RightHandCOM", "handle_human_right")):
            np.testing.assert_allclose(frames[hand][1], bar_frames[handle][1], atol=1e-4)
            assert frames[hand][1][2] == pytest.approx(h, abs=1e-4)
        # joint limits hold
        s = np.asarray(qs["human"][7:])
        assert np.all(s >= np.asarray(human.params.lower) - 1e-9) and np.all(s <= np.asarray(human.params.upper) + 1e-9)
    assert np.all(np.isfinite(np.asarray(metrics["l5s1_torque"])))
    assert np.all(np.asarray(metrics["static_residual"]) < 1e-8)


def test_solution_improves_on_feasible_neighbours(human, human_task):
    """The returned posture beats nearby feasible postures: random moves projected back onto
    the constraints (Gauss-Newton steps on c(z) = 0) all land on the constraints and none has a
    lower cost. At a constrained minimum a feasible move raises the cost at second order; the
    only slack is the solver's own constraint violation (~1e-7), a 1e-6 relative margin."""
    task, bar, run = human_task
    h = jnp.asarray([1.0])
    sol, _ = run(h, jax.random.PRNGKey(2))
    assert bool(sol.converged[0])
    z = sol.z[0]
    data = PostureData(None, human, bar, h[0])
    cons = jax.jit(lambda zz: task.residual_and_constraint(zz, data)[1])
    cjac = jax.jit(jax.jacfwd(lambda zz: task.residual_and_constraint(zz, data)[1]))
    cost = jax.jit(lambda zz: task.cost(zz, data))
    base = float(cost(z))
    rng = np.random.default_rng(0)
    for _ in range(4):
        zz = jnp.clip(z + 0.005 * jnp.asarray(rng.normal(size=z.shape)), task.lower, task.upper)
        for _ in range(12):
            zz = jnp.clip(zz - jnp.linalg.pinv(cjac(zz)) @ cons(zz), task.lower, task.upper)
        assert float(jnp.max(jnp.abs(cons(zz)))) < 1e-6, "the projection did not reach the constraints"
        assert float(jnp.linalg.norm(zz - z)) > 1e-3, "the probe fell back onto the solution"
        assert float(cost(zz)) >= base * (1 - 1e-6)


def test_unreachable_height_is_not_converged_and_finite(human_task):
    task, bar, run = human_task
    sol, metrics = run(jnp.asarray([2.6]), jax.random.PRNGKey(3))
    assert not bool(sol.converged[0])
    assert np.isfinite(float(sol.violation[0])) and float(sol.violation[0]) > 0.1
    assert np.all(np.isfinite(np.asarray(sol.z)))


def test_flat_posture_batch_equals_nested_vmap(human, human_task):
    """solve_posture_batch (heights x restarts as one flat vmap) gives the nested vmap's answers,
    an unreachable height included."""
    task, bar, run = human_task
    heights, key = jnp.asarray([0.7, 1.1, 2.6]), jax.random.PRNGKey(5)
    nested, nested_metrics = run(heights, key)
    axes = PostureData(robot=None, human=None, load=None, height=0)
    flat, flat_metrics = jax.jit(
        lambda hs, ks: solve_posture_batch(
            task, PostureData(None, human, bar, hs), axes, ks, restarts=3, settings=SETTINGS
        )
    )(heights, jax.random.split(key, 3))
    np.testing.assert_array_equal(flat.converged, nested.converged)
    assert list(np.asarray(flat.converged)) == [True, True, False]
    np.testing.assert_allclose(flat.z, nested.z, atol=1e-7)
    np.testing.assert_allclose(flat.cost, nested.cost, rtol=1e-8)
    np.testing.assert_allclose(flat.violation, nested.violation, rtol=1e-6, atol=1e-12)
    np.testing.assert_array_equal(flat.restarts_converged, nested.restarts_converged)
    # The flat batch reads its torques back from the cost residual (unrefined statics):
    # within about 1e-8 N m of the nested batch's refined statics.
    assert set(flat_metrics) == {"l5s1_torque", "human_torque_norm"}
    for name in ("l5s1_torque", "human_torque_norm"):
        np.testing.assert_allclose(flat_metrics[name], nested_metrics[name], rtol=1e-7, atol=1e-7)


def test_coupled_lift_original_robot(human):
    robot, box = stickbot(), box_load()
    task = lifting_task(robot, human, box)
    data = PostureData(robot, human, box, jnp.asarray(1.0))
    sol = jax.jit(
        lambda k: solve_postures(
            task, data, k, restarts=2, settings=SolverSettings(outer_iterations=12, inner_iterations=10)
        )
    )(jax.random.PRNGKey(0))
    assert bool(sol.converged)
    res = jax.jit(lambda z: evaluate(task.scene, task.models(data), task.configurations(z, data.height)))(sol.z)
    assert float(res.residual) < 1e-8
    # the reported cost is the paper's weighted torque cost of that posture
    w = task.weights
    expected = w.robot * float(jnp.sum(res.torques("robot") ** 2)) + w.human * float(jnp.sum(res.torques("human") ** 2))
    assert float(sol.cost) == pytest.approx(expected, rel=1e-6)
    # The torque metrics read back from the cost residual (robot block first, then the
    # human's) equal those of a separate, refined statics evaluation.
    r, fast, full = jax.jit(
        lambda z: (lambda r: (r, residual_metrics(task, r), posture_metrics(task, z, data)))(
            task.residual_and_constraint(z, data)[0]
        )
    )(sol.z)
    assert set(fast) == {"robot_torque_norm", "human_torque_norm", "l5s1_torque"}
    for name, value in fast.items():
        assert float(value) == pytest.approx(float(full[name]), rel=1e-8, abs=1e-7), name
    assert task.weighs_every_agent
    unweighted = lifting_task(robot, human, box, weights=LiftingWeights(human=0.0))
    assert not unweighted.weighs_every_agent
    with pytest.raises(CodesignError, match="human"):
        unweighted.residual_torques(r)


def test_design_gradient_of_joint_problem_matches_finite_differences(human):
    space = stickbot_design_space()
    box = box_load()
    task = hardware_task(space, human, box, (0.9,))
    rng = np.random.default_rng(4)
    pi = jnp.asarray(rng.uniform(0.8, 1.2, space.size))
    zs = jnp.asarray(rng.normal(scale=0.05, size=task.posture.size))
    z0 = jnp.concatenate(
        [jnp.asarray([0.5, 0.0, 0.7, 0, 0, 0]), jnp.zeros(25), jnp.asarray([-0.5, 0, 1.0, 0, 0, 0]), jnp.zeros(33)]
    )
    x = jnp.concatenate([pi, z0 + zs])

    def objective(x):
        r, c = task.residual_and_constraint(x, (human, box))
        return jnp.sum(r * r) + jnp.sum(c * c)

    g = jax.jit(jax.grad(objective))(x)
    f = jax.jit(objective)
    eps = 1e-6
    for i in range(space.size):
        fd = (f(x.at[i].add(eps)) - f(x.at[i].add(-eps))) / (2 * eps)
        assert float(g[i]) == pytest.approx(float(fd), rel=1e-4, abs=1e-8)


def test_com_height_grows_with_leg_length():
    space = stickbot_design_space()
    base = float(com_height_zero(space.apply_model(space.default)))
    longer = float(com_height_zero(space.apply_model(space.vector({"thigh": 1.3, "shin": 1.3}))))
    assert longer > base + 0.05


def test_block_jacobian_of_joint_problem_equals_dense(human):
    """The joint problem's block Jacobian is jax.jacfwd's, with the L5-S1 requirement's penalty
    row active at the first height (limit 0) and inactive at the second (no limit)."""
    space = stickbot_design_space()
    box = box_load()
    task = hardware_task(space, human, box, (0.9, 1.1), l5s1_limits=(0.0, np.inf))
    rng = np.random.default_rng(5)
    x = jnp.asarray(
        np.concatenate([rng.uniform(0.8, 1.2, space.size), rng.normal(scale=0.1, size=2 * task.posture.size)])
    )
    x = x.at[space.size + 2].add(0.7).at[space.size + task.posture.size + 2].add(0.7)
    r, c, Jr, Jc = jax.jit(lambda x: task.residual_jacobian(x, (human, box)))(x)
    r_d, c_d, Jr_d, Jc_d = forward_mode(lambda x: task.residual_and_constraint(x, (human, box)))(x)
    np.testing.assert_allclose(r, r_d, rtol=1e-10, atol=1e-12)
    np.testing.assert_allclose(c, c_d, rtol=1e-10, atol=1e-12)
    np.testing.assert_allclose(Jr, Jr_d, rtol=1e-8, atol=1e-10)
    np.testing.assert_allclose(Jc, Jc_d, rtol=1e-8, atol=1e-10)
    m = r.shape[0] // 2  # rows per height (the CoM row last)
    assert m == 25 + 33 + 1 and float(r[m - 1]) > 0 and float(jnp.max(jnp.abs(Jr[m - 1]))) > 0
    assert float(r[2 * m - 1]) == 0.0 and float(jnp.max(jnp.abs(Jr[2 * m - 1]))) == 0.0


@pytest.mark.parametrize("agents", ["robot+human", "human", "robot"])
def test_structured_posture_jacobian_equals_forward_mode(human, agents):
    """The posture solver's Jacobian (per-agent tangents, implicit KKT tangent) is jax.jacfwd's."""
    robot = stickbot() if "robot" in agents else None
    hum = human if "human" in agents else None
    box = box_load()
    task = lifting_task(robot, hum, box)
    data = PostureData(robot, hum, box, jnp.asarray(1.05))
    rng = np.random.default_rng(11)
    zs = jnp.asarray(rng.normal(scale=0.15, size=(3, task.size)))
    check_structured_jacobian(task, data, zs)


def test_structured_posture_jacobian_equals_finite_differences(human):
    """Against central finite differences where the statics are well posed (four hands hold
    the box; with two point grasps the box's roll about the handle line is unbalanced and
    both Jacobians are those of the regularized answer)."""
    box = box_load()
    task = lifting_task(stickbot(), human, box)
    data = PostureData(stickbot(), human, box, jnp.asarray(1.05))
    rng = np.random.default_rng(11)
    zs = jnp.asarray(rng.normal(scale=0.15, size=(3, task.size)))
    Jr = jax.jit(lambda z: task.residual_jacobian(z, data)[2])(zs[0])[None]
    eps, k = 1e-6, 7
    e = jnp.zeros(task.size).at[k].set(eps)
    fd = jax.jit(
        lambda z: (
            (task.residual_and_constraint(z + e, data)[0] - task.residual_and_constraint(z - e, data)[0]) / (2 * eps)
        )
    )(zs[0])
    np.testing.assert_allclose(Jr[0, :, k], fd, rtol=1e-5, atol=1e-7)


def test_l5s1_requirement_rows_equal_forward_mode(human):
    """The L5-S1 requirement's penalty row and its structured gradient are jax.jacfwd's (hardware problem too)."""
    space = stickbot_design_space()
    box = box_load()
    rng = np.random.default_rng(12)
    task = lifting_task(stickbot(), human, box, l5s1_weight=1e14)
    data = PostureData(stickbot(), human, box, jnp.asarray(1.05), jnp.asarray(0.0))  # limit 0: always active
    z = jnp.asarray(rng.normal(scale=0.15, size=task.size))
    structured = jax.jit(task.residual_jacobian)  # one program for both bounds (data is an argument)
    r, _, Jr, _ = structured(z, data)
    r_d, _, Jr_d, _ = forward_mode(lambda z: task.residual_and_constraint(z, data))(z)
    assert r.shape[0] == 25 + 33 + 1 and float(r[-1]) > 0
    np.testing.assert_allclose(r, r_d, rtol=1e-6, atol=1e-9)
    np.testing.assert_allclose(Jr[-1], Jr_d[-1], rtol=1e-6, atol=1e-7 * float(jnp.max(jnp.abs(Jr_d[-1]))))
    # an inactive bound adds a zero row with a zero gradient
    free = data._replace(l5s1_limit=jnp.asarray(jnp.inf))
    r_f, _, Jr_f, _ = structured(z, free)
    assert float(r_f[-1]) == 0.0 and float(jnp.max(jnp.abs(Jr_f[-1]))) == 0.0
    # the joint design + postures problem's penalty rows: test_block_jacobian_of_joint_problem_equals_dense
    with pytest.raises(Exception, match="one bound per load height"):
        hardware_task(space, human, box, (0.9, 1.1), l5s1_limits=(1.0,))
    with pytest.raises(Exception, match=">= 0"):
        hardware_task(space, human, box, (0.9, 1.1), l5s1_limits=(1.0, -1.0))


def test_l5s1_requirement_bounds_the_solved_torque(human, human_task):
    """A posture solved under |L5-S1| <= limit meets the limit; the unconstrained solve does not."""
    _task, bar, run = human_task
    h = jnp.asarray([1.0])
    sol, metrics = run(h, jax.random.PRNGKey(3))
    free = abs(float(metrics["l5s1_torque"][0]))
    assert bool(sol.converged[0]) and free > 0.05
    limited = lifting_task(None, human, bar, weights=LiftingWeights(robot=0.0, human=1.0, com=0.0), l5s1_weight=1e4)
    limit = 0.5 * free
    data = PostureData(None, human, bar, h[0], jnp.asarray(limit))
    sol2 = jax.jit(lambda k: solve_postures(limited, data, k, restarts=3, settings=SETTINGS))(jax.random.PRNGKey(3))
    tau = float(posture_metrics(limited, sol2.z, data)["l5s1_torque"])
    assert bool(sol2.converged) and abs(tau) <= limit * 1.02, (free, tau)
