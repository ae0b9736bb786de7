"""A sweep's noise floor: does the spread of each objective across the candidates exceed the spread of the
same objective over independent restart sets of the same candidates?

After a lifting sweep is merged, the first ``task.noise_candidates`` candidates are scored
again with ``task.noise_seeds - 1`` other seed sets (the evaluator's ``salted`` function,
salts ``1 .. noise_seeds - 1``; the sweep's own rows are seed set 0). Per objective:

* ``noise``: the largest spread (max - min) over the seed sets of one candidate, over the
  candidates with at least two finite values;
* ``spread``: p95 - p5 of the objective across the sweep's candidates (finite values);
* ``ratio`` = spread / noise and ``exceeds`` = spread > noise. A ranking on an objective
  whose ratio is near 1 orders the solver's restarts, not the designs;
  :data:`codesign_jax.sensitivity.stats.INFORMATIVE_RATIO` noise floors is the need the
  sensitivity map sets.
"""

from __future__ import annotations

import time
import warnings
from typing import Any

import numpy as np

from ..precision import precise_jit

#: Ratio of spread to noise the summary calls informative (the sensitivity map's need).
INFORMATIVE_RATIO = 10.0


def noise_designs(config, table) -> tuple[np.ndarray, np.ndarray]:
    """(ids (K,), designs (K, n)) of the candidates the noise floor is measured on: the first K rows."""
    k = min(config.task.noise_candidates, table.num_rows)
    ids = np.asarray(table.column("candidate").to_numpy()[:k])
    designs = np.stack([table.column(n).to_numpy()[:k] for n in config.design.names], axis=-1)
    return ids, designs.astype(float)


def objective_noise(values: np.ndarray, column: np.ndarray) -> dict[str, Any]:
    """Signal and noise of one objective: ``values`` (K, S) of the noise candidates over the seed sets,
    ``column`` (n,) the objective across all candidates (module docstring)."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        fin = np.isfinite(values)
        ok = fin.sum(axis=1) >= 2
        per = np.where(
            ok,
            np.nanmax(np.where(fin, values, np.nan), axis=1) - np.nanmin(np.where(fin, values, np.nan), axis=1),
            np.nan,
        )
        noise = float(np.nanmax(per)) if ok.any() else None
    col = column[np.isfinite(column)]
    spread = float(np.percentile(col, 95) - np.percentile(col, 5)) if col.size else None
    ratio = None if noise is None or spread is None or noise <= 0 else spread / noise
    exceeds = None if noise is None or spread is None else bool(spread > noise)
    return {"spread": spread, "noise": noise, "ratio": ratio, "exceeds": exceeds, "candidates": int(col.size)}


def measure_noise(evaluator, config, table) -> dict[str, Any] | None:
    """The noise section of a finished sweep's metadata (module docstring); None when not measured."""
    import jax.numpy as jnp

    S = config.task.noise_seeds
    if evaluator.salted is None or S < 2 or table.num_rows == 0:
        return None
    t0 = time.perf_counter()
    ids, designs = noise_designs(config, table)
    K = len(ids)
    salts = np.repeat(np.arange(1, S), K).astype(np.int32)
    batch = np.tile(designs, (S - 1, 1))
    out = precise_jit(evaluator.salted)(jnp.asarray(batch, evaluator.dtype), jnp.asarray(salts))
    out = {k: np.asarray(v) for k, v in out.items()}
    objectives = {}
    for name in config.task.objectives:
        if name not in out or out[name].ndim != 1 or name not in table.column_names:
            continue
        column = np.asarray(table.column(name).to_numpy(zero_copy_only=False), float)
        values = np.concatenate([column[:K, None], out[name].astype(float).reshape(S - 1, K).T], axis=1)
        objectives[name] = objective_noise(values, column)
    return {
        "seeds": S,
        "candidate_ids": ids.tolist(),
        "objectives": objectives,
        "informative_ratio": INFORMATIVE_RATIO,
        "seconds": time.perf_counter() - t0,
    }


def noise_lines(noise: dict[str, Any] | None) -> list[str]:
    """One line per objective for the end of a sweep: spread across candidates vs the noise floor."""
    if noise is None:
        return ["noise floor: not measured (lifting sweeps measure it with task.noise_seeds >= 2)"]
    out = [
        f"signal vs noise: spread (p95 - p5) across candidates vs the noise floor (the largest spread over "
        f"{noise['seeds']} seed sets of candidates {', '.join(map(str, noise['candidate_ids']))}):"
    ]
    for name, o in noise["objectives"].items():
        if o["spread"] is None or o["noise"] is None:
            out.append(f"  {name}: not enough finite values to compare")
            continue
        if o["noise"] == 0:
            verdict = "no restart noise: ranks the candidates"
        elif o["exceeds"]:
            need = noise["informative_ratio"]
            verdict = f"exceeds the noise ({o['ratio']:.1f}x{'' if o['ratio'] >= need else f', below {need:g}x'})"
        else:
            verdict = f"within the noise ({o['ratio']:.2f}x): this column does not rank the candidates"
        out.append(f"  {name}: spread {o['spread']:.4g}, noise {o['noise']:.4g}: {verdict}")
    return out


__all__ = ["INFORMATIVE_RATIO", "measure_noise", "noise_designs", "noise_lines", "objective_noise"]
