"""Roofline bounds of the benchmarks: XLA's cost analysis against a device's peak rates.

For a compiled program, XLA's cost analysis gives the floating-point operations and
the bytes read and written by its operations (``compiled.cost_analysis()``). Divided
by the batch they are per-evaluation figures, and the roofline bound on evaluations
per second is ``min(peak_flops / flops, peak_bandwidth / bytes)``. A measured rate
over that bound is the "fraction of bound" printed beside evaluations per second.

Caveats, stated with the figures: XLA counts a loop's body once, whatever its trip
count (a program with one-iteration loops is counted exactly); its bytes are those of
every HLO operation before caching, so a kernel that keeps data in cache can run above
a bandwidth-bound figure: the FLOP bound is then the one left (:func:`judge`).

Peak rates: accelerators from the vendor's datasheet (fp32 without tensor cores, HBM
bandwidth), the CPU measured here (a float32 matrix product for FLOP/s, an array
copy larger than the caches for bandwidth), each labelled with where it came from.
"""

from __future__ import annotations

import time

#: Vendor datasheet figures (NVIDIA H100 / H200 Tensor Core GPU datasheets, SXM form factor):
#: FP32 67 TFLOP/s (no tensor cores); HBM3 3.35 TB/s (H100), HBM3e 4.8 TB/s (H200).
DATASHEET = {
    "h100": {"flops_per_s": 67e12, "bytes_per_s": 3.35e12, "source": "NVIDIA H100 SXM datasheet: FP32 67 TFLOP/s, HBM3 3.35 TB/s"},
    "h200": {"flops_per_s": 67e12, "bytes_per_s": 4.8e12, "source": "NVIDIA H200 SXM datasheet: FP32 67 TFLOP/s, HBM3e 4.8 TB/s"},
}  # fmt: skip


def cost(compiled) -> dict:
    """``{"flops", "bytes"}`` of a compiled program from XLA's cost analysis (None where absent)."""
    try:
        c = compiled.cost_analysis()
    except Exception:  # a backend without cost analysis
        return {"flops": None, "bytes": None}
    if isinstance(c, list):  # older JAX: one dict per device program
        c = c[0] if c else {}
    c = c or {}
    flops, nbytes = c.get("flops"), c.get("bytes accessed")
    return {
        "flops": float(flops) if flops is not None else None,
        "bytes": float(nbytes) if nbytes is not None else None,
    }


def measure_cpu_peak(seconds: float = 1.0) -> dict:
    """Peak float32 FLOP/s (a 1024 x 1024 matrix product) and copy bandwidth (64 MiB arrays), measured.

    Both run through XLA on every core, as the benchmarks do. Bandwidth counts the bytes
    read plus the bytes written of ``y = x + 1``.
    """
    import jax
    import jax.numpy as jnp

    from ..precision import precise_jit

    def rate(fn, *args) -> float:
        c = precise_jit(fn).lower(*args).compile()
        jax.block_until_ready(c(*args))
        n, t0 = 0, time.perf_counter()
        while time.perf_counter() - t0 < seconds / 2:
            jax.block_until_ready(c(*args))
            n += 1
        return n / (time.perf_counter() - t0)

    n = 1024
    a = jnp.ones((n, n), jnp.float32)
    flops = 2 * n**3 * rate(lambda x: x @ x, a)
    m = 16 * 2**20  # float32 elements: 64 MiB, above any cache here
    x = jnp.ones((m,), jnp.float32)
    bw = 2 * 4 * m * rate(lambda v: v + 1, x)
    return {
        "flops_per_s": flops,
        "bytes_per_s": bw,
        "source": "measured here: float32 1024x1024 matrix product (FLOP/s) and a 64 MiB array copy x + 1 "
        "(bytes read + written), XLA on every core",
    }


def peak(measure_cpu: bool = True) -> dict | None:
    """The peak rates of the default device (datasheet for known accelerators, measured on the CPU)."""
    import jax

    d = jax.devices()[0]
    if d.platform == "cpu":
        return measure_cpu_peak() if measure_cpu else None
    kind = getattr(d, "device_kind", "").lower()
    for key, figures in DATASHEET.items():
        if key in kind:
            return dict(figures)
    return None  # an accelerator without figures here: no bound is claimed


def bound(flops: float | None, nbytes: float | None, rates: dict | None) -> dict:
    """Roofline bound (evaluations/s) of one evaluation of ``flops`` FLOPs and ``nbytes`` bytes."""
    if rates is None or not flops or not nbytes:
        return {"bound_evals_per_s": None, "bound_by": None}
    by_flops, by_bytes = rates["flops_per_s"] / flops, rates["bytes_per_s"] / nbytes
    return {"bound_evals_per_s": min(by_flops, by_bytes), "bound_by": "flops" if by_flops < by_bytes else "bytes"}


def judge(flops: float | None, nbytes: float | None, rate: float | None, rates: dict | None) -> dict:
    """The bound and the fractions of it of a measured ``rate`` (evaluations/s).

    XLA's bytes count every operation's operands, cached or not. Where the measured rate is
    above the bytes bound, the program's traffic demonstrably stayed in caches, so that
    count is no bound: the FLOP bound is the one left (``bound_by`` says "flops (bytes
    cached)"). A fraction above 1 thus never appears.
    """
    b = bound(flops, nbytes, rates)
    fl = rates["flops_per_s"] / flops if rates and flops else None
    if b["bound_by"] == "bytes" and rate and fl and rate > b["bound_evals_per_s"]:
        b = {"bound_evals_per_s": fl, "bound_by": "flops (bytes cached)"}
    frac = rate / b["bound_evals_per_s"] if rate and b["bound_evals_per_s"] else None
    return {**b, "fraction_of_bound": frac, "fraction_of_flops_bound": rate / fl if rate and fl else None}


def annotate(row: dict, compiled, batch: int, rates: dict | None) -> dict:
    """Add per-evaluation FLOPs/bytes, the bound and the fractions of it (:func:`judge`) to a
    timing ``row`` (with evals_per_s)."""
    c = cost(compiled)
    per = {k: (v / batch if v is not None else None) for k, v in c.items()}
    row.update(flops_per_eval=per["flops"], bytes_per_eval=per["bytes"])
    row.update(judge(per["flops"], per["bytes"], row.get("evals_per_s"), rates))
    return row


def judged(row: dict, rates: dict | None) -> dict:
    """:func:`judge` of a recorded row (its flops_per_eval, bytes_per_eval, evals_per_s) under the
    run's recorded ``rates``: how reports render rows written before the rule on cached bytes."""
    if rates is None or row.get("flops_per_eval") is None:
        return {k: row.get(k) for k in ("bound_by", "fraction_of_bound", "fraction_of_flops_bound")}
    return judge(row.get("flops_per_eval"), row.get("bytes_per_eval"), row.get("evals_per_s"), rates)


def op_summary(compiled, top: int = 25) -> str:
    """Counts of the optimized HLO's instructions by opcode (custom calls by target), most frequent first."""
    import collections
    import re

    try:
        text = compiled.as_text()
    except Exception as e:
        return f"(no HLO text: {e})\n"
    ops: collections.Counter = collections.Counter()
    for line in text.splitlines():
        m = re.match(r"\s*(?:ROOT\s+)?%?[\w.\-]+\s*=\s*[^ ]+(?:\{[^}]*\})?\s+([\w\-]+)\(", line)
        if not m:
            continue
        op = m.group(1)
        if op == "custom-call":
            t = re.search(r'custom_call_target="([^"]+)"', line)
            op = f"custom-call:{t.group(1) if t else '?'}"
        elif op == "fusion":
            k = re.search(r"kind=(k\w+)", line)
            op = f"fusion:{k.group(1) if k else '?'}"
        ops[op] += 1
    lines = [f"{n:8d}  {op}" for op, n in ops.most_common(top)]
    return f"optimized HLO: {sum(ops.values())} instructions, {len(ops)} kinds (top {top})\n" + "\n".join(lines) + "\n"


_WRAPPERS = ("ThunkExecutor", "PjitFunction", "PjRt", "ParseArguments", "ExecuteHelper", "ExecutePrepare")


def trace_summary(fn, args, top: int = 25) -> str:
    """Device time by kernel/op name of a few calls of ``fn(*args)`` from a JAX profiler trace.

    The trace is written to a temporary folder (Perfetto JSON) and only this summary is kept.
    """
    import collections
    import glob
    import gzip
    import json
    import os
    import tempfile

    import jax

    with tempfile.TemporaryDirectory(prefix="codesign_trace_") as tmp:
        jax.block_until_ready(fn(*args))
        with jax.profiler.trace(tmp, create_perfetto_trace=True):
            for _ in range(3):
                jax.block_until_ready(fn(*args))
        files = glob.glob(os.path.join(tmp, "**", "*.trace.json.gz"), recursive=True)
        if not files:
            return "(the profiler wrote no Perfetto trace)\n"
        with gzip.open(files[0], "rt") as f:
            events = json.load(f)
    events = events.get("traceEvents", events) if isinstance(events, dict) else events
    pids = {}
    for e in events:
        if e.get("ph") == "M" and e.get("name") == "process_name":
            pids[e.get("pid")] = str(e.get("args", {}).get("name", ""))
    total: collections.Counter = collections.Counter()
    count: collections.Counter = collections.Counter()
    for e in events:
        if e.get("ph") != "X" or "dur" not in e:
            continue
        name = str(e.get("name", "?"))
        if name.startswith("$") or any(w in name for w in _WRAPPERS):
            continue  # Python frames and the runtime's wrappers around the program's operations
        proc = pids.get(e.get("pid"), "")
        device = "/device:" in proc or "gpu" in proc.lower() or "stream" in proc.lower()
        key = ("device  " if device else "host    ") + name[:100]
        total[key] += float(e["dur"])
        count[key] += 1
    dev = [(k, v) for k, v in total.most_common() if k.startswith("device")]
    rows = dev if dev else total.most_common()
    all_us = sum(v for _, v in rows) or 1.0
    lines = [f"{v / 3:12.1f} us/call {100 * v / all_us:6.2f} %  x{count[k] / 3:<6.1f} {k}" for k, v in rows[:top]]
    scope = "device events" if dev else "host events (no device events in the trace)"
    return f"profiler trace, 3 calls, {scope}, top {top} by time\n" + "\n".join(lines) + "\n"


def top_fusion(trace_text: str) -> str | None:
    """Name of the slowest device kernel in a :func:`trace_summary` when it is one of XLA's fusions."""
    import re

    m = re.search(r"device  (\S+)", trace_text)
    return m.group(1) if m and "fusion" in m.group(1) else None


def fusion_text(compiled, name: str, max_lines: int = 60) -> str:
    """The optimized HLO of fusion ``name``: its instruction and the computation it calls (first lines),
    to say which operations XLA put together in a slow kernel."""
    import collections
    import re

    text = compiled.as_text()
    line = next((ln for ln in text.splitlines() if re.search(rf"%{re.escape(name)} = ", ln)), None)
    if line is None:
        return f"(no instruction %{name} in the optimized HLO)\n"
    called = re.search(r"calls=%([\w.\-]+)", line)
    body, kinds = "", ""
    if called:
        m = re.search(rf"\n(%{re.escape(called.group(1))} .*?\n}})", text, re.S)
        if m:
            lines = m.group(1).splitlines()
            ops = collections.Counter(re.findall(r"= \S+ (\w[\w-]*)\(", m.group(1)))
            kinds = "operations: " + ", ".join(f"{k} {v}" for k, v in ops.most_common(15)) + "\n"
            more = f"\n  ... {len(lines) - max_lines} more lines" if len(lines) > max_lines else ""
            body = "\n".join(ln[:200] for ln in lines[:max_lines]) + more
    return f"fusion {name}:\n{line.strip()[:400]}\n{kinds}{body}\n"
