"""Pareto analysis: sorting vs brute force, crowding distance, hypervolume vs closed form and Monte Carlo."""

from __future__ import annotations

import numpy as np
import pytest

from codesign_jax.pareto import (
    crowding_distance,
    hypervolume,
    hypervolume_mc,
    non_dominated_sort,
    pareto_front,
    pareto_mask,
)


def _dominates(a, b) -> bool:
    return bool(np.all(a <= b) and np.any(a < b))


def _brute_mask(F):
    return np.array([not any(_dominates(F[j], F[i]) for j in range(len(F)) if j != i) for i in range(len(F))])


@pytest.mark.parametrize(
    "seed, shape, integer", [(0, (200, 2), False), (1, (150, 3), False), (2, (120, 4), True), (3, (80, 2), True)]
)
def test_pareto_mask_matches_brute_force(seed, shape, integer):
    rng = np.random.default_rng(seed)
    F = rng.integers(0, 6, shape).astype(float) if integer else rng.random(shape)  # integer: many ties and duplicates
    np.testing.assert_array_equal(pareto_mask(F), _brute_mask(F))
    flags = [True] + [False] * (shape[1] - 1)
    G = F.copy()
    G[:, 0] *= -1
    np.testing.assert_array_equal(pareto_mask(F, flags), _brute_mask(G))


def test_non_finite_rows_are_left_out():
    F = np.array([[0.0, np.nan], [1.0, 1.0], [2.0, 0.5], [np.inf, 0.0]])
    np.testing.assert_array_equal(pareto_mask(F), [False, True, True, False])
    np.testing.assert_array_equal(non_dominated_sort(F), [-1, 0, 0, -1])


def test_non_dominated_sort_fronts():
    rng = np.random.default_rng(4)
    F = rng.random((120, 3))
    ranks = non_dominated_sort(F)
    for i in range(len(F)):
        same = np.flatnonzero(ranks == ranks[i])
        assert not any(_dominates(F[j], F[i]) for j in same)
        if ranks[i] > 0:
            prev = np.flatnonzero(ranks == ranks[i] - 1)
            assert any(_dominates(F[j], F[i]) for j in prev)
    capped = non_dominated_sort(F, max_rank=1)
    np.testing.assert_array_equal(capped, np.minimum(ranks, 2))


def test_crowding_distance_by_hand():
    F = np.array([[0.0, 4.0], [1.0, 2.0], [3.0, 1.0], [4.0, 0.0]])
    d = crowding_distance(F)
    assert np.isinf(d[0]) and np.isinf(d[3])
    np.testing.assert_allclose(d[1:3], [(3 - 0) / 4 + (4 - 1) / 4, (4 - 1) / 4 + (2 - 0) / 4])


def test_hypervolume_2d_closed_form():
    F = np.array([[1.0, 3.0], [2.0, 2.0], [3.0, 1.0], [3.5, 3.5]])  # the last one is dominated
    assert hypervolume(F, [4.0, 4.0]) == pytest.approx(1 * 1 + 1 * 2 + 1 * 3)
    assert hypervolume(F[:1], [4.0, 5.0]) == pytest.approx(3.0 * 2.0)
    # Maximizing the second objective: negate it and the reference.
    G = F * [1, -1]
    assert hypervolume(G, [4.0, -4.0], [False, True]) == pytest.approx(6.0)
    # A dense front on the quarter circle x^2 + y^2 = 1, ref (1, 1): HV -> 1 - pi / 4.
    t = np.linspace(0, np.pi / 2, 4001)
    circle = np.stack([1 - np.cos(t), 1 - np.sin(t)], axis=1)
    assert hypervolume(circle, [1.0, 1.0]) == pytest.approx(np.pi / 4, abs=1e-3)
    assert hypervolume(F, [0.5, 0.5]) == 0.0  # no point dominates the reference


def test_hypervolume_3d_exact_vs_inclusion_exclusion_and_monte_carlo():
    a, b, ref = np.array([0.0, 1.0, 1.0]), np.array([1.0, 0.0, 0.5]), np.array([2.0, 2.0, 2.0])
    box = lambda p: float(np.prod(ref - p))  # noqa: E731
    both = float(np.prod(ref - np.maximum(a, b)))
    assert hypervolume(np.stack([a, b]), ref) == pytest.approx(box(a) + box(b) - both)
    rng = np.random.default_rng(5)
    F = rng.random((60, 3))
    F = F[pareto_mask(F)]
    exact = hypervolume(F, [1.1, 1.1, 1.1])
    est, se = hypervolume_mc(F, [1.1, 1.1, 1.1], samples=400_000, seed=1)
    assert abs(est - exact) < 4 * se + 1e-12
    assert hypervolume(F, [1.1] * 3, method="mc", samples=400_000, seed=1) == pytest.approx(est)


def test_pareto_front_table():
    import pandas as pd

    rng = np.random.default_rng(6)
    df = pd.DataFrame({"candidate": np.arange(50), "a": rng.random(50), "b": rng.random(50)})
    front = pareto_front(df, ["a", "b"], maximize=["b"])
    expected = df.loc[pareto_mask(df[["a", "b"]].to_numpy(), [False, True]), "candidate"]
    assert sorted(front["candidate"]) == sorted(expected)
    assert (front["rank"] == 0).all() and "crowding" in front
    with pytest.raises(ValueError, match="no objective column"):
        pareto_front(df, ["a", "zz"])
