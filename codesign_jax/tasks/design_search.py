"""Design search for the lifting problem of a sweep configuration: gradient, genetic or hybrid.

A :class:`DesignProblem` is built from the same TOML as a sweep (design space and
bounds, humans, load heights and masses, weights, posture solver settings). One
jitted, batched *scorer* evaluates designs ``(B, n)`` at every (human, load mass,
height): postures are solved by :func:`~codesign_jax.tasks.hardware.design_fitness`
from given warm starts plus random restarts, and aggregated as in the sweep's
``lifting`` evaluator::

    fitness = sum_h  agg_humans( max_masses( cost[n, m, h] + penalty[n, m, h] ) ) + W3 / z_CoM0^2

(``agg_humans`` is ``task.aggregation.humans``: mean or worst; the penalty
``1e6 (1 + violation)`` is added where a posture is infeasible). When every
posture converges the fitness equals the sweep's ``cost`` column.

* ``genetic``: :func:`~codesign_jax.optim.genetic.genetic_search` over the varying
  parameters within their bounds, the population evaluated by the scorer in one
  call per generation, postures warm-started from the original design's solutions;
* ``gradient``: :func:`~codesign_jax.tasks.hardware.optimize_hardware` (design and
  postures jointly, first human and first load mass), from the original design;
* ``hybrid``: genetic search, then the gradient refinement from its best
  candidate; the better of the two (by the scorer's fitness) is kept.

The scorer is one compiled program of batch ``B``; every design scored in a run
(the population, the original design, the result, the paper's design C) goes
through it, so a run compiles the posture problem once (plus, for gradient
refinement, the joint problem).
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Callable
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np

from ..batching import fixed_batches
from ..config import SweepConfig
from ..errors import ConfigError
from ..model import Model, stack_models
from ..optim.least_squares import SolverSettings
from ..robots.box import box_load
from ..statics.batch import with_load_mass
from .hardware import HardwareTask, com_height_zero, design_fitness, hardware_task, standing_height
from .keys import candidate_key
from .lifting import LiftingWeights

METHODS = ("gradient", "genetic", "hybrid")
INFEASIBLE_PENALTY = 1e6


@dataclasses.dataclass(frozen=True, eq=False)
class DesignProblem:
    """The lifting design problem of a configuration (see :func:`design_problem`)."""

    config: SweepConfig
    task: HardwareTask  # its design space carries the configured bounds (fixed parameters: lower = upper)
    humans: Model  # (N,) stacked
    human_labels: tuple[str, ...]
    loads: Model  # (L,) stacked boxes of the configured masses
    vary: np.ndarray  # indices of the varying parameters in the design vector
    base: np.ndarray  # (n,) full design vector: fixed values, varying ones at their default
    lower: np.ndarray  # (d,) bounds of the varying parameters
    upper: np.ndarray
    settings: SolverSettings
    restarts: int
    dtype: Any

    @property
    def space(self):
        return self.task.space

    @property
    def heights(self) -> tuple[float, ...]:
        return self.task.heights

    @property
    def shape(self) -> tuple[int, int, int]:
        """(humans N, load masses L, heights H)."""
        return self.humans.batch_shape[0], self.loads.batch_shape[0], len(self.heights)

    def full(self, varying) -> np.ndarray:
        """Full design vectors (..., n) from values of the varying parameters (..., d)."""
        varying = np.asarray(varying, float)
        out = np.broadcast_to(self.base, varying.shape[:-1] + self.base.shape).copy()
        out[..., self.vary] = varying
        return out

    @property
    def original(self) -> np.ndarray:
        """The original design (every multiplier at 1, fixed parameters at their values)."""
        return self.full(np.ones(len(self.vary)) if len(self.vary) else np.zeros(0))


def design_problem(config: SweepConfig, reference_dir=None) -> DesignProblem:
    """Build the lifting design problem of a sweep configuration.

    Raises:
        ConfigError: the task is not ``lifting``, or bounds exclude the original design.
    """
    from ..sweep.evaluators import build_humans, design_space

    if config.task.kind != "lifting":
        raise ConfigError(
            f"task.kind: design optimization solves the lifting problem (task.kind = 'lifting'), got '{config.task.kind}'"
        )
    d = config.design
    dtype = np.dtype(config.run.precision)
    space = design_space(d, config.run.precision)
    lo, hi = space.lower.copy(), space.upper.copy()
    fixed = dict(d.fixed)
    vary = np.array([d.names.index(p) for p in d.parameters], dtype=np.int64)
    for p, (a, b) in zip(d.parameters, d.bounds):
        lo[d.names.index(p)], hi[d.names.index(p)] = a, b
    for name, v in fixed.items():
        lo[d.names.index(name)] = hi[d.names.index(name)] = v
    ng = space.num_groups
    space = space.with_bounds(lo[:ng], hi[:ng])
    base = np.array([fixed.get(n, 1.0) for n in d.names], dtype=float)
    for p, (a, b) in zip(d.parameters, d.bounds):
        if not a <= 1.0 <= b:
            raise ConfigError(
                f"design.bounds.{p}: [{a}, {b}] excludes the original design (1.0), which the search starts from"
            )
    humans = build_humans(config.humans, reference_dir=reference_dir, dtype=dtype)
    labels = tuple(label for label, _ in humans)
    human = stack_models([m for _, m in humans])
    box = box_load(dtype=dtype)
    loads = stack_models([with_load_mass(box, m) for m in config.task.load_masses])
    w1, w2, w3 = config.task.weights
    first = jax.tree_util.tree_map(lambda x: x[0], human)
    task = hardware_task(space, first, box, config.task.heights, LiftingWeights(robot=w1, human=w2, com=w3))
    s = config.solver
    settings = SolverSettings.from_config(s)
    return DesignProblem(
        config=config,
        task=task,
        humans=human,
        human_labels=labels,
        loads=loads,
        vary=vary,
        base=base,
        lower=np.asarray([b[0] for b in d.bounds]),
        upper=np.asarray([b[1] for b in d.bounds]),
        settings=settings,
        restarts=max(int(s.restarts), 1),
        dtype=dtype,
    )


# ---- aggregation (jnp, also used on host arrays) --------------------------------------
def aggregate(problem: DesignProblem, cost, converged, violation, z_com0) -> dict[str, jax.Array]:
    """Fitness and cost of designs from per-problem arrays (..., N, L, H) and z_com0 (...)."""
    pen = jnp.where(converged, 0.0, INFEASIBLE_PENALTY * (1.0 + violation))
    per = jnp.max(cost + pen, axis=-2)  # worst over load masses: (..., N, H)
    agg = jnp.max if problem.config.task.aggregation_humans == "worst" else jnp.mean
    com = problem.task.posture.weights.com / z_com0**2
    fitness = jnp.sum(agg(per, axis=-2), axis=-1) + com
    feasible = jnp.all(converged, axis=(-3, -2, -1))
    return {"fitness": fitness, "cost": jnp.where(feasible, fitness, jnp.inf), "feasible": feasible}


def make_scorer(problem: DesignProblem) -> Callable:
    """Jitted ``scorer(designs (B, n), starts (B, N, L, H, nz), salts (B,)) -> dict``.

    Every output has the batch axis first; per-problem outputs are (B, N, L, H):
    ``cost``, ``converged``, ``violation``, ``l5s1``, ``robot_torque_norm``,
    ``human_torque_norm``, and ``z`` (B, N, L, H, nz) the solved postures; per design
    ``fitness``, ``total_cost`` (inf if infeasible), ``feasible``, ``z_com0``,
    ``robot_mass``, ``robot_height``. The random restarts of a row depend only on its
    design and salt, so a row never depends on the others.
    """
    task, seed = problem.task, problem.config.run.seed

    def one(pi, starts, salt):
        key = candidate_key(jax.random.PRNGKey(seed), pi)
        key = jax.random.fold_in(key, salt)
        N, L, _ = problem.shape
        keys = jax.random.split(key, N * L).reshape(N, L, -1)

        def per(human, load, k, st):
            _, sol, met = design_fitness(
                task, pi, human, load, k, restarts=problem.restarts, settings=problem.settings, starts=st
            )
            return sol, met

        over_l = jax.vmap(per, in_axes=(None, 0, 0, 0))
        sol, met = jax.vmap(over_l, in_axes=(0, None, 0, 0))(problem.humans, problem.loads, keys, starts)
        robot = task.robot(pi)
        zc = com_height_zero(robot)
        agg = aggregate(problem, sol.cost, sol.converged, sol.violation, zc)
        return {
            "fitness": agg["fitness"],
            "total_cost": agg["cost"],
            "feasible": agg["feasible"],
            "cost": sol.cost,
            "converged": sol.converged,
            "violation": sol.violation,
            "l5s1": met["l5s1_torque"],
            "robot_torque_norm": met["robot_torque_norm"],
            "human_torque_norm": met["human_torque_norm"],
            "z": sol.z,
            "z_com0": zc,
            "robot_mass": jnp.sum(robot.params.mass),
            "robot_height": standing_height(robot),
        }

    return jax.jit(jax.vmap(one))


def nominal_starts(problem: DesignProblem, pi) -> np.ndarray:
    """Upright starting postures (N, L, H, nz) of design ``pi`` (no solve)."""
    pi = jnp.asarray(pi, problem.dtype)
    # (H, n_z) per (human, load), then moved to the (N, L, H, nz) layout.
    f = jax.vmap(jax.vmap(lambda human, load: problem.task.nominal_postures(pi, human, load), (None, 0)), (0, None))
    return np.asarray(jax.jit(f)(problem.humans, problem.loads))


class Scorer:
    """Scores designs through one compiled batch of ``batch`` rows (padding rows repeat the last)."""

    def __init__(self, problem: DesignProblem, batch: int) -> None:
        self.problem, self.batch = problem, int(batch)
        self.fn = make_scorer(problem)
        self.calls = 0

    def __call__(self, designs, starts, salts=None) -> dict[str, np.ndarray]:
        """Score designs (k, n) with starts (k, N, L, H, nz) or (N, L, H, nz); numpy dict of k rows."""
        designs = np.atleast_2d(np.asarray(designs, float))
        k = designs.shape[0]
        starts = np.asarray(starts)
        if starts.ndim == 4:
            starts = np.broadcast_to(starts, (k, *starts.shape))
        salts = np.zeros(k, np.int32) if salts is None else np.asarray(salts, np.int32)
        out = []
        for m, (d, s, t) in fixed_batches((designs, starts, salts), self.batch):
            res = self.fn(jnp.asarray(d, self.problem.dtype), jnp.asarray(s, self.problem.dtype), jnp.asarray(t))
            self.calls += 1
            out.append({kk: np.asarray(v)[:m] for kk, v in res.items()})
        merged = {kk: np.concatenate([o[kk] for o in out]) for kk in out[0]}
        merged["design"] = designs
        return merged


def merge_rows(problem: DesignProblem, res: dict[str, np.ndarray], rows) -> dict[str, np.ndarray]:
    """One design's result from several scored rows of it: per problem, the best row
    (converged first, then lowest cost; else least violation); aggregates recomputed."""
    rows = np.asarray(rows)
    conv, cost, viol = res["converged"][rows], res["cost"][rows], res["violation"][rows]
    key = np.where(conv & np.isfinite(cost), cost, np.inf)
    best = np.where(conv.any(0), np.argmin(key, 0), np.argmin(np.where(np.isfinite(viol), viol, np.inf), 0))
    out = {}
    for k, v in res.items():
        v = v[rows]
        if v.ndim >= 4:  # per-problem (R, N, L, H, ...)
            ix = best.reshape(best.shape + (1,) * (v.ndim - 4))[None]
            out[k] = np.take_along_axis(v, ix, 0)[0]
        else:
            out[k] = v[0]
    agg = aggregate(problem, out["cost"], out["converged"], out["violation"], out["z_com0"])
    out.update(
        fitness=np.asarray(agg["fitness"]), total_cost=np.asarray(agg["cost"]), feasible=np.asarray(agg["feasible"])
    )
    return out


def score_designs(problem: DesignProblem, scorer: Scorer, designs: dict[str, tuple[np.ndarray, list]]):
    """Score named designs, each ``(pi, [starts, ...])``: one row per start set, merged per design."""
    names, pis, starts, salts, groups = list(designs), [], [], [], {}
    for name in names:
        pi, sts = designs[name]
        groups[name] = []
        for j, st in enumerate(sts):
            groups[name].append(len(pis))
            pis.append(pi)
            starts.append(np.broadcast_to(st, problem.shape + st.shape[-1:]))
            salts.append(j + 1)
    res = scorer(np.stack(pis), np.stack(starts), np.asarray(salts))
    return {name: merge_rows(problem, res, groups[name]) for name in names}


# ---- the search -----------------------------------------------------------------------
def design_c_multipliers(reference_dir) -> np.ndarray:
    """Design C's 8 length multipliers: ``<reference_dir>/robot/model_C.urdf`` relative to the default robot."""
    from pathlib import Path

    from ..robots import stickbot_design_space
    from ..urdf import read_urdf

    path = Path(reference_dir) / "robot" / "model_C.urdf"
    if not path.is_file():
        raise ConfigError(f"--reference-dir: design C's URDF not found at {path}")
    return stickbot_design_space().multipliers_between(read_urdf(str(path)))


def design_c(problem: DesignProblem, reference_dir) -> np.ndarray:
    """The paper's design C as a design vector of ``problem``: :func:`design_c_multipliers`
    (densities 1)."""
    pi = design_c_multipliers(reference_dir)
    if problem.space.densities:
        pi = np.concatenate([pi, np.ones_like(pi)])
    # C's root_link multiplier (0.583) is below the default bound 0.6: score it unbounded.
    return problem.space.validate(pi, check_bounds=False)


def optimize_design(
    problem: DesignProblem,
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

    Returns a dict: ``method``, ``scores`` ({label: merged scorer output, see
    :func:`make_scorer`}, labels ``original``, ``optimized``, ``genetic_best``,
    ``gradient``, ``design_C`` as available), ``kept`` (which search gave
    ``optimized``), ``genetic`` / ``gradient`` run details and ``seconds`` per stage.

    Raises:
        ConfigError: unknown method, population < 2, negative generations, nothing to search.
    """
    from ..optim.genetic import GeneticSettings, genetic_search
    from .hardware import optimize_hardware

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
    scorer = Scorer(problem, population if method != "gradient" else 4)
    orig = problem.original

    t = time.perf_counter()
    log(
        f"solving the original design's postures ({scorer.batch} x {problem.restarts} starts per problem; compiles the posture problem)"
    )
    # Row 0 starts upright, the others from perturbed upright postures; the solve is repeated
    # (warm-started from the best so far) while some problem has not converged.
    z0 = nominal_starts(problem, orig)
    rng = np.random.default_rng(problem.config.run.seed)
    starts = np.stack([z0] + [z0 + 0.1 * rng.standard_normal(z0.shape) for _ in range(scorer.batch - 1)])
    rows = np.arange(scorer.batch)
    scores: dict[str, dict[str, np.ndarray]] = {}
    for attempt in range(3):
        res = scorer(np.repeat(orig[None], scorer.batch, 0), starts, rows + attempt * scorer.batch)
        best = merge_rows(problem, res, rows)
        if scores and float(best["fitness"]) > float(scores["original"]["fitness"]):
            best = scores["original"]
        scores = {"original": best}
        if np.all(best["converged"]):
            break
        starts = np.broadcast_to(best["z"], starts.shape)
    starts0 = scores["original"]["z"]  # (N, L, H, nz): warm starts of every later solve
    seconds["original"] = time.perf_counter() - t
    candidates = {}

    if method in ("genetic", "hybrid"):
        t = time.perf_counter()
        P = population
        st = jnp.asarray(np.broadcast_to(starts0, (P, *starts0.shape)), problem.dtype)
        salts = jnp.zeros(P, jnp.int32)
        base = jnp.asarray(problem.base, problem.dtype)
        vary = jnp.asarray(problem.vary)

        def fitness(pop):
            full = jnp.broadcast_to(base, (P, base.shape[0])).at[:, vary].set(jnp.asarray(pop, problem.dtype))
            return scorer.fn(full, st, salts)["fitness"]

        gs = GeneticSettings(
            population=P,
            generations=generations,
            tournament=min(3, P),
            elite=min(2, P - 1),
            seed=problem.config.run.seed,
        )
        log(f"genetic search: population {P} x {generations} generations")
        ga = genetic_search(
            fitness, problem.lower, problem.upper, gs, initial=np.ones((1, len(problem.vary))), progress=progress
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
        N, L, _ = problem.shape
        if N > 1 or L > 1:
            log(
                f"gradient refinement: the joint problem uses human {problem.human_labels[0]} and load mass "
                f"{problem.config.task.load_masses[0]:g} kg; the result is scored for all {N} humans x {L} masses"
            )
        log("gradient refinement: joint design + postures problem (compiles the joint problem)")
        human0 = jax.tree_util.tree_map(lambda x: x[0], problem.humans)
        load0 = jax.tree_util.tree_map(lambda x: x[0], problem.loads)
        hw = optimize_hardware(
            problem.task,
            human0,
            load0,
            initial_design=init,
            restarts=problem.restarts,
            posture_settings=problem.settings,
            joint_settings=SolverSettings(*joint_iterations, tol=problem.settings.tol),
            seed=problem.config.run.seed,
        )
        seconds["gradient"] = time.perf_counter() - t
        out["gradient"] = {
            "joint_converged": hw.joint_converged,
            "joint_violation": hw.joint_violation,
            "seconds": hw.seconds,
            "initial": np.asarray(init).tolist(),
        }
        own = np.broadcast_to(hw.evaluation.postures, problem.shape + hw.evaluation.postures.shape[-1:])
        candidates["gradient"] = (hw.evaluation.design, [starts0, own])

    if reference_dir is not None:
        candidates["design_C"] = (design_c(problem, reference_dir), [starts0])
    t = time.perf_counter()
    log(f"scoring {', '.join(candidates)} under the same formulation")
    scores.update(score_designs(problem, scorer, candidates))
    seconds["scoring"] = time.perf_counter() - t
    # The better of the searches' results (by fitness) is the optimized design.
    pool = [k for k in ("genetic_best", "gradient") if k in scores]
    kept = min(pool, key=lambda k: float(scores[k]["fitness"]))
    scores["optimized"] = scores[kept]
    out.update(scores=scores, kept=kept, seconds=seconds)
    return out


def l5s1_per_height(problem: DesignProblem, score: dict[str, np.ndarray]) -> np.ndarray:
    """|L5-S1| per height (H,): worst over load masses, aggregated over humans; NaN where
    a posture at that height did not converge (for some human or load mass)."""
    a = np.max(np.abs(score["l5s1"]), axis=1)  # (N, H)
    a = np.max(a, 0) if problem.config.task.aggregation_humans == "worst" else np.mean(a, 0)
    return np.where(np.all(score["converged"], axis=(0, 1)), a, np.nan)
