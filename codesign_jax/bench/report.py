"""``codesign bench report``: ``results/bench/README.md`` rendered from the JSON files beside it.

Every number in the README comes from a JSON file of this folder, written by the command
named beside its table; targets are judged here (:mod:`._targets`), not by the timing code.
Older JSON files (dated names, ``ab/``) keep the history; the report shows the newest run
per device in full and one line per older run. Running the benchmarks writes JSON only;
this command rewrites the README.
"""

from __future__ import annotations

import json
from pathlib import Path

from . import _roofline, _targets

HEADER = """# Benchmarks

Rendered by `codesign bench report --update-results` from the JSON files in this folder; do not edit
by hand (each benchmark run with `--update-results` writes its JSON here, then `codesign bench report
--update-results` rewrites this file). Each table names
the command that measured it, the device and the UTC time. Throughput rows carry the fraction of
the roofline bound where the run recorded XLA's cost analysis (docs/bench_gpu.md says how it is
derived); "-" where the run predates it. A row that was not run reads "not measured": figures are
never extrapolated from another device.
"""

GPU_PACKAGES = (
    "`codesign bench gpu` needs jax and numpy (and jax's own dependencies: scipy, ml_dtypes, opt_einsum) for "
    "its statics, dynamics, lifting and genetic parts, and mujoco + mujoco-mjx for walking; it imports none "
    "of cvxpy, viser, polars, pyarrow, pandas, rich, tqdm, tomli-w, matplotlib."
)


def _load(folder: Path, pattern: str) -> list[tuple[str, dict]]:
    out = []
    for p in sorted(folder.glob(pattern)):
        try:
            out.append((p.name, json.loads(p.read_text())))
        except (OSError, json.JSONDecodeError):
            continue
    return out


def _fmt(x, digits: int = 3) -> str:
    if x is None:
        return "-"
    if isinstance(x, bool):
        return "yes" if x else "no"
    if abs(x) >= 1e9:
        return f"{x:.{digits}g}"
    if abs(x) >= 1e6:
        return f"{x / 1e6:.{digits}g} M"
    if abs(x) >= 1e4:
        return f"{x / 1e3:.{digits}g} k"
    return f"{x:.{digits}g}"


def _pct(x) -> str:
    return "-" if x is None else f"{100 * x:.3g} %"


def _title(name: str, pl: dict) -> str:
    la = pl.get("load_average_1min") or {}
    load = f", load average {la['before']:.2g} -> {la['after']:.2g}" if la.get("before") is not None else ""
    if not load and pl.get("load_average_1min_start") is not None:
        load = f", load average {pl['load_average_1min_start']:.2g} at the start"
    return f"#### {pl.get('device', '?')} (jax {pl.get('jax', '?')}, {pl.get('time', '?')}{load}; `{name}`)"


def _cmd(pl: dict, default: str) -> str:
    """The command of a run, with the environment variables that changed it."""
    env = " ".join(f"{k}={v}" for k, v in (pl.get("environment") or {}).items())
    return f"`{env + ' ' if env else ''}{pl.get('command') or default}`"


def _targets_lines(t: dict) -> list[str]:
    out = []
    for name, v in t.items():
        bound = f"<= {v['limit']:g}" if "limit" in v else f">= {v['min']:g}"
        verdict = "not judged, warm compile cache" if v["pass"] is None else ("PASS" if v["pass"] else "FAIL")
        out.append(f"- target {name}: **{verdict}** ({_fmt(v['value'])} {bound})")
    return out


# ---- sections ----------------------------------------------------------------------------


def gpu_section(folder: Path) -> list[str]:
    L = [
        "## gpu",
        "",
        "Command: `codesign bench gpu --out DIR` (docs/bench_gpu.md), files copied here.",
        "",
        GPU_PACKAGES,
        "",
    ]
    runs = [(n, p) for n, p in _load(folder, "gpu_*.json") if p.get("platform") != "cpu"]
    if not runs:
        L += ["No accelerator run of `codesign bench gpu` in this folder: its rows are **not measured**.", ""]
        return L
    for name, pl in runs:
        L += [_title(name, pl), "", "| part | budget s | status | wall s |", "|---|---|---|---|"]
        for part, rec in pl.get("parts", {}).items():
            L.append(
                f"| {part} | {_fmt(pl.get('budgets_s', {}).get(part))} | {rec['status']} | {_fmt(rec.get('wall_s'))} |"
            )
        L.append("")
    return L


def statics_section(folder: Path) -> list[str]:
    L = ["## statics", ""]
    for name, pl in _load(folder, "statics_*.json"):
        cmd = "codesign bench gpu" if pl.get("source") == "codesign bench gpu" else "codesign bench statics"
        L += [
            _title(name, pl),
            "",
            f"Command: `{cmd}`. Coupled robot (25 joints, random designs) + human + box scene, per evaluation."
            + (" Ratio: the pinocchio + numpy N_Lambda loop on one thread, same run." if pl.get("reference") else ""),
            "",
            "| path | dtype | batch | µs/eval | evals/s | × pinocchio | FLOPs/eval | bytes/eval | fraction of bound (binding side); of the FLOP bound | compile s |",
            "|---|---|---|---|---|---|---|---|---|---|",
        ]
        for r in sorted(pl.get("rows", []), key=lambda r: (r["method"], r["dtype"], r["batch"])):
            r = {**r, **_roofline.judged(r, pl.get("peak"))}
            L.append(
                f"| {r['method']} | {r['dtype']} | {r['batch']} | {_fmt(r['run_s'] / r['batch'] * 1e6)} | {_fmt(r['evals_per_s'])} "
                f"| {_fmt(r.get('speedup_vs_pinocchio'))} | {_fmt(r.get('flops_per_eval'))} | {_fmt(r.get('bytes_per_eval'))} "
                f"| {_pct(r.get('fraction_of_bound'))} ({r.get('bound_by') or '-'}); FLOPs {_pct(r.get('fraction_of_flops_bound'))} | {_fmt(r['compile_s'])} |"
            )
        for r in pl.get("not_measured", []):
            L.append(f"| {r['method']} | float32 | {r.get('batch', '-')} | not measured ({r['why']}) | | | | | | |")
        agree = pl.get("agreement")
        if agree:  # the device's torques against the CPU's float64 N_Lambda on the same inputs
            L += [
                "",
                f"Torques on this device against {agree['reference']} ({agree['count']} scenes), relative error:",
                "",
            ]
            L += ["| path, dtype | median | max |", "|---|---|---|"]
            L += [
                f"| {k} | {_fmt(v['rel_median'])} | {_fmt(v['rel_max'])} |"
                for k, v in agree.items()
                if isinstance(v, dict)
            ]
        ref = pl.get("reference")
        if ref:
            L += [
                "",
                f"pinocchio + numpy N_Lambda loop: {_fmt(ref['per_eval_s'] * 1e6)} µs per evaluation ({ref['count']} evaluations).",
            ]
        if pl.get("peak"):
            pk = pl["peak"]
            L += [
                "",
                f"Roofline figures: {_fmt(pk['flops_per_s'])}FLOP/s, {_fmt(pk['bytes_per_s'])}B/s ({pk['source']}).",
            ]
        for dtype, a in (pl.get("accuracy") or {}).items():
            L.append(
                f"- {dtype} fast path against float64 N_Lambda: median relative error {a['fast_vs_nlambda64_rel_median']:.2g}, max {a['fast_vs_nlambda64_rel_max']:.2g}"
            )
        if pl.get("breakdown"):
            L += [
                "",
                "Breakdown at the largest batch (float32): "
                + "; ".join(f"{b['part']} {_fmt(b['run_s'] / b['batch'] * 1e6)} µs/eval" for b in pl["breakdown"])
                + ".",
            ]
        L += _targets_lines(_targets.statics(pl)) + [""]
    return L


def dynamics_section(folder: Path) -> list[str]:
    from .dynamics import MARK_END, MARK_START, markdown

    payloads = [p for _, p in _load(folder, "dynamics_*.json")]
    for p in payloads:
        p["targets"] = _targets.dynamics(p)
        p.setdefault("skipped_cases", {})
    text = markdown(payloads).replace(MARK_START + "\n", "").replace("\n" + MARK_END, "")
    return text.replace(
        "`codesign bench dynamics`:", "Command: `codesign bench dynamics` (GPU rows: `codesign bench gpu`):"
    ).split("\n") + [""]


def optim_section(folder: Path) -> list[str]:
    from ._optim_report import MARK_END, MARK_START, markdown

    runs = _load(folder, "optim_*.json")
    newest: dict[str, tuple[str, dict]] = {}
    for name, pl in runs:
        if pl["device"] not in newest or pl["time"] > newest[pl["device"]][1]["time"]:
            newest[pl["device"]] = (name, pl)
    shown = []
    for _, pl in newest.values():
        pl["targets"] = _targets.optim(pl)
        shown.append(pl)
    text = markdown(shown).replace(MARK_START + "\n", "").replace("\n" + MARK_END, "")
    L = text.replace("`codesign bench optim`:", "Command: `codesign bench optim` (newest run per device):").split("\n")
    L += [
        "",
        "Older runs (their JSON files here):",
        "",
        "| file | time | (a) total s | (b) total s | (c) s/generation | × IPOPT paper |",
        "|---|---|---|---|---|---|",
    ]
    for name, pl in sorted(runs, key=lambda r: r[1]["time"]):
        pr, hw, ga = pl.get("profile") or {}, pl.get("hardware") or {}, pl.get("genetic") or {}
        sp = (pl.get("comparison") or {}).get("paper", {}).get("speedup")
        L.append(
            f"| `{name}` | {pl['time']} | {_fmt(pr.get('total_s'))} | {_fmt(hw.get('total_s'))} | {_fmt(ga.get('per_generation_s'))} | {_fmt(sp)} |"
        )
    return L + [""]


def lifting_section(folder: Path) -> list[str]:
    L = ["## lifting sweep (sweeps/random_large.toml)", ""]
    f64_rows = {pl.get("device"): (name, pl) for name, pl in _load(folder, "lifting_float64_*.json")}
    repro_rows = {pl.get("device"): (name, pl) for name, pl in _load(folder, "repro_*.json")}
    for name, pl in _load(folder, "lifting_*.json"):
        if name.startswith("lifting_float64_"):
            continue
        s, one = pl.get("sweep"), pl.get("one_iteration") or {}
        L += [
            _title(name, pl),
            "",
            f"Command: {_cmd(pl, 'codesign bench gpu (part lifting)')}. {pl['config']}, {pl['humans_source']}, {pl['precision']}, chunks of {pl['chunk']}; solver {pl['solver']}.",
            "",
        ]
        L += [
            "| candidates | build s | compile s | candidates/s | problems converged | feasible | cost p10 / p50 / p90 |",
            "|---|---|---|---|---|---|---|",
        ]
        if s:
            cp = s.get("cost_percentiles") or {}
            L.append(
                f"| {s['candidates']} | {_fmt(pl['build_s'])} | {_fmt(pl['compile_s'])} | {_fmt(s['candidates_per_s'])} | {_pct(s['problems_converged_fraction'])} "
                f"| {_pct(s['feasible_fraction'])} | {_fmt(cp.get('p10'))} / {_fmt(cp.get('p50'))} / {_fmt(cp.get('p90'))} |"
            )
        else:
            L.append("| not measured (the run stopped before a chunk finished) | | | | | | |")
        var = pl.get("solver_variant")
        if var and s:
            v, c = var["variant"], var["configured"]
            vp, cp_ = v.get("cost_percentiles") or {}, c.get("cost_percentiles") or {}
            L += ["", f"The same first {var['candidates']} candidates with jacobian_every = {var['solver']['jacobian_every']} "
                  f"(the configured solver: {pl['solver'].get('jacobian_every', 1)}): {_fmt(var['candidates_per_s'])} vs {_fmt(s['candidates_per_s'])} candidates/s; "
                  f"problems converged {_pct(v['problems_converged_fraction'])} vs {_pct(c['problems_converged_fraction'])}; candidate cost p10 / p50 / p90 "
                  f"{_fmt(vp.get('p10'))} / {_fmt(vp.get('p50'))} / {_fmt(vp.get('p90'))} vs {_fmt(cp_.get('p10'))} / {_fmt(cp_.get('p50'))} / {_fmt(cp_.get('p90'))}."]  # fmt: skip
        if "evals_per_s" in one:
            one = {**one, **_roofline.judged(one, pl.get("peak"))}
            L += ["", f"One posture-solver iteration (1 multiplier update x 1 step, batch {one['batch']}): {_fmt(one['evals_per_s'])} candidates/s, "
                  f"{_fmt(one['flops_per_eval'])} FLOPs and {_fmt(one['bytes_per_eval'])} bytes per candidate, {_pct(one['fraction_of_bound'])} of the roofline bound ({one['bound_by']})."]  # fmt: skip
        else:
            L += ["", f"One posture-solver iteration: not measured ({one.get('not_measured', 'not run')})."]
        L += _answer_lines(pl, f64_rows.get(pl.get("device")), repro_rows.get(pl.get("device")))
        L += _targets_lines(_targets.lifting(pl)) + [""]
    for name, pl in _load(folder, "sweep_random_large_*.json"):
        t = pl["timings"]
        L += [f"`{name}`: `{pl['command']}` on {pl['device']} ({pl['finished']}): {pl['n_candidates']} candidates in {_fmt(t['total_s'])} s "
              f"(compile {_fmt(t['compile_s'])} s, {_fmt(t['candidates_per_s'])} candidates/s), {_pct(pl['problems_converged_fraction'])} of the problems converged.", ""]  # fmt: skip
    return L


def _answer_lines(pl: dict, f64, repro) -> list[str]:
    """The lifting rows' answers beside their checks: converged share per height, the reference
    check, the first chunk in float64 on the same device and in other processes."""
    s = pl.get("sweep") or {}
    L = []
    if s.get("converged_per_height"):
        hs = ", ".join(f"{h:g} m {_pct(c)}" for h, c in zip(pl["heights"], s["converged_per_height"]))
        L += ["", f"Problems converged per height: {hs}."]
    rc = pl.get("reference_check")
    if rc is not None:
        bad = rc.get("disagreements") or []
        L += [
            "",
            f"Reference check ({rc['what']}): "
            + ("agrees." if not bad else f"{len(bad)} disagreements: {'; '.join(bad[:3])}."),
        ]
    if f64 is not None and s:
        name, q = f64
        mine = s.get("first_feasible") or []
        theirs = q.get("feasible") or []
        k = min(len(mine), len(theirs))
        agree = (
            f", per candidate {_pct(sum(a == b for a, b in zip(mine[:k], theirs[:k])) / k)} of the first {k} agree"
            if k
            else ""
        )
        hs = ", ".join(f"{h:g} m {_pct(c)}" for h, c in zip(pl["heights"], q["converged_per_height"]))
        L += ["", f"The first {q['chunk']} candidates in float64 on the same device (`{name}`): feasible {_pct(q['feasible_fraction'])} "
              f"(float32 {_pct(s['feasible_fraction'])} over its {s['candidates']}{agree}), problems converged {_pct(q['problems_converged_fraction'])}; per height {hs}."]  # fmt: skip
    if repro is not None:
        name, r = repro
        for p in r.get("processes", []):
            if "not_measured" in p or "failed" in p:
                L += [
                    "",
                    f"Process with a {p['process']} (`{name}`): not measured ({p.get('not_measured') or p.get('failed')}).",
                ]
                continue
            same = p.get("same_bits_as_first")
            L += ["", f"Process with a {p['process']} (`{name}`, first {r['chunk']} candidates): feasible {_pct(p['feasible_fraction'])}, "
                  f"problems converged {_pct(p['problems_converged_fraction'])}; the same candidates shuffled in the batch give "
                  + ("the same bits" if p.get("same_bits_when_shuffled") else f"other rows (max |dL5-S1| {_fmt(p.get('shuffled_max_abs_diff_l5s1_Nm'))} N m)")
                  + ("" if same is None else ("; the same bits as the first process" if same else f"; other rows than the first process (max |dL5-S1| {_fmt(p.get('max_abs_diff_l5s1_Nm'))} N m)"))
                  + f"; reference check {'agrees' if not p.get('reference_check_disagreements') else 'disagrees'}."]  # fmt: skip
    return L


def genetic_section(folder: Path) -> list[str]:
    L = ["## genetic search (P x G x 8 humans x 4 heights)", ""]
    for name, pl in _load(folder, "genetic_*.json"):
        g = pl.get("genetic") or {}
        L += [
            _title(name, pl),
            "",
            f"Command: {_cmd(pl, 'codesign bench gpu (part genetic; CODESIGN_BENCH_GA_POPULATION sets P)')}; {pl.get('humans_source')}.",
            "",
        ]
        # one fitness evaluation of the population: a measured generation, else the warm-start pass
        per_gen = g.get("per_generation_s") or (
            g["warm_start_s"] / g["warm_start_passes"] if "warm_start_s" in g else None
        )
        if "per_generation_s" not in g and "warm_start_s" in g:
            L.append(
                f"P={g['population']}: compile {_fmt(g['compile_s'])} s; one fitness evaluation of the population "
                f"(the warm-start pass) {_fmt(per_gen)} s; no generation finished "
                "within the budget: per-generation time not measured."
            )
        elif "per_generation_s" not in g:
            L.append(f"Not measured: {g.get('status', 'the run stopped before a generation finished')}.")
        else:
            L.append(
                f"P={g['population']}, {g['generations_run']} generations run ({g['humans']} humans x {g['heights']} heights): "
                f"compile {_fmt(g['compile_s'])} s, **{_fmt(g['per_generation_s'])} s per generation** (measured), "
                f"warm-start pass {_fmt(g['warm_start_s'])} s."
                + ("" if g.get("target_run") else " The 100-generation figure: not measured (not run in full).")
            )
        if per_gen and pl.get("platform") == "cpu":  # the CPU's figure is extrapolated (labelled); a GPU's never
            proj = per_gen * (1024 / g["population"]) * 101
            L.append(
                f"\n**Extrapolated** to P=1024 x 100 generations on this CPU (linear in P x G, 101 population "
                f"evaluations): {_fmt(proj)} s."
            )
        L += _targets_lines(_targets.genetic(g, pl.get("platform", "cpu"))) + [""]
    return L


def walking_section(folder: Path) -> list[str]:
    L = [
        "## walking",
        "",
        "Command: `codesign bench walking` (GPU rows also from `codesign bench gpu`). N designs x simulated seconds of MJX walking; MuJoCo C: one design, one core, joint PD only.",
        "",
    ]
    L += [
        "| device | time | designs | simulated s | prepare s | compile s | run s | total s | physics steps/s | fell | × MuJoCo C |",
        "|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for name, pl in _load(folder, "walking_*.json"):
        for r in pl["rows"]:
            L.append(
                f"| {pl['device']} (`{name}`) | {pl['time']} | {r['designs']} | {_fmt(r['simulated_s'])} | {_fmt(r['prepare_s'])} | {_fmt(r['compile_s'])} "
                f"| {_fmt(r['run_s'])} | {_fmt(r['total_s'])} | {_fmt(r['physics_steps_per_s'])} | {_pct(r['fell_fraction'])} | {_fmt(r.get('ratio_vs_mujoco_c_1core'))} |"
            )
    return L + [""]


def collab_section(folder: Path) -> list[str]:
    """``codesign bench collab``: a generation of the batched gain search (designs x gains x humans x motions
    of MJX rollouts), planning included after compile, against the same rollouts on the CPU in the same run."""
    runs = [(n, pl) for n, pl in _load(folder, "collab_*.json") if "search" in pl]
    if not runs:
        return []
    L = [
        "## collab",
        "",
        "Command: `codesign bench collab` (the gain search's generations are the rows; planning = the batched plan "
        "of every design x subject and every subject's posture grid, timed again after compile; CPU: the same "
        "rollouts, a few at a time, in a process beside the GPU one).",
        "",
        "| device | time | rollouts / generation | simulated s | first generation s (compile) | generation s | rollouts/s "
        "| planning s | evaluation s (planning included) | rollouts/s planning included | CPU rollouts/s | × CPU "
        "| × CPU plan per pair | × CPU postures per human |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for name, pl in runs:
        s, a, c = pl["search"], pl.get("after_compile", {}), pl.get("cpu") or {}
        gen = sorted(s.get("generation_s", []))
        L.append(
            f"| {pl['device']} (`{name}`) | {pl['time']} | {s['rollouts_per_generation']} | {_fmt(s['simulated_s'])} "
            f"| {_fmt(s['first_generation_s'])} | {_fmt(gen[len(gen) // 2] if gen else None)} | {_fmt(s.get('rollouts_per_s'))} "
            f"| {_fmt(a.get('plan_s', 0) + a.get('postures_s', 0))} | {_fmt(pl.get('evaluation_after_compile_s'))} "
            f"| {_fmt(pl.get('rollouts_per_s_planning_included'))} | {_fmt(c.get('rollouts_per_s'))} "
            f"| {_fmt(pl.get('ratio_rollouts_per_s_vs_cpu'))} | {_fmt(pl.get('ratio_plan_per_pair_vs_cpu'))} "
            f"| {_fmt(pl.get('ratio_postures_per_human_vs_cpu'))} |"
        )
    return L + [""]


def sweep_section(folder: Path) -> list[str]:
    L = ["## sweep engine", ""]
    for name, pl in _load(folder, "sweep_*.json"):
        if pl.get("benchmark") == "sweep_engine":
            L += engine_sweep_lines(name, pl)
            continue
        if "screen" not in pl and "lifting" not in pl:
            continue
        L += [
            _title(name, pl),
            "",
            "Command: `codesign bench sweep` (whole sweeps: sampling, evaluation, Parquet writes, merge).",
            "",
        ]
        sc = pl.get("screen")
        if sc:
            L.append(
                "screen: "
                + ", ".join(f"{r['candidates']} candidates {_fmt(r['candidates_per_s'])}/s" for r in sc["sweeps"])
                + f"; bare evaluator {_fmt(sc['bare_evaluator']['candidates_per_s'])}/s."
            )
        if pl.get("lifting"):
            L += [
                "",
                "| heights x humans | candidates | compile s | evaluate s | candidates/s | problems converged | feasible |",
                "|---|---|---|---|---|---|---|",
            ]
            for r in pl["lifting"]:
                L.append(
                    f"| {r['heights']} x {r['humans']} | {r['candidates']} | {_fmt(r['compile_s'])} | {_fmt(r['evaluate_s'])} | {_fmt(r['candidates_per_s'])} | {_pct(r.get('problems_converged_fraction'))} | {_pct(r.get('feasible_candidates_fraction'))} |"
                )
        L.append("")
    return L


def engine_sweep_lines(name: str, pl: dict) -> list[str]:
    """The ``sweep`` part of ``codesign bench gpu``: the engine's sweep as a user runs it, cut short or whole."""
    t = pl.get("timings") or {}
    done, wall = pl.get("candidates_done"), pl.get("wall_s")
    # a sweep killed at its time limit writes no timings: its rate is that of the whole process
    rate = t.get("candidates_per_s") or (done / wall if done and wall else None)
    per_h = pl.get("converged_per_height") or {}
    status = pl.get("exit_status")
    return [
        _title(name, pl),
        "",
        f"Command: `{pl.get('command', 'codesign sweep')}` (part `sweep` of `codesign bench gpu`: the engine with its"
        " Parquet chunks, the float64 reference solve, compiles and process start included).",
        "",
        "| candidates asked | candidates done | wall s | candidates/s (whole process) | feasible | problems converged"
        " | converged per height | exit |",
        "|---|---|---|---|---|---|---|---|",
        f"| {pl.get('candidates_asked')} | {done if done is not None else 'not measured'} | {_fmt(wall)} | {_fmt(rate)} "
        f"| {_pct(pl.get('feasible_fraction'))} | {_pct(pl.get('problems_converged_fraction'))} "
        f"| {', '.join(f'{h[1:]} m {_pct(v)}' for h, v in per_h.items()) or '-'} "
        f"| {'0' if status == 0 else status} |",
        "",
        "The full 100 000-candidate sweep: "
        + ("run." if pl.get("full_sweep_run") else "**not measured** (the part's time budget ended first)."),
        "",
    ]


def processes_section(folder: Path) -> list[str]:
    L = ["## processes", ""]
    for name, pl in _load(folder, "processes_*.json"):
        w = pl["wall_s"]
        L += [
            _title(name, pl),
            "",
            # runs before the "quick" key: the --quick size is the 16-candidate sweep
            f"Command: `codesign bench processes{' --quick' if pl.get('quick', '16 candidates' in pl['sweep']) else ''}`. {pl['sweep']}; wall time of the whole job, process starts and compiles included.",
            "",
            "| processes | wall s | speedup | merged table equal to one process |",
            "|---|---|---|---|",
            f"| 1 | {_fmt(w['1'])} | 1 | - |",
            f"| 2 (`--distributed`, 127.0.0.1) | {_fmt(w['2'])} | {_fmt(pl['speedup_2_over_1'])} | {_fmt(pl['merged_table_equal'])} |",
            "",
        ]
    return L


def render(folder: Path) -> str:
    """The README text of ``folder`` from its JSON files."""
    folder = Path(folder)
    L = [HEADER]
    for section in (
        gpu_section,
        statics_section,
        dynamics_section,
        lifting_section,
        genetic_section,
        sweep_section,
        processes_section,
        optim_section,
        walking_section,
        collab_section,
    ):
        L += section(folder)
    rendered = {"gpu", "statics", "dynamics", "lifting", "genetic", "sweep", "processes", "optim", "walking", "repro"}
    rendered |= {"collab"} if collab_section(folder) else set()
    other = sorted(
        p.relative_to(folder).as_posix()
        for p in folder.rglob("*")
        if p.is_file()
        and p.name != "README.md"
        and (p.suffix != ".json" or p.name.split("_")[0] not in rendered or p.parent != folder)
    )
    if other:
        L += [
            "## other files",
            "",
            "Not rendered above (A/B runs, logs of runs cut short, other benchmarks): "
            + ", ".join(f"`{o}`" for o in other)
            + ".",
            "",
        ]
    return "\n".join(L).rstrip("\n") + "\n"


def main(args) -> None:
    """Entry point of ``codesign bench report``: rewrite ``<out>/README.md``."""
    folder = Path(args.out)
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "README.md").write_text(render(folder))
    print(f"wrote {folder / 'README.md'}")
