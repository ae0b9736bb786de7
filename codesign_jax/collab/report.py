"""Pages and the traces figure of ``codesign collab`` runs, rendered from their JSON (beside the paper's figures)."""

from __future__ import annotations

import json
from pathlib import Path


def _pct(x: float) -> str:
    return f"{100 * x:+.0f} %"


def _paper(payload_kg: float, paper: dict | None) -> str:
    """The paper's alone -> with peaks at a payload ('' where it has none, or for another human than its own)."""
    ref = None if paper is None else paper["l5s1_peak"].get(f"{payload_kg:g}")
    if not ref:
        return ""
    return f"{ref[0]} -> {ref[1]} ({_pct((ref[1] - ref[0]) / ref[0])})"


def _cycles(c: float) -> str:
    return "the lift up, then holding it" if c == 0.5 else f"{c:g} up/down cycle(s)"


def _flag(row: dict) -> str:
    return "**worse**" if row["worse"] else ("non-finite" if row["nonfinite"] else "")


def render(p: dict) -> str:
    """The comparison page of one run: per rollout (one human) or per motion over humans (mean and worst).

    ``p`` is the JSON ``codesign collab --out`` writes, including ``command``.
    """
    lines = _header(p)
    if len(p["comparison"]["humans"]) == 1:
        lines += _rollout_table(p)
    else:
        lines += _motion_table(p)
        if p.get("paper"):
            lines += _paper_human_table(p)
    lines += _summary_table(p)
    lines += _flagged(p)
    lines += _plans(p)
    lines += _human_postures(p)
    if p.get("search"):
        lines += _gain_search(p)
    return "\n".join(lines) + "\n"


def _header(p: dict) -> list[str]:
    """The title, the commands that reproduce the run and the page, what is compared, and the gains."""
    c = p["comparison"]
    designs, humans = c["designs"], c["humans"]
    return [
        f"# Collaborative lifting: the human alone against with {' and '.join(designs)}",
        "",
        f"Reproduce: `{p['command']}` (this page: `{p['render_command']}`)",
        "",
        f"Human{'s' if len(humans) > 1 else ''} {', '.join(humans)}; box {p['box_mass']} kg + payload, from the "
        f"range's low end {p['range'][0]} m to {p['top']} m ({_cycles(p['cycles'])}), robot range "
        f"{p['range'][0]}-{p['range'][1]} m. **Alone** is the human lifting the box along the same motion by itself "
        f"in its own least-{p['effort']}-effort posture (the same for every design); **with** is the simulated "
        "collaboration, the human in its least-effort posture for the load it carries. Peak |L5-S1| in N m; change = "
        "with - alone (negative: the robot helps). The paper's figures are ergoCub's (design C) hardware experiment "
        f"with one person. Simulated in MJX (float64) on {p['device']}.",
        "",
        "Gains: " + "; ".join(f"{d}: " + ", ".join(f"{k} {v:.3g}" for k, v in c["gains"][d].items()) for d in designs)
        + ".",
        "",
    ]  # fmt: skip


def _rollout_table(p: dict) -> list[str]:
    """One human: a row per rollout (design x speed x payload), beside the paper's peaks."""
    lines = [
        "| design | speed m/s | payload kg | alone N m | with robot N m | change N m | change | paper alone -> with "
        "| tracking mean m | tracking max m | |",
        "|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in p["comparison"]["rollouts"]:
        lines.append(
            f"| {r['design']} | {r['speed']:g} | {r['payload']:g} | {r['l5s1_peak_without']:.1f} "
            f"| {r['l5s1_peak_with']:.1f} | {r['l5s1_change']:+.1f} | {_pct(r['l5s1_change_fraction'])} "
            f"| {_paper(r['payload'], p.get('paper'))} | {r['tracking_mean']:.4f} | {r['tracking_max']:.4f} | {_flag(r)} |"
        )
    return lines


def _motion_table(p: dict) -> list[str]:
    """Several humans: a row per design and motion, the mean over the humans and the worst human."""
    c = p["comparison"]
    lines = [
        f"Over the {len(c['humans'])} humans, per motion: the mean of the peaks alone and with the robot, the mean "
        "change and the worst (the human the robot helps least).",
        "",
        "| design | speed m/s | payload kg | alone mean N m | with mean N m | change mean | change worst "
        "| worst human | tracking mean m |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for d in c["designs"]:
        for m in c["summary"][d]["by_motion"].values():
            lines.append(
                f"| {d} | {m['speed']:g} | {m['payload']:g} | {m['alone_mean']:.1f} | {m['with_mean']:.1f} "
                f"| {m['change_mean']:+.1f} N m ({_pct(m['change_fraction_mean'])}) "
                f"| {m['change_worst']:+.1f} N m ({_pct(m['change_fraction_worst'])}) | {m['worst_human']} "
                f"| {m['tracking_mean']:.4f} |"
            )
    return lines


def _paper_human_table(p: dict) -> list[str]:
    """Several humans, the paper's among them: that human's rollouts beside the paper's peaks."""
    from .compare import paper_human_label

    who = paper_human_label()
    mine = {
        **p,
        "comparison": {**p["comparison"], "rollouts": [r for r in p["comparison"]["rollouts"] if r["human"] == who]},
    }
    return ["", f"The paper's human ({who}) alone, beside the paper's figures:", "", *_rollout_table(mine)]


def _summary_table(p: dict) -> list[str]:
    """A row per design over all its rollouts, and the paper's tracking where the run's human is its own."""
    c = p["comparison"]
    lines = ["", "| design | rollouts | mean change | rollouts worse than alone | tracking mean m | tracking max m |"]
    lines.append("|---|---|---|---|---|---|")
    for d in c["designs"]:
        s = c["summary"][d]
        lines.append(
            f"| {d} | {s['rollouts']} | {s['l5s1_change']:+.1f} N m ({_pct(s['l5s1_change_fraction'])}) "
            f"| {s['worse_count']} | {s['tracking_mean']:.4f} | {s['tracking_max']:.4f} |"
        )
    if p.get("paper"):
        lines.append(
            f"| paper (design C, hardware) | 3 | | | {p['paper']['tracking_mean']} | {p['paper']['tracking_max_mean']} |"
        )
    else:
        lines += [
            "",
            "Not compared with the paper: its figures are of its human (reference subject 04), and this run's JSON "
            "carries none.",
            "",
        ]
    return lines


def _flagged(p: dict) -> list[str]:
    """The rollouts where the robot raises the human's peak, and the one where it helps least (with its figure)."""
    c = p["comparison"]
    worse = [r for r in c["rollouts"] if r["worse"]]
    w = c["worst"]["rollout"]
    return [
        "",
        "**Flagged**: "
        + (
            "; ".join(f"{r['design']}, {r['human']}, {r['speed']:g} m/s, {r['payload']:g} kg" for r in worse)
            + " (the robot raises the human's peak)."
            if worse
            else "no rollout where the robot raises the human's peak above alone."
        ),
        "",
        f"The rollout where the robot helps least: {w['design']}, {w['human']}, {w['speed']:g} m/s, "
        f"{w['payload']:g} kg ({w['l5s1_peak_without']:.1f} -> {w['l5s1_peak_with']:.1f} N m). "
        f"Its ψ, each agent's share of the box weight, the human's L5-S1 and the hand heights: "
        f"[{p['figure']}]({p['figure']}).",
    ]


def _plans(p: dict) -> list[str]:
    """Whether every plan ends with the box level, and how far the human-side handles stray along the path."""
    unlevel = [
        f"{d} with {p['humans'][j]}" for d, pl in p["plans"].items() for j, ok in enumerate(pl["level"]) if not ok
    ]
    return [
        "",
        "Plans: the robot's range ends with the box kept from tipping toward the human along the joint path too"
        + (
            f", except {', '.join(unlevel)} (ends only: the level solve did not converge)"
            if unlevel
            else " (every plan)"
        )
        + "; along the path the human-side handles of the box sit within "
        + ", ".join(f"{1000 * max(pl['path_tip_m']):.1f} mm ({d})" for d, pl in p["plans"].items())
        + " of the robot's hands' height.",
    ]


def _human_postures(p: dict) -> list[str]:
    """The human posture grid, how far its interpolation is off the constraints, and the run's timings."""
    h = p["human_postures"]
    return [
        "",
        f"Human postures: {h['heights']} load heights x {h['masses']} carried masses, solved by continuation; "
        f"halfway between nodes the interpolated posture is off its constraints by up to "
        f"{h['midpoint_violation_m']['interpolated']:.2g} m, projected back to {h['midpoint_violation_m']['projected']:.1e} "
        f"(the rollouts' postures: up to {p['comparison']['posture_violation']:.1e}). "
        f"Times: " + ", ".join(f"{k.removesuffix('_s')} {v:.0f} s" for k, v in p["timings"].items()) + " (compile included).",
    ]  # fmt: skip


def _gain_search(p: dict) -> list[str]:
    """The gain search's budget, what it rolled out, and each design's best fitness."""
    s = p["search"]
    over = ""
    if "speeds" in s:
        over = (f" over {', '.join(s['humans'])} x speeds {', '.join(f'{v:g}' for v in s['speeds'])} m/s x payloads "
                f"{', '.join(f'{v:g}' for v in s['payloads'])} kg")  # fmt: skip
    return [
        "",
        f"Gain search: population {s['population']} x {s['generations_run']} of {s['generations']} generations"
        f"{over} ({s['cycles']:g} cycle), every generation one batched MJX rollout of all designs, on "
        f"{s['device']} in {s['seconds']:.0f} s; best fitness (mean peak L5-S1 with the robot, every rollout's "
        "mean tracking within the paper's 0.0084 m) "
        + ", ".join(f"{d} {v:.2f} N m" for d, v in zip(p["comparison"]["designs"], s["best_fitness"]))
        + ".",
    ]


def render_file(json_path: str | Path, render_command: str = "") -> str:
    """:func:`render` of a JSON file."""
    p = json.loads(Path(json_path).read_text())
    p.setdefault("render_command", render_command)
    return render(p)


def plot_traces(p: dict, path: str | Path) -> None:
    """PNG of the worst rollout's traces: psi, each agent's load share, the human's L5-S1 (with, alone), hand heights."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    w = p["comparison"]["worst"]
    tr, r = w["traces"], w["rollout"]
    fig, ax = plt.subplots(4, 1, figsize=(8, 9), sharex=True)
    ax[0].plot(tr["t"], tr["psi"])
    ax[0].set_ylabel("ψ")
    ax[1].plot(tr["t"], tr["human_share"], label="human")
    ax[1].plot(tr["t"], tr["robot_share"], label="robot")
    ax[1].set_ylabel("share of m g")
    ax[1].legend()
    ax[2].plot(tr["t"], tr["l5s1_with"], label="with robot")
    ax[2].plot(tr["t"], tr["l5s1_alone"], "--", label="alone")
    ax[2].set_ylabel("human L5-S1 N m")
    ax[2].legend()
    ax[3].plot(tr["t"], tr["z_human"], label="human (target)")
    ax[3].plot(tr["t"], tr["z_robot"], "--", label="robot")
    ax[3].set_ylabel("hand height m")
    ax[3].set_xlabel("t s")
    ax[3].legend()
    fig.suptitle(f"{r['design']}, {r['human']}, {r['speed']:g} m/s, {r['payload']:g} kg")
    fig.tight_layout()
    fig.savefig(path, dpi=80)
    plt.close(fig)
