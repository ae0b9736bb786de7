"""Metrics of collaboration rollouts: tracking error, the human's L5-S1 with the robot against alone, robot effort.

The paper's comparison: the human's peak |L5-S1| torque when lifting the box
alone (:mod:`codesign_jax.collab.alone`, the same for every design) against the
peak with the robot, per rollout; ``l5s1_change = peak_with - peak_alone``
(negative: the robot helps) and ``worse`` where the robot makes the peak higher.
"""

from __future__ import annotations

import jax.numpy as jnp
import numpy as np

from .plan import CollabError

#: The paper's mean hand-tracking error of the ergoCub experiment (m): the gain search's constraint.
PAPER_TRACKING_MEAN = 0.0084


def rollout_metrics(out: dict, threshold: float = 30.0) -> dict:
    """Per-rollout metrics (arrays over the batch axis) of a :func:`~codesign_jax.collab.run.simulate` output.

    Args:
        threshold: L5-S1 torque (N m) above which the human's state is "high stress".

    Returns:
        dict with tracking_mean, tracking_max (m); l5s1_peak_with / _without, l5s1_mean_with /
        _without (N m, absolute values; "without" = the human alone); l5s1_change (peak with - alone,
        N m), l5s1_change_fraction (of alone), worse (bool: the robot raises the peak);
        robot_torque_mean / _peak (N m, joint torque norm); high_stress_fraction_with / _without;
        stress_with (B, T') bool time series; nonfinite.
    """
    if not threshold > 0:
        raise CollabError(f"stress threshold must be positive, got {threshold}")
    e = jnp.abs(out["z_h"] - out["z_r"])
    lw, la = jnp.abs(out["l5s1_with"]), jnp.abs(out["l5s1_alone"])
    peak_w, peak_a = jnp.max(lw, -1), jnp.max(la, -1)
    return dict(
        tracking_mean=jnp.mean(e, -1),
        tracking_max=jnp.max(e, -1),
        l5s1_peak_with=peak_w,
        l5s1_peak_without=peak_a,
        l5s1_change=peak_w - peak_a,
        l5s1_change_fraction=(peak_w - peak_a) / jnp.maximum(peak_a, 1e-9),
        worse=peak_w > peak_a,
        l5s1_mean_with=jnp.mean(lw, -1),
        l5s1_mean_without=jnp.mean(la, -1),
        robot_torque_mean=jnp.mean(out["tau_norm"], -1),
        robot_torque_peak=jnp.max(out["tau_norm"], -1),
        stress_with=lw > threshold,
        high_stress_fraction_with=jnp.mean(lw > threshold, -1),
        high_stress_fraction_without=jnp.mean(la > threshold, -1),
        nonfinite=out["nonfinite"],
    )


def search_fitness(out: dict, tracking_limit: float = PAPER_TRACKING_MEAN, penalty: float = 1e3) -> jnp.ndarray:
    """Gain-search fitness per rollout (minimized): the human's peak |L5-S1| with the robot (N m) where the
    mean hand-tracking error is within ``tracking_limit`` (m), else ``penalty`` plus the excess in mm times
    ``penalty`` (every infeasible rollout ranks behind every feasible one); +inf where the rollout went
    non-finite."""
    if not tracking_limit > 0:
        raise CollabError(f"tracking limit must be positive, got {tracking_limit}")
    peak = jnp.max(jnp.abs(out["l5s1_with"]), -1)
    excess = jnp.mean(jnp.abs(out["z_h"] - out["z_r"]), -1) - tracking_limit
    f = jnp.where(excess <= 0, peak, penalty * (1 + 1e3 * excess))
    return jnp.where(out["nonfinite"], jnp.inf, f)


def summary(m: dict) -> dict:
    """Host-side means over rollouts of the scalar metrics (floats); ``worse``: how many rollouts."""
    out = {
        k: float(np.mean(np.asarray(v))) for k, v in m.items() if np.ndim(v) == 1 and k not in ("nonfinite", "worse")
    }
    if "worse" in m:
        out["worse_count"] = int(np.sum(np.asarray(m["worse"])))
    return out
