"""The paper's central hardware claim, tested on the committed runs: does the optimized design lower the
human's |L5-S1| against the original at every height of its problem by more than the restart noise?

The paper reports that its blue design lowers back stress at every height of 0.8-1.2 m and
its green design (built as ergoCub) at every height of 0.8-1.5 m. For each committed
``codesign hardware`` run (``results/hardware/<problem>/<effort>/`` at the small budget,
``results/hardware/default_budget/...`` at the default one; paper formulation, restart
noise measured with ``--noise-seeds``), :func:`claim_rows` sets per height the margin
``|L5-S1|(original) - |L5-S1|(optimized)`` beside the noise (the largest spread of |L5-S1|
over the restart seeds of the compared designs); a height counts where the margin exceeds
the noise, and heights the original cannot reach are named, not counted
(:func:`codesign_jax.paper_report.lowers_beyond_noise`). :func:`claim_page` renders the
table and :func:`claim_sentence` the one-sentence outcome the README's limitations state.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from .paper import PROBLEMS
from .paper_pages import command_of
from .paper_report import EFFORTS, RUN_SETS, lowers_beyond_noise, run_paths

RENDER = "python -m codesign_jax.reports results/hardware/claim.md"


def claim_rows(root) -> list[dict[str, Any]]:
    """One row per committed run under ``root`` (results/hardware): problem, effort, budget, the
    per-height margins, noise and verdicts, the heights the original cannot reach, the overall
    verdict and the command that wrote the run."""
    root = Path(root)
    rows = []
    for sub, budget in RUN_SETS:
        for path in run_paths(root / sub if sub else root):
            d = json.loads(path.read_text())
            f = d["formulations"]["paper"]
            spread = f.get("noise", {}).get("spread")
            hs = d["heights"]
            row = {
                "problem": d["problem"],
                "effort": d["effort"],
                "budget": budget,
                "source": path.relative_to(root.parent.parent).as_posix(),
                "command": f"{command_of(d)} --out {path.parent.relative_to(root.parent.parent).as_posix()}",
                "heights": hs,
                "noise": spread,
            }
            if spread is None:
                row |= {"verdict": None, "margins": {}, "beyond": {}, "unreachable": []}
            else:
                v = lowers_beyond_noise(f["rows"], spread, hs)
                beyond = {}
                for i, h in enumerate(hs):
                    m = v["margins"].get(f"{h:g}")
                    if f"{h:g}" in v["margins"]:
                        beyond[f"{h:g}"] = m is not None and spread[i] is not None and m > spread[i]
                orig = f["rows"]["original"]["converged"]
                row |= {
                    "verdict": v["every_reachable_height"],
                    "margins": v["margins"],
                    "beyond": beyond,
                    "unreachable": [h for h, ok in zip(hs, orig) if not ok],
                }
            rows.append(row)
    return rows


def _cell(row: dict, i: int, h: float) -> str:
    key = f"{h:g}"
    if h in row["unreachable"]:
        return "original cannot reach"
    m, n = row["margins"].get(key), None if row["noise"] is None else row["noise"][i]
    if m is None:
        return "optimized infeasible"
    return f"{m:+.3f} / {'n/a' if n is None else format(n, '.3f')} **{'yes' if row['beyond'][key] else 'no'}**"


def claim_page(root) -> str:
    """``results/hardware/claim.md``: the table of :func:`claim_rows`, the outcome and the commands."""
    rows = claim_rows(root)
    heights = sorted({h for r in rows for h in r["heights"]})
    lines = [
        "# The paper's claim tested: the optimized design lowers |L5-S1| at every height by more than the noise?",
        "",
        "The paper reports that its optimized designs lower the human's L5-S1 torque against the original robot at "
        "every load height of their problem (blue: 0.8-1.2 m, green: 0.8-1.5 m). Each cell: |L5-S1| of the "
        "original minus |L5-S1| of the optimized design (N m, > 0: lower) / the restart noise at that height (the "
        "largest spread of |L5-S1| over the run's restart seeds of the original, the paper's and the optimized "
        "design), and whether the margin exceeds the noise. Subject 04, 5 kg box, paper formulation. "
        f"Rendered from the runs' `paper_problem.json` by `{RENDER}`; each run's command is in the last column.",
        "",
        f"Outcome: {claim_sentence(root)}",
        "",
        "| problem | effort | budget | " + " | ".join(f"{h:g} m" for h in heights) + " | every height | command |",
        "|---|---|---|" + "---|" * len(heights) + "---|---|",
    ]
    for r in rows:
        cells = [_cell(r, r["heights"].index(h), h) if h in r["heights"] else "-" for h in heights]
        verdict = "n/a (no noise measured)" if r["verdict"] is None else "**yes**" if r["verdict"] else "**no**"
        lines.append(
            f"| {r['problem']} | {r['effort']} | {r['budget']} | "
            + " | ".join(cells)
            + f" | {verdict} | `{r['command']}` |"
        )
    missing = [
        (p, e) for p in PROBLEMS for e in EFFORTS if not any((r["problem"], r["effort"]) == (p, e) for r in rows)
    ]
    if missing:
        lines += ["", "Not run: " + ", ".join(f"{p} / {e}" for p, e in missing) + "."]
    return "\n".join(lines + [""])


def claim_sentence(root) -> str:
    """The outcome of :func:`claim_rows` in one sentence."""
    rows = [r for r in claim_rows(root) if r["verdict"] is not None]
    if not rows:
        return "No committed hardware run measured its restart noise, so the paper's claim is untested."
    yes = [r for r in rows if r["verdict"]]
    counted = [(r, h) for r in rows for h, ok in r["beyond"].items()]
    beyond = sum(1 for r, h in counted if r["beyond"][h])
    efforts = sorted({r["effort"] for r in rows}, key=EFFORTS.index)
    what = (
        f"The optimized design lowers the human's |L5-S1| against the original at every reachable height by more "
        f"than the restart noise in {len(yes)} of {len(rows)} committed runs of the paper's blue and green problems "
        f"({', '.join(efforts)} effort models"
    )
    return (
        f"{what}; {beyond} of {len(counted)} (run, height) pairs beyond the noise), so the paper's claim that the "
        f"optimized design lowers back stress at every height is "
        f"{'reproduced' if len(yes) == len(rows) else 'not reproduced' if not yes else 'reproduced only in part'} "
        "here (results/hardware/claim.md)."
    )


__all__ = ["claim_page", "claim_rows", "claim_sentence"]
