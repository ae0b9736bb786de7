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
COMMAND = "codesign hardware"
RENDER_COMMAND = "codesign hardware --render"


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

    at = lambda v: np.asarray(v)[0, :, 0, 0]  # noqa: E731  (H,) of the single design, human and load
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
        lower = {}
        for i, ok_o in enumerate(orig["converged"]):
            if not ok_o:
                continue
            h, v = f"{heights[i]:g}", opt["l5s1"][i]
            lower[h] = v is not None and abs(v) < abs(orig["l5s1"][i])
            if not lower[h]:
                got = "infeasible" if v is None else f"{abs(v):.3g} N m"
                reasons.append(f"{h} m: |L5-S1| {got} vs original {abs(orig['l5s1'][i]):.3g} N m")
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


def paper_problem(
    space, human, *, heights=HEIGHTS, limits=None, restarts=4, seed=0, settings=None, effort: str = "torque"
):
    """The paper's problem for one human and the 5 kg box (``limits``: the L5-S1 requirement's
    bounds per height, N m, inf where free; None: the paper formulation; ``effort``: the
    human's effort model)."""
    from .optim.least_squares import SolverSettings
    from .problem import make_problem

    return make_problem(
        space,
        [(f"s{SUBJECT:02d}", human)],
        heights=heights,
        restarts=restarts,
        seed=seed,
        l5s1_limits=limits,
        effort=effort,
        settings=settings or SolverSettings(),
    )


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
    from .problem import score, score_model, warm_starts
    from .problem.joint import optimize_hardware
    from .robots import stickbot, stickbot_design_space
    from .robots.human import reference_human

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
    dtype = np.float64
    human = reference_human(SUBJECT, reference_dir=reference_dir, dtype=dtype)
    space = stickbot_design_space(stickbot(dtype=dtype))
    designs = {"original": space.default, label: paper_design_multipliers(reference_dir, label)}
    built = paper_design_model(reference_dir, label)
    outer, inner = (int(v) for v in joint_iterations)
    joint = SolverSettings(outer_iterations=outer, inner_iterations=inner)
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

    limits = None
    for name in formulations:
        t0 = time.perf_counter()
        prob = paper_problem(space, human, heights=heights, limits=limits, restarts=restarts, seed=seed, effort=effort)
        log(f"[{name}] scoring the original design and design {label} (compiles the posture problem)")
        # One row per call: every score below runs one compiled program.
        rows = score_rows(prob, {k: (pi, []) for k, pi in designs.items()}, batch=1)
        log(f"[{name}] design {label} as built in model_{label}.urdf (its geometry and masses)")
        warm = warm_starts(prob)
        rows[f"{label}_file"] = record(prob, score_model(prob, built, warm))
        log(f"[{name}] joint design + postures optimization from the original design")
        res = optimize_hardware(prob, starts=warm, joint_settings=joint)
        # Scored like the search's gradient result: from the warm starts and from its own postures.
        rows.update(score_rows(prob, {"optimized": (res.design, [warm, res.scores.z[0]])}, batch=1))
        rows["optimized"]["joint_converged"] = bool(res.joint_converged)
        json_limits = None if limits is None else [None if not np.isfinite(v) else v for v in limits]
        entry = {
            "l5s1_limits": json_limits,
            "rows": rows,
            "acceptance": acceptance(rows, heights, json_limits, paper=label),
        }
        if noise_seeds > 1:
            log(f"[{name}] restart noise: {noise_seeds} restart seeds per design")
            pis = {"original": designs["original"], label: designs[label], "optimized": res.design}
            entry["noise"] = restart_noise(prob, pis, warm, noise_seeds, score)
        entry["seconds"] = time.perf_counter() - t0
        out["formulations"][name] = entry
        if limits is None:
            orig = rows["original"]
            limits = tuple((1 - margin) * abs(v) if ok else np.inf for v, ok in zip(orig["l5s1"], orig["converged"]))
    return out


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


def _fmt(v, spec=".4g") -> str:
    return "infeasible" if v is None else format(v, spec)


def _yes(ok: bool) -> str:
    return "yes" if ok else "no"


#: What each row label of a result is, and which masses it uses.
ROW_NOTES = {
    "original": "the default robot (masses from its shapes)",
    "paper": "the paper's design {X} as the multiplier reconstruction of model_{X}.urdf "
    "(`multipliers_between`; masses recomputed from the shapes)",
    "file": "design {X} as built in model_{X}.urdf: the file's own geometry and masses (the original "
    "robot's masses kept, the four 1 kg dummies of model.urdf included)",
    "optimized": "the joint design + postures optimization from the original design (masses from the shapes)",
}


def row_note(label: str, paper: str) -> str:
    """The legend line of a row label (:data:`ROW_NOTES`)."""
    key = "paper" if label == paper else "file" if label == f"{paper}_file" else label
    return ROW_NOTES.get(key, label).format(X=paper)


def effort_note(effort: str) -> str:
    """What the solver's objective and the paper cost are under ``effort``."""
    if effort == "torque":
        return "Effort model `torque` (the paper's): the solver's objective is the paper cost."
    return (
        f"Effort model `{effort}`: the solver weighs the human's effort rows (W2 x sum (tau_i / tau_max,i)^2, "
        "unitless, for `strength`; plus the discomfort rows for `discomfort`), so its objective is not in "
        "N^2 m^2. `paper cost` is W1 ||tau_R||^2 + W2 ||tau_H||^2 recomputed from the solved torques in N m; "
        "`objective` is the solver's."
    )


def command_of(result: dict[str, Any]) -> str:
    """The ``codesign hardware`` command line that writes ``result`` (its output folder left out)."""
    b = result.get("budget")
    if b is None:  # written before the options existed: the defaults
        return COMMAND
    forms = tuple(result["formulations"])
    cmd = f"{COMMAND} --problem {result['problem']} --formulation {'paper' if forms == ('paper',) else 'both'}"
    cmd += f" --effort {result['effort']} --restarts {b['restarts']}"
    cmd += f" --joint-iterations {b['joint_outer_iterations']} {b['joint_inner_iterations']}"
    return cmd + (f" --noise-seeds {b['noise_seeds']}" if b.get("noise_seeds") else "")


def markdown(result: dict[str, Any], folder: str | None = None) -> str:
    """The README of a ``codesign hardware`` folder, rendered from its ``paper_problem.json`` alone.

    ``folder`` (the folder's path as a command would name it) goes into the commands it quotes as
    ``--out folder``: without it they would write to ``runs/hardware``, not here.
    """
    out = f" --out {folder}" if folder else ""
    hs = result["heights"]
    problem, paper = result.get("problem", "green"), result.get("paper_design", "C")
    effort = result.get("effort", "torque")
    budget = result.get("budget")
    lines = [
        f"# The paper's {problem} hardware problem (subject {result['subject']:02d}, 5 kg box, effort {effort})",
        "",
        f"Reproduce: `{command_of(result)}{out}` (`codesign_jax.paper`); re-rendered from `paper_problem.json` by "
        f"`{RENDER_COMMAND}{out}` or `python -m codesign_jax.reports`. Cost `W1 ||tau_R||^2 + W2 ||tau_H||^2 + W3 (1/z_CoM0)^2` summed over the load "
        "heights, W1 = 1e5, W2 = 1e10, W3 = 1. Every design is scored by `codesign_jax.problem.score` (the "
        "path sweeps and `codesign optimize` use); the file's design by `codesign_jax.problem.score_model`. "
        "`paper cost` leaves the requirement's penalty out, so the two formulations compare directly.",
        f"Device: {result.get('device', 'unknown')}; raw numbers in `paper_problem.json`. Why two "
        "formulations: docs/cli.md, `codesign hardware`.",
        "",
        effort_note(effort),
        "",
    ]
    if budget:
        lines += [
            f"Budget: {budget['restarts']} posture restarts per height, joint solve {budget['joint_outer_iterations']} "
            f"outer x {budget['joint_inner_iterations']} inner iterations.",
            "",
        ]
    labels = list(next(iter(result["formulations"].values()))["rows"])
    lines += [f"- `{label}`: {row_note(label, paper)}." for label in labels] + [""]
    for f in result["formulations"].values():
        req = f["l5s1_limits"] is not None
        title = (
            f"With the requirement |L5-S1| <= {1 - result['margin']:.2f} x the original's"
            if req
            else "Paper formulation"
        )
        lines += [f"## {title}", ""]
        if req:
            lim = ", ".join(
                f"{h:g} m: {'none' if v is None else format(v, '.4f')}" for h, v in zip(hs, f["l5s1_limits"])
            )
            lines += [
                f"Bounds (N m, from the paper formulation's original design): {lim} (none where the original "
                "cannot reach).",
                "",
            ]
        head = "| design | paper cost | robot height (m) | robot mass (kg) | z_CoM0 (m) |"
        lines += [head, "|---|---|---|---|---|"]
        for label, r in f["rows"].items():
            lines.append(
                f"| {label} | {_fmt(r['paper_cost'], '.5g')} | {r['robot_height']:.3f} | {r['robot_mass']:.2f} "
                f"| {r['z_com0']:.3f} |"
            )
        lines += [
            "",
            "| height (m) | design | paper cost | objective | \\|L5-S1\\| (N m) | human torque norm (N m) "
            "| robot torque norm (N m) |",
            "|---|---|---|---|---|---|---|",
        ]
        for i, h in enumerate(hs):
            for label, r in f["rows"].items():
                l5 = r["l5s1"][i]
                obj = r.get("objective_per_height")
                ht = r.get("human_torque_norm")
                lines.append(
                    f"| {h:g} | {label} | {_fmt(r['paper_cost_per_height'][i], '.5g')} | "
                    f"{'n/a' if obj is None else _fmt(obj[i], '.5g')} | "
                    f"{_fmt(None if l5 is None else abs(l5), '.4f')} | "
                    f"{'n/a' if ht is None else _fmt(ht[i], '.2f')} | {_fmt(r['robot_torque_norm'][i], '.2f')} |"
                )
        names = list(next(iter(f["rows"].values()))["design"])
        lines += ["", "| design | " + " | ".join(names) + " |", "|" + "---|" * (1 + len(names))]
        for label, r in f["rows"].items():
            lines.append(f"| {label} | " + " | ".join(f"{v:.3f}" for v in r["design"].values()) + " |")
        if "noise" in f:
            sp = ", ".join(f"{h:g} m: {_fmt(v, '.4f')}" for h, v in zip(hs, f["noise"]["spread"]))
            n = len(next(iter(f["noise"]["l5s1_by_seed"].values())))
            lines += [
                "",
                f"Restart noise: |L5-S1| spread (max - min, N m) over {n} restart seeds from the warm starts, the "
                f"largest over {', '.join(f['noise']['l5s1_by_seed'])}: {sp}.",
            ]
        a = f["acceptance"]
        what = "postures converged, |L5-S1| within its bound" if req else "postures converged"
        lines += [""]
        for label, met in a["constraints"].items():
            per = ", ".join(f"{h} m: {_yes(ok)}" for h, ok in met.items())
            lines.append(f"- Constraints met ({what}), {label}: {per}.")
        cost_ok = a.get("cost_not_above_paper", a.get("cost_not_above_C"))
        lines.append(f"- Finding: optimized paper cost no higher than design {paper}'s: **{_yes(cost_ok)}**.")
        if not req:
            lower = ", ".join(f"{h} m: {_yes(ok)}" for h, ok in a["l5s1_lower_than_original"].items())
            lines.append(f"- Finding: optimized |L5-S1| below the original's where the original reaches: {lower}.")
        lines.append(f"- Heights the original cannot reach: {a['original_unreachable_heights'] or 'none'}.")
        verdict = "pass" if a["pass"] else "fail: " + "; ".join(a["reasons"])
        lines += [f"- Checks: **{verdict}** ({f['seconds']:.0f} s for this formulation).", ""]
    return "\n".join(lines)


def markdown_file(path) -> str:
    """:func:`markdown` of a ``paper_problem.json`` file (the reports registry's renderer)."""
    import json
    import os

    from .reference import repository_root

    path = Path(path).resolve()
    try:
        folder = path.parent.relative_to(repository_root()).as_posix()
    except ValueError:  # outside the repository: the path as given
        folder = os.path.relpath(path.parent)
    return markdown(json.loads(path.read_text()), folder=folder)


def screen_lines(result: dict[str, Any]) -> list[str]:
    """For the terminal, per formulation: its verdict, then each check with what it compares and, where it
    failed, why (the figures in N m)."""
    paper = result.get("paper_design", "C")

    def verdict(ok) -> str:
        return "pass" if ok else "FAIL"

    out = []
    for name, f in result["formulations"].items():
        a = f["acceptance"]
        out.append(f"{name}: checks {verdict(a['pass'])}")
        cost_why = [r for r in a["reasons"] if r.startswith("paper cost")]
        height_why = [r for r in a["reasons"] if not r.startswith("paper cost")]
        out.append(
            f"  the optimized design's paper cost not above design {paper}'s: {verdict(a['cost_not_above_paper'])}"
        )
        out += [f"    {r}" for r in cost_why]
        if "l5s1_lower_than_original" in a:
            where = ", ".join(a["l5s1_lower_than_original"]) or "none"
            ok = all(a["l5s1_lower_than_original"].values())
            out.append(
                f"  the optimized |L5-S1| below the original's at every height the original reaches ({where} m): {verdict(ok)}"
            )
        else:
            ok = all(a["constraints"]["optimized"].values())
            out.append(f"  the optimized postures within the |L5-S1| bound at every height: {verdict(ok)}")
        out += [f"    {r}" for r in height_why]
        if a.get("original_unreachable_heights"):
            gone = ", ".join(f"{h:g}" for h in a["original_unreachable_heights"])
            out.append(f"  (the original design cannot reach {gone} m: not compared there)")
    return out


__all__ = [
    "HEIGHTS",
    "SUBJECT",
    "acceptance",
    "PROBLEMS",
    "compare_designs",
    "constraint_satisfaction",
    "design_c_multipliers",
    "command_of",
    "effort_note",
    "markdown",
    "markdown_file",
    "row_note",
    "paper_design_model",
    "paper_design_multipliers",
    "paper_problem",
    "restart_noise",
    "record",
    "score_rows",
    "screen_lines",
]
