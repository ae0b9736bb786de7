"""One collaboration study end to end: plan every design with every human, optionally search the gains,
compare the human alone against with each design; returns the JSON-ready payload the pages render."""

from __future__ import annotations

import dataclasses
import time

import jax
import numpy as np

from ..model import Model
from ..optim.genetic import GeneticSettings
from .compare import PAPER, compare, paper_human_label
from .controller import GAIN_NAMES, Gains
from .motion import motion_duration, motions
from .plan import HeightRange
from .postures import PostureGrid, interpolation_violation
from .run import prepare
from .sim import SimConfig


@dataclasses.dataclass(frozen=True)
class Study:
    """What a study compares (host-side settings).

    Attributes:
        heights: the robot's range; top: the motion's top load height (m); speeds (m/s), payloads (kg);
        cycles: up/down cycles of the compared motions; box_mass: the empty box (kg);
        effort: the human's effort model; threshold: L5-S1 high-stress threshold (N m);
        plan_with_human: plan the range ends with the coupled cost.
    """

    heights: HeightRange = HeightRange()
    top: float = 1.15
    speeds: tuple[float, ...] = (0.1, 0.2)
    payloads: tuple[float, ...] = (0.0, 1.0, 2.0)
    cycles: float = 0.5
    box_mass: float = 5.0
    effort: str = "torque"
    threshold: float = 30.0
    plan_with_human: bool = True
    grid: PostureGrid = PostureGrid()
    sim: SimConfig = SimConfig()

    def motions(self, cycles: float | None = None):
        sp, pl = np.meshgrid(self.speeds, self.payloads, indexing="ij")
        return motions(self.top, sp.ravel(), pl.ravel(), self.cycles if cycles is None else cycles)

    def duration(self, cycles: float | None = None) -> float:
        c = self.cycles if cycles is None else cycles
        return max(motion_duration(self.heights.low, self.top, s, c) for s in self.speeds) + 0.5


def run_study(
    study: Study,
    designs: dict[str, Model],
    humans: dict[str, Model],
    box: Model,
    *,
    gains: Gains | None = None,
    search: GeneticSettings | None = None,
    search_cycles: float = 0.5,
    search_budget_s: float | None = None,
    on_generation=None,
    log=None,
) -> dict:
    """Prepare, (search,) compare. ``gains``: one set for every design (default gains when None);
    ``search``: tune each design's gains first (over ``search_cycles`` of each motion; the comparison
    runs the full motions with the best gains). Returns the payload (``comparison`` and the settings)."""
    from ..devices import device_name

    log = log or (lambda message: None)
    timings = {}
    prep = prepare(
        list(designs.values()), box, list(humans.values()), study.heights, study.sim,
        plan_with_human=study.plan_with_human, grid=dataclasses.replace(study.grid, effort=study.effort),
        motion_top=study.top, max_payload=max(study.payloads), log=log,
    )  # fmt: skip
    timings.update(prep.timings)
    g = Gains.default() if gains is None else gains
    found = None
    if search is not None:
        from .optimize import optimize_gains

        t0 = time.perf_counter()
        log(f"gain search: population {search.population} x {search.generations} generations, {len(designs)} design(s)")
        res = optimize_gains(
            prep, study.motions(search_cycles), duration=study.duration(search_cycles), settings=search,
            callback=on_generation, budget_s=search_budget_s,
        )  # fmt: skip
        timings["search_s"] = time.perf_counter() - t0
        g = Gains(*(res.best[:, i] for i in range(len(GAIN_NAMES))))
        found = search_payload(res, search, search_cycles, device_name())
    t0 = time.perf_counter()
    comparison = compare(
        prep, study.motions(), g, duration=study.duration(), design_labels=list(designs),
        human_labels=list(humans), threshold=study.threshold, log=log,
    )  # fmt: skip
    timings["simulate_s"] = time.perf_counter() - t0
    payload = study_payload(study, designs, humans, prep, comparison, found, device_name())
    payload["timings"] = timings
    return payload


def study_payload(study: Study, designs: dict, humans: dict, prep, comparison: dict, search, device: str) -> dict:
    """The JSON-ready record of a study (settings, plans, posture grid, ``comparison``, ``search``)."""
    from .compare import path_tip

    plans = prep.plans
    tips = path_tip(prep)
    post0 = jax.tree_util.tree_map(lambda x: x[0], prep.scenario.postures)
    violation = interpolation_violation(next(iter(humans.values())), prep.scenario.box, post0, study.effort)
    return {
        "designs": list(designs), "humans": list(humans), "range": [study.heights.low, study.heights.high],
        "top": study.top, "speeds": list(study.speeds), "payloads": list(study.payloads), "cycles": study.cycles,
        "box_mass": study.box_mass, "effort": study.effort, "threshold": study.threshold,
        "duration_s": study.duration(), "plan_with_human": study.plan_with_human,
        "plans": {
            d: {"hand_heights": np.asarray(plans.hand_heights[i]).tolist(), "level": np.asarray(plans.level[i]).tolist(),
                "violation": np.asarray(plans.violation[i]).tolist(), "path_tip_m": tips[i].tolist()}
            for i, d in enumerate(designs)
        },
        "sim": dataclasses.asdict(study.sim),
        "human_postures": {
            "heights": int(post0.heights.shape[-1]), "masses": int(post0.masses.shape[-1]),
            "grid": dataclasses.asdict(prep.grid), "midpoint_violation_m": violation,
        },
        "comparison": comparison, "search": search,
        # the paper's figures are its own human's: set beside that human's rows only (report.render)
        "paper": PAPER if paper_human_label() in humans else None, "timings": dict(prep.timings), "device": device,
    }  # fmt: skip


def search_payload(res, settings: GeneticSettings, cycles: float, device: str) -> dict:
    """JSON-ready record of a :class:`~codesign_jax.collab.optimize.SearchResult`."""
    return {
        "population": settings.population, "generations": settings.generations,
        "generations_run": int(res.history.shape[1] - 1), "cycles": cycles, "device": device,
        "best": [dict(zip(GAIN_NAMES, map(float, b))) for b in res.best],
        "best_fitness": res.best_fitness.tolist(), "history": res.history.tolist(),
        "evaluations": res.evaluations, "seconds": res.seconds, "generation_s": res.generation_s,
    }  # fmt: skip
