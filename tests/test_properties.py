"""Property tests over random inputs (hypothesis): random streams, batching, statics' linearity in gravity and load."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from statics_helpers import paper_models, random_configuration

from codesign_jax.dynamics import gravity_vector
from codesign_jax.model import Model
from codesign_jax.statics import evaluate, lifting_scene
from codesign_jax.statics.batch import with_load_mass
from codesign_jax.tasks.keys import candidate_key

FAST = settings(max_examples=8, deadline=None)
designs = st.lists(st.floats(0.5, 2.0, allow_nan=False, width=64), min_size=8, max_size=8).map(np.asarray)


def _key_data(key):
    return tuple(np.asarray(jax.random.key_data(key)).ravel().tolist())


_key = jax.jit(candidate_key)
_keys = jax.jit(jax.vmap(candidate_key, in_axes=(None, 0)))


# ---- candidate keys: a hash of the design's exact bytes and the seed -------------------------------
distinct_designs = st.lists(st.floats(0.5, 2.0, allow_nan=False), min_size=8, max_size=8, unique=True).map(np.asarray)


@FAST
@given(distinct_designs, st.permutations(range(8)).filter(lambda p: list(p) != list(range(8))))
def test_permuted_designs_get_distinct_keys(d, perm):
    k = jax.random.PRNGKey(0)
    assert _key_data(_key(k, jnp.asarray(d))) != _key_data(_key(k, jnp.asarray(d[list(perm)])))


@FAST
@given(designs, st.floats(1e-6, 0.1), st.integers(0, 6))
def test_equal_sum_and_one_ulp_designs_get_distinct_keys(d, delta, i):
    other = d.copy()
    other[i] += delta
    other[i + 1] -= delta  # same sum, to rounding: the old fold_in(sum) hash collided here
    ulp = d.copy()
    ulp[7] = np.nextafter(ulp[7], 3.0)
    k = jax.random.PRNGKey(0)
    got = {_key_data(_key(k, jnp.asarray(x))) for x in (d, other, ulp)}
    assert len(got) == 3


@FAST
@given(st.lists(designs, min_size=4, max_size=4), st.integers(0, 2**31 - 1))
def test_key_is_the_same_alone_in_a_batch_and_per_seed(ds, seed):
    """A candidate's key depends on its design and the seed only (not its batch position); seeds differ."""
    batch = jnp.asarray(np.stack(ds))
    k = jax.random.PRNGKey(seed)
    many = np.asarray(jax.random.key_data(_keys(k, batch)))
    for i, d in enumerate(ds):
        assert tuple(many[i].ravel().tolist()) == _key_data(_key(k, jnp.asarray(d)))
    assert _key_data(_key(jax.random.PRNGKey(seed ^ 1), batch[0])) != tuple(many[0].ravel().tolist())


def test_keys_in_float32_with_x64_off():
    """x64 off: the float32 bytes are hashed (one word each), distinct designs stay distinct."""
    d = np.full(8, 1.8)
    with jax.enable_x64(False):
        a = _key_data(jax.jit(candidate_key)(jax.random.PRNGKey(0), jnp.asarray(d, jnp.float32)))
        b = _key_data(jax.jit(candidate_key)(jax.random.PRNGKey(0), jnp.asarray(np.full(8, 1.7), jnp.float32)))
        again = _key_data(jax.jit(candidate_key)(jax.random.PRNGKey(0), jnp.asarray(d, jnp.float32)))
    assert a != b and a == again
    with pytest.raises(ValueError, match="one design vector"):
        candidate_key(jax.random.PRNGKey(0), jnp.ones((2, 8)))
    with pytest.raises(ValueError, match="float design"):
        candidate_key(jax.random.PRNGKey(0), jnp.ones(8, jnp.int32))


# ---- batching: vmap equals a loop, for any batch shape ----------------------------------------
@pytest.fixture(scope="module")
def small_robot():
    from codesign_jax.robots import stickbot

    return stickbot(dtype=np.float64)


@FAST
@given(st.sampled_from([(), (1,), (3,), (2, 1, 3)]), st.integers(0, 2**16))
def test_gravity_vector_vmap_equals_loop(small_robot, shape, seed):
    rng = np.random.default_rng(seed)
    q = random_configuration(small_robot, rng, shape)
    fn = lambda q: gravity_vector(small_robot, q)  # noqa: E731
    for _ in shape:
        fn = jax.vmap(fn)
    batched = np.asarray(jax.jit(fn)(q))
    one = jax.jit(lambda q: gravity_vector(small_robot, q))
    assert batched.shape == (*shape, small_robot.topology.nv)
    for idx in np.ndindex(*shape):
        np.testing.assert_allclose(batched[idx], np.asarray(one(q[idx])), rtol=1e-13, atol=1e-12)


# ---- statics: torques linear in gravity and in the load's mass -------------------------------
@pytest.fixture(scope="module")
def scene_fn():
    robot, human, box, space = paper_models()
    scene = lifting_scene(robot, human, box)

    @jax.jit
    def tau(pi, q, gravity, load_mass):
        models = {
            "robot": Model(robot.topology, space.apply(pi)),
            "human": human,
            "load": with_load_mass(box, load_mass),
        }
        return evaluate(scene, models, q, gravity=gravity).tau

    return robot, human, box, space, tau


def _draw(scene_fn, seed):
    robot, human, box, space, _ = scene_fn
    rng = np.random.default_rng(seed)
    q = {k: random_configuration(m, rng) for k, m in (("robot", robot), ("human", human), ("load", box))}
    return jnp.asarray(rng.uniform(0.7, 1.5, space.size)), q


G = jnp.array([0.0, 0.0, -9.81])


@FAST
@given(st.integers(0, 2**16))
def test_zero_gravity_gives_zero_torque(scene_fn, seed):
    pi, q = _draw(scene_fn, seed)
    tau = scene_fn[-1](pi, q, jnp.zeros(3), jnp.asarray(5.0))
    assert np.all(np.isfinite(tau)) and float(jnp.max(jnp.abs(tau))) == 0.0


@FAST
@given(st.integers(0, 2**16), st.floats(-3.0, 3.0).filter(lambda c: abs(c) > 1e-3))
def test_torque_is_linear_in_gravity(scene_fn, seed, c):
    pi, q = _draw(scene_fn, seed)
    tau = scene_fn[-1]
    a, b = tau(pi, q, G, jnp.asarray(5.0)), tau(pi, q, c * G, jnp.asarray(5.0))
    np.testing.assert_allclose(b, c * a, rtol=0, atol=1e-10 * abs(c) * float(jnp.max(jnp.abs(a))))


@FAST
@given(st.integers(0, 2**16), st.floats(0.0, 20.0))
def test_torque_is_affine_in_load_mass(scene_fn, seed, m):
    """tau(m) = tau(0) + m (tau(1) - tau(0)): the load's gravity enters linearly, its mass nowhere else."""
    pi, q = _draw(scene_fn, seed)
    tau = scene_fn[-1]
    t0, t1, tm = (tau(pi, q, G, jnp.asarray(x)) for x in (0.0, 1.0, m))
    scale = float(jnp.max(jnp.abs(t0))) + m * float(jnp.max(jnp.abs(t1 - t0)))
    np.testing.assert_allclose(tm, t0 + m * (t1 - t0), rtol=0, atol=1e-10 * scale)
