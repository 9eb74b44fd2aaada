"""Design studies from Python: ``pmc.study``, locally or on a Dask cluster.

The study is the scenario's ``[study]`` section (``docs/study.md``), checked and its points drawn
by ``StudyPlan`` (the same code as ``pmc study``). Locally its points run in parallel on a rayon
pool inside the extension, without the GIL; every parallel section inside a point (the schedule's
frequency searches, the path tables) runs on that pool too. With a ``dask.distributed.Client``
they are mapped over the cluster in batches: each task runs one batch on one thread of its worker
(``threads`` threads if given) and returns the batch's records (small JSON texts, no
trajectories), which this process commits to the store as they arrive. Either way a rerun skips the points in the store, and the table is built from the
records in point order, so that the local and the distributed run give the same table.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

from ._pmc import StudyPlan, StudyStore

#: Points per Dask task when ``batch_size`` is not given: enough to amortise a task's overhead
#: (about a millisecond on a ``LocalCluster``) over points of 10-100 ms each.
DEFAULT_BATCH_SIZE = 16


def _plan(spec: str | os.PathLike[str]) -> StudyPlan:
    """The plan of a scenario file (relative paths against its directory) or of TOML text."""
    text = str(spec)
    if "\n" not in text and Path(text).is_file():
        path = Path(text).resolve()
        return StudyPlan(path.read_text(), path.parent)
    return StudyPlan(text, Path.cwd())


def _run_batch(plan: StudyPlan, indices: list[int], threads: int) -> list[str]:
    """One Dask task: the records of a batch of points (run on ``threads`` threads, GIL released)."""
    return plan.run_batch(indices, threads=threads)


def _distributed(
    plan: StudyPlan, client: Any, store: StudyStore | None, batch_size: int, threads: int
) -> list[str]:
    from dask.distributed import as_completed

    keys = plan.keys()
    records: list[str | None] = [store.get(k) if store is not None else None for k in keys]
    pending = [i for i, r in enumerate(records) if r is None]
    batches = [pending[i : i + batch_size] for i in range(0, len(pending), batch_size)]
    if batches:
        shipped = client.scatter(plan, broadcast=True)
        futures = [client.submit(_run_batch, shipped, b, threads, pure=False) for b in batches]
        where = {f.key: b for f, b in zip(futures, batches)}
        for future, batch_records in as_completed(futures, with_results=True):
            for i, record in zip(where[future.key], batch_records):
                if store is not None:
                    store.put(record)
                records[i] = record
    return [r for r in records if r is not None]


def study(
    spec: str | os.PathLike[str],
    client: Any = None,
    store: str | os.PathLike[str] | None = None,
    threads: int | None = None,
    batch_size: int = DEFAULT_BATCH_SIZE,
) -> Any:
    """Run a design study and return its table as a pandas DataFrame, one row per point.

    Parameters
    ----------
    spec
        A scenario TOML file with a ``[study]`` section (relative paths against its directory),
        or the TOML text itself (relative paths against the current directory).
    client
        ``None``: run here, in parallel on ``threads`` threads. A ``dask.distributed.Client``:
        map the points over its cluster in batches of ``batch_size``.
    store
        The store directory: the points already there are skipped, the others committed as they
        finish; ``None`` keeps nothing.
    threads
        Threads of the local run (default: one per core); with a client, threads of each task
        (default one, so that a worker runs no more threads than its Dask threads). Every
        parallel section of a point runs on these threads.
    batch_size
        Points per Dask task.

    Returns
    -------
    pandas.DataFrame
        The columns of ``pmc study``'s table, in its order (``docs/study.md``).

    Raises
    ------
    InvalidSettingError
        A bad study: an unknown key path, an empty range, a motor missing from the catalogue;
        or the store is in use by another run.
    """
    import pandas as pd  # type: ignore[import-untyped]

    plan = _plan(spec)
    if client is None:
        records = plan.run(threads=threads, store=None if store is None else Path(store))
    else:
        if batch_size < 1:
            raise ValueError(f"batch_size = {batch_size}: must be at least 1")
        if threads is not None and threads < 1:
            raise ValueError(f"threads = {threads}: must be at least 1")
        opened = None if store is None else StudyStore(Path(store))
        try:
            records = _distributed(plan, client, opened, batch_size, 1 if threads is None else threads)
        finally:
            if opened is not None:
                opened.close()
    return pd.DataFrame(plan.table(records))
