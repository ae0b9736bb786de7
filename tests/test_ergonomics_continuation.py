"""Continuation across heights and the final polish of the ergonomics profile: never worse."""

import numpy as np
import pytest

from codesign_jax.errors import CodesignError
from codesign_jax.optim.least_squares import SolverSettings
from codesign_jax.robots.human import generate_human
from codesign_jax.tasks import ergonomics as E
from codesign_jax.tasks.ergonomics import ergonomics_profile

SMALL = SolverSettings(outer_iterations=4, inner_iterations=6)
POLISH = SolverSettings(outer_iterations=10, inner_iterations=10)


def assert_never_worse(before, after, tol):
    """A converged problem stays converged at an equal or lower cost, within ``tol``; the costs."""
    assert np.all(after.converged >= before.converged)
    ok = before.converged
    c0, c1 = before.human_torque_norm**2, after.human_torque_norm**2
    assert np.all(c1[ok] <= c0[ok] * (1 + 1e-9)), (c0, c1)
    assert np.all(after.violation[after.converged] <= tol)
    return c0, c1


def test_continuation_keeps_the_better_posture_per_height():
    human = generate_human(1.80, 75.0, dtype=np.float64)
    heights = (0.8, 1.0, 1.2)
    kw = dict(restarts=1, settings=SMALL, continuation_settings=SMALL, polish_settings=None)
    base = ergonomics_profile(human, heights, continuation_passes=0, **kw)
    cont = ergonomics_profile(human, heights, continuation_passes=1, **kw)
    assert_never_worse(base, cont, SMALL.tol)
    with pytest.raises(CodesignError, match="continuation_passes"):
        ergonomics_profile(human, heights, continuation_passes=-1, **kw)
    with pytest.raises(CodesignError, match="continuation offsets"):
        ergonomics_profile(human, heights, continuation_passes=1, continuation_offsets=(1, 0), **kw)
    # offset -1: every height re-solved from the posture kept one grid step above it
    up = ergonomics_profile(human, heights, continuation_passes=1, continuation_offsets=(-1,), **kw)
    assert_never_worse(base, up, SMALL.tol)


def test_a_continuation_pass_reads_the_postures_kept_after_each_offset(monkeypatch):
    """Offsets 1 then 2 carry the best posture 3 grid steps in one pass (1 + 2), not 2.

    The solver is replaced by one that returns its start, at a cost equal to the start's
    first coordinate; the starts put cost j at height j, so height 0 holds the best posture.
    """
    human = generate_human(1.80, 75.0, dtype=np.float64)
    heights = np.linspace(0.8, 1.3, 6)

    def starts(self, humans, keys, restarts):
        z = np.zeros((restarts, len(heights), 3))
        z[:, :, 0] = np.arange(len(heights))
        return z

    def solve(self, humans, z0, settings):
        z = np.array(z0, dtype=float)
        zeros = np.zeros(len(z))
        return E._Answers(z=z, cost=z[:, 0].copy(), violation=zeros, l5s1=zeros, human_torque_norm=z[:, 0].copy())

    monkeypatch.setattr(E._ProfileSolver, "starts", starts)
    monkeypatch.setattr(E._ProfileSolver, "solve", solve)
    kw = dict(restarts=1, polish_settings=None, continuation_offsets=(1, 2))
    cost = ergonomics_profile(human, heights, continuation_passes=1, **kw).human_torque_norm[0]
    # offset 1: heights 1..5 from 0..4 -> 0,0,1,2,3,4; offset 2 from those: 0,0,0,0,1,2
    np.testing.assert_array_equal(cost, [0, 0, 0, 0, 1, 2])
    cost = ergonomics_profile(human, heights, continuation_passes=2, **kw).human_torque_norm[0]
    np.testing.assert_array_equal(cost, 0.0)
    assert ergonomics_profile(human, heights, continuation_passes=0, **kw).human_torque_norm[0][3] == 3


@pytest.fixture(scope="module")
def polished():
    """One problem set solved without polish, with one polish pass and with up to four."""
    human = generate_human(1.80, 75.0, dtype=np.float64)
    heights = (0.8, 1.0, 1.2)
    kw = dict(restarts=1, settings=SMALL, continuation_passes=0)
    base = ergonomics_profile(human, heights, polish_settings=None, **kw)
    one = ergonomics_profile(human, heights, polish_settings=POLISH, polish_passes=1, **kw)
    more = ergonomics_profile(human, heights, polish_settings=POLISH, polish_passes=4, **kw)
    return human, heights, base, one, more


def test_polish_keeps_the_better_posture_and_lowers_an_unfinished_solve(polished):
    _, _, base, pol, _ = polished
    c0, c1 = assert_never_worse(base, pol, POLISH.tol)
    ok = base.converged
    # 4 x 6 steps stop short of a solution: the polish must make real progress, by
    # converging a problem the first solve did not or by lowering a converged cost
    progress = (pol.converged & ~base.converged) | (ok & (c1 < c0 * (1 - 1e-3)))
    assert progress.any(), (base.converged, pol.converged, c0, c1)
    assert pol.polish_passes == 1 and base.polish_passes == 0


def test_more_polish_passes_never_raise_a_cost(polished):
    human, heights, _, one, more = polished
    assert_never_worse(one, more, POLISH.tol)
    # The passes stop once none lowers a cost by POLISH_RTOL (or at the limit).
    assert 1 <= more.polish_passes <= 4
    with pytest.raises(CodesignError, match="polish_passes"):
        ergonomics_profile(human, heights, polish_passes=-1, settings=SMALL, continuation_passes=0)
