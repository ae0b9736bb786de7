"""Verdicts on scored designs: the one definition of each comparison the reports make.

Every report that says whether an optimized design beats another (``codesign optimize``,
``codesign hardware``, the effort comparison page) calls these on numbers
:func:`~codesign_jax.problem.aggregate` (or a report row built from it) gives, so one
comparison gives one answer everywhere.

* :func:`l5s1_below`: the optimized design's |L5-S1| below the original's at every height
  the original reaches, by more than the restart noise where it is given.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence


def _magnitude(v) -> float | None:
    """|v| as a float; None where there is no number (None or NaN: the posture did not converge)."""
    if v is None:
        return None
    v = abs(float(v))
    return None if math.isnan(v) else v


@dataclasses.dataclass(frozen=True)
class L5S1Verdict:
    """:func:`l5s1_below`'s answer, per height keyed ``f"{h:g}"`` (m).

    Attributes:
        below: at each height the original reaches, whether the optimized |L5-S1| is below the
            original's by more than the noise (False where the optimized posture is infeasible).
        margins: at those heights, ``|original| - |optimized|`` (N m; None where infeasible).
        unreached: heights the original does not reach (not compared).
    """

    below: dict[str, bool]
    margins: dict[str, float | None]
    unreached: tuple[float, ...]

    @property
    def every_height(self) -> bool | None:
        """Below at every compared height; None where no height is compared."""
        return all(self.below.values()) if self.below else None


def l5s1_below(original: Sequence, optimized: Sequence, heights: Sequence[float], noise=None) -> L5S1Verdict:
    """Whether the optimized design lowers the human's |L5-S1| against the original at every height the
    original reaches.

    Args:
        original, optimized: (H,) L5-S1 torques (N m, signed or not); None or NaN where the
            design's posture at that height did not converge.
        heights: (H,) load heights (m).
        noise: (H,) restart noise (N m) the margin must exceed, None at a height where it is
            unknown (then that height fails); None: no noise, the margin must be positive.
    """
    if not len(original) == len(optimized) == len(heights):
        raise ValueError(f"l5s1_below: {len(original)}, {len(optimized)} and {len(heights)} values for the heights")
    below, margins, unreached = {}, {}, []
    for i, h in enumerate(heights):
        o, n = _magnitude(original[i]), _magnitude(optimized[i])
        if o is None:
            unreached.append(float(h))
            continue
        margin = None if n is None else o - n
        floor = 0.0 if noise is None else noise[i]
        margins[f"{h:g}"] = margin
        below[f"{h:g}"] = margin is not None and floor is not None and margin > floor
    return L5S1Verdict(below, margins, tuple(unreached))


__all__ = ["L5S1Verdict", "l5s1_below"]
