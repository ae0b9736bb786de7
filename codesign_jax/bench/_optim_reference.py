"""Part (d) of ``codesign bench optim``: IPOPT solves of the human-only posture problem,
the JAX profile's answers to the same problems, and the side-by-side comparison."""

from __future__ import annotations

import time

import jax
import jax.numpy as jnp
import numpy as np


def bench_reference(human, heights, max_cpu_time: float, variants) -> dict:
    """IPOPT solves of subject 04's posture problem at ``heights``; costs re-evaluated with the JAX task."""
    from ..tasks.ergonomics import human_only_task  # the profile's own problem, so the scene is the same
    from ..tasks.lifting import PostureData
    from . import _optim_casadi as oc

    task, bar = human_only_task(human)
    check = jax.jit(lambda z, h: task.cost_and_constraint(z, PostureData(None, human, bar, h)))

    lower, upper = np.asarray(task.lower), np.asarray(task.upper)
    out = {}
    for name, (base, hessian) in variants.items():
        t0 = time.perf_counter()
        problem = oc.build_problem(human, bar, base=base)
        solver = oc.ipopt_solver(problem, hessian, max_cpu_time)
        build_s = time.perf_counter() - t0
        solves = []
        for h in heights:
            r = oc.solve_ipopt(solver, problem, h)
            z = problem.to_posture(r.pop("x"))
            cost, c = check(jnp.asarray(z), jnp.asarray(h))
            # IPOPT's quaternion base is unbounded; the JAX solver bounds the base rotation vector
            # (the human faces the load). An answer outside those bounds is not one JAX could reach.
            inside = bool(np.all((z >= lower - 1e-6) & (z <= upper + 1e-6)))
            r.update(
                height=float(h),
                cost=float(cost),
                violation=float(np.max(np.abs(np.asarray(c)))),
                within_jax_bounds=inside,
            )
            solves.append(r)
            print(
                f"  ipopt {name} h={h:.2f}: {r['solve_s']:.2f} s {r['status']} cost {r['cost']:.4g} viol {r['violation']:.1e}",
                flush=True,
            )
        out[name] = {"base": base, "hessian": hessian, "linear_solver": "mumps", "build_s": build_s, "solves": solves}
    return out


def jax_on_reference(prof, heights, subject_index: int, problem_s: float) -> list[dict]:
    """The JAX profile's solutions of the reference problems (same human, same heights)."""
    rows = []
    for h in heights:
        j = int(np.argmin(np.abs(prof.heights - h)))
        if abs(prof.heights[j] - h) > 1e-9:
            raise ValueError(f"reference height {h} is not on the profile grid")
        rows.append(
            {
                "height": float(h),
                "cost": float(prof.human_torque_norm[subject_index, j] ** 2),
                "violation": float(prof.violation[subject_index, j]),
                "converged": bool(prof.converged[subject_index, j]),
                "per_problem_s": problem_s,
            }
        )
    return rows


def compare(jax_rows: list[dict], reference: dict, tol: float = 1e-4) -> dict:
    """Speed-up and quality: JAX per-problem batched time vs IPOPT's median solve, costs side by side."""
    out = {}
    for name, ref in reference.items():
        solves = ref["solves"]
        t_ipopt = float(np.median([s["solve_s"] for s in solves]))
        t_jax = jax_rows[0]["per_problem_s"]
        pairs = [(j, s) for j, s in zip(jax_rows, solves)]
        equal_or_lower = [
            j["converged"] and (s["violation"] > tol or j["cost"] <= s["cost"] * (1 + 1e-6)) for j, s in pairs
        ]
        inside = [s["within_jax_bounds"] for s in solves]
        out[name] = {
            "ipopt_within_jax_bounds": int(sum(inside)),
            "jax_cost_equal_or_lower_where_ipopt_within_bounds": int(
                sum(e for e, i in zip(equal_or_lower, inside) if i)
            ),
            "ipopt_median_solve_s": t_ipopt,
            "ipopt_success": sum(s["success"] for s in solves),
            "ipopt_feasible": sum(s["violation"] <= tol for s in solves),
            "jax_per_problem_s": t_jax,
            "speedup": t_ipopt / t_jax,
            "jax_cost_equal_or_lower": int(sum(equal_or_lower)),
            "problems": len(pairs),
        }
    return out
