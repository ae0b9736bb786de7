"""The package's named choices, one registry each: effort models, search methods, design spaces, task kinds.

Each registry maps a name to one line saying what it is. The configuration reader, the
command line's choices and help, and the docs (``tests/test_choices.py`` checks that each
page names every choice) all read these, so a choice is added in one place.
"""

from __future__ import annotations

#: Human effort models (how the modelled person picks a posture; codesign_jax.tasks.effort, docs/ergonomics.md).
EFFORT_MODELS = {
    "torque": "sum tau^2 over the human's joints (the paper's)",
    "strength": "sum (tau / tau_max)^2, joint strengths scaled to the subject",
    "discomfort": "strength plus the deviation from the neutral posture",
}

#: Design search methods of ``codesign optimize`` (codesign_jax.search).
SEARCH_METHODS = {
    "genetic": "a genetic search within the design bounds, postures warm-started",
    "gradient": "design and postures solved jointly from the original design",
    "hybrid": "the genetic search, then the gradient refinement of its best; the better is kept",
}

#: Design spaces of ``[design] space`` (codesign_jax.problem.builders.design_space).
DESIGN_SPACES = {
    "stickbot": "the paper's 8 symmetric length multipliers (and densities) of the default iCub3-like robot",
}

#: Task kinds of ``[task] kind`` and what runs each: a sweep evaluator (codesign_jax.sweep; a kind
#: registered with ``codesign_jax.sweep.register_evaluator`` is added here) or a command.
TASK_KINDS = {
    "screen": "sweep evaluator: robot properties at the zero posture, no posture solve",
    "lifting": "sweep evaluator: the lifting postures solved per design (codesign sweep, codesign optimize)",
    "ergonomics": "no sweep evaluator: the human-only L5-S1 profile of codesign ergonomics",
}

__all__ = ["DESIGN_SPACES", "EFFORT_MODELS", "SEARCH_METHODS", "TASK_KINDS"]
