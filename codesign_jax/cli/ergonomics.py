"""``codesign ergonomics``: the human-only L5-S1 profile against hand height (the paper's Appendix B)."""

from __future__ import annotations

import argparse
import dataclasses

from ._common import finite_float

EPILOG = """\
examples:
  codesign ergonomics                                          # sweeps/ergonomics_profile.toml
  codesign ergonomics --reference-dir ../shared/reference      # the 8 reference subjects
  codesign ergonomics --load-mass 10 --heights 0.6:1.4:0.1     # carrying 10 kg, fewer heights
  codesign ergonomics --effort discomfort                      # another human effort model
  codesign ergonomics --preset paper --reference-dir ../shared/reference   # the paper's setup
  codesign ergonomics --render-table results/ergonomics        # table of committed profiles

Setup (docs/ergonomics.md): --preset default|paper, then [ergonomics] keys of the
configuration, then the flags below override one another in that order.

Humans: the configuration's reference subjects when their files are found
(--reference-dir or $CODESIGN_REFERENCE_DIR); otherwise generated humans of the
same subjects' height and mass, and the output says so. Writes profile.png,
profile.csv (one row per human x height: L5-S1 torque, normalized profile,
mean and std across humans) and profile.json to runs/ergonomics/ (git-ignored) or --out.
"""

DEFAULT_CONFIG = "sweeps/ergonomics_profile.toml"


def parse_heights(text: str) -> list[float]:
    """``a:b:step`` (inclusive range, a <= b) or comma-separated heights (m), each positive and finite.

    Raises:
        ConfigError: naming the value at fault; it is also an ``argparse.ArgumentTypeError``,
            so that argparse prints the message itself rather than "invalid ... value".
    """
    import math

    from ..errors import ConfigError

    class HeightsError(ConfigError, argparse.ArgumentTypeError):
        pass

    def fail(why: str):
        return HeightsError(f"--heights '{text}': {why}")

    parts = text.split(":")
    try:
        values = [float(v) for v in (parts if len(parts) > 1 else text.split(",")) if v.strip()]
    except ValueError:
        raise fail("expected start:stop:step or comma-separated numbers (m)") from None
    if len(parts) > 1:
        if len(parts) != 3 or len(values) != 3:
            raise fail("a range is start:stop:step, three numbers (m), e.g. 0.4:1.8:0.05")
        a, b, step = values
        if not all(math.isfinite(v) for v in values):
            raise fail("start, stop and step must be finite numbers")
        if step <= 0:
            raise fail(f"the step must be positive, got {step:g}")
        if b < a:
            raise fail(f"start {a:g} is above stop {b:g}; write the range from low to high, e.g. {b:g}:{a:g}:{step:g}")
        values = [round(a + i * step, 10) for i in range(int(round((b - a) / step)) + 1)]
    if not values:
        raise fail("no height given")
    bad = [v for v in values if not (math.isfinite(v) and v > 0)]
    if bad:
        raise fail(f"heights must be positive finite numbers (m), got {bad[0]:g}")
    return values


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "ergonomics",
        help="human-only lifting postures: L5-S1 torque against hand height for several humans (Appendix B)",
        description="Solve the human-only posture problem (feet flat, both hands at height h, least squared joint "
        "torques, joint limits) for every human x hand height in one batched call, and write the L5-S1 profile "
        "normalized by its maximum (mean +- std across humans) as PNG, CSV and JSON.",
        epilog=EPILOG,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument(
        "config", nargs="?", default=None, metavar="CONFIG.toml", help=f"configuration (default {DEFAULT_CONFIG})"
    )
    p.add_argument(
        "--load-mass",
        type=finite_float,
        default=None,
        metavar="KG",
        help="mass held in the hands (default: task.load_masses[0])",
    )
    p.add_argument(
        "--reference-dir", default=None, metavar="DIR", help="reference folder with human/humanSubject0N_48dof.urdf"
    )
    p.add_argument(
        "--heights", type=parse_heights, default=None, metavar="a:b:step", help="hand heights (default: task.heights)"
    )
    p.add_argument(
        "--continuation",
        type=int,
        default=None,
        metavar="N",
        help="continuation passes: each height re-solved from the best postures of the heights "
        "--continuation-offsets grid steps away, kept when better (lower costs at one more solve per problem, "
        "offset and pass; default 2, the profile's CONTINUATION_PASSES; 0 = restarts alone)",
    )
    p.add_argument(
        "--continuation-offsets",
        type=parse_offsets,
        default=None,
        metavar="O1,O2,...",
        help="grid offsets each height is re-solved from in a continuation pass "
        "(default 1,-1,2,-2,4,-4, the profile's CONTINUATION_OFFSETS)",
    )
    from ..config import ERGONOMICS_CHOICES, ERGONOMICS_PRESETS

    p.add_argument(
        "--preset",
        choices=ERGONOMICS_PRESETS,
        default=None,
        help="setup preset (default: [ergonomics] preset or default)",
    )
    helps = {
        "effort": "human effort model: torque (sum tau^2, the paper's), strength (sum (tau/tau_max)^2), "
        "discomfort (strength + deviation from the neutral posture)",
        "load": "held load: none, box (load mass split between the hands), bar (grasped light bar)",
        "hands": "hand constraint: height (each hand at h only) or separation (hands a fixed distance apart)",
        "grasp": "grasp frames: hand_com (LeftHandCOM/RightHandCOM) or wrist (LeftHand/RightHand, the paper's)",
        "height_reference": "h above the sole plane, or above the world origin with the toes at z = -0.065 m",
        "joint_limits": "joint limits of the model (urdf) or of the paper's code (paper_setup.json)",
        "start": "start posture: nominal (upright) or paper (the paper code's initial posture)",
        "search": "global (restarts + continuation + polish) or local (one solve from the start)",
    }
    for key, choices in ERGONOMICS_CHOICES.items():
        p.add_argument(f"--{key.replace('_', '-')}", choices=choices, default=None, help=helps[key])
    p.add_argument(
        "--gravity", type=finite_float, default=None, metavar="M/S2", help="gravity (default 9.81; 9.80665 standard)"
    )
    p.add_argument(
        "--render-table",
        default=None,
        metavar="DIR",
        help="solve nothing: render DIR/comparison.md from DIR/<preset>/<effort>/profile.json",
    )
    from ._common import add_output

    add_output(p, "ergonomics", None, "profile (PNG, CSV, JSON)")
    p.set_defaults(func=run)


def convergence_lines(converged, heights, names) -> list[str]:
    """Which heights have postures that did not converge, and for whom ([] when every posture converged).

    A height where no human converged is most likely out of reach (hands above the raised arms,
    or below what the joint limits allow); the line says so.
    """
    import numpy as np

    conv = np.asarray(converged, bool)  # (humans, heights)
    lines = []
    for k in np.flatnonzero(~conv.all(axis=0)):
        who = [names[i] for i in np.flatnonzero(~conv[:, k])]
        if len(who) == conv.shape[0]:
            lines.append(
                f"  {heights[k]:g} m: no posture converged for any of the {len(who)} human(s): probably out of reach"
            )
        else:
            lines.append(f"  {heights[k]:g} m: not converged for {', '.join(who)} ({len(who)} of {conv.shape[0]})")
    return lines


def parse_offsets(text: str) -> tuple[int, ...]:
    """``--continuation-offsets``: comma-separated non-zero integers."""
    try:
        offsets = tuple(int(v) for v in text.split(","))
    except ValueError:
        offsets = ()
    if not offsets or 0 in offsets:
        raise argparse.ArgumentTypeError(f"expected comma-separated non-zero integers (grid steps), got '{text}'")
    return offsets


def resolve_humans(humans, reference_dir):
    """(HumansConfig to build, note): reference subjects if their files are found, else generated ones."""
    import dataclasses
    import os

    from ..reference import ENV_VAR, find_reference_dir, part_dir

    if not humans.subjects:
        return humans, "humans as configured"
    # The one search order of every command: --reference-dir, $CODESIGN_REFERENCE_DIR, the default places.
    root = find_reference_dir(reference_dir, need="human")
    if root is not None:
        folder = part_dir(root, "human")
        if all((folder / f"humanSubject{s:02d}_48dof.urdf").is_file() for s in humans.subjects):
            # Relative to the working directory: the note is saved in profile.json, which must not name this machine.
            return humans, f"reference subjects {list(humans.subjects)} read from {os.path.relpath(folder)}"
    generated = tuple(dict.fromkeys(humans.generated + humans.subjects))
    note = (
        f"no reference subjects found (give --reference-dir or set ${ENV_VAR}): using generated humans of the "
        f"height and mass of subjects {list(humans.subjects)}"
    )
    return dataclasses.replace(humans, subjects=(), generated=generated), note


def run(args: argparse.Namespace) -> int:
    import json
    import time
    from pathlib import Path

    import numpy as np
    from rich.console import Console

    from ..config import ERGONOMICS_CHOICES, load_config
    from ..errors import ConfigError
    from ._common import output_dir

    if args.render_table:
        from ..tasks.ergonomics_report import write_comparison

        Console().print(f"wrote {write_comparison(args.render_table)}")
        return 0
    path = args.config
    if path is None:
        path = DEFAULT_CONFIG
        if not Path(path).is_file():
            raise ConfigError(
                f"no configuration given and {DEFAULT_CONFIG} not found here (run from the repository root or pass CONFIG.toml)"
            )
    config = load_config(path)
    if config.humans.count == 0:
        raise ConfigError(
            "humans: the ergonomics profile needs humans (humans.subjects, humans.generated or humans.population)"
        )
    heights = args.heights or list(config.task.heights)
    if not heights:
        raise ConfigError("task.heights: no hand heights (give task.heights or --heights)")
    load_mass = config.task.load_masses[0] if args.load_mass is None else args.load_mass
    if not load_mass >= 0:
        raise ConfigError(f"--load-mass must be >= 0 kg, got {load_mass}")
    if args.continuation is not None and args.continuation < 0:
        raise ConfigError(f"--continuation must be >= 0 passes, got {args.continuation}")
    import jax

    if config.run.precision == "float64":
        jax.config.update("jax_enable_x64", True)
    # imported after the precision is set
    from ..model import stack_models
    from ..optim.least_squares import SolverSettings
    from ..sweep.evaluators import build_humans
    from ..tasks.ergonomics import CONTINUATION_OFFSETS, CONTINUATION_PASSES, ergonomics_profile
    from ..tasks.ergonomics_setup import setup_from

    preset = args.preset or config.ergonomics.preset
    given = dict(config.ergonomics.settings)
    given.update({k: getattr(args, k) for k in (*ERGONOMICS_CHOICES, "gravity") if getattr(args, k) is not None})
    try:
        setup = setup_from(preset, **given)
    except Exception as e:
        raise ConfigError(str(e)) from None

    passes = CONTINUATION_PASSES if args.continuation is None else args.continuation

    console = Console()
    t0 = time.perf_counter()

    def log(msg: str) -> None:
        console.print(f"[dim]{time.perf_counter() - t0:7.1f} s[/dim]  {msg}")

    humans_cfg, note = resolve_humans(config.humans, args.reference_dir)
    log(f"humans: {note}")
    built = build_humans(humans_cfg, reference_dir=args.reference_dir, dtype=np.dtype(config.run.precision))
    names = tuple(label for label, _ in built)
    s = config.solver
    settings = SolverSettings.from_config(s)
    offsets = CONTINUATION_OFFSETS if args.continuation_offsets is None else args.continuation_offsets
    if setup.load == "none":
        load_mass = 0.0
    search = "one local solve" if setup.search == "local" else f"{s.restarts} restarts + continuation + polish"
    log(
        f"solving {len(names)} humans x {len(heights)} heights ({search}) in batched calls; preset {preset}, "
        f"effort {setup.effort}, load {setup.load} {load_mass:g} kg, hands {setup.hands}, grasp {setup.grasp}, "
        f"heights from the {setup.height_reference}, {setup.joint_limits} joint limits, g = {setup.gravity:g} m/s^2"
    )
    from ..progress import format_duration, long_step

    t_solve = time.perf_counter()
    first = [None]

    def on_solve(stage: str, done: int, most: int) -> None:
        # The first solve includes the compile: the rate of the later ones gives the estimate.
        elapsed = time.perf_counter() - t_solve
        if first[0] is None:
            first[0] = elapsed
            left = "the first includes the compile; the next gives the estimate"
        else:
            per = (elapsed - first[0]) / (done - 1)
            left = f"at most about {format_duration(per * (most - done))} left"
        log(f"solve {done} of at most {most} ({stage}) done after {format_duration(elapsed)}; {left}")

    key = f"ergonomics:{config.hash()}:{len(names)}x{len(heights)}:{setup.as_dict()}:{passes}:{offsets}"
    with long_step("compiling and solving", log, key=key):
        prof = ergonomics_profile(
            stack_models([m for _, m in built]),
            heights,
            names=names,
            load_mass=load_mass,
            restarts=s.restarts,
            settings=settings,
            seed=config.run.seed,
            # continuation and polish from kept postures, with the same settings: one compiled solve serves all
            continuation_passes=passes,
            continuation_settings=settings,
            continuation_offsets=offsets,
            polish_settings=settings,
            setup=setup,
            hand_separation=setup.hand_separation,
            reference_dir=args.reference_dir,
            on_solve=on_solve,
        )
    n_ok = int(prof.converged.sum())
    log(f"solved in {prof.seconds:.1f} s: {n_ok} of {prof.converged.size} postures converged")
    for line in convergence_lines(prof.converged, prof.heights, names):
        log(line)
    dest = output_dir(args)
    table = prof.table()
    summ = prof.summary()
    by_h = dict(zip(np.round(prof.heights, 10), zip(summ["mean"], summ["std"])))
    table["normalized_mean"] = [by_h[round(h, 10)][0] for h in table["height"]]
    table["normalized_std"] = [by_h[round(h, 10)][1] for h in table["height"]]
    dest.mkdir(parents=True, exist_ok=True)
    table.to_csv(dest / "profile.csv", index=False)
    png = prof.plot(
        dest / "profile.png",
        f"{len(names)} humans, {preset} setup, effort '{setup.effort}', load {setup.load} {prof.load_mass:g} kg",
    )

    def clean(a):
        return [[None if not np.isfinite(v) else float(v) for v in row] for row in np.atleast_2d(a)]

    payload = {
        "config": config.source,
        "humans": list(names),
        "humans_note": note,
        "heights_m": prof.heights.tolist(),
        "load_mass_kg": prof.load_mass,
        "l5s1_torque_Nm": clean(prof.l5s1),
        "setup": {"preset": preset, **setup.as_dict()},
        "l5s1_abs_mean_Nm": clean(prof.absolute()["mean"])[0],
        "l5s1_abs_std_Nm": clean(prof.absolute()["std"])[0],
        "normalized": clean(prof.normalized()),
        "normalized_mean": clean(summ["mean"])[0],
        "normalized_std": clean(summ["std"])[0],
        "converged": prof.converged.tolist(),
        "violation": prof.violation.tolist(),
        "seconds_solve": prof.seconds,
        "seconds_total": time.perf_counter() - t0,
        "solver": dataclasses.asdict(s),
        "continuation_passes": passes,
        "continuation_offsets": list(offsets),
        "polish_passes": prof.polish_passes,
    }
    (dest / "profile.json").write_text(json.dumps(payload, indent=1))
    k = int(np.nanargmax(summ["mean"])) if np.isfinite(summ["mean"]).any() else None
    if k is not None:
        console.print(
            f"largest normalized |L5-S1| (mean over humans) at {prof.heights[k]:g} m; smallest at {prof.heights[int(np.nanargmin(summ['mean']))]:g} m"
        )
    console.print(f"wrote {png}, {dest / 'profile.csv'}, {dest / 'profile.json'}")
    return 0
