"""The informative co-design problem read off a sensitivity map: the heights, load mass, humans and effort
model where the designs' |L5-S1| spans at least :data:`~codesign_jax.sweep.noise.INFORMATIVE_RATIO` noise
floors, written as a lifting sweep configuration (``codesign informative --from-map``).

:func:`informative_setting` picks, under each effort model and load mass, the heights whose cell of the
map (mean over the map's humans) reaches the need; the setting kept is the one with the most such
heights (ties: the larger least ratio). :func:`preset_toml` writes it as a configuration for
``codesign sweep`` / ``codesign optimize`` on the map's design space, humans and solver settings,
with its noise floor measured at the end of a sweep (``task.noise_seeds``). None: no setting of the
map reaches the need, which is a finding of the map and is stated on its page.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from .stats import INFORMATIVE_RATIO

#: The preset's name (its configuration's ``run.name``).
PRESET_NAME = "back_load"


def informative_setting(summary: dict[str, Any], least: float = INFORMATIVE_RATIO, quantity: str = "l5s1"):
    """The setting of the module docstring, or None where no cell reaches ``least`` noise floors.

    Returns ``{"effort", "load_mass", "heights", "ratios", "humans", "least"}`` (ratios per kept height).
    """
    best, key = None, None
    for effort in summary["efforts"]:
        ratio = np.asarray(summary["maps"][effort][quantity]["mean"]["ratio"], dtype=float)
        for j, load in enumerate(summary["load_masses"]):
            rows = [i for i, _ in enumerate(summary["heights"]) if np.isfinite(ratio[i, j]) and ratio[i, j] >= least]
            if not rows:
                continue
            k = (len(rows), float(np.min(ratio[rows, j])))
            if key is None or k > key:
                key = k
                best = {
                    "effort": effort,
                    "load_mass": float(load),
                    "heights": [float(summary["heights"][i]) for i in rows],
                    "ratios": [float(ratio[i, j]) for i in rows],
                    "humans": list(summary["humans"]),
                    "least": least,
                }
    return best


def _toml_value(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, str):
        return f'"{v}"'
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    if isinstance(v, dict):
        return "{ " + ", ".join(f"{k} = {_toml_value(x)}" for k, x in v.items()) + " }"
    return repr(v)


def preset_toml(
    summary: dict[str, Any], setting: dict[str, Any], source: str, name: str = PRESET_NAME, subjects=None
) -> str:
    """The configuration text of ``setting`` (:func:`informative_setting`) of the map ``summary`` read
    from ``source``: its design space and solver, the setting's heights, load mass and effort, and the
    reference ``subjects`` (default: the map's humans)."""
    cfg = summary["config"]
    if subjects is None:
        subjects = [int(h[1:]) for h in setting["humans"] if h.startswith("s") and h[1:].isdigit()]
        generated = [int(h[2:]) for h in setting["humans"] if h.startswith("gs")]
    else:
        subjects, generated = [int(v) for v in subjects], []
    ratios = ", ".join(f"{h:g} m: {r:.1f}x" for h, r in zip(setting["heights"], setting["ratios"]))
    lines = [
        f"# The informative co-design problem of the sensitivity map {source}, written by",
        f"#   codesign informative --from-map {source} --subjects {','.join(map(str, subjects))} --write <this file>",
        f"# Under effort '{setting['effort']}' with a {setting['load_mass']:g} kg box the designs' |L5-S1| (mean over",
        f"# the map's humans {', '.join(setting['humans'])}) spans at least {setting['least']:g} noise floors at these",
        f"# heights ({ratios}).",
        "#   codesign informative <this file> --reference-dir ../shared/reference",
        "",
        "[run]",
        f'name = "{name}"',
        'output = "results"',
        f"chunk_size = {cfg['run']['chunk_size']}",
        f"seed = {cfg['run']['seed']}",
        f'precision = "{cfg["run"]["precision"]}"',
        "",
        "[design]",
        f'space = "{cfg["design"]["space"]}"',
        f"parameters = {_toml_value(cfg['design']['parameters'])}",
        f"bounds = {_toml_value(cfg['design']['bounds'])}",
        "",
        "[sampler]",
        'kind = "sobol"',
        "n = 1024",
        "",
        "[humans]",
        f"subjects = {_toml_value(subjects)}",
    ]
    if generated:
        lines.append(f"generated = {_toml_value(generated)}")
    lines += [
        "",
        "[task]",
        'kind = "lifting"',
        f"heights = {_toml_value(setting['heights'])}",
        f"load_masses = [{setting['load_mass']!r}]",
        f'effort = "{setting["effort"]}"',
        'objectives = ["human_l5s1_torque", "robot_torque_norm", "z_com0"]',
        'maximize = ["z_com0"]',
        'aggregation = { humans = "mean", heights = "mean" }',
        f"weights = {_toml_value(cfg['task']['weights'])}",
        "",
        "[solver]",
    ]
    lines += [f"{k} = {_toml_value(v)}" for k, v in cfg["solver"].items()]
    return "\n".join(lines) + "\n"


__all__ = ["PRESET_NAME", "informative_setting", "preset_toml"]
