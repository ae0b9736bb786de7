"""No command writes into a committed results folder unless asked (--out or --update-results).

Checked in a fresh clone of HEAD: every command's default output folder is git-ignored and holds
no tracked file, and a command run with its defaults leaves ``git status`` empty.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from codesign_jax.cli import build_parser, main
from codesign_jax.cli._common import RUN_FOLDER, output_dir
from codesign_jax.config import load_config
from codesign_jax.sensitivity.config import load_sensitivity_config

ROOT = Path(__file__).resolve().parents[1]
#: The arguments a command needs besides its defaults.
REQUIRED = {
    "bench": ["statics"],
    "export": ["results/screen_small", "--candidate", "1"],
    "view": ["results/x"],
    "optimize": ["sweeps/quickstart.toml"],
    "sweep": ["sweeps/quickstart.toml"],
    "pareto": ["results/x"],
    "sensitivity": ["sweeps/sensitivity_cpu.toml"],
}


def _commands() -> dict:
    parser = build_parser()
    sub = next(a for a in parser._actions if a.dest == "command")
    return dict(sub.choices)


@pytest.fixture(scope="module")
def clone(tmp_path_factory):
    if shutil.which("git") is None:
        pytest.skip("needs git")
    if subprocess.run(["git", "-C", str(ROOT), "rev-parse", "HEAD"], capture_output=True).returncode:
        pytest.skip("not a git checkout")
    path = tmp_path_factory.mktemp("outputs") / "clone"
    subprocess.run(["git", "clone", "-q", str(ROOT), str(path)], check=True)
    return path


def _git(clone: Path, *args: str) -> subprocess.CompletedProcess:
    return subprocess.run(["git", *args], cwd=clone, capture_output=True, text=True)


def _ignored_and_untracked(clone: Path, folder: Path) -> None:
    probe = (folder / "probe.json").as_posix()
    assert _git(clone, "check-ignore", "-q", probe).returncode == 0, f"{probe} is not git-ignored"
    assert _git(clone, "ls-files", folder.as_posix()).stdout == "", f"{folder} holds tracked files"


def test_every_default_output_folder_is_ignored(clone):
    checked = []
    for name, p in _commands().items():
        args = p.parse_args(REQUIRED.get(name, []))
        if not hasattr(args, "scratch_out"):
            continue
        # A command whose committed folder is its configuration's <run.output>/<run.name> (sensitivity).
        run_folder = (
            load_sensitivity_config(ROOT / args.config).output_dir if args.committed_out == RUN_FOLDER else None
        )
        _ignored_and_untracked(clone, output_dir(args, run_folder))
        checked.append(name)
    assert {"collab", "hardware", "ergonomics", "bench", "sensitivity", "informative"} <= set(checked), checked


def _is_sensitivity(config: Path) -> bool:
    import tomllib

    return "sensitivity" in tomllib.loads(config.read_text())


@pytest.mark.parametrize("config", sorted(p.name for p in (ROOT / "sweeps").glob("*.toml")))
def test_sweep_and_optimize_outputs_of_every_shipped_config_are_ignored(clone, config):
    """A sweep of a shipped config writes results/<run.name>/: ignored unless its rows are committed.
    A sensitivity map's config (a [sensitivity] table) writes runs/sensitivity/<run.name>/ by default."""
    if _is_sensitivity(ROOT / "sweeps" / config):
        p = _commands()["sensitivity"]
        cfg = load_sensitivity_config(ROOT / "sweeps" / config)
        default = output_dir(p.parse_args([f"sweeps/{config}"]), cfg.output_dir)
        assert default == Path("runs/sensitivity") / cfg.sweep.run.name
        _ignored_and_untracked(clone, default)
        for derived in ("chunks/torque_000000.json", "warm_torque.npy"):  # never committed, even in results/
            assert _git(clone, "check-ignore", "-q", (cfg.output_dir / derived).as_posix()).returncode == 0
        return
    cfg = load_config(ROOT / "sweeps" / config)
    out = Path(cfg.run.output) / cfg.run.name
    for derived in ("optimize.json", "optimize.csv", "chunks/chunk_000000000.json", "pareto/front.csv"):
        assert _git(clone, "check-ignore", "-q", (out / derived).as_posix()).returncode == 0, out / derived
    if not _git(clone, "ls-files", (out / "candidates.parquet").as_posix()).stdout:
        _ignored_and_untracked(clone, out)


def test_update_results_and_out_choose_the_folder():
    p = _commands()["collab"]
    assert output_dir(p.parse_args([])) == Path("runs/collab")
    assert output_dir(p.parse_args(["--update-results"])) == Path("results/collab")
    assert output_dir(p.parse_args(["--out", "elsewhere"])) == Path("elsewhere")
    from codesign_jax.errors import ConfigError

    with pytest.raises(ConfigError, match="not both"):
        output_dir(p.parse_args(["--out", "elsewhere", "--update-results"]))


def test_hardware_render_writes_the_committed_page_only_when_asked(clone):
    """``hardware --render`` reads the default folder (none there: exit 2, nothing written); with
    --update-results it re-renders the committed README, unchanged."""
    script = (
        "import sys\nfrom codesign_jax.cli import main\n"
        "print('rc', main(['hardware', '--render']))\n"
        "print('rc', main(['hardware', '--render', '--update-results']))\n"
    )
    env = {**os.environ, "PYTHONPATH": str(clone), "CODESIGN_COMPILE_CACHE": "off"}
    res = subprocess.run([sys.executable, "-c", script], cwd=clone, env=env, capture_output=True, text=True)
    assert res.returncode == 0, res.stderr[-3000:]
    assert res.stdout.count("rc ") == 2 and "rc 2" in res.stdout and "rc 0" in res.stdout
    assert "runs/hardware/paper_problem.json" in res.stderr
    assert _git(clone, "status", "--porcelain").stdout == ""


def test_sensitivity_update_results_writes_its_configurations_folder():
    p = _commands()["sensitivity"]
    cfg = load_sensitivity_config(ROOT / "sweeps/sensitivity_cpu.toml")
    assert cfg.output_dir == Path("results/sensitivity/cpu")  # the committed map
    parse = lambda *a: output_dir(p.parse_args(["sweeps/sensitivity_cpu.toml", *a]), cfg.output_dir)  # noqa: E731
    assert parse() == Path("runs/sensitivity/cpu")
    assert parse("--update-results") == Path("results/sensitivity/cpu")
    assert parse("--out", "elsewhere") == Path("elsewhere")
    assert parse("--out", "results/sensitivity/cpu", "--update-results") == Path("results/sensitivity/cpu")


@pytest.mark.parametrize(
    "argv",
    [
        ["collab"],
        ["sensitivity", "sweeps/sensitivity_cpu.toml"],
        ["informative", "sweeps/back_load.toml"],
    ],
)
def test_output_choice_is_checked_before_any_work(capsys, monkeypatch, argv):
    monkeypatch.chdir(ROOT)
    assert main([*argv, "--out", "x", "--update-results"]) == 2
    assert "not both" in capsys.readouterr().err


#: Runs ``sensitivity`` and ``informative`` with their defaults in a clone, their computation replaced by the
#: committed results (what they write, and where, is the command's own code).
FAKED_RUNS = """
import json, sys
from pathlib import Path
import codesign_jax.sensitivity.informative as informative
import codesign_jax.sensitivity.run as sensitivity
from codesign_jax.cli import main

def fake_map(cfg, out, *, after_effort=None, **kw):
    summary = json.loads(Path("results/sensitivity/cpu/summary.json").read_text())
    Path(out).mkdir(parents=True, exist_ok=True)
    (Path(out) / "summary.json").write_text(json.dumps(summary))
    for effort in summary["efforts"]:
        after_effort(summary, effort)
    return summary

sensitivity.run_sensitivity = fake_map
informative.run_informative = lambda *a, **kw: json.loads(Path("results/sensitivity/informative/result.json").read_text())
print("rc", main(["sensitivity", "sweeps/sensitivity_cpu.toml"]))
print("rc", main(["informative", "sweeps/back_load.toml"]))
"""


def test_sensitivity_and_informative_defaults_leave_the_tree_clean(clone):
    reference = ROOT.parent / "shared" / "reference"
    if not (reference / "robot" / "model_C.urdf").is_file():
        pytest.skip("needs the reference models (informative checks designs B and C)")
    env = {
        **os.environ,
        "PYTHONPATH": str(clone),
        "CODESIGN_COMPILE_CACHE": "off",
        "CODESIGN_REFERENCE_DIR": str(reference),
        "MPLBACKEND": "Agg",
    }
    res = subprocess.run([sys.executable, "-c", FAKED_RUNS], cwd=clone, env=env, capture_output=True, text=True)
    assert res.returncode == 0, res.stderr[-3000:]
    assert res.stdout.count("rc 0") == 2, res.stdout[-3000:] + res.stderr[-3000:]
    for written in ("sensitivity/cpu/summary.json", "sensitivity/cpu/heatmap_torque.png", "informative/result.json"):
        assert (clone / "runs" / written).is_file(), written
    assert _git(clone, "status", "--porcelain").stdout == ""
