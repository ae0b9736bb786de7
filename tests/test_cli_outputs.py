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
from codesign_jax.cli._common import output_dir
from codesign_jax.config import load_config

ROOT = Path(__file__).resolve().parents[1]
#: The arguments a command needs besides its defaults.
REQUIRED = {
    "bench": ["statics"],
    "export": ["results/screen_small", "--candidate", "1"],
    "view": ["results/x"],
    "optimize": ["sweeps/quickstart.toml"],
    "sweep": ["sweeps/quickstart.toml"],
    "pareto": ["results/x"],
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
        _ignored_and_untracked(clone, output_dir(args))
        checked.append(name)
    assert {"collab", "hardware", "ergonomics", "bench"} <= set(checked), checked


@pytest.mark.parametrize("config", sorted(p.name for p in (ROOT / "sweeps").glob("*.toml")))
def test_sweep_and_optimize_outputs_of_every_shipped_config_are_ignored(clone, config):
    """A sweep of a shipped config writes results/<run.name>/: ignored unless its rows are committed."""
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


def test_collab_checks_its_output_choice_before_any_work(capsys):
    assert main(["collab", "--out", "x", "--update-results"]) == 2
    assert "not both" in capsys.readouterr().err
