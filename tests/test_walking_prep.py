"""Fast host preparation of walking batches: template-spec compiles and one-transfer stacking
against per-design from-scratch compiles and per-design ``put_model`` + stack."""

from __future__ import annotations

import pickle

import jax
import mujoco
import numpy as np
import pytest

from codesign_jax.errors import ModelError
from codesign_jax.model import index_model
from codesign_jax.walking import batch, mjcf

DESIGN = np.array([1.2, 0.8, 1.3, 0.7, 1.1, 1.0, 0.9, 1.4])
LINK = 3  # a link whose CoM is moved to its origin in one variant (changes body_sameframe)


def _numeric_fields(m: mujoco.MjModel) -> dict[str, np.ndarray]:
    """Every numeric field of an MjModel, its option and its statistics."""
    out = {}
    for obj, prefix in ((m, ""), (m.opt, "opt."), (m.stat, "stat.")):
        for k in dir(obj):
            if k.startswith("_"):
                continue
            try:
                v = getattr(obj, k)
            except Exception:  # noqa: BLE001 - properties without a value for this model
                continue
            if isinstance(v, np.ndarray) or (isinstance(v, (int, float)) and not isinstance(v, bool)):
                out[prefix + k] = np.asarray(v)
    return out


def _max_relative_difference(a: mujoco.MjModel, b: mujoco.MjModel) -> tuple[float, str]:
    fa, fb = _numeric_fields(a), _numeric_fields(b)
    assert fa.keys() == fb.keys()
    worst, name = 0.0, ""
    for k, x in fa.items():
        y = fb[k]
        assert x.shape == y.shape and x.dtype == y.dtype, k
        if x.dtype.kind in "fc":
            d = float(np.max(np.abs(x - y) / (1.0 + np.abs(y)), initial=0.0))
        else:
            d = 0.0 if np.array_equal(x, y) else np.inf
        if d > worst:
            worst, name = d, k
    return worst, name


@pytest.fixture(scope="module")
def variants(design_space):
    """Three designs: default, DESIGN, and DESIGN with one link's CoM at its origin; own damping each."""
    models = design_space.apply_model(np.stack([design_space.default, DESIGN, DESIGN]))
    params = models.params.replace(
        com=models.params.com.at[2, LINK].set(0.0),
        inertia=models.params.inertia.at[2, LINK].set(np.diag([0.3, 0.2, 0.1])),
    )
    models = type(models)(models.topology, params)
    damping = np.random.default_rng(0).uniform(0.2, 3.0, (3, models.topology.num_dofs))
    return models, damping


def test_template_compile_equals_compile_from_scratch(variants):
    models, damping = variants
    fast = mjcf.compile_models(models, damping=damping, workers=1)
    for i in range(3):
        scratch = mjcf.compile_model(index_model(models, i), damping=damping[i])
        worst, name = _max_relative_difference(fast[i], scratch)
        assert worst <= 1e-12, f"design {i}: {name} differs by {worst}"
    # the designs do differ in the derived fields, so the comparison above can fail
    for f in ("body_subtreemass", "dof_invweight0", "body_invweight0", "actuator_acc0", "geom_rbound", "dof_M0"):
        assert not np.allclose(getattr(fast[0], f), getattr(fast[1], f)), f


def test_worker_processes_give_the_same_models(design_space):
    designs = np.clip(
        design_space.default * np.random.default_rng(1).uniform(0.9, 1.1, (2 * mjcf.MIN_DESIGNS_PER_WORKER, 8)),
        design_space.lower,
        design_space.upper,
    )
    models = design_space.apply_model(designs)
    serial = mjcf.compile_models(models, workers=1)
    pooled = mjcf.compile_models(models, workers=2)
    assert len(pooled) == len(designs)
    assert all(pickle.dumps(a) == pickle.dumps(b) for a, b in zip(serial, pooled))
    with pytest.raises(ModelError, match="workers"):
        mjcf.compile_models(models, workers=0)


@pytest.mark.parametrize("x64", [True, False], ids=["float64", "float32"])
def test_stack_compiled_equals_put_and_stack(variants, monkeypatch, x64):
    models, damping = variants
    mjs = mjcf.compile_models(models, damping=damping, workers=1)
    assert mjs[1].body_sameframe[LINK + 1] != mjs[2].body_sameframe[LINK + 1]  # the merge is exercised
    with jax.enable_x64(x64):
        calls = []
        put = batch.put
        monkeypatch.setattr(batch, "put", lambda m: calls.append(m) or put(m))
        fast = batch.stack_compiled(mjs)
        assert len(calls) == 1, "stack_compiled fell back to one put_model per variant"
        monkeypatch.undo()
        _check_stacked(fast, mjs)


def _check_stacked(fast, mjs):
    slow = batch.stack([batch.put(m) for m in mjs])
    assert jax.tree_util.tree_structure(fast) == jax.tree_util.tree_structure(slow)  # static fields included
    for (path, x), y in zip(jax.tree_util.tree_leaves_with_path(fast), jax.tree_util.tree_leaves(slow)):
        assert x.dtype == y.dtype and x.shape == y.shape, jax.tree_util.keystr(path)
        np.testing.assert_array_equal(np.asarray(x), np.asarray(y), err_msg=jax.tree_util.keystr(path))
    # each variant's own derived fields, as put_model gives them for that variant alone
    for i, m in enumerate(mjs):
        own = batch.put(m)
        for f in ("body_subtreemass", "body_invweight0", "dof_invweight0", "actuator_acc0", "dof_M0"):
            np.testing.assert_array_equal(np.asarray(getattr(fast, f))[i], np.asarray(getattr(own, f)), err_msg=f)
        assert float(fast.stat.meaninertia[i]) == float(own.stat.meaninertia)


def test_stack_compiled_rejects_other_structure(robot):
    from codesign_jax.robots import stickbot

    a = mjcf.compile_model(robot)
    b = mjcf.compile_model(stickbot(("l_knee", "r_knee")))
    with pytest.raises(ModelError, match="model 1 differs .* static fields"):
        batch.stack_compiled([a, b])
    with pytest.raises(ModelError, match="at least one"):
        batch.stack_compiled([])
