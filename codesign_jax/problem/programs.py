"""Compiled programs of a problem, kept beside it: an explicit cache keyed by the problem's identity.

A :class:`~codesign_jax.problem.Problem` is frozen and compared by identity; the programs
built for it (jitted scoring of fixed models, the fitness of a search) live here, in a
:class:`ProgramCache` that drops them with the problem, never written into the problem.
"""

from __future__ import annotations

import weakref
from collections.abc import Callable, Hashable
from typing import Any


class ProgramCache:
    """``{problem: {key: program}}``, each entry built once and gone when its problem is."""

    def __init__(self) -> None:
        self._by_problem: weakref.WeakKeyDictionary[Any, dict[Hashable, Any]] = weakref.WeakKeyDictionary()

    def get(self, problem, key: Hashable, build: Callable[[], Any]) -> Any:
        """The program ``key`` of ``problem``, ``build()`` on the first request."""
        programs = self._by_problem.setdefault(problem, {})
        if key not in programs:
            programs[key] = build()
        return programs[key]

    def __len__(self) -> int:
        return sum(len(p) for p in self._by_problem.values())


#: The programs of problems built by the problem layer's consumers (fixed models, search fitness).
PROGRAMS = ProgramCache()

__all__ = ["PROGRAMS", "ProgramCache"]
