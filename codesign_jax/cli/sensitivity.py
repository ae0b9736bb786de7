"""``codesign sensitivity``: where robot design moves the human's back, measured against the solver's noise."""

from __future__ import annotations

import argparse

from ._common import RUN_FOLDER, add_output, add_reference_dir

EPILOG = """\
examples:
  codesign sensitivity sweeps/sensitivity_cpu.toml     # CPU-sized map into runs/sensitivity/cpu, 4-7 min on 2 cores
  codesign sensitivity sweeps/sensitivity.toml         # 8 subjects, 0.4-1.6 m, 0-20 kg: a GPU job
  codesign sensitivity sweeps/sensitivity_cpu.toml --update-results   # regenerates results/sensitivity/cpu

For every design of the configuration (the original and sampler.n Sobol designs) and
every effort model of [sensitivity] efforts, the lifting postures are solved at each
height x human x load mass through the problem layer; the first noise_designs designs
are solved again with independent restart sets (seed sets). Writes, as it goes,
chunks/, warm_<effort>.npy, summary.json (after each effort model) and at the end
scores.parquet and heatmap_<effort>.png into runs/sensitivity/<run.name>/ (git-ignored;
--update-results writes the committed <run.output>/<run.name>/, --out DIR anywhere).
Run the same command again after a kill: finished chunks are kept.
The page results/sensitivity/README.md is rendered from the committed summary.json
files by `python -m codesign_jax.reports results/sensitivity/README.md`.
"""


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "sensitivity",
        help="signal-to-noise map: the spread of |L5-S1| and torque norms across designs vs the seed noise",
        description="Score Sobol designs of the design space on every height x human x load mass under each human "
        "effort model, and set the spread across designs (p5/p50/p95, best vs original) of |L5-S1|, the human's "
        "and the robot's joint-torque norms beside the noise floor measured in the same run (the spread over "
        "independent restart sets of the same design).",
        epilog=EPILOG,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("config", metavar="CONFIG.toml", help="a lifting sweep configuration with a [sensitivity] table")
    add_output(p, "sensitivity", RUN_FOLDER, "map")
    p.add_argument(
        "--overwrite",
        action="store_true",
        help="start afresh: clear the folder's map first (needed when it holds another configuration's map)",
    )
    add_reference_dir(p, "reference subjects of humans.subjects")
    p.add_argument("--no-progress", action="store_true", help="no progress bars")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from ..reference import activate, require_reference_dir
    from ..sensitivity.config import load_sensitivity_config
    from ._common import output_dir

    cfg = load_sensitivity_config(args.config)
    out = output_dir(args, cfg.output_dir)  # before any work: a run without a flag never replaces committed results
    activate(args.reference_dir)
    if cfg.sweep.humans.subjects:
        require_reference_dir(
            args.reference_dir, need="human", why=f"humans.subjects = {list(cfg.sweep.humans.subjects)}"
        )
    import jax

    if cfg.sweep.run.precision == "float64":
        jax.config.update("jax_enable_x64", True)
    from ..devices import device_name
    from ..sensitivity.report import heatmap_name, plot_heatmap, screen_lines
    from ..sensitivity.run import run_sensitivity
    from ._common import stage_logger

    summary = run_sensitivity(
        cfg,
        out,
        overwrite=args.overwrite,
        progress=not args.no_progress,
        device=device_name(),
        log=stage_logger("codesign sensitivity"),
        after_effort=lambda s, effort: print(f"wrote {plot_heatmap(s, effort, out / heatmap_name(effort))}"),
    )
    for line in screen_lines(summary):
        print(line)
    return 0
