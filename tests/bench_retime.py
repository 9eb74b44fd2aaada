"""Speed of ``pmc.retime(method="optimal")`` on a 6-joint UR5 (example-robot-data, Pinocchio's
``rnea``), ~1,000 path samples, with the dynamics given three ways:

(a) ``rnea`` as a per-sample Python callable;
(b) the same, vectorized (one call per batch of rows; the batch is a Python loop over ``rnea``,
    as it is for any per-point dynamics library);
(c) TOPP-RA's ``a, b, c`` at the samples, computed beforehand with ``rnea`` (that time shown
    apart).

For (a) and (b) it prints the share of the time spent inside the callable, and every time as a
ratio to (c) measured in the same run. Not a test::

    python tests/bench_retime.py [--samples 1001] [--repeat 3]
"""

from __future__ import annotations

import argparse
import importlib.metadata
import time
from pathlib import Path

import numpy as np
import pinocchio as pin
from scipy.interpolate import CubicSpline

import pmc


def ur5():
    dist = importlib.metadata.distribution("example-robot-data")
    f = next(f for f in dist.files or [] if str(f).endswith("robots/ur_description/urdf/ur5_robot.urdf"))
    model = pin.buildModelFromUrdf(str(Path(dist.locate_file(f))))
    return model, model.createData()


def path(samples: int):
    pick = np.array([-0.8, -1.3, 1.9, -2.17, -1.57, 0.0])
    lift = np.array([0.0, -1.75, 1.45, -1.27, -1.57, 0.8])
    place = np.array([0.8, -1.3, 1.9, -2.17, -1.57, 1.6])
    s = np.linspace(0.0, 1.0, samples)
    ctrl = 2.0 * lift - 0.5 * (pick + place)
    w = s[:, None]
    return s, (1 - w) ** 2 * pick + 2 * w * (1 - w) * ctrl + w**2 * place


class Timed:
    """A callable that counts its calls and the time spent inside."""

    def __init__(self, f):
        self.f, self.calls, self.seconds = f, 0, 0.0

    def __call__(self, *args):
        t0 = time.perf_counter()
        out = self.f(*args)
        self.seconds += time.perf_counter() - t0
        self.calls += 1
        return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--samples", type=int, default=1001)
    ap.add_argument("--repeat", type=int, default=3, help="best of this many runs")
    args = ap.parse_args()
    model, data = ur5()
    s, q = path(args.samples)
    limits = dict(torque_limit=model.effortLimit, velocity_limit=model.velocityLimit, method="optimal")
    duration = 1.0

    def rnea(q_, v, a):
        return pin.rnea(model, data, q_, v, a)

    def rnea_batch(q_, v, a):
        return np.array([pin.rnea(model, data, *row) for row in zip(q_, v, a)])

    def best(run):
        out = None
        for _ in range(args.repeat):
            t0 = time.perf_counter()
            result = run()
            elapsed = time.perf_counter() - t0
            if out is None or elapsed < out[0]:
                out = (elapsed, result)
        return out

    rows = []
    for name, f, vectorized in [("(a) per-sample callable", rnea, False), ("(b) vectorized callable", rnea_batch, True)]:
        timed = []

        def run(f=f, vectorized=vectorized):
            t = Timed(f)
            timed.append(t)
            return pmc.retime(s, q, duration, t, vectorized=vectorized, **limits)

        elapsed, r = best(run)
        t = min(timed, key=lambda x: x.seconds)
        rows.append((name, elapsed, r.bound, t.calls, t.seconds / elapsed))

    t0 = time.perf_counter()
    sp = CubicSpline(s, q)
    qs, qss = sp(s, 1), sp(s, 2)
    zero = np.zeros_like(q)
    c = rnea_batch(q, zero, zero)
    a = rnea_batch(q, zero, qs) - c
    b = rnea_batch(q, qs, qss) - c
    t_abc = time.perf_counter() - t0
    elapsed, r = best(lambda: pmc.retime(s, q, duration, a=a, b=b, c=c, **limits))
    rows.append(("(c) a, b, c given", elapsed, r.bound, 0, 0.0))

    ref = rows[-1][1]
    print(f"UR5, {args.samples} samples, duration {duration} s, optimal, best of {args.repeat}")
    print(f"{'dynamics':<26} {'time (ms)':>10} {'x (c)':>7} {'bound':>9} {'calls':>8} {'in callable':>12}")
    for name, elapsed, bound, calls, share in rows:
        print(f"{name:<26} {elapsed * 1e3:>10.1f} {elapsed / ref:>7.1f} {bound:>9.5f} {calls:>8d} {share:>11.0%}")
    print(f"(c)'s a, b, c computed beforehand with rnea in {t_abc * 1e3:.1f} ms (3 x {len(s)} calls)")


if __name__ == "__main__":
    main()
