"""Host-side entry points: plan designs with their humans, build the MJX models, simulate batches of rollouts."""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Sequence

import jax
import jax.numpy as jnp
import numpy as np
from mujoco import mjx

from ..model import Model, index_model, stack_models
from ..optim.least_squares import SolverSettings
from . import controller as ctl
from . import sim
from .alone import alone_batch
from .motion import Motion, motions
from .plan import CollabError, HeightRange, Plan, plan_batch
from .postures import PostureGrid, human_postures

__all__ = ["Prepared", "prepare", "simulate", "motions"]


@dataclasses.dataclass(frozen=True)
class Prepared:
    """Designs, their box and humans, planned and ready to simulate.

    ``plans`` carry a leading (R, H) axis (design, human); ``grid`` is the human posture grid's settings.
    """

    scenario: sim.Scenario
    mx: mjx.Model
    idx: sim.Indices
    cfg: sim.SimConfig
    plans: Plan
    heights: HeightRange
    scenes: tuple
    grid: PostureGrid
    timings: dict

    @property
    def num_designs(self) -> int:
        return int(self.scenario.robots.batch_shape[0])

    @property
    def num_humans(self) -> int:
        return int(self.scenario.humans.batch_shape[0])


def _as_list(models) -> list[Model]:
    if isinstance(models, Model):
        if models.batch_shape == ():
            return [models]
        return [index_model(models, i) for i in range(models.batch_shape[0])]
    return list(models)


def prepare(
    robots: Model | Sequence[Model],
    box: Model,
    humans: Sequence[Model],
    heights: HeightRange = HeightRange(),
    cfg: sim.SimConfig = sim.SimConfig(),
    *,
    plan_with_human: bool = True,
    grid: PostureGrid = PostureGrid(),
    motion_top: float | None = None,
    max_payload: float = 0.0,
    restarts: int = 2,
    settings: SolverSettings = SolverSettings(),
    seed: int = 0,
    log=None,
    parallel: bool | None = None,
) -> Prepared:
    """Plan s1, s2 of every design with every human (one batched solve), solve each human's
    least-effort posture grid (one batched solve), build and stack the designs' MJX models.

    Args:
        robots: one design or several of one topology.
        plan_with_human: plan with the coupled robot-human cost (else the robot alone).
        grid: the human posture grid; it spans the range (and ``motion_top`` when above it)
            and carried masses up to the box with ``max_payload``.
        log: ``log(message)`` gets each stage with its time.
        parallel: plan and solve the posture grids in two threads at once (default: off the CPU, where
            the host's compile threads are otherwise idle while the device solves).

    Raises:
        CollabError: no design or human, an unreachable range (see :func:`plan_batch`),
            non-converged human postures.
    """
    robots, humans = _as_list(robots), _as_list(humans)
    if not robots or not humans:
        raise CollabError("prepare needs at least one design and one human model")
    log = log or (lambda message: None)
    key = jax.random.PRNGKey(seed)
    k_plan, k_post = jax.random.split(key)
    R, H = len(robots), len(humans)
    robot_stack, human_stack = stack_models(robots), stack_models(humans)
    timings = {}
    top = heights.high if motion_top is None else max(heights.high, float(motion_top))
    hs = grid.heights(heights.low, top)
    ms = grid.masses(float(np.sum(np.asarray(box.params.mass))) + max_payload)

    def plan():
        t0 = time.perf_counter()
        log(f"planning {R} design(s) x {H} human(s) over {heights.low}-{heights.high} m (one batched solve)")
        out = plan_batch(
            robot_stack, human_stack if plan_with_human else None, box, heights, key=k_plan, restarts=restarts,
            settings=settings,
        )  # fmt: skip
        timings["plan_s"] = time.perf_counter() - t0
        return out

    def postures():
        t0 = time.perf_counter()
        log(f"solving {H} human(s)' {grid.effort}-effort postures on {hs.size} heights x {ms.size} carried masses")
        out = human_postures(human_stack, box, hs, ms, effort=grid.effort, key=k_post)
        timings["postures_s"] = time.perf_counter() - t0
        return out

    if parallel is None:
        parallel = jax.default_backend() != "cpu"
    if parallel:  # the two compiles (and solves) at once: XLA compiles on host threads, the device runs both
        from concurrent.futures import ThreadPoolExecutor

        with ThreadPoolExecutor(2) as pool:
            p_plan, p_post = pool.submit(plan), pool.submit(postures)
            plans, posts = p_plan.result(), p_post.result()
    else:
        plans, posts = plan(), postures()
    if not plan_with_human:  # one plan per design, the same with every human
        plans = jax.tree_util.tree_map(lambda x: jnp.repeat(x, H, axis=0), plans)
    plans = jax.tree_util.tree_map(lambda x: x.reshape((R, H) + x.shape[1:]), plans)
    t0 = time.perf_counter()
    setup = jax.vmap(jax.vmap(lambda r, p: ctl.robot_setup(r, p.s[0], p.s[1], p.sole_p, p.sole_R, cfg.armature), (None, 0)), (0, 0))  # fmt: skip
    setups = setup(robot_stack, plans)
    built = [sim.build_mj(r, box, cfg) for r in robots]
    idx = built[0][1]
    if any(b[1] != idx for b in built):
        raise CollabError("the designs' MuJoCo models differ in structure: designs must share one topology")
    mxs = sim.put_models([b[0] for b in built])
    timings["build_s"] = time.perf_counter() - t0
    dtype = robot_stack.params.mass.dtype
    scenario = sim.Scenario(robot_stack, box, human_stack, posts, setups, jnp.asarray(heights.low, dtype))
    scenes = sim.make_scenes(robots[0], humans[0], box, grid.effort)
    return Prepared(scenario, mxs, idx, cfg, plans, heights, scenes, grid, timings)


def simulate(
    prep: Prepared,
    gains: ctl.Gains,
    motion: Motion,
    human_index=None,
    duration: float = 6.0,
    log=None,
    design_index=None,
    alone: bool = True,
) -> dict:
    """Roll out every (gains[i], motion[i], design_index[i], human_index[i]) for ``duration`` seconds.

    ``log(message)``, if given, gets the compile and the run timed apart (ahead-of-time compile).
    ``alone``: also the human lifting alone along each motion (``l5s1_alone``, no simulation).

    Returns the :func:`~codesign_jax.collab.sim.simulator` dict of (B, ...) arrays plus ``t`` (T,)
    and ``t_l5s1`` (T',) times.
    """
    B = int(np.shape(motion.top)[0])
    gains = ctl.Gains(*(jnp.broadcast_to(jnp.asarray(g, motion.top.dtype), (B,)) for g in gains))
    ctl.check_gains(gains)
    hidx = _indices(human_index, B, prep.num_humans, "human_index")
    didx = _indices(design_index, B, prep.num_designs, "design_index")
    n = sim.n_ticks_for(prep.cfg, duration)
    fn = sim.simulator(prep.cfg, prep.idx, n, prep.scenes)
    args = (prep.scenario, prep.mx, jnp.asarray(didx), jnp.asarray(hidx), gains, motion)
    if log is None:
        out = fn(*args)
    else:
        t0 = time.perf_counter()
        log(f"compiling the simulation of {B} rollout(s) over {duration:.1f} s ({n} control ticks)")
        compiled = fn.lower(*args).compile()
        t1 = time.perf_counter()
        log(f"compiled in {t1 - t0:.1f} s; simulating")
        out = jax.block_until_ready(compiled(*args))
        log(f"simulated in {time.perf_counter() - t1:.1f} s")
    out = dict(out)
    out["t"] = np.arange(n) * prep.cfg.dt
    out["t_l5s1"] = out["t"][:: prep.cfg.l5s1_every]
    if alone:
        out["l5s1_alone"], out["posture_violation_alone"] = alone_l5s1_of(prep, motion, out["t_l5s1"], hidx)
    return out


def alone_l5s1_of(prep: Prepared, motion: Motion, t, human_index):
    """The human alone along each motion: ((B, T) N m, (B,) posture residuals), see
    :func:`~codesign_jax.collab.alone.alone_batch`."""
    sc = prep.scenario
    t = jnp.asarray(t, motion.top.dtype)
    return alone_batch(prep.scenes, sc.humans, sc.postures, sc.box, sc.start, jnp.asarray(human_index), motion, t)


def _indices(index, B: int, n: int, name: str) -> np.ndarray:
    idx = np.zeros(B, np.int32) if index is None else np.asarray(index, np.int32)
    if idx.shape != (B,) or idx.min() < 0 or idx.max() >= n:
        shown = idx.tolist() if idx.size < 20 else f"{idx.size} values in [{idx.min()}, {idx.max()}]"
        raise CollabError(f"{name} must be {B} indices in [0, {n}), got {shown}")
    return idx
