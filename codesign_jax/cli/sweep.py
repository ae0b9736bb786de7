"""``codesign sweep``: evaluate the candidates of a sweep configuration into results/<name>/."""

from __future__ import annotations

import argparse

from ._common import add_reference_dir, positive_int

EPILOG = """\
examples:
  codesign sweep sweeps/screen_small.toml            # 512 candidates, fast robot-only screen
  codesign sweep sweeps/random_large.toml --max-candidates 1000
  codesign sweep sweeps/screen_small.toml --overwrite # replace results of an older config

Stopping and resuming: every finished chunk is kept (results/<name>/chunks/).
Run the same command again after a crash or Ctrl-C and it continues where it
stopped; the final results/<name>/candidates.parquet is the same as that of an
uninterrupted run. Finished rows are never dropped: any --chunk-size keeps the
finished chunks, a smaller --max-candidates keeps them, a larger sampler.n of a
sobol or uniform sampler extends the folder, a damaged metadata.json is rebuilt
around the valid chunks, and only --overwrite deletes a folder. The configuration
keys are documented in docs/sweeps.md.

Several processes: give each '--process-index I --process-count P' (same
shared results folder), or start them under jax.distributed with --distributed.
"""


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "sweep",
        help="evaluate a design space (chunked, sharded over devices, resumable) into results/<name>/",
        description="Evaluate every candidate design of a TOML sweep configuration and write one Parquet row per "
        "candidate to <run.output>/<run.name>/candidates.parquet, with metadata.json beside it.",
        epilog=EPILOG,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("config", metavar="CONFIG.toml", help="sweep configuration (see sweeps/ and docs/sweeps.md)")
    p.add_argument(
        "--overwrite",
        action="store_true",
        help="start afresh: delete the results folder's rows first (needed only when it holds another "
        "configuration's results)",
    )
    p.add_argument(
        "--max-candidates",
        type=positive_int,
        default=None,
        metavar="N",
        help="evaluate only the first N candidates (never fewer than the folder already holds)",
    )
    p.add_argument(
        "--chunk-size",
        type=positive_int,
        default=None,
        metavar="N",
        help="candidates per new chunk, the unit of resuming (default: run.chunk_size; finished chunks of another "
        "size are kept); the compiled batch is halved automatically if it does not fit device memory",
    )
    add_reference_dir(p, "reference subjects of humans.subjects")
    p.add_argument("--no-progress", action="store_true", help="no progress bar or stage timings")
    p.add_argument(
        "--process-index",
        type=int,
        default=None,
        metavar="I",
        help="this process's index when several share the chunks",
    )
    p.add_argument(
        "--process-count", type=int, default=None, metavar="P", help="number of processes sharing the chunks"
    )
    p.add_argument(
        "--distributed",
        action="store_true",
        help="call jax.distributed.initialize() first (multi-host; see docs/sweeps.md)",
    )
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    import sys

    from ..config import load_config
    from ..errors import ConfigError
    from ..reference import activate, require_reference_dir
    from ..sweep import registered_kinds

    config = load_config(args.config, kinds=registered_kinds())
    if (args.process_index is None) != (args.process_count is None):
        raise ConfigError("give both --process-index and --process-count, or neither")
    # The reference folder is found before any compilation; the human builder finds it again by itself.
    activate(args.reference_dir)
    if config.humans.subjects:
        require_reference_dir(args.reference_dir, need="human", why=f"humans.subjects = {list(config.humans.subjects)}")
    import jax

    if config.run.precision == "float64" or config.task.kind == "lifting":
        # A float32 lifting sweep needs 64-bit JAX too: its reference (the original design's
        # solutions, the warm starts of every candidate) is solved in float64 (problem.reference_scores).
        jax.config.update("jax_enable_x64", True)
    if args.distributed:  # coordinator from CODESIGN_COORDINATOR_ADDRESS etc. or the cluster (docs/sweeps.md)
        from ..sweep.distributed import initialize

        initialize()
    from ..sweep import run_sweep

    summary = run_sweep(
        config,
        overwrite=args.overwrite,
        max_candidates=args.max_candidates,
        chunk_size=args.chunk_size,
        process_index=args.process_index,
        process_count=args.process_count,
        progress=not args.no_progress,
    )
    if args.no_progress:  # otherwise shown as they were found
        for note in summary.notes:
            print(f"codesign sweep: {note}", file=sys.stderr)
    _print_summary(summary, lifting=config.task.kind == "lifting")
    return 0


def _print_summary(s, lifting: bool = False) -> None:
    from rich.console import Console
    from rich.table import Table

    console = Console()
    t = Table(title=f"sweep {s.path.name}", show_header=False)
    t.add_row("candidates", f"{s.n_candidates}")
    t.add_row("chunks", f"{s.num_chunks} ({s.computed_chunks} computed now, {s.reused_chunks} kept from before)")
    t.add_row("compile", f"{s.compile_s:.2f} s")
    t.add_row("evaluate", f"{s.evaluate_s:.2f} s" + (f"  ({_rate(s.candidates_per_s)})" if s.evaluate_s > 0 else ""))
    other = max(0.0, s.total_s - s.compile_s - s.evaluate_s)
    t.add_row("other", f"{other:.2f} s  (building the evaluator, sampling, reading and writing files)")
    t.add_row("total", f"{s.total_s:.2f} s")
    t.add_row(
        "results",
        str(s.path / "candidates.parquet") if s.merged else f"{s.path} (chunks of other processes still missing)",
    )
    console.print(t)
    if not s.merged:
        return
    import numpy as np
    import pandas as pd

    df = pd.read_parquet(s.path / "candidates.parquet")
    stats = Table(title="metrics over candidates")
    for col in ("column", "min", "median", "max", "non-finite"):
        stats.add_column(col, justify="right" if col != "column" else "left")
    metric_cols = [c for c in df.columns if c != "candidate"]
    for c in metric_cols[:24]:
        x = df[c].to_numpy(dtype=float)
        bad = int((~np.isfinite(x)).sum())  # NaN and +-inf
        stats.add_row(
            c, f"{pd.Series(x).min():.4g}", f"{pd.Series(x).median():.4g}", f"{pd.Series(x).max():.4g}", str(bad)
        )
    if len(metric_cols) > 24:
        stats.caption = f"... and {len(metric_cols) - 24} more columns"
    console.print(stats)
    if s.noise is not None or lifting:
        from ..sweep.noise import noise_lines

        for line in noise_lines(s.noise):
            console.print(line, markup=False)
    if "unreachable" in df.columns:
        console.print(feasibility_table(df))


def feasibility_table(df):
    """A lifting sweep's feasibility: infeasible candidates by reason (out of reach, solver
    failure) and the converged share per height and per human (rich Table)."""
    from rich.table import Table

    n = len(df)
    t = Table(title=f"feasibility of {n} candidates")
    t.add_column("what", justify="left")
    t.add_column("candidates", justify="right")
    feasible = df["feasible"].to_numpy(bool)
    unreachable = df["unreachable"].to_numpy(bool)
    failed = df["solver_failed"].to_numpy(bool)
    t.add_row("feasible (every posture converged)", f"{feasible.sum()} ({feasible.mean():.1%})")
    t.add_row("out of reach (hands short of a handle by > 1 cm)", f"{unreachable.sum()}")
    t.add_row("solver failures only (within reach, no restart converged)", f"{(failed & ~unreachable).sum()}")
    conv = [c for c in df.columns if c.startswith("converged__")]
    for key, pos in (("height", 1), ("human", 2)):
        for label in dict.fromkeys(c.split("__")[pos] for c in conv):
            cols = [c for c in conv if c.split("__")[pos] == label]
            t.add_row(f"converged share at {key} {label}", f"{df[cols].to_numpy(bool).mean():.1%}")
    return t


def _rate(per_s: float) -> str:
    """Candidates per second, or seconds per candidate where that reads better (slow sweeps)."""
    if per_s >= 10:
        return f"{per_s:,.0f} candidates/s"
    if per_s >= 1:
        return f"{per_s:.1f} candidates/s"
    return f"{1 / per_s:.1f} s per candidate" if per_s > 0 else "no candidate computed"
