"""How long the everyday commands take, against their targets: each command run whole, as a user
runs it, the median of several runs printed with its target and the ratio.

    python tests/bench_commands.py [--runs 5] [--pmc target/release/pmc]

Not a test (no timing assertions): it prints the figures. Targets: ``pmc schedule --frequency 1
--method smooth`` (with its highest-frequency search) under 1 s, ``pmc schedule --frequency 1
--all`` under 5 s, ``pmc run`` on every example under 2 s.
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent

COMMANDS: list[tuple[list[str], float]] = [
    (["schedule", "--frequency", "1", "--method", "smooth"], 1.0),
    (["schedule", "--frequency", "1", "--method", "none"], 1.0),
    (["schedule", "--frequency", "1", "--method", "optimal"], 1.0),
    (["schedule", "--frequency", "1", "--all"], 5.0),
    (["torques", "--frequency", "3"], 1.0),
    (["run", "examples/cycle.toml", "--no-trace"], 2.0),
    (["run", "examples/cycle.toml"], 2.0),
    (["run", "examples/schedule.toml", "--no-trace"], 2.0),
    (["run", "examples/simulate.toml", "--no-trace"], 2.0),
]


def seconds(pmc: str, args: list[str], out: str) -> float:
    """Wall time of one run of ``pmc args`` (its output dir under ``out``)."""
    extra = ["--out", out] if args[0] == "run" else []
    start = time.perf_counter()
    subprocess.run([pmc, *args, *extra], cwd=ROOT, check=True, stdout=subprocess.DEVNULL)
    return time.perf_counter() - start


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--runs", type=int, default=5, help="runs per command (the median is shown)")
    ap.add_argument("--pmc", default=str(ROOT / "target" / "release" / "pmc"), help="the pmc binary")
    args = ap.parse_args(argv)
    if not os.access(args.pmc, os.X_OK):
        print(f"error: {args.pmc} is not an executable (cargo build --release -p pmc-cli)", file=sys.stderr)
        return 1
    print(f"{'command':<58}{'median (s)':>11}{'min (s)':>9}{'target (s)':>11}{'of target':>10}")
    with tempfile.TemporaryDirectory() as out:
        for cmd, target in COMMANDS:
            times = [seconds(args.pmc, cmd, out) for _ in range(args.runs)]
            median = statistics.median(times)
            print(
                f"{'pmc ' + ' '.join(cmd):<58}{median:>11.3f}{min(times):>9.3f}{target:>11.1f}"
                f"{median / target:>9.0%}"
            )
    print(f"load average: {os.getloadavg()[0]:.2f} (1 min), {os.cpu_count()} cores")
    return 0


if __name__ == "__main__":
    sys.exit(main())
