"""Host-side entry points: plan a design with its humans, build the MJX model, simulate batches of (gains, motions)."""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence

import jax
import jax.numpy as jnp
import numpy as np
from mujoco import mjx

from ..model import Model, stack_models
from ..optim.least_squares import SolverSettings
from . import controller as ctl
from . import sim
from .plan import CollabError, HeightRange, Plan, human_postures, plan_endpoints


@dataclasses.dataclass(frozen=True)
class Prepared:
    """A design, its box and humans, planned and ready to simulate."""

    scenario: sim.Scenario
    mx: mjx.Model
    idx: sim.Indices
    cfg: sim.SimConfig
    plans: tuple[Plan, ...]
    heights: HeightRange
    scenes: tuple

    @property
    def num_humans(self) -> int:
        return len(self.plans)


def prepare(
    robot: Model,
    box: Model,
    humans: Sequence[Model],
    heights: HeightRange = HeightRange(),
    cfg: sim.SimConfig = sim.SimConfig(),
    *,
    plan_with_human: bool = True,
    posture_heights: Sequence[float] | None = None,
    restarts: int = 2,
    settings: SolverSettings = SolverSettings(),
    seed: int = 0,
) -> Prepared:
    """Plan s1, s2 with each human, solve each human's lifting postures, build the MJX model.

    Args:
        plan_with_human: plan with the coupled robot-human cost (else the robot alone).
        posture_heights: load heights of the human posture grid (default: the range
            extended by 0.15 m each side, 0.1 m apart).

    Raises:
        CollabError: no human, an unreachable range (see :func:`plan_endpoints`),
            non-converged human postures.
    """
    if not humans:
        raise CollabError("prepare needs at least one human model")
    if posture_heights is None:
        posture_heights = np.round(np.arange(heights.low - 0.15, heights.high + 0.1501, 0.1), 6)
    key = jax.random.PRNGKey(seed)
    plans, setups, posts = [], [], []
    for i, human in enumerate(humans):
        k1, k2 = jax.random.split(jax.random.fold_in(key, i))
        plan = plan_endpoints(
            robot, human if plan_with_human else None, box, heights, key=k1, restarts=restarts, settings=settings
        )
        plans.append(plan)
        setups.append(ctl.robot_setup(robot, plan.s[0], plan.s[1], plan.sole_p, plan.sole_R, cfg.armature))
        posts.append(human_postures(human, box, posture_heights, key=k2))
    mj, idx = sim.build_mj(robot, box, cfg)
    stack = lambda xs: jax.tree_util.tree_map(lambda *a: jnp.stack(a), *xs)  # noqa: E731
    scenario = sim.Scenario(robot, box, stack_models(list(humans)), stack(posts), stack(setups))
    scenes = sim.make_scenes(robot, humans[0])
    return Prepared(scenario, sim.put_model(mj), idx, cfg, tuple(plans), heights, scenes)


def motions(top, speed, payload, cycles=1.0, dtype=None) -> sim.Motion:
    """Broadcast motion parameters to one batch (validated; default dtype: JAX's default float)."""
    arrs = np.broadcast_arrays(*(np.asarray(x, float) for x in (top, speed, payload, cycles)))
    m = sim.Motion(*(jnp.asarray(np.atleast_1d(a), dtype) for a in arrs))
    sim.check_motions(m)
    return m


def simulate(
    prep: Prepared, gains: ctl.Gains, motion: sim.Motion, human_index=None, duration: float = 6.0, log=None
) -> dict:
    """Roll out every (gains[i], motion[i], human_index[i]) triple for ``duration`` seconds.

    ``log(message)``, if given, gets the compile and the run timed apart (ahead-of-time compile).

    Returns the :func:`~codesign_jax.collab.sim.simulator` dict of (B, ...) arrays plus ``t`` (T,)
    and ``t_l5s1`` (T',) times.
    """
    B = int(np.shape(motion.top)[0])
    gains = ctl.Gains(*(jnp.broadcast_to(jnp.asarray(g, motion.top.dtype), (B,)) for g in gains))
    ctl.check_gains(gains)
    hidx = np.zeros(B, np.int32) if human_index is None else np.asarray(human_index, np.int32)
    if hidx.shape != (B,) or hidx.min() < 0 or hidx.max() >= prep.num_humans:
        raise CollabError(f"human_index must be {B} indices in [0, {prep.num_humans}), got {hidx.tolist()}")
    n = sim.n_ticks_for(prep.cfg, duration)
    fn = sim.simulator(prep.cfg, prep.idx, n, prep.scenes)
    args = (prep.scenario, prep.mx, jnp.asarray(hidx), gains, motion)
    if log is None:
        out = fn(*args)
    else:
        import time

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
    return out
