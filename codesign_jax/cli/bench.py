"""``codesign bench``: benchmarks that write JSON under results/bench/."""

from __future__ import annotations

import argparse
import importlib
import pkgutil

from ._common import finite_float


def _targets() -> list[str]:
    from .. import bench

    return sorted(m.name for m in pkgutil.iter_modules(bench.__path__) if not m.name.startswith("_"))


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "bench",
        help="run a benchmark and write its JSON (runs/bench/, or results/bench/ with --update-results)",
        description="Run a benchmark. Each target times compile and run separately (medians after warm-up), "
        "measures the reference implementation in the same run, and writes <target>_<device>.json to runs/bench/ "
        "(git-ignored), to the committed results/bench/ with --update-results, or to --out.",
        epilog="Shorter runs on a time limit, through the environment: "
        "CODESIGN_BENCH_SIZES=1,4096,65536 (batch sizes), CODESIGN_BENCH_DTYPES=float32 (statics); "
        "CODESIGN_BENCH_GA_BUDGET_S=60 (genetic search seconds before extrapolating), "
        "CODESIGN_BENCH_RESTARTS_ONLY=0 (skip the restarts-only variant of the ergonomics profile) (optim).",
    )
    p.add_argument("target", choices=_targets(), help="what to benchmark")
    p.add_argument(
        "--quick",
        action="store_true",
        help="small batches only (a smoke run; written to a scratch folder unless --out)",
    )
    from ._common import add_output

    add_output(p, "bench", "results/bench", "benchmark JSON (with --quick: a folder under the temporary directory)")
    p.add_argument(
        "--budget-s",
        type=finite_float,
        default=None,
        help="gpu: total seconds of the parts run, each part's budget scaled to share it (default: each part's own, 1270 s for all eight; docs/bench_gpu.md)",
    )
    p.add_argument("--max-batch", type=int, default=None, help="largest batch size to time")
    p.add_argument(
        "--workers", type=int, default=None, help="host processes for per-design model builds (default: all cores)"
    )
    p.add_argument(
        "--reference-dir",
        default=None,
        help="folder of the reference models (default: $CODESIGN_REFERENCE_DIR, else ../shared/reference)",
    )
    p.set_defaults(func=run)


def scratch_dir() -> str:
    """Where a ``--quick`` run writes without ``--out``: a folder under the system's temporary directory."""
    import tempfile
    from pathlib import Path

    return str(Path(tempfile.gettempdir()) / "codesign_bench_scratch")


def run(args: argparse.Namespace) -> int:
    from ._common import output_dir

    if args.quick and args.out is None and not args.update_results:
        args.out = scratch_dir()
        print(f"--quick without --out: writing to {args.out}")
    args.out = str(output_dir(args))
    if args.out == "runs/bench":
        print("writing to runs/bench (git-ignored); --update-results writes the committed results/bench")
    module = importlib.import_module(f"codesign_jax.bench.{args.target}")
    module.main(args)
    return 0
