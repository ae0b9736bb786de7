"""``codesign hardware``: the paper's hardware problem, original vs design C vs optimized, in two formulations."""

from __future__ import annotations

import argparse

from ..choices import EFFORT_MODELS
from ..paper import PROBLEMS
from ._common import add_joint_iterations, add_output, add_reference_dir, finite_float, positive_int


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "hardware",
        help="the paper's hardware problem: original robot, design C and the optimized design compared",
        description="Solve the paper's hardware problem (subject 04, 5 kg box, load heights 0.8-1.5 m) with the "
        "joint design + postures optimization, and score the original robot, the paper's design C and the "
        "optimized design: first with the paper's cost, then with the ergonomic requirement that the human's "
        "|L5-S1 torque| stays below the original robot's at every height it reaches. Writes "
        "paper_problem.json and README.md (float64; minutes on a laptop CPU). With --render, only rewrites "
        "README.md from the folder's paper_problem.json.",
    )
    add_reference_dir(p, "robot/model_C.urdf and human/, required")
    p.add_argument(
        "--margin",
        type=finite_float,
        default=0.1,
        help="the requirement's bound is (1 - margin) x the original's |L5-S1|",
    )
    p.add_argument("--restarts", type=positive_int, default=4, help="posture restarts per height when scoring a design")
    p.add_argument("--seed", type=int, default=0, help="seed of the posture restarts (default 0)")
    p.add_argument(
        "--problem",
        choices=tuple(PROBLEMS),
        default="green",
        help="the paper's blue problem (0.8, 1.0, 1.2 m; its answer design B) or green problem (0.8-1.5 m; design C)",
    )
    p.add_argument(
        "--formulation",
        choices=("paper", "requirement", "both"),
        default="both",
        help="the paper's cost, the L5-S1 requirement (solves the paper formulation first for its bounds), or both",
    )
    p.add_argument(
        "--effort",
        choices=tuple(EFFORT_MODELS),
        default="torque",
        help="the human's effort model (docs/ergonomics.md; default torque, the paper's)",
    )
    add_joint_iterations(p, "the joint design + postures solve")
    p.add_argument(
        "--noise-seeds",
        type=int,
        default=0,
        help="re-score the designs with this many restart seeds and report the |L5-S1| spread (default 0: none)",
    )
    add_output(p, "hardware", "results/hardware", "paper_problem.json and README.md")
    p.add_argument(
        "--render",
        action="store_true",
        help="no solve: re-render README.md from the output folder's paper_problem.json",
    )
    p.set_defaults(func=run, force_x64=True)


def run(args: argparse.Namespace) -> int:
    import json

    from rich.console import Console

    from ..errors import ConfigError
    from ..paper import compare_designs
    from ..paper_pages import markdown, screen_lines
    from ..reference import require_reference_dir

    console = Console(stderr=True)
    # Inputs and files first: the solve compiles for minutes.
    if not 0.0 <= args.margin < 1.0:
        raise ConfigError(
            f"--margin must be in [0, 1) (the bound is (1 - margin) x the original's |L5-S1|), got {args.margin}"
        )
    from ._common import output_dir

    out = output_dir(args)
    if args.render:
        path = out / "paper_problem.json"
        if not path.is_file():
            raise ConfigError(
                f"--render: no {path} to render (run `codesign hardware --out {out}` first, or give --out DIR)"
            )
        result = json.loads(path.read_text())
    else:
        from ..devices import device_name

        root = require_reference_dir(args.reference_dir, why="the paper's hardware problem (design C, subject 04)")
        label = PROBLEMS[args.problem][1]
        for part in (f"robot/model_{label}.urdf", "human/humanSubject04_48dof.urdf"):
            if not (root / part).is_file():
                raise ConfigError(f"reference folder {root}: {part} not found")
        forms = {
            "paper": ("paper",),
            "requirement": ("paper", "l5s1_requirement"),
            "both": ("paper", "l5s1_requirement"),
        }
        result = compare_designs(
            root,
            problem=args.problem,
            formulations=forms[args.formulation],
            effort=args.effort,
            joint_iterations=tuple(args.joint_iterations),
            noise_seeds=args.noise_seeds,
            margin=args.margin,
            restarts=args.restarts,
            seed=args.seed,
            log=lambda msg: console.log(msg, markup=False),
        )
        result["device"] = device_name()
        out.mkdir(parents=True, exist_ok=True)
        (out / "paper_problem.json").write_text(json.dumps(result, indent=1) + "\n")
    text = markdown(result, folder=out.as_posix())
    (out / "README.md").write_text(text)
    print(text)
    for line in screen_lines(result):
        console.print(line, markup=False)
    return 0
