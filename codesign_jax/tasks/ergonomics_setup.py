"""Setup of the human-only ergonomics profile (Appendix B): load, hands, frames, limits, gravity, search.

An :class:`ErgonomicsSetup` names every choice the profile's posture problem makes;
:data:`PRESETS` holds the project's default (today's problem) and ``paper``, the
setup of the paper's published code as far as its code and solutions show
(DESIGN.md §4, ``paper_setup.json`` of the reference folder, read at run time):

* ``load``: ``none``; ``box`` (``load_mass`` kg held with both hands: under ``hands =
  height`` or a separation without a bar its weight hangs half from each grasp frame as
  a point mass, so no horizontal force); ``bar`` (a light bar of ``load_mass`` kg whose
  handles the hands grasp, with contact forces; needs ``hands = separation``).
* ``hands``: ``height`` (each grasp frame at world height h, ``H = H*`` per hand, as in
  the paper's Appendix B) or ``separation`` (hands ``hand_separation`` m apart across
  the body, at (0, +-s/2, h)).
* ``grasp``: ``hand_com`` (frames ``LeftHandCOM``/``RightHandCOM``) or ``wrist``
  (``LeftHand``/``RightHand``, the paper's).
* ``height_reference``: ``sole`` (soles flat on the floor z = 0, h above the floor) or
  ``origin`` (toe frames flat at z = :data:`PAPER_TOE_HEIGHT`, h above the world origin,
  as in the paper's published solutions: its floor lies about 0.08 m below the origin).
* ``joint_limits``: ``urdf`` (the model's) or ``paper`` (the paper code's limits; its
  left and right hip-pitch and several other limits are asymmetric as published and kept
  as data).
* ``gravity`` (m/s^2): :data:`DEFAULT_GRAVITY` or :data:`STANDARD_GRAVITY`.
* ``start``: ``nominal`` (upright at the neutral joints) or ``paper`` (the paper code's
  initial human posture); ``search``: ``global`` (restarts + continuation + polish, the
  project's) or ``local`` (one solve per problem from the start, as the paper's IPOPT).
"""

from __future__ import annotations

import dataclasses
import json
import os

import jax.numpy as jnp
import numpy as np

from ..config import ERGONOMICS_CHOICES, ERGONOMICS_PRESETS
from ..errors import CodesignError
from ..kinematics import GRAVITY
from ..model import Model

#: Standard gravity (m/s^2, ISO 80000-3), the paper code's library default.
STANDARD_GRAVITY = 9.80665
#: The project's gravity (m/s^2; pinocchio's default), the statics' default.
DEFAULT_GRAVITY = -float(GRAVITY[2])
#: Height (m) of the human's toe frames in the paper's published solutions (-0.0639 to -0.0674).
PAPER_TOE_HEIGHT = -0.065
PAPER_SETUP_FILE = "paper_setup.json"
GRASP_FRAMES = {"hand_com": ("LeftHandCOM", "RightHandCOM"), "wrist": ("LeftHand", "RightHand")}


@dataclasses.dataclass(frozen=True)
class ErgonomicsSetup:
    """Every choice of the profile's posture problem (module docstring)."""

    effort: str = "torque"
    load: str = "bar"
    hands: str = "separation"
    hand_separation: float = 0.4
    grasp: str = "hand_com"
    height_reference: str = "sole"
    joint_limits: str = "urdf"
    gravity: float = DEFAULT_GRAVITY
    start: str = "nominal"
    search: str = "global"

    def __post_init__(self) -> None:
        for key, choices in ERGONOMICS_CHOICES.items():
            if getattr(self, key) not in choices:
                raise CodesignError(f"ergonomics {key} must be one of {', '.join(choices)}, got '{getattr(self, key)}'")
        if not (np.isfinite(self.gravity) and self.gravity > 0):
            raise CodesignError(f"ergonomics gravity must be a positive number (m/s^2), got {self.gravity}")
        if not self.hand_separation > 0:
            raise CodesignError(f"hand separation must be positive, got {self.hand_separation}")
        if self.load == "bar" and self.hands != "separation":
            raise CodesignError("load 'bar' needs hands 'separation' (its handles fix the hands' separation)")

    @property
    def needs_reference(self) -> bool:
        """True when the setup reads the paper code's figures (paper_setup.json)."""
        return self.joint_limits == "paper" or self.start == "paper"

    def as_dict(self) -> dict:
        return dataclasses.asdict(self)


PRESETS = {
    "default": ErgonomicsSetup(),
    "paper": ErgonomicsSetup(
        load="none",
        hands="height",
        grasp="wrist",
        height_reference="origin",
        joint_limits="paper",
        gravity=STANDARD_GRAVITY,
        start="paper",
        search="local",
    ),
}
assert tuple(PRESETS) == ERGONOMICS_PRESETS


def setup_from(preset: str = "default", **overrides) -> ErgonomicsSetup:
    """The preset's setup with ``overrides`` (keys of :class:`ErgonomicsSetup`; None: keep)."""
    if preset not in PRESETS:
        raise CodesignError(f"unknown ergonomics preset '{preset}'; presets are {', '.join(PRESETS)}")
    given = {k: v for k, v in overrides.items() if v is not None}
    unknown = sorted(set(given) - {f.name for f in dataclasses.fields(ErgonomicsSetup)})
    if unknown:
        raise CodesignError(f"unknown ergonomics setting(s) {unknown}")
    return dataclasses.replace(PRESETS[preset], **given)


def paper_setup(reference_dir: str | os.PathLike | None = None) -> dict:
    """The paper code's figures (``paper_setup.json`` of the reference folder or its parent)."""
    from ..robots.human import reference_dir_path

    folder = reference_dir_path(reference_dir)
    for path in (folder / PAPER_SETUP_FILE, folder.parent / PAPER_SETUP_FILE):
        if path.is_file():
            return json.loads(path.read_text())
    raise CodesignError(
        f"the paper setup needs {PAPER_SETUP_FILE} of the reference folder: not found in {folder} or {folder.parent}"
    )


def paper_joint_limits(figures: dict, dof_names) -> dict[str, tuple[float, float]]:
    """{joint: (lower, upper)} rad of the paper code, for the model's joints it lists."""
    limits = figures["human_joint_limits_rad"]
    return {n: (float(limits[n][0]), float(limits[n][1])) for n in dof_names if n in limits}


def paper_start(figures: dict, model: Model) -> np.ndarray:
    """The paper code's initial human posture as a posture vector ``z`` (6 + D,).

    Joints from its degrees (others 0); base at its position (its heading, a half turn about
    z, is replaced by the task's: the human-only problem is invariant under heading)."""
    names = model.topology.dof_names
    z = np.zeros(6 + len(names))
    z[:3] = figures["human_initial_base"]["position"]
    for joint, deg in figures["human_initial_posture_deg"].items():
        if joint in names:
            z[6 + names.index(joint)] = np.deg2rad(deg)
    return z


def with_hand_loads(humans: Model, frames: tuple[str, str], mass: float) -> Model:
    """Humans holding ``mass`` kg split evenly as point masses at the two grasp frames.

    Statics only see masses and CoMs, so this is exactly a vertical force of ``m g / 2`` at
    each frame; the frames' inertias take the point masses' parallel-axis terms."""
    if mass == 0:
        return humans
    p = humans.params
    topo = humans.topology
    for frame in frames:
        i = topo.link_index(frame)
        m0 = p.mass[..., i]
        c0 = p.com[..., i, :]
        mh = jnp.asarray(mass / 2, p.mass.dtype)
        m1 = m0 + mh
        c1 = (m0[..., None] * c0) / m1[..., None]  # the point mass sits at the frame's origin
        d0, dh = c0 - c1, -c1

        def shift(m, d):
            return m[..., None, None] * (
                jnp.sum(d * d, -1)[..., None, None] * jnp.eye(3, dtype=d.dtype) - d[..., :, None] * d[..., None, :]
            )

        inertia = p.inertia[..., i, :, :] + shift(m0, d0) + shift(jnp.broadcast_to(mh, m0.shape), dh)
        p = p.replace(
            mass=p.mass.at[..., i].set(m1),
            com=p.com.at[..., i, :].set(c1),
            inertia=p.inertia.at[..., i, :, :].set(inertia),
        )
    return Model(topo, p)
