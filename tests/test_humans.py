"""Human models (reference subjects and the anthropometric generator) and the box load."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from conftest import reference_path

from codesign_jax.dynamics import gravity_vector
from codesign_jax.errors import CodesignError, ModelError, URDFError
from codesign_jax.kinematics import forward_kinematics
from codesign_jax.model import stack_models
from codesign_jax.robots import (
    PAPER_HUMAN_JOINTS,
    REFERENCE_SUBJECTS,
    box_load,
    generate_human,
    human_population,
    reference_human,
    reference_population,
)
from codesign_jax.robots import human as human_module
from codesign_jax.urdf import read_urdf

_fk = jax.jit(forward_kinematics)
_gravity = jax.jit(gravity_vector)
_vgravity = jax.jit(jax.vmap(gravity_vector))

SEGMENTS = (
    "RightUpperLeg",
    "RightLowerLeg",
    "RightUpperArm",
    "RightForeArm",
    "LeftUpperLeg",
    "LeftLowerLeg",
    "RightHand",
    "RightFoot",
)


@pytest.fixture(scope="module")
def human_dir():
    return reference_path("human", "humanSubject01_48dof.urdf").parent


@pytest.fixture(scope="module")
def references(human_dir):
    return {s: reference_human(s, reference_dir=human_dir) for s in REFERENCE_SUBJECTS}


def random_q(model, rng, scale=0.5):
    topo = model.topology
    quat = rng.normal(size=4)
    quat /= np.linalg.norm(quat)
    lo, hi = np.asarray(model.params.lower), np.asarray(model.params.upper)
    s = rng.uniform(np.maximum(lo, -scale), np.minimum(hi, scale))
    return jnp.asarray(np.concatenate([rng.normal(size=3), quat, s[: topo.num_dofs]]))


def stature(model) -> float:
    """Sole frame to the top of the head sphere, from forward kinematics at the neutral posture."""
    topo, p = model.topology, model.params
    kin = _fk(model, model.neutral())
    head = topo.link_index("Head")
    top = kin.p[head] + kin.R[head] @ p.visual_pos[head] + jnp.array([0.0, 0.0, p.visual_size[head, 0]])
    return float(top[2] - kin.p[topo.link_index("LeftSole"), 2])


# ---- reference subjects ---------------------------------------------------------------


def test_reference_humans_load(references, human_dir):
    for s, model in references.items():
        topo = model.topology
        assert topo.num_dofs == 33 and set(topo.dof_names) == set(PAPER_HUMAN_JOINTS)
        assert topo.link_names[0] == "Pelvis" and topo.floating_base
        # The files round masses to 5 digits; total = stated subject mass.
        assert float(model.total_mass()) == pytest.approx(REFERENCE_SUBJECTS[s].mass_kg, abs=1e-3)
        for frame in (
            "LeftSole",
            "RightSole",
            "LeftHandCOM",
            "RightHandCOM",
            "LeftToe",
            "RightToe",
            "LeftHand",
            "RightHand",
        ):
            topo.link_index(frame)
    full = reference_human(4, joints=None, reference_dir=human_dir)
    assert full.topology.num_dofs == 48
    assert all(t == "revolute" for t in np.asarray(full.topology.joint_types)[full.topology.dof_links])
    # Locking joints at 0 changes no pose at the neutral posture.
    kin33, kin48 = _fk(references[4], references[4].neutral()), _fk(full, full.neutral())
    np.testing.assert_allclose(kin33.p, kin48.p, atol=1e-14)


@pytest.mark.parametrize("source", ["reference", "generated"])
def test_sole_frames_on_foot_bottom(source, references):
    rng = np.random.default_rng(3)
    model = references[2] if source == "reference" else generate_human(1.76, 79.4)
    topo, p = model.topology, model.params
    kin = _fk(model, random_q(model, rng))
    for side in ("Left", "Right"):
        foot, sole = topo.link_index(f"{side}Foot"), topo.link_index(f"{side}Sole")
        # Box corners in the foot frame; the bottom face is the four lowest along the foot z.
        signs = np.array([[a, b, c] for a in (-1, 1) for b in (-1, 1) for c in (-1, 1)]) * 0.5
        corners = (
            np.asarray(p.visual_pos[foot])
            + (signs * np.asarray(p.visual_size[foot])) @ np.asarray(p.visual_rot[foot]).T
        )
        bottom = corners[np.argsort(corners[:, 2])[:4]]
        assert np.ptp(bottom[:, 2]) < 1e-12  # a face normal to the foot z
        sole_in_foot = np.asarray(kin.R[foot]).T @ np.asarray(kin.p[sole] - kin.p[foot])
        np.testing.assert_allclose(sole_in_foot, bottom.mean(0), atol=1e-12)
        np.testing.assert_allclose(kin.R[sole], kin.R[foot], atol=1e-12)
        assert float(p.mass[sole]) == 0.0
    # At the neutral posture both soles are level and are the lowest points of the feet.
    kin0 = _fk(model, model.neutral())
    zl, zr = (float(kin0.p[topo.link_index(f"{s}Sole"), 2]) for s in ("Left", "Right"))
    assert zl == pytest.approx(zr, abs=1e-12)
    np.testing.assert_allclose(kin0.R[topo.link_index("LeftSole")], np.eye(3), atol=1e-12)


def test_reference_human_from_environment(monkeypatch, human_dir):
    monkeypatch.setenv(human_module.ENV_VAR, str(human_dir.parent))  # the reference root works too
    model = reference_human(5)
    assert float(model.total_mass()) == pytest.approx(55.0, abs=1e-3)
    monkeypatch.delenv(human_module.ENV_VAR)
    # Without the variable, the default locations: none here, so the message lists what was tried.
    monkeypatch.setattr("codesign_jax.reference.default_dirs", lambda: [human_dir.parent / "nowhere"])
    with pytest.raises(ModelError, match=r"CODESIGN_REFERENCE_DIR.*not set.*nowhere.*--reference-dir"):
        reference_human(5)


# ---- the generator ---------------------------------------------------------------------


@pytest.mark.parametrize("subject", sorted(REFERENCE_SUBJECTS))
def test_generated_human_mass_height_segments(subject, references):
    mass, height = REFERENCE_SUBJECTS[subject]
    gen, ref = generate_human(height, mass), references[subject]
    assert abs(float(gen.total_mass()) - mass) < 1e-12
    assert stature(gen) == pytest.approx(height, rel=1e-9)
    assert stature(ref) == pytest.approx(height, rel=0.01)  # the files' own stature
    # Segment lengths and widths from ratios: within 12 % of the measured subject.
    for seg in SEGMENTS:
        i = ref.topology.link_index(seg)
        r, g = np.asarray(ref.params.visual_size[i]), np.asarray(gen.params.visual_size[i])
        np.testing.assert_allclose(g[r > 0], r[r > 0], rtol=0.12, err_msg=seg)
        # Segment masses from the same fractions as the files.
        assert float(gen.params.mass[i]) == pytest.approx(
            float(ref.params.mass[i]) * mass / float(ref.total_mass()), rel=1e-4
        )


def test_generator_ratios_are_the_least_squares_fit(references):
    """The ratio table is the fit through the origin of each length against height (up to one stature factor)."""
    heights = np.array([REFERENCE_SUBJECTS[s].height_m for s in references])
    gen = generate_human(1.0 * 1.7, 70.0)
    for field in ("joint_pos", "visual_size", "visual_pos"):
        data = np.stack([np.asarray(getattr(m.params, field)) for m in references.values()])
        fit = np.tensordot(heights, data, 1) / (heights @ heights)
        ours = np.asarray(getattr(gen.params, field)) / 1.7
        k = np.median(ours[np.abs(fit) > 0.05] / fit[np.abs(fit) > 0.05])
        assert k == pytest.approx(1.0, abs=0.005)  # the common stature factor
        np.testing.assert_allclose(ours, k * fit, atol=2e-6, err_msg=field)


def test_generated_inertia_is_the_solid_shape():
    gen = generate_human(1.8, 80.0)
    topo, p = gen.topology, gen.params
    i = topo.link_index("RightUpperLeg")  # cylinder along the link z
    m, (r, length, _) = float(p.mass[i]), np.asarray(p.visual_size[i])
    np.testing.assert_allclose(
        np.diag(p.inertia[i]),
        [m * (3 * r**2 + length**2) / 12, m * (3 * r**2 + length**2) / 12, m * r**2 / 2],
        rtol=1e-12,
    )
    i = topo.link_index("RightUpperArm")  # cylinder along the link y
    m, (r, length, _) = float(p.mass[i]), np.asarray(p.visual_size[i])
    np.testing.assert_allclose(
        np.asarray(p.inertia[i]),
        np.diag([m * (3 * r**2 + length**2) / 12, m * r**2 / 2, m * (3 * r**2 + length**2) / 12]),
        atol=1e-15,
    )
    np.testing.assert_allclose(p.com, p.visual_pos)


def test_generated_topology_equals_reference(references, human_dir):
    gen = generate_human(1.7, 65.0)
    assert gen.topology == references[1].topology
    ref48 = reference_human(1, joints=None, reference_dir=human_dir)
    gen48 = generate_human(1.7, 65.0, joints=None)
    assert gen48.topology == ref48.topology
    np.testing.assert_array_equal(gen48.params.lower, ref48.params.lower)
    np.testing.assert_array_equal(gen48.params.upper, ref48.params.upper)
    np.testing.assert_allclose(
        ref48.params.visual_rot, gen48.params.visual_rot, atol=1e-5
    )  # files write pi/2 as 1.5708
    mixed = stack_models([references[1], gen, references[4]])
    assert mixed.batch_shape == (3,)


def test_stacking_different_joint_lists_raises():
    a = generate_human(1.7, 65.0)
    b = generate_human(1.7, 65.0, joints=PAPER_HUMAN_JOINTS[:-1])
    with pytest.raises(ValueError, match="joint_types"):
        stack_models([a, b])


def test_population_vmap_gravity_equals_loop(references, human_dir):
    pop = human_population()
    assert pop.batch_shape == (8,)
    np.testing.assert_allclose(pop.total_mass(), [s.mass_kg for s in REFERENCE_SUBJECTS.values()], rtol=0, atol=1e-12)
    rng = np.random.default_rng(0)
    qs = jnp.stack([random_q(human_module.generate_human(1.7, 70.0), rng) for _ in range(8)])
    g_batch = _vgravity(pop, qs)
    for k, (h, m) in enumerate((s.height_m, s.mass_kg) for s in REFERENCE_SUBJECTS.values()):
        np.testing.assert_allclose(g_batch[k], _gravity(generate_human(h, m), qs[k]), rtol=1e-12, atol=1e-12)
    refs = reference_population(human_dir, subjects=(1, 4))
    g_ref = _vgravity(refs, qs[:2])
    np.testing.assert_allclose(g_ref[1], _gravity(references[4], qs[1]), rtol=1e-12, atol=1e-12)
    # Different humans give different torques (the batch is not one model repeated).
    assert float(jnp.abs(g_batch[0] - _gravity(generate_human(1.68, 62.2), qs[1])).max()) > 1.0


def test_generated_params_vmap_over_heights():
    heights, masses = jnp.array([1.6, 1.75, 1.9]), jnp.array([55.0, 70.0, 95.0])
    batched = jax.jit(jax.vmap(human_module.generated_params))(heights, masses)
    for k in range(3):
        one = human_module._generated_params_jit(float(heights[k]), float(masses[k]), "float64")
        for a, b in zip(jax.tree_util.tree_leaves(batched), jax.tree_util.tree_leaves(one)):
            np.testing.assert_allclose(a[k], b, rtol=1e-14, atol=1e-15)


def test_generated_float32():
    gen = generate_human(1.8, 75.0, dtype=jnp.float32)
    assert gen.params.mass.dtype == jnp.float32
    assert float(gen.total_mass()) == pytest.approx(75.0, rel=1e-6)


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        (dict(height_m=0.5, mass_kg=70), "height_m=0.5"),
        (dict(height_m=2.5, mass_kg=70), "height_m=2.5"),
        (dict(height_m=-1.7, mass_kg=70), "height_m=-1.7"),
        (dict(height_m=float("nan"), mass_kg=70), "height_m=nan"),
        (dict(height_m=1.7, mass_kg=0.0), "mass_kg=0.0"),
        (dict(height_m=1.7, mass_kg=400), "mass_kg=400"),
        (dict(height_m="tall", mass_kg=70), "height_m must be a number"),
        (dict(height_m=70, mass_kg=1.7), "height_m=70"),  # swapped arguments
        (dict(height_m=1.7, mass_kg=70, joints=["jL5S1_roty", "jNoSuch_rotx"]), "jNoSuch_rotx"),
        (dict(height_m=1.7, mass_kg=70, joints=["jL5S1_roty", "jL5S1_roty"]), "jL5S1_roty"),
        (dict(height_m=1.7, mass_kg=70, joints="jL5S1_roty"), "jL5S1_roty"),
    ],
)
def test_generate_human_bad_input(kwargs, match):
    with pytest.raises(CodesignError, match=match):
        generate_human(**kwargs)


def test_reference_human_bad_input(human_dir, tmp_path):
    for subject in (0, 9, "1", 2.0):
        with pytest.raises(ModelError, match=f"subject {subject!r}"):
            reference_human(subject, reference_dir=human_dir)
    with pytest.raises(URDFError, match="humanSubject03_48dof.urdf"):
        reference_human(3, reference_dir=tmp_path)
    with pytest.raises(ModelError, match="jFoo"):
        reference_human(1, joints=("jFoo",), reference_dir=human_dir)
    with pytest.raises(ModelError, match=r"\(1.7,\)"):
        human_population([(1.7,)])


# ---- the box ---------------------------------------------------------------------------


def test_box_closed_form_and_reference():
    box = box_load()
    p = box.params
    a, b, c, m = 0.5, 0.5, 0.025, 5.0
    np.testing.assert_allclose(
        p.inertia[0], np.diag([m * (b**2 + c**2) / 12, m * (a**2 + c**2) / 12, m * (a**2 + b**2) / 12]), rtol=1e-14
    )
    assert float(box.total_mass()) == m and box.topology.nq == 7 and box.topology.nv == 6
    ref = read_urdf(reference_path("robot", "box_idyn.urdf"))
    rt = ref.topology
    assert float(ref.params.mass[0]) == m
    np.testing.assert_allclose(ref.params.visual_size[rt.link_index("base_link")], p.visual_size[0])
    # The file's side 2 (x > 0) is the robot's, side 1 the human's; "left" is +y.
    pairs = {
        "handle_robot_left": "side2_left_dummy_link",
        "handle_robot_right": "side2_right_dummy_link",
        "handle_human_left": "side1_left_dummy_link",
        "handle_human_right": "side1_right_dummy_link",
    }
    for ours, theirs in pairs.items():  # all handles are children of the body: joint origins are their poses
        assert box.topology.parents[box.topology.link_index(ours)] == 0 and rt.parents[rt.link_index(theirs)] == 0
        np.testing.assert_allclose(
            p.joint_pos[box.topology.link_index(ours)], ref.params.joint_pos[rt.link_index(theirs)]
        )
        np.testing.assert_allclose(p.joint_rot[box.topology.link_index(ours)], np.eye(3))
        assert float(p.mass[box.topology.link_index(ours)]) == 0.0
    # Gravity on the free box: the weight, no moment about its centre.
    np.testing.assert_allclose(_gravity(box, box.neutral()), [0, 0, m * 9.81, 0, 0, 0], atol=1e-12)


def test_box_custom_and_bad_input():
    box = box_load(size=(0.4, 0.3, 0.1), mass=12.0, handle_x=0.2, handle_y=0.1, handle_z=0.05, dtype=jnp.float32)
    assert box.params.mass.dtype == jnp.float32
    np.testing.assert_allclose(box.params.joint_pos[box.topology.link_index("handle_human_right")], [-0.2, -0.1, 0.05])
    np.testing.assert_allclose(box.params.inertia[0, 2, 2], 12.0 * (0.16 + 0.09) / 12, rtol=1e-6)
    for kwargs, match in [
        (dict(size=(0.5, -0.5, 0.025)), "size"),
        (dict(size=(0.5, 0.5)), "size"),
        (dict(mass=0.0), "mass=0.0"),
        (dict(mass=float("inf")), "mass=inf"),
        (dict(handle_y=float("nan")), "handle_y"),
    ]:
        with pytest.raises(ModelError, match=match):
            box_load(**kwargs)
