"""Human models: the 48-DoF reference subjects read from URDF, and an anthropometric generator.

Both kinds share one topology (link, joint and frame names, order, axes,
visual shape kinds, joint limits), so reference and generated humans of one
joint list stack into one batched model with :func:`~codesign_jax.model.stack_models`.

Frames (links of the model):

* ``Pelvis``: the floating base.
* ``LeftSole`` / ``RightSole``: massless frames added at the centre of the
  bottom face of the foot boxes ``LeftFoot`` / ``RightFoot``, axes parallel to
  the foot frame (z up at the neutral posture), for feet-flat contacts written
  as for the robot's ``l_sole`` / ``r_sole``.
* ``LeftHandCOM`` / ``RightHandCOM``: the grasp frames, the hand links' fixed
  child frames of the reference files (0.01 g in the files, massless in
  generated humans).
* ``LeftToe`` / ``RightToe``, ``LeftHand`` / ``RightHand``, ``Head``: links.

The generator (:func:`generate_human`) scales every length (joint origins,
visual sizes and centres) in proportion to body height and every segment mass
in proportion to body mass. The ratios are fitted to the eight reference
subjects: each length ratio is the least-squares fit through the origin of
that length against height over the subjects (residuals up to about 10 %:
the subjects were measured, not generated), all multiplied by one common
factor (1/1.003) so that the model's stature equals the requested height
(the reference files are 0.3 % taller than their subjects' stated heights),
and each mass fraction is the
subjects' mean (it is the same for all eight), normalized so that the
segments add up to the body mass exactly. This is the convention of the
classic anthropometric tables (Winter; Dumas/de Leva): lengths are fractions
of stature, masses fractions of body mass. CoMs sit at the visual centres and
inertias are the solid-shape inertias at the segment masses, as in the
reference files (their neck inertia excepted, which is not its cylinder's).
"""

from __future__ import annotations

import dataclasses
import functools
import math
import os
from collections.abc import Iterable, Sequence
from pathlib import Path
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from .. import shapes
from ..errors import ModelError, URDFError
from ..model import Model, Topology, add_frame, make_params, reduce_model, stack_models
from ..precision import precise_jit
from ..reference import ENV_VAR as ENV_VAR
from ..reference import part_dir, require_reference_dir
from ..spatial import rpy_to_matrix

#: The 33 joints the paper optimizes human postures over (the others are locked at 0).
PAPER_HUMAN_JOINTS = (
    "jT1C7_roty", "jT9T8_roty", "jL1T12_roty", "jL4L3_roty", "jL5S1_roty",
    "jLeftC7Shoulder_rotx", "jLeftShoulder_rotx", "jLeftShoulder_roty", "jLeftShoulder_rotz",
    "jLeftElbow_roty", "jLeftElbow_rotz", "jLeftWrist_rotx", "jLeftWrist_rotz",
    "jRightC7Shoulder_rotx", "jRightShoulder_rotx", "jRightShoulder_roty", "jRightShoulder_rotz",
    "jRightElbow_roty", "jRightElbow_rotz", "jRightWrist_rotx", "jRightWrist_rotz",
    "jLeftHip_rotx", "jLeftHip_roty", "jLeftKnee_roty", "jLeftAnkle_rotx", "jLeftAnkle_roty", "jLeftAnkle_rotz",
    "jRightHip_rotx", "jRightHip_roty", "jRightKnee_roty", "jRightAnkle_rotx", "jRightAnkle_roty", "jRightAnkle_rotz",
)  # fmt: skip


class Subject(NamedTuple):
    """Body mass (kg) and height (m) of a reference subject."""

    mass_kg: float
    height_m: float


#: The eight reference subjects: {number: Subject(mass kg, height m)}.
REFERENCE_SUBJECTS = {
    1: Subject(62.2, 1.68),
    2: Subject(79.4, 1.76),
    3: Subject(75.4, 1.80),
    4: Subject(72.7, 1.82),
    5: Subject(55.0, 1.68),
    6: Subject(71.2, 1.79),
    7: Subject(78.9, 1.78),
    8: Subject(55.2, 1.66),
}

HEIGHT_RANGE = (1.0, 2.3)  # m, heights the generator accepts
MASS_RANGE = (20.0, 250.0)  # kg, body masses the generator accepts
EFFORT = 30.0  # N m, the reference files' (placeholder) effort limit of every joint
VELOCITY = 1.0  # rad/s, the reference files' velocity limit of every joint
NAME = "human"  # topology name of every human, so that reference and generated ones stack

# One row per segment, in the reference files' link order:
# (link, parent, joint prefix, rotation axes, mass fraction, visual shape,
#  joint origin / height, visual size / height, visual centre / height,
#  visual rpy / (pi/2), limits (lower, upper) rad per axis).
# A segment with axes "xyz" is the chain prefix_rotx -> link_f1, prefix_roty ->
# link_f2, prefix_rotz -> link (massless _f links, the origin on the first joint);
# a single axis gives one joint prefix_rot<axis>; "" with a prefix is a fixed joint.
_SEGMENTS = (
    ('Pelvis', None, '', '', 0.08, 'box', (0, 0, 0), (0.088953, 0.162973, 0.060466), (0, 0, 0.031647), (0, 0, 0), ()),
    ('L5', 'Pelvis', 'jL5S1', 'xy', 0.102, 'box', (-0.000289, 0, 0.061881), (0.088953, 0.105099, 0.051505), (0, 0, 0.025752), (0, 0, 0), ((-0.610865, 0.610865), (-0.523599, 1.309))),
    ('L3', 'L5', 'jL4L3', 'xy', 0.102, 'box', (0.000524, 0, 0.051505), (0.088953, 0.105099, 0.04652), (0, 0, 0.02326), (0, 0, 0), ((-0.610865, 0.610865), (-0.523599, 1.309))),
    ('T12', 'L3', 'jL1T12', 'xy', 0.102, 'box', (0, 0, 0.04652), (0.088953, 0.105099, 0.04652), (0, 0, 0.02326), (0, 0, 0), ((-0.610865, 0.610865), (-0.523599, 1.309))),
    ('T8', 'T12', 'jT9T8', 'xyz', 0.04, 'box', (0, 0, 0.04652), (0.077805, 0.032362, 0.065898), (0, 0, 0.032949), (0, 0, 0), ((-0.349066, 0.349066), (-0.261799, 0.698132), (-0.610865, 0.610865))),
    ('Neck', 'T8', 'jT1C7', 'xyz', 0.012, 'cylinder', (0, 0, 0.065898), (0.008605, 0.053691, 0), (0, 0, 0.026845), (0, 0, 0), ((-0.610865, 0.610865), (-0.959931, 1.5708), (-1.22173, 1.22173))),
    ('Head', 'Neck', 'jC1Head', 'xy', 0.036, 'sphere', (0.000424, 0, 0.053691), (0.054979, 0, 0), (0, 0, 0.054979), (0, 0, 0), ((-0.610865, 0.610865), (-0.436332, 0.174533))),
    ('RightShoulder', 'T8', 'jRightC7Shoulder', 'x', 0.031, 'cylinder', (0, -0.016181, 0.037098), (0.01523, 0.085496, 0), (0, -0.042748, 0), (1, 0, 0), ((-0.785398, 0.0872665),)),
    ('RightUpperArm', 'RightShoulder', 'jRightShoulder', 'xyz', 0.03, 'cylinder', (0, -0.085496, 0), (0.018324, 0.168314, 0), (0, -0.084156, 0), (1, 0, 0), ((-2.35619, 1.5708), (-1.5708, 1.5708), (-0.785398, 3.14159))),
    ('RightForeArm', 'RightUpperArm', 'jRightElbow', 'yz', 0.02, 'cylinder', (0, -0.168314, 0), (0.012216, 0.138468, 0), (0, -0.069234, 0), (1, 0, 0), ((-1.5708, 1.48353), (0.0, 2.53073))),
    ('RightHand', 'RightForeArm', 'jRightWrist', 'xz', 0.006, 'box', (3.4e-05, -0.138468, 0), (0.069358, 0.104037, 0.024432), (0, -0.052019, 0), (0, 0, 0), ((-0.872665, 1.0472), (-0.523599, 0.349066))),
    ('RightHandCOM', 'RightHand', 'jRightHandCOM', '', 0, 'box', (0, -0.05503, 0), (0, 0, 0), (0, 0, 0), (0, 0, 0), ()),
    ('LeftShoulder', 'T8', 'jLeftC7Shoulder', 'x', 0.031, 'cylinder', (0, 0.016181, 0.037098), (0.01523, 0.085496, 0), (0, 0.042748, 0), (1, 0, 0), ((-0.0872665, 0.785398),)),
    ('LeftUpperArm', 'LeftShoulder', 'jLeftShoulder', 'xyz', 0.03, 'cylinder', (0, 0.085496, 0), (0.018324, 0.168314, 0), (0, 0.084156, 0), (1, 0, 0), ((-1.5708, 2.35619), (-1.5708, 1.5708), (-3.14159, 0.785398))),
    ('LeftForeArm', 'LeftUpperArm', 'jLeftElbow', 'yz', 0.02, 'cylinder', (0, 0.168314, 0), (0.012216, 0.138468, 0), (0, 0.069234, 0), (1, 0, 0), ((-1.5708, 1.48353), (-2.53073, 0.0))),
    ('LeftHand', 'LeftForeArm', 'jLeftWrist', 'xz', 0.006, 'box', (3.4e-05, 0.138468, 0), (0.069358, 0.104037, 0.024432), (0, 0.052019, 0), (0, 0, 0), ((-1.0472, 0.872665), (-0.349066, 0.523599))),
    ('LeftHandCOM', 'LeftHand', 'jLeftHandCOM', '', 0, 'box', (0, 0.05503, 0), (0, 0, 0), (0, 0, 0), (0, 0, 0), ()),
    ('RightUpperLeg', 'Pelvis', 'jRightHip', 'xyz', 0.125, 'cylinder', (0.000144, -0.05255, 0.001414), (0.034839, 0.276227, 0), (0, 0, -0.138113), (0, 0, 0), ((-0.785398, 0.523599), (-2.0944, 0.261799), (-0.785398, 0.785398))),
    ('RightLowerLeg', 'RightUpperLeg', 'jRightKnee', 'yz', 0.0365, 'cylinder', (-7e-06, 0, -0.276227), (0.022779, 0.247385, 0), (0, 0, -0.123693), (0, 0, 0), ((0.0, 2.35619), (-0.698132, 0.523599))),
    ('RightFoot', 'RightLowerLeg', 'jRightAnkle', 'xyz', 0.013, 'box', (2.4e-05, 0, -0.247385), (0.109259, 0.045558, 0.044966), (0.032857, 0, -0.022483), (0, 0, 0), ((-0.610865, 0.785398), (-0.523599, 0.872665), (-0.436332, 0.872665))),
    ('RightToe', 'RightFoot', 'jRightBallFoot', 'y', 0.0015, 'box', (0.087485, 0, -0.037507), (0.040424, 0.045558, 0.009259), (0.020212, 0, 0), (0, 0, 0), ((-0.174533, 1.5708),)),
    ('LeftUpperLeg', 'Pelvis', 'jLeftHip', 'xyz', 0.125, 'cylinder', (0.000144, 0.05255, 0.001414), (0.034839, 0.276227, 0), (0, 0, -0.138113), (0, 0, 0), ((-0.523599, 0.785398), (-2.0944, 0.261799), (-0.785398, 0.785398))),
    ('LeftLowerLeg', 'LeftUpperLeg', 'jLeftKnee', 'yz', 0.0365, 'cylinder', (-7e-06, 0, -0.276227), (0.022779, 0.247385, 0), (0, 0, -0.123693), (0, 0, 0), ((0.0, 2.35619), (-0.523599, 0.698132))),
    ('LeftFoot', 'LeftLowerLeg', 'jLeftAnkle', 'xyz', 0.013, 'box', (2.4e-05, 0, -0.247385), (0.109259, 0.045558, 0.044966), (0.032857, 0, -0.022483), (0, 0, 0), ((-0.785398, 0.610865), (-0.523599, 0.872665), (-0.872665, 0.436332))),
    ('LeftToe', 'LeftFoot', 'jLeftBallFoot', 'y', 0.0015, 'box', (0.087485, 0, -0.037507), (0.040424, 0.045558, 0.009259), (0.020212, 0, 0), (0, 0, 0), ((-0.174533, 1.5708),)),
)  # fmt: skip

_AXES = {"x": (1.0, 0.0, 0.0), "y": (0.0, 1.0, 0.0), "z": (0.0, 0.0, 1.0)}


@functools.lru_cache(maxsize=1)
def _template():
    """Static topology of the 48-DoF human (no sole frames) and per-link ratio arrays."""
    names, parents, jnames, jtypes, axes, vshapes = [], [], [], [], [], []
    jpos, vsize, vpos, vrpy, frac, limits = [], [], [], [], [], []
    O = (0.0, 0.0, 0.0)

    def link(name, parent, joint, jtype, axis, origin, shape="none", mass=0.0, size=O, centre=O, rpy=O):
        names.append(name)
        parents.append(-1 if parent is None else names.index(parent))
        jnames.append(joint)
        jtypes.append(jtype)
        axes.append(axis)
        jpos.append(origin)
        vshapes.append(shape)
        frac.append(mass)
        vsize.append(size)
        vpos.append(centre)
        vrpy.append(rpy)

    for name, parent, prefix, rot, mass, shape, origin, size, centre, rpy, lims in _SEGMENTS:
        rpy = tuple(math.pi / 2 * r for r in rpy)
        visual = dict(shape=shape, mass=mass, size=size, centre=centre, rpy=rpy)
        if parent is None:
            link(name, None, "", "root", _AXES["x"], O, **visual)
        elif not rot:
            link(name, parent, prefix, "fixed", _AXES["x"], origin, **visual)
        else:
            for k, a in enumerate(rot):
                last = k == len(rot) - 1
                lname = name if last else f"{name}_f{k + 1}"
                parent_k = parent if k == 0 else (f"{name}_f{k}")
                link(
                    lname,
                    parent_k,
                    f"{prefix}_rot{a}",
                    "revolute",
                    _AXES[a],
                    origin if k == 0 else O,
                    **(visual if last else {}),
                )
            limits.extend(lims)
    topo = Topology(
        name=NAME,
        link_names=tuple(names),
        parents=tuple(parents),
        joint_names=tuple(jnames),
        joint_types=tuple(jtypes),
        joint_axes=tuple(axes),
        visual_shapes=tuple(vshapes),
        floating_base=True,
    )
    frac = np.asarray(frac, dtype=float)
    jpos, vsize, vpos = (np.asarray(x, dtype=float) for x in (jpos, vsize, vpos))
    # The fitted ratios give a stature 0.3 % above height (so do the reference
    # files against their subjects' stated heights); one common factor makes
    # the generated stature equal the requested height.
    k = 1.0 / _stature(topo, jpos, vsize, vpos)
    arrays = dict(
        joint_pos=k * jpos,
        visual_size=k * vsize,
        visual_pos=k * vpos,
        visual_rot=np.stack([rpy_to_matrix(np.asarray(r)) for r in vrpy]),
        mass_fraction=frac / frac.sum(),  # normalized: segment masses add up to the body mass
        limits=np.asarray(limits, dtype=float),
    )
    return topo, arrays


def _stature(topo: Topology, joint_pos, visual_size, visual_pos) -> float:
    """Sole-to-head-top height at the neutral posture (joint frames are unrotated there)."""
    p = np.zeros((topo.num_links, 3))
    for i in range(1, topo.num_links):
        p[i] = p[topo.parents[i]] + joint_pos[i]
    head, foot = topo.link_index("Head"), topo.link_index("LeftFoot")
    top = p[head, 2] + visual_pos[head, 2] + visual_size[head, 0]
    sole = p[foot, 2] + visual_pos[foot, 2] - 0.5 * visual_size[foot, 2]
    return float(top - sole)


def _dtype(dtype):
    return np.dtype(dtype or jax.dtypes.canonicalize_dtype(np.float64))


def _check_joints(joints: Sequence[str] | None) -> tuple[str, ...] | None:
    if joints is None:
        return None
    if isinstance(joints, str):
        raise ModelError(f"joints must be a sequence of joint names, got the string '{joints}'")
    joints = tuple(joints)
    topo, _ = _template()
    known = set(topo.dof_names)
    unknown = [j for j in joints if j not in known]
    if unknown:
        raise ModelError(f"the human has no joints named {unknown} (its 48 joints: {', '.join(topo.dof_names)})")
    dup = sorted({j for j in joints if joints.count(j) > 1})
    if dup:
        raise ModelError(f"joint list names joints more than once: {dup}")
    return joints


def _sole_offset(params, foot: int) -> np.ndarray:
    """Centre of the bottom face (lowest along the foot frame's z) of foot box ``foot``."""
    size = np.asarray(params.visual_size[foot], dtype=float)
    centre = np.asarray(params.visual_pos[foot], dtype=float)
    R = np.asarray(params.visual_rot[foot], dtype=float)
    half_z = 0.5 * np.abs(R[2]) @ size  # half extent of the (rotated) box along the foot z
    return centre - np.array([0.0, 0.0, half_z])


def _finish(model: Model, joints: tuple[str, ...] | None) -> Model:
    """Add the sole frames and reduce to ``joints``: the one path reference and generated humans share."""
    topo = model.topology
    for side in ("Left", "Right"):
        foot = topo.link_index(f"{side}Foot")
        if topo.visual_shapes[foot] != "box":
            raise ModelError(
                f"human '{topo.name}': link '{side}Foot' has visual '{topo.visual_shapes[foot]}', a box is needed for the sole frame"
            )
        model = add_frame(model, f"{side}Sole", f"{side}Foot", _sole_offset(model.params, foot))
    return model if joints is None else reduce_model(model, joints)


def reference_dir_path(reference_dir: str | os.PathLike | None = None) -> Path:
    """The directory holding ``humanSubject0N_48dof.urdf``, found as :mod:`codesign_jax.reference` says.

    The argument, else ``$CODESIGN_REFERENCE_DIR``, else the default locations; each may be
    the reference root (with a ``human/`` folder) or the ``human/`` folder itself.

    Raises:
        ReferenceNotFoundError (a ``ModelError``): no folder found; the message lists the paths tried.
    """
    if reference_dir is not None and Path(reference_dir).is_dir():
        # A folder given explicitly is used as it is: a missing subject file is then named by the caller.
        return part_dir(reference_dir, "human")
    root = require_reference_dir(reference_dir, need="human", why="reference human subjects")
    return part_dir(root, "human")


def reference_human(
    subject: int,
    joints: Sequence[str] | None = PAPER_HUMAN_JOINTS,
    reference_dir: str | os.PathLike | None = None,
    dtype=None,
) -> Model:
    """A reference subject read from ``humanSubject0N_48dof.urdf``, reduced to ``joints``.

    Args:
        subject: subject number, 1 to 8 (see :data:`REFERENCE_SUBJECTS`).
        joints: joints kept movable (others locked at 0); ``None`` keeps all 48.
        reference_dir: directory of the reference files (the reference root or
            its ``human/`` folder); default: see :mod:`codesign_jax.reference`.
        dtype: float32 or float64 (default: JAX's default float).

    Returns:
        A floating-base model (base ``Pelvis``) with the frames of the module docstring.

    Raises:
        ModelError: unknown subject, no reference directory, unknown joint names.
        URDFError: the subject's file is missing or cannot be read.
    """
    if (
        not isinstance(subject, (int, np.integer))
        or isinstance(subject, bool)
        or int(subject) not in REFERENCE_SUBJECTS
    ):
        raise ModelError(f"unknown reference subject {subject!r}; subjects are {sorted(REFERENCE_SUBJECTS)}")
    joints = _check_joints(joints)
    path = reference_dir_path(reference_dir) / f"humanSubject{int(subject):02d}_48dof.urdf"
    if not path.is_file():
        raise URDFError(f"reference human file not found: {path}")
    from ..urdf import read_urdf

    model = read_urdf(path)
    model = Model(dataclasses.replace(model.topology, name=NAME), model.params.astype(_dtype(dtype)))
    template, _ = _template()
    if dataclasses.replace(model.topology, joint_types=template.joint_types) != template:
        raise URDFError(f"{path}: the file's links and joints are not those of the 48-DoF human template")
    return _finish(model, joints)


def _check_range(what: str, value, lo: float, hi: float, unit: str) -> float:
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ModelError(f"{what} must be a number, got {value!r}") from None
    if not (math.isfinite(v) and lo <= v <= hi):
        raise ModelError(f"{what}={value!r} is outside the supported range [{lo}, {hi}] {unit}")
    return v


def generated_params(height_m, mass_kg, dtype=None):
    """Parameters (full 48-DoF human, sole frames excluded) of the generated human; pure jnp.

    Linear in ``height_m`` (lengths) and ``mass_kg`` (masses); inertias are the
    solid-shape inertias. Traceable: ``jax.vmap`` over heights and masses works.
    """
    topo, a = _template()
    dtype = _dtype(dtype)
    h = jnp.asarray(height_m, dtype)
    m = jnp.asarray(mass_kg, dtype)
    size = jnp.asarray(a["visual_size"], dtype) * h
    centre = jnp.asarray(a["visual_pos"], dtype) * h
    mass = jnp.asarray(a["mass_fraction"], dtype) * m
    Rv = jnp.asarray(a["visual_rot"], dtype)
    inertia = jnp.zeros((topo.num_links, 3, 3), dtype)
    for shape in ("box", "cylinder", "sphere"):
        idx = np.array([i for i, s in enumerate(topo.visual_shapes) if s == shape])
        diag = shapes.inertia_diagonal(shape, size[idx], mass[idx])
        inertia = inertia.at[idx].set(jnp.einsum("kij,kj,klj->kil", Rv[idx], diag, Rv[idx]))
    base = make_params(
        topo.num_links,
        topo.num_dofs,
        dtype=dtype,
        visual_rot=a["visual_rot"],
        lower=a["limits"][:, 0],
        upper=a["limits"][:, 1],
        effort=np.full(topo.num_dofs, EFFORT),
        velocity=np.full(topo.num_dofs, VELOCITY),
    )
    return base.replace(
        joint_pos=jnp.asarray(a["joint_pos"], dtype) * h,
        mass=mass,
        com=centre,
        inertia=inertia,
        visual_size=size,
        visual_pos=centre,
    )


# One compiled program per dtype instead of dozens of eagerly dispatched ops per call.
_generated_params_jit = precise_jit(generated_params, static_argnames=("dtype",))


def generate_human(
    height_m: float, mass_kg: float, joints: Sequence[str] | None = PAPER_HUMAN_JOINTS, dtype=None
) -> Model:
    """An anthropometric human of body height ``height_m`` (m) and mass ``mass_kg`` (kg).

    Same topology as :func:`reference_human` for the same ``joints``; the ratios
    are described in the module docstring. The segment masses add up to
    ``mass_kg`` and the stature (sole to the top of the head at the neutral
    posture) is ``height_m``.

    Raises:
        ModelError: height outside [1.0, 2.3] m, mass outside [20, 250] kg,
            non-numbers, unknown joint names.
    """
    h = _check_range("height_m", height_m, *HEIGHT_RANGE, "m")
    m = _check_range("mass_kg", mass_kg, *MASS_RANGE, "kg")
    joints = _check_joints(joints)
    topo, _ = _template()
    dtype = _dtype(dtype)
    return _finish(Model(topo, _generated_params_jit(h, m, dtype.name)), joints)


def human_population(
    pairs: Iterable[tuple[float, float]] | None = None, joints: Sequence[str] | None = PAPER_HUMAN_JOINTS, dtype=None
) -> Model:
    """Generated humans stacked into one batched model (leading axis = human).

    Args:
        pairs: ``(height_m, mass_kg)`` per human; default the eight reference
            subjects' pairs, in subject order.
        joints: joints kept movable; ``None`` keeps all 48.
        dtype: float32 or float64.
    """
    if pairs is None:
        pairs = [(s.height_m, s.mass_kg) for s in REFERENCE_SUBJECTS.values()]
    pairs = list(pairs)
    if not pairs:
        raise ModelError("human_population needs at least one (height_m, mass_kg) pair")
    for pair in pairs:
        if len(pair) != 2:
            raise ModelError(f"population entries are (height_m, mass_kg) pairs, got {pair!r}")
    return stack_models([generate_human(h, m, joints, dtype) for h, m in pairs])


def reference_population(
    reference_dir: str | os.PathLike | None = None,
    subjects: Iterable[int] = tuple(REFERENCE_SUBJECTS),
    joints: Sequence[str] | None = PAPER_HUMAN_JOINTS,
    dtype=None,
) -> Model:
    """Reference subjects stacked into one batched model (leading axis = subject)."""
    subjects = list(subjects)
    if not subjects:
        raise ModelError("reference_population needs at least one subject")
    return stack_models([reference_human(s, joints, reference_dir, dtype) for s in subjects])
