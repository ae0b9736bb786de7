"""Random keys from the identity of what is solved: the exact bytes of a design, a human, a height, a load.

A restart's random start then depends on its problem alone (design, human, height, load
mass and the configuration's seed), never on the problem's index, batch, chunk or device.
"""

from __future__ import annotations

import hashlib

import jax
import jax.numpy as jnp
import numpy as np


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


def value_words(values) -> np.ndarray:
    """(k, 2) uint32: the exact bytes of each float64 value (k,) (a height in m, a load mass in kg)."""
    v = np.ascontiguousarray(np.atleast_1d(np.asarray(values, np.float64)))
    return v.view(np.uint32).reshape(v.shape[0], 2)


def model_words(models) -> np.ndarray:
    """(N, 2) uint32: a 64-bit digest (SHA-256) of the exact bytes of each stacked model's
    parameters (every leaf of ``params``, in tree order), so that equal humans get equal words
    whatever their label or position in a batch, and humans that differ in any bit differ."""
    leaves = [np.asarray(x) for x in jax.tree_util.tree_leaves(models.params)]
    n = models.batch_shape[0]
    out = np.empty((n, 2), np.uint32)
    for i in range(n):
        h = hashlib.sha256()
        for x in leaves:
            h.update(str(x.dtype).encode())
            h.update(np.ascontiguousarray(x[i]).tobytes())
        out[i] = np.frombuffer(h.digest()[:8], np.uint32)
    return out


def fold_words(key: jax.Array, words) -> jax.Array:
    """``key`` folded with each uint32 of ``words`` ((m,), traced or not), in order."""
    words = jnp.asarray(words, jnp.uint32)
    for j in range(words.shape[-1]):
        key = jax.random.fold_in(key, words[..., j])
    return key
