"""The README block of ``codesign bench optim``: one section per device JSON."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

MARK_START, MARK_END = "<!-- optim:start -->", "<!-- optim:end -->"


def _s(x) -> str:
    return "-" if x is None else (f"{x:.3g}" if abs(x) < 100 else f"{x:.0f}")


def _polish(rec: dict) -> str:
    """The size column's note of the profile's final polish (runs before it had none)."""
    p = rec.get("polish")
    if not p:
        return ""
    n = p.get("passes")  # runs before passes had one
    passes = "" if n is None else f" x {n} pass{'' if n == 1 else 'es'}"
    return f" + polish {p['outer']}x{p['inner']}{' Broyden' if p['broyden'] else ''}{passes}"


def _pipeline(rec: dict) -> str:
    """The size column's note of the profile's pipeline: restarts, continuation, polish."""
    cont = rec.get("continuation_passes") or 0
    offs = rec.get("continuation_offsets")
    c = f" + {cont} continuation passes" + (f" over {','.join(map(str, offs))}" if offs else "") if cont else ""
    return f"K={rec['restarts']}{c}{_polish(rec)}"


# The second profile of a run and its (d) rows: restarts alone (runs since the continuation
# default), or with continuation passes (earlier runs, whose default was restarts alone).
VARIANTS = (
    ("profile_restarts_only", "jax_restarts_only", "comparison_restarts_only", "restarts only"),
    ("profile_continuation", "jax_with_continuation", "comparison_continuation", "with continuation"),
)


def _variant(pl: dict):
    """(profile record, (d) rows, comparison, label) of the run's second profile, or Nones."""
    for prof_key, rows_key, cmp_key, label in VARIANTS:
        if pl.get(prof_key):
            return pl[prof_key], (pl.get("reference") or {}).get(rows_key), pl.get(cmp_key) or {}, label
    return None, None, {}, None


#: The benchmark's parts (``CODESIGN_BENCH_PARTS`` names) and their labels in the report.
PART_LABELS = {"profile": "(a)", "hardware": "(b)", "genetic": "(c)"}


def _not_run(pl: dict, chosen: set, records: dict) -> dict[str, list[str]]:
    """{reason: ["(a)", ...]} for the parts without a record in run ``pl``."""
    out: dict[str, list[str]] = {}
    for part, rec in records.items():
        if rec:
            continue
        if part not in chosen:
            why = "not in CODESIGN_BENCH_PARTS"
        elif pl.get("quick") and part != "profile":
            why = "--quick"
        else:
            why = "run stopped before this part"
        out.setdefault(why, []).append(PART_LABELS[part])
    return out


def markdown(payloads: Sequence[dict]) -> str:
    """The block between the optim markers."""
    L = [
        MARK_START,
        "## optim",
        "",
        "`codesign bench optim`: (a) ergonomics profile (8 humans x 29 hand heights; K restarts, "
        "continuation passes across heights, polish), "
        "(b) the paper's hardware problem (subject 04, loads at 0.8/1.0/1.2/1.5 m, 5 kg box), "
        "(c) genetic search (P x G x 8 humans x 4 heights, warm-started posture solves), "
        "(d) the same human-only posture problem by CasADi + IPOPT on the same CPU. "
        "Compile = tracing + lowering + XLA compilation; run = the rest of the call. "
        "Costs are `||tau_H||^2` (N^2 m^2) evaluated with the JAX statics at each solver's answer.",
    ]
    for pl in payloads:
        la = pl.get("load_average_1min", {})
        pr, hw, ga, ref = pl["profile"], pl["hardware"], pl["genetic"], pl["reference"]
        L += [
            "",
            f"### {pl['device']} ({'quick, ' if pl.get('quick') else ''}jax {pl['jax']}, {pl['time']}, "
            f"load average {_s(la.get('before'))} -> {_s(la.get('after'))})",
            "",
            f"Humans: {pl['humans_source']}."
            + (
                f" Persistent compile cache on, {pl['compile_cache_entries']} files at the start:"
                " compile times are a repeated run's."
                if pl.get("compile_cache_entries")
                else ""
            ),
            "",
            "| part | size | compile s | run s | total s | process CPU s | result |",
            "|---|---|---|---|---|---|---|",
        ]
        if pr:
            L.append(
                f"| (a) profile | {pr['humans']} x {pr['heights']}, {_pipeline(pr)} | {_s(pr['compile_s'])} | {_s(pr['run_s'])} "
                f"| {_s(pr['total_s'])} | {_s(pr.get('process_cpu_s'))} | {pr['converged']}/{pr['problems']} converged, {pr['per_problem_run_s'] * 1e3:.3g} ms/problem |"
            )
        pc, jc, comparison_v, label = _variant(pl)
        if pc:
            L.append(
                f"| (a) {label} | {_pipeline(pc)} | {_s(pc['compile_s'])} | {_s(pc['run_s'])} "
                f"| {_s(pc['total_s'])} | {_s(pc.get('process_cpu_s'))} | {pc['converged']}/{pc['problems']} converged, {pc['per_problem_run_s'] * 1e3:.3g} ms/problem |"
            )
        if hw:
            conv = f"{sum(hw['converged'])}/{len(hw['converged'])}"
            L.append(
                f"| (b) hardware | {len(hw['heights'])} heights | {_s(hw['compile_s'])} | {_s(hw['run_s'])} "
                f"| {_s(hw['total_s'])} | {_s(hw.get('process_cpu_s'))} | cost {hw['cost']:.6g}, heights converged {conv} |"
            )
        if ga:
            L.append(
                f"| (c) genetic | P={ga['population']} x G={ga['generations_run']} x {ga['humans']} x {ga['heights']} "
                f"| {_s(ga['compile_s'])} | {_s(ga['run_s'])} | {_s(ga['compile_s'] + ga['run_s'])} | - "
                f"| {_s(ga['per_generation_s'])} s/generation, best fitness "
                f"{ga['best_fitness_first']:.4g} -> {ga['best_fitness_last']:.4g} |"
            )
        chosen = set(pl.get("parts") or PART_LABELS)
        for why, names in _not_run(pl, chosen, {"profile": pr, "hardware": hw, "genetic": ga}).items():
            L.append(f"| {', '.join(names)} | - | - | - | - | - | not run ({why}) |")
        ex = (ga or {}).get("extrapolated_to_target")
        if ex:
            L += [
                "",
                f"(c) **extrapolated** to P={ex['population']} x G={ex['generations']}: {_s(ex['run_s'])} s ({ex['basis']}).",
            ]
        if ref is None and not pr:
            L.append("")
        elif ref is None:
            L += ["", "(d) not run here: CasADi is not installed on this machine (the reference is a CPU solver).", ""]
        else:
            L += [
                "",
                f"(d) subject {ref['subject']:02d}, per height: cost / violation (IPOPT status, solve s).",
                "",
                "| height m | JAX (batched) | " + " | ".join(f"IPOPT {n}" for n in ref["ipopt"]) + " |",
                "|---|---|" + "---|" * len(ref["ipopt"]),
            ]
            if jc:
                L[-2] = L[-2].replace("| JAX (batched) |", f"| JAX (batched) | JAX, {label} |")
                L[-1] += "---|"
            for k, j in enumerate(ref["jax"]):
                cells = [f"{j['cost']:.4g} / {j['violation']:.1e}{'' if j['converged'] else ' (not converged)'}"]
                if jc:
                    c = jc[k]
                    cells.append(
                        f"{c['cost']:.4g} / {c['violation']:.1e}{'' if c['converged'] else ' (not converged)'}"
                    )
                for v in ref["ipopt"].values():
                    s = v["solves"][k]
                    out_of_bounds = "" if s.get("within_jax_bounds", True) else ", outside the JAX bounds"
                    cells.append(
                        f"{s['cost']:.4g} / {s['violation']:.1e} ({s['status']}, {s['solve_s']:.3g} s{out_of_bounds})"
                    )
                L.append(f"| {j['height']:.2f} | " + " | ".join(cells) + " |")
            L.append("")
        for name, c in pl["comparison"].items():
            L.append(
                f"- vs IPOPT {name}: median solve {c['ipopt_median_solve_s']:.3g} s (success {c['ipopt_success']}/{c['problems']}, "
                f"feasible {c['ipopt_feasible']}/{c['problems']}); JAX {c['jax_per_problem_s'] * 1e3:.3g} ms per problem in the batch of (a): "
                f"**{c['speedup']:.0f}x**; JAX cost equal or lower on {c['jax_cost_equal_or_lower']}/{c['problems']}"
                + (
                    f" (IPOPT's answer within the JAX bounds on {c['ipopt_within_jax_bounds']}/{c['problems']}; "
                    f"JAX equal or lower on {c['jax_cost_equal_or_lower_where_ipopt_within_bounds']} of those)"
                    if "ipopt_within_jax_bounds" in c
                    else ""
                )
            )
        for name, c in comparison_v.items():
            L.append(
                f"- {label}, vs IPOPT {name}: JAX {c['jax_per_problem_s'] * 1e3:.3g} ms per problem: "
                f"**{c['speedup']:.0f}x**; JAX cost equal or lower on {c['jax_cost_equal_or_lower']}/{c['problems']}"
            )
        for name, t in pl["targets"].items():
            bound = f"<= {t['limit']:g}" if "limit" in t else f">= {t['min']:g}"
            extra = " (extrapolated)" if t.get("extrapolated") else ""
            verdict = "not judged, warm compile cache" if t["pass"] is None else ("PASS" if t["pass"] else "FAIL")
            L.append(f"- target {name}: {verdict} ({_s(t['value'])} {bound}){extra}")
    L.append(MARK_END)
    return "\n".join(L)


def write_readme_section(readme: Path, block: str) -> None:
    """Replace this benchmark's marked block in ``readme`` (see ``_common.replace_readme_block``)."""
    from ._common import replace_readme_block

    replace_readme_block(readme, block, MARK_START, MARK_END)
