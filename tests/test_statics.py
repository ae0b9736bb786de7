"""Coupled statics: fast path vs N_Lambda vs pinocchio + numpy, physical properties, gradients, bad input.

Random joint angles are fine for the equality tests: the formulas do not need
the kinematic loops (feet on the ground, hands on the handles) to be closed.
"""

from __future__ import annotations

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from statics_helpers import (
    mirror_pairs,
    mirror_symmetric_configuration,
    paper_models,
    random_configuration,
    random_designs,
)

from codesign_jax.kinematics import center_of_mass, forward_kinematics
from codesign_jax.model import Model
from codesign_jax.statics import GroundContact, Scene, SceneError, evaluate, lifting_scene
from codesign_jax.statics.batch import with_load_mass
from codesign_jax.statics.scene import Agent, GraspContact

BATCH = 24


@pytest.fixture(scope="module")
def setup():
    robot, human, box, space = paper_models()
    scene = lifting_scene(robot, human, box)

    def both(pi, q, gravity, load_mass):
        models = {
            "robot": Model(robot.topology, space.apply(pi)),
            "human": human,
            "load": with_load_mass(box, load_mass),
        }
        fast = evaluate(scene, models, q, gravity=gravity)
        ref = evaluate(scene, models, q, method="nlambda", gravity=gravity)
        return fast, ref

    vmapped = jax.jit(jax.vmap(both, in_axes=(0, 0, None, 0)))

    def fn(pis, qs, gravity, load_mass=None):
        # Every call is padded to one batch size so that the function compiles once.
        n = pis.shape[0]
        masses = jnp.asarray(jnp.full(n, float(box.total_mass())) if load_mass is None else load_mass, jnp.float64)
        pad = lambda x: jnp.concatenate([x, jnp.repeat(x[-1:], BATCH - n, 0)])  # noqa: E731
        out = vmapped(pad(pis), {k: pad(v) for k, v in qs.items()}, gravity, pad(masses))
        return jax.tree_util.tree_map(lambda x: x[:n], out)

    return robot, human, box, space, scene, fn


def _samples(robot, human, box, space, n, seed):
    rng = np.random.default_rng(seed)
    qs = {
        "robot": random_configuration(robot, rng, (n,)),
        "human": random_configuration(human, rng, (n,)),
        "load": random_configuration(box, rng, (n,)),
    }
    return random_designs(space, rng, n), qs


def _rel(a, b):
    return float(jnp.max(jnp.linalg.norm(a - b, axis=-1) / jnp.linalg.norm(b, axis=-1)))


def test_fast_equals_nlambda_random_postures_and_designs(setup):
    robot, human, box, space, scene, fn = setup
    pis, qs = _samples(robot, human, box, space, 8, 0)
    fast, ref = fn(pis, qs, jnp.array([0.0, 0.0, -9.81]))
    assert fast.tau.shape == (8, robot.topology.num_dofs + human.topology.num_dofs)
    # The claim in README.md and docs/statics.md: 5e-12 relative in float64 (1.0e-12 measured).
    assert _rel(fast.tau, ref.tau) < 5e-12
    assert _rel(fast.f, ref.f) < 5e-12
    assert float(jnp.max(fast.residual)) <= 1e-9
    assert float(jnp.max(ref.residual)) <= 1e-9
    assert not bool(jnp.any(fast.rank_deficient)) and not bool(jnp.any(ref.rank_deficient))
    # The equilibrium of every free body holds: the load's gravity is carried by the four hands.
    hands = sum(fast.wrench(f"{a}_{s}_hand") for a in ("robot", "human") for s in ("left", "right"))
    np.testing.assert_allclose(hands[:, 2], -float(box.total_mass()) * 9.81, rtol=1e-10)


def test_explicit_inverses_and_triangular_solves_agree(setup):
    """Both ways of applying the KKT factors (GPU and CPU defaults) give the same torques and tangents."""
    from codesign_jax.statics.scene import assemble
    from codesign_jax.statics.torques import fast_torques

    robot, human, box, space, scene, _fn = setup
    pis, qs = _samples(robot, human, box, space, 1, 3)
    models = {"robot": Model(robot.topology, space.apply(pis[0])), "human": human, "load": box}
    q = {k: v[0] for k, v in qs.items()}
    asm = assemble(scene, models, q)
    u, a = scene.layout.unactuated, scene.layout.actuated

    def tau(g, Q, inverse):
        return fast_torques(g, Q, u, a, inverse=inverse).tau

    rng = np.random.default_rng(4)
    dg, dQ = jnp.asarray(rng.normal(size=asm.g.shape)), jnp.asarray(rng.normal(size=asm.Q.shape))
    t1, d1 = jax.jvp(lambda g, Q: tau(g, Q, True), (asm.g, asm.Q), (dg, dQ))
    t2, d2 = jax.jvp(lambda g, Q: tau(g, Q, False), (asm.g, asm.Q), (dg, dQ))
    t3, d3 = jax.jvp(lambda g, Q: tau(g, Q, "sweep"), (asm.g, asm.Q), (dg, dQ))
    assert _rel(t1, t2) < 1e-10 and _rel(t3, t2) < 1e-10
    assert _rel(d1, d2) < 1e-8 and _rel(d3, d2) < 1e-8
    with pytest.raises(ValueError, match="inverse"):
        tau(asm.g, asm.Q, "lu")


def test_sweep_inverse_matches_numpy_and_cholesky_pivots():
    from codesign_jax.statics.torques import sweep_inverse

    rng = np.random.default_rng(7)
    X = rng.normal(size=(40, 36))
    A = X.T @ X + 1e-3 * np.eye(36)  # SPD, condition number ~1e5
    inv, piv = jax.jit(sweep_inverse)(jnp.asarray(A))
    ref = np.linalg.inv(A)
    assert np.linalg.norm(np.asarray(inv) - ref) <= 1e-9 * np.linalg.norm(ref)
    np.testing.assert_allclose(np.asarray(piv), np.diag(np.linalg.cholesky(A)) ** 2, rtol=1e-9)
    # batched, as the fast path uses it under vmap
    inv_b, _ = jax.vmap(sweep_inverse)(jnp.stack([jnp.asarray(A), 2.0 * jnp.asarray(A)]))
    np.testing.assert_allclose(np.asarray(inv_b[1]), ref / 2.0, rtol=1e-8, atol=1e-12)


def test_nlambda_eigh_equals_svd_random_postures_and_designs(setup):
    """The Jordan-Wielandt eigh pseudo-inverses (the accelerators' default) give the SVD path's answer."""
    from codesign_jax.statics.evaluate import solve_assembly
    from codesign_jax.statics.scene import assemble

    robot, human, box, space, scene, _fn = setup
    pis, qs = _samples(robot, human, box, space, 8, 0)

    @jax.jit
    @jax.vmap
    def run(pi, q):
        models = {"robot": Model(robot.topology, space.apply(pi)), "human": human, "load": box}
        asm = assemble(scene, models, q, mass_matrix=True)
        solve = lambda **o: solve_assembly(scene, asm.g, asm.Q, asm.M, **o)  # noqa: E731
        return solve(), solve(method="nlambda", decomposition="svd"), solve(method="nlambda", decomposition="eigh")

    fast, svd, eigh = run(pis, qs)
    # measured: 8e-15 relative (tau and f), float64
    assert _rel(eigh.tau, svd.tau) < 1e-12 and _rel(eigh.f, svd.f) < 1e-12
    assert _rel(eigh.tau, fast.tau) < 5e-12 and _rel(eigh.f, fast.f) < 5e-12
    np.testing.assert_allclose(eigh.rank_ratio, svd.rank_ratio, rtol=1e-10)
    assert float(jnp.max(eigh.residual)) <= 1e-9 and not bool(jnp.any(eigh.rank_deficient))


def _penrose_errors(A, P):
    """Relative errors of the four Moore-Penrose conditions of ``P = A^+``."""
    A, P = np.asarray(A), np.asarray(P)
    scale = np.linalg.norm(A) * np.linalg.norm(P)
    return (
        np.linalg.norm(A @ P @ A - A) / (np.linalg.norm(A) * scale),
        np.linalg.norm(P @ A @ P - P) / (np.linalg.norm(P) * scale),
        np.linalg.norm((A @ P).T - A @ P) / scale,
        np.linalg.norm((P @ A).T - P @ A) / scale,
    )


def test_jordan_wielandt_pinv_matches_svd_pinv():
    from codesign_jax.statics.pinv import jw_pinv

    rng = np.random.default_rng(11)
    pinv = jax.jit(jw_pinv, static_argnums=1)
    low_rank = rng.normal(size=(40, 9)) @ rng.normal(size=(9, 30))  # rank 9 of 30
    dup = rng.normal(size=(12, 50))
    dup = np.concatenate([dup, dup[:3]])  # duplicated rows, as duplicated contacts
    for A in (rng.normal(size=(76, 58)), rng.normal(size=(36, 76)), low_rank, dup, np.ones((5, 7))):
        P, s = pinv(jnp.asarray(A), 1e-10)
        ref = np.linalg.pinv(A, rcond=1e-10)
        assert np.linalg.norm(np.asarray(P) - ref) <= 1e-12 * np.linalg.norm(ref), A.shape
        np.testing.assert_allclose(np.asarray(P), np.asarray(jnp.linalg.pinv(jnp.asarray(A), rtol=1e-10)), atol=1e-12)
        assert max(_penrose_errors(A, P)) < 1e-13, A.shape
        sv = np.linalg.svd(A, compute_uv=False)
        np.testing.assert_allclose(np.asarray(s), sv, rtol=0, atol=1e-13 * sv[0])
    # pinv(0) = 0 (no NaN), and empty shapes (no contacts)
    for shape in ((3, 4), (4, 3)):
        P, s = pinv(jnp.zeros(shape), 1e-10)
        assert P.shape == shape[::-1] and not np.any(np.asarray(P)) and not np.any(np.asarray(s))
    P, s = pinv(jnp.zeros((5, 0)), 1e-10)
    assert P.shape == (0, 5) and s.shape == (0,)
    # tangents: Golub-Pereyra, as jnp.linalg.pinv's; singular values as the SVD's
    A, dA = jnp.asarray(rng.normal(size=(9, 6))), jnp.asarray(rng.normal(size=(9, 6)))
    (_, _), (dP, ds) = jax.jvp(lambda A: jw_pinv(A, 1e-10), (A,), (dA,))
    _, dP_ref = jax.jvp(lambda A: jnp.linalg.pinv(A, rtol=1e-10), (A,), (dA,))
    _, ds_ref = jax.jvp(lambda A: jnp.linalg.svd(A, compute_uv=False), (A,), (dA,))
    np.testing.assert_allclose(np.asarray(dP), np.asarray(dP_ref), atol=1e-12)
    np.testing.assert_allclose(np.asarray(ds), np.asarray(ds_ref), atol=1e-12)


def test_matches_pinocchio_numpy_reference(setup):
    import pinocchio  # noqa: F401

    from codesign_jax.statics.reference import PinocchioScene

    robot, human, box, space, scene, fn = setup
    pis, qs = _samples(robot, human, box, space, 3, 1)
    fast, _ = fn(pis, qs, jnp.array([0.0, 0.0, -9.81]))
    for i in range(3):
        models = {"robot": space.apply_model(pis[i]), "human": human, "load": box}
        ps = PinocchioScene(scene, models)
        taus, f = ps.solve({k: np.asarray(v[i]) for k, v in qs.items()})
        for agent in ("robot", "human"):
            ours = np.asarray(fast.torques(agent)[i])
            assert np.linalg.norm(ours - taus[agent]) <= 1e-8 * np.linalg.norm(taus[agent]), agent
        np.testing.assert_allclose(np.asarray(fast.f[i]), f, rtol=0, atol=1e-8 * np.linalg.norm(f))


def test_zero_gravity_gives_zero_torque(setup):
    robot, human, box, space, scene, fn = setup
    pis, qs = _samples(robot, human, box, space, 2, 2)
    fast, ref = fn(pis, qs, jnp.zeros(3))
    for r in (fast, ref):
        assert float(jnp.max(jnp.abs(r.tau))) < 1e-12
        assert float(jnp.max(jnp.abs(r.f))) < 1e-12
        assert not bool(jnp.any(jnp.isnan(r.foot_wrench)))


def test_torque_linear_in_load_mass(setup):
    robot, human, box, space, scene, fn = setup
    pis, qs = _samples(robot, human, box, space, 1, 3)
    masses = jnp.array([0.0, 2.5, 5.0, 12.5])
    fast, ref = fn(
        jnp.repeat(pis, 4, 0), {k: jnp.repeat(v, 4, 0) for k, v in qs.items()}, jnp.array([0.0, 0.0, -9.81]), masses
    )
    # A massless load has no mass matrix to invert: the N_Lambda formula needs M > 0, the fast path does not.
    np.testing.assert_allclose(fast.tau[1:], ref.tau[1:], rtol=0, atol=1e-8 * float(jnp.max(jnp.abs(ref.tau[1:]))))
    tau = fast.tau
    slope = (tau[1] - tau[0]) / 2.5
    for k in (2, 3):
        np.testing.assert_allclose(tau[k], tau[0] + masses[k] * slope, rtol=0, atol=1e-9 * float(jnp.max(jnp.abs(tau))))
    assert float(jnp.linalg.norm(slope)) > 1.0  # the load does load the joints


def test_human_alone_standing_symmetric_gives_mirror_torques():
    from codesign_jax.robots.human import generate_human

    human = generate_human(1.75, 70.0, dtype=np.float64)
    scene = lifting_scene(None, human, None)
    assert [c.name for c in scene.contacts] == ["human_left_foot", "human_right_foot"]
    rng = np.random.default_rng(4)
    topo = human.topology
    run = jax.jit(lambda q: evaluate(scene, {"human": human}, {"human": q}))
    for _ in range(2):
        q = mirror_symmetric_configuration(human, rng)
        res = run(q)
        tau = np.asarray(res.torques("human"))
        pairs = mirror_pairs(topo)
        assert len(pairs) == 14
        for d, r, sign in pairs:
            assert abs(tau[r] - sign * tau[d]) <= 1e-9 * np.abs(tau).max(), (topo.dof_names[d], tau[d], tau[r])
        assert np.abs(tau).max() > 1.0
        # Foot wrenches mirror too: force (Fx, -Fy, Fz), moment (-Mx, My, -Mz) (a pseudo-vector).
        wl, wr = np.asarray(res.wrench("human_left_foot")), np.asarray(res.wrench("human_right_foot"))
        np.testing.assert_allclose(wr, wl * np.array([1, -1, 1, -1, 1, -1]), atol=1e-9 * np.abs(wl).max())
        assert float(res.residual) < 1e-9


def test_single_foot_cop_is_com_projection():
    """Standing on one foot, the centre of pressure lies on the vertical through the CoM."""
    robot, *_ = paper_models()
    scene = Scene((Agent("robot", robot.topology),), (GroundContact("foot", "robot", "l_sole", (0.2, 0.117)),))
    rng = np.random.default_rng(5)
    q = random_configuration(robot, rng, spread=0.3)
    res = jax.jit(lambda q: evaluate(scene, {"robot": robot}, {"robot": q}))(q)
    kin = forward_kinematics(robot, q)
    c = np.asarray(center_of_mass(robot, kin))
    i = robot.topology.link_index("l_sole")
    R, o = np.asarray(kin.R[i]), np.asarray(kin.p[i])
    n = R[:, 2]
    p = c + np.array([0.0, 0.0, (o - c) @ n / n[2]])
    np.testing.assert_allclose(np.asarray(res.cop("foot")), (R.T @ (p - o))[:2], atol=1e-10)
    np.testing.assert_allclose(
        np.asarray(res.wrench("foot"))[:3], [0.0, 0.0, float(robot.total_mass()) * 9.81], atol=1e-9
    )
    np.testing.assert_allclose(float(res.normal_force("foot")), float(robot.total_mass()) * 9.81 * n[2], rtol=1e-12)


def test_accessors_by_name(setup):
    robot, human, box, space, scene, fn = setup
    pis, qs = _samples(robot, human, box, space, 2, 6)
    fast, _ = fn(pis, qs, jnp.array([0.0, 0.0, -9.81]))
    ht = fast.torques("human")
    assert ht.shape == (2, human.topology.num_dofs)
    np.testing.assert_array_equal(fast.l5s1_torque, ht[:, human.topology.dof_index("jL5S1_roty")])
    np.testing.assert_allclose(fast.torque_norm("robot"), jnp.linalg.norm(fast.torques("robot"), axis=-1))
    assert fast.wrench("robot_left_foot").shape == (2, 6) and fast.wrench("human_right_hand").shape == (2, 3)
    assert fast.cop("human_left_foot").shape == (2, 2)
    one = jax.tree_util.tree_map(lambda x: x[0], fast)
    s = one.summary()
    assert set(s) == {"robot_torque_norm", "human_torque_norm", "l5s1_torque", "residual"}
    with pytest.raises(SceneError, match="load"):
        fast.torques("load")
    with pytest.raises(SceneError, match="not a ground contact"):
        fast.cop("robot_left_hand")
    with pytest.raises(SceneError, match="no contact 'nope'"):
        fast.wrench("nope")


def test_gradients_match_finite_differences(setup):
    robot, human, box, space, scene, _ = setup
    rng = np.random.default_rng(7)
    q0 = {
        "robot": random_configuration(robot, rng, spread=0.5),
        "human": random_configuration(human, rng, spread=0.5),
        "load": random_configuration(box, rng),
    }
    pi0 = jnp.asarray(rng.uniform(0.8, 1.2, size=space.size))

    def cost(pi, sr, sh):
        q = dict(q0, robot=q0["robot"].at[7:].set(sr), human=q0["human"].at[7:].set(sh))
        res = evaluate(scene, {"robot": Model(robot.topology, space.apply(pi)), "human": human, "load": box}, q)
        return res.l5s1_torque + 1e-3 * jnp.sum(res.tau**2)

    args = (pi0, q0["robot"][7:], q0["human"][7:])
    grads = jax.jit(jax.grad(cost, argnums=(0, 1, 2)))(*args)
    _, _, _, _, _, fn = setup
    h = 1e-6
    picks = ((0, [0, 3, 7]), (1, [0, 5, 16]), (2, [4, 10, 30]))
    points = []
    for which, idx in picks:
        for j in idx:
            for sign in (1.0, -1.0):
                p = list(args)
                p[which] = args[which].at[j].add(sign * h)
                points.append(p)
    # Finite differences through the shared (already compiled) batched evaluation.
    stacked = [jnp.stack([p[k] for p in points]) for k in range(3)]
    n = len(points)
    qs = {
        "robot": jnp.tile(q0["robot"], (n, 1)).at[:, 7:].set(stacked[1]),
        "human": jnp.tile(q0["human"], (n, 1)).at[:, 7:].set(stacked[2]),
        "load": jnp.tile(q0["load"], (n, 1)),
    }
    fast, _ = fn(stacked[0], qs, jnp.array([0.0, 0.0, -9.81]))
    values = fast.l5s1_torque + 1e-3 * jnp.sum(fast.tau**2, axis=-1)
    k = 0
    for which, idx in picks:
        for j in idx:
            fd = (values[k] - values[k + 1]) / (2 * h)
            k += 2
            g = grads[which][j]
            assert abs(float(fd - g)) <= 1e-6 * max(1.0, abs(float(g))), (which, j, float(fd), float(g))


def test_duplicate_contact_gives_min_norm_answer_and_flag(setup):
    robot, human, box, space, scene, _ = setup
    dup = dataclasses.replace(
        scene, contacts=scene.contacts + (GroundContact("robot_left_foot_again", "robot", "l_sole"),)
    )
    rng = np.random.default_rng(8)
    q = {
        "robot": random_configuration(robot, rng),
        "human": random_configuration(human, rng),
        "load": random_configuration(box, rng),
    }
    models = {"robot": robot, "human": human, "load": box}

    @jax.jit
    def run(q):
        nl = lambda d: evaluate(dup, models, q, method="nlambda", decomposition=d)  # noqa: E731
        return evaluate(scene, models, q), evaluate(dup, models, q), nl("svd"), nl("eigh")

    base, *dups = run(q)
    svd, eigh = dups[1:]
    assert _rel(eigh.tau, svd.tau) < 1e-12 and _rel(eigh.f, svd.f) < 1e-12
    for method, res in zip(("fast", "nlambda svd", "nlambda eigh"), dups):
        assert bool(res.rank_deficient), method
        assert not bool(jnp.any(jnp.isnan(res.tau))) and not bool(jnp.any(jnp.isnan(res.f)))
        # The same torques; the foot wrench split equally between the two copies (minimum norm).
        np.testing.assert_allclose(res.tau, base.tau, rtol=0, atol=1e-8 * float(jnp.max(jnp.abs(base.tau))))
        w = base.wrench("robot_left_foot")
        np.testing.assert_allclose(res.wrench("robot_left_foot"), w / 2, atol=1e-6 * float(jnp.max(jnp.abs(w))))
        np.testing.assert_allclose(res.wrench("robot_left_foot_again"), w / 2, atol=1e-6 * float(jnp.max(jnp.abs(w))))
        assert float(res.residual) < 1e-8


def test_load_held_at_one_point_is_flagged_not_nan(setup):
    robot, human, box, *_ = setup
    scene = lifting_scene(robot, None, box)
    one_hand = dataclasses.replace(scene, contacts=tuple(c for c in scene.contacts if c.name != "robot_right_hand"))
    rng = np.random.default_rng(9)
    q = {"robot": random_configuration(robot, rng), "load": random_configuration(box, rng)}
    res = jax.jit(lambda q: evaluate(one_hand, {"robot": robot, "load": box}, q))(q)
    assert bool(res.rank_deficient)
    assert np.all(np.isfinite(np.asarray(res.tau))) and np.all(np.isfinite(np.asarray(res.f)))
    assert float(res.residual) > 1e-3  # no static solution: a point grasp cannot hold the box's moment


def test_bad_input_errors(setup):
    robot, human, box, *_ = setup
    with pytest.raises(SceneError, match=r"agent 'robot' .* has no frame 'l_soul'.*did you mean 'l_sole'"):
        Scene((Agent("robot", robot.topology),), (GroundContact("foot", "robot", "l_soul"),))
    with pytest.raises(SceneError, match="load 'box'.*agents"):
        Scene(
            (Agent("robot", robot.topology),),
            (GraspContact("hand", "robot", "l_hand_frame", "box", "handle_robot_left"),),
        )
    with pytest.raises(SceneError, match="no frame 'handle_x'"):
        Scene(
            (Agent("robot", robot.topology), Agent("load", box.topology, False)),
            (GraspContact("hand", "robot", "l_hand_frame", "load", "handle_x"),),
        )
    with pytest.raises(SceneError, match="dim must be 3"):
        Scene(
            (Agent("robot", robot.topology), Agent("load", box.topology, False)),
            (GraspContact("hand", "robot", "l_hand_frame", "load", "handle_robot_left", dim=4),),
        )
    with pytest.raises(SceneError, match="duplicate contact names"):
        Scene(
            (Agent("robot", robot.topology),),
            (GroundContact("foot", "robot", "l_sole"), GroundContact("foot", "robot", "r_sole")),
        )
    with pytest.raises(SceneError, match="human frame|no frame 'LeftSole'"):
        lifting_scene(robot, box, None)
    scene = lifting_scene(robot, human, box)
    models = {"robot": robot, "human": human, "load": box}
    q = {k: m.neutral() for k, m in models.items()}
    with pytest.raises(SceneError, match=r"missing \['load'\]"):
        evaluate(scene, {"robot": robot, "human": human}, q)
    with pytest.raises(SceneError, match="agent 'human': model 'stickbot' has a different topology"):
        evaluate(scene, dict(models, human=robot), q)
    with pytest.raises(SceneError, match="agent 'load': configuration has shape"):
        evaluate(scene, models, dict(q, load=jnp.zeros(6)))
    with pytest.raises(SceneError, match="unknown statics method"):
        evaluate(scene, models, q, method="svd")
    with pytest.raises(ValueError, match="decomposition"):
        evaluate(scene, models, q, method="nlambda", decomposition="qr")
    assert hash(scene) == hash(lifting_scene(robot, human, box))
