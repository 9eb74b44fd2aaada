"""Writing a trace streams: the peak memory of ``pmc simulate --trace`` does not grow with the
run's length the way it would if the run kept every control period (10 kHz, about 420 bytes each)
or the writer built the whole file in memory.

Each length runs in its own child process, whose peak resident set size is read with
``resource.getrusage(RUSAGE_CHILDREN)`` by a small Python wrapper (so one run's peak does not mask
the other's). Not a timing test: only memory is compared.
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

# Prints the peak RSS (KiB, Linux) of the command given as arguments, after it exits.
WRAPPER = (
    "import resource, subprocess, sys\n"
    "rc = subprocess.run(sys.argv[1:], stdout=subprocess.DEVNULL).returncode\n"
    "print(rc, resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss)\n"
)


def peak_rss_kib(pmc_bin: Path, cycles: int, trace: Path) -> int:
    cmd = [str(pmc_bin), "simulate", "--frequency", "1", "--controller", "lqr", "--cycles", str(cycles), "--trace", str(trace)]
    out = subprocess.run([sys.executable, "-c", WRAPPER, *cmd], capture_output=True, text=True, timeout=600, check=True)
    rc, kib = out.stdout.split()
    assert rc == "0", out.stderr
    assert trace.stat().st_size > 0
    return int(kib)


@pytest.mark.skipif(sys.platform != "linux", reason="ru_maxrss is in KiB on Linux")
def test_trace_memory_does_not_grow_with_the_run(pmc_bin: Path, tmp_path: Path) -> None:
    short = peak_rss_kib(pmc_bin, 6, tmp_path / "short.mcap")
    long = peak_rss_kib(pmc_bin, 60, tmp_path / "long.mcap")
    # Keeping every control period (10 kHz) costs about 4 MB per simulated second: 54 s more
    # here, over 200 MB. Streamed, the run keeps the periods the trace writes (at most 5000 per
    # /sim/* channel, which the longer run reaches: about 15 MB more) and the reference's
    # channels a cycle at a time; a run of 600 cycles peaks no higher than one of 60.
    grown_mib = (long - short) / 1024
    assert grown_mib < 40, f"peak RSS {short / 1024:.0f} MiB at 6 cycles, {long / 1024:.0f} MiB at 60"
