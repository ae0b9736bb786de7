"""Volume and inertia of the primitive shapes links are made of (uniform density).

Sizes follow :class:`~codesign_jax.model.Params.visual_size`: box (x, y, z),
cylinder (radius, length, 0) with its axis along the shape's z, sphere
(radius, 0, 0). Inertias are about the shape's centre in the shape's axes.
"""

from __future__ import annotations

import jax.numpy as jnp

SHAPE_CODES = {"none": 0, "box": 1, "cylinder": 2, "sphere": 3}


def volume(shape: str, size: jnp.ndarray) -> jnp.ndarray:
    """Volume (m^3) of one primitive; ``size`` (..., 3)."""
    if shape == "box":
        return size[..., 0] * size[..., 1] * size[..., 2]
    if shape == "cylinder":
        return jnp.pi * size[..., 0] ** 2 * size[..., 1]
    if shape == "sphere":
        return 4.0 / 3.0 * jnp.pi * size[..., 0] ** 3
    raise ValueError(f"no volume for shape '{shape}'")


def inertia_diagonal(shape: str, size: jnp.ndarray, mass: jnp.ndarray) -> jnp.ndarray:
    """Principal inertia (..., 3) of a solid primitive of ``mass`` about its centre."""
    if shape == "box":
        x2, y2, z2 = size[..., 0] ** 2, size[..., 1] ** 2, size[..., 2] ** 2
        return mass[..., None] / 12.0 * jnp.stack([y2 + z2, x2 + z2, x2 + y2], -1)
    if shape == "cylinder":
        r2, h2 = size[..., 0] ** 2, size[..., 1] ** 2
        side = mass / 12.0 * (3.0 * r2 + h2)
        return jnp.stack([side, side, 0.5 * mass * r2], -1)
    if shape == "sphere":
        i = 0.4 * mass * size[..., 0] ** 2
        return jnp.stack([i, i, i], -1)
    raise ValueError(f"no inertia for shape '{shape}'")


def principal_length(shape: str, size: jnp.ndarray) -> jnp.ndarray:
    """The length a length multiplier stretches: box z, cylinder length, sphere diameter."""
    if shape == "box":
        return size[..., 2]
    if shape == "cylinder":
        return size[..., 1]
    if shape == "sphere":
        return 2.0 * size[..., 0]
    raise ValueError(f"no principal length for shape '{shape}'")


def stretch(shape: str, size: jnp.ndarray, multiplier: jnp.ndarray) -> jnp.ndarray:
    """Size after stretching the principal length by ``multiplier`` (sphere: uniform)."""
    if shape == "box":
        return size.at[..., 2].multiply(multiplier)
    if shape == "cylinder":
        return size.at[..., 1].multiply(multiplier)
    if shape == "sphere":
        return size * multiplier
    raise ValueError(f"cannot stretch shape '{shape}'")
