"""Models of a configuration: its design space and its humans (reference subjects or generated)."""

from __future__ import annotations

from typing import Any

import numpy as np

from ..config import DesignConfig, HumansConfig
from ..errors import ConfigError


def design_space(design: DesignConfig, dtype: str = "float64"):
    """The :class:`~codesign_jax.design.DesignSpace` of a ``[design]`` table, on a model of ``dtype``."""
    from ..design import DesignSpace
    from ..robots.stickbot import PAPER_DESIGN_GROUPS, stickbot

    if design.space != "stickbot":
        raise ConfigError(f"design.space: unknown design space '{design.space}' (known: stickbot)")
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


def build_humans(humans: HumansConfig, reference_dir=None, **kwargs) -> list[tuple[str, Any]]:
    """The configured human models, as ``(label, model)``; keyword arguments go to the builders.

    ``reference_dir`` (the reference root or its ``human/`` folder) is where reference
    subjects are read from; default ``$CODESIGN_REFERENCE_DIR``.
    """
    try:
        from ..robots import human
    except ImportError as e:
        raise ConfigError(
            f"humans: the human model builder (codesign_jax.robots.human) is not available: {e}"
        ) from None
    out = []
    for label, spec in human_specs(humans):
        if "subject" in spec:
            out.append((label, human.reference_human(spec["subject"], reference_dir=reference_dir, **kwargs)))
        else:
            out.append((label, human.generate_human(spec["height"], spec["mass"], **kwargs)))
    return out
