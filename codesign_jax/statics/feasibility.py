"""Contact feasibility of a static posture (cvxpy): the minimum-torque wrench distribution under contact limits.

For finalists, not for sweeps: one QP per posture on the host. The problem is

.. math::

    \\min_f \\|g_a - Q_a^T f\\|^2 \\quad \\text{s.t.} \\quad Q_u^T f = g_u,\\; G f \\le h,

with ``tau = g_a - Q_a^T f`` and, per foot (wrench in the foot frame,
``[F; M]`` about its origin): ``F_z >= f_min`` (unilateral), the linearized
friction pyramid ``|F_x|, |F_y| <= mu F_z``, the centre of pressure inside the
foot rectangle ``-L/2 F_z <= -M_y <= L/2 F_z``, ``-W/2 F_z <= M_x <= W/2 F_z``,
and optionally ``|tau_j| <= limit_j``. Without the inequalities this is the
closed-form problem of :func:`~codesign_jax.statics.torques.fast_torques`.
When the QP is infeasible, an elastic problem (minimum total violation) names
the inequalities that must be violated.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping

import jax
import numpy as np

from ..model import Model
from .scene import Scene, SceneError, assemble


@dataclasses.dataclass(frozen=True)
class FeasibilityResult:
    """Outcome of :func:`check_feasibility`.

    Attributes:
        feasible: a wrench distribution satisfies every constraint.
        status: the solver status ("optimal", "infeasible", "no static equilibrium", ...).
        tau: (n_a,) minimum-norm torques under the constraints (N m), or the
            elastic problem's torques when infeasible.
        f: (m,) contact wrenches (world axes, as in StaticsResult.f).
        binding: names of the inequalities active at the optimum with a
            non-zero multiplier (they change the answer).
        violated: names of the inequalities the elastic problem must violate
            (empty when feasible).
        scene: the scene (for :meth:`torques`).
    """

    feasible: bool
    status: str
    tau: np.ndarray
    f: np.ndarray
    binding: tuple[str, ...]
    violated: tuple[str, ...]
    scene: Scene

    def torques(self, agent: str) -> np.ndarray:
        sl = self.scene.layout.torque_slices
        if agent not in sl:
            raise SceneError(f"agent '{agent}' has no joint torques (actuated agents: {list(sl)})")
        return self.tau[sl[agent]]


def _inequalities(scene: Scene, Q, g, ground_R, mu, min_normal, cop, torque_limits):
    """Rows (G, h, names) of ``G f <= h`` in the wrench variables f."""
    lay = scene.layout
    m = lay.num_rows
    G, h, names = [], [], []

    def add(row, bound, name):
        G.append(row)
        h.append(bound)
        names.append(name)

    for k, c in enumerate(scene.ground_contacts):
        rows = lay.contact_slices[c.name]
        Rt = ground_R[k].T
        F = np.zeros((3, m))
        Mo = np.zeros((3, m))
        F[:, rows.start : rows.start + 3] = Rt
        Mo[:, rows.start + 3 : rows.stop] = Rt
        Fx, Fy, Fz = F
        Mx, My, _ = Mo
        add(-Fz, -min_normal, f"{c.name}: normal force >= {min_normal:g} N")
        if mu is not None:
            for sign, axis, row in ((1, "x", Fx), (-1, "x", Fx), (1, "y", Fy), (-1, "y", Fy)):
                add(sign * row - mu * Fz, 0.0, f"{c.name}: friction {'+' if sign > 0 else '-'}{axis} (mu={mu:g})")
        if cop and c.size is not None:
            half_l, half_w = 0.5 * c.size[0], 0.5 * c.size[1]
            # CoP x = -M_y / F_z, y = M_x / F_z.
            add(-My - half_l * Fz, 0.0, f"{c.name}: CoP x <= +{half_l:g} m")
            add(My - half_l * Fz, 0.0, f"{c.name}: CoP x >= -{half_l:g} m")
            add(Mx - half_w * Fz, 0.0, f"{c.name}: CoP y <= +{half_w:g} m")
            add(-Mx - half_w * Fz, 0.0, f"{c.name}: CoP y >= -{half_w:g} m")
    a = lay.actuated
    if torque_limits:
        Qa_T = Q[:, a].T
        for agent, limits in torque_limits.items():
            sl = lay.torque_slices.get(agent)
            if sl is None:
                raise SceneError(
                    f"torque limits given for '{agent}', which has no joint torques (actuated agents: {list(lay.torque_slices)})"
                )
            topo = scene.agent(agent).topology
            lim = np.broadcast_to(np.asarray(limits, dtype=float), (topo.num_dofs,))
            for j, name in enumerate(topo.dof_names):
                if not np.isfinite(lim[j]):
                    continue
                i = sl.start + j
                ga = g[a][i]
                # tau_i = g_a,i - (Q_a^T f)_i
                add(-Qa_T[i], lim[j] - ga, f"{agent}.{name}: torque <= {lim[j]:g} N m")
                add(Qa_T[i], lim[j] + ga, f"{agent}.{name}: torque >= -{lim[j]:g} N m")
    if not G:
        return np.zeros((0, m)), np.zeros(0), []
    return np.asarray(G), np.asarray(h), names


def check_feasibility(
    scene: Scene,
    models: Mapping[str, Model],
    qs: Mapping[str, np.ndarray],
    *,
    mu: float | None = 0.5,
    min_normal: float = 0.0,
    cop: bool = True,
    torque_limits: Mapping[str, float | np.ndarray] | str | None = None,
    gravity=None,
    tol: float = 1e-6,
    solver: str = "CLARABEL",
) -> FeasibilityResult:
    """Minimum-torque static wrench distribution under contact (and torque) limits.

    Args:
        scene, models, qs: one (unbatched) scene instance, as for ``evaluate``.
        mu: friction coefficient of the linearized pyramid (None: no friction limit).
        min_normal: smallest normal force per foot (N).
        cop: keep each foot's centre of pressure inside its rectangle
            (contacts without a size are skipped).
        torque_limits: {agent: limit or (num_dofs,) limits} in N m, or
            ``"model"`` for each model's ``params.effort``; None for none.
        gravity: (3,) gravity acceleration (m/s^2).
        tol: relative tolerance for naming binding / violated constraints.
        solver: a cvxpy QP solver name.
    """
    import cvxpy as cp

    if mu is not None and mu < 0:
        raise SceneError(f"friction coefficient mu must be >= 0, got {mu}")
    if torque_limits == "model":
        torque_limits = {
            a.name: np.asarray(models[a.name].params.effort, dtype=float) for a in scene.agents if a.actuated
        }
    elif isinstance(torque_limits, str):
        raise SceneError(f"torque_limits must be a mapping, 'model' or None, got '{torque_limits}'")
    models64 = {k: m.astype(np.float64) for k, m in models.items()}
    with jax.enable_x64(True):
        asm = assemble(scene, models64, {k: np.asarray(v, dtype=np.float64) for k, v in qs.items()}, gravity=gravity)
    g, Q, ground_R = (np.asarray(x, dtype=np.float64) for x in (asm.g, asm.Q, asm.ground_R))
    lay = scene.layout
    u, a = lay.unactuated, lay.actuated
    G, h, names = _inequalities(scene, Q, g, ground_R, mu, min_normal, cop, torque_limits)
    scale = max(1.0, float(np.linalg.norm(g)))
    Qu_T, Qa_T = Q[:, u].T, Q[:, a].T
    f = cp.Variable(lay.num_rows)
    tau = g[a] / scale - Qa_T @ f / scale
    eq = [Qu_T @ f / scale == g[u] / scale]
    # Statics itself must be solvable before contact limits are asked about.
    f_ls = np.linalg.lstsq(Qu_T, g[u], rcond=None)[0] if len(u) else np.zeros(lay.num_rows)
    if len(u) and np.linalg.norm(Qu_T @ f_ls - g[u]) > tol * scale:
        t = g[a] - Qa_T @ f_ls
        return FeasibilityResult(False, "no static equilibrium", t, f_ls, (), ("static equilibrium",), scene)
    ineq = [G @ f / scale <= h / scale] if len(h) else []
    prob = cp.Problem(cp.Minimize(cp.sum_squares(tau)), eq + ineq)
    prob.solve(solver=solver)
    if prob.status in (cp.OPTIMAL, cp.OPTIMAL_INACCURATE):
        fv = np.asarray(f.value)
        binding = ()
        if ineq:
            dual = np.asarray(ineq[0].dual_value).ravel()
            slack = (h - G @ fv) / scale
            scale_dual = max(1e-12, float(np.max(np.abs(dual)))) if dual.size else 1.0
            active = (np.abs(slack) <= tol * max(1.0, np.abs(h).max() / scale)) & (dual > tol * scale_dual)
            binding = tuple(n for n, b in zip(names, active) if b)
        return FeasibilityResult(True, prob.status, g[a] - Qa_T @ fv, fv, binding, (), scene)
    # Elastic problem: the least total violation names the constraints that cannot all hold.
    s = cp.Variable(len(h), nonneg=True)
    elastic = cp.Problem(cp.Minimize(cp.sum(s) + 1e-6 * cp.sum_squares(tau)), eq + [G @ f / scale <= h / scale + s])
    elastic.solve(solver=solver)
    fv = np.asarray(f.value) if f.value is not None else np.zeros(lay.num_rows)
    sv = np.asarray(s.value) if s.value is not None else np.zeros(len(h))
    violated = tuple(n for n, v in zip(names, sv) if v > tol)
    return FeasibilityResult(False, prob.status, g[a] - Qa_T @ fv, fv, (), violated, scene)
