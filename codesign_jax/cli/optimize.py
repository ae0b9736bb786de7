"""``codesign optimize``: gradient, genetic or hybrid design search on a sweep configuration's lifting problem."""

from __future__ import annotations

import argparse

from ._common import add_reference_dir, positive_int

EPILOG = """\
examples:
  codesign optimize sweeps/quickstart.toml                    # genetic search, minutes on a laptop CPU
  codesign optimize sweeps/quickstart.toml --method hybrid    # then gradient refinement of the best
  codesign optimize sweeps/ergocub.toml --method gradient     # the paper's joint problem
  codesign optimize sweeps/ergocub.toml --method genetic --population 256 --generations 50
  codesign optimize sweeps/ergocub.toml --reference-dir ../shared/reference   # compare with design C

Methods: 'gradient' solves design + postures jointly from the original design;
'genetic' searches the design bounds (fitness: the postures' cost, warm-started,
aggregated over humans as task.aggregation.humans says and worst over load
masses); 'hybrid' runs the genetic search, refines its best candidate by the
gradient method and keeps the better. Writes <run.output>/<run.name>/optimize.json,
optimize.csv and optimize.png (|L5-S1| per load height and the cost of each design;
or into --out). The configuration keys are in docs/sweeps.md.
"""


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "optimize",
        help="optimize the robot design for the lifting problem of a configuration (gradient / genetic / hybrid)",
        description="Search the design space of a sweep configuration for the design of least lifting cost "
        "(W1 ||tau_R||^2 + W2 ||tau_H||^2 + W3 / z_CoM0^2 over the load heights, postures solved per design), "
        "and compare it with the original design (and the paper's design C).",
        epilog=EPILOG,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("config", metavar="CONFIG.toml", help="configuration with task.kind = 'lifting' (see sweeps/)")
    p.add_argument(
        "--method",
        default="genetic",
        metavar="{genetic,gradient,hybrid}",
        help="genetic (default), gradient or hybrid (see below)",
    )
    p.add_argument("--population", type=positive_int, default=8, metavar="N", help="genetic population (default 8)")
    p.add_argument("--generations", type=positive_int, default=3, metavar="N", help="genetic generations (default 3)")
    add_reference_dir(
        p, "reference subjects; given here or by $CODESIGN_REFERENCE_DIR, the paper's design C is scored too"
    )
    p.add_argument("--out", default=None, metavar="DIR", help="output folder (default <run.output>/<run.name>)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.set_defaults(func=run)


def _count(k: int, one: str, many: str | None = None) -> str:
    """'1 human', '3 humans'."""
    return f"{k} {one if k == 1 else many or one + 's'}"


def _num(v, fmt: str = ".4g", infeasible: str = "infeasible") -> str:
    import math

    return infeasible if v is None or not math.isfinite(float(v)) else format(float(v), fmt)


def report(problem, out: dict) -> dict:
    """JSON-ready summary of :func:`~codesign_jax.search.optimize_design`'s output.

    Per-problem arrays are (heights, humans, load masses). ``checks`` compare the optimized
    design with the original and design C on quantities the search did not constrain
    (fitness, |L5-S1|); ``reasons`` says in one line per failed check why it failed.
    """
    import math

    import numpy as np

    from ..problem import aggregate

    def clean(x):
        x = np.asarray(x, float)
        return (
            [None if not math.isfinite(v) else v for v in x.reshape(-1).tolist()]
            if x.ndim
            else (None if not math.isfinite(float(x)) else float(x))
        )

    cfg = problem.config
    designs, aggs = {}, {}
    for label, s in out["scores"].items():
        a = {k: np.asarray(v)[0] for k, v in aggregate(s, problem.aggregation).items()}
        aggs[label] = a
        designs[label] = {
            "multipliers": dict(zip(problem.space.names, np.asarray(s.design[0], float).tolist())),
            "fitness": clean(a["fitness"]),
            "cost": clean(a["cost"]),
            "feasible": bool(a["feasible"]),
            "robot_height_m": float(s.robot_height[0]),
            "robot_mass_kg": float(s.robot_mass[0]),
            "z_com0_m": float(s.z_com0[0]),
            "l5s1_per_height": clean(a["l5s1_h"]),
            "l5s1": np.where(s.converged[0], s.l5s1[0], np.nan).tolist(),
            "converged": np.asarray(s.converged[0]).tolist(),
            "posture_cost": np.asarray(s.cost[0]).tolist(),
            "violation": np.asarray(s.violation[0]).tolist(),
        }
    opt, orig = aggs["optimized"], aggs["original"]
    lo, lopt = orig["l5s1_h"], opt["l5s1_h"]
    reach = np.isfinite(lo)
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
    below = {}
    for k in np.flatnonzero(reach):
        below[k] = bool(lopt[k] < lo[k])
        if not below[k]:
            reasons.append(
                f"{problem.heights[k]:g} m: optimized |L5-S1| {n_m(lopt[k])}, not below the original's {n_m(lo[k])}"
            )
    unreached = [f"{problem.heights[k]:g}" for k in np.flatnonzero(~reach)]
    compared["l5s1_below_original_where_reachable"] = (
        "the optimized |L5-S1| (not part of the search's objective) below the original's at each height the original "
        f"reaches ({', '.join(f'{problem.heights[k]:g}' for k in np.flatnonzero(reach)) or 'none'} m)"
        + (f"; the original does not reach {', '.join(unreached)} m" if unreached else "")
    )
    checks = {
        "cost_not_above_original": cost_ok,
        "l5s1_below_original_where_reachable": all(below.values()) if reach.any() else None,
    }
    if "design_C" in aggs:
        f_c = float(aggs["design_C"]["fitness"])
        c_ok = bool(f_opt <= f_c)
        checks["cost_not_above_design_C"] = c_ok
        compared["cost_not_above_design_C"] = (
            f"the optimized design's fitness {f_opt:.6g} {'<=' if c_ok else '>'} design C's {f_c:.6g}"
        )
        if not c_ok:
            reasons.append(f"fitness: optimized {f_opt:.6g} vs design C {f_c:.6g}")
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
        "checks": checks,
        "compared": compared,
        "reasons": reasons,
        "genetic": out.get("genetic"),
        "gradient": out.get("gradient"),
        "seconds": out["seconds"],
        "config_dict": cfg.to_dict(),
    }


def summary_rows(rep: dict) -> tuple[list[str], list[list[str]]]:
    """(column labels, rows) of the summary table: one column per scored design."""
    cols = [c for c in ("original", "optimized", "design_C") if c in rep["designs"]]
    d = rep["designs"]
    rows = [[name] + [f"{d[c]['multipliers'][name]:.3f}" for c in cols] for name in d["original"]["multipliers"]]
    rows.append(["robot height (m)"] + [f"{d[c]['robot_height_m']:.3f}" for c in cols])
    rows.append(["robot mass (kg)"] + [f"{d[c]['robot_mass_kg']:.2f}" for c in cols])
    rows.append(["z_com0 (m)"] + [f"{d[c]['z_com0_m']:.3f}" for c in cols])
    for k, h in enumerate(rep["heights_m"]):
        rows.append([f"|L5-S1| at {h:g} m (N m)"] + [_num(d[c]["l5s1_per_height"][k], ".3g") for c in cols])
    rows.append(["cost"] + [_num(d[c]["cost"], ".6g") for c in cols])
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


def run(args: argparse.Namespace) -> int:
    import csv
    import json
    import time
    from pathlib import Path

    from rich.console import Console
    from rich.table import Table

    from ..config import load_config
    from ..errors import ConfigError

    config = load_config(args.config)
    if args.method not in ("gradient", "genetic", "hybrid"):
        raise ConfigError(f"--method: unknown method '{args.method}' (known: gradient, genetic, hybrid)")
    import jax

    if config.run.precision == "float64":
        jax.config.update("jax_enable_x64", True)
    import os

    from ..problem import build_problem
    from ..reference import HOW_TO, activate, candidates, find_reference_dir, require_reference_dir
    from ..search import optimize_design

    console = Console()
    t0 = time.perf_counter()

    def log(msg: str) -> None:
        console.print(f"[dim]{time.perf_counter() - t0:7.1f} s[/dim]  {msg}")

    # The reference folder, found once before any compilation and the same way for every use: the
    # reference subjects and design C (--reference-dir, $CODESIGN_REFERENCE_DIR, the default places).
    activate(args.reference_dir)
    if config.humans.subjects:
        require_reference_dir(args.reference_dir, need="human", why=f"humans.subjects = {list(config.humans.subjects)}")
    found = find_reference_dir(args.reference_dir, need="robot")
    if found is None:
        tried = ", ".join(str(p) for _, p in candidates(args.reference_dir) if p is not None)
        log(f"design C is not scored: no reference folder with robot/model_C.urdf (tried {tried}; {HOW_TO})")
    else:
        log(f"design C: scored beside the optimized design (robot/model_C.urdf in {os.path.relpath(found)})")
    args.reference_dir = found

    problem = build_problem(config, reference_dir=args.reference_dir)
    H, N, L = problem.shape
    log(
        f"{config.run.name}: {len(problem.vary)} design parameters, {_count(H, 'height')} x {_count(N, 'human')} "
        f"({', '.join(problem.human_labels)}) x {_count(L, 'load mass', 'load masses')}, method {args.method}"
    )
    out = optimize_design(
        problem,
        args.method,
        population=args.population,
        generations=args.generations,
        reference_dir=args.reference_dir,
        progress=not args.no_progress,
        log=log,
    )
    rep = report(problem, out)
    rep["seconds"]["total"] = time.perf_counter() - t0
    dest = Path(args.out) if args.out else config.output_dir
    dest.mkdir(parents=True, exist_ok=True)
    (dest / "optimize.json").write_text(json.dumps(rep, indent=1))
    cols, rows = summary_rows(rep)
    with open(dest / "optimize.csv", "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["quantity", *cols])
        w.writerows(rows)
    t = Table(title=f"codesign optimize {config.run.name} ({args.method}; kept: {out['kept']})")
    t.add_column("")
    for c in cols:
        t.add_column(c.replace("_", " "), justify="right")
    for r in rows:
        t.add_row(*r)
    console.print(t)
    for line in verdict_lines(rep):
        console.print(line, markup=False)
    from ..search_report import plot_report

    png = plot_report(rep, dest / "optimize.png")
    console.print(
        f"total {rep['seconds']['total']:.1f} s; wrote {dest / 'optimize.json'}, {dest / 'optimize.csv'} and {png}"
    )
    return 0
