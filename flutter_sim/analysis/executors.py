"""Running independent cases and writing their results: a local process pool (one BLAS thread per
worker) or a Dask distributed cluster, results in task order; CSV and JSON files.

Shared by the sweeps (Figs. 9, 10), escape times and bifurcation diagrams.
"""

from __future__ import annotations

import csv
import json
import math
import os
import sys
from concurrent.futures import ProcessPoolExecutor, as_completed
from pathlib import Path
from typing import Any, Callable, Sequence

from threadpoolctl import threadpool_limits

__all__ = ["execute", "write_csv", "write_json"]

_WORKER_MODEL = None


def _init_worker(model) -> None:
    global _WORKER_MODEL
    _WORKER_MODEL = model
    # One BLAS thread per worker: the pool already fills the cores, and a multi-threaded BLAS
    # in every worker on small (36 x 36) matrices only oversubscribes them.
    threadpool_limits(1)


def _call_in_worker(fn: Callable, args: tuple):
    return fn(_WORKER_MODEL, *args)


def _call_with_model(model, fn: Callable, args: tuple):
    with threadpool_limits(1):  # as in _init_worker: the cluster's processes fill the cores
        return fn(model, *args)


def _progress(total: int, enabled: bool, desc: str):
    from tqdm import tqdm

    return tqdm(total=total, desc=desc, file=sys.stderr, disable=not enabled, leave=False,
                dynamic_ncols=True)


def execute(fn: Callable, tasks: Sequence[tuple], model, *, workers: int | None,
             scheduler: Any, progress: bool, desc: str) -> list:
    """fn(model, *task) for every task; results in task order."""
    results: list = [None] * len(tasks)
    bar = _progress(len(tasks), progress, desc)
    try:
        if scheduler is not None:
            from dask.distributed import Client, as_completed as dask_completed

            own = not isinstance(scheduler, Client)
            client = Client(scheduler) if own else scheduler
            try:
                remote_model = client.scatter(model, broadcast=True)
                futures = [client.submit(_call_with_model, remote_model, fn, t, pure=False)
                           for t in tasks]
                index = {f.key: i for i, f in enumerate(futures)}
                for fut in dask_completed(futures):
                    results[index[fut.key]] = fut.result()
                    bar.update(1)
            finally:
                if own:
                    client.close()
            return results
        n_workers = (os.cpu_count() or 1) if workers is None else int(workers)
        if n_workers < 1:
            raise ValueError(f"workers = {workers!r} must be >= 1")
        if n_workers == 1 or len(tasks) <= 1:
            with threadpool_limits(1):  # as the workers: same round-off, same chaotic cases
                for i, t in enumerate(tasks):
                    results[i] = fn(model, *t)
                    bar.update(1)
            return results
        with ProcessPoolExecutor(max_workers=min(n_workers, len(tasks)), initializer=_init_worker,
                                 initargs=(model,)) as pool:
            futures = {pool.submit(_call_in_worker, fn, t): i for i, t in enumerate(tasks)}
            for fut in as_completed(futures):
                results[futures[fut]] = fut.result()
                bar.update(1)
        return results
    finally:
        bar.close()


def write_csv(path: str | Path, header: Sequence[str], rows) -> Path:
    """A CSV file of header and rows (values as _fmt writes them: repr floats, '' for NaN)."""
    p = Path(path)
    p.parent.mkdir(parents=True, exist_ok=True)
    with p.open("w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(header)
        for row in rows:
            w.writerow([_fmt(v) for v in row])
    return p


def write_json(data: dict, path: str | Path) -> Path:
    p = Path(path)
    p.parent.mkdir(parents=True, exist_ok=True)
    p.write_text(json.dumps(data, indent=1) + "\n")
    return p


def _fmt(v) -> str:
    if isinstance(v, bool):
        return "1" if v else "0"
    if isinstance(v, float):
        return "" if not math.isfinite(v) else repr(v)
    return str(v)
