"""Benchmark and batched gain search of the collaboration: one command for a GPU, ``--quick`` for the CPU.

``codesign bench collab --out DIR`` (a GPU job):

1. plans every design (original, C as built) with every reference subject in one batched posture
   solve and solves each subject's posture grid (timed: first call with compile, second call after);
2. searches each design's gains in lock step (population x generations; every generation one batched
   MJX rollout of designs x population x humans x speeds x payloads), writing ``collab_search.json``
   after every generation; its evaluations are the benchmark row (rollouts per second, planning
   included, after compile);
3. compares the human alone against with each design for every subject, speed and payload with the
   best gains (``collab_comparison.json``, the payload the results pages render, and ``traces.png``);
4. times the same rollouts on the CPU in the same run (a process with ``JAX_PLATFORMS=cpu`` started at
   the beginning, a few rollouts) for the GPU / CPU ratio;

and writes ``collab_<device>.json`` (the benchmark row) after each part, so a run stopped by its time
limit keeps what it finished. ``--budget-s`` (default 330) bounds the parts before the comparison; the
command then waits for the CPU process until ``budget + 120`` s at most.
``--quick``: a CPU-sized variant of the same parts (two small designs, one generated human, population 4).
"""

from __future__ import annotations

import dataclasses
import json
import os
import subprocess
import sys
import threading
import time
from pathlib import Path

import jax
import numpy as np

from ._common import device_name, write_json


@dataclasses.dataclass(frozen=True)
class Preset:
    """What the command runs (see the module docstring)."""

    designs: tuple[str, ...]
    subjects: tuple[int, ...]  # reference subjects; () = one generated human (1.82 m, 72.7 kg)
    search_subjects: tuple[int, ...]  # the subjects the search runs over (a subset of ``subjects``)
    population: int
    generations: int
    search_speeds: tuple[float, ...]
    search_payloads: tuple[float, ...]
    search_cycles: float
    speeds: tuple[float, ...]
    payloads: tuple[float, ...]
    cycles: float
    grid_step: float
    grid_mass_step: float
    cpu_rollouts: int


GPU = Preset(
    designs=("original", "C"), subjects=tuple(range(1, 9)), search_subjects=(4,), population=256, generations=20,
    search_speeds=(0.1, 0.2), search_payloads=(0.0, 2.0), search_cycles=0.5, speeds=(0.1, 0.2),
    payloads=(0.0, 1.0, 2.0), cycles=0.5, grid_step=0.02, grid_mass_step=1.0, cpu_rollouts=8,
)  # fmt: skip
QUICK = Preset(
    designs=("original", "1.1,1,1,1,1,1,1,1"), subjects=(), search_subjects=(), population=4, generations=2,
    search_speeds=(0.3,), search_payloads=(0.0, 2.0), search_cycles=0.25, speeds=(0.3,), payloads=(0.0, 2.0),
    cycles=0.25, grid_step=0.05, grid_mass_step=2.5, cpu_rollouts=2,
)  # fmt: skip


def _study(preset: Preset, search: bool):
    from ..collab import PostureGrid
    from ..collab.pipeline import Study

    grid = PostureGrid(step=preset.grid_step, mass_step=preset.grid_mass_step)
    if search:
        return Study(
            speeds=preset.search_speeds, payloads=preset.search_payloads, cycles=preset.search_cycles, grid=grid
        )
    return Study(speeds=preset.speeds, payloads=preset.payloads, cycles=preset.cycles, grid=grid)


def _models(preset: Preset, reference_dir) -> tuple[dict, dict, str]:
    """(designs, humans, source): the reference files where found, else design C from its published
    multipliers and generated humans of the subjects' heights and masses (``source`` says which)."""
    from ..collab import collab_design
    from ..robots import generate_human, reference_human
    from ..robots.human import REFERENCE_SUBJECTS

    root = None if reference_dir is None else Path(reference_dir)
    source = "reference files" if root is not None else "generated (no reference folder)"
    designs = {}
    for d in preset.designs:
        if d == "C" and root is None:
            designs["C (multipliers)"] = collab_design(",".join(map(str, C_MULTIPLIERS)))
        else:
            designs[d if len(d) < 20 else "design 2"] = collab_design(d, root)
    if not preset.subjects:
        return designs, {"1.82 m, 72.7 kg": generate_human(1.82, 72.7)}, source
    humans = {}
    for n in preset.subjects:
        s = REFERENCE_SUBJECTS[n]
        humans[f"subject {n:02d}"] = (
            reference_human(n, reference_dir=root) if root else generate_human(s.height, s.mass)
        )
    return designs, humans, source


#: Design C's length multipliers relative to the default robot (model_C.urdf, :func:`~codesign_jax.paper.
#: paper_design_multipliers`), for a machine without the reference files.
C_MULTIPLIERS = (0.919705331325531, 1.2449898719787598, 1.6153379678726196, 1.332519769668579,
                 0.5826058983802795, 1.5939193964004517, 1.0011264085769653, 1.2084211111068726)  # fmt: skip


def _timed_plans(prep, study, designs, humans, box) -> dict:
    """Plan and posture-grid seconds of a second call (compiled): what a repeated evaluation pays."""
    from ..collab import human_postures, plan_batch
    from ..model import stack_models

    t0 = time.perf_counter()
    jax.block_until_ready(plan_batch(stack_models(list(designs.values())), stack_models(list(humans.values())), box))
    t1 = time.perf_counter()
    post = prep.scenario.postures
    jax.block_until_ready(
        human_postures(
            stack_models(list(humans.values())), box, np.asarray(post.heights[0]), np.asarray(post.masses[0])
        )
    )
    return {"plan_s": t1 - t0, "postures_s": time.perf_counter() - t1}


def cpu_reference(out_dir: str, preset_name: str, reference_dir) -> dict:
    """The same collaboration on this process's device (the CPU), a few rollouts: timings for the ratio."""
    from ..collab import Gains, prepare, simulate
    from ..robots import box_load

    preset = GPU if preset_name == "gpu" else QUICK
    study = _study(preset, search=True)
    designs, humans, _ = _models(dataclasses.replace(preset, designs=preset.designs[:1]), reference_dir)
    humans = dict(list(humans.items())[:1])
    box = box_load()
    t0 = time.perf_counter()
    prep = prepare(list(designs.values()), box, list(humans.values()), study.heights, study.sim, grid=study.grid,
                   motion_top=study.top, max_payload=max(study.payloads))  # fmt: skip
    first = time.perf_counter() - t0
    again = _timed_plans(prep, study, designs, humans, box)
    B = preset.cpu_rollouts
    mo = study.motions()
    idx = np.arange(B) % int(np.shape(mo.top)[0])
    mo = type(mo)(*(np.asarray(x)[idx] for x in mo))
    timing = {}
    simulate(prep, Gains.default(), mo, duration=study.duration(), log=_clock(timing), alone=False)
    row = {"device": device_name(), "rollouts": B, "simulated_s": study.duration(), "prepare_first_s": first,
           **again, **timing, "pairs": 1, "humans": 1}  # fmt: skip
    row["rollouts_per_s"] = B / row["run_s"]
    Path(out_dir, "collab_cpu_reference.json").write_text(json.dumps(row, indent=1))
    return row


def _clock(into: dict):
    """A ``simulate`` log that records the compile and run seconds."""
    t = [time.perf_counter()]

    def log(message: str) -> None:
        now = time.perf_counter()
        if message.startswith("compiled"):
            into["compile_s"] = now - t[0]
        elif message.startswith("simulated"):
            into["run_s"] = now - t[0]
        t[0] = now

    return log


def main(args) -> None:
    """Run the parts in float64 (the planner, the statics and the simulation of every collaboration page)."""
    from ._common import precision

    with precision("float64"):
        _main(args)


def _main(args) -> None:
    from ..collab.pipeline import search_payload, study_payload
    from ..collab.report import plot_traces
    from ..optim.genetic import GeneticSettings
    from ..reference import find_reference_dir
    from ..robots import box_load

    t_start = time.perf_counter()
    preset = QUICK if args.quick else GPU
    budget = 330.0 if args.budget_s is None else float(args.budget_s)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    # the reference folder (flag, environment, default places); None: generated models (see _models)
    ref = None if args.quick else find_reference_dir(getattr(args, "reference_dir", None))
    on_gpu = jax.devices()[0].platform != "cpu"
    cpu = None
    if on_gpu:  # the CPU reference in the same run, beside the GPU work
        env = dict(os.environ, JAX_PLATFORMS="cpu", JAX_ENABLE_X64="1")
        code = f"from codesign_jax.bench.collab import cpu_reference; cpu_reference({str(out)!r}, 'gpu', {None if ref is None else str(ref)!r})"
        cpu = subprocess.Popen([sys.executable, "-c", code], env=env, stdout=open(out / "collab_cpu_reference.log", "w"), stderr=subprocess.STDOUT)  # fmt: skip
    row: dict = {"benchmark": "collaboration: plan + posture grid + batched MJX rollouts (designs x gains x humans x motions)",
                 "preset": dataclasses.asdict(preset), "budget_s": budget}  # fmt: skip

    def save() -> None:
        write_json(out, "collab", row)

    designs, humans, row["models"] = _models(preset, ref)
    names = list(humans)
    search_humans = [names.index(f"subject {n:02d}") for n in preset.search_subjects] or [0]
    box = box_load()
    search_study = _study(preset, search=True)
    settings = GeneticSettings(population=preset.population, generations=preset.generations)
    log = _printer(t_start)

    identity = {"designs": list(designs), "humans": [names[i] for i in search_humans],
                "speeds": list(preset.search_speeds), "payloads": list(preset.search_payloads)}  # fmt: skip
    resume = _saved_search(out / "collab_search.json", preset, identity, log)

    def on_generation(gen, res):
        rec = search_payload(res, settings, preset.search_cycles, device_name()) | identity
        rec |= {"preset": dataclasses.asdict(preset), "state": res.state.to_json()}
        if resume is not None:
            rec["resumed_after_generation"] = resume.generation
        tmp = out / "collab_search.json.tmp"  # replaced whole: a process killed mid-write keeps the last one
        tmp.write_text(json.dumps(rec, indent=1))
        tmp.replace(out / "collab_search.json")
        gs = res.generation_s
        rollouts = len(designs) * preset.population * len(search_humans) * len(preset.search_speeds) * len(preset.search_payloads)  # fmt: skip
        row["search"] = {"rollouts_per_generation": rollouts, "first_generation_s": gs[0], "generations_run": gen,
                         "generation_s": gs[1:], "simulated_s": search_study.duration(), "best_fitness": rec["best_fitness"]}  # fmt: skip
        if resume is not None:  # generations after this one ran in this process, the ones before in an earlier one
            row["search"]["resumed_after_generation"] = resume.generation
        if len(gs) > 1:
            g = float(np.median(gs[1:]))
            row["search"]["rollouts_per_s"] = rollouts / g
            plan = row.get("after_compile", {})
            total = g + plan.get("plan_s", 0.0) + plan.get("postures_s", 0.0)
            row["evaluation_after_compile_s"] = total
            row["rollouts_per_s_planning_included"] = rollouts / total
        log(f"generation {gen}: best {', '.join(f'{v:.2f}' for v in rec['best_fitness'])} ({gs[-1]:.1f} s)")
        save()

    # parts 1-3 share one prepare: the search reads its subjects from the planned ones
    from ..collab import prepare, sim
    from ..collab.run import alone_l5s1_of

    t0 = time.perf_counter()
    prep = prepare(list(designs.values()), box, list(humans.values()), search_study.heights, search_study.sim,
                   grid=search_study.grid, motion_top=search_study.top, max_payload=max(preset.payloads), log=log)  # fmt: skip
    row["prepare_first_s"] = time.perf_counter() - t0
    row["prepare_timings"] = prep.timings
    row["after_compile"] = _timed_plans(prep, search_study, designs, humans, box)
    row["pairs"], row["humans"] = len(designs) * len(humans), len(humans)
    save()
    from ..collab.optimize import optimize_gains

    # the comparison's human-alone statics compile beside the search's first generation
    study = _study(preset, search=False)
    cmp_motions = study.motions()
    M = int(np.shape(cmp_motions.top)[0])
    hidx = np.tile(np.repeat(np.arange(len(humans)), M), len(designs))
    cmp_mo = type(cmp_motions)(*(np.asarray(x)[np.tile(np.arange(M), len(designs) * len(humans))] for x in cmp_motions))
    n = sim.n_ticks_for(prep.cfg, study.duration())
    t_l5s1 = (np.arange(n) * prep.cfg.dt)[:: prep.cfg.l5s1_every]
    warm = threading.Thread(target=lambda: jax.block_until_ready(alone_l5s1_of(prep, cmp_mo, t_l5s1, hidx)))
    warm.start()
    spent = time.perf_counter() - t_start
    res = optimize_gains(
        prep, search_study.motions(), duration=search_study.duration(), settings=settings, callback=on_generation,
        budget_s=max(budget - spent - (30 if args.quick else 90), 0.0), human_indices=search_humans, resume=resume,
    )  # fmt: skip
    from ..collab import Gains
    from ..collab.compare import compare

    gains = Gains(*(res.best[:, i] for i in range(res.best.shape[1])))
    warm.join()
    t0 = time.perf_counter()
    # in the search's batch size and duration: the compiled simulation serves again (same cycles)
    same = study.duration() == search_study.duration()
    comparison = compare(prep, cmp_motions, gains, duration=study.duration(), design_labels=list(designs),
                         human_labels=names, pad_to=row["search"]["rollouts_per_generation"] if same else None)  # fmt: skip
    row["comparison_s"] = time.perf_counter() - t0
    found = search_payload(res, settings, preset.search_cycles, device_name())
    found |= {"humans": [names[i] for i in search_humans], "speeds": list(preset.search_speeds),
              "payloads": list(preset.search_payloads)}  # fmt: skip
    payload = study_payload(study, designs, humans, prep, comparison, found, device_name())
    payload["timings"] = {**prep.timings, "search_s": res.seconds, "simulate_s": row["comparison_s"]}
    payload["command"] = "codesign bench collab" + (" --quick" if args.quick else "")
    payload["figure"] = "traces.png"
    payload["models"] = row["models"]
    (out / "collab_comparison.json").write_text(json.dumps(payload, indent=1))
    try:
        plot_traces(payload, out / "traces.png")
    except ImportError:  # no matplotlib on this machine: the traces are in the JSON
        pass
    save()
    if cpu is None:  # on the CPU the run itself is the reference: time a few rollouts alike
        row["cpu"] = cpu_reference(str(out), "quick" if args.quick else "gpu", ref)
    else:
        try:
            cpu.wait(timeout=max(budget + 120 - (time.perf_counter() - t_start), 5))
            row["cpu"] = json.loads((out / "collab_cpu_reference.json").read_text())
        except (subprocess.TimeoutExpired, FileNotFoundError, json.JSONDecodeError):
            cpu.kill()
            row["cpu"] = None
    c = row.get("cpu")
    if c and row.get("search", {}).get("rollouts_per_s"):
        row["ratio_rollouts_per_s_vs_cpu"] = row["search"]["rollouts_per_s"] / c["rollouts_per_s"]
    if c:  # planning: seconds per (design, human) pair and per human's posture grid, after compile
        a = row["after_compile"]
        row["ratio_plan_per_pair_vs_cpu"] = (c["plan_s"] / c["pairs"]) / (a["plan_s"] / row["pairs"])
        row["ratio_postures_per_human_vs_cpu"] = (c["postures_s"] / c["humans"]) / (a["postures_s"] / row["humans"])
    row["total_s"] = time.perf_counter() - t_start
    save()


def _saved_search(path: Path, preset: Preset, identity: dict, log):
    """The search state an earlier run of the same preset left in ``path`` (to continue it), else None."""
    from ..collab.optimize import SearchState

    try:
        saved = json.loads(path.read_text())
    except FileNotFoundError:
        return None
    except (OSError, json.JSONDecodeError) as e:
        log(f"{path} is unreadable ({type(e).__name__}): the search starts afresh")
        return None
    same = saved.get("preset") == json.loads(json.dumps(dataclasses.asdict(preset)))
    if "state" not in saved or not same or any(saved.get(k) != v for k, v in identity.items()):
        log(f"{path} holds another search (preset, designs or humans differ): the search starts afresh")
        return None
    state = SearchState.from_json(saved["state"])
    log(f"continuing the search saved in {path} after generation {state.generation}")
    return state


def _printer(t0: float):
    def log(message: str) -> None:
        print(f"bench collab {time.perf_counter() - t0:7.1f} s  {message}", file=sys.stderr, flush=True)

    return log
