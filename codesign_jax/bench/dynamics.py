"""``codesign bench dynamics``: batched g(q), M(q) and FK + contact Jacobians against pinocchio.

Cases: the default robot (one design, a batch of configurations), the default
robot over random designs (designs x configurations, the design applied inside
the timed function) and a 48-DoF reference human. Every (case, quantity,
dtype, batch) is compiled and timed apart (medians after warm-up); pinocchio's
single-call Python loop on one core is timed in the same run as the reference,
and ``pin.rneaInParallel`` (its batched call; v = a = 0 gives g) separately.
"""

from __future__ import annotations

import math
import os
import statistics
import time
from collections.abc import Callable, Sequence
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np

from ..precision import precise_jit
from . import _common

BATCHES = (1, 16, 256, 4096, 65536)
QUICK_BATCHES = (1, 256)
CASES = ("robot", "designs", "human")
QUANTITIES = ("gravity", "mass_matrix", "fk_jacobians")
DTYPES = ("float32", "float64")
ROBOT_FRAMES = ("l_sole", "r_sole", "l_hand_frame", "r_hand_frame")
HUMAN_FRAMES = ("LeftToe", "RightToe", "LeftHand", "RightHand")
HUMAN_FILE = ("human", "humanSubject04_48dof.urdf")
WORK_BYTES = 2 * 2**30  # skip a point whose working set (rough estimate) would pass 2 GiB
MARK_START, MARK_END = "<!-- dynamics:start -->", "<!-- dynamics:end -->"


precision = _common.precision  # trace, compile and run in one precision; restored after


# ---- models and inputs ------------------------------------------------------------------


def load_case(case: str, dtype, ref: Path):
    """(model, frames, design space or None) of a case in ``dtype``; None when the file is absent."""
    from ..robots import stickbot, stickbot_design_space
    from ..urdf import read_urdf

    if case == "human":
        path = ref.joinpath(*HUMAN_FILE)
        if not path.is_file():
            return None
        return read_urdf(path).astype(dtype), HUMAN_FRAMES, None
    model = stickbot(dtype=dtype)
    return model, ROBOT_FRAMES, stickbot_design_space(model) if case == "designs" else None


def random_configurations(model, n: int, rng: np.random.Generator) -> np.ndarray:
    """(n, nq) configurations: random base pose, joints uniform within limits (|s| <= pi)."""
    topo, p = model.topology, model.params
    lo = np.clip(np.asarray(p.lower, float), -np.pi, np.pi)
    hi = np.clip(np.asarray(p.upper, float), -np.pi, np.pi)
    s = rng.uniform(lo, hi, size=(n, topo.num_dofs))
    if not topo.floating_base:
        return s
    quat = rng.normal(size=(n, 4))
    quat /= np.linalg.norm(quat, axis=1, keepdims=True)
    return np.concatenate([rng.normal(size=(n, 3)), quat, s], axis=1)


def design_split(batch: int) -> tuple[int, int]:
    """(designs, configurations per design) with designs * configurations = batch, near square."""
    n_designs = 2 ** math.ceil(math.log2(batch) / 2) if batch > 1 else 1
    return n_designs, batch // n_designs


def _quantity(name: str, frames: Sequence[str]) -> Callable:
    from .. import dynamics, kinematics

    if name == "gravity":
        return dynamics.gravity_vector
    if name == "mass_matrix":
        return dynamics.mass_matrix
    return lambda m, q: kinematics.frame_jacobians(m, kinematics.forward_kinematics(m, q), frames)


def work_bytes(model, quantity: str, batch: int, itemsize: int) -> int:
    """Rough working-set estimate (bytes) of one batched call, to skip points that cannot fit."""
    L, nv = model.topology.num_links, model.topology.nv
    per_eval = {"mass_matrix": 4 * L * 36 + 2 * nv * nv, "gravity": 40 * L + nv}.get(quantity, 40 * L + 2 * 4 * 6 * nv)
    return batch * per_eval * itemsize


def batched_function(quantity: str, model, frames, space=None):
    """Jitted batched function and a builder of its inputs for a batch size."""
    from ..model import Model

    fn = _quantity(quantity, frames)
    if space is None:
        jitted = precise_jit(jax.vmap(fn, in_axes=(None, 0)))
        return jitted, lambda q: (model, q)

    topo = model.topology

    def per_design(pi, qs):
        m = Model(topo, space.apply(pi))
        return jax.vmap(lambda q: fn(m, q))(qs)

    jitted = precise_jit(jax.vmap(per_design))
    lo, hi = np.asarray(space.lower), np.asarray(space.upper)

    def inputs(q):
        nd, nc = design_split(q.shape[0])
        pi = np.random.default_rng(1).uniform(lo, hi, size=(nd, space.size))
        return jnp.asarray(pi, q.dtype), q.reshape(nd, nc, -1)

    return jitted, inputs


# ---- pinocchio --------------------------------------------------------------------------


def pinocchio_model(model, case: str, ref: Path):
    """The pinocchio model of ``model`` (robot: through our URDF writer; human: the reference file)."""
    import pinocchio as pin

    from ..urdf import write_urdf

    if case == "human":
        return pin.buildModelFromUrdf(str(ref.joinpath(*HUMAN_FILE)), pin.JointModelFreeFlyer())
    return pin.buildModelFromXML(write_urdf(model), pin.JointModelFreeFlyer())


def to_pinocchio(model, pm, q: np.ndarray):
    """Pinocchio configuration of our ``q`` and the map ``P`` with ``nu_pin = P nu`` (mixed -> local base)."""
    import pinocchio as pin

    topo = model.topology
    qp = np.zeros(pm.nq)
    qp[:3], qp[3:7] = q[:3], [q[4], q[5], q[6], q[3]]
    P = np.zeros((pm.nv, pm.nv))
    Rt = pin.Quaternion(q[3], q[4], q[5], q[6]).normalized().matrix().T
    P[:3, :3] = P[3:6, 3:6] = Rt
    for jid in range(2, pm.njoints):
        joint, k = pm.joints[jid], topo.dof_index(pm.names[jid])
        val = q[7 + k]
        if joint.nq == 2:  # continuous joints are (cos, sin) in pinocchio
            qp[joint.idx_q : joint.idx_q + 2] = np.cos(val), np.sin(val)
        else:
            qp[joint.idx_q] = val
        P[joint.idx_v, 6 + k] = 1.0
    return qp, P


def _time_loop(call: Callable, items: Sequence, repeats: int, min_time: float) -> float:
    """Median seconds per call of ``call(item)`` cycling over ``items``."""
    samples = []
    for _ in range(repeats):
        n, t0 = 0, time.perf_counter()
        while True:
            call(items[n % len(items)])
            n += 1
            dt = time.perf_counter() - t0
            if dt >= min_time:
                break
        samples.append(dt / n)
    return statistics.median(samples)


def time_pinocchio(pm, frames, qps: Sequence[np.ndarray], repeats: int, min_time: float) -> dict:
    """Evaluations per second of pinocchio's single-call loop (one thread) and of rneaInParallel."""
    import pinocchio as pin

    data = pm.createData()
    fids = [pm.getFrameId(f) for f in frames]
    lwa = pin.LOCAL_WORLD_ALIGNED

    def jacobians(q):
        pin.forwardKinematics(pm, data, q)
        for f in fids:
            pin.computeFrameJacobian(pm, data, q, f, lwa)

    calls = {
        "gravity": lambda q: pin.computeGeneralizedGravity(pm, data, q),
        "mass_matrix": lambda q: pin.crba(pm, data, q),
        "fk_jacobians": jacobians,
    }
    loop = {k: 1.0 / _time_loop(c, qps, repeats, min_time) for k, c in calls.items()}
    batched = {}
    n = 4096 if min_time > 0 else 4
    Q = np.stack([qps[i % len(qps)] for i in range(n)], axis=1)
    zeros = np.zeros((pm.nv, n))
    pool = pin.ModelPool(pm, max(1, os.cpu_count() or 1))
    tau = np.zeros((pm.nv, n))
    for threads in sorted({1, os.cpu_count() or 1}):
        s = _time_loop(lambda t: pin.rneaInParallel(t, pool, Q, zeros, zeros, tau), [threads], repeats, min_time)
        batched[f"rneaInParallel_gravity_threads{threads}"] = n / s
    return {"loop": loop, "batched": batched, "batched_size": n}


def check_gravity(model, pm, q: np.ndarray, g: np.ndarray) -> float:
    """Max abs difference between our g(q) and pinocchio's (converted to our coordinates)."""
    import pinocchio as pin

    qp, P = to_pinocchio(model, pm, q)
    return float(np.abs(P.T @ pin.computeGeneralizedGravity(pm, pm.createData(), qp) - g).max())


def pinocchio_reference(case: str, frames, qs: np.ndarray, ref: Path, repeats: int, min_time: float) -> dict:
    """Pinocchio's rates on ``qs`` and its float64 agreement with our g(q) at ``qs[0]``."""
    from .. import dynamics

    with precision("float64") as f64:
        model = load_case(case, f64, ref)[0]
        pm = pinocchio_model(model, case, ref)
        out = time_pinocchio(pm, frames, [to_pinocchio(model, pm, q)[0] for q in qs], repeats, min_time)
        g0 = np.asarray(jax.jit(dynamics.gravity_vector)(model, jnp.asarray(qs[0], f64)))
        out["gravity_max_abs_error"] = check_gravity(model, pm, qs[0], g0)
    return out


# ---- the run ----------------------------------------------------------------------------


def run(
    batches: Sequence[int] = BATCHES,
    cases: Sequence[str] = CASES,
    quantities: Sequence[str] = QUANTITIES,
    dtypes: Sequence[str] = DTYPES,
    ref: Path | None = None,
    repeats: int = 3,
    min_time: float = 0.1,
    points: Sequence[tuple[str, str, str]] | None = None,
    log: Callable[[str], None] = print,
) -> dict:
    """Time every (case, quantity, dtype, batch); returns the JSON payload.

    ``points`` restricts the run to these (case, quantity, dtype) triples.
    """
    from . import _roofline

    rates = _roofline.peak()  # the CPU's measured, an accelerator's datasheet figures
    ref = _common.reference_dir() if ref is None else Path(ref)
    rng = np.random.default_rng(0)
    records, reference, skipped_cases = [], {}, {}
    for case in cases:
        for dtype in dtypes:
            if points is not None and not any(p[0] == case and p[2] == dtype for p in points):
                continue
            with precision(dtype) as dt:
                loaded = load_case(case, dt, ref)
                if loaded is None:
                    skipped_cases[case] = f"reference file {'/'.join(HUMAN_FILE)} not found under {ref}"
                    log(f"skipping {case}: {skipped_cases[case]}")
                    break
                model, frames, space = loaded
                q_all = random_configurations(model, max(batches), rng)
                pm_key = "robot" if case == "designs" else case
                if pm_key not in reference:
                    try:
                        reference[pm_key] = pinocchio_reference(case, frames, q_all[:64], ref, repeats, min_time)
                    except ImportError as e:
                        # The accelerator machine may lack pinocchio: the reference then comes
                        # from a CPU run (named in results/bench/README.md), not from this one.
                        reference[pm_key] = {"unavailable": f"pinocchio not importable here ({e})"}
                    log(f"pinocchio {pm_key}: {reference[pm_key]}")
                for quantity in quantities:
                    if points is not None and (case, quantity, dtype) not in points:
                        continue
                    fn, inputs = batched_function(quantity, model, frames, space)
                    for batch in batches:
                        rec = {"case": case, "quantity": quantity, "dtype": dtype, "batch": batch}
                        if work_bytes(model, quantity, batch, dt.itemsize) > WORK_BYTES:
                            records.append({**rec, "skipped": "working set over 2 GiB"})
                            continue
                        args = inputs(jnp.asarray(q_all[:batch], dt))
                        out = jax.eval_shape(fn, *args)
                        if out.dtype != dt:  # a silent promotion would make float32 numbers meaningless
                            raise TypeError(f"{case} {quantity}: output dtype {out.dtype}, expected {dtype}")
                        t = _common.time_compile_and_run(
                            fn, *args, repeats=repeats, min_time=min_time, keep_compiled=True
                        )
                        compiled = t.pop("compiled")
                        pin_rate = reference[pm_key].get("loop", {}).get(quantity)
                        rec.update(compile_s=t["compile_s"], run_s=t["run_s"], evals_per_s=batch / t["run_s"])
                        rec["ratio_to_pinocchio"] = rec["evals_per_s"] / pin_rate if pin_rate else None
                        _roofline.annotate(rec, compiled, batch, rates)
                        records.append(rec)
                        log(
                            f"{case:8s} {quantity:13s} {dtype} B={batch:6d}: {rec['evals_per_s']:12.0f} /s "
                            f"({_vs_pinocchio(rec['ratio_to_pinocchio'])}), compile {t['compile_s']:.2f} s"
                        )
    # the targets are judged by the report (codesign bench report), not here
    return {
        "batches": list(batches),
        "records": records,
        "pinocchio": reference,
        "skipped_cases": skipped_cases,
        "peak": rates,
    }


# ---- report -----------------------------------------------------------------------------


def _rate(x: float | None) -> str:
    if x is None:
        return "-"
    return f"{x / 1e6:.2f} M" if x >= 1e6 else f"{x / 1e3:.1f} k"


def _fraction(rec: dict, rates: dict | None) -> str:
    from ._roofline import judged

    j = judged(rec, rates)
    f = j.get("fraction_of_bound")
    return "-" if f is None else f"{100 * f:.3g} % ({j.get('bound_by')})"


def markdown(payloads: Sequence[dict]) -> str:
    """The README block: one table per device of evaluations per second by batch size."""
    from . import _targets

    lines = [
        MARK_START,
        "## dynamics",
        "",
        "`codesign bench dynamics`: evaluations per second of batched g(q), M(q) and FK + 4 contact "
        "Jacobians (default robot; robot over random designs, designs x configurations; 48-DoF human). "
        "`x pin` is the best batch's rate over pinocchio's single-call Python loop on one core, measured in the same run.",
    ]
    for pl in payloads:
        recs = [r for r in pl["records"] if "evals_per_s" in r]
        batches = sorted({r["batch"] for r in pl["records"]})
        load = pl.get("load_average_1min") or {}
        busy = f", load average {load['before']:.1f} -> {load['after']:.1f}" if load.get("before") is not None else ""
        lines += ["", f"### {pl['device']} (jax {pl['jax']}, {pl['time']}{busy})", ""]
        lines.append(
            "| case | quantity | dtype | "
            + " | ".join(f"B={b}" for b in batches)
            + " | x pin | fraction of bound (best B) | compile s (largest B) |"
        )
        lines.append("|---" * (len(batches) + 6) + "|")
        keys = sorted(
            {(r["case"], r["quantity"], r["dtype"]) for r in recs},
            key=lambda k: (CASES.index(k[0]), QUANTITIES.index(k[1]), k[2]),
        )
        for key in keys:
            rows = {r["batch"]: r for r in recs if (r["case"], r["quantity"], r["dtype"]) == key}
            top = max(rows.values(), key=lambda r: r["evals_per_s"])
            last = rows[max(rows)]
            cells = [_rate(rows[b]["evals_per_s"]) if b in rows else "-" for b in batches]
            lines.append(
                f"| {' | '.join(key)} | {' | '.join(cells)} | {top['ratio_to_pinocchio'] or float('nan'):.2f} "
                f"| {_fraction(top, pl.get('peak'))} | {last['compile_s']:.2f} |"
            )
        for name, ref in pl["pinocchio"].items():
            if "loop" not in ref:
                lines.append(
                    f"\npinocchio {name}: {ref.get('unavailable', 'not measured')}; see the CPU table for the reference."
                )
                continue
            loop = ", ".join(f"{k} {_rate(v)}" for k, v in ref["loop"].items())
            par = ", ".join(f"{k} {_rate(v)}" for k, v in ref["batched"].items())
            lines.append(f"\npinocchio {name}: loop (evals/s) {loop}; batched (B={ref['batched_size']}) {par}.")
        for name, t in _targets.dynamics(pl).items():
            lines.append(
                f"- target {name}: {'PASS' if t['pass'] else 'FAIL'} ({', '.join(f'{k}={v:.3g}' for k, v in t.items() if k != 'pass')})"
            )
        for case, why in pl.get("skipped_cases", {}).items():
            lines.append(f"- {case} skipped: {why}")
    lines.append(MARK_END)
    return "\n".join(lines)


def write_readme_section(readme: Path, block: str) -> None:
    """Replace this benchmark's marked block in ``readme`` (see ``_common.replace_readme_block``)."""
    from ._common import replace_readme_block

    replace_readme_block(readme, block, MARK_START, MARK_END)


def main(args) -> None:
    """Entry point of ``codesign bench dynamics``: the JSON only (``codesign bench report`` renders it)."""
    batches = QUICK_BATCHES if args.quick else BATCHES
    if args.max_batch:
        batches = tuple(b for b in batches if b <= args.max_batch) or (args.max_batch,)
    kw = {"repeats": 3, "min_time": 0.05} if args.quick else {}
    load_before = _common.load_average()
    payload = run(batches=batches, ref=_common.reference_dir(args), **kw)
    payload["load_average_1min"] = {"before": load_before, "after": _common.load_average()}
    _common.write_json(args.out, "dynamics", payload)


def _vs_pinocchio(ratio: float | None) -> str:
    """'x3.20 pinocchio', or why there is no ratio."""
    return f"x{ratio:.2f} pinocchio" if ratio else "pinocchio not measured (not installed, or no such quantity)"
