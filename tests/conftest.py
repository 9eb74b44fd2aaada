"""Shared fixtures of the Python test suite.

The tests run against the installed ``pmc`` wheel (``.ci/run`` builds and installs it) and the
``pmc`` binary at ``target/release/pmc`` (built here with cargo if it is missing).
"""

from __future__ import annotations

import json
import os
import re
import signal
import subprocess
import threading
import time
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


@pytest.fixture(scope="session")
def run_pmc(pmc_bin: Path):
    """``run_pmc(*args, cwd=None, timeout=600)``: run the ``pmc`` binary with ``args`` (paths
    and numbers are converted to strings) and return the completed process, text captured."""

    def run(*args, cwd: Path | None = None, timeout: float = 600) -> subprocess.CompletedProcess:
        return subprocess.run(
            [str(pmc_bin), *map(str, args)], cwd=cwd, capture_output=True, text=True, timeout=timeout
        )

    return run


@pytest.fixture(scope="session")
def pmc_json(run_pmc):
    """``pmc_json(*args, cwd=None)``: run ``pmc ARGS --json``, require success, and return the
    JSON object it printed (the last line: one object per scenario)."""

    def run(*args, cwd: Path | None = None) -> dict:
        proc = run_pmc(*args, "--json", cwd=cwd)
        assert proc.returncode == 0, f"pmc {' '.join(map(str, args))} failed ({proc.returncode}):\n{proc.stderr}"
        return json.loads(proc.stdout.strip().splitlines()[-1])

    return run


@pytest.fixture(scope="session")
def robot_with():
    """``robot_with(robot, **values)``: the robot with some TOML values replaced (``key = value``
    lines, first occurrence of each key)."""

    def make(robot: pmc.Robot, **values) -> pmc.Robot:
        text = robot.to_toml_str()
        for key, value in values.items():
            text, n = re.subn(rf"(?m)^{key} = .*$", f"{key} = {value!r}", text, count=1)
            assert n == 1, key
        return pmc.Robot.from_toml_str(text)

    return make


@pytest.fixture()
def write_scenario(tmp_path: Path):
    """``write_scenario(scenario, name="scenario.toml")``: write a scenario (TOML text, or a dict
    of the TOML's tables) into the test's temporary folder and return its path."""

    def write(scenario: str | dict, name: str = "scenario.toml") -> Path:
        text = scenario if isinstance(scenario, str) else pmc.Scenario.from_dict(scenario).to_toml()
        path = tmp_path / name
        path.write_text(text)
        return path

    return write


class PendingSigint:
    """A SIGINT that a thread sends to this process (see ``sigint_after``)."""

    def __init__(self) -> None:
        self.sent_at: float | None = None
        self.fired = threading.Event()

    def absorb(self) -> bool:
        """Wait until the SIGINT was sent and Python has run its handler; a KeyboardInterrupt that
        arrives meanwhile is absorbed (True), so that it cannot stop the test session."""
        try:
            self.fired.wait()
            time.sleep(0.2)  # the handler runs at the main thread's next bytecode check
        except KeyboardInterrupt:
            return True
        return False


@pytest.fixture()
def sigint_after():
    """``sigint_after(delay)``: send SIGINT to this process after ``delay`` s, from a thread. The
    returned ``PendingSigint`` holds the ``time.monotonic()`` at which it was sent (``sent_at``)
    and an event set once ``os.kill`` has returned (``fired``)."""

    def start(delay: float) -> PendingSigint:
        pending = PendingSigint()

        def fire() -> None:
            time.sleep(delay)
            pending.sent_at = time.monotonic()
            os.kill(os.getpid(), signal.SIGINT)
            pending.fired.set()

        threading.Thread(target=fire, daemon=True).start()
        return pending

    return start
