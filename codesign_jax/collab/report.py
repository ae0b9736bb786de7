"""Markdown reports of ``codesign collab`` runs, rendered from their JSON (beside the paper's ergoCub figures)."""

from __future__ import annotations

import json
from pathlib import Path


def render(p: dict) -> str:
    """One run's table next to the paper's figures (the paper: real ergoCub, one human, empty box 0/1/2 kg).

    ``p`` is the JSON ``codesign collab --out`` writes, including ``command``.
    """
    g = p["gains"]
    lines = [
        f"# Collaborative lifting: design {p['design']}, human {p['human']}",
        "",
        f"Reproduce: `{p['command']}`",
        "",
        f"Range {p['range'][0]}-{p['range'][1]} m (planned hand heights "
        f"{', '.join(f'{h:.3f}' for h in p['planned_hand_heights'])} m), motion to {p['top']} m, "
        f"{p['cycles']:g} cycle(s), box {p['box_mass']} kg + payload; gains "
        + ", ".join(f"{k} {v:.3g}" for k, v in g.items())
        + f"; L5-S1 stress threshold {p['threshold']} N m. Simulated in MJX (float64) on {p['device']}; "
        f"plan {p['plan_s']:.0f} s, simulation {p['simulate_s']:.0f} s (compile included).",
        "",
        "| speed m/s | payload kg | tracking mean m | tracking max m | L5-S1 peak alone N m | L5-S1 peak with robot N m "
        "| L5-S1 mean alone | L5-S1 mean with | robot mean torque norm N m | paper peak alone -> with |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    paper = p.get("paper")  # None: the human is not the paper's, nothing to compare with
    for r in p["rollouts"]:
        ref = paper["l5s1_peak"].get(f"{r['payload']:g}") if paper else None
        lines.append(
            f"| {r['speed']:g} | {r['payload']:g} | {r['tracking_mean']:.4f} | {r['tracking_max']:.4f} "
            f"| {r['l5s1_peak_without']:.1f} | {r['l5s1_peak_with']:.1f} | {r['l5s1_mean_without']:.1f} "
            f"| {r['l5s1_mean_with']:.1f} | {r['robot_torque_mean']:.1f} | {f'{ref[0]} -> {ref[1]}' if ref else ''} |"
        )
    s = p["summary"]
    lines += [
        "",
        f"Mean tracking error {s['tracking_mean']:.4f} m"
        + (f" (paper {paper['tracking_mean']})" if paper else "")
        + f", mean of the maxima {s['tracking_max']:.4f} m"
        + (f" (paper {paper['tracking_max_mean']})" if paper else "")
        + f". Human peak L5-S1 with / without the robot: {s['l5s1_peak_with']:.1f} / {s['l5s1_peak_without']:.1f} N m "
        "(mean over rollouts).",
    ]
    if not paper:
        lines.append("")
        lines.append("Not compared with the paper: its figures are of its human (reference subject 04), not this one.")
    if p.get("search"):
        lines += [
            "",
            f"Gain search: best fitness {p['search']['fitness']:.4g} after {p['search']['evaluations']} "
            f"evaluations in {p['search']['seconds']:.0f} s.",
        ]
    return "\n".join(lines) + "\n"


def render_comparison(runs: dict[str, dict], render_command: str) -> str:
    """Designs side by side (same human, motions and gains) next to the paper's ergoCub experiment.

    ``runs`` maps a design label to its ``codesign collab`` JSON. The paper's figures come
    from the built robot (design C) with one person; the rows here are simulations.
    """
    labels = list(runs)
    first = runs[labels[0]]
    paper = first["paper"]
    lines = [
        f"# Collaborative lifting: designs {' and '.join(labels)} beside the paper's ergoCub experiment",
        "",
        f"Rendered from the JSON of each run (`{render_command}`; a test re-renders it). The runs:",
        "",
    ]
    for label, p in runs.items():
        lines.append(f"- {label}: `{p['command']}`")
    lines += [
        "",
        f"Human {first['human']}, range {first['range'][0]}-{first['range'][1]} m, motion to {first['top']} m, "
        f"box {first['box_mass']} kg + payload. The paper's hardware experiment used the built robot (design C). "
        '"Alone" is the human in the posture planned together with each design, without the robot\'s support: '
        "the plan differs between designs, so that column does too.",
        "",
        "| speed m/s | payload kg | "
        + " | ".join(f"{lab}: L5-S1 peak alone -> with robot N m" for lab in labels)
        + " | paper (design C, hardware) alone -> with | "
        + " | ".join(f"{lab}: tracking mean m" for lab in labels)
        + " |",
        "|---|---|" + "---|" * (2 * len(labels) + 1),
    ]
    keyed = {lab: {(r["speed"], r["payload"]): r for r in p["rollouts"]} for lab, p in runs.items()}
    for key in sorted(set.intersection(*(set(k) for k in keyed.values()))):
        rows = [keyed[lab][key] for lab in labels]
        ref = paper["l5s1_peak"].get(f"{key[1]:g}")
        lines.append(
            f"| {key[0]:g} | {key[1]:g} | "
            + " | ".join(f"{r['l5s1_peak_without']:.1f} -> {r['l5s1_peak_with']:.1f}" for r in rows)
            + f" | {f'{ref[0]} -> {ref[1]}' if ref else ''} | "
            + " | ".join(f"{r['tracking_mean']:.4f}" for r in rows)
            + " |"
        )
    lines += ["", "| design | mean tracking error m | mean of the maxima m | L5-S1 peak with / without robot N m |"]
    lines.append("|---|---|---|---|")
    for lab, p in runs.items():
        s = p["summary"]
        lines.append(
            f"| {lab} | {s['tracking_mean']:.4f} | {s['tracking_max']:.4f} | "
            f"{s['l5s1_peak_with']:.1f} / {s['l5s1_peak_without']:.1f} |"
        )
    lines.append(f"| paper (design C, hardware) | {paper['tracking_mean']} | {paper['tracking_max_mean']} | |")
    return "\n".join(lines) + "\n"


def render_file(json_path: str | Path) -> str:
    """:func:`render` of a JSON file."""
    return render(json.loads(Path(json_path).read_text()))


def render_comparison_files(render_command: str, **json_paths: str | Path) -> str:
    """:func:`render_comparison` of JSON files (label=path)."""
    return render_comparison({k: json.loads(Path(v).read_text()) for k, v in json_paths.items()}, render_command)
