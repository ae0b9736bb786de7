"""The human's own lifting postures along the motion: least effort, continuous in load height and carried mass.

The human's posture at each instant is its least-effort posture (the chosen
effort model of :mod:`codesign_jax.tasks.effort`: the paper's ``sum tau^2``,
``strength`` or ``discomfort``) for holding, with both hands gripping the
human-side handles, a level box at the current load height whose weight is
what the human carries: the whole box (and payload) alone, its share with the
robot. These postures are solved once on a grid of load heights x carried
masses and interpolated bilinearly.

The grid is solved by **continuation**: restarts at the lowest height and the
box's own mass pick a posture; every carried mass at that height starts from
it, and every next height from the one below. Each
node is then a local optimum on one continuous branch, so interpolating
between nodes gives postures that still hold the handles (the interpolation's
constraint residual is measured by :func:`interpolation_violation`).
Independent solves per node, as before, land in different local optima at
neighbouring heights: halfway between two such nodes the interpolated posture
had its hands up to 0.8 m off the handles and an L5-S1 torque swinging from
+12 to -65 N m, and these swings, not the collaboration, set the peaks.
"""

from __future__ import annotations

import dataclasses
import functools
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from ..model import Model
from ..optim.least_squares import SolverSettings, best_of, solve
from ..precision import precise_jit
from ..tasks.effort import EFFORT_MODELS
from ..tasks.lifting import LiftingWeights, PostureData, lifting_task, nominal_posture
from ..tasks.posture import posture_to_q
from ..tasks.posture_solve import posture_starts
from .plan import CollabError, model_signature

#: Settings of each posture solve on the grid (continuation starts near the answer).
GRID_SETTINGS = SolverSettings(outer_iterations=10, inner_iterations=12)
#: Weight of the proximal rows ``sqrt(w) (z - z_neighbour)`` of a continuation solve, in the task's residual
#: units (torques over 100 N m): moving 1 rad costs as much as 1 N m of torque at one joint. The effort is
#: nearly flat in some directions (the feet's yaw, the wrists' roll), where an unanchored warm-started
#: solve wandered up to 1.3 rad between neighbouring nodes; the anchor keeps the branch continuous and
#: shifts the effort optimum by a negligible amount.
PROXIMAL_WEIGHT = 1e-4


@dataclasses.dataclass(frozen=True)
class PostureGrid:
    """Where the human's postures are solved (hashable).

    Attributes:
        step: load-height spacing of the grid (m).
        margin: grid extent beyond the lowest and highest load height of the motions (m).
        mass_step: carried-mass spacing (kg); the masses run from ``mass_step`` to ``mass_factor``
            times the heaviest box (with payload); a lighter carried load takes the lightest node's
            posture (a weightless box leaves the hands' grip forces undetermined).
        mass_factor: headroom above the heaviest box (the human pulls harder while the robot lags).
        effort: the human's effort model (:data:`~codesign_jax.tasks.effort.EFFORT_MODELS`).

    The first node is solved from one start per carried mass (the grid's lanes).
    """

    step: float = 0.02
    margin: float = 0.04
    mass_step: float = 1.0
    mass_factor: float = 1.4
    effort: str = "torque"

    def __post_init__(self) -> None:
        if not (self.step > 0 and self.margin >= 0 and self.mass_step > 0 and self.mass_factor >= 1):
            raise CollabError("PostureGrid needs step > 0, margin >= 0, mass_step > 0 and mass_factor >= 1")
        if self.effort not in EFFORT_MODELS:
            raise CollabError(f"unknown effort model '{self.effort}'; choose one of {', '.join(EFFORT_MODELS)}")

    def heights(self, low: float, high: float) -> np.ndarray:
        """(G,) load heights covering [low - margin, high + margin] (m)."""
        n = int(np.ceil((high - low + 2 * self.margin) / self.step - 1e-9)) + 1
        return np.round(low - self.margin + self.step * np.arange(max(n, 2)), 9)

    def masses(self, heaviest: float) -> np.ndarray:
        """(M,) carried masses from ``mass_step`` to ``mass_factor * heaviest`` (kg)."""
        n = int(np.ceil(self.mass_factor * heaviest / self.mass_step - 1e-9))
        return self.mass_step * np.arange(1, max(n, 2) + 1)


class HumanPostures(NamedTuple):
    """Least-effort human postures on a grid (arrays; a leading axis when several humans are stacked).

    Attributes:
        heights: (G,) load heights (m, increasing); masses: (M,) carried masses (kg, increasing);
        z: (M, G, n) posture vectors; converged: (M, G) bool; violation: (M, G) constraint residual;
        quat0: (4,) the human's reference base orientation.
    """

    heights: jax.Array
    masses: jax.Array
    z: jax.Array
    converged: jax.Array
    violation: jax.Array
    quat0: jax.Array


_TASKS: dict = {}


def human_task(human: Model, load: Model, effort: str = "torque"):
    """The human-only lifting task (6D grips on the human-side handles, the human's effort only), one per structure."""
    key = (model_signature(human), model_signature(load), effort)
    if key not in _TASKS:
        w = LiftingWeights(robot=0.0, human=1.0, com=0.0)
        _TASKS[key] = lifting_task(None, human, load, weights=w, hand_dim=6, effort=effort)
    return _TASKS[key]


def load_with_mass(load: Model, mass) -> Model:
    """The load with its total mass set to ``mass`` (kg, traced): masses and inertias scaled alike."""
    m0 = jnp.sum(load.params.mass)
    s = jnp.asarray(mass, load.params.mass.dtype) / m0
    return load.replace_params(mass=load.params.mass * s, inertia=load.params.inertia * s)


def human_postures(
    humans: Model,
    load: Model,
    heights,
    masses,
    *,
    effort: str = "torque",
    key: jax.Array | None = None,
    settings: SolverSettings = GRID_SETTINGS,
    max_violation: float = 1e-3,
) -> HumanPostures:
    """Least-effort postures of each human (stacked ``humans``, leading axis H) on heights x masses.

    A node whose solve stopped short of the solver's tolerance (``converged`` False) is kept when its
    constraint residual is below ``max_violation`` (m): the rollouts project every interpolated posture
    onto the constraints anyway (:func:`human_configuration`), the node only has to be near them.

    Returns HumanPostures with a leading (H,) axis.

    Raises:
        CollabError: heights or masses not increasing, or a node off its constraints by more than
            ``max_violation`` (out of the human's reach).
    """
    hs, ms = np.asarray(heights, float), np.asarray(masses, float)
    for name, a in (("heights", hs), ("masses", ms)):
        if a.ndim != 1 or a.size < 2 or np.any(np.diff(a) <= 0):
            raise CollabError(f"human posture {name} must be >= 2 increasing values, got {a}")
    if np.any(ms <= 0):
        raise CollabError(f"carried masses must be > 0, got {ms}")
    if humans.batch_shape == ():
        humans = jax.tree_util.tree_map(lambda x: x[None], humans)
    task = human_task(humans, load, effort)
    key = jax.random.PRNGKey(1) if key is None else key
    dtype = humans.params.mass.dtype
    m_ref = float(np.sum(np.asarray(load.params.mass)))
    ref = int(np.argmin(np.abs(ms - m_ref)))
    z, viol, conv = _solve_grid(task, humans, load, jnp.asarray(hs, dtype), jnp.asarray(ms, dtype), key, ref, settings)
    bad = np.asarray(viol) > max_violation
    if bad.any():
        _, m, g = np.nonzero(bad)
        where = sorted({(float(hs[gi]), float(ms[mi])) for mi, gi in zip(m, g)})[:6]
        raise CollabError(
            f"human lifting posture off its constraints by more than {max_violation:g} at (load height m, carried kg) "
            f"{where}: the grid's range is outside the human's reach"
        )
    H = humans.batch_shape[0]
    tile = lambda a: jnp.broadcast_to(jnp.asarray(a, dtype), (H,) + np.shape(a))  # noqa: E731
    quat0 = tile(task.quat0[0])
    return HumanPostures(tile(hs), tile(ms), z, conv, viol, quat0)


@functools.partial(precise_jit, static_argnames=("task", "ref", "settings"))
def _solve_grid(task, humans, load, hs, ms, key, ref: int, settings: SolverSettings):
    """(z (H, M, G, n), violation (H, M, G), converged (H, M, G)) by continuation (see the module docstring).

    One scan over G + 1 steps of one batched solve of M x H lanes (mass-major), so the solver is traced
    once: step 0 solves the lowest height at the box's own mass from M perturbed starts per human and
    hands each human's best to all of its lanes; step 1 solves each lane's mass at the lowest height;
    step k > 1 the next height. Every solve starts from, and is anchored at, the lane's previous posture.
    """
    H, M = humans.batch_shape[0], ms.shape[0]
    lane_h, lane_m = jnp.tile(jnp.arange(H), M), jnp.repeat(jnp.arange(M), H)  # (M*H,)
    human_i = lambda i: jax.tree_util.tree_map(lambda x: x[i], humans)  # noqa: E731

    def starts(i, k):
        d = PostureData(None, human_i(i), load_with_mass(load, ms[ref]), hs[0])
        return posture_starts(task, d, k, M, 0.3, nominal_posture(task, d))  # (M, n): one start per lane

    z0 = jax.vmap(starts)(jnp.arange(H), jax.random.split(key, H))  # (H, M, n)
    z0 = jnp.moveaxis(z0, 0, 1).reshape(M * H, -1)
    heights = jnp.concatenate([hs[:1], hs])  # step inputs: (G + 1,)
    lane_mass = jnp.concatenate([jnp.full((1, M * H), ms[ref]), jnp.broadcast_to(ms[lane_m], (hs.shape[0], M * H))])
    first = jnp.arange(hs.shape[0] + 1) == 0

    def body(z, step):
        h, masses, pick = step
        r = jax.vmap(
            lambda i, m, s: proximal_solve(task, PostureData(None, human_i(i), load_with_mass(load, m), h), s, settings)
        )(lane_h, masses, z)
        best = best_of(jax.tree_util.tree_map(lambda a: a.reshape((M, H) + a.shape[1:]), r), 0)  # (H, ...)
        z_next = jnp.where(pick, jnp.tile(best.x, (M, 1)), r.x)
        return z_next, (r.x, r.violation, r.converged)

    _, (zs, vs, cs) = jax.lax.scan(body, z0, (heights, lane_mass, first))

    def grid(a):  # (G + 1, M*H, ...) -> (H, M, G, ...) without step 0
        a = a[1:].reshape((hs.shape[0], M, H) + a.shape[2:])
        return jnp.moveaxis(a, (0, 1, 2), (2, 1, 0))

    return grid(zs), grid(vs), grid(cs)


def proximal_solve(task, data: PostureData, anchor: jax.Array, settings: SolverSettings):
    """The posture problem plus rows ``sqrt(PROXIMAL_WEIGHT) (z - anchor)``, solved from ``anchor``."""
    w = jnp.sqrt(jnp.asarray(PROXIMAL_WEIGHT, anchor.dtype))
    eye = w * jnp.eye(anchor.shape[0], dtype=anchor.dtype)

    def jac(z, args):
        d, a = args
        r, c, Jr, Jc = task.residual_jacobian(z, d)
        return jnp.concatenate([r, w * (z - a)]), c, jnp.concatenate([Jr, eye]), Jc

    def fun(z, args):
        r, c = task.residual_and_constraint(z, args[0])
        return jnp.concatenate([r, w * (z - args[1])]), c

    lo, hi = jnp.asarray(task.lower, anchor.dtype), jnp.asarray(task.upper, anchor.dtype)
    return solve(fun, None, anchor, lo, hi, (data, anchor), settings, jacobian=jac)


def _bracket(grid: jax.Array, x: jax.Array):
    """Lower index and weight of ``x`` in an increasing grid (clamped to its ends)."""
    i = jnp.clip(jnp.searchsorted(grid, x) - 1, 0, grid.shape[0] - 2)
    w = jnp.clip((x - grid[i]) / (grid[i + 1] - grid[i]), 0.0, 1.0)
    return i, w


def posture_at(post: HumanPostures, load_height: jax.Array, mass: jax.Array) -> jax.Array:
    """Posture vector (n,) of one human at a load height (m) and carried mass (kg): bilinear, clamped."""
    i, wi = _bracket(post.heights, load_height)
    j, wj = _bracket(post.masses, mass)
    z = post.z
    lo = (1 - wi) * z[j, i] + wi * z[j, i + 1]
    hi = (1 - wi) * z[j + 1, i] + wi * z[j + 1, i + 1]
    return (1 - wj) * lo + wj * hi


#: Gauss-Newton steps that put an interpolated posture back on its constraints (:func:`human_configuration`).
PROJECTION_STEPS = 3


def project(task, data: PostureData, z: jax.Array, steps: int = PROJECTION_STEPS) -> tuple[jax.Array, jax.Array]:
    """``z`` moved onto the task's constraints (hands on the handles, soles flat on the floor) by
    minimum-norm Gauss-Newton steps; returns (z, its max |constraint|) (m or unitless rotation entries)."""

    def con(zz):
        return task.residual_and_constraint(zz, data)[1]  # the torque rows are not used (compiled away)

    def step(_, zz):
        c, J = con(zz), jax.jacfwd(con)(zz)
        JJ = J @ J.T + 1e-12 * jnp.eye(c.shape[0], dtype=zz.dtype)
        return zz - J.T @ jnp.linalg.solve(JJ, c)

    # a loop, not unrolled: the constraint function (with the task's whole statics before dead-code
    # elimination) is traced once for the steps
    z = jax.lax.fori_loop(0, steps, step, z)
    return z, jnp.max(jnp.abs(con(z)))


def human_configuration(task, human: Model, load: Model, post: HumanPostures, load_height, mass):
    """Human configuration (nq,) at a load height (m) and carried mass (kg): the grid's bilinear
    interpolation (:func:`posture_at`) projected back onto the lifting constraints (:func:`project`):
    neighbouring nodes can differ by a few tenths of a radian in the arms, so the plain interpolation
    leaves the hands centimetres off the handles. Returns (q, the projected posture's constraint residual)."""
    data = PostureData(None, human, load_with_mass(load, mass), load_height)
    z, violation = project(task, data, posture_at(post, load_height, mass))
    return posture_to_q(z, post.quat0), violation


def interpolation_violation(human: Model, load: Model, post: HumanPostures, effort: str = "torque") -> dict:
    """Max constraint residual of one human's postures halfway between grid nodes (heights x masses), interpolated
    (``interpolated``, m) and then projected (``projected``, what the rollouts use; near the solver tolerance)."""
    task = human_task(human, load, effort)
    hm = 0.5 * (post.heights[1:] + post.heights[:-1])
    mm = 0.5 * (post.masses[1:] + post.masses[:-1])
    H, Mm = jnp.meshgrid(hm, mm, indexing="ij")

    def one(h, m):
        data = PostureData(None, human, load_with_mass(load, m), h)
        z = posture_at(post, h, m)
        _, c = task.residual_and_constraint(z, data)
        return jnp.max(jnp.abs(c)), project(task, data, z)[1]

    a, b = precise_jit(jax.vmap(one))(H.ravel(), Mm.ravel())
    return {"interpolated": float(jnp.max(a)), "projected": float(jnp.max(b))}
