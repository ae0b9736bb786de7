"""Pareto analysis of sweep results: non-dominated sorting, crowding distance, hypervolume, plots.

Objectives are columns of a results table, each minimized unless listed in
``maximize``. Internally every objective is turned into one to minimize (a
maximized column is negated), so a point ``a`` dominates ``b`` when
``a <= b`` in every objective and ``a < b`` in at least one. Rows with a
non-finite objective take no part (they count as infeasible).
"""

from __future__ import annotations

import itertools
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from .errors import CodesignError


def _minimized(F, maximize: Sequence[bool] | None) -> np.ndarray:
    F = np.asarray(F, dtype=float)
    if F.ndim != 2:
        raise CodesignError(f"objective values must be a (points, objectives) array, got shape {F.shape}")
    if maximize is None:
        return F
    sign = np.where(np.asarray(maximize, dtype=bool), -1.0, 1.0)
    if sign.shape != (F.shape[1],):
        raise CodesignError(f"maximize has {sign.size} entries for {F.shape[1]} objectives")
    return F * sign


def pareto_mask(F, maximize: Sequence[bool] | None = None) -> np.ndarray:
    """Boolean mask (n,) of the non-dominated rows of ``F`` (n, m); equal rows are all kept.

    Rows are visited in lexicographic order: a row's dominators all come before it,
    and a kept row can never be dominated by a later one, so each row is compared
    only with the front found so far (O(n * front size)).
    """
    F = _minimized(F, maximize)
    n = F.shape[0]
    mask = np.zeros(n, dtype=bool)
    finite = np.all(np.isfinite(F), axis=1)
    idx = np.flatnonzero(finite)
    order = idx[np.lexsort(F[idx].T[::-1])]
    front = np.empty((0, F.shape[1]))
    kept = []
    for i in order:
        p = F[i]
        if front.shape[0] and np.any(np.all(front <= p, axis=1) & np.any(front < p, axis=1)):
            continue
        kept.append(i)
        front = np.vstack([front, p])
    mask[kept] = True
    return mask


def non_dominated_sort(F, maximize: Sequence[bool] | None = None, max_rank: int | None = None) -> np.ndarray:
    """Front index (n,) of every row: 0 for the non-dominated ones, 1 for the next front, ...

    Rows with non-finite objectives get -1. With ``max_rank``, rows of later fronts get ``max_rank + 1``.
    """
    F = _minimized(F, maximize)
    ranks = np.full(F.shape[0], -1, dtype=np.int64)
    remaining = np.flatnonzero(np.all(np.isfinite(F), axis=1))
    r = 0
    while remaining.size:
        if max_rank is not None and r > max_rank:
            ranks[remaining] = max_rank + 1
            break
        m = pareto_mask(F[remaining])
        ranks[remaining[m]] = r
        remaining = remaining[~m]
        r += 1
    return ranks


def crowding_distance(F) -> np.ndarray:
    """NSGA-II crowding distance (n,) of the rows of one front ``F`` (n, m); boundary rows get inf."""
    F = np.asarray(F, dtype=float)
    n, m = F.shape
    dist = np.zeros(n)
    if n <= 2:
        return np.full(n, np.inf)
    for j in range(m):
        order = np.argsort(F[:, j], kind="stable")
        span = F[order[-1], j] - F[order[0], j]
        dist[order[0]] = dist[order[-1]] = np.inf
        if span > 0:
            dist[order[1:-1]] += (F[order[2:], j] - F[order[:-2], j]) / span
    return dist


def _hv_exact(P: np.ndarray, ref: np.ndarray) -> float:
    """Exact hypervolume of minimization points ``P`` (all < ref) by slicing the last objective.

    Dominated points need no removal: they add nothing to the union of boxes.
    2-D: a sweep in the first objective under the running minimum of the second.
    """
    d = P.shape[1]
    if P.shape[0] == 0:
        return 0.0
    if d == 1:
        return float(ref[0] - P[:, 0].min())
    if d == 2:
        P = P[np.lexsort((P[:, 1], P[:, 0]))]
        xs = np.append(P[1:, 0], ref[0])
        return float(np.sum((xs - P[:, 0]) * (ref[1] - np.minimum.accumulate(P[:, 1]))))
    P = P[np.argsort(P[:, -1], kind="stable")]
    z = np.append(P[1:, -1], ref[-1])
    total = 0.0
    for i in range(P.shape[0]):
        height = z[i] - P[i, -1]
        if height > 0:
            total += height * _hv_exact(P[: i + 1, :-1], ref[:-1])
    return total


def hypervolume_mc(
    F, ref, maximize: Sequence[bool] | None = None, samples: int = 200_000, seed: int = 0
) -> tuple[float, float]:
    """Monte Carlo hypervolume: (estimate, standard error), uniform samples in the box [ideal, ref]."""
    P, r = _prepare_hv(F, ref, maximize)
    if P.shape[0] == 0:
        return 0.0, 0.0
    lo = P.min(axis=0)
    vol = float(np.prod(r - lo))
    rng = np.random.default_rng(seed)
    hits = 0
    block = 20_000
    for start in range(0, samples, block):
        X = lo + rng.random((min(block, samples - start), P.shape[1])) * (r - lo)
        dominated = np.zeros(X.shape[0], dtype=bool)
        for p in P:
            dominated |= np.all(X >= p, axis=1)
        hits += int(dominated.sum())
    frac = hits / samples
    return vol * frac, vol * float(np.sqrt(frac * (1 - frac) / samples))


def _prepare_hv(F, ref, maximize) -> tuple[np.ndarray, np.ndarray]:
    P = _minimized(F, maximize)
    r = _minimized(np.asarray(ref, dtype=float)[None, :], maximize)[0]
    if r.shape != (P.shape[1],) or not np.all(np.isfinite(r)):
        raise CodesignError(f"the reference point must be {P.shape[1]} finite numbers, got {ref}")
    P = P[np.all(np.isfinite(P), axis=1) & np.all(P < r, axis=1)]  # only points that dominate ref add volume
    return P, r


def hypervolume(
    F, ref, maximize: Sequence[bool] | None = None, *, method: str = "auto", samples: int = 200_000, seed: int = 0
) -> float:
    """Hypervolume dominated by the rows of ``F`` (n, m) and bounded by the reference point ``ref`` (m,).

    ``method``: ``"exact"`` (slicing; any m, fast for m <= 3), ``"mc"`` (Monte Carlo
    with ``samples`` and ``seed``) or ``"auto"`` (exact for m <= 3, else Monte Carlo).
    """
    P, r = _prepare_hv(F, ref, maximize)
    if method == "auto":
        method = "exact" if P.shape[1] <= 3 else "mc"
    if method == "exact":
        return _hv_exact(P[pareto_mask(P)], r)
    if method == "mc":
        return hypervolume_mc(F, ref, maximize, samples, seed)[0]
    raise CodesignError(f"hypervolume method must be 'auto', 'exact' or 'mc', got {method!r}")


def default_reference(F, maximize: Sequence[bool] | None = None) -> np.ndarray:
    """A reference point just beyond the worst value of each objective (10 % of its range), in original signs."""
    P = _minimized(F, maximize)
    P = P[np.all(np.isfinite(P), axis=1)]
    worst, best = P.max(axis=0), P.min(axis=0)
    r = worst + 0.1 * np.where(worst > best, worst - best, np.maximum(np.abs(worst), 1.0))
    return _minimized(r[None, :], maximize)[0]


# ---- tables, plots, files ------------------------------------------------------------
def _check_columns(df, objectives: Sequence[str], maximize: Sequence[str]) -> None:
    missing = [c for c in objectives if c not in df.columns]
    if missing:
        raise CodesignError(
            f"no objective column(s) {missing} in the results (columns: {', '.join(map(str, df.columns))})"
        )
    extra = [c for c in maximize if c not in objectives]
    if extra:
        raise CodesignError(f"--maximize {extra} are not among the objectives {list(objectives)}")
    if len(objectives) < 2:
        raise CodesignError(f"a Pareto front needs at least 2 objectives, got {list(objectives)}")


def pareto_front(df, objectives: Sequence[str], maximize: Sequence[str] = (), *, crowding: bool = True):
    """The non-dominated rows of a pandas DataFrame, with ``rank`` (0) and ``crowding`` columns."""
    _check_columns(df, objectives, maximize)
    flags = [c in maximize for c in objectives]
    F = df[list(objectives)].to_numpy(dtype=float)
    mask = pareto_mask(F, flags)
    front = df.loc[mask].copy()
    front["rank"] = 0
    if crowding:
        front["crowding"] = crowding_distance(_minimized(F[mask], flags))
    return front.sort_values(list(objectives[:1]), ascending=not flags[0]).reset_index(drop=True)


def plot_front(
    df, front, objectives: Sequence[str], path: str | Path, maximize: Sequence[str] = (), title: str = ""
) -> Path:
    """PNG of all candidates (grey) and the front (red), one panel per pair of objectives."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from .columns import column_label

    pairs = list(itertools.combinations(objectives, 2))[:6]
    fig, axes = plt.subplots(1, len(pairs), figsize=(4.6 * len(pairs), 4.2), squeeze=False)
    for ax, (a, b) in zip(axes[0], pairs):
        ax.scatter(df[a], df[b], s=6, c="0.7", label=f"candidates ({len(df)})", rasterized=True)
        fr = front.sort_values(a)
        ax.plot(fr[a], fr[b], "o", ms=4, c="tab:red", label=f"front ({len(front)})")
        ax.set_xlabel(column_label(a, a in maximize))
        ax.set_ylabel(column_label(b, b in maximize))
        ax.grid(alpha=0.3)
    axes[0][0].legend(loc="best", fontsize=8)
    if title:
        fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


def analyze(
    results: str | Path,
    objectives: Sequence[str],
    maximize: Sequence[str] = (),
    out: str | Path | None = None,
    ref: Sequence[float] | None = None,
    plot: bool = True,
) -> dict:
    """Front, hypervolume, table files and plot of a finished sweep's results folder.

    Writes ``<out>/front.parquet``, ``front.csv`` and ``front.png`` (``out`` defaults
    to ``<results>/pareto``); returns a summary dict with the front as a DataFrame.
    """
    from .columns import hypervolume_unit
    from .sweep.results import load_results

    df = load_results(results)
    front = pareto_front(df, objectives, maximize)
    flags = [c in maximize for c in objectives]
    F = df[list(objectives)].to_numpy(dtype=float)
    if len(front) == 0:
        raise CodesignError(f"no candidate has finite values of all objectives {list(objectives)}")
    ref_point = np.asarray(ref, dtype=float) if ref is not None else default_reference(F, flags)
    hv = hypervolume(front[list(objectives)].to_numpy(dtype=float), ref_point, flags)
    out_dir = Path(out) if out is not None else Path(results) / "pareto"
    out_dir.mkdir(parents=True, exist_ok=True)
    front.to_parquet(out_dir / "front.parquet", index=False)
    front.to_csv(out_dir / "front.csv", index=False)
    png = (
        plot_front(
            df,
            front,
            objectives,
            out_dir / "front.png",
            maximize,
            title=f"{Path(results).name}: hypervolume {hv:.4g} {hypervolume_unit(objectives)}\n"
            "(dominated up to the reference point; larger is better)",
        )
        if plot
        else None
    )
    return {
        "front": front,
        "n_candidates": len(df),
        "n_front": len(front),
        "n_excluded": int((~np.all(np.isfinite(F), axis=1)).sum()),
        "hypervolume": hv,
        "reference": ref_point.tolist(),
        "files": [str(out_dir / "front.parquet"), str(out_dir / "front.csv")] + ([str(png)] if png else []),
    }
