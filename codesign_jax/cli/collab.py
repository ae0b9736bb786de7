"""``codesign collab``: simulate collaborative lifting of a design with a human in MJX; optionally search the gains."""

from __future__ import annotations

import argparse
import dataclasses

from ._common import DefaultsFormatter, add_output, add_reference_dir, finite_float, positive_int

PAPER = {
    "tracking_mean": 0.0084,
    "tracking_max_mean": 0.0339,
    "l5s1_peak": {"0": (43.95, 24.88), "1": (50.66, 25.77), "2": (44.88, 31.82)},
}


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "collab",
        help="simulate human-robot collaborative lifting (MJX) and compare the human's L5-S1 torque with/without the robot",
        description="Plan the robot's range ends with the posture solver, simulate the psi-following controller with "
        "the human's hands as a driven partner, and report tracking error and the human's L5-S1 torque with and "
        "without the robot for each payload. With --optimize-gains, search the controller gains (genetic search).",
        formatter_class=DefaultsFormatter,
    )
    p.add_argument("--design", default="original", help="'original' or 8 comma-separated length multipliers")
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
    p.add_argument("--low", type=finite_float, default=0.8, help="low end of the collaboration range (load height, m)")
    p.add_argument("--high", type=finite_float, default=1.2, help="high end of the collaboration range (m)")
    p.add_argument("--top", type=finite_float, default=1.15, help="load height at the top of the human's motion (m)")
    p.add_argument("--speeds", default="0.1,0.2", help="peak hand speeds of the motions (m/s)")
    p.add_argument("--payloads", default="0,1,2", help="payloads added to the box (kg)")
    p.add_argument("--box-mass", type=finite_float, default=5.0, help="empty box mass (kg)")
    p.add_argument("--cycles", type=finite_float, default=1.0, help="up/down cycles per motion")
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
    add_output(p, "collab", "results/collab", "JSON and Markdown report")
    p.set_defaults(func=run, force_x64=True)  # the posture solver and the statics run in float64


def run(args: argparse.Namespace) -> int:
    import json
    import time

    import numpy as np
    from rich.table import Table

    from ..bench._common import device_name
    from ..collab import CollabError, Gains, HeightRange, motions, prepare, rollout_metrics, simulate
    from ..collab.metrics import summary
    from ..collab.report import render as render_report
    from ..collab.sim import motion_duration
    from ..errors import ConfigError
    from ..robots import box_load, generate_human, reference_human, stickbot, stickbot_design_space
    from ._common import check_number, console, output_dir, parse_design, parse_numbers, stage_logger

    out_console = console()
    log = stage_logger("collab")
    dest = output_dir(args)  # checked before the work: a run without --out never replaces committed results
    # Every input is checked before the planner compiles (minutes): same messages as the other commands.
    ds = stickbot_design_space()
    design = parse_design(args.design, ds, check_bounds=False)
    for flag in ("human_height", "human_mass", "box_mass", "cycles", "threshold", "top", "k_psi"):
        if getattr(args, flag) is not None:
            check_number(getattr(args, flag), "--" + flag.replace("_", "-"))
    choice = resolve_human(args)
    for flag in ("kp_scale", "kd_scale", "k_i"):
        check_number(getattr(args, flag), "--" + flag.replace("_", "-"), strict=False)
    speeds = parse_numbers(args.speeds, "--speeds")
    payloads = parse_numbers(args.payloads, "--payloads", strict=False)
    try:
        height_range = HeightRange(args.low, args.high)
    except CollabError as e:
        raise ConfigError(f"--low {args.low:g} / --high {args.high:g}: {e}") from None
    sp, pl = np.meshgrid(speeds, payloads, indexing="ij")
    mo = motions(args.top, sp.ravel(), pl.ravel(), args.cycles)
    robot = stickbot() if args.design == "original" else ds.apply_model(design)
    if choice.subject is not None:
        human, hlabel = reference_human(choice.subject, reference_dir=args.reference_dir), choice.label
    else:
        human, hlabel = generate_human(*choice.generated), choice.label
    log(f"human: {choice.note}")
    paper = PAPER if choice.subject == PAPER_SUBJECT else None  # the paper's figures are subject 04's
    box = box_load(mass=args.box_mass)
    from ..progress import long_step

    t0 = time.perf_counter()
    key = f"collab-plan:{np.round(design, 6).tolist()}:{hlabel}:{args.low}:{args.high}:{args.plan_robot_only}"
    with long_step(
        f"planning the range ends {args.low}-{args.high} m and the human's postures (compile included)", log, key=key
    ):
        prep = prepare(robot, box, [human], height_range, plan_with_human=not args.plan_robot_only)
    plan_s = time.perf_counter() - t0
    log(f"planned in {plan_s:.1f} s")
    start = float(prep.plans[0].heights[0])
    duration = max(motion_duration(start, args.top, s, args.cycles) for s in speeds) + 0.5
    gains = Gains(*(np.asarray(v, float) for v in (args.k_psi, args.kp_scale, args.kd_scale, args.k_i, 0.0, 1.0)))
    search = None
    if args.optimize_gains:
        from ..collab.optimize import optimize_gains
        from ..optim.genetic import GeneticSettings

        res = optimize_gains(
            prep, mo, duration=duration, progress=True,
            settings=GeneticSettings(population=args.population, generations=args.generations),
        )  # fmt: skip
        gains = Gains(*res.best)
        search = {"best": res.best.tolist(), "fitness": res.best_fitness, "history": res.history.tolist(),
                  "evaluations": res.evaluations, "seconds": res.seconds}  # fmt: skip
    t0 = time.perf_counter()
    with long_step(
        f"{len(sp.ravel())} rollout(s) of {duration:.1f} s", log, key=f"collab-sim:{len(sp.ravel())}:{duration:.3f}"
    ):
        out = simulate(prep, gains, mo, duration=duration, log=log)
    sim_s = time.perf_counter() - t0
    m = {k: np.asarray(v) for k, v in rollout_metrics(out, args.threshold).items()}
    table = Table(title=f"collaborative lifting: design {args.design}, human {hlabel}, range {args.low}-{args.high} m")
    for c in ("speed m/s", "payload kg", "track mean m", "track max m", "L5-S1 peak alone", "L5-S1 peak with robot",
              "L5-S1 mean alone", "L5-S1 mean with", "robot |tau| mean", "high stress with",
              *(("paper peak alone→with",) if paper else ())):  # fmt: skip
        table.add_column(c)
    rows = []
    for i, (s, p) in enumerate(zip(sp.ravel(), pl.ravel())):
        ref = paper["l5s1_peak"].get(f"{p:g}") if paper else None
        table.add_row(
            f"{s:g}", f"{p:g}", f"{m['tracking_mean'][i]:.4f}", f"{m['tracking_max'][i]:.4f}",
            f"{m['l5s1_peak_without'][i]:.1f}", f"{m['l5s1_peak_with'][i]:.1f}", f"{m['l5s1_mean_without'][i]:.1f}",
            f"{m['l5s1_mean_with'][i]:.1f}", f"{m['robot_torque_mean'][i]:.1f}",
            f"{100 * m['high_stress_fraction_with'][i]:.0f} %", *((f"{ref[0]}→{ref[1]}" if ref else "",) if paper else ()),
        )  # fmt: skip
        rows.append({"speed": float(s), "payload": float(p), **{k: v[i].tolist() for k, v in m.items() if v.ndim == 1}})
    out_console.print(table)
    versus = (lambda v: f" (paper {v})") if paper else (lambda v: "")  # noqa: E731
    out_console.print(
        f"mean tracking error {np.mean(m['tracking_mean']):.4f} m{versus(PAPER['tracking_mean'])}, mean max "
        f"{np.mean(m['tracking_max']):.4f} m{versus(PAPER['tracking_max_mean'])}; plan {plan_s:.1f} s, "
        f"simulation {sim_s:.1f} s"
    )
    if not paper:
        out_console.print(
            f"not compared with the paper: its figures are of subject {PAPER_SUBJECT:02d}, this human is {hlabel}"
        )
    dest.mkdir(parents=True, exist_ok=True)
    plan = prep.plans[0]
    payload = {
        "design": args.design, "multipliers": np.asarray(design).tolist(), "human": hlabel,
        "range": [args.low, args.high], "planned_hand_heights": np.asarray(plan.hand_heights).tolist(),
        "top": args.top, "box_mass": args.box_mass, "cycles": args.cycles, "duration_s": duration,
        "gains": dict(zip(("k_psi", "kp_scale", "kd_scale", "k_i", "psi_lo", "psi_hi"),
                          (float(np.asarray(g)) for g in gains))),
        "sim": {k: getattr(prep.cfg, k) for k in prep.cfg.__dataclass_fields__},
        "threshold": args.threshold, "rollouts": rows, "summary": summary({k: v for k, v in m.items()}),
        "search": search, "paper": paper, "plan_s": plan_s, "simulate_s": sim_s, "device": device_name(),
        "command": " ".join(["codesign collab", *_argv()]),
    }  # fmt: skip
    name = "collab_gain_search" if args.optimize_gains else "collab"
    (dest / f"{name}.json").write_text(json.dumps(payload, indent=1))
    (dest / f"{name}.md").write_text(render_report(payload))
    out_console.print(f"wrote {dest / name}.json and .md")
    return 0


#: The paper's human (its collaboration figures are this subject's).
PAPER_SUBJECT = 4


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
        label = f"subject {PAPER_SUBJECT:02d}"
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
