"""The CasADi + IPOPT reference of ``codesign bench optim`` solves the JAX posture problem, not a look-alike."""

from __future__ import annotations

import casadi  # noqa: F401
import jax
import jax.numpy as jnp
import numpy as np
import pytest

from codesign_jax.bench import _optim_casadi as oc
from codesign_jax.robots.human import generate_human
from codesign_jax.tasks.ergonomics import human_only_task
from codesign_jax.tasks.lifting import PostureData
from codesign_jax.tasks.posture import posture_to_q


@pytest.fixture(scope="module")
def setup():
    human = generate_human(1.82, 72.7, dtype=np.float64)
    task, bar = human_only_task(human)
    jax_eval = jax.jit(lambda z, h: task.cost_and_constraint(z, PostureData(None, human, bar, h)))

    return human, bar, task, jax_eval


@pytest.fixture(scope="module")
def problems(setup):
    human, bar, _, _ = setup
    return {base: oc.build_problem(human, bar, base=base) for base in ("quaternion", "rotvec")}


def _random_posture(task, rng):
    lo, hi = task.lower, task.upper
    z = lo + rng.uniform(size=lo.shape) * (hi - lo)
    z[:3] = rng.normal(size=3) * 0.3
    z[3:6] = rng.uniform(-0.6, 0.6, 3)
    return z


@pytest.mark.parametrize("base", ["quaternion", "rotvec"])
def test_casadi_problem_matches_jax_task(setup, problems, base):
    _, _, task, jax_eval = setup
    problem = problems[base]
    F = problem.functions()
    rng = np.random.default_rng(3 if base == "rotvec" else 4)
    for _ in range(3):
        z = _random_posture(task, rng)
        h = float(rng.uniform(0.4, 1.8))
        cost_jax, c_jax = jax_eval(jnp.asarray(z), jnp.asarray(h))
        cost_jax = float(cost_jax)
        x = z if base == "rotvec" else np.asarray(posture_to_q(jnp.asarray(z), jnp.asarray(problem.quat0)))
        cost, g = (np.asarray(v, float).ravel() for v in F(x, h))
        assert cost_jax > 1.0  # a random posture needs real torques: the comparison is not 0 == 0
        assert abs(cost[0] - cost_jax) <= 1e-8 * cost_jax
        np.testing.assert_allclose(g[:12], np.asarray(c_jax), rtol=0, atol=1e-8)
        if base == "quaternion":
            assert g.shape == (13,) and abs(g[12]) < 1e-12
        # the bounds are the task's (quaternion entries within the unit ball instead of phi)
        np.testing.assert_array_equal(problem.lbx[-task.size + 6 :], task.lower[6:])
        np.testing.assert_allclose(problem.to_posture(x), z, atol=1e-10)


def test_start_is_feasible_for_bounds(problems):
    problem = problems["quaternion"]
    assert np.all(problem.x0 >= problem.lbx) and np.all(problem.x0 <= problem.ubx)


def test_readme_block_rewrites_only_its_own(tmp_path):
    from codesign_jax.bench import optim

    readme = tmp_path / "README.md"
    readme.write_text("# B\n\n<!-- other:start -->\nkeep\n<!-- other:end -->\n")
    optim.write_readme_section(readme, f"{optim.MARK_START}\nfirst\n{optim.MARK_END}")
    optim.write_readme_section(readme, f"{optim.MARK_START}\nsecond\n{optim.MARK_END}")
    text = readme.read_text()
    assert "keep" in text and "second" in text and "first" not in text
    assert text.count(optim.MARK_START) == 1
