"""Signal and noise of a sensitivity map: the spread of a quantity across designs next to its spread across
independent seed sets of the same design.

For each effort model, quantity (|L5-S1|, the human's and the robot's joint-torque norms,
N m), height and load mass, and for each human and the mean over the humans:

* across designs (seed set 0, converged postures only): p5, p50, p95, ``spread`` = p95 - p5,
  ``best`` (least), ``original`` and ``best_vs_original`` = original - best (> 0: some
  design lowers it);
* ``noise``: the noise floor, the largest spread (max - min) over the seed sets of one noise
  design, over the noise designs with at least two converged seed sets (at least
  :data:`MIN_NOISE_DESIGNS` of them, else no floor); ``noise_median`` the median of those spreads.
  For the mean over humans the floor is the mean of the humans' floors (no floor where a human
  has none): a noise design that fails for one human drops out of the mean's own seed spreads,
  and with it, often, the noisiest solves; the spread of a mean is at most the mean of the spreads;
* ``ratio`` = spread / max(noise, :data:`NOISE_RESOLUTION`): how many noise floors the
  designs span. ``best_ratio`` = best_vs_original / max(noise, resolution).

The mean over humans of a design is defined where every human's posture converged.
Every number is a function of the long table (``scores.parquet``) alone.
"""

from __future__ import annotations

import warnings
from typing import Any

import numpy as np

# The design differences a ranking needs, in noise floors (the sweep summary's figure too).
from ..sweep.noise import INFORMATIVE_RATIO as INFORMATIVE_RATIO

#: The quantities of a map: column of the table -> label (all N m).
QUANTITIES = {"l5s1": "|L5-S1|", "human_torque_norm": "human torque norm", "robot_torque_norm": "robot torque norm"}
#: Noise floors below this (N m) count as this: a ratio needs a finite denominator.
NOISE_RESOLUTION = 1e-4
#: A noise floor needs this many noise designs with two converged seed sets or more.
MIN_NOISE_DESIGNS = 2
STATS = ("p5", "p50", "p95", "spread", "best", "original", "best_vs_original", "noise", "noise_median", "ratio")
STATS += ("best_ratio", "converged_share")


def value_array(table, effort: str, quantity: str, shape: tuple[int, int, int, int, int], axes) -> np.ndarray:
    """(D, S, H, N, L) values of ``quantity`` under ``effort``; NaN where not scored or not converged.

    ``axes``: (heights, humans, loads) in problem order, to place the table's rows.
    """
    heights, humans, loads = axes
    t = table[table["effort"] == effort]
    out = np.full(shape, np.nan)

    def place(column, values) -> np.ndarray:  # the axis index of each row (axes need not be sorted)
        at = {v: i for i, v in enumerate(values)}
        return np.asarray([at[v] for v in column], np.int64)

    h = place(t["height"].to_numpy(float).tolist(), [float(v) for v in heights])
    n = place(t["human"].tolist(), list(humans))
    m = place(t["load"].to_numpy(float).tolist(), [float(v) for v in loads])
    v = np.where(t["converged"].to_numpy(bool), t[quantity].to_numpy(float), np.nan)
    out[t["design"].to_numpy(), t["salt"].to_numpy(), h, n, m] = v
    return out


def cell_stats(values: np.ndarray, noise_designs: int) -> dict[str, np.ndarray]:
    """The statistics (module docstring) of values (D, S, ...) per trailing cell (...)."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # all-NaN cells give NaN
        v0 = values[:, 0]
        p5, p50, p95 = np.nanpercentile(v0, [5, 50, 95], axis=0)
        best = np.nanmin(v0, axis=0)
        seeds = values[:noise_designs]
        enough = np.sum(np.isfinite(seeds), axis=1) >= 2
        per = np.where(enough, np.nanmax(seeds, axis=1) - np.nanmin(seeds, axis=1), np.nan)
        counted = np.sum(np.isfinite(per), axis=0) >= MIN_NOISE_DESIGNS
        noise = np.where(counted, np.nanmax(per, axis=0), np.nan)
        noise_median = np.where(counted, np.nanmedian(per, axis=0), np.nan)
    return with_noise(
        {
            "p5": p5,
            "p50": p50,
            "p95": p95,
            "spread": p95 - p5,
            "best": best,
            "original": v0[0],
            "best_vs_original": v0[0] - best,
            "noise_median": noise_median,
            "converged_share": np.mean(np.isfinite(v0), axis=0),
        },
        noise,
    )


def with_noise(stats: dict[str, np.ndarray], noise: np.ndarray) -> dict[str, np.ndarray]:
    """``stats`` with the noise floor ``noise`` and the ratios computed from it."""
    floor = np.maximum(noise, NOISE_RESOLUTION)
    return stats | {
        "noise": noise,
        "ratio": stats["spread"] / floor,
        "best_ratio": stats["best_vs_original"] / floor,
    }


def _json(a: np.ndarray) -> list:
    """Nested lists, 5 significant digits, None for NaN."""
    a = np.asarray(a, float)
    flat = [None if not np.isfinite(x) else float(f"{x:.5g}") for x in a.reshape(-1)]
    return np.asarray(flat, object).reshape(a.shape).tolist()


def effort_maps(table, effort: str, problem, designs: int, seeds: int, noise_designs: int) -> dict[str, Any]:
    """{quantity: {group: {stat: (H, L) nested list}}} of one effort model; groups: ``mean`` (over
    the humans) and each human label."""
    H, N, L = problem.shape
    axes = (problem.heights, problem.human_labels, problem.load_masses)
    out = {}
    for q in QUANTITIES:
        v = value_array(table, effort, q, (designs, seeds, H, N, L), axes)
        per = {label: cell_stats(v[:, :, :, i], noise_designs) for i, label in enumerate(problem.human_labels)}
        mean = cell_stats(np.mean(v, axis=3), noise_designs)  # designs where every human converged
        mean = with_noise(mean, np.mean([p["noise"] for p in per.values()], axis=0))
        out[q] = {g: {k: _json(x) for k, x in st.items()} for g, st in {"mean": mean, **per}.items()}
    return out


def summarize(cfg, problem, designs: np.ndarray, table, *, device: str, seconds: dict) -> dict[str, Any]:
    """The JSON summary of a map's finished effort models (``table``: their rows of ``scores.parquet``)."""
    done = [e for e in cfg.efforts if e in set(table["effort"])]
    return {
        "format": "codesign_jax.sensitivity/1",
        "status": "complete" if done == list(cfg.efforts) else "partial",
        "source": cfg.sweep.source,
        "config": cfg.to_dict(),
        "config_hash": cfg.hash(),
        "device": device,
        "efforts": done,
        "heights": list(problem.heights),
        "load_masses": list(problem.load_masses),
        "humans": list(problem.human_labels),
        "design_names": list(problem.space.names),
        "designs": np.round(np.asarray(designs, float), 6).tolist(),
        "seeds": cfg.seeds,
        "noise_designs": cfg.noise_designs,
        "restarts": problem.restarts,
        "noise_resolution": NOISE_RESOLUTION,
        "maps": {e: effort_maps(table, e, problem, len(designs), cfg.seeds, cfg.noise_designs) for e in done},
        "seconds": seconds,
    }


def informative_cells(summary: dict, quantity: str = "l5s1", group: str = "mean", least: float = INFORMATIVE_RATIO):
    """[(ratio, effort, height, load)] of the cells whose design spread is at least ``least`` noise floors,
    largest first."""
    found = []
    for e, maps in summary["maps"].items():
        ratio = np.asarray(maps[quantity][group]["ratio"], dtype=float)
        for i, h in enumerate(summary["heights"]):
            for j, m in enumerate(summary["load_masses"]):
                if np.isfinite(ratio[i, j]) and ratio[i, j] >= least:
                    found.append((float(ratio[i, j]), e, h, m))
    return sorted(found, reverse=True)


__all__ = [
    "INFORMATIVE_RATIO",
    "NOISE_RESOLUTION",
    "QUANTITIES",
    "STATS",
    "cell_stats",
    "effort_maps",
    "informative_cells",
    "summarize",
    "value_array",
]
