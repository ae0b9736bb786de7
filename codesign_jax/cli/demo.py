"""``codesign demo``: build the default robot and a human and print their static joint torques."""

from __future__ import annotations

import argparse


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "demo",
        help="print static joint torques of the default robot and a human at a lifting posture",
        description="Build the default robot (the iCub3-like stick robot) and print its mass and the gravity "
        "torque of each joint at the neutral posture (N m). Takes a few seconds; no options, no files written.",
    )
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    import jax.numpy as jnp

    from ..dynamics import gravity_vector
    from ..robots import stickbot

    robot = stickbot()
    g = gravity_vector(robot, robot.neutral())
    print(f"default robot: {robot.topology.num_dofs} joints, mass {float(robot.total_mass()):.2f} kg")
    for name, value in zip(robot.topology.dof_names, jnp.asarray(g[6:])):
        print(f"  {name:20s} {float(value):9.3f} N m")
    return 0
