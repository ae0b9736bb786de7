"""Sweeps over several processes on JAX's own distributed runtime.

Two ways to split a sweep's chunks over processes that share one results folder:

- independent processes (an array job): ``codesign sweep CONFIG --process-index I
  --process-count P``. Each computes its contiguous range of chunks
  (:func:`~codesign_jax.sweep.engine.process_chunk_range`); whichever finds every chunk
  done at its end merges. A process killed midway is resumed by rerunning it alone with
  the same flags: its finished chunks are kept, the rest computed, and it merges.
- one distributed job: ``codesign sweep CONFIG --distributed`` calls
  :func:`initialize` (``jax.distributed.initialize``), so ``jax.process_index()`` and
  ``jax.process_count()`` pick the ranges; the processes meet at a barrier of the
  runtime's key-value store (:func:`barrier`) and process 0 merges.

:func:`initialize` takes its coordinator from the arguments, else from
``CODESIGN_COORDINATOR_ADDRESS`` (``host:port``), ``CODESIGN_NUM_PROCESSES`` and
``CODESIGN_PROCESS_ID``, else leaves it to JAX's cluster detection (SLURM, Open MPI, ...).
"""

from __future__ import annotations

import os
import socket

ENV_ADDRESS, ENV_COUNT, ENV_ID = "CODESIGN_COORDINATOR_ADDRESS", "CODESIGN_NUM_PROCESSES", "CODESIGN_PROCESS_ID"
#: How long a process waits at a barrier for the others (seconds): a sweep's share can take hours.
BARRIER_TIMEOUT_S = float(os.environ.get("CODESIGN_BARRIER_TIMEOUT_S", 24 * 3600))


def initialize(
    coordinator_address: str | None = None,
    num_processes: int | None = None,
    process_id: int | None = None,
    timeout_s: float = 300.0,
) -> tuple[int, int]:
    """Join the distributed runtime; returns ``(process_index, process_count)``.

    Arguments left None come from the ``CODESIGN_*`` variables of the module docstring,
    else from JAX's cluster detection. Call it before anything else uses JAX's devices.
    """
    import jax

    from ..errors import ConfigError

    address = coordinator_address or os.environ.get(ENV_ADDRESS) or None
    count = num_processes if num_processes is not None else _int_env(ENV_COUNT)
    pid = process_id if process_id is not None else _int_env(ENV_ID)
    if address is not None and (count is None or pid is None):
        raise ConfigError(f"a coordinator address needs the process count and id too ({ENV_COUNT}, {ENV_ID})")
    if count is not None and pid is not None and not 0 <= pid < count:
        raise ConfigError(f"process id {pid} not in [0, {count})")
    jax.distributed.initialize(
        coordinator_address=address,
        num_processes=count,
        process_id=pid,
        initialization_timeout=int(timeout_s),
    )
    return jax.process_index(), jax.process_count()


def _int_env(name: str) -> int | None:
    from ..errors import ConfigError

    text = os.environ.get(name)
    if not text:
        return None
    try:
        return int(text)
    except ValueError:
        raise ConfigError(f"{name} must be an integer, got {text!r}") from None


def _client():
    try:
        from jax._src import distributed
    except ImportError:
        return None
    return getattr(distributed.global_state, "client", None)


def barrier(name: str, timeout_s: float | None = None) -> None:
    """Wait until every process reaches the barrier ``name`` (no-op in a single process).

    Uses the runtime's key-value store, so no device program is compiled; without a
    distributed client it falls back to ``multihost_utils.sync_global_devices``.
    """
    import jax

    if jax.process_count() == 1:
        return
    client = _client()
    timeout_ms = int(1000 * (BARRIER_TIMEOUT_S if timeout_s is None else timeout_s))
    if client is not None and hasattr(client, "wait_at_barrier"):
        client.wait_at_barrier(name, min(timeout_ms, 2**31 - 1))
        return
    from jax.experimental import multihost_utils

    multihost_utils.sync_global_devices(name)


def free_port(host: str = "127.0.0.1") -> int:
    """A TCP port free on ``host`` now (for a coordinator on one machine)."""
    with socket.socket() as s:
        s.bind((host, 0))
        return int(s.getsockname()[1])
