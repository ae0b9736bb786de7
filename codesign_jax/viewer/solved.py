"""Posture provider backed by the lifting posture solver (:func:`codesign_jax.tasks.lifting.solve_postures`)."""

from __future__ import annotations

from collections import OrderedDict
from collections.abc import Sequence
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np

from ..design import DesignSpace
from .postures import HUMAN, ROBOT, HumanChoice, NeutralPostures

CACHE_SIZE = 64  # solved scenes kept, so toggling display options never re-solves


class SolvedPostures(NeutralPostures):
    """Solved lifting postures of robot and human holding the load at the chosen height.

    The first solve of a topology compiles the solver (minutes on a 2-core CPU);
    later candidates, heights and humans reuse it. Torques and foot wrenches are
    the coupled statics of the solved scene (robot, human and load together).

    Args:
        design_space: the design space of the candidates.
        humans: the human selector's entries.
        restarts: solver restarts per problem (the best converged one is kept).
        seed: random seed of the restarts.
    """

    solved = True

    def __init__(
        self, design_space: DesignSpace, humans: Sequence[HumanChoice], restarts: int = 4, seed: int = 0
    ) -> None:
        super().__init__(design_space, humans)
        self.restarts, self.seed = int(restarts), int(seed)
        self._tasks: dict[Any, Any] = {}
        self._cache: OrderedDict[tuple, dict[str, Any]] = OrderedDict()

    def _task(self, robot, human):
        from ..tasks.lifting import lifting_task

        key = (robot.topology, human.topology)
        if key not in self._tasks:  # tasks hash by identity: one per topology pair keeps one compiled solver
            task = lifting_task(robot, human, self.box)
            # Configurations and coupled statics of a solution, jitted once per task (eager is far slower).
            post = jax.jit(lambda z, data: (task.configurations(z, data.height), task.statics(z, data)))
            self._tasks[key] = (task, post)
        return self._tasks[key]

    def __call__(self, design: np.ndarray, height: float, human_index: int) -> dict[str, Any]:
        from ..tasks.lifting import PostureData, solve_postures_jit

        key = (tuple(np.asarray(design, float).round(12)), float(height), int(human_index))
        if key in self._cache:
            self._cache.move_to_end(key)
            return self._cache[key]
        robot, human = self.robot_model(design), self.human_model(human_index)
        task, post = self._task(robot, human)
        dtype = robot.params.mass.dtype
        data = PostureData(robot, human, self.box, jnp.asarray(height, dtype))
        sol = solve_postures_jit(task, data, jax.random.PRNGKey(self.seed), restarts=self.restarts)
        qs, res = post(sol.z, data)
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
        converged = bool(sol.converged)
        out["solved"] = converged
        out["label"] = (
            f"solved (cost {float(sol.cost):.4g}, constraint violation {float(sol.violation):.2g}, static residual {float(res.residual):.2g})"
            if converged
            else f"NOT converged: constraint violation {float(sol.violation):.3g} (best of {self.restarts} restarts)"
        )
        self._cache[key] = out
        if len(self._cache) > CACHE_SIZE:
            self._cache.popitem(last=False)
        return out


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
