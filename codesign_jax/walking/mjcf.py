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
import multiprocessing
import os
import warnings
from concurrent.futures import ProcessPoolExecutor

import jax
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


@dataclasses.dataclass
class _Template:
    """An MjSpec of one structure with handles to every element a design writes (see :func:`_write`)."""

    spec: mujoco.MjSpec
    bodies: list
    joints: dict
    visuals: dict


def _check(model: Model, options: MjcfOptions, batched: bool) -> None:
    topo = model.topology
    if bool(model.batch_shape) != batched:
        raise ModelError(
            f"model '{topo.name}': "
            + (
                "compile_models takes a batch of designs (one leading axis)"
                if batched
                else "build_spec takes one design; index the batch first"
            )
        )
    if len(model.batch_shape) > 1:
        raise ModelError(f"model '{topo.name}': expected one batch axis, got batch shape {model.batch_shape}")
    if not topo.floating_base:
        raise ModelError(f"model '{topo.name}': the walking model needs a floating base")
    for n in options.sole_frames:
        topo.link_index(n)  # raises on a missing sole frame


def _damping(model: Model, options: MjcfOptions, damping) -> np.ndarray:
    """(..., D) damping per design; ``options.damping`` everywhere when ``damping`` is None."""
    topo = model.topology
    shape = (*model.batch_shape, topo.num_dofs)
    damping = np.full(shape, options.damping) if damping is None else np.asarray(damping, dtype=float)
    if damping.shape != shape or not np.all(np.isfinite(damping)) or np.any(damping < 0):
        raise ModelError(
            f"model '{topo.name}': damping must be {shape} finite non-negative values, got shape {damping.shape}"
        )
    return damping


def _structure(topo, options: MjcfOptions, has_mass: np.ndarray) -> _Template:
    """Bodies, joints, shapes, feet, floor and motors of ``model``'s topology; design values unset.

    ``has_mass`` (L,) says which links get an explicit inertial (massless frames get none:
    MuJoCo rejects zero inertia), so it is part of the structure.
    """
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
    joints, visuals = {}, {}
    for i, name in enumerate(topo.link_names):
        parent = spec.worldbody if i == 0 else bodies[topo.parents[i]]
        body = parent.add_body(name=name)
        body.explicitinertial = bool(has_mass[i])
        jtype = topo.joint_types[i]
        if i == 0:
            body.add_freejoint(name="root")
        elif jtype in ("revolute", "continuous"):
            joint = body.add_joint(name=topo.joint_names[i], type=mujoco.mjtJoint.mjJNT_HINGE, axis=topo.axes_array[i])
            joint.armature = options.armature
            joints[i] = joint
        elif jtype == "prismatic":
            raise ModelError(
                f"model '{topo.name}': prismatic joint '{topo.joint_names[i]}' is not supported by the walking model"
            )
        shape = topo.visual_shapes[i]
        if shape != "none":  # a non-colliding, massless geom
            gtype = {"box": mujoco.mjtGeom.mjGEOM_BOX, "cylinder": mujoco.mjtGeom.mjGEOM_CYLINDER}
            geom = body.add_geom(type=gtype.get(shape, mujoco.mjtGeom.mjGEOM_SPHERE))
            geom.contype = geom.conaffinity = 0
            geom.mass = 0.0
            geom.density = 0.0
            visuals[i] = geom
        bodies.append(body)

    length, width = SOLE_SIZE
    for side, n in zip("lr", options.sole_frames):
        geom = bodies[topo.link_index(n)].add_geom(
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
    return _Template(spec, bodies, joints, visuals)


def _write(t: _Template, topo, p: dict, damping: np.ndarray) -> None:
    """Write one design's values (``p``: NumPy params of one design) into the template's elements."""
    for i, body in enumerate(t.bodies):
        if i > 0:
            body.pos = p["joint_pos"][i]
            body.quat = _quat(p["joint_rot"][i])
        if body.explicitinertial:
            body.mass = p["mass"][i]
            body.ipos = p["com"][i]
            I = p["inertia"][i]
            body.fullinertia = [I[0, 0], I[1, 1], I[2, 2], I[0, 1], I[0, 2], I[1, 2]]
    for i, joint in t.joints.items():
        d = topo.link_dof[i]
        if topo.joint_types[i] == "revolute":
            joint.range = [p["lower"][d], p["upper"][d]]
        joint.damping = [damping[d], 0.0, 0.0]  # linear viscous term only
    for i, geom in t.visuals.items():
        size = p["visual_size"][i]  # MuJoCo sizes are half-lengths
        shape = topo.visual_shapes[i]
        if shape == "box":
            geom.size = [size[0] / 2, size[1] / 2, size[2] / 2]
        elif shape == "cylinder":
            geom.size = [size[0], size[1] / 2, 0.0]
        else:
            geom.size = [size[0], 0.0, 0.0]
        geom.pos = p["visual_pos"][i]
        geom.quat = _quat(p["visual_rot"][i])


def _numpy_params(model: Model) -> dict:
    return {k: np.asarray(v, dtype=float) for k, v in dataclasses.asdict(jax.device_get(model.params)).items()}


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
    _check(model, options, batched=False)
    p = _numpy_params(model)
    damping = _damping(model, options, damping)
    t = _structure(model.topology, options, p["mass"] > 0)
    _write(t, model.topology, p, damping)
    return t.spec


# a worker process gets at least this many designs (below it, forking costs more than it saves)
MIN_DESIGNS_PER_WORKER = 16


def _compile_all(topo, options: MjcfOptions, p: dict, damping: np.ndarray) -> list[mujoco.MjModel]:
    """Compile designs ``p`` (NumPy params with a leading batch axis): one spec per structure,
    each design's values written into it before MuJoCo compiles it."""
    templates: dict[bytes, _Template] = {}
    out = []
    for k in range(len(damping)):
        pk = {name: v[k] for name, v in p.items()}
        has_mass = pk["mass"] > 0
        t = templates.get(has_mass.tobytes())
        if t is None:
            t = templates[has_mass.tobytes()] = _structure(topo, options, has_mass)
        _write(t, topo, pk, damping[k])
        out.append(t.spec.compile())
    return out


def compile_models(
    model: Model, options: MjcfOptions | None = None, damping=None, workers: int | None = 1
) -> tuple[mujoco.MjModel, ...]:
    """Compiled ``mujoco.MjModel`` of every design of a batch, each the same as ``compile_model``'s.

    The spec is built once per structure (which links carry mass) and each design only writes
    its values into it before MuJoCo compiles it, so every derived field (subtree masses,
    inverse weights, actuator terms, bounding radii, ...) is computed by MuJoCo for that design.

    Args:
        model: a batched floating-base model, batch shape (N,).
        options: simulation settings (defaults: :class:`MjcfOptions`).
        damping: (N, D) joint damping per design, or None for ``options.damping``.
        workers: processes compiling chunks of designs in parallel (None: ``os.cpu_count()``);
            each gets at least ``MIN_DESIGNS_PER_WORKER`` designs, so small batches compile here.
            Workers are forked and run only MuJoCo and NumPy (never JAX).
    """
    options = options or MjcfOptions()
    _check(model, options, batched=True)
    p = _numpy_params(model)
    damping = _damping(model, options, damping)
    n = model.batch_shape[0]
    workers = (os.cpu_count() or 1) if workers is None else int(workers)
    if workers < 1:
        raise ModelError(f"model '{model.topology.name}': workers must be >= 1, got {workers}")
    chunks = max(1, min(workers, n // MIN_DESIGNS_PER_WORKER))
    if chunks == 1:
        return tuple(_compile_all(model.topology, options, p, damping))
    bounds = np.linspace(0, n, chunks + 1).astype(int)
    parts = [({k: v[a:b] for k, v in p.items()}, damping[a:b]) for a, b in zip(bounds[:-1], bounds[1:])]
    with warnings.catch_warnings():
        # JAX warns on any fork; the workers never call JAX
        warnings.filterwarnings("ignore", message="os.fork", category=RuntimeWarning)
        with ProcessPoolExecutor(chunks, mp_context=multiprocessing.get_context("fork")) as pool:
            results = pool.map(_compile_all, *zip(*[(model.topology, options, pc, dc) for pc, dc in parts]))
            return tuple(m for chunk in results for m in chunk)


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

    def ints(xs) -> tuple[int, ...]:
        return tuple(int(x) for x in xs)

    return Layout(
        qpos_joint=ints(mj.jnt_qposadr[jid]),
        qvel_joint=ints(mj.jnt_dofadr[jid]),
        actuator_joint=ints(aid),
        foot_geoms=ints(foot_geoms),
        body_geoms=ints(body_geoms),
        sole_bodies=ints(mujoco.mj_name2id(mj, mujoco.mjtObj.mjOBJ_BODY, n) for n in sole_frames),
        root_body=int(mujoco.mj_name2id(mj, mujoco.mjtObj.mjOBJ_BODY, topo.link_names[0])),
    )
