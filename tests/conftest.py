"""Shared fixtures of the Python test suite.

The tests run against the installed ``pmc`` wheel (``.ci/run`` builds and installs it) and the
``pmc`` binary at ``target/release/pmc`` (built here with cargo if it is missing).
"""

from __future__ import annotations

import os
import subprocess
import tomllib
from pathlib import Path

import numpy as np
import pytest

import pmc

ROOT = Path(__file__).resolve().parent.parent


def pytest_configure(config: pytest.Config) -> None:
    config.addinivalue_line(
        "markers",
        "install: runs the README's install commands into a fresh venv and a temporary cargo root "
        "(tests/test_install.py; needs PyPI; deselect with -m 'not install')",
    )


@pytest.fixture(scope="session")
def repo_root() -> Path:
    """The repository root."""
    return ROOT


@pytest.fixture(scope="session")
def robot() -> pmc.Robot:
    """The default robot."""
    return pmc.Robot()


@pytest.fixture(scope="session")
def robot_params(robot: pmc.Robot) -> dict:
    """The default robot's parameters, parsed from its TOML with the standard library."""
    return tomllib.loads(robot.to_toml_str())


@pytest.fixture()
def rng() -> np.random.Generator:
    """A seeded random generator (each test gets the same stream)."""
    return np.random.default_rng(20240611)


@pytest.fixture(scope="session")
def pmc_bin() -> Path:
    """Path of the ``pmc`` command-line binary, built with cargo if missing."""
    target = Path(os.environ.get("CARGO_TARGET_DIR", ROOT / "target"))
    if not target.is_absolute():
        target = ROOT / target
    exe = target / "release" / "pmc"
    if not exe.exists():
        subprocess.run(["cargo", "build", "--release", "-p", "pmc-cli"], cwd=ROOT, check=True)
    assert exe.exists(), f"cargo build did not produce {exe}"
    return exe
