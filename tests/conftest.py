"""Shared test fixtures: x64 on, the reference models, small shared models."""

from __future__ import annotations

import os
import shutil
import tempfile
from pathlib import Path

os.environ.setdefault("XLA_FLAGS", "--xla_force_host_platform_device_count=4")
# CLI tests run in this process: the command line leaves JAX's compile cache as set up below.
os.environ["CODESIGN_COMPILE_CACHE"] = "off"

import jax
import pytest

from codesign_jax.compile_cache import enable_compile_cache

jax.config.update("jax_enable_x64", True)

# One persistent compile cache for the whole run, in a fresh folder that the xdist workers
# inherit through the environment: a program that several test files compile (the same task,
# shapes and settings) is compiled once. Removed at the end by the process that made it.
_OWN_CACHE = "CODESIGN_TEST_XLA_CACHE" not in os.environ
if _OWN_CACHE:
    os.environ["CODESIGN_TEST_XLA_CACHE"] = tempfile.mkdtemp(prefix="codesign-test-xla-")
enable_compile_cache(Path(os.environ["CODESIGN_TEST_XLA_CACHE"]))


def pytest_unconfigure(config):
    if _OWN_CACHE and not hasattr(config, "workerinput"):
        shutil.rmtree(os.environ["CODESIGN_TEST_XLA_CACHE"], ignore_errors=True)


REFERENCE = Path(__file__).resolve().parents[1].parent / "shared" / "reference"


def reference_path(*parts: str) -> Path:
    """Path of a reference file; skips the test with a reason when it is absent."""
    path = REFERENCE.joinpath(*parts)
    if not path.exists():
        pytest.skip(f"reference file {'/'.join(parts)} not found (expected ../shared/reference beside the checkout)")
    return path


@pytest.fixture(scope="session")
def robot():
    from codesign_jax.robots import stickbot

    return stickbot()


@pytest.fixture(scope="session")
def robot_full():
    from codesign_jax.robots import stickbot

    return stickbot(None)


@pytest.fixture(scope="session")
def design_space(robot):
    from codesign_jax.robots import stickbot_design_space

    return stickbot_design_space(robot)
