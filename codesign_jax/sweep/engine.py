"""The sweep engine: chunked, sharded over local devices, resumable, written as Parquet.

Candidates ``0 .. n-1`` are cut into chunks of ``chunk_size`` rows. Each chunk's designs
come from the sampler by index, are sharded along the candidate axis over the local
devices (padded to the compiled batch, padding dropped), evaluated by one compiled
function, and written atomically with a checksummed sidecar (:mod:`.store`). A chunk
counts as done only when its sidecar matches the file, so a chunk cut short by a kill, a
full disk or a corruption is computed again, never read; a resume keeps every valid chunk,
whatever chunk size wrote it, and cuts only the missing rows into new chunks. At the end
the chunks are merged into ``candidates.parquet``.
"""

from __future__ import annotations

import contextlib
import dataclasses
import json
import os
import subprocess
import sys
import time
import warnings
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from ..batching import fixed_batches
from ..config import NOISE_KEYS, SweepConfig
from ..precision import precise_jit
from ..progress import Heartbeat, format_duration, last_time, long_step, record_time
from .evaluators import Evaluator, make_evaluator
from .results import CANDIDATES, FORMAT, METADATA, ResultsError, read_metadata
from .samplers import Sampler
from .store import (
    Planned,
    atomic_write_bytes,
    chunk_is_valid,
    finished_table,
    merge_chunks,
    plan_chunks,
    prepare_folder,
    scan_chunks,
    write_chunk,
    write_metadata,
)


@dataclasses.dataclass(frozen=True)
class SweepSummary:
    """What one ``run_sweep`` call did (timings of this call only)."""

    path: Path
    n_candidates: int
    num_chunks: int
    computed_chunks: int
    reused_chunks: int
    merged: bool
    compile_s: float
    evaluate_s: float
    total_s: float
    candidates_per_s: float  # computed candidates per second of evaluation (compile excluded)
    columns: tuple[str, ...]
    notes: tuple[str, ...] = ()  # what the call kept or did not do, for the user (e.g. rows kept)
    noise: dict | None = None  # signal vs noise per objective (sweep.noise), where measured


def process_chunk_range(num_chunks: int, process_index: int, process_count: int) -> range:
    """Contiguous chunk indices of one process out of ``process_count`` (balanced to within one)."""
    if not 0 <= process_index < process_count:
        raise ResultsError(f"process index {process_index} not in [0, {process_count})")
    return range(num_chunks * process_index // process_count, num_chunks * (process_index + 1) // process_count)


# ---- metadata ------------------------------------------------------------------------
def _versions() -> dict[str, str]:
    from importlib import metadata

    out = {}
    for pkg in ("codesign_jax", "jax", "jaxlib", "numpy", "scipy", "pyarrow", "pandas", "polars"):
        try:
            out[pkg] = metadata.version(pkg)
        except metadata.PackageNotFoundError:
            pass
    return out


def _git_commit() -> str | None:
    here = Path(__file__).resolve().parent
    try:
        res = subprocess.run(["git", "rev-parse", "HEAD"], cwd=here, capture_output=True, text=True, timeout=5)
    except (OSError, subprocess.SubprocessError):
        return None
    return res.stdout.strip() or None if res.returncode == 0 else None


# ---- evaluation ----------------------------------------------------------------------
def _usable_devices(evaluator: Evaluator, devices: list) -> list:
    """The devices to shard over: the first one only for evaluators that must not shard over CPU devices."""
    if len(devices) > 1 and devices[0].platform == "cpu" and not evaluator.shard_cpu_devices:
        warnings.warn(
            f"this evaluator runs on one CPU device, not sharded over {len(devices)} "
            "(LAPACK-calling programs hung sharded over forced CPU devices; one device uses every core)",
            stacklevel=3,
        )
        return devices[:1]
    return devices


def evaluation_program(evaluator: Evaluator):
    """The jitted program of ``evaluator.fn`` as the sweep compiles it: every matrix product at
    full precision (:mod:`codesign_jax.precision`)."""
    return precise_jit(evaluator.fn)


class _Runner:
    """One compiled, sharded evaluation over the given devices, of a batch that fits device memory.

    A chunk larger than the batch is evaluated in several calls; rows do not change.
    """

    def __init__(self, evaluator: Evaluator, batch: int, devices: Sequence[Any]) -> None:
        import jax
        from jax.sharding import Mesh, NamedSharding, PartitionSpec

        if evaluator.dtype == "float64" and not jax.config.jax_enable_x64:
            raise ResultsError(
                "run.precision = 'float64' needs 64-bit JAX: run 'codesign --x64 sweep ...' or jax.config.update('jax_enable_x64', True) first"
            )
        nd = len(devices)
        self.evaluator = evaluator
        self.dtype = np.dtype(evaluator.dtype)
        self.sharding = NamedSharding(Mesh(np.asarray(devices), ("candidates",)), PartitionSpec("candidates"))
        t0 = time.perf_counter()
        cap = evaluator.host_batch if devices[0].platform == "cpu" else evaluator.device_batch
        if cap:
            # The evaluator's own bound: also saves compiling a huge batch only to shrink it below.
            batch = min(batch, cap * nd)
        size = -(-batch // nd) * nd  # a multiple of the device count
        while True:
            # Size the batch to device memory: halve it until it compiles and runs.
            try:
                self.batch, self.compiled = size, self._compile(size)
                # The host has no out-of-memory error to catch (the OS kills the process), and on a
                # GPU a batch over the memory limit still compiles, with XLA rematerializing at a
                # large cost in time: shrink the batch from the compiled program's own memory figures.
                fit = _batch_that_fits(self.compiled, size, devices)
                if fit < size:
                    size = fit
                    continue
                # On accelerators, one warm-up call at the full batch: the first execution pays
                # one-off set-up, and an out-of-memory shows here rather than mid-sweep. The host
                # has neither problem, and there a warm-up would cost a whole chunk's evaluation.
                if devices[0].platform != "cpu":
                    jax.block_until_ready(self.submit(np.ones((size, len(evaluator.design_names))))[0][1])
                break
            except Exception as e:  # XLA raises its own runtime error types
                if size <= nd or not _out_of_memory(e):
                    raise
                size = max(nd, -(-(size // 2) // nd) * nd)
        self.compile_s = time.perf_counter() - t0
        self.known_rows: dict | None = None  # the reference rows every batch must reproduce
        self.folder: Path | None = None

    def bind_folder(self, out: Path) -> None:
        """Reproduce the reference rows stored in ``out`` (:data:`REFERENCE_ROWS`, written by the
        first batch that computed them there, in this process or another), else store them."""
        self.folder, self.known_rows = Path(out), None
        path = self.folder / REFERENCE_ROWS
        if self.reference_rows and path.exists():
            try:
                self.known_rows = json.loads(path.read_text())
            except (OSError, ValueError):
                self.known_rows = None  # unreadable: this run's first batch writes it again

    def _check_reference(self, rows: dict[str, np.ndarray]) -> list[str]:
        """Disagreements of a batch's reference rows: with the rows stored for this folder (the
        same compiled program must give the same answers in every batch and process), or, for
        the first batch, with the evaluator's known answers."""
        import jax

        device = _device_kind(jax.devices()[0])
        if self.known_rows is None:
            problems = self.evaluator.reference.check(rows)
            if not problems:
                self.known_rows = {"device": device, "dtype": str(self.dtype), "rows": _jsonable(rows)}
                if self.folder is not None:
                    atomic_write_bytes(self.folder / REFERENCE_ROWS, json.dumps(self.known_rows).encode())
            return problems
        known = self.known_rows
        rtol = REPRODUCE_RTOL.get(str(self.dtype), 1e-5)
        out = []
        for k, v in rows.items():
            want = np.asarray(known["rows"].get(k, []))
            got = np.asarray(v)
            same = want.shape == got.shape and (
                np.array_equal(want, got)
                if got.dtype == bool or got.dtype.kind in "iu"
                else np.allclose(got, want, rtol=rtol, atol=rtol, equal_nan=True)
            )
            if not same:
                out.append(f"{k} differs from the reference rows first computed here")
        if out and known.get("device") != device:
            out.append(f"those rows came from {known.get('device')}, this process runs on {device}")
        return out

    def _compile(self, size: int):
        import jax

        spec = jax.ShapeDtypeStruct((size, len(self.evaluator.design_names)), self.dtype, sharding=self.sharding)
        return evaluation_program(self.evaluator).lower(spec).compile()

    @property
    def reference_rows(self) -> int:
        """Rows of every batch that hold the evaluator's reference designs (0: no check; a batch
        of one row has no room for them)."""
        ref = self.evaluator.reference
        r = 0 if ref is None else len(ref.designs)
        return r if 0 < r < self.batch else 0

    def submit(self, designs: np.ndarray) -> list:
        """Start evaluating designs (m, n) asynchronously, in batches; padding repeats the last row.

        Each batch ends with the evaluator's reference designs (:attr:`reference_rows`), checked
        by :meth:`fetch`."""
        import jax

        r = self.reference_rows
        tail = [] if not r else [np.asarray(self.evaluator.reference.designs, float)]
        return [
            (m, self.compiled(jax.device_put(np.concatenate([part, *tail]).astype(self.dtype), self.sharding)))
            for m, (part,) in fixed_batches((designs,), self.batch - r)
        ]

    def fetch(self, handles: list, on_part=None) -> dict[str, np.ndarray]:
        """The rows of :meth:`submit`'s handles, waiting for each call in turn; ``on_part(m)`` after each.

        Raises:
            ResultsError: a batch's reference rows disagree with the known answers (the
                device's answers cannot be trusted; nothing of the chunk is returned).
        """
        import jax

        r = self.reference_rows
        parts = []
        for m, out in handles:
            got = {k: np.asarray(v) for k, v in jax.device_get(dict(out)).items()}
            if r:
                problems = self._check_reference({k: v[self.batch - r :] for k, v in got.items()})
                if problems:
                    raise ResultsError(
                        f"refused a batch: its reference rows ({self.evaluator.reference.description}) disagree with "
                        f"the known answers, so this device's answers cannot be trusted: {'; '.join(problems[:5])}"
                        + (f" (and {len(problems) - 5} more)" if len(problems) > 5 else "")
                    )
            parts.append({k: v[:m] for k, v in got.items()})
            if on_part is not None:
                on_part(m)
        return {k: np.concatenate([p[k] for p in parts]) for k in parts[0]}


#: File of a results folder holding the reference rows its batches reproduce (engine._Runner).
REFERENCE_ROWS = "reference_rows.json"
#: Relative (and absolute) tolerance of a batch's reference rows against the stored ones, per
#: precision: the same compiled program on the same kind of device gives the same bits; the
#: slack only absorbs another block of the same program.
REPRODUCE_RTOL = {"float32": 1e-5, "float64": 1e-12}


def _device_kind(device) -> str:
    return "cpu" if device.platform == "cpu" else str(getattr(device, "device_kind", device.platform))


def _jsonable(rows: dict) -> dict:
    return {k: np.asarray(v).tolist() for k, v in rows.items()}


#: Share of the host's available memory one compiled batch may use on the CPU.
HOST_MEMORY_SHARE = 0.6
#: Share of an accelerator's free memory (its allocator's limit less what is in use) one batch may use.
DEVICE_MEMORY_SHARE = 0.85


def _available_host_memory() -> int | None:
    """Bytes of memory available to new allocations (Linux ``MemAvailable``), None where unknown."""
    try:
        with open("/proc/meminfo") as f:
            for line in f:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except OSError:
        pass
    try:
        return os.sysconf("SC_AVPHYS_PAGES") * os.sysconf("SC_PAGE_SIZE")
    except (AttributeError, ValueError, OSError):
        return None


def _available_device_memory(devices: Sequence[Any]) -> int | None:
    """Free bytes of the fullest accelerator (allocator limit less bytes in use), None where unknown."""
    try:
        stats = [d.memory_stats() for d in devices]
        return min(int(s["bytes_limit"]) - int(s.get("bytes_in_use", 0)) for s in stats)
    except Exception:  # a backend without memory statistics
        return None


def _batch_that_fits(compiled, size: int, devices: Sequence[Any]) -> int:
    """The largest batch (multiple of the device count, at most ``size``) whose buffers fit memory.

    On the CPU the devices share the host, so their buffers count together against
    ``HOST_MEMORY_SHARE`` of the available memory; an accelerator's own buffers count against
    ``DEVICE_MEMORY_SHARE`` of its free memory. Memory grows linearly with the batch, so one
    recompile at the scaled size is enough.
    """
    nd = len(devices)
    try:
        stats = compiled.memory_analysis()  # per device
        need = stats.temp_size_in_bytes + stats.argument_size_in_bytes + stats.output_size_in_bytes
    except Exception:  # no memory figures on this backend
        return size
    if devices[0].platform == "cpu":
        available, share, need = _available_host_memory(), HOST_MEMORY_SHARE, need * nd
    else:
        available, share = _available_device_memory(devices), DEVICE_MEMORY_SHARE
    if available is None or need <= 0 or need <= share * available:
        return size
    fit = int(size * share * available / need) // nd * nd
    return max(nd, min(size // 2, fit))


def _out_of_memory(e: Exception) -> bool:
    text = str(e)
    return "RESOURCE_EXHAUSTED" in text or "out of memory" in text.lower()


_RUNNERS: dict[tuple, tuple[Evaluator, _Runner]] = {}
_EVALUATORS: dict[str, Evaluator] = {}


def cached_runner(evaluator: Evaluator, batch: int, devices: Sequence[Any]) -> _Runner:
    """A compiled runner, reused across sweeps in one process (tests, notebooks, resumed runs)."""
    key = (id(evaluator.fn), evaluator.dtype, batch, tuple(devices))
    hit = _RUNNERS.get(key)
    if hit is not None and hit[0] is evaluator:
        return hit[1]
    runner = _Runner(evaluator, batch, devices)
    _RUNNERS[key] = (evaluator, runner)  # the evaluator is kept so that id(fn) stays unique
    return runner


def cached_evaluator(config: SweepConfig) -> Evaluator:
    """The evaluator of ``config`` (:func:`make_evaluator`), built once per configuration in one process."""
    # Factories are pure functions of what the rows depend on (never of the candidate count or the
    # noise floor's keys), so the rows hash is a sound key.
    key = f"{config.task.kind}:{config.rows_hash()}"
    if key not in _EVALUATORS:
        _EVALUATORS[key] = make_evaluator(config)
    return _EVALUATORS[key]


def _table(evaluator: Evaluator, ids: np.ndarray, designs: np.ndarray, metrics: dict[str, np.ndarray]):
    import pyarrow as pa

    cols: dict[str, Any] = {"candidate": pa.array(ids, pa.int64())}
    for j, name in enumerate(evaluator.design_names):
        cols[name] = pa.array(designs[:, j], pa.float64())
    for name in evaluator.metric_names:
        arr = metrics[name]
        flat = arr.reshape(arr.shape[0], -1)
        if arr.dtype.kind == "f":
            flat = flat.astype(np.float64)
        for j, col in enumerate(evaluator.columns(name, arr.shape[1:])):
            cols[col] = pa.array(flat[:, j])
    return pa.table(cols)


@dataclasses.dataclass
class _Sweep:
    """One ``run_sweep`` call's settings and what it found in the folder, shared by its steps."""

    config: SweepConfig
    n: int  # candidates asked for (grown to those the folder already holds)
    progress: bool
    process_index: int
    process_count: int
    t_start: float
    notes: list[str] = dataclasses.field(default_factory=list)

    @property
    def out(self) -> Path:
        return self.config.output_dir

    def say(self, msg: str) -> None:
        if self.progress:
            print(f"sweep {self.config.run.name}: {msg}", file=sys.stderr, flush=True)

    def note(self, msg: str) -> None:
        """Kept in the summary, and shown at once."""
        self.notes.append(msg)
        self.say(msg)

    def summary(
        self, num_chunks, computed, reused, merged, compile_s, evaluate_s, rate, columns, noise=None
    ) -> SweepSummary:
        total_s = time.perf_counter() - self.t_start
        return SweepSummary(
            self.out, self.n, num_chunks, computed, reused, merged, compile_s, evaluate_s, total_s, rate,
            tuple(columns), tuple(self.notes), noise,
        )  # fmt: skip


def _check_counts(**values) -> None:
    for flag, value in values.items():
        if value is not None and (isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < 1):
            raise ResultsError(f"{flag.replace('_', '-')} must be a positive integer, got {value!r}")


def _plan(sw: _Sweep, folder) -> tuple[Any, int, list[Planned]]:
    """(the finished merged table or None, its rows, the chunk plan): every checksum-valid chunk and the
    rows of a finished ``candidates.parquet`` kept, the missing rows cut into chunks of the chunk size;
    invalid chunk files no planned chunk replaces are removed."""
    out, cs = sw.out, sw.config.run.chunk_size
    found: list[str] = []
    prior = finished_table(out, folder.table_hash, found)
    n_prior = 0 if prior is None else prior.num_rows
    kept, problems, _ = scan_chunks(out, folder.hashes, sw.config.rows_hash())
    for msg in found + [f"{p}: computed again" for p in problems]:
        sw.note(msg)
    n_done = max([n_prior, *(c.stop for c in kept)])
    if n_done > sw.n:
        sw.note(
            f"{out} already holds candidates 0..{n_done - 1}: kept ({sw.n} asked for; a results folder is only "
            "extended, --overwrite replaces it)"
        )
        sw.n = n_done
    plan = plan_chunks(kept, sw.n, cs, n_prior)
    stems = {p.stem for p in plan}
    for p in problems:  # invalid files no chunk of the plan will replace
        stem = p.split("/", 1)[1].split(":", 1)[0]
        if stem not in stems:
            for path in (out / "chunks" / f"{stem}.parquet", out / "chunks" / f"{stem}.json"):
                path.unlink(missing_ok=True)
    if kept and any(c.count != cs for c in kept):
        sizes = sorted({c.count for c in kept})
        sw.note(
            f"kept {len(kept)} finished chunk(s) of {'/'.join(map(str, sizes))} candidates; "
            f"the remaining rows are cut into chunks of {cs}"
        )
    return prior, n_prior, plan


def _write_from_table(sw: _Sweep, todo: list[Planned], prior) -> list[Planned]:
    """Write the chunks of ``todo`` that the finished merged table covers from it (not computed again);
    returns the chunks left to compute."""
    seeded = [p for p in todo if p.source == "table"]
    for p in seeded:
        write_chunk(sw.out, p.start, prior.slice(p.start, p.count), sw.config)
    if seeded:
        sw.say(f"{len(seeded)} chunk(s) written from the finished {CANDIDATES}, not computed again")
    return [p for p in todo if p.source == "compute"]


def _build_evaluator(sw: _Sweep, evaluator: Evaluator | None) -> Evaluator:
    """The given evaluator, or the configured kind's (built once per process; it may take a minute)."""
    config = sw.config
    t0 = time.perf_counter()
    if evaluator is None:
        with long_step(
            f"building the {config.task.kind} evaluator", sw.say, key=f"sweep-build:{config.rows_hash()}",
            enabled=sw.progress, quiet_under=2.0,
        ):  # fmt: skip
            evaluator = cached_evaluator(config)
    build_s = time.perf_counter() - t0
    if build_s > 0.5:
        sw.say(f"built the {config.task.kind} evaluator in {build_s:.1f} s")
    return evaluator


def _base_metadata(sw: _Sweep, evaluator: Evaluator, num_chunks: int) -> dict[str, Any]:
    config = sw.config
    return {
        "format": FORMAT,
        "name": config.run.name,
        "source": config.source,
        "config_hash": config.hash(),
        "rows_hash": config.rows_hash(),
        "config": config.to_dict(),
        "design_names": list(evaluator.design_names),
        "metric_names": list(evaluator.metric_names),
        "evaluator": {"kind": config.task.kind, "description": evaluator.description},
        "n_candidates": sw.n,
        "chunk_size": config.run.chunk_size,
        "num_chunks": num_chunks,
    }


def _complete_metadata(sw: _Sweep, base: dict, columns, devices, batch, timings: dict) -> dict[str, Any]:
    return {
        **base,
        "status": "complete",
        "columns": list(columns),
        "versions": _versions(),
        "git_commit": _git_commit(),
        "devices": [str(d) for d in devices],
        "batch": batch,
        "device_kind": getattr(devices[0], "device_kind", devices[0].platform),
        "process_count": sw.process_count,
        "timings": timings,
        "finished": time.strftime("%Y-%m-%dT%H:%M:%S"),
    }


def run_sweep(
    config: SweepConfig,
    *,
    overwrite: bool = False,
    max_candidates: int | None = None,
    chunk_size: int | None = None,
    devices: Sequence[Any] | None = None,
    evaluator: Evaluator | None = None,
    process_index: int | None = None,
    process_count: int | None = None,
    progress: bool = True,
) -> SweepSummary:
    """Evaluate the configured candidates into ``<run.output>/<run.name>/``, resuming finished chunks.

    Finished work is never discarded: every chunk whose checksum holds is kept, whatever
    chunk size wrote it; rows of a finished ``candidates.parquet`` are copied, not computed;
    a folder of the same configuration with a smaller ``sampler.n`` (a sampler whose first
    rows do not depend on n) is extended; a folder whose metadata is damaged is rebuilt
    around its valid chunks (:func:`~codesign_jax.sweep.store.prepare_folder`).

    Args:
        config: the sweep configuration.
        overwrite: start afresh: clear the results folder (even one of a different configuration).
        max_candidates: evaluate only candidates ``0 .. max_candidates - 1``.
        chunk_size: candidates per new chunk (default ``run.chunk_size``).
        devices: devices to shard over (default: ``jax.local_devices()``).
        evaluator: use this evaluator instead of the registered one of ``task.kind``.
        process_index, process_count: this process's share of the chunks
            (default: ``jax.process_index()`` / ``jax.process_count()``).
        progress: show stage lines, notes and a progress bar (stderr) with rate and ETA.

    Returns:
        A :class:`SweepSummary`; ``merged`` is True once ``candidates.parquet`` is written.

    Raises:
        ResultsError: the folder holds another configuration's results (and not ``overwrite``).
        ConfigError: no evaluator for the task kind.
    """
    import jax

    t_start = time.perf_counter()
    _check_counts(max_candidates=max_candidates, chunk_size=chunk_size)
    n = config.sampler.n if max_candidates is None else min(config.sampler.n, int(max_candidates))
    config = config.replace_run(chunk_size=int(chunk_size or config.run.chunk_size))
    pi = jax.process_index() if process_index is None else process_index
    pc = jax.process_count() if process_count is None else process_count
    sw = _Sweep(config, n, progress, pi, pc, t_start)
    out = sw.out

    # One distributed job: the others read the folder only once process 0 has prepared it.
    distributed, prepared = pc > 1 and process_count is None, f"codesign sweep {config.run.name} prepared"
    if distributed:
        from .distributed import barrier
    if distributed and pi != 0:
        barrier(prepared, timeout_s=3600.0)
    folder = prepare_folder(out, config, overwrite)
    for msg in folder.notes:
        sw.note(msg)
    prior, n_prior, plan = _plan(sw, folder)
    n = sw.n
    mine = [plan[k] for k in process_chunk_range(len(plan), pi, pc)]
    meta_now = read_metadata(out) if prior is not None else {}
    if _complete_already(sw, prior, n_prior, meta_now):
        return sw.summary(len(plan), 0, len(mine), True, 0.0, 0.0, 0.0, prior.column_names, meta_now.get("noise"))
    # The evaluator is built only when there is work: building it may take a minute (posture problems).
    evaluator = _build_evaluator(sw, evaluator)
    devices = _usable_devices(evaluator, list(devices or jax.local_devices()))
    base_meta = _base_metadata(sw, evaluator, len(plan))
    if pi == 0 or not (out / METADATA).exists():
        write_metadata(out, {**base_meta, "status": "running"})
    if distributed and pi == 0:
        barrier(prepared, timeout_s=3600.0)

    def valid(p: Planned) -> bool:
        return chunk_is_valid(out, p, folder.hashes, config.rows_hash())

    todo = _write_from_table(sw, [p for p in mine if p.source != "kept" and not valid(p)], prior)
    compile_s = evaluate_s = 0.0
    columns: tuple[str, ...] = ()
    batch_used = None
    if todo:
        sampler = Sampler(config.design, config.sampler)
        compile_s, evaluate_s, columns, batch_used = _evaluate(
            out, config, n, evaluator, devices, sampler, mine, todo, progress, sw.say
        )
    if distributed:  # wait for the others' chunks
        barrier(f"codesign sweep {config.run.name} done")
    merged = all(valid(p) for p in plan) and (pi == 0 or process_count is not None)
    computed = sum(p.count for p in todo)
    rate = computed / evaluate_s if evaluate_s > 0 else 0.0
    noise = None
    if merged:
        timings = _timings(sw, compile_s, evaluate_s, computed, len(todo), len(mine) - len(todo), rate)
        columns, noise = _merge_and_finish(sw, evaluator, plan, base_meta, devices, batch_used, timings)
    return sw.summary(len(plan), len(todo), len(mine) - len(todo), merged, compile_s, evaluate_s, rate, columns, noise)


def _complete_already(sw: _Sweep, prior, n_prior: int, meta_now: dict) -> bool:
    """Whether the finished merged table ``prior`` (``n_prior`` rows; None: none) already holds everything
    asked for, with a noise floor that answers the configuration: nothing to compute or rewrite."""
    stale = prior is not None and _noise_is_stale(sw.config, meta_now)
    if stale:
        sw.note(f"{sw.out}: the noise floor is measured again ({stale}); the rows are kept")
    n = sw.n
    if (
        prior is not None
        and not stale
        and n_prior == n
        and (meta_now.get("status"), meta_now.get("n_candidates")) == ("complete", n)
    ):
        sw.note(f"{sw.out / CANDIDATES} is complete ({n} candidates): nothing to compute")
        return True
    return False


def _timings(sw: _Sweep, compile_s: float, evaluate_s: float, computed: int, chunks: int, reused: int, rate: float):
    """The timings section of a finished folder's metadata (seconds; the total up to now)."""
    return {
        "compile_s": compile_s,
        "evaluate_s": evaluate_s,
        "total_s": time.perf_counter() - sw.t_start,
        "computed_candidates": computed,
        "computed_chunks": chunks,
        "reused_chunks": reused,
        "candidates_per_s": rate,
    }


def _merge_and_finish(sw: _Sweep, evaluator: Evaluator, plan, base_meta: dict, devices, batch, timings: dict):
    """Every chunk of the ``plan`` merged into ``candidates.parquet``, its noise floor measured and the
    metadata marked complete: ``(columns, noise)`` (noise None: not measured)."""
    import pyarrow.parquet as pq

    from .noise import measure_noise

    out, config, n = sw.out, sw.config, sw.n
    merge_chunks(out, plan, n)
    columns = tuple(pq.read_schema(out / CANDIDATES).names)
    if evaluator.salted is not None and config.task.noise_seeds >= 2:
        sw.say(
            f"noise floor: candidates 0..{min(config.task.noise_candidates, n) - 1} at "
            f"{config.task.noise_seeds - 1} more seed sets (compiles the evaluation once more)"
        )
    noise = measure_noise(evaluator, config, pq.read_table(out / CANDIDATES))
    meta = _complete_metadata(sw, base_meta, columns, devices, batch, timings)
    # None: not measured (a deterministic evaluator, or task.noise_seeds = 0)
    write_metadata(out, {**meta, "noise": noise})
    return columns, noise


def _noise_is_stale(config: SweepConfig, meta: dict) -> str:
    """Why a finished lifting folder's noise section (sweep.noise) does not answer ``config``'s task.noise_*
    keys ('' where it does): measured with other keys, or not measured (a folder finished before it was)."""
    if config.task.kind != "lifting":
        return ""
    asked = {k: v for k, v in config.to_dict()["task"].items() if k in NOISE_KEYS}
    done = {k: v for k, v in meta.get("config", {}).get("task", {}).items() if k in NOISE_KEYS}
    if asked != done:
        keys = lambda d: ", ".join(f"task.{k} = {d.get(k, v)}" for k, v in NOISE_KEYS.items())  # noqa: E731
        return f"it was measured with {keys(done)}, asked for {keys(asked)}"
    if config.task.noise_seeds >= 2 and "noise" not in meta:
        return "not measured when the folder was finished"
    return ""


def _evaluate(out, config, n, evaluator, devices, sampler, mine: list[Planned], todo: list[Planned], progress, say):
    """Compile once and compute the ``todo`` chunks, each written as soon as it is fetched.

    Returns (compile s, evaluate s, columns, compiled batch).
    """
    t0 = time.perf_counter()
    # The batch of the chunk size (not of this run's shortest chunk): the program of every run before.
    batch = min(config.run.chunk_size, n)
    where = f"{len(devices)} {devices[0].platform} device(s)"
    shapes = f"{config.rows_hash()}:{batch}:{len(devices)}{devices[0].platform}"
    with long_step(
        f"compiling the evaluation of a batch of {batch} on {where}", say, key=f"sweep-compile:{shapes}",
        enabled=progress,
    ):  # fmt: skip
        runner = cached_runner(evaluator, batch, devices)
    runner.bind_folder(out)
    compile_s = time.perf_counter() - t0
    n_todo = sum(p.count for p in todo)
    say(f"compiled in {compile_s:.1f} s; evaluating {n_todo} candidates in {len(todo)} chunk(s)")
    # The time per candidate of the last run of these shapes gives an estimate before the first chunk ends.
    per_candidate = last_time(f"sweep-candidate:{shapes}")
    if per_candidate and progress:
        say(f"estimated total: {format_duration(per_candidate * n_todo)} (at the last run's rate)")
    elif progress and len(todo) > 1:
        say("no earlier run of these shapes: the first chunk gives the estimate of the total")
    from tqdm.auto import tqdm

    total = sum(p.count for p in mine)
    bar = tqdm(
        total=total,
        initial=total - n_todo,
        unit="cand",
        desc=f"sweep {config.run.name}",
        disable=not progress,
        smoothing=0.1,
    )
    throttle = float(os.environ.get("CODESIGN_SWEEP_THROTTLE_S", "0") or 0)
    # Warm-up: first calls import scipy.stats and pyarrow.parquet; keep that out of the timing.
    sampler.designs(np.arange(1))
    import pyarrow.parquet  # noqa: F401

    t_eval = time.perf_counter()
    pending = None
    finished = 0
    columns: tuple[str, ...] = ()

    def finish(item) -> None:
        nonlocal columns, finished
        p, ids, designs, handle = item
        table = _table(evaluator, ids, designs, runner.fetch(handle, bar.update))
        columns = tuple(table.column_names)
        write_chunk(out, p.start, table, config)
        finished += 1
        if finished == 1:
            first = time.perf_counter() - t_eval
            record_time(f"sweep-candidate:{shapes}", first / len(ids))
        if finished == 1 and len(todo) > 1 and progress:
            bar.write(
                f"sweep {config.run.name}: first chunk ({len(ids)} candidates) in {first:.1f} s; "
                f"estimated total for the {len(todo)} chunks: {format_duration(first * len(todo))}",
                file=sys.stderr,
            )
        if throttle:
            time.sleep(throttle)

    # The bar's clock moves while a chunk runs (its counter moves once per compiled batch).
    beat = Heartbeat(bar.refresh) if progress else contextlib.nullcontext()
    try:
        with beat:
            for p in todo:
                ids = np.arange(p.start, p.stop)
                designs = sampler.designs(ids)
                # Dispatch chunk k before writing chunk k-1: host work overlaps device work.
                item = (p, ids, designs, runner.submit(designs))
                if pending is not None:
                    finish(pending)
                pending = item
            if pending is not None:
                finish(pending)
    finally:
        bar.close()
    return compile_s, time.perf_counter() - t_eval, columns, runner.batch
