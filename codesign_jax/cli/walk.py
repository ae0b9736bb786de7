"""``codesign walk``: walk designs in MJX with one gait, or search the gait limits, and print a table."""

from __future__ import annotations

import argparse

from ._common import DefaultsFormatter, add_reference_dir, finite_float, positive_int


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "walk",
        help="simulate walking of designs in MuJoCo MJX and print the walking metrics",
        description="Walk designs (length multipliers of the default robot) with the DCM walking controller in MJX. "
        "With --search, simulate a grid of gaits and report the largest step length and shortest step duration that walk.",
        formatter_class=DefaultsFormatter,
    )
    p.add_argument(
        "--design",
        action="append",
        default=None,
        help="'original', 'C' (needs --reference-dir) or comma-separated multipliers; repeatable",
    )
    add_reference_dir(p, "robot/model_C.urdf for --design C")
    p.add_argument("--step-length", type=finite_float, default=0.15, help="m, distance between consecutive footholds")
    p.add_argument("--step-duration", type=finite_float, default=1.0, help="s per step")
    p.add_argument("--steps", type=positive_int, default=6, help="number of steps (the last closes the feet)")
    p.add_argument("--search", action="store_true", help="search the gait limits over --lengths x --durations")
    p.add_argument("--lengths", default="0.1,0.15,0.2,0.25,0.3,0.35,0.4", help="step lengths of the search (m)")
    p.add_argument("--durations", default="1.0,0.9,0.8,0.7,0.6,0.5", help="step durations of the search (s)")
    p.add_argument(
        "--lower", type=finite_float, default=0.6, help="lower bound of the multipliers (design C's root_link is 0.58)"
    )
    p.add_argument("--upper", type=finite_float, default=1.8, help="upper bound of the multipliers")
    p.add_argument(
        "--chunk",
        type=positive_int,
        default=None,
        help="rollouts per compiled call (default: all at once; smaller bounds memory)",
    )
    p.add_argument("--out", default=None, help="write the results as JSON here")
    p.set_defaults(func=run)


def designs_from_args(design_space, names, reference_dir):
    """(labels, (N, n) array) from --design values, each checked against ``design_space`` and its bounds."""
    import numpy as np

    from ._common import parse_design

    names = names or ["original"]
    rows = [parse_design(name, design_space, allow_c=True, reference_dir=reference_dir) for name in names]
    return list(names), np.stack(rows)


def run(args: argparse.Namespace) -> int:
    import dataclasses
    import json

    import numpy as np
    from rich.table import Table

    from ._common import check_bounds, check_number, console, parse_numbers, stage_logger

    log = stage_logger("walk")
    from ..robots import stickbot_design_space

    # Every input is checked before MJX is imported or anything compiles.
    check_bounds(args.lower, args.upper)
    ds = stickbot_design_space(lower=args.lower, upper=args.upper)
    labels, designs = designs_from_args(ds, args.design, args.reference_dir)
    if args.search:
        lengths = np.array(parse_numbers(args.lengths, "--lengths"))
        durations = np.array(parse_numbers(args.durations, "--durations"))
    else:
        check_number(args.step_length, "--step-length")
        check_number(args.step_duration, "--step-duration")
    from ..walking import WalkConfig, gait_search, walk_candidates

    log("inputs checked; MJX imported")

    cfg = WalkConfig()
    cfg = dataclasses.replace(cfg, gait=dataclasses.replace(cfg.gait, n_steps=args.steps))
    out = console()
    if args.search:
        res = gait_search(ds, designs, lengths, durations, cfg, chunk=args.chunk, log=log)
        table = Table(title=f"gait limits ({args.steps} steps)")
        table.add_column("design")
        table.add_column(f"max step length (m) at T = {res['durations'][0]:.2f} s")
        table.add_column(f"min step duration (s) at L = {res['lengths'][0]:.2f} m")
        for i, label in enumerate(labels):
            table.add_row(label, f"{res['max_step_length'][i, 0]:.2f}", f"{res['min_step_duration'][i, 0]:.2f}")
        out.print(table)
    else:
        res = walk_candidates(
            ds, designs, {"step_length": args.step_length, "step_duration": args.step_duration}, cfg, chunk=args.chunk,
            log=log,
        )  # fmt: skip
        table = Table(title=f"walking L = {args.step_length} m, T = {args.step_duration} s, {args.steps} steps")
        for c in (
            "design",
            "walks",
            "distance (m)",
            "planned (m)",
            "CoM RMS (m)",
            "foot err (m)",
            "mean |tau| (N m)",
            "peak |tau| (N m)",
            "J/m",
        ):
            table.add_column(c)
        for i, label in enumerate(labels):
            table.add_row(
                label, str(bool(res["walks"][i])), f"{res['distance'][i]:.3f}", f"{res['planned_distance'][i]:.3f}",
                f"{res['com_rms'][i]:.3f}", f"{res['foot_error'][i]:.3f}", f"{res['torque_mean'][i]:.1f}",
                f"{res['torque_peak'][i]:.1f}", f"{res['energy_per_m'][i]:.0f}",
            )  # fmt: skip
        out.print(table)
    if args.out:
        import sys

        payload = {"labels": labels, **{k: np.asarray(v).tolist() for k, v in res.items()}}
        payload["command"] = " ".join(["codesign walk", *sys.argv[2:]])
        with open(args.out, "w") as f:
            json.dump(payload, f, indent=1)
        out.print(f"wrote {args.out}")
    return 0
