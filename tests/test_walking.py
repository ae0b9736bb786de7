"""Walking check: MJCF export, stacked MJX models, gait plan, rollouts (one shared compile)."""

from __future__ import annotations

import dataclasses
import functools

import jax
import jax.numpy as jnp
import mujoco
import numpy as np
import pytest

from codesign_jax import kinematics
from codesign_jax.errors import ConfigError, DesignError
from codesign_jax.model import index_model
from codesign_jax.walking import batch, gait, metrics, mjcf, rollout

DESIGN = np.array([1.2, 0.8, 1.3, 0.7, 1.1, 1.0, 0.9, 1.4])


def test_mjcf_round_trip_mass_and_com(design_space):
    model = design_space.apply_model(DESIGN)
    xml = mjcf.to_xml(model)
    mj = mujoco.MjModel.from_xml_string(xml)  # plain MuJoCo, from the exported text
    lay = mjcf.layout(model, mj)
    rng = np.random.default_rng(0)
    q = np.array(model.neutral())
    quat = rng.normal(size=4)
    q[:3], q[3:7] = [0.1, -0.2, 0.7], quat / np.linalg.norm(quat)
    q[7:] = np.clip(rng.uniform(-0.4, 0.4, 25), model.params.lower, model.params.upper)
    d = mujoco.MjData(mj)
    d.qpos[:7], d.qpos[list(lay.qpos_joint)] = q[:7], q[7:]
    mujoco.mj_forward(mj, d)
    kin = kinematics.forward_kinematics(model, jnp.asarray(q))
    # the XML prints about 6 significant digits
    np.testing.assert_allclose(mj.body_subtreemass[0], float(model.total_mass()), rtol=1e-5)
    np.testing.assert_allclose(d.subtree_com[0], np.asarray(kinematics.center_of_mass(model, kin)), atol=1e-5)
    for frame in ("l_sole", "r_hand_frame"):
        body = mujoco.mj_name2id(mj, mujoco.mjtObj.mjOBJ_BODY, frame)
        np.testing.assert_allclose(d.xpos[body], np.asarray(kin.p[model.topology.link_index(frame)]), atol=1e-5)
    # only the two foot boxes collide, and only with the floor
    colliding = [g for g in range(mj.ngeom) if mj.geom_contype[g] or mj.geom_conaffinity[g]]
    assert sorted(colliding) == sorted([0, *lay.foot_geoms])


def test_stacked_fields_are_each_variants_own(design_space):
    models = design_space.apply_model(np.stack([design_space.default, DESIGN]))
    mjs = [mjcf.compile_model(index_model(models, i)) for i in range(2)]
    stacked = batch.stack([batch.put(m) for m in mjs])
    fields = (
        "body_mass",
        "body_subtreemass",
        "body_invweight0",
        "dof_invweight0",
        "dof_M0",
        "actuator_acc0",
        "geom_size",
        "body_pos",
        "stat.meaninertia",
    )
    import operator

    for f in fields:
        get = lambda m, f=f: np.asarray(operator.attrgetter(f)(m))  # noqa: E731
        own = [get(batch.put(m)) for m in mjs]
        both = get(stacked)
        assert not np.allclose(own[0], own[1]), f"{f} should differ between the designs"
        for i in range(2):
            np.testing.assert_allclose(both[i], own[i], rtol=1e-12, err_msg=f)


def test_stack_rejects_other_structure(robot):
    from codesign_jax.errors import ModelError
    from codesign_jax.robots import stickbot

    a = batch.put(mjcf.compile_model(robot))
    b = batch.put(mjcf.compile_model(stickbot(("l_knee", "r_knee"))))
    with pytest.raises(ModelError, match="static fields"):
        batch.stack([a, b])


def test_dcm_plan_closed_form():
    jax.config.update("jax_enable_x64", True)
    cfg = gait.GaitConfig(n_steps=3)
    plan = gait.make_plan(cfg, 0.2, 0.8, jnp.array([0.07, -0.07]), 0.5, 0.6)
    ts = jnp.linspace(0.01, float(cfg.duration(0.8)) - 0.01, 400)
    xi, xi_dot, r = jax.vmap(lambda t: gait.dcm_reference(plan, t))(ts)
    # xi_dot = omega (xi - r) by construction; check it against a finite difference
    h = 1e-6
    fd = (
        jax.vmap(lambda t: gait.dcm_reference(plan, t + h)[0])(ts)
        - jax.vmap(lambda t: gait.dcm_reference(plan, t - h)[0])(ts)
    ) / (2 * h)
    np.testing.assert_allclose(fd, xi_dot, atol=1e-5)
    # continuous across segment boundaries and ends on the final ZMP (feet together at (N-1) L)
    np.testing.assert_allclose(np.abs(np.diff(np.asarray(xi), axis=0)).max(), 0.0, atol=0.02)
    np.testing.assert_allclose(np.asarray(xi[-1]), [0.4, 0.0], atol=2e-3)
    feet, _, _ = gait.foot_references(plan, ts[-1])
    np.testing.assert_allclose(np.asarray(feet[:, 0]), [0.4, 0.4], atol=1e-9)


def test_bad_inputs_fail_before_simulation(design_space):
    cfg = rollout.WalkConfig()
    with pytest.raises(DesignError, match="shin"):
        metrics.check_inputs(design_space, DESIGN * np.array([1, 1, 1, 5, 1, 1, 1, 1]), 0.1, 1.0, cfg)
    with pytest.raises(ConfigError, match="duration"):
        metrics.check_inputs(design_space, DESIGN, 0.1, 0.0, cfg)
    with pytest.raises(ConfigError, match="reach"):
        metrics.check_inputs(design_space, DESIGN, 2.0, 1.0, cfg)


# ---- rollouts: one compile for all of them ---------------------------------------------

SHORT = rollout.WalkConfig(gait=gait.GaitConfig(n_steps=2, t_stand=0.2, t_shift=0.5, t_final=0.5, t_hold=0.2))


@pytest.fixture(scope="module")
def rollouts(design_space):
    wide = design_space.with_bounds(0.1, 4.0)
    absurd = wide.vector({"shin": 0.2, "thigh": 0.2, "chest": 4.0, "torso_1": 4.0, "torso_2": 4.0, "root_link": 3.0})
    b = rollout.prepare(wide.apply_model(np.stack([wide.default, absurd])), SHORT)
    # (design, L, T): stand still, a short conservative walk, the absurd design standing;
    # in chunks of 2 (the last one padded), so one compiled shape serves every rollout here
    out = rollout.simulate(b, [0, 0, 1], [0.0, 0.1, 0.0], [0.8, 0.8, 0.8], SHORT, chunk=2)
    res = metrics.summarize(out)
    res["_batch"] = b
    return res


def test_chunked_rollouts_keep_order(rollouts):
    # the same rollouts called in one piece of the chunk's shape: equal rows, in the same order
    b = rollouts["_batch"]
    whole = metrics.summarize(rollout.simulate(b, [1, 0], [0.0, 0.1], [0.8, 0.8], SHORT))
    for key in ("distance", "com_rms", "torque_mean", "min_base_height"):
        np.testing.assert_allclose(whole[key], rollouts[key][[2, 1]], rtol=1e-9, atol=1e-12, err_msg=key)
    with pytest.raises(ValueError, match="one length"):
        rollout.simulate(b, [0, 1], [0.0], [0.8, 0.8], SHORT)


def test_standing_robot_stays_up(rollouts):
    # L = 0: stepping in place; the IK runs open loop on the feet, so feet may slip a few cm
    assert not rollouts["fell"][0] and not rollouts["nonfinite"][0]
    assert rollouts["min_base_height"][0] > 0.95 * rollouts["base_height"][0]
    assert rollouts["com_rms"][0] < 0.03 and rollouts["foot_error"][0] < 0.08
    assert abs(rollouts["distance"][0]) < 0.08


def test_short_walk_does_not_fall(rollouts):
    assert rollouts["walks"][1], {k: v[1] for k, v in rollouts.items()}
    assert 0.75 * rollouts["planned_distance"][1] < rollouts["distance"][1] < 1.5 * rollouts["planned_distance"][1]
    assert np.isfinite(rollouts["energy_per_m"][1]) and rollouts["torque_peak"][1] > rollouts["torque_mean"][1] > 0


def test_absurd_design_is_reported_fallen(rollouts):
    assert rollouts["fell"][2] and not rollouts["walks"][2]
    assert all(np.isfinite(rollouts[k][2]) for k in ("com_rms", "torque_mean", "distance"))


def test_walk_config_is_a_static_argument_compared_by_value():
    """Rollout programs are compiled per configuration (a static argument): an equal configuration
    built anew reuses the program, a changed field compiles another."""
    same, other = dataclasses.replace(SHORT), dataclasses.replace(SHORT, fall_fraction=0.5)
    assert same == SHORT and hash(same) == hash(SHORT) and other != SHORT
    traced = []

    @functools.partial(jax.jit, static_argnums=0)
    def scaled(cfg, x):
        traced.append(cfg)
        return x * cfg.fall_fraction

    values = [float(scaled(c, 2.0)) for c in (SHORT, same, other)]
    assert traced == [SHORT, other] and values == [2.0 * SHORT.fall_fraction] * 2 + [1.0]
