"""Fixed-size batches for compiled calls: one compilation serves every batch."""

from __future__ import annotations

from collections.abc import Iterator, Sequence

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
