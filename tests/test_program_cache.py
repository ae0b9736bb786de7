"""The problem's program cache: each entry built once, on first use."""

from __future__ import annotations

from codesign_jax.problem.core import ProgramCache


def test_each_entry_is_built_once_on_first_use():
    cache, built = ProgramCache(), []

    def build():
        built.append(len(built))
        return f"program {len(built)}"

    assert "scoring" not in cache
    assert cache.get("scoring", build) == "program 1"
    assert cache.get("scoring", build) == "program 1"  # kept: not built again
    assert "scoring" in cache and built == [0]
    assert cache.get(("other", 2), build) == "program 2" and built == [0, 1]
