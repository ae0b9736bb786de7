"""Reductions of per-problem scores (..., H, N, L) to per-design numbers: the one aggregation everyone uses.

The fitness of a design (what sweeps rank, searches minimize and reports print)::

    fitness = sum_h  agg_humans( max_loads( cost[h, n, l] + penalty[h, n, l] ) ) + W3 / z_CoM0^2

(``penalty = INFEASIBLE_PENALTY (1 + violation)`` where a posture did not converge, so a
genetic search ranks infeasible designs last; ``cost`` is the fitness where every posture
converged, +inf otherwise). Torque metrics are |L5-S1| and the torque norms, worst over load
masses, then aggregated over humans and over heights as configured.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping

import jax.numpy as jnp

from ..errors import ConfigError

INFEASIBLE_PENALTY = 1e6
#: A failed posture problem whose best restart leaves a hand farther than this from its handle (m)
#: is read as out of reach (the hands stop short: the design cannot reach that height with its
#: joint limits and its feet flat); a failed problem with a smaller gap is a solver failure. The
#: reading is only as good as the solve: from a start near the answer (the sweep's warm starts,
#: the reference solve) a reachable height ends within millimetres, but a few iterations from a
#: poor start can leave the hands decimetres off at a reachable height too (tests/test_reproducible.py).
REACH_GAP = 0.01

#: Named reductions; "worst" is the largest value (costs and torque magnitudes), "best" the least.
REDUCTIONS = {
    "mean": jnp.mean,
    "worst": jnp.max,
    "best": jnp.min,
    "sum": jnp.sum,
    "all": jnp.all,
    "any": jnp.any,
}
#: Axes of per-problem arrays counted from the end (..., H, N, L): works with or without a batch axis.
AXES = {"heights": -3, "humans": -2, "loads": -1}


@dataclasses.dataclass(frozen=True)
class Aggregation:
    """How per-problem numbers reduce to one per design: over load masses, humans and heights."""

    humans: str = "mean"
    heights: str = "mean"
    loads: str = "worst"

    def __post_init__(self) -> None:
        for axis in ("humans", "heights", "loads"):
            if getattr(self, axis) not in REDUCTIONS:
                raise ConfigError(
                    f"aggregation.{axis}: unknown reduction '{getattr(self, axis)}' (known: {', '.join(REDUCTIONS)})"
                )


def reduce(x, how: Mapping[str, str]):
    """Reduce per-problem array ``x`` (..., H, N, L) over the named axes, innermost first.

    ``how`` maps axis names (``loads``, ``humans``, ``heights``) to reductions
    (:data:`REDUCTIONS`); axes not named are kept. Example: ``reduce(cost, {"loads": "worst",
    "humans": "mean"})`` is (..., H).
    """
    unknown = set(how) - set(AXES)
    if unknown:
        raise ConfigError(f"aggregate: unknown axes {sorted(unknown)} (known: {', '.join(AXES)})")
    x = jnp.asarray(x)
    kept = ["heights", "humans", "loads"]
    for name in ("loads", "humans", "heights"):
        if name in how:
            if how[name] not in REDUCTIONS:
                raise ConfigError(f"aggregate: unknown reduction '{how[name]}' (known: {', '.join(REDUCTIONS)})")
            axis = kept.index(name) - len(kept)
            x = REDUCTIONS[how[name]](x, axis=axis)
            kept.remove(name)
    return x


def aggregate(scores, how: Aggregation = Aggregation()) -> dict:
    """Per-design numbers of :class:`~codesign_jax.problem.Scores` (any leading batch axes).

    Returns a dict (jnp arrays, batch shape ``...``):

    * ``fitness``: penalized cost (module docstring); ``cost``: the fitness where every
      posture converged, +inf otherwise; ``feasible``: every posture converged;
    * ``l5s1``, ``robot_torque_norm``, ``human_torque_norm``: |L5-S1| and torque norms
      (N m) reduced over loads, humans and heights as ``how`` says; NaN when infeasible;
    * ``l5s1_hn``, ``robot_torque_hn``, ``human_torque_hn`` (..., H, N): the same reduced over
      load masses only, NaN where some load mass did not converge; ``converged_hn`` (..., H, N);
    * ``l5s1_h`` (..., H): reduced over loads and humans, NaN where a posture at that height
      did not converge;
    * ``unreachable`` (...,): some posture failed with the hands short of the handles by more
      than :data:`REACH_GAP` (the design cannot reach that height); ``solver_failed`` (...,):
      some posture failed with its hands within :data:`REACH_GAP` (no restart converged in the
      solver's iterations); ``unreachable_hn`` (..., H, N) per height and human.
    """
    conv = jnp.asarray(scores.converged)
    pen = jnp.where(conv, 0.0, INFEASIBLE_PENALTY * (1.0 + jnp.asarray(scores.violation)))
    per_h = reduce(jnp.asarray(scores.cost) + pen, {"loads": how.loads, "humans": how.humans})
    fitness = jnp.sum(per_h, axis=-1) + jnp.asarray(scores.com_cost)
    feasible = jnp.all(conv, axis=(-3, -2, -1))
    conv_hn = jnp.all(conv, axis=-1)
    nan = jnp.asarray(jnp.nan, fitness.dtype)
    out = {
        "fitness": fitness,
        "cost": jnp.where(feasible, fitness, jnp.inf),
        "feasible": feasible,
        "converged_hn": conv_hn,
    }
    for name, x in (
        ("l5s1", jnp.abs(jnp.asarray(scores.l5s1))),
        ("robot_torque_norm", jnp.asarray(scores.robot_torque_norm)),
        ("human_torque_norm", jnp.asarray(scores.human_torque_norm)),
    ):
        hn = reduce(x, {"loads": how.loads})
        total = reduce(hn[..., None], {"loads": "sum", "humans": how.humans, "heights": how.heights})
        out[name] = jnp.where(feasible, total, nan)
        short = {"l5s1": "l5s1_hn", "robot_torque_norm": "robot_torque_hn", "human_torque_norm": "human_torque_hn"}
        out[short[name]] = jnp.where(conv_hn, hn, nan)
    h = reduce(jnp.abs(jnp.asarray(scores.l5s1)), {"loads": how.loads, "humans": how.humans})
    out["l5s1_h"] = jnp.where(jnp.all(conv, axis=(-2, -1)), h, nan)
    short = ~conv & (jnp.asarray(scores.hand_gap) > REACH_GAP)
    out["unreachable_hn"] = jnp.any(short, axis=-1)
    out["unreachable"] = jnp.any(short, axis=(-3, -2, -1))
    out["solver_failed"] = jnp.any(~conv & ~short, axis=(-3, -2, -1))
    return out


__all__ = ["AXES", "INFEASIBLE_PENALTY", "REACH_GAP", "REDUCTIONS", "Aggregation", "aggregate", "reduce"]
