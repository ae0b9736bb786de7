"""Figures and tables of ergonomics profiles: absolute N m first, normalized only above a noise floor.

:func:`plot_profile` draws |L5-S1| in N m (each subject, mean +- std over subjects) with
the normalized profile beside it; :func:`profile_shape` reads the features the paper
describes off a profile (where its mean peaks and bottoms out, the 0.8-1.1 m plateau's
spread, a rise above 1.1 m); :func:`comparison_markdown` renders those features of the
committed profiles (``profile.json``) beside the paper's description, and
:func:`write_comparison` writes it (``codesign ergonomics --render-table DIR``).
"""

from __future__ import annotations

import json
import warnings
from pathlib import Path

import numpy as np

#: |L5-S1| (N m) below which a profile is solver noise where its restart noise was not measured
#: (``codesign ergonomics --seeds K`` measures it: :func:`measured_floor`): the torque model's "zero"
#: lumbar torques scatter by 0.003-0.055 N m between heights and subjects; 0.5 N m is ten times that.
NOISE_FLOOR_NM = 0.5
PLATEAU_M = (0.8, 1.1)
#: The paper's description of its Appendix B profile (DESIGN.md §4).
PAPER_DESCRIPTION = {
    "max_at_m": "0.4",
    "min_at_m": "~0.8",
    "plateau": "low, low spread",
    "rise": "yes, larger spread up to ~1.7 m, slightly lower at 1.8 m",
}


def nan_stats(a: np.ndarray) -> dict[str, np.ndarray]:
    """Mean and std over axis 0, ignoring NaN (all-NaN columns give NaN without a warning)."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", category=RuntimeWarning)
        return {"mean": np.nanmean(a, axis=0), "std": np.nanstd(a, axis=0)}


def normalized_profile(l5s1: np.ndarray, floor: float = NOISE_FLOOR_NM) -> np.ndarray:
    """|l5s1| (N, H) over each row's maximum; NaN rows where that maximum is below ``floor`` N m."""
    a = np.abs(np.asarray(l5s1, float))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", category=RuntimeWarning)
        peak = np.nanmax(a, axis=1, keepdims=True)
    return np.where(peak >= floor, a / np.where(peak > 0, peak, 1.0), np.nan)


def plot_profile(profile, path: str | Path, title: str | None = None) -> Path:
    """PNG of an :class:`~.ergonomics.ErgonomicsProfile`: absolute |L5-S1| (N m) on the left,
    the normalized profile of the subjects above the noise floor on the right."""
    return plot_arrays(
        profile.heights,
        profile.l5s1,
        path,
        title or f"{len(profile.names)} humans, effort '{profile.setup.effort}', load {profile.load_mass:g} kg",
    )


def plot_arrays(heights, l5s1, path: str | Path, title: str) -> Path:
    """:func:`plot_profile` from arrays: heights (H,) m, l5s1 (N, H) N m."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    heights = np.asarray(heights, float)
    a = np.abs(np.asarray(l5s1, float))
    fig, (left, right) = plt.subplots(1, 2, figsize=(11, 4.2), dpi=120)
    _band(left, heights, a, "|L5-S1 torque| (N m)")
    left.axhline(NOISE_FLOOR_NM, color="C3", lw=0.8, ls="--", label=f"noise floor {NOISE_FLOOR_NM:g} N m")
    left.set_ylim(bottom=0)
    left.legend(fontsize=8)
    left.set_title("absolute")
    n = normalized_profile(a)
    kept = int(np.sum(np.any(np.isfinite(n), axis=1)))
    if kept:
        _band(right, heights, n, "|L5-S1| / subject's max (-)")
        right.set_ylim(0, 1.05)
        right.legend(fontsize=8)
    else:
        right.text(0.5, 0.5, f"every subject's maximum is below {NOISE_FLOOR_NM:g} N m:\nnot normalized", ha="center")
        right.set_xlabel("hand height (m)")
    right.set_title(f"normalized ({kept} of {a.shape[0]} subjects above the noise floor)")
    fig.suptitle(title)
    fig.tight_layout()
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path)
    plt.close(fig)
    return path


def _band(ax, heights, a, ylabel):
    s = nan_stats(a)
    for row in a:
        ax.plot(heights, row, color="0.75", lw=0.8)
    ax.plot(heights, s["mean"], color="C0", lw=2, label="mean over subjects")
    ax.fill_between(heights, s["mean"] - s["std"], s["mean"] + s["std"], color="C0", alpha=0.25, label="± std")
    ax.set_xlabel("hand height (m)")
    ax.set_ylabel(ylabel)
    ax.grid(alpha=0.3)


def measured_floor(payload: dict) -> float | None:
    """The measured noise floor of a profile (``profile.json``) for its features, N m: the largest
    spread over its seed sets of the mean |L5-S1| over subjects at the heights the features are read
    at (from the plateau's start, 0.8 m, up); None where no seed spread was measured."""
    spread = payload.get("seed_spread")
    if not spread:
        return None
    h = np.asarray(payload["heights_m"], float)
    m = np.asarray([np.nan if v is None else v for v in spread["l5s1_abs_mean_spread_Nm"]], float)
    m = m[(h >= PLATEAU_M[0] - 1e-9) & np.isfinite(m)]
    return float(m.max()) if m.size else None


def profile_shape(heights, l5s1, floor: float = NOISE_FLOOR_NM) -> dict:
    """The paper's features of a profile (|L5-S1| over subjects, N m): heights of the mean's
    maximum and minimum, the plateau's (0.8-1.1 m) mean and spread (largest std), and the
    rise above 1.1 m (its peak over the plateau's largest mean; it rises when that exceeds
    the noise floor), with the spread there. Heights where fewer than half of the subjects
    have a (converged) torque are left out."""
    h = np.asarray(heights, float)
    a = np.abs(np.asarray(l5s1, float))
    s = nan_stats(a)
    mean, std = s["mean"], s["std"]
    # A mean over a few converged subjects is no mean over subjects: heights where fewer
    # than half of them converged are left out.
    ok = np.isfinite(mean) & (2 * np.sum(np.isfinite(a), axis=0) >= a.shape[0])
    if not ok.any():
        return {"valid": False}
    plateau = ok & (h >= PLATEAU_M[0] - 1e-9) & (h <= PLATEAU_M[1] + 1e-9)
    above = ok & (h > PLATEAU_M[1] + 1e-9)
    imax = int(np.nanargmax(np.where(ok, mean, -np.inf)))
    imin = int(np.nanargmin(np.where(ok, mean, np.inf)))
    out = {
        "valid": True,
        "max_at_m": float(h[imax]),
        "max_Nm": float(mean[imax]),
        "min_at_m": float(h[imin]),
        "min_Nm": float(mean[imin]),
    }
    if plateau.any():
        out.update(plateau_mean_Nm=float(np.mean(mean[plateau])), plateau_spread_Nm=float(np.max(std[plateau])))
    if above.any() and plateau.any():
        k = int(np.flatnonzero(above)[np.argmax(mean[above])])
        out.update(
            above_peak_at_m=float(h[k]),
            above_peak_Nm=float(mean[k]),
            above_spread_Nm=float(np.max(std[above])),
            rises=bool(mean[k] - np.max(mean[plateau]) > floor),
        )
    return out


def comparison_markdown(entries: list[dict]) -> str:
    """Markdown table of :func:`profile_shape` for each profile payload (``profile.json``:
    keys ``setup``, ``heights_m``, ``l5s1_torque_Nm``, ``seconds_solve``), paper first."""
    head = (
        "| setup | effort | max of mean at (m) | min of mean at (m) | plateau 0.8–1.1 m: mean, largest std (N m) "
        "| rises above 1.1 m? (peak, largest std) | noise floor (N m) | converged | solve s |\n"
        "|---|---|---|---|---|---|---|---|---|\n"
    )
    p = PAPER_DESCRIPTION
    rows = [f"| paper (Appendix B) | torque | {p['max_at_m']} | {p['min_at_m']} | {p['plateau']} | {p['rise']} | | | |"]
    for e in entries:
        measured = measured_floor(e)
        floor = NOISE_FLOOR_NM if measured is None else measured
        if measured is None:
            noise = f"{NOISE_FLOOR_NM:g} (assumed)"
        else:
            noise = f"{measured:.3g} (measured, {len(e['seed_spread']['seeds'])} seed sets)"
        s = profile_shape(e["heights_m"], np.asarray(e["l5s1_torque_Nm"], dtype=float), floor)
        setup = e["setup"]
        conv = np.asarray(e.get("converged", np.isfinite(np.asarray(e["l5s1_torque_Nm"], dtype=float))), bool)
        converged = f"{int(conv.sum())} of {conv.size}"
        if not s["valid"]:
            rows.append(
                f"| {setup['preset']} | {setup['effort']} | no converged posture | | | | {noise} | {converged} | |"
            )
            continue
        plateau = f"{_nm(s['plateau_mean_Nm'], floor)}, {s['plateau_spread_Nm']:.2f}" if "plateau_mean_Nm" in s else "—"
        if "rises" in s:
            rise = (
                f"{'yes' if s['rises'] else 'no'} ({_nm(s['above_peak_Nm'], floor)} N m at {s['above_peak_at_m']:.2f} m, "
                f"{s['above_spread_Nm']:.2f})"
            )
        else:
            rise = "—"
        rows.append(
            f"| {setup['preset']} | {setup['effort']} | {s['max_at_m']:.2f} ({_nm(s['max_Nm'], floor)} N m) "
            f"| {s['min_at_m']:.2f} ({_nm(s['min_Nm'], floor)} N m) | {plateau} | {rise} | {noise} | {converged} "
            f"| {e['seconds_solve']:.0f} |"
        )
    note = (
        "\n† below the profile's noise floor: solver noise, so where it lies is no feature. The floor is "
        "measured where the profile was solved with several restart seed sets (`codesign ergonomics --seeds K`: "
        "the largest spread over them of the mean over subjects, from 0.8 m up), else assumed.\n"
    )
    return head + "\n".join(rows) + "\n" + note


def _nm(v: float, floor: float) -> str:
    """A torque (N m) for the table, marked † below the noise floor ``floor`` (N m)."""
    return f"{v:.2f}" + ("†" if v < floor else "")


def comparison_page(root: str | Path, shown: str | None = None) -> str:
    """The text of ``comparison.md`` from every ``root/<preset>/<effort>/profile.json``;
    ``shown``: the folder as the page names it in its command (default ``root``)."""
    root = Path(root)
    files = sorted(root.glob("*/*/profile.json"))
    if not files:
        from ..errors import CodesignError

        raise CodesignError(f"no profiles to tabulate: no {root}/<preset>/<effort>/profile.json")
    order = {"torque": 0, "strength": 1, "discomfort": 2}
    entries = [json.loads(f.read_text()) for f in files]
    entries.sort(key=lambda e: (e["setup"]["preset"] != "default", order.get(e["setup"]["effort"], 9)))
    shown = root.as_posix() if shown is None else shown
    return (
        "# Appendix B profile under each effort model (generated)\n\n"
        f"Rendered from `*/*/profile.json` by `codesign ergonomics --render-table {shown}`. "
        "Mean and std are over the subjects of |L5-S1 flexion torque| (N m); each profile's noise floor "
        "is in its row (a rise counts when the peak above 1.1 m exceeds the plateau's "
        "largest mean by more than it). Heights where fewer than half of the subjects converged are left out. "
        "Solve times: the profile's wall time, compile included, on a shared CPU (compare them only "
        "within one run of the commands).\n\n" + comparison_markdown(entries)
    )


def write_comparison(root: str | Path) -> Path:
    """Render ``root/comparison.md`` from every ``root/<preset>/<effort>/profile.json``."""
    out = Path(root) / "comparison.md"
    out.write_text(comparison_page(root))
    return out
