"""The human-only posture problem of the ergonomics profile written in CasADi, solved by IPOPT (the reference).

Same problem as :func:`codesign_jax.tasks.ergonomics.ergonomics_profile` for
one human at one hand height: the human stands with both soles flat on the
ground and holds a massless level bar (handles ``hand_separation`` apart, bar
origin at ``(0, 0, h)``); the posture minimizes ``||tau_H||^2``, the squared
minimum-norm static joint torques, under joint limits.

Everything is written symbolically (CasADi SX) from the model's parameters,
ported line by line from the JAX modules so that the two evaluate the same
functions: the kinematic tree walk (:func:`codesign_jax.kinematics.forward_kinematics`),
the point Jacobians and the gravity vector (the mass-moment Jacobian), the
coupling matrix of :func:`codesign_jax.statics.scene.assemble` and the
fast KKT torques of :func:`codesign_jax.statics.torques.fast_torques` (with the
same relative regularization and no refinement, as the JAX posture solver
uses). The symbolic pseudo-inverse of the paper's ``N_Lambda`` formula fails in
CasADi (DESIGN.md §4b), hence the KKT form.

Variables (``base="quaternion"``, the paper's): ``q = [p (3), quat w,x,y,z (4),
joints (D)]`` with ``|quat|^2 = 1`` as an extra equality constraint; or
(``base="rotvec"``) the JAX solver's own ``z = [p, phi, joints]`` with
``quat = exp(phi) * quat0``.
"""

from __future__ import annotations

import dataclasses
import time

import numpy as np

TORQUE_SCALE2 = 1e4  # (N m)^2: IPOPT sees ||tau||^2 / TORQUE_SCALE2, an O(1) objective


def _skew(v):
    import casadi as ca

    return ca.vertcat(ca.horzcat(0, -v[2], v[1]), ca.horzcat(v[2], 0, -v[0]), ca.horzcat(-v[1], v[0], 0))


def _quat_to_matrix(w, x, y, z):
    import casadi as ca

    # No normalization: the quaternion is unit by construction (rotvec) or by constraint.
    return ca.vertcat(
        ca.horzcat(1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)),
        ca.horzcat(2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)),
        ca.horzcat(2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)),
    )


def _quat_exp_times(phi, quat0):
    """``exp(phi) * quat0`` as (w, x, y, z) SX entries, with the same small-angle series as JAX."""
    import casadi as ca

    t2 = ca.dot(phi, phi)
    small = t2 < 1e-12
    theta = ca.sqrt(ca.if_else(small, 1.0, t2))  # guarded: sqrt's derivative at 0 is infinite
    k = ca.if_else(small, 0.5 - t2 / 48.0, ca.sin(0.5 * theta) / theta)
    c = ca.if_else(small, 1.0 - t2 / 8.0, ca.cos(0.5 * theta))
    aw, ax, ay, az = c, k * phi[0], k * phi[1], k * phi[2]
    bw, bx, by, bz = (float(v) for v in quat0)
    return (
        aw * bw - ax * bx - ay * by - az * bz,
        aw * bx + ax * bw + ay * bz - az * by,
        aw * by - ax * bz + ay * bw + az * bx,
        aw * bz + ax * by - ay * bx + az * bw,
    )


def _kinematics(topo, prm, R0, p0, s):
    """World rotations and positions of every link (lists of SX), a tree walk in link order."""
    import casadi as ca

    jr = np.asarray(prm.joint_rot, float)
    jp = np.asarray(prm.joint_pos, float)
    axes = topo.axes_array
    dof = topo.link_dof
    Rs, ps = [R0], [p0]
    for i in range(1, topo.num_links):
        t = topo.joint_types[i]
        R_par, p_par = Rs[topo.parents[i]], ps[topo.parents[i]]
        if t in ("revolute", "continuous"):
            K = _skew(axes[i])
            a = s[int(dof[i])]
            R_joint = ca.DM.eye(3) + ca.sin(a) * K + (1 - ca.cos(a)) * (K @ K)
            R_local = ca.DM(jr[i]) @ R_joint
        elif t == "fixed":
            R_local = ca.DM(jr[i])
        else:
            raise NotImplementedError(f"joint type '{t}' ('{topo.joint_names[i]}') in the CasADi reference")
        Rs.append(R_par @ R_local)
        ps.append(p_par + R_par @ ca.DM(jp[i]))
    return Rs, ps


def _point_jacobian(topo, Rs, ps, owner: int, point):
    """(6, nv) Jacobian of a world point on link ``owner`` (rows [linear; angular], world axes)."""
    import casadi as ca

    A = topo.ancestors
    cols_lin, cols_ang = [], []
    for i in topo.dof_links:
        a = Rs[i] @ ca.DM(topo.axes_array[i])
        if A[i, owner]:
            cols_lin.append(ca.cross(a, point - ps[i]))
            cols_ang.append(a)
        else:
            cols_lin.append(ca.SX.zeros(3, 1))
            cols_ang.append(ca.SX.zeros(3, 1))
    base = ca.vertcat(ca.horzcat(ca.DM.eye(3), -_skew(point - ps[0])), ca.horzcat(ca.DM.zeros(3, 3), ca.DM.eye(3)))
    return ca.horzcat(base, ca.vertcat(ca.horzcat(*cols_lin), ca.horzcat(*cols_ang)))


def _gravity(topo, prm, Rs, ps, gz: float = 9.81):
    """Gravity vector g (nv,) = -J_mc^T (0, 0, -gz), the mass-moment Jacobian's z row times gz."""
    import casadi as ca

    A = topo.ancestors.astype(float)
    m = np.asarray(prm.mass, float)
    com = np.asarray(prm.com, float)
    mc = [m[k] * (ps[k] + Rs[k] @ ca.DM(com[k])) for k in range(topo.num_links)]
    M_sub = A @ m
    mc_sub = [sum((mc[k] for k in np.nonzero(A[i])[0]), ca.SX.zeros(3, 1)) for i in range(topo.num_links)]
    rows = [M_sub[0] * gz * ca.DM([0, 0, 1]).T, ca.SX.zeros(1, 3)]
    # Base angular columns: -skew(mc_sub[0] - M p0); its z row dotted with e_z.
    r0 = mc_sub[0] - M_sub[0] * ps[0]
    base_ang = -_skew(r0)[2, :]
    cols = []
    for i in topo.dof_links:
        a = Rs[i] @ ca.DM(topo.axes_array[i])
        cols.append(ca.cross(a, mc_sub[i] - M_sub[i] * ps[i])[2])
    return ca.vertcat(rows[0].T, (gz * base_ang).T, gz * ca.vertcat(*cols))


def _fast_torques(g, Q, unactuated, actuated, reg: float = 1e-9):
    """The KKT torques of ``statics.torques.fast_torques`` (refine=0), written in CasADi."""
    import casadi as ca

    m = Q.shape[0]
    H = Q @ Q.T
    Hs = H + reg * (ca.trace(H) / m) * ca.DM.eye(m)
    Qu = Q[:, list(unactuated)]
    sol = ca.solve(Hs, ca.horzcat(Qu, Q @ g))
    Y, z = sol[:, : len(unactuated)], sol[:, len(unactuated)]
    S = Qu.T @ Y
    Ss = S + reg * (ca.trace(S) / len(unactuated)) * ca.DM.eye(len(unactuated))
    lam = ca.solve(Ss, Qu.T @ z - g[list(unactuated)])
    f = z - Y @ lam
    return g[list(actuated)] - Q[:, list(actuated)].T @ f


@dataclasses.dataclass
class CasadiPosture:
    """A symbolic posture problem: ``min f(x; h) s.t. g(x; h) = 0, lbx <= x <= ubx``.

    Attributes:
        x: SX variables.
        h: SX parameter, the hand height (m).
        f: objective ``||tau||^2 / TORQUE_SCALE2``.
        g: equality constraints: feet flat (6), hands on handles (6) [, quaternion norm (1)].
        lbx, ubx: variable bounds.
        x0: starting point (the JAX solver's nominal posture).
        tau: torques (SX) for reporting.
        base: "quaternion" or "rotvec".
        quat0: reference quaternion of the rotvec parametrization.
    """

    x: object
    h: object
    f: object
    g: object
    lbx: np.ndarray
    ubx: np.ndarray
    x0: np.ndarray
    tau: object
    base: str
    quat0: np.ndarray

    def functions(self):
        """CasADi Function (x, h) -> (||tau||^2 in (N m)^2, constraints)."""
        import casadi as ca

        return ca.Function("posture", [self.x, self.h], [self.f * TORQUE_SCALE2, self.g])

    def to_posture(self, x: np.ndarray) -> np.ndarray:
        """The JAX task's posture ``z`` of a solution ``x``."""
        from ..tasks.posture import q_to_posture

        x = np.asarray(x, float).ravel()
        if self.base == "rotvec":
            return x
        q = x.copy()
        q[3:7] /= np.linalg.norm(q[3:7])
        return q_to_posture(q, self.quat0)


def _constants(task, human, bar) -> dict:
    """The JAX nominal posture and the bar's handles, Jacobians and gravity with the bar at the origin
    (one jitted call: eager JAX would compile each primitive separately)."""
    import jax
    import jax.numpy as jnp

    from ..dynamics import gravity_from_kinematics
    from ..kinematics import forward_kinematics, frame_jacobians
    from ..statics.scenes import HUMAN_HANDLES
    from ..tasks.lifting import PostureData, nominal_posture
    from ..tasks.posture import posture_to_q

    @jax.jit
    def run(human, bar):
        dtype = bar.params.mass.dtype
        kin = forward_kinematics(bar, jnp.asarray([0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0], dtype))
        idx = np.asarray([bar.topology.link_index(h) for h in HUMAN_HANDLES])
        # nominal_posture does not depend on the height
        z0 = nominal_posture(task, PostureData(None, human, bar, jnp.ones((), dtype)))
        return {
            "nominal": z0,
            "nominal_q": posture_to_q(z0, jnp.asarray(task.quat0[0], dtype)),
            "handles": kin.p[idx],
            "J_bar": frame_jacobians(bar, kin, list(HUMAN_HANDLES)),
            "g_bar": gravity_from_kinematics(bar, kin),
        }

    return run(human, bar)


def build_problem(human, bar, base: str = "quaternion", start=None) -> CasadiPosture:
    """The CasADi twin of the JAX ergonomics posture problem of ``human`` (unbatched), the height a parameter.

    Args:
        human: the human model (e.g. ``generate_human``), unbatched, float64.
        bar: the held load (as built by the ergonomics task).
        base: ``"quaternion"`` (the paper's variables, with a norm constraint) or ``"rotvec"``.
        start: optional JAX posture ``z`` to start from (default: the task's nominal posture).
    """
    import casadi as ca
    import jax.numpy as jnp

    from ..statics.scenes import HUMAN_FEET, HUMAN_HANDS
    from ..tasks.ergonomics import HUMAN_ONLY_WEIGHTS
    from ..tasks.lifting import lifting_task
    from ..tasks.posture import posture_to_q

    if base not in ("quaternion", "rotvec"):
        raise ValueError(f"unknown base parametrization '{base}' (quaternion or rotvec)")
    task = lifting_task(None, human, bar, weights=HUMAN_ONLY_WEIGHTS)
    topo, prm = human.topology, human.params
    D = topo.num_dofs
    quat0 = np.asarray(task.quat0[0], float)
    consts = _constants(task, human, bar)
    z0 = np.asarray(consts["nominal"] if start is None else start, float)
    lo, hi = np.asarray(task.lower, float), np.asarray(task.upper, float)
    if base == "quaternion":
        x = ca.SX.sym("q", 7 + D)
        p0, (w, qx, qy, qz), s = x[:3], (x[3], x[4], x[5], x[6]), x[7:]
        x0 = np.asarray(
            consts["nominal_q"] if start is None else posture_to_q(jnp.asarray(z0), jnp.asarray(quat0)), float
        )
        lbx = np.concatenate([lo[:3], -np.ones(4) * 1.0001, lo[6:]])
        ubx = np.concatenate([hi[:3], np.ones(4) * 1.0001, hi[6:]])
    else:
        x = ca.SX.sym("z", 6 + D)
        p0, s = x[:3], x[6:]
        w, qx, qy, qz = _quat_exp_times(x[3:6], quat0)
        x0, lbx, ubx = z0, lo, hi
    Rs, ps = _kinematics(topo, prm, _quat_to_matrix(w, qx, qy, qz), p0, s)
    # The bar is fixed level at (0, 0, h): its Jacobians and gravity do not depend on h,
    # its handles move with h along z.
    h = ca.SX.sym("h")
    handles, J_bar, g_bar = (np.asarray(consts[k]) for k in ("handles", "J_bar", "g_bar"))
    nv = topo.nv
    n = nv + bar.topology.nv
    rows, cons_R0, cons_R1, cons_z, cons_hand = [], [], [], [], []
    for frame in HUMAN_FEET:
        i = topo.link_index(frame)
        rows.append(ca.horzcat(_point_jacobian(topo, Rs, ps, i, ps[i]), ca.SX.zeros(6, n - nv)))
        cons_R0.append(Rs[i][0, 2])
        cons_R1.append(Rs[i][1, 2])
        cons_z.append(ps[i][2] - task.scene.ground_height)
    for frame, handle, Jb in zip(HUMAN_HANDS, handles, J_bar):
        i = topo.link_index(frame)
        rows.append(ca.horzcat(_point_jacobian(topo, Rs, ps, i, ps[i])[:3, :], ca.DM(-Jb[:3])))
        cons_hand.append(ps[i] - ca.DM(handle) - ca.vertcat(0, 0, h))
    Q = ca.vertcat(*rows)
    g = ca.vertcat(_gravity(topo, prm, Rs, ps), ca.DM(g_bar))
    lay = task.scene.layout
    tau = _fast_torques(g, Q, lay.unactuated, lay.actuated)
    cons = ca.vertcat(*cons_R0, *cons_R1, *cons_z, *cons_hand)
    if base == "quaternion":
        cons = ca.vertcat(cons, w * w + qx * qx + qy * qy + qz * qz - 1.0)
    return CasadiPosture(x, h, ca.sumsqr(tau) / TORQUE_SCALE2, cons, lbx, ubx, x0, tau, base, quat0)


def ipopt_options(hessian: str = "limited-memory", max_cpu_time: float = 60.0, max_iter: int = 3000) -> dict:
    """IPOPT settings: the paper's (L-BFGS Hessian, MUMPS) or the exact Hessian, capped in CPU time."""
    return {
        "ipopt.hessian_approximation": hessian,
        "ipopt.linear_solver": "mumps",
        "ipopt.max_cpu_time": float(max_cpu_time),
        "ipopt.max_iter": int(max_iter),
        "ipopt.print_level": 0,
        "ipopt.sb": "yes",
        "print_time": False,
    }


def ipopt_solver(problem: CasadiPosture, hessian: str = "limited-memory", max_cpu_time: float = 60.0):
    """The IPOPT solver of ``problem`` (``nlpsol``; its symbolic derivatives are built here)."""
    import casadi as ca

    nlp = {"x": problem.x, "p": problem.h, "f": problem.f, "g": problem.g}
    return ca.nlpsol("posture", "ipopt", nlp, ipopt_options(hessian, max_cpu_time))


def solve_ipopt(solver, problem: CasadiPosture, height: float) -> dict:
    """Solve at ``height`` from the problem's start; returns solve time, status, success, iterations, x."""
    zeros = np.zeros(problem.g.shape[0])
    t0, c0 = time.perf_counter(), time.process_time()
    out = solver(x0=problem.x0, p=float(height), lbx=problem.lbx, ubx=problem.ubx, lbg=zeros, ubg=zeros)
    solve_s, cpu_s = time.perf_counter() - t0, time.process_time() - c0
    stats = solver.stats()
    return {
        "solve_s": solve_s,
        "process_cpu_s": cpu_s,
        "status": str(stats.get("return_status")),
        "success": bool(stats.get("success")),
        "iterations": int(stats.get("iter_count", -1)),
        "x": np.asarray(out["x"], float).ravel(),
    }
