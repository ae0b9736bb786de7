"""``codesign bench collab`` continues a search that an earlier run of the same preset left in its folder."""

from __future__ import annotations

import dataclasses
import json

import numpy as np

from codesign_jax.bench import collab as B
from codesign_jax.collab.optimize import SearchState

IDENTITY = {"designs": ["original", "C"], "humans": ["subject 04"], "speeds": [0.1], "payloads": [0.0]}


def _state() -> SearchState:
    rng = np.random.default_rng(0)
    return SearchState(
        generation=3,
        key=np.array([1, 2**32 - 1], np.uint32),
        population=rng.uniform(size=(2, 4, 6)),
        fitness=np.array([[1.0, np.inf, 2.5, 3.0], [0.1, 0.2, 0.3, np.inf]]),
        history=rng.uniform(size=(2, 4)),
        evaluations=13,
        generation_s=(40.0, 1.5, 1.25, 1.5),
    )


def _write(path, preset, identity, state) -> None:
    rec = {"preset": dataclasses.asdict(preset), "state": state.to_json(), **identity}
    path.write_text(json.dumps(rec))


def test_saved_search_of_the_same_preset_is_continued_bit_for_bit(tmp_path):
    said = []
    state = _state()
    path = tmp_path / "collab_search.json"
    _write(path, B.QUICK, IDENTITY, state)
    got = B._saved_search(path, B.QUICK, IDENTITY, said.append)
    assert got is not None and got.generation == 3 and got.evaluations == 13
    assert got.key.dtype == np.uint32 and got.key.tolist() == [1, 2**32 - 1]
    for name in ("population", "fitness", "history"):
        np.testing.assert_array_equal(getattr(got, name), getattr(state, name))
    assert got.generation_s == state.generation_s and "after generation 3" in said[-1]


def test_another_search_or_a_damaged_file_starts_afresh(tmp_path):
    said = []
    path = tmp_path / "collab_search.json"
    assert B._saved_search(path, B.QUICK, IDENTITY, said.append) is None and not said  # nothing saved: silent
    _write(path, B.GPU, IDENTITY, _state())  # another preset
    assert B._saved_search(path, B.QUICK, IDENTITY, said.append) is None and "another search" in said[-1]
    _write(path, B.QUICK, {**IDENTITY, "humans": ["subject 05"]}, _state())  # other humans
    assert B._saved_search(path, B.QUICK, IDENTITY, said.append) is None and "another search" in said[-1]
    path.write_text('{"state": ')  # cut mid-write
    assert B._saved_search(path, B.QUICK, IDENTITY, said.append) is None and "unreadable" in said[-1]
