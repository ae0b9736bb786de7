"""The sweep engine: chunked, sharded over local devices, resumable, written as Parquet.

Candidates ``0 .. n-1`` are cut into chunks of ``chunk_size`` (chunk ``k`` holds
candidates ``[k * chunk_size, (k + 1) * chunk_size)``). Each chunk's designs come
from the sampler by index, are sharded along the candidate axis over the local
devices (padded to the compiled batch, padding dropped), evaluated by one
compiled function, and written atomically (temporary file, fsync, ``os.replace``)
as ``chunks/chunk_000123.parquet`` plus a sidecar ``chunk_000123.json`` with its
row range and SHA-256. A chunk counts as done only when the sidecar matches the
file, so a chunk cut short by a kill, a full disk or a corruption is computed
again, never read. At the end the chunks are merged into ``candidates.parquet``.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import os
import shutil
import subprocess
import sys
import time
import warnings
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from ..batching import fixed_batches
from ..config import SweepConfig
from ..precision import precise_jit
from .evaluators import Evaluator, make_evaluator
from .results import CANDIDATES, CHUNKS, FORMAT, METADATA, ResultsError, read_metadata
from .samplers import Sampler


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


def format_duration(seconds: float) -> str:
    """A rough human duration: '40 s', '12 min', '3.5 h'."""
    if seconds < 90:
        return f"{seconds:.0f} s"
    if seconds < 90 * 60:
        return f"{seconds / 60:.0f} min"
    return f"{seconds / 3600:.1f} h"


def process_chunk_range(num_chunks: int, process_index: int, process_count: int) -> range:
    """Contiguous chunk indices of one process out of ``process_count`` (balanced to within one)."""
    if not 0 <= process_index < process_count:
        raise ResultsError(f"process index {process_index} not in [0, {process_count})")
    return range(num_chunks * process_index // process_count, num_chunks * (process_index + 1) // process_count)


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
    finally:
        if tmp.exists():
            tmp.unlink()
    _fsync_dir(path.parent)


def _parquet_bytes(table) -> bytes:
    import pyarrow as pa
    import pyarrow.parquet as pq

    sink = pa.BufferOutputStream()
    pq.write_table(table, sink, compression="zstd")
    return sink.getvalue().to_pybytes()


def _chunk_paths(out: Path, k: int) -> tuple[Path, Path]:
    base = out / CHUNKS / f"chunk_{k:06d}"
    return base.with_suffix(".parquet"), base.with_suffix(".json")


def chunk_is_valid(out: Path, k: int, start: int, count: int, config_hash: str) -> bool:
    """Whether chunk ``k`` exists, covers ``[start, start + count)`` of this config and matches its checksum."""
    data_path, side_path = _chunk_paths(out, k)
    try:
        side = json.loads(side_path.read_text())
        if (side.get("start"), side.get("count"), side.get("config_hash")) != (start, count, config_hash):
            return False
        return hashlib.sha256(data_path.read_bytes()).hexdigest() == side.get("sha256")
    except (OSError, ValueError, AttributeError):
        return False


def _write_chunk(out: Path, k: int, start: int, table, config_hash: str) -> None:
    data_path, side_path = _chunk_paths(out, k)
    data = _parquet_bytes(table)
    atomic_write_bytes(data_path, data)
    side = {
        "chunk": k,
        "start": start,
        "count": table.num_rows,
        "sha256": hashlib.sha256(data).hexdigest(),
        "config_hash": config_hash,
    }
    # The sidecar goes last: a kill between the two writes leaves a chunk without one, which is recomputed.
    atomic_write_bytes(side_path, json.dumps(side).encode())


def _chunk_sidecars(out: Path, config_hash: str) -> dict[int, tuple[int, int]]:
    """{chunk index: (start, count)} of the checksum-valid chunks of this config, whatever their size."""
    found = {}
    for side_path in sorted((out / CHUNKS).glob("chunk_*.json")):
        try:
            side = json.loads(side_path.read_text())
            k, start, count = int(side["chunk"]), int(side["start"]), int(side["count"])
        except (OSError, ValueError, KeyError, TypeError):
            continue
        if side.get("config_hash") == config_hash and chunk_is_valid(out, k, start, count, config_hash):
            found[k] = (start, count)
    return found


def _finished_table(out: Path, config_hash: str):
    """The merged table of an earlier run of this config (rows 0..m-1), or None.

    Read whatever ``status`` says: a run that extends it and is stopped leaves it in place.
    """
    import pyarrow.parquet as pq

    try:
        meta = read_metadata(out)
        if meta.get("config_hash") != config_hash or not (out / CANDIDATES).exists():
            return None
        table = pq.read_table(out / CANDIDATES)
    except (ResultsError, OSError, ValueError):
        return None
    ids = table.column("candidate").to_numpy() if "candidate" in table.column_names else None
    if ids is None or not np.array_equal(ids, np.arange(len(ids))):
        return None
    return table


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


def _empty_dir(p: Path) -> bool:
    return p.name == CHUNKS and p.is_dir() and not any(p.iterdir())


def _prepare_folder(out: Path, config: SweepConfig, overwrite: bool) -> None:
    """Create ``out`` or check that it holds this config's sweep; ``overwrite`` clears it first."""
    if out.exists() and not out.is_dir():
        raise ResultsError(f"{out} exists and is not a folder")
    # Files other commands write beside a sweep's results (codesign optimize) do not make it foreign.
    # An empty chunks/ folder is another process of the same start, before its metadata.
    fresh = ("optimize.json", "optimize.csv")
    if out.exists() and any(p.name not in fresh and not _empty_dir(p) for p in out.iterdir()):
        try:
            old = read_metadata(out)
            same = old.get("config_hash") == config.hash()
            why = f"it holds results of a different configuration (hash {old.get('config_hash')}, this one {config.hash()}, from {old.get('source')})"
        except ResultsError as e:
            same, why = False, f"it is not a results folder of a sweep ({e})"
        if not same and not overwrite:
            raise ResultsError(
                f"refusing to write into {out}: {why}; pass --overwrite (overwrite=True) to replace it, or change run.name"
            )
        if overwrite:
            for name in (CHUNKS, "pareto"):
                shutil.rmtree(out / name, ignore_errors=True)
            for name in (CANDIDATES, METADATA):
                (out / name).unlink(missing_ok=True)
    (out / CHUNKS).mkdir(parents=True, exist_ok=True)


def _write_metadata(out: Path, payload: dict[str, Any]) -> None:
    atomic_write_bytes(out / METADATA, (json.dumps(payload, indent=2, default=str) + "\n").encode())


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

    def _compile(self, size: int):
        import jax

        spec = jax.ShapeDtypeStruct((size, len(self.evaluator.design_names)), self.dtype, sharding=self.sharding)
        return precise_jit(self.evaluator.fn).lower(spec).compile()

    def submit(self, designs: np.ndarray) -> list:
        """Start evaluating designs (m, n) asynchronously, in batches; padding repeats the last row."""
        import jax

        return [
            (m, self.compiled(jax.device_put(part.astype(self.dtype), self.sharding)))
            for m, (part,) in fixed_batches((designs,), self.batch)
        ]

    @staticmethod
    def fetch(handles: list) -> dict[str, np.ndarray]:
        import jax

        parts = [{k: np.asarray(v)[:m] for k, v in jax.device_get(dict(out)).items()} for m, out in handles]
        return {k: np.concatenate([p[k] for p in parts]) for k in parts[0]}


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


def _runner(evaluator: Evaluator, batch: int, devices: Sequence[Any]) -> _Runner:
    """A compiled runner, reused across sweeps in one process (tests, notebooks, resumed runs)."""
    key = (id(evaluator.fn), evaluator.dtype, batch, tuple(devices))
    hit = _RUNNERS.get(key)
    if hit is not None and hit[0] is evaluator:
        return hit[1]
    runner = _Runner(evaluator, batch, devices)
    _RUNNERS[key] = (evaluator, runner)  # the evaluator is kept so that id(fn) stays unique
    return runner


def _evaluator(config: SweepConfig) -> Evaluator:
    # Factories are pure functions of the result-relevant config, so the hash is a sound key.
    key = f"{config.task.kind}:{config.hash()}"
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


def _merge(out: Path, num_chunks: int, chunk_size: int, n: int) -> None:
    import pyarrow as pa
    import pyarrow.parquet as pq

    tables = [pq.read_table(_chunk_paths(out, k)[0]) for k in range(num_chunks)]
    table = pa.concat_tables(tables)
    ids = table.column("candidate").to_numpy()
    if not np.array_equal(ids, np.arange(n)):
        raise ResultsError(f"{out}: merged chunks do not hold candidates 0..{n - 1} in order")
    atomic_write_bytes(out / CANDIDATES, _parquet_bytes(table))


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

    Args:
        config: the sweep configuration.
        overwrite: start afresh: clear the results folder (even one of a different configuration).
        max_candidates: evaluate only candidates ``0 .. max_candidates - 1``.
        chunk_size: candidates per chunk (default ``run.chunk_size``).
        devices: devices to shard over (default: ``jax.local_devices()``).
        evaluator: use this evaluator instead of the registered one of ``task.kind``.
        process_index, process_count: this process's share of the chunks
            (default: ``jax.process_index()`` / ``jax.process_count()``).
        progress: show a progress bar (stderr) with rate and ETA.

    Returns:
        A :class:`SweepSummary`; ``merged`` is True once ``candidates.parquet`` is written.

    Raises:
        ResultsError: the folder holds another configuration's results (and not ``overwrite``).
        ConfigError: no evaluator for the task kind.
    """
    import jax

    t_start = time.perf_counter()
    for flag, value in (("max_candidates", max_candidates), ("chunk_size", chunk_size)):
        if value is not None and (isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < 1):
            raise ResultsError(f"{flag.replace('_', '-')} must be a positive integer, got {value!r}")
    n = config.sampler.n if max_candidates is None else min(config.sampler.n, int(max_candidates))
    cs = int(chunk_size or config.run.chunk_size)
    config = config.replace_run(chunk_size=cs)
    chash = config.hash()
    out = config.output_dir
    pi = jax.process_index() if process_index is None else process_index
    pc = jax.process_count() if process_count is None else process_count

    def say(msg: str) -> None:
        if progress:
            print(f"sweep {config.run.name}: {msg}", file=sys.stderr, flush=True)

    # One distributed job: the others read the folder only once process 0 has prepared it.
    distributed, prepared = pc > 1 and process_count is None, f"codesign sweep {config.run.name} prepared"
    if distributed:
        from .distributed import barrier
    if distributed and pi != 0:
        barrier(prepared, timeout_s=3600.0)
    _prepare_folder(out, config, overwrite)
    notes: list[str] = []
    # Finished work is kept: rows of an earlier merged table and of checksum-valid chunks.
    prior = _finished_table(out, chash)
    n_prior = 0 if prior is None else prior.num_rows
    old_chunks = _chunk_sidecars(out, chash)
    n_done = max([n_prior, *(a + c for a, c in old_chunks.values())])
    if n_done > n:
        notes.append(
            f"{out} already holds candidates 0..{n_done - 1}: kept ({n} asked for; a results folder is only "
            "extended, --overwrite replaces it)"
        )
        n = n_done
    # Chunks of another chunk size cannot be reused under this one's names: their rows are kept only where
    # the merged table holds them too; otherwise the run stops before touching anything.
    foreign = {k: b for k, b in old_chunks.items() if b[0] != k * cs or b[1] > cs}
    lost = {k: b for k, b in foreign.items() if b[0] + b[1] > n_prior}
    if lost:
        sizes = sorted({b[1] for b in lost.values()})
        raise ResultsError(
            f"{out} holds {len(lost)} finished chunk(s) of {'/'.join(map(str, sizes))} candidates from an "
            f"unfinished run, not of --chunk-size {cs}: resume with --chunk-size {max(sizes)} (or leave it out "
            "if that is run.chunk_size) to keep them, or pass --overwrite to discard them and start afresh"
        )
    for k in foreign:  # every row of these is in candidates.parquet
        for path in _chunk_paths(out, k):
            path.unlink(missing_ok=True)
    num_chunks = -(-n // cs)
    mine = process_chunk_range(num_chunks, pi, pc)
    meta_now = read_metadata(out) if prior is not None else {}
    if prior is not None and n_prior == n and (meta_now.get("status"), meta_now.get("n_candidates")) == ("complete", n):
        # Everything asked for is in the merged table already: nothing to compute or rewrite.
        notes.append(f"{out / CANDIDATES} is complete ({n} candidates): nothing to compute")
        return SweepSummary(
            out, n, num_chunks, 0, len(mine), True, 0.0, 0.0, time.perf_counter() - t_start, 0.0,
            tuple(prior.column_names), tuple(notes),
        )  # fmt: skip
    # The evaluator is built only when there is work: building it may take a minute (posture problems).
    t0 = time.perf_counter()
    evaluator = evaluator or _evaluator(config)
    build_s = time.perf_counter() - t0
    if build_s > 0.5:
        say(f"built the {config.task.kind} evaluator in {build_s:.1f} s")
    devices = _usable_devices(evaluator, list(devices or jax.local_devices()))
    base_meta = {
        "format": FORMAT,
        "name": config.run.name,
        "source": config.source,
        "config_hash": chash,
        "config": config.to_dict(),
        "design_names": list(evaluator.design_names),
        "metric_names": list(evaluator.metric_names),
        "evaluator": {"kind": config.task.kind, "description": evaluator.description},
        "n_candidates": n,
        "chunk_size": cs,
        "num_chunks": num_chunks,
    }
    batch_used = None
    if pi == 0 or not (out / METADATA).exists():
        _write_metadata(out, {**base_meta, "status": "running"})
    if distributed and pi == 0:
        barrier(prepared, timeout_s=3600.0)

    def bounds(k: int) -> tuple[int, int]:
        return k * cs, min(cs, n - k * cs)

    todo = [k for k in mine if not chunk_is_valid(out, k, *bounds(k), chash)]
    # Chunks that the merged table covers are written from it, not computed again.
    seeded = [k for k in todo if sum(bounds(k)) <= n_prior]
    for k in seeded:
        start, count = bounds(k)
        _write_chunk(out, k, start, prior.slice(start, count), chash)
    todo = [k for k in todo if k not in seeded]
    sampler = Sampler(config.design, config.sampler)
    compile_s = evaluate_s = 0.0
    columns: tuple[str, ...] = ()
    if seeded:
        say(f"{len(seeded)} chunk(s) written from the finished {CANDIDATES}, not computed again")
    if todo:
        t0 = time.perf_counter()
        say(f"compiling the evaluation of a batch of {min(cs, n)} on {len(devices)} {devices[0].platform} device(s)")
        runner = _runner(evaluator, min(cs, n), devices)
        compile_s = time.perf_counter() - t0
        batch_used = runner.batch
        say(
            f"compiled in {compile_s:.1f} s; evaluating {sum(bounds(k)[1] for k in todo)} candidates in {len(todo)} chunk(s)"
        )
        from tqdm.auto import tqdm

        done = sum(bounds(k)[1] for k in mine) - sum(bounds(k)[1] for k in todo)
        bar = tqdm(
            total=sum(bounds(k)[1] for k in mine),
            initial=done,
            unit="cand",
            unit_scale=True,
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

        def finish(item) -> None:
            nonlocal columns, finished
            k, ids, designs, handle = item
            table = _table(evaluator, ids, designs, runner.fetch(handle))
            columns = tuple(table.column_names)
            _write_chunk(out, k, int(ids[0]), table, chash)
            bar.update(len(ids))
            finished += 1
            if finished == 1 and len(todo) > 1 and progress:
                first = time.perf_counter() - t_eval
                bar.write(
                    f"sweep {config.run.name}: first chunk ({len(ids)} candidates) in {first:.1f} s; "
                    f"estimated total for the {len(todo)} chunks: {format_duration(first * len(todo))}",
                    file=sys.stderr,
                )
            if throttle:
                time.sleep(throttle)

        try:
            for k in todo:
                start, count = bounds(k)
                ids = np.arange(start, start + count)
                designs = sampler.designs(ids)
                # Dispatch chunk k before writing chunk k-1: host work overlaps device work.
                item = (k, ids, designs, runner.submit(designs))
                if pending is not None:
                    finish(pending)
                pending = item
            if pending is not None:
                finish(pending)
        finally:
            bar.close()
        evaluate_s = time.perf_counter() - t_eval

    if distributed:  # wait for the others' chunks
        barrier(f"codesign sweep {config.run.name} done")
    complete = all(chunk_is_valid(out, k, *bounds(k), chash) for k in range(num_chunks))
    merged = False
    if complete and (pi == 0 or process_count is not None):
        _merge(out, num_chunks, cs, n)
        merged = True
    computed = sum(bounds(k)[1] for k in todo)
    rate = computed / evaluate_s if evaluate_s > 0 else 0.0
    total_s = time.perf_counter() - t_start
    if merged:
        import pyarrow.parquet as pq

        columns = tuple(pq.read_schema(out / CANDIDATES).names)
        _write_metadata(
            out,
            {
                **base_meta,
                "status": "complete",
                "columns": list(columns),
                "versions": _versions(),
                "git_commit": _git_commit(),
                "devices": [str(d) for d in devices],
                "batch": batch_used,
                "device_kind": getattr(devices[0], "device_kind", devices[0].platform),
                "process_count": pc,
                "timings": {
                    "compile_s": compile_s,
                    "evaluate_s": evaluate_s,
                    "total_s": total_s,
                    "computed_candidates": computed,
                    "computed_chunks": len(todo),
                    "reused_chunks": len(mine) - len(todo),
                    "candidates_per_s": rate,
                },
                "finished": time.strftime("%Y-%m-%dT%H:%M:%S"),
            },
        )
    return SweepSummary(
        out, n, num_chunks, len(todo), len(mine) - len(todo), merged, compile_s, evaluate_s, total_s, rate, columns,
        tuple(notes),
    )  # fmt: skip
