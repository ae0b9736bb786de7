"""Left-right mirror symmetry: joint pairing, mirrored postures have the same statics, symmetric restarts."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from codesign_jax.robots import box_load, generate_human, stickbot
from codesign_jax.tasks.ergonomics import human_only_task
from codesign_jax.tasks.lifting import PostureData, lifting_task, nominal_posture
from codesign_jax.tasks.posture_solve import posture_starts
from codesign_jax.tasks.symmetry import joint_mirror, posture_mirror


@pytest.fixture(scope="module")
def human():
    return generate_human(1.76, 79.4)


def test_human_joints_pair_left_with_right(human):
    mirror = joint_mirror(human)
    names = human.topology.dof_names
    assert mirror is not None
    np.testing.assert_array_equal(mirror.perm[mirror.perm], np.arange(len(names)))
    for i, j in enumerate(mirror.perm):
        expected = names[i].replace("Right", "@").replace("Left", "Right").replace("@", "Left")
        assert names[j] == expected, (names[i], names[j])


def test_robot_midline_roll_and_yaw_mirror_to_minus_themselves():
    mirror = joint_mirror(stickbot())
    names = stickbot().topology.dof_names
    assert mirror is not None
    sign = dict(zip(names, mirror.sign))
    assert sign["torso_roll"] == -1 and sign["torso_yaw"] == -1 and sign["torso_pitch"] == 1
    assert names[mirror.perm[names.index("r_knee")]] == "l_knee"


def test_model_without_a_mirror_joint_is_not_symmetric(human):
    # move the right shoulder 3 cm forward: the left one no longer has a mirror partner
    i = human.topology.dof_links[human.topology.dof_index("jRightShoulder_rotx")]
    shifted = human.replace_params(joint_pos=human.params.joint_pos.at[i, 0].add(0.03))
    assert joint_mirror(shifted) is None
    assert posture_mirror([stickbot(), shifted]) is None
    assert lifting_task(None, shifted, box_load()).mirror is None


def test_mirrored_posture_has_the_same_torques_and_constraints(human):
    """Statics of a random posture and of its mirror image: the same cost, mirrored torques,
    the same constraint residuals up to the left/right order (independent of the pairing's
    derivation: the statics know nothing of it)."""
    task, bar = human_only_task(human)
    data = PostureData(None, human, bar, jnp.asarray(1.0))
    rng = np.random.default_rng(3)
    z = jnp.asarray(rng.uniform(task.lower, task.upper) * 0.3)
    z = z.at[:3].set(jnp.asarray([-0.5, 0.1, 0.95]))

    @jax.jit
    def run(z):
        cost, c = task.cost_and_constraint(z, data)
        return cost, c, task.statics(z, data).torques("human")

    cost, c, tau = run(z)
    cost_m, c_m, tau_m = run(task.mirror.apply(z))
    assert float(cost_m) == pytest.approx(float(cost), rel=1e-9)
    np.testing.assert_allclose(np.sort(np.abs(c_m)), np.sort(np.abs(c)), rtol=1e-9, atol=1e-12)
    joints = joint_mirror(human)
    np.testing.assert_allclose(tau_m, joints.apply(np.asarray(tau)), rtol=1e-7, atol=1e-7 * float(jnp.abs(tau).max()))


def test_symmetric_restarts_are_mirror_images_of_themselves(human):
    task = lifting_task(stickbot(), human, box_load())
    data = PostureData(stickbot(), human, box_load(), jnp.asarray(1.0))
    z0 = np.asarray(jax.jit(lambda: nominal_posture(task, data))())
    np.testing.assert_allclose(task.mirror.apply(z0), z0, atol=1e-12)
    starts = jax.jit(lambda k: posture_starts(task, data, k, 5))(jax.random.PRNGKey(0))
    plain = jax.jit(lambda k: posture_starts(task, data, k, 5, symmetric=False))(jax.random.PRNGKey(0))
    np.testing.assert_allclose(task.mirror.apply(np.asarray(starts)), starts, atol=1e-12)
    assert np.all(np.asarray(starts) >= task.lower) and np.all(np.asarray(starts) <= task.upper)
    assert np.abs(task.mirror.apply(np.asarray(plain)) - np.asarray(plain))[1:].max() > 0.05
    assert np.abs(np.asarray(starts) - z0).max() > 0.05  # they do perturb


def test_zero_configuration_frames_equal_forward_kinematics(human):
    from codesign_jax.kinematics import forward_kinematics
    from codesign_jax.tasks.symmetry import _zero_configuration_frames

    for model in (stickbot(), human):
        D = model.topology.num_dofs
        q = jnp.concatenate([jnp.zeros(3), jnp.asarray([1.0, 0.0, 0.0, 0.0]), jnp.zeros(D)])
        kin = jax.jit(forward_kinematics)(model, q)
        R, p = _zero_configuration_frames(model)
        np.testing.assert_allclose(R, kin.R, atol=1e-12)
        np.testing.assert_allclose(p, kin.p, atol=1e-12)


_SLIDERS = """<robot name="sliders">
  <link name="base"><inertial><mass value="1"/><inertia ixx="1" iyy="1" izz="1" ixy="0" ixz="0" iyz="0"/></inertial></link>
  <link name="left"><inertial><mass value="1"/><inertia ixx="1" iyy="1" izz="1" ixy="0" ixz="0" iyz="0"/></inertial></link>
  <link name="right"><inertial><mass value="1"/><inertia ixx="1" iyy="1" izz="1" ixy="0" ixz="0" iyz="0"/></inertial></link>
  <link name="left_tip"><inertial><mass value="1"/><inertia ixx="1" iyy="1" izz="1" ixy="0" ixz="0" iyz="0"/></inertial></link>
  <link name="right_tip"><inertial><mass value="1"/><inertia ixx="1" iyy="1" izz="1" ixy="0" ixz="0" iyz="0"/></inertial></link>
  <joint name="left_slide" type="prismatic"><parent link="base"/><child link="left"/>
    <origin xyz="0 0.1 0"/><axis xyz="0 1 0"/><limit lower="-1" upper="1" effort="1" velocity="1"/></joint>
  <joint name="right_slide" type="prismatic"><parent link="base"/><child link="right"/>
    <origin xyz="0 -0.1 0"/><axis xyz="0 1 0"/><limit lower="-1" upper="1" effort="1" velocity="1"/></joint>
  <joint name="left_roll" type="revolute"><parent link="left"/><child link="left_tip"/>
    <origin xyz="0.2 0.1 0"/><axis xyz="1 0 0"/><limit lower="-1" upper="1" effort="1" velocity="1"/></joint>
  <joint name="right_roll" type="revolute"><parent link="right"/><child link="right_tip"/>
    <origin xyz="0.2 -0.1 0"/><axis xyz="1 0 0"/><limit lower="-1" upper="1" effort="1" velocity="1"/></joint>
</robot>"""


@pytest.mark.parametrize("which", ["sliders", "human", "robot"])
def test_mirrored_joint_angles_reflect_every_link(human, which):
    """Forward kinematics of random joint angles and of their mirror image: each joint's link
    lands at the reflection of its partner's (revolute and prismatic sign rules)."""
    from codesign_jax.kinematics import forward_kinematics
    from codesign_jax.urdf import read_urdf

    model = {"sliders": lambda: read_urdf(_SLIDERS), "human": lambda: human, "robot": stickbot}[which]()
    mirror = joint_mirror(model)
    assert mirror is not None
    D = model.topology.num_dofs
    s = np.random.default_rng(1).uniform(-0.4, 0.4, D)

    def fk(s):
        kin = forward_kinematics(model, jnp.concatenate([jnp.zeros(3), jnp.asarray([1.0, 0, 0, 0]), s]))
        return kin.p, kin.R

    fk = jax.jit(fk)
    (p, R), (p_m, R_m) = (jax.tree_util.tree_map(np.asarray, fk(jnp.asarray(v))) for v in (s, mirror.apply(s)))
    links, M = np.asarray(model.topology.dof_links), np.diag([1.0, -1.0, 1.0])
    tol = 1e-12 if which != "robot" else 2e-2  # the robot's description is symmetric to a few mm only
    np.testing.assert_allclose(p_m[links[mirror.perm]], p[links] @ M, atol=tol)
    # orientations too, so that joints without children are checked as well
    np.testing.assert_allclose(R_m[links[mirror.perm]], M @ R[links] @ M, atol=1e-12 if which != "robot" else 1e-6)
    if which == "sliders":
        assert list(mirror.sign) == [-1.0, -1.0, -1.0, -1.0]  # outward slides and rolls both flip
