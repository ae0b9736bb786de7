"""The load: a floating solid box with handle frames for the robot's and the human's hands.

Defaults are the paper's load (5 kg, 0.5 x 0.5 x 0.025 m, handles at
x = +-0.25, y = +-0.2, z = 0.025 in the box frame). Differences from the
published box file, on purpose: the inertia is the solid box's (the file
carries ixx = iyy = 0.0418, izz = 0.0833 kg m^2, not those of its box), and
the four handle frames are massless (the file gives each 0.01 kg).

Frames: ``box`` (the body and floating base, at the box centre),
``handle_robot_left`` / ``handle_robot_right`` (x = +handle_x, y = +-handle_y),
``handle_human_left`` / ``handle_human_right`` (x = -handle_x, y = +-handle_y),
all at z = handle_z with the box's orientation.
"""

from __future__ import annotations

import math

import jax
import numpy as np

from .. import shapes
from ..errors import ModelError
from ..model import Model, Topology, add_frame, make_params

HANDLES = ("handle_robot_left", "handle_robot_right", "handle_human_left", "handle_human_right")


def _finite(what: str, value) -> float:
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ModelError(f"box_load: {what} must be a number, got {value!r}") from None
    if not math.isfinite(v):
        raise ModelError(f"box_load: {what}={value!r} is not finite")
    return v


def box_load(
    size: tuple[float, float, float] = (0.5, 0.5, 0.025),
    mass: float = 5.0,
    handle_x: float = 0.25,
    handle_y: float = 0.2,
    handle_z: float = 0.025,
    dtype=None,
) -> Model:
    """A floating single-body box of uniform density with four handle frames.

    Args:
        size: (x, y, z) edge lengths (m), all positive.
        mass: mass (kg), positive.
        handle_x, handle_y, handle_z: handle offsets from the box centre (m);
            robot handles at x = +handle_x, human handles at x = -handle_x,
            left at y = +handle_y, right at y = -handle_y.
        dtype: float32 or float64 (default: JAX's default float).

    Returns:
        A floating-base model with one body ``box`` (nq = 7, nv = 6).

    Raises:
        ModelError: a non-positive or non-finite size or mass, non-finite handle offsets.
    """
    dims = np.asarray(size, dtype=float) if np.ndim(size) == 1 else None
    if dims is None or dims.shape != (3,):
        raise ModelError(f"box_load: size must be 3 edge lengths (x, y, z) in m, got {size!r}")
    if not np.all(np.isfinite(dims)) or np.any(dims <= 0):
        raise ModelError(f"box_load: size={tuple(size)} must be positive and finite")
    m = _finite("mass", mass)
    if m <= 0:
        raise ModelError(f"box_load: mass={mass!r} must be positive")
    hx, hy, hz = (_finite(n, v) for n, v in (("handle_x", handle_x), ("handle_y", handle_y), ("handle_z", handle_z)))
    dtype = np.dtype(dtype or jax.dtypes.canonicalize_dtype(np.float64))
    inertia = np.diag(np.asarray(shapes.inertia_diagonal("box", dims, np.asarray(m))))
    topo = Topology(
        name="box",
        link_names=("box",),
        parents=(-1,),
        joint_names=("",),
        joint_types=("root",),
        joint_axes=((1.0, 0.0, 0.0),),
        visual_shapes=("box",),
        floating_base=True,
    )
    params = make_params(1, 0, dtype=dtype, mass=[m], inertia=inertia[None], visual_size=dims[None])
    model = Model(topo, params)
    for name, xyz in zip(HANDLES, ((hx, hy, hz), (hx, -hy, hz), (-hx, hy, hz), (-hx, -hy, hz))):
        model = add_frame(model, name, "box", xyz)
    return model
