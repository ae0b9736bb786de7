"""The informative co-design problem solved and judged: hardware searches on a preset read off a sensitivity
map, and their designs against the original robot and the paper's designs B and C as built in their files.

:func:`run_informative` runs the design search (:func:`codesign_jax.search.optimize_design`:
``gradient``, ``genetic``, ``hybrid``) once per method and per aggregation over the humans
(``mean`` and ``worst``, ``task.aggregation.humans``), then scores every design at every height
and human from the problem's warm starts with ``seeds`` independent restart sets (salts
``0 .. seeds - 1``), so each number comes with its own noise bar:

* the original design and each search's optimized design (design vectors,
  :func:`codesign_jax.problem.score`);
* ``B_file`` and ``C_file``: the paper's designs as built in ``robot/model_B.urdf`` and
  ``model_C.urdf``, their own geometry and masses (:func:`codesign_jax.problem.score_model`).

Per design and height: |L5-S1| (mean and worst over the humans, every seed set), the robot's
joint-torque norm (mean over the humans), the share of humans with a converged posture (the
robot reaches the box at that height with every human), and a walking check (MJX, one gait,
:func:`codesign_jax.walking.metrics.walk_candidates`; B and C by their multiplier reconstructions,
as the walking pipeline builds robots from design vectors). :func:`verdicts` judges each
optimized design: does it lower the mean |L5-S1| against the original at every height by more
than :data:`INFORMATIVE_RATIO` times the noise (the larger seed spread of the two designs)?
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Callable
from typing import Any

import numpy as np

from ..progress import long_step
from .stats import INFORMATIVE_RATIO, NOISE_RESOLUTION

AGGREGATIONS = ("mean", "worst")
#: The walking check's gait: step length (m) and step duration (s).
GAIT = (0.15, 1.0)


def _per_height(scores, h: int) -> dict[str, Any]:
    """One row of scores (numpy, (H, N, L) per problem; the first load mass) at height ``h``."""
    conv = np.asarray(scores.converged)[0, h, :, 0].astype(bool)
    l5 = np.abs(np.asarray(scores.l5s1, float)[0, h, :, 0])
    rt = np.asarray(scores.robot_torque_norm, float)[0, h, :, 0]
    ok = bool(conv.all())
    return {
        "l5s1_mean": float(l5.mean()) if ok else None,
        "l5s1_worst": float(l5.max()) if ok else None,
        "robot_torque_mean": float(rt.mean()) if ok else None,
        "reached": float(conv.mean()),
    }


def design_record(rows: list, heights) -> dict[str, Any]:
    """Per height, over the seed sets: |L5-S1| mean/worst over humans (seed set 0 and every set), the robot
    torque norm and the reached share (``rows``: one :class:`~codesign_jax.problem.Scores` row per seed set)."""
    per = [[_per_height(r, h) for r in rows] for h in range(len(heights))]
    out: dict[str, Any] = {"seeds": len(rows)}
    for key in ("l5s1_mean", "l5s1_worst", "robot_torque_mean", "reached"):
        out[key] = [[p[key] for p in ph] for ph in per]
    return out


def seed_range(values: list) -> tuple[float | None, float | None]:
    """(min, max) of the converged seed sets' values (None where fewer than two converged)."""
    v = [x for x in values if x is not None]
    return (min(v), max(v)) if len(v) >= 2 else (None, None)


def verdicts(result: dict[str, Any], least: float = INFORMATIVE_RATIO) -> dict[str, dict[str, Any]]:
    """Per optimized design: per height the margin (original - optimized, mean |L5-S1| over the humans at
    seed set 0), the noise (the larger seed spread of the two designs) and whether margin >= ``least``
    times the noise; ``every_height``: at every height of the problem."""
    orig = result["designs"]["original"]
    out = {}
    for label, rec in result["designs"].items():
        if not label.startswith("optimized"):
            continue
        per = []
        for i, _ in enumerate(result["heights"]):
            o, d = orig["l5s1_mean"][i][0], rec["l5s1_mean"][i][0]
            spreads = [
                b - a for a, b in (seed_range(orig["l5s1_mean"][i]), seed_range(rec["l5s1_mean"][i])) if a is not None
            ]
            noise = max(spreads) if len(spreads) == 2 else None
            margin = None if o is None or d is None else o - d
            ok = margin is not None and noise is not None and margin >= least * max(noise, NOISE_RESOLUTION)
            per.append({"margin": margin, "noise": noise, "beyond": bool(ok)})
        out[label] = {"per_height": per, "every_height": all(p["beyond"] for p in per)}
    return out


def run_informative(
    config,
    reference_dir,
    *,
    methods: tuple[str, ...] = ("gradient", "genetic", "hybrid"),
    aggregations: tuple[str, ...] = AGGREGATIONS,
    population: int = 8,
    generations: int = 3,
    joint_iterations: tuple[int, int] = (15, 20),
    seeds: int = 3,
    walk: bool = True,
    progress: bool = True,
    log: Callable[[str], None] = lambda msg: None,
) -> dict[str, Any]:
    """Searches, scores and walking checks of the module docstring on the lifting problem of ``config``.

    Returns the JSON-ready result (``heights``, ``humans``, ``load_mass``, ``effort``, ``searches``,
    ``designs``, ``walking``, ``verdicts``, ``seconds``).
    """
    from ..errors import ConfigError
    from ..problem import build_problem

    if seeds < 2:
        raise ConfigError(f"--seeds: the noise bars need at least 2 seed sets, got {seeds}")
    if len(config.task.load_masses) != 1:
        raise ConfigError("task.load_masses: the informative problem has one load mass")
    t0 = time.perf_counter()
    seconds: dict[str, float] = {}
    with long_step("building the lifting problem", log, quiet_under=2.0):
        base = build_problem(config, reference_dir=reference_dir)
    searches, problems = _searches(
        base, methods, aggregations, (population, generations, joint_iterations), progress, log, seconds
    )
    problem = problems[aggregations[0]]
    t = time.perf_counter()
    designs, warm = _scored_designs(problem, searches, seeds, population, config.hash(), log)
    designs |= _scored_paper_designs(problem, warm, reference_dir, seeds, log)
    seconds["scoring"] = time.perf_counter() - t
    walking = None
    if walk:
        t = time.perf_counter()
        walking = _walking_check(problem, designs, log)
        seconds["walking"] = time.perf_counter() - t
    seconds["total"] = time.perf_counter() - t0
    result = {
        "format": "codesign_jax.informative/1",
        "source": config.source,
        "config": config.to_dict(),
        "heights": list(problem.heights),
        "humans": list(problem.human_labels),
        "load_mass": float(problem.load_masses[0]),
        "effort": config.task.effort,
        "budget": {
            "population": population,
            "generations": generations,
            "joint_iterations": list(joint_iterations),
            "seeds": seeds,
            "restarts": problem.restarts,
        },
        "searches": searches,
        "designs": designs,
        "walking": walking,
        "seconds": seconds,
    }
    result["verdicts"] = verdicts(result)
    return result


def _searches(base, methods, aggregations, budget: tuple, progress: bool, log, seconds: dict[str, float]):
    """Every design search, per aggregation over the humans and per method: ``(searches, problems)``.

    ``searches`` is keyed ``"<method>/<aggregation>"`` (the kept design, its fitness, seconds);
    ``problems`` holds ``base`` under each aggregation. ``budget``: the searches' ``(population,
    generations, joint_iterations)``; each search's seconds are added to ``seconds``.
    """
    from ..problem import Aggregation, aggregate
    from ..search import optimize_design

    population, generations, joint_iterations = budget
    searches, problems = {}, {}
    for agg in aggregations:
        # The aggregation only reduces scores: the problems share their compiled scoring programs
        # (search.fitness_program keys its own on the aggregation), so each program compiles once.
        how = Aggregation(humans=agg, heights=base.aggregation.heights, loads=base.aggregation.loads)
        problems[agg] = problem = dataclasses.replace(base, aggregation=how)
        for m in methods:
            t = time.perf_counter()
            log(f"search: {m}, humans aggregated by {agg}")
            res = optimize_design(
                problem,
                m,
                population=population,
                generations=generations,
                joint_iterations=joint_iterations,
                progress=progress,
                log=log,
            )
            best = res["scores"]["optimized"]
            searches[f"{m}/{agg}"] = {
                "method": m,
                "humans": agg,
                "kept": res["kept"],
                "design": np.asarray(best.design[0], float).round(6).tolist(),
                "fitness": float(np.asarray(aggregate(best, problem.aggregation)["fitness"])[0]),
                "seconds": time.perf_counter() - t,
            }
            seconds[f"search {m}/{agg}"] = time.perf_counter() - t
    return searches, problems


def _scored_designs(problem, searches: dict, seeds: int, population: int, config_hash: str, log):
    """``(records, warm)``: :func:`design_record` of the original design and of every search's design,
    scored in one batch (``population`` designs at a time) from the problem's warm starts ``warm``
    (H, N, L, n_z) at seed sets ``0 .. seeds - 1``."""
    from ..problem import score, warm_starts

    vectors = {"original": problem.original}
    vectors |= {f"optimized {k}": np.asarray(v["design"]) for k, v in searches.items()}
    rows = [(label, salt) for label in vectors for salt in range(seeds)]
    pis = np.stack([vectors[label] for label, _ in rows])
    with long_step(
        f"scoring every design at {seeds} seed sets", log, key=f"informative-scoring:{config_hash}:{len(rows)}"
    ):
        warm = warm_starts(problem)
        s = score(
            problem, pis, np.broadcast_to(warm, (len(rows), *warm.shape)), [salt for _, salt in rows], batch=population
        )
    designs = {}
    for label in vectors:
        mine = [s.row(i) for i, (lab, _) in enumerate(rows) if lab == label]
        designs[label] = design_record([_batched(r) for r in mine], problem.heights)
        designs[label]["design"] = np.asarray(vectors[label], float).round(6).tolist()
    return designs, warm


def _scored_paper_designs(problem, warm: np.ndarray, reference_dir, seeds: int, log) -> dict[str, Any]:
    """:func:`design_record` of the paper's designs B and C as built in their URDF files (``B_file``,
    ``C_file``), from the warm starts ``warm`` at seed sets ``0 .. seeds - 1``."""
    from ..paper import paper_design_model, paper_design_multipliers
    from ..problem import score_model

    designs = {}
    for paper in ("B", "C"):
        with long_step(f"scoring design {paper} as built (robot/model_{paper}.urdf) at {seeds} seed sets", log):
            built = paper_design_model(reference_dir, paper)
            mine = [score_model(problem, built, warm, salt) for salt in range(seeds)]
        designs[f"{paper}_file"] = design_record(mine, problem.heights)
        designs[f"{paper}_file"]["design"] = paper_design_multipliers(reference_dir, paper).round(6).tolist()
    return designs


def _walking_check(problem, designs: dict[str, Any], log) -> dict[str, Any]:
    """The walking check of every design (:data:`GAIT`; MJX): whether it walks and how far (m)."""
    from ..walking.metrics import walk_candidates

    labels = list(designs)
    step = f"walking check: {len(labels)} designs, step {GAIT[0]:g} m every {GAIT[1]:g} s (compiles MJX)"
    with long_step(step, log, key=f"informative-walk:{len(labels)}"):
        # Design C's root_link multiplier (0.583) lies below the search's bounds: walk in wider ones.
        w = walk_candidates(
            problem.space.with_bounds(0.5, 2.0),
            np.stack([designs[k]["design"] for k in labels]),
            {"step_length": GAIT[0], "step_duration": GAIT[1]},
        )
    return {
        "gait": {"step_length": GAIT[0], "step_duration": GAIT[1]},
        "walks": dict(zip(labels, np.asarray(w["walks"]).astype(bool).tolist())),
        "distance": dict(zip(labels, np.asarray(w["distance"], float).round(4).tolist())),
    }


def _batched(row):
    """A :class:`Scores` row (no batch axis) with its batch axis back."""
    from ..problem import Scores

    return Scores(*(np.asarray(v)[None] for v in row))


__all__ = ["AGGREGATIONS", "GAIT", "design_record", "run_informative", "seed_range", "verdicts"]
