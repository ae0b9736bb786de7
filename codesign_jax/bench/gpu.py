"""``codesign bench gpu --out DIR``: every accelerator figure in one command, each part on its own time budget.

Parts, in order, each in its own process (a crash or a hard time limit in one leaves the
others' files) and each writing its JSON after every row, so a run cut short keeps every
finished row:

- ``statics``: the coupled statics fast path in float32 at batches up to 65 536, its
  ``inverse="sweep"`` variant and the N_Lambda path; XLA cost analysis per evaluation and the
  fraction of the roofline bound; the optimized HLO's op counts and a profiler trace's device
  time by kernel at the largest batch (``statics_ops_<device>.txt``).
- ``dynamics``: g(q) of the default robot in float32 (the 20 M evaluations/s target).
- ``lifting``: the lifting sweep of ``sweeps/random_large.toml`` (its evaluator, chunk by chunk,
  without Parquet output) for as many candidates as the budget allows: candidates/s, compile
  apart, converged fraction, paper-cost distribution; then, if time is left, the same evaluator
  with a one-iteration posture solver for its cost analysis (loops counted exactly).
- ``genetic``: the genetic search at population 1024 x 8 humans x 4 heights, as many
  generations as the budget allows (per-generation time measured; 100 generations only if run).
- ``walking``: N designs x 10 s of MJX walking.
- ``repro``: the lifting evaluator's first chunk in three processes (cold, warm, no compilation
  cache), their rows compared (:mod:`.repro`).
- ``sweep``: the engine's sweep of ``sweeps/random_large.toml`` as a user runs it (:mod:`.repro`).

Files (flat, at most 11): ``gpu_<device>.json`` (the run: parts, budgets, exit status, wall
times), ``statics_``, ``dynamics_``, ``lifting_``, ``lifting_float64_``, ``genetic_``, ``walking_``,
``repro_``, ``sweep_engine_<device>.json``, ``statics_ops_`` and ``lifting_ops_<device>.txt``. Each JSON names its device and UTC time. Imports are lazy: a part
loads only what it needs (walking alone needs mujoco and mujoco-mjx).
"""

from __future__ import annotations

import os
import subprocess
import sys
import time
from pathlib import Path

#: Seconds per part (scaled together by ``--budget-s``); the sum leaves room for process starts.
BUDGETS = {
    "statics": 80.0,
    "dynamics": 30.0,
    "lifting": 230.0,
    "genetic": 100.0,
    "walking": 100.0,
    "repro": 200.0,
    "sweep": 330.0,
    "float64": 200.0,
}
QUICK_BUDGETS = {
    "statics": 60.0,
    "dynamics": 20.0,
    "lifting": 240.0,
    "genetic": 240.0,
    "walking": 480.0,
    "repro": 600.0,
    "sweep": 600.0,
    "float64": 600.0,
}
GRACE_S = 30.0  # past its budget a part is killed (its JSON keeps the rows written so far)
PARTS = tuple(BUDGETS)


class Clock:
    """Time left in a part's budget, and whether a step of an expected length still fits."""

    def __init__(self, budget_s: float) -> None:
        self.t0, self.budget = time.perf_counter(), float(budget_s)

    def left(self) -> float:
        return self.budget - (time.perf_counter() - self.t0)

    def fits(self, expected_s: float) -> bool:
        return self.left() >= expected_s


# ---- statics --------------------------------------------------------------------------


def part_statics(out: Path, clock: Clock, quick: bool, ref) -> dict:
    import jax
    import numpy as np

    from ..kinematics import level_barriers
    from . import _common, _roofline
    from . import statics as S

    rates = _roofline.peak()
    big = 16 if quick else 65536
    # the headline batch first, then the others while time is left
    # ``fk_barrier``: forward kinematics traced with (True) or without (False) a barrier between tree
    # levels (codesign_jax.kinematics.level_barriers; the accelerators' default is True)
    plan = [("fast", {}, big), ("fast", {"fk_barrier": False}, big), ("assembly", {}, big)]
    plan += [("assembly", {"fk_barrier": False}, big), ("nlambda", {}, 4 if quick else 256)]
    plan += [("nlambda", {"decomposition": "svd"}, 4 if quick else 256), ("fast", {"inverse": "sweep"}, big)]
    plan += [("fast", {}, b) for b in ((4,) if quick else (4096, 16384, 1024))]
    plan += [("nlambda", {}, b) for b in (() if quick else (4096, 16))]
    plan += [("fast", {"inverse": "sweep"}, b) for b in ((4,) if quick else (4096, 16384))]
    rows, skipped = [], []
    payload = {
        "benchmark": "statics",
        "source": "codesign bench gpu",
        "peak": rates,
        "rows": rows,
        "not_measured": skipped,
        **_command("statics"),
    }
    last = 10.0
    ops_text = ""
    with _common.precision("float32"):
        for i, (method, options, b) in enumerate(plan):
            name = method + "".join(f"_{k}_{v}" for k, v in options.items())
            # past the first rows, keep time for the agreement with the CPU (after the loop: it traces with x64 on)
            if not clock.fits(1.5 * last + (AGREEMENT_S if i >= 7 else 0.0)):
                skipped.append({"method": name, "batch": b, "why": "time budget"})
                continue
            t0 = time.perf_counter()
            scene, models, space, designs, qs = S.paper_inputs(np.float32, b)
            solver = {k: v for k, v in options.items() if k != "fk_barrier"}
            fn = S.batched_function(scene, space, method, **solver)
            call = (designs, models["human"], models["load"], qs)
            with level_barriers(options.get("fk_barrier")):  # read while the program is traced
                t = _common.time_compile_and_run(fn, *call, repeats=3, keep_compiled=True)
                barriers = fn.lower(*call).as_text().count("optimization_barrier") if b == big else None
            compiled = t.pop("compiled")
            row = {"method": name, "dtype": "float32", "batch": b, **t, "evals_per_s": b / t["run_s"]}
            if barriers is not None:  # says whether the program holds the FK level barriers
                row["barriers_in_program"] = barriers
            row["per_eval_s"] = t["run_s"] / b
            _roofline.annotate(row, compiled, b, rates)
            rows.append(row)
            frac = row["fraction_of_bound"]
            print(
                f"statics {name:18s} B={b:6d}: {row['evals_per_s']:12.0f} evals/s, compile {t['compile_s']:.1f} s"
                + (f", {100 * frac:.2f} % of bound ({row['bound_by']})" if frac else ""),
                flush=True,
            )
            if b == big and method in ("fast", "assembly") and "inverse" not in options:
                ops_text += f"\n== statics {name}, float32, B={b}\n" + _roofline.op_summary(compiled)
                try:
                    trace = _roofline.trace_summary(compiled, call)
                    ops_text += trace
                    top = _roofline.top_fusion(trace)  # what XLA put in the slowest kernel
                    ops_text += _roofline.fusion_text(compiled, top) if top else ""
                except Exception as e:  # the profiler is optional: its absence must not cost the rows
                    ops_text += f"(no profiler trace: {type(e).__name__}: {e})\n"
                header = f"# codesign bench gpu: statics ops on {_common.device_name()}, {time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())}\n"
                (out / f"statics_ops_{_common.device_tag()}.txt").write_text(header + ops_text)
            last = time.perf_counter() - t0
            _common.write_json(out, "statics", payload)
    if clock.fits(AGREEMENT_S):  # the device's answers against the CPU's on the same inputs
        payload["agreement"] = _agreement_process(8 if quick else 64, clock.left())
        _common.write_json(out, "statics", payload)
    else:
        skipped.append({"method": "agreement with the CPU", "why": "time budget"})
    best = {}
    for r in rows:
        if r["method"] not in best or r["evals_per_s"] > best[r["method"]]["evals_per_s"]:
            best[r["method"]] = {k: r[k] for k in ("batch", "evals_per_s", "fraction_of_bound")}
    payload["best"] = best
    payload["targets"] = {}
    if "fast" in best and jax.default_backend() != "cpu":
        v = best["fast"]["evals_per_s"]
        payload["targets"]["gpu_fast_f32_evals_per_s"] = {"value": v, "min": 5e6, "pass": v >= 5e6}
    _common.write_json(out, "statics", payload)
    return payload


#: Seconds kept for the statics part's agreement with the CPU (four compiles on the device, one on the CPU).
AGREEMENT_S = 60.0


def _agreement_process(n: int, timeout_s: float) -> dict:
    """:func:`_statics_agreement` in a process of its own: it traces with x64 on, which a process that
    traced the float32 rows with x64 off cannot do (index dtypes of cached arrays)."""
    import json

    code = f"import json; from codesign_jax.bench.gpu import _statics_agreement; print(json.dumps(_statics_agreement({n})))"
    env = dict(os.environ, XLA_PYTHON_CLIENT_PREALLOCATE="false")  # beside this process's device memory
    try:
        done = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, timeout=timeout_s)
    except subprocess.TimeoutExpired:
        return {"not_measured": "time budget"}
    print(done.stdout.rsplit("\n", 2)[0] if done.stdout else "", flush=True)
    if done.returncode != 0 or not done.stdout.strip():
        return {"not_measured": f"the process failed: {done.stderr.strip().splitlines()[-1:] or done.returncode}"}
    return json.loads(done.stdout.strip().splitlines()[-1])


def _statics_agreement(n: int) -> dict:
    """Torques of ``n`` random paper scenes on this process's default device against the float64 N_Lambda
    formula (SVD pseudo-inverses) run on the CPU in the same process: relative error per path and dtype."""
    import jax
    import numpy as np

    from . import statics as S

    def taus(dtype, method, device=None, **options) -> np.ndarray:
        # x64 on for both precisions (float32 from float32 models and inputs): toggling it between traces
        # breaks index dtypes of arrays some model builders cache (bench.statics.precision)
        with S.precision(dtype), jax.default_device(device or jax.devices()[0]):
            scene, models, space, designs, qs = S.paper_inputs(np.dtype(dtype), n, seed=1)
            fn = S.batched_function(scene, space, method, **options)
            return np.asarray(fn(designs, models["human"], models["load"], qs)[0], np.float64)

    ref = taus("float64", "nlambda", jax.devices("cpu")[0], decomposition="svd")
    out = {"reference": "float64 N_Lambda (SVD pseudo-inverses) on the CPU, same inputs", "count": n}
    for dtype in ("float64", "float32"):
        for method in ("fast", "nlambda"):
            rel = np.linalg.norm(taus(dtype, method) - ref, axis=1) / np.linalg.norm(ref, axis=1)
            key = f"{method}_{dtype}"
            out[key] = {"rel_median": float(np.median(rel)), "rel_max": float(np.max(rel))}
            print(
                f"statics agreement {key:16s} vs CPU float64 N_Lambda: median {np.median(rel):.1e}, max {np.max(rel):.1e}"
            )
    return out


# ---- dynamics --------------------------------------------------------------------------


def part_dynamics(out: Path, clock: Clock, quick: bool, ref) -> dict:
    import jax
    import jax.numpy as jnp
    import numpy as np

    from . import _common, _roofline
    from . import dynamics as D

    rates = _roofline.peak()
    batches = (16, 256) if quick else (65536, 262144, 1048576, 4096)
    records: list[dict] = []
    payload = {
        "benchmark": "dynamics",
        "source": "codesign bench gpu",
        "peak": rates,
        "records": records,
        **_command("dynamics"),
    }
    payload["pinocchio"] = {"robot": {"unavailable": "not timed by 'codesign bench gpu' (see the CPU table)"}}
    last = 5.0
    with _common.precision("float32") as dt:
        model, frames, _ = D.load_case("robot", dt, Path(ref))
        fn, inputs = D.batched_function("gravity", model, frames)
        q_all = D.random_configurations(model, max(batches), np.random.default_rng(0))
        for b in batches:
            rec = {"case": "robot", "quantity": "gravity", "dtype": "float32", "batch": b}
            if not clock.fits(1.5 * last):
                records.append({**rec, "skipped": "time budget"})
                continue
            t0 = time.perf_counter()
            args = inputs(jnp.asarray(q_all[:b], dt))
            t = _common.time_compile_and_run(fn, *args, repeats=3, min_time=0.1, keep_compiled=True)
            compiled = t.pop("compiled")
            rec.update(compile_s=t["compile_s"], run_s=t["run_s"], evals_per_s=b / t["run_s"], ratio_to_pinocchio=None)
            _roofline.annotate(rec, compiled, b, rates)
            records.append(rec)
            print(f"dynamics gravity float32 B={b:8d}: {rec['evals_per_s']:14.0f} evals/s", flush=True)
            last = time.perf_counter() - t0
            _common.write_json(out, "dynamics", payload)
    done = [r for r in records if "evals_per_s" in r]
    payload["batches"] = sorted({r["batch"] for r in records})
    payload["targets"] = {}
    if done and jax.default_backend() != "cpu":
        v = max(r["evals_per_s"] for r in done)
        payload["targets"]["gpu_gravity_f32_evals_per_s"] = {"value": v, "min": 20e6, "pass": v >= 20e6}
    _common.write_json(out, "dynamics", payload)
    return payload


# ---- lifting sweep ---------------------------------------------------------------------


def _compile_evaluator(evaluator, batch: int):
    import jax
    import numpy as np

    from ..sweep.engine import evaluation_program

    t0 = time.perf_counter()
    spec = jax.ShapeDtypeStruct((batch, len(evaluator.design_names)), np.dtype(evaluator.dtype))
    compiled = evaluation_program(evaluator).lower(spec).compile()
    return compiled, time.perf_counter() - t0


def part_lifting(out: Path, clock: Clock, quick: bool, ref) -> dict:
    import jax
    import numpy as np

    from .. import tasks  # noqa: F401  registers the lifting evaluator
    from ..sweep.evaluators import make_evaluator
    from ..sweep.samplers import Sampler
    from . import _common, _roofline

    os.environ.setdefault("CODESIGN_REFERENCE_DIR", str(Path(ref) / "human"))
    rates = _roofline.peak()
    cfg, humans_source = _common.lifting_config(ref, quick)
    # CODESIGN_BENCH_LIFTING_CHUNK: another chunk size (the CPU's default 256 is the evaluator's bound)
    chunk = (
        4
        if quick
        else int(os.environ.get("CODESIGN_BENCH_LIFTING_CHUNK", 256 if jax.default_backend() == "cpu" else 512))
    )
    payload: dict = {
        "benchmark": "lifting",
        "source": "codesign bench gpu",
        **_command("lifting"),
        "config": "sweeps/random_large.toml" + (" (1 height x 1 human: --quick)" if quick else ""),
        "humans_source": humans_source,
        "heights": list(cfg.task.heights),
        "humans": cfg.humans.count,
        "solver": {
            k: getattr(cfg.solver, k)
            for k in ("outer_iterations", "inner_iterations", "restarts", "tol", "broyden", "jacobian_every")
        },
        "precision": cfg.run.precision,
        "chunk": chunk,
        "peak": rates,
        "matmul_precision": "highest (codesign_jax.precision)",
    }
    # 64-bit JAX on whatever the configuration's precision: the float32 evaluator's reference (the
    # warm starts of every candidate) is solved in float64 on the host, as a lifting sweep does.
    with _common.precision("float64"):
        t0 = time.perf_counter()
        evaluator = make_evaluator(cfg)
        payload["build_s"] = time.perf_counter() - t0  # the nominal design's solves included
        compiled, payload["compile_s"] = _compile_evaluator(evaluator, chunk)
        print(f"lifting: build {payload['build_s']:.1f} s, compile {payload['compile_s']:.1f} s", flush=True)
        sampler = Sampler(cfg.design, cfg.sampler)
        dtype = np.dtype(evaluator.dtype)
        first = sampler.designs(np.arange(chunk)).astype(dtype)
        conv, cost, feas, done, eval_s = [], [], [], 0, 0.0
        per_chunk = 0.0
        total = 2 * chunk if quick else sampler.n

        # Time the rows after the sweep need, kept free by the sweep (each compiles once more):
        # the other solver on the first chunk, and the one-iteration cost analysis.
        def variant_s() -> float:
            return 2.5 * payload["compile_s"] + 3 * per_chunk + 10

        def one_iteration_s() -> float:
            return 2.0 * payload["compile_s"] + payload["build_s"] + 10

        # The first chunk's call includes the first execution's one-off set-up (on an accelerator):
        # timed apart (first_call_s), its rows kept; the rate comes from the chunks after it, or
        # from the first alone when no other fits the budget (rate_includes_first_call).
        while done < total and (done == 0 or clock.fits(1.2 * per_chunk + 5 + variant_s() + one_iteration_s())):
            x = sampler.designs(np.arange(done, min(done + chunk, sampler.n)))
            pad = np.concatenate([x, np.repeat(x[-1:], chunk - len(x), axis=0)]).astype(dtype)
            t0 = time.perf_counter()
            res = jax.device_get(compiled(pad))
            per_chunk = time.perf_counter() - t0
            if done == 0:
                payload["first_call_s"], first_m = per_chunk, len(x)
                res_first = {k: np.asarray(v)[: len(x)] for k, v in res.items()}
            else:
                eval_s += per_chunk
            m = len(x)
            conv.append(np.asarray(res["converged"])[:m])
            cost.append(np.asarray(res["cost"])[:m])
            feas.append(np.asarray(res["feasible"])[:m])
            done += m
            c = np.concatenate(cost)
            finite = c[np.isfinite(c)]
            timed = done - first_m if eval_s > 0 else done  # candidates of the chunks timed for the rate
            payload["sweep"] = {
                "candidates": done,
                "evaluate_s": eval_s if eval_s > 0 else payload["first_call_s"],
                "candidates_per_s": timed / (eval_s if eval_s > 0 else payload["first_call_s"]),
                "rate_includes_first_call": eval_s == 0,
                "problems_per_candidate": int(np.prod(conv[0].shape[1:])),
                "problems_converged_fraction": float(np.concatenate(conv).mean()),
                # converged share per height (H,) and per human (N,): (candidates, H, N) flags
                "converged_per_height": np.concatenate(conv).mean(axis=(0, 2)).tolist(),
                "converged_per_human": np.concatenate(conv).mean(axis=(0, 1)).tolist(),
                "feasible_fraction": float(np.concatenate(feas).mean()),
                "cost_percentiles": {f"p{q}": float(np.percentile(finite, q)) for q in (0, 10, 50, 90, 100)}
                if finite.size
                else None,
                # the first candidates' costs and feasibility, for float64 or CPU rows of the same designs
                "first_costs": [float(v) for v in c[:64]],
                "first_feasible": [bool(v) for v in np.concatenate(feas)[:512]],
                "full_sweep_run": done >= sampler.n,  # all 100 000 candidates
            }
            _common.write_json(out, "lifting", payload)
        s = payload.get("sweep")
        if s:
            print(
                f"lifting: {s['candidates']} candidates, {s['candidates_per_s']:.1f} cand/s, converged {s['problems_converged_fraction']:.3f}",
                flush=True,
            )
            # The run's own check: the original design in the same compiled program against its reference.
            ref_row = jax.device_get(compiled(np.repeat(evaluator.reference.designs, chunk, axis=0).astype(dtype)))
            problems = evaluator.reference.check({k: np.asarray(v)[:1] for k, v in ref_row.items()})
            payload["reference_check"] = {"what": evaluator.reference.description, "disagreements": problems}
            _common.write_json(out, "lifting", payload)
        # The first chunk again in float64 on the same device: per candidate, the same feasibility and
        # |L5-S1| as float32 (the precision's effect on the answers, on this device).
        if s and clock.fits(2.5 * payload["compile_s"] + payload["build_s"] + 6 * per_chunk + 10):
            payload["float64"] = _float64_row(cfg, chunk, first, res_first)
            _common.write_json(out, "lifting", payload)
        # The same first chunk with the exact Jacobian at every multiplier update or at every
        # second one (whichever the configuration does not use): speed, convergence and costs
        # of both solvers on the same candidates.
        if s and clock.fits(variant_s()):
            other = 2 if cfg.solver.jacobian_every == 1 else 1
            payload["solver_variant"] = _solver_variant(ref, quick, first, conv[0], cost[0], other)
            _common.write_json(out, "lifting", payload)
        # One-iteration posture solver: XLA counts a loop body once, so with one multiplier update of
        # one quasi-Newton step its cost analysis is exact, and its time is measured on the same batch.
        if clock.fits(one_iteration_s()):
            cfg1, _ = _common.lifting_config(ref, quick, outer_iterations=1, inner_iterations=1)
            ev1 = make_evaluator(cfg1)
            from ..sweep.engine import evaluation_program

            f1 = evaluation_program(ev1)
            t = _common.time_compile_and_run(f1, first, repeats=3, min_time=0.1, keep_compiled=True)
            row = {"batch": chunk, "compile_s": t["compile_s"], "run_s": t["run_s"], "evals_per_s": chunk / t["run_s"]}
            _roofline.annotate(row, t["compiled"], chunk, rates)
            payload["one_iteration"] = {
                "what": "the lifting evaluator with 1 multiplier update x 1 quasi-Newton step per posture problem "
                "(evaluation = one candidate, all its posture problems)",
                **row,
            }
            _common.write_json(out, "lifting", payload)
            _lifting_profile(out, t["compiled"], first, chunk)
            if clock.fits(2.0 * payload["compile_s"] + 10):  # the same program without the FK level barriers
                from ..kinematics import level_barriers
                from ..precision import precise_jit

                with level_barriers(False):  # a new function object: traced again, under the setting
                    f0 = precise_jit(lambda x: ev1.fn(x))
                    t0_ = _common.time_compile_and_run(f0, first, repeats=3, min_time=0.1)
                payload["one_iteration"]["fk_barrier_false"] = {
                    "compile_s": t0_["compile_s"], "run_s": t0_["run_s"], "evals_per_s": chunk / t0_["run_s"],
                    "barriers_in_program": f0.lower(first).as_text().count("optimization_barrier"),
                }  # fmt: skip
                payload["one_iteration"]["barriers_in_program"] = (
                    f1.lower(first).as_text().count("optimization_barrier")
                )
        else:
            payload["one_iteration"] = {"not_measured": "time budget"}
    _common.write_json(out, "lifting", payload)
    return payload


def _lifting_profile(out: Path, compiled, first, chunk: int) -> None:
    """``lifting_ops_<device>.txt``: the one-iteration evaluator's op counts, device time per kernel and
    its slowest fusion (what the posture solver's time goes to)."""
    from . import _common, _roofline

    text = f"# codesign bench gpu: lifting one-iteration evaluator ops on {_common.device_name()}, B={chunk}\n"
    text += _roofline.op_summary(compiled)
    try:
        trace = _roofline.trace_summary(compiled, (first,))
        top = _roofline.top_fusion(trace)
        text += trace + (_roofline.fusion_text(compiled, top) if top else "")
    except Exception as e:  # the profiler is optional
        text += f"(no profiler trace: {type(e).__name__}: {e})\n"
    (out / f"lifting_ops_{_common.device_tag()}.txt").write_text(text)


def _solver_variant(ref, quick: bool, first, conv0, cost0, jacobian_every: int) -> dict:
    """The first chunk ``first`` solved with another ``jacobian_every``: its rate (the second
    call) and, beside the configured solver's ``conv0`` / ``cost0`` on the same candidates,
    the converged fraction and the cost percentiles of both."""
    import jax
    import numpy as np

    from ..sweep.engine import evaluation_program
    from ..sweep.evaluators import make_evaluator
    from . import _common

    cfg1, _ = _common.lifting_config(ref, quick, jacobian_every=jacobian_every)
    fn = evaluation_program(make_evaluator(cfg1))
    t0 = time.perf_counter()
    compiled = fn.lower(first).compile()
    compile_s = time.perf_counter() - t0
    jax.block_until_ready(compiled(first))
    t0 = time.perf_counter()
    res = jax.device_get(compiled(first))
    run_s = time.perf_counter() - t0

    def summary(conv, cost) -> dict:
        c = np.asarray(cost)[np.isfinite(cost)]
        pct = {f"p{q}": float(np.percentile(c, q)) for q in (10, 50, 90)} if c.size else None
        return {"problems_converged_fraction": float(np.mean(conv)), "cost_percentiles": pct}

    m = len(cost0)
    return {
        "solver": {
            **{k: getattr(cfg1.solver, k) for k in ("outer_iterations", "inner_iterations", "broyden")},
            "jacobian_every": jacobian_every,
        },  # fmt: skip
        "candidates": m,
        "compile_s": compile_s,
        "candidates_per_s": len(first) / run_s,
        "variant": summary(np.asarray(res["converged"])[:m], np.asarray(res["cost"])[:m]),
        "configured": summary(conv0, cost0),
    }


def _float64_row(cfg, chunk: int, first, res32: dict) -> dict:
    """The first chunk ``first`` scored by the float64 evaluator on the same device, beside the
    float32 rows ``res32``: feasible and converged agreement, |Delta L5-S1| (N m) and the
    relative cost difference where both converged."""
    import jax
    import numpy as np

    from ..sweep.engine import evaluation_program
    from ..sweep.evaluators import make_evaluator

    t0 = time.perf_counter()
    ev = make_evaluator(cfg.replace_run(precision="float64"))
    build_s = time.perf_counter() - t0
    t0 = time.perf_counter()
    compiled = evaluation_program(ev).lower(jax.ShapeDtypeStruct(first.shape, np.float64)).compile()
    compile_s = time.perf_counter() - t0
    t0 = time.perf_counter()
    res = {k: np.asarray(v) for k, v in jax.device_get(compiled(first.astype(np.float64))).items()}
    run_s = time.perf_counter() - t0
    m = len(res32["cost"])
    res = {k: v[:m] for k, v in res.items()}
    both = res["converged"] & res32["converged"]
    dl = np.abs(res["l5s1_torque"] - res32["l5s1_torque"])[both]
    fin = np.isfinite(res["cost"]) & np.isfinite(res32["cost"])
    rc = np.abs(res["cost"] - res32["cost"])[fin] / np.abs(res["cost"][fin])

    def q(v, p):
        return float(np.percentile(v, p)) if v.size else None

    return {
        "what": "the first chunk in float64 on the same device against its float32 rows",
        "candidates": m,
        "build_s": build_s,
        "compile_s": compile_s,
        "run_s": run_s,
        "feasible_fraction": {"float64": float(res["feasible"].mean()), "float32": float(res32["feasible"].mean())},
        "converged_fraction": {"float64": float(res["converged"].mean()), "float32": float(res32["converged"].mean())},
        "feasible_agreement": float((res["feasible"] == res32["feasible"]).mean()),
        "converged_agreement": float((res["converged"] == res32["converged"]).mean()),
        "l5s1_abs_diff_Nm": {"p50": q(dl, 50), "p90": q(dl, 90), "p99": q(dl, 99), "max": q(dl, 100)},
        "l5s1_within_0.05_Nm": float((dl <= 0.05).mean()) if dl.size else None,
        "cost_rel_diff": {"p50": q(rc, 50), "p90": q(rc, 90), "max": q(rc, 100)},
        "first_costs_float64": [float(v) for v in res["cost"][:64]],
    }


def part_float64(out: Path, clock: Clock, quick: bool, ref) -> dict:
    """The lifting part's first chunk in float64 alone (its own process): feasible and converged
    shares, the first costs and each candidate's feasibility, to set beside the float32 rows of
    ``lifting_<device>.json`` on the same candidates."""
    import jax
    import numpy as np

    from ..sweep.engine import evaluation_program
    from ..sweep.evaluators import make_evaluator
    from ..sweep.samplers import Sampler
    from . import _common

    os.environ.setdefault("CODESIGN_REFERENCE_DIR", str(Path(ref) / "human"))
    cfg, humans_source = _common.lifting_config(ref, quick)
    chunk = 4 if quick else 512
    payload: dict = {"benchmark": "lifting_float64", "source": "codesign bench gpu", "chunk": chunk}
    with _common.precision("float64"):
        t0 = time.perf_counter()
        ev = make_evaluator(cfg.replace_run(precision="float64"))
        payload["build_s"] = time.perf_counter() - t0
        first = Sampler(cfg.design, cfg.sampler).designs(np.arange(chunk)).astype(np.float64)
        t0 = time.perf_counter()
        compiled = evaluation_program(ev).lower(jax.ShapeDtypeStruct(first.shape, np.float64)).compile()
        payload["compile_s"] = time.perf_counter() - t0
        t0 = time.perf_counter()
        res = {k: np.asarray(v) for k, v in jax.device_get(compiled(first)).items()}
        payload["run_s"] = time.perf_counter() - t0
    conv = res["converged"]
    payload.update(
        humans_source=humans_source,
        feasible_fraction=float(res["feasible"].mean()),
        problems_converged_fraction=float(conv.mean()),
        converged_per_height=conv.mean(axis=(0, 2)).tolist(),
        first_costs=[float(v) for v in res["cost"][:64]],
        feasible=[bool(v) for v in res["feasible"]],
        l5s1_first=np.asarray(res["l5s1_torque"][:64]).tolist(),
    )
    _common.write_json(out, "lifting_float64", payload)
    return payload


# ---- genetic search --------------------------------------------------------------------


def part_genetic(out: Path, clock: Clock, quick: bool, ref) -> dict:

    from . import _common
    from . import optim as O

    with _common.precision("float64"):  # the posture solver's tolerances are float64 ones
        _, names, source, _ = O.humans_for(Path(ref))
        humans = O.humans_table(Path(ref))
        if quick:
            humans = {k: v[:1] for k, v in humans.items()}
        # CODESIGN_BENCH_GA_POPULATION: a smaller population (the CPU's figure at 64, say)
        population = 2 if quick else int(os.environ.get("CODESIGN_BENCH_GA_POPULATION", O.GA_TARGET["population"]))
        payload = {
            "benchmark": "genetic",
            "source": "codesign bench gpu",
            "humans_source": source,
            **_command("genetic"),
        }

        def save(rec: dict) -> None:
            payload["genetic"] = rec
            _common.write_json(out, "genetic", payload)

        save({"population": population, "status": "compiling (a run cut here measured nothing)"})
        rec = O.bench_genetic(
            humans,
            population,
            1 if quick else O.GA_TARGET["generations"],
            deadline=time.perf_counter() + clock.left() - 5.0,
            chunk=256,
            warm_passes=1,
            save=save,
            reference_dir=Path(ref),
        )
        done = (rec["population"], rec["generations_run"]) == tuple(O.GA_TARGET.values())
        rec["target_run"] = done  # 1024 x 100 measured only when run in full; never extrapolated here
        save(rec)
    print(
        f"genetic: P={rec['population']}, {rec['generations_run']} generations, {rec['per_generation_s']:.2f} s each",
        flush=True,
    )
    return payload


# ---- walking ---------------------------------------------------------------------------


def part_walking(out: Path, clock: Clock, quick: bool, ref) -> dict:
    import argparse

    from . import walking

    size = 2 if quick else (1024 if clock.left() >= 55 else 256)
    os.environ["CODESIGN_BENCH_SIZES"] = str(size)
    walking.main(argparse.Namespace(quick=quick, max_batch=None, out=str(out), workers=None))
    return {}


# ---- the run ---------------------------------------------------------------------------


def _budgets(args, only=PARTS) -> dict:
    """Seconds per part: the defaults, scaled so that the parts run (``only``) share ``--budget-s``."""
    base = QUICK_BUDGETS if getattr(args, "quick", False) else BUDGETS
    total = getattr(args, "budget_s", None)
    scale = float(total) / sum(base[k] for k in only) if total else 1.0
    return {k: v * scale for k, v in base.items()}


def main(args) -> dict:
    """Run every part in its own process, in order; the run's own JSON after each part."""
    from . import _common

    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    only = [p.strip() for p in os.environ.get("CODESIGN_BENCH_PARTS", "").split(",") if p.strip()] or list(PARTS)
    unknown = sorted(set(only) - set(PARTS))
    if unknown:
        from ..errors import CodesignError

        raise CodesignError(f"CODESIGN_BENCH_PARTS: unknown part(s) {unknown}; choose from {', '.join(PARTS)}")
    budgets = _budgets(args, only)
    ref = str(_common.reference_dir(args))
    index: dict = {"benchmark": "gpu", "quick": bool(args.quick), "budgets_s": budgets, "parts": {}}
    t_start = time.perf_counter()
    # the parts import this package as the parent does, installed or not
    root = str(Path(__file__).resolve().parents[2])
    # (each part's `import codesign_jax` puts XLA's LAPACK on one OpenBLAS thread: codesign_jax._blas)
    env = dict(os.environ, PYTHONUNBUFFERED="1")
    env["PYTHONPATH"] = os.pathsep.join([root] + ([env["PYTHONPATH"]] if env.get("PYTHONPATH") else []))
    for name in PARTS:
        if name not in only:
            index["parts"][name] = {"status": "not run (CODESIGN_BENCH_PARTS)"}
            continue
        cmd = [
            sys.executable,
            "-m",
            "codesign_jax.bench.gpu",
            name,
            str(out),
            str(budgets[name]),
            "1" if args.quick else "0",
            ref,
        ]
        print(f"== {name} (budget {budgets[name]:.0f} s)", flush=True)
        t0 = time.perf_counter()
        try:
            rc = subprocess.run(cmd, timeout=budgets[name] + GRACE_S, env=env).returncode
            status = "done" if rc == 0 else f"failed (exit status {rc})"
        except subprocess.TimeoutExpired:
            status = "killed at its time limit (rows written before are kept)"
        index["parts"][name] = {"status": status, "wall_s": time.perf_counter() - t0}
        index["wall_s"] = time.perf_counter() - t_start
        _common.write_json(out, "gpu", index)
    print(f"wrote {out} ({index['wall_s']:.0f} s)")
    return index


def _command(name: str) -> dict:
    """How a part was run: the command and the environment variables that change it."""
    keys = ("CODESIGN_BENCH_GA_POPULATION", "CODESIGN_BENCH_LIFTING_CHUNK", "OPENBLAS_NUM_THREADS", "JAX_PLATFORMS")
    from . import _common

    env = {k: os.environ[k] for k in keys if k in os.environ}
    # The part's budget and mode, not its raw argv: that names this machine's output and reference folders.
    _, _, budget, quick, _ = sys.argv[1:6]
    return {"command": f"codesign bench gpu (part {name})", "budget_s": float(budget), "quick": quick == "1",
            "environment": env, "load_average_1min_start": _common.load_average()}  # fmt: skip


def _child(argv: list[str]) -> int:
    name, out, budget, quick, ref = argv
    clock = Clock(float(budget))
    os.environ.setdefault("PYTHONUNBUFFERED", "1")
    if name in ("repro", "sweep"):
        from . import repro

        getattr(repro, f"part_{name}")(Path(out), clock, quick == "1", ref)
    else:
        globals()[f"part_{name}"](Path(out), clock, quick == "1", ref)
    # What this part needed beyond the standard library (results/bench/README.md lists it).
    top = {m.split(".")[0] for m in list(sys.modules)} - set(sys.stdlib_module_names) - {"codesign_jax"}
    print(f"{name}: imported packages: {', '.join(sorted(t for t in top if not t.startswith('_')))}", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(_child(sys.argv[1:]))
