"""The page and figure of the informative co-design problem, rendered from committed JSON alone.

``results/sensitivity/informative/README.md`` states, for every committed sensitivity map, the
informative setting it yields (:func:`codesign_jax.sensitivity.preset.informative_setting`) or that
none of its cells reaches the need, with the map's heatmap; and, where ``result.json`` of
``codesign informative`` is committed, the searches' designs against the original and the
paper's designs B and C as built, per height with noise bars (:func:`plot_comparison`), the
robot's torque, the reached share and the walking check beside them.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np

from .informative import seed_range
from .preset import informative_setting
from .report import heatmap_name
from .stats import INFORMATIVE_RATIO

FIGURE = "comparison.png"
RESULT = "result.json"
RENDER = "python -m codesign_jax.reports results/sensitivity/informative/README.md"


def _v(x) -> float:
    return np.nan if x is None else float(x)


def plot_comparison(result: dict[str, Any], path: str | Path) -> Path:
    """|L5-S1| (mean over humans, bars: min-max over the seed sets; hollow: the worst human), the robot's
    torque norm and the reached share per height, one marker per design."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    hs = result["heights"]
    labels = list(result["designs"])
    fig, axes = plt.subplots(1, 3, figsize=(15, 5.4), dpi=110)
    width = 0.8 / max(len(labels), 1)
    x = np.arange(len(hs))
    for k, label in enumerate(labels):
        d = result["designs"][label]
        xs = x - 0.4 + width * (k + 0.5)
        mid = np.array([_v(v[0]) for v in d["l5s1_mean"]])
        rng = [seed_range(v) for v in d["l5s1_mean"]]
        lo = np.array([mid[i] - _v(a) if a is not None else 0.0 for i, (a, _) in enumerate(rng)])
        hi = np.array([_v(b) - mid[i] if b is not None else 0.0 for i, (_, b) in enumerate(rng)])
        axes[0].errorbar(
            xs, mid, yerr=[np.maximum(lo, 0), np.maximum(hi, 0)], fmt="o", capsize=3, color=f"C{k}", label=label
        )
        axes[0].plot(xs, [_v(v[0]) for v in d["l5s1_worst"]], "o", mfc="none", color=f"C{k}")
        axes[1].plot(xs, [_v(v[0]) for v in d["robot_torque_mean"]], "s", color=f"C{k}")
        axes[2].bar(xs, [_v(v[0]) for v in d["reached"]], width=width, color=f"C{k}")
    titles = (
        "|L5-S1| (N m): mean over humans (bar: seed sets), hollow: worst human",
        "robot joint-torque norm (N m), mean over humans",
        "share of humans reached (converged posture)",
    )
    for ax, title in zip(axes, titles):
        ax.set_xticks(x, [f"{h:g}" for h in hs])
        ax.set_xlabel("hand (box) height (m)")
        ax.set_title(title, fontsize=9)
    axes[0].set_ylim(bottom=0)
    axes[2].set_ylim(0, 1.05)
    handles, names = axes[0].get_legend_handles_labels()
    fig.legend(handles, names, loc="lower center", ncol=min(len(names), 5), fontsize=8, frameon=False)
    fig.suptitle(
        f"informative problem: effort '{result['effort']}', {result['load_mass']:g} kg box, "
        f"{len(result['humans'])} humans, {result['budget']['seeds']} seed sets",
        fontsize=10,
    )
    fig.tight_layout(rect=(0, 0.1, 1, 1))
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, metadata={"Software": None})
    plt.close(fig)
    return path


def _f(v, spec=".3g") -> str:
    return "n/a" if v is None else format(v, spec)


def _result_lines(result: dict[str, Any], folder: str) -> list[str]:
    hs, b = result["heights"], result["budget"]
    lines = [
        "## The searches on the preset",
        "",
        f"Reproduce: `codesign informative {result['source']} --reference-dir ../shared/reference --out {folder}` "
        f"(population {b['population']} x {b['generations']} generations, joint solve {b['joint_iterations'][0]} x "
        f"{b['joint_iterations'][1]}, {b['restarts']} posture restarts, {b['seeds']} seed sets; "
        f"{result['seconds']['total']:.0f} s on {result.get('device', 'unknown')}). Effort `{result['effort']}`, "
        f"{result['load_mass']:g} kg box, heights {', '.join(f'{h:g}' for h in hs)} m, humans "
        f"{', '.join(result['humans'])}.",
        "",
        f"![comparison]({FIGURE})",
        "",
        "| search (method / humans) | kept | fitness | " + " | ".join(result["config"]["design"]["parameters"]) + " |",
        "|---|---|---|" + "---|" * len(result["config"]["design"]["parameters"]),
    ]
    for key, s in result["searches"].items():
        lines.append(
            f"| {key} | {s['kept']} | {s['fitness']:.6g} | " + " | ".join(f"{v:.3f}" for v in s["design"]) + " |"
        )
    walk = result.get("walking")
    lines += [
        "",
        "Per height: |L5-S1| mean over the humans at seed set 0 [min - max over the seed sets], the worst human, "
        "the robot's joint-torque norm (mean over the humans), the share of humans with a converged posture"
        + (
            f"; walking check: walks {walk['gait']['step_length']:g} m steps every {walk['gait']['step_duration']:g} s "
            "(MJX; B and C by their multiplier reconstructions)."
            if walk
            else "."
        ),
        "",
        "| design | height (m) | \\|L5-S1\\| mean (N m) | worst human (N m) | robot torque (N m) | reached | walks |",
        "|---|---|---|---|---|---|---|",
    ]
    for label, d in result["designs"].items():
        for i, h in enumerate(hs):
            a, z = seed_range(d["l5s1_mean"][i])
            band = "" if a is None else f" [{a:.3f} - {z:.3f}]"
            w = "n/a" if not walk else "yes" if walk["walks"][label] else "no"
            lines.append(
                f"| {label} | {h:g} | {_f(d['l5s1_mean'][i][0], '.3f')}{band} | {_f(d['l5s1_worst'][i][0], '.3f')} "
                f"| {_f(d['robot_torque_mean'][i][0], '.1f')} | {d['reached'][i][0]:.0%} | {w} |"
            )
    yes = [label for label, v in result["verdicts"].items() if v["every_height"]]
    lines += [
        "",
        f"Outcome: {len(yes)} of {len(result['verdicts'])} searches' designs lower the mean |L5-S1| against the "
        f"original at every height by at least {INFORMATIVE_RATIO:g} times the noise"
        + (
            f" ({', '.join(yes)})."
            if yes
            else "; on these humans the setting does not give a ranking beyond the noise."
        ),
        "",
        f"Does the optimized design lower the mean |L5-S1| against the original at every height by at least "
        f"{INFORMATIVE_RATIO:g} x the noise (the larger seed spread of the two designs)?",
        "",
        "| design | " + " | ".join(f"{h:g} m: margin / noise" for h in hs) + " | every height |",
        "|---|" + "---|" * len(hs) + "---|",
    ]
    for label, v in result["verdicts"].items():
        cells = [
            f"{_f(p['margin'], '+.3f')} / {_f(p['noise'], '.3f')} {'yes' if p['beyond'] else 'no'}"
            for p in v["per_height"]
        ]
        lines.append(f"| {label} | " + " | ".join(cells) + f" | **{'yes' if v['every_height'] else 'no'}** |")
    return lines + [""]


def page(root: str | Path, shown: str = "results/sensitivity") -> str:
    """``results/sensitivity/informative/README.md`` from the maps under ``root`` and ``informative/result.json``."""
    root = Path(root)
    lines = [
        "# The informative co-design problem: where the ergonomic objective can rank designs",
        "",
        f"A setting (effort model, load mass, heights, humans) is informative where the designs' |L5-S1| (mean "
        f"over the humans) spans at least {INFORMATIVE_RATIO:g} noise floors on a sensitivity map "
        f"(`{shown}/README.md`). From each committed map, the setting with the most such heights under one effort "
        "model and load mass (`codesign_jax.sensitivity.preset.informative_setting`); `codesign informative "
        "--from-map MAP/summary.json --write PRESET.toml` writes it as a configuration. Rendered from the committed JSON by "
        f"`{RENDER}`.",
        "",
    ]
    for path in sorted(root.glob("*/summary.json")):
        summary = json.loads(path.read_text())
        name = path.parent.name
        s = informative_setting(summary)
        lines += [f"## Map `{shown}/{name}` ({summary['device']})", ""]
        if s is None:
            lines += [
                f"No setting of this map gives design differences of {INFORMATIVE_RATIO:g} noise floors under any "
                "effort model: its heatmaps show every cell's ratio.",
                "",
            ]
        else:
            ratios = ", ".join(f"{h:g} m: {r:.1f}x" for h, r in zip(s["heights"], s["ratios"]))
            lines += [
                f"Informative setting: effort `{s['effort']}`, {s['load_mass']:g} kg box, heights {ratios} "
                f"(humans of the map: {', '.join(s['humans'])}).",
                "",
            ]
        lines += [f"![{name} {e}](../{name}/{heatmap_name(e)})" for e in summary["efforts"]] + [""]
    result = root / "informative" / RESULT
    if result.is_file():
        lines += _result_lines(json.loads(result.read_text()), f"{shown}/informative")
    else:
        lines += ["No search on an informative preset is committed yet.", ""]
    return "\n".join(lines)


__all__ = ["FIGURE", "RESULT", "page", "plot_comparison"]
