"""Design search for the lifting problem of a sweep configuration: gradient, genetic or hybrid.

Every design a run looks at (the population, the original design, the result, the
paper's design C) is scored by :func:`codesign_jax.problem.score` and ranked by
:func:`codesign_jax.problem.aggregate`'s ``fitness``, the numbers a sweep row of the
same design shows (its ``cost`` column where every posture converges).

* ``genetic``: :func:`~codesign_jax.optim.genetic.genetic_search` over the varying
  parameters within their bounds, the population scored in one call per generation,
  postures warm-started from the original design's solutions;
* ``gradient``: :func:`~codesign_jax.problem.joint.optimize_hardware` (design and
  postures jointly, first human and first load mass), from the original design;
* ``hybrid``: genetic search, then the gradient refinement from its best
  candidate; the better of the two (by fitness) is kept.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import Any

import jax.numpy as jnp
import numpy as np

from .choices import SEARCH_METHODS
from .errors import ConfigError
from .optim.least_squares import SolverSettings
from .precision import precise_jit
from .problem import Problem, Scores, aggregate, score_designs, warm_starts
from .problem.core import WARM_RESTARTS
from .problem.programs import PROGRAMS
from .progress import long_step

#: The search methods (the registry :data:`codesign_jax.choices.SEARCH_METHODS`).
METHODS = tuple(SEARCH_METHODS)


def fitness_program(problem: Problem) -> Callable:
    """Jitted ``Scores -> fitness (B,)`` of :func:`~codesign_jax.problem.aggregate` under the
    problem's aggregation (cached per problem: a problem that differs only in its aggregation is
    another problem, with its own fitness program)."""

    def fitness_of(scores):
        return aggregate(scores, problem.aggregation)["fitness"]

    return PROGRAMS.get(problem, "fitness_of", lambda: precise_jit(fitness_of))


def fitness_function(problem: Problem, starts) -> Callable:
    """``fitness(designs (P, n)) -> (P,)`` from warm starts (H, N, L, n_z), the designs' own
    restarts: the compiled program of :func:`~codesign_jax.problem.score` (so a search compiles
    the posture solve once for the population and the designs it scores), then
    :func:`~codesign_jax.problem.aggregate`'s fitness."""
    from .problem.core import scoring_program

    run = scoring_program(problem, problem.restarts, True)
    fitness_of = fitness_program(problem)
    st = jnp.asarray(starts, problem.dtype)

    def fitness(designs):
        designs = jnp.asarray(designs, problem.dtype)
        B = designs.shape[0]
        return fitness_of(run(designs, jnp.zeros(B, jnp.int32), jnp.broadcast_to(st, (B, *st.shape))))

    return fitness


def _check_search(problem: Problem, method: str, population: int, generations: int) -> None:
    if method not in METHODS:
        raise ConfigError(f"--method: unknown method '{method}' (known: {', '.join(METHODS)})")
    if method != "gradient":
        if population < 2:
            raise ConfigError(f"--population: a genetic search needs at least 2 individuals, got {population}")
        if generations < 0:
            raise ConfigError(f"--generations: must be >= 0, got {generations}")
    if len(problem.vary) == 0:
        raise ConfigError("design.parameters: no varying design parameters, so there is nothing to optimize")
    if method != "genetic" and problem.space.densities:
        raise ConfigError(
            "design.densities: the gradient method optimizes length multipliers only; use --method genetic"
        )


def search_genetic(problem: Problem, starts, population: int, generations: int, progress: bool = True):
    """The genetic search over the varying parameters within their bounds, each generation scored from the
    warm starts (H, N, L, n_z) in one call; returns (the best full design vector (n,), the run's details)."""
    from .optim.genetic import GeneticSettings, genetic_search

    P = population
    fitness = fitness_function(problem, starts)
    base = jnp.asarray(problem.base, problem.dtype)
    vary = jnp.asarray(problem.vary)

    def ga_fitness(pop):
        full = jnp.broadcast_to(base, (P, base.shape[0])).at[:, vary].set(jnp.asarray(pop, problem.dtype))
        return fitness(full)

    gs = GeneticSettings(
        population=P, generations=generations, tournament=min(3, P), elite=min(2, P - 1), seed=problem.seed
    )
    ga = genetic_search(
        ga_fitness, problem.lower, problem.upper, gs, initial=np.ones((1, len(problem.vary))), progress=progress
    )
    details = {
        "best_fitness": ga.best_fitness,
        "history": ga.history.tolist(),
        "evaluations": ga.evaluations,
        "seconds": ga.seconds,
        "evaluations_per_s": ga.evaluations / max(ga.seconds, 1e-9),
    }
    return problem.full(ga.best), details


def refine_gradient(problem: Problem, initial, starts, joint_iterations=(15, 20), log=lambda msg: None):
    """The joint design + postures refinement from ``initial`` (n,), postures seeded from the warm starts;
    returns (the refined design (n,), its own postures (H, N, L, n_z), the run's details)."""
    from .problem.joint import optimize_hardware

    H, N, L = problem.shape
    if N > 1 or L > 1:
        log(
            f"gradient refinement: the joint problem uses human {problem.human_labels[0]} and load mass "
            f"{problem.load_masses[0]:g} kg; the result is scored for all {N} humans x {L} masses"
        )
    label = "gradient refinement: joint design + postures problem (compiles the joint problem)"
    with long_step(label, log, key=f"optimize-gradient:{problem.config.hash()}:{joint_iterations}"):
        hw = optimize_hardware(
            problem,
            initial,
            starts=starts,
            joint_settings=SolverSettings(*joint_iterations, tol=problem.settings.tol),
        )
    details = {
        "joint_converged": hw.joint_converged,
        "joint_violation": hw.joint_violation,
        "seconds": hw.seconds,
        "initial": np.asarray(initial).tolist(),
    }
    return hw.design, hw.scores.z[0], details


def optimize_design(
    problem: Problem,
    method: str = "hybrid",
    *,
    population: int = 32,
    generations: int = 10,
    reference_dir=None,
    joint_iterations: tuple[int, int] = (15, 20),
    progress: bool = True,
    log: Callable[[str], None] = lambda msg: None,
) -> dict[str, Any]:
    """Run a design search and score its result, the original design and (with
    ``reference_dir``) the paper's design C under the same formulation.

    Returns a dict: ``method``, ``scores`` ({label: :class:`Scores` of one row}, labels
    ``original``, ``optimized``, ``genetic_best``, ``gradient``, ``design_C`` as available),
    ``kept`` (which search gave ``optimized``), ``genetic`` / ``gradient`` run details and
    ``seconds`` per stage.

    Raises:
        ConfigError: unknown method, population < 2, negative generations, nothing to search.
    """
    _check_search(problem, method, population, generations)
    seconds: dict[str, float] = {}
    out: dict[str, Any] = {"method": method, "scores": {}}
    batch = population if method != "gradient" else 4

    def fit(s: Scores) -> float:
        return float(aggregate(s, problem.aggregation)["fitness"][0])

    t = time.perf_counter()
    warm = max(WARM_RESTARTS, problem.restarts)
    label = (
        f"solving the original design's postures: {warm} starts per problem, the warm starts of every later solve "
        f"(solver.restarts = {problem.restarts} is the search's); compiles the posture problem"
    )
    with long_step(label, log, key=f"optimize-original:{problem.config.hash()}:{batch}"):
        starts0 = warm_starts(problem)  # (H, N, L, nz): warm starts of every later solve
        scores: dict[str, Scores] = score_designs(problem, {"original": (problem.original, [starts0])}, batch)
    seconds["original"] = time.perf_counter() - t
    candidates = {}
    if method in ("genetic", "hybrid"):
        t = time.perf_counter()
        log(f"genetic search: population {population} x {generations} generations")
        best, out["genetic"] = search_genetic(problem, starts0, population, generations, progress)
        seconds["genetic"] = time.perf_counter() - t
        candidates["genetic_best"] = (best, [starts0])
    if method in ("gradient", "hybrid"):
        t = time.perf_counter()
        init = problem.original if method == "gradient" else candidates["genetic_best"][0]
        design, own, out["gradient"] = refine_gradient(problem, init, starts0, joint_iterations, log)
        seconds["gradient"] = time.perf_counter() - t
        candidates["gradient"] = (design, [starts0, own])
    if reference_dir is not None:
        candidates["design_C"] = (design_c(problem, reference_dir), [starts0])
    t = time.perf_counter()
    with long_step(f"scoring {', '.join(candidates)} under the same formulation", log):
        scores.update(score_designs(problem, candidates, batch))
    seconds["scoring"] = time.perf_counter() - t
    # The better of the searches' results (by fitness) is the optimized design.
    kept = min([k for k in ("genetic_best", "gradient") if k in scores], key=lambda k: fit(scores[k]))
    scores["optimized"] = scores[kept]
    out.update(scores=scores, kept=kept, seconds=seconds)
    return out


def design_c(problem: Problem, reference_dir) -> np.ndarray:
    """The paper's design C as a design vector of ``problem`` (densities 1)."""
    from .paper import design_c_multipliers

    pi = design_c_multipliers(reference_dir)
    if problem.space.densities:
        pi = np.concatenate([pi, np.ones_like(pi)])
    # C's root_link multiplier (0.583) is below the default bound 0.6: score it unbounded.
    return problem.space.validate(pi, check_bounds=False)


__all__ = [
    "METHODS",
    "design_c",
    "fitness_function",
    "fitness_program",
    "optimize_design",
    "refine_gradient",
    "search_genetic",
]
