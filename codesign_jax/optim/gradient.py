"""Projected gradient descent with Adam moments, written on ``jax.numpy`` (no optax)."""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from typing import NamedTuple

import jax
import jax.numpy as jnp
from jax import lax

from ..errors import CodesignError


@dataclasses.dataclass(frozen=True)
class AdamSettings:
    """Step size and moment decay of :func:`adam_minimize`."""

    steps: int = 200
    learning_rate: float = 1e-2
    beta1: float = 0.9
    beta2: float = 0.999
    eps: float = 1e-8

    def __post_init__(self) -> None:
        if self.steps < 1 or not self.learning_rate > 0:
            raise CodesignError("Adam needs steps >= 1 and a positive learning rate")


class AdamResult(NamedTuple):
    x: jax.Array
    value: jax.Array
    history: jax.Array


def adam_minimize(
    f: Callable[[jax.Array], jax.Array], x0: jax.Array, lower, upper, settings: AdamSettings = AdamSettings()
) -> AdamResult:
    """Minimize a scalar ``f`` over the box [lower, upper] by projected Adam (pure, vmap-able).

    The best iterate seen is returned, so the result is never worse than ``x0``.
    """
    lower = jnp.asarray(lower, x0.dtype)
    upper = jnp.asarray(upper, x0.dtype)
    vg = jax.value_and_grad(f)

    def step(carry, t):
        x, m, v, best_x, best_f = carry
        val, g = vg(x)
        g = jnp.where(jnp.isfinite(g), g, 0.0)
        better = jnp.isfinite(val) & (val < best_f)
        best_x = jnp.where(better, x, best_x)
        best_f = jnp.where(better, val, best_f)
        m = settings.beta1 * m + (1 - settings.beta1) * g
        v = settings.beta2 * v + (1 - settings.beta2) * g * g
        mhat = m / (1 - settings.beta1 ** (t + 1))
        vhat = v / (1 - settings.beta2 ** (t + 1))
        x = jnp.clip(x - settings.learning_rate * mhat / (jnp.sqrt(vhat) + settings.eps), lower, upper)
        return (x, m, v, best_x, best_f), val

    x0 = jnp.clip(x0, lower, upper)
    init = (x0, jnp.zeros_like(x0), jnp.zeros_like(x0), x0, jnp.asarray(jnp.inf, x0.dtype))
    (x, _m, _v, best_x, best_f), hist = lax.scan(step, init, jnp.arange(settings.steps, dtype=x0.dtype))
    fx = f(x)
    final_better = jnp.isfinite(fx) & (fx < best_f)
    return AdamResult(x=jnp.where(final_better, x, best_x), value=jnp.where(final_better, fx, best_f), history=hist)
