"""Long steps speak: a line when a step starts, a heartbeat with the time so far while it runs.

A step that takes more than a few seconds (building a problem, compiling, solving, rollouts)
prints one line when it starts and, every ``every`` seconds while it runs, the seconds so far
and an estimate of the time left. The estimate is the same step's time in the last run on
this machine (recorded in the compile cache folder, ``codesign_step_times.json``, keyed by the step and its
shapes), or the caller's own figure; the first run says it has none. Nothing here touches
traced code: the heartbeat is a thread that only prints.
"""

from __future__ import annotations

import contextlib
import json
import os
import threading
import time
from collections.abc import Callable, Iterator
from pathlib import Path

#: Seconds between heartbeat lines of a running step.
HEARTBEAT_S = 10.0


def format_duration(seconds: float) -> str:
    """A rough human duration: '40 s', '12 min', '3.5 h'."""
    if seconds < 90:
        return f"{seconds:.0f} s"
    if seconds < 90 * 60:
        return f"{seconds / 60:.0f} min"
    return f"{seconds / 3600:.1f} h"


#: The record of step times, inside JAX's persistent compile cache folder.
TIMES_FILE = "codesign_step_times.json"


def _times_path() -> Path | None:
    """The record of step times in JAX's persistent compile cache folder; None while the cache is off."""
    try:
        import jax

        folder = jax.config.jax_compilation_cache_dir
    except Exception:  # JAX not importable or without the option: no record
        return None
    return Path(folder) / TIMES_FILE if folder else None


def last_time(key: str | None) -> float | None:
    """Seconds the step ``key`` took the last time it finished on this machine (None: never, or no record)."""
    path = _times_path()
    if key is None or path is None:
        return None
    try:
        value = json.loads(path.read_text()).get(key)
    except (OSError, ValueError, AttributeError):
        return None
    return float(value) if isinstance(value, int | float) else None


def record_time(key: str | None, seconds: float) -> None:
    """Remember the step's time for the next run's estimate (best effort: a read-only cache is skipped)."""
    path = _times_path()
    if key is None or path is None:
        return
    try:
        data = json.loads(path.read_text()) if path.exists() else {}
        if not isinstance(data, dict):
            data = {}
        data[key] = round(float(seconds), 3)
        tmp = path.with_name(f".{path.name}.{os.getpid()}")
        tmp.write_text(json.dumps(data, indent=0, sort_keys=True))
        os.replace(tmp, path)
    except (OSError, ValueError):
        pass


def remaining(elapsed: float, estimate: float | None) -> str:
    """', about 40 s left' from an estimate of the whole step; '' without one; 'longer than last time' past it."""
    if estimate is None:
        return ""
    if elapsed < estimate:
        return f", about {format_duration(estimate - elapsed)} left"
    return f" (longer than the estimate of {format_duration(estimate)})"


@contextlib.contextmanager
def long_step(
    label: str,
    log: Callable[[str], None],
    key: str | None = None,
    estimate: float | None = None,
    every: float = HEARTBEAT_S,
    enabled: bool = True,
    quiet_under: float = 0.0,
) -> Iterator[None]:
    """Announce ``label``, print a heartbeat every ``every`` s while the block runs, and say its time at the end.

    Args:
        label: what the step does ('compiling the posture problem').
        log: prints one line (the command's stage logger).
        key: names the step and its shapes for the time record (None: no record).
        estimate: seconds the step should take (default: the recorded time of ``key``).
        every: seconds between heartbeat lines.
        enabled: False prints nothing (``--no-progress``); the time is still recorded.
        quiet_under: announce the step only once it has run this long (a fast step stays silent).
    """
    before = last_time(key) if estimate is None else estimate
    hint = f" (about {format_duration(before)}, from the last run)" if before and estimate is None else ""
    if estimate is not None:
        hint = f" (about {format_duration(estimate)})"
    if before is None and key is not None:
        hint = " (no earlier run to estimate its time from)"
    if enabled and quiet_under <= 0:
        log(f"{label}{hint}")
    stop = threading.Event()
    t0 = time.perf_counter()

    def beat() -> None:
        if quiet_under > 0:
            if stop.wait(quiet_under):
                return
            log(f"{label}{hint}")
        while not stop.wait(every):
            elapsed = time.perf_counter() - t0
            log(f"  ... {label}: {format_duration(elapsed)} so far{remaining(elapsed, before)}")

    thread = threading.Thread(target=beat, daemon=True) if enabled else None
    if thread is not None:
        thread.start()
    ok = False
    try:
        yield
        ok = True
    finally:
        stop.set()
        if thread is not None:
            thread.join()
        if ok:
            record_time(key, time.perf_counter() - t0)


class Heartbeat:
    """Calls ``tick()`` every ``every`` seconds from a thread until stopped (refreshes a progress bar's clock)."""

    def __init__(self, tick: Callable[[], None], every: float = 1.0) -> None:
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, args=(tick, every), daemon=True)

    def _run(self, tick: Callable[[], None], every: float) -> None:
        while not self._stop.wait(every):
            tick()

    def __enter__(self) -> Heartbeat:
        self._thread.start()
        return self

    def __exit__(self, *exc) -> None:
        self._stop.set()
        self._thread.join()
