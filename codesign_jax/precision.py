"""Full float32 precision for the project's programs: every matrix product at ``HIGHEST`` on any backend.

JAX's default matrix-product precision lets a GPU compute float32 products with
reduced-precision tensor-core kernels (TF32: a 10-bit mantissa, about 1e-3 relative),
which the posture solver cannot work with: the products feed Gauss-Newton systems and
constraint residuals measured to 1e-4 m. Every program that scores designs is therefore
traced under ``jax.default_matmul_precision("highest")`` here, locally: the user's
global JAX configuration is left as it is. On the CPU the precision changes nothing
(its float32 products are always full precision).

:func:`reduced_precision_products` reads a lowered program and lists its matrix products
that would run at any other precision, so a CPU test can check what a GPU would do.
"""

from __future__ import annotations

import functools
import re
from collections.abc import Callable
from typing import Any

import jax

#: The matrix-product precision of every scoring program.
MATMUL_PRECISION = "highest"


def full_precision(fn: Callable) -> Callable:
    """``fn`` traced with every matrix product at :data:`MATMUL_PRECISION` (for ``jax.jit``)."""

    @functools.wraps(fn)
    def traced(*args, **kwargs):
        with jax.default_matmul_precision(MATMUL_PRECISION):
            return fn(*args, **kwargs)

    return traced


def precise_jit(fn: Callable, **jit_kwargs: Any):
    """``jax.jit`` of :func:`full_precision` ``(fn)``."""
    return jax.jit(full_precision(fn), **jit_kwargs)


_DOT = re.compile(r"stablehlo\.(dot_general|dot|convolution)\b")
_HIGHEST = re.compile(r"precision\s*=\s*\[\s*HIGHEST\s*,\s*HIGHEST\s*\]")


def reduced_precision_products(lowered_text: str) -> list[str]:
    """The matrix products (``dot_general``, ``dot``, ``convolution``) of a lowered program's
    StableHLO text (``jax.jit(f).lower(...).as_text()``) whose precision is not ``HIGHEST``
    for both operands; integer products are left out (they are exact)."""
    bad = []
    for line in lowered_text.splitlines():
        if _DOT.search(line) and not _HIGHEST.search(line):
            if re.search(r"->\s*tensor<[^>]*x?(i|ui)\d+>", line):
                continue
            bad.append(line.strip())
    return bad


def count_products(lowered_text: str) -> int:
    """Number of matrix products in a lowered program's StableHLO text."""
    return sum(1 for line in lowered_text.splitlines() if _DOT.search(line))


__all__ = ["MATMUL_PRECISION", "count_products", "full_precision", "precise_jit", "reduced_precision_products"]
