"""The lifting design problem and its one scoring path: designs (B, n) -> per-problem arrays (B, H, N, L).

A :class:`Problem` holds everything a scorer needs, built once: the design space
(with the configured bounds), the humans (N,), the loads (L,), the load heights
(H,), the cost weights (in the posture task), the posture solver's settings,
restarts, seed and precision. :func:`score` solves the B x H x N x L posture
problems of a batch of designs as one flat batch (:func:`solve_posture_batch`:
no nested ``vmap``), and reshapes the results to ``(B, H, N, L)`` (designs x
heights x humans x load masses). Sweeps, searches, the paper pipeline and the
viewer all score designs here, so one design gives one set of numbers.

The posture task itself is built in one place, :func:`posture_task`.
"""

from __future__ import annotations

import dataclasses
import hashlib
from collections.abc import Callable
from typing import Any, NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from ..design import DesignSpace
from ..errors import ConfigError
from ..model import Model, index_model, stack_models
from ..optim.least_squares import SolverSettings
from ..precision import precise_jit
from ..robots.box import box_load
from ..statics.batch import with_load_mass
from ..tasks.hardware import HardwareTask, com_height_zero, hardware_task, standing_height
from ..tasks.keys import candidate_key, fold_words, model_words, value_words
from ..tasks.lifting import LiftingWeights, PostureData, nominal_posture
from ..tasks.posture_solve import solve_posture_batch
from .aggregate import Aggregation


def posture_task(
    space: DesignSpace,
    human: Model,
    load: Model,
    heights,
    weights: LiftingWeights,
    l5s1_limits=None,
    effort: str = "torque",
) -> HardwareTask:
    """The posture task of every problem (the only place it is built: effort models, new
    objectives and requirements are added here once for every consumer).

    ``effort``: the human's effort model, one of :data:`codesign_jax.tasks.effort.EFFORT_MODELS`
    (``torque``: the paper's ``sum tau^2``). Under another model the solver's cost weighs the
    human's effort rows, while :attr:`Scores.paper_cost` stays the paper's cost in N m.
    """
    from ..tasks.effort import EFFORT_MODELS

    if effort not in EFFORT_MODELS:
        raise ConfigError(f"effort: must be one of {', '.join(EFFORT_MODELS)}, got '{effort}'")
    return hardware_task(space, human, load, heights, weights, l5s1_limits=l5s1_limits, effort=effort)


class ProgramCache:
    """The compiled programs of one problem, built on first use and kept by what they compute.

    An explicit object held by :class:`Problem` (a frozen dataclass never changes its fields: the
    cache changes its own contents). Keys: ``(restarts, with_starts)`` for a scoring program,
    ``"nominal"`` for the upright postures, ``"reference"`` for the reference solve's scores.
    """

    def __init__(self) -> None:
        self._items: dict = {}

    def get(self, key, build: Callable[[], Any]):
        """The entry ``key``, made by ``build()`` the first time it is asked for."""
        if key not in self._items:
            self._items[key] = build()
        return self._items[key]

    def __contains__(self, key) -> bool:
        return key in self._items


@dataclasses.dataclass(frozen=True, eq=False)
class Problem:
    """The lifting design problem (build with :func:`build_problem` or :func:`make_problem`).

    Compared and hashed by identity; its compiled scoring programs are cached on it, so
    scoring the same shapes again never compiles.
    """

    task: HardwareTask  # its design space carries the bounds (fixed parameters: lower = upper)
    humans: Model  # (N,) stacked
    human_labels: tuple[str, ...]
    loads: Model  # (L,) stacked boxes
    load_masses: tuple[float, ...]
    settings: SolverSettings
    restarts: int
    seed: int
    dtype: Any
    aggregation: Aggregation = Aggregation()
    vary: np.ndarray = None  # indices of the varying parameters in the design vector
    base: np.ndarray = None  # (n,) full design vector: fixed values, varying ones at their default
    lower: np.ndarray = None  # (d,) bounds of the varying parameters
    upper: np.ndarray = None
    config: Any = None  # the SweepConfig it was built from, if any
    reference_dir: Any = None  # where its reference humans were read from (build_problem's argument)
    programs: ProgramCache = dataclasses.field(default_factory=ProgramCache, repr=False)

    @property
    def space(self) -> DesignSpace:
        return self.task.space

    @property
    def heights(self) -> tuple[float, ...]:
        return self.task.heights

    @property
    def weights(self) -> LiftingWeights:
        return self.task.posture.weights

    @property
    def shape(self) -> tuple[int, int, int]:
        """(heights H, humans N, load masses L): the per-design axes of :class:`Scores`."""
        return len(self.heights), self.humans.batch_shape[0], self.loads.batch_shape[0]

    def full(self, varying) -> np.ndarray:
        """Full design vectors (..., n) from values of the varying parameters (..., d)."""
        varying = np.asarray(varying, float)
        out = np.broadcast_to(self.base, varying.shape[:-1] + self.base.shape).copy()
        out[..., self.vary] = varying
        return out

    @property
    def original(self) -> np.ndarray:
        """The original design (every multiplier at 1, fixed parameters at their values)."""
        return self.full(np.ones(len(self.vary)) if len(self.vary) else np.zeros(0))


def make_problem(
    space: DesignSpace,
    humans: list[tuple[str, Model]],
    *,
    heights,
    load_masses=(5.0,),
    weights: LiftingWeights = LiftingWeights(),
    settings: SolverSettings = SolverSettings(),
    restarts: int = 4,
    seed: int = 0,
    aggregation: Aggregation = Aggregation(),
    l5s1_limits=None,
    effort: str = "torque",
    dtype=None,
    vary=None,
    base=None,
    config=None,
) -> Problem:
    """A :class:`Problem` from Python arguments; ``humans`` as ``(label, model)`` pairs.

    ``l5s1_limits`` (H,): the ergonomic requirement's bound on |L5-S1| per height (N m, inf: none).
    ``effort``: the human's effort model (:func:`posture_task`).
    """
    if not humans:
        raise ConfigError("humans: at least one human is needed")
    dtype = np.dtype(dtype or humans[0][1].params.mass.dtype)
    masses = tuple(float(m) for m in np.atleast_1d(load_masses))
    if not masses or any(not m >= 0 for m in masses):
        raise ConfigError(f"task.load_masses: load masses must be >= 0 kg, got {masses}")
    human = stack_models([m for _, m in humans])
    box = box_load(dtype=dtype)
    loads = stack_models([with_load_mass(box, m) for m in masses])
    first = jax.tree_util.tree_map(lambda x: x[0], human)
    task = posture_task(space, first, box, heights, weights, l5s1_limits, effort)
    n = space.size
    vary = np.arange(n) if vary is None else np.asarray(vary, np.int64)
    base = np.asarray(space.default, float) if base is None else np.asarray(base, float)
    # Bounds of the varying parameters where the space bounds them (its length multipliers).
    lo, hi = np.asarray(space.lower, float), np.asarray(space.upper, float)
    bounds = (lo[vary], hi[vary]) if np.all(vary < lo.shape[0]) else (None, None)
    return Problem(
        task=task,
        humans=human,
        human_labels=tuple(label for label, _ in humans),
        loads=loads,
        load_masses=masses,
        settings=settings,
        restarts=max(int(restarts), 1),
        seed=int(seed),
        dtype=dtype,
        aggregation=aggregation,
        vary=vary,
        base=base,
        lower=bounds[0],
        upper=bounds[1],
        config=config,
    )


def build_problem(config, reference_dir=None) -> Problem:
    """The lifting design problem of a sweep configuration (``task.kind = 'lifting'``).

    Raises:
        ConfigError: the task is not ``lifting``, or bounds exclude the original design.
    """
    from .builders import build_humans, design_space

    if config.task.kind != "lifting":
        raise ConfigError(
            f"task.kind: the design problem is the lifting problem (task.kind = 'lifting'), got '{config.task.kind}'"
        )
    d = config.design
    dtype = np.dtype(config.run.precision)
    space = design_space(d, config.run.precision)
    lo, hi = space.lower.copy(), space.upper.copy()
    fixed = dict(d.fixed)
    vary = np.array([d.names.index(p) for p in d.parameters], dtype=np.int64)
    for p, (a, b) in zip(d.parameters, d.bounds):
        if not a <= 1.0 <= b:
            raise ConfigError(
                f"design.bounds.{p}: [{a}, {b}] excludes the original design (1.0), which the search starts from"
            )
        lo[d.names.index(p)], hi[d.names.index(p)] = a, b
    for name, v in fixed.items():
        lo[d.names.index(name)] = hi[d.names.index(name)] = v
    ng = space.num_groups
    space = space.with_bounds(lo[:ng], hi[:ng])
    base = np.array([fixed.get(n, 1.0) for n in d.names], dtype=float)
    humans = build_humans(config.humans, reference_dir=reference_dir, dtype=dtype)
    w1, w2, w3 = config.task.weights
    problem = make_problem(
        space,
        humans,
        heights=config.task.heights,
        load_masses=config.task.load_masses,
        weights=LiftingWeights(robot=w1, human=w2, com=w3),
        settings=SolverSettings.from_config(config.solver),
        restarts=config.solver.restarts,
        seed=config.run.seed,
        aggregation=Aggregation(humans=config.task.aggregation_humans, heights=config.task.aggregation_heights),
        l5s1_limits=config.task.l5s1_limits,
        effort=config.task.effort,
        dtype=dtype,
        vary=vary,
        base=base,
        config=config,
    )
    return dataclasses.replace(
        problem,
        lower=np.asarray([b[0] for b in d.bounds]),
        upper=np.asarray([b[1] for b in d.bounds]),
        reference_dir=reference_dir,
        programs=ProgramCache(),
    )


class Scores(NamedTuple):
    """Every quantity of scored designs. Per problem (B, H, N, L): designs x heights x humans x
    load masses; per design (B,).

    Attributes:
        design: (B, n) design vectors.
        cost: (B, H, N, L) solver cost ``W1 ||tau_R||^2 + W2 ||tau_H||^2`` (+ the L5-S1
            requirement's penalty where the problem has one).
        paper_cost: (B, H, N, L) ``W1 ||tau_R||^2 + W2 ||tau_H||^2`` (the penalty left out).
        converged: (B, H, N, L) posture found with its constraints met.
        violation: (B, H, N, L) constraint violation of the best restart.
        l5s1: (B, H, N, L) the human's L5-S1 flexion torque (N m, signed).
        robot_torque_norm, human_torque_norm: (B, H, N, L) 2-norms of the joint torques (N m).
        restarts_converged: (B, H, N, L) restarts that converged.
        hand_gap: (B, H, N, L) largest hand constraint residual of the returned posture (m): where
            no restart converged, how far the hands stop short of the handles (see
            :data:`~codesign_jax.problem.aggregate.REACH_GAP`).
        z: (B, H, N, L, n_z) solved postures (warm starts for later solves).
        z_com0: (B,) robot CoM height above the sole at the zero configuration (m).
        com_cost: (B,) ``W3 / z_com0^2``.
        robot_mass: (B,) kg. robot_height: (B,) standing height (m).
    """

    design: Any
    cost: Any
    paper_cost: Any
    converged: Any
    violation: Any
    l5s1: Any
    robot_torque_norm: Any
    human_torque_norm: Any
    restarts_converged: Any
    hand_gap: Any
    z: Any
    z_com0: Any
    com_cost: Any
    robot_mass: Any
    robot_height: Any

    #: Fields with one value per problem (B, H, N, L), and per design (B,).
    PER_PROBLEM = (
        "cost", "paper_cost", "converged", "violation", "l5s1", "robot_torque_norm", "human_torque_norm",
        "restarts_converged", "hand_gap",
    )  # fmt: skip
    PER_DESIGN = ("z_com0", "com_cost", "robot_mass", "robot_height")

    def check(self, shape: tuple[int, int, int]) -> Scores:
        """Assert the documented shapes against a problem's (H, N, L); returns self."""
        B = np.shape(self.design)[0]
        for name in self.PER_PROBLEM:
            assert np.shape(getattr(self, name)) == (B, *shape), (name, np.shape(getattr(self, name)), shape)
        assert np.shape(self.z)[:4] == (B, *shape), ("z", np.shape(self.z), shape)
        for name in self.PER_DESIGN:
            assert np.shape(getattr(self, name)) == (B,), (name, np.shape(getattr(self, name)))
        return self

    def row(self, i) -> Scores:
        """Design ``i``'s scores (numpy, without the batch axis)."""
        return Scores(*(np.asarray(v)[i] for v in self))


def design_keys(problem: Problem, designs: jax.Array, salts: jax.Array | None = None) -> jax.Array:
    """(B, 2) random keys of the designs' restarts: a hash of each design vector and the seed
    (:func:`candidate_key`), folded with ``salts`` where nonzero; traced."""
    root = jax.random.PRNGKey(problem.seed)
    keys = jax.vmap(lambda pi: candidate_key(root, pi))(designs)
    if salts is None:
        return keys
    folded = jax.vmap(jax.random.fold_in)(keys, salts)
    return jnp.where((salts != 0)[:, None], folded, keys)


def score_traced(
    problem: Problem, designs: jax.Array, keys: jax.Array, starts=None, restarts=None, robots: Model | None = None
) -> Scores:
    """:func:`score`'s traced core: designs (B, n), keys (B, 2), starts (B, H, N, L, n_z) or None.

    ``robots``: (B,) stacked robot models scored in place of the designs' robots (fixed
    models, :func:`score_model`); ``designs`` then only key the restarts.

    One flat batch of B x H x N x L posture problems, each from ``restarts`` starts
    (default ``problem.restarts``): the given start (or the nominal posture) and
    perturbations of it, each problem's restarts keyed by ``keys[b]`` folded with the bytes of
    its height, human and load mass (:mod:`codesign_jax.tasks.keys`), so a problem's answer
    depends on its own design, human, height and load only.
    """
    task = problem.task
    B = designs.shape[0]
    H, N, L = problem.shape
    P = H * N * L
    restarts = problem.restarts if restarts is None else int(restarts)
    of_b, of_h, of_n, of_l = (a.reshape(-1) for a in np.indices((B, H, N, L)))
    robots = jax.vmap(task.robot)(designs) if robots is None else robots
    hs, limits = task.height_inputs(designs.dtype)
    data = PostureData(
        index_model(robots, of_b),
        index_model(problem.humans, of_n),
        index_model(problem.loads, of_l),
        hs[of_h],
        None if limits is None else limits[of_h],
    )
    axes = PostureData(0, 0, 0, 0, None if limits is None else 0)
    # Each problem's restarts are keyed by its identity: its design's key folded with the
    # exact bytes of its height, human and load mass, never by its index in the batch.
    words = np.concatenate(
        [value_words(problem.heights)[of_h], model_words(problem.humans)[of_n], value_words(problem.load_masses)[of_l]],
        axis=1,
    )
    flat_keys = jax.vmap(fold_words)(keys[of_b], words)
    flat_starts = None if starts is None else jnp.asarray(starts, designs.dtype).reshape(B * P, -1)
    sol, met = solve_posture_batch(
        task.posture, data, axes, flat_keys, restarts=restarts, settings=problem.settings, starts=flat_starts
    )
    per = lambda a: a.reshape((B, H, N, L) + a.shape[1:])  # noqa: E731
    w = problem.weights
    rt, ht = per(met["robot_torque_norm"]), per(met["human_torque_norm"])
    zc = jax.vmap(com_height_zero)(robots)
    return Scores(
        design=designs,
        cost=per(sol.cost),
        paper_cost=w.robot * rt**2 + w.human * ht**2,
        converged=per(sol.converged),
        violation=per(sol.violation),
        l5s1=per(met["l5s1_torque"]),
        robot_torque_norm=rt,
        human_torque_norm=ht,
        restarts_converged=per(sol.restarts_converged),
        hand_gap=per(sol.hand_gap),
        z=per(sol.z),
        z_com0=zc,
        com_cost=w.com / zc**2,
        robot_mass=jax.vmap(lambda r: jnp.sum(r.params.mass))(robots),
        robot_height=jax.vmap(standing_height)(robots),
    )


def scoring_program(problem: Problem, restarts: int, with_starts: bool):
    """The jitted scoring program of ``problem``: ``(designs (B, n), salts (B,), starts) -> Scores``
    of :func:`score_traced` (one per restarts / starts-or-not, cached on the problem; the
    program :func:`score` runs, for callers that keep the arrays on the device)."""

    def run(designs, salts, starts):
        keys = design_keys(problem, designs, salts)
        return score_traced(problem, designs, keys, starts if with_starts else None, restarts)

    return problem.programs.get((restarts, with_starts), lambda: precise_jit(run))


def nominal_postures(problem: Problem, design) -> np.ndarray:
    """(H, N, L, n_z) upright starting postures of one design (no solve)."""
    H, N, L = problem.shape
    task = problem.task

    def run(pi):
        robot = task.robot(pi)
        hs, _ = task.height_inputs(pi.dtype)
        of_h, of_n, of_l = (a.reshape(-1) for a in np.indices((H, N, L)))
        data = PostureData(robot, index_model(problem.humans, of_n), index_model(problem.loads, of_l), hs[of_h])
        z = jax.vmap(lambda d: nominal_posture(task.posture, d), in_axes=(PostureData(None, 0, 0, 0),))(data)
        return z.reshape(H, N, L, -1)

    program = problem.programs.get("nominal", lambda: precise_jit(run))
    return np.asarray(program(jnp.asarray(design, problem.dtype)))


def score(problem: Problem, designs, starts=None, salts=None, *, restarts=None, batch: int | None = None) -> Scores:
    """Score designs (B, n): every posture problem solved, numpy :class:`Scores`.

    Args:
        designs: (B, n) or (n,) design vectors.
        starts: warm-start postures (B, H, N, L, n_z) or (H, N, L, n_z) for every design;
            None: each problem's nominal posture.
        salts: (B,) integers; a nonzero salt gives a row other random restarts (several
            rows of one design from several start sets).
        restarts: starts per problem (default ``problem.restarts``).
        batch: compile for batches of this many rows (padding repeats the last row), so
            any number of designs runs through one program; default: B.
    """
    designs = np.atleast_2d(np.asarray(designs, float))
    k = designs.shape[0]
    H, N, L = problem.shape
    if designs.shape[1] != problem.space.size:
        raise ConfigError(f"designs: expected {problem.space.size} parameters per design, got {designs.shape[1]}")
    if starts is not None:
        starts = np.asarray(starts, float)
        if starts.ndim == 4:
            starts = np.broadcast_to(starts, (k, *starts.shape))
        if starts.shape[:4] != (k, H, N, L):
            raise ConfigError(f"starts: expected shape ({k}, {H}, {N}, {L}, n_z), got {starts.shape}")
    salts = np.zeros(k, np.int32) if salts is None else np.asarray(salts, np.int32)
    restarts = problem.restarts if restarts is None else max(int(restarts), 1)
    fn = scoring_program(problem, restarts, starts is not None)
    size = k if batch is None else int(batch)
    out = []
    for lo in range(0, k, size):
        idx = np.minimum(np.arange(lo, lo + size), k - 1)
        m = min(size, k - lo)
        st = None if starts is None else jnp.asarray(starts[idx], problem.dtype)
        res = fn(jnp.asarray(designs[idx], problem.dtype), jnp.asarray(salts[idx]), st)
        out.append([np.asarray(v)[:m] for v in res])
    return Scores(*(np.concatenate(parts) for parts in zip(*out))).check(problem.shape)


#: The reference solve (:func:`reference_scores`): restarts from the nominal postures, at least
#: these iteration counts (outer, inner), then polish passes, each a re-solve from the kept
#: postures with fresh multipliers (kept where better). The reference is solved once per problem
#: and every candidate starts from it, so it gets far more effort than a candidate's solve.
REFERENCE_RESTARTS = 8
REFERENCE_ITERATIONS = (30, 20)
REFERENCE_POLISH = 2
#: Older name of the reference's restarts (at least).
WARM_RESTARTS = REFERENCE_RESTARTS


def _reference_problem(problem: Problem) -> Problem:
    """``problem`` with the reference solve's longer iteration counts."""
    st = problem.settings
    longer = dataclasses.replace(
        st,
        outer_iterations=max(st.outer_iterations, REFERENCE_ITERATIONS[0]),
        inner_iterations=max(st.inner_iterations, REFERENCE_ITERATIONS[1]),
    )
    return dataclasses.replace(problem, settings=longer, programs=ProgramCache())


def reference_scores(problem: Problem) -> Scores:
    """The original design's scores (a batch of one), the reference every consumer starts from.

    Solved once per problem: :data:`REFERENCE_RESTARTS` restarts around the nominal postures
    (keyed by the seed alone) with at least :data:`REFERENCE_ITERATIONS`, then
    :data:`REFERENCE_POLISH` passes of as many restarts around the kept postures (the first
    start the posture itself, kept where better), in float64: a float32 problem
    built from a configuration (:func:`build_problem`) solves its float64 twin from the same
    configuration when 64-bit JAX is on, so that every precision starts its solves from the same
    postures and checks its answers against the same reference; otherwise (x64 off, or a problem from :func:`make_problem`) in the problem's own
    precision.
    """

    def solve_reference() -> Scores:
        if problem.dtype != np.float64 and problem.config is not None and jax.config.jax_enable_x64:
            twin = build_problem(problem.config.replace_run(precision="float64"), reference_dir=problem.reference_dir)
            return reference_scores(twin)
        ref = _reference_problem(problem)
        restarts = max(REFERENCE_RESTARTS, problem.restarts)
        root = jax.random.PRNGKey(problem.seed)
        design = jnp.asarray(problem.original, problem.dtype)[None]
        # One compiled program for every pass: restarts around the given postures (the
        # first start is the posture itself), from the nominal postures, then from the kept ones.
        solve = precise_jit(lambda d, k, z: score_traced(ref, d, k, z, restarts))
        z = jnp.asarray(nominal_postures(problem, problem.original), problem.dtype)[None]
        res = None
        for k in range(1 + REFERENCE_POLISH):
            new = Scores(*(np.asarray(v) for v in solve(design, jax.random.fold_in(root, k)[None], z)))
            res = (
                new if res is None else merge_rows(Scores(*(np.concatenate([a, b]) for a, b in zip(res, new))), [0, 1])
            )
            z = jnp.asarray(res.z, problem.dtype)
        return res

    key = _reference_key(problem)
    if key is None:
        return problem.programs.get("reference", solve_reference)
    return problem.programs.get("reference", lambda: REFERENCES.get(key, solve_reference))


#: Reference solves of the problems built from configurations in this process, by what they are
#: a function of (:func:`_reference_key`): another ``build_problem`` of the same configuration and
#: humans (a command's several entry points, a viewer, a test module) reuses the answer instead of
#: solving it again; the answer is the same bits either way (the solve is reproducible).
REFERENCES = ProgramCache()


def _reference_key(problem: Problem):
    """What the reference solve of ``problem`` depends on (None: a problem built without a configuration):
    the configuration's rows hash, the bytes of its humans and loads, its precision, solver settings,
    restarts, seed, original design, heights and load masses."""
    if problem.config is None:
        return None
    models = hashlib.sha256()
    for leaf in jax.tree_util.tree_leaves((problem.humans, problem.loads)):
        models.update(np.ascontiguousarray(leaf).tobytes())
    return (
        problem.config.rows_hash(),
        models.hexdigest(),
        np.dtype(problem.dtype).str,
        problem.settings,
        problem.restarts,
        problem.seed,
        np.asarray(problem.original).tobytes(),
        tuple(problem.heights),
        tuple(problem.load_masses),
    )


def warm_starts(problem: Problem) -> np.ndarray:
    """(H, N, L, n_z) the warm starts every consumer scores designs from, in the problem's
    precision: the original design's postures (:func:`reference_scores`); where the original
    cannot reach a height (its posture there did not converge), the posture it reached at the
    nearest height where it converged (same human and load), whose hands are on the handles.
    """
    ref = reference_scores(problem)
    z, conv = np.array(ref.z[0]), np.asarray(ref.converged[0])
    heights = np.asarray(problem.heights, float)
    for h in range(z.shape[0]):
        for n, l in zip(*np.nonzero(~conv[h])):
            ok = np.nonzero(conv[:, n, l])[0]
            if ok.size:
                z[h, n, l] = z[ok[np.argmin(np.abs(heights[ok] - heights[h]))], n, l]
    return np.asarray(z, problem.dtype)


def merge_rows(scores: Scores, rows) -> Scores:
    """One design's scores (batch of 1) from several scored rows of it: per problem, the best row
    (converged first, then lowest cost; else least violation)."""
    rows = np.asarray(rows)
    conv, cost, viol = scores.converged[rows], scores.cost[rows], scores.violation[rows]
    key = np.where(conv & np.isfinite(cost), cost, np.inf)
    best = np.where(conv.any(0), np.argmin(key, 0), np.argmin(np.where(np.isfinite(viol), viol, np.inf), 0))
    out = []
    for v in scores:
        v = np.asarray(v)[rows]
        if v.ndim >= 4:  # per problem (R, H, N, L, ...)
            ix = best.reshape(best.shape + (1,) * (v.ndim - 4))[None]
            out.append(np.take_along_axis(v, ix, 0))
        else:
            out.append(v[:1])
    return Scores(*out)


def score_designs(problem: Problem, designs: dict, batch: int | None = None) -> dict[str, Scores]:
    """Score named designs, each ``(pi, [starts (H, N, L, n_z), ...])`` (no start sets: the
    problem's :func:`warm_starts`): one row per start set (salted apart), merged per design
    (:func:`merge_rows`) into a :class:`Scores` of one row."""
    pis, starts, salts, groups = [], [], [], {}
    for name, (pi, sts) in designs.items():
        groups[name] = []
        for j, st in enumerate(sts or [warm_starts(problem)]):
            groups[name].append(len(pis))
            pis.append(np.asarray(pi, float))
            starts.append(st)
            salts.append(j)
    res = score(problem, np.stack(pis), np.stack(starts), np.asarray(salts), batch=batch)
    return {name: merge_rows(res, rows) for name, rows in groups.items()}


__all__ = [
    "Problem",
    "Scores",
    "build_problem",
    "design_keys",
    "make_problem",
    "merge_rows",
    "score_designs",
    "warm_starts",
    "nominal_postures",
    "posture_task",
    "reference_scores",
    "score",
    "score_traced",
    "scoring_program",
]
