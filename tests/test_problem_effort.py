"""The human effort model through the problem layer (``[task] effort``), the CoM row's normalization
under each effort model, and scoring a fixed robot model (``score_model``)."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from conftest import reference_path

from codesign_jax.config import parse_config
from codesign_jax.errors import ConfigError
from codesign_jax.model import Model
from codesign_jax.problem import as_space_model, build_problem, score_designs, score_model, warm_starts
from codesign_jax.tasks.hardware import com_height_zero


def _config(effort=None, **task):
    t = {"kind": "lifting", "heights": [1.0], "load_masses": [5.0], **task}
    if effort is not None:
        t["effort"] = effort
    return parse_config(
        {
            "run": {"name": "effort", "output": "unused", "precision": "float64", "seed": 1},
            "design": {
                "parameters": ["upper_arm", "forearm", "thigh", "shin", "root_link", "torso_1", "torso_2", "chest"]
            },
            "sampler": {"kind": "uniform", "n": 1},
            "humans": {"generated": [4]},
            "task": t,
            "solver": {"outer_iterations": 6, "inner_iterations": 8, "restarts": 1, "tol": 1e-4},
        }
    )


@pytest.fixture(scope="module")
def problem():
    return build_problem(_config())


def test_effort_key_parsed_validated_and_hashed_only_when_not_default():
    default, torque, strength = _config(), _config("torque"), _config("strength")
    assert default.task.effort == "torque" and strength.task.effort == "strength"
    assert "effort" not in default.to_dict()["task"]  # older configurations keep their hash
    assert torque.hash() == default.hash() and strength.hash() != default.hash()
    assert parse_config(strength.to_dict()) == strength
    with pytest.raises(ConfigError, match="task.effort.*torque, strength, discomfort"):
        _config("comfort")
    with pytest.raises(
        ConfigError,
        match="task.effort is the human's effort model of task kinds 'lifting' and 'ergonomics', got kind 'screen'",
    ):
        _config("strength", kind="screen")


def test_build_problem_gives_the_posture_task_its_effort_model():
    torque = build_problem(_config()).task.posture.effort
    assert torque is None or torque.kind == "torque"
    for e in ("strength", "discomfort"):
        assert build_problem(_config(e)).task.posture.effort.kind == e


def _com_row(problem):
    """The CoM row of the joint residual at the original design and its nominal postures."""
    task = problem.task
    pi = jnp.asarray(problem.original)
    human = jax.tree_util.tree_map(lambda x: x[0], problem.humans)
    load = jax.tree_util.tree_map(lambda x: x[0], problem.loads)
    x = jnp.concatenate([pi, task.nominal_postures(pi, human, load).reshape(-1)])
    r, _ = jax.jit(task.residual_and_constraint)(x, (human, load))
    return float(r[-1]), float(com_height_zero(task.robot(pi)))


def test_com_row_weighs_w3_under_every_effort_model(problem):
    # Torque: the posture task's scale is LiftingWeights.scale, so the row (and every number
    # of the torque model) is the one the W3 term always had.
    w = problem.weights
    assert problem.task.posture.scale == w.scale
    row, z = _com_row(problem)
    np.testing.assert_allclose(row, np.sqrt(w.com / w.scale) / z, rtol=1e-14)
    # Strength: the solver's cost is scale * sum r^2, so the row must carry W3 / z^2 in the
    # posture task's scale, which differs from LiftingWeights.scale.
    strong = build_problem(_config("strength"))
    assert strong.task.posture.scale != w.scale
    row, z = _com_row(strong)
    np.testing.assert_allclose(strong.task.posture.scale * row**2, w.com / z**2, rtol=1e-12)


def test_score_model_matches_the_design_path(problem):
    """A robot given as a model scores like the same robot given as a design vector (one restart:
    both solve from the same warm start, so the restart keys play no part)."""
    pi = np.array([1.1, 0.95, 1.05, 1.0, 1.0, 1.05, 1.0, 0.95])
    warm = warm_starts(problem)
    model = Model(problem.space.model.topology, problem.space.apply(jnp.asarray(pi)))
    got = score_model(problem, model, warm)
    want = score_designs(problem, {"d": (pi, [warm])})["d"]
    np.testing.assert_allclose(got.design[0], pi, rtol=1e-9)  # multipliers_between recovers the design
    for k in ("cost", "l5s1", "robot_torque_norm", "human_torque_norm", "z_com0", "robot_mass"):
        np.testing.assert_allclose(getattr(got, k), getattr(want, k), rtol=1e-8, atol=1e-8, err_msg=k)
    assert bool(got.converged.all()) == bool(want.converged.all())


def test_score_model_refuses_another_structure(problem):
    human = jax.tree_util.tree_map(lambda x: x[0], problem.humans)
    with pytest.raises(ConfigError, match="differ from the design space's robot"):
        as_space_model(problem, human)


def test_published_designs_load_on_the_space_topology(problem):
    from codesign_jax.paper import paper_design_model

    for label in "BC":
        reference_path("robot", f"model_{label}.urdf")
        built = as_space_model(problem, paper_design_model(reference_path(), label))
        # The files keep the original robot's masses, dummies included: 62.6 kg.
        np.testing.assert_allclose(float(jnp.sum(built.params.mass)), 62.573865, atol=1e-6)
