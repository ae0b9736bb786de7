"""Controller-gain search: every candidate gain set x humans x motions in one batched (vmapped) MJX rollout.

Genes (:data:`~codesign_jax.collab.controller.GAIN_NAMES`): the following gain
``k_psi``, the joint stiffness and damping multipliers, the integral gain and
the used part ``[psi_lo, psi_hi]`` of the planned height range (the range is
searched inside the planned one, so no posture problem is solved per
candidate). Fitness: the mean over humans x motions of the weighted objective
(:class:`~codesign_jax.collab.metrics.ObjectiveWeights`), minimized with the
project's :func:`~codesign_jax.optim.genetic_search`. The default bounds keep
``psi_lo <= 0.4 < 0.5 <= psi_hi``; a narrow range stops the robot early, which the
tracking term penalizes.
"""

from __future__ import annotations

import dataclasses

import jax.numpy as jnp
import numpy as np

from ..optim.genetic import GeneticResult, GeneticSettings, genetic_search
from . import controller as ctl
from . import sim
from .metrics import ObjectiveWeights, objective, rollout_metrics
from .plan import CollabError
from .run import Prepared


@dataclasses.dataclass(frozen=True)
class GainBounds:
    """Search box of the genes, in GAIN_NAMES order."""

    lower: tuple[float, ...] = (0.5, 0.3, 0.3, 0.0, 0.0, 0.5)
    upper: tuple[float, ...] = (20.0, 3.0, 3.0, 2.0, 0.4, 1.0)

    def arrays(self) -> tuple[np.ndarray, np.ndarray]:
        lo, hi = np.asarray(self.lower, float), np.asarray(self.upper, float)
        if lo.shape != (len(ctl.GAIN_NAMES),) or hi.shape != lo.shape:
            raise CollabError(f"gain bounds need {len(ctl.GAIN_NAMES)} values ({', '.join(ctl.GAIN_NAMES)})")
        if np.any(lo[:3] <= 0) or lo[3] < 0 or lo[4] < 0 or hi[5] > 1 or np.any(lo > hi) or hi[4] >= lo[5]:
            raise CollabError(
                "gain bounds must keep k_psi, kp_scale, kd_scale > 0, k_i >= 0, 0 <= psi_lo and psi_hi <= 1, "
                f"lower <= upper, and psi_lo's upper bound below psi_hi's lower bound: {lo}, {hi}"
            )
        return lo, hi


def batched_fitness(
    prep: Prepared, motion: sim.Motion, duration: float, weights: ObjectiveWeights, threshold: float = 30.0
):
    """``f(P x 6 gain vectors) -> (P,)`` mean objective over every human x motion (one batched rollout)."""
    M = int(np.shape(motion.top)[0])
    H = prep.num_humans
    n = sim.n_ticks_for(prep.cfg, duration)
    fn = sim.simulator(prep.cfg, prep.idx, n, prep.scenes)
    hidx = np.repeat(np.arange(H, dtype=np.int32), M)  # (H*M,) human-major
    tile = lambda x: jnp.tile(jnp.asarray(x), H)  # noqa: E731

    def f(pop):
        pop = jnp.asarray(pop, motion.top.dtype)
        P = pop.shape[0]
        g = ctl.Gains.from_vector(jnp.repeat(pop, H * M, axis=0))
        mo = sim.Motion(*(jnp.tile(tile(x), P) for x in motion))
        out = fn(prep.scenario, prep.mx, jnp.asarray(np.tile(hidx, P)), g, mo)
        obj = objective(rollout_metrics(out, threshold), weights).reshape(P, H * M)
        return jnp.mean(obj, -1)

    return f


def optimize_gains(
    prep: Prepared,
    motion: sim.Motion,
    *,
    duration: float = 6.0,
    weights: ObjectiveWeights = ObjectiveWeights(),
    bounds: GainBounds = GainBounds(),
    settings: GeneticSettings = GeneticSettings(population=8, generations=4),
    initial: np.ndarray | None = None,
    progress: bool = False,
) -> GeneticResult:
    """Genetic search of the gains; the default gains are placed in the first population."""
    sim.check_motions(motion)
    lo, hi = bounds.arrays()
    f = batched_fitness(prep, motion, duration, weights)
    init = np.asarray(ctl.Gains.default().vector(), float)[None] if initial is None else np.atleast_2d(initial)
    return genetic_search(f, lo, hi, settings, initial=np.clip(init, lo, hi), progress=progress)
