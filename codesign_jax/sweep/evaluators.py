"""Evaluators: jittable batched functions designs (B, n) -> {metric: (B, ...)}, and their registry.

A task kind (``[task] kind`` of a configuration) names an evaluator factory
``factory(config) -> Evaluator``. The sweep engine asks :func:`make_evaluator`
for the configured kind, so new tasks plug in with :func:`register_evaluator`
and no change to the engine. The built-in ``screen`` evaluator needs no inner
optimization; the posture-optimizing ``lifting`` / ``ergonomics`` evaluators
register themselves when :mod:`codesign_jax.tasks` is imported.
"""

from __future__ import annotations

import dataclasses
import importlib
from collections.abc import Callable, Mapping
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np

from ..config import DesignConfig, HumansConfig, SweepConfig
from ..errors import ConfigError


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


def register_evaluator(kind: str, factory: EvaluatorFactory, *, replace: bool = False) -> None:
    """Register ``factory(config) -> Evaluator`` for ``[task] kind = kind``."""
    if kind in _REGISTRY and not replace and _REGISTRY[kind] is not factory:
        raise ConfigError(f"an evaluator is already registered for task kind '{kind}' (pass replace=True)")
    _REGISTRY[kind] = factory


def registered_kinds() -> tuple[str, ...]:
    """Task kinds with an evaluator, after importing the task modules that register theirs."""
    _import_tasks()
    return tuple(sorted(_REGISTRY))


def _import_tasks() -> None:
    try:
        importlib.import_module("codesign_jax.tasks")
    except ModuleNotFoundError as e:
        if e.name not in ("codesign_jax.tasks",):
            raise


def make_evaluator(config: SweepConfig) -> Evaluator:
    """The evaluator of ``config.task.kind``.

    Raises:
        ConfigError: no evaluator is registered for the kind.
    """
    kind = config.task.kind
    if kind not in _REGISTRY:
        _import_tasks()
    if kind not in _REGISTRY:
        raise ConfigError(
            f"task.kind: no evaluator is registered for task kind '{kind}' (registered: {', '.join(sorted(_REGISTRY))}); "
            f"it is provided by codesign_jax.tasks once available, or register one with "
            f"codesign_jax.sweep.register_evaluator('{kind}', factory)"
        )
    ev = _REGISTRY[kind](config)
    if tuple(ev.design_names) != tuple(config.design.names):
        raise ConfigError(
            f"evaluator of task kind '{kind}' expects design parameters {ev.design_names}, the configuration has {config.design.names}"
        )
    return ev


# ---- design spaces and humans from a configuration -----------------------------------
def design_space(design: DesignConfig, dtype: str = "float64"):
    """The :class:`~codesign_jax.design.DesignSpace` of a ``[design]`` table, on a model of ``dtype``."""
    from ..design import DesignSpace
    from ..robots.stickbot import PAPER_DESIGN_GROUPS, stickbot

    if design.space != "stickbot":
        raise ConfigError(f"design.space: unknown design space '{design.space}' (known: stickbot)")
    return DesignSpace(stickbot(dtype=np.dtype(dtype)), PAPER_DESIGN_GROUPS, densities=design.densities)


def human_specs(humans: HumansConfig) -> list[tuple[str, dict[str, Any]]]:
    """Labels and parameters of the configured humans, deterministic from the population seed.

    Reference subjects give ``("s04", {"subject": 4})``; ``generated`` subjects give
    ``("gs04", {"height": 1.82, "mass": 72.7})`` (a generated human of the subject's
    height and mass, no reference files needed); a generated population gives
    ``("g00", {"height": m, "mass": kg})`` with height and mass drawn uniformly in their ranges.
    """
    from ..robots.human import REFERENCE_SUBJECTS

    specs: list[tuple[str, dict[str, Any]]] = [(f"s{s:02d}", {"subject": s}) for s in humans.subjects]
    for s in getattr(humans, "generated", ()):
        ref = REFERENCE_SUBJECTS[s]
        specs.append((f"gs{s:02d}", {"height": ref.height_m, "mass": ref.mass_kg}))
    p = humans.population
    if p is not None:
        rng = np.random.default_rng(np.random.SeedSequence([p.seed, 0x48554D]))
        u = rng.random((p.count, 2))
        for i, (a, b) in enumerate(u):
            height = p.height[0] + a * (p.height[1] - p.height[0])
            mass = p.mass[0] + b * (p.mass[1] - p.mass[0])
            specs.append((f"g{i:02d}", {"height": round(float(height), 4), "mass": round(float(mass), 3)}))
    return specs


def build_humans(humans: HumansConfig, reference_dir=None, **kwargs) -> list[tuple[str, Any]]:
    """The configured human models, as ``(label, model)``; keyword arguments go to the builders.

    ``reference_dir`` (the reference root or its ``human/`` folder) is where reference
    subjects are read from; default ``$CODESIGN_REFERENCE_DIR``.
    """
    try:
        from ..robots import human
    except ImportError as e:
        raise ConfigError(
            f"humans: the human model builder (codesign_jax.robots.human) is not available: {e}"
        ) from None
    out = []
    for label, spec in human_specs(humans):
        if "subject" in spec:
            out.append((label, human.reference_human(spec["subject"], reference_dir=reference_dir, **kwargs)))
        else:
            out.append((label, human.generate_human(spec["height"], spec["mass"], **kwargs)))
    return out


# ---- the built-in screen evaluator ---------------------------------------------------
SCREEN_METRICS = ("robot_mass", "robot_height", "z_com0", "arm_reach", "gravity_torque_norm", "gravity_torque_max")


def _safe_sqrt(x: jax.Array) -> jax.Array:
    # sqrt at 0 has an infinite derivative; the where keeps gradients finite.
    pos = x > 0
    return jnp.where(pos, jnp.sqrt(jnp.where(pos, x, 1.0)), 0.0)


def standing_torques(model, kin, soles: tuple[str, str] = ("l_sole", "r_sole")) -> jax.Array:
    """Minimum-norm joint torques (D,) holding the posture of ``kin`` with both soles fixed to the ground.

    Solves ``min ||tau||`` over ``tau, f`` with ``B tau + J^T f = g`` (``J`` the
    stacked 6-D sole Jacobians, ``B = [0; I]``): ``f = f0 + N z`` spans the sole
    wrenches that balance the base rows ``J_u^T f = g_u``, and ``z`` minimizes
    ``||g_a - J_a^T f||`` by least squares.
    """
    from ..dynamics import gravity_from_kinematics
    from ..kinematics import frame_jacobians

    g = gravity_from_kinematics(model, kin)
    J = frame_jacobians(model, kin, list(soles)).reshape(-1, g.shape[0])  # (12, nv)
    Ju_T, Ja_T = J[:, :6].T, J[:, 6:].T
    g_u, g_a = g[:6], g[6:]
    U, S, Vt = jnp.linalg.svd(Ju_T, full_matrices=True)  # Ju_T (6, 12) has full row rank 6
    f0 = Vt[:6].T @ ((U.T @ g_u) / S)
    N = Vt[6:].T
    r0 = g_a - Ja_T @ f0
    A = Ja_T @ N
    z = jnp.linalg.lstsq(A, r0)[0]
    return r0 - A @ z


def _highest_and_sole(model, kin, sole: str):
    """Highest point of all visual shapes and the sole height, world z (m)."""
    from ..spatial import matmul3, matvec3

    topo, prm = model.topology, model.params
    idx = np.asarray([i for i, s in enumerate(topo.visual_shapes) if s != "none"])
    kinds = np.asarray(topo.visual_shapes)[idx]
    Rv = matmul3(kin.R[idx], prm.visual_rot[idx])
    centre = kin.p[idx] + matvec3(kin.R[idx], prm.visual_pos[idx])
    size = prm.visual_size[idx]
    box = jnp.sum(jnp.abs(Rv[:, 2, :]) * size / 2.0, axis=-1)
    az = Rv[:, 2, 2]  # z component of the cylinder axis (visual z)
    cyl = jnp.abs(az) * size[:, 1] / 2.0 + size[:, 0] * _safe_sqrt(1.0 - az**2)
    extent = jnp.where(jnp.asarray(kinds == "box"), box, jnp.where(jnp.asarray(kinds == "cylinder"), cyl, size[:, 0]))
    return jnp.max(centre[:, 2] + extent), kin.p[topo.link_index(sole), 2]


def screen_factory(config: SweepConfig) -> Evaluator:
    """The ``screen`` evaluator: robot properties at the zero posture, no inner optimization.

    Metrics per candidate: ``robot_mass`` (kg), ``robot_height`` (m, highest point of
    the shapes above the sole plane), ``z_com0`` (m, CoM above the sole plane at zero
    joints), ``arm_reach`` (m, left shoulder-pitch joint to hand frame at zero joints),
    ``gravity_torque_norm`` / ``gravity_torque_max`` (N m, 2-norm / largest magnitude of
    the minimum-norm joint torques standing on both feet at the zero posture).
    """
    from ..kinematics import center_of_mass, forward_kinematics

    space = design_space(config.design, config.run.precision)
    topo = space.model.topology
    shoulder, hand = topo.link_index("l_shoulder_1"), topo.link_index("l_hand_frame")

    def one(pi: jax.Array) -> dict[str, jax.Array]:
        model = space.apply_model(pi)
        kin = forward_kinematics(model, model.neutral())
        top, z_sole = _highest_and_sole(model, kin, "l_sole")
        tau = standing_torques(model, kin)
        return {
            "robot_mass": model.total_mass(),
            "robot_height": top - z_sole,
            "z_com0": center_of_mass(model, kin)[2] - z_sole,
            "arm_reach": jnp.linalg.norm(kin.p[hand] - kin.p[shoulder]),
            "gravity_torque_norm": jnp.linalg.norm(tau),
            "gravity_torque_max": jnp.max(jnp.abs(tau)),
        }

    return Evaluator(
        design_names=space.names,
        metric_names=SCREEN_METRICS,
        fn=jax.vmap(one),
        dtype=config.run.precision,
        description="robot mass, height, z_com0, arm reach and standing gravity torques at the zero posture",
    )


register_evaluator("screen", screen_factory)
