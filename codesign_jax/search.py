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

from .errors import ConfigError
from .optim.least_squares import SolverSettings
from .precision import precise_jit
from .problem import Problem, Scores, aggregate, score_designs, warm_starts
from .problem.core import WARM_RESTARTS
from .progress import long_step

METHODS = ("gradient", "genetic", "hybrid")


def fitness_program(problem: Problem) -> Callable:
    """Jitted ``Scores -> fitness (B,)`` of :func:`~codesign_jax.problem.aggregate` under the
    problem's aggregation (cached on the problem, per aggregation: problems that differ only in
    their aggregation may share their compiled scoring programs, which do not depend on it)."""
    key = ("fitness_of", problem.aggregation)
    if key not in problem._programs:
        how = problem.aggregation
        problem._programs[key] = precise_jit(lambda s: aggregate(s, how)["fitness"])
    return problem._programs[key]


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
    from .optim.genetic import GeneticSettings, genetic_search
    from .problem.joint import optimize_hardware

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
    seconds: dict[str, float] = {}
    out: dict[str, Any] = {"method": method, "scores": {}}
    batch = population if method != "gradient" else 4
    orig = problem.original
    fit = lambda s: float(aggregate(s, problem.aggregation)["fitness"][0])  # noqa: E731

    t = time.perf_counter()
    warm = max(WARM_RESTARTS, problem.restarts)
    label = (
        f"solving the original design's postures: {warm} starts per problem, the warm starts of every later solve "
        f"(solver.restarts = {problem.restarts} is the search's); compiles the posture problem"
    )
    with long_step(label, log, key=f"optimize-original:{problem.config.hash()}:{batch}"):
        starts0 = warm_starts(problem)  # (H, N, L, nz): warm starts of every later solve
        scores: dict[str, Scores] = score_designs(problem, {"original": (orig, [starts0])}, batch)
    seconds["original"] = time.perf_counter() - t
    candidates = {}

    if method in ("genetic", "hybrid"):
        t = time.perf_counter()
        P = population
        fitness = fitness_function(problem, starts0)
        base = jnp.asarray(problem.base, problem.dtype)
        vary = jnp.asarray(problem.vary)

        def ga_fitness(pop):
            full = jnp.broadcast_to(base, (P, base.shape[0])).at[:, vary].set(jnp.asarray(pop, problem.dtype))
            return fitness(full)

        gs = GeneticSettings(
            population=P, generations=generations, tournament=min(3, P), elite=min(2, P - 1), seed=problem.seed
        )
        log(f"genetic search: population {P} x {generations} generations")
        ga = genetic_search(
            ga_fitness, problem.lower, problem.upper, gs, initial=np.ones((1, len(problem.vary))), progress=progress
        )
        seconds["genetic"] = time.perf_counter() - t
        out["genetic"] = {
            "best_fitness": ga.best_fitness,
            "history": ga.history.tolist(),
            "evaluations": ga.evaluations,
            "seconds": ga.seconds,
            "evaluations_per_s": ga.evaluations / max(ga.seconds, 1e-9),
        }
        candidates["genetic_best"] = (problem.full(ga.best), [starts0])

    if method in ("gradient", "hybrid"):
        t = time.perf_counter()
        init = orig if method == "gradient" else candidates["genetic_best"][0]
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
                init,
                starts=starts0,
                joint_settings=SolverSettings(*joint_iterations, tol=problem.settings.tol),
            )
        seconds["gradient"] = time.perf_counter() - t
        out["gradient"] = {
            "joint_converged": hw.joint_converged,
            "joint_violation": hw.joint_violation,
            "seconds": hw.seconds,
            "initial": np.asarray(init).tolist(),
        }
        candidates["gradient"] = (hw.design, [starts0, hw.scores.z[0]])

    if reference_dir is not None:
        candidates["design_C"] = (design_c(problem, reference_dir), [starts0])
    t = time.perf_counter()
    with long_step(f"scoring {', '.join(candidates)} under the same formulation", log):
        scores.update(score_designs(problem, candidates, batch))
    seconds["scoring"] = time.perf_counter() - t
    # The better of the searches' results (by fitness) is the optimized design.
    pool = [k for k in ("genetic_best", "gradient") if k in scores]
    kept = min(pool, key=lambda k: fit(scores[k]))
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


__all__ = ["METHODS", "design_c", "fitness_function", "fitness_program", "optimize_design"]
