"""The quick README/docs examples, run as written in a fresh clone, leave ``git status`` empty.

The clone is of the committed HEAD (uncommitted edits are not in it). Only the fast
examples run here: the robot-only screen sweep, the quick-start sweep (its committed
results are complete, so nothing is recomputed), pareto and export.
"""

from __future__ import annotations

import os
import re
import shlex
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
DOCS = ("README.md", "docs/sweeps.md", "docs/cli.md")
QUICK = re.compile(
    r"^codesign (sweep sweeps/(screen_small|quickstart)\.toml|pareto results/screen_small|export results/screen_small)\b"
)


def quick_examples() -> list[str]:
    """The quick example lines of the docs, comments stripped, in order, without repeats."""
    found: list[str] = []
    for doc in DOCS:
        for line in (ROOT / doc).read_text().splitlines():
            line = line.split("#", 1)[0].strip()
            if QUICK.match(line) and line not in found:
                found.append(line)
    return found


def test_the_docs_have_quick_examples():
    kinds = {shlex.split(c)[1] for c in quick_examples()}
    assert kinds == {"sweep", "pareto", "export"}, quick_examples()


@pytest.mark.skipif(shutil.which("git") is None, reason="needs git")
def test_quick_examples_leave_a_fresh_clone_clean(tmp_path):
    if subprocess.run(["git", "-C", str(ROOT), "rev-parse", "HEAD"], capture_output=True).returncode:
        pytest.skip("not a git checkout")
    clone = tmp_path / "clone"
    subprocess.run(["git", "clone", "-q", str(ROOT), str(clone)], check=True)
    examples = quick_examples()
    script = (
        "import shlex, sys\n"
        "from codesign_jax.cli import main\n"
        "for line in sys.argv[1:]:\n"
        "    print('$', line, flush=True)\n"
        "    rc = main(shlex.split(line)[1:] + (['--no-progress'] if ' sweep ' in f' {line} ' else []))\n"
        "    assert rc == 0, (line, rc)\n"
    )
    env = {**os.environ, "PYTHONPATH": str(clone), "CODESIGN_COMPILE_CACHE": str(tmp_path / "xla")}
    env.pop("CODESIGN_REFERENCE_DIR", None)
    res = subprocess.run(
        [sys.executable, "-c", script, *examples], cwd=clone, env=env, capture_output=True, text=True, timeout=900
    )
    assert res.returncode == 0, res.stdout[-4000:] + res.stderr[-4000:]
    # The examples did their work ...
    assert (clone / "results" / "screen_small" / "pareto" / "front.csv").exists()
    assert list((clone / "results" / "screen_small" / "exports").glob("screen_small_candidate_*"))
    assert "nothing to compute" in res.stderr  # committed, complete results are reused, not rewritten
    # ... and the clone has no change a commit would pick up.
    status = subprocess.run(["git", "status", "--porcelain"], cwd=clone, capture_output=True, text=True, check=True)
    assert status.stdout == "", status.stdout
