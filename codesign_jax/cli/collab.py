"""``codesign collab``: simulate collaborative lifting of a design with a human in MJX; optionally search the gains."""

from __future__ import annotations

import argparse
import dataclasses

from ._common import DefaultsFormatter, add_output, add_reference_dir, finite_float, positive_int


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "collab",
        help="simulate human-robot collaborative lifting (MJX) and compare the human's L5-S1 torque with/without the robot",
        description="Plan the robot's range ends with the posture solver, simulate the psi-following controller with "
        "the human's hands as a driven partner, and compare the human's peak L5-S1 torque lifting the box alone "
        "(the same for every design) with the peak with each design, per speed and payload; rollouts where the "
        "robot makes it worse are flagged. With --optimize-gains, search each design's gains first (batched).",
        formatter_class=DefaultsFormatter,
    )
    p.add_argument(
        "--design",
        action="append",
        default=None,
        help="'original', 'C' (model_C.urdf as built, from the reference folder) or 8 comma-separated length "
        "multipliers; repeat to compare several designs in one batch (default: original)",
    )
    p.add_argument(
        "--human-height",
        type=finite_float,
        default=None,
        help="m: a generated human of this height (default 1.82, subject 04's, where no reference subject is used)",
    )
    p.add_argument(
        "--human-mass",
        type=finite_float,
        default=None,
        help="kg: a generated human of this mass (default 72.7, subject 04's, where no reference subject is used)",
    )
    add_reference_dir(p, "human/ for the reference subjects")
    p.add_argument(
        "--subject",
        type=int,
        default=None,
        help="reference subject N (1-8); default: subject 04 (the paper's) where the reference folder is found, "
        "else a generated human of its height and mass. The paper's figures are shown only for subject 04",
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
    p.add_argument("--low", type=finite_float, default=0.8, help="low end of the collaboration range (load height, m)")
    p.add_argument("--high", type=finite_float, default=1.2, help="high end of the collaboration range (m)")
    p.add_argument("--top", type=finite_float, default=1.15, help="load height at the top of the human's motion (m)")
    p.add_argument("--speeds", default="0.1,0.2", help="peak hand speeds of the motions (m/s)")
    p.add_argument("--payloads", default="0,1,2", help="payloads added to the box (kg)")
    p.add_argument("--box-mass", type=finite_float, default=5.0, help="empty box mass (kg)")
    p.add_argument(
        "--cycles",
        type=finite_float,
        default=0.5,
        help="up/down cycles per motion (default 0.5: the lift up, then hold)",
    )
    p.add_argument("--threshold", type=finite_float, default=30.0, help="L5-S1 high-stress threshold (N m)")
    p.add_argument("--k-psi", type=finite_float, default=10.0, help="hand-height following gain (1/s)")
    p.add_argument(
        "--kp-scale",
        type=finite_float,
        default=1.0,
        help="scale of the robot's joint stiffness gains (1 = the defaults)",
    )
    p.add_argument(
        "--kd-scale", type=finite_float, default=1.0, help="scale of the robot's joint damping gains (1 = the defaults)"
    )
    p.add_argument("--k-i", type=finite_float, default=0.5, help="integral gain relative to the stiffness (1/s)")
    p.add_argument("--plan-robot-only", action="store_true", help="plan the range ends without the human's cost")
    p.add_argument("--optimize-gains", action="store_true", help="genetic search of the gains")
    p.add_argument(
        "--population", type=positive_int, default=8, help="gain search: gain vectors per generation (default 8)"
    )
    p.add_argument("--generations", type=positive_int, default=4, help="gain search: generations (default 4)")
    p.add_argument(
        "--search-cycles",
        type=finite_float,
        default=0.5,
        help="gain search: cycles of each motion it simulates (default 0.5: the lift up; the comparison runs --cycles)",
    )
    add_output(p, "collab", "results/collab", "JSON, Markdown report and traces figure")
    p.set_defaults(func=run, force_x64=True)  # the posture solver and the statics run in float64


def run(args: argparse.Namespace) -> int:
    import json

    import numpy as np

    from ..collab import CollabError, Gains, HeightRange, collab_design
    from ..collab.pipeline import Study, run_study
    from ..collab.report import plot_traces, render
    from ..errors import ConfigError
    from ..robots import box_load, generate_human, reference_human, stickbot_design_space
    from ._common import check_number, output_dir, parse_design, parse_numbers, stage_logger

    log = stage_logger("collab")
    dest = output_dir(args)  # checked before the work: a run without --out never replaces committed results
    # Every input is checked before the planner compiles (minutes): same messages as the other commands.
    names = args.design or ["original"]
    ds = stickbot_design_space()
    for name in names:
        if name not in ("original", "C"):
            parse_design(name, ds, check_bounds=False)
    for flag in ("human_height", "human_mass", "box_mass", "cycles", "threshold", "top", "k_psi", "search_cycles"):
        if getattr(args, flag) is not None:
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
        if args.subject is not None or args.human_height is not None or args.human_mass is not None:
            raise ConfigError("give --subjects, --subject N or --human-height/--human-mass, not several")
        subjects = _subjects(args.subjects)
        humans = {f"subject {n:02d}": reference_human(n, reference_dir=args.reference_dir) for n in subjects}
        log(f"humans: reference subjects {', '.join(f'{n:02d}' for n in subjects)}")
    else:
        choice = resolve_human(args)
        if choice.subject is not None:
            humans = {choice.label: reference_human(choice.subject, reference_dir=args.reference_dir)}
        else:
            humans = {choice.label: generate_human(*choice.generated)}
        log(f"human: {choice.note}")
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
    dest.mkdir(parents=True, exist_ok=True)
    payload["figure"] = "traces.png"
    payload["render_command"] = f"python -m codesign_jax.reports {(dest / 'README.md').as_posix()}"
    (dest / "collab.json").write_text(json.dumps(payload, indent=1))
    (dest / "README.md").write_text(render(payload))
    plot_traces(payload, dest / "traces.png")
    print(f"wrote {dest}/collab.json, README.md and traces.png")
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


@dataclasses.dataclass(frozen=True)
class HumanChoice:
    """The human of a collab run: a reference subject, or a generated (height m, mass kg)."""

    subject: int | None
    generated: tuple[float, float] | None
    label: str
    note: str


def resolve_human(args: argparse.Namespace) -> HumanChoice:
    """The human of ``args``, found the way every command finds reference models (docs/cli.md).

    --human-height/--human-mass: a generated human; --subject N: reference subject N (its file
    required); neither: subject 04 where the reference folder is found, else a generated human of
    subject 04's height and mass (said so).
    """
    from ..collab.compare import PAPER_SUBJECT, paper_human_label
    from ..errors import ConfigError
    from ..reference import find_reference_dir, part_dir
    from ..robots.human import REFERENCE_SUBJECTS

    generated = args.human_height is not None or args.human_mass is not None
    if generated and args.subject is not None:
        raise ConfigError("give --subject N or --human-height/--human-mass, not both")
    s04 = REFERENCE_SUBJECTS[PAPER_SUBJECT]
    if generated:
        h = s04.height_m if args.human_height is None else args.human_height
        kg = s04.mass_kg if args.human_mass is None else args.human_mass
        label = f"{h:g} m, {kg:g} kg"
        return HumanChoice(None, (h, kg), label, f"generated, {label}")
    if args.subject is not None:
        if args.subject not in REFERENCE_SUBJECTS:
            raise ConfigError(f"--subject must be a reference subject 1..8, got {args.subject}")
        return HumanChoice(args.subject, None, f"subject {args.subject:02d}", f"reference subject {args.subject:02d}")
    root = find_reference_dir(args.reference_dir, need="human")
    if root is not None and (part_dir(root, "human") / f"humanSubject{PAPER_SUBJECT:02d}_48dof.urdf").is_file():
        label = paper_human_label()
        return HumanChoice(PAPER_SUBJECT, None, label, f"reference {label} (the paper's), from {root}")
    label = f"{s04.height_m:g} m, {s04.mass_kg:g} kg"
    note = (
        f"generated, {label} (subject {PAPER_SUBJECT:02d}'s height and mass): no reference folder found "
        "(--reference-dir DIR); the paper's figures are not shown, they are of the reference subject"
    )
    return HumanChoice(None, (s04.height_m, s04.mass_kg), label, note)


def _argv() -> list[str]:
    import sys

    return sys.argv[2:] if len(sys.argv) > 2 else []
