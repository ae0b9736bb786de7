"""The paper's hardware problem, end to end: original robot, design C and optimized designs compared.

Two formulations are solved and reported side by side:

* ``paper`` — the published cost ``sum_h W1 ||tau_R||^2 + W2 ||tau_H||^2 + W3 (1/z_CoM0)^2``
  (DESIGN.md §4). With W2 = 1e10 the postures already keep every human torque small,
  so the human's L5-S1 torque is a by-product of the posture optimum, below 1 N m for
  every design, and can come out higher than the original robot's at some height.
* ``l5s1_requirement`` — the same cost under the ergonomic requirement that the human's
  |L5-S1 torque| stays at most ``(1 - margin)`` times the original robot's (paper
  formulation) at each height the original reaches (no bound where it cannot reach).
  Every design, the original and design C included, is scored under the same requirement.

Every design is scored by :func:`codesign_jax.problem.score` (the path sweeps and searches
use); ``optimized`` is :func:`codesign_jax.problem.joint.optimize_hardware` from the original
design. Each design's ``paper_cost`` is the published cost of its solved postures (the
requirement's penalty excluded), so both formulations' costs compare directly.

Verdicts (:func:`acceptance`) compare only quantities the optimization did not constrain:
the optimized paper cost against design C's, and, in the paper formulation only, the
optimized |L5-S1| against the original's. Under the requirement |L5-S1| is bounded by
construction; whether each design meets its bounds is reported as constraint satisfaction,
not as a finding.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from .errors import ConfigError

HEIGHTS = (0.8, 1.0, 1.2, 1.5)
#: The paper's two hardware problems: load heights (m) and the published answer's design label.
PROBLEMS = {"blue": ((0.8, 1.0, 1.2), "B"), "green": (HEIGHTS, "C")}
SUBJECT = 4


def paper_design_model(reference_dir, label: str = "C"):
    """The published design ``label`` (``B`` or ``C``) as built in ``<reference_dir>/robot/model_<label>.urdf``:
    its own geometry and masses (62.6 kg, the original file's four 1 kg dummies included), reduced
    to the paper's joints."""
    from .model import reduce_model
    from .robots.stickbot import PAPER_JOINTS
    from .urdf import read_urdf

    path = Path(reference_dir) / "robot" / f"model_{label}.urdf"
    if not path.is_file():
        raise ConfigError(f"--reference-dir: design {label}'s URDF not found at {path}")
    return reduce_model(read_urdf(str(path)), PAPER_JOINTS)


def paper_design_multipliers(reference_dir, label: str = "C") -> np.ndarray:
    """Design ``label``'s 8 length multipliers: ``model_<label>.urdf`` relative to the default robot
    (:meth:`DesignSpace.multipliers_between`; the space then recomputes masses from the shapes)."""
    from .robots import stickbot_design_space

    return stickbot_design_space().multipliers_between(paper_design_model(reference_dir, label))


def design_c_multipliers(reference_dir) -> np.ndarray:
    """Design C's 8 length multipliers (:func:`paper_design_multipliers`)."""
    return paper_design_multipliers(reference_dir, "C")


def record(problem, scores) -> dict[str, Any]:
    """A design's JSON row from its :class:`~codesign_jax.problem.Scores` (one design, one human,
    one load mass): per height converged, violation, paper cost, |L5-S1|, torque norms."""
    from .problem import aggregate

    H = len(problem.heights)
    assert np.shape(scores.l5s1) == (1, H, 1, 1), f"one design, one human, one load mass: {np.shape(scores.l5s1)}"

    def at(v) -> np.ndarray:  # (H,) of the single design, human and load
        return np.asarray(v)[0, :, 0, 0]

    conv = at(scores.converged).astype(bool)
    paper_h = at(scores.paper_cost)
    total = float(paper_h.sum() + np.asarray(scores.com_cost)[0]) if conv.all() else None
    cost = float(np.asarray(aggregate(scores, problem.aggregation)["cost"])[0])
    return {
        "design": dict(zip(problem.space.names, np.asarray(scores.design[0], float).round(4).tolist())),
        "converged": conv.tolist(),
        "violation": at(scores.violation).astype(float).tolist(),
        "paper_cost": total,
        "paper_cost_per_height": [float(v) if c else None for v, c in zip(paper_h, conv)],
        "objective_per_height": [float(v) if c else None for v, c in zip(at(scores.cost), conv)],
        "cost": cost if np.isfinite(cost) else None,
        "l5s1": [float(v) if c else None for v, c in zip(at(scores.l5s1), conv)],
        "robot_torque_norm": [float(v) if c else None for v, c in zip(at(scores.robot_torque_norm), conv)],
        "human_torque_norm": [float(v) if c else None for v, c in zip(at(scores.human_torque_norm), conv)],
        "z_com0": float(np.asarray(scores.z_com0)[0]),
        "robot_height": float(np.asarray(scores.robot_height)[0]),
        "robot_mass": float(np.asarray(scores.robot_mass)[0]),
    }


#: Slack (N m) of "|L5-S1| within its bound": the requirement is a penalty, whose solutions sit
#: above the bound by a residue (up to 2e-4 N m in results/hardware, the green problem), far
#: below the restart noise of |L5-S1| (results/hardware/efforts.md). A slack of 1e-6 N m made
#: every design fail its bound by that residue alone.
BOUND_SLACK = 1e-3


def constraint_satisfaction(row: dict, heights, limits) -> dict[str, bool]:
    """Per height, whether a design's solved posture meets its constraints: converged and,
    where ``limits`` bound it, |L5-S1| <= the bound + :data:`BOUND_SLACK`."""
    out = {}
    for i, h in enumerate(heights):
        ok = bool(row["converged"][i])
        if ok and limits is not None and limits[i] is not None:
            ok = abs(row["l5s1"][i]) <= limits[i] + BOUND_SLACK
        out[f"{h:g}"] = ok
    return out


def acceptance(rows: dict[str, dict], heights, limits=None, paper: str = "C") -> dict[str, Any]:
    """The verdicts of one formulation's rows (``original``, ``C``, ``optimized``).

    Findings, on quantities the optimization did not constrain: the optimized paper cost
    no higher than design C's; without a requirement (``limits`` None), the optimized
    |L5-S1| below the original's at every height the original reaches. Under a requirement
    (``limits`` (H,), None where free) |L5-S1| is bounded, so it is no finding: each
    design's ``constraints`` (:func:`constraint_satisfaction`) are reported instead, and
    the optimized design's are part of ``pass``. ``reasons``: one line per failed check.
    """
    opt, c, orig = rows["optimized"], rows[paper], rows["original"]
    reasons = []
    cost_ok = opt["paper_cost"] is not None and (c["paper_cost"] is None or opt["paper_cost"] <= c["paper_cost"])
    if not cost_ok:
        reasons.append(
            "paper cost: optimized infeasible"
            if opt["paper_cost"] is None
            else f"paper cost: optimized {opt['paper_cost']:.4g} vs design {paper} {c['paper_cost']:.4g}"
        )
    out: dict[str, Any] = {
        "cost_not_above_paper": bool(cost_ok),
        "original_unreachable_heights": [heights[i] for i, ok in enumerate(orig["converged"]) if not ok],
        "constraints": {label: constraint_satisfaction(r, heights, limits) for label, r in rows.items()},
    }
    ok = cost_ok
    if limits is None:
        from .problem.verdicts import l5s1_below

        original = [v if c else None for v, c in zip(orig["l5s1"], orig["converged"])]
        lower = l5s1_below(original, opt["l5s1"], heights).below
        for i, h in enumerate(heights):
            if not lower.get(f"{h:g}", True):
                v = opt["l5s1"][i]
                got = "infeasible" if v is None else f"{abs(v):.3g} N m"
                reasons.append(f"{h:g} m: |L5-S1| {got} vs original {abs(orig['l5s1'][i]):.3g} N m")
        out["l5s1_lower_than_original"] = lower
        ok = ok and all(lower.values())
    else:
        met = out["constraints"]["optimized"]
        for h, m in met.items():
            if not m:
                i = [f"{x:g}" for x in heights].index(h)
                v = opt["l5s1"][i]
                reasons.append(
                    f"{h} m: optimized posture infeasible"
                    if v is None
                    else f"{h} m: |L5-S1| {abs(v):.3g} N m above the bound {limits[i]:.3g} N m"
                )
        ok = ok and all(met.values())
    out["pass"] = bool(ok)
    out["reasons"] = reasons
    return out


def paper_config(
    heights=HEIGHTS,
    *,
    limits=None,
    restarts: int = 4,
    seed: int = 0,
    effort: str = "torque",
    name: str = "paper",
    humans: dict | None = None,
    solver: dict | None = None,
):
    """The paper's problem as a configuration: the 8 length multipliers of the default robot within the
    default bounds, reference subject 04, the 5 kg box at ``heights``, the published weights, the
    posture solver's default settings with ``restarts`` starts, float64.

    ``limits``: the L5-S1 requirement's bounds per height (N m, inf where free; None: the paper
    formulation); ``effort``: the human's effort model; ``humans``: another ``[humans]`` table;
    ``solver``: ``[solver]`` keys over the defaults (e.g. ``{"broyden": True}``).
    """
    from .config import parse_config
    from .optim.least_squares import SolverSettings

    defaults = SolverSettings()
    task = {
        "kind": "lifting",
        "heights": list(heights),
        "load_masses": [5.0],
        "aggregation": "mean",
        "effort": effort,
    }
    if limits is not None:
        task["l5s1_limits"] = {f"{h:g}": float(v) for h, v in zip(heights, limits) if np.isfinite(v)}
    return parse_config(
        {
            "run": {"name": name, "seed": int(seed), "precision": "float64"},
            "sampler": {"kind": "grid", "points": 1},
            "humans": {"subjects": [SUBJECT]} if humans is None else humans,
            "task": task,
            "solver": {
                "outer_iterations": defaults.outer_iterations,
                "inner_iterations": defaults.inner_iterations,
                "restarts": int(restarts),
                "tol": defaults.tol,
                **(solver or {}),
            },
        }
    )


def paper_problem(config, reference_dir=None):
    """The :class:`~codesign_jax.problem.Problem` of a configuration (:func:`paper_config`), built by
    :func:`codesign_jax.problem.build_problem`, with its ``task.l5s1_limits`` requirement."""
    from .problem import build_problem

    return build_problem(config, reference_dir=reference_dir)


def score_rows(problem, designs: dict[str, tuple], batch: int | None = None) -> dict[str, dict]:
    """JSON rows (:func:`record`) of named designs ``{label: (pi, [starts, ...])}`` scored by
    :func:`codesign_jax.problem.score_designs` (no start sets: the problem's warm starts)."""
    from .problem import score_designs

    return {label: record(problem, s) for label, s in score_designs(problem, designs, batch=batch).items()}


def compare_designs(
    reference_dir,
    *,
    problem: str = "green",
    formulations: tuple[str, ...] = ("paper", "l5s1_requirement"),
    effort: str = "torque",
    margin: float = 0.1,
    restarts: int = 4,
    seed: int = 0,
    joint_iterations: tuple[int, int] = (15, 20),
    noise_seeds: int = 0,
    log: Callable[[str], None] = lambda msg: None,
) -> dict[str, Any]:
    """Solve one of the paper's hardware problems (``blue`` or ``green``, :data:`PROBLEMS`) in
    the given formulations (module docstring) and score the original robot, the paper's design
    (its multipliers, masses from the shapes; and, as ``<label>_file``, its URDF's own geometry
    and masses) and the optimized design under each.

    Args:
        reference_dir: folder with ``robot/model_<B|C>.urdf`` and ``human/humanSubject04_48dof.urdf``.
        formulations: ``paper`` and/or ``l5s1_requirement`` (the latter needs ``paper`` first:
            its bounds come from the paper formulation's original design).
        effort: the human's effort model (:mod:`codesign_jax.tasks.effort`).
        margin: the requirement's relative margin below the original's |L5-S1| (0 <= margin < 1).
        restarts: posture restarts per height when scoring a design.
        joint_iterations: (outer, inner) iterations of the joint design + postures solve.
        noise_seeds: > 1: re-score the original, paper and optimized designs from the warm
            starts with this many restart seeds and report the spread (max - min) of |L5-S1|
            per height (``noise``).

    Returns:
        ``{"problem", "paper_design", "effort", "budget", "heights", "subject", "margin",
        "formulations": {name: {"l5s1_limits", "rows", "acceptance", "seconds"[, "noise"]}}}``.
    """
    from .optim.least_squares import SolverSettings

    if not 0 <= margin < 1:
        raise ConfigError(f"--margin must be in [0, 1), got {margin}")
    if problem not in PROBLEMS:
        raise ConfigError(f"--problem must be one of {', '.join(PROBLEMS)}, got '{problem}'")
    if not formulations or any(f not in ("paper", "l5s1_requirement") for f in formulations):
        raise ConfigError(f"formulations must be 'paper' and/or 'l5s1_requirement', got {formulations}")
    if "l5s1_requirement" in formulations and formulations[0] != "paper":
        raise ConfigError("the 'l5s1_requirement' formulation needs 'paper' first (its bounds come from it)")
    heights, label = PROBLEMS[problem]
    reference_dir = Path(reference_dir)
    outer, inner = (int(v) for v in joint_iterations)
    out: dict[str, Any] = {
        "problem": problem,
        "paper_design": label,
        "effort": effort,
        "budget": {"restarts": restarts, "joint_outer_iterations": outer, "joint_inner_iterations": inner},
        "heights": list(heights),
        "subject": SUBJECT,
        "margin": margin,
        "formulations": {},
    }
    if noise_seeds > 1:
        out["budget"]["noise_seeds"] = int(noise_seeds)
    paper = (paper_design_multipliers(reference_dir, label), paper_design_model(reference_dir, label))
    joint = SolverSettings(outer_iterations=outer, inner_iterations=inner)
    limits = None
    for name in formulations:
        config = paper_config(heights, limits=limits, restarts=restarts, seed=seed, effort=effort, name=problem)
        prob = paper_problem(config, reference_dir)
        entry = score_formulation(prob, label, paper, joint, noise_seeds, log=lambda msg, n=name: log(f"[{n}] {msg}"))
        out["formulations"][name] = entry
        if limits is None:
            limits = requirement_bounds(entry["rows"]["original"], margin)
    return out


def requirement_bounds(original: dict, margin: float) -> tuple[float, ...]:
    """The L5-S1 requirement's bounds per height (N m) from the original design's row (:func:`record`) of
    the paper formulation: ``(1 - margin) |L5-S1|`` where it converged, inf (free) where it cannot reach."""
    return tuple((1 - margin) * abs(v) if ok else np.inf for v, ok in zip(original["l5s1"], original["converged"]))


def score_formulation(problem, label: str, paper, joint, noise_seeds: int = 0, log=lambda msg: None) -> dict:
    """One formulation's entry of :func:`compare_designs`: the rows (:func:`record`) of the original design,
    the paper's design ``label`` (``paper``: its multipliers and its URDF model, scored as ``<label>_file``)
    and the design the joint solve (``joint`` settings) finds from the original, scored under ``problem``;
    their :func:`acceptance`; the restart noise with ``noise_seeds`` > 1."""
    from .problem import score, score_model, warm_starts
    from .problem.joint import optimize_hardware

    t0 = time.perf_counter()
    heights, limits = problem.heights, problem.task.l5s1_limits
    designs = {"original": problem.original, label: paper[0]}
    log(f"scoring the original design and design {label} (compiles the posture problem)")
    # One row per call: every score below runs one compiled program.
    rows = score_rows(problem, {k: (pi, []) for k, pi in designs.items()}, batch=1)
    log(f"design {label} as built in model_{label}.urdf (its geometry and masses)")
    warm = warm_starts(problem)
    rows[f"{label}_file"] = record(problem, score_model(problem, paper[1], warm))
    log("joint design + postures optimization from the original design")
    res = optimize_hardware(problem, starts=warm, joint_settings=joint)
    # Scored like the search's gradient result: from the warm starts and from its own postures.
    rows.update(score_rows(problem, {"optimized": (res.design, [warm, res.scores.z[0]])}, batch=1))
    rows["optimized"]["joint_converged"] = bool(res.joint_converged)
    json_limits = None if limits is None else [None if not np.isfinite(v) else v for v in limits]
    entry = {
        "l5s1_limits": json_limits,
        "rows": rows,
        "acceptance": acceptance(rows, heights, json_limits, paper=label),
    }
    if noise_seeds > 1:
        log(f"restart noise: {noise_seeds} restart seeds per design")
        entry["noise"] = restart_noise(problem, {**designs, "optimized": res.design}, warm, noise_seeds, score)
    entry["seconds"] = time.perf_counter() - t0
    return entry


def restart_noise(problem, designs: dict, warm, seeds: int, score) -> dict[str, Any]:
    """|L5-S1| (N m) of each design at each height from ``seeds`` restart seeds (salts 0 ..
    seeds - 1, all from the warm starts), and ``spread`` per height: the largest max - min
    over the designs (converged solves only; None where fewer than two converged)."""
    per = {}
    for label, pi in designs.items():
        vals = []
        for salt in range(seeds):
            s = score(problem, np.asarray(pi, float)[None], np.asarray(warm)[None], [salt], batch=1)
            conv = np.asarray(s.converged)[0, :, 0, 0]
            vals.append([float(abs(v)) if c else None for v, c in zip(np.asarray(s.l5s1)[0, :, 0, 0], conv)])
        per[label] = vals
    spread = []
    for i in range(len(problem.heights)):
        sp = [max(v) - min(v) for v in ([r[i] for r in rs if r[i] is not None] for rs in per.values()) if len(v) > 1]
        spread.append(max(sp) if sp else None)
    return {"l5s1_by_seed": per, "spread": spread}


__all__ = [
    "HEIGHTS",
    "SUBJECT",
    "acceptance",
    "PROBLEMS",
    "compare_designs",
    "constraint_satisfaction",
    "design_c_multipliers",
    "paper_design_model",
    "paper_config",
    "paper_design_multipliers",
    "paper_problem",
    "record",
    "requirement_bounds",
    "restart_noise",
    "score_formulation",
    "score_rows",
]
