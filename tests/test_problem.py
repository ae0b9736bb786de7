"""The problem layer: one scoring path behind the sweep, the search, the paper pipeline and the viewer;
aggregation; compile once."""

from __future__ import annotations

import contextlib

import jax
import numpy as np
import pytest

from codesign_jax.config import load_config
from codesign_jax.errors import ConfigError
from codesign_jax.optim.least_squares import SolverSettings
from codesign_jax.problem import aggregate, build_problem, reduce, score, score_designs, warm_starts

CONFIG = """
[run]
name = "entry-points"
output = "{out}"
precision = "float64"
seed = 3
[design]
parameters = ["upper_arm", "forearm", "thigh", "shin", "root_link", "torso_1", "torso_2", "chest"]
[sampler]
kind = "uniform"
n = 2
[humans]
generated = [4]
[task]
kind = "lifting"
heights = [0.8, 1.0]
load_masses = [5.0]
aggregation = "mean"
[solver]
outer_iterations = 8
inner_iterations = 10
restarts = 1
tol = 1e-4
"""
DESIGN = np.array([1.1, 0.95, 1.05, 1.0, 1.0, 1.05, 1.0, 0.95])


@contextlib.contextmanager
def lowerings():
    """Count the programs JAX lowers (traces to MLIR) inside the block: a compiled program
    reused from JAX's in-memory cache lowers nothing, a fresh jit wrapper or a changed
    static argument lowers again (a persistent-cache hit too)."""
    events: list[str] = []

    def listen(name, duration, **kwargs):
        if name == "/jax/core/compile/jaxpr_to_mlir_module_duration":
            events.append(name)

    jax.monitoring.register_event_duration_secs_listener(listen)
    try:
        yield events
    finally:
        from jax._src import monitoring

        monitoring.unregister_event_duration_listener(listen)


@pytest.fixture(scope="module")
def config(tmp_path_factory):
    path = tmp_path_factory.mktemp("cfg") / "c.toml"
    path.write_text(CONFIG.format(out=str(path.parent / "results")))
    return load_config(path)


@pytest.fixture(scope="module")
def problem(config):
    return build_problem(config)


@pytest.fixture(scope="module")
def searched(problem):
    """The search's score of DESIGN (codesign optimize scores every design this way)."""
    return score_designs(problem, {"d": (DESIGN, [warm_starts(problem)])})["d"]


def test_scores_have_the_documented_shapes(problem, searched):
    H, N, L = problem.shape
    assert (H, N, L) == (2, 1, 1)
    for name in ("cost", "paper_cost", "converged", "violation", "l5s1", "robot_torque_norm", "human_torque_norm"):
        assert getattr(searched, name).shape == (1, H, N, L), name
    assert searched.z.shape[:4] == (1, H, N, L) and searched.z_com0.shape == (1,)
    assert np.all(searched.converged), "the test design must solve at both heights"
    # the paper's cost per problem from the torque norms (no requirement: equal to the solver's cost)
    w = problem.weights
    paper = w.robot * searched.robot_torque_norm**2 + w.human * searched.human_torque_norm**2
    np.testing.assert_allclose(searched.paper_cost, paper, rtol=1e-12)
    np.testing.assert_allclose(searched.cost, paper, rtol=1e-6)


def test_z_com0_and_mass_against_the_model(problem, searched):
    from codesign_jax.kinematics import center_of_mass, forward_kinematics

    model = problem.space.apply_model(DESIGN)
    kin = forward_kinematics(model, model.neutral())
    z = float(center_of_mass(model, kin)[2] - kin.p[model.topology.link_index("l_sole"), 2])
    assert searched.z_com0[0] == pytest.approx(z, rel=1e-12)
    assert searched.robot_mass[0] == pytest.approx(float(np.sum(model.params.mass)), rel=1e-12)
    assert searched.com_cost[0] == pytest.approx(problem.weights.com / z**2, rel=1e-12)


def test_four_entry_points_give_the_same_numbers(config, problem, searched, tmp_path):
    """One design, one configuration: the sweep row, the search's score, the paper pipeline's
    row and the viewer's panel agree (the viewer builds its problem from the results folder's
    metadata, as ``codesign view`` does)."""
    import json

    import pandas as pd

    from codesign_jax.paper import paper_problem, score_rows
    from codesign_jax.sweep import make_evaluator
    from codesign_jax.viewer.postures import humans_from_config
    from codesign_jax.viewer.results import Results
    from codesign_jax.viewer.solved import SolvedPostures

    heights = tuple(config.task.heights)
    # 1. the sweep's lifting evaluator
    ev = make_evaluator(config)
    row = {k: np.asarray(v)[0] for k, v in jax.jit(ev.fn)(jax.numpy.asarray(DESIGN[None])).items()}
    # 2. the search (codesign optimize)
    agg = {k: np.asarray(v)[0] for k, v in aggregate(searched, problem.aggregation).items()}
    # 3. the paper pipeline's evaluation (codesign hardware), on the configuration
    paper = score_rows(paper_problem(config), {"d": (DESIGN, [])})["d"]
    # 4. the viewer's panel of the row, from a results folder holding it
    folder = tmp_path / "results"
    folder.mkdir()
    pd.DataFrame({n: [v] for n, v in zip(problem.space.names, DESIGN)}).to_parquet(folder / "candidates.parquet")
    (folder / "metadata.json").write_text(json.dumps({"config": config.to_dict()}))
    results = Results(folder, problem.space.names, problem.space.default)
    viewer = SolvedPostures(*humans_from_config(results.config))
    shown = [viewer(results.designs[0], h, 0) for h in heights]

    assert row["feasible"] and agg["feasible"] and all(paper["converged"]) and all(v["solved"] for v in shown)
    rel = dict(rtol=1e-9)
    np.testing.assert_allclose(row["cost"], agg["cost"], **rel)
    np.testing.assert_allclose(row["cost"], paper["cost"], **rel)
    l5 = np.abs(row["l5s1_torque"][:, 0])  # (H,) the sweep's per-height |L5-S1|
    np.testing.assert_allclose(l5, np.abs(searched.l5s1[0, :, 0, 0]), **rel)
    np.testing.assert_allclose(l5, np.abs(paper["l5s1"]), **rel)
    np.testing.assert_allclose(l5, [abs(v["scores"]["l5s1"]) for v in shown], **rel)
    rt = row["robot_torque"][:, 0]
    np.testing.assert_allclose(rt, paper["robot_torque_norm"], **rel)
    np.testing.assert_allclose(rt, [v["scores"]["robot_torque_norm"] for v in shown], **rel)
    np.testing.assert_allclose(row["z_com0"], paper["z_com0"], **rel)
    np.testing.assert_allclose(row["robot_mass"], paper["robot_mass"], **rel)
    np.testing.assert_allclose(row["robot_height"], paper["robot_height"], **rel)
    # the viewer's torques come from a second, refined statics evaluation at the solved posture
    i = viewer.human_model(0).topology.dof_index("jL5S1_roty")
    for v in shown:
        assert v["torques"]["human"][i] == pytest.approx(v["scores"]["l5s1"], abs=1e-6)


def test_aggregate_reductions_by_hand(problem):
    """aggregate's fitness and torque metrics against explicit loops over a hand-made score."""
    from codesign_jax.problem import Scores

    rng = np.random.default_rng(0)
    B, H, N, L = 2, 3, 2, 2
    cost = rng.uniform(1, 2, (B, H, N, L))
    conv = np.ones((B, H, N, L), bool)
    conv[1, 2, 1, 0] = False
    viol = np.where(conv, 0.0, 0.5)
    l5 = rng.normal(size=(B, H, N, L))
    s = Scores(
        design=np.zeros((B, 1)),
        cost=cost,
        paper_cost=cost,
        converged=conv,
        violation=viol,
        l5s1=l5,
        robot_torque_norm=cost,
        human_torque_norm=cost,
        restarts_converged=conv.astype(int),
        hand_gap=np.where(conv, 0.0, 0.5),  # the failed problem's hands 0.5 m off: out of reach
        z=np.zeros((B, H, N, L, 1)),
        z_com0=np.array([0.5, 0.6]),
        com_cost=np.array([4.0, 1 / 0.36]),
        robot_mass=np.zeros(B),
        robot_height=np.zeros(B),
    )
    from codesign_jax.problem import Aggregation

    a = aggregate(s, Aggregation(humans="worst", heights="mean"))
    for b in range(B):
        fit = s.com_cost[b]
        for h in range(H):
            fit += max(
                max(cost[b, h, n, m] + (0 if conv[b, h, n, m] else 1e6 * 1.5) for m in range(L)) for n in range(N)
            )
        assert float(a["fitness"][b]) == pytest.approx(fit, rel=1e-12)
    assert bool(a["feasible"][0]) and not bool(a["feasible"][1]) and np.isinf(a["cost"][1])
    assert np.asarray(a["unreachable"]).tolist() == [False, True] and not np.asarray(a["solver_failed"]).any()
    assert np.argwhere(np.asarray(a["unreachable_hn"])).tolist() == [[1, 2, 1]]
    l5_0 = np.mean([max(max(abs(l5[0, h, n, m]) for m in range(L)) for n in range(N)) for h in range(H)])
    assert float(a["l5s1"][0]) == pytest.approx(l5_0, rel=1e-12) and np.isnan(a["l5s1"][1])
    assert np.isnan(a["l5s1_hn"][1, 2, 1]) and np.isfinite(a["l5s1_hn"][1, 2, 0])
    np.testing.assert_allclose(reduce(cost, {"loads": "best"}), cost.min(-1))
    np.testing.assert_allclose(reduce(cost, {"heights": "sum", "humans": "mean"}), cost.mean(-2).sum(-2))
    with pytest.raises(ConfigError, match="unknown axes"):
        reduce(cost, {"designs": "mean"})
    with pytest.raises(ConfigError, match="unknown reduction"):
        Aggregation(humans="median")


def test_score_compiles_once(problem):
    warm = warm_starts(problem)
    designs = np.stack([DESIGN, np.ones(8)])
    score(problem, designs, warm)
    with lowerings() as events:
        again = score(problem, designs * 1.01, warm)
    assert events == [] and again.cost.shape[0] == 2


def test_genetic_fitness_compiles_once(problem):
    """The GA fitness runs score's compiled program (one design here: the batch of 1 that
    optimize_hardware's scoring uses too) and equals aggregate's fitness of score."""
    from codesign_jax.search import fitness_function

    warm = warm_starts(problem)
    pop = DESIGN[None]
    first = np.asarray(fitness_function(problem, warm)(pop))
    with lowerings() as events:
        second = np.asarray(fitness_function(problem, warm)(pop * 1.01))
    assert events == []
    from codesign_jax.problem.core import scoring_program

    program = scoring_program(problem, problem.restarts, True)
    size = program._cache_size()
    scored = score(problem, pop, warm)  # the same compiled program (only its eager input conversions differ)
    assert program._cache_size() == size
    assert first[0] == pytest.approx(float(aggregate(scored, problem.aggregation)["fitness"][0]), rel=1e-12)
    assert second[0] != first[0]


def test_optimize_hardware_compiles_once(problem):
    from codesign_jax.problem.joint import optimize_hardware

    settings = SolverSettings(outer_iterations=2, inner_iterations=3)
    optimize_hardware(problem, starts=warm_starts(problem), joint_settings=settings)
    with lowerings() as events:
        res = optimize_hardware(problem, DESIGN, starts=warm_starts(problem), joint_settings=settings)
    assert events == [] and res.scores.z.shape[:4] == (1, *problem.shape)


def test_bad_inputs_are_named(problem):
    with pytest.raises(ConfigError, match="expected 8 parameters"):
        score(problem, np.ones(3))
    with pytest.raises(ConfigError, match="starts: expected shape"):
        score(problem, np.ones(8), np.zeros((3, 1, 1, 4)))
