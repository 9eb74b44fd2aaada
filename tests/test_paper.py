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

import numpy as np
import pytest

import pmc

FIGURES = ["fig1.png", "fig3.png", "fig4.png", "fig5.png", "fig8.png", "fig9.png", "table1.png", "fig_rate_tradeoff.png"]
PNG_MAGIC = b"\x89PNG\r\n\x1a\n"


@pytest.fixture(scope="module")
def paper_run(tmp_path_factory) -> tuple[Path, subprocess.CompletedProcess, float]:
    out = tmp_path_factory.mktemp("paper")
    start = time.perf_counter()
    proc = subprocess.run(
        [sys.executable, "-m", "pmc.paper", "--out", str(out), "--quick"],
        capture_output=True,
        text=True,
        timeout=900,
    )
    return out, proc, time.perf_counter() - start


def test_paper_quick_runs_and_writes_every_figure(paper_run):
    out, proc, _ = paper_run
    assert proc.returncode == 0, proc.stderr
    for name in FIGURES:
        path = out / name
        assert path.exists(), name
        data = path.read_bytes()
        assert data.startswith(PNG_MAGIC) and len(data) > 5000, name
    assert (out / "animation.gif").read_bytes().startswith(b"GIF89a")
    assert not list(out.glob("*.tmp*")), "temporary files left behind"
    summary = json.loads((out / "summary.json").read_text())
    assert Path(summary["report"]) == out / "report.md"
    # stdout is a short summary, not the numbers.
    assert len(proc.stdout.splitlines()) <= 3 and "report.md" in proc.stdout, proc.stdout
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


def test_report_states_the_conditions_the_figures_need(paper_run):
    """Fig. 9 and its table carry PID + VS as well; the regions are a table, not a sentence; the
    cycle times are not printed to more digits than they have."""
    out, proc, _ = paper_run
    assert proc.returncode == 0, proc.stderr
    report = (out / "report.md").read_text()
    assert re.search(r"(?m)^\| PID \+ VS \| [0-9.]+ \|", report), "Fig. 9's table lacks PID + VS"
    assert "| source | t_i / T | A_i | B_i / T |" in report
    assert not re.search(r"\d\.\d{7,}", report), "a number printed to 7 or more decimals"
    # smooth's rate bound, against the rate as run, and whether it was kept.
    assert re.search(r"`smooth`'s torque rate bound [0-9.]+ N m/s as run: [0-9.]+ N m/s \([0-9.]+ % of it\), kept\.", report), report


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


def test_rate_tradeoff_of_smooth_is_physical(paper_run, robot):
    """The trade-off behind the default torque-rate bound of ``smooth``, as the report and the
    figure show it: a tighter bound never lowers the peak torque, every bound is met as run, the
    tightest costs peak torque, and without a bound ``smooth`` reaches the optimal bound."""
    out, proc, _ = paper_run
    assert proc.returncode == 0, proc.stderr
    tradeoffs = json.loads((out / "summary.json").read_text())["rate_tradeoff"]
    assert [t["frequency"] for t in tradeoffs] == [1.0, 3.0]
    report = (out / "report.md").read_text()
    for t in tradeoffs:
        f, points, unscheduled, optimal = t["frequency"], t["points"], t["unscheduled"], t["optimal"]
        assert all("failed" not in p for p in points), points
        bounds = [p["bound"] for p in points]
        # At least four finite bounds besides the default, growing; no bound last.
        assert len(bounds) >= 6 and bounds[-1] is None and None not in bounds[:-1], bounds
        assert bounds[:-1] == sorted(bounds[:-1])
        defaults = [p for p in points if p["default"]]
        assert len(defaults) == 1
        assert defaults[0]["bound"] == pytest.approx(pmc.DEFAULT_RELATIVE_TORQUE_RATE * unscheduled["torque_rate"], rel=1e-12)
        peaks = [p["peak_ratio"] for p in points]
        # Non-increasing as R grows (0.2 %: the motion as run against the program's grid).
        for (a, pa), (b, pb) in zip(zip(bounds, peaks), zip(bounds[1:], peaks[1:])):
            assert pb <= pa * (1 + 2e-3), f"{f} Hz: peak {pb} at R {b} above {pa} at R {a}"
        # Every bound met as run, within 2 %.
        for p in points[:-1]:
            assert p["torque_rate"] <= 1.02 * p["bound"], (f, p)
        # Not a flat curve: the tightest bound binds and costs peak torque, every smooth schedule
        # still beats the unscheduled cycle.
        assert points[0]["torque_rate"] < 0.2 * points[-1]["torque_rate"], (f, points)
        assert peaks[0] > 1.05 * peaks[-1], (f, peaks)
        assert max(peaks) < unscheduled["peak_ratio"]
        # Unbounded: within 1 % of the optimal bound lambda*, and not below it by more than 1 %
        # (lambda* is a lower bound up to its grid).
        lam = optimal["bound"]
        assert lam is not None and 0.99 * lam <= peaks[-1] <= 1.01 * lam, (f, peaks[-1], lam)
        # Closed-loop errors are measured numbers, positive and small, and the report tabulates
        # every point.
        for p in points + [unscheduled, optimal]:
            assert 0 < p["error_mm"] < 0.1, (f, p)
        assert f"### {f:g} Hz" in report
        for p in points:
            if p["bound"] is not None:
                assert f"| {p['bound']:.1f} | {p['relative']:.2f} | {100 * p['peak_ratio']:.3f} |" in report, (f, p)

    # Independently of the schedule's own effort figures: the tightest bound at 1 Hz, solved
    # again here, has a torque rate (finite differences of the torque as run) within its bound and
    # the peak the report states.
    t = tradeoffs[0]
    tight = t["points"][0]
    s = robot.schedule(pmc.adept_cycle(1.0, samples=1001), method="smooth", torque_rate_limit=tight["bound"])
    tau, time_ = s.torque_after, s.t_after
    rate = np.abs(np.diff(tau, axis=0) / np.diff(time_)[:, None]).max()
    assert rate <= 1.02 * tight["bound"], (rate, tight["bound"])
    assert np.abs(tau).max() / robot.motor_peak_torque == pytest.approx(tight["peak_ratio"], rel=1e-9)
