"""Results folders of sweeps: layout, validation and loading into pandas or polars.

Layout of ``results/<name>/``::

    metadata.json        config, its hash, evaluator columns, versions, git commit, devices, timings
    candidates.parquet   one row per candidate: ``candidate`` id, design parameters, metrics
    chunks/              chunk_000000512.parquet + .json (first row, count, sha256, hashes) while running
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import CodesignError

FORMAT = "codesign_jax.sweep/1"
METADATA = "metadata.json"
CANDIDATES = "candidates.parquet"
CHUNKS = "chunks"


class ResultsError(CodesignError):
    """A results folder that is missing, incomplete, of another configuration, or not a results folder."""


def read_metadata(path: str | Path) -> dict[str, Any]:
    """The metadata of a results folder (raises ResultsError when it is not one)."""
    path = Path(path)
    if not path.is_dir():
        raise ResultsError(f"{path}: no such results folder (a sweep writes results/<run.name>/)")
    meta_path = path / METADATA
    if not meta_path.exists():
        raise ResultsError(f"{path}: not a results folder (no {METADATA})")
    try:
        meta = json.loads(meta_path.read_text())
    except (OSError, json.JSONDecodeError) as e:
        raise ResultsError(f"{meta_path}: unreadable metadata: {e}") from None
    if not isinstance(meta, dict) or meta.get("format") != FORMAT:
        raise ResultsError(
            f"{meta_path}: not sweep metadata (format {meta.get('format') if isinstance(meta, dict) else None!r}, expected {FORMAT!r})"
        )
    return meta


def validate_results(path: str | Path) -> dict[str, Any]:
    """Check that ``path`` is a finished results folder; returns its metadata.

    Raises:
        ResultsError: not a results folder, an unfinished sweep, or a missing table.
    """
    path = Path(path)
    meta = read_metadata(path)
    if meta.get("status") != "complete" or not (path / CANDIDATES).exists():
        src = meta.get("source") or "CONFIG.toml"
        raise ResultsError(
            f"{path}: the sweep has not finished (status {meta.get('status')!r}); run 'codesign sweep {src}' again to resume it"
        )
    return meta


def read_candidates(path: str | Path, **kwargs):
    """``pyarrow.parquet.read_table`` of a folder's candidates table; a damaged file is a ResultsError saying
    what to do (``kwargs``: columns, filters)."""
    import pyarrow.parquet as pq

    path = Path(path)
    try:
        return pq.read_table(path / CANDIDATES, **kwargs)
    except OSError as e:
        if e.errno is not None:  # the file system's error (permissions, a missing file): the CLI says it in one line
            raise
        why = e
    except Exception as e:  # pyarrow raises its own error types (ArrowInvalid, ...) for a damaged file
        why = e
    try:
        src = read_metadata(path).get("source") or "CONFIG.toml"
    except ResultsError:
        src = "CONFIG.toml"
    raise ResultsError(
        f"{path / CANDIDATES}: unreadable Parquet file ({type(why).__name__}: {why}); run 'codesign sweep {src}' "
        "again to rebuild it (from its chunks where they are kept, else computed again)"
    ) from None


def load_results(path: str | Path, backend: str = "pandas"):
    """The candidates table of a finished sweep as a pandas (default) or polars DataFrame."""
    path = Path(path)
    validate_results(path)
    if backend not in ("pandas", "polars"):
        raise ResultsError(f"backend must be 'pandas' or 'polars', got {backend!r}")
    table = read_candidates(path)
    if backend == "pandas":
        return table.to_pandas()
    import polars as pl

    return pl.from_arrow(table)


def results_config(path: str | Path):
    """The :class:`~codesign_jax.config.SweepConfig` a results folder was computed with."""
    from ..config import parse_config

    meta = read_metadata(path)
    return parse_config(meta["config"], source=meta.get("source"))


def candidate_design(path: str | Path, candidate: int) -> tuple[tuple[str, ...], np.ndarray]:
    """Design-parameter names and the design vector of candidate ``candidate`` of a finished sweep."""
    meta = validate_results(path)
    names = tuple(meta["design_names"])
    table = read_candidates(path, columns=["candidate", *names], filters=[("candidate", "=", int(candidate))])
    if table.num_rows != 1:
        raise ResultsError(f"{path}: no candidate {candidate} (ids are 0..{meta['n_candidates'] - 1})")
    return names, np.array([table.column(n)[0].as_py() for n in names], dtype=float)
