"""Sweep configuration: typed, frozen dataclasses read from TOML, with errors that name the key.

A configuration has six tables: ``[design]`` (which design parameters vary and
their bounds), ``[sampler]`` (how candidates are drawn), ``[humans]``
(reference subjects and/or a generated population), ``[task]`` (what is
evaluated: heights, loads, objectives, aggregation, weights), ``[solver]``
(posture solver settings) and ``[run]`` (name, chunk size, seed, output
folder, precision). ``docs/sweeps.md`` lists every key.

Every error is a :class:`~codesign_jax.errors.ConfigError` whose message starts
with the key path (``design.bounds.thigh``) and, where it can be found, the line.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import re
import tomllib
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from ._config_reader import _REQUIRED, _Context, _Reader
from .errors import ConfigError

SAMPLERS = ("grid", "uniform", "sobol", "latin")
#: Samplers whose first rows do not depend on sampler.n (a larger n extends a sweep; grid and latin redraw).
PREFIX_SAMPLERS = ("uniform", "sobol")
TASKS = ("screen", "lifting", "ergonomics")
AGGREGATIONS = ("mean", "worst")
PRECISIONS = ("float32", "float64")
#: Setup choices of the ergonomics profile (codesign_jax.tasks.ergonomics_setup), by key.
ERGONOMICS_CHOICES = {
    "effort": ("torque", "strength", "discomfort"),
    "load": ("none", "box", "bar"),
    "hands": ("height", "separation"),
    "grasp": ("hand_com", "wrist"),
    "height_reference": ("sole", "origin"),
    "joint_limits": ("urdf", "paper"),
    "start": ("nominal", "paper"),
    "search": ("global", "local"),
}
ERGONOMICS_PRESETS = ("default", "paper")
#: Human effort models of ``task.effort`` (codesign_jax.tasks.effort.EFFORT_MODELS).
EFFORT_MODELS = ERGONOMICS_CHOICES["effort"]


def design_space_names(space: str, densities: bool = False) -> tuple[str, ...]:
    """Design-vector names of a named design space (``"stickbot"``: the paper's 8 multipliers)."""
    if space != "stickbot":
        raise ConfigError(f"design.space: unknown design space '{space}' (known: stickbot)")
    from .robots.stickbot import PAPER_DESIGN_GROUPS

    names = tuple(g.name for g in PAPER_DESIGN_GROUPS)
    return names + tuple(f"{n}_density" for n in names) if densities else names


@dataclasses.dataclass(frozen=True)
class DesignConfig:
    """Which design parameters vary (with bounds) and the fixed values of the others."""

    space: str
    names: tuple[str, ...]  # the full design vector, in order
    parameters: tuple[str, ...]  # the varying ones, in sampling order
    bounds: tuple[tuple[float, float], ...]  # per varying parameter
    fixed: tuple[tuple[str, float], ...]  # every other parameter and its value
    densities: bool

    @property
    def dim(self) -> int:
        return len(self.parameters)


@dataclasses.dataclass(frozen=True)
class SamplerConfig:
    kind: str
    n: int  # number of candidates (for grid: the product of points)
    points: tuple[int, ...]  # grid points per varying parameter (empty for random kinds)
    seed: int
    scramble: bool


@dataclasses.dataclass(frozen=True)
class PopulationConfig:
    count: int
    height: tuple[float, float]  # m
    mass: tuple[float, float]  # kg
    seed: int


@dataclasses.dataclass(frozen=True)
class HumansConfig:
    subjects: tuple[int, ...]  # reference subjects 1..8
    population: PopulationConfig | None
    generated: tuple[int, ...] = ()  # generated humans of the reference subjects' (height, mass)

    @property
    def count(self) -> int:
        return len(self.subjects) + len(self.generated) + (self.population.count if self.population else 0)


@dataclasses.dataclass(frozen=True)
class TaskConfig:
    kind: str
    heights: tuple[float, ...]  # m, load (box) heights
    load_masses: tuple[float, ...]  # kg
    objectives: tuple[str, ...]  # metric columns (default Pareto objectives)
    maximize: tuple[str, ...]  # those of the objectives that are maximized
    aggregation_humans: str
    aggregation_heights: str
    weights: tuple[float, float, float]  # W1 (robot torque), W2 (human torque), W3 (1 / z_com0)
    #: The human's effort model of the lifting posture (codesign_jax.tasks.effort): one of EFFORT_MODELS.
    effort: str = "torque"
    #: Independent restart sets (seed sets) of the first ``noise_candidates`` candidates whose spread is the
    #: noise floor a lifting sweep's summary sets against the spread across candidates (0: not measured).
    noise_seeds: int = 3
    noise_candidates: int = 4


@dataclasses.dataclass(frozen=True)
class SolverConfig:
    outer_iterations: int
    inner_iterations: int
    restarts: int
    tol: float
    broyden: bool = False
    jacobian_every: int = 1


@dataclasses.dataclass(frozen=True)
class RunConfig:
    name: str
    chunk_size: int
    seed: int
    output: str
    precision: str


@dataclasses.dataclass(frozen=True)
class ErgonomicsConfig:
    """``[ergonomics]``: a setup preset and the keys set over it (``(key, value)`` pairs)."""

    preset: str = "default"
    settings: tuple[tuple[str, Any], ...] = ()


@dataclasses.dataclass(frozen=True)
class SweepConfig:
    """A whole sweep configuration (see :func:`load_config`)."""

    design: DesignConfig
    sampler: SamplerConfig
    humans: HumansConfig
    task: TaskConfig
    solver: SolverConfig
    run: RunConfig
    source: str | None = dataclasses.field(default=None, compare=False)
    ergonomics: ErgonomicsConfig = ErgonomicsConfig()

    def to_dict(self) -> dict[str, Any]:
        """Plain nested dict (defaults filled in) that :func:`parse_config` reads back to an equal config."""
        d, s, h, t = self.design, self.sampler, self.humans, self.task
        humans: dict[str, Any] = {"subjects": list(h.subjects)}
        if h.generated:  # only when given, so that older configurations keep their hash
            humans["generated"] = list(h.generated)
        if h.population:
            p = h.population
            humans["population"] = {"count": p.count, "height": list(p.height), "mass": list(p.mass), "seed": p.seed}
        sampler: dict[str, Any] = {"kind": s.kind, "seed": s.seed}
        if s.kind == "grid":
            sampler["points"] = dict(zip(d.parameters, s.points))
        else:
            sampler["n"] = s.n
        if s.kind == "sobol":
            sampler["scramble"] = s.scramble
        out = {
            "design": {
                "space": d.space,
                "parameters": list(d.parameters),
                "bounds": {k: list(b) for k, b in zip(d.parameters, d.bounds)},
                "fixed": dict(d.fixed),
                "densities": d.densities,
            },
            "sampler": sampler,
            "humans": humans,
            "task": {
                "kind": t.kind,
                "heights": list(t.heights),
                "load_masses": list(t.load_masses),
                "objectives": list(t.objectives),
                "maximize": list(t.maximize),
                "aggregation": {"humans": t.aggregation_humans, "heights": t.aggregation_heights},
                "weights": dict(zip(("W1", "W2", "W3"), t.weights)),
            },
            "solver": dataclasses.asdict(self.solver),
            "run": dataclasses.asdict(self.run),
        }
        if t.effort != "torque":  # only when not the default, so that older configurations keep their hash
            out["task"]["effort"] = t.effort
        for key, default in (("noise_seeds", 3), ("noise_candidates", 4)):  # the same
            if getattr(t, key) != default:
                out["task"][key] = getattr(t, key)
        if self.ergonomics != ErgonomicsConfig():  # only when set, so that older configurations keep their hash
            out["ergonomics"] = {"preset": self.ergonomics.preset, **dict(self.ergonomics.settings)}
        return out

    def hash(self) -> str:
        """Stable hash of everything that changes the result rows.

        ``run.name``, ``run.output`` and ``run.chunk_size`` are left out: they
        say where and in which pieces rows are computed, not what they contain.
        """
        return hashlib.sha256(self._hashed_json().encode()).hexdigest()[:16]

    def _hashed_json(self) -> str:
        d = self.to_dict()
        d["run"] = {k: v for k, v in d["run"].items() if k not in ("name", "output", "chunk_size")}
        # Keys added to the format later count only when set away from their default, so that
        # results written before they existed keep their hash (and stay resumable).
        for table, key, default in _LATER_KEYS:
            if d[table].get(key) == default:
                del d[table][key]
        return json.dumps(d, sort_keys=True, separators=(",", ":"))

    def rows_hash(self) -> str:
        """Hash of what the row of a given candidate id depends on: :meth:`hash` without ``sampler.n``
        where the sampler's first rows do not depend on n (``PREFIX_SAMPLERS``).

        Two configurations with the same rows hash give identical rows for the ids both hold, so a
        folder of one is extended (not replaced) by the other.
        """
        d = json.loads(self._hashed_json())
        if self.sampler.kind in PREFIX_SAMPLERS:
            d["sampler"].pop("n", None)
        text = json.dumps(d, sort_keys=True, separators=(",", ":"))
        return hashlib.sha256(b"rows:" + text.encode()).hexdigest()[:16]

    def replace_run(self, **changes) -> SweepConfig:
        return dataclasses.replace(self, run=dataclasses.replace(self.run, **changes))

    @property
    def output_dir(self) -> Path:
        return Path(self.run.output) / self.run.name


#: (table, key, default) of configuration keys added after results were first written.
_LATER_KEYS = (("solver", "broyden", False), ("solver", "jacobian_every", 1))


def _design(r: _Reader, ctx: _Context) -> DesignConfig:
    space = r.get("space", "str", "stickbot")
    densities = r.get("densities", "bool", False)
    try:
        names = design_space_names(space, densities)
    except ConfigError as e:
        ctx.fail(r.key("space"), str(e).split(": ", 1)[1])
    params = r.get("parameters", "strs", names)
    for p in params:
        if p not in names:
            ctx.fail(r.key("parameters"), f"unknown design parameter '{p}' (known: {', '.join(names)})")
    if len(set(params)) != len(params):
        ctx.fail(r.key("parameters"), f"lists a parameter twice: {list(params)}")
    default_lengths = ctx.bounds(r.key("default_bounds"), r.get("default_bounds", "pair", (0.6, 1.8)))
    default_dens = ctx.bounds(r.key("density_bounds"), r.get("density_bounds", "pair", (0.5, 2.0)))
    bt = r.table("bounds")
    bounds = []
    for p in params:
        default = default_dens if p.endswith("_density") else default_lengths
        bounds.append(ctx.bounds(bt.key(p), bt.get(p, "pair", default)))
    for k in bt.data:
        if k not in names:
            ctx.fail(bt.key(k), f"unknown design parameter '{k}' (known: {', '.join(names)})")
        if k not in params:
            ctx.fail(bt.key(k), f"'{k}' has bounds but is not in design.parameters")
    ft = r.table("fixed")
    fixed = []
    for k in ft.data:
        if k not in names:
            ctx.fail(ft.key(k), f"unknown design parameter '{k}' (known: {', '.join(names)})")
        if k in params:
            ctx.fail(ft.key(k), f"'{k}' is both varying (design.parameters) and fixed")
    for n in names:
        if n not in params:
            v = ft.get(n, "float", 1.0)
            if v <= 0:
                ctx.fail(ft.key(n), f"must be positive, got {v}")
            fixed.append((n, v))
    r.finish()
    return DesignConfig(space, names, tuple(params), tuple(bounds), tuple(fixed), densities)


def _sampler(r: _Reader, ctx: _Context, design: DesignConfig, run_seed: int) -> SamplerConfig:
    kind = ctx.choice(r.key("kind"), r.get("kind", "str", "uniform"), SAMPLERS)
    seed = r.get("seed", "int", run_seed)
    scramble = r.get("scramble", "bool", True) if kind == "sobol" else True
    if kind == "grid":
        if r.has("n"):
            ctx.fail(r.key("n"), "a grid sampler takes sampler.points (per axis), not n")
        raw = r.get("points", "any", 1 if design.dim == 0 else _REQUIRED)
        if isinstance(raw, int) and not isinstance(raw, bool):
            points = [raw] * design.dim
        elif isinstance(raw, Mapping):
            pt = _Reader(raw, r.key("points"), ctx)
            points = [pt.get(p, "int") for p in design.parameters]
            pt.finish()
        else:
            ctx.fail(r.key("points"), f"must be an integer or a table {{parameter = points}}, got {raw!r}")
        for p, k in zip(design.parameters, points):
            if k < 1:
                ctx.fail(r.key("points"), f"'{p}': points per axis must be >= 1, got {k}")
        n = 1
        for k in points:
            n *= k
        r.finish()
        return SamplerConfig(kind, n, tuple(points), seed, scramble)
    if r.has("points"):
        ctx.fail(r.key("points"), f"sampler.points is for the grid sampler; kind '{kind}' takes sampler.n")
    if design.dim == 0:
        ctx.fail(
            r.key("kind"),
            "with no varying design parameters (design.parameters = []) use kind = 'grid' (one candidate)",
        )
    n = r.get("n", "int")
    if n < 1:
        ctx.fail(r.key("n"), f"must be >= 1, got {n}")
    r.finish()
    return SamplerConfig(kind, n, (), seed, scramble)


def _subject(ctx: _Context, path: str, v: Any) -> int:
    if isinstance(v, str) and re.fullmatch(r"(humanSubject)?0?[1-8]", v):
        return int(v[-1])
    if isinstance(v, int) and not isinstance(v, bool) and 1 <= v <= 8:
        return v
    ctx.fail(path, f"reference subjects are 1..8 (or '01'..'08'), got {v!r}")


def _humans(r: _Reader, ctx: _Context, run_seed: int) -> HumansConfig:
    raw = r.get("subjects", "any", [])
    if not isinstance(raw, list):
        ctx.fail(r.key("subjects"), f"must be a list of subject numbers, got {raw!r}")
    subjects = tuple(_subject(ctx, f"{r.key('subjects')}[{i}]", v) for i, v in enumerate(raw))
    if len(set(subjects)) != len(subjects):
        ctx.fail(r.key("subjects"), f"lists a subject twice: {list(subjects)}")
    raw = r.get("generated", "any", [])
    if not isinstance(raw, list):
        ctx.fail(r.key("generated"), f"must be a list of subject numbers, got {raw!r}")
    generated = tuple(_subject(ctx, f"{r.key('generated')}[{i}]", v) for i, v in enumerate(raw))
    if len(set(generated)) != len(generated):
        ctx.fail(r.key("generated"), f"lists a subject twice: {list(generated)}")
    population = None
    if r.has("population"):
        pr = r.table("population")
        count = pr.get("count", "int")
        if count < 1:
            ctx.fail(pr.key("count"), f"must be >= 1, got {count}")
        height = ctx.bounds(pr.key("height"), pr.get("height", "pair"))
        mass = ctx.bounds(pr.key("mass"), pr.get("mass", "pair"))
        if not 0.5 <= height[0] <= height[1] <= 2.5:
            ctx.fail(pr.key("height"), f"human heights are in metres within [0.5, 2.5], got {list(height)}")
        population = PopulationConfig(count, height, mass, pr.get("seed", "int", run_seed))
        pr.finish()
    r.finish()
    return HumansConfig(subjects, population, generated)


def _heights(r: _Reader, ctx: _Context) -> tuple[float, ...]:
    raw = r.get("heights", "any", [])
    if isinstance(raw, Mapping):
        hr = _Reader(raw, r.key("heights"), ctx)
        start, stop, step = hr.get("start", "float"), hr.get("stop", "float"), hr.get("step", "float")
        hr.finish()
        if step <= 0 or stop < start:
            ctx.fail(r.key("heights"), f"needs start <= stop and step > 0, got start={start}, stop={stop}, step={step}")
        count = int(round((stop - start) / step)) + 1
        heights = tuple(round(start + i * step, 10) for i in range(count))
    else:
        heights = ctx.check(r.key("heights"), raw, "floats")
    for h in heights:
        if h <= 0:
            ctx.fail(r.key("heights"), f"heights must be positive (m), got {h}")
    return heights


def _task(r: _Reader, ctx: _Context) -> TaskConfig:
    kind = ctx.choice(r.key("kind"), r.get("kind", "str", "screen"), TASKS)
    heights = _heights(r, ctx)
    masses = r.get("load_masses", "floats", (5.0,))
    if any(m < 0 for m in masses):
        ctx.fail(r.key("load_masses"), f"load masses must be >= 0 kg, got {list(masses)}")
    default_obj = ("gravity_torque_norm", "z_com0") if kind == "screen" else ("cost",)
    objectives = r.get("objectives", "strs", default_obj)
    maximize = r.get("maximize", "strs", ("z_com0",) if kind == "screen" and "objectives" not in r.data else ())
    for m in maximize:
        if m not in objectives:
            ctx.fail(r.key("maximize"), f"'{m}' is not one of task.objectives {list(objectives)}")
    agg = r.get("aggregation", "any", "worst")
    if isinstance(agg, str):
        agg_h = agg_z = ctx.choice(r.key("aggregation"), agg, AGGREGATIONS)
    elif isinstance(agg, Mapping):
        ar = _Reader(agg, r.key("aggregation"), ctx)
        agg_h = ctx.choice(ar.key("humans"), ar.get("humans", "str", "worst"), AGGREGATIONS)
        agg_z = ctx.choice(ar.key("heights"), ar.get("heights", "str", "worst"), AGGREGATIONS)
        ar.finish()
    else:
        ctx.fail(r.key("aggregation"), f"must be 'mean', 'worst' or a table {{humans, heights}}, got {agg!r}")
    wr = r.table("weights")
    weights = tuple(wr.get(k, "float", d) for k, d in (("W1", 1e5), ("W2", 1e10), ("W3", 1.0)))
    for k, w in zip(("W1", "W2", "W3"), weights):
        if w < 0:
            ctx.fail(wr.key(k), f"weights must be >= 0, got {w}")
    wr.finish()
    effort = ctx.choice(r.key("effort"), r.get("effort", "str", "torque"), EFFORT_MODELS)
    noise_seeds = r.get("noise_seeds", "int", 3)
    if noise_seeds < 0 or noise_seeds == 1:
        ctx.fail(r.key("noise_seeds"), f"0 (no noise floor) or >= 2 seed sets, got {noise_seeds}")
    noise_candidates = r.get("noise_candidates", "int", 4)
    if noise_candidates < 1:
        ctx.fail(r.key("noise_candidates"), f"must be >= 1, got {noise_candidates}")
    r.finish()  # unknown keys first: a misspelt 'heights' is reported as such
    if kind != "screen" and not heights:
        ctx.fail(r.key("heights"), f"task kind '{kind}' needs load heights")
    if effort != "torque" and kind != "lifting":
        ctx.fail(
            r.key("effort"),
            f"task.effort is for task kind 'lifting' (the ergonomics profile: [ergonomics] effort), got kind '{kind}'",
        )
    return TaskConfig(
        kind, heights, masses, objectives, maximize, agg_h, agg_z, weights, effort, noise_seeds, noise_candidates
    )


def _solver(r: _Reader, ctx: _Context) -> SolverConfig:
    vals = {}
    for k, d in (("outer_iterations", 20), ("inner_iterations", 50), ("restarts", 1)):
        vals[k] = r.get(k, "int", d)
        if vals[k] < 1:
            ctx.fail(r.key(k), f"must be >= 1, got {vals[k]}")
    tol = r.get("tol", "float", 1e-6)
    if tol <= 0:
        ctx.fail(r.key("tol"), f"must be > 0, got {tol}")
    broyden = r.get("broyden", "bool", False)
    every = r.get("jacobian_every", "int", 1)
    if every < 1:
        ctx.fail(r.key("jacobian_every"), f"must be >= 1, got {every}")
    if every > 1 and not broyden:
        ctx.fail(r.key("jacobian_every"), "needs broyden = true (exact steps evaluate the Jacobian at every step)")
    r.finish()
    return SolverConfig(tol=tol, broyden=broyden, jacobian_every=every, **vals)


def _ergonomics(r: _Reader, ctx: _Context) -> ErgonomicsConfig:
    preset = ctx.choice(r.key("preset"), r.get("preset", "str", "default"), ERGONOMICS_PRESETS)
    settings = []
    for key, choices in ERGONOMICS_CHOICES.items():
        if key in r.data:
            settings.append((key, ctx.choice(r.key(key), r.get(key, "str"), choices)))
    for key in ("gravity", "hand_separation"):
        if key in r.data:
            v = r.get(key, "float")
            if not v > 0:
                ctx.fail(r.key(key), f"must be > 0, got {v}")
            settings.append((key, v))
    r.finish()
    return ErgonomicsConfig(preset, tuple(settings))


def _run(r: _Reader, ctx: _Context) -> RunConfig:
    name = r.get("name", "str")
    if not re.fullmatch(r"[A-Za-z0-9_.-]+", name) or name in (".", ".."):
        ctx.fail(r.key("name"), f"must be a folder name of letters, digits, '_', '-', '.', got '{name}'")
    chunk = r.get("chunk_size", "int", 256)
    if chunk < 1:
        ctx.fail(r.key("chunk_size"), f"must be >= 1, got {chunk}")
    seed = r.get("seed", "int", 0)
    output = r.get("output", "str", "results")
    precision = ctx.choice(r.key("precision"), r.get("precision", "str", "float32"), PRECISIONS)
    r.finish()
    return RunConfig(name, chunk, seed, output, precision)


def parse_config(data: Mapping[str, Any], *, text: str | None = None, source: str | None = None) -> SweepConfig:
    """A :class:`SweepConfig` from a nested dict (as read from TOML, or from ``to_dict``)."""
    ctx = _Context(text, source)
    top = _Reader(data, "", ctx)
    run = _run(top.table("run", required=True), ctx)
    design = _design(top.table("design"), ctx)
    sampler = _sampler(top.table("sampler", required=True), ctx, design, run.seed)
    humans = _humans(top.table("humans"), ctx, run.seed)
    task = _task(top.table("task"), ctx)
    solver = _solver(top.table("solver"), ctx)
    ergonomics = _ergonomics(top.table("ergonomics"), ctx)
    top.finish()
    if task.kind != "screen" and humans.count == 0:
        ctx.fail(
            "humans",
            f"task kind '{task.kind}' needs humans: give humans.subjects, humans.generated or a [humans.population] table",
        )
    return SweepConfig(design, sampler, humans, task, solver, run, source, ergonomics)


def loads_config(text: str, source: str | None = None) -> SweepConfig:
    """Parse TOML text (``source`` names it in error messages)."""
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as e:
        raise ConfigError(f"{source + ': ' if source else ''}not valid TOML: {e}") from None
    return parse_config(data, text=text, source=source)


def load_config(path: str | Path) -> SweepConfig:
    """Read a sweep configuration file.

    Raises:
        ConfigError: missing file, TOML syntax error (with its line), unknown
            keys, wrong types, bad bounds or missing humans, naming the key path.
    """
    path = Path(path)
    try:
        text = path.read_text()
    except OSError as e:
        raise ConfigError(f"{path}: cannot read the configuration: {e.strerror}") from None
    return loads_config(text, source=str(path))
