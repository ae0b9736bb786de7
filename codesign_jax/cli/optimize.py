"""``codesign optimize``: gradient, genetic or hybrid design search on a sweep configuration's lifting problem."""

from __future__ import annotations

import argparse

from ..choices import SEARCH_METHODS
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
        metavar="{" + ",".join(SEARCH_METHODS) + "}",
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


def run(args: argparse.Namespace) -> int:
    import time
    from pathlib import Path

    from rich.console import Console
    from rich.table import Table

    from ..choices import SEARCH_METHODS as METHODS
    from ..config import load_config
    from ..errors import ConfigError

    config = load_config(args.config, kinds=("lifting",))
    if args.method not in METHODS:
        raise ConfigError(f"--method: unknown method '{args.method}' (known: {', '.join(METHODS)})")
    import jax

    if config.run.precision == "float64":
        jax.config.update("jax_enable_x64", True)
    import os

    from ..problem import build_problem
    from ..reference import HOW_TO, activate, candidates, find_reference_dir, require_reference_dir
    from ..search import optimize_design
    from ..search_report import report, summary_rows, verdict_lines, write_report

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
    paths = write_report(rep, Path(args.out) if args.out else config.output_dir)
    cols, rows = summary_rows(rep)
    t = Table(title=f"codesign optimize {config.run.name} ({args.method}; kept: {out['kept']})")
    t.add_column("")
    for c in cols:
        t.add_column(c.replace("_", " "), justify="right")
    for r in rows:
        t.add_row(*r)
    console.print(t)
    for line in verdict_lines(rep):
        console.print(line, markup=False)
    console.print(f"total {rep['seconds']['total']:.1f} s; wrote {', '.join(map(str, paths[:-1]))} and {paths[-1]}")
    return 0
