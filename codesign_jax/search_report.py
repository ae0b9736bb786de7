"""The report of a design search (``codesign optimize``): JSON summary, verdicts, table, CSV and figure.

:func:`report` turns :func:`~codesign_jax.search.optimize_design`'s output into a JSON-ready
summary whose checks compare the optimized design with the original and design C on
quantities the search did not constrain (:mod:`codesign_jax.problem.verdicts`);
:func:`write_report` writes it as ``optimize.json``, ``optimize.csv`` and ``optimize.png``
(|L5-S1| per load height and the cost of each scored design).
"""

from __future__ import annotations

import csv
import json
import math
from pathlib import Path
from typing import Any

import numpy as np

from .problem import Problem, aggregate
from .problem.verdicts import l5s1_below

#: Colours of the designs, the same in every figure.
COLOURS = {"original": "0.45", "optimized": "tab:red", "design_C": "tab:green"}


def plot_report(rep: dict, path: str | Path) -> Path:
    """PNG of an optimize report (:func:`report`): the human's |L5-S1| torque (N m)
    against the load height (m) for each design, and each design's cost; infeasible heights are left out."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    designs = [d for d in ("original", "optimized", "design_C") if d in rep["designs"]]
    heights = np.asarray(rep["heights_m"], float)
    fig, (ax, bx) = plt.subplots(1, 2, figsize=(10.5, 4.4), gridspec_kw={"width_ratios": [3, 2]})
    for name in designs:
        l5 = np.array([np.nan if v is None else v for v in rep["designs"][name]["l5s1_per_height"]], float)
        ax.plot(heights, l5, "o-", c=COLOURS[name], label=name.replace("_", " "))
    ax.set_xlabel("load height (m)")
    ax.set_ylabel(f"human |L5-S1| torque, {rep.get('aggregation_humans', 'worst')} over humans (N m)")
    ax.set_xticks(heights)
    ax.grid(alpha=0.3)
    ax.legend(loc="best", fontsize=9)
    costs = [rep["designs"][d]["cost"] for d in designs]
    bars = bx.bar(range(len(designs)), [np.nan if c is None else c for c in costs], color=[COLOURS[d] for d in designs])
    for bar, c in zip(bars, costs):
        bx.annotate("infeasible" if c is None else f"{c:.4g}", (bar.get_x() + bar.get_width() / 2, 0), ha="center",
                    va="bottom", fontsize=8, rotation=90, xytext=(0, 4), textcoords="offset points")  # fmt: skip
    bx.set_xticks(range(len(designs)), [d.replace("_", " ") for d in designs])
    w = rep.get("weights", {})
    bx.set_ylabel("lifting cost (-)")
    bx.set_title(
        f"W1 |tau_R|^2 + W2 |tau_H|^2 + W3 / z_CoM0^2\nW1 = {w.get('W1', 0):g}, W2 = {w.get('W2', 0):g}, "
        f"W3 = {w.get('W3', 0):g}",
        fontsize=9,
    )
    fig.suptitle(f"codesign optimize {rep['name']} ({rep['method']}; kept {rep['kept']})")
    fig.tight_layout()
    path = Path(path)
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


def _clean(x):
    """JSON numbers of an array or scalar: None where not finite."""
    x = np.asarray(x, float)
    if not x.ndim:
        return None if not math.isfinite(float(x)) else float(x)
    return [None if not math.isfinite(v) else v for v in x.reshape(-1).tolist()]


def design_entry(problem: Problem, scores, agg: dict) -> dict[str, Any]:
    """A scored design's entry of the report: its multipliers, fitness and cost, robot properties and,
    per problem (heights, humans, load masses), |L5-S1|, convergence, posture cost and violation."""
    s = scores
    assert np.shape(s.converged) == (1, *problem.shape), f"one design's (1, H, N, L): {np.shape(s.converged)}"
    return {
        "multipliers": dict(zip(problem.space.names, np.asarray(s.design[0], float).tolist())),
        "fitness": _clean(agg["fitness"]),
        "cost": _clean(agg["cost"]),
        "feasible": bool(agg["feasible"]),
        "robot_height_m": float(s.robot_height[0]),
        "robot_mass_kg": float(s.robot_mass[0]),
        "z_com0_m": float(s.z_com0[0]),
        "l5s1_per_height": _clean(agg["l5s1_h"]),
        "l5s1": np.where(s.converged[0], s.l5s1[0], np.nan).tolist(),
        "converged": np.asarray(s.converged[0]).tolist(),
        "posture_cost": np.asarray(s.cost[0]).tolist(),
        "violation": np.asarray(s.violation[0]).tolist(),
    }


def checks(heights, aggs: dict[str, dict]) -> tuple[dict, dict, list[str]]:
    """(checks, what each compares, one line per failed comparison) of the optimized design against the
    original and, where scored, design C: fitness not above theirs, |L5-S1| below the original's at every
    height it reaches (:func:`~codesign_jax.problem.verdicts.l5s1_below`; None: nothing to compare)."""
    opt, orig = aggs["optimized"], aggs["original"]
    reasons, compared = [], {}

    def n_m(v) -> str:
        return "infeasible" if not np.isfinite(v) else f"{v:.3g} N m"

    f_opt, f_orig = float(opt["fitness"]), float(orig["fitness"])
    cost_ok = bool(f_opt <= f_orig)
    compared["cost_not_above_original"] = (
        f"the optimized design's fitness (the search's objective) {f_opt:.6g} {'<=' if cost_ok else '>'} "
        f"the original's {f_orig:.6g}"
    )
    if not cost_ok:
        reasons.append(f"fitness: optimized {f_opt:.6g} vs original {f_orig:.6g}")
    lo, lopt = orig["l5s1_h"], opt["l5s1_h"]
    verdict = l5s1_below(lo, lopt, heights)
    for k, h in enumerate(heights):
        if not verdict.below.get(f"{h:g}", True):
            reasons.append(f"{h:g} m: optimized |L5-S1| {n_m(lopt[k])}, not below the original's {n_m(lo[k])}")
    reached = [f"{h:g}" for h in heights if f"{h:g}" in verdict.below]
    unreached = [f"{h:g}" for h in verdict.unreached]
    compared["l5s1_below_original_where_reachable"] = (
        "the optimized |L5-S1| (not part of the search's objective) below the original's at each height the original "
        f"reaches ({', '.join(reached) or 'none'} m)"
        + (f"; the original does not reach {', '.join(unreached)} m" if unreached else "")
    )
    out = {"cost_not_above_original": cost_ok, "l5s1_below_original_where_reachable": verdict.every_height}
    if "design_C" in aggs:
        f_c = float(aggs["design_C"]["fitness"])
        c_ok = bool(f_opt <= f_c)
        out["cost_not_above_design_C"] = c_ok
        compared["cost_not_above_design_C"] = (
            f"the optimized design's fitness {f_opt:.6g} {'<=' if c_ok else '>'} design C's {f_c:.6g}"
        )
        if not c_ok:
            reasons.append(f"fitness: optimized {f_opt:.6g} vs design C {f_c:.6g}")
    return out, compared, reasons


def report(problem: Problem, out: dict) -> dict:
    """JSON-ready summary of :func:`~codesign_jax.search.optimize_design`'s output.

    Per-problem arrays are (heights, humans, load masses). ``checks`` compare the optimized
    design with the original and design C on quantities the search did not constrain
    (fitness, |L5-S1|; :func:`checks`); ``reasons`` says in one line per failed check why it failed.
    """
    cfg = problem.config
    aggs = {
        label: {k: np.asarray(v)[0] for k, v in aggregate(s, problem.aggregation).items()}
        for label, s in out["scores"].items()
    }
    designs = {label: design_entry(problem, s, aggs[label]) for label, s in out["scores"].items()}
    passed, compared, reasons = checks(problem.heights, aggs)
    return {
        "config": cfg.source,
        "name": cfg.run.name,
        "method": out["method"],
        "kept": out["kept"],
        "heights_m": list(problem.heights),
        "humans": list(problem.human_labels),
        "load_masses_kg": list(cfg.task.load_masses),
        "aggregation_humans": cfg.task.aggregation_humans,
        "weights": dict(zip(("W1", "W2", "W3"), cfg.task.weights)),
        "axes": ["heights", "humans", "load_masses"],
        "designs": designs,
        "checks": passed,
        "compared": compared,
        "reasons": reasons,
        "genetic": out.get("genetic"),
        "gradient": out.get("gradient"),
        "seconds": out["seconds"],
        "config_dict": cfg.to_dict(),
    }


def number(v, fmt: str = ".4g", infeasible: str = "infeasible") -> str:
    """A table cell: ``v`` formatted, ``infeasible`` where it is None or not finite."""
    return infeasible if v is None or not math.isfinite(float(v)) else format(float(v), fmt)


def summary_rows(rep: dict) -> tuple[list[str], list[list[str]]]:
    """(column labels, rows) of the summary table: one column per scored design."""
    cols = [c for c in ("original", "optimized", "design_C") if c in rep["designs"]]
    d = rep["designs"]
    rows = [[name] + [f"{d[c]['multipliers'][name]:.3f}" for c in cols] for name in d["original"]["multipliers"]]
    rows.append(["robot height (m)"] + [f"{d[c]['robot_height_m']:.3f}" for c in cols])
    rows.append(["robot mass (kg)"] + [f"{d[c]['robot_mass_kg']:.2f}" for c in cols])
    rows.append(["z_com0 (m)"] + [f"{d[c]['z_com0_m']:.3f}" for c in cols])
    for k, h in enumerate(rep["heights_m"]):
        rows.append([f"|L5-S1| at {h:g} m (N m)"] + [number(d[c]["l5s1_per_height"][k], ".3g") for c in cols])
    rows.append(["cost"] + [number(d[c]["cost"], ".6g") for c in cols])
    return cols, rows


def verdict_lines(rep: dict) -> list[str]:
    """Each check of a report: what it compares, pass / FAIL (not judged where nothing was comparable), and the
    failed comparisons under it."""
    lines = []
    for k, v in rep["checks"].items():
        state = "not judged" if v is None else "pass" if v else "FAIL"
        lines.append(f"{k.replace('_', ' ')}: {state}: {rep['compared'][k]}")
        if v is False:
            key = "fitness" if k.startswith("cost") else " m: "
            target = "design C" if k.endswith("design_C") else "original"
            lines += [f"  {r}" for r in rep["reasons"] if key in r and (key != "fitness" or target in r)]
    return lines


def write_report(rep: dict, dest: str | Path) -> list[Path]:
    """Write ``optimize.json`` (the report), ``optimize.csv`` (:func:`summary_rows`) and ``optimize.png``
    (:func:`plot_report`) into ``dest`` (created); returns their paths."""
    dest = Path(dest)
    dest.mkdir(parents=True, exist_ok=True)
    (dest / "optimize.json").write_text(json.dumps(rep, indent=1))
    cols, rows = summary_rows(rep)
    with open(dest / "optimize.csv", "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["quantity", *cols])
        w.writerows(rows)
    return [dest / "optimize.json", dest / "optimize.csv", plot_report(rep, dest / "optimize.png")]


__all__ = ["checks", "design_entry", "number", "plot_report", "report", "summary_rows", "verdict_lines", "write_report"]
