"""Walking metrics per (design, gait), input checks, and the batched gait searches.

Per rollout (all (B,) arrays, see :func:`~codesign_jax.walking.rollout.simulate`):
``fell`` (base below ``fall_fraction`` of its standing height, a non-foot shape
below the floor, or a non-finite state), ``nonfinite``, ``t_fall`` (s),
``distance`` / ``planned_distance`` (m, CoM travel), ``com_rms`` (m, CoM vs
planned CoM while up), ``foot_error`` (m, largest horizontal distance of a
stance foot from its planned foothold), ``torque_mean`` / ``torque_peak``
(N m, joint-torque 2-norm), ``energy_per_m`` (J/m, absolute joint power
integrated over time, per metre walked). ``walks`` = not fallen and at least
``WALKED_FRACTION`` of the planned distance covered.

Derived by a batched search over a grid of gaits (designs x gaits in one call),
both by :func:`gait_limits` (the one definition, docs/walking.md "Gait limits"):
the longest step that walks at a step duration, and the shortest step duration
that walks at a step length. Each is read along its grid line from the easy end
(short steps, slow steps): gaits that fail before the first one that walks are
skipped, and the limit is the last gait of that first run of walking gaits, so a
success after a failure further along the line does not count.
"""

from __future__ import annotations

import numpy as np

from ..design import DesignSpace
from ..errors import ConfigError
from . import rollout

WALKED_FRACTION = 0.75


def step_reach(leg_length, crouch: float) -> np.ndarray:
    """Longest step (m) the legs can span at the walking hip height: ``2 sqrt(l^2 - h^2)``, ``h = (1 - crouch) l``."""
    leg_length = np.asarray(leg_length, dtype=float)
    return 2.0 * leg_length * np.sqrt(1.0 - (1.0 - crouch) ** 2)


def check_inputs(design_space: DesignSpace, designs, step_length, step_duration, cfg: rollout.WalkConfig) -> np.ndarray:
    """Validate designs (bounds) and gaits before any simulation; returns designs as (N, n).

    Raises:
        DesignError: a design outside the design space's bounds (named).
        ConfigError: a step duration <= 0, a negative step length, or a step longer than the
            shortest leg reach of the designs, or too few steps.
    """
    designs = np.atleast_2d(np.asarray(designs, dtype=float))
    for i, pi in enumerate(designs):
        try:
            design_space.validate(pi)
        except Exception as e:  # re-raise naming the row
            raise type(e)(f"design {i}: {e}") from None
    T = np.atleast_1d(np.asarray(step_duration, dtype=float))
    L = np.atleast_1d(np.asarray(step_length, dtype=float))
    if cfg.gait.n_steps < 2:
        raise ConfigError(f"gait needs at least 2 steps, got n_steps={cfg.gait.n_steps}")
    if not np.all(np.isfinite(T)) or np.any(T <= 0):
        raise ConfigError(f"step duration must be > 0 s, got {T[~(np.isfinite(T) & (T > 0))][:3].tolist()}")
    if not np.all(np.isfinite(L)) or np.any(L < 0):
        raise ConfigError(f"step length must be >= 0 m, got {L[~(np.isfinite(L) & (L >= 0))][:3].tolist()}")
    legs = np.asarray(leg_lengths(design_space, designs))
    reach = step_reach(legs, cfg.controller.crouch)
    if L.max() > reach.min():
        i = int(np.argmin(reach))
        raise ConfigError(
            f"step length {L.max():.3f} m is beyond the leg reach {reach[i]:.3f} m of design {i} (2 sqrt(l^2 - h^2) at the walking hip height)"
        )
    return designs


def leg_lengths(design_space: DesignSpace, designs) -> np.ndarray:
    """Hip-pitch-to-sole height (m) of each design at the zero posture."""
    from ..kinematics import forward_kinematics

    model = design_space.apply_model(np.atleast_2d(designs))
    topo = model.topology
    hip = int(topo.dof_links[topo.dof_index("l_hip_pitch")])
    sole = topo.link_index("l_sole")
    import jax

    p = jax.vmap(lambda m: forward_kinematics(m, m.neutral()).p)(model)
    return np.asarray(p[:, hip, 2] - p[:, sole, 2])


def summarize(out: dict) -> dict:
    """Host copies of a rollout result with ``walks`` added."""
    res = {k: np.asarray(v) for k, v in out.items() if not k.endswith("_traj")}
    res["walks"] = ~res["fell"] & (res["distance"] >= WALKED_FRACTION * res["planned_distance"])
    return res


def _prepare(design_space: DesignSpace, designs, cfg: rollout.WalkConfig, log) -> rollout.Batch:
    """The MJX batch of the designs, timed for ``log`` (building MJCF models is host work worth seeing)."""
    import time

    t0 = time.perf_counter()
    models = design_space.apply_model(designs)
    t1 = time.perf_counter()
    batch = rollout.prepare(models, cfg)
    if log is not None:
        log(
            f"built the MJX models of {len(designs)} design(s) in {time.perf_counter() - t0:.1f} s "
            f"(design parameters {t1 - t0:.1f} s, MJCF and MJX model {time.perf_counter() - t1:.1f} s)"
        )
    return batch


def walk_candidates(
    design_space: DesignSpace,
    designs,
    gait: dict,
    cfg: rollout.WalkConfig | None = None,
    chunk: int | None = None,
    log=None,
) -> dict:
    """Walk every design with one gait; returns a dict of (N,) arrays (see the module docstring).

    Args:
        design_space: the design space the design vectors belong to.
        designs: (N, n) design vectors.
        gait: ``{"step_length": m, "step_duration": s}`` (optional ``"n_steps"``).
        cfg: walking settings (default :class:`~codesign_jax.walking.rollout.WalkConfig`).
        chunk: rollouts per compiled call (see :func:`~codesign_jax.walking.rollout.simulate`).
        log: ``log(message)`` for stage timings and a progress bar (see ``simulate``).
    """
    import dataclasses

    cfg = cfg or rollout.WalkConfig()
    if "n_steps" in gait:
        cfg = dataclasses.replace(cfg, gait=dataclasses.replace(cfg.gait, n_steps=int(gait["n_steps"])))
    L, T = float(gait["step_length"]), float(gait["step_duration"])
    designs = check_inputs(design_space, designs, L, T, cfg)
    batch = _prepare(design_space, designs, cfg, log)
    n = len(designs)
    out = summarize(rollout.simulate(batch, np.arange(n), np.full(n, L), np.full(n, T), cfg, chunk=chunk, log=log))
    out["designs"] = designs
    return out


def first_run_limit(ok: np.ndarray, values: np.ndarray) -> np.ndarray:
    """Per row of ``ok`` (..., G) over grid ``values`` (G,) ordered easy -> hard: the value of the
    last True of the first run of Trues (NaN for a row with no True).

    ``[F, T, T, F, T]`` over ``[1.0, 0.8, 0.6, 0.5, 0.4]`` gives 0.6: the failure at 1.0 before
    the first success is skipped, the success at 0.4 after the failure at 0.5 does not count.
    """
    ok = np.asarray(ok, dtype=bool)
    values = np.asarray(values, dtype=float)
    if ok.shape[-1] != values.shape[0]:
        raise ValueError(f"grid of {values.shape[0]} values for rows of {ok.shape[-1]} gaits")
    flat = ok.reshape(-1, ok.shape[-1])
    best = np.full(flat.shape[0], np.nan)
    for i, row in enumerate(flat):
        hits = np.flatnonzero(row)
        if hits.size:
            k = hits[0]
            while k + 1 < row.size and row[k + 1]:
                k += 1
            best[i] = values[k]
    return best.reshape(ok.shape[:-1])


def gait_limits(walks, lengths, durations) -> dict[str, np.ndarray]:
    """The walking limits of a gait grid: the one definition every table uses.

    Args:
        walks: (N, G_L, G_T) bool, design x step length x step duration.
        lengths: (G_L,) step lengths (m), increasing (easy -> hard).
        durations: (G_T,) step durations (s), decreasing (easy -> hard).

    Returns:
        ``max_step_length`` (N, G_T): per duration, :func:`first_run_limit` along the lengths;
        ``min_step_duration`` (N, G_L): per length, :func:`first_run_limit` along the durations;
        ``longest_step`` (N,): the largest ``max_step_length`` over the durations (NaN: none walks).
    """
    walks = np.asarray(walks, dtype=bool)
    lengths, durations = np.asarray(lengths, dtype=float), np.asarray(durations, dtype=float)
    if walks.ndim != 3 or walks.shape[1:] != (lengths.size, durations.size):
        raise ValueError(f"walks must be (N, {lengths.size}, {durations.size}), got {walks.shape}")
    if np.any(np.diff(lengths) <= 0) or np.any(np.diff(durations) >= 0):
        raise ValueError("lengths must increase and durations decrease (easy -> hard)")
    max_len = first_run_limit(np.swapaxes(walks, 1, 2), lengths)  # (N, G_T)
    min_dur = first_run_limit(walks, durations)  # (N, G_L)
    longest = np.array([np.nanmax(r) if np.any(np.isfinite(r)) else np.nan for r in max_len])
    return {"max_step_length": max_len, "min_step_duration": min_dur, "longest_step": longest}


def gait_search(
    design_space: DesignSpace,
    designs,
    lengths,
    durations,
    cfg: rollout.WalkConfig | None = None,
    chunk: int | None = None,
    log=None,
) -> dict:
    """Walk every design on a grid of gaits in one batch; derive max step length and min step duration.

    Args:
        lengths: (G_L,) step lengths (m) tried at ``durations[0]``... see below.
        durations: (G_T,) step durations (s).

    Every (length, duration) pair of the grid is simulated. Returns a dict with
    ``walks`` (N, G_L, G_T), the raw metrics of the same shape, and the limits of
    :func:`gait_limits` (``max_step_length`` (N, G_T), ``min_step_duration`` (N, G_L),
    ``longest_step`` (N,); NaN where no gait of the line walks). ``chunk`` bounds the rollouts
    per compiled call (memory; see :func:`~codesign_jax.walking.rollout.simulate`).
    ``log(message)`` gets stage timings and turns on a progress bar.
    """
    cfg = cfg or rollout.WalkConfig()
    lengths = np.sort(np.asarray(lengths, dtype=float))
    durations = np.sort(np.asarray(durations, dtype=float))[::-1]  # easy (slow) first
    designs = check_inputs(design_space, designs, lengths, durations, cfg)
    batch = _prepare(design_space, designs, cfg, log)
    N, GL, GT = len(designs), len(lengths), len(durations)
    di, li, ti = np.meshgrid(np.arange(N), np.arange(GL), np.arange(GT), indexing="ij")
    out = summarize(
        rollout.simulate(batch, di.ravel(), lengths[li.ravel()], durations[ti.ravel()], cfg, chunk=chunk, log=log)
    )
    res = {k: v.reshape(N, GL, GT) for k, v in out.items()}
    res.update(gait_limits(res["walks"], lengths, durations))
    res.update(designs=designs, lengths=lengths, durations=durations)
    return res
