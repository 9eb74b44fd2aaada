"""Benchmark (a script, not a test): design studies, in points per second, and the overheads of
Dask and of the store.

    python tests/bench_study.py [--points 1000] [--closed-loop-points 100] [--threads 2] [--batch 16]

Measured in the same run, on the same machine:

- points per second of ``pmc.study`` run here on ``--threads`` threads (rayon, GIL released), for
  the default point (the Adept cycle at 3 Hz on a Latin hypercube over gear ratio 8-40, payload
  0-0.5 kg and the three motors of examples/catalogue/motors.toml: schedule ``auto``, torques, and the
  highest frequency per limit unscheduled and scheduled) and for a closed-loop point (the same at
  4 Hz, then three cycles under the LQR at 10 kHz);
- Dask's overhead: the same ``--points`` points mapped over a ``LocalCluster`` of ``--threads``
  single-threaded worker processes on loopback (its start not timed), against the local run;
  the issue's target is under 25 %. In wall time and in CPU time (user + system of this
  process, which holds the scheduler, and of its children, the nannies and workers, from
  ``psutil``): on a machine shared with other work the wall times move with the load, the
  CPU times much less. Once with Dask's default worker environment, once without its
  ``MALLOC_TRIM_THRESHOLD_``;
- the store's overhead per point: committing each record (temporary file, rename) and
  reading it back, against the point's own time; the target is under 1 %.

Needs the ``pmc`` package, pandas and dask[distributed].
"""

from __future__ import annotations

import argparse
import shutil
import tempfile
import time
from pathlib import Path

import pandas.testing as pdt
import psutil

import pmc

ROOT = Path(__file__).resolve().parent.parent


def study_text(points: int, frequency: float, controller: str) -> str:
    return f"""
[trajectory]
kind = "adept"
frequency = {frequency}
[schedule]
method = "auto"
[study]
sampling = "latin"
samples = {points}
seed = 1
motors = "motors.toml"
[study.parameters]
"geometry.gear_ratio" = {{ min = 8, max = 40 }}
"payload.mass" = {{ min = 0.0, max = 0.5 }}
motor = ["200W", "400W", "750W"]
controller = ["{controller}"]
"""


def timed(f):
    start = time.perf_counter()
    out = f()
    return out, time.perf_counter() - start


def cpu_seconds() -> float:
    """User + system CPU time of this process and of its children, alive or reaped (s)."""
    me = psutil.Process()
    procs = [me, *me.children(recursive=True)]
    total = 0.0
    for p in procs:
        try:
            t = p.cpu_times()
        except psutil.NoSuchProcess:
            continue
        total += t.user + t.system + (t.children_user + t.children_system if p is me else 0.0)
    return total


def cpu_timed(f):
    c0 = cpu_seconds()
    out, wall = timed(f)
    return out, wall, cpu_seconds() - c0


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--points", type=int, default=1000)
    parser.add_argument("--closed-loop-points", type=int, default=100)
    parser.add_argument("--threads", type=int, default=2)
    parser.add_argument("--batch", type=int, default=16)
    args = parser.parse_args()
    import dask
    from dask.distributed import Client, LocalCluster

    with tempfile.TemporaryDirectory() as tmp:
        d = Path(tmp)
        shutil.copy(ROOT / "examples" / "catalogue" / "motors.toml", d / "motors.toml")
        open_loop = d / "open.toml"
        open_loop.write_text(study_text(args.points, 3.0, "none"))
        closed = d / "closed.toml"
        closed.write_text(study_text(args.closed_loop_points, 4.0, "lqr"))

        local, t_local, c_local = cpu_timed(lambda: pmc.study(open_loop, threads=args.threads))
        print(f"default point:     {args.points} points in {t_local:.1f} s on {args.threads} threads: "
              f"{args.points / t_local:.1f} points/s ({(local['status'] == 'ok').sum()} ok); "
              f"CPU {c_local:.1f} s, {c_local / args.points * 1e3:.0f} ms per point")
        loop, t_loop = timed(lambda: pmc.study(closed, threads=args.threads))
        n = args.closed_loop_points
        print(f"closed-loop point: {n} points in {t_loop:.1f} s on {args.threads} threads: "
              f"{n / t_loop:.1f} points/s ({(loop['status'] == 'ok').sum()} ok)")

        # Dask's nanny starts its workers with MALLOC_TRIM_THRESHOLD_=65536 (its default
        # `distributed.nanny.pre-spawn-environ`), which also fixes glibc's mmap threshold at
        # 128 kB: every larger allocation of a point is then an mmap and munmap. Measured both
        # with Dask's defaults and with that variable left out of the workers' environment.
        environ = dict(dask.config.get("distributed.nanny.pre-spawn-environ"))
        untrimmed = {k: v for k, v in environ.items() if k != "MALLOC_TRIM_THRESHOLD_"}
        for label, env in [("dask defaults", environ), ("no malloc trim", untrimmed)]:
            with dask.config.set({"distributed.nanny.pre-spawn-environ": env}), LocalCluster(
                n_workers=args.threads, threads_per_worker=1, processes=True,
                host="127.0.0.1", dashboard_address=None,
            ) as cluster, Client(cluster) as client:
                client.run(lambda: None)
                remote, t_dask, c_dask = cpu_timed(
                    lambda: pmc.study(open_loop, client=client, batch_size=args.batch)
                )
            pdt.assert_frame_equal(local, remote, check_exact=True)
            overhead = t_dask / t_local - 1
            print(f"dask LocalCluster, {label}: {args.points} points in {t_dask:.1f} s ({args.threads} workers "
                  f"x 1 thread, batches of {args.batch}): {overhead * 100:+.1f} % against local (target < 25 %); "
                  f"same table")
            print(f"    CPU {c_dask:.1f} s (scheduler, nannies, workers) against {c_local:.1f} s local: "
                  f"{(c_dask / c_local - 1) * 100:+.1f} %")

        plan = pmc.StudyPlan(open_loop.read_text(), d)
        records = plan.run(indices=list(range(min(args.points, 200))), threads=args.threads)
        store = pmc.StudyStore(d / "bench.store")
        keys = [r.split('"key":"', 1)[1].split('"', 1)[0] for r in records]
        _, t_put = timed(lambda: [store.put(r) for r in records])
        _, t_get = timed(lambda: [store.get(k) for k in keys])
        store.close()
        per_point = t_local / args.points
        per_store = (t_put + t_get) / len(records)
        print(f"store:             {per_store * 1e3:.3f} ms per point (commit {t_put / len(records) * 1e3:.3f} ms, "
              f"read {t_get / len(records) * 1e3:.3f} ms) against {per_point * 1e3:.1f} ms per point "
              f"on {args.threads} threads: {per_store / per_point * 100:.2f} % (target < 1 %)")


if __name__ == "__main__":
    main()
