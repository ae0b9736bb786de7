"""Metrics of collaboration rollouts: tracking error, human L5-S1 with and without the robot, robot effort, stress state."""

from __future__ import annotations

import dataclasses

import jax.numpy as jnp
import numpy as np

from .plan import CollabError


@dataclasses.dataclass(frozen=True)
class ObjectiveWeights:
    """Weights of the gain-search objective
    ``w_t * mean|z_H - z_R| (m) + w_l * peak|L5-S1| (N m) + w_e * mean ||tau_R|| (N m)``."""

    tracking: float = 100.0
    l5s1: float = 0.02
    effort: float = 0.002

    def __post_init__(self) -> None:
        for k in ("tracking", "l5s1", "effort"):
            if not getattr(self, k) >= 0:
                raise CollabError(f"objective weight '{k}' must be >= 0, got {getattr(self, k)}")


def rollout_metrics(out: dict, threshold: float = 30.0) -> dict:
    """Per-rollout metrics (arrays over the batch axis) of a :func:`~codesign_jax.collab.sim.simulator` output.

    Args:
        threshold: L5-S1 torque (N m) above which the human's state is "high stress".

    Returns:
        dict with tracking_mean, tracking_max (m), l5s1_peak_with / _without, l5s1_mean_with /
        _without (N m, absolute values), robot_torque_mean / _peak (N m, joint torque norm),
        high_stress_fraction_with / _without, stress_with (B, T') bool time series, nonfinite.
    """
    if not threshold > 0:
        raise CollabError(f"stress threshold must be positive, got {threshold}")
    e = jnp.abs(out["z_h"] - out["z_r"])
    lw, la = jnp.abs(out["l5s1_with"]), jnp.abs(out["l5s1_alone"])
    return dict(
        tracking_mean=jnp.mean(e, -1),
        tracking_max=jnp.max(e, -1),
        l5s1_peak_with=jnp.max(lw, -1),
        l5s1_peak_without=jnp.max(la, -1),
        l5s1_mean_with=jnp.mean(lw, -1),
        l5s1_mean_without=jnp.mean(la, -1),
        robot_torque_mean=jnp.mean(out["tau_norm"], -1),
        robot_torque_peak=jnp.max(out["tau_norm"], -1),
        stress_with=lw > threshold,
        high_stress_fraction_with=jnp.mean(lw > threshold, -1),
        high_stress_fraction_without=jnp.mean(la > threshold, -1),
        nonfinite=out["nonfinite"],
    )


def objective(m: dict, w: ObjectiveWeights) -> jnp.ndarray:
    """Weighted objective per rollout; a rollout that went non-finite gets +inf."""
    f = w.tracking * m["tracking_mean"] + w.l5s1 * m["l5s1_peak_with"] + w.effort * m["robot_torque_mean"]
    return jnp.where(m["nonfinite"], jnp.inf, f)


def summary(m: dict) -> dict:
    """Host-side means over rollouts of the scalar metrics (floats)."""
    return {k: float(np.mean(np.asarray(v))) for k, v in m.items() if np.ndim(v) == 1 and k != "nonfinite"}
