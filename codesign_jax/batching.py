"""Fixed-size batches: one compilation serves every batch, and every member the same kernel."""

from __future__ import annotations

from collections.abc import Callable, Iterator, Sequence
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np


def fixed_batches(arrays: Sequence[np.ndarray], size: int) -> Iterator[tuple[int, list[np.ndarray]]]:
    """Slices of ``size`` rows (axis 0) of equally long ``arrays``, the last padded by repeating its last row.

    Yields ``(m, parts)``: the number of real rows ``m`` and the (size, ...) slices; callers keep
    the first ``m`` rows of each result.
    """
    if size < 1:
        raise ValueError(f"batch size must be >= 1, got {size}")
    n = len(arrays[0])
    for a in range(0, n, size):
        parts = [np.asarray(x[a : a + size]) for x in arrays]
        m = len(parts[0])
        if m < size:
            parts = [np.concatenate([p, np.repeat(p[-1:], size - m, axis=0)]) for p in parts]
        yield m, parts


def blocked_vmap(fn: Callable, block: int, in_axes: Any = 0) -> Callable:
    """``jax.vmap(fn, in_axes)`` computed ``block`` members at a time, every block the same size.

    The members are gathered into blocks of exactly ``block`` (the last padded with copies of
    the last member; a batch smaller than ``block`` is padded to one whole block) and the
    blocks are mapped over in a loop (``lax.map``), each vectorized. Every member then runs
    through the same compiled kernel at the same batch size, and XLA's kernels give each
    member the same bits whatever the batch's size, order or other members (tested in
    tests/test_batching.py); a plain ``vmap`` compiles each batch size its own way, whose
    rounding differences an iterative solver can amplify into other answers.

    ``in_axes``: as for ``jax.vmap``, with 0 or None per argument (or per field of a pytree
    argument). Returns the outputs of every member, stacked along axis 0.
    """
    if block < 1:
        raise ValueError(f"block size must be >= 1, got {block}")
    is_none = lambda a: a is None  # noqa: E731

    def run(*args):
        axes = in_axes if isinstance(in_axes, tuple) else (in_axes,) * len(args)
        if len(axes) != len(args):
            raise ValueError(f"in_axes has {len(axes)} entries for {len(args)} arguments")
        sizes = set()

        def note(ax, sub):
            if ax is not None:
                if ax != 0:
                    raise ValueError(f"blocked_vmap maps axis 0 or None, got {ax}")
                sizes.update(x.shape[0] for x in jax.tree_util.tree_leaves(sub))
            return sub

        jax.tree_util.tree_map(note, axes, args, is_leaf=is_none)
        if len(sizes) != 1:
            raise ValueError(f"blocked_vmap: the mapped arguments need one batch size, got {sorted(sizes)}")
        (n,) = sizes
        n_blocks = -(-n // block)
        index = jnp.minimum(jnp.arange(n_blocks * block), n - 1).reshape(n_blocks, block)

        def one_block(ix):
            sub = jax.tree_util.tree_map(
                lambda ax, a: a if ax is None else jax.tree_util.tree_map(lambda x: x[ix], a),
                axes,
                args,
                is_leaf=is_none,
            )
            return jax.vmap(fn, in_axes=axes)(*sub)

        out = jax.lax.map(one_block, index)
        return jax.tree_util.tree_map(lambda o: o.reshape((n_blocks * block,) + o.shape[2:])[:n], out)

    return run
