"""Smoke test of ``codesign bench dynamics``: its core runs at batch 2 and its README block is well formed."""

from __future__ import annotations

import jax
import numpy as np
from conftest import REFERENCE

from codesign_jax.bench import dynamics as bench

POINTS = (("robot", "gravity", "float32"), ("designs", "mass_matrix", "float64"), ("human", "fk_jacobians", "float64"))


def test_dynamics_core_runs_at_batch_2(tmp_path):
    x64 = bool(jax.config.jax_enable_x64)
    payload = bench.run(batches=(2,), ref=REFERENCE, repeats=1, min_time=0.0, points=POINTS, log=lambda _: None)
    assert bool(jax.config.jax_enable_x64) == x64  # the precision switch is restored
    done = {(r["case"], r["quantity"], r["dtype"]) for r in payload["records"] if "evals_per_s" in r}
    expected = set(POINTS) if (REFERENCE / "human").is_dir() else set(POINTS[:2])
    assert done == expected
    for r in payload["records"]:
        assert r["evals_per_s"] > 0 and r["compile_s"] > 0 and np.isfinite(r["ratio_to_pinocchio"])
    for ref in payload["pinocchio"].values():
        assert ref["gravity_max_abs_error"] < 1e-9  # our g(q) agrees with pinocchio's in float64
        assert all(v > 0 for v in ref["loop"].values())

    readme = tmp_path / "README.md"
    readme.write_text("# Benchmarks\n\n<!-- other:start -->\nkept\n<!-- other:end -->\n")
    payload.update(device="test", jax=jax.__version__, time="now")
    bench.write_readme_section(readme, bench.markdown([payload]))
    bench.write_readme_section(readme, bench.markdown([payload]))  # rewrites its block only
    text = readme.read_text()
    assert text.count(bench.MARK_START) == 1 and "kept" in text and "| robot | gravity | float32 |" in text


def test_design_split_is_designs_times_configurations():
    for batch in bench.BATCHES:
        n_designs, n_configs = bench.design_split(batch)
        assert n_designs * n_configs == batch
