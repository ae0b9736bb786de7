"""Batched MJX walking rollouts: designs x gaits in one ``vmap``, time in ``lax.scan``.

Host side (:func:`prepare`): apply each design, compute its standing pose and
gains, compile its MJCF with those damping gains (one spec per structure, each
design's values written into it), stack the MJX model fields on the host and
move them to the device once.
Device side (:func:`simulate`): for every (design, gait) pair, plan the walk,
then scan over control ticks; each tick runs the controller once and
``control_substeps`` physics steps with the joint PD. Per-rollout summaries are
accumulated in the carry (no trajectories are stored unless asked for), and a
rollout whose state turns non-finite is frozen and flagged, leaving the others
untouched.
"""

from __future__ import annotations

import dataclasses
import functools
import time

import jax
import jax.numpy as jnp
import numpy as np
from mujoco import mjx

from ..batching import fixed_batches
from ..model import Model, index_model
from . import batch as batch_lib
from . import gait as gait_lib
from . import mjcf
from .controller import ControllerConfig, DesignReference, control, design_reference, init_state


@dataclasses.dataclass(frozen=True)
class WalkConfig:
    """Everything static about a walking check (hashable).

    Attributes:
        gait: footstep-plan shape; controller: controller settings; sim: MJCF settings.
        fall_fraction: fallen when the base drops below this fraction of its standing height.
        floor_tolerance: fallen when a non-foot shape's lowest point is below this height (m).
    """

    gait: gait_lib.GaitConfig = gait_lib.GaitConfig()
    controller: ControllerConfig = ControllerConfig()
    sim: mjcf.MjcfOptions = mjcf.MjcfOptions()
    fall_fraction: float = 0.6
    floor_tolerance: float = 0.0


@dataclasses.dataclass(frozen=True)
class Batch:
    """Designs ready to simulate: our models, controller references and the stacked MJX model."""

    model: Model
    ref: DesignReference
    mx: mjx.Model
    layout: mjcf.Layout
    mj_models: tuple


@functools.lru_cache(maxsize=8)
def _reference_fn(cfg: ControllerConfig, armature: float):
    return jax.jit(jax.vmap(lambda m: design_reference(m, cfg, armature)))


def prepare(
    models: Model, cfg: WalkConfig = WalkConfig(), workers: int | None = None, timings: dict | None = None
) -> Batch:
    """Host-side build of a batch of designs (``models`` has one leading batch axis).

    Args:
        models: batched designs, batch shape (N,).
        cfg: walking settings.
        workers: processes compiling the MuJoCo models (None: ``os.cpu_count()``; see
            :func:`~codesign_jax.walking.mjcf.compile_models`).
        timings: if given, filled with the seconds of each stage: ``reference_s`` (standing pose
            and gains, jit compile included), ``build_s`` (MuJoCo models), ``transfer_s``
            (stacked MJX model on the device).
    """
    t0 = time.perf_counter()
    refs = jax.block_until_ready(_reference_fn(cfg.controller, cfg.sim.armature)(models))
    t1 = time.perf_counter()
    mj_models = mjcf.compile_models(models, cfg.sim, damping=np.asarray(refs.kd), workers=workers)
    t2 = time.perf_counter()
    mx = jax.block_until_ready(batch_lib.stack_compiled(mj_models))
    t3 = time.perf_counter()
    if timings is not None:
        timings.update(reference_s=t1 - t0, build_s=t2 - t1, transfer_s=t3 - t2)
    lay = mjcf.layout(index_model(models, 0), mj_models[0], sole_frames=cfg.controller.sole_frames)
    return Batch(model=models, ref=refs, mx=mx, layout=lay, mj_models=mj_models)


def _lowest_points(mx: mjx.Model, d: mjx.Data, geoms: np.ndarray) -> jax.Array:
    """Lowest world z of each listed geom (boxes, cylinders, spheres), exact for these shapes."""
    types = np.asarray(mx.geom_type)[geoms]
    z = d.geom_xpos[geoms, 2]
    R = d.geom_xmat[geoms]
    size = mx.geom_size[geoms]
    box = z - jnp.sum(jnp.abs(R[:, 2, :]) * size, -1)
    az = jnp.clip(jnp.abs(R[:, 2, 2]), 0.0, 1.0)
    cyl = z - az * size[:, 1] - size[:, 0] * jnp.sqrt(jnp.clip(1.0 - az**2, 0.0, 1.0))
    sph = z - size[:, 0]
    return jnp.where(
        jnp.asarray(types == int(mjx.GeomType.BOX)),
        box,
        jnp.where(jnp.asarray(types == int(mjx.GeomType.CYLINDER)), cyl, sph),
    )


def _rollout(
    model: Model,
    ref: DesignReference,
    mx: mjx.Model,
    L,
    T,
    *,
    cfg: WalkConfig,
    lay: mjcf.Layout,
    n_ticks: int,
    record: bool,
):
    cc = cfg.controller
    dt_phys = cfg.sim.timestep
    dt = dt_phys * cc.control_substeps
    qj, vj, aj = (np.asarray(x) for x in (lay.qpos_joint, lay.qvel_joint, lay.actuator_joint))
    soles, body_geoms = np.asarray(lay.sole_bodies), np.asarray(lay.body_geoms)
    plan = gait_lib.make_plan(cfg.gait, L, T, ref.foot_y, ref.com_height, ref.leg_length)
    d = mjx.make_data(mx)
    d = d.replace(qpos=d.qpos.at[:7].set(ref.q0[:7]).at[qj].set(ref.q0[7:]))
    state = init_state(model, ref)
    # mjx.step computes positions before integrating, so d.subtree_com lags by one physics
    # step; the start value comes from our kinematics (no separate mjx.forward to compile)
    com_start = state.com_prev
    dtype = d.qpos.dtype
    zero = jnp.zeros((), dtype)
    acc0 = dict(fell=jnp.zeros((), bool), bad=jnp.zeros((), bool), t_fall=jnp.asarray(jnp.inf, dtype), com_sq=zero, n=zero,
                tau_sum=zero, tau_max=zero, energy=zero, foot_err=zero, min_base=jnp.asarray(jnp.inf, dtype),
                com_alive=com_start)  # fmt: skip

    def physics(carry, _, s_des, sd_des, tau_ff):
        d, energy, tau_peak = carry
        s = d.qpos[qj]
        tau = tau_ff + ref.kp * (s_des - s) + ref.kd * sd_des
        d = mjx.step(mx, d.replace(ctrl=jnp.zeros(mx.nu, dtype).at[aj].set(tau)))
        tau_joint = tau - ref.kd * d.qvel[vj]  # motor torque including the D term MuJoCo applies as damping
        energy = energy + dt_phys * jnp.sum(jnp.abs(tau_joint * d.qvel[vj]))
        return (d, energy, jnp.maximum(tau_peak, jnp.linalg.norm(tau_joint))), jnp.linalg.norm(tau_joint)

    def tick(carry, k):
        d, state, acc = carry
        t = k * dt
        com = jnp.where(k > 0, d.subtree_com[lay.root_body], com_start)
        new_state, s_des, sd_des, tau_ff, info = control(model, cc, ref, plan, state, com, t, dt)
        (d_new, energy, tau_peak), tau_norms = jax.lax.scan(
            lambda c, x: physics(c, x, s_des, sd_des, tau_ff), (d, zero, zero), None, length=cc.control_substeps
        )
        finite = jnp.isfinite(d_new.qpos).all() & jnp.isfinite(d_new.qvel).all() & jnp.isfinite(energy)
        # freeze a rollout whose state went non-finite so NaNs never reach its summaries
        d = jax.tree_util.tree_map(lambda a, b: jnp.where(finite, a, b), d_new, d)
        state = jax.tree_util.tree_map(lambda a, b: jnp.where(finite, a, b), new_state, state)
        bad = acc["bad"] | ~finite
        base_z = d.qpos[2]
        low = jnp.min(_lowest_points(mx, d, body_geoms)) if body_geoms.size else jnp.asarray(jnp.inf, dtype)
        down = (base_z < cfg.fall_fraction * ref.base_height) | (low < cfg.floor_tolerance)
        fell = acc["fell"] | down | bad
        alive = ~fell
        com = d.subtree_com[lay.root_body]
        feet_meas = d.xpos[soles]
        stance = 1.0 - info["swing"]
        foot_err = jnp.max(stance * jnp.linalg.norm(feet_meas[:, :2] - info["feet"][:, :2], axis=-1))
        w = alive.astype(dtype)
        acc = dict(
            fell=fell, bad=bad, t_fall=jnp.where(acc["fell"] | alive, acc["t_fall"], t),
            com_sq=acc["com_sq"] + w * jnp.sum((com[:2] - info["x_plan"]) ** 2), n=acc["n"] + w,
            tau_sum=acc["tau_sum"] + w * jnp.mean(tau_norms), tau_max=jnp.maximum(acc["tau_max"], w * tau_peak),
            energy=acc["energy"] + w * energy, foot_err=jnp.maximum(acc["foot_err"], w * foot_err),
            min_base=jnp.minimum(acc["min_base"], base_z),
            com_alive=jnp.where(alive, com, acc["com_alive"]),
        )  # fmt: skip
        out = (com, base_z) if record else None
        return (d, state, acc), out

    (d, state, acc), traj = jax.lax.scan(tick, (d, state, acc0), jnp.arange(n_ticks, dtype=dtype))
    # distance up to the fall: after it the body tumbles (or the frozen state is meaningless)
    com_end = acc["com_alive"]
    n = jnp.maximum(acc["n"], 1.0)
    result = dict(
        fell=acc["fell"], nonfinite=acc["bad"], t_fall=acc["t_fall"],
        distance=com_end[0] - com_start[0], planned_distance=plan.distance,
        com_rms=jnp.sqrt(acc["com_sq"] / n), foot_error=acc["foot_err"],
        torque_mean=acc["tau_sum"] / n, torque_peak=acc["tau_max"],
        energy_per_m=acc["energy"] / jnp.maximum(jnp.abs(com_end[0] - com_start[0]), 1e-3),
        min_base_height=acc["min_base"], base_height=ref.base_height,
    )  # fmt: skip
    if record:
        result["com_traj"], result["base_traj"] = traj
    return result


@functools.lru_cache(maxsize=16)
def simulator(cfg: WalkConfig, lay: mjcf.Layout, n_ticks: int, record: bool):
    """The jitted batched rollout ``(model, ref, mx, design_index, L, T) -> results`` of ``n_ticks`` ticks
    (one program per configuration, layout and length, cached)."""
    one = functools.partial(_rollout, cfg=cfg, lay=lay, n_ticks=n_ticks, record=record)

    def run(model, ref, mx, design_index, L, T):
        def take(tree):
            return jax.tree_util.tree_map(lambda x: x[design_index], tree)

        return jax.vmap(one)(take(model), take(ref), take(mx), L, T)

    return jax.jit(run)


def _simulate_logged(fn, batch: Batch, dtype, idx, L, T, chunk, duration: float, log) -> dict:
    """:func:`simulate` with its compile and run timed apart and a progress bar over the rollouts."""
    from tqdm.auto import tqdm

    size = len(idx) if chunk is None else min(chunk, len(idx))
    lead = (batch.model, batch.ref, batch.mx)

    def args(i, length, period):
        return (*lead, jnp.asarray(i), jnp.asarray(length, dtype), jnp.asarray(period, dtype))

    t0 = time.perf_counter()
    log(f"compiling the rollout of {size} walks over {duration:.1f} s of simulated time")
    compiled = fn.lower(*args(idx[:size], L[:size], T[:size])).compile()
    log(f"compiled in {time.perf_counter() - t0:.1f} s; simulating {len(idx)} rollout(s)")
    t1 = time.perf_counter()
    parts = []
    with tqdm(total=len(idx), unit="rollout", desc="walk", leave=False) as bar:
        for m, p in fixed_batches((idx, L, T), size):
            parts.append(jax.tree_util.tree_map(lambda x, m=m: x[:m], jax.device_get(compiled(*args(*p)))))
            bar.update(m)
    log(f"simulated in {time.perf_counter() - t1:.1f} s")
    return jax.tree_util.tree_map(lambda *xs: np.concatenate(xs), *parts)


def n_ticks_for(cfg: WalkConfig, duration: float) -> int:
    """Control ticks covering ``duration`` seconds."""
    return int(np.ceil(duration / (cfg.sim.timestep * cfg.controller.control_substeps)))


def simulate(
    batch: Batch,
    design_index,
    step_length,
    step_duration,
    cfg: WalkConfig = WalkConfig(),
    duration: float | None = None,
    record: bool = False,
    chunk: int | None = None,
    log=None,
) -> dict:
    """Roll out every (design_index[i], step_length[i], step_duration[i]) triple.

    Args:
        batch: prepared designs.
        design_index: (B,) int design of each rollout.
        step_length, step_duration: (B,) gait of each rollout (m, s).
        duration: simulated time (s); default covers the slowest gait's plan.
        chunk: rollouts per compiled call (None: all at once). The last chunk is
            padded with copies of the last rollout, so one compilation serves
            every chunk; results come back as host arrays.
        log: ``log(message)`` for progress: the compile and the run are then timed apart
            (ahead-of-time compile) and a progress bar on stderr counts the rollouts.

    Returns:
        dict of (B,) arrays (see :mod:`codesign_jax.walking.metrics`).
    """
    T = np.asarray(step_duration, dtype=float)
    idx = np.asarray(design_index, dtype=np.int32)
    L = np.asarray(step_length, dtype=float)
    if not (idx.shape == L.shape == T.shape and idx.ndim == 1):
        raise ValueError(
            f"design_index, step_length and step_duration must be 1-D of one length, got {idx.shape}, {L.shape}, {T.shape}"
        )
    duration = float(cfg.gait.duration(T.max())) if duration is None else duration
    fn = simulator(cfg, batch.layout, n_ticks_for(cfg, duration), record)
    dtype = batch.ref.com_height.dtype

    def call(i, length, period):
        return fn(
            batch.model, batch.ref, batch.mx, jnp.asarray(i), jnp.asarray(length, dtype), jnp.asarray(period, dtype)
        )

    if chunk is not None and chunk < 1:
        raise ValueError(f"chunk must be >= 1, got {chunk}")
    if log is not None:
        return _simulate_logged(fn, batch, dtype, idx, L, T, chunk, duration, log)
    if chunk is None or len(idx) <= chunk:
        return call(idx, L, T)
    parts = [
        jax.tree_util.tree_map(lambda x, m=m: x[:m], jax.device_get(call(*p)))
        for m, p in fixed_batches((idx, L, T), chunk)
    ]
    return jax.tree_util.tree_map(lambda *xs: np.concatenate(xs), *parts)
