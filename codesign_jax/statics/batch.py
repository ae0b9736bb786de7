"""Batched coupled statics over the grid designs x load heights x humans x load masses.

:func:`evaluate_grid` maps :func:`~codesign_jax.statics.evaluate.evaluate` with
one ``vmap`` over the flattened grid under one ``jit`` (each design is applied
once and gathered per grid point). Inputs are checked on the
host (shapes only, so the function stays differentiable w.r.t. designs and
postures). Postures are inputs: one per (design, height, human, mass) point,
or shared along an axis by giving that axis size 1.
"""

from __future__ import annotations

import functools
from collections.abc import Mapping, Sequence

import jax
import jax.numpy as jnp
import numpy as np

from ..design import DesignSpace
from ..model import Model
from ..precision import precise_jit
from .evaluate import METHODS, evaluate
from .result import StaticsResult
from .scene import Scene, SceneError

#: Order of the grid axes of postures and results.
GRID_AXES = ("design", "height", "human", "mass")


def with_load_mass(load: Model, mass) -> Model:
    """The load with total mass ``mass`` (kg): masses and inertias scaled, CoMs kept."""
    total = jnp.sum(load.params.mass, axis=-1)
    s = jnp.asarray(mass, load.params.mass.dtype) / total
    p = load.params
    return Model(load.topology, p.replace(mass=p.mass * s[..., None], inertia=p.inertia * s[..., None, None, None]))


def postures_for_heights(
    heights: Sequence[float], table: Mapping[float, Mapping[str, jax.Array]], tol: float = 1e-9
) -> dict[str, jax.Array]:
    """Stack per-height postures {height: {agent: (d, h, m, nq)}} along the height axis.

    Returns {agent: (d, len(heights), h, m, nq)}. Raises SceneError naming the
    first load height that has no posture.
    """
    keys = list(table)
    stacked: dict[str, list] = {}
    for h in heights:
        match = [k for k in keys if abs(float(k) - float(h)) <= tol]
        if not match:
            raise SceneError(
                f"load height {float(h):g} m has no posture (postures given for heights {sorted(float(k) for k in keys)})"
            )
        for agent, q in table[match[0]].items():
            stacked.setdefault(agent, []).append(jnp.asarray(q))
    return {a: jnp.stack(v, axis=1) for a, v in stacked.items()}


def _check_grid(scene, space, designs, humans, load, load_masses, heights, postures, names):
    robot, human, load_name = names
    agents = {a.name for a in scene.agents}
    for role, name, given in (("robot", robot, designs), ("human", human, humans), ("load", load_name, load)):
        if (name in agents) != (given is not None):
            state = "has" if name in agents else "has no"
            raise SceneError(
                f"the scene {state} agent '{name}' but {role} input {'is missing' if given is None else 'was given'}"
            )
    nd = nh = nm = 1
    if designs is not None:
        if space is None:
            raise SceneError("designs need a design space")
        if space.model.topology != scene.agent(robot).topology:
            raise SceneError(
                f"the design space's model '{space.model.topology.name}' does not have the topology of the scene's '{robot}'"
            )
        if np.ndim(designs) != 2 or np.shape(designs)[1] != space.size:
            raise SceneError(
                f"designs have shape {np.shape(designs)}, expected (num_designs, {space.size}) for parameters {space.names}"
            )
        nd = np.shape(designs)[0]
    if humans is not None:
        if humans.topology != scene.agent(human).topology:
            raise SceneError(f"the humans' topology '{humans.topology.name}' is not the scene's '{human}' topology")
        if len(humans.batch_shape) > 1:
            raise SceneError(
                f"humans must be one model or a stack along one axis, got batch shape {humans.batch_shape}"
            )
        nh = humans.batch_shape[0] if humans.batch_shape else 1
    if load is not None:
        if load.batch_shape:
            raise SceneError(
                f"the load must be one unbatched model (vary load_masses instead), got batch shape {load.batch_shape}"
            )
        if np.ndim(load_masses) != 1 or np.shape(load_masses)[0] < 1:
            raise SceneError(f"load_masses must be a 1-D array of masses (kg), got shape {np.shape(load_masses)}")
        nm = np.shape(load_masses)[0]
    elif load_masses is not None:
        raise SceneError("load_masses given but the scene has no load")
    if np.ndim(heights) != 1 or len(heights) < 1:
        raise SceneError(f"heights must be a 1-D sequence of load heights (m), got shape {np.shape(heights)}")
    nk = len(heights)
    sizes = (nd, nk, nh, nm)
    missing = sorted(agents - set(postures))
    extra = sorted(set(postures) - agents)
    if missing or extra:
        raise SceneError(
            f"postures given for {sorted(postures)}; the scene's agents are {sorted(agents)} (missing {missing}, unknown {extra})"
        )
    for a in scene.agents:
        shp = np.shape(postures[a.name])
        if len(shp) != 5 or shp[-1] != a.topology.nq:
            raise SceneError(
                f"postures['{a.name}'] has shape {shp}, expected (designs, heights, humans, masses, {a.topology.nq}) with size-1 axes shared"
            )
        if shp[1] != nk:
            lacking = [f"{float(h):g}" for h in list(heights)[shp[1] :]]
            hint = f": load height(s) {', '.join(lacking)} m have no posture" if lacking else ""
            raise SceneError(
                f"postures['{a.name}'] has {shp[1]} entries along the height axis but {nk} load heights were given{hint}"
            )
        for ax, (s, n) in enumerate(zip(shp[:4], sizes)):
            if s not in (1, n):
                raise SceneError(
                    f"postures['{a.name}'] has {s} entries along the {GRID_AXES[ax]} axis, expected {n} (or 1 to share)"
                )
    return sizes


def evaluate_grid(
    scene: Scene,
    *,
    postures: Mapping[str, jax.Array],
    heights: Sequence[float],
    design_space: DesignSpace | None = None,
    designs=None,
    humans: Model | None = None,
    load: Model | None = None,
    load_masses=None,
    robot: str = "robot",
    human: str = "human",
    load_name: str = "load",
    method: str = "fast",
    gravity=None,
    **options,
) -> StaticsResult:
    """Coupled statics on the grid (designs, heights, humans, load masses).

    Args:
        scene: e.g. :func:`~codesign_jax.statics.scenes.lifting_scene`.
        postures: {agent: (Nd|1, Nk, Nh|1, Nm|1, nq)} configurations; an axis
            of size 1 shares the posture along it. The height axis must have
            one entry per load height.
        heights: (Nk,) load heights (m) the postures were solved for.
        design_space: the robot's design space (``DesignSpace.apply`` builds each design).
        designs: (Nd, P) design vectors of the robot.
        humans: one human or a stack of humans of one topology (Nh,).
        load: the load model; ``load_masses`` (Nm,) its masses (kg).
        robot, human, load_name: agent names of the three roles in ``scene``.
        method: "fast" or "nlambda".
        gravity: (3,) gravity acceleration (m/s^2).
        **options: solver options (see :func:`~codesign_jax.statics.evaluate.evaluate`).

    Returns:
        A StaticsResult with batch shape (Nd, Nk, Nh, Nm) (size 1 for absent roles).

    Raises:
        SceneError: a load height without posture, mismatched batch shapes,
            inputs missing for a scene agent or given for an absent one.
    """
    if method not in METHODS:
        raise SceneError(f"unknown statics method '{method}' (known: {METHODS})")
    names = (robot, human, load_name)
    sizes = _check_grid(scene, design_space, designs, humans, load, load_masses, heights, postures, names)
    mapped = tuple((a.name, tuple(s == n for s, n in zip(np.shape(postures[a.name])[:4], sizes))) for a in scene.agents)
    # Axes shared by a posture (size 1 where the grid is longer) are squeezed and broadcast by vmap.
    qs = {}
    for name, mp in mapped:
        q = jnp.asarray(postures[name])
        qs[name] = q.reshape(tuple(s for s, m in zip(q.shape[:4], mp) if m) + q.shape[4:])
    if humans is not None and not humans.batch_shape:
        humans = Model(humans.topology, jax.tree_util.tree_map(lambda x: x[None], humans.params))
    dtype = jnp.result_type(*[x for x in (designs, load_masses) if x is not None] or [jnp.zeros(())])
    g = None if gravity is None else jnp.asarray(gravity, dtype)
    core = _grid_function(scene, design_space, names, method, mapped, tuple(sorted(options.items())), g is None)
    return core(
        None if designs is None else jnp.asarray(designs),
        None if humans is None else humans.params,
        load,
        None if load_masses is None else jnp.asarray(load_masses),
        qs,
        g,
        tuple(jnp.arange(n) for n in sizes),
    )


@functools.lru_cache(maxsize=64)
def _grid_function(scene, space, names, method, mapped, options, no_gravity):
    robot, human, load_name = names
    options = dict(options)
    mapped = dict(mapped)

    def one(rp, hp, load, mass, q, gravity):
        models = {}
        for a in scene.agents:
            if a.name == robot:
                models[a.name] = Model(a.topology, rp)
            elif a.name == human:
                models[a.name] = Model(a.topology, hp)
            elif a.name == load_name:
                models[a.name] = with_load_mass(load, mass)
        return evaluate(scene, models, q, method=method, gravity=None if no_gravity else gravity, **options)

    def core(designs, hparams, load, masses, qs, gravity, ids):
        sizes = tuple(len(i) for i in ids)
        total = int(np.prod(sizes))
        # One flat vmap over the grid: each design is applied once, then gathered per point.
        # (Nested vmaps with shared axes hit an XLA CPU layout bug in batched dots.)
        rparams = None if designs is None else jax.vmap(space.apply)(designs)
        grid_idx = [g.reshape(-1) for g in jnp.meshgrid(*ids, indexing="ij")]
        flat_q = {}
        for name, mp in mapped.items():
            q = qs[name]
            full = q.reshape(tuple(n if m else 1 for n, m in zip(sizes, mp)) + q.shape[-1:])
            flat_q[name] = jnp.broadcast_to(full, sizes + q.shape[-1:]).reshape(total, q.shape[-1])

        def point(i_d, i_h, i_m, q):
            take = lambda tree, i: None if tree is None else jax.tree_util.tree_map(lambda x: x[i], tree)  # noqa: E731
            mass = None if masses is None else masses[i_m]
            return one(take(rparams, i_d), take(hparams, i_h), load, mass, q, gravity)

        out = jax.vmap(point)(grid_idx[0], grid_idx[2], grid_idx[3], flat_q)
        return jax.tree_util.tree_map(lambda x: x.reshape(sizes + x.shape[1:]), out)

    return precise_jit(core)
