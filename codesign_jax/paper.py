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
SUBJECT = 4
COMMAND = "codesign hardware"
RENDER_COMMAND = "codesign hardware --render"


def design_c_multipliers(reference_dir) -> np.ndarray:
    """Design C's 8 length multipliers: ``<reference_dir>/robot/model_C.urdf`` relative to the default robot."""
    from .robots import stickbot_design_space
    from .urdf import read_urdf

    path = Path(reference_dir) / "robot" / "model_C.urdf"
    if not path.is_file():
        raise ConfigError(f"--reference-dir: design C's URDF not found at {path}")
    return stickbot_design_space().multipliers_between(read_urdf(str(path)))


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
        "cost": cost if np.isfinite(cost) else None,
        "l5s1": [float(v) if c else None for v, c in zip(at(scores.l5s1), conv)],
        "robot_torque_norm": [float(v) if c else None for v, c in zip(at(scores.robot_torque_norm), conv)],
        "human_torque_norm": [float(v) if c else None for v, c in zip(at(scores.human_torque_norm), conv)],
        "z_com0": float(np.asarray(scores.z_com0)[0]),
        "robot_height": float(np.asarray(scores.robot_height)[0]),
        "robot_mass": float(np.asarray(scores.robot_mass)[0]),
    }


def constraint_satisfaction(row: dict, heights, limits) -> dict[str, bool]:
    """Per height, whether a design's solved posture meets its constraints: converged and,
    where ``limits`` bound it, |L5-S1| <= the bound (1e-6 N m slack for the penalty's residue)."""
    out = {}
    for i, h in enumerate(heights):
        ok = bool(row["converged"][i])
        if ok and limits is not None and limits[i] is not None:
            ok = abs(row["l5s1"][i]) <= limits[i] + 1e-6
        out[f"{h:g}"] = ok
    return out


def acceptance(rows: dict[str, dict], heights, limits=None) -> dict[str, Any]:
    """The verdicts of one formulation's rows (``original``, ``C``, ``optimized``).

    Findings, on quantities the optimization did not constrain: the optimized paper cost
    no higher than design C's; without a requirement (``limits`` None), the optimized
    |L5-S1| below the original's at every height the original reaches. Under a requirement
    (``limits`` (H,), None where free) |L5-S1| is bounded, so it is no finding: each
    design's ``constraints`` (:func:`constraint_satisfaction`) are reported instead, and
    the optimized design's are part of ``pass``. ``reasons``: one line per failed check.
    """
    opt, c, orig = rows["optimized"], rows["C"], rows["original"]
    reasons = []
    cost_ok = opt["paper_cost"] is not None and (c["paper_cost"] is None or opt["paper_cost"] <= c["paper_cost"])
    if not cost_ok:
        reasons.append(
            "paper cost: optimized infeasible"
            if opt["paper_cost"] is None
            else f"paper cost: optimized {opt['paper_cost']:.4g} vs design C {c['paper_cost']:.4g}"
        )
    out: dict[str, Any] = {
        "cost_not_above_C": bool(cost_ok),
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


def paper_problem(space, human, *, heights=HEIGHTS, limits=None, restarts=4, seed=0, settings=None):
    """The paper's problem for one human and the 5 kg box (``limits``: the L5-S1 requirement's
    bounds per height, N m, inf where free; None: the paper formulation)."""
    from .optim.least_squares import SolverSettings
    from .problem import make_problem

    return make_problem(
        space,
        [(f"s{SUBJECT:02d}", human)],
        heights=heights,
        restarts=restarts,
        seed=seed,
        l5s1_limits=limits,
        settings=settings or SolverSettings(),
    )


def score_rows(problem, designs: dict[str, tuple]) -> dict[str, dict]:
    """JSON rows (:func:`record`) of named designs ``{label: (pi, [starts, ...])}`` scored by
    :func:`codesign_jax.problem.score_designs` (no start sets: the problem's warm starts)."""
    from .problem import score_designs

    return {label: record(problem, s) for label, s in score_designs(problem, designs).items()}


def compare_designs(
    reference_dir,
    *,
    margin: float = 0.1,
    restarts: int = 4,
    seed: int = 0,
    log: Callable[[str], None] = lambda msg: None,
) -> dict[str, Any]:
    """Solve the paper's hardware problem in both formulations (module docstring) and score
    the original robot, design C and the optimized design under each.

    Args:
        reference_dir: folder with ``robot/model_C.urdf`` and ``human/humanSubject04_48dof.urdf``.
        margin: the requirement's relative margin below the original's |L5-S1| (0 <= margin < 1).
        restarts: posture restarts per height when scoring a design.

    Returns:
        ``{"heights", "subject", "margin", "formulations": {name: {"l5s1_limits", "rows":
        {original, C, optimized}, "acceptance", "seconds"}}}``.
    """
    from .problem import warm_starts
    from .problem.joint import optimize_hardware
    from .robots import stickbot, stickbot_design_space
    from .robots.human import reference_human

    if not 0 <= margin < 1:
        raise ConfigError(f"--margin must be in [0, 1), got {margin}")
    reference_dir = Path(reference_dir)
    dtype = np.float64
    human = reference_human(SUBJECT, reference_dir=reference_dir, dtype=dtype)
    space = stickbot_design_space(stickbot(dtype=dtype))
    designs = {"original": space.default, "C": design_c_multipliers(reference_dir)}
    out: dict[str, Any] = {"heights": list(HEIGHTS), "subject": SUBJECT, "margin": margin, "formulations": {}}

    limits = None
    for name in ("paper", "l5s1_requirement"):
        t0 = time.perf_counter()
        problem = paper_problem(space, human, limits=limits, restarts=restarts, seed=seed)
        log(f"[{name}] scoring the original design and design C (compiles the posture problem)")
        rows = score_rows(problem, {label: (pi, []) for label, pi in designs.items()})
        log(f"[{name}] joint design + postures optimization from the original design")
        warm = warm_starts(problem)
        res = optimize_hardware(problem, starts=warm)
        # Scored like the search's gradient result: from the warm starts and from its own postures.
        rows.update(score_rows(problem, {"optimized": (res.design, [warm, res.scores.z[0]])}))
        rows["optimized"]["joint_converged"] = bool(res.joint_converged)
        json_limits = None if limits is None else [None if not np.isfinite(v) else v for v in limits]
        out["formulations"][name] = {
            "l5s1_limits": json_limits,
            "rows": rows,
            "acceptance": acceptance(rows, HEIGHTS, json_limits),
            "seconds": time.perf_counter() - t0,
        }
        if limits is None:
            orig = rows["original"]
            limits = tuple((1 - margin) * abs(v) if ok else np.inf for v, ok in zip(orig["l5s1"], orig["converged"]))
    return out


def _fmt(v, spec=".4g") -> str:
    return "infeasible" if v is None else format(v, spec)


def _yes(ok: bool) -> str:
    return "yes" if ok else "no"


def markdown(result: dict[str, Any]) -> str:
    """The README of ``results/hardware``, rendered from ``paper_problem.json``'s content alone."""
    hs = result["heights"]
    lines = [
        f"# The paper's hardware problem (subject {result['subject']:02d}, 5 kg box)",
        "",
        f"Written by `{COMMAND}` (`codesign_jax.paper`); re-rendered from `paper_problem.json` by "
        f"`{RENDER_COMMAND}`. Cost `W1 ||tau_R||^2 + W2 ||tau_H||^2 + W3 (1/z_CoM0)^2` summed over the load "
        "heights, W1 = 1e5, W2 = 1e10, W3 = 1. Every design is scored by `codesign_jax.problem.score` (the "
        "path sweeps and `codesign optimize` use); `optimized` is the joint design + postures optimization "
        "started from the original design. `paper cost` leaves the requirement's penalty out, so the two "
        "formulations compare directly.",
        f"Device: {result.get('device', 'unknown')}; raw numbers in `paper_problem.json`. Why two "
        "formulations: docs/cli.md, `codesign hardware`.",
        "",
    ]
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
        lines += ["", "| height (m) | design | paper cost | \\|L5-S1\\| (N m) | robot torque norm (N m) |"]
        lines.append("|---|---|---|---|---|")
        for i, h in enumerate(hs):
            for label, r in f["rows"].items():
                l5 = r["l5s1"][i]
                lines.append(
                    f"| {h:g} | {label} | {_fmt(r['paper_cost_per_height'][i], '.5g')} | "
                    f"{_fmt(None if l5 is None else abs(l5), '.4f')} | {_fmt(r['robot_torque_norm'][i], '.2f')} |"
                )
        names = list(next(iter(f["rows"].values()))["design"])
        lines += ["", "| design | " + " | ".join(names) + " |", "|" + "---|" * (1 + len(names))]
        for label, r in f["rows"].items():
            lines.append(f"| {label} | " + " | ".join(f"{v:.3f}" for v in r["design"].values()) + " |")
        a = f["acceptance"]
        what = "postures converged, |L5-S1| within its bound" if req else "postures converged"
        lines += [""]
        for label, met in a["constraints"].items():
            per = ", ".join(f"{h} m: {_yes(ok)}" for h, ok in met.items())
            lines.append(f"- Constraints met ({what}), {label}: {per}.")
        lines.append(f"- Finding: optimized paper cost no higher than design C's: **{_yes(a['cost_not_above_C'])}**.")
        if not req:
            lower = ", ".join(f"{h} m: {_yes(ok)}" for h, ok in a["l5s1_lower_than_original"].items())
            lines.append(f"- Finding: optimized |L5-S1| below the original's where the original reaches: {lower}.")
        lines.append(f"- Heights the original cannot reach: {a['original_unreachable_heights'] or 'none'}.")
        verdict = "pass" if a["pass"] else "fail: " + "; ".join(a["reasons"])
        lines += [f"- Checks: **{verdict}** ({f['seconds']:.0f} s for this formulation).", ""]
    return "\n".join(lines)


def screen_lines(result: dict[str, Any]) -> list[str]:
    """One line per formulation for the terminal: its verdict, and why where a check failed."""
    out = []
    for name, f in result["formulations"].items():
        a = f["acceptance"]
        out.append(f"{name}: checks {'pass' if a['pass'] else 'fail'}")
        out += [f"  {r}" for r in a["reasons"]]
    return out


__all__ = [
    "HEIGHTS",
    "SUBJECT",
    "acceptance",
    "compare_designs",
    "constraint_satisfaction",
    "design_c_multipliers",
    "markdown",
    "paper_problem",
    "record",
    "score_rows",
    "screen_lines",
]
