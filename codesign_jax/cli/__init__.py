"""The ``codesign`` command line: one entry point, one module per subcommand.

Every module in this package that defines ``register(subparsers)`` adds a
subcommand; ``register`` must import nothing heavy (JAX is imported when the
subcommand runs, so ``codesign --help`` stays fast).
"""

from __future__ import annotations

import argparse
import importlib
import pkgutil
import sys

from ..compile_cache import cache_entries, enable_compile_cache, resolve_cache_dir
from ..errors import CodesignError

DESCRIPTION = """\
codesign_jax: co-design humanoid robots with the humans they lift loads with.

Typical session (the first two take seconds to minutes on a laptop CPU):
  codesign optimize sweeps/quickstart.toml  # the paper's hardware problem, small budget
  codesign sweep sweeps/screen_small.toml   # evaluate 512 candidate designs
  codesign pareto results/screen_small      # non-dominated candidates + plots
  codesign view results/screen_small        # look at candidates in the browser
The paper-sized problems (sweeps/ergocub.toml, sweeps/random_large.toml) are GPU jobs.

Run 'codesign <command> --help' for the options of each command.
"""


#: Commands that compile posture problems or rollouts for a minute or more on a CPU (the cold-cache note).
COMPILING = ("collab", "demo", "ergonomics", "hardware", "optimize", "sweep", "walk")


class Parser(argparse.ArgumentParser):
    """argparse's parser whose usage errors are one line and a pointer to --help (not the whole usage block)."""

    def error(self, message: str):
        self.exit(2, f"{self.prog}: error: {message}\n(run '{self.prog} --help' for the options)\n")


def build_parser() -> argparse.ArgumentParser:
    parser = Parser(prog="codesign", description=DESCRIPTION, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument(
        "--x64", action="store_true", help="compute in float64 (default: float32 unless a command says otherwise)"
    )
    parser.add_argument(
        "--compile-cache",
        metavar="DIR|off",
        default=None,
        help="persistent cache of compiled programs, so that a second run skips most of the compile "
        "(default: $CODESIGN_COMPILE_CACHE or ~/.cache/codesign_jax/xla; 'bench' leaves it off unless given)",
    )
    sub = parser.add_subparsers(dest="command", metavar="<command>")
    for info in sorted(pkgutil.iter_modules(__path__), key=lambda m: m.name):
        if info.name.startswith("_"):
            continue
        module = importlib.import_module(f"{__name__}.{info.name}")
        if hasattr(module, "register"):
            module.register(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if not getattr(args, "func", None):
        parser.print_help()
        return 0
    import jax

    # A command may switch JAX to 64 bits (--x64, its own need, run.precision = "float64");
    # the caller's precision is restored when it returns (main() called in-process).
    x64_before = bool(jax.config.jax_enable_x64)
    if args.x64 or getattr(args, "force_x64", False):
        jax.config.update("jax_enable_x64", True)
    # Benchmarks time cold compiles: the cache only when asked for explicitly.
    cache = None if args.command == "bench" and args.compile_cache is None else resolve_cache_dir(args.compile_cache)
    if cache is not None:
        try:
            enable_compile_cache(cache)
        except OSError as e:  # a read-only home must not stop the run
            print(f"codesign: compile cache disabled ({cache}: {e})", file=sys.stderr)
        else:
            if args.command in COMPILING and not cache_entries():
                print(
                    f"codesign: the compile cache {cache} is empty (cold): this run compiles every program, "
                    "later runs of the same shapes load them from it (--compile-cache, docs/cli.md)",
                    file=sys.stderr,
                )
    try:
        return int(args.func(args) or 0)
    except CodesignError as e:
        print(f"codesign {args.command}: error: {e}", file=sys.stderr)
        return 2
    except OSError as e:  # a read-only folder, a full disk: one line, not a traceback
        from ._common import os_error_message

        print(f"codesign {args.command}: error: {os_error_message(e, args)}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"codesign {args.command}: interrupted; finished work is kept", file=sys.stderr)
        return 130
    finally:
        jax.config.update("jax_enable_x64", x64_before)


if __name__ == "__main__":
    sys.exit(main())
