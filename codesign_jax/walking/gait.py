"""Footstep plan and DCM (LIPM) reference of a straight walk, in closed form.

Layer 1 (footstep plan) and the planning half of layer 2 (trajectory adjustment):

* footholds on a straight line: both feet start side by side at x = 0; step
  ``k = 1..N`` moves the swing foot (left first) to ``x_k = min(k, N - 1) L``,
  so ``L`` (the *step length*) is the distance between consecutive footholds
  and the last step closes the feet side by side at ``(N - 1) L``;
* each step lasts ``T``: single support ``(1 - ds) T`` on the stance foot, then
  double support ``ds T`` during which the ZMP moves linearly to the new foot;
* the ZMP reference is piecewise linear, so the divergent component of motion
  ``xi = x + x_dot / omega`` (with ``xi_dot = omega (xi - r)``) has a closed
  form on each segment; its end values come from a backward recursion from
  the final rest point (the DCM ends on the final ZMP).

On a segment with ``r(tau) = r0 + s tau`` of duration ``T`` and end DCM ``xi_T``:
``xi(tau) = r(tau) + s / omega + exp(omega (tau - T)) (xi_T - r0 - s T - s / omega)``.
"""

from __future__ import annotations

import dataclasses

import jax
import jax.numpy as jnp


@dataclasses.dataclass(frozen=True)
class GaitConfig:
    """Static shape of a walk (hashable: changing it recompiles).

    Attributes:
        n_steps: number of steps N (>= 2; the last one closes the feet).
        ds_fraction: share of each step spent in double support.
        t_stand: initial standing time (s), ZMP between the feet.
        t_shift: time (s) to move the ZMP onto the first stance foot.
        t_final: time (s) to move the ZMP back between the feet after the last step.
        t_hold: standing time (s) after the walk, counted in the metrics.
        swing_height: swing-foot apex as a fraction of the leg length.
    """

    n_steps: int = 6
    ds_fraction: float = 0.3
    t_stand: float = 0.5
    t_shift: float = 0.6
    t_final: float = 0.8
    t_hold: float = 0.5
    swing_height: float = 0.08

    def duration(self, step_duration) -> jax.Array:
        """Total simulated time (s) for a step duration T (s)."""
        return self.t_stand + self.t_shift + self.n_steps * step_duration + self.t_final + self.t_hold


@jax.tree_util.register_dataclass
@dataclasses.dataclass(frozen=True)
class Plan:
    """Reference of one walk (arrays; S = 2 N + 3 ZMP segments, N steps).

    Attributes:
        omega: LIPM natural frequency sqrt(g / z_c) (1/s).
        seg_t0, seg_T: (S,) start and duration (s) of each ZMP segment.
        seg_r0, seg_slope: (S, 2) ZMP at segment start (m) and its rate (m/s).
        seg_xi_end: (S, 2) DCM at each segment's end (m).
        step_t0: (N,) start of each step's single support (s).
        step_T: single-support duration (s).
        step_left: (N,) 1.0 where the left foot swings.
        step_x0, step_x1: (N,) swing foot x before and after (m).
        foot_y: (2,) lateral position of the left and right foot (m).
        swing_height: swing apex (m).
        distance: planned forward travel of the CoM (m).
    """

    omega: jax.Array
    seg_t0: jax.Array
    seg_T: jax.Array
    seg_r0: jax.Array
    seg_slope: jax.Array
    seg_xi_end: jax.Array
    step_t0: jax.Array
    step_T: jax.Array
    step_left: jax.Array
    step_x0: jax.Array
    step_x1: jax.Array
    foot_y: jax.Array
    swing_height: jax.Array
    distance: jax.Array


def make_plan(
    cfg: GaitConfig, step_length, step_duration, foot_y, com_height, leg_length, gravity: float = 9.81
) -> Plan:
    """Closed-form reference of a straight walk (traceable in every array argument).

    Args:
        cfg: static walk shape.
        step_length: L (m), distance between consecutive footholds.
        step_duration: T (s) per step.
        foot_y: (2,) lateral position of left and right sole (m).
        com_height: CoM height above the soles while walking (m).
        leg_length: hip-to-sole length (m), scales the swing height.
    """
    N = cfg.n_steps
    dtype = jnp.result_type(float)
    L = jnp.asarray(step_length, dtype)
    T = jnp.asarray(step_duration, dtype)
    foot_y = jnp.asarray(foot_y, dtype)
    omega = jnp.sqrt(gravity / jnp.asarray(com_height, dtype))
    k = jnp.arange(1, N + 1)
    x = jnp.minimum(k, N - 1) * L  # landing x of step k
    x_prev = jnp.concatenate([jnp.zeros(2, dtype), x])  # x_{k-2}, x_{k-1} lookups (x_{-1} = x_0 = 0)
    step_x0 = x_prev[k - 1]  # this foot's previous foothold x_{k-2}
    left = (k % 2 == 1).astype(dtype)  # the left foot swings on odd steps
    y_swing = jnp.where(left > 0, foot_y[0], foot_y[1])
    y_stance = jnp.where(left > 0, foot_y[1], foot_y[0])
    stance = jnp.stack([x_prev[k], y_stance], -1)  # stance foot = the other foot, at x_{k-1}
    landing = jnp.stack([x, y_swing], -1)
    centre0 = jnp.stack([jnp.zeros((), dtype), jnp.mean(foot_y)])
    centre1 = jnp.stack([x[-1], jnp.mean(foot_y)])
    T_ss, T_ds = (1.0 - cfg.ds_fraction) * T, cfg.ds_fraction * T

    # segments: stand, shift, (SS_k, DS_k) for k = 1..N (DS_N goes to the centre), rest
    r0 = [centre0, centre0]
    r1 = [centre0, stance[0]]
    dur = [jnp.asarray(cfg.t_stand, dtype), jnp.asarray(cfg.t_shift, dtype)]
    for i in range(N):
        r0 += [stance[i], stance[i]]
        r1 += [stance[i], landing[i] if i < N - 1 else centre1]
        dur += [T_ss, T_ds if i < N - 1 else jnp.asarray(cfg.t_final, dtype)]
    r0, r1 = jnp.stack(r0 + [centre1]), jnp.stack(r1 + [centre1])
    dur = jnp.stack(dur + [jnp.asarray(1e6, dtype)])  # the rest segment lasts "forever"
    slope = (r1 - r0) / jnp.maximum(dur, 1e-9)[:, None]
    t0 = jnp.concatenate([jnp.zeros(1, dtype), jnp.cumsum(dur)[:-1]])

    # backward recursion of the DCM: it ends on the final ZMP
    xi_end = [centre1]
    for s in range(len(dur) - 2, -1, -1):
        xi_next_start = _xi_start(r0[s + 1], slope[s + 1], dur[s + 1], xi_end[-1], omega)
        xi_end.append(xi_next_start)
    xi_end = jnp.stack(xi_end[::-1])
    step_t0 = cfg.t_stand + cfg.t_shift + (k - 1) * T
    return Plan(
        omega=omega, seg_t0=t0, seg_T=dur, seg_r0=r0, seg_slope=slope, seg_xi_end=xi_end,
        step_t0=step_t0, step_T=T_ss, step_left=left, step_x0=step_x0, step_x1=x,
        foot_y=foot_y, swing_height=cfg.swing_height * jnp.asarray(leg_length, dtype), distance=x[-1],
    )  # fmt: skip


def _xi_start(r0, slope, T, xi_end, omega):
    # xi(0) from the closed form (the exponent is clipped for the infinite rest segment)
    return r0 + slope / omega + jnp.exp(-jnp.minimum(omega * T, 60.0)) * (xi_end - r0 - slope * T - slope / omega)


def dcm_reference(plan: Plan, t) -> tuple[jax.Array, jax.Array, jax.Array]:
    """(xi_ref (2,), xi_ref_dot (2,), zmp_ref (2,)) at time t (s)."""
    s = jnp.clip(jnp.searchsorted(plan.seg_t0, t, side="right") - 1, 0, plan.seg_t0.shape[0] - 1)
    tau = t - plan.seg_t0[s]
    r0, sl, T, xe, w = plan.seg_r0[s], plan.seg_slope[s], plan.seg_T[s], plan.seg_xi_end[s], plan.omega
    r = r0 + sl * tau
    xi = r + sl / w + jnp.exp(jnp.minimum(w * (tau - T), 0.0)) * (xe - r0 - sl * T - sl / w)
    return xi, w * (xi - r), r


def _blend(s):
    return s**3 * (10.0 - 15.0 * s + 6.0 * s**2)  # quintic: zero velocity and acceleration at both ends


def foot_references(plan: Plan, t) -> tuple[jax.Array, jax.Array, jax.Array]:
    """(positions (2, 3), velocities (2, 3), in_swing (2,)) of the left and right sole at t."""
    s_raw = (t - plan.step_t0) / plan.step_T
    s = jnp.clip(s_raw, 0.0, 1.0)
    ds = jnp.where((s_raw > 0.0) & (s_raw < 1.0), 1.0 / plan.step_T, 0.0)
    dx = plan.step_x1 - plan.step_x0
    bx = _blend(s)
    bx_dot = 30.0 * s**2 * (1.0 - s) ** 2 * ds
    bz = 64.0 * s**3 * (1.0 - s) ** 3  # apex 1 at s = 1/2
    bz_dot = 192.0 * s**2 * (1.0 - s) ** 2 * (1.0 - 2.0 * s) * ds
    swinging = ((s_raw > 0.0) & (s_raw < 1.0)).astype(s.dtype)
    masks = jnp.stack([plan.step_left, 1.0 - plan.step_left])  # (2, N)
    x = masks @ (dx * bx)
    xd = masks @ (dx * bx_dot)
    z = plan.swing_height * (masks @ bz)
    zd = plan.swing_height * (masks @ bz_dot)
    pos = jnp.stack([x, plan.foot_y, z], -1)
    vel = jnp.stack([xd, jnp.zeros_like(xd), zd], -1)
    return pos, vel, masks @ swinging
