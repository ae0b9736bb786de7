"""The paper's comparison: the human's peak L5-S1 alone against with each design, per rollout, in one batch.

Every design x human x motion is one rollout of one batched simulation; the
human alone (:mod:`codesign_jax.collab.alone`) is the same for every design.
The result is a JSON-ready dict (``rollouts``, per-design ``summary`` with the
mean and the worst over humans, and the traces of the worst rollout) that
:mod:`codesign_jax.collab.report` renders.
"""

from __future__ import annotations

from collections.abc import Sequence

import jax
import jax.numpy as jnp
import numpy as np

from ..precision import precise_jit
from . import controller as ctl
from .metrics import rollout_metrics
from .motion import Motion
from .run import Prepared, alone_l5s1_of, simulate

#: The paper's ergoCub experiment (design C, one person, empty box + 0/1/2 kg): mean and mean-maximum
#: hand-tracking error (m) and the human's peak L5-S1 alone and with the robot (N m) per payload (kg).
PAPER = {
    "tracking_mean": 0.0084,
    "tracking_max_mean": 0.0339,
    "l5s1_peak": {"0": (43.95, 24.88), "1": (50.66, 25.77), "2": (44.88, 31.82)},
}
#: The paper's human: its collaboration figures are this reference subject's, and are set beside a run's
#: only when that run's human is this one (labelled ``paper_human_label()``).
PAPER_SUBJECT = 4


def paper_human_label() -> str:
    """The label of the paper's human among a run's humans (``"subject 04"``)."""
    return f"subject {PAPER_SUBJECT:02d}"


SCALARS = (
    "tracking_mean", "tracking_max", "l5s1_peak_without", "l5s1_peak_with", "l5s1_change", "l5s1_change_fraction",
    "l5s1_mean_without", "l5s1_mean_with", "robot_torque_mean", "robot_torque_peak", "high_stress_fraction_with",
    "high_stress_fraction_without",
)  # fmt: skip


def per_design_gains(gains, R: int) -> ctl.Gains:
    """Gains (R,) from one set (scalars) or one per design ((R,) fields)."""
    return ctl.Gains(*(jnp.broadcast_to(jnp.asarray(g, float), (R,)) for g in gains))


def compare(
    prep: Prepared,
    motion: Motion,
    gains,
    *,
    duration: float,
    design_labels: Sequence[str],
    human_labels: Sequence[str],
    threshold: float = 30.0,
    log=None,
    pad_to: int | None = None,
) -> dict:
    """Simulate every design x human x motion (design-major, then human) and compare with the human alone.

    Args:
        gains: one gain set, or per design ((R,) fields).
        pad_to: run the rollouts in a batch of this size (repeats of the first, dropped after), so that a
            simulation compiled for that batch (a gain search's generation) serves again.

    Returns:
        dict: ``rollouts`` (one row per rollout: design, human, speed, payload and the
        :data:`SCALARS` metrics, ``worse``, ``nonfinite``), ``summary`` (per design: means over its
        rollouts, ``worse_count``; ``by_motion``: mean and worst over humans of each motion),
        ``worst`` (the rollout where the robot helps least, with its traces), ``gains``.
    """
    R, H, M = prep.num_designs, prep.num_humans, int(np.shape(motion.top)[0])
    g = per_design_gains(gains, R)
    B = R * H * M
    didx = np.repeat(np.arange(R), H * M)
    hidx = np.tile(np.repeat(np.arange(H), M), R)
    midx = np.tile(np.arange(M), R * H)
    mo = Motion(*(jnp.asarray(x)[midx] for x in motion))
    pad = np.zeros(max((pad_to or B) - B, 0), int)
    run = lambda a: np.concatenate([a, a[pad]])  # noqa: E731
    gb = ctl.Gains(*(x[run(didx)] for x in g))
    mo_run = Motion(*(jnp.asarray(x)[run(midx)] for x in motion))
    out = simulate(
        prep, gb, mo_run, human_index=run(hidx), design_index=run(didx), duration=duration, log=log, alone=False
    )
    out = {k: np.asarray(v) if k in ("t", "t_l5s1") else np.asarray(v)[:B] for k, v in out.items()}
    alone, violation = alone_l5s1_of(prep, mo, out["t_l5s1"], hidx)
    out["l5s1_alone"], out["posture_violation_alone"] = np.asarray(alone), np.asarray(violation)
    m = {k: np.asarray(v) for k, v in rollout_metrics(out, threshold).items()}
    speeds, payloads = np.asarray(motion.speed)[midx], np.asarray(motion.payload)[midx]
    rows = []
    for i in range(B):
        row = {"design": design_labels[didx[i]], "human": human_labels[hidx[i]], "speed": float(speeds[i])}
        row |= {"payload": float(payloads[i]), **{k: float(m[k][i]) for k in SCALARS}}
        row |= {"worse": bool(m["worse"][i]), "nonfinite": bool(m["nonfinite"][i])}
        rows.append(row)
    worst = int(np.argmax(np.where(m["nonfinite"], -np.inf, m["l5s1_change"])))
    return {
        "designs": list(design_labels),
        "humans": list(human_labels),
        "gains": {lab: dict(zip(ctl.GAIN_NAMES, (float(x[r]) for x in g))) for r, lab in enumerate(design_labels)},
        "rollouts": rows,
        "summary": {lab: design_summary([r for r in rows if r["design"] == lab]) for lab in design_labels},
        "worst": {"rollout": rows[worst], "traces": traces(out, worst)},
        "posture_violation": float(max(np.max(out["posture_violation"]), np.max(out["posture_violation_alone"]))),
    }


def path_tip(prep: Prepared, points: int = 9) -> np.ndarray:
    """(R, H) largest height (m) by which the box's human-side handles sit off the robot's hands along each
    plan's joint path ``s1 + psi (s2 - s1)`` (``points`` values of psi), the box carried rigidly by each hand
    from the low end: what the plan's level points hold near zero (:data:`~codesign_jax.collab.plan.LEVEL_POINTS`)."""
    from ..kinematics import forward_kinematics
    from ..model import index_model
    from .loads import hand_indices
    from .sim import handle_offsets

    sc = prep.scenario
    off = handle_offsets(sc.box)
    psi = jnp.linspace(0.0, 1.0, points)

    def one(d, setup):
        robot = index_model(sc.robots, d)
        hands = hand_indices(robot)

        def pose(p):
            q = ctl.reference_configuration(robot, setup.s1 + p * (setup.s2 - setup.s1), setup.sole_p, setup.sole_R)
            kin = forward_kinematics(robot, q)
            return kin.R[hands], kin.p[hands]

        R0, p0 = pose(0.0)
        box0 = jnp.mean(p0, 0) - jnp.mean(off[:2], 0)

        def tip(p):
            R, pp = pose(p)
            rel = jnp.einsum("kij,klj->kil", R, R0)
            handles = pp[:, None] + jnp.einsum("kij,kmj->kmi", rel, box0 + off[None, 2:] - p0[:, None])
            return jnp.max(jnp.abs(jnp.mean(handles[..., 2], 1) - jnp.mean(pp[:, 2])))

        return jnp.max(jax.vmap(tip)(psi))

    R, H = prep.num_designs, prep.num_humans
    d = jnp.repeat(jnp.arange(R), H)
    setups = jax.tree_util.tree_map(lambda x: x.reshape((R * H,) + x.shape[2:]), sc.setups)
    return np.asarray(precise_jit(jax.vmap(one))(d, setups)).reshape(R, H)


def design_summary(rows: list[dict]) -> dict:
    """Means over a design's rollouts; per motion (speed, payload) the mean and the worst over humans."""
    s = {k: float(np.mean([r[k] for r in rows])) for k in SCALARS}
    s["worse_count"] = int(sum(r["worse"] for r in rows))
    s["rollouts"] = len(rows)
    by = {}
    for key in sorted({(r["speed"], r["payload"]) for r in rows}):
        sel = [r for r in rows if (r["speed"], r["payload"]) == key]
        ch = [r["l5s1_change"] for r in sel]
        by[f"{key[0]:g}/{key[1]:g}"] = {
            "speed": key[0], "payload": key[1], "humans": len(sel),
            "alone_mean": float(np.mean([r["l5s1_peak_without"] for r in sel])),
            "with_mean": float(np.mean([r["l5s1_peak_with"] for r in sel])),
            "change_mean": float(np.mean(ch)), "change_worst": float(np.max(ch)),
            "change_fraction_mean": float(np.mean([r["l5s1_change_fraction"] for r in sel])),
            "change_fraction_worst": float(np.max([r["l5s1_change_fraction"] for r in sel])),
            "worst_human": sel[int(np.argmax(ch))]["human"],
            "tracking_mean": float(np.mean([r["tracking_mean"] for r in sel])),
        }  # fmt: skip
    s["by_motion"] = by
    return s


def traces(out: dict, i: int) -> dict:
    """Rollout ``i``'s time series at the human-statics samples (lists, JSON-ready): psi, each agent's share
    of the box weight (the human's vertical hand force over m g; the robot's the rest), the human's L5-S1
    with the robot and alone (N m), the human's target and the robot's hand heights (m)."""
    sub = np.round(np.asarray(out["t_l5s1"]) / (out["t"][1] - out["t"][0])).astype(int)
    mg = float(out["box_mass"][i]) * 9.81
    human = out["force"][i, sub, :, 2].sum(-1) / mg
    r = lambda a: [round(float(v), 5) for v in a]  # noqa: E731
    return {
        "t": r(out["t_l5s1"]),
        "psi": r(out["psi"][i, sub]),
        "human_share": r(human),
        "robot_share": r(1 - human),
        "l5s1_with": r(out["l5s1_with"][i]),
        "l5s1_alone": r(out["l5s1_alone"][i]),
        "z_human": r(out["z_h"][i, sub]),
        "z_robot": r(out["z_r"][i, sub]),
    }
