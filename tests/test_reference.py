"""One search order for the reference models: flag, $CODESIGN_REFERENCE_DIR, default locations."""

from __future__ import annotations

from pathlib import Path

import pytest

from codesign_jax import reference
from codesign_jax.cli import main
from codesign_jax.reference import ENV_VAR, ReferenceNotFoundError, find_reference_dir, require_reference_dir


def _fake(root: Path, part: str = "human") -> Path:
    (root / part).mkdir(parents=True)
    name = "humanSubject04_48dof.urdf" if part == "human" else "model_C.urdf"
    (root / part / name).write_text("<robot/>")
    return root


@pytest.fixture
def nowhere(monkeypatch, tmp_path):
    """No environment variable and default locations that do not exist."""
    monkeypatch.delenv(ENV_VAR, raising=False)
    dirs = [tmp_path / "cwd_default", tmp_path / "repo_default"]
    monkeypatch.setattr(reference, "default_dirs", lambda: list(dirs))
    return dirs


def test_order_flag_then_environment_then_defaults(nowhere, monkeypatch, tmp_path):
    flag, env = _fake(tmp_path / "flag"), _fake(tmp_path / "env")
    _fake(nowhere[1])
    assert find_reference_dir(None, "human") == nowhere[1]
    monkeypatch.setenv(ENV_VAR, str(env))
    assert find_reference_dir(None, "human") == env
    assert find_reference_dir(flag, "human") == flag
    # The human folder itself is accepted for humans.
    assert reference.part_dir(find_reference_dir(flag / "human", "human"), "human") == flag / "human"


def test_an_explicit_folder_without_the_files_is_an_error_not_skipped(nowhere, monkeypatch, tmp_path):
    _fake(nowhere[0])
    empty = tmp_path / "empty"
    empty.mkdir()
    with pytest.raises(ReferenceNotFoundError, match=r"--reference-dir .*empty: no human/"):
        find_reference_dir(empty, "human")
    monkeypatch.setenv(ENV_VAR, str(empty))
    with pytest.raises(ReferenceNotFoundError, match=r"\$CODESIGN_REFERENCE_DIR .*empty"):
        find_reference_dir(None, "human")


def test_none_found_names_every_path_tried_and_the_remedy(nowhere):
    assert find_reference_dir(None, "robot") is None
    with pytest.raises(ReferenceNotFoundError) as e:
        require_reference_dir(None, "robot", why="design C")
    text = str(e.value)
    for piece in ("design C", "--reference-dir: not set", f"${ENV_VAR}: not set", str(nowhere[0]), str(nowhere[1])):
        assert piece in text
    assert "pass --reference-dir DIR" in text


def test_activate_checks_the_folder_and_passes_it_on(nowhere, monkeypatch, tmp_path):
    root = _fake(tmp_path / "ref")
    monkeypatch.setenv(ENV_VAR, "placeholder")  # so that the test's change is undone afterwards
    reference.activate(root)
    import os

    assert os.environ[ENV_VAR] == str(root.resolve())
    with pytest.raises(ReferenceNotFoundError, match="no such folder"):
        reference.activate(tmp_path / "missing")


def test_sweep_needing_subjects_says_where_it_looked_before_any_work(nowhere, tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    cfg = Path(__file__).resolve().parents[1] / "sweeps" / "ergocub.toml"
    assert main(["sweep", str(cfg), "--max-candidates", "1"]) == 2
    err = capsys.readouterr().err
    assert "reference models not found (needed for humans.subjects = [4])" in err and str(nowhere[0]) in err
    assert not (tmp_path / "results").exists()
    assert main(["sweep", str(cfg), "--reference-dir", str(tmp_path / "missing")]) == 2
    assert "no such folder" in capsys.readouterr().err


def test_defaults_include_shared_reference_beside_cwd_and_repository(monkeypatch, tmp_path):
    monkeypatch.chdir(tmp_path)
    dirs = reference.default_dirs()
    assert dirs[0] == (tmp_path / ".." / "shared" / "reference").resolve()
    assert dirs[-1] == (reference.repository_root() / ".." / "shared" / "reference").resolve()
