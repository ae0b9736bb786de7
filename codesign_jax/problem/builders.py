"""Models of a configuration: its design space and its humans (reference subjects or generated)."""

from __future__ import annotations

from typing import Any

import numpy as np

from ..choices import DESIGN_SPACES
from ..config import DesignConfig, HumansConfig
from ..errors import ConfigError


def design_space(design: DesignConfig, dtype: str = "float64"):
    """The :class:`~codesign_jax.design.DesignSpace` of a ``[design]`` table, on a model of ``dtype``."""
    from ..design import DesignSpace
    from ..robots.stickbot import PAPER_DESIGN_GROUPS, stickbot

    if design.space != "stickbot":  # the one entry of codesign_jax.choices.DESIGN_SPACES
        raise ConfigError(f"design.space: unknown design space '{design.space}' (known: {', '.join(DESIGN_SPACES)})")
    return DesignSpace(stickbot(dtype=np.dtype(dtype)), PAPER_DESIGN_GROUPS, densities=design.densities)


def human_specs(humans: HumansConfig) -> list[tuple[str, dict[str, Any]]]:
    """Labels and parameters of the configured humans, deterministic from the population seed.

    Reference subjects give ``("s04", {"subject": 4})``; ``generated`` subjects give
    ``("gs04", {"height": 1.82, "mass": 72.7})`` (a generated human of the subject's
    height and mass, no reference files needed); a generated population gives
    ``("g00", {"height": m, "mass": kg})`` with height and mass drawn uniformly in their ranges.
    """
    from ..robots.human import REFERENCE_SUBJECTS

    specs: list[tuple[str, dict[str, Any]]] = [(f"s{s:02d}", {"subject": s}) for s in humans.subjects]
    for s in getattr(humans, "generated", ()):
        ref = REFERENCE_SUBJECTS[s]
        specs.append((f"gs{s:02d}", {"height": ref.height_m, "mass": ref.mass_kg}))
    p = humans.population
    if p is not None:
        rng = np.random.default_rng(np.random.SeedSequence([p.seed, 0x48554D]))
        u = rng.random((p.count, 2))
        for i, (a, b) in enumerate(u):
            height = p.height[0] + a * (p.height[1] - p.height[0])
            mass = p.mass[0] + b * (p.mass[1] - p.mass[0])
            specs.append((f"g{i:02d}", {"height": round(float(height), 4), "mass": round(float(mass), 3)}))
    return specs


def build_human(spec: dict[str, Any], reference_dir=None, **kwargs):
    """One human model of a :func:`human_specs` entry: a reference subject read from ``reference_dir``
    (default ``$CODESIGN_REFERENCE_DIR``), or a human generated from its height and mass."""
    try:
        from ..robots import human
    except ImportError as e:
        raise ConfigError(
            f"humans: the human model builder (codesign_jax.robots.human) is not available: {e}"
        ) from None
    if "subject" in spec:
        return human.reference_human(spec["subject"], reference_dir=reference_dir, **kwargs)
    return human.generate_human(spec["height"], spec["mass"], **kwargs)


def build_humans(humans: HumansConfig, reference_dir=None, **kwargs) -> list[tuple[str, Any]]:
    """The configured human models, as ``(label, model)``; keyword arguments go to the builders.

    ``reference_dir`` (the reference root or its ``human/`` folder) is where reference
    subjects are read from; default ``$CODESIGN_REFERENCE_DIR``.
    """
    return [(label, build_human(spec, reference_dir, **kwargs)) for label, spec in human_specs(humans)]


def resolve_humans(humans: HumansConfig, reference_dir=None) -> tuple[HumansConfig, str]:
    """(the humans to build, a note saying which): the configured reference subjects where their files
    are found (``reference_dir``, ``$CODESIGN_REFERENCE_DIR``, the default places: the one search order
    of every command), otherwise generated humans of the same subjects' height and mass.

    The note names the folder relative to the working directory (it is saved in results, which
    must not name the machine).
    """
    import dataclasses
    import os

    from ..reference import ENV_VAR, find_reference_dir, part_dir

    if not humans.subjects:
        return humans, "humans as configured"
    root = find_reference_dir(reference_dir, need="human")
    if root is not None:
        folder = part_dir(root, "human")
        if all((folder / f"humanSubject{s:02d}_48dof.urdf").is_file() for s in humans.subjects):
            return humans, f"reference subjects {list(humans.subjects)} read from {os.path.relpath(folder)}"
    generated = tuple(dict.fromkeys(humans.generated + humans.subjects))
    note = (
        f"no reference subjects found (give --reference-dir or set ${ENV_VAR}): using generated humans of the "
        f"height and mass of subjects {list(humans.subjects)}"
    )
    return dataclasses.replace(humans, subjects=(), generated=generated), note
