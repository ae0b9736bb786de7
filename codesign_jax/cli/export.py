"""``codesign export``: URDF or MJCF of one candidate of a sweep."""

from __future__ import annotations

import argparse

EPILOG = """\
examples:
  codesign export results/screen_small --candidate 17                 # results/screen_small/exports/screen_small_candidate_17.urdf
  codesign export results/screen_small --candidate 17 --format mjcf   # ... .xml
  codesign export results/screen_small --candidate 17 --out robot_17.urdf

The candidate id is the 'candidate' column of results/<name>/candidates.parquet
(and of the Pareto front tables). Masses, inertias and joint origins are those of
the design, computed from the link shapes and densities; the robot is named
after the sweep and the candidate (screen_small_candidate_17).
"""


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "export",
        help="write the URDF or MJCF of one candidate design of a sweep",
        description="Rebuild the robot of one candidate from a sweep's results and write it as URDF or MJCF.",
        epilog=EPILOG,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("results", metavar="RESULTS", help="results folder of a sweep (results/<name>)")
    p.add_argument("--candidate", type=int, required=True, metavar="ID", help="candidate id (the 'candidate' column)")
    p.add_argument("--format", choices=("urdf", "mjcf"), default="urdf", help="output format (default urdf)")
    p.add_argument(
        "--out",
        default=None,
        metavar="PATH",
        help="file to write (default: RESULTS/exports/<name>_candidate_<ID>.urdf or .xml, a folder git ignores)",
    )
    p.set_defaults(func=run, force_x64=True)


def candidate_model_name(run_name: str, candidate: int) -> str:
    """The robot name written into an exported file: the sweep and the candidate, e.g. 'screen_small_candidate_17'."""
    import re

    return re.sub(r"[^A-Za-z0-9_.-]", "_", f"{run_name}_candidate_{int(candidate)}")


def _named(model, name: str):
    import dataclasses

    from ..model import Model

    return Model(dataclasses.replace(model.topology, name=name), model.params)


def export_candidate(results, candidate: int, fmt: str, out) -> str:
    """Write candidate ``candidate`` of a results folder as ``fmt`` ('urdf' or 'mjcf') to ``out``.

    The design is rebuilt in float64 (inside ``jax.enable_x64``, without touching the global
    setting), so the file carries full precision whichever mode the caller runs in.
    """
    import jax

    with jax.enable_x64(True):
        return _export(results, candidate, fmt, out)


def _export(results, candidate: int, fmt: str, out) -> str:
    from ..errors import CodesignError
    from ..problem.builders import design_space
    from ..sweep.results import candidate_design, results_config

    config = results_config(results)
    names, pi = candidate_design(results, candidate)
    space = design_space(config.design, "float64")
    if tuple(space.names) != names:
        raise CodesignError(f"{results}: design columns {names} do not match the design space {space.names}")
    model = space.apply_model(space.validate(pi, check_bounds=False))
    model = _named(model, candidate_model_name(config.run.name, candidate))
    if fmt == "urdf":
        from ..urdf import write_urdf

        write_urdf(model, out)
    elif fmt == "mjcf":
        try:
            from ..walking import mjcf
        except ImportError as e:
            raise CodesignError(
                f"MJCF export needs codesign_jax.walking.mjcf (and mujoco), which is not available: {e}"
            ) from None
        mjcf.to_xml(model, path=out)
    else:
        raise CodesignError(f"format must be 'urdf' or 'mjcf', got {fmt!r}")
    return str(out)


def default_out(results, candidate: int, fmt: str):
    """``RESULTS/exports/<name>_candidate_<ID>.urdf`` (or ``.xml``): beside the results, where the viewer exports too."""
    from pathlib import Path

    from ..sweep.results import results_config

    name = candidate_model_name(results_config(results).run.name, candidate)
    return Path(results) / "exports" / f"{name}.{'urdf' if fmt == 'urdf' else 'xml'}"


def run(args: argparse.Namespace) -> int:
    out = args.out
    if out is None:
        out = default_out(args.results, args.candidate, args.format)
        out.parent.mkdir(parents=True, exist_ok=True)
    path = export_candidate(args.results, args.candidate, args.format, out)
    print(f"wrote {path} (candidate {args.candidate} of {args.results}, {args.format})")
    return 0
