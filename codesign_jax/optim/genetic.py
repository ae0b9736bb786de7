"""Genetic search over a bounded design vector, pure JAX and reproducible from a seed.

One generation: tournament selection, crossover (one-point, as in the earlier
co-design work, or blend), Gaussian mutation of a fraction of the genes,
clipping to the bounds, and elitism (the best individuals survive unchanged,
so the best fitness never gets worse). Fitness is *minimized* and evaluated for
the whole population in one batched call; NaN fitness counts as +inf.
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Callable
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from ..errors import CodesignError


@dataclasses.dataclass(frozen=True)
class GeneticSettings:
    """Settings of :func:`genetic_search`.

    Attributes:
        population: individuals per generation.
        generations: number of generations after the initial one.
        tournament: tournament size for parent selection.
        crossover: ``"one_point"`` or ``"blend"``.
        crossover_rate: probability that a child mixes two parents.
        mutation_rate: probability that a gene mutates.
        mutation_scale: mutation standard deviation as a fraction of the bound range.
        elite: individuals copied unchanged into the next generation.
        seed: random seed.
    """

    population: int = 64
    generations: int = 50
    tournament: int = 3
    crossover: str = "one_point"
    crossover_rate: float = 0.9
    mutation_rate: float = 0.1
    mutation_scale: float = 0.1
    elite: int = 2
    seed: int = 0

    def __post_init__(self) -> None:
        if self.population < 2:
            raise CodesignError(f"genetic search needs a population of at least 2, got {self.population}")
        if self.generations < 0:
            raise CodesignError(f"generations must be >= 0, got {self.generations}")
        if not 1 <= self.tournament <= self.population:
            raise CodesignError(f"tournament size must be in [1, population], got {self.tournament}")
        if self.crossover not in ("one_point", "blend"):
            raise CodesignError(f"unknown crossover '{self.crossover}' (one_point or blend)")
        if not 0 <= self.elite < self.population:
            raise CodesignError(f"elite count must be in [0, population), got {self.elite}")
        for name in ("crossover_rate", "mutation_rate"):
            if not 0.0 <= getattr(self, name) <= 1.0:
                raise CodesignError(f"{name} must be in [0, 1], got {getattr(self, name)}")
        if not self.mutation_scale > 0:
            raise CodesignError("mutation_scale must be positive")


class GeneticResult(NamedTuple):
    """Outcome of a genetic search.

    Attributes:
        best: (n,) best individual found.
        best_fitness: its fitness.
        population: (P, n) final population, sorted best first.
        fitness: (P,) its fitness.
        history: (G + 1,) best fitness after each generation (non-increasing).
        evaluations: number of fitness evaluations.
        seconds: wall time.
    """

    best: np.ndarray
    best_fitness: float
    population: np.ndarray
    fitness: np.ndarray
    history: np.ndarray
    evaluations: int
    seconds: float


def check_bounds(lower, upper) -> tuple[np.ndarray, np.ndarray]:
    """Validate a box: same shape, finite, lower <= upper (named error otherwise)."""
    lo, hi = np.asarray(lower, float), np.asarray(upper, float)
    if lo.shape != hi.shape or lo.ndim != 1 or lo.size == 0:
        raise CodesignError(
            f"bounds must be two 1-D arrays of one non-zero length, got shapes {lo.shape} and {hi.shape}"
        )
    if not (np.all(np.isfinite(lo)) and np.all(np.isfinite(hi))):
        raise CodesignError("genetic search bounds must be finite")
    bad = np.nonzero(lo > hi)[0]
    if bad.size:
        raise CodesignError(
            f"bounds with lower > upper at index {bad.tolist()}: {lo[bad].tolist()} > {hi[bad].tolist()}"
        )
    return lo, hi


def _sanitize(f: jax.Array) -> jax.Array:
    return jnp.where(jnp.isfinite(f), f, jnp.inf)


def next_generation(key, pop, fit, lower, upper, settings: GeneticSettings):
    """One generation's offspring (P, n) from a population and its fitness (pure JAX)."""
    P, n = pop.shape
    k_sel, k_cx, k_pt, k_mix, k_mut, k_noise = jax.random.split(key, 6)
    n_children = P - settings.elite
    contenders = jax.random.randint(k_sel, (2, n_children, settings.tournament), 0, P)
    winners = jnp.take_along_axis(contenders, jnp.argmin(fit[contenders], axis=-1)[..., None], -1)[..., 0]
    a, b = pop[winners[0]], pop[winners[1]]
    if settings.crossover == "one_point":
        point = jax.random.randint(k_pt, (n_children, 1), 1, max(n, 2))
        child = jnp.where(jnp.arange(n)[None] < point, a, b)
    else:
        w = jax.random.uniform(k_mix, (n_children, n), minval=-0.25, maxval=1.25)
        child = a + w * (b - a)
    do_cx = jax.random.uniform(k_cx, (n_children, 1)) < settings.crossover_rate
    child = jnp.where(do_cx, child, a)
    mutate = jax.random.uniform(k_mut, child.shape) < settings.mutation_rate
    noise = jax.random.normal(k_noise, child.shape) * settings.mutation_scale * (upper - lower)
    child = jnp.clip(jnp.where(mutate, child + noise, child), lower, upper)
    order = jnp.argsort(fit)
    return jnp.concatenate([pop[order[: settings.elite]], child], 0)


def genetic_search(
    fitness: Callable[[jax.Array], jax.Array],
    lower,
    upper,
    settings: GeneticSettings = GeneticSettings(),
    initial: np.ndarray | None = None,
    progress: bool = False,
    callback: Callable[[int, np.ndarray, np.ndarray], None] | None = None,
) -> GeneticResult:
    """Minimize ``fitness`` (batched: (P, n) -> (P,)) over the box [lower, upper].

    Args:
        fitness: batched fitness; jit it yourself (it is called once per generation).
        lower, upper: (n,) bounds.
        settings: GA settings (seeded).
        initial: optional (k, n) individuals placed in the first population
            (e.g. the original design); the rest is uniform in the box.
        progress: show a progress bar.
        callback: called as ``callback(generation, population, fitness)``.
    """
    lo_np, hi_np = check_bounds(lower, upper)
    lo, hi = jnp.asarray(lo_np), jnp.asarray(hi_np)
    t0 = time.perf_counter()
    key = jax.random.PRNGKey(settings.seed)
    key, k0 = jax.random.split(key)
    pop = lo + jax.random.uniform(k0, (settings.population, lo.shape[0]), dtype=lo.dtype) * (hi - lo)
    if initial is not None:
        init = np.atleast_2d(np.asarray(initial, float))
        if init.shape[1] != lo.shape[0]:
            raise CodesignError(f"initial individuals have {init.shape[1]} genes, bounds have {lo.shape[0]}")
        k = min(len(init), settings.population)
        pop = pop.at[:k].set(jnp.clip(jnp.asarray(init[:k], lo.dtype), lo, hi))
    step = jax.jit(lambda k, p, f: next_generation(k, p, f, lo, hi, settings))
    fit = _sanitize(jnp.asarray(fitness(pop)))
    history = [float(jnp.min(fit))]
    evaluations = settings.population
    bar = None
    if progress:
        from tqdm.auto import tqdm

        bar = tqdm(total=settings.generations, desc="genetic search", unit="gen")
    for gen in range(settings.generations):
        key, k = jax.random.split(key)
        children = step(k, pop, fit)
        # The whole population is evaluated so that the fitness compiles for one shape only;
        # the elite keep their known fitness.
        child_fit = _sanitize(jnp.asarray(fitness(children)))
        elite_fit = jnp.sort(fit)[: settings.elite]
        pop, fit = children, jnp.concatenate([elite_fit, child_fit[settings.elite :]])
        evaluations += settings.population - settings.elite
        history.append(float(jnp.min(fit)))
        if callback is not None:
            callback(gen, np.asarray(pop), np.asarray(fit))
        if bar is not None:
            bar.update(1)
            bar.set_postfix(best=f"{history[-1]:.6g}")
    if bar is not None:
        bar.close()
    order = jnp.argsort(fit)
    pop, fit = np.asarray(pop[order]), np.asarray(fit[order])
    return GeneticResult(
        best=pop[0],
        best_fitness=float(fit[0]),
        population=pop,
        fitness=fit,
        history=np.asarray(history),
        evaluations=int(evaluations),
        seconds=time.perf_counter() - t0,
    )
