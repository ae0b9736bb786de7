"""Bound- and equality-constrained nonlinear least squares, pure JAX.

Problem::

    minimize    ||r(x)||^2
    subject to  c(x) = 0,   lower <= x <= upper

Method: augmented Lagrangian outer loop; each subproblem
``||r||^2 + rho ||c + lam / rho||^2`` is itself a least-squares problem, solved
by projected Levenberg-Marquardt steps (variables at an active bound whose
gradient pushes outwards are frozen for the step, then the step is clipped to
the box). Fixed iteration counts keep the solver ``vmap``-able: many restarts
and problems run as one batched program.

The returned Lagrange multipliers satisfy ``grad ||r||^2 + J_c^T lam ~= 0`` on the
free variables at a converged point, which gives design gradients by the
envelope theorem (:func:`lagrangian`).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from typing import Any, NamedTuple

import jax
import jax.numpy as jnp
from jax import lax
from jax.scipy.linalg import cho_factor, cho_solve

from ..precision import full_precision

Array = jax.Array


@dataclasses.dataclass(frozen=True)
class SolverSettings:
    """Iteration counts and tolerances of :func:`solve`.

    Attributes:
        outer_iterations: augmented-Lagrangian multiplier updates.
        inner_iterations: Levenberg-Marquardt steps per multiplier update.
        rho0: initial penalty weight (relative to the cost's scale).
        rho_growth: penalty growth when the violation does not drop 4x.
        rho_max: penalty cap.
        damping0: initial Levenberg-Marquardt damping (relative to diag(J^T J)).
        tol: constraint tolerance (max |c|) for ``converged``, in the constraints' units.
        broyden: quasi-Newton inner steps. The exact Jacobian is evaluated once per
            multiplier update, at the current iterate; each inner step then evaluates
            only the residuals at its trial point and corrects the Jacobian with
            Broyden's rank-one secant update. Worth it when a Jacobian costs many
            residual evaluations (the posture problems: about 15).
        jacobian_chunk: under ``vmap``, the exact Jacobians of the batch are evaluated this
            many problems at a time (a loop over chunks) instead of all at once. Forward-mode
            tangents of a whole batch overflow the CPU caches: on the 2-core CPU the posture
            Jacobians of 232 problems take 3x longer at once than in chunks of 16
            (results/bench/README.md, optim). 0 = all at once; None = automatic: 16 on the
            CPU, all at once elsewhere (the GPU wants the whole batch). Chunked or not, a
            solve with static iteration counts is reverse-differentiable, with the same
            gradient (tests/test_optim.py).
        jacobian_every: with ``broyden``, the exact Jacobian is evaluated at every
            ``jacobian_every``-th multiplier update only; the updates between carry the
            secant-corrected Jacobian on. 1: at every update.
        damping_floor: floor of the Levenberg-Marquardt scaling, relative to the mean
            diagonal of the Gram matrix: the damping is ``mu (diag + floor mean(diag))``.
            Marquardt's pure diagonal scaling lets combinations of variables that the
            residuals barely see take steps of any size; the floor bounds the condition
            number of the step's system by about ``1 + 1 / (mu floor)``.
        max_step: trust radius, the largest ``|step|`` of any variable in one step (its
            units: rad or m); a longer step is shortened along its direction. inf: none.
        damping_min: smallest damping ``mu`` (it shrinks 0.3x per accepted step).
        block: batched solves (:func:`codesign_jax.batching.blocked_vmap`) run this many
            problems at a time, every block the same size, so that a problem's answer has the
            same bits whatever else shares its batch. None = automatic:
            :data:`CPU_SOLVE_BLOCK` on the CPU, :data:`ACCELERATOR_SOLVE_BLOCK` elsewhere. The
            answers are reproducible bit for bit for one backend and one block size.
    """

    outer_iterations: int = 12
    inner_iterations: int = 15
    rho0: float = 10.0
    rho_growth: float = 10.0
    rho_max: float = 1e9
    damping0: float = 1e-3
    tol: float = 1e-5
    broyden: bool = False
    jacobian_chunk: int | None = None
    jacobian_every: int = 1
    damping_floor: float = 1e-9
    max_step: float = float("inf")
    damping_min: float = 1e-12
    block: int | None = None

    @classmethod
    def from_config(cls, solver) -> SolverSettings:
        """The settings of a sweep configuration's ``[solver]`` table (a ``config.SolverConfig``)."""
        return cls(
            outer_iterations=solver.outer_iterations,
            inner_iterations=solver.inner_iterations,
            tol=solver.tol,
            broyden=solver.broyden,
            jacobian_every=solver.jacobian_every,
        )

    def __post_init__(self) -> None:
        from ..errors import CodesignError

        if self.outer_iterations < 1 or self.inner_iterations < 1:
            raise CodesignError("solver iteration counts must be >= 1")
        if not (self.rho0 > 0 and self.rho_growth >= 1 and self.rho_max >= self.rho0):
            raise CodesignError("solver penalty settings must satisfy rho0 > 0, rho_growth >= 1, rho_max >= rho0")
        if not self.tol > 0:
            raise CodesignError("solver tolerance must be positive")
        if self.jacobian_every < 1:
            raise CodesignError(f"jacobian_every must be >= 1, got {self.jacobian_every}")
        if self.jacobian_chunk is not None and self.jacobian_chunk < 0:
            raise CodesignError(f"jacobian_chunk must be >= 0 or None, got {self.jacobian_chunk}")
        if self.block is not None and self.block < 1:
            raise CodesignError(f"block must be >= 1 or None, got {self.block}")
        if not (self.damping_floor >= 0 and self.max_step > 0 and 0 < self.damping_min <= self.damping0):
            raise CodesignError(
                "solver damping settings must satisfy damping_floor >= 0, max_step > 0, 0 < damping_min <= damping0"
            )

    def solve_block(self) -> int:
        """Problems per block of a batched solve, resolving None for the default backend."""
        if self.block is not None:
            return self.block
        return CPU_SOLVE_BLOCK if jax.default_backend() == "cpu" else ACCELERATOR_SOLVE_BLOCK

    def chunk(self) -> int:
        """The Jacobian chunk in effect (0 = unchunked), resolving None for the default backend."""
        if self.jacobian_chunk is not None:
            return self.jacobian_chunk
        return CPU_JACOBIAN_CHUNK if jax.default_backend() == "cpu" else 0


# Problems per chunk of the batched Jacobian on the CPU: measured on the 2-core CPU for
# the human posture Jacobian (P = 232): 1/2/4/8/16/32 per chunk took 121/98/106/80/74/122 ms,
# all at once 230 ms.
CPU_JACOBIAN_CHUNK = 16
# Problems per block of a batched solve. On the CPU one problem at a time: within a vectorized
# block of several, XLA's CPU kernels gave a problem's Jacobian other rounding (7e-16) at other
# positions in the block, which the solver amplified into other answers; one at a time was also
# faster (the 2-core CPU: 16 lifting designs x 8 problems, 2.5 s against 3.5 s in blocks of 16).
# On an accelerator large enough to fill it.
CPU_SOLVE_BLOCK = 1
ACCELERATOR_SOLVE_BLOCK = 8192


def chunked_under_vmap(fn: Callable[[Array, Any], Any], chunk: int) -> Callable[[Array, Any], Any]:
    """``fn(x, args)``, evaluated ``chunk`` batch members at a time when ``vmap``-ped.

    Unbatched, it is ``fn``. Under ``vmap`` (axis size > ``chunk``) the batch is padded
    with copies of its first member to a multiple of ``chunk`` (one traced copy of ``fn``,
    whatever the remainder) and mapped over in a loop, each chunk vectorized. Nested vmaps
    chunk the innermost axis. Reverse mode through it gives the unchunked gradient (tested
    through a batched solve).
    """
    if chunk <= 0:
        return fn

    def call(x, args):
        # Values that ``fn`` closes over and that are being traced (an enclosing jit or
        # jacfwd) become explicit arguments: a custom batching rule cannot close over them.
        pure, consts = jax.closure_convert(fn, x, args)

        @jax.custom_batching.custom_vmap
        def wrapped(x, args, consts):
            return pure(x, args, *consts)

        @wrapped.def_vmap
        def _rule(axis_size, in_batched, x, args, consts):
            leaves, tree = jax.tree_util.tree_flatten((x, args, consts))
            batched = [i for i, b in enumerate(jax.tree_util.tree_leaves(in_batched)) if b]

            def member(*values):
                full = list(leaves)
                for i, v in zip(batched, values):
                    full[i] = v
                x_, args_, consts_ = jax.tree_util.tree_unflatten(tree, full)
                return pure(x_, args_, *consts_)

            values = [leaves[i] for i in batched]
            if axis_size <= chunk:
                out = jax.vmap(member)(*values)
            else:
                n_chunks = -(-axis_size // chunk)
                pad = n_chunks * chunk - axis_size

                def blocks(v):
                    v = jnp.concatenate([v, jnp.broadcast_to(v[:1], (pad,) + v.shape[1:])]) if pad else v
                    return v.reshape((n_chunks, chunk) + v.shape[1:])

                out = lax.map(lambda vs: jax.vmap(member)(*vs), [blocks(v) for v in values])
                out = jax.tree_util.tree_map(lambda o: o.reshape((n_chunks * chunk,) + o.shape[2:])[:axis_size], out)
            return out, jax.tree_util.tree_map(lambda _: True, out)

        return wrapped(x, args, tuple(consts))

    return call


class SolveResult(NamedTuple):
    """Outcome of one solve (leading axes = batch axes when vmapped).

    Attributes:
        x: (n,) solution.
        cost: ``||r(x)||^2``.
        violation: ``max |c(x)|``.
        converged: violation <= tol and finite.
        multipliers: (p,) Lagrange multipliers of ``c``.
        residual: (m,) ``r(x)`` at the solution (``cost = ||residual||^2``).
        constraint: (p,) ``c(x)`` at the solution.
    """

    x: Array
    cost: Array
    violation: Array
    converged: Array
    multipliers: Array
    residual: Array
    constraint: Array


class _LMState(NamedTuple):
    """Levenberg-Marquardt iterate: residuals, Jacobians and their Gram matrices at ``x``."""

    x: Array  # (n,)
    r: Array  # (m,) cost residuals
    c: Array  # (p,) constraint residuals
    Jr: Array  # (m, n)
    Jc: Array  # (p, n)
    Hr: Array  # (n, n) Jr^T Jr
    Hc: Array  # (n, n) Jc^T Jc
    mu: Array  # () damping
    f: Array  # () merit


def _sq(v: Array) -> Array:
    return jnp.sum(v * v)


def _repeat(body: Callable[[Any], Any], carry: Any, static_count: int, count: Array | None = None) -> Any:
    """``body`` applied ``count`` times (traced) or ``static_count`` times (a scan) to ``carry``."""
    if count is None:
        return lax.scan(lambda c, _unused: (body(c), None), carry, None, length=static_count)[0]
    return lax.fori_loop(0, count, lambda _i, c: body(c), carry)


def _tied(value: Array, like: Array) -> Array:
    """``value`` plus an exact zero computed from ``like``: batched wherever ``like`` is."""
    return value + jnp.where(jnp.isfinite(like), 0.0 * like, 0.0).astype(value.dtype)


def _paired(residual: Callable[[Array, Any], Array], constraint: Callable[[Array, Any], Array] | None):
    """``both(x, args) -> (r, c)`` from the separate residual and constraint functions, or
    ``residual`` itself when ``constraint`` is None (it already returns the pair)."""
    if constraint is None:
        return residual

    def both(x, a):
        return residual(x, a), constraint(x, a)

    return both


def _forward_jacobian(both: Callable[[Array, Any], tuple[Array, Array]]):
    """``jacobian(x, args) -> (r, c, J_r, J_c)`` from one forward-mode pass through ``both``."""

    def jacobian(x, a):
        def f(x):
            rc = both(x, a)
            return rc, rc

        (Jr, Jc), (r, c) = jax.jacfwd(f, has_aux=True)(x)
        return r, c, Jr, Jc

    return jacobian


def _merit(r: Array, c: Array, lam: Array, rho: Array) -> Array:
    """The augmented-Lagrangian subproblem's cost ``||r||^2 + rho ||c + lam / rho||^2``."""
    return _sq(r) + rho * _sq(c + lam / rho)


def _gram(J: Array) -> Array:
    """``J^T J``, (n, n) for an (m, n) Jacobian."""
    return J.T @ J


def _violation(c: Array, dtype) -> Array:
    """``max |c|``; zero without constraints (p = 0)."""
    return jnp.max(jnp.abs(c)) if c.shape[0] else jnp.zeros((), dtype)


def _free_variables(x: Array, g: Array, lower: Array, upper: Array, noise: float) -> Array:
    """(n,) bool: the variables a step may move, i.e. not held at a bound by the gradient ``g``.

    A variable at a bound is freed only when its gradient moves it inwards by more than
    rounding: the sign of a gradient entry of rounding size (zero in exact arithmetic)
    must not decide which variables move, or rounding alone picks the path.
    """
    pull = noise * jnp.max(jnp.abs(g))
    at_low = (x <= lower) & (g > -pull)
    at_high = (x >= upper) & (g < pull)
    return ~(at_low | at_high)


def _damped_step(st: _LMState, g: Array, free: Array, rho: Array, settings: SolverSettings, dtype) -> Array:
    """(n,) Levenberg-Marquardt step of the subproblem on the ``free`` variables (zero elsewhere),
    within the trust radius ``settings.max_step``; zero where the linear solve fails."""
    H = (st.Hr + rho * st.Hc) * (free[:, None] & free[None, :])
    diag = jnp.diagonal(H)
    # Marquardt scaling plus a floor relative to the mean diagonal: keeps H + D positive
    # definite and bounds its condition number (settings.damping_floor).
    D = st.mu * (diag + settings.damping_floor * (jnp.mean(diag) + 1e-9))
    A = H + jnp.diag(D + (~free).astype(dtype))
    # A is symmetric positive definite (the damping floor; frozen variables get a unit
    # diagonal): Cholesky costs about two thirds of a pivoted LU on the batched CPU path.
    # A factorization that fails on a numerically indefinite A yields a non-finite step,
    # which is zeroed below (the step is then rejected and the damping grows).
    step = -cho_solve(cho_factor(A), (g * free)[:, None])[:, 0]
    step = jnp.where(free & jnp.isfinite(step), step, 0.0)
    if settings.max_step < float("inf"):
        # Trust radius: a long step is shortened along its direction, so the iterate moves
        # through the posture space in bounded steps rather than jumping across it.
        longest = jnp.max(jnp.abs(step))
        step = step * jnp.minimum(1.0, settings.max_step / jnp.where(longest > 0, longest, 1.0))
    return step


def _exact_trial(x_new: Array, evaluated: tuple[Array, Array, Array, Array], lam: Array, rho: Array):
    """The trial point with its exact Jacobians ``evaluated = (r, c, J_r, J_c)`` at ``x_new``.

    Returns ``(trial, finite)``: an :class:`_LMState` at ``x_new`` (its ``mu`` unused) and
    whether its merit and Jacobians are finite.
    """
    r_new, c_new, Jr_new, Jc_new = evaluated
    Hr_new, Hc_new = _gram(Jr_new), _gram(Jc_new)
    f_new = _merit(r_new, c_new, lam, rho)
    finite = jnp.isfinite(f_new) & jnp.all(jnp.isfinite(Jr_new)) & jnp.all(jnp.isfinite(Jc_new))
    trial = _LMState(x=x_new, r=r_new, c=c_new, Jr=Jr_new, Jc=Jc_new, Hr=Hr_new, Hc=Hc_new, mu=jnp.nan, f=f_new)
    return trial, finite


def _broyden_trial(st: _LMState, x_new: Array, residuals: tuple[Array, Array], lam: Array, rho: Array, noise: float):
    """The trial point with Broyden-corrected Jacobians, from its residuals ``(r, c)`` at ``x_new``.

    Returns ``(st, trial, finite)``: the current state with the corrected Jacobians (kept
    whether the step is accepted or not), the trial :class:`_LMState` at ``x_new`` carrying
    the same Jacobians (its ``mu`` unused), and whether its merit is finite.
    """
    x, r, c = st.x, st.r, st.c
    r_new, c_new = residuals
    f_new = _merit(r_new, c_new, lam, rho)
    finite = jnp.isfinite(f_new)
    # Secant correction of the Jacobian at x from the trial step, accepted or not:
    # a rejected step still tells how the residuals change along it. The Gram
    # matrices follow by the matching rank-two updates instead of being rebuilt:
    # (J + u s^T)^T (J + u s^T) = J^T J + (J^T u) s^T + s (J^T u)^T + (u.u) s s^T.
    s_ = x_new - x
    ss = jnp.sum(s_ * s_)
    # No secant update from a step shorter than the residuals' rounding can resolve:
    # its residual differences are rounding, which the update would divide by |s|.
    upd = finite & (jnp.sqrt(ss) > noise * (1.0 + jnp.max(jnp.abs(x))))
    inv_ss = 1.0 / jnp.where(ss > 0, ss, 1.0)

    def secant(J, Hm, new, old):
        u = jnp.where(upd, new - old - J @ s_, 0.0) * inv_ss
        Ju = J.T @ u
        Hm = Hm + jnp.outer(Ju, s_) + jnp.outer(s_, Ju) + jnp.sum(u * u) * jnp.outer(s_, s_)
        return J + jnp.outer(u, s_), Hm

    Jr, Hr = secant(st.Jr, st.Hr, r_new, r)
    Jc, Hc = secant(st.Jc, st.Hc, c_new, c)
    st = st._replace(Jr=Jr, Jc=Jc, Hr=Hr, Hc=Hc)
    trial = _LMState(x=x_new, r=r_new, c=c_new, Jr=Jr, Jc=Jc, Hr=Hr, Hc=Hc, mu=jnp.nan, f=f_new)
    return st, trial, finite


def _accept(st: _LMState, trial: _LMState, finite: Array, damping_min: float) -> _LMState:
    """``trial`` where it is finite and lowers the merit, else ``st``; the damping shrinks
    0.3x after an accepted step and grows 5x after a rejected one."""
    ok = finite & (trial.f < st.f)
    keep = lambda new, old: jnp.where(ok, new, old)  # noqa: E731
    return _LMState(
        x=keep(trial.x, st.x),
        r=keep(trial.r, st.r),
        c=keep(trial.c, st.c),
        Jr=keep(trial.Jr, st.Jr),
        Jc=keep(trial.Jc, st.Jc),
        Hr=keep(trial.Hr, st.Hr),
        Hc=keep(trial.Hc, st.Hc),
        mu=jnp.clip(jnp.where(ok, st.mu * 0.3, st.mu * 5.0), damping_min, 1e12),
        f=keep(trial.f, st.f),
    )


def _refreshed(st: _LMState, evaluated: tuple[Array, Array, Array, Array], lam: Array, rho: Array) -> _LMState:
    """``st`` with the exact residuals and Jacobians ``evaluated = (r, c, J_r, J_c)`` at its
    iterate, their Gram matrices and merit (infinite when not finite)."""
    r0, c0, Jr0, Jc0 = evaluated
    f0 = _merit(r0, c0, lam, rho)
    return st._replace(
        r=r0, c=c0, Jr=Jr0, Jc=Jc0, Hr=_gram(Jr0), Hc=_gram(Jc0), f=jnp.where(jnp.isfinite(f0), f0, jnp.inf)
    )


def _update_multipliers(st: _LMState, lam: Array, rho: Array, viol_prev: Array, settings: SolverSettings, dtype):
    """The multiplier and penalty update after a subproblem: ``(st, lam, rho, violation)``,
    ``st`` with a fresh damping and its merit under the new multipliers."""
    viol = _violation(st.c, dtype)
    lam = lam + rho * st.c
    # The penalty grows only while the violation is above (a tenth of) the tolerance:
    # near machine precision it cannot drop 4x any more, and a penalty grown without
    # need makes the subproblem stiff (steps along curved constraints shrink to nothing).
    grow = (viol > 0.25 * viol_prev) & (viol > 0.1 * settings.tol)
    rho = jnp.where(grow, jnp.minimum(rho * settings.rho_growth, settings.rho_max), rho)
    # A fresh damping after each multiplier update (the subproblem changed), and
    # the merit of the kept iterate under the new multipliers.
    f_cur = _merit(st.r, st.c, lam, rho)
    st = st._replace(mu=_tied(jnp.asarray(settings.damping0, dtype), f_cur), f=f_cur)
    return st, lam, rho, viol


def _initial_carry(both: Callable, args: Any, x0: Array, settings: SolverSettings, dtype):
    """The outer loop's first carry ``(state, lam, rho, previous violation)`` at ``x0``.

    The first step starts from NaN placeholder residuals with an infinite merit: its step
    is zeroed, so it only evaluates x0 (keeping a single traced copy of the model). NaN,
    not zero: should no evaluation ever be finite, the result then reports a NaN cost and
    violation and converged = False, instead of the placeholders' zero cost and violation.
    """
    r_shape, c_shape = jax.eval_shape(lambda x: both(x, args), x0)
    n = x0.shape[0]

    # Every initial carry is tied to x0 (plus an exact zero), so that under ``vmap`` the
    # whole carry is batched from the start: the loops' batching rules then trace their
    # bodies once instead of twice per level (they iterate until the carry's batching is
    # stable), which cuts the tracing time of batched solves about 2x per nesting level.
    def tied(shape, value=0.0):
        return _tied(jnp.full(shape, value, dtype), x0[0])

    state0 = _LMState(
        x=x0,
        r=tied(r_shape.shape, jnp.nan),
        c=tied(c_shape.shape, jnp.nan),
        Jr=tied(r_shape.shape + (n,)),
        Jc=tied(c_shape.shape + (n,)),
        Hr=tied((n, n)),
        Hc=tied((n, n)),
        mu=tied((), settings.damping0),
        f=tied((), jnp.inf),
    )
    return (state0, tied(c_shape.shape), tied((), settings.rho0), tied((), jnp.inf))


def _run_outer(outer: Callable, init: Any, settings: SolverSettings, n_outer: Array | None) -> Any:
    """The multiplier updates ``outer(carry, fresh)`` from ``init``, with an exact Jacobian at
    every ``settings.jacobian_every``-th update under ``broyden`` (at every one otherwise)."""
    k = settings.jacobian_every if settings.broyden else 1
    if k > 1 and n_outer is not None:
        from ..errors import CodesignError

        raise CodesignError("jacobian_every > 1 needs the settings' static iteration counts, not traced ones")
    if k == 1:
        return _repeat(outer, init, settings.outer_iterations, n_outer)

    # Groups of k multiplier updates: an exact Jacobian at the first, Broyden's secant
    # Jacobian carried through the others (the last group may be shorter).
    def group(carry, size):
        carry = outer(carry)
        return _repeat(lambda c: outer(c, fresh=False), carry, size - 1) if size > 1 else carry

    full, rest = divmod(settings.outer_iterations, k)
    carry = _repeat(lambda c: group(c, k), init, full)
    return group(carry, rest) if rest else carry


def _result(st: _LMState, lam: Array, tol: float, dtype) -> SolveResult:
    """The :class:`SolveResult` of the final iterate and multiplier estimate."""
    x, r, c = st.x, st.r, st.c
    cost = _sq(r)
    viol = _violation(c, dtype)
    converged = (viol <= tol) & jnp.isfinite(cost) & jnp.all(jnp.isfinite(x))
    # The merit's multiplier estimate lam is half the multiplier of ||r||^2 + nu . c.
    return SolveResult(
        x=x, cost=cost, violation=viol, converged=converged, multipliers=2.0 * lam, residual=r, constraint=c
    )


@full_precision
def solve(
    residual: Callable[[Array, Any], Array],
    constraint: Callable[[Array, Any], Array] | None,
    x0: Array,
    lower: Array,
    upper: Array,
    args: Any = None,
    settings: SolverSettings = SolverSettings(),
    jacobian: Callable[[Array, Any], tuple[Array, Array, Array, Array]] | None = None,
    iterations: tuple[Array, Array] | None = None,
) -> SolveResult:
    """Solve one problem from ``x0``; ``residual(x, args)`` (m,), ``constraint(x, args)`` (p,).

    With ``constraint=None``, ``residual(x, args)`` returns the pair ``(r, c)``, so that
    work shared by cost and constraints (kinematics) is done once per evaluation.
    ``jacobian(x, args) -> (r, c, J_r, J_c)`` replaces the forward-mode Jacobian, e.g.
    to exploit block sparsity.

    ``iterations = (outer, inner)``, integer arrays, replace the settings' iteration
    counts by traced ones: one compiled solve then serves runs of any length (the
    loops become while loops; not reverse-differentiable).

    Pure and traceable: ``jax.vmap(solve, in_axes=(None, None, 0, ...))`` runs restarts.
    Non-finite trial points are rejected, so the iterate stays finite.
    """
    both = _paired(residual, constraint)
    n_outer, n_inner = (None, None) if iterations is None else iterations

    dtype = x0.dtype
    # Relative size of rounding noise in gradients and steps: the square root of the machine
    # epsilon (1.5e-8 in float64, 3.5e-4 in float32).
    noise = float(jnp.finfo(dtype).eps) ** 0.5
    lower = jnp.asarray(lower, dtype)
    upper = jnp.asarray(upper, dtype)
    x0 = jnp.clip(x0, lower, upper)

    jacobian_of = chunked_under_vmap(jacobian or _forward_jacobian(both), settings.chunk())

    def evaluate(x):
        return jacobian_of(x, args)

    # The state carries the residuals, Jacobians and Gram matrices at the current iterate,
    # so each step costs one evaluation (at the trial point) and one traced copy of the model.
    def lm_step(st: _LMState, lam, rho) -> _LMState:
        # The step of the stacked least squares F = [r; sqrt(rho) (c + lam / rho)],
        # J = [Jr; sqrt(rho) Jc]: J^T F and J^T J from the blocks (Gram matrices kept in
        # the state; rho changes only between multiplier updates).
        g = st.Jr.T @ st.r + rho * (st.Jc.T @ (st.c + lam / rho))
        free = _free_variables(st.x, g, lower, upper, noise)
        step = _damped_step(st, g, free, rho, settings, dtype)
        x_new = jnp.clip(st.x + step, lower, upper)
        if settings.broyden:
            st, trial, finite = _broyden_trial(st, x_new, both(x_new, args), lam, rho, noise)
        else:
            trial, finite = _exact_trial(x_new, evaluate(x_new), lam, rho)
        return _accept(st, trial, finite, settings.damping_min)

    def outer(carry, fresh: bool = True):
        st, lam, rho, viol_prev = carry
        if settings.broyden and fresh:
            # A fresh exact Jacobian at the current iterate (the first outer iteration
            # evaluates x0 here: its state holds zero placeholders).
            st = _refreshed(st, evaluate(st.x), lam, rho)
        st = _repeat(lambda s_: lm_step(s_, lam, rho), st, settings.inner_iterations, n_inner)
        return _update_multipliers(st, lam, rho, viol_prev, settings, dtype)

    init = _initial_carry(both, args, x0, settings, dtype)
    st, lam, _rho, _v = _run_outer(outer, init, settings, n_outer)
    return _result(st, lam, settings.tol, dtype)


def best_of(results: SolveResult, axis: int = 0) -> SolveResult:
    """Pick, along ``axis`` (the restarts), the lowest-cost converged solution.

    When no restart converged, the one with the smallest violation is returned
    (its ``converged`` flag stays False).
    """
    big = jnp.asarray(jnp.inf, results.cost.dtype)
    cost = jnp.where(jnp.isfinite(results.cost), results.cost, big)
    key = jnp.where(results.converged, cost, big)
    any_ok = jnp.any(results.converged, axis=axis, keepdims=True)
    viol = jnp.where(jnp.isfinite(results.violation), results.violation, big)
    idx = jnp.where(any_ok, jnp.argmin(key, axis=axis, keepdims=True), jnp.argmin(viol, axis=axis, keepdims=True))

    def take(leaf):
        ix = idx.reshape(idx.shape + (1,) * (leaf.ndim - idx.ndim))
        return jnp.squeeze(jnp.take_along_axis(leaf, ix, axis=axis), axis=axis)

    return jax.tree_util.tree_map(take, results)


def lagrangian(residual: Callable, constraint: Callable | None, x: Array, multipliers: Array, args: Any) -> Array:
    """``||r(x)||^2 + lam . c(x)``: its derivative w.r.t. problem data at a solution is the
    derivative of the optimal cost (envelope theorem), valid when the active bounds do not change.

    ``constraint=None`` means ``residual`` returns ``(r, c)``, as in :func:`solve`."""
    r, c = residual(x, args) if constraint is None else (residual(x, args), constraint(x, args))
    return _sq(r) + jnp.dot(multipliers, c)
