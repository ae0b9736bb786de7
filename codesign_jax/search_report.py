"""The figure of a ``codesign optimize`` report: |L5-S1| per load height and the cost of each scored design."""

from __future__ import annotations

from pathlib import Path

#: Colours of the designs, the same in every figure.
COLOURS = {"original": "0.45", "optimized": "tab:red", "design_C": "tab:green"}


def plot_report(rep: dict, path: str | Path) -> Path:
    """PNG of an optimize report (:func:`codesign_jax.cli.optimize.report`): the human's |L5-S1| torque (N m)
    against the load height (m) for each design, and each design's cost; infeasible heights are left out."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    designs = [d for d in ("original", "optimized", "design_C") if d in rep["designs"]]
    heights = np.asarray(rep["heights_m"], float)
    fig, (ax, bx) = plt.subplots(1, 2, figsize=(10.5, 4.4), gridspec_kw={"width_ratios": [3, 2]})
    for name in designs:
        l5 = np.array([np.nan if v is None else v for v in rep["designs"][name]["l5s1_per_height"]], float)
        ax.plot(heights, l5, "o-", c=COLOURS[name], label=name.replace("_", " "))
    ax.set_xlabel("load height (m)")
    ax.set_ylabel(f"human |L5-S1| torque, {rep.get('aggregation_humans', 'worst')} over humans (N m)")
    ax.set_xticks(heights)
    ax.grid(alpha=0.3)
    ax.legend(loc="best", fontsize=9)
    costs = [rep["designs"][d]["cost"] for d in designs]
    bars = bx.bar(range(len(designs)), [np.nan if c is None else c for c in costs], color=[COLOURS[d] for d in designs])
    for bar, c in zip(bars, costs):
        bx.annotate("infeasible" if c is None else f"{c:.4g}", (bar.get_x() + bar.get_width() / 2, 0), ha="center",
                    va="bottom", fontsize=8, rotation=90, xytext=(0, 4), textcoords="offset points")  # fmt: skip
    bx.set_xticks(range(len(designs)), [d.replace("_", " ") for d in designs])
    w = rep.get("weights", {})
    bx.set_ylabel("lifting cost (-)")
    bx.set_title(
        f"W1 |tau_R|^2 + W2 |tau_H|^2 + W3 / z_CoM0^2\nW1 = {w.get('W1', 0):g}, W2 = {w.get('W2', 0):g}, "
        f"W3 = {w.get('W3', 0):g}",
        fontsize=9,
    )
    fig.suptitle(f"codesign optimize {rep['name']} ({rep['method']}; kept {rep['kept']})")
    fig.tight_layout()
    path = Path(path)
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path
