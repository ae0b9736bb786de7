"""Loads of several masses: one box model rescaled to each load mass of a problem (batched by stacking)."""

from __future__ import annotations

import jax.numpy as jnp

from ..model import Model


def with_load_mass(load: Model, mass) -> Model:
    """The load with total mass ``mass`` (kg): masses and inertias scaled, CoMs kept.

    ``mass`` may be an array (...,): the result is then a batch of loads (stack them with
    :func:`~codesign_jax.model.stack_models` or map over it).
    """
    total = jnp.sum(load.params.mass, axis=-1)
    s = jnp.asarray(mass, load.params.mass.dtype) / total
    p = load.params
    return Model(load.topology, p.replace(mass=p.mass * s[..., None], inertia=p.inertia * s[..., None, None, None]))


__all__ = ["with_load_mass"]
