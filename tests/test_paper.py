"""``python -m pmc.paper --quick``: the paper's figures and the report, end to end (a few seconds).

Needs matplotlib (``requirements-test.txt``).
"""

from __future__ import annotations

import json
import re
import subprocess
import sys
import time
from pathlib import Path

import pytest

FIGURES = ["fig1.png", "fig3.png", "fig4.png", "fig5.png", "fig8.png", "fig9.png", "table1.png"]
PNG_MAGIC = b"\x89PNG\r\n\x1a\n"


@pytest.fixture(scope="module")
def paper_run(tmp_path_factory) -> tuple[Path, subprocess.CompletedProcess, float]:
    out = tmp_path_factory.mktemp("paper")
    start = time.perf_counter()
    proc = subprocess.run(
        [sys.executable, "-m", "pmc.paper", "--out", str(out), "--quick"],
        capture_output=True,
        text=True,
        timeout=120,
    )
    return out, proc, time.perf_counter() - start


def test_paper_quick_runs_and_writes_every_figure(paper_run):
    out, proc, elapsed = paper_run
    assert proc.returncode == 0, proc.stderr
    assert elapsed < 60, f"--quick took {elapsed:.1f} s"
    for name in FIGURES:
        path = out / name
        assert path.exists(), name
        data = path.read_bytes()
        assert data.startswith(PNG_MAGIC) and len(data) > 5000, name
    assert not list(out.glob("*.tmp*")), "temporary files left behind"
    summary = json.loads(proc.stdout)
    assert Path(summary["report"]) == out / "report.md"
    assert set(summary["cuts"]) == {"table1", "auto", "optimized", "optimal", "smooth"}
    assert summary["cuts"]["optimal"] >= max(summary["cuts"].values()) - 1e-3


def test_report_has_a_verdict_for_every_figure_section(paper_run):
    out, proc, _ = paper_run
    assert proc.returncode == 0, proc.stderr
    report = (out / "report.md").read_text()
    sections = re.split(r"(?m)^## ", report)[1:]
    titles = [s.splitlines()[0] for s in sections]
    figure_sections = [s for s, t in zip(sections, titles) if re.search(r"\b(Fig\.|Table)", t)]
    assert len(figure_sections) >= 5, titles
    missing = [s.splitlines()[0] for s in figure_sections if not re.search(r"\b(agrees|differs)\b", s, re.IGNORECASE)]
    assert not missing, f"sections without 'agrees' or 'differs': {missing}"


def test_paper_bad_robot_file_fails_with_one_line(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text("this is not toml = = \n")
    proc = subprocess.run(
        [sys.executable, "-m", "pmc.paper", "--out", str(tmp_path / "out"), "--quick", "--robot", str(bad)],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert proc.returncode == 1
    assert proc.stderr.startswith("error: ") and "bad.toml" in proc.stderr
