"""Computing a sensitivity map: every design x seed set scored through the problem layer, written as it goes.

Per effort model, the rows of the map are (design, seed set) pairs: every design
(the original first, then the sampler's designs) at seed set 0, and the first
``noise_designs`` designs at seed sets ``1 .. seeds - 1`` too. A seed set is a
``salts`` value of :func:`codesign_jax.problem.score`: salt 0 gives a design the
restarts a sweep or a search gives it, another salt an independent set of restarts
of the same design. Each row is scored on every (height, human, load mass) of the
problem, from warm starts: the original design's best solved posture per problem
over ``WARM_SEED_SETS`` seed sets (scored by the same compiled program, from its nominal
postures), kept in ``warm_<effort>.npy`` so that a resumed run scores from the same
starts.

Rows are scored ``run.chunk_size`` at a time (one compiled program per effort model)
and each chunk is written atomically as ``chunks/<effort>_<first row>.parquet`` with a
JSON sidecar (its rows, config hash and SHA-256) written last: a killed run loses only
the chunk in flight, and running the command again, with any ``run.chunk_size``, keeps
every valid chunk and computes only the missing rows. After each effort model ``summary.json`` is rewritten from every finished
effort (:mod:`codesign_jax.sensitivity.stats`); at the end the chunks are merged into
``scores.parquet``.
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import CodesignError
from ..progress import Heartbeat, long_step
from .config import SensitivityConfig

CHUNKS = "chunks"
SCORES = "scores.parquet"
SUMMARY = "summary.json"
#: Salts of the warm-start solve, far from the seed sets' 0 .. seeds - 1.
WARM_SALT = 1_000_000
#: Seed sets of the warm-start solve: a fixed number, so that the map's rows do not depend on run.chunk_size
#: (8: the CPU map's chunk size, whose committed rows were solved from 8).
WARM_SEED_SETS = 8
#: Per-problem columns of ``scores.parquet`` (besides effort, design, salt, height, human, load).
COLUMNS = ("l5s1", "human_torque_norm", "robot_torque_norm", "cost", "violation", "converged", "restarts_converged")


class SensitivityError(CodesignError):
    """A sensitivity folder that holds another configuration's results."""


def design_vectors(cfg: SensitivityConfig, problem) -> np.ndarray:
    """(D, n) the map's designs: the original, then ``sampler.n`` designs of the sampler."""
    from ..sweep.samplers import Sampler

    sampled = Sampler(cfg.sweep.design, cfg.sweep.sampler).designs(np.arange(cfg.sweep.sampler.n))
    return np.concatenate([problem.original[None], sampled])


def row_plan(cfg: SensitivityConfig) -> np.ndarray:
    """(R, 2) the (design, salt) rows of one effort model's map (module docstring), in scoring order."""
    rows = [(d, 0) for d in range(cfg.designs)]
    rows += [(d, s) for s in range(1, cfg.seeds) for d in range(cfg.noise_designs)]
    return np.asarray(rows, np.int64)


def _chunk_paths(out: Path, effort: str, start: int) -> tuple[Path, Path]:
    """The data and sidecar files of ``effort``'s chunk whose first row is ``start``."""
    base = out / CHUNKS / f"{effort}_{start:06d}"
    return base.with_suffix(".parquet"), base.with_suffix(".json")


def chunk_is_valid(out: Path, effort: str, start: int, count: int, config_hash: str) -> bool:
    """Whether ``effort``'s chunk starting at row ``start`` exists, holds rows ``[start, start + count)`` of
    this config and matches its checksum."""
    data, side = _chunk_paths(out, effort, start)
    try:
        meta = json.loads(side.read_text())
        if (meta.get("start"), meta.get("count"), meta.get("config_hash")) != (start, count, config_hash):
            return False
        return hashlib.sha256(data.read_bytes()).hexdigest() == meta.get("sha256")
    except (OSError, ValueError, AttributeError):
        return False


def plan_rows(out: Path, effort: str, rows: int, chunk_size: int, config_hash: str) -> list:
    """Rows ``0 .. rows - 1`` of ``effort`` as chunks (:func:`codesign_jax.sweep.store.plan_chunks`): every
    valid chunk already in ``out`` kept whatever its size, the gaps cut into chunks of ``chunk_size``."""
    from ..sweep.store import Chunk, plan_chunks

    found = []
    for side in sorted((out / CHUNKS).glob(f"{effort}_*.json")):
        try:
            meta = json.loads(side.read_text())
            start, count = int(meta["start"]), int(meta["count"])
        except (OSError, ValueError, KeyError, TypeError):
            continue
        if side.stem == f"{effort}_{start:06d}" and start + count <= rows:
            if chunk_is_valid(out, effort, start, count, config_hash):
                found.append(Chunk(start, count, side.stem))
    kept, end = [], 0
    for c in sorted(found, key=lambda c: c.start):
        if c.start >= end and c.count > 0:
            kept.append(c)
            end = c.stop
    return plan_chunks(kept, rows, chunk_size)


def _parquet_bytes(frame) -> bytes:
    import io

    buf = io.BytesIO()
    frame.to_parquet(buf, index=False, compression="zstd")
    return buf.getvalue()


def _write_chunk(out: Path, effort: str, start: int, frame, config_hash: str) -> None:
    from ..sweep.store import atomic_write_bytes

    data_path, side_path = _chunk_paths(out, effort, start)
    data = _parquet_bytes(frame)
    atomic_write_bytes(data_path, data)
    side = {"effort": effort, "start": start, "count": int(frame["row"].nunique())}
    side |= {"sha256": hashlib.sha256(data).hexdigest(), "config_hash": config_hash}
    # The sidecar goes last: a kill between the two writes leaves a chunk without one, which is recomputed.
    atomic_write_bytes(side_path, json.dumps(side).encode())


def frame_of(problem, effort: str, plan: np.ndarray, first_row: int, scores) -> Any:
    """Long table (pandas) of scored rows: one line per (row, height, human, load mass)."""
    import pandas as pd

    R = plan.shape[0]
    H, N, L = problem.shape
    r, h, n, m = (a.reshape(-1) for a in np.indices((R, H, N, L)))
    cols = {
        "effort": np.full(r.size, effort),
        "row": first_row + r,
        "design": plan[r, 0],
        "salt": plan[r, 1],
        "height": np.asarray(problem.heights, float)[h],
        "human": np.asarray(problem.human_labels)[n],
        "load": np.asarray(problem.load_masses, float)[m],
        "l5s1": np.abs(np.asarray(scores.l5s1, float)).reshape(-1),
    }
    for name in COLUMNS[1:]:
        cols[name] = np.asarray(getattr(scores, name)).reshape(-1)
    return pd.DataFrame(cols)


def warm_postures(problem, batch: int) -> np.ndarray:
    """(H, N, L, n_z) the original design's best posture per problem over :data:`WARM_SEED_SETS` seed sets
    scored from its nominal postures (salts ``WARM_SALT + j``), by the program that scores the map's rows
    (compiled for ``batch`` rows; the warm starts do not depend on it)."""
    from ..problem import merge_rows, nominal_postures, score

    k = WARM_SEED_SETS
    nominal = nominal_postures(problem, problem.original)
    designs = np.repeat(problem.original[None], k, 0)
    s = score(problem, designs, np.broadcast_to(nominal, (k, *nominal.shape)), WARM_SALT + np.arange(k), batch=batch)
    return np.asarray(merge_rows(s, np.arange(k)).z[0])


def _load_or_solve_warm(out: Path, effort: str, problem, batch: int, config_hash: str) -> np.ndarray:
    from ..sweep.store import atomic_write_bytes

    path, side = out / f"warm_{effort}.npy", out / f"warm_{effort}.json"
    try:
        meta = json.loads(side.read_text())
        same = (meta.get("config_hash"), meta.get("seed_sets")) == (config_hash, WARM_SEED_SETS)
        if same and hashlib.sha256(path.read_bytes()).hexdigest() == meta["sha256"]:
            return np.load(path)
    except (OSError, ValueError, KeyError):
        pass
    z = warm_postures(problem, batch)
    import io

    buf = io.BytesIO()
    np.save(buf, z)
    atomic_write_bytes(path, buf.getvalue())
    meta = {
        "config_hash": config_hash,
        "seed_sets": WARM_SEED_SETS,
        "sha256": hashlib.sha256(buf.getvalue()).hexdigest(),
    }
    atomic_write_bytes(side, json.dumps(meta).encode())
    return z


def _seed_chunks(out: Path, effort: str, plan, config_hash: str) -> int:
    """Write the chunks of ``plan`` to compute that the folder's merged ``scores.parquet`` (of this
    configuration, by its ``summary.json``) already holds; returns how many were written. A committed
    map, whose chunks are not kept, is then complete again without solving anything."""
    import pandas as pd

    try:
        if json.loads((out / SUMMARY).read_text()).get("config_hash") != config_hash:
            return 0
        table = pd.read_parquet(out / SCORES)
    except (OSError, ValueError):
        return 0
    mine = table[table["effort"] == effort]
    written = 0
    for p in plan:
        if p.source == "kept":
            continue
        rows = mine[(mine["row"] >= p.start) & (mine["row"] < p.stop)]
        if rows["row"].nunique() == p.count:
            _write_chunk(out, effort, p.start, rows.reset_index(drop=True), config_hash)
            written += 1
    return written


def _check_folder(out: Path, config_hash: str, overwrite: bool) -> None:
    """Refuse a folder of another configuration's map; ``overwrite`` clears the folder's map first."""
    import shutil

    found = set()
    for side in (out / CHUNKS).glob("*.json"):
        try:
            found.add(json.loads(side.read_text()).get("config_hash"))
        except (OSError, ValueError):
            continue
    if found - {config_hash} and not overwrite:
        raise SensitivityError(
            f"{out} holds a sensitivity map of another configuration: pass --overwrite to replace it, or --out "
            "another folder"
        )
    if overwrite:
        shutil.rmtree(out / CHUNKS, ignore_errors=True)
        for p in (*out.glob("warm_*"), out / SCORES, out / SUMMARY):
            p.unlink(missing_ok=True)


def run_sensitivity(
    cfg: SensitivityConfig,
    out: str | Path | None = None,
    *,
    reference_dir=None,
    overwrite: bool = False,
    progress: bool = True,
    device: str = "unknown",
    log: Callable[[str], None] = lambda msg: None,
    after_effort: Callable[[dict[str, Any], str], None] | None = None,
) -> dict[str, Any]:
    """Compute (or resume) the map of ``cfg`` into ``out`` (default ``<run.output>/<run.name>``).

    ``after_effort(summary, effort)`` is called once each effort model's rows are all written (the
    command draws that effort's heatmap there, so a killed run keeps the figures of finished ones).

    Returns the summary (:func:`codesign_jax.sensitivity.stats.summarize`) written to ``summary.json``.

    Raises:
        SensitivityError: ``out`` holds another configuration's map (and not ``overwrite``).
    """
    import pandas as pd

    from ..problem import build_problem
    from ..sweep.store import atomic_write_bytes
    from .stats import summarize

    out = Path(out) if out is not None else cfg.output_dir
    chash = cfg.hash()
    _check_folder(out, chash, overwrite)
    (out / CHUNKS).mkdir(parents=True, exist_ok=True)
    plan = row_plan(cfg)
    R = plan.shape[0]
    prior = _prior_seconds(out, chash)
    batch = min(cfg.sweep.run.chunk_size, R)
    frames, seconds, designs = [], {}, None
    for effort in cfg.efforts:
        t0 = time.perf_counter()
        with long_step(f"{effort}: building the posture problems", log, quiet_under=2.0):
            problem = build_problem(cfg.for_effort(effort), reference_dir=reference_dir)
        designs = design_vectors(cfg, problem) if designs is None else designs
        H, N, L = problem.shape
        chunks = plan_rows(out, effort, R, batch, chash)
        seeded = _seed_chunks(out, effort, chunks, chash)
        if seeded:
            log(f"{effort}: {seeded} chunk(s) taken from the finished {SCORES}, not computed again")
            chunks = plan_rows(out, effort, R, batch, chash)
        todo = [p for p in chunks if p.source != "kept"]
        kept = sum(p.count for p in chunks if p.source == "kept")
        log(
            f"{effort}: {R} rows (designs x seed sets) x {H} heights x {N} humans x {L} load masses; "
            f"{kept} rows already done, {len(todo)} chunk(s) of at most {batch} rows to compute"
        )
        t_warm = time.perf_counter()
        warm = None  # not needed when every chunk is kept
        if todo:
            with long_step(
                f"{effort}: warm starts (the original design, {WARM_SEED_SETS} seed sets; compiles the posture solve)",
                log, key=f"sensitivity-warm:{chash}:{effort}:{batch}",
            ):  # fmt: skip
                warm = _load_or_solve_warm(out, effort, problem, batch, chash)
        t_rows = time.perf_counter()
        _score_chunks(out, effort, problem, designs, plan, chunks, todo, warm, batch, chash, progress)
        t_end = time.perf_counter()
        if not todo and effort in prior:
            seconds[effort] = prior[effort]
        else:
            seconds[effort] = {
                "build_s": t_warm - t0,
                "warm_s": t_rows - t_warm,
                "rows_s": t_end - t_rows,
                "chunks_computed": len(todo),
                "problems_per_s": sum(p.count for p in todo) * H * N * L / (t_end - t_rows) if todo else None,
            }
        frames.append(pd.concat([pd.read_parquet(_chunk_paths(out, effort, p.start)[0]) for p in chunks]))
        done = pd.concat(frames, ignore_index=True)
        summary = summarize(cfg, problem, designs, done, device=device, seconds=seconds)
        atomic_write_bytes(out / SUMMARY, (json.dumps(summary, indent=1) + "\n").encode())
        if after_effort is not None:
            after_effort(summary, effort)
        log(f"{effort}: done in {t_end - t0:.1f} s; {out / SUMMARY} updated")
    atomic_write_bytes(out / SCORES, _parquet_bytes(done))
    return summary


def _prior_seconds(out: Path, config_hash: str) -> dict[str, Any]:
    """Per effort, the timings an earlier call of this configuration wrote to ``summary.json`` ({} where none):
    they are kept for efforts finished then (this call computes nothing for them)."""
    try:
        prior = json.loads((out / SUMMARY).read_text())
        return prior["seconds"] if prior.get("config_hash") == config_hash else {}
    except (OSError, ValueError, KeyError):
        return {}


def _score_chunks(
    out: Path, effort: str, problem, designs, plan, chunks, todo, warm, batch: int, config_hash: str, progress: bool
) -> None:
    """Score the ``todo`` chunks of the ``plan``'s rows (design, seed set) from the warm starts ``warm``
    (H, N, L, n_z), ``batch`` rows at a time, each written as soon as it is scored; a progress bar over
    all the effort's ``chunks``."""
    from tqdm.auto import tqdm

    from ..problem import score

    bar = tqdm(total=len(chunks), initial=len(chunks) - len(todo), unit="chunk", desc=f"sensitivity {effort}")
    bar.disable = not progress
    # The bar's clock moves while a chunk is scored (its counter moves once per chunk).
    beat = Heartbeat(bar.refresh) if progress and todo else contextlib.nullcontext()
    try:
        with beat:
            for p in todo:
                rows = plan[p.start : p.stop]
                s = score(
                    problem,
                    designs[rows[:, 0]],
                    np.broadcast_to(warm, (p.count, *warm.shape)),
                    rows[:, 1],
                    batch=batch,
                )
                _write_chunk(out, effort, p.start, frame_of(problem, effort, rows, p.start, s), config_hash)
                bar.update(1)
    finally:
        bar.close()


__all__ = [
    "CHUNKS",
    "COLUMNS",
    "SCORES",
    "SUMMARY",
    "SensitivityError",
    "chunk_is_valid",
    "design_vectors",
    "frame_of",
    "plan_rows",
    "row_plan",
    "run_sensitivity",
    "warm_postures",
]
