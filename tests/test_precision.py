"""Full float32 precision: every matrix product of the scoring programs is HIGHEST, read from the
lowered programs (a GPU would otherwise run float32 products as TF32), and no scoring module
jits a program past :mod:`codesign_jax.precision`."""

from __future__ import annotations

import re
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from configs import lifting_toml

from codesign_jax.config import loads_config
from codesign_jax.precision import count_products, precise_jit, reduced_precision_products

CONFIG = lifting_toml(
    name="precision", precision="float32", n=2, outer_iterations=2, inner_iterations=2, tol=None, broyden=True
)
PACKAGE = Path(__file__).resolve().parents[1] / "codesign_jax"
# Programs with no matrix product of the scoring path: MJX physics (walking, collaboration
# rollouts), the genetic operators, and the benchmarks' own reference timings.
UNSCORED = ("walking/", "collab/sim.py", "optim/genetic.py", "bench/", "precision.py")


def _f32(x):
    return jax.ShapeDtypeStruct(x.shape, jnp.float32 if x.dtype.kind == "f" else x.dtype)


def test_the_check_can_fail():
    """The default precision is what the check flags; precise_jit's is not."""
    a = jax.ShapeDtypeStruct((3, 3), jnp.float32)
    plain = jax.jit(lambda x: x @ x).lower(a).as_text()
    assert len(reduced_precision_products(plain)) == 1
    assert reduced_precision_products(precise_jit(lambda x: x @ x).lower(a).as_text()) == []


@pytest.fixture(scope="module")
def problem(tmp_path_factory):
    from codesign_jax.problem import build_problem

    cfg = loads_config(CONFIG.format(out=tmp_path_factory.mktemp("prec")))
    return cfg, build_problem(cfg)


def _assert_full(text: str, what: str):
    assert count_products(text) > 0, f"{what}: no matrix product found (the check would hold by construction)"
    bad = reduced_precision_products(text)
    assert not bad, f"{what}: {len(bad)} products below full precision, e.g. {bad[0][:160]}"


def test_scoring_program_is_full_precision(problem):
    from codesign_jax.problem.core import scoring_program

    _, p = problem
    H, N, L = p.shape
    B = 2
    args = (
        jax.ShapeDtypeStruct((B, p.space.size), jnp.float32),
        jax.ShapeDtypeStruct((B,), jnp.int32),
        jax.ShapeDtypeStruct((B, H, N, L, p.task.posture.size), jnp.float32),
    )
    _assert_full(scoring_program(p, 1, True).lower(*args).as_text(), "scoring program")


def test_sweep_and_fitness_programs_are_full_precision(problem):
    from codesign_jax.problem import score
    from codesign_jax.search import fitness_program
    from codesign_jax.sweep.engine import evaluation_program
    from codesign_jax.sweep.evaluators import make_evaluator

    cfg, p = problem
    ev = make_evaluator(cfg)
    spec = jax.ShapeDtypeStruct((2, len(ev.design_names)), jnp.float32)
    _assert_full(evaluation_program(ev).lower(spec).as_text(), "sweep lifting evaluator")
    s = score(p, np.ones((1, p.space.size)))
    text = fitness_program(p).lower(jax.tree_util.tree_map(lambda x: _f32(np.asarray(x)), s)).as_text()
    assert reduced_precision_products(text) == []


def test_no_scoring_module_jits_past_full_precision():
    """Every ``jax.jit`` of the package outside the modules without scoring products goes through
    ``precise_jit`` (a new program that forgets it fails here, on the CPU)."""
    found = []
    for path in PACKAGE.rglob("*.py"):
        rel = path.relative_to(PACKAGE).as_posix()
        if rel.startswith(UNSCORED):
            continue
        for i, line in enumerate(path.read_text().splitlines(), 1):
            if re.search(r"\bjax\.jit\b", line) and not line.lstrip().startswith(("#", '"', "'")) and "``" not in line:
                found.append(f"{rel}:{i}: {line.strip()}")
    assert not found, "\n".join(found)
