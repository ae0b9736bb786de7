"""The core against pinocchio, finite differences and closed forms: the multibody core's correctness record.

Velocity conventions: our ``nu`` is mixed (base linear velocity and angular
velocity in world axes); pinocchio's free-flyer velocity is local. With ``R``
the base rotation, ``nu_pin = P nu`` with ``P = blockdiag(R^T, R^T, I)`` (and
joints permuted by name), so ``J = J_pin P``, ``M = P^T M_pin P``,
``g = P^T g_pin`` and ``h = P^T (h_pin + M_pin Pdot nu)`` with
``Pdot = blockdiag(-[w]x R^T, -[w]x R^T, 0)``, ``w = R^T omega``.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import pinocchio as pin
import pytest
from conftest import reference_path

from codesign_jax import dynamics as D
from codesign_jax import kinematics as K
from codesign_jax.design import DesignGroup, DesignSpace
from codesign_jax.errors import DesignError, ModelError, URDFError
from codesign_jax.model import Model, reduce_model
from codesign_jax.robots import generate_human, stickbot
from codesign_jax.spatial import quat_exp, quat_multiply
from codesign_jax.urdf import read_urdf, write_urdf

TOL = 1e-9  # relative, float64
DUMMIES = ("base_link", "l_sole", "r_sole", "imu_frame")  # the reference file's 1 kg dummy masses


EARTH = np.asarray(K.GRAVITY)  # passed as an array, so zero gravity reuses the same compiled program


def _everything_impl(model, q, nu, gravity):
    kin = K.forward_kinematics(model, q)
    return dict(
        R=kin.R,
        p=kin.p,
        J=K.link_jacobians(model, kin),
        com=K.center_of_mass(model, kin),
        Jcom=K.com_jacobian(model, kin),
        g=D.gravity_from_kinematics(model, kin, gravity),
        M=D.mass_matrix_from_kinematics(model, kin),
        h=D.inverse_dynamics_from_kinematics(model, kin, nu, jnp.zeros_like(nu), gravity),
    )


_everything_jit = jax.jit(_everything_impl)


def _everything(model, q, nu, gravity=EARTH):
    """Everything compared with pinocchio; one compiled program per topology (gravity always passed)."""
    return _everything_jit(model, q, nu, jnp.asarray(gravity, q.dtype))


_gravity_and_mass_matrix = jax.jit(lambda model, q: (D.gravity_vector(model, q), D.mass_matrix(model, q)))


def close(ours, ref, tol=TOL, what=""):
    """max |ours - ref| <= tol * max(1, max |ref|)."""
    ours, ref = np.asarray(ours, dtype=float), np.asarray(ref, dtype=float)
    scale = max(1.0, float(np.abs(ref).max()) if ref.size else 1.0)
    err = float(np.abs(ours - ref).max()) if ref.size else 0.0
    assert err <= tol * scale, f"{what}: max error {err:.3e} > {tol:.0e} * {scale:.3g}"


def random_state(model, rng, scale=1.0):
    topo = model.topology
    quat = rng.normal(size=4)
    quat /= np.linalg.norm(quat)
    lo, hi = np.asarray(model.params.lower), np.asarray(model.params.upper)
    s = rng.uniform(np.maximum(lo, -scale), np.minimum(hi, scale))
    q = np.concatenate([rng.normal(size=3), quat, s])
    return jnp.asarray(q), jnp.asarray(rng.normal(size=topo.nv))


class PinModel:
    """A pinocchio model of a URDF file with the maps between its coordinates and ours."""

    def __init__(self, path, model):
        self.pm = pin.buildModelFromUrdf(str(path), pin.JointModelFreeFlyer())
        self.pd = self.pm.createData()
        topo = model.topology
        self.topo = topo
        assert self.pm.nv == topo.nv
        self.perm = np.zeros(topo.nv, dtype=int)  # pin velocity index -> ours
        self.perm[:6] = np.arange(6)
        for jid in range(2, self.pm.njoints):
            self.perm[self.pm.joints[jid].idx_v] = topo.velocity_index(self.pm.names[jid])

    def q(self, q):
        q = np.asarray(q)
        qp = np.zeros(self.pm.nq)
        qp[:3], qp[3:7] = q[:3], [q[4], q[5], q[6], q[3]]  # pinocchio: (x, y, z, w)
        for jid in range(2, self.pm.njoints):
            j, value = self.pm.joints[jid], q[7 + self.topo.dof_index(self.pm.names[jid])]
            if j.nq == 2:  # continuous joint: (cos, sin)
                qp[j.idx_q : j.idx_q + 2] = np.cos(value), np.sin(value)
            else:
                qp[j.idx_q] = value
        return qp

    def P(self, R):
        P = np.zeros((self.topo.nv, self.topo.nv))
        P[:3, :3] = P[3:6, 3:6] = R.T
        P[np.arange(6, self.topo.nv), self.perm[6:]] = 1.0
        return P


def compare_with_pinocchio(model, path, rng, samples=3):
    ref = PinModel(path, model)
    pm, pd, topo = ref.pm, ref.pd, model.topology
    for _ in range(samples):
        q, nu = random_state(model, rng)
        ours = _everything(model, q, nu)
        qp = ref.q(q)
        R = np.asarray(ours["R"][0])
        P = ref.P(R)
        pin.forwardKinematics(pm, pd, qp)
        pin.updateFramePlacements(pm, pd)
        pin.computeJointJacobians(pm, pd, qp)
        for i, name in enumerate(topo.link_names):
            fid = pm.getFrameId(name, pin.BODY)
            assert fid < len(pm.frames), name
            close(ours["p"][i], pd.oMf[fid].translation, what=f"position of {name}")
            close(ours["R"][i], pd.oMf[fid].rotation, what=f"rotation of {name}")
            Jp = pin.getFrameJacobian(pm, pd, fid, pin.LOCAL_WORLD_ALIGNED)
            close(ours["J"][i], Jp @ P, what=f"Jacobian of {name}")
        close(ours["com"], pin.centerOfMass(pm, pd, qp), what="CoM")
        close(ours["Jcom"], pin.jacobianCenterOfMass(pm, pd, qp) @ P, what="CoM Jacobian")
        close(ours["g"], P.T @ pin.computeGeneralizedGravity(pm, pd, qp), what="g")
        Mp = pin.crba(pm, pd, qp)
        Mp = np.triu(Mp) + np.triu(Mp, 1).T
        close(ours["M"], P.T @ Mp @ P, what="M")
        nu_np = np.asarray(nu)
        w = R.T @ nu_np[3:6]
        Pdot = np.zeros_like(P)
        Pdot[:3, :3] = Pdot[3:6, 3:6] = -pin.skew(w) @ R.T
        hp = pin.nonLinearEffects(pm, pd, qp, P @ nu_np)
        close(ours["h"], P.T @ (hp + Mp @ Pdot @ nu_np), what="h")


# ---- against pinocchio -------------------------------------------------------------------


@pytest.mark.parametrize("joints", ["paper", "all"])
def test_robot_against_pinocchio(joints, robot, robot_full, tmp_path):
    model = robot if joints == "paper" else robot_full
    assert model.topology.num_dofs == (25 if joints == "paper" else 32)
    path = tmp_path / "robot.urdf"
    write_urdf(model, path)
    compare_with_pinocchio(model, path, np.random.default_rng(1))


def test_random_designs_against_pinocchio(robot, design_space, tmp_path):
    rng = np.random.default_rng(2)
    for k in range(3):
        pi = rng.uniform(design_space.lower, design_space.upper)
        model = design_space.apply_model(pi)
        path = tmp_path / f"design{k}.urdf"
        write_urdf(model, path)
        compare_with_pinocchio(model, path, rng, samples=2)


def test_human_against_pinocchio():
    path = reference_path("human", "humanSubject04_48dof.urdf")
    model = read_urdf(path)
    assert model.topology.num_dofs == 48
    compare_with_pinocchio(model, path, np.random.default_rng(3), samples=2)


# ---- gradients ---------------------------------------------------------------------------


def retract(q, delta):
    """q (+) delta: base translation, world-frame rotation vector, joint increments (mixed ``nu`` layout)."""
    quat = quat_multiply(quat_exp(delta[3:6]), q[3:7])
    return jnp.concatenate([q[:3] + delta[:3], quat, q[7:] + delta[6:]])


def central_difference(f, x, eps=1e-6):
    cols = []
    for k in range(x.shape[0]):
        e = jnp.zeros_like(x).at[k].set(eps)
        cols.append((f(x + e) - f(x - e)) / (2 * eps))
    return jnp.stack(cols, -1)


def test_gradients_wrt_configuration(robot):
    rng = np.random.default_rng(5)
    q, _ = random_state(robot, rng)
    frame = robot.topology.link_index("r_hand_frame")

    def outputs(delta):
        qd = retract(q, delta)
        kin = K.forward_kinematics(robot, qd)
        potential = -jnp.sum(robot.params.mass * (kin.com @ jnp.array(K.GRAVITY)))
        return jnp.concatenate(
            [kin.p[frame], K.center_of_mass(robot, kin), D.gravity_from_kinematics(robot, kin), potential[None]]
        )

    zero = jnp.zeros(robot.topology.nv)
    fd = central_difference(jax.jit(outputs), zero)
    close(jax.jit(jax.jacfwd(outputs))(zero), fd, tol=1e-6, what="jacfwd vs FD")
    # Derivatives along the tangent are the Jacobians and g = dV/dq.
    kin = K.forward_kinematics(robot, q)
    close(fd[:3], K.frame_jacobians(robot, kin, ["r_hand_frame"])[0, :3], tol=1e-6, what="frame Jacobian")
    close(fd[3:6], K.com_jacobian(robot, kin), tol=1e-6, what="CoM Jacobian")
    close(fd[-1], D.gravity_from_kinematics(robot, kin), tol=1e-6, what="g = dV/dq")


def test_gradients_wrt_design(design_space):
    rng = np.random.default_rng(6)
    q, _ = random_state(design_space.model, rng)
    pi0 = jnp.asarray(rng.uniform(0.8, 1.3, design_space.size))
    frame = design_space.model.topology.link_index("l_hand_frame")

    def outputs(pi):
        model = design_space.apply_model(pi)
        kin = K.forward_kinematics(model, q)
        return jnp.concatenate([kin.p[frame], K.center_of_mass(model, kin), D.gravity_from_kinematics(model, kin)])

    fd = central_difference(jax.jit(outputs), pi0)
    # Reverse mode here, forward mode in the configuration test: both against differences.
    close(jax.jit(jax.jacrev(outputs))(pi0), fd, tol=1e-6, what="design jacrev vs FD")
    assert float(jnp.abs(fd).max()) > 1.0  # the design does move these


def test_level_barriers_change_no_number(design_space):
    """Forward kinematics traced with a barrier between tree levels (the accelerators' default) gives
    the same poses, Jacobians, and forward- and reverse-mode derivatives as without, to rounding."""
    rng = np.random.default_rng(8)
    q, _ = random_state(design_space.model, rng)
    pi0 = jnp.asarray(rng.uniform(0.8, 1.3, design_space.size))

    def outputs(pi, q):
        model = design_space.apply_model(pi)
        kin = K.forward_kinematics(model, q)
        return jnp.concatenate([kin.p.ravel(), kin.R.ravel(), K.frame_jacobians(model, kin, ["l_hand_frame"]).ravel()])

    got = {}
    for on in (False, True):
        with K.level_barriers(on):
            f = jax.jit(lambda pi, q: outputs(pi, q))  # a new function: traced under the setting
            text = f.lower(pi0, q).as_text()
            assert ("optimization_barrier" in text) == on
            got[on] = (f(pi0, q), jax.jit(jax.jacfwd(f, 1))(pi0, q), jax.jit(jax.jacrev(f, 0))(pi0, q))
    for a, b, what in zip(got[False], got[True], ("values", "jacfwd (q)", "jacrev (design)")):
        close(b, a, tol=1e-13, what=what)


# ---- batching, properties, precision -------------------------------------------------------


def test_vmap_designs_by_configurations_equals_loop(design_space):
    rng = np.random.default_rng(7)
    pis = jnp.asarray(rng.uniform(design_space.lower, design_space.upper, (2, design_space.size)))
    qs = jnp.stack([random_state(design_space.model, rng)[0] for _ in range(3)])
    models = design_space.apply_model(pis)
    nu = jnp.zeros(design_space.model.topology.nv)
    batched = jax.jit(jax.vmap(jax.vmap(_everything_impl, (None, 0, None, None)), (0, None, None, None)))
    out = batched(models, qs, nu, EARTH)
    assert out["g"].shape == (2, 3, design_space.model.topology.nv)
    apply = jax.jit(design_space.apply)
    for i in range(2):
        model = Model(design_space.model.topology, apply(pis[i]))
        for j in range(3):
            one = _everything(model, qs[j], nu)
            for key in ("p", "J", "g", "M"):
                np.testing.assert_allclose(out[key][i, j], one[key], rtol=1e-12, atol=1e-12, err_msg=key)


def test_zero_gravity(robot):
    rng = np.random.default_rng(8)
    for _ in range(2):
        q, _ = random_state(robot, rng)
        nu = jnp.zeros(robot.topology.nv)
        zero = _everything(robot, q, nu, jnp.zeros(3))
        assert float(jnp.abs(zero["g"]).max()) == 0.0
        assert float(jnp.abs(zero["h"]).max()) < 1e-12
        assert float(jnp.abs(_everything(robot, q, nu)["g"]).max()) > 10.0


def test_float32_agrees_with_float64(robot):
    rng = np.random.default_rng(9)
    q, _ = random_state(robot, rng)
    g32, M32 = _gravity_and_mass_matrix(robot.astype(jnp.float32), q.astype(jnp.float32))
    ref = _everything(robot, q, jnp.zeros(robot.topology.nv))
    g64, M64 = ref["g"], ref["M"]
    assert g32.dtype == jnp.float32 and M32.dtype == jnp.float32
    close(g32, g64, tol=1e-4, what="g float32")
    close(M32, M64, tol=1e-4, what="M float32")


# ---- the default robot against the reference file -----------------------------------------


def test_default_robot_matches_reference(robot_full):
    ref = read_urdf(reference_path("robot", "model.urdf"))
    rt, topo = ref.topology, robot_full.topology
    dummies = [rt.link_index(n) for n in DUMMIES]
    np.testing.assert_allclose(np.asarray(ref.params.mass)[dummies], 1.0)
    assert float(robot_full.total_mass()) == pytest.approx(float(ref.total_mass()) - 4.0, abs=1e-9)
    ref_nodummy = ref.replace_params(mass=ref.params.mass.at[np.asarray(dummies)].set(0.0))
    kin, kin_ref = K.forward_kinematics(robot_full, robot_full.neutral()), K.forward_kinematics(ref, ref.neutral())
    close(K.center_of_mass(robot_full, kin), K.center_of_mass(ref_nodummy, kin_ref), tol=1e-12, what="CoM")
    assert set(topo.link_names) == set(rt.link_names)
    for i, name in enumerate(topo.link_names):
        j = rt.link_index(name)
        close(kin.p[i], kin_ref.p[j], tol=1e-12, what=f"position of {name}")
        close(kin.R[i], kin_ref.R[j], tol=1e-12, what=f"rotation of {name}")
    assert set(topo.dof_names) == set(rt.dof_names)


# ---- URDF round trip -----------------------------------------------------------------------


@pytest.mark.parametrize("which", ["robot", "robot_full", "human", "design"])
def test_urdf_round_trip(which, robot, robot_full, design_space):
    model = {
        "robot": robot,
        "robot_full": robot_full,
        "human": generate_human(1.7, 65.0),
        "design": design_space.apply_model(design_space.vector({"thigh": 1.4, "chest": 0.7})),
    }[which]
    back = read_urdf(write_urdf(model))
    t, tb = model.topology, back.topology
    if which == "human":
        # read_urdf orders links depth-first: the sole frames appended last come back beside their feet.
        assert tb != t and set(tb.link_names) == set(t.link_names)
    else:
        assert tb == t
    links = [tb.link_index(n) for n in t.link_names]
    dofs = [tb.dof_index(n) for n in t.dof_names]
    for i, j in enumerate(links):
        assert (tb.joint_names[j], tb.joint_types[j], tb.joint_axes[j], tb.visual_shapes[j]) == (
            t.joint_names[i],
            t.joint_types[i],
            t.joint_axes[i],
            t.visual_shapes[i],
        )
        assert i == 0 or tb.link_names[tb.parents[j]] == t.link_names[t.parents[i]]
    for field, a in vars(model.params).items():
        b = getattr(back.params, field)
        b = (
            b[np.asarray(dofs)]
            if field in ("lower", "upper", "effort", "velocity")
            else b
            if field.startswith("base")
            else b[np.asarray(links)]
        )
        np.testing.assert_allclose(b, a, rtol=1e-14, atol=1e-14, err_msg=field)


# ---- design application --------------------------------------------------------------------


def test_design_at_ones_is_nominal(design_space):
    params = design_space.apply(jnp.ones(design_space.size))
    for (field, a), b in zip(vars(design_space.model.params).items(), vars(params).values()):
        np.testing.assert_allclose(b, a, rtol=1e-15, atol=1e-15, err_msg=field)


@pytest.mark.parametrize("group", ["forearm", "shin"])
def test_design_scales_cylinder_mass_and_moves_children(group, design_space):
    topo, p0 = design_space.model.topology, design_space.model.params
    links = next(g.links for g in design_space.groups if g.name == group)
    lm = 1.35
    p = design_space.apply(jnp.asarray(design_space.vector({group: lm})))
    for name in links:
        i = topo.link_index(name)
        assert topo.visual_shapes[i] == "cylinder"
        assert float(p.mass[i]) == pytest.approx(lm * float(p0.mass[i]), rel=1e-13)
        length0 = float(p0.visual_size[i, 1])
        assert float(p.visual_size[i, 1]) == pytest.approx(lm * length0, rel=1e-14)
        assert float(p.visual_size[i, 0]) == float(p0.visual_size[i, 0])
        axis = np.asarray(p0.visual_rot[i])[:, 2]
        children = [c for c in range(topo.num_links) if topo.parents[c] == i]
        assert children
        for c in children:
            shift = np.asarray(p.joint_pos[c] - p0.joint_pos[c])
            # Child joints move by the whole length change along the cylinder axis.
            np.testing.assert_allclose(np.abs(shift @ axis), (lm - 1) * length0, rtol=1e-12)
            np.testing.assert_allclose(np.cross(shift, axis), 0.0, atol=1e-15)
    unchanged = [i for i in range(topo.num_links) if topo.link_names[i] not in links]
    np.testing.assert_allclose(np.asarray(p.mass)[unchanged], np.asarray(p0.mass)[unchanged], rtol=1e-14)


# ---- bad input ---------------------------------------------------------------------------

_ONE_LINK = '<robot name="r"><link name="a"/><link name="b">{visual}</link><joint name="j" type="{jtype}"><parent link="a"/><child link="{child}"/><axis xyz="0 0 1"/></joint></robot>'


def test_bad_urdf():
    with pytest.raises(URDFError, match="malformed"):
        read_urdf("<robot><link name='a'></robot>")
    with pytest.raises(URDFError, match="joint 'j'.*'planar'"):
        read_urdf(_ONE_LINK.format(visual="", jtype="planar", child="b"))
    with pytest.raises(URDFError, match="unknown link 'c'"):
        read_urdf(_ONE_LINK.format(visual="", jtype="revolute", child="c"))
    with pytest.raises(URDFError, match="not found"):
        read_urdf("/no/such/file.urdf")


def test_bad_design_spaces(robot, design_space):
    with pytest.raises(DesignError, match="no_such_link"):
        DesignSpace(robot, [DesignGroup("arm", ("r_upper_arm", "no_such_link"))])
    mesh = '<visual><geometry><mesh filename="b.stl"/></geometry></visual>'
    model = read_urdf(_ONE_LINK.format(visual=mesh, jtype="revolute", child="b"))
    with pytest.raises(DesignError, match="link 'b'"):
        DesignSpace(model, [DesignGroup("b_length", ("b",))])
    bad = design_space.vector({"shin": -0.5})
    with pytest.raises(DesignError, match="'shin'"):
        design_space.validate(bad)
    with pytest.raises(DesignError, match="'chest'"):
        design_space.validate(design_space.vector({"chest": 0.0}), check_bounds=False)


def test_reduce_model_joint_mismatch(robot_full):
    with pytest.raises(ModelError, match="no_such_joint"):
        reduce_model(robot_full, ["torso_pitch", "no_such_joint"])
    with pytest.raises(ModelError, match="torso_pitch"):
        reduce_model(robot_full, ["torso_pitch"], locked={"torso_pitch": 0.1})
    assert stickbot().topology.num_dofs == 25
