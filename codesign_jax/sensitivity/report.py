"""Figures and the page of sensitivity maps, rendered from their ``summary.json`` alone.

:func:`plot_heatmaps` draws one PNG per effort model: a panel per quantity, height x load
mass, colour = design spread / noise floor (log scale; 1 = the noise, 10 = a ranking's
need), each cell labelled with the spread and the noise in N m. :func:`page` writes
``results/sensitivity/README.md`` from every committed map.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np

from .stats import INFORMATIVE_RATIO, QUANTITIES, informative_cells

COMMAND = "codesign sensitivity"
RENDER = "python -m codesign_jax.reports results/sensitivity/README.md"


def heatmap_name(effort: str) -> str:
    return f"heatmap_{effort}.png"


def _arr(x) -> np.ndarray:
    return np.asarray(x, dtype=float)


def _short(v: float) -> str:
    """Two significant digits, no exponent (cell labels)."""
    return f"{v:.2g}" if abs(v) < 10 else f"{v:.0f}"


def plot_heatmap(summary: dict[str, Any], effort: str, path: str | Path, group: str = "mean") -> Path:
    """The heatmap PNG of one effort model (module docstring)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.colors import LogNorm

    hs, loads = summary["heights"], summary["load_masses"]
    maps = summary["maps"][effort]
    fig, axes = plt.subplots(
        1, len(QUANTITIES), figsize=(5.2 * len(QUANTITIES) + 1.2, 1.8 + 0.62 * len(hs)), dpi=110, layout="constrained"
    )
    norm = LogNorm(vmin=0.1, vmax=100.0)
    for ax, (q, label) in zip(np.atleast_1d(axes), QUANTITIES.items()):
        m = maps[q][group]
        ratio, spread, noise = _arr(m["ratio"]), _arr(m["spread"]), _arr(m["noise"])
        shown = np.clip(np.where(np.isfinite(ratio), ratio, np.nan), 0.1, 100.0)
        im = ax.imshow(shown, origin="lower", cmap="RdYlGn", norm=norm, aspect="auto")
        for i in range(len(hs)):
            for j in range(len(loads)):
                if np.isfinite(ratio[i, j]):
                    text = f"{_short(ratio[i, j])}x\n{_short(spread[i, j])} / {_short(noise[i, j])}"
                else:
                    text = "no\nconverged\npair"
                ax.text(j, i, text, ha="center", va="center", fontsize=7)
        ax.set_xticks(range(len(loads)), [f"{m:g}" for m in loads])
        ax.set_yticks(range(len(hs)), [f"{h:g}" for h in hs])
        ax.set_xlabel("load mass (kg)")
        ax.set_ylabel("hand (box) height (m)")
        ax.set_title(f"{label}: design spread / noise\ncell: ratio, spread / noise (N m)", fontsize=9)
    bar = fig.colorbar(im, ax=axes, shrink=0.95)
    bar.set_label("(p95 - p5 over designs) / noise floor")
    for v in (1.0, INFORMATIVE_RATIO):
        bar.ax.axhline(v, color="k", lw=1)
    who = "mean over humans" if group == "mean" else group
    fig.suptitle(
        f"effort model '{effort}': {len(summary['designs'])} designs, {who}, noise over {summary['seeds']} "
        f"seed sets of {summary['noise_designs']} designs ({summary['device']})",
        fontsize=10,
    )
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, metadata={"Software": None})
    plt.close(fig)
    return path


def write_heatmaps(summary: dict[str, Any], folder: str | Path) -> list[Path]:
    """Every effort model's heatmap of ``summary`` into ``folder``."""
    return [plot_heatmap(summary, e, Path(folder) / heatmap_name(e)) for e in summary["efforts"]]


def screen_lines(summary: dict[str, Any]) -> list[str]:
    """A few lines for the terminal: the largest ratios of |L5-S1| and whether any reaches the need."""
    top = informative_cells(summary, least=0.0)[:5]
    out = [f"|L5-S1| (mean over humans): largest design spread / noise floor ({summary['status']} map):"]
    out += [f"  {r:7.2f}x  effort {e}, {h:g} m, {m:g} kg" for r, e, h, m in top]
    n = len(informative_cells(summary))
    out.append(f"cells at >= {INFORMATIVE_RATIO:g}x the noise floor: {n}")
    return out


def _f(v, spec=".3g") -> str:
    return "n/a" if v is None else format(v, spec)


def _table(summary: dict, effort: str, quantity: str, group: str = "mean") -> list[str]:
    m = summary["maps"][effort][quantity][group]
    lines = [
        "| height (m) | load (kg) | converged | p5 | p50 | p95 | spread | original | best | original - best "
        "| noise | spread / noise |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for i, h in enumerate(summary["heights"]):
        for j, load in enumerate(summary["load_masses"]):
            c = {k: m[k][i][j] for k in m}
            lines.append(
                f"| {h:g} | {load:g} | {_f(c['converged_share'], '.0%')} | {_f(c['p5'])} | {_f(c['p50'])} "
                f"| {_f(c['p95'])} | {_f(c['spread'])} | {_f(c['original'])} | {_f(c['best'])} "
                f"| {_f(c['best_vs_original'])} | {_f(c['noise'])} | {_f(c['ratio'], '.2f')} |"
            )
    return lines


def _map_section(summary: dict, folder: str) -> list[str]:
    cfg, hs = summary["config"], summary["heights"]
    s = cfg["solver"]
    top = informative_cells(summary)
    lines = [
        f"## `{folder}` ({summary['device']}, {summary['status']})",
        "",
        f"Reproduce: `{COMMAND} {summary['source']}` (writes `{folder}/`). {len(summary['designs'])} designs (the "
        f"original and {len(summary['designs']) - 1} Sobol designs of the 8 multipliers in "
        f"{cfg['design']['bounds'][cfg['design']['parameters'][0]]}), humans {', '.join(summary['humans'])}, hand "
        f"heights {', '.join(f'{h:g}' for h in hs)} m, load masses "
        f"{', '.join(f'{m:g}' for m in summary['load_masses'])} kg. Posture solver: {s['outer_iterations']} x "
        f"{s['inner_iterations']} iterations, {summary['restarts']} restarts per problem"
        f"{', Broyden steps' if s.get('broyden') else ''}, tol {s['tol']:g}, {cfg['run']['precision']}. Noise floor: "
        f"the largest spread of a quantity over {summary['seeds']} independent seed sets, over the first "
        f"{summary['noise_designs']} designs (the original first).",
        "",
    ]
    if top:
        lines.append(
            f"Cells where the designs' |L5-S1| spans at least {INFORMATIVE_RATIO:g} noise floors (mean over humans):"
        )
        lines += [f"- effort `{e}`, {h:g} m, {m:g} kg: {r:.1f}x" for r, e, h, m in top[:10]] + [""]
    else:
        best = informative_cells(summary, least=0.0)[:3]
        lines.append(
            f"No cell's |L5-S1| spread across designs reaches {INFORMATIVE_RATIO:g} noise floors (mean over humans); "
            "the largest: " + "; ".join(f"effort `{e}`, {h:g} m, {m:g} kg: {r:.2f}x" for r, e, h, m in best) + "."
        )
        lines.append("")
    for e in summary["efforts"]:
        sec = summary["seconds"].get(e, {})
        took = f"{sum(sec.get(k, 0.0) for k in ('build_s', 'warm_s', 'rows_s')):.0f} s in its last run" if sec else ""
        lines += [
            f"### effort `{e}`" + (f" ({took})" if took else ""),
            "",
            f"![{e}]({Path(folder).name}/{heatmap_name(e)})",
            "",
        ]
        for q, label in QUANTITIES.items():
            lines += [f"{label} (N m), mean over humans:", ""] + _table(summary, e, q) + [""]
    return lines


def page(root: str | Path, shown: str = "results/sensitivity") -> str:
    """``results/sensitivity/README.md`` from every ``<root>/*/summary.json``."""
    root = Path(root)
    found = sorted(root.glob("*/summary.json"))
    lines = [
        "# Where robot design moves the human's back: design spread against the solver's noise",
        "",
        "For each human effort model, hand (box) height and load mass: how far apart the designs of the 8-multiplier "
        "space put the human's |L5-S1| torque, the human's joint-torque norm and the robot's joint-torque norm "
        "(p5 / p50 / p95 across designs, the original design and the best), next to the noise floor measured in "
        "the same run: the spread of the same quantity over independent restart sets (seed sets) of the same "
        "design. A design ranking on a quantity means something only where the designs span several noise floors; "
        f"{INFORMATIVE_RATIO:g} is the need set here. Every design is scored by `codesign_jax.problem.score` from the "
        "original design's solved postures, as a sweep or a search scores it. Each ratio is an estimate from the "
        "noise designs' few seed sets, and the largest of many cells tends to overstate its setting's ratio: "
        "`codesign informative` measures the noise again, design by design, on the setting it picks "
        "(`informative/README.md`).",
        "",
        f"Rendered from each map's `summary.json` by `{RENDER}`; the heatmaps by the command that wrote the map "
        "(re-rendered from the same JSON by the tests). Raw rows: each folder's `scores.parquet`.",
        "",
    ]
    if not found:
        return "\n".join(lines + ["No map is committed yet.", ""])
    for path in found:
        summary = json.loads(path.read_text())
        lines += _map_section(summary, f"{shown}/{path.parent.name}")
    return "\n".join(lines)


__all__ = ["COMMAND", "heatmap_name", "page", "plot_heatmap", "screen_lines", "write_heatmaps"]
