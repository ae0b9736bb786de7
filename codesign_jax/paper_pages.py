"""The pages of a ``codesign hardware`` result: its README (rendered from ``paper_problem.json`` alone) and
the terminal's verdict lines."""

from __future__ import annotations

from pathlib import Path
from typing import Any

COMMAND = "codesign hardware"
RENDER_COMMAND = "codesign hardware --render"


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
        lines += formulation_markdown(f, hs, paper, result["margin"])
    return "\n".join(lines)


def formulation_markdown(f: dict[str, Any], hs, paper: str, margin: float) -> list[str]:
    """The section of one formulation (``f``, an entry of ``formulations``) of :func:`markdown`: its bounds,
    the designs' paper costs and robot properties, the per-height table, the multipliers, the restart
    noise and the checks."""
    lines: list[str] = []
    req = f["l5s1_limits"] is not None
    title = f"With the requirement |L5-S1| <= {1 - margin:.2f} x the original's" if req else "Paper formulation"
    lines += [f"## {title}", ""]
    if req:
        lim = ", ".join(f"{h:g} m: {'none' if v is None else format(v, '.4f')}" for h, v in zip(hs, f["l5s1_limits"]))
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
    return lines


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
    "COMMAND",
    "RENDER_COMMAND",
    "ROW_NOTES",
    "command_of",
    "effort_note",
    "formulation_markdown",
    "markdown",
    "markdown_file",
    "row_note",
    "screen_lines",
]
