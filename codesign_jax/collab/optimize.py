"""Controller-gain search: every design's population x humans x motions in one batched MJX rollout per generation.

Genes (:data:`~codesign_jax.collab.controller.GAIN_NAMES`): the following gain
``k_psi``, the joint stiffness and damping multipliers, the integral gain and
the used part ``[psi_lo, psi_hi]`` of the planned height range (searched inside
the planned one, so no posture problem is solved per candidate; every motion
starts at the range's low end, so the default bounds hold ``psi_lo`` at 0).

Objective (minimized): the mean over humans x motions of the human's peak
|L5-S1| with the robot, under the constraint that every rollout's mean hand
tracking error stays within the paper's 0.0084 m
(:func:`~codesign_jax.collab.metrics.search_fitness`: an infeasible rollout
ranks behind every feasible one). The searches of all designs advance in lock
step: each generation evaluates every design's population in one batched call
(designs x population x humans x motions rollouts), with the project's genetic
operators (:func:`~codesign_jax.optim.genetic.next_generation`) applied to each
design's population.
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Callable

import jax
import jax.numpy as jnp
import numpy as np

from ..optim.genetic import GeneticSettings, check_bounds, next_generation
from ..precision import precise_jit
from . import controller as ctl
from . import sim
from .metrics import PAPER_TRACKING_MEAN, search_fitness
from .motion import Motion, check_motions
from .plan import CollabError
from .run import Prepared


@dataclasses.dataclass(frozen=True)
class GainBounds:
    """Search box of the genes, in GAIN_NAMES order."""

    lower: tuple[float, ...] = (0.5, 0.3, 0.3, 0.0, 0.0, 0.5)
    upper: tuple[float, ...] = (30.0, 3.0, 3.0, 2.0, 0.0, 1.0)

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
    prep: Prepared,
    motion: Motion,
    duration: float,
    tracking_limit: float = PAPER_TRACKING_MEAN,
    human_indices=None,
):
    """``f(pop (R, P, 6)) -> (R, P)``: each design's gain vectors, mean fitness over its humans x motions,
    all R x P x H x M rollouts in one batched call (``human_indices``: the prepared humans searched over,
    default all)."""
    M = int(np.shape(motion.top)[0])
    R = prep.num_designs
    humans = np.arange(prep.num_humans) if human_indices is None else np.asarray(human_indices, np.int32)
    if humans.ndim != 1 or humans.size == 0 or humans.min() < 0 or humans.max() >= prep.num_humans:
        raise CollabError(f"human_indices must index the {prep.num_humans} prepared humans, got {humans.tolist()}")
    H = humans.size
    n = sim.n_ticks_for(prep.cfg, duration)
    fn = sim.simulator(prep.cfg, prep.idx, n, prep.scenes)
    per = H * M  # rollouts per gain vector, human-major
    hidx = np.repeat(humans.astype(np.int32), M)

    def f(pop):
        pop = jnp.asarray(pop, motion.top.dtype)
        P = pop.shape[1]
        g = ctl.Gains.from_vector(jnp.repeat(pop.reshape(R * P, -1), per, axis=0))
        mo = Motion(*(jnp.tile(jnp.asarray(x), R * P * H) for x in motion))
        didx = jnp.asarray(np.repeat(np.arange(R, dtype=np.int32), P * per))
        out = fn(prep.scenario, prep.mx, didx, jnp.asarray(np.tile(hidx, R * P)), g, mo)
        return jnp.mean(search_fitness(out, tracking_limit).reshape(R, P, per), -1)

    return f


@dataclasses.dataclass(frozen=True)
class SearchState:
    """Where a search stands after a generation: what continues it bit for bit in another process.

    ``generation``: generations run (0: the initial population only); ``key``: the search's PRNG key
    (2,) uint32 after it; ``population`` (R, P, 6) and ``fitness`` (R, P) in the search's own order
    (not sorted); ``history`` (R, generation + 1) best fitness per generation; ``evaluations`` per
    design; ``generation_s`` seconds of each generation run so far.
    """

    generation: int
    key: np.ndarray
    population: np.ndarray
    fitness: np.ndarray
    history: np.ndarray
    evaluations: int
    generation_s: tuple

    def to_json(self) -> dict:
        """JSON-ready (floats as Python floats: their repr reads back to the same float64; inf as Infinity)."""
        return {"generation": self.generation, "key": np.asarray(self.key).tolist(),
                "population": np.asarray(self.population).tolist(), "fitness": np.asarray(self.fitness).tolist(),
                "history": np.asarray(self.history).tolist(), "evaluations": self.evaluations,
                "generation_s": list(self.generation_s)}  # fmt: skip

    @classmethod
    def from_json(cls, d: dict) -> SearchState:
        return cls(int(d["generation"]), np.asarray(d["key"], np.uint32), np.asarray(d["population"], float),
                   np.asarray(d["fitness"], float), np.asarray(d["history"], float), int(d["evaluations"]),
                   tuple(d["generation_s"]))  # fmt: skip


@dataclasses.dataclass
class SearchResult:
    """Per design (leading axis R): best gains (R, 6), best fitness (R,), history (R, G + 1), final
    populations (R, P, 6) sorted best first with their fitness (R, P); evaluations per design; seconds;
    ``state``: what continues the search (:class:`SearchState`, ``optimize_gains(resume=...)``)."""

    best: np.ndarray
    best_fitness: np.ndarray
    history: np.ndarray
    population: np.ndarray
    fitness: np.ndarray
    evaluations: int
    seconds: float
    generation_s: list
    state: SearchState | None = None


def optimize_gains(
    prep: Prepared,
    motion: Motion,
    *,
    duration: float = 6.0,
    tracking_limit: float = PAPER_TRACKING_MEAN,
    bounds: GainBounds = GainBounds(),
    settings: GeneticSettings = GeneticSettings(population=8, generations=4),
    initial: np.ndarray | None = None,
    callback: Callable[[int, SearchResult], None] | None = None,
    budget_s: float | None = None,
    human_indices=None,
    resume: SearchState | None = None,
) -> SearchResult:
    """Genetic search of every design's gains in lock step; the default gains are in each first population.

    ``callback(generation, result_so_far)`` runs after each generation (0: the initial population; on
    resume, first with the generation resumed from), e.g. to write the result as it goes. ``budget_s``: stop after the generation that passes this many seconds
    (the result says how many generations ran). ``resume``: a :class:`SearchState` of the same search
    (same prepared designs, motions, settings and bounds) from which it continues; the generations
    after it are the ones an uninterrupted run would make (the fitness is a deterministic function).
    """
    check_motions(motion)
    lo_np, hi_np = check_bounds(*bounds.arrays())
    lo, hi = jnp.asarray(lo_np), jnp.asarray(hi_np)
    f = batched_fitness(prep, motion, duration, tracking_limit, human_indices)
    R, P = prep.num_designs, settings.population
    init = np.asarray(ctl.Gains.default().vector(), float)[None] if initial is None else np.atleast_2d(initial)
    t0 = time.perf_counter()
    step = precise_jit(jax.vmap(lambda kk, p, fi: next_generation(kk, p, fi, lo, hi, settings)))
    sanitize = lambda x: jnp.where(jnp.isfinite(x), x, jnp.inf)  # noqa: E731
    if resume is None:
        key = jax.random.PRNGKey(settings.seed)
        key, k0 = jax.random.split(key)
        pop = lo + jax.random.uniform(k0, (R, P, lo.shape[0]), dtype=lo.dtype) * (hi - lo)
        k = min(len(init), P)
        pop = pop.at[:, :k].set(jnp.clip(jnp.asarray(init[:k], lo.dtype), lo, hi))
        fit = sanitize(jax.block_until_ready(f(pop)))
        gen_s = [time.perf_counter() - t0]
        history = [np.asarray(jnp.min(fit, 1))]
        evaluations, done = P, 0
    else:
        _check_resume(resume, R, P, lo.shape[0], settings)
        key = jnp.asarray(resume.key, jnp.uint32)
        pop, fit = jnp.asarray(resume.population, lo.dtype), jnp.asarray(resume.fitness, lo.dtype)
        gen_s, history = list(resume.generation_s), list(np.asarray(resume.history).T)
        evaluations, done = resume.evaluations, resume.generation

    def result() -> SearchResult:
        order = jnp.argsort(fit, axis=1)
        sp = np.asarray(jnp.take_along_axis(pop, order[..., None], 1))
        sf = np.asarray(jnp.take_along_axis(fit, order, 1))
        hist = np.stack(history, 1)
        state = SearchState(len(history) - 1, np.asarray(key), np.asarray(pop), np.asarray(fit), hist, evaluations, tuple(gen_s))  # fmt: skip
        return SearchResult(sp[:, 0], sf[:, 0], hist, sp, sf, evaluations, time.perf_counter() - t0, list(gen_s), state)  # fmt: skip

    if callback is not None:  # generation 0, or the generation resumed from (its record written again)
        callback(done, result())
    for gen in range(done, settings.generations):
        if budget_s is not None and time.perf_counter() - t0 > budget_s:
            break
        t1 = time.perf_counter()
        key, kg = jax.random.split(key)
        children = step(jax.random.split(kg, R), pop, fit)
        child_fit = sanitize(jax.block_until_ready(f(children)))
        # elitism: the elite keep their known fitness (the whole population is evaluated: one shape)
        elite_fit = jnp.sort(fit, axis=1)[:, : settings.elite]
        pop, fit = children, jnp.concatenate([elite_fit, child_fit[:, settings.elite :]], 1)
        evaluations += P - settings.elite
        history.append(np.asarray(jnp.min(fit, 1)))
        gen_s.append(time.perf_counter() - t1)
        if callback is not None:
            callback(gen + 1, result())
    return result()


def _check_resume(state: SearchState, R: int, P: int, n_genes: int, settings: GeneticSettings) -> None:
    """Refuse a state of another search (other designs, population or genes) or one past its generations."""
    if np.shape(state.population) != (R, P, n_genes) or np.shape(state.fitness) != (R, P):
        raise CollabError(
            f"cannot resume: the saved search has populations of shape {np.shape(state.population)}, this one "
            f"({R}, {P}, {n_genes}) (designs, population, genes)"
        )
    if np.shape(state.history) != (R, state.generation + 1) or not 0 <= state.generation <= settings.generations:
        raise CollabError(
            f"cannot resume: the saved search ran {state.generation} generations with a history of shape "
            f"{np.shape(state.history)}; this one has {settings.generations}"
        )
