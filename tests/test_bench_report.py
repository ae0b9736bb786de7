"""The benchmark report and its hygiene: README rendered from JSON, targets apart, smoke runs in a scratch folder."""

from __future__ import annotations

import json

import jax
import jax.numpy as jnp
import pytest

from codesign_jax.bench import _roofline, _targets, report


def _write(folder, name, payload):
    (folder / name).write_text(json.dumps({"device": "dev", "jax": "x", "time": "2026-01-01T00:00:00Z", **payload}))


def test_cost_analysis_counts_a_matrix_product_as_2n3_flops():
    n = 64
    compiled = jax.jit(lambda a, b: a @ b).lower(jnp.ones((n, n)), jnp.ones((n, n))).compile()
    c = _roofline.cost(compiled)
    assert c["flops"] == pytest.approx(2 * n**3, rel=0.01)
    # bytes: at least the two operands and the result once each
    assert c["bytes"] >= 3 * n * n * 4
    b = _roofline.bound(2.0e3, 1.0e3, {"flops_per_s": 1.0e9, "bytes_per_s": 1.0e9})
    assert b == {"bound_evals_per_s": 5.0e5, "bound_by": "flops"}


def test_gpu_rows_not_run_read_not_measured_and_are_never_judged(tmp_path):
    # a GPU genetic search cut short: no verdict, whatever the per-generation time
    _write(tmp_path, "genetic_gpu.json", {"platform": "gpu", "genetic": {"population": 1024, "generations_run": 3,
           "compile_s": 10.0, "run_s": 4.0, "per_generation_s": 1.0, "warm_start_s": 1.0, "humans": 8, "heights": 4}})  # fmt: skip
    _write(tmp_path, "statics_gpu.json", {"platform": "gpu", "source": "codesign bench gpu", "rows": [],
           "not_measured": [{"method": "nlambda", "batch": 256, "why": "time budget"}]})  # fmt: skip
    text = report.render(tmp_path)
    assert "The 100-generation figure: not measured" in text
    assert "| nlambda | float32 | 256 | not measured (time budget)" in text
    assert "No accelerator run of `codesign bench gpu` in this folder" in text
    assert "genetic_1024x100_s" not in text
    assert _targets.genetic(
        {"population": 1024, "generations_run": 100, "compile_s": 100.0, "run_s": 400.0}, "gpu"
    ) == {"genetic_1024x100_s": {"value": 500.0, "limit": 600.0, "pass": True}}


def test_statics_agreement_with_the_cpu_is_rendered_and_a_skipped_one_reads_not_measured(tmp_path):
    agreement = {"reference": "float64 N_Lambda (SVD pseudo-inverses) on the CPU, same inputs", "count": 64,
                 "fast_float32": {"rel_median": 2.5e-6, "rel_max": 4.0e-5}}  # fmt: skip
    _write(tmp_path, "statics_gpu.json", {"platform": "gpu", "source": "codesign bench gpu", "rows": [],
           "agreement": agreement, "not_measured": [{"method": "agreement with the CPU", "why": "time budget"}]})  # fmt: skip
    text = report.render(tmp_path)
    assert "| agreement with the CPU | float32 | - | not measured (time budget)" in text
    assert "against float64 N_Lambda (SVD pseudo-inverses) on the CPU, same inputs (64 scenes)" in text
    assert "| fast_float32 | 2.5e-06 | 4e-05 |" in text


def test_a_quick_run_without_out_writes_to_the_scratch_folder(tmp_path, monkeypatch):
    from codesign_jax.cli import main

    monkeypatch.chdir(tmp_path)
    monkeypatch.setenv("TMPDIR", str(tmp_path / "tmp"))
    (tmp_path / "tmp").mkdir()
    import tempfile

    monkeypatch.setattr(tempfile, "tempdir", None)  # re-read TMPDIR
    assert main(["bench", "report", "--quick"]) == 0
    assert (tmp_path / "tmp" / "codesign_bench_scratch" / "README.md").is_file()
    assert not (tmp_path / "results").exists()


def test_a_rate_above_the_bytes_bound_is_judged_against_the_flop_bound():
    """XLA's bytes include cached traffic: a rate above their bound leaves the FLOP bound."""
    from codesign_jax.bench._roofline import judge

    rates = {"flops_per_s": 1e12, "bytes_per_s": 1e10}
    # 1e6 FLOPs (bound 1e6 evals/s) and 1e5 bytes (bound 1e5 evals/s) per evaluation
    below = judge(1e6, 1e5, 5e4, rates)
    assert below["bound_by"] == "bytes" and below["fraction_of_bound"] == pytest.approx(0.5)
    above = judge(1e6, 1e5, 4e5, rates)
    assert above["bound_by"] == "flops (bytes cached)"
    assert above["fraction_of_bound"] == pytest.approx(0.4) == above["fraction_of_flops_bound"]
    assert judge(1e6, 1e5, 4e5, None)["fraction_of_bound"] is None


def test_an_engine_sweep_cut_short_reads_its_rate_from_the_process_and_says_the_full_sweep_is_not_measured(tmp_path):
    run = {"benchmark": "sweep_engine", "device": "GPU X", "command": "codesign sweep sweeps/random_large.toml",
           "candidates_asked": 100_000, "candidates_done": 3000, "wall_s": 150.0, "timings": None,
           "exit_status": "killed at the part's time limit (finished chunks kept)", "feasible_fraction": 0.4,
           "problems_converged_fraction": 0.875, "converged_per_height": {"h0.8": 1.0, "h1.5": 0.5},
           "full_sweep_run": False}  # fmt: skip
    (tmp_path / "sweep_engine_gpu_x.json").write_text(json.dumps(run))
    text = "\n".join(report.sweep_section(tmp_path))
    row = next(line for line in text.splitlines() if line.startswith("| 100000 |"))
    cells = [c.strip() for c in row.strip("|").split("|")]
    assert cells[1:4] == ["3000", "150", "20"]  # 3000 candidates in 150 s of the whole process
    assert cells[4:6] == ["40 %", "87.5 %"] and cells[6] == "0.8 m 100 %, 1.5 m 50 %"
    assert "killed" in cells[7] and "**not measured**" in text
    whole = {**run, "candidates_done": 100_000, "full_sweep_run": True, "exit_status": 0,
             "timings": {"candidates_per_s": 500.0}}  # fmt: skip
    (tmp_path / "sweep_engine_gpu_x.json").write_text(json.dumps(whole))
    text = "\n".join(report.sweep_section(tmp_path))
    assert "| 100000 | 100000 | 150 | 500 |" in text and "not measured" not in text


def test_the_gpu_page_lists_every_part_with_its_budget():
    """docs/bench_gpu.md's table of parts is the command's: every part, in order, with its budget."""
    from pathlib import Path

    from codesign_jax.bench.gpu import BUDGETS

    text = (Path(__file__).resolve().parents[1] / "docs" / "bench_gpu.md").read_text()
    rows = [r.split("|")[1:3] for r in text.splitlines() if r.startswith("| ") and r.split("|")[1].strip() in BUDGETS]
    assert [(name.strip(), float(budget)) for name, budget in rows] == list(BUDGETS.items())
    assert f"add up to {sum(BUDGETS.values()):.0f} s" in text
