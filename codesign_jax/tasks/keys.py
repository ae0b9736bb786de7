"""Per-candidate random keys derived from the exact bytes of the design vector."""

from __future__ import annotations

import jax
import jax.numpy as jnp


def design_words(design: jax.Array) -> jax.Array:
    """The bytes of ``design`` ((n,) floats) as (m,) uint32 words, in memory order.

    float32: one word per entry; float64: two (so no two distinct float64 vectors share
    words). Traceable; the same values give the same words under jit and vmap.
    """
    design = jnp.asarray(design)
    if design.ndim != 1:
        raise ValueError(f"candidate_key takes one design vector (n,), got shape {design.shape}")
    if not jnp.issubdtype(design.dtype, jnp.floating):
        raise ValueError(f"candidate_key takes a float design vector, got dtype {design.dtype}")
    if design.dtype.itemsize == 8:
        return jax.lax.bitcast_convert_type(design, jnp.uint32).reshape(-1)
    return jax.lax.bitcast_convert_type(design.astype(jnp.float32), jnp.uint32)


def candidate_key(key: jax.Array, design: jax.Array) -> jax.Array:
    """``key`` (the configuration's seed key) folded with every 32-bit word of ``design``'s bytes.

    A candidate's random restarts then depend on its design alone, never on its
    chunk, padding or device; designs that differ in any bit (a permutation, an
    equal sum, one ulp) get different streams. The words are folded in one by one
    (``jax.random.fold_in`` is a keyed hash of the key and one word), so their order
    matters. A float32 design and its float64 value have different bytes, hence
    different keys: a run's precision is part of what reproduces it.
    """
    for w in design_words(design):
        key = jax.random.fold_in(key, w)
    return key
