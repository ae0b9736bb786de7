"""``codesign bench optim``: the posture and hardware optimizers against CasADi + IPOPT.

Four parts, compile and run timed separately (compile = tracing, lowering and
XLA compilation, summed from JAX's own compile events during the call):

(a) the ergonomics profile (8 humans x 29 hand heights 0.4-1.8 m) with its default pipeline
    (restarts, continuation across heights, polish), and again from restarts alone;
(b) the paper's hardware problem (:func:`~codesign_jax.problem.joint.optimize_hardware`,
    subject 04, load heights 0.8/1.0/1.2/1.5 m, the 5 kg box);
(c) a genetic search, population P x G generations, fitness = the mean over
    8 humans of the 4-height lifting cost with warm-started posture solves;
    scaled down where the full size does not fit the time budget, and
    extrapolated (labelled as such);
(d) the reference: the human-only posture problem of (a) for subject 04 at a
    few heights solved by CasADi + IPOPT (the paper's settings: L-BFGS Hessian,
    MUMPS; and the exact Hessian) on this CPU, side by side with the JAX
    solutions of the same problems: time per problem, final cost (both
    evaluated with the JAX statics), constraint violation.

Humans are the reference subjects when the reference directory is there,
otherwise generated humans of the same (height, mass) pairs.
"""

from __future__ import annotations

import contextlib
import importlib.util
import json
import os
import time
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np

from ..compile_cache import cache_entries
from ..errors import CodesignError
from ..paper import HEIGHTS as HARDWARE_HEIGHTS
from ..paper import SUBJECT  # the paper's human (182 cm, 72.7 kg)
from . import _common
from ._optim_reference import bench_reference, compare, jax_on_reference
from ._optim_report import MARK_END, MARK_START, PART_LABELS, write_readme_section  # noqa: F401

REFERENCE_HEIGHTS, QUICK_REFERENCE_HEIGHTS = (0.6, 0.8, 1.0, 1.2, 1.4), (0.8, 1.2)
# (a) runs the profile's default pipeline (codesign_jax.tasks.ergonomics); beside it, for
# quality against time, restarts alone: 4 restarts and up to 4 polish passes, no continuation.
RESTARTS_ONLY = {"restarts": 4, "continuation_passes": 0, "polish_passes": 4}
GA_TARGET = {"population": 1024, "generations": 100}
GA_BUDGET_S = {"cpu": 60.0, "gpu": 150.0}  # generations are cut (and extrapolated) beyond this
COMPILE_EVENTS = (
    "/jax/core/compile/jaxpr_trace_duration",
    "/jax/core/compile/jaxpr_to_mlir_module_duration",
    "/jax/core/compile/backend_compile_duration",
)


class _CompileClock:
    """Sums JAX's compile-event durations while active (one listener for the process)."""

    def __init__(self) -> None:
        self.total = 0.0
        self.active = False
        jax.monitoring.register_event_duration_secs_listener(self._listen)

    def _listen(self, event: str, duration: float, **_kw) -> None:
        if self.active and event in COMPILE_EVENTS:
            self.total += duration

    @contextlib.contextmanager
    def measure(self, out: dict):
        """Fill ``out`` with total_s, compile_s, run_s (= total - compile) and the process CPU time of the block.

        On a shared machine the CPU time (all threads) tells how much of the wall time was this process's.
        """
        self.total, self.active = 0.0, True
        t0, c0 = time.perf_counter(), time.process_time()
        try:
            yield out
        finally:
            self.active = False
            out["process_cpu_s"] = time.process_time() - c0
            out["total_s"] = time.perf_counter() - t0
            out["compile_s"] = self.total
            out["run_s"] = out["total_s"] - self.total


_CLOCK: _CompileClock | None = None


def _clock() -> _CompileClock:
    global _CLOCK
    if _CLOCK is None:
        _CLOCK = _CompileClock()
    return _CLOCK


def humans_table(ref: Path, subjects=None) -> dict:
    """The configuration's ``[humans]`` of :func:`humans_for`'s humans (``subjects``, default all eight):
    the reference subjects where every reference file is found, else generated humans of their size."""
    from ..robots.human import REFERENCE_SUBJECTS

    subjects = list(REFERENCE_SUBJECTS if subjects is None else subjects)
    human_dir = ref / "human" if (ref / "human").is_dir() else ref
    found = all((human_dir / f"humanSubject{i:02d}_48dof.urdf").is_file() for i in REFERENCE_SUBJECTS)
    return {"subjects" if found else "generated": subjects}


def humans_for(ref: Path):
    """(stacked humans, names, source, subject-04 model): reference subjects or generated equivalents."""
    from ..model import index_model
    from ..robots.human import REFERENCE_SUBJECTS, human_population, reference_population

    names = tuple(f"subject_{i:02d}" for i in REFERENCE_SUBJECTS)
    human_dir = ref / "human" if (ref / "human").is_dir() else ref
    if all((human_dir / f"humanSubject{i:02d}_48dof.urdf").is_file() for i in REFERENCE_SUBJECTS):
        humans, source = reference_population(ref, dtype=np.float64), "reference URDF subjects"
    else:
        humans, source = human_population(dtype=np.float64), "generated humans of the reference (height, mass) pairs"
    return humans, names, source, index_model(humans, list(REFERENCE_SUBJECTS).index(SUBJECT))


# ---- (a) ergonomics profile --------------------------------------------------------------


def bench_profile(humans, names, heights, **pipeline) -> tuple[dict, object]:
    """(a): the profile of ``humans`` x ``heights`` timed; ``pipeline``: restarts,
    continuation_passes, polish_passes (default: those of ``ergonomics_profile``)."""
    from ..tasks import ergonomics as E

    pipeline = {
        "restarts": E.PROFILE_RESTARTS,
        "continuation_passes": E.CONTINUATION_PASSES,
        "polish_passes": E.POLISH_PASSES,
        **pipeline,
    }
    rec: dict = {}
    with _clock().measure(rec):
        prof = E.ergonomics_profile(
            humans,
            heights,
            names=names,
            restarts=pipeline["restarts"],
            continuation_passes=pipeline["continuation_passes"],
            continuation_offsets=E.CONTINUATION_OFFSETS,
            polish_settings=E.POLISH_SETTINGS,  # recorded below
            polish_passes=pipeline["polish_passes"],
        )
    n = prof.converged.size
    rec.update(
        humans=len(names),
        heights=len(prof.heights),
        restarts=pipeline["restarts"],
        continuation_passes=pipeline["continuation_passes"],
        continuation_offsets=list(E.CONTINUATION_OFFSETS) if pipeline["continuation_passes"] else [],
        polish={
            "outer": E.POLISH_SETTINGS.outer_iterations,
            "inner": E.POLISH_SETTINGS.inner_iterations,
            "broyden": E.POLISH_SETTINGS.broyden,
            "passes_max": pipeline["polish_passes"],
            "passes": prof.polish_passes,
        },
        problems=int(n),
        converged=int(prof.converged.sum()),
        max_violation=float(np.max(prof.violation)),
        per_problem_run_s=rec["run_s"] / n,
    )
    return rec, prof


# ---- (b) hardware problem ----------------------------------------------------------------


def bench_hardware(ref: Path, heights) -> dict:
    """(b): the joint design + postures solve of the paper's problem (subject 04, or a generated human of
    its size where the reference files are missing) from the original design, timed."""
    from ..paper import paper_config, paper_problem
    from ..problem import aggregate
    from ..problem.joint import optimize_hardware

    problem = paper_problem(paper_config(heights, humans=humans_table(ref, [SUBJECT])), ref)
    space = problem.space
    rec: dict = {}
    with _clock().measure(rec):
        res = optimize_hardware(problem)
    s = res.scores
    conv = np.asarray(s.converged)[0, :, 0, 0]
    l5 = np.asarray(s.l5s1)[0, :, 0, 0]
    cost = float(np.asarray(aggregate(s, problem.aggregation)["cost"])[0])
    rec.update(
        heights=list(heights),
        design=dict(zip(space.names, np.round(res.design, 4).tolist())),
        cost=cost,
        converged=conv.tolist(),
        l5s1=[float(v) if c else None for v, c in zip(l5, conv)],
        robot_height_m=float(s.robot_height[0]),
        robot_mass_kg=float(s.robot_mass[0]),
        joint_converged=res.joint_converged,
        joint_violation=res.joint_violation,
    )
    return rec


# ---- (c) genetic search ------------------------------------------------------------------


def bench_genetic(
    humans: dict,
    population: int,
    generations: int,
    budget_s: float | None = None,
    chunk: int = 256,
    warm_passes: int = 2,
    *,
    deadline: float | None = None,
    save=None,
    reference_dir=None,
) -> dict:
    """(c): the genetic search timed; generations cut to fit ``budget_s`` (generations only) or
    ``deadline`` (a ``time.perf_counter()`` instant for the whole call, compile included).

    ``humans``: the configuration's ``[humans]`` table (:func:`humans_table`), read from ``reference_dir``.
    ``save(record)``, when given, receives the record after the compile and warm-up and after
    every generation, so that a run killed at a time limit keeps what it measured."""
    from ..optim.genetic import GeneticSettings, genetic_search
    from ..paper import paper_config, paper_problem
    from ..problem import nominal_postures
    from ..problem.core import scoring_program
    from ..search import fitness_program
    from .sweep import LIFTING_SOLVER  # warm-started as in the lifting sweeps

    solver = {
        "outer_iterations": LIFTING_SOLVER["outer"],
        "inner_iterations": LIFTING_SOLVER["inner"],
        "broyden": LIFTING_SOLVER["broyden"],
    }
    # The search's own scoring path (codesign_jax.problem.score): the population's designs x heights x
    # humans x the 5 kg load, one flat batch of posture problems per chunk of `chunk` designs.
    problem = paper_problem(paper_config(HARDWARE_HEIGHTS, restarts=1, humans=humans, solver=solver), reference_dir)
    space, settings = problem.space, problem.settings
    n_h = problem.shape[1]
    size = min(chunk, population)
    run = scoring_program(problem, 1, True)
    fitness_of = fitness_program(problem)
    lo, hi = np.full(space.size, 0.6), np.full(space.size, 1.8)
    starts = jnp.asarray(nominal_postures(problem, space.default))  # (H, N, L, n_z)
    salts = jnp.zeros(size, jnp.int32)

    def evaluate(pop, st):
        """(fitness (P,), scores of the first chunk) of designs (P, n) from warm starts st."""
        pop = jnp.asarray(pop, jnp.float64)
        P = pop.shape[0]
        fits, first = [], None
        for i in range(0, P, size):
            rows = jnp.minimum(jnp.arange(i, i + size), P - 1)  # the last chunk repeats its last row
            sc = compiled(pop[rows], salts, jnp.broadcast_to(st, (size, *st.shape)))
            fits.append(fitness_of(sc)[: min(size, P - i)])
            first = sc if first is None else first
        return jnp.concatenate(fits), first

    copies = jnp.broadcast_to(jnp.asarray(space.default, jnp.float64), (population, space.size))
    comp: dict = {}
    with _clock().measure(comp):
        compiled = run.lower(copies[:size], salts, jnp.broadcast_to(starts, (size, *starts.shape))).compile()
    # Warm starts: passes of the posture solves at the original design, from the nominal postures.
    t0 = time.perf_counter()
    for _ in range(warm_passes):
        fit0, sc0 = evaluate(copies, starts)
        starts = jax.block_until_ready(sc0.z[0])
    per_gen = (time.perf_counter() - t0) / warm_passes
    left = budget_s - per_gen if deadline is None else deadline - time.perf_counter()
    run_gens = int(max(1, min(generations, left // per_gen - (1 if deadline is not None else 0))))
    problems = population * n_h * len(HARDWARE_HEIGHTS)
    rec = {
        "population": population,
        "generations_requested": generations,
        "humans": n_h,
        "heights": len(HARDWARE_HEIGHTS),
        "chunk": min(chunk, population),
        "posture_settings": {
            "outer": settings.outer_iterations,
            "inner": settings.inner_iterations,
            "broyden": settings.broyden,
            "restarts": 1,
        },
        "warm_start_s": warm_passes * per_gen,
        "warm_start_passes": warm_passes,
        "original_design_fitness": float(fit0[0]),
        "compile_s": comp["total_s"],
        "posture_problems_per_generation": problems,
        "generations_run": 0,
    }
    if save is not None:
        save(dict(rec))
    t_search = time.perf_counter()

    def progress(gen, *_):
        if save is not None:
            done = gen + 1
            dt = time.perf_counter() - t_search
            save({**rec, "generations_run": done, "run_s": dt, "per_generation_s": dt / (done + 1), "partial": True})

    res = genetic_search(
        lambda p: evaluate(p, starts)[0],
        lo,
        hi,
        GeneticSettings(
            population=population,
            generations=run_gens,
            tournament=min(3, population),
            elite=min(2, population - 1),
            seed=0,
        ),
        initial=np.asarray(space.default)[None],
        callback=progress,
    )
    per_gen_measured = res.seconds / (run_gens + 1)
    return {
        **rec,
        "generations_run": run_gens,
        "run_s": res.seconds,
        "per_generation_s": per_gen_measured,
        "per_posture_problem_s": per_gen_measured / problems,
        "best_fitness_first": float(res.history[0]),
        "best_fitness_last": float(res.history[-1]),
        "best_design": np.round(res.best, 4).tolist(),
        "evaluations": res.evaluations,
    }


def extrapolate_ga(rec: dict, population: int, generations: int) -> dict:
    """Projected run time of a P x G search from the measured per-problem time (linear in P x G)."""
    problems = population * rec["humans"] * rec["heights"]
    return {
        "population": population,
        "generations": generations,
        "run_s": rec["per_posture_problem_s"] * problems * (generations + 1),
        "basis": f"measured P={rec['population']} x {rec['generations_run'] + 1} evaluations, linear in P x G",
    }


# ---- entry point -------------------------------------------------------------------------

#: The parts :func:`main` can run (``CODESIGN_BENCH_PARTS``); the reference (d) runs with the profile.
PARTS = tuple(PART_LABELS)


def parts() -> set[str]:
    """The parts named in ``$CODESIGN_BENCH_PARTS`` (comma-separated, e.g. "hardware"), else all.

    A shorter run on a time limit, or a second run of one part (e.g. (b) again with a filled
    compile cache)."""
    text = os.environ.get("CODESIGN_BENCH_PARTS", "").strip()
    if not text:
        return set(PARTS)
    named = {p.strip() for p in text.split(",") if p.strip()}
    unknown = sorted(named - set(PARTS))
    if unknown or not named:
        raise CodesignError(
            f"CODESIGN_BENCH_PARTS: unknown part(s) {unknown or [text]}; choose from {', '.join(PARTS)}"
        )
    return named


def main(args) -> dict:
    """Entry point of ``codesign bench optim``: (a), (d), (b), (c), the JSON rewritten after each part."""
    run_parts = parts()  # before any work: a bad name fails at once
    with _common.precision("float64"):  # the posture solver's tolerances are float64 ones; restored after
        return _main(args, run_parts)


def _main(args, run_parts: set[str]) -> dict:
    from ..tasks.ergonomics import DEFAULT_HEIGHTS

    quick = bool(getattr(args, "quick", False))
    kind = "cpu" if jax.devices()[0].platform == "cpu" else "gpu"
    load_before = _common.load_average()
    t_start = time.perf_counter()
    humans, names, source, subject = humans_for(_common.reference_dir(args))
    ref_heights = QUICK_REFERENCE_HEIGHTS if quick else REFERENCE_HEIGHTS
    heights = ref_heights if quick else DEFAULT_HEIGHTS
    payload: dict = {
        "quick": quick,
        "parts": sorted(run_parts),
        # Files in the persistent compile cache at the start (``codesign --compile-cache DIR
        # bench optim``; None: off). Programs found there are loaded instead of compiled, so
        # with a filled cache compile_s measures a repeated run, not a cold one.
        "compile_cache_entries": cache_entries(),
        "humans_source": source,
        "profile": None,
        "reference": None,
        "comparison": {},
        "profile_restarts_only": None,
        "comparison_restarts_only": {},
        "hardware": None,
        "genetic": None,
    }

    def save() -> dict:
        # the JSON only: targets and the README come from codesign bench report
        payload["wall_s"] = time.perf_counter() - t_start
        payload["load_average_1min"] = {"before": load_before, "after": _common.load_average()}
        path = _common.write_json(args.out, "optim", payload)
        return json.loads(path.read_text())

    out = None  # the payload as last saved
    if "profile" in run_parts:
        print(f"humans: {source}; (a) ergonomics profile {len(names)} x {len(heights)}", flush=True)
        profile_and_reference(payload, humans, names, heights, ref_heights, subject, quick)
        out = save()
    else:
        print("(a), (d) skipped: CODESIGN_BENCH_PARTS has no 'profile'", flush=True)
    if quick:
        # Each of (b) and (c) compiles the coupled robot + human posture solver: minutes on a 2-core CPU.
        print("(b), (c) skipped with --quick", flush=True)
        return out or save()

    if "hardware" in run_parts:
        print("(b) hardware problem", flush=True)
        payload["hardware"] = hw = bench_hardware(_common.reference_dir(args), HARDWARE_HEIGHTS)
        print(f"  {hw['total_s']:.1f} s (compile {hw['compile_s']:.1f} s)", flush=True)
        out = save()

    if "genetic" in run_parts:
        ga_p, ga_g = (GA_TARGET["population"], GA_TARGET["generations"]) if kind == "gpu" else (2, 1)
        if getattr(args, "max_batch", None):
            ga_p = min(ga_p, int(args.max_batch))
        print(f"(c) genetic search P={ga_p} x G={ga_g} x {len(names)} humans x 4 heights", flush=True)
        # CODESIGN_BENCH_GA_BUDGET_S: a shorter run on a time limit
        budget = float(os.environ.get("CODESIGN_BENCH_GA_BUDGET_S", GA_BUDGET_S[kind]))
        ref = _common.reference_dir(args)
        warm = 2 if kind == "gpu" else 1
        genetic = bench_genetic(humans_table(ref), ga_p, ga_g, budget, chunk=256, warm_passes=warm, reference_dir=ref)
        done = (genetic["population"], genetic["generations_run"]) == tuple(GA_TARGET.values())
        # the CPU's figure is extrapolated (labelled); an accelerator's never is: unmeasured stays so
        genetic["extrapolated_to_target"] = None if done or kind != "cpu" else extrapolate_ga(genetic, **GA_TARGET)
        payload["genetic"] = genetic
        print(
            f"  {genetic['per_generation_s']:.2f} s per generation (compile {genetic['compile_s']:.1f} s)", flush=True
        )
        out = save()
    print(f"wrote {args.out} ({payload['wall_s']:.0f} s); codesign bench report renders the README")
    return out or save()


def profile_and_reference(payload: dict, humans, names, heights, ref_heights, subject, quick: bool) -> None:
    """Parts (a) and (d) into ``payload``: the profile (and, unless ``quick``, the restarts-only
    variant), then the CasADi + IPOPT reference beside the JAX solutions where CasADi is installed."""
    from ..robots.human import REFERENCE_SUBJECTS

    profile, prof = bench_profile(humans, names, heights)
    payload["profile"] = profile
    print(
        f"  {profile['total_s']:.1f} s (compile {profile['compile_s']:.1f} s), {profile['converged']} converged",
        flush=True,
    )
    # Quality against time: the same profile from restarts alone (no continuation across heights).
    prof_r = None
    # CODESIGN_BENCH_RESTARTS_ONLY=0 drops this variant (a shorter run on a time limit)
    if not quick and os.environ.get("CODESIGN_BENCH_RESTARTS_ONLY", "1") != "0":
        print(f"(a) again from restarts alone {RESTARTS_ONLY}", flush=True)
        payload["profile_restarts_only"], prof_r = bench_profile(humans, names, heights, **RESTARTS_ONLY)
        print(f"  {payload['profile_restarts_only']['total_s']:.1f} s", flush=True)

    if importlib.util.find_spec("casadi") is None:
        # The reference is a CPU solver; an accelerator machine without CasADi times the JAX side only.
        print("(d) CasADi not installed: the IPOPT reference is skipped", flush=True)
        return
    print(f"(d) CasADi + IPOPT reference, subject {SUBJECT:02d}, heights {list(ref_heights)}", flush=True)
    variants = {"paper": ("quaternion", "limited-memory"), "exact_hessian": ("quaternion", "exact")}
    reference = bench_reference(subject, ref_heights, 20.0 if quick else 60.0, variants)
    index = list(REFERENCE_SUBJECTS).index(SUBJECT)
    jax_rows = jax_on_reference(prof, ref_heights, index, profile["per_problem_run_s"])
    payload["reference"] = {"subject": SUBJECT, "heights": list(ref_heights), "ipopt": reference, "jax": jax_rows}
    payload["comparison"] = compare(jax_rows, reference)
    if prof_r is not None:
        rows_r = jax_on_reference(prof_r, ref_heights, index, payload["profile_restarts_only"]["per_problem_run_s"])
        payload["reference"]["jax_restarts_only"] = rows_r
        payload["comparison_restarts_only"] = compare(rows_r, reference)


def targets(
    profile: dict,
    hardware: dict,
    genetic: dict,
    comparison: dict,
    kind: str,
    *,
    cold: bool = True,
) -> dict:
    """The issue's targets, PASS/FAIL with the measured value (``_targets.optim`` on these records).

    ``cold=False`` (programs loaded from a filled compile cache): the wall-time targets are
    cold-start ones, so they are reported but not judged (``pass`` None). An accelerator's
    genetic-search target is judged only when run in full, never from an extrapolation."""
    from . import _targets

    payload = {
        "platform": "cpu" if kind == "cpu" else "gpu",
        "profile": profile,
        "hardware": hardware,
        "genetic": genetic,
        "comparison": comparison,
        "compile_cache_entries": 0 if cold else 1,
    }
    return _targets.optim(payload)
