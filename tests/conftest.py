"""Shared test fixtures: x64 on, the reference models, small shared models."""

from __future__ import annotations

import os
from pathlib import Path

os.environ.setdefault("XLA_FLAGS", "--xla_force_host_platform_device_count=4")
# CLI tests run in this process: keep compiled programs in memory (no persistent cache on disk).
os.environ["CODESIGN_COMPILE_CACHE"] = "off"

import jax
import pytest

jax.config.update("jax_enable_x64", True)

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
