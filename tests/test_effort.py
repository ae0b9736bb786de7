"""Human effort models (codesign_jax.tasks.effort): closed forms, finite differences, the default unchanged."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from statics_helpers import check_structured_jacobian

from codesign_jax.errors import CodesignError
from codesign_jax.optim import SolverSettings
from codesign_jax.optim.least_squares import solve
from codesign_jax.robots.box import box_load
from codesign_jax.robots.human import generate_human
from codesign_jax.statics import evaluate
from codesign_jax.tasks.effort import (
    H_REF,
    M_REF,
    EffortModel,
    effort_value,
    human_effort,
    strengths,
    subject_scale,
    torque_rows,
)
from codesign_jax.tasks.lifting import LiftingWeights, PostureData, lifting_task

HUMAN_ONLY = LiftingWeights(robot=0.0, human=1.0, com=0.0)


@pytest.fixture(scope="module")
def human():
    return generate_human(1.82, 72.7)


@pytest.fixture(scope="module")
def bar():
    return box_load(size=(0.05, 0.45, 0.02), mass=2.0, handle_x=0.0, handle_y=0.2, handle_z=0.0)


def _ones(D: int, kind: str = "strength") -> EffortModel:
    return EffortModel(kind, "scaled", (1.0,) * D, (1.0,) * D, scale_to_subject=False)


def test_subject_scale_is_mass_times_stature_ratio(human):
    """A generated human has exactly the requested mass and stature: the scale is their closed form."""
    expected = (72.7 / M_REF) * (1.82 / H_REF)
    np.testing.assert_allclose(float(subject_scale(human)), expected, rtol=1e-9)
    effort = human_effort("strength", human)
    tau = jnp.asarray(np.linspace(-1, 1, human.topology.num_dofs))
    s = strengths(effort, human, tau)
    i = human.topology.dof_index("jL5S1_roty")
    # tau < 0 at L5-S1 is a trunk extension torque: the extensors' figure, scaled
    assert float(tau[i]) < 0
    np.testing.assert_allclose(float(s[i]), effort.tau_neg[i] * expected, rtol=1e-9)


def test_strength_with_unit_strengths_equals_torque(human, bar):
    """``strength`` with every tau_max = 1 N m is ``torque``: same cost, same torques read back."""
    D = human.topology.num_dofs
    t_torque = lifting_task(None, human, bar, weights=HUMAN_ONLY)
    t_ones = lifting_task(None, human, bar, weights=HUMAN_ONLY, effort=_ones(D))
    assert t_torque.effort is None and t_ones.effort is not None
    data = PostureData(None, human, bar, jnp.asarray(0.9))
    zs = jnp.asarray(np.random.default_rng(3).normal(scale=0.15, size=(3, t_torque.size)))
    for z in zs:
        c1, _ = jax.jit(t_torque.cost_and_constraint)(z, data)
        c2, _ = jax.jit(t_ones.cost_and_constraint)(z, data)
        np.testing.assert_allclose(float(c2), float(c1), rtol=1e-12)
        r1 = t_torque.residual_and_constraint(z, data)[0]
        r2 = t_ones.residual_and_constraint(z, data)[0]
        np.testing.assert_allclose(t_ones.residual_torques(r2, data)["human"], t_torque.residual_torques(r1)["human"])


def test_default_task_cost_is_the_papers_sum_of_squared_torques(human, bar):
    """The default task (and ``effort='torque'``) keeps today's residual: its cost is W2 sum tau^2
    of an independent statics evaluation (refined), and it has no extra rows."""
    t_default = lifting_task(None, human, bar, weights=HUMAN_ONLY)
    t_named = lifting_task(None, human, bar, weights=HUMAN_ONLY, effort="torque")
    assert t_default.effort is None and t_named.effort is None and t_default.scale == HUMAN_ONLY.scale
    data = PostureData(None, human, bar, jnp.asarray(1.1))
    z = jnp.asarray(np.random.default_rng(5).normal(scale=0.1, size=t_default.size))
    cost, _ = jax.jit(t_default.cost_and_constraint)(z, data)
    qs = t_default.configurations(z, data.height)
    tau = evaluate(t_default.scene, t_default.models(data), qs).torques("human")
    np.testing.assert_allclose(float(cost), float(jnp.sum(tau**2)), rtol=1e-7)
    assert t_default.residual_and_constraint(z, data)[0].shape == (human.topology.num_dofs,)


@pytest.mark.parametrize("kind", ["strength", "discomfort"])
@pytest.mark.parametrize("hand_mode", ["grasp", "height"])
def test_effort_jacobian_equals_forward_mode_and_finite_differences(human, bar, kind, hand_mode):
    """The solver's structured Jacobian under each effort model is jax.jacfwd's and central differences'."""
    task = lifting_task(None, human, bar, weights=HUMAN_ONLY, effort=kind, hand_mode=hand_mode)
    data = PostureData(None, human, bar if hand_mode == "grasp" else None, jnp.asarray(0.8))
    zs = jnp.asarray(np.random.default_rng(7).normal(scale=0.15, size=(2, task.size)))
    r, c, Jr, Jc = check_structured_jacobian(task, data, zs)
    extra = 0 if kind == "strength" else int(task.effort.rows_of_posture.size)
    assert r.shape[1] == human.topology.num_dofs + extra
    eps = 1e-6
    fn = jax.jit(lambda z: task.residual_and_constraint(z, data)[0])
    for k in (8, 6 + human.topology.dof_index("jLeftKnee_roty")):
        e = jnp.zeros(task.size).at[k].set(eps)
        fd = (fn(zs[0] + e) - fn(zs[0] - e)) / (2 * eps)
        np.testing.assert_allclose(Jr[0, :, k], fd, rtol=1e-4, atol=1e-6 * float(jnp.max(jnp.abs(Jr[0]))))


def test_effort_gradient_matches_finite_differences(human):
    """d effort / d (tau, q) by jax.grad against central differences (away from tau = 0)."""
    effort = human_effort("discomfort", human)
    D = human.topology.num_dofs
    rng = np.random.default_rng(1)
    tau = jnp.asarray(rng.choice([-1, 1], D) * rng.uniform(5, 40, D))
    q = jnp.asarray(rng.uniform(-0.3, 0.3, D))
    f = jax.jit(lambda t, q: effort_value(effort, human, t, q))
    gt, gq = jax.grad(f, argnums=(0, 1))(tau, q)
    eps = 1e-3  # the effort is quadratic on each side of tau = 0: central differences are exact
    for i in (0, 5, D - 1):
        e = jnp.zeros(D).at[i].set(eps)
        np.testing.assert_allclose(float(gt[i]), float((f(tau + e, q) - f(tau - e, q)) / (2 * eps)), rtol=1e-8)
        np.testing.assert_allclose(
            float(gq[i]), float((f(tau, q + e) - f(tau, q - e)) / (2 * eps)), rtol=1e-6, atol=1e-12
        )


def test_planar_load_sharing_has_the_closed_form_answer():
    """Two joints share a torque T (tau = T [x, 1 - x]): least sum (tau_i / s_i)^2 puts
    x* = s1^2 / (s1^2 + s2^2) on the first (the stronger joint carries more); least sum tau^2
    splits evenly. A one-joint posture with tau(q) = a - b q and discomfort w (q / r)^2 has
    q* = (a b / s^2) / (b^2 / s^2 + w / r^2). Solved by the posture solver's least squares."""
    T, s1, s2 = 60.0, 200.0, 70.0
    strong = EffortModel("strength", "scaled", (s1, s2), (s1, s2), scale_to_subject=False)

    def sharing(effort):
        def rc(x, _):
            tau = T * jnp.stack([x[0], 1 - x[0]])
            return torque_rows(effort, None, tau)[0], jnp.zeros((0,), x.dtype)

        lo, hi = jnp.asarray([-5.0]), jnp.asarray([5.0])
        return float(solve(rc, None, jnp.asarray([0.1]), lo, hi, None, SolverSettings(10, 30)).x[0])

    np.testing.assert_allclose(sharing(strong), s1**2 / (s1**2 + s2**2), rtol=1e-6)
    np.testing.assert_allclose(sharing(_ones(2)), 0.5, rtol=1e-6)

    a, b, s, w, rng_ = 80.0, 120.0, 150.0, 4.0, 1.5
    posture = EffortModel("discomfort", "scaled", (s,), (s,), False, (w,), (0.0,), (rng_,))

    def rc(x, _):
        tau = a - b * x[0]
        return jnp.concatenate([torque_rows(posture, None, tau[None])[0], jnp.sqrt(w) * x / rng_]), jnp.zeros(
            (0,), x.dtype
        )

    x = solve(rc, None, jnp.asarray([0.0]), jnp.asarray([-3.0]), jnp.asarray([3.0]), None, SolverSettings(10, 30)).x
    expected = (a * b / s**2) / (b**2 / s**2 + w / rng_**2)
    np.testing.assert_allclose(float(x[0]), expected, rtol=1e-6)
    np.testing.assert_allclose(
        float(effort_value(posture, None, jnp.asarray([a - b * expected]), x)),
        (a - b * expected) ** 2 / s**2 + w * (expected / rng_) ** 2,
        rtol=1e-12,
    )


def test_bad_effort_input_is_named():
    with pytest.raises(CodesignError, match="unknown effort model 'sqrt'"):
        EffortModel("sqrt", "none", (1.0,), (1.0,))
    with pytest.raises(CodesignError, match="positive"):
        EffortModel("strength", "scaled", (0.0,), (1.0,))
    from codesign_jax.robots import stickbot

    with pytest.raises(CodesignError, match="effort model 'strength' needs a human"):
        lifting_task(stickbot(), None, box_load(), effort="strength")
