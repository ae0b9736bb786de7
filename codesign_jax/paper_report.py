"""The paper's hardware problems under each human effort model, compared: one page rendered from the
``paper_problem.json`` of every ``codesign hardware --problem P --effort E`` run under a folder.

The page is a function of the committed JSON alone (:func:`effort_comparison`), registered
in :mod:`codesign_jax.reports`; runs not committed are listed as missing, never filled in.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from .choices import EFFORT_MODELS
from .paper import PROBLEMS
from .paper_pages import row_note
from .problem.verdicts import l5s1_below

EFFORTS = tuple(EFFORT_MODELS)
RUN_COMMAND = (
    "codesign hardware --problem P --formulation paper --effort E --restarts 2 --joint-iterations 8 20 "
    "--noise-seeds 3 --out results/hardware/P/E"
)


def run_paths(root) -> list[Path]:
    """The committed runs under ``root``: ``<root>/<problem>/<effort>/paper_problem.json``, in
    problem then effort order."""
    root = Path(root)
    return [
        root / p / e / "paper_problem.json"
        for p in PROBLEMS
        for e in EFFORTS
        if (root / p / e / "paper_problem.json").is_file()
    ]


def _f(v, spec=".4f") -> str:
    return "infeasible" if v is None else format(v, spec)


def lowers_beyond_noise(rows: dict, spread: list, heights) -> dict[str, Any]:
    """Whether the optimized design's |L5-S1| is below the original's by more than the restart
    noise (``spread``, N m per height) at every height the original reaches; ``margins``:
    ``|orig| - |opt|`` per such height (None where the optimized posture is infeasible)
    (:func:`codesign_jax.problem.verdicts.l5s1_below`)."""
    orig, opt = rows["original"], rows["optimized"]
    original = [v if c else None for v, c in zip(orig["l5s1"], orig["converged"])]
    v = l5s1_below(original, opt["l5s1"], heights, noise=spread)
    return {"every_reachable_height": bool(v.every_height), "margins": v.margins}


def _section(result: dict, source: str) -> tuple[list[str], bool | None]:
    hs, paper = result["heights"], result["paper_design"]
    f = result["formulations"]["paper"]
    rows, b = f["rows"], result["budget"]
    spread = f.get("noise", {}).get("spread")
    lines = [
        f"## {result['problem']} ({', '.join(f'{h:g}' for h in hs)} m), effort `{result['effort']}`",
        "",
        f"From `{source}`. Budget: {b['restarts']} posture restarts per height, joint solve "
        f"{b['joint_outer_iterations']} x {b['joint_inner_iterations']} iterations, "
        f"{b.get('noise_seeds', 0)} restart seeds for the noise; {f['seconds']:.0f} s on {result.get('device', '?')}.",
        "",
    ]
    lines += [f"- `{label}`: {row_note(label, paper)}; {r['robot_mass']:.2f} kg." for label, r in rows.items()]
    jc = rows["optimized"].get("joint_converged")
    if jc is not None:
        lines.append(f"- Joint design + postures solve converged within its budget: {'yes' if jc else 'no'}.")
    lines += [
        "",
        "| height (m) | design | \\|L5-S1\\| (N m) | human torque norm (N m) | robot torque norm (N m) | paper cost |",
        "|---|---|---|---|---|---|",
    ]
    for i, h in enumerate(hs):
        for label, r in rows.items():
            l5 = r["l5s1"][i]
            lines.append(
                f"| {h:g} | {label} | {_f(None if l5 is None else abs(l5))} | {_f(r['human_torque_norm'][i], '.2f')} "
                f"| {_f(r['robot_torque_norm'][i], '.2f')} | {_f(r['paper_cost_per_height'][i], '.5g')} |"
            )
    lines += ["", "| design | paper cost (all heights, + W3 term) |", "|---|---|"]
    lines += [f"| {label} | {_f(r['paper_cost'], '.5g')} |" for label, r in rows.items()]
    verdict = None
    if spread is not None:
        v = lowers_beyond_noise(rows, spread, hs)
        verdict = v["every_reachable_height"]
        sp = ", ".join(f"{h:g} m: {_f(s)}" for h, s in zip(hs, spread))
        mg = ", ".join(f"{h} m: {_f(m)}" for h, m in v["margins"].items())
        lines += [
            "",
            f"- Restart noise (|L5-S1| spread, N m): {sp}.",
            f"- |L5-S1| original minus optimized where the original reaches (N m): {mg}.",
            f"- Optimized lowers |L5-S1| at every reachable height by more than the noise: **{'yes' if verdict else 'no'}**.",
        ]
    return lines + [""], verdict


#: Sets of runs on the page: (sub-folder of the root, its name in the summary table).
RUN_SETS = (("", "small budget"), ("default_budget", "default budget"))


def effort_comparison(root) -> str:
    """The comparison page of the runs under ``root`` (:func:`run_paths`) and, where present, of
    those under ``root/default_budget`` (the same runs at `codesign hardware`'s default budget)."""
    root = Path(root)
    sets = []
    for sub, name in RUN_SETS:
        paths = run_paths(root / sub) if sub else run_paths(root)
        if sub and not paths:
            continue
        found = {}
        for path in paths:
            d = json.loads(path.read_text())
            found[(d["problem"], d["effort"])] = (path, d)
        sets.append((name, found))
    lines = [
        "# The paper's hardware problems under each human effort model",
        "",
        f"Each run: `{RUN_COMMAND}` (paper formulation only; the small budget is 2 restarts and 8 x 20 joint "
        "iterations; the default budget, where a run finished in time, is `codesign hardware`'s 4 restarts and "
        "15 x 20, in `default_budget/`; each run states its own). Rendered from the runs' "
        "`paper_problem.json` by `python -m codesign_jax.reports results/hardware/efforts.md`.",
        "",
        "Paper cost = W1 ||tau_R||^2 + W2 ||tau_H||^2 (W1 = 1e5, W2 = 1e10) recomputed from the solved torques "
        "in N m, whichever effort model chose the posture. Under `strength` the solver's W2 weighs squared "
        "strength fractions (tau_i / tau_max,i)^2 instead of N^2 m^2, so the human term of its objective is "
        "about tau_max,i^2 (1e2-6e4 N^2 m^2, strengths of 10-240 N m) times smaller than in the paper cost and "
        "the robot's torques weigh relatively more; the paper cost of such a posture measures it by the paper's "
        "yardstick, not by what the solver minimized. Restart noise: the largest spread (max - min) of |L5-S1| "
        "over the restart seeds of the original, the paper's and the optimized design, per height.",
        "",
        "Optimized design lowers |L5-S1| against the original at every reachable height by more than the noise:",
        "",
        "| problem | effort | " + " | ".join(name for name, _ in sets) + " |",
        "|---|---|" + "---|" * len(sets),
    ]
    body = []
    verdicts = {}
    for name, found in sets:
        body += [f"# Runs: {name}", ""]
        for p in PROBLEMS:
            for e in EFFORTS:
                if (p, e) not in found:
                    verdicts[name, p, e] = "not run"
                    continue
                path, d = found[(p, e)]
                sec, v = _section(d, str(path.relative_to(root.parent.parent)))
                verdicts[name, p, e] = "n/a" if v is None else "yes" if v else "no"
                body += sec
    for p in PROBLEMS:
        for e in EFFORTS:
            lines.append(f"| {p} | {e} | " + " | ".join(verdicts[name, p, e] for name, _ in sets) + " |")
    return "\n".join(lines + [""] + body)


__all__ = ["EFFORTS", "RUN_COMMAND", "RUN_SETS", "effort_comparison", "lowers_beyond_noise", "run_paths"]
