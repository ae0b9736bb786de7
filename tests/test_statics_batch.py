"""Batched statics grid: equals a loop of single evaluations, shares postures along axes, differentiable, checks shapes."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from statics_helpers import paper_models, random_configuration, random_designs

from codesign_jax.model import index_model
from codesign_jax.statics import SceneError, evaluate, lifting_scene
from codesign_jax.statics.batch import evaluate_grid, postures_for_heights, with_load_mass

ND, NK, NH, NM = 2, 3, 2, 2
HEIGHTS = (0.8, 1.0, 1.2)


@pytest.fixture(scope="module")
def grid():
    from codesign_jax.model import stack_models
    from codesign_jax.robots.human import generate_human

    robot, _, box, space = paper_models()
    humans = stack_models([generate_human(1.82, 72.7, dtype=np.float64), generate_human(1.65, 60.0, dtype=np.float64)])
    scene = lifting_scene(robot, humans, box)
    rng = np.random.default_rng(0)
    designs = random_designs(space, rng, ND)
    postures = {
        "robot": random_configuration(robot, rng, (ND, NK, 1, 1)),  # shared over humans and masses
        "human": random_configuration(humans, rng, (1, NK, NH, 1)),  # shared over designs and masses
        "load": random_configuration(box, rng, (ND, NK, NH, NM)),
    }
    masses = jnp.array([2.0, 5.0])
    kwargs = dict(heights=HEIGHTS, design_space=space, designs=designs, humans=humans, load=box, load_masses=masses)
    res = evaluate_grid(scene, postures=postures, **kwargs)
    return robot, humans, box, space, scene, designs, postures, masses, kwargs, res


def test_grid_equals_single_evaluations(grid):
    robot, humans, box, space, scene, designs, postures, masses, kwargs, res = grid
    assert res.tau.shape == (ND, NK, NH, NM, robot.topology.num_dofs + humans.topology.num_dofs)
    assert res.l5s1_torque.shape == (ND, NK, NH, NM)
    assert float(jnp.max(res.residual)) < 1e-9
    one = jax.jit(lambda models, q: evaluate(scene, models, q))
    for i, k, h, m in ((0, 0, 0, 0), (1, 2, 1, 1), (1, 1, 0, 1)):
        models = {
            "robot": space.apply_model(designs[i]),
            "human": index_model(humans, h),
            "load": with_load_mass(box, masses[m]),
        }
        q = {
            "robot": postures["robot"][i, k, 0, 0],
            "human": postures["human"][0, k, h, 0],
            "load": postures["load"][i, k, h, m],
        }
        ref = one(models, q)
        np.testing.assert_allclose(res.tau[i, k, h, m], ref.tau, rtol=0, atol=1e-10 * float(jnp.max(jnp.abs(ref.tau))))
        np.testing.assert_allclose(res.f[i, k, h, m], ref.f, rtol=0, atol=1e-10 * float(jnp.max(jnp.abs(ref.f))))


def test_grid_is_differentiable_wrt_designs_and_postures(grid):
    robot, humans, box, space, scene, designs, postures, masses, kwargs, res = grid

    def cost(d, qr):
        r = evaluate_grid(scene, postures=dict(postures, robot=qr), **dict(kwargs, designs=d))
        return jnp.sum(r.torque_norm("robot") ** 2) + jnp.sum(r.l5s1_torque**2)

    gd, gq = jax.grad(cost, argnums=(0, 1))(designs, postures["robot"])
    assert gd.shape == designs.shape and gq.shape == postures["robot"].shape
    h = 1e-6
    e = jnp.zeros_like(designs).at[1, 2].set(h)
    fd = (cost(designs + e, postures["robot"]) - cost(designs - e, postures["robot"])) / (2 * h)
    assert abs(float(fd - gd[1, 2])) <= 1e-6 * max(1.0, abs(float(gd[1, 2])))
    e = jnp.zeros_like(postures["robot"]).at[0, 1, 0, 0, 12].set(h)
    fd = (cost(designs, postures["robot"] + e) - cost(designs, postures["robot"] - e)) / (2 * h)
    assert abs(float(fd - gq[0, 1, 0, 0, 12])) <= 1e-6 * max(1.0, abs(float(gq[0, 1, 0, 0, 12])))


def test_grid_bad_shapes(grid):
    robot, humans, box, space, scene, designs, postures, masses, kwargs, res = grid
    with pytest.raises(SceneError, match=r"3 entries along the height axis but 4 load heights.*1\.5 m have no posture"):
        evaluate_grid(scene, postures=postures, **dict(kwargs, heights=(0.8, 1.0, 1.2, 1.5)))
    bad = dict(postures, load=postures["load"][:, :, :1, :1].repeat(3, axis=2))
    with pytest.raises(SceneError, match=r"postures\['load'\] has 3 entries along the human axis, expected 2"):
        evaluate_grid(scene, postures=bad, **kwargs)
    with pytest.raises(
        SceneError, match=r"postures\['robot'\] has shape .*expected \(designs, heights, humans, masses, 32\)"
    ):
        evaluate_grid(scene, postures=dict(postures, robot=postures["robot"][:, :, 0]), **kwargs)
    with pytest.raises(SceneError, match=r"designs have shape \(2, 7\)"):
        evaluate_grid(scene, postures=postures, **dict(kwargs, designs=designs[:, :7]))
    with pytest.raises(SceneError, match=r"missing \['load'\]"):
        evaluate_grid(scene, postures={k: v for k, v in postures.items() if k != "load"}, **kwargs)
    with pytest.raises(SceneError, match="load_masses must be a 1-D"):
        evaluate_grid(scene, postures=postures, **dict(kwargs, load_masses=jnp.ones((2, 2))))
    with pytest.raises(SceneError, match="agent 'load' but load input is missing"):
        evaluate_grid(scene, postures=postures, **dict(kwargs, load=None))


def test_postures_for_heights_names_missing_height():
    table = {0.8: {"robot": jnp.zeros((1, 1, 1, 3))}, 1.0: {"robot": jnp.ones((1, 1, 1, 3))}}
    out = postures_for_heights([1.0, 0.8], table)
    assert out["robot"].shape == (1, 2, 1, 1, 3) and float(out["robot"][0, 0, 0, 0, 0]) == 1.0
    with pytest.raises(SceneError, match=r"load height 1.5 m has no posture"):
        postures_for_heights([0.8, 1.5], table)
