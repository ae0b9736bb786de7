"""``codesign demo``: solve one lifting posture of the default robot and a human, print their static torques."""

from __future__ import annotations

import argparse

import numpy as np

from ._common import finite_float


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "demo",
        help="print static joint torques of the default robot and a human at a solved lifting posture",
        description="Solve the coupled lifting posture of the default robot and a generated human (subject 04's "
        "height and mass) holding the 5 kg box at --height, then print both agents' static joint torques (N m) "
        "from the coupled statics. About two minutes on a 2-core CPU, most of it compilation; writes no files.",
    )
    p.add_argument("--height", type=finite_float, default=1.0, help="box height in m (default 1.0)")
    p.set_defaults(func=run)


def lifting_demo(height: float = 1.0, seed: int = 0) -> dict:
    """The paper's lifting posture problem (default robot, 182 cm / 72.7 kg human, 5 kg box) at one box
    height (m), solved with the posture solver (4 restarts), and the coupled statics at its solution.

    Returns {"converged": bool, "violation": max constraint residual, "configurations": {agent: q},
    "robot": {joint: torque N m}, "human": {joint: torque N m}} and the scalar figures of
    :meth:`StaticsResult.summary` (torque norms, L5-S1 torque, static residual).
    """
    import jax
    import jax.numpy as jnp

    from ..precision import precise_jit
    from ..robots import stickbot
    from ..robots.box import box_load
    from ..robots.human import generate_human
    from ..tasks.lifting import PostureData, lifting_task
    from ..tasks.posture_solve import solve_postures

    robot, human, box = stickbot(), generate_human(1.82, 72.7), box_load()
    task = lifting_task(robot, human, box)
    data = PostureData(robot, human, box, jnp.asarray(height, robot.params.mass.dtype))

    @precise_jit
    def solve(data, key):
        sol = solve_postures(task, data, key)
        return sol, task.statics(sol.z, data), task.configurations(sol.z, data.height)

    sol, res, qs = solve(data, jax.random.PRNGKey(seed))
    out = {
        "converged": bool(sol.converged),
        "violation": float(sol.violation),
        "configurations": {k: np.asarray(v) for k, v in qs.items()},
    }
    out.update({a: {k: float(v) for k, v in res.torque_dict(a).items()} for a in ("robot", "human")})
    out.update(res.summary())
    return out


def run(args: argparse.Namespace) -> int:
    if not 0.0 < args.height < 3.0:
        print(f"error: --height must be in (0, 3) m, got {args.height}")
        return 2
    out = lifting_demo(args.height)
    status = "converged" if out["converged"] else "NOT converged"
    print(
        f"lifting posture at box height {args.height:g} m: {status} (max constraint residual {out['violation']:.1e}, "
        f"static residual {out['residual']:.1e})"
    )
    for agent in ("robot", "human"):
        tau = out[agent]
        print(f"{agent}: {len(tau)} joints, |tau| = {out[f'{agent}_torque_norm']:.3f} N m")
        for name, value in tau.items():
            print(f"  {name:24s} {value:9.3f} N m")
    print(f"human L5-S1 flexion torque: {out['l5s1_torque']:.4f} N m")
    return 0 if out["converged"] else 1
