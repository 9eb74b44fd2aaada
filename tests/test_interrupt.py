"""Ctrl-C stops long calls: in Python a KeyboardInterrupt within LATENCY of SIGINT (the calls run
tens of seconds uninterrupted), on the command line exit 130 with nothing written."""

from __future__ import annotations

import os
import signal
import subprocess
import time

import pytest

import pmc


# How soon after SIGINT a call must have stopped (s): 0.5 s was seen to be
# exceeded (0.72 s) on a 2-core machine with a build running alongside.
LATENCY = 2.0




@pytest.mark.skipif(os.name != "posix", reason="POSIX signals")
def test_long_max_frequency_stops_on_sigint(robot, sigint_after):
    # `optimized` at every trial frequency, on 100001 samples a trial: many seconds if not
    # interrupted.
    sent = sigint_after(0.5)
    with pytest.raises(KeyboardInterrupt):
        robot.max_frequency(method="optimized", samples=100001)
    latency = time.monotonic() - sent.sent_at
    assert latency < LATENCY, f"stopped {latency:.3f} s after SIGINT"
    # The flag is cleared: the next call runs normally.
    assert robot.max_frequency(method="none", samples=101) is not None


@pytest.mark.skipif(os.name != "posix", reason="POSIX signals")
def test_long_run_stops_on_sigint(sigint_after):
    scenario = pmc.Scenario.from_dict(
        {
            # `optimized` on 100001 samples: seconds (4-6 s on 2 cores) if not interrupted.
            "trajectory": {"kind": "adept", "frequency": 1.0, "samples": 100001},
            "schedule": {"method": "optimized"},
            "output": {"trace": False},
        }
    )
    sent = sigint_after(0.5)
    with pytest.raises(KeyboardInterrupt):
        pmc.run(scenario)
    latency = time.monotonic() - sent.sent_at
    assert latency < LATENCY, f"stopped {latency:.3f} s after SIGINT"


@pytest.mark.skipif(os.name != "posix", reason="POSIX signals")
def test_cli_stops_on_sigint_and_writes_nothing(pmc_bin, tmp_path):
    out = tmp_path / "out"
    proc = subprocess.Popen(
        # `optimized` on 100001 samples: seconds (4-6 s on 2 cores) if not interrupted.
        [str(pmc_bin), "schedule", "--frequency", "1", "--method", "optimized", "--samples", "100001",
         "--out", str(out), "--trace", str(tmp_path / "t.mcap")],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    time.sleep(1.0)
    t0 = time.monotonic()
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=30)
    assert time.monotonic() - t0 < 2.0
    assert proc.returncode == 130, err
    assert "interrupted" in err
    assert not out.exists() and not (tmp_path / "t.mcap").exists()
    assert list(tmp_path.iterdir()) == []
