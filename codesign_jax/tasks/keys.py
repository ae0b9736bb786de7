"""Per-candidate random keys derived from the design vector itself."""

from __future__ import annotations

import jax
import jax.numpy as jnp


def candidate_key(key: jax.Array, design: jax.Array) -> jax.Array:
    """``key`` folded with a hash of ``design`` ((n,) multipliers).

    A candidate's random restarts then depend on its design alone, never on its
    chunk, padding or device. The modulus is a float so that the hash stays
    inside int32 in float32 (x64 off) as well as float64 runs.
    """
    return jax.random.fold_in(key, jnp.asarray(jnp.sum(design * 1e6) % 2.0**31, jnp.int32))
