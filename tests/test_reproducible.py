"""One question, one answer: a problem's scores do not depend on what shares its batch, its
position, the chunking or the number of humans and heights beside it (float64, bit for bit on
one backend); restart keys come from the problem's identity; every scoring program computes its
matrix products at full precision."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from codesign_jax.batching import blocked_vmap
from codesign_jax.config import loads_config
from codesign_jax.problem import build_problem, score, warm_starts
from codesign_jax.tasks.keys import fold_words, model_words, value_words

CONFIG = """
[run]
name = "reproducible"
output = "{out}"
precision = "float64"
seed = 5
[design]
parameters = ["upper_arm", "thigh", "torso_1"]
default_bounds = [0.85, 1.15]
[sampler]
kind = "uniform"
n = 4
[humans]
generated = {humans}
[task]
kind = "lifting"
heights = {heights}
load_masses = [5.0]
[solver]
outer_iterations = 3
inner_iterations = 4
restarts = 2
tol = 1e-4
broyden = true
"""
DESIGNS = 1.0 + 0.1 * np.random.default_rng(0).uniform(-1, 1, (5, 3))
FIELDS = ("cost", "converged", "violation", "l5s1", "robot_torque_norm", "human_torque_norm", "z")


def _problem(tmp, humans, heights):
    cfg = loads_config(CONFIG.format(out=tmp, humans=list(humans), heights=list(heights)))
    return build_problem(cfg)


@pytest.fixture(scope="module")
def pair(tmp_path_factory):
    """Two generated humans x two heights (the batch under test); 1.6 m is out of the designs' reach."""
    return _problem(tmp_path_factory.mktemp("rep"), [4, 1], [0.9, 1.6])


@pytest.fixture(scope="module")
def full(pair):
    """Every design of DESIGNS scored in one call of a compiled batch of 4 (the last call padded)."""
    return score(pair, pair.full(DESIGNS), batch=4)


def _rows_equal(a, b, rows_a, rows_b, index_a=(...,)):
    """Fields of scores ``a`` at ``rows_a`` (then ``index_a``) equal those of ``b`` at ``rows_b``, bit for bit."""
    for f in FIELDS:
        x, y = np.asarray(getattr(a, f))[rows_a], np.asarray(getattr(b, f))[rows_b]
        np.testing.assert_array_equal(x[index_a], y, err_msg=f)


@settings(max_examples=6, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(st.permutations(range(5)), st.integers(1, 5))
def test_rows_do_not_depend_on_order_subset_or_padding(pair, full, perm, k):
    """Any subset of the designs, in any order, scored through the same compiled batch (its last
    call padded differently): every row bit for bit the row of the full run."""
    rows = np.asarray(perm[:k])
    part = score(pair, pair.full(DESIGNS[rows]), batch=4)
    _rows_equal(full, part, rows, np.arange(k))


def test_rows_do_not_depend_on_the_compiled_batch(pair, full):
    """Chunks of 2 instead of 4 (another compiled program): the same bits."""
    _rows_equal(full, score(pair, pair.full(DESIGNS), batch=2), slice(None), slice(None))


def test_a_human_alone_equals_its_row_beside_another(tmp_path, pair, full):
    """Human 1 at height 0.9 m alone (one human, one height): the same restarts and answers as in
    the two-human, two-height batch (restart keys from the problem's identity, not its index)."""
    alone = _problem(tmp_path, [1], [0.9])
    got = score(alone, alone.full(DESIGNS[:2]), batch=4)
    _rows_equal(full, got, slice(0, 2), slice(None), (slice(None), slice(0, 1), slice(1, 2)))


def test_out_of_reach_is_told_from_a_solver_failure(pair):
    """The original design's reference solve (8 restarts, >= 30 x 20 iterations, polish passes):
    at 0.9 m every posture converges with the hands on the handles; at 1.6 m (above the reach of
    the original, whose hands top out near 1.41 m) none does and the hands stop short by far more
    than REACH_GAP: infeasible as out of reach, not as a solver failure."""
    from codesign_jax.problem import aggregate, reference_scores
    from codesign_jax.problem.aggregate import REACH_GAP

    ref = reference_scores(pair)
    conv, gap = np.asarray(ref.converged)[0], np.asarray(ref.hand_gap)[0]
    assert conv[0].all() and (gap[0] <= 1e-4).all()
    assert not conv[1].any() and (gap[1] > 5 * REACH_GAP).all()
    a = {k: np.asarray(v) for k, v in aggregate(ref).items()}
    assert a["unreachable"].all() and not a["solver_failed"].any() and not a["feasible"].any()
    assert not a["unreachable_hn"][0, 0].any() and a["unreachable_hn"][0, 1].all()


def test_a_short_cold_solve_reads_as_out_of_reach(pair, full):
    """The limit of the reading (REACH_GAP's note): 3 x 4 iterations from the nominal postures
    converge nowhere, and at 0.9 m, which the reference reaches, the hands end centimetres to
    decimetres off: counted out of reach. Answers are read with the solver settings that made them."""
    from codesign_jax.problem import aggregate
    from codesign_jax.problem.aggregate import REACH_GAP

    assert not np.asarray(full.converged).any()
    assert (np.asarray(full.hand_gap)[:, 0] > REACH_GAP).any()
    assert np.asarray(aggregate(full)["unreachable"]).all()


def test_blocked_vmap_is_vmap():
    f = lambda x, a, c: jnp.sin(x) * a + c  # noqa: E731
    x = jnp.linspace(0.0, 1.0, 7)
    a = jnp.arange(7.0)
    want = jax.vmap(f, in_axes=(0, 0, None))(x, a, 2.0)
    for block in (1, 3, 7, 16):
        got = blocked_vmap(f, block, (0, 0, None))(x, a, 2.0)
        np.testing.assert_array_equal(got, want)
    with pytest.raises(ValueError, match="one batch size"):
        blocked_vmap(f, 2, (0, 0, None))(x, a[:3], 2.0)
    with pytest.raises(ValueError, match="block size"):
        blocked_vmap(f, 0)


def test_identity_words_follow_the_values():
    """Equal humans give equal words, any change gives others; heights by their exact bytes."""
    from codesign_jax.model import stack_models
    from codesign_jax.robots import generate_human

    a, b = generate_human(1.80, 75.0), generate_human(1.80, 75.0 + 1e-9)
    w = model_words(stack_models([a, b, a]))
    assert (w[0] == w[2]).all() and (w[0] != w[1]).any()
    assert (value_words([1.0, 1.0])[0] == value_words([1.0])[0]).all()
    assert (value_words([1.0])[0] != value_words([np.nextafter(1.0, 2.0)])[0]).any()
    k = jax.random.PRNGKey(0)
    assert not np.array_equal(fold_words(k, w[0]), fold_words(k, w[1]))


def test_warm_starts_are_the_reference_postures(pair):
    from codesign_jax.problem import reference_scores

    ref = reference_scores(pair)
    assert ref.cost.shape == (1, *pair.shape)
    conv = np.asarray(ref.converged)[0]
    assert conv[0].all() and not conv[1].any()  # 0.9 m reached, 1.6 m out of the original's reach
    warm = warm_starts(pair)
    np.testing.assert_array_equal(warm[0], ref.z[0][0])  # its own posture where it converged
    np.testing.assert_array_equal(warm[1], ref.z[0][0])  # out of reach: the nearest reached height's


def test_a_second_build_of_one_configuration_reuses_its_reference_solve(tmp_path, pair, monkeypatch):
    """The reference solve is a function of the question: another build of the same configuration
    (another object, another output folder) gets the same answer without solving again; another
    human or seed is another question."""
    from codesign_jax.problem import core, reference_scores

    ref = reference_scores(pair)
    again = _problem(tmp_path, [4, 1], [0.9, 1.6])
    assert again is not pair and core._reference_key(again) == core._reference_key(pair)

    def solved_again(*args, **kwargs):
        raise AssertionError("the reference was solved again")

    monkeypatch.setattr(core, "score_traced", solved_again)
    assert reference_scores(again) is ref
    assert core._reference_key(_problem(tmp_path, [4, 2], [0.9, 1.6])) != core._reference_key(pair)
    other_seed = build_problem(
        loads_config(CONFIG.format(out=tmp_path, humans=[4, 1], heights=[0.9, 1.6]).replace("seed = 5", "seed = 6"))
    )
    assert core._reference_key(other_seed) != core._reference_key(pair)
