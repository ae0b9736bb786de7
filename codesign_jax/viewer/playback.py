"""Walking rollouts stored in a results folder (``walking/*.npz``) for timeline playback.

A rollout file holds, as plain arrays (read with ``allow_pickle=False``):

* either ``q`` (T, nq): the robot configuration per frame, or ``base_pos`` (T, 3),
  ``base_quat`` (T, 4) (w, x, y, z) and ``joints`` (T, num_dofs);
* ``t`` (T,) times in s, or ``dt`` (scalar) the frame interval (default 0.01 s);
* optionally ``design`` (n,): the design vector walked, and ``candidate``: its row.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np

from .results import ResultsError, safe_path

WALKING = "walking"
DEFAULT_DT = 0.01  # s


@dataclasses.dataclass(frozen=True)
class Rollout:
    """One stored walking rollout.

    Attributes:
        name: file name inside ``walking/``.
        t: (T,) frame times (s).
        q: (T, nq) robot configurations.
        design: (n,) design vector, or None (the selected candidate is shown).
        candidate: row of the candidate, or None.
    """

    name: str
    t: np.ndarray
    q: np.ndarray
    design: np.ndarray | None
    candidate: int | None

    @property
    def num_frames(self) -> int:
        return len(self.t)


def find_rollouts(root: Path) -> list[str]:
    """Names of the ``walking/*.npz`` files of a results folder (none when the folder is absent).

    Files (or a ``walking`` folder) that are symlinks leading outside the results folder are skipped.
    """
    try:
        folder = safe_path(root, WALKING)
    except ResultsError:
        return []
    if not folder.is_dir():
        return []
    names = []
    for p in sorted(folder.glob("*.npz")):
        try:
            safe_path(root, WALKING, p.name)
        except ResultsError:
            continue
        names.append(p.name)
    return names


def load_rollout(root: Path, name: str, nq: int) -> Rollout:
    """Read ``walking/<name>`` of a results folder for a robot of ``nq`` coordinates.

    Raises:
        ResultsError: a name with a path in it, a file outside the folder, unreadable
            or missing arrays, shapes that do not match ``nq``, non-finite values.
    """
    if Path(name).name != name or not name.endswith(".npz"):
        raise ResultsError(f"walking rollout '{name}': expected a plain .npz file name inside {WALKING}/")
    path = safe_path(root, WALKING, name)
    try:
        with np.load(path, allow_pickle=False) as data:
            arrays = {k: np.asarray(data[k]) for k in data.files}
    except (OSError, ValueError, EOFError) as e:
        raise ResultsError(f"{path}: cannot read the walking rollout ({e})") from None
    if "q" in arrays:
        q = arrays["q"].astype(float)
    elif {"base_pos", "base_quat", "joints"} <= set(arrays):
        q = np.concatenate([arrays["base_pos"], arrays["base_quat"], arrays["joints"]], axis=-1).astype(float)
    else:
        raise ResultsError(
            f"{path}: a rollout needs 'q' or 'base_pos' + 'base_quat' + 'joints'; found {sorted(arrays)}"
        )
    if q.ndim != 2 or q.shape[1] != nq or len(q) == 0:
        raise ResultsError(f"{path}: configurations have shape {q.shape}, expected (T, {nq})")
    if "t" in arrays:
        t = arrays["t"].astype(float).reshape(-1)
    else:
        dt = float(arrays["dt"]) if "dt" in arrays else DEFAULT_DT
        t = np.arange(len(q)) * dt
    if len(t) != len(q):
        raise ResultsError(f"{path}: {len(t)} times for {len(q)} configurations")
    if not (np.all(np.isfinite(q)) and np.all(np.isfinite(t))):
        raise ResultsError(f"{path}: the rollout has non-finite values")
    q[:, 3:7] /= np.linalg.norm(q[:, 3:7], axis=1, keepdims=True)
    design = arrays["design"].astype(float).reshape(-1) if "design" in arrays else None
    candidate = int(arrays["candidate"]) if "candidate" in arrays else None
    return Rollout(name, t, q, design, candidate)
