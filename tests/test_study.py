"""Design studies from Python (``pmc.study``): the same table locally and on a Dask
``LocalCluster`` of two worker processes on loopback, through the same store; the table of
``pmc study`` (Parquet, read by pyarrow) equal to ``pmc.study``'s DataFrame; the GIL released
inside the points; bad specs raise ``InvalidSettingError`` naming the key."""

from __future__ import annotations

import shutil
import subprocess
import sys
import threading
import time
from pathlib import Path

import pandas as pd
import pandas.testing as pdt
import pytest

import pmc

# 48 points: gear ratio 8-40 (8 levels) x 3 catalogue motors x 2 payloads, at 3 Hz, auto.
STUDY = """
[trajectory]
kind = "adept"
frequency = 3.0
[schedule]
method = "auto"
[study]
motors = "motors.toml"
[study.parameters]
"geometry.gear_ratio" = { min = 8, max = 40, count = 8 }
motor = ["200W", "400W", "750W"]
"payload.mass" = [0.0, 0.5]
"""


@pytest.fixture()
def study_file(tmp_path: Path, repo_root: Path) -> Path:
    shutil.copy(repo_root / "examples" / "catalogue" / "motors.toml", tmp_path / "motors.toml")
    path = tmp_path / "small.toml"
    path.write_text(STUDY)
    return path


@pytest.fixture(scope="module")
def client():
    distributed = pytest.importorskip("dask.distributed")
    cluster = distributed.LocalCluster(
        n_workers=2, threads_per_worker=1, processes=True, host="127.0.0.1", dashboard_address=None
    )
    client = distributed.Client(cluster)
    yield client
    client.close()
    cluster.close()


def test_local_and_dask_give_the_same_table(study_file: Path, tmp_path: Path, client) -> None:
    local = pmc.study(study_file, threads=2)
    assert local.shape[0] == 48
    assert (local["status"] == "ok").all()
    assert list(local.columns[:4]) == ["point", "geometry.gear_ratio", "motor", "payload.mass"]
    remote = pmc.study(study_file, client=client, store=tmp_path / "d.store", batch_size=5)
    pdt.assert_frame_equal(local, remote, check_exact=True)
    # Every point is in the store: a local rerun on it computes nothing and gives the same table.
    records = list((tmp_path / "d.store" / "points").glob("*.json"))
    assert len(records) == 48
    before = {p: p.stat().st_mtime_ns for p in records}
    again = pmc.study(study_file, store=tmp_path / "d.store")
    pdt.assert_frame_equal(local, again, check_exact=True)
    assert {p: p.stat().st_mtime_ns for p in records} == before


def test_a_dask_run_resumes_a_partial_store(study_file: Path, tmp_path: Path, client) -> None:
    store = tmp_path / "p.store"
    plan = pmc.StudyPlan(study_file.read_text(), study_file.parent)
    plan.run(indices=list(range(0, 48, 3)), store=store)
    assert len(list((store / "points").glob("*.json"))) == 16
    table = pmc.study(study_file, client=client, store=store)
    pdt.assert_frame_equal(table, pmc.study(study_file), check_exact=True)
    assert len(list((store / "points").glob("*.json"))) == 48


def test_the_cli_parquet_table_is_the_dataframe(study_file: Path, tmp_path: Path, pmc_bin: Path) -> None:
    pytest.importorskip("pyarrow")
    # 12 points: two gear ratios.
    study_file.write_text(STUDY.replace("count = 8", "count = 2"))
    table = tmp_path / "t.parquet"
    subprocess.run(
        [pmc_bin, "study", study_file, "--table", table, "--no-store", "--threads", "2"],
        check=True,
        capture_output=True,
    )
    from_cli = pd.read_parquet(table)
    frame = pmc.study(study_file)
    # pyarrow reads the integer index as int64 and the text as strings, as pandas builds them.
    pdt.assert_frame_equal(from_cli, frame, check_exact=True, check_dtype=False)
    assert from_cli["tracking_error_max_mm"].isna().all()
    assert from_cli["max_frequency_scheduled_hz"].notna().all()


def test_the_gil_is_released_inside_the_points(study_file: Path) -> None:
    ticks = 0
    done = threading.Event()

    def count() -> None:
        nonlocal ticks
        while not done.is_set():
            ticks += 1
            time.sleep(0.001)

    plan = pmc.StudyPlan(study_file.read_text(), study_file.parent)
    t = threading.Thread(target=count)
    t.start()
    start = time.perf_counter()
    plan.run(indices=[0, 1, 2, 3], threads=1)
    elapsed = time.perf_counter() - start
    done.set()
    t.join()
    # A held GIL would let the counter run only between calls (a handful of ticks).
    assert elapsed > 0.2 and ticks > 50, (elapsed, ticks)


THREADS_SCRIPT = """
import os, sys, threading, time
import pmc

def count():
    return len(os.listdir("/proc/self/task"))

plan = pmc.StudyPlan(open(sys.argv[1]).read(), os.path.dirname(sys.argv[1]))
for threads in (1, 2):
    seen, done = [], threading.Event()
    def watch():
        while not done.is_set():
            seen.append(count())
            time.sleep(0.002)
    watcher = threading.Thread(target=watch)
    watcher.start()
    time.sleep(0.05)
    before = count()
    if threads == 1:
        plan.run_batch([0, 1, 2], threads=1)
    else:
        plan.run(indices=[0, 1, 2], threads=2)
    done.set()
    watcher.join()
    print(threads, before, max(seen))
    deadline = time.monotonic() + 10
    while count() > before - 1 and time.monotonic() < deadline:  # the pool's threads end
        time.sleep(0.01)
"""


@pytest.mark.skipif(not Path("/proc/self/task").is_dir(), reason="counts threads in /proc")
def test_a_study_runs_on_the_threads_it_is_given(study_file: Path, tmp_path: Path) -> None:
    # In a fresh process, so that no other test has started rayon's global pool: a study on
    # n threads adds n threads, its nested parallel sections included, and starts no pool of
    # one thread per core.
    script = tmp_path / "threads.py"
    script.write_text(THREADS_SCRIPT)
    out = subprocess.run(
        [sys.executable, script, study_file], capture_output=True, text=True, timeout=600, check=True
    ).stdout.split("\n")
    for line in filter(None, out):
        threads, before, most = map(int, line.split())
        assert most == before + threads, line
    with pytest.raises(pmc.InvalidSettingError, match="threads = 0"):
        pmc.StudyPlan(study_file.read_text(), study_file.parent).run_batch([0], threads=0)


def test_bad_studies_raise_naming_the_key(study_file: Path) -> None:
    text = study_file.read_text()
    with pytest.raises(pmc.InvalidSettingError, match=r'"geometry.gear_raito": unknown key `gear_raito`'):
        pmc.StudyPlan(text.replace("geometry.gear_ratio", "geometry.gear_raito"), study_file.parent)
    with pytest.raises(pmc.InvalidSettingError, match="motor `9kW` is not in the catalogue"):
        pmc.StudyPlan(text.replace('"750W"', '"9kW"'), study_file.parent)
    with pytest.raises(pmc.InvalidSettingError, match="an empty list"):
        pmc.StudyPlan(text.replace("[0.0, 0.5]", "[]"), study_file.parent)
    store = study_file.parent / "l.store"
    held = pmc.StudyStore(store)
    with pytest.raises(pmc.InvalidSettingError, match="in use by another run"):
        pmc.study(study_file, store=store)
    held.close()
    pmc.StudyStore(store).close()
