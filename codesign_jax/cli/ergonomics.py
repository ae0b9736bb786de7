"""``codesign ergonomics``: the human-only L5-S1 profile against hand height (the paper's Appendix B)."""

from __future__ import annotations

import argparse

from ..choices import EFFORT_MODELS
from ._common import finite_float

EPILOG = """\
examples:
  codesign ergonomics                                          # sweeps/ergonomics_profile.toml
  codesign ergonomics --reference-dir ../shared/reference      # the 8 reference subjects
  codesign ergonomics --load-mass 10 --heights 0.6:1.4:0.1     # carrying 10 kg, fewer heights
  codesign ergonomics --effort discomfort                      # another human effort model
  codesign ergonomics --preset paper --reference-dir ../shared/reference   # the paper's setup
  codesign ergonomics --render-table results/ergonomics        # table of committed profiles

Setup (docs/ergonomics.md): --preset default|paper, then [task] effort and the
[ergonomics] keys of the configuration, then the flags below override one another in that order.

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
        "effort": "human effort model: " + "; ".join(f"{k}: {v}" for k, v in EFFORT_MODELS.items()),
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
        "--seeds",
        type=int,
        default=1,
        metavar="K",
        help="solve the profile with K independent restart seed sets (run.seed, run.seed + 1, ...) and write "
        "the measured spread of |L5-S1| over them beside the profile (profile.json: seed_spread; the comparison "
        "table reads its noise floor from it); default 1: no measurement. A local search has no restarts",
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


def parse_offsets(text: str) -> tuple[int, ...]:
    """``--continuation-offsets``: comma-separated non-zero integers."""
    try:
        offsets = tuple(int(v) for v in text.split(","))
    except ValueError:
        offsets = ()
    if not offsets or 0 in offsets:
        raise argparse.ArgumentTypeError(f"expected comma-separated non-zero integers (grid steps), got '{text}'")
    return offsets


def _read_config(args: argparse.Namespace):
    """(configuration, hand heights, load mass) of the command line, checked before anything is built."""
    from pathlib import Path

    from ..config import load_config
    from ..errors import ConfigError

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
    return config, heights, load_mass


def _progress(log):
    """``on_solve`` of the profile: each batched solve's time and, from the second on, the time left."""
    import time

    from ..progress import format_duration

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

    return on_solve


def run(args: argparse.Namespace) -> int:
    import time

    import numpy as np
    from rich.console import Console

    from ..errors import ConfigError
    from ._common import output_dir

    if args.render_table:
        from ..tasks.ergonomics_report import write_comparison

        Console().print(f"wrote {write_comparison(args.render_table)}")
        return 0
    config, heights, load_mass = _read_config(args)
    if args.continuation is not None and args.continuation < 0:
        raise ConfigError(f"--continuation must be >= 0 passes, got {args.continuation}")
    if args.seeds < 1:
        raise ConfigError(f"--seeds must be >= 1 seed sets, got {args.seeds}")
    import jax

    if config.run.precision == "float64":
        jax.config.update("jax_enable_x64", True)
    # imported after the precision is set
    from ..config import ERGONOMICS_CHOICES
    from ..ergonomics_study import (
        convergence_lines,
        profile_humans,
        profile_payload,
        profile_setup,
        solve_profile,
        write_profile,
    )

    overrides = {k: getattr(args, k) for k in (*ERGONOMICS_CHOICES, "gravity")}
    how = profile_setup(config, args.preset, overrides, args.continuation, args.continuation_offsets)
    from ..progress import long_step

    console = Console()
    t0 = time.perf_counter()

    def log(msg: str) -> None:
        console.print(f"[dim]{time.perf_counter() - t0:7.1f} s[/dim]  {msg}")

    humans, names, note = profile_humans(config, args.reference_dir)
    log(f"humans: {note}")
    setup, s = how.setup, config.solver
    shown_mass = 0.0 if setup.load == "none" else load_mass
    search = "one local solve" if setup.search == "local" else f"{s.restarts} restarts + continuation + polish"
    log(
        f"solving {len(names)} humans x {len(heights)} heights ({search}) in batched calls; preset {how.preset}, "
        f"effort {setup.effort}, load {setup.load} {shown_mass:g} kg, hands {setup.hands}, grasp {setup.grasp}, "
        f"heights from the {setup.height_reference}, {setup.joint_limits} joint limits, g = {setup.gravity:g} m/s^2"
    )
    key = (
        f"ergonomics:{config.hash()}:{len(names)}x{len(heights)}:{setup.as_dict()}:{how.continuation_passes}:"
        f"{how.continuation_offsets}"
    )
    with long_step("compiling and solving", log, key=key):
        prof = solve_profile(
            config, humans, names, heights, load_mass, how, reference_dir=args.reference_dir, on_solve=_progress(log)
        )
    log(f"solved in {prof.seconds:.1f} s: {int(prof.converged.sum())} of {prof.converged.size} postures converged")
    for line in convergence_lines(prof.converged, prof.heights, names):
        log(line)
    seeds = [config.run.seed + i for i in range(args.seeds)]
    extra = _other_seed_sets(args, config, humans, names, heights, load_mass, how, log, seeds[1:])
    payload = profile_payload(prof, config, how, note, time.perf_counter() - t0)
    if extra:
        from ..ergonomics_study import seed_spread

        payload["seed_spread"] = spread = seed_spread([prof, *extra], seeds)
        if "max_Nm" in spread:
            at = spread["max_at"]
            log(
                f"seed spread of |L5-S1| over {len(seeds)} seed sets: median {spread['median_Nm']:.3g} N m, "
                f"90th percentile {spread['p90_Nm']:.3g} N m, largest {spread['max_Nm']:.3g} N m "
                f"({at['human']}, {at['height_m']:g} m)"
            )
    title = f"{len(names)} humans, {how.preset} setup, effort '{setup.effort}', load {setup.load} {prof.load_mass:g} kg"
    png, csv, js = write_profile(prof, payload, output_dir(args), title)
    summ = prof.summary()
    if np.isfinite(summ["mean"]).any():
        k, j = int(np.nanargmax(summ["mean"])), int(np.nanargmin(summ["mean"]))
        console.print(
            f"largest normalized |L5-S1| (mean over humans) at {prof.heights[k]:g} m; smallest at {prof.heights[j]:g} m"
        )
    console.print(f"wrote {png}, {csv}, {js}")
    return 0


def _other_seed_sets(args, config, humans, names, heights, load_mass, how, log, seeds) -> list:
    """The profile again with each of ``seeds`` (run.seed + 1 ... run.seed + K - 1 for ``--seeds K``);
    [] for K = 1, or for a local search, whose one solve from the start has no random restarts."""
    from ..ergonomics_study import solve_profile

    if not seeds:
        return []
    if how.setup.search == "local":
        log(f"--seeds {args.seeds}: a local search has no random restarts (one solve from the start): not measured")
        return []
    out = []
    for i, seed in enumerate(seeds, start=2):
        log(f"seed set {i} of {args.seeds} (seed {seed}): solving the profile again")
        out.append(
            solve_profile(config, humans, names, heights, load_mass, how, reference_dir=args.reference_dir, seed=seed)
        )
    return out
