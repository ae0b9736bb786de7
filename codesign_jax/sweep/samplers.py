"""Candidate samplers: a sample index -> design mapping, deterministic from the seed.

Every sampler answers ``designs(indices)`` for any set of sample indices, and
the answer for index ``i`` never depends on which other indices are asked for
in the same call. So any chunk of a sweep can be (re)computed on its own, in
any order, on any process, and gives the same rows.

* ``grid``: the index is unravelled (C order, last parameter fastest) over
  ``points`` per axis of ``linspace(low, high, points)`` (one point: the midpoint).
* ``uniform``: independent uniform draws; index ``i`` lives in block
  ``i // BLOCK``, drawn from ``SeedSequence([seed, block])``.
* ``sobol``: scrambled Sobol' points (``scipy.stats.qmc.Sobol``), fast-forwarded
  to the first index asked for.
* ``latin``: one Latin hypercube of all ``n`` points (``scipy.stats.qmc.LatinHypercube``);
  it is a property of the whole set, so it is drawn once and rows are taken from it.
"""

from __future__ import annotations

import functools
import warnings

import numpy as np

from ..config import DesignConfig, SamplerConfig
from ..errors import ConfigError

BLOCK = 4096  # rows per random block of the uniform sampler (fixed: changing it changes the samples)


class Sampler:
    """Designs of a sweep by sample index.

    Args:
        design: the design table of the configuration (varying parameters, bounds, fixed values).
        sampler: the sampler table.
    """

    def __init__(self, design: DesignConfig, sampler: SamplerConfig) -> None:
        self.design, self.config = design, sampler
        self.n = sampler.n
        self.low = np.array([b[0] for b in design.bounds])
        self.high = np.array([b[1] for b in design.bounds])
        fixed = dict(design.fixed)
        self._vary = np.array([design.names.index(p) for p in design.parameters], dtype=np.int64)
        self._base = np.array([fixed.get(n, 0.0) for n in design.names], dtype=float)

    def unit(self, indices: np.ndarray) -> np.ndarray:
        """Points in the unit cube (len(indices), dim) for sample indices in [0, n)."""
        idx = np.asarray(indices, dtype=np.int64)
        if idx.size and (idx.min() < 0 or idx.max() >= self.n):
            raise ConfigError(f"sample indices must be in [0, {self.n}), got [{idx.min()}, {idx.max()}]")
        kind, d = self.config.kind, self.design.dim
        if d == 0:
            return np.zeros((idx.size, 0))
        if kind == "grid":
            pts = np.asarray(self.config.points)
            axes = np.unravel_index(idx, tuple(pts))
            return np.stack(
                [np.where(p > 1, a / np.maximum(p - 1, 1), 0.5) for a, p in zip(axes, pts)], axis=-1
            ).reshape(-1, d)
        if kind == "uniform":
            out = np.empty((idx.size, d))
            blocks = idx // BLOCK
            for b in np.unique(blocks):
                rows = _uniform_block(self.config.seed, int(b), d)
                sel = blocks == b
                out[sel] = rows[idx[sel] - b * BLOCK]
            return out
        if kind == "sobol":
            return _sobol(self.config.seed, d, self.config.scramble, idx)
        if kind == "latin":
            return _latin(self.config.seed, d, self.n)[idx]
        raise ConfigError(f"sampler.kind: unknown sampler '{kind}'")

    def varying(self, indices: np.ndarray) -> np.ndarray:
        """Values of the varying parameters (len(indices), dim), within their bounds."""
        u = self.unit(indices)
        # low + u (high - low) can overshoot high by one ulp; clip keeps bounds exact.
        return np.clip(self.low + u * (self.high - self.low), self.low, self.high)

    def designs(self, indices: np.ndarray) -> np.ndarray:
        """Full design vectors (len(indices), len(design.names)), fixed parameters filled in."""
        vary = self.varying(indices)
        out = np.broadcast_to(self._base, (vary.shape[0], self._base.size)).copy()
        out[:, self._vary] = vary
        return out


@functools.lru_cache(maxsize=8)
def _uniform_block(seed: int, block: int, dim: int) -> np.ndarray:
    rng = np.random.default_rng(np.random.SeedSequence([seed, block]))
    return rng.random((BLOCK, dim))


def _sobol(seed: int, dim: int, scramble: bool, idx: np.ndarray) -> np.ndarray:
    from scipy.stats import qmc

    if idx.size == 0:
        return np.empty((0, dim))
    start, stop = int(idx.min()), int(idx.max()) + 1
    engine = qmc.Sobol(dim, scramble=scramble, seed=seed)
    if start:
        engine.fast_forward(start)
    with warnings.catch_warnings():
        # The balance warning is about n not being a power of 2; a sweep's n is the user's choice.
        warnings.simplefilter("ignore", UserWarning)
        pts = engine.random(stop - start)
    return pts[idx - start]


@functools.lru_cache(maxsize=2)
def _latin(seed: int, dim: int, n: int) -> np.ndarray:
    from scipy.stats import qmc

    pts = qmc.LatinHypercube(dim, seed=seed).random(n)
    pts.setflags(write=False)
    return pts
