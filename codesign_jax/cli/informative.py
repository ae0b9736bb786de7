"""``codesign informative``: the co-design problem a sensitivity map finds informative, searched and judged."""

from __future__ import annotations

import argparse

from ._common import add_joint_iterations, add_output, add_reference_dir, positive_int

EPILOG = """\
examples:
  codesign informative --from-map results/sensitivity/cpu/summary.json --write runs/back_load.toml
  codesign informative sweeps/back_load.toml --reference-dir ../shared/reference
  codesign informative sweeps/back_load.toml --methods genetic --no-walk   # quicker
  codesign informative sweeps/back_load.toml --update-results   # regenerates results/sensitivity/informative

--from-map reads the map's informative setting (effort model, load mass and the heights whose
design spread of |L5-S1| reaches 10 noise floors) and writes it as a lifting configuration; it
says so and writes nothing when the map has no such setting. With a configuration, every
search method x human aggregation (mean, worst) runs on it, and every design (the original,
each search's result, and the paper's B and C as built in their URDFs) is scored at every
height with --seeds restart sets, and walked once in MJX. Writes result.json and
comparison.png into runs/informative/ (git-ignored; --update-results writes the committed
results/sensitivity/informative/, --out DIR anywhere); the page
results/sensitivity/informative/README.md is rendered from the committed JSON by
`python -m codesign_jax.reports results/sensitivity/informative/README.md`.
"""


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "informative",
        help="hardware searches on the co-design problem a sensitivity map finds informative",
        description="Write the informative preset of a sensitivity map, or run the gradient, genetic and hybrid "
        "hardware searches on a preset for the mean and the worst human and compare their designs with the "
        "original and the paper's designs B and C as built, per height with noise bars.",
        epilog=EPILOG,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("config", nargs="?", metavar="PRESET.toml", help="a lifting configuration with one load mass")
    p.add_argument("--from-map", metavar="SUMMARY.json", help="write the preset of this map's informative setting")
    p.add_argument("--write", metavar="PRESET.toml", help="with --from-map: where the preset goes")
    p.add_argument(
        "--subjects", default="1,2,3,4,5,6,7,8", help="with --from-map: the preset's reference subjects (default all 8)"
    )
    p.add_argument("--methods", default="gradient,genetic,hybrid", help="search methods (default all three)")
    p.add_argument("--population", type=positive_int, default=8, metavar="N", help="genetic population (default 8)")
    p.add_argument("--generations", type=positive_int, default=3, metavar="N", help="genetic generations (default 3)")
    add_joint_iterations(p, "the gradient method's joint solve")
    p.add_argument("--seeds", type=positive_int, default=3, help="restart sets per design for the noise bars (>= 2)")
    p.add_argument("--no-walk", action="store_true", help="skip the MJX walking check")
    add_reference_dir(p, "robot/model_B.urdf, model_C.urdf and the reference subjects, required")
    add_output(p, "informative", "results/sensitivity/informative", "result.json and comparison.png")
    p.add_argument("--no-progress", action="store_true", help="no progress bars")
    p.set_defaults(func=run)


def write_preset(args: argparse.Namespace) -> int:
    import json
    from pathlib import Path

    from ..errors import ConfigError
    from ..sensitivity.preset import informative_setting, preset_toml
    from ._common import parse_numbers

    path = Path(args.from_map)
    if not path.is_file():
        raise ConfigError(f"--from-map: no map at {path} (codesign sensitivity writes summary.json)")
    if not args.write:
        raise ConfigError("--from-map needs --write PRESET.toml")
    summary = json.loads(path.read_text())
    subjects = [int(v) for v in parse_numbers(args.subjects, "--subjects")]
    if any(s not in range(1, 9) for s in subjects):
        raise ConfigError(f"--subjects: reference subjects are 1..8, got {subjects}")
    setting = informative_setting(summary)
    if setting is None:
        print(f"{path}: no setting reaches the need under any effort model; no preset written")
        return 0
    Path(args.write).parent.mkdir(parents=True, exist_ok=True)
    Path(args.write).write_text(preset_toml(summary, setting, path.as_posix(), subjects=subjects))
    print(f"wrote {args.write}: effort {setting['effort']}, {setting['load_mass']:g} kg, heights {setting['heights']}")
    return 0


def run(args: argparse.Namespace) -> int:
    import json

    from ..errors import ConfigError
    from ._common import output_dir

    out = output_dir(args)  # before any work: a run without a flag never replaces committed results
    if args.from_map:
        return write_preset(args)
    if not args.config:
        raise ConfigError("give a preset configuration, or --from-map SUMMARY.json --write PRESET.toml")
    from ..config import load_config
    from ..reference import activate, require_reference_dir
    from ..search import METHODS

    config = load_config(args.config)
    methods = tuple(m.strip() for m in args.methods.split(",") if m.strip())
    if not methods or any(m not in METHODS for m in methods):
        raise ConfigError(f"--methods: comma-separated of {', '.join(METHODS)}, got '{args.methods}'")
    if args.seeds < 2:
        raise ConfigError(f"--seeds: the noise bars need at least 2 seed sets, got {args.seeds}")
    activate(args.reference_dir)
    root = require_reference_dir(args.reference_dir, why="designs B and C as built and the reference subjects")
    for part in ("robot/model_B.urdf", "robot/model_C.urdf"):
        if not (root / part).is_file():
            raise ConfigError(f"reference folder {root}: {part} not found")
    import jax

    if config.run.precision == "float64":
        jax.config.update("jax_enable_x64", True)
    from ..devices import device_name
    from ..sensitivity.informative import run_informative
    from ..sensitivity.informative_report import FIGURE, RESULT, plot_comparison
    from ..sweep.store import atomic_write_bytes
    from ._common import stage_logger

    result = run_informative(
        config,
        root,
        methods=methods,
        population=args.population,
        generations=args.generations,
        joint_iterations=tuple(args.joint_iterations),
        seeds=args.seeds,
        walk=not args.no_walk,
        progress=not args.no_progress,
        log=stage_logger("codesign informative"),
    )
    result["device"] = device_name()
    out.mkdir(parents=True, exist_ok=True)
    atomic_write_bytes(out / RESULT, (json.dumps(result, indent=1) + "\n").encode())
    print(f"wrote {out / RESULT} and {plot_comparison(result, out / FIGURE)}")
    for label, v in result["verdicts"].items():
        print(f"{label}: lowers |L5-S1| by >= 10 x the noise at every height: {'yes' if v['every_height'] else 'no'}")
    return 0
