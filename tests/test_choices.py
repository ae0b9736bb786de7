"""One registry per named choice (codesign_jax.choices): the configuration, the command line and the docs read it."""

from __future__ import annotations

import argparse
import re
from pathlib import Path

import pytest

from codesign_jax import choices
from codesign_jax.errors import ConfigError

DOCS = Path(__file__).resolve().parents[1] / "docs"


def _option_choices(command: str, option: str) -> tuple[str, ...]:
    from codesign_jax.cli import build_parser

    sub = next(a for a in build_parser()._actions if isinstance(a, argparse._SubParsersAction))
    action = next(a for a in sub.choices[command]._actions if option in a.option_strings)
    return tuple(action.choices or ())


@pytest.mark.parametrize(
    "registry, page",
    [
        (choices.EFFORT_MODELS, "ergonomics.md"),
        (choices.SEARCH_METHODS, "cli.md"),
        (choices.DESIGN_SPACES, "sweeps.md"),
        (choices.TASK_KINDS, "sweeps.md"),
    ],
)
def test_docs_name_every_choice(registry, page):
    text = (DOCS / page).read_text()
    named = lambda name: re.search(rf"(`|\"|--method ){re.escape(name)}(`|\")", text)  # noqa: E731
    missing = [name for name in registry if not named(name)]
    assert not missing, f"docs/{page} does not name {missing}"


def test_readers_take_their_choices_from_the_registries():
    from codesign_jax.config import EFFORT_MODELS, ERGONOMICS_CHOICES, design_space_names
    from codesign_jax.search import METHODS
    from codesign_jax.tasks.effort import EFFORT_MODELS as TASK_EFFORTS

    efforts = tuple(choices.EFFORT_MODELS)
    assert EFFORT_MODELS == ERGONOMICS_CHOICES["effort"] == TASK_EFFORTS == efforts
    assert _option_choices("hardware", "--effort") == _option_choices("ergonomics", "--effort") == efforts
    assert METHODS == tuple(choices.SEARCH_METHODS)
    for space in choices.DESIGN_SPACES:
        assert design_space_names(space)
    with pytest.raises(ConfigError, match="known: stickbot"):
        design_space_names("elsewhere")


def test_task_kinds_with_an_evaluator_run_and_the_others_are_refused_by_the_sweep(tmp_path):
    from codesign_jax.config import loads_config
    from codesign_jax.sweep import registered_kinds

    for kind, what in choices.TASK_KINDS.items():
        assert (kind in registered_kinds()) == what.startswith("sweep evaluator"), kind
    text = (
        '[run]\nname = "k"\n[design]\nparameters = []\n[sampler]\nkind = "grid"\n[humans]\ngenerated = [4]\n'
        '[task]\nkind = "ergonomics"\nheights = [1.0]\n'
    )
    assert loads_config(text).task.kind == "ergonomics"  # codesign ergonomics reads it
    with pytest.raises(
        ConfigError,
        match=r"task.kind: 'ergonomics' .* is not a kind this command runs \(it runs: lifting, screen\) \(line 10\)",
    ):
        loads_config(text, kinds=registered_kinds())
    with pytest.raises(ConfigError, match="task.kind: must be one of screen, lifting, ergonomics, got 'walking'"):
        loads_config(text.replace('"ergonomics"', '"walking"'))
