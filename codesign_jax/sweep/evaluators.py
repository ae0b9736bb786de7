"""Evaluators: jittable batched functions designs (B, n) -> {metric: (B, ...)}, and their registry.

A task kind (``[task] kind`` of a configuration) names an evaluator factory
``factory(config) -> Evaluator``. The sweep engine asks :func:`make_evaluator`
for the configured kind, so new tasks plug in with :func:`register_evaluator`
and no change to the engine. The built-in ``screen`` evaluator needs no inner
optimization; the posture-optimizing ``lifting`` evaluator
(:mod:`codesign_jax.sweep.lifting`) scores candidates through :mod:`codesign_jax.problem`.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp

from ..config import SweepConfig
from ..errors import ConfigError
from ..problem.builders import design_space
from ..robot_metrics import com_height_zero, robot_mass, standing_height, standing_torques, zero_kinematics

# Registers the 'lifting' evaluator.
from . import lifting as lifting
from .registry import Evaluator as Evaluator
from .registry import EvaluatorFactory as EvaluatorFactory
from .registry import evaluator_factories
from .registry import register_evaluator as register_evaluator


def registered_kinds() -> tuple[str, ...]:
    """Task kinds with an evaluator (the built-in ones and those registered since)."""
    return tuple(sorted(evaluator_factories()))


def make_evaluator(config: SweepConfig) -> Evaluator:
    """The evaluator of ``config.task.kind``.

    Raises:
        ConfigError: no evaluator is registered for the kind.
    """
    kind = config.task.kind
    factories = evaluator_factories()
    if kind not in factories:
        raise ConfigError(
            f"task.kind: no evaluator is registered for task kind '{kind}' (registered: {', '.join(sorted(factories))}); "
            f"register one with "
            f"codesign_jax.sweep.register_evaluator('{kind}', factory)"
        )
    ev = factories[kind](config)
    if tuple(ev.design_names) != tuple(config.design.names):
        raise ConfigError(
            f"evaluator of task kind '{kind}' expects design parameters {ev.design_names}, the configuration has {config.design.names}"
        )
    return ev


# ---- the built-in screen evaluator ---------------------------------------------------
SCREEN_METRICS = ("robot_mass", "robot_height", "z_com0", "arm_reach", "gravity_torque_norm", "gravity_torque_max")


def screen_factory(config: SweepConfig) -> Evaluator:
    """The ``screen`` evaluator: robot properties at the zero posture, no inner optimization.

    Metrics per candidate: ``robot_mass`` (kg), ``robot_height`` (m, highest point of
    the shapes above the sole plane), ``z_com0`` (m, CoM above the sole plane at zero
    joints), ``arm_reach`` (m, left shoulder-pitch joint to hand frame at zero joints),
    ``gravity_torque_norm`` / ``gravity_torque_max`` (N m, 2-norm / largest magnitude of
    the minimum-norm joint torques standing on both feet at the zero posture).
    """
    space = design_space(config.design, config.run.precision)
    topo = space.model.topology
    shoulder, hand = topo.link_index("l_shoulder_1"), topo.link_index("l_hand_frame")

    def one(pi: jax.Array) -> dict[str, jax.Array]:
        model = space.apply_model(pi)
        kin = zero_kinematics(model)
        tau = standing_torques(model, kin)
        return {
            "robot_mass": robot_mass(model),
            "robot_height": standing_height(model, kin=kin),
            "z_com0": com_height_zero(model, kin=kin),
            "arm_reach": jnp.linalg.norm(kin.p[hand] - kin.p[shoulder]),
            "gravity_torque_norm": jnp.linalg.norm(tau),
            "gravity_torque_max": jnp.max(jnp.abs(tau)),
        }

    return Evaluator(
        design_names=space.names,
        metric_names=SCREEN_METRICS,
        fn=jax.vmap(one),
        dtype=config.run.precision,
        description="robot mass, height, z_com0, arm reach and standing gravity torques at the zero posture",
    )


register_evaluator("screen", screen_factory)
