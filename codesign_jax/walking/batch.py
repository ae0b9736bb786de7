"""Many designs of one topology as one batched MJX model.

Each variant is compiled by MuJoCo on the host (so every derived field MuJoCo
computes at compile time, such as subtree masses, inverse weights,
``dof_M0`` and actuator terms, is that variant's own), put on the device with
``mjx.put_model`` and the array fields are stacked along a leading axis. Static
(NumPy) fields must agree between variants: they are the structure (ids, types,
addresses); any that differ are named in the error, except fields that our
models never read (listed in ``UNUSED_STATIC``) and the ``*_sameframe``
shortcut flags, which are set to the general value 0 where variants differ.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence

import jax
import jax.numpy as jnp
import mujoco
import numpy as np
from mujoco import mjx

from ..errors import ModelError

# static fields that vary with geometry but are only read for height-field collisions (none here)
UNUSED_STATIC = ("geom_rbound_hfield",)


def put(mj: mujoco.MjModel) -> mjx.Model:
    """``mjx.put_model`` with the JAX implementation (the one that vmaps over models)."""
    return mjx.put_model(mj, impl="jax")


def _static_fields(obj, prefix=""):
    out = {}
    for f in dataclasses.fields(obj):
        v = getattr(obj, f.name)
        if dataclasses.is_dataclass(v) and not isinstance(v, type):
            out.update(_static_fields(v, f"{prefix}{f.name}."))
        elif not isinstance(v, jax.Array):
            out[f"{prefix}{f.name}"] = v
    return out


def _equal(a, b) -> bool:
    if isinstance(a, np.ndarray) or isinstance(b, np.ndarray):
        return np.shape(a) == np.shape(b) and np.array_equal(a, b, equal_nan=True)
    if isinstance(a, tuple) and isinstance(b, tuple):
        return len(a) == len(b) and all(_equal(x, y) for x, y in zip(a, b))
    try:
        return bool(a == b)
    except Exception:  # noqa: BLE001 - objects without a usable equality
        return a is b


def stack(models: Sequence[mjx.Model]) -> mjx.Model:
    """Stack MJX models of one structure along a new leading axis.

    Raises:
        ModelError: when a static field differs between variants (named in the message).
    """
    if not models:
        raise ModelError("stack needs at least one MJX model")
    models = _merge_sameframe(list(models))
    ref = _static_fields(models[0])
    fixed = []
    for i, m in enumerate(models):
        diff = [k for k, v in _static_fields(m).items() if not _equal(v, ref[k])]
        bad = [k for k in diff if k.split(".")[-1] not in UNUSED_STATIC]
        if bad:
            raise ModelError(
                f"MJX model {i} differs from model 0 in static fields {bad}: variants must share one structure"
            )
        if diff:  # align the unused static fields so the pytree structures match
            m = m.replace(
                _impl=m._impl.replace(**{k.split(".")[-1]: getattr(models[0]._impl, k.split(".")[-1]) for k in diff})
            )
        fixed.append(m)
    return jax.tree_util.tree_map(lambda *xs: jnp.stack(xs), *fixed)


SAMEFRAME = ("body_sameframe", "geom_sameframe", "site_sameframe")


def _merge_sameframe(models: list[mjx.Model]) -> list[mjx.Model]:
    """Where variants disagree on a ``*_sameframe`` shortcut flag, use 0 (the general transform) for all.

    The flag only lets MuJoCo skip a frame transform when e.g. a CoM sits at the body origin;
    0 is correct for every variant, so this keeps results exact.
    """
    changes = {}
    for name in SAMEFRAME:
        values = [getattr(m, name, None) for m in models]
        if values[0] is None or isinstance(values[0], jax.Array):
            continue
        arr = np.stack([np.asarray(v) for v in values])
        if not (arr == arr[0]).all():
            changes[name] = np.where((arr == arr[0]).all(0), arr[0], 0).astype(arr.dtype)
    return [m.replace(**changes) for m in models] if changes else models


def take(batched: mjx.Model, i) -> mjx.Model:
    """Variant ``i`` (or an index array) of a stacked model."""
    return jax.tree_util.tree_map(lambda x: x[i], batched)


def repeat(batched: mjx.Model, counts: int) -> mjx.Model:
    """Each variant repeated ``counts`` times (variant-major), e.g. designs x gaits."""
    return jax.tree_util.tree_map(lambda x: jnp.repeat(x, counts, axis=0), batched)
