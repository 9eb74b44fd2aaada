"""The README's install commands, run for real: a ``pmc`` command and ``import pmc`` for a user.

What runs is the README's own commands (the test checks that README.md shows them verbatim):

- ``pip install ./crates/pmc-py`` and then ``pip install './crates/pmc-py[paper]'`` into a fresh
  ``python -m venv`` in ``tmp_path``, with pip's default build isolation: pip downloads maturin
  from PyPI (the build backend of ``crates/pmc-py/pyproject.toml``) and numpy (and matplotlib for
  the extra), and maturin builds the wheel from the checkout. ``import pmc`` then runs in that
  venv from ``tmp_path``, where nothing of the checkout is importable, and the distribution is
  looked up by its name, ``peppermill-carrier``.
- ``cargo install --locked --path crates/pmc-cli --root TMP``: the README's command with
  ``--root`` so that the test does not replace the user's ``~/.cargo/bin/pmc``; the installed
  ``pmc`` is run by name through ``PATH``, as a user's shell would find it.

The trade-off, and why the whole path is affordable in CI: nothing here reuses the wheel that
``.ci/run`` installs into ``.venv``, which would not prove the README's command (a broken
``pyproject.toml`` or a missing extra would go unseen), and nothing passes
``--no-build-isolation`` (a user has no maturin installed beforehand). Both builds are in-tree,
so cargo reuses the workspace's ``target/`` (``CARGO_TARGET_DIR`` if set): maturin's PEP 517
build after ``.ci/run``'s ``maturin build --release`` compiles nothing (a maturin release on
PyPI that passed cargo other flags than ``.venv``'s would cost one release build of the
extension), and ``cargo install --locked`` after ``cargo build
--release -p pmc-cli`` (the ``pmc_bin`` fixture) compiles nothing either. That holds only with
``--locked``: without it cargo resolves the newest compatible dependencies instead of
``Cargo.lock``'s and recompiles every crate above a newer one (whenever a dependency has a
release newer than ``Cargo.lock``'s). On a cold ``target/`` these tests build what ``.ci/run``
builds anyway; warm, nearly all their time is pip downloading and installing maturin, numpy and
matplotlib into the fresh venv (so PyPI must be reachable, as for ``requirements-test.txt``).

Marked ``install``: ``pytest -m "not install"`` leaves them out.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

import pmc

ROOT = Path(__file__).resolve().parent.parent
README = (ROOT / "README.md").read_text(encoding="utf-8")

pytestmark = pytest.mark.install

PIP_INSTALL = "pip install ./crates/pmc-py"
PIP_INSTALL_PAPER = "pip install './crates/pmc-py[paper]'"
CARGO_INSTALL = "cargo install --locked --path crates/pmc-cli"


def _run(args: list[str], **kwargs) -> subprocess.CompletedProcess[str]:
    """Run a command, its output in the failure message."""
    proc = subprocess.run(args, capture_output=True, text=True, **kwargs)
    assert proc.returncode == 0, (
        f"{' '.join(args)} exited with {proc.returncode}\n--- stdout\n{proc.stdout[-4000:]}\n"
        f"--- stderr\n{proc.stderr[-4000:]}"
    )
    return proc


def _activated(bin_dir: Path, venv: Path | None = None) -> dict[str, str]:
    """The environment of a shell with ``bin_dir`` first on PATH (an activated venv if given),
    nothing of this test run's own venv or checkout on the Python path."""
    env = {k: v for k, v in os.environ.items() if k not in ("VIRTUAL_ENV", "PYTHONPATH", "PYTHONHOME")}
    env["PATH"] = os.pathsep.join([str(bin_dir), env.get("PATH", "")])
    env["PIP_DISABLE_PIP_VERSION_CHECK"] = "1"
    if venv is not None:
        env["VIRTUAL_ENV"] = str(venv)
    return env


def test_readme_shows_the_tested_commands():
    for command in (PIP_INSTALL, PIP_INSTALL_PAPER, CARGO_INSTALL):
        assert command in README, f"README.md does not show `{command}`"


CHECK_IMPORT = """
import importlib.metadata as md, json, sys
import numpy as np
import pmc
robot = pmc.Robot()
psi = robot.inverse_kinematics([0.0, 0.0, -0.45, 0.0])
x = robot.forward_kinematics(psi)
try:
    import matplotlib
    has_matplotlib = True
except ImportError:
    has_matplotlib = False
print(json.dumps({
    "file": pmc.__file__,
    "version": pmc.__version__,
    "dist_version": md.version("peppermill-carrier"),
    "requires": md.requires("peppermill-carrier"),
    "typed": [f.name for f in md.files("peppermill-carrier") if f.name in ("py.typed", "_pmc.pyi")],
    "roundtrip": float(np.max(np.abs(x - [0.0, 0.0, -0.45, 0.0]))),
    "matplotlib": has_matplotlib,
}))
"""


def test_pip_install_from_checkout_gives_import_pmc(tmp_path):
    venv = tmp_path / "venv"
    _run([sys.executable, "-m", "venv", str(venv)])
    bin_dir = venv / "bin"
    env = _activated(bin_dir, venv)
    python = str(bin_dir / "python")

    # README: pip install ./crates/pmc-py (from the checkout's root).
    _run([str(bin_dir / "pip"), "install", "./crates/pmc-py"], cwd=ROOT, env=env)
    info = json.loads(_run([python, "-c", CHECK_IMPORT], cwd=tmp_path, env=env).stdout)
    assert Path(info["file"]).is_relative_to(venv), f"pmc imported from {info['file']}, not the fresh venv"
    assert info["dist_version"] == info["version"]
    assert sorted(info["typed"]) == ["_pmc.pyi", "py.typed"], "the wheel ships the stubs and py.typed"
    assert info["roundtrip"] < 1e-9
    assert not info["matplotlib"], "the plain install pulls in matplotlib"
    extra = [r for r in info["requires"] if r.startswith("matplotlib")]
    assert len(extra) == 1 and "extra ==" in extra[0] and "paper" in extra[0], info["requires"]

    # README: pip install './crates/pmc-py[paper]': matplotlib, and pmc.paper starts.
    _run([str(bin_dir / "pip"), "install", "./crates/pmc-py[paper]"], cwd=ROOT, env=env)
    info = json.loads(_run([python, "-c", CHECK_IMPORT], cwd=tmp_path, env=env).stdout)
    assert info["matplotlib"], "the paper extra did not install matplotlib"
    usage = _run([python, "-m", "pmc.paper", "--help"], cwd=tmp_path, env=env).stdout
    assert "--out" in usage


def test_cargo_install_puts_pmc_on_path(tmp_path, pmc_bin):
    # `pmc_bin` first: `cargo build --release -p pmc-cli`, whose artifacts `--locked` reuses.
    root = tmp_path / "cargo-root"
    _run(CARGO_INSTALL.split() + ["--root", str(root)], cwd=ROOT)
    env = _activated(root / "bin")
    found = shutil.which("pmc", path=env["PATH"])
    assert found is not None and Path(found) == root / "bin" / "pmc", f"pmc on PATH is {found}"

    version = _run(["pmc", "--version"], cwd=tmp_path, env=env).stdout
    assert version.split() == ["pmc", pmc.__version__], version
    # The installed command computes what the workspace's binary computes.
    args = ["torques", "--frequency", "1", "--json"]
    installed = json.loads(_run(["pmc", *args], cwd=tmp_path, env=env).stdout)
    built = json.loads(_run([str(pmc_bin), *args], cwd=tmp_path).stdout)
    assert installed == built
