"""Posture provider backed by the lifting posture solver: the sweep's own problem, through :func:`codesign_jax.problem.score`."""

from __future__ import annotations

import dataclasses
from collections import OrderedDict
from collections.abc import Sequence
from typing import Any

import jax.numpy as jnp
import numpy as np

from ..config import SweepConfig
from ..model import index_model
from ..precision import precise_jit
from .postures import HUMAN, ROBOT, HumanChoice, NeutralPostures

CACHE_SIZE = 64  # solved scenes kept, so toggling display options never re-solves
#: Scores of a posture problem shown in the posture panel (those of :class:`~codesign_jax.problem.Scores`).
SHOWN_SCORES = ("cost", "converged", "violation", "l5s1", "robot_torque_norm", "human_torque_norm")


class SolvedPostures(NeutralPostures):
    """Solved lifting postures of robot and human holding the load at the chosen height.

    The problem is the sweep's, built by :func:`codesign_jax.problem.build_problem` from its
    configuration (:func:`~codesign_jax.viewer.postures.humans_from_config`: the sweep's humans,
    heights, load masses, weights, effort model, restarts, seed and solver settings), and a
    candidate is scored by :func:`codesign_jax.problem.score` from the problem's warm starts,
    the path of a sweep row: the panel shows the numbers of the candidate's row. Its first
    solve compiles the solver (minutes on a 2-core CPU); later candidates, heights and humans
    reuse it (a height not in the configuration gets a problem of its own). Torques and foot
    wrenches are the coupled statics of the solved scene (robot, human and load together).

    Args:
        config: the viewer's lifting configuration (:func:`~codesign_jax.viewer.postures.humans_from_config`).
        humans: the human selector's entries, one per human of ``config``.
        reference_dir: where the reference subjects are read from (default: the usual search).
    """

    solved = True

    def __init__(self, config: SweepConfig, humans: Sequence[HumanChoice], reference_dir=None) -> None:
        from ..problem.builders import design_space

        super().__init__(design_space(config.design, config.run.precision), humans)
        self.config = config
        self.reference_dir = reference_dir
        self.heights = tuple(float(h) for h in config.task.heights)
        self._problems: dict[tuple, Any] = {}
        self._cache: OrderedDict[tuple, dict[str, Any]] = OrderedDict()

    @property
    def effort(self) -> str:
        return self.config.task.effort

    def problem(self, height: float):
        """(problem, jitted configurations-and-statics of a solution) of the problem holding ``height``."""
        from ..problem import build_problem

        heights = self.heights if height in self.heights else (height,)
        if heights not in self._problems:
            config = self.config
            if heights != self.heights:
                config = dataclasses.replace(config, task=dataclasses.replace(config.task, heights=heights))
            problem = build_problem(config, reference_dir=self.reference_dir)
            posture = problem.task.posture
            # Configurations and coupled statics of a solution, jitted once per problem (eager is far slower).
            post = precise_jit(lambda z, data: (posture.configurations(z, data.height), posture.statics(z, data)))
            self._problems[heights] = (problem, post)
        return self._problems[heights]

    def scores(self, design: np.ndarray, height: float):
        """(problem, :class:`~codesign_jax.problem.Scores` of one row) of ``design`` at the problem
        holding ``height``."""
        from ..problem import score_designs

        problem, _ = self.problem(float(height))
        design = np.asarray(design, float)
        assert design.shape == (problem.space.size,), f"a design vector ({problem.space.size},), got {design.shape}"
        s = score_designs(problem, {"design": (design, [])})["design"]
        assert np.shape(s.z)[:4] == (1, *problem.shape), np.shape(s.z)
        return problem, s

    def __call__(self, design: np.ndarray, height: float, human_index: int) -> dict[str, Any]:
        from ..tasks.lifting import PostureData

        key = (tuple(np.asarray(design, float).round(12)), float(height), int(human_index))
        if key in self._cache:
            self._cache.move_to_end(key)
            return self._cache[key]
        problem, post = self.problem(float(height))
        _, s = self.scores(design, height)
        i, n = problem.heights.index(float(height)), int(human_index)

        def pick(v):  # this height and human, the first load mass
            return np.asarray(v)[0, i, n, 0]

        robot = self.robot_model(design)
        human, load = index_model(problem.humans, n), index_model(problem.loads, 0)
        data = PostureData(robot, human, load, jnp.asarray(height, problem.dtype))
        qs, res = post(jnp.asarray(pick(s.z), problem.dtype), data)
        out: dict[str, Any] = {
            "robot": np.asarray(qs["robot"]),
            "human": np.asarray(qs["human"]),
            "box": np.asarray(qs["load"]),
        }
        out["models"] = {"robot": robot, "human": human, "box": load}
        out["torques"] = {a: np.asarray(res.torques(a)) for a in ("robot", "human")}
        out["foot_wrenches"] = {
            spec.name: {
                sole: np.asarray(res.wrench(f"{spec.name}_{side}_foot"))
                for side, sole in zip(("left", "right"), spec.soles)
            }
            for spec in (ROBOT, HUMAN)
        }
        out["scores"] = {k: pick(getattr(s, k)).item() for k in SHOWN_SCORES}
        converged = bool(pick(s.converged))
        cost, violation = float(pick(s.cost)), float(pick(s.violation))
        out["solved"] = converged
        out["label"] = (
            f"solved (cost {cost:.4g}, constraint violation {violation:.2g}, static residual {float(res.residual):.2g})"
            if converged
            else f"NOT converged: constraint violation {violation:.3g} (best of {problem.restarts} restarts)"
        )
        self._cache[key] = out
        if len(self._cache) > CACHE_SIZE:
            self._cache.popitem(last=False)
        return out


def default_provider(config: SweepConfig, humans: Sequence[HumanChoice], reference_dir=None) -> tuple[Any, str]:
    """The default posture provider and its name: the lifting posture solver of the viewer's
    configuration (:class:`SolvedPostures`) run in the background, showing
    :class:`NeutralPostures` until each solve ends."""
    solver = SolvedPostures(config, humans, reference_dir)
    fallback = NeutralPostures(solver.design_space, humans)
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
