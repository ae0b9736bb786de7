"""``codesign bench statics``: coupled robot-human-box statics, fast path and N_Lambda path, against pinocchio + numpy.

The scene is the paper's: the default robot (25 joints, a random design per
evaluation applied inside the timed function), a 33-joint human (generated,
182 cm / 72.7 kg) and the 5 kg box; 4 contacts per agent (2 feet 6D, 2 hands
3D). Random postures (the formulas do not need closed kinematic loops).
Per (method, dtype, batch): compile time and median run time after warm-up.
The reference is the pinocchio + numpy N_Lambda loop (one thread, a
subprocess with the BLAS thread variables set to 1), timed in the same run.
"""

from __future__ import annotations

import contextlib
import json
import os
import subprocess
import sys

import jax
import jax.numpy as jnp
import numpy as np

from ..precision import precise_jit
from . import _common

BATCHES = (1, 16, 256, 4096, 65536)
QUICK_BATCHES = (1, 16, 256)
NLAMBDA_MAX = 4096  # the SVD-based reference path is ~10x slower; larger batches add no information on CPU
# float32 first: some model builders cache arrays, and arrays made with x64 on break x64-off traces.
DTYPES = ("float32", "float64")
REFERENCE_COUNT, QUICK_REFERENCE_COUNT = 200, 40


@contextlib.contextmanager
def precision(dtype: str):
    """x64 stays on for both precisions: float32 runs on float32 models and inputs.

    (Toggling ``jax_enable_x64`` between traces in one process failed inside JAX
    with an int32/int64 index mismatch; the result dtype is checked instead.)
    """
    old = bool(jax.config.jax_enable_x64)
    jax.config.update("jax_enable_x64", True)
    try:
        yield
    finally:
        jax.config.update("jax_enable_x64", old)


def paper_inputs(dtype, n: int, seed: int = 0):
    """(scene, nominal models, design space, designs (n, 8), postures {agent: (n, nq)}) in ``dtype``."""
    from ..robots import stickbot, stickbot_design_space
    from ..robots.box import box_load
    from ..robots.human import generate_human
    from ..statics import lifting_scene

    robot = stickbot(dtype=dtype)
    human = generate_human(1.82, 72.7, dtype=dtype)
    box = box_load(dtype=dtype)
    space = stickbot_design_space(robot)
    scene = lifting_scene(robot, human, box)
    rng = np.random.default_rng(seed)
    designs = rng.uniform(0.7, 1.5, size=(n, space.size))
    models = {"robot": robot, "human": human, "load": box}
    qs = {}
    for name, m in models.items():
        q = np.zeros((n, m.topology.nq))
        q[:, :3] = rng.normal(size=(n, 3)) * 0.3
        quat = rng.normal(size=(n, 4))
        q[:, 3:7] = quat / np.linalg.norm(quat, axis=1, keepdims=True)
        q[:, 7:] = rng.uniform(-1, 1, size=(n, m.topology.num_dofs))
        qs[name] = jnp.asarray(q, dtype)
    return scene, models, space, jnp.asarray(designs, dtype), qs


def batched_function(scene, space, method: str, **options):
    """jit(vmap) of one coupled evaluation: (designs (B, 8), human, box, postures) -> (tau, f).

    ``method`` "fast" / "nlambda" (options go to the solver), or "assembly": only
    the design, the kinematics, g and Q (returns (g, Q)), to split the fast path's time.
    """
    from ..model import Model
    from ..statics import evaluate
    from ..statics.scene import assemble

    topo = space.model.topology

    def one(pi, human, box, q):
        models = {"robot": Model(topo, space.apply(pi)), "human": human, "load": box}
        if method == "assembly":
            asm = assemble(scene, models, q)
            return asm.g, asm.Q
        r = evaluate(scene, models, q, method=method, **options)
        return r.tau, r.f

    return precise_jit(jax.vmap(one, in_axes=(0, None, None, 0)))


#: Parts of the fast path timed at the largest batch (float32): assembly alone and other refinement steps.
BREAKDOWN = (
    ("assembly", {}),
    ("fast", {"refine": 0}),
    ("fast", {"refine": 3}),  # float64's default steps, at float32 (default there: 1)
    ("fast", {"inverse": False}),  # triangular solves (the CPU's default)
    ("fast", {"inverse": True}),  # explicit inverses from the Cholesky factors (the accelerators' default)
    ("fast", {"inverse": "sweep"}),  # explicit inverses by Gauss-Jordan sweeps, no factorization call
)


def reference_timing(count: int, seed: int = 0) -> dict | None:
    """Per-evaluation seconds of the pinocchio + numpy N_Lambda loop on one thread (subprocess); None without pinocchio."""
    import importlib.util

    if importlib.util.find_spec("pinocchio") is None:
        return None
    env = dict(os.environ, OPENBLAS_NUM_THREADS="1", OMP_NUM_THREADS="1", MKL_NUM_THREADS="1", JAX_PLATFORMS="cpu")
    out = subprocess.run(
        [sys.executable, "-m", "codesign_jax.bench._statics_reference", str(count), str(seed)],
        env=env,
        capture_output=True,
        text=True,
        check=True,
    )
    return json.loads(out.stdout.strip().splitlines()[-1])


def main(args) -> dict:
    from .._blas import set_openblas_threads
    from . import _roofline

    load_before = _common.load_average()
    # every OpenBLAS of this process (numpy's too) on one thread, whatever the environment (codesign_jax._blas)
    blas = set_openblas_threads(1, lapack_only=False)
    rates = _roofline.peak()  # the CPU's measured, an accelerator's datasheet figures
    quick = bool(getattr(args, "quick", False))
    batches = QUICK_BATCHES if quick else BATCHES
    # e.g. CODESIGN_BENCH_DTYPES=float32 CODESIGN_BENCH_SIZES=1,4096,65536: a shorter run on a time budget
    dtypes = tuple(os.environ.get("CODESIGN_BENCH_DTYPES", ",".join(DTYPES)).split(","))
    batches = _common.env_sizes(batches)
    max_batch = getattr(args, "max_batch", None)
    if max_batch:
        batches = tuple(b for b in batches if b <= max_batch) or (max_batch,)
    # on a GPU the SVD-based N_Lambda path runs at a flat ~3 ms per evaluation whatever the batch: cap it
    accelerator = jax.default_backend() != "cpu"
    out_dir = getattr(args, "out", "results/bench")
    rows = []
    accuracy = {}
    n_acc = 64
    tau_fast = {}
    for dtype in dtypes:
        with precision(dtype):
            scene, models, space, designs, qs = paper_inputs(np.dtype(dtype), n_acc, seed=1)
            out = batched_function(scene, space, "fast")(designs, models["human"], models["load"], qs)[0]
            tau_fast[dtype] = np.asarray(out, dtype=np.float64)
            if out.dtype != np.dtype(dtype):
                raise RuntimeError(f"the {dtype} evaluation returned {out.dtype}: a constant promotes the computation")
            for method in ("fast", "nlambda"):
                fn = None
                for b in batches:
                    if method == "nlambda" and b > (256 if quick or accelerator else NLAMBDA_MAX):
                        continue
                    scene, models, space, designs, qs = paper_inputs(np.dtype(dtype), b)
                    fn = fn or batched_function(scene, space, method)
                    t = _common.time_compile_and_run(
                        fn, designs, models["human"], models["load"], qs, repeats=3 if quick else 5, keep_compiled=True
                    )
                    compiled = t.pop("compiled")
                    row = {
                        "method": method,
                        "dtype": dtype,
                        "batch": b,
                        "compile_s": t["compile_s"],
                        "run_s": t["run_s"],
                        "per_eval_s": t["run_s"] / b,
                        "evals_per_s": b / t["run_s"],
                    }
                    _roofline.annotate(row, compiled, b, rates)
                    rows.append(row)
                    # a run cut by a time limit keeps the rows done (the final write replaces this)
                    _common.write_json(out_dir, "statics", {"benchmark": "statics", "partial": True, "rows": rows})
                    print(
                        f"{method:8s} {dtype} batch {b:6d}: compile {t['compile_s']:6.2f} s, {row['per_eval_s'] * 1e6:9.2f} us/eval, {row['evals_per_s']:12.0f} evals/s",
                        flush=True,
                    )
    with precision("float64"):
        scene, models, space, designs, qs = paper_inputs(np.float64, n_acc, seed=1)
        tau_ref = np.asarray(batched_function(scene, space, "nlambda")(designs, models["human"], models["load"], qs)[0])
    for dtype, tau in tau_fast.items():
        rel = np.linalg.norm(tau - tau_ref, axis=1) / np.linalg.norm(tau_ref, axis=1)
        accuracy[dtype] = {
            "fast_vs_nlambda64_rel_median": float(np.median(rel)),
            "fast_vs_nlambda64_rel_max": float(np.max(rel)),
        }
        print(f"{dtype} fast vs float64 N_Lambda: median rel {np.median(rel):.2e}, max {np.max(rel):.2e}")
    breakdown = []
    with precision("float32"):
        b = max(batches)
        scene, models, space, designs, qs = paper_inputs(np.float32, b)
        for part, options in BREAKDOWN:
            fn = batched_function(scene, space, part, **options)
            t = _common.time_compile_and_run(
                fn, designs, models["human"], models["load"], qs, repeats=3 if quick else 5
            )
            name = part + "".join(f"_{k}{v}" for k, v in options.items())
            breakdown.append({"part": name, "dtype": "float32", "batch": b, **t, "evals_per_s": b / t["run_s"]})
            print(f"breakdown {name:16s} float32 batch {b:6d}: {t['run_s'] / b * 1e6:9.3f} us/eval", flush=True)
    ref = reference_timing(QUICK_REFERENCE_COUNT if quick else REFERENCE_COUNT)
    if ref is None:
        print("pinocchio is not installed here: no reference timing (ratios come from the CPU run)")
    else:
        print(f"pinocchio + numpy N_Lambda loop (1 thread): {ref['per_eval_s'] * 1e6:.1f} us/eval")
    for row in rows:
        row["speedup_vs_pinocchio"] = ref["per_eval_s"] / row["per_eval_s"] if ref else None
    best = {}
    for row in rows:
        key = f"{row['method']}_{row['dtype']}"
        if key not in best or row["per_eval_s"] < best[key]["per_eval_s"]:
            best[key] = {
                "batch": row["batch"],
                "per_eval_s": row["per_eval_s"],
                "evals_per_s": row["evals_per_s"],
                "speedup_vs_pinocchio": row["speedup_vs_pinocchio"],
            }
    compile_max = max(r["compile_s"] for r in rows if r["method"] == "fast")
    payload = {
        "benchmark": "statics",
        "scene": "default robot (25 joints, random 8-parameter designs) + 33-joint human + 5 kg box; 2 feet (6D) + 2 hands (3D) per agent",
        "quick": quick,
        "cpu_count": os.cpu_count(),
        "rows": rows,
        "best": best,
        "fast_compile_s_max": compile_max,
        "accuracy": accuracy,
        "breakdown": breakdown,
        "reference": {"name": "pinocchio + numpy N_Lambda loop, one thread", **ref} if ref else None,
        "load_average_1min": {"before": load_before, "after": _common.load_average()},
        "peak": rates,
        "blas_threads": {"threads": 1, "libraries": blas},
    }
    for key, b in best.items():
        ratio = f", {b['speedup_vs_pinocchio']:.1f}x pinocchio" if ref else ""
        print(
            f"best {key}: batch {b['batch']}, {b['per_eval_s'] * 1e6:.2f} us/eval, {b['evals_per_s']:.0f} evals/s{ratio}"
        )
    _common.write_json(out_dir, "statics", payload)
    return payload
