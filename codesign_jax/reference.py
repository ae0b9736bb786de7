"""Where the reference models are: one search order for every command and the Python API.

The reference folder holds ``human/humanSubject0N_48dof.urdf`` (the 8 reference
subjects) and ``robot/model*.urdf`` (the original robot, designs A, B and C). It is
looked for, in this order:

1. the folder given explicitly (``--reference-dir DIR`` or ``reference_dir=...``);
2. the environment variable ``$CODESIGN_REFERENCE_DIR``;
3. ``../shared/reference`` relative to the current directory, then relative to the
   repository root (the folder holding this package's source tree).

A folder given explicitly (1 or 2) that lacks the files is an error, never skipped
silently; the default locations (3) are only tried. A command that cannot do without
the files raises :class:`ReferenceNotFoundError`, which names every path tried and
how to point at the folder.
"""

from __future__ import annotations

import os
from pathlib import Path

from .errors import ModelError

#: Environment variable naming the reference folder.
ENV_VAR = "CODESIGN_REFERENCE_DIR"

#: Default locations, relative to the current directory and to the repository root.
DEFAULT_RELATIVE = Path("..") / "shared" / "reference"

#: What the parts of the reference folder hold (the ``need`` argument below).
PARTS = {"human": "human/humanSubject0N_48dof.urdf", "robot": "robot/model_C.urdf"}

HOW_TO = f"pass --reference-dir DIR (reference_dir=... in Python) or set ${ENV_VAR} to the folder holding " + (
    " and ".join(PARTS.values())
)


class ReferenceNotFoundError(ModelError):
    """No folder of reference models where they were looked for."""


def repository_root() -> Path:
    """The folder above the ``codesign_jax`` package (the repository root in a source checkout)."""
    return Path(__file__).resolve().parent.parent


def default_dirs() -> list[Path]:
    """The default locations, in search order (duplicates removed)."""
    out: list[Path] = []
    for base in (Path.cwd(), repository_root()):
        p = (base / DEFAULT_RELATIVE).resolve()
        if p not in out:
            out.append(p)
    return out


def _part(root: Path, need: str | None) -> Path | None:
    """``root``'s folder for ``need`` ('human', 'robot' or None for either), None if absent.

    A folder may be the reference root or, for 'human', the ``human/`` folder itself.
    """
    if need is None:
        return root if any((root / k).is_dir() for k in PARTS) else None
    if (root / need).is_dir():
        return root / need
    if need == "human" and any(root.glob("humanSubject*_48dof.urdf")):
        return root
    return None


def candidates(given: str | os.PathLike | None = None) -> list[tuple[str, Path | None]]:
    """(where it came from, path) in search order; path None where the source is not set."""
    env = os.environ.get(ENV_VAR) or None
    out: list[tuple[str, Path | None]] = [
        ("--reference-dir", Path(given) if given is not None else None),
        (f"${ENV_VAR}", Path(env) if env else None),
    ]
    labels = ("default, from the current directory", "default, from the repository root")
    out += [(label, p) for label, p in zip(labels, default_dirs())]
    return out


def find_reference_dir(given: str | os.PathLike | None = None, need: str | None = None) -> Path | None:
    """The reference root (or, for ``need='human'``, possibly the human folder itself), None if none is found.

    Args:
        given: the folder given explicitly (``--reference-dir``); None to search.
        need: 'human' or 'robot': the part of the folder that must be present (None: either).

    Raises:
        ReferenceNotFoundError: ``given`` or ``$CODESIGN_REFERENCE_DIR`` is set but lacks the part
            (an explicit choice is never skipped).
    """
    for source, path in candidates(given):
        if path is None:
            continue
        if _part(path, need) is not None:
            return path
        if not source.startswith("default"):
            what = PARTS.get(need, " or ".join(PARTS.values())) if need else " or ".join(PARTS.values())
            raise ReferenceNotFoundError(f"{source} {path}: no {what} there; {HOW_TO}")
    return None


def require_reference_dir(given: str | os.PathLike | None = None, need: str | None = None, why: str = "") -> Path:
    """Like :func:`find_reference_dir`, but a missing folder is an error naming every path tried.

    Args:
        given: the folder given explicitly (``--reference-dir``); None to search.
        need: 'human' or 'robot' (None: either).
        why: what the files are needed for, for the message (e.g. "design C").
    """
    found = find_reference_dir(given, need)
    if found is not None:
        return found
    tried = "; ".join(f"{src}: {'not set' if p is None else p}" for src, p in candidates(given))
    what = f" (needed for {why})" if why else ""
    raise ReferenceNotFoundError(f"reference models not found{what}; tried {tried}. {HOW_TO}")


def part_dir(root: str | os.PathLike, need: str) -> Path:
    """``root``'s ``human/`` or ``robot/`` folder (``root`` itself if it is that folder)."""
    root = Path(root)
    return _part(root, need) or root / need


def activate(given: str | os.PathLike | None) -> None:
    """Make ``given`` (``--reference-dir``) the folder this process and its children find first.

    Checked at once, so that a wrong folder fails before any work; it is passed on
    through ``$CODESIGN_REFERENCE_DIR`` so that code deep in a run (model builders)
    needs no argument for it.
    """
    if given is None:
        return
    path = Path(given)
    if not path.is_dir():
        raise ReferenceNotFoundError(f"--reference-dir {path}: no such folder; {HOW_TO}")
    if _part(path, None) is None and _part(path, "human") is None:
        raise ReferenceNotFoundError(f"--reference-dir {path}: no {' or '.join(PARTS.values())} there; {HOW_TO}")
    os.environ[ENV_VAR] = str(path.resolve())
