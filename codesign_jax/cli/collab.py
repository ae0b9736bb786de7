"""``codesign collab``: simulate collaborative lifting of a design with a human in MJX; optionally search the gains."""

from __future__ import annotations

import argparse

from ._common import add_reference_dir, positive_int


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "collab",
        help="simulate human-robot collaborative lifting (MJX) and compare the human's L5-S1 torque with/without the robot",
        description="Plan the robot's range ends with the posture solver, simulate the psi-following controller with "
        "the human's hands as a driven partner, and compare the human's peak L5-S1 torque lifting the box alone "
        "(the same for every design) with the peak with each design, per speed and payload; rollouts where the "
        "robot makes it worse are flagged. With --optimize-gains, search each design's gains first (batched).",
    )
    p.add_argument(
        "--design",
        action="append",
        default=None,
        help="'original', 'C' (model_C.urdf as built, from the reference folder) or 8 comma-separated length "
        "multipliers; repeat to compare several designs in one batch (default: original)",
    )
    p.add_argument("--human-height", type=float, default=1.82, help="m (generated human)")
    p.add_argument("--human-mass", type=float, default=72.7, help="kg (generated human)")
    add_reference_dir(p, "human/ for --subject")
    p.add_argument(
        "--subject",
        type=int,
        default=None,
        help="use reference subject N (1-8) instead of the generated human (default with --reference-dir: 4)",
    )
    p.add_argument(
        "--subjects",
        default=None,
        help="compare over several reference subjects, e.g. '1-8' or '2,4' (needs the reference folder)",
    )
    p.add_argument(
        "--effort",
        default="torque",
        choices=("torque", "strength", "discomfort"),
        help="the human's effort model: how it picks its own posture, alone and with the robot (default: torque)",
    )
    p.add_argument("--low", type=float, default=0.8, help="low end of the collaboration range (load height, m)")
    p.add_argument("--high", type=float, default=1.2, help="high end of the collaboration range (m)")
    p.add_argument("--top", type=float, default=1.15, help="load height at the top of the human's motion (m)")
    p.add_argument("--speeds", default="0.1,0.2", help="peak hand speeds of the motions (m/s)")
    p.add_argument("--payloads", default="0,1,2", help="payloads added to the box (kg)")
    p.add_argument("--box-mass", type=float, default=5.0, help="empty box mass (kg)")
    p.add_argument(
        "--cycles", type=float, default=0.5, help="up/down cycles per motion (default 0.5: the lift up, then hold)"
    )
    p.add_argument("--threshold", type=float, default=30.0, help="L5-S1 high-stress threshold (N m)")
    p.add_argument("--k-psi", type=float, default=10.0, help="hand-height following gain (1/s)")
    p.add_argument(
        "--kp-scale", type=float, default=1.0, help="scale of the robot's joint stiffness gains (1 = the defaults)"
    )
    p.add_argument(
        "--kd-scale", type=float, default=1.0, help="scale of the robot's joint damping gains (1 = the defaults)"
    )
    p.add_argument("--k-i", type=float, default=0.5, help="integral gain relative to the stiffness (1/s)")
    p.add_argument("--plan-robot-only", action="store_true", help="plan the range ends without the human's cost")
    p.add_argument("--optimize-gains", action="store_true", help="genetic search of the gains")
    p.add_argument(
        "--population", type=positive_int, default=8, help="gain search: gain vectors per generation (default 8)"
    )
    p.add_argument("--generations", type=positive_int, default=4, help="gain search: generations (default 4)")
    p.add_argument(
        "--search-cycles",
        type=float,
        default=0.5,
        help="gain search: cycles of each motion it simulates (default 0.5: the lift up; the comparison runs --cycles)",
    )
    p.add_argument("--out", default="results/collab", help="output folder (JSON)")
    p.set_defaults(func=run, force_x64=True)  # the posture solver and the statics run in float64


def run(args: argparse.Namespace) -> int:
    import json
    from pathlib import Path

    import numpy as np

    from ..collab import CollabError, Gains, HeightRange, collab_design
    from ..collab.pipeline import Study, run_study
    from ..collab.report import plot_traces, render
    from ..errors import ConfigError
    from ..robots import box_load, generate_human, reference_human, stickbot_design_space
    from ._common import check_number, parse_design, parse_numbers, stage_logger

    log = stage_logger("collab")
    # Every input is checked before the planner compiles (minutes): same messages as the other commands.
    names = args.design or ["original"]
    ds = stickbot_design_space()
    for name in names:
        if name not in ("original", "C"):
            parse_design(name, ds, check_bounds=False)
    for flag in ("human_height", "human_mass", "box_mass", "cycles", "threshold", "top", "k_psi", "search_cycles"):
        check_number(getattr(args, flag), "--" + flag.replace("_", "-"))
    for flag in ("kp_scale", "kd_scale", "k_i"):
        check_number(getattr(args, flag), "--" + flag.replace("_", "-"), strict=False)
    speeds = parse_numbers(args.speeds, "--speeds")
    payloads = parse_numbers(args.payloads, "--payloads", strict=False)
    try:
        height_range = HeightRange(args.low, args.high)
    except CollabError as e:
        raise ConfigError(f"--low {args.low:g} / --high {args.high:g}: {e}") from None
    try:
        designs = {name if len(name) < 20 else f"design {i + 1}": collab_design(name, args.reference_dir) for i, name in enumerate(names)}  # fmt: skip
    except CollabError as e:
        raise ConfigError(f"--design: {e}") from None
    if args.subjects is not None:
        subjects = _subjects(args.subjects)
        humans = {f"subject {n:02d}": reference_human(n, reference_dir=args.reference_dir) for n in subjects}
    elif args.reference_dir is not None or args.subject is not None:
        subject = 4 if args.subject is None else args.subject
        humans = {f"subject {subject:02d}": reference_human(subject, reference_dir=args.reference_dir)}
    else:
        label = f"{args.human_height} m, {args.human_mass} kg"
        humans = {label: generate_human(args.human_height, args.human_mass)}
        log(f"human: generated, {label} (--subject N uses a reference subject instead)")
    study = Study(
        heights=height_range, top=args.top, speeds=tuple(speeds), payloads=tuple(payloads), cycles=args.cycles,
        box_mass=args.box_mass, effort=args.effort, threshold=args.threshold, plan_with_human=not args.plan_robot_only,
    )  # fmt: skip
    gains = Gains(*(np.asarray(v, float) for v in (args.k_psi, args.kp_scale, args.kd_scale, args.k_i, 0.0, 1.0)))
    search = None
    if args.optimize_gains:
        from ..optim.genetic import GeneticSettings

        search = GeneticSettings(population=args.population, generations=args.generations)
    payload = run_study(
        study, designs, humans, box_load(mass=args.box_mass), gains=gains, search=search,
        search_cycles=args.search_cycles, log=log,
    )  # fmt: skip
    payload["command"] = " ".join(["codesign collab", *_argv()])
    _print(payload)
    if args.out:
        outdir = Path(args.out)
        outdir.mkdir(parents=True, exist_ok=True)
        payload["figure"] = "traces.png"
        payload["render_command"] = f"python -m codesign_jax.reports {outdir / 'README.md'}"
        (outdir / "collab.json").write_text(json.dumps(payload, indent=1))
        (outdir / "README.md").write_text(render(payload))
        plot_traces(payload, outdir / "traces.png")
        print(f"wrote {outdir}/collab.json, README.md and traces.png")
    return 0


def _subjects(text: str) -> list[int]:
    """'1-8' or '2,4' -> subject numbers (1 to 8)."""
    from ..errors import ConfigError

    try:
        if "-" in text:
            a, b = (int(v) for v in text.split("-"))
            out = list(range(a, b + 1))
        else:
            out = [int(v) for v in text.split(",")]
    except ValueError:
        raise ConfigError(f"--subjects '{text}': expected a range like 1-8 or a list like 2,4") from None
    if not out or min(out) < 1 or max(out) > 8:
        raise ConfigError(f"--subjects '{text}': subjects are numbered 1 to 8")
    return out


def _print(payload: dict) -> None:
    """The comparison table, and every rollout where the robot makes the human's peak worse than alone."""
    from rich.table import Table

    from ._common import console

    c = payload["comparison"]
    out = console()
    table = Table(title=f"human peak L5-S1 alone vs with the robot: {', '.join(c['humans'])}")
    for col in (
        "design",
        "human",
        "speed m/s",
        "payload kg",
        "alone N m",
        "with robot N m",
        "change",
        "track mean m",
        "",
    ):
        table.add_column(col)
    for r in c["rollouts"]:
        table.add_row(
            r["design"], r["human"], f"{r['speed']:g}", f"{r['payload']:g}", f"{r['l5s1_peak_without']:.1f}",
            f"{r['l5s1_peak_with']:.1f}", f"{r['l5s1_change']:+.1f} ({100 * r['l5s1_change_fraction']:+.0f} %)",
            f"{r['tracking_mean']:.4f}", "[bold red]WORSE[/]" if r["worse"] else "",
        )  # fmt: skip
    out.print(table)
    worse = [r for r in c["rollouts"] if r["worse"]]
    for r in worse:
        out.print(
            f"[bold red]worse than alone[/]: {r['design']}, {r['human']}, {r['speed']:g} m/s, {r['payload']:g} kg: "
            f"{r['l5s1_peak_without']:.1f} -> {r['l5s1_peak_with']:.1f} N m"
        )
    if not worse:
        out.print("no rollout where the robot makes the human's peak L5-S1 worse than alone")
    t = payload["timings"]
    out.print("times: " + ", ".join(f"{k} {v:.1f} s" for k, v in t.items()))


def _argv() -> list[str]:
    import sys

    return sys.argv[2:] if len(sys.argv) > 2 else []
