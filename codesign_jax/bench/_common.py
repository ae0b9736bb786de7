"""Shared timing and reporting helpers of the benchmarks."""

from __future__ import annotations

import contextlib
import json
import os
import platform
import statistics
import time
from collections.abc import Callable
from pathlib import Path

import jax
import numpy as np

from ..devices import device_name as device_name
from ..devices import device_tag as device_tag


def load_average() -> float | None:
    """The machine's 1-minute load average (None where the OS has none).

    Other processes slow both sides of a comparison, unequally when one side uses
    every core and the other one thread: benchmarks record it before and after.
    """
    return os.getloadavg()[0] if hasattr(os, "getloadavg") else None


def reference_dir(args=None) -> Path:
    """The reference folder in the search order of every command (:mod:`codesign_jax.reference`):
    ``--reference-dir``, ``$CODESIGN_REFERENCE_DIR``, then the default places; the first default
    place when none is found (the benchmarks that need the files then say which is missing)."""
    from ..reference import default_dirs, find_reference_dir

    found = find_reference_dir(getattr(args, "reference_dir", None))
    return found if found is not None else default_dirs()[0]


def env_sizes(default):
    """Batch sizes from ``$CODESIGN_BENCH_SIZES`` (comma-separated, e.g. "1024"), else ``default``.

    For a shorter run on a time budget; the benchmark's list stays the default.
    """
    text = os.environ.get("CODESIGN_BENCH_SIZES")
    return type(default)(int(v) for v in text.split(",")) if text else default


@contextlib.contextmanager
def precision(dtype: str):
    """Trace, compile and run under float64 (x64 on) or float32 (x64 off); restores the setting.

    The caller chooses the precision of a benchmark part; nothing here changes it for good.
    """
    old = bool(jax.config.jax_enable_x64)
    jax.config.update("jax_enable_x64", str(dtype) == "float64")
    try:
        yield np.dtype(dtype)
    finally:
        jax.config.update("jax_enable_x64", old)


def block(x):
    return jax.block_until_ready(x)


def time_compile_and_run(
    fn: Callable, *args, repeats: int = 5, min_time: float = 0.2, keep_compiled: bool = False
) -> dict:
    """Compile ``fn`` (already jitted) on ``args``, then time calls; returns seconds.

    Returns ``{"compile_s", "run_s" (median over repeats), "runs"}``; each repeat
    loops until at least ``min_time`` so that tiny batches are timed reliably.
    ``keep_compiled`` adds the compiled program under ``"compiled"`` (for its cost analysis).
    """
    t0 = time.perf_counter()
    compiled = fn.lower(*args).compile()
    compile_s = time.perf_counter() - t0
    block(compiled(*args))  # warm-up
    samples = []
    for _ in range(repeats):
        n, t0 = 0, time.perf_counter()
        while True:
            block(compiled(*args))
            n += 1
            dt = time.perf_counter() - t0
            if dt >= min_time:
                break
        samples.append(dt / n)
    out = {"compile_s": compile_s, "run_s": statistics.median(samples), "runs": len(samples)}
    if keep_compiled:
        out["compiled"] = compiled
    return out


def write_json(out_dir: str | Path, name: str, payload: dict) -> Path:
    """Write ``payload`` with device and versions to ``out_dir/name_<device>.json``."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    payload = {
        "device": device_name(),
        "platform": jax.devices()[0].platform,
        "jax": jax.__version__,
        "python": platform.python_version(),
        "time": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),  # UTC
        **payload,
    }
    path = out / f"{name}_{device_tag()}.json"
    path.write_text(json.dumps(payload, indent=2))
    print(f"wrote {path}")
    return path


def replace_readme_block(readme: Path, block: str, start: str, end: str) -> None:
    """Replace the block between the ``start``/``end`` markers in ``readme`` (append it, or create
    the file, if absent); every other benchmark's block stays as it is."""
    readme = Path(readme)
    text = readme.read_text() if readme.exists() else "# Benchmarks\n\nOne section per `codesign bench <target>`.\n"
    if start in text and end in text:
        head, rest = text.split(start, 1)
        text = head + block + rest.split(end, 1)[1]
    else:
        text = text.rstrip("\n") + "\n\n" + block + "\n"
    readme.write_text(text)


def lifting_config(ref, quick: bool, **solver):
    """sweeps/random_large.toml, with generated humans where the reference subjects are absent."""
    import dataclasses

    from ..config import load_config

    path = Path(__file__).resolve().parents[2] / "sweeps" / "random_large.toml"
    cfg = load_config(path)
    humans = cfg.humans
    have_ref = all((Path(ref) / "human" / f"humanSubject{s:02d}_48dof.urdf").is_file() for s in humans.subjects)
    if not have_ref:  # generated humans of the same (height, mass) pairs: no reference files needed
        humans = dataclasses.replace(humans, subjects=(), generated=tuple(humans.subjects))
    task = cfg.task
    if quick:  # one height, one human: the CPU smoke run
        humans = dataclasses.replace(humans, subjects=humans.subjects[:1], generated=humans.generated[:1])
        task = dataclasses.replace(task, heights=task.heights[:1])
    s = dataclasses.replace(cfg.solver, **solver) if solver else cfg.solver
    return dataclasses.replace(cfg, humans=humans, task=task, solver=s), (
        "reference subjects" if have_ref else "generated humans of the reference (height, mass) pairs"
    )
