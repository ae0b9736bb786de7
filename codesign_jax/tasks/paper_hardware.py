"""The paper's hardware problem, end to end: original robot, design C and optimized designs compared.

Two formulations are solved and reported side by side:

* ``paper`` — the published cost ``sum_h W1 ||tau_R||^2 + W2 ||tau_H||^2 + W3 (1/z_CoM0)^2``
  (DESIGN.md §4). With W2 = 1e10 the postures already keep every human torque small,
  so the human's L5-S1 torque is a by-product of the posture optimum, below 1 N m for
  every design, and can come out higher than the original robot's at some height.
* ``l5s1_requirement`` — the same cost under the ergonomic requirement that the human's
  |L5-S1 torque| stays at most ``(1 - margin)`` times the original robot's at each height
  the original reaches (no bound where it cannot reach). Every design, the original and
  design C included, is scored under the same requirement.

Each design's ``paper_cost`` is the published cost of its solved postures (the
requirement's penalty excluded), so both formulations' costs compare directly.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import ConfigError
from .design_search import design_c_multipliers
from .hardware import DesignEvaluation, HardwareTask, evaluate_design, hardware_task, optimize_hardware

HEIGHTS = (0.8, 1.0, 1.2, 1.5)
SUBJECT = 4


def _subject(reference_dir: Path, dtype):
    from ..robots.human import reference_human

    return reference_human(SUBJECT, reference_dir=reference_dir, dtype=dtype)


def _record(task: HardwareTask, ev: DesignEvaluation) -> dict[str, Any]:
    w = task.posture.weights
    conv = np.asarray(ev.converged, bool)
    paper = w.robot * np.asarray(ev.robot_torque_norm) ** 2 + w.human * np.asarray(ev.human_torque_norm) ** 2
    return {
        "design": dict(zip(task.space.names, np.asarray(ev.design, float).round(4).tolist())),
        "converged": conv.tolist(),
        "violation": np.asarray(ev.violation, float).tolist(),
        "paper_cost": float(paper.sum() + w.com / ev.z_com0**2) if conv.all() else None,
        "cost": float(ev.cost) if np.isfinite(ev.cost) else None,
        "l5s1": [float(v) if c else None for v, c in zip(np.asarray(ev.l5s1, float), conv)],
        "robot_torque_norm": np.asarray(ev.robot_torque_norm, float).tolist(),
        "human_torque_norm": np.asarray(ev.human_torque_norm, float).tolist(),
        "z_com0": float(ev.z_com0),
        "robot_height": float(ev.robot_height),
        "robot_mass": float(ev.robot_mass),
    }


def acceptance(rows: dict[str, dict], heights, baseline: dict | None = None) -> dict[str, Any]:
    """The two checks on one formulation's rows: optimized cost <= design C's, and |L5-S1|
    lower than the original robot's at every height the original reaches.

    ``baseline``: the original robot's row the L5-S1 check compares with (default: this
    formulation's ``original`` row). Under the requirement it is the paper formulation's
    original, whose torques define the bounds: the question is whether the new design,
    solved under the requirement, relieves the human against today's robot.
    """
    opt, c = rows["optimized"], rows["C"]
    orig = rows["original"] if baseline is None else baseline
    reach = [i for i, ok in enumerate(orig["converged"]) if ok]
    lower = {
        f"{heights[i]:g}": opt["l5s1"][i] is not None and abs(opt["l5s1"][i]) < abs(orig["l5s1"][i]) for i in reach
    }
    cost_ok = opt["paper_cost"] is not None and (c["paper_cost"] is None or opt["paper_cost"] <= c["paper_cost"])
    return {
        "cost_not_above_C": bool(cost_ok),
        "l5s1_lower_than_original": lower,
        "original_unreachable_heights": [heights[i] for i, ok in enumerate(orig["converged"]) if not ok],
        "pass": bool(cost_ok and all(lower.values())),
    }


def compare_designs(
    reference_dir,
    *,
    margin: float = 0.1,
    restarts: int = 4,
    seed: int = 0,
    log: Callable[[str], None] = lambda msg: None,
) -> dict[str, Any]:
    """Solve the paper's hardware problem in both formulations (module docstring) and score
    the original robot, design C and the optimized design under each.

    Args:
        reference_dir: folder with ``robot/model_C.urdf`` and ``human/humanSubject04_48dof.urdf``.
        margin: the requirement's relative margin below the original's |L5-S1| (0 <= margin < 1).
        restarts: posture restarts per height when scoring a design.

    Returns:
        ``{"heights", "subject", "margin", "formulations": {name: {"l5s1_limits", "rows":
        {original, C, optimized}, "acceptance", "seconds"}}}``.
    """
    from ..robots import stickbot, stickbot_design_space
    from ..robots.box import box_load

    if not 0 <= margin < 1:
        raise ConfigError(f"--margin must be in [0, 1), got {margin}")
    reference_dir = Path(reference_dir)
    dtype = np.float64
    human = _subject(reference_dir, dtype)
    load = box_load(dtype=dtype)
    space = stickbot_design_space(stickbot(dtype=dtype))
    designs = {"original": space.default, "C": design_c_multipliers(reference_dir)}
    out: dict[str, Any] = {"heights": list(HEIGHTS), "subject": SUBJECT, "margin": margin, "formulations": {}}

    limits = baseline = None
    for name in ("paper", "l5s1_requirement"):
        t0 = time.perf_counter()
        task = hardware_task(space, human, load, HEIGHTS, l5s1_limits=limits)
        rows = {}
        for label, pi in designs.items():
            log(f"[{name}] scoring the {label} design")
            rows[label] = _record(task, evaluate_design(task, pi, human, load, restarts=restarts, seed=seed))
        log(f"[{name}] joint design + postures optimization from the original design")
        res = optimize_hardware(task, human, load, restarts=restarts, seed=seed)
        rows["optimized"] = _record(task, res.evaluation)
        rows["optimized"]["joint_converged"] = bool(res.joint_converged)
        out["formulations"][name] = {
            "l5s1_limits": None if limits is None else [None if not np.isfinite(v) else v for v in limits],
            "rows": rows,
            "acceptance": acceptance(rows, HEIGHTS, None if limits is None else baseline),
            "seconds": time.perf_counter() - t0,
        }
        if limits is None:
            orig = baseline = rows["original"]
            limits = tuple((1 - margin) * abs(v) if ok else np.inf for v, ok in zip(orig["l5s1"], orig["converged"]))
    return out


def _fmt(v, spec=".4g") -> str:
    return "infeasible" if v is None else format(v, spec)


def markdown(result: dict[str, Any], device: str) -> str:
    """The README of ``results/hardware``: one table per formulation, then the checks."""
    hs = result["heights"]
    lines = [
        f"# The paper's hardware problem (subject {result['subject']:02d}, 5 kg box)",
        "",
        "Written by `codesign hardware` (`codesign_jax.tasks.paper_hardware`). Cost "
        "`W1 ||tau_R||^2 + W2 ||tau_H||^2 + W3 (1/z_CoM0)^2` summed over the load heights, W1 = 1e5, "
        "W2 = 1e10, W3 = 1. Every design's postures are solved per height by the same compiled solve; "
        "`optimized` is the joint design + postures optimization started from the original design. "
        "`paper cost` leaves the requirement's penalty out, so the two formulations compare directly.",
        f"Device: {device}; raw numbers in `paper_problem.json`. Why two formulations: docs/cli.md, "
        "`codesign hardware`.",
        "",
    ]
    for f in result["formulations"].values():
        title = (
            "Paper formulation"
            if f["l5s1_limits"] is None
            else f"With the requirement |L5-S1| <= {1 - result['margin']:.2f} x the original's"
        )
        lines += [f"## {title}", ""]
        if f["l5s1_limits"] is not None:
            lim = ", ".join(
                f"{h:g} m: {'none' if v is None else format(v, '.4f')}" for h, v in zip(hs, f["l5s1_limits"])
            )
            lines += [f"Bounds (N m): {lim} (none where the original cannot reach).", ""]
        head = "| design | paper cost | robot height (m) | robot mass (kg) | z_CoM0 (m) | " + " | ".join(
            f"L5-S1 @ {h:g} m (N m)" for h in hs
        )
        lines += [head + " |", "|" + "---|" * (5 + len(hs))]
        for label, r in f["rows"].items():
            l5 = " | ".join(_fmt(v, "+.4f") for v in r["l5s1"])
            lines.append(
                f"| {label} | {_fmt(r['paper_cost'], '.5g')} | {r['robot_height']:.3f} | {r['robot_mass']:.2f} "
                f"| {r['z_com0']:.3f} | {l5} |"
            )
        names = list(next(iter(f["rows"].values()))["design"])
        lines += ["", "| design | " + " | ".join(names) + " |", "|" + "---|" * (1 + len(names))]
        for label, r in f["rows"].items():
            lines.append(f"| {label} | " + " | ".join(f"{v:.3f}" for v in r["design"].values()) + " |")
        a = f["acceptance"]
        lower = ", ".join(f"{h} m: {'yes' if ok else 'no'}" for h, ok in a["l5s1_lower_than_original"].items())
        lines += [
            "",
            f"- Optimized paper cost no higher than design C's: **{'yes' if a['cost_not_above_C'] else 'no'}**.",
            f"- Optimized |L5-S1| below the original's{'' if f['l5s1_limits'] is None else ' (paper formulation)'}"
            f" where the original reaches: {lower}.",
            f"- Heights the original cannot reach: {a['original_unreachable_heights'] or 'none'}.",
            f"- Both checks: **{'pass' if a['pass'] else 'fail'}** ({f['seconds']:.0f} s for this formulation).",
            "",
        ]
    return "\n".join(lines)


__all__ = ["HEIGHTS", "acceptance", "compare_designs", "markdown"]
