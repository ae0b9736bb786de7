"""MJCF of a design via ``mujoco.MjSpec``: bodies, joints, shapes, foot contacts, floor, torque motors.

One MuJoCo body per link (fixed joints become welded bodies, locked joints are
already fixed in the model). Masses, CoMs and inertias are set explicitly from
:class:`~codesign_jax.model.Params` (``inertiafromgeom`` is off), so the
simulated dynamics are the design's, not the geoms'. The geoms are the
design's boxes, cylinders and spheres, for display and for the fall check;
they never collide. Only the two foot collision boxes (``SOLE_SIZE``, bottom
face on the ``l_sole`` / ``r_sole`` plane) collide, and only with the floor
(``contype``/``conaffinity`` bits), so the body does not self-collide.

Actuators are torque motors (``gear = 1``, no control limit) on every movable
joint: the walking controller computes joint torques (PD + gravity
compensation) in JAX, which is more flexible than MuJoCo position servos.
"""

from __future__ import annotations

import dataclasses

import mujoco
import numpy as np

from ..errors import ModelError
from ..model import Model
from ..robots.stickbot import SOLE_SIZE

FOOT_THICKNESS = 0.02  # m, height of each foot collision box above its sole plane
FLOOR_BIT, FOOT_BIT = 1, 2  # contype bits: the floor collides with feet only


@dataclasses.dataclass(frozen=True)
class MjcfOptions:
    """Simulation settings written into the MJCF.

    Attributes:
        timestep: physics step (s).
        armature: rotor inertia reflected at each joint (kg m^2), a motor property kept
            equal across designs.
        damping: viscous joint damping (N m s / rad), integrated implicitly by MuJoCo.
        friction: foot-floor sliding friction coefficient.
        solver_iterations: constraint solver iterations (Newton).
        ls_iterations: line-search iterations of the solver.
        sole_frames: names of the two sole frames (left, right).
    """

    timestep: float = 0.002
    armature: float = 0.05
    damping: float = 0.5
    friction: float = 1.0
    solver_iterations: int = 4
    ls_iterations: int = 8
    sole_frames: tuple[str, str] = ("l_sole", "r_sole")


def _quat(R: np.ndarray) -> np.ndarray:
    q = np.zeros(4)
    mujoco.mju_mat2Quat(q, np.asarray(R, dtype=float).reshape(9))
    return q


def build_spec(model: Model, options: MjcfOptions | None = None, damping=None) -> mujoco.MjSpec:
    """MjSpec of one (unbatched) design: its bodies, joints, shapes, feet, floor and motors.

    Args:
        model: a floating-base model (e.g. ``stickbot()`` or ``DesignSpace.apply_model(pi)``).
        options: simulation settings (defaults: :class:`MjcfOptions`).
        damping: (D,) joint damping (N m s / rad) in the model's joint order, overriding
            ``options.damping`` (the walking controller puts its D gains here).

    Raises:
        ModelError: batched or fixed-base model, or missing sole frames.
    """
    options = options or MjcfOptions()
    topo = model.topology
    if model.batch_shape:
        raise ModelError(f"model '{topo.name}': build_spec takes one design; index the batch first")
    if not topo.floating_base:
        raise ModelError(f"model '{topo.name}': the walking model needs a floating base")
    soles = [topo.link_index(n) for n in options.sole_frames]
    p = {k: np.asarray(v, dtype=float) for k, v in dataclasses.asdict(model.params).items()}
    damping = np.full(topo.num_dofs, options.damping) if damping is None else np.asarray(damping, dtype=float)
    if damping.shape != (topo.num_dofs,) or not np.all(np.isfinite(damping)) or np.any(damping < 0):
        raise ModelError(
            f"model '{topo.name}': damping must be {topo.num_dofs} finite non-negative values, got shape {damping.shape}"
        )

    spec = mujoco.MjSpec()
    spec.modelname = topo.name
    spec.compiler.inertiafromgeom = mujoco.mjtInertiaFromGeom.mjINERTIAFROMGEOM_FALSE
    spec.compiler.autolimits = True
    spec.compiler.degree = False  # joint ranges are in radians
    spec.option.timestep = options.timestep
    spec.option.integrator = mujoco.mjtIntegrator.mjINT_EULER
    spec.option.solver = mujoco.mjtSolver.mjSOL_NEWTON
    spec.option.iterations = options.solver_iterations
    spec.option.ls_iterations = options.ls_iterations
    floor = spec.worldbody.add_geom(name="floor", type=mujoco.mjtGeom.mjGEOM_PLANE, size=[0, 0, 0.05])
    floor.contype, floor.conaffinity = FLOOR_BIT, 0
    floor.friction = [options.friction, 0.005, 0.0001]

    bodies: list[mujoco.MjsBody] = []
    for i, name in enumerate(topo.link_names):
        parent = spec.worldbody if i == 0 else bodies[topo.parents[i]]
        pos = np.zeros(3) if i == 0 else p["joint_pos"][i]
        quat = np.array([1.0, 0, 0, 0]) if i == 0 else _quat(p["joint_rot"][i])
        body = parent.add_body(name=name, pos=pos, quat=quat)
        if p["mass"][i] > 0:  # massless frames stay without an inertial (MuJoCo rejects zero inertia)
            body.explicitinertial = True
            body.mass = p["mass"][i]
            body.ipos = p["com"][i]
            I = p["inertia"][i]
            body.fullinertia = [I[0, 0], I[1, 1], I[2, 2], I[0, 1], I[0, 2], I[1, 2]]
        jtype = topo.joint_types[i]
        if i == 0:
            body.add_freejoint(name="root")
        elif jtype in ("revolute", "continuous"):
            d = topo.link_dof[i]
            joint = body.add_joint(name=topo.joint_names[i], type=mujoco.mjtJoint.mjJNT_HINGE, axis=topo.axes_array[i])
            if jtype == "revolute":
                joint.range = [p["lower"][d], p["upper"][d]]
            joint.armature = options.armature
            joint.damping = [damping[d], 0.0, 0.0]  # linear viscous term only
        elif jtype == "prismatic":
            raise ModelError(
                f"model '{topo.name}': prismatic joint '{topo.joint_names[i]}' is not supported by the walking model"
            )
        _add_visual(body, topo.visual_shapes[i], p["visual_size"][i], p["visual_pos"][i], p["visual_rot"][i])
        bodies.append(body)

    length, width = SOLE_SIZE
    for side, link in zip("lr", soles):
        geom = bodies[link].add_geom(
            name=f"{side}_foot_contact",
            type=mujoco.mjtGeom.mjGEOM_BOX,
            size=[length / 2, width / 2, FOOT_THICKNESS / 2],
            pos=[0.0, 0.0, FOOT_THICKNESS / 2],
        )
        geom.contype, geom.conaffinity = 0, FLOOR_BIT
        geom.friction = [options.friction, 0.005, 0.0001]
        geom.group = 3

    for d in topo.dof_names:
        act = spec.add_actuator(name=d, target=d, trntype=mujoco.mjtTrn.mjTRN_JOINT)
        act.set_to_motor()
    return spec


def _add_visual(body, shape: str, size, pos, rot) -> None:
    """The link's shape as a non-colliding, massless geom (MuJoCo sizes are half-lengths)."""
    if shape == "none":
        return
    if shape == "box":
        gtype, gsize = mujoco.mjtGeom.mjGEOM_BOX, [size[0] / 2, size[1] / 2, size[2] / 2]
    elif shape == "cylinder":
        gtype, gsize = mujoco.mjtGeom.mjGEOM_CYLINDER, [size[0], size[1] / 2, 0.0]
    else:
        gtype, gsize = mujoco.mjtGeom.mjGEOM_SPHERE, [size[0], 0.0, 0.0]
    geom = body.add_geom(type=gtype, size=gsize, pos=pos, quat=_quat(rot))
    geom.contype = geom.conaffinity = 0
    geom.mass = 0.0
    geom.density = 0.0


def compile_model(model: Model, options: MjcfOptions | None = None, damping=None) -> mujoco.MjModel:
    """Compiled ``mujoco.MjModel`` of one design (see :func:`build_spec`)."""
    return build_spec(model, options, damping).compile()


def to_xml(model: Model, options: MjcfOptions | None = None, path=None, damping=None) -> str:
    """MJCF text of one design (written to ``path`` when given)."""
    spec = build_spec(model, options, damping)
    spec.compile()
    xml = spec.to_xml()
    if path is not None:
        with open(path, "w") as f:
            f.write(xml)
    return xml


@dataclasses.dataclass(frozen=True)
class Layout:
    """Index maps between a model's coordinates and the compiled MuJoCo model's (static).

    Tuples, so that a layout is hashable and can key compiled functions.

    Attributes:
        qpos_joint: (D,) qpos address of each of the model's joints (model dof order).
        qvel_joint: (D,) qvel address of each joint.
        actuator_joint: (D,) actuator index driving each joint.
        foot_geoms: (2,) geom ids of the left/right foot contact boxes.
        body_geoms: geom ids of the visual shapes of bodies that are not feet (fall check).
        sole_bodies: (2,) body ids of the left/right sole frames.
        root_body: MuJoCo body id of the base.
    """

    qpos_joint: tuple[int, ...]
    qvel_joint: tuple[int, ...]
    actuator_joint: tuple[int, ...]
    foot_geoms: tuple[int, ...]
    body_geoms: tuple[int, ...]
    sole_bodies: tuple[int, ...]
    root_body: int


def layout(
    model: Model,
    mj: mujoco.MjModel,
    foot_links: tuple[str, ...] = ("l_ankle_2", "r_ankle_2"),
    sole_frames: tuple[str, str] = ("l_sole", "r_sole"),
) -> Layout:
    """Index maps of ``mj`` (compiled from ``model``); geoms in the subtrees of ``foot_links`` count as feet."""
    topo = model.topology
    names = topo.dof_names
    jid = [mujoco.mj_name2id(mj, mujoco.mjtObj.mjOBJ_JOINT, n) for n in names]
    aid = [mujoco.mj_name2id(mj, mujoco.mjtObj.mjOBJ_ACTUATOR, n) for n in names]
    if min(jid + aid) < 0:
        raise ModelError(f"model '{topo.name}': compiled MJCF lacks some joints or actuators")
    feet = set()
    for f in foot_links:
        k = topo.link_index(f)
        feet |= {topo.link_names[i] for i in np.nonzero(topo.ancestors[k])[0]}
    foot_geoms = np.array([mujoco.mj_name2id(mj, mujoco.mjtObj.mjOBJ_GEOM, f"{s}_foot_contact") for s in "lr"])
    body_geoms = [
        g
        for g in range(mj.ngeom)
        if mj.geom_bodyid[g] > 0
        and g not in foot_geoms
        and mujoco.mj_id2name(mj, mujoco.mjtObj.mjOBJ_BODY, mj.geom_bodyid[g]) not in feet
    ]
    ints = lambda xs: tuple(int(x) for x in xs)  # noqa: E731
    return Layout(
        qpos_joint=ints(mj.jnt_qposadr[jid]),
        qvel_joint=ints(mj.jnt_dofadr[jid]),
        actuator_joint=ints(aid),
        foot_geoms=ints(foot_geoms),
        body_geoms=ints(body_geoms),
        sole_bodies=ints(mujoco.mj_name2id(mj, mujoco.mjtObj.mjOBJ_BODY, n) for n in sole_frames),
        root_body=int(mujoco.mj_name2id(mj, mujoco.mjtObj.mjOBJ_BODY, topo.link_names[0])),
    )
