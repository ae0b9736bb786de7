"""The designs a collaboration run compares: the original robot, design C as built in its file, multipliers.

Design C is the paper's built robot read from ``robot/model_C.urdf``
(:func:`codesign_jax.paper.paper_design_model`: its own geometry and masses),
not the default robot rescaled by C's multipliers (which recomputes the masses
from the shapes). Its topology is the default robot's up to the model's name and
the last digits of three joint axes, so it is put on the default topology:
every design then shares one compiled plan, posture and simulation program and
stacks into one batch.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from ..model import Model, Topology
from ..robots import stickbot, stickbot_design_space
from .plan import CollabError

#: How far a design's joint axes may differ from the default robot's to share its topology.
AXIS_TOLERANCE = 1e-6


def on_topology(model: Model, topology: Topology) -> Model:
    """``model``'s parameters on ``topology``, which must match it up to the name and joint-axis rounding.

    Raises:
        CollabError: naming the first field that differs.
    """
    for f in dataclasses.fields(Topology):
        a, b = getattr(model.topology, f.name), getattr(topology, f.name)
        if f.name == "name":
            continue
        if f.name == "joint_axes":
            if np.shape(a) != np.shape(b) or not np.allclose(
                np.asarray(a, float), np.asarray(b, float), atol=AXIS_TOLERANCE
            ):
                raise CollabError(f"design '{model.name}': joint axes differ from the default robot's")
        elif a != b:
            raise CollabError(f"design '{model.name}': topology field '{f.name}' differs from the default robot's")
    return Model(topology, model.params)


def collab_design(name: str, reference_dir=None) -> Model:
    """The robot model of a design name: ``original``, ``C`` (``model_C.urdf`` as built; B likewise) or 8
    comma-separated length multipliers of the default robot (masses from the shapes).

    Raises:
        ConfigError / CollabError: an unknown name, a missing file, multipliers out of the space.
    """
    base = stickbot()
    if name == "original":
        return base
    if name in ("B", "C"):
        from ..paper import paper_design_model
        from ..reference import require_reference_dir

        root = require_reference_dir(reference_dir, need="robot", why=f"--design {name}")
        return on_topology(paper_design_model(root, name), base.topology)
    space = stickbot_design_space()
    try:
        vec = np.array([float(v) for v in name.split(",")])
    except ValueError:
        raise CollabError(f"design '{name}': expected 'original', 'C' or {space.size} multipliers") from None
    if vec.shape != (space.size,):
        raise CollabError(f"design '{name}': expected {space.size} multipliers ({', '.join(space.names)})")
    space.validate(vec, check_bounds=False)
    return on_topology(space.apply_model(vec), base.topology)
