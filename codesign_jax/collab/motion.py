"""The human's lifting motion: up/down cosine cycles of the load height at a given peak speed.

A motion starts at the collaboration range's low end (the same start for every
design, so the human alone and the human with any robot move the box along the
same path) and goes ``cycles`` times up to ``top`` and back:

``h(t) = start + s a (1 - cos(omega min(t, t_end)))``, ``a = |top - start| / 2``,
``omega = speed / a``, ``t_end = cycles 2 pi / omega``, ``s = sign(top - start)``;

after ``t_end`` the load rests where the last cycle ended (at ``start`` for whole
cycles, at ``top`` for half ones), so the height is continuous for any ``cycles``.
"""

from __future__ import annotations

from typing import NamedTuple

import jax.numpy as jnp
import numpy as np

from .plan import CollabError


class Motion(NamedTuple):
    """A lifting motion of the human (arrays; batch them).

    Attributes: top: load height at the top of each cycle (m, box centre above the floor);
    speed: peak vertical hand speed (m/s); payload: kg added to the box;
    cycles: number of up/down cycles (0.5: up only).
    """

    top: jnp.ndarray
    speed: jnp.ndarray
    payload: jnp.ndarray
    cycles: jnp.ndarray


def check_motions(m: Motion) -> None:
    """Raise CollabError on a non-positive speed or top height, or a negative payload or cycle count."""
    a = {k: np.asarray(v, float) for k, v in m._asdict().items()}
    if not np.all(np.isfinite(a["speed"]) & (a["speed"] > 0)):
        raise CollabError(f"motion speed must be positive, got {a['speed'].tolist()}")
    if not np.all(a["payload"] >= 0) or not np.all(a["cycles"] >= 0):
        raise CollabError("motion payload and cycles must be >= 0")
    if not np.all(np.isfinite(a["top"]) & (a["top"] > 0)):
        raise CollabError(f"motion top height must be positive, got {a['top'].tolist()}")


def trajectory(motion: Motion, start, t):
    """Load height offset from ``start`` and its first two derivatives at time ``t`` (s).

    Returns ``(dh, v, a)`` in m, m/s, m/s^2 (traceable; broadcast over ``t``).
    """
    amp = jnp.abs(motion.top - start) / 2
    omega = motion.speed / jnp.maximum(amp, 1e-6)
    t_end = motion.cycles * 2 * jnp.pi / omega
    sgn = jnp.sign(motion.top - start)
    on = t < t_end
    tc = jnp.minimum(t, t_end)
    dh = sgn * amp * (1 - jnp.cos(omega * tc))
    v = jnp.where(on, sgn * amp * omega * jnp.sin(omega * tc), 0.0)
    a = jnp.where(on, sgn * amp * omega**2 * jnp.cos(omega * tc), 0.0)
    return dh, v, a


def motion_duration(start: float, motion_top: float, speed: float, cycles: float) -> float:
    """Seconds of ``cycles`` up/down cycles from ``start`` to ``motion_top`` at peak ``speed``."""
    amp = abs(motion_top - start) / 2
    return float(cycles * 2 * np.pi * amp / speed) if amp > 0 else 0.0


def motions(top, speed, payload, cycles=1.0, dtype=None) -> Motion:
    """Broadcast motion parameters to one batch (validated; default dtype: JAX's default float)."""
    arrs = np.broadcast_arrays(*(np.asarray(x, float) for x in (top, speed, payload, cycles)))
    m = Motion(*(jnp.asarray(np.atleast_1d(a), dtype) for a in arrs))
    check_motions(m)
    return m
