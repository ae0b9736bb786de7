"""``codesign pareto``: non-dominated candidates of a sweep, hypervolume, plots and tables."""

from __future__ import annotations

import argparse

from ._common import finite_float

EPILOG = """\
examples:
  codesign pareto results/screen_small                       # objectives from the config's [task]
  codesign pareto results/screen_small --objectives gravity_torque_norm,z_com0 --maximize z_com0
  codesign pareto results/screen_small --objectives robot_mass,gravity_torque_norm,z_com0 \\
      --maximize z_com0 --out fronts/mass_torque_com

Each objective is minimized unless named in --maximize. Writes front.parquet,
front.csv and front.png to --out (default RESULTS/pareto/).
"""


def _names(text: str) -> list[str]:
    return [t.strip() for t in text.split(",") if t.strip()]


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "pareto",
        help="Pareto front (non-dominated candidates), hypervolume and plots of a sweep's results",
        description="Find the non-dominated candidates of a finished sweep over chosen objective columns, "
        "print them with the front's hypervolume, and write the front as Parquet, CSV and PNG.",
        epilog=EPILOG,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("results", metavar="RESULTS", help="results folder of a sweep (results/<name>)")
    p.add_argument(
        "--objectives",
        type=_names,
        default=None,
        metavar="A,B[,C]",
        help="objective columns (default: task.objectives of the sweep's config)",
    )
    p.add_argument(
        "--maximize",
        type=_names,
        default=None,
        metavar="C",
        help="objectives to maximize (default: task.maximize when --objectives is not given)",
    )
    p.add_argument(
        "--ref",
        type=lambda s: [finite_float(v) for v in _names(s)],
        default=None,
        metavar="X,Y[,Z]",
        help="hypervolume reference point (default: 10%% beyond the worst value of each objective)",
    )
    p.add_argument("--out", default=None, metavar="DIR", help="output folder (default: RESULTS/pareto)")
    p.add_argument("--no-plot", action="store_true", help="skip the PNG")
    p.add_argument("--show", type=int, default=15, metavar="K", help="rows of the front to print (default 15)")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from rich.table import Table

    from ..columns import column_label
    from ..pareto import analyze
    from ..sweep.results import results_config
    from ._common import console as wide_console

    objectives, maximize = args.objectives, args.maximize
    if objectives is None:
        task = results_config(args.results).task
        objectives = list(task.objectives)
        maximize = list(task.maximize) if maximize is None else maximize
    res = analyze(args.results, objectives, maximize or [], out=args.out, ref=args.ref, plot=not args.no_plot)
    front = res["front"]
    console = wide_console()
    t = Table(title=f"Pareto front: {len(front)} of {res['n_candidates']} candidates")
    cols = ["candidate", *objectives, "crowding"]
    for c in cols:
        label = column_label(c, c in (maximize or [])) if c in objectives else c
        t.add_column(label, justify="right")
    for _, row in front.head(args.show).iterrows():
        t.add_row(*[str(int(row[c])) if c == "candidate" else f"{row[c]:.5g}" for c in cols])
    console.print(t)
    console.print(
        f"hypervolume {res['hypervolume']:.6g}: the volume of objective space the front dominates, up to the reference "
        f"point ({', '.join(f'{v:.4g}' for v in res['reference'])}; "
        + ("--ref" if args.ref else "10% beyond the worst candidate")
        + "); larger is better, in the product of the objectives' units; it compares fronts of the same objectives"
    )
    console.print("crowding: the distance to the neighbours on the front (larger: a more isolated trade-off)")
    if res["n_excluded"]:
        console.print(f"{res['n_excluded']} candidates with non-finite objectives were left out")
    for f in res["files"]:
        console.print(f"wrote {f}")
    return 0
