"""A sweep's results folder as the viewer reads it: candidates table, metadata, objectives, safe paths.

A results folder holds ``candidates.parquet`` (one row per candidate: the
design parameters, named by the design space's ``names``, and metric columns,
possibly ``pareto_rank``) and ``metadata.json`` (the sweep configuration under
``"config"``). The viewer reads and writes files only inside that folder;
:func:`safe_path` is the one gate every path goes through.
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import CodesignError

CANDIDATES = "candidates.parquet"
METADATA = "metadata.json"
DEFAULT_HEIGHTS = (0.8, 1.0, 1.2, 1.5)  # m, the paper's load heights (design C)
#: Columns that are bookkeeping, never objectives.
NON_OBJECTIVE = ("pareto_rank", "candidate", "candidate_id", "index", "chunk", "row")


class ResultsError(CodesignError):
    """A results folder that does not exist, is not a results folder, or a path escaping it."""


def safe_path(root: Path, *parts: str) -> Path:
    """``root / parts`` resolved, refused unless it stays inside ``root`` (symlinks followed).

    Raises:
        ResultsError: the path leaves the results folder (``..``, absolute parts,
            or a symlink pointing outside).
    """
    root = Path(root).resolve()
    for part in parts:
        if Path(part).is_absolute():
            raise ResultsError(f"refusing absolute path '{part}' inside results folder {root}")
    path = root.joinpath(*parts).resolve()
    if path != root and not path.is_relative_to(root):
        raise ResultsError(
            f"refusing path '{'/'.join(parts)}': it resolves to {path}, outside the results folder {root}"
        )
    return path


def _nested(meta: Mapping[str, Any], *keys: str, default=None):
    node: Any = meta
    for k in keys:
        if not isinstance(node, Mapping) or k not in node:
            return default
        node = node[k]
    return node


class Results:
    """The candidates and configuration of one results folder.

    Args:
        path: the results folder (``results/<name>``).
        design_names: the design-vector names (columns of the design parameters).
        design_default: the design vector used for design columns the table lacks (n,).

    Raises:
        ResultsError: the folder does not exist, lacks ``candidates.parquet`` or
            ``metadata.json``, has unreadable files, no candidates, or none of
            the design columns.
    """

    def __init__(self, path: str | Path, design_names: Sequence[str], design_default: np.ndarray) -> None:
        raw = Path(path).expanduser()
        if not raw.exists():
            raise ResultsError(f"results folder '{raw}' does not exist")
        if not raw.is_dir():
            raise ResultsError(
                f"'{raw}' is not a folder; expected a results folder holding {CANDIDATES} and {METADATA}"
            )
        self.root = raw.resolve()
        table_path, meta_path = safe_path(self.root, CANDIDATES), safe_path(self.root, METADATA)
        missing = [p.name for p in (table_path, meta_path) if not p.is_file()]
        if missing:
            raise ResultsError(f"'{raw}' is not a results folder: missing {', '.join(missing)}")
        try:
            self.metadata: dict[str, Any] = json.loads(meta_path.read_text())
        except (OSError, UnicodeDecodeError, json.JSONDecodeError) as e:
            raise ResultsError(f"{meta_path}: cannot read the metadata JSON ({e})") from None
        if not isinstance(self.metadata, dict):
            raise ResultsError(f"{meta_path}: the metadata must be a JSON object")
        import pyarrow.parquet as pq

        try:
            self.table = pq.read_table(table_path).to_pandas()
        except Exception as e:  # pyarrow raises several unrelated types for corrupt files
            raise ResultsError(f"{table_path}: cannot read the candidates table ({type(e).__name__}: {e})") from None
        if len(self.table) == 0:
            raise ResultsError(f"{table_path}: the candidates table has no rows")
        self.design_names = tuple(design_names)
        present = [n for n in self.design_names if n in self.table.columns]
        if not present:
            raise ResultsError(
                f"{table_path}: none of the design columns {list(self.design_names)} is in the table (columns: {list(self.table.columns)})"
            )
        self.missing_design = tuple(n for n in self.design_names if n not in self.table.columns)
        fixed = dict(_nested(self.metadata, "config", "design", "fixed", default={}) or {})
        cols = []
        for n, d in zip(self.design_names, np.asarray(design_default, float)):
            cols.append(
                self.table[n].to_numpy(float)
                if n in self.table.columns
                else np.full(len(self.table), float(fixed.get(n, d)))
            )
        self.designs = np.stack(cols, axis=1)  # (N, n)
        if not np.all(np.isfinite(self.designs)):
            bad = int(np.nonzero(~np.all(np.isfinite(self.designs), axis=1))[0][0])
            raise ResultsError(f"{table_path}: candidate row {bad} has a non-finite design parameter")
        self.objectives, self.maximize = self._objectives()

    # ---- configuration -------------------------------------------------------------
    @property
    def config(self) -> dict[str, Any]:
        cfg = self.metadata.get("config", self.metadata)
        return cfg if isinstance(cfg, dict) else {}

    @property
    def name(self) -> str:
        return str(_nested(self.config, "run", "name", default=self.root.name))

    @property
    def effort(self) -> str:
        """The sweep's human effort model (``task.effort``; ``torque`` when the metadata names none)."""
        return str(_nested(self.config, "task", "effort", default="torque") or "torque")

    @property
    def _sweep_heights(self) -> tuple[float, ...]:
        h = _nested(self.config, "task", "heights")
        try:
            values = tuple(float(x) for x in h) if h else ()
        except (TypeError, ValueError):
            values = ()
        return tuple(v for v in values if math.isfinite(v) and v > 0)

    @property
    def has_heights(self) -> bool:
        """Whether the sweep names load heights (a robot-only screen does not)."""
        return bool(self._sweep_heights)

    @property
    def heights(self) -> tuple[float, ...]:
        """Load heights of the sweep (m); the paper's when the metadata names none (see :attr:`has_heights`)."""
        return self._sweep_heights or DEFAULT_HEIGHTS

    @property
    def metric_columns(self) -> tuple[str, ...]:
        """Numeric columns other than the design parameters and bookkeeping."""
        out = []
        for c in self.table.columns:
            if c in self.design_names or c in NON_OBJECTIVE:
                continue
            kind = self.table[c].dtype.kind
            if kind in "fiu":
                out.append(str(c))
        return tuple(out)

    def _objectives(self) -> tuple[tuple[str, ...], tuple[str, ...]]:
        """Objective columns (from the config when it names them, else the float metrics) and the maximized ones."""
        named = _nested(self.config, "task", "objectives") or ()
        maximize = tuple(str(m) for m in (_nested(self.config, "task", "maximize") or ()))
        objectives = tuple(str(o) for o in named if str(o) in self.table.columns)
        if not objectives:
            objectives = tuple(c for c in self.metric_columns if self.table[c].dtype.kind == "f")
        return objectives, tuple(m for m in maximize if m in objectives)

    # ---- candidates ----------------------------------------------------------------
    def __len__(self) -> int:
        return len(self.table)

    def objective_matrix(self, rows: np.ndarray | None = None) -> np.ndarray:
        """Objectives as minimization columns (maximized ones negated), NaN -> +inf (N, k)."""
        sub = self.table if rows is None else self.table.iloc[rows]
        cols = []
        for c in self.objectives:
            v = sub[c].to_numpy(float)
            v = -v if c in self.maximize else v
            cols.append(np.where(np.isfinite(v), v, np.inf))
        return np.stack(cols, axis=1) if cols else np.zeros((len(sub), 0))

    def filter_rows(
        self, upper: Mapping[str, float] | None = None, lower: Mapping[str, float] | None = None
    ) -> np.ndarray:
        """Row indices whose objective values lie within the given bounds (NaN rows fail a bound)."""
        keep = np.ones(len(self.table), dtype=bool)
        for c, v in (upper or {}).items():
            keep &= self.table[c].to_numpy(float) <= v
        for c, v in (lower or {}).items():
            keep &= self.table[c].to_numpy(float) >= v
        return np.nonzero(keep)[0]

    def ranked(self, rows: np.ndarray, top: int) -> tuple[np.ndarray, np.ndarray]:
        """The best ``top`` of ``rows`` by Pareto rank: (row indices, ranks), best first.

        Uses the table's ``pareto_rank`` when present; otherwise peels
        non-dominated fronts of the filtered rows until ``top`` rows are ranked
        (so a 100 000-row table costs a few fronts, not a full sort). Ties are
        broken by the sum of range-normalized objectives.
        """
        rows = np.asarray(rows, dtype=np.int64)
        if len(rows) == 0 or top <= 0:
            return rows[:0], rows[:0]
        F = self.objective_matrix(rows)
        span = np.ptp(np.where(np.isfinite(F), F, np.nan), axis=0) if F.size else np.zeros(0)
        span = np.where(np.isfinite(span) & (span > 0), span, 1.0)
        lo = np.nanmin(np.where(np.isfinite(F), F, np.nan), axis=0) if F.size else np.zeros(0)
        lo = np.where(np.isfinite(lo), lo, 0.0)
        score = np.sum(np.where(np.isfinite(F), (F - lo) / span, 1e6), axis=1) if F.size else np.zeros(len(rows))
        if "pareto_rank" in self.table.columns:
            rank = self.table["pareto_rank"].to_numpy(float)[rows]
            rank = np.where(np.isfinite(rank) & (rank >= 0), rank, np.inf)  # the sweep writes -1 for infeasible rows
        else:
            rank = front_ranks(F, min(top, len(rows)))
        order = np.lexsort((rows, score, rank))[:top]
        return rows[order], rank[order]


def front_ranks(F: np.ndarray, needed: int) -> np.ndarray:
    """Pareto rank (0 = non-dominated) of each row of ``F`` (n, k, minimized), peeling fronts until ``needed`` rows are ranked.

    Fronts come from :func:`codesign_jax.pareto.pareto_mask`. Finite rows left
    unranked get the number of fronts peeled (they are at least that deep);
    rows with a non-finite objective are infeasible and get ``inf``.
    """
    from ..pareto import pareto_mask

    n = len(F)
    if F.shape[1] == 0:
        return np.zeros(n)
    rank = np.full(n, np.inf)
    remaining = np.flatnonzero(np.all(np.isfinite(F), axis=1))
    r, ranked = 0, 0
    while remaining.size and ranked < needed:
        mask = pareto_mask(F[remaining])
        rank[remaining[mask]] = r
        ranked += int(mask.sum())
        remaining = remaining[~mask]
        r += 1
    rank[remaining] = r
    return rank
