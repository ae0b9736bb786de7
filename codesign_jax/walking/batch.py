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


def _getter(key: str):
    """A function reading the MjModel value behind the MJX field ``key`` (e.g. ``body_mass``,
    ``opt.timestep``, ``stat.meaninertia``, ``opt._impl.o_margin``, ``_impl.dof_hasfrictionloss``)
    as ``put_model`` derives it; raises ``KeyError`` for a field without a known source."""
    parts = key.split(".")
    name = parts[-1]
    if parts[0] in ("opt", "stat"):
        if name == "has_fluid_params":
            return lambda m: bool(m.opt.density > 0 or m.opt.viscosity > 0 or np.any(m.opt.wind))
        if name not in dir(mujoco.MjOption if parts[0] == "opt" else mujoco.MjStatistic):
            raise KeyError(key)
        return lambda m: getattr(getattr(m, parts[0]), name)
    if parts[0] == "_impl":
        if name in ("dof_hasfrictionloss", "tendon_hasfrictionloss"):
            source = name.replace("hasfrictionloss", "frictionloss")
            return lambda m: getattr(m, source) > 0
        raise KeyError(key)
    if len(parts) != 1 or not hasattr(mujoco.MjModel, name):
        raise KeyError(key)
    return lambda m: getattr(m, name)


# ``_impl`` fields that hold for every model without meshes and tendon wraps (put_model's constants)
_IMPL_CONSTANT = ("wrap_inside_maxiter", "wrap_inside_tolerance", "wrap_inside_z_init", "is_wrap_inside", "mesh_convex")


def _same(source, value) -> bool:
    """Whether an MjModel value equals the static MJX field ``value`` (an array, number, enum or bytes)."""
    if isinstance(value, np.ndarray):
        return _equal(np.asarray(source), value)
    try:
        return _equal(type(value)(source), value)
    except (TypeError, ValueError):
        return False


def stack_compiled(mj_models: Sequence[mujoco.MjModel]) -> mjx.Model:
    """Batched MJX model of compiled variants of one structure, same as ``stack([put(m) ...])``.

    Only the first variant goes through ``mjx.put_model`` (for the structure and the static
    fields); every traced field is read from each ``MjModel``, stacked in NumPy and moved to
    the device once per field, instead of one ``put_model`` per variant and a stack on the
    device. Static fields are checked against the first variant as :func:`stack` does, and
    each traced field of the first variant is checked against ``put_model``'s value, so a
    field that the MJX version derives differently is caught rather than copied.
    Models with meshes or tendon wraps (whose MJX fields are derived in Python) go through
    :func:`stack`.

    Raises:
        ModelError: when a static field differs between variants (named in the message).
    """
    if not mj_models:
        raise ModelError("stack_compiled needs at least one MuJoCo model")
    if any(m.nmesh or m.nwrap for m in mj_models):
        return stack([put(m) for m in mj_models])
    ref = put(mj_models[0])
    static = {
        k: v
        for k, v in _static_fields(ref).items()
        if k.split(".")[-1] not in UNUSED_STATIC and not (k.startswith("_impl.") and k.split(".")[-1] in _IMPL_CONSTANT)
    }
    leaves = jax.tree_util.tree_leaves_with_path(ref)
    keys = [jax.tree_util.keystr(path, simple=True, separator=".") for path, _ in leaves]
    try:
        get_static = {k: _getter(k) for k in static}
        get_traced = [_getter(k) for k in keys]
    except KeyError:  # a field this function does not know how to read: the general path
        return stack([put(m) for m in mj_models])
    first = mj_models[0]
    if not all(_same(get(first), static[k]) for k, get in get_static.items()) or not all(
        np.array_equal(np.asarray(get(first)).reshape(x.shape).astype(x.dtype), np.asarray(x))
        for get, (_, x) in zip(get_traced, leaves)
    ):  # put_model derives a field differently than read here: the general path
        return stack([put(m) for m in mj_models])
    bad: dict[int, list[str]] = {}
    changes = {}
    for k, get in get_static.items():
        v = static[k]
        if isinstance(v, np.ndarray):
            values = [np.asarray(get(m)) for m in mj_models]
            if all(w.shape == v.shape for w in values):
                arr = np.stack(values)
                differs = ~(arr == v).reshape(len(values), -1).all(1)
            else:
                arr, differs = None, np.array([not _same(w, v) for w in values])
        else:
            arr, differs = None, np.array([not _same(get(m), v) for m in mj_models])
        if not differs.any():
            continue
        if (
            k in SAMEFRAME and arr is not None
        ):  # the general transform (0) wherever the variants' shortcut flags disagree
            changes[k] = np.where((arr == arr[0]).all(0), arr[0], 0).astype(v.dtype)
            continue
        for i in np.nonzero(differs)[0]:
            bad.setdefault(int(i), []).append(k)
    if bad:
        i = min(bad)
        raise ModelError(
            f"MJX model {i} differs from model 0 in static fields {bad[i]}: variants must share one structure"
        )
    if changes:
        ref = ref.replace(**changes)
    # one host-to-device transfer for all fields (no per-variant puts, no device-side stacking)
    stacked = jax.device_put(
        [
            np.stack([np.asarray(get(m)).reshape(x.shape) for m in mj_models]).astype(x.dtype)
            for get, (_, x) in zip(get_traced, leaves)
        ]
    )
    return jax.tree_util.tree_unflatten(jax.tree_util.tree_structure(ref), stacked)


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
