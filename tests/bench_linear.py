"""Benchmark (a script, not a test): the cost of a long CSV trajectory through ``pmc schedule``,
per row, at several lengths, and the ratio of the longest to the shortest (1.0 for a cost
proportional to the length).

    python tests/bench_linear.py [--rows 10000,40000,160000,640000,1000000] [--method auto]
                                 [--kind fine|slow] [--repeat 1] [--pmc target/release/pmc]

Each CSV is the Adept cycle of the default robot, written with 17 significant digits:

- ``fine`` (default): positions only (``t,x,y,z,phi``), one 1 s cycle sampled at N rows, so the
  derivatives come from the spline and carry its rounding noise (a local maximum every few
  samples of the torques). The as-run evaluation stays at 10 kHz (10,001 samples); this is
  where a per-peak prominence scan would be quadratic in the rows, and where, without the
  prominence floor, ``auto`` would take noise for critical points;
- ``slow``: positions and derivatives (``t,x,y,z,phi,xd,...``) of a cycle of N/10,000 s at
  10 kHz, so the as-run evaluation has N samples too.

The time is the wall time of the whole command (reading, the condition numbers, the schedule,
the as-run evaluations, the summary), best of ``--repeat``. Writing the CSVs is not timed. Needs
the ``pmc`` binary (``cargo build --release -p pmc-cli``) and the ``pmc`` package (for
``pmc.adept_cycle``).
"""

from __future__ import annotations

import argparse
import json
import subprocess
import tempfile
import time
from pathlib import Path

import numpy as np

import pmc

ROOT = Path(__file__).resolve().parent.parent


def write_csv(path: Path, rows: int, kind: str) -> None:
    if kind == "fine":
        c = pmc.adept_cycle(1.0, samples=rows)
        data = np.column_stack([c.t, c.x])
        header = "t,x,y,z,phi"
    else:
        c = pmc.adept_cycle(10_000.0 / (rows - 1), samples=rows)
        data = np.column_stack([c.t, c.x, c.xd, c.xdd])
        header = "t,x,y,z,phi,xd,yd,zd,phid,xdd,ydd,zdd,phidd"
    np.savetxt(path, data, delimiter=",", header=header, comments="", fmt="%.17g")


def run(exe: Path, csv: Path, method: str) -> tuple[float, dict]:
    start = time.perf_counter()
    out = subprocess.run(
        [str(exe), "schedule", "--trajectory", str(csv), "--method", method, "--json"],
        check=True,
        capture_output=True,
        text=True,
    ).stdout
    return time.perf_counter() - start, json.loads(out)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rows", default="10000,40000,160000,640000,1000000")
    ap.add_argument("--method", default="auto")
    ap.add_argument("--kind", choices=["fine", "slow"], default="fine")
    ap.add_argument("--repeat", type=int, default=1)
    ap.add_argument("--pmc", type=Path, default=ROOT / "target" / "release" / "pmc")
    args = ap.parse_args()
    sizes = [int(s) for s in args.rows.split(",")]
    print(f"pmc schedule --trajectory FILE --method {args.method}  ({args.kind} CSVs)")
    print(f"{'rows':>9} {'time (s)':>9} {'us/row':>8} {'vs previous':>11} {'critical points':>16} {'peak torque cut':>16}")
    per_row = []
    with tempfile.TemporaryDirectory() as tmp:
        for n in sizes:
            csv = Path(tmp) / f"cycle_{n}.csv"
            write_csv(csv, n, args.kind)
            best, s = min((run(args.pmc, csv, args.method) for _ in range(args.repeat)), key=lambda r: r[0])
            csv.unlink()
            per_row.append(best / n)
            # Per-row time over the previous size's: 1 for a linear cost, 4 for a quadratic one
            # at 4x the rows (fixed costs make it below 1 at the small sizes).
            ratio = f"{per_row[-1] / per_row[-2]:.2f}" if len(per_row) > 1 else "-"
            print(
                f"{n:>9} {best:>9.2f} {1e6 * best / n:>8.2f} {ratio:>11} {len(s['critical_points']):>16}"
                f" {100 * s['peak_torque_reduction']:>15.1f}%"
            )
    print(f"per-row time, {sizes[-1]} rows over {sizes[0]} rows: {per_row[-1] / per_row[0]:.2f}")


if __name__ == "__main__":
    main()
