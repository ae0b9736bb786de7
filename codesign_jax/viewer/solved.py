"""Posture provider backed by the lifting posture solver, through :func:`codesign_jax.problem.score`."""

from __future__ import annotations

from collections import OrderedDict
from collections.abc import Sequence
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np

from ..design import DesignSpace
from ..precision import precise_jit
from .postures import HUMAN, ROBOT, HumanChoice, NeutralPostures

CACHE_SIZE = 64  # solved scenes kept, so toggling display options never re-solves


class SolvedPostures(NeutralPostures):
    """Solved lifting postures of robot and human holding the load at the chosen height.

    Designs are scored by :func:`codesign_jax.problem.score` from the problem's warm starts
    (the path of sweep rows), so a candidate shows the postures and numbers its row has when
    the solver settings match. One problem holds every human and the given heights; its
    first solve compiles the solver (minutes on a 2-core CPU), later candidates, heights
    and humans reuse it (a height not in ``heights`` gets a problem of its own). Torques and
    foot wrenches are the coupled statics of the solved scene (robot, human and load together).

    Args:
        design_space: the design space of the candidates.
        humans: the human selector's entries.
        heights: load heights (m) of the problem (the results' heights).
        restarts: solver restarts per problem (the best converged one is kept).
        seed: random seed of the restarts.
        settings: posture solver settings.
        effort: the human's effort model (the sweep's ``task.effort``).
    """

    solved = True

    def __init__(
        self,
        design_space: DesignSpace,
        humans: Sequence[HumanChoice],
        heights: Sequence[float] = (),
        restarts: int = 4,
        seed: int = 0,
        settings=None,
        effort: str = "torque",
    ) -> None:
        super().__init__(design_space, humans)
        self.effort = effort
        self.heights = tuple(float(h) for h in heights)
        self.restarts, self.seed = int(restarts), int(seed)
        self.settings = settings
        self._problems: dict[tuple, Any] = {}
        self._cache: OrderedDict[tuple, dict[str, Any]] = OrderedDict()

    def _problem(self, height: float):
        from ..optim.least_squares import SolverSettings
        from ..problem import make_problem

        heights = self.heights if height in self.heights else (height,)
        if heights not in self._problems:
            humans = [(c.label, self.human_model(i)) for i, c in enumerate(self.humans)]
            problem = make_problem(
                self.design_space,
                humans,
                heights=heights,
                load_masses=(float(np.sum(np.asarray(self.box.params.mass))),),
                settings=self.settings or SolverSettings(),
                restarts=self.restarts,
                seed=self.seed,
                effort=self.effort,
            )
            posture = problem.task.posture
            # Configurations and coupled statics of a solution, jitted once per problem (eager is far slower).
            post = precise_jit(lambda z, data: (posture.configurations(z, data.height), posture.statics(z, data)))
            self._problems[heights] = (problem, post)
        return self._problems[heights]

    def scores(self, design: np.ndarray, height: float):
        """(problem, :class:`~codesign_jax.problem.Scores` of one row) of ``design`` at the problem
        holding ``height``."""
        from ..problem import score_designs

        problem, _ = self._problem(float(height))
        return problem, score_designs(problem, {"design": (np.asarray(design, float), [])})["design"]

    def __call__(self, design: np.ndarray, height: float, human_index: int) -> dict[str, Any]:
        from ..tasks.lifting import PostureData

        key = (tuple(np.asarray(design, float).round(12)), float(height), int(human_index))
        if key in self._cache:
            self._cache.move_to_end(key)
            return self._cache[key]
        problem, post = self._problem(float(height))
        _, s = self.scores(design, height)
        i, n = problem.heights.index(float(height)), int(human_index)
        pick = lambda v: np.asarray(v)[0, i, n, 0]  # noqa: E731
        robot, human = self.robot_model(design), self.human_model(human_index)
        dtype = robot.params.mass.dtype
        load = jax.tree_util.tree_map(lambda x: x[0], problem.loads)
        data = PostureData(robot, human, load, jnp.asarray(height, dtype))
        qs, res = post(jnp.asarray(pick(s.z), dtype), data)
        out: dict[str, Any] = {
            "robot": np.asarray(qs["robot"]),
            "human": np.asarray(qs["human"]),
            "box": np.asarray(qs["load"]),
        }
        out["models"] = {"robot": robot, "human": human, "box": self.box}
        out["torques"] = {a: np.asarray(res.torques(a)) for a in ("robot", "human")}
        out["foot_wrenches"] = {
            spec.name: {
                sole: np.asarray(res.wrench(f"{spec.name}_{side}_foot"))
                for side, sole in zip(("left", "right"), spec.soles)
            }
            for spec in (ROBOT, HUMAN)
        }
        names = ("cost", "converged", "violation", "l5s1", "robot_torque_norm", "human_torque_norm")
        out["scores"] = {k: pick(getattr(s, k)).item() for k in names}
        converged = bool(pick(s.converged))
        cost, violation = float(pick(s.cost)), float(pick(s.violation))
        out["solved"] = converged
        out["label"] = (
            f"solved (cost {cost:.4g}, constraint violation {violation:.2g}, static residual {float(res.residual):.2g})"
            if converged
            else f"NOT converged: constraint violation {violation:.3g} (best of {self.restarts} restarts)"
        )
        self._cache[key] = out
        if len(self._cache) > CACHE_SIZE:
            self._cache.popitem(last=False)
        return out


def default_provider(
    design_space: DesignSpace, humans: Sequence[HumanChoice], heights: Sequence[float] = (), effort: str = "torque"
) -> tuple[Any, str]:
    """The default posture provider and its name: the lifting posture solver
    (:class:`SolvedPostures`, the human under ``effort``) run in the background, showing
    :class:`NeutralPostures` until each solve ends."""
    fallback = NeutralPostures(design_space, humans)
    solver = SolvedPostures(design_space, humans, heights, effort=effort)
    return Background(solver, fallback), "lifting posture solver"


class Background:
    """A provider that answers at once and solves in a worker thread.

    Until ``provider`` has answered for a (design, height, human), calls return
    ``fallback``'s answer labelled as such and start the solve; when it ends,
    ``on_ready()`` is called (the viewer refreshes its scene) and later calls
    return the solved answer. A solver exception is shown in the label.

    Args:
        provider: the slow provider (e.g. :class:`SolvedPostures`).
        fallback: a fast provider (e.g. :class:`~codesign_jax.viewer.postures.NeutralPostures`).
    """

    def __init__(self, provider, fallback) -> None:
        import threading
        from concurrent.futures import ThreadPoolExecutor

        self.provider, self.fallback = provider, fallback
        self.on_ready: Any = None
        self._done: dict[tuple, dict[str, Any]] = {}
        self._pending: dict[tuple, Any] = {}
        self._lock = threading.Lock()
        self._pool = ThreadPoolExecutor(max_workers=1, thread_name_prefix="codesign-postures")

    @staticmethod
    def _key(design, height, human_index) -> tuple:
        return (tuple(np.asarray(design, float).round(12)), float(height), int(human_index))

    def __call__(self, design: np.ndarray, height: float, human_index: int) -> dict[str, Any]:
        key = self._key(design, height, human_index)
        with self._lock:
            if key in self._done:
                return self._done[key]
            if key not in self._pending:
                self._pending[key] = self._pool.submit(
                    self._solve, key, np.array(design, float), float(height), int(human_index)
                )
        out = dict(self.fallback(design, height, human_index))
        out["label"] = f"solving in the background; meanwhile {out.get('label', 'fallback postures')}"
        out["solved"] = False
        return out

    def _solve(self, key, design, height, human_index) -> None:
        try:
            out = self.provider(design, height, human_index)
        except Exception as e:  # shown to the user instead of killing the worker
            out = dict(self.fallback(design, height, human_index))
            out["label"] = (
                f"posture solver failed ({type(e).__name__}: {e}); showing {out.get('label', 'fallback postures')}"
            )
            out["solved"] = False
        with self._lock:
            self._done[key] = out
            self._pending.pop(key, None)
        if self.on_ready is not None:
            self.on_ready()

    def wait(self, timeout: float | None = None) -> None:
        """Block until every started solve has finished (for scripts and tests)."""
        from concurrent.futures import wait

        with self._lock:
            futures = list(self._pending.values())
        wait(futures, timeout=timeout)

    def close(self) -> None:
        self._pool.shutdown(wait=False, cancel_futures=True)
