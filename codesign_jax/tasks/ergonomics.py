"""Human-only ergonomics profile (the paper's Appendix B): L5-S1 torque against hand height.

For every human and hand height ``h`` the human stands with both feet flat and
holds a level bar (a massless load, or a load of ``load_mass`` kg) with both
hands at height ``h``; the posture minimizes the human's effort (by default the
squared joint torques) under joint limits. The L5-S1 flexion torque of the
optimal posture (N m), and its profile normalized by the maximum over heights,
is the result. :mod:`.ergonomics_setup` names the problem's other choices (load,
hand constraint, frames, height reference, limits, gravity, start, search) and
the ``paper`` preset; :mod:`.ergonomics_report` draws and tabulates profiles.
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Callable
from pathlib import Path
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from ..batching import blocked_vmap
from ..errors import CodesignError
from ..model import Model, index_model
from ..optim.least_squares import SolverSettings
from ..precision import precise_jit
from ..robots.box import box_load
from ..statics.batch import with_load_mass
from .ergonomics_setup import (
    DEFAULT_GRAVITY,
    GRASP_FRAMES,
    PAPER_TOE_HEIGHT,
    ErgonomicsSetup,
    paper_joint_limits,
    paper_setup,
    paper_start,
    with_hand_loads,
)
from .keys import fold_words, model_words, value_words
from .lifting import LiftingTask, LiftingWeights, PostureData, lifting_task
from .posture_solve import posture_starts, residual_metrics, solve_posture_from

DEFAULT_HEIGHTS = tuple(np.round(np.arange(0.4, 1.8001, 0.05), 4))
# Continuation offsets (grid steps): each height is re-solved from the best postures found
# at these neighbours. The posture problem has many local minima (random restarts around
# the nominal posture land in poor ones); a good basin found at one height is usually a
# good basin at nearby heights, and the multi-scale offsets carry it across the grid.
# The default pipeline (restarts, passes, offsets, polish) was chosen on the 8 reference
# subjects x 29 heights (massless bar) in four seeds: 3 restarts + 2 passes over these
# offsets + 1 polish pass ran about as long as 4 restarts + 4 polish passes, lowered the
# geometric-mean cost by 28-32 % and reached IPOPT's cost at the 5 reference heights of
# subject 04 in every seed (results/bench/README.md, optim (a)).
CONTINUATION_OFFSETS = (1, -1, 2, -2, 4, -4)
PROFILE_RESTARTS = 3
CONTINUATION_PASSES = 2
CONTINUATION_SETTINGS = SolverSettings(outer_iterations=6, inner_iterations=8, broyden=True)
# Cold starts from the nominal posture: quasi-Newton inner steps converge more of the
# problems than exact ones at a third of the time (one Jacobian per multiplier update;
# the Jacobian costs about 15 residual evaluations). Measured: results/bench/README.md, optim (a).
PROFILE_SETTINGS = SolverSettings(outer_iterations=10, inner_iterations=12, broyden=True)
# Final polish: every problem re-solved once from its kept posture with fresh multipliers and
# penalty. The first solve ends with a large penalty weight, under which Gauss-Newton steps
# along the curved constraint manifold are tiny (the merit's model misses the constraints'
# curvature), so it stops short of stationarity; a fresh augmented Lagrangian started at a
# feasible point moves on. Each restart moves it on again, so the polish may repeat until no
# problem of the batch improves by more than POLISH_RTOL (at most ``polish_passes`` times).
# Continuation solves are such fresh starts too: after two continuation passes a second
# polish pass lowered the geometric-mean cost by only 2-5 % more, for 2-4 s more run time
# (a sixth to a third), so the default is one (results/bench/README.md, optim).
POLISH_SETTINGS = SolverSettings(outer_iterations=10, inner_iterations=20, broyden=True)
POLISH_PASSES = 1
POLISH_RTOL = 1e-3
# A local search (setup ``search = "local"``, the paper's one solve from its initial
# posture): one longer solve per problem, no restarts, continuation or polish. From the paper's
# standing start the hands must travel down to 0.4 m: steps of at most 0.05 (rad or m) with a
# damping floor keep the iterate on a continuous path instead of jumping across the posture
# space. Measured (subjects 03 and 04, 0.5-1.8 m step 0.1, all three effort models): every
# problem converged, where the unbounded steps converged none at 0.5-0.7 m (docs/ergonomics.md).
LOCAL_SETTINGS = SolverSettings(
    outer_iterations=20, inner_iterations=30, broyden=True, damping0=0.1, damping_floor=1e-2, max_step=0.05
)


@dataclasses.dataclass(frozen=True)
class ErgonomicsProfile:
    """L5-S1 torque of each human at each hand height.

    Attributes:
        heights: (H,) hand heights (m).
        l5s1: (N, H) L5-S1 flexion torque (N m); NaN where the posture did not converge.
        converged: (N, H) bool.
        violation: (N, H) constraint violation of the returned posture.
        human_torque_norm: (N, H) norm of all human joint torques (N m).
        postures: (N, H, n) posture vectors (see :mod:`codesign_jax.tasks.posture`).
        names: (N,) human labels.
        load_mass: kg held in the hands.
        seconds: wall time of the solve (compile included).
        polish_passes: polish passes run (see :func:`ergonomics_profile`).
        setup: the :class:`ErgonomicsSetup` solved (its ``effort`` names the effort model).
    """

    heights: np.ndarray
    l5s1: np.ndarray
    converged: np.ndarray
    violation: np.ndarray
    human_torque_norm: np.ndarray
    postures: np.ndarray
    names: tuple[str, ...]
    load_mass: float
    seconds: float
    polish_passes: int = 0
    setup: ErgonomicsSetup = ErgonomicsSetup()

    def normalized(self) -> np.ndarray:
        """|L5-S1| of each human divided by its maximum over heights (N, H); NaN for a human
        whose maximum is below the noise floor (:data:`.ergonomics_report.NOISE_FLOOR_NM`):
        solver noise divided by its own maximum is no profile."""
        from .ergonomics_report import normalized_profile

        return normalized_profile(self.l5s1)

    def summary(self) -> dict[str, np.ndarray]:
        """Mean and standard deviation across humans of the normalized profile (H,)."""
        from .ergonomics_report import nan_stats

        return nan_stats(self.normalized())

    def absolute(self) -> dict[str, np.ndarray]:
        """Mean and standard deviation across humans of |L5-S1| (N m) at each height (H,)."""
        from .ergonomics_report import nan_stats

        return nan_stats(np.abs(self.l5s1))

    def table(self):
        """Long-format pandas table: one row per (human, height)."""
        import pandas as pd

        rows = []
        norm = self.normalized()
        for i, name in enumerate(self.names):
            for j, h in enumerate(self.heights):
                rows.append(
                    dict(
                        human=name,
                        height=float(h),
                        l5s1_torque=float(self.l5s1[i, j]),
                        l5s1_normalized=float(norm[i, j]),
                        human_torque_norm=float(self.human_torque_norm[i, j]),
                        converged=bool(self.converged[i, j]),
                        violation=float(self.violation[i, j]),
                        load_mass=self.load_mass,
                    )
                )
        return pd.DataFrame(rows)

    def plot(self, path: str | Path, title: str | None = None) -> Path:
        """PNG of the profile: |L5-S1| in N m (each human, mean +- std) and, beside it, the
        normalized profile where it is above the noise floor (:mod:`.ergonomics_report`)."""
        from .ergonomics_report import plot_profile

        return plot_profile(self, path, title)


# The profile's cost: the human's squared joint torques alone (no robot in the scene).
HUMAN_ONLY_WEIGHTS = LiftingWeights(robot=0.0, human=1.0, com=0.0)


def human_only_task(human: Model, load_mass: float = 0.0, hand_separation: float = 0.4) -> tuple[LiftingTask, Model]:
    """The profile's posture problem for one human: (task, held bar), in the human's dtype."""
    bar = _bar(load_mass, hand_separation, human.params.mass.dtype)
    return lifting_task(None, human, bar, weights=HUMAN_ONLY_WEIGHTS), bar


def setup_problem(
    humans: Model, setup: ErgonomicsSetup, load_mass: float = 0.0, reference_dir=None
) -> tuple[LiftingTask, Model | None, Model, np.ndarray | None]:
    """The profile's posture problem under ``setup``: (task, load agent or None, humans as
    solved (with the box's point masses where it hangs from the hands), start posture or None).

    The default setup gives :func:`human_only_task`'s task exactly."""
    member = index_model(humans, 0) if humans.batch_shape else humans
    if not load_mass >= 0:
        raise CodesignError(f"load mass must be >= 0, got {load_mass}")
    figures = paper_setup(reference_dir) if setup.needs_reference else None
    frames = GRASP_FRAMES[setup.grasp]
    load = None
    if setup.load == "bar":
        load = _bar(load_mass, setup.hand_separation, member.params.mass.dtype)
    elif setup.load == "box":
        humans = with_hand_loads(humans, frames, load_mass)
    s = setup.hand_separation / 2
    mode = "grasp" if setup.load == "bar" else ("height" if setup.hands == "height" else "position")
    task = lifting_task(
        None,
        member,
        load,
        weights=HUMAN_ONLY_WEIGHTS,
        effort=setup.effort,
        gravity=None if setup.gravity == DEFAULT_GRAVITY else setup.gravity,
        hand_mode=mode,
        hand_points=((0.0, s, 0.0), (0.0, -s, 0.0)) if mode == "position" else None,
        human_hands=frames,
        human_feet=("LeftToe", "RightToe") if setup.height_reference == "origin" else None,
        human_foot_height=PAPER_TOE_HEIGHT if setup.height_reference == "origin" else None,
        human_limits=paper_joint_limits(figures, member.topology.dof_names) if setup.joint_limits == "paper" else None,
    )
    start = paper_start(figures, member) if setup.start == "paper" else None
    return task, load, humans, start


def _bar(load_mass: float, hand_separation: float, dtype) -> Model:
    """The held object: a light bar whose handles sit at its own height (hands at height h)."""
    if not hand_separation > 0:
        raise CodesignError(f"hand separation must be positive, got {hand_separation}")
    if not load_mass >= 0:
        raise CodesignError(f"load mass must be >= 0, got {load_mass}")
    # Handles on the bar's centre line (x = 0): held from one side only, a load whose CoM
    # is off the line between the hands could not be balanced by two point forces.
    bar = box_load(
        size=(0.05, hand_separation + 0.05, 0.02),
        mass=1.0,
        handle_x=0.0,
        handle_y=hand_separation / 2,
        handle_z=0.0,
        dtype=dtype,
    )
    return with_load_mass(bar, load_mass)


def ergonomics_profile(
    humans: Model,
    heights=DEFAULT_HEIGHTS,
    *,
    names: tuple[str, ...] | None = None,
    load_mass: float = 0.0,
    hand_separation: float = 0.4,
    restarts: int = PROFILE_RESTARTS,
    settings: SolverSettings = PROFILE_SETTINGS,
    seed: int = 0,
    continuation_passes: int = CONTINUATION_PASSES,
    continuation_settings: SolverSettings = CONTINUATION_SETTINGS,
    continuation_offsets: tuple[int, ...] = CONTINUATION_OFFSETS,
    polish_settings: SolverSettings | None = POLISH_SETTINGS,
    polish_passes: int = POLISH_PASSES,
    setup: ErgonomicsSetup = ErgonomicsSetup(),
    reference_dir=None,
    local_settings: SolverSettings = LOCAL_SETTINGS,
    on_solve: Callable[[str, int, int], None] | None = None,
) -> ErgonomicsProfile:
    """Solve the human-only posture problem for every human x height in one batched call.

    Args:
        humans: a stacked population (leading axis = human) or one human.
        heights: hand heights (m).
        names: labels of the humans (default ``human_0``...).
        load_mass: mass held with both hands (kg); 0 = empty hands.
        hand_separation: distance between the hands (m).
        restarts: random restarts per problem (the best converged is kept).
        settings: posture solver settings.
        seed: random seed of the restarts.
        continuation_passes: passes in which every height is re-solved from the best
            postures of the heights ``continuation_offsets`` grid steps away (one start
            each, kept when better; each offset reads the postures kept so far, so a good
            posture travels the sum of the offsets in one pass); 0 = independent solves
            per height.
        continuation_settings: solver settings of the warm-started continuation solves.
        continuation_offsets: the grid offsets (non-zero integers, in order) each height is
            re-solved from in a continuation pass; offsets beyond the grid are left out.
        polish_settings: settings of the final re-solves of every problem from its kept
            posture (fresh multipliers and penalty; kept when better); None = no polish.
        polish_passes: most polish passes; a problem is polished again only while its last
            pass lowered its cost by more than ``POLISH_RTOL`` (relative).
        setup: the problem's choices (:mod:`.ergonomics_setup`; ``hand_separation`` is
            replaced by the argument above). ``search = "local"`` solves each problem once
            from the setup's start with ``local_settings`` (restarts, continuation and polish
            arguments are then not used).
        reference_dir: where ``paper_setup.json`` is read from when the setup needs it.
        on_solve: called after each batched solve with (stage, solves done, most solves): stage is
            'restarts', 'continuation' or 'polish'; polish may stop before the most (progress, ETA).
    """
    if not humans.batch_shape:
        humans = jax.tree_util.tree_map(lambda x: x[None], humans)
    n = humans.batch_shape[0]
    heights, names, offsets = _checked_profile_inputs(
        heights, names, n, continuation_passes, polish_passes, continuation_offsets
    )
    dtype = humans.params.mass.dtype
    setup = dataclasses.replace(setup, hand_separation=hand_separation)
    task, bar, humans, start = setup_problem(humans, setup, load_mass, reference_dir)
    if setup.search == "local":
        restarts, settings, continuation_passes, polish_settings = 1, local_settings, 0, None
    n_h = len(heights)
    keys = _restart_keys(humans, heights, load_mass, seed)
    solver = _ProfileSolver(task, bar, jnp.asarray(heights, dtype), n, start)

    t0 = time.perf_counter()
    offsets = [int(o) for o in offsets if abs(o) < n_h]
    most = restarts + continuation_passes * len(offsets) + (polish_passes if polish_settings is not None else 0)
    solved = _progress(on_solve, most)
    best = _best_of_restarts(solver, humans, keys, restarts, settings, solved)
    best = _continued(best, solver, humans, (n, n_h), offsets, continuation_passes, continuation_settings, solved)
    best, passes = _polished(best, solver, humans, polish_settings, polish_passes, solved)
    seconds = time.perf_counter() - t0
    conv = np.isfinite(best.cost).reshape(n, n_h)  # every kept solve converged under its own settings
    l5 = np.where(conv, best.l5s1.reshape(n, n_h), np.nan)
    return ErgonomicsProfile(
        heights=heights,
        l5s1=l5,
        converged=conv,
        violation=best.violation.reshape(n, n_h),
        human_torque_norm=best.human_torque_norm.reshape(n, n_h),
        postures=best.z.reshape(n, n_h, -1),
        names=names,
        load_mass=float(load_mass),
        seconds=seconds,
        polish_passes=int(passes),
        setup=setup,
    )


def _checked_profile_inputs(heights, names, n: int, continuation_passes: int, polish_passes: int, offsets):
    """:func:`ergonomics_profile`'s heights (as a float array), names and continuation offsets,
    checked; raises :class:`CodesignError` naming the first bad one."""
    heights = np.asarray(heights, dtype=float)
    if heights.ndim != 1 or heights.size == 0 or np.any(~np.isfinite(heights)) or np.any(heights <= 0):
        raise CodesignError(f"hand heights must be a non-empty list of positive numbers, got {heights}")
    names = tuple(names or (f"human_{i}" for i in range(n)))
    if len(names) != n:
        raise CodesignError(f"{len(names)} names for {n} humans")
    if continuation_passes < 0:
        raise CodesignError(f"continuation_passes must be >= 0, got {continuation_passes}")
    if polish_passes < 0:
        raise CodesignError(f"polish_passes must be >= 0, got {polish_passes}")
    offsets = tuple(offsets)
    if any(not isinstance(o, (int, np.integer)) or isinstance(o, bool) or o == 0 for o in offsets):
        raise CodesignError(f"continuation offsets must be non-zero integers (grid steps), got {offsets}")
    return heights, names, offsets


def _restart_keys(humans: Model, heights: np.ndarray, load_mass: float, seed: int) -> jax.Array:
    """(P, 2) PRNG keys of the flat problems (human-major), keyed by each problem's identity
    (its human's, height's and load's bytes), not its index."""
    n, n_h = humans.batch_shape[0], len(heights)
    words = np.concatenate(
        [
            np.repeat(model_words(humans), n_h, axis=0),
            np.tile(value_words(heights), (n, 1)),
            value_words([load_mass] * (n * n_h)),
        ],
        axis=1,
    )
    return jax.vmap(fold_words, in_axes=(None, 0))(jax.random.PRNGKey(seed), words)


def _progress(on_solve: Callable[[str, int, int], None] | None, most: int) -> Callable[[str], None]:
    """``solved(stage)``: counts one batched solve and reports (stage, solves done, most) to ``on_solve``."""
    done = [0]

    def solved(stage: str) -> None:
        done[0] += 1
        if on_solve is not None:
            on_solve(stage, done[0], most)

    return solved


def _best_of_restarts(
    solver: _ProfileSolver, humans: Model, keys: jax.Array, restarts: int, settings: SolverSettings, solved
):
    """First pass: every restart of every problem, the best converged kept (the least
    violation where none converged)."""
    starts = solver.starts(humans, keys, restarts)  # (restarts, P, n)
    best = None
    for k in range(restarts):
        best = _keep_better(best, solver.solve(humans, starts[k], settings))
        solved("restarts")
    return best


def _continued(
    best: _Answers,
    solver: _ProfileSolver,
    humans: Model,
    grid: tuple[int, int],
    offsets: list[int],
    passes: int,
    settings: SolverSettings,
    solved,
):
    """Continuation, ``passes`` times: every height re-solved from the kept postures of the heights
    ``offsets`` grid steps away (clipped at the grid's ends), kept when better; ``grid``: (humans, heights).

    The sources are read after every offset's solve, not once per pass: a basin carried
    one step is carried on by the next offset, so offsets 1, 2, 4, 8 move a good posture
    up to 15 grid steps in one pass (pass-start sources move it at most 8).
    """
    n, n_h = grid
    for _ in range(passes if offsets else 0):
        for o in offsets:
            z = best.z.reshape(n, n_h, -1)
            src = np.clip(np.arange(n_h) - o, 0, n_h - 1)
            best = _keep_better(best, solver.solve(humans, z[:, src].reshape(n * n_h, -1), settings))
            solved("continuation")
    return best


def _polished(
    best: _Answers, solver: _ProfileSolver, humans: Model, settings: SolverSettings | None, most_passes: int, solved
):
    """Polish passes: ``(best, passes run)``. Each problem is polished again while its previous
    pass lowered its cost by more than POLISH_RTOL (per problem, so that its answer does not
    depend on the others); ``settings`` None = no polish."""
    passes = 0
    active = np.ones(best.cost.shape, bool)
    while settings is not None and passes < most_passes and active.any():
        polished = _keep_better(best, solver.solve(humans, best.z, settings))
        passes += 1
        solved("polish")
        improved = polished.cost < best.cost * (1 - POLISH_RTOL)  # inf = not (yet) converged
        best = _Answers(*(np.where(active.reshape(-1, *([1] * (a.ndim - 1))), b, a) for a, b in zip(best, polished)))
        active &= improved
    return best, passes


class _Answers(NamedTuple):
    """Host copies of one answer per flat problem (P = humans x heights)."""

    z: np.ndarray  # (P, n) postures
    cost: np.ndarray  # (P,) scaled cost; inf where the solve did not converge
    violation: np.ndarray  # (P,)
    l5s1: np.ndarray  # (P,) L5-S1 flexion torque (N m)
    human_torque_norm: np.ndarray  # (P,)


def _keep_better(kept: _Answers | None, new: _Answers) -> _Answers:
    """Per problem, ``new`` where its cost is lower (or, neither converged, its violation)."""
    if kept is None:
        return new
    unsolved = np.isinf(kept.cost) & np.isinf(new.cost)
    better = (new.cost < kept.cost) | (unsolved & (new.violation < kept.violation))
    return _Answers(*(np.where(better.reshape(-1, *([1] * (a.ndim - 1))), b, a) for a, b in zip(kept, new)))


class _ProfileSolver:
    """One compiled batch solve shared by every stage of the profile.

    All stages (restarts, continuation, polish) solve the same P problems, one start
    each, and differ only in their iteration counts, which are traced: the solver is
    traced and compiled once per non-count setting (tolerance, penalty, Broyden), not
    once per stage. A single ``vmap`` over the flat problems keeps tracing cheap
    (each nesting level re-traces the solver's loops).
    """

    DATA_AXES = PostureData(robot=None, human=0, load=None, height=0, l5s1_limit=None)

    def __init__(self, task: LiftingTask, bar: Model | None, heights: jax.Array, n_humans: int, start=None):
        self.task, self.bar, self.heights = task, bar, heights
        self.start = None if start is None else jnp.asarray(start, heights.dtype)
        # Problems are flat, human-major: problem p is human p // H at height p % H.
        n_h = heights.shape[0]
        self.human_of, self.height_of = np.repeat(np.arange(n_humans), n_h), np.tile(np.arange(n_h), n_humans)
        self._compiled: dict[SolverSettings, object] = {}

    def data(self, humans: Model) -> PostureData:
        """Flat (P,) posture data."""
        return PostureData(None, index_model(humans, self.human_of), self.bar, self.heights[self.height_of])

    def starts(self, humans: Model, keys: jax.Array, restarts: int) -> jax.Array:
        """(restarts, P, n) random starts around each problem's nominal posture."""
        one = lambda d, k: posture_starts(self.task, d, k, restarts, start=self.start)  # noqa: E731
        fn = precise_jit(lambda hm, ks: jax.vmap(one, in_axes=(self.DATA_AXES, 0))(self.data(hm), ks))
        return jnp.swapaxes(fn(humans, keys), 0, 1)

    def solve(self, humans: Model, z0: jax.Array, settings: SolverSettings) -> _Answers:
        """One solve per problem from ``z0`` (P, n)."""
        static = dataclasses.replace(settings, outer_iterations=1, inner_iterations=1)
        if static not in self._compiled:
            task = self.task

            def one(d, z, outer, inner):
                r = solve_posture_from(task, d, z, static, iterations=(outer, inner))
                m = residual_metrics(task, r.residual, d)
                cost = jnp.where(r.converged, task.scale * r.cost, jnp.inf)
                return r.x, cost, r.violation, m["l5s1_torque"], m["human_torque_norm"]

            solve_all = blocked_vmap(one, settings.solve_block(), (self.DATA_AXES, 0, None, None))
            self._compiled[static] = precise_jit(lambda hm, z, outer, inner: solve_all(self.data(hm), z, outer, inner))
        out = self._compiled[static](humans, z0, settings.outer_iterations, settings.inner_iterations)
        return _Answers(*(np.asarray(a) for a in out))
