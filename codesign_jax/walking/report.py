"""The walking results README, rendered from a ``codesign walk --search`` JSON (gait grids and limits)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from .metrics import gait_limits

# The paper's hardware figures (ergoCub vs its predecessor, their own controller).
PAPER = {"C": {"max_step": 0.35, "min_duration": 0.5}, "predecessor": {"max_step": 0.28, "min_duration": 0.8}}
RENDER_COMMAND = "python -m codesign_jax.reports results/walking/README.md"


def _fmt(x: float, unit: str = "") -> str:
    return "-" if not np.isfinite(x) else f"{x:.2f}{unit}"


def render(result: dict) -> str:
    """Markdown of a gait search result (the JSON ``codesign walk --search --out`` writes).

    Every table is computed here from the raw per-rollout ``walks`` grid with
    :func:`~codesign_jax.walking.metrics.gait_limits`; the JSON must also carry
    ``command`` (the command that produced it).
    """
    labels = list(result["labels"])
    lengths, durations = np.asarray(result["lengths"], float), np.asarray(result["durations"], float)
    walks = np.asarray(result["walks"], bool)
    lim = gait_limits(walks, lengths, durations)
    designs = np.asarray(result["designs"], float)
    out = [
        f"# Walking: {' vs '.join(labels)} (MJX)",
        "",
        "Same controller and settings for every design (`codesign_jax.walking` defaults). The rollouts:",
        "",
        "```bash",
        result["command"],
        "```",
        "",
        f"This page is rendered from that JSON (`{RENDER_COMMAND}`; a test re-renders it).",
        "",
    ]
    for label, pi in zip(labels, designs):
        out.append(f"Design {label}: multipliers {', '.join(f'{v:.3f}' for v in pi)}.")
    out += ["", "Walks (W) / falls or falls short (.); rows = step length L (m), columns = step duration T (s):", ""]
    for i, label in enumerate(labels):
        out += [f"**{label}**", "", "| L \\ T | " + " | ".join(f"{t:g}" for t in durations) + " |"]
        out.append("|---|" + "---|" * len(durations))
        for l, L in enumerate(lengths):
            out.append(f"| {L:.2f} | " + " | ".join("W" if w else "." for w in walks[i, l]) + " |")
        out.append("")
    out += [
        "## Gait limits",
        "",
        "Definition (docs/walking.md, `walking.metrics.gait_limits`): along one grid line, from the easy end "
        "(short steps, slow steps), skip the gaits that fail before the first one that walks; the limit is the "
        "last gait of that first run of walking gaits.",
        "",
        f"| design | longest step that walks (m) | longest step at T = {durations[0]:g} s (m) |",
        "|---|---|---|",
    ]
    for i, label in enumerate(labels):
        out.append(f"| {label} | {_fmt(lim['longest_step'][i])} | {_fmt(lim['max_step_length'][i, 0])} |")
    out += ["", "| step length L (m) | " + " | ".join(f"{lab}: shortest T that walks (s)" for lab in labels) + " |"]
    out.append("|---|" + "---|" * len(labels))
    for l, L in enumerate(lengths):
        out.append(
            f"| {L:.2f} | " + " | ".join(_fmt(lim["min_step_duration"][i, l]) for i in range(len(labels))) + " |"
        )
    if len(labels) == 2:
        out += ["", *_against_paper(labels, lengths, lim)]
    out += [
        "",
        "For a fallen rollout, `distance` is the CoM travel up to the moment the fall was detected; the torque and "
        "energy sums stop there too. Some fallen rollouts diverge numerically (`nonfinite` true), so only `walks` "
        "and `fell` carry meaning there; the limits above use only `walks`.",
    ]
    return "\n".join(out) + "\n"


def _against_paper(labels, lengths, lim) -> list[str]:
    a, b = labels
    la, lb = lim["longest_step"]
    lines = [
        "## Against the paper's claim",
        "",
        f"The paper reports, on hardware with its own controller: {PAPER['C']['max_step']} m maximum step and "
        f"{PAPER['C']['min_duration']} s minimum step duration for the built robot (design C), against "
        f"{PAPER['predecessor']['max_step']} m and {PAPER['predecessor']['min_duration']} s for its predecessor.",
        "",
        f"- Longest step that walks: {b} {_fmt(lb, ' m')}, {a} {_fmt(la, ' m')} "
        f"({'longer steps reproduced' if lb > la else 'longer steps not reproduced'}).",
    ]
    ta, tb = lim["min_step_duration"]
    shorter = [f"{L:.2f}" for L, x, y in zip(lengths, ta, tb) if np.isfinite(y) and (not np.isfinite(x) or y < x)]
    longer = [f"{L:.2f}" for L, x, y in zip(lengths, ta, tb) if np.isfinite(x) and (not np.isfinite(y) or y > x)]
    same = [f"{L:.2f}" for L, x, y in zip(lengths, ta, tb) if np.isfinite(x) and np.isfinite(y) and x == y]
    lines.append(
        f"- Shortest step duration that walks, {b} against {a}: shorter (or only {b} walks) at L = "
        f"{', '.join(shorter) or 'none'} m; equal at {', '.join(same) or 'none'} m; longer (or only {a} walks) at "
        f"{', '.join(longer) or 'none'} m."
    )
    lines.append(
        "- These numbers come from one compact controller in simulation: comparable with each other, not with "
        "the hardware figures."
    )
    return lines


def render_file(json_path: str | Path) -> str:
    """:func:`render` of a JSON file."""
    return render(json.loads(Path(json_path).read_text()))
