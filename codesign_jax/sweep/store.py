"""A sweep's results folder on disk: atomic files, checksummed chunks, the resume plan, repair.

A chunk is a row range ``[start, start + count)`` written as ``chunks/chunk_<start>.parquet``
(nine digits; folders written before used the chunk's index, six digits) plus a sidecar
``.json`` with its range, SHA-256, the configuration hash and the rows hash
(:meth:`~codesign_jax.config.SweepConfig.rows_hash`). The sidecar, not the name, says what a
chunk holds, so chunks of any size are kept: a resume keeps every chunk whose checksum holds and
cuts only the rows nobody computed into chunks of the new size (:func:`plan_chunks`).
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import os
import shutil
from pathlib import Path
from typing import Any

import numpy as np

from ..config import SweepConfig, parse_config
from .results import CANDIDATES, CHUNKS, METADATA, ResultsError, read_metadata

#: Where a candidates table that could not be checked (its metadata unreadable) is set aside.
UNVERIFIED = "candidates.unverified.parquet"


# ---- atomic files --------------------------------------------------------------------
def _fsync_dir(path: Path) -> None:
    try:
        fd = os.open(path, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)


def atomic_write_bytes(path: Path, data: bytes) -> None:
    """Write ``data`` to ``path`` so that a reader sees either the old file or the whole new one."""
    tmp = path.with_name(f".{path.name}.tmp-{os.getpid()}")
    try:
        with open(tmp, "wb") as f:
            f.write(data)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except OSError as e:  # name the file the caller meant, not the temporary one
        raise OSError(e.errno, e.strerror, str(path)) from None
    finally:
        if tmp.exists():
            tmp.unlink()
    _fsync_dir(path.parent)


def parquet_bytes(table) -> bytes:
    import pyarrow as pa
    import pyarrow.parquet as pq

    sink = pa.BufferOutputStream()
    pq.write_table(table, sink, compression="zstd")
    return sink.getvalue().to_pybytes()


def write_metadata(out: Path, payload: dict[str, Any]) -> None:
    atomic_write_bytes(out / METADATA, (json.dumps(payload, indent=2, default=str) + "\n").encode())


# ---- chunks --------------------------------------------------------------------------
@dataclasses.dataclass(frozen=True)
class Chunk:
    """Rows ``[start, start + count)`` of a sweep, stored as ``chunks/<stem>.parquet`` + ``.json``."""

    start: int
    count: int
    stem: str

    @property
    def stop(self) -> int:
        return self.start + self.count


def chunk_stem(start: int) -> str:
    """File stem of a new chunk starting at row ``start``."""
    return f"chunk_{start:09d}"


def chunk_paths(out: Path, stem: str) -> tuple[Path, Path]:
    base = out / CHUNKS / stem
    return base.with_suffix(".parquet"), base.with_suffix(".json")


def write_chunk(out: Path, start: int, table, config: SweepConfig) -> Chunk:
    """Write rows ``start ..`` (``table``) as a checksummed chunk; the sidecar goes last."""
    chunk = Chunk(start, table.num_rows, chunk_stem(start))
    data_path, side_path = chunk_paths(out, chunk.stem)
    data = parquet_bytes(table)
    atomic_write_bytes(data_path, data)
    side = {
        "start": start,
        "count": table.num_rows,
        "sha256": hashlib.sha256(data).hexdigest(),
        "config_hash": config.hash(),
        "rows_hash": config.rows_hash(),
    }
    # A kill between the two writes leaves a chunk without a sidecar, which is computed again.
    atomic_write_bytes(side_path, json.dumps(side).encode())
    return chunk


def chunk_is_valid(out: Path, chunk: Chunk, hashes: frozenset[str], rows_hash: str) -> bool:
    """Whether ``chunk``'s sidecar names its range and this configuration, and the data matches its checksum."""
    return _check(out, chunk.stem, hashes, rows_hash) == (chunk.start, chunk.count)


def _check(out: Path, stem: str, hashes: frozenset[str], rows_hash: str) -> tuple[int, int] | str:
    """(start, count) of a valid chunk of this configuration, else why it is not one ('other' for another config)."""
    data_path, side_path = chunk_paths(out, stem)
    try:
        side = json.loads(side_path.read_text())
        start, count = int(side["start"]), int(side["count"])
    except (OSError, ValueError, KeyError, TypeError, AttributeError):
        return "its sidecar is unreadable"
    if side.get("rows_hash") != rows_hash and side.get("config_hash") not in hashes:
        return "other"
    try:
        data = data_path.read_bytes()
    except OSError:
        return "its data file is missing or unreadable"
    if hashlib.sha256(data).hexdigest() != side.get("sha256"):
        return "its checksum does not match (cut short or changed)"
    return start, count


def scan_chunks(out: Path, hashes: frozenset[str], rows_hash: str) -> tuple[list[Chunk], list[str], int]:
    """The valid, non-overlapping chunks of this configuration (by start), what was wrong with the others,
    and how many belong to another configuration."""
    folder = out / CHUNKS
    if not folder.is_dir():
        return [], [], 0
    found, problems, other = [], [], 0
    stems = {p.stem for p in folder.glob("chunk_*.json")} | {p.stem for p in folder.glob("chunk_*.parquet")}
    for stem in sorted(stems):
        got = _check(out, stem, hashes, rows_hash)
        if got == "other":
            other += 1
        elif isinstance(got, str):
            problems.append(f"{CHUNKS}/{stem}: {got}")
        else:
            found.append(Chunk(got[0], got[1], stem))
    kept, end = [], 0
    for c in sorted(found, key=lambda c: (c.start, -c.count)):
        if c.start >= end and c.count > 0:  # overlapping copies (never written by the engine): the first is kept
            kept.append(c)
            end = c.stop
    return kept, problems, other


@dataclasses.dataclass(frozen=True)
class Planned:
    """One entry of a resume plan: rows to keep ('kept'), copy from the finished table ('table') or compute."""

    start: int
    count: int
    source: str  # 'kept' | 'table' | 'compute'
    stem: str

    @property
    def stop(self) -> int:
        return self.start + self.count


def plan_chunks(kept: list[Chunk], n: int, chunk_size: int, n_table: int = 0) -> list[Planned]:
    """Rows ``0 .. n-1`` as chunks: every kept chunk as it is; each gap between them copied from the finished
    table where it holds the rows (one chunk) and otherwise cut into chunks of ``chunk_size`` from the gap's start.

    Computing a planned chunk and planning again gives the same plan (each gap is cut from its
    start), so processes that plan at different times agree on the chunks.
    """
    out: list[Planned] = []
    pos = 0
    for c in [*kept, Chunk(n, 0, "")]:
        gap_end = min(c.start, n)
        if pos < min(gap_end, n_table):
            stop = min(gap_end, n_table)
            out.append(Planned(pos, stop - pos, "table", chunk_stem(pos)))
            pos = stop
        for a in range(pos, gap_end, chunk_size):
            b = min(a + chunk_size, gap_end)
            out.append(Planned(a, b - a, "compute", chunk_stem(a)))
        if c.count:
            out.append(Planned(c.start, c.count, "kept", c.stem))
        pos = max(pos, c.stop)
    return out


def merge_chunks(out: Path, plan: list[Planned], n: int) -> None:
    import pyarrow as pa
    import pyarrow.parquet as pq

    table = pa.concat_tables([pq.read_table(chunk_paths(out, p.stem)[0]) for p in plan])
    ids = table.column("candidate").to_numpy()
    if not np.array_equal(ids, np.arange(n)):
        raise ResultsError(f"{out}: merged chunks do not hold candidates 0..{n - 1} in order")
    atomic_write_bytes(out / CANDIDATES, parquet_bytes(table))


# ---- the folder ----------------------------------------------------------------------
@dataclasses.dataclass(frozen=True)
class Folder:
    """What :func:`prepare_folder` found: the configuration hashes whose chunks count, and notes for the user."""

    hashes: frozenset[str]
    table_hash: str | None  # config hash of a finished candidates table that may be reused (None: no table)
    notes: tuple[str, ...]


def _differences(old: dict, new: dict, prefix: str = "") -> list[str]:
    """Keys whose values differ between two nested config dicts, as 'key.path (old -> new)'."""
    diffs = []
    for k in sorted(set(old) | set(new)):
        a, b = old.get(k), new.get(k)
        if isinstance(a, dict) and isinstance(b, dict):
            diffs += _differences(a, b, f"{prefix}{k}.")
        elif a != b and k not in ("name", "output", "chunk_size"):
            diffs.append(f"{prefix}{k} ({a!r} -> {b!r})")
    return diffs


def _empty_dir(p: Path) -> bool:
    return p.name == CHUNKS and p.is_dir() and not any(p.iterdir())


def _clear(out: Path) -> None:
    for name in (CHUNKS, "pareto"):
        shutil.rmtree(out / name, ignore_errors=True)
    for name in (CANDIDATES, METADATA, UNVERIFIED):
        (out / name).unlink(missing_ok=True)


def prepare_folder(out: Path, config: SweepConfig, overwrite: bool) -> Folder:
    """Create ``out``, or check that it holds this configuration's rows; ``overwrite`` clears it first.

    Kept without asking: a folder of this configuration; one of the same configuration but a
    smaller ``sampler.n`` of a sampler whose first rows do not depend on n (it is extended); one
    whose metadata is damaged (rebuilt: every chunk of this configuration whose checksum holds is
    kept, a candidates table that can no longer be checked is set aside). Refused: a folder of
    another configuration, or not a sweep's folder at all.
    """
    if out.exists() and not out.is_dir():
        raise ResultsError(f"{out} exists and is not a folder; change run.name or run.output")
    chash, rhash = config.hash(), config.rows_hash()
    if overwrite and out.exists():  # asked for: whatever the folder held goes
        _clear(out)
        (out / CHUNKS).mkdir(parents=True, exist_ok=True)
        return Folder(frozenset({chash}), None, ())
    # Files other commands write beside a sweep's results (codesign optimize) do not make it foreign.
    # An empty chunks/ folder is another process of the same start, before its metadata.
    fresh = ("optimize.json", "optimize.csv")
    if not out.exists() or not any(p.name not in fresh and not _empty_dir(p) for p in out.iterdir()):
        (out / CHUNKS).mkdir(parents=True, exist_ok=True)
        return Folder(frozenset({chash}), None, ())
    meta_path = out / METADATA
    damaged = None
    try:
        old = read_metadata(out)
        old_config = parse_config(old["config"], source=old.get("source"))
        old_hash = old["config_hash"]
    except ResultsError as e:
        damaged = str(e)
    except (KeyError, TypeError, ValueError) as e:  # a metadata.json of the format that lacks or garbles a key
        damaged = f"{meta_path}: incomplete metadata ({type(e).__name__}: {e})"
    if damaged is None:
        if old_hash == chash:
            (out / CHUNKS).mkdir(exist_ok=True)
            return Folder(frozenset({chash}), chash, ())
        if old_config.rows_hash() == rhash:
            (out / CHUNKS).mkdir(exist_ok=True)
            note = (
                f"{out} holds {old_config.sampler.n} candidates of the same {config.sampler.kind} sampler and seed: "
                f"they are kept, and the folder is extended to sampler.n = {config.sampler.n}"
            )
            return Folder(frozenset({chash, old_hash}), old_hash, (note,))
        diffs = _differences(old_config.to_dict(), config.to_dict())
        raise ResultsError(
            f"refusing to write into {out}: it holds results of a different configuration (from "
            f"{old.get('source')}; differs in {', '.join(diffs[:4]) or 'its hash'}); change run.name to keep "
            "both, or pass --overwrite to delete them"
        )
    # No readable metadata: a sweep's folder whose metadata was damaged, or somebody else's folder.
    kept, problems, other = scan_chunks(out, frozenset({chash}), rhash)
    has_table = (out / CANDIDATES).exists()
    if not kept and not has_table and not problems:
        if other:
            raise ResultsError(
                f"refusing to write into {out}: {damaged}, and its {other} chunk(s) are of another configuration; "
                "change run.name to keep them, or pass --overwrite to delete them"
            )
        raise ResultsError(
            f"refusing to write into {out}: it is not a results folder of a sweep ({damaged}); change run.name "
            "or run.output"
        )
    notes = [f"{damaged}: rebuilt from {config.source or 'this configuration'}"]
    notes.append(
        f"kept {len(kept)} chunk(s) whose checksums hold ({sum(c.count for c in kept)} candidates)"
        + (f"; {other} chunk(s) of another configuration left as they are" if other else "")
    )
    if has_table:
        # Without its metadata the table's configuration cannot be checked: set aside, not deleted.
        os.replace(out / CANDIDATES, out / UNVERIFIED)
        notes.append(f"{CANDIDATES} could not be checked without its metadata: moved to {UNVERIFIED}")
    (out / CHUNKS).mkdir(exist_ok=True)
    return Folder(frozenset({chash}), None, tuple(notes))


def finished_table(out: Path, table_hash: str | None, notes: list[str]):
    """The merged table of an earlier run (rows 0..m-1) of a configuration whose rows are these, or None.

    Read whatever ``status`` says: a run that extends it and is stopped leaves it in place. An
    unreadable table is reported in ``notes`` (it is rebuilt from the chunks and computed rows).
    """
    import pyarrow.parquet as pq

    path = out / CANDIDATES
    if table_hash is None or not path.exists():
        return None
    try:
        meta = read_metadata(out)
        if meta.get("config_hash") != table_hash:
            return None
        table = pq.read_table(path)
    except ResultsError:
        return None
    except Exception as e:  # pyarrow raises its own error types for a damaged file
        notes.append(f"{path} is unreadable ({type(e).__name__}: {e}): rebuilt from the chunks and computed rows")
        return None
    ids = table.column("candidate").to_numpy() if "candidate" in table.column_names else None
    if ids is None or not np.array_equal(ids, np.arange(len(ids))):
        notes.append(f"{path} does not hold candidates 0..m-1 in order: rebuilt from the chunks and computed rows")
        return None
    return table
