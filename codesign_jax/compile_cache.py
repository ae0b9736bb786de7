"""JAX's persistent compilation cache for the command line.

The posture solvers take tens of seconds to compile on a CPU (most of a short
run). With the cache on, a second ``codesign`` run with the same shapes and
settings (a resumed sweep, another optimization of the same problem) loads the
compiled programs from disk instead; only tracing is repeated. The CLI turns it
on by default in ``$CODESIGN_COMPILE_CACHE`` or ``$XDG_CACHE_HOME/codesign_jax/xla``
(``~/.cache/codesign_jax/xla``); ``--compile-cache off`` or
``CODESIGN_COMPILE_CACHE=off`` keeps everything in memory. ``codesign bench``
leaves it off unless asked, so that its compile times are cold ones.
"""

from __future__ import annotations

import os
from pathlib import Path

#: Programs that compile faster than this are not written (they would cost more disk than time).
MIN_COMPILE_SECONDS = 1.0


def default_cache_dir() -> Path:
    """``$XDG_CACHE_HOME/codesign_jax/xla`` (``~/.cache/codesign_jax/xla`` without it)."""
    base = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
    return Path(base) / "codesign_jax" / "xla"


def resolve_cache_dir(choice: str | None) -> Path | None:
    """The cache folder for a ``--compile-cache`` value (None: the environment or the default; "off": None)."""
    choice = os.environ.get("CODESIGN_COMPILE_CACHE") if choice is None else choice
    if choice is None or choice == "":
        return default_cache_dir()
    if choice.lower() in ("off", "none", "0", "false"):
        return None
    return Path(choice).expanduser()


def enable_compile_cache(path: Path) -> Path:
    """Turn on JAX's persistent compilation cache in ``path`` (created if missing)."""
    import jax

    path.mkdir(parents=True, exist_ok=True)
    jax.config.update("jax_compilation_cache_dir", str(path))
    jax.config.update("jax_persistent_cache_min_compile_time_secs", MIN_COMPILE_SECONDS)
    return path


def cache_entries() -> int | None:
    """Number of files in JAX's persistent compile cache folder (None when the cache is off)."""
    import jax

    folder = jax.config.jax_compilation_cache_dir
    if not folder:
        return None
    from .progress import TIMES_FILE

    return sum(1 for p in Path(folder).iterdir() if p.name != TIMES_FILE) if Path(folder).is_dir() else 0
