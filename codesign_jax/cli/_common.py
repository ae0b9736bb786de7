"""Pieces the subcommands share: argument types, the reference-folder flag, design vectors.

Nothing here imports JAX at module level: ``codesign --help`` must stay fast.
"""

from __future__ import annotations

import argparse


class DefaultsFormatter(argparse.HelpFormatter):
    """Help that states every option's default (unless its text already does)."""

    def _get_help_string(self, action: argparse.Action) -> str:
        text = action.help or ""
        default = action.default
        if (
            "default" in text.lower()
            or default in (None, False, argparse.SUPPRESS)
            or action.option_strings == []
            or isinstance(action, argparse._HelpAction)
        ):
            return text
        return f"{text} (default: {default})"


def positive_int(text: str) -> int:
    """argparse type: an integer >= 1 (argparse turns the error into exit status 2 with the message)."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a positive integer, got '{text}'") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"must be a positive integer (1 or more), got {value}")
    return value


def finite_float(text: str) -> float:
    """argparse type: a finite number (nan and inf are refused before any work, like every bad value)."""
    import math

    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got '{text}'") from None
    if not math.isfinite(value):
        raise argparse.ArgumentTypeError(f"expected a finite number, got '{text}'")
    return value


def add_joint_iterations(p: argparse.ArgumentParser, what: str) -> None:
    """``--joint-iterations OUTER INNER`` (default 15 20) of the gradient method's joint design + postures solve."""
    p.add_argument(
        "--joint-iterations",
        type=positive_int,
        nargs=2,
        default=(15, 20),
        metavar=("OUTER", "INNER"),
        help=f"outer and inner iterations of {what} (default 15 20)",
    )


def add_reference_dir(p: argparse.ArgumentParser, what: str) -> None:
    """The one ``--reference-dir`` flag: its help says what the command uses the files for and the search order."""
    p.add_argument(
        "--reference-dir",
        default=None,
        metavar="DIR",
        help=f"folder of the reference models ({what}); default: $CODESIGN_REFERENCE_DIR, else ../shared/reference "
        "from the current directory, then from the repository root (docs/cli.md, 'Reference models')",
    )


#: Where commands write when neither --out nor --update-results is given: a folder git ignores.
SCRATCH_ROOT = "runs"


#: ``committed`` of a command whose committed folder is its configuration's ``<run.output>/<run.name>``.
RUN_FOLDER = "<run.output>/<run.name>"


def add_output(p: argparse.ArgumentParser, command: str, committed: str | None, what: str) -> None:
    """``--out DIR`` (and ``--update-results`` where the command has committed results) of a command.

    Without either flag the command writes to ``runs/<command>/`` (git-ignored), so that trying a
    command never replaces a committed result; ``--update-results`` writes into ``committed``
    (to regenerate it), ``--out`` anywhere. :func:`output_dir` resolves the choice. A command
    whose committed folder is named by its configuration passes :data:`RUN_FOLDER`: its default
    is then ``runs/<command>/<run.name>/``.
    """
    scratch = f"{SCRATCH_ROOT}/{command}" + ("/<run.name>" if committed == RUN_FOLDER else "")
    where = f"; --update-results writes {committed} instead" if committed else ""
    p.add_argument(
        "--out",
        default=None,
        metavar="DIR",
        help=f"output folder of the {what} (default: {scratch}, which git ignores{where})",
    )
    if committed:
        p.add_argument(
            "--update-results",
            action="store_true",
            help=f"write into the committed {committed} (regenerates the repository's results; same as --out {committed})",
        )
    p.set_defaults(scratch_out=scratch, committed_out=committed)


def output_dir(args: argparse.Namespace, run_folder=None):
    """The output folder chosen by :func:`add_output`'s flags: --out, else --update-results, else runs/<command>.

    Args:
        args: the parsed flags.
        run_folder: for a command added with :data:`RUN_FOLDER`: its configuration's
            ``<run.output>/<run.name>`` (the committed folder; the default is then
            ``runs/<command>/<run.name>``). Without it such a command's folders keep their placeholders.
    """
    from pathlib import Path

    from ..errors import ConfigError

    committed, scratch = args.committed_out, args.scratch_out
    if run_folder is not None and committed == RUN_FOLDER:
        committed = Path(run_folder).as_posix()
        scratch = scratch.replace("<run.name>", Path(run_folder).name)
    if getattr(args, "update_results", False):
        if args.out is not None and Path(args.out) != Path(committed):
            raise ConfigError(f"give --out {args.out} or --update-results ({committed}), not both")
        return Path(committed)
    return Path(args.out) if args.out is not None else Path(scratch)


def parse_design(text: str, space, allow_c: bool = False, reference_dir=None, check_bounds: bool = True):
    """One design vector from a ``--design`` value, checked before any compilation.

    Args:
        text: 'original', 'C' (with ``allow_c``: the paper's design C, read from the reference
            folder) or ``space.size`` comma-separated multipliers.
        space: the :class:`~codesign_jax.design.DesignSpace` the vector belongs to.
        allow_c: accept 'C'.
        reference_dir: ``--reference-dir`` (for 'C').
        check_bounds: also require the vector inside the space's bounds.

    Returns:
        The design vector (size,) as float64.

    Raises:
        ConfigError: not a design of this space, naming the parameter at fault and its bounds.
    """
    import numpy as np

    from ..errors import ConfigError, DesignError

    if text == "original":
        return np.asarray(space.default, float)
    if text == "C" and allow_c:
        from ..reference import part_dir, require_reference_dir
        from ..urdf import read_urdf

        root = require_reference_dir(reference_dir, need="robot", why="--design C")
        vec = np.asarray(space.multipliers_between(read_urdf(str(part_dir(root, "robot") / "model_C.urdf"))), float)
    else:
        names = "'original', 'C'" if allow_c else "'original'"
        try:
            vec = np.array([float(v) for v in text.split(",")])
        except ValueError:
            raise ConfigError(
                f"--design '{text}': expected {names} or {space.size} comma-separated numbers ({', '.join(space.names)})"
            ) from None
        if vec.shape != (space.size,):
            raise ConfigError(
                f"--design '{text}': expected {space.size} multipliers ({', '.join(space.names)}), got {vec.size}"
            )
    try:
        space.validate(vec, check_bounds=check_bounds)
    except DesignError as e:
        hint = " (--lower/--upper widen them)" if "bounds" in str(e) else ""
        raise ConfigError(f"--design '{text}': {e}{hint}") from None
    return vec


def parse_numbers(text: str, flag: str, minimum: float | None = 0.0, strict: bool = True) -> list[float]:
    """A comma-separated list of finite numbers from a flag, each above ``minimum`` (``strict``) or at least it.

    Raises:
        ConfigError: naming the flag and the value at fault.
    """
    import math

    from ..errors import ConfigError

    try:
        values = [float(v) for v in str(text).split(",")]
    except ValueError:
        raise ConfigError(f"{flag} '{text}': expected comma-separated numbers") from None
    for v in values:
        if not math.isfinite(v):
            raise ConfigError(f"{flag} '{text}': {v} is not a finite number")
        if minimum is not None and (v <= minimum if strict else v < minimum):
            raise ConfigError(f"{flag} '{text}': every value must be {'>' if strict else '>='} {minimum:g}, got {v:g}")
    return values


def check_number(value: float, flag: str, minimum: float | None = 0.0, strict: bool = True) -> float:
    """One finite number from a flag, above ``minimum`` (``strict``) or at least it."""
    return parse_numbers(repr(float(value)), flag, minimum, strict)[0]


def check_bounds(lower: float, upper: float) -> None:
    """--lower/--upper of a design space: finite, positive and lower < upper."""
    from ..errors import ConfigError

    check_number(lower, "--lower")
    check_number(upper, "--upper")
    if not lower < upper:
        raise ConfigError(f"--lower {lower:g} must be below --upper {upper:g}")


def os_error_message(e: OSError, args: argparse.Namespace) -> str:
    """One line for a file-system error of a command: which file, what went wrong, what to do."""
    import errno

    where = e.filename or "a file"
    if getattr(e, "filename2", None):
        where = f"{where} -> {e.filename2}"
    elsewhere = (
        "write elsewhere with --out DIR"
        if hasattr(args, "out")
        else "set run.output in the configuration to a writable folder"
        if args.command in ("sweep", "optimize")
        else "run it from a writable folder"
    )
    resume = " (finished chunks are kept: the same command resumes)" if args.command == "sweep" else ""
    if e.errno in (errno.EACCES, errno.EPERM, errno.EROFS):
        return f"{where}: {e.strerror} (read-only or not yours); make it writable or {elsewhere}{resume}"
    if e.errno in (errno.ENOSPC, getattr(errno, "EDQUOT", -1)):
        return f"{where}: {e.strerror}; free some space and run the same command again, or {elsewhere}{resume}"
    if e.errno == errno.ENOENT:
        return f"{where}: no such file or folder"
    return f"{where}: {e.strerror or e}{resume}"


def console():
    """A rich console for result tables: as wide as the terminal, or, when piped, wide enough for any table.

    Rich assumes 80 columns when stdout is not a terminal and then cuts cells to 'tra…'; a file or a
    pipe has no width, so tables are written at their natural width.
    """
    import sys

    from rich.console import Console

    return Console() if sys.stdout.isatty() else Console(width=1000)


def stage_logger(command: str):
    """``log(message)``: one stderr line per stage, with the seconds since the command started."""
    import sys
    import time

    t0 = time.perf_counter()

    def log(message: str) -> None:
        print(f"{command} {time.perf_counter() - t0:7.1f} s  {message}", file=sys.stderr, flush=True)

    return log
