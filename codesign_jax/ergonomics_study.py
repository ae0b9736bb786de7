"""The human-only L5-S1 profile of a configuration, end to end: what ``codesign ergonomics`` runs.

:func:`profile_setup` resolves the posture setup (preset, then the configuration's
``[ergonomics]`` keys, then overrides) and the continuation settings; :func:`profile_humans` builds the
configured humans (reference subjects where their files are found, generated ones of
their size otherwise); :func:`solve_profile` solves every human x height with
:func:`~codesign_jax.tasks.ergonomics.ergonomics_profile`; :func:`profile_payload` is the
JSON record of a solved profile and :func:`write_profile` writes it with its CSV and PNG.
A notebook calls them in that order.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any

import numpy as np

from .config import ERGONOMICS_CHOICES, SweepConfig
from .errors import ConfigError


@dataclasses.dataclass(frozen=True)
class ProfileSetup:
    """How a profile is solved: the posture setup, its preset, and the continuation across heights."""

    setup: Any  # codesign_jax.tasks.ergonomics_setup.ErgonomicsSetup
    preset: str
    continuation_passes: int
    continuation_offsets: tuple[int, ...]


def profile_setup(
    config: SweepConfig,
    preset: str | None = None,
    overrides: Mapping[str, Any] | None = None,
    continuation: int | None = None,
    offsets: tuple[int, ...] | None = None,
) -> ProfileSetup:
    """The setup of ``preset`` (default ``[ergonomics] preset``), then the configuration's ``[task] effort``
    and ``[ergonomics]`` keys, then ``overrides`` (keys of :data:`~codesign_jax.config.ERGONOMICS_CHOICES` and ``gravity``; None
    values ignored); continuation passes and offsets default to the profile's.

    Raises:
        ConfigError: a bad setup key or value, or negative continuation passes.
    """
    from .tasks.ergonomics import CONTINUATION_OFFSETS, CONTINUATION_PASSES
    from .tasks.ergonomics_setup import setup_from

    if continuation is not None and continuation < 0:
        raise ConfigError(f"--continuation must be >= 0 passes, got {continuation}")
    preset = preset or config.ergonomics.preset
    given = {"effort": config.task.effort, **dict(config.ergonomics.settings)}
    given.update({k: v for k, v in (overrides or {}).items() if v is not None})
    unknown = set(given) - set(ERGONOMICS_CHOICES) - {"gravity", "hand_separation"}
    if unknown:
        raise ConfigError(f"ergonomics setup: unknown keys {sorted(unknown)}")
    try:
        setup = setup_from(preset, **given)
    except Exception as e:
        raise ConfigError(str(e)) from None
    passes = CONTINUATION_PASSES if continuation is None else int(continuation)
    return ProfileSetup(setup, preset, passes, tuple(CONTINUATION_OFFSETS if offsets is None else offsets))


def profile_humans(config: SweepConfig, reference_dir=None):
    """(stacked human models (N,), their labels, a note saying which humans were built): the configured
    reference subjects where their files are found, generated humans of their size otherwise
    (:func:`~codesign_jax.problem.builders.resolve_humans`), in the configuration's precision."""
    from .model import stack_models
    from .problem.builders import build_humans, resolve_humans

    humans, note = resolve_humans(config.humans, reference_dir)
    built = build_humans(humans, reference_dir=reference_dir, dtype=np.dtype(config.run.precision))
    return stack_models([m for _, m in built]), tuple(label for label, _ in built), note


def solve_profile(
    config: SweepConfig,
    humans,
    names,
    heights,
    load_mass: float,
    how: ProfileSetup,
    *,
    reference_dir=None,
    on_solve: Callable[[str, int, int], None] | None = None,
    seed: int | None = None,
):
    """:func:`~codesign_jax.tasks.ergonomics.ergonomics_profile` of ``humans`` (:func:`profile_humans`) at
    ``heights`` (m) holding ``load_mass`` (kg; none where the setup has no load), with the configuration's
    solver settings, restarts and seed (``seed``: another restart seed set); continuation and polish use
    the same settings, so one compiled solve serves all passes."""
    from .optim.least_squares import SolverSettings
    from .tasks.ergonomics import ergonomics_profile

    settings = SolverSettings.from_config(config.solver)
    setup = how.setup
    return ergonomics_profile(
        humans,
        heights,
        names=names,
        load_mass=0.0 if setup.load == "none" else load_mass,
        restarts=config.solver.restarts,
        settings=settings,
        seed=config.run.seed if seed is None else int(seed),
        continuation_passes=how.continuation_passes,
        continuation_settings=settings,
        continuation_offsets=how.continuation_offsets,
        polish_settings=settings,
        setup=setup,
        hand_separation=setup.hand_separation,
        reference_dir=reference_dir,
        on_solve=on_solve,
    )


def _clean(a) -> list[list[float | None]]:
    return [[None if not np.isfinite(v) else float(v) for v in row] for row in np.atleast_2d(a)]


def profile_payload(prof, config: SweepConfig, how: ProfileSetup, note: str, seconds_total: float) -> dict:
    """The JSON record of a solved profile (``profile.json``): per human x height L5-S1 torque (N m),
    the normalized profile, its mean and spread across humans, the setup, the solver and timings."""
    summ, absolute = prof.summary(), prof.absolute()
    return {
        "config": config.source,
        "humans": list(prof.names),
        "humans_note": note,
        "heights_m": prof.heights.tolist(),
        "load_mass_kg": prof.load_mass,
        "l5s1_torque_Nm": _clean(prof.l5s1),
        "setup": {"preset": how.preset, **how.setup.as_dict()},
        "l5s1_abs_mean_Nm": _clean(absolute["mean"])[0],
        "l5s1_abs_std_Nm": _clean(absolute["std"])[0],
        "normalized": _clean(prof.normalized()),
        "normalized_mean": _clean(summ["mean"])[0],
        "normalized_std": _clean(summ["std"])[0],
        "converged": prof.converged.tolist(),
        "violation": prof.violation.tolist(),
        "seconds_solve": prof.seconds,
        "seconds_total": seconds_total,
        "solver": dataclasses.asdict(config.solver),
        "continuation_passes": how.continuation_passes,
        "continuation_offsets": list(how.continuation_offsets),
        "polish_passes": prof.polish_passes,
    }


def seed_spread(profiles, seeds) -> dict:
    """The restart noise of a profile, measured: the spread of |L5-S1| over independent seed sets.

    Args:
        profiles: the same profile solved with each restart seed set (``solve_profile(..., seed=s)``).
        seeds: their seeds, in the same order.

    Returns: ``l5s1_abs_spread_Nm`` (N, H): max - min of |L5-S1| (N m) over the seed sets, None where a
    set did not converge; ``l5s1_abs_mean_spread_Nm`` (H,): the same of the mean over the humans that
    converged in every set; its ``median_Nm``, ``p90_Nm``, ``max_Nm`` over humans x heights and where the
    largest lies.
    """
    if len(profiles) < 2 or len(profiles) != len(seeds):
        raise ValueError(f"a seed spread needs >= 2 profiles, one per seed; got {len(profiles)} and {len(seeds)} seeds")
    a = np.stack([np.abs(np.where(p.converged, p.l5s1, np.nan)) for p in profiles])  # (K, N, H)
    ok = np.all(np.isfinite(a), axis=0)  # (N, H): converged in every seed set
    per = np.where(ok, np.max(a, axis=0) - np.min(a, axis=0), np.nan)
    n_ok = ok.sum(axis=0)  # (H,)
    means = np.where(ok[None], a, 0.0).sum(axis=1) / np.maximum(n_ok, 1)  # (K, H)
    mean_spread = np.where(n_ok > 0, means.max(axis=0) - means.min(axis=0), np.nan)
    out = {"seeds": [int(v) for v in seeds], "l5s1_abs_spread_Nm": _clean(per),
           "l5s1_abs_mean_spread_Nm": _clean(mean_spread)[0]}  # fmt: skip
    if ok.any():
        vals = per[ok]
        i, j = np.unravel_index(int(np.nanargmax(per)), per.shape)
        prof = profiles[0]
        out |= {"median_Nm": float(np.median(vals)), "p90_Nm": float(np.percentile(vals, 90)),
                "max_Nm": float(vals.max()), "max_at": {"human": prof.names[i], "height_m": float(prof.heights[j])}}  # fmt: skip
    return out


def write_profile(prof, payload: dict, dest: str | Path, title: str) -> list[Path]:
    """Write ``profile.csv`` (one row per human x height, with the normalized mean and spread across
    humans), ``profile.png`` (titled ``title``) and ``profile.json`` (``payload``) into ``dest``."""
    import json

    dest = Path(dest)
    table = prof.table()
    summ = prof.summary()
    by_h = dict(zip(np.round(prof.heights, 10), zip(summ["mean"], summ["std"])))
    table["normalized_mean"] = [by_h[round(h, 10)][0] for h in table["height"]]
    table["normalized_std"] = [by_h[round(h, 10)][1] for h in table["height"]]
    dest.mkdir(parents=True, exist_ok=True)
    table.to_csv(dest / "profile.csv", index=False)
    png = prof.plot(dest / "profile.png", title)
    (dest / "profile.json").write_text(json.dumps(payload, indent=1))
    return [png, dest / "profile.csv", dest / "profile.json"]


def convergence_lines(converged, heights, names) -> list[str]:
    """Which heights have postures that did not converge, and for whom ([] when every posture converged).

    A height where no human converged is most likely out of reach (hands above the raised arms,
    or below what the joint limits allow); the line says so.
    """
    conv = np.asarray(converged, bool)  # (humans, heights)
    lines = []
    for k in np.flatnonzero(~conv.all(axis=0)):
        who = [names[i] for i in np.flatnonzero(~conv[:, k])]
        if len(who) == conv.shape[0]:
            lines.append(
                f"  {heights[k]:g} m: no posture converged for any of the {len(who)} human(s): probably out of reach"
            )
        else:
            lines.append(f"  {heights[k]:g} m: not converged for {', '.join(who)} ({len(who)} of {conv.shape[0]})")
    return lines


__all__ = [
    "ProfileSetup",
    "convergence_lines",
    "profile_humans",
    "profile_payload",
    "profile_setup",
    "seed_spread",
    "solve_profile",
    "write_profile",
]
