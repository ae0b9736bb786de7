"""The evaluator type of the sweep engine and the registry of task kinds -> evaluator factories."""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Mapping
from types import MappingProxyType

import jax
import numpy as np

from ..choices import TASK_KINDS
from ..config import SweepConfig
from ..errors import ConfigError


@dataclasses.dataclass(frozen=True)
class ReferenceCheck:
    """Known answers the sweep re-computes in every compiled batch, to check the device's answers.

    Attributes:
        designs: (r, n) reference designs appended to every batch the runner evaluates.
        check: ``check(outputs) -> problems``: the evaluator's outputs for those rows
            ({name: (r, *extra)}) against the known answers; an empty list when they agree
            within the stated tolerance, else one line per disagreement.
        description: what is compared, for metadata and messages.
    """

    designs: np.ndarray
    check: Callable[[Mapping[str, np.ndarray]], list[str]]
    description: str = ""


@dataclasses.dataclass(frozen=True)
class Evaluator:
    """A batched evaluation of design candidates.

    Attributes:
        design_names: names of the design vector's entries (the columns of its input).
        metric_names: names of the metrics ``fn`` returns.
        fn: jittable ``fn(designs (B, n)) -> {name: (B, *extra)}``; float, int or bool arrays.
            It must be row-wise (row ``b`` of each output depends only on row ``b`` of
            the input), so chunks, padding and sharding cannot change a row.
        labels: per metric with extra axes, one tuple of labels per extra axis
            (e.g. ``(("h0.8", "h1.0"), ("s04",))``); columns become ``name__h0.8__s04``.
            Missing labels are the axis indices.
        dtype: float dtype of the designs fed to ``fn`` (``"float32"`` or ``"float64"``).
        description: one line for metadata and summaries.
        host_batch: largest compiled batch per CPU device (None: the chunk size). Heavy
            evaluators set it: on the CPU their throughput is flat beyond a few hundred
            rows, while compile time and memory keep growing with the batch.
        device_batch: the same bound per accelerator (None: the chunk size). The runner
            also shrinks a batch that does not fit the device's memory, but only after
            compiling it once: a known bound saves that compile.
        shard_cpu_devices: False keeps the sweep on the first device when the devices are
            CPU devices split by ``--xla_force_host_platform_device_count`` (one CPU device
            already uses every core). Evaluators that call LAPACK through XLA set it:
            sharded over forced CPU devices such programs hung in their first run
            (jax 0.10.2; docs/sweeps.md).
        salted: for evaluators whose rows depend on random restarts: jittable
            ``salted(designs (B, n), salts (B,) int32) -> {name: (B, *extra)}``, the rows of ``fn``
            from independent restart sets (salt 0: ``fn``'s own rows). The sweep measures its noise
            floor with it (:mod:`codesign_jax.sweep.noise`); None: rows are deterministic.
        reference: known answers checked in every batch (:class:`ReferenceCheck`), or None. A
            batch whose reference rows disagree is refused: its rows are never written.
    """

    design_names: tuple[str, ...]
    metric_names: tuple[str, ...]
    fn: Callable[[jax.Array], Mapping[str, jax.Array]]
    labels: Mapping[str, tuple[tuple[str, ...], ...]] = dataclasses.field(default_factory=dict)
    dtype: str = "float32"
    description: str = ""
    host_batch: int | None = None
    device_batch: int | None = None
    shard_cpu_devices: bool = True
    salted: Callable[[jax.Array, jax.Array], Mapping[str, jax.Array]] | None = None
    reference: ReferenceCheck | None = None

    def columns(self, name: str, extra_shape: tuple[int, ...]) -> list[str]:
        """Flat column names of metric ``name`` with per-candidate shape ``extra_shape``."""
        if not extra_shape:
            return [name]
        labels = self.labels.get(name, ())
        axes = [
            tuple(labels[k]) if k < len(labels) else tuple(str(i) for i in range(s)) for k, s in enumerate(extra_shape)
        ]
        for k, (lab, s) in enumerate(zip(axes, extra_shape)):
            if len(lab) != s:
                raise ConfigError(f"evaluator metric '{name}': axis {k} has {s} entries but {len(lab)} labels")
        out = [name]
        for lab in axes:
            out = [f"{o}__{label}" for o in out for label in lab]
        return out


EvaluatorFactory = Callable[[SweepConfig], Evaluator]
_REGISTRY: dict[str, EvaluatorFactory] = {}


def evaluator_factories() -> Mapping[str, EvaluatorFactory]:
    """The registered task kinds and their evaluator factories (a read-only view)."""
    return MappingProxyType(_REGISTRY)


def register_evaluator(kind: str, factory: EvaluatorFactory, *, replace: bool = False) -> None:
    """Register ``factory(config) -> Evaluator`` for ``[task] kind = kind`` (a new kind joins
    :data:`codesign_jax.choices.TASK_KINDS`, so configurations accept it)."""
    if kind in _REGISTRY and not replace and _REGISTRY[kind] is not factory:
        raise ConfigError(f"an evaluator is already registered for task kind '{kind}' (pass replace=True)")
    _REGISTRY[kind] = factory
    TASK_KINDS.setdefault(kind, "sweep evaluator: registered with codesign_jax.sweep.register_evaluator")
