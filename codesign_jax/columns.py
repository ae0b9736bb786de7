"""Readable labels, with units, of the columns of a sweep's results (plots, tables, the viewer's sliders).

``column_label("human_l5s1_torque")`` is "human |L5-S1| torque (N m)"; per-problem columns
``<metric>__h<height>__<human>`` read "L5-S1 torque at 0.8 m, gs04 (N m)"; a design parameter
reads "thigh length multiplier (-)". Unknown columns keep their name, with underscores as spaces.
"""

from __future__ import annotations

#: (label, unit) of the metric columns the evaluators write (docs/sweeps.md lists them).
METRICS: dict[str, tuple[str, str]] = {
    "robot_mass": ("robot mass", "kg"),
    "robot_height": ("robot height", "m"),
    "z_com0": ("CoM height at zero joints", "m"),
    "arm_reach": ("arm reach", "m"),
    "gravity_torque_norm": ("standing gravity torque, 2-norm", "N m"),
    "gravity_torque_max": ("standing gravity torque, largest", "N m"),
    "cost": ("lifting cost W1|tau_R|^2 + W2|tau_H|^2 + W3/z_CoM0^2, aggregated", "-"),
    "feasible": ("feasible at every height", "0/1"),
    "human_l5s1_torque": ("human |L5-S1| torque, aggregated", "N m"),
    "robot_torque_norm": ("robot joint torque 2-norm, aggregated", "N m"),
    "human_torque_norm": ("human joint torque 2-norm, aggregated", "N m"),
    "l5s1_torque": ("L5-S1 torque", "N m"),
    "robot_torque": ("robot joint torque, 2-norm", "N m"),
    "converged": ("posture converged", "0/1"),
}


def column_label(name: str, maximize: bool = False) -> str:
    """A readable label of column ``name`` with its unit; '(max)' is added for a maximized objective."""
    from .config import design_space_names

    base, _, rest = name.partition("__")
    if base in METRICS:
        text, unit = METRICS[base]
        for part in rest.split("__") if rest else []:
            text += f" at {part[1:]} m" if part.startswith("h") and _number(part[1:]) else f", {part}"
        label = f"{text} ({unit})"
    elif name.removesuffix("_density") in design_space_names("stickbot"):
        what = "density multiplier" if name.endswith("_density") else "length multiplier"
        label = f"{name.removesuffix('_density').replace('_', ' ')} {what} (-)"
    else:
        label = name.replace("_", " ")
    return label + (", maximized" if maximize else "")


def _number(text: str) -> bool:
    try:
        float(text)
    except ValueError:
        return False
    return True


def column_unit(name: str) -> str:
    """The unit of column ``name`` ('-' where it has none or is unknown)."""
    return METRICS.get(name.partition("__")[0], ("", "-"))[1]


def hypervolume_unit(objectives) -> str:
    """The unit of a hypervolume over ``objectives``: the product of theirs ('N m x m')."""
    units = [column_unit(o) for o in objectives if column_unit(o) not in ("-", "0/1")]
    return " x ".join(units) if units else "-"
