"""The benchmarks' targets, judged against the numbers of a JSON payload.

Apart from the timing code: the benchmarks write what they measured, and the report
(``codesign bench report``) judges the targets when it renders. Each function returns
``{name: {"value", "limit" or "min", "pass"}}``; a target whose row was not measured is
left out (an accelerator row is never extrapolated into a verdict).
"""

from __future__ import annotations


def _judge(out: dict) -> dict:
    for t in out.values():
        if t.get("pass", True) is None:
            continue
        t["pass"] = bool(t["value"] <= t["limit"]) if "limit" in t else bool(t["value"] >= t["min"])
    return out


def _gpu(payload: dict) -> bool:
    return payload.get("platform") not in (None, "cpu")


def dynamics(payload: dict) -> dict:
    """g(q) float64 at least pinocchio's loop; compile of g + Jacobians < 5 s; GPU g(q) float32 >= 20 M/s."""
    records, reference = payload.get("records", []), payload.get("pinocchio", {})
    done = [r for r in records if "evals_per_s" in r and r["case"] == "robot"]

    def best(quantity, dtype):
        rs = [r for r in done if r["quantity"] == quantity and r["dtype"] == dtype]
        return max(rs, key=lambda r: r["evals_per_s"]) if rs else None

    out = {}
    g64 = best("gravity", "float64")
    if g64 and "loop" in reference.get("robot", {}):
        out["gravity_f64_vs_pinocchio_loop"] = {
            "value": g64["evals_per_s"] / reference["robot"]["loop"]["gravity"],
            "min": 1.0,
        }
    big = max((r["batch"] for r in done), default=None)
    comp = {
        q: [r["compile_s"] for r in done if r["quantity"] == q and r["batch"] == big]
        for q in ("gravity", "fk_jacobians")
    }
    if comp["gravity"] and comp["fk_jacobians"]:
        out["compile_gravity_plus_jacobians_s"] = {
            "value": max(comp["gravity"]) + max(comp["fk_jacobians"]),
            "limit": 5.0,
        }
    g32 = best("gravity", "float32")
    if g32 and _gpu(payload):
        out["gpu_gravity_f32_evals_per_s"] = {"value": g32["evals_per_s"], "min": 20e6}
    return _judge(out)


def statics(payload: dict) -> dict:
    """CPU: fast path float32 >= 50x the pinocchio loop (best batch); GPU: >= 5 M evaluations/s float32."""
    out = {}
    rows = [r for r in payload.get("rows", []) if r.get("method") == "fast" and r.get("dtype") == "float32"]
    if not rows:
        return out
    top = max(rows, key=lambda r: r["evals_per_s"])
    if _gpu(payload):
        out["gpu_fast_f32_evals_per_s"] = {"value": top["evals_per_s"], "min": 5e6}
    elif top.get("speedup_vs_pinocchio"):
        out["fast_f32_vs_pinocchio_loop"] = {"value": top["speedup_vs_pinocchio"], "min": 50.0}
    return _judge(out)


def lifting(payload: dict) -> dict:
    """random_large.toml: CPU >= 3 candidates/s; GPU: all 100 000 candidates in <= 600 s (only if run in full)."""
    s, out = payload.get("sweep"), {}
    if not s:
        return out
    if _gpu(payload):
        if s.get("full_sweep_run"):
            out["gpu_random_large_100k_s"] = {"value": payload["compile_s"] + s["evaluate_s"], "limit": 600.0}
    elif "quick" not in payload.get("config", ""):
        out["cpu_random_large_candidates_per_s"] = {"value": s["candidates_per_s"], "min": 3.0}
    return _judge(out)


def genetic(rec: dict | None, platform: str) -> dict:
    """GPU: P=1024 x 100 generations in <= 600 s, judged only when run in full (never extrapolated)."""
    if not rec or platform == "cpu":
        return {}
    if (rec.get("population"), rec.get("generations_run")) != (1024, 100) or "run_s" not in rec:
        return {}
    return _judge({"genetic_1024x100_s": {"value": rec["compile_s"] + rec["run_s"], "limit": 600.0}})


def optim(payload: dict) -> dict:
    """(a) <= 30 s on the CPU; (b) <= 60 s CPU / 10 s GPU; (c) as :func:`genetic`; (d) 100x IPOPT, cost equal or lower.

    With a filled compile cache the wall-time targets (cold-start ones) are reported, not judged."""
    kind = "gpu" if _gpu(payload) else "cpu"
    cold = not payload.get("compile_cache_entries")
    profile = None if payload.get("quick") else payload.get("profile")
    hardware = payload.get("hardware")
    out = {}
    if kind == "cpu" and profile is not None:
        out["profile_total_s_cpu"] = {"value": profile["total_s"], "limit": 30.0}
    if hardware is not None:
        out["hardware_total_s"] = {"value": hardware["total_s"], "limit": 60.0 if kind == "cpu" else 10.0}
    out.update(genetic(payload.get("genetic"), payload.get("platform", "cpu")))
    for name, c in (payload.get("comparison") or {}).items():
        out[f"speedup_vs_ipopt_{name}"] = {"value": c["speedup"], "min": 100.0}
        out[f"cost_equal_or_lower_vs_{name}"] = {"value": c["jax_cost_equal_or_lower"], "min": c["problems"]}
    _judge(out)
    if not cold:
        for name in ("profile_total_s_cpu", "hardware_total_s", "genetic_1024x100_s"):
            if name in out:
                out[name]["pass"] = None
    return out
