"""Sweeps: one function over a grid of settings x seeds, on Dask distributed.

    units = sweeps.grid(setting=["dissertation", "plain_sgd_sampled"], seed=[1, 2, 3])
    with sweeps.connect(scheduler=None, n_workers=2) as client:    # an embedded LocalCluster
        table = sweeps.run_sweep(my_unit, units, "build/interactive/sweeps/a2c", client, fixed=dict(n_maps=10))

* **A unit** is one call ``fn(**fixed, **params)`` for one grid point ``params`` (plain values:
  str, int, float, bool). It returns a dict of scalars (one row) or a DataFrame (its rows). The
  table has one row per unit (per returned row), the unit's parameters as its first columns,
  then the results, ``error`` (None, or the unit's exception and traceback) and ``seconds``
  (the unit's run time; the only column that depends on the machine).
* **Seeds come from the grid**: a unit gets nothing from its worker, so the table does not
  depend on which worker ran what, nor on how many there were.
* **Engine**: a :class:`dask.distributed.Client` (:func:`connect`): to the scheduler named by
  ``scheduler`` or by the environment variable ``GAN_RL_SCHEDULER``, else to an embedded
  ``LocalCluster`` sized to this machine (one process per core, one thread each). Its
  dashboard link is printed. Workers of an outside cluster must be able to import this
  repository's ``helpers`` and read the files the units read (e.g. a shared filesystem).
* **Reliability**: each finished unit is written at once, atomically, to
  ``folder/units/<key>.json`` (the key hashes the function, ``fixed``, ``params`` and the code of
  ``helpers/``, so a result made by other code or other arguments is never reused). Run
  again, the sweep skips units whose file is there (it resumes); units that raised are run
  again. A unit whose worker dies is run again by Dask on another worker (up to
  ``distributed.scheduler.allowed-failures`` times, then it is reported as an error), so a
  killed worker loses nothing. A unit that raises is a row with its ``error``; the sweep goes on.

:func:`map_units` is the lower level (no files, exceptions propagate): ``helpers.a2c.train_a2c``
deals its chunks of runs through it.
"""
import atexit
import dataclasses
import hashlib
import itertools
import json
import logging
import os
import sys
import time
import traceback
import uuid
import warnings
from contextlib import closing
from pathlib import Path

import numpy as np
import pandas as pd

from helpers.artifacts import atomic_path
from helpers.paths import relative, repo_path

SCHEDULER_ENV = "GAN_RL_SCHEDULER"
DASHBOARD_ADDRESS = ":8787"    # Dask's usual port; another free one if it is taken
RESERVED = ("error", "seconds")


class SchedulerError(RuntimeError):
    """The Dask scheduler named by a parameter or by GAN_RL_SCHEDULER cannot be reached."""


# ----------------------------------------------------------------------------- grid

def _plain(value, what):
    """A grid value or result as a plain Python scalar (numpy scalars included)."""
    if isinstance(value, np.generic):
        value = value.item()
    if value is None or isinstance(value, (str, bool, int, float)):
        return value
    raise TypeError(f"{what} = {value!r} is not a plain value (str, int, float, bool or None)")


def grid(**axes):
    """Every combination of the axes' values, as a list of dicts, the last axis varying fastest:
    ``grid(setting=["a", "b"], seed=[1, 2])`` -> [{setting: a, seed: 1}, {a, 2}, {b, 1}, {b, 2}]."""
    for name, values in axes.items():
        if isinstance(values, (str, bytes)) or not hasattr(values, "__iter__"):
            raise ValueError(f"grid axis {name} must be a non-empty list of values, not {values!r}")
    lists = {name: list(values) for name, values in axes.items()}
    empty = [name for name, values in lists.items() if not values]
    if empty:
        raise ValueError(f"grid axes {empty} have no values")
    return [dict(zip(lists, (_plain(v, n) for n, v in zip(lists, combo)))) for combo in itertools.product(*lists.values())]


def _describe(value):
    """A stable JSON-able stand-in for a fixed argument (dataclasses, arrays, numpy scalars)."""
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        return {type(value).__name__: dataclasses.asdict(value)}
    if isinstance(value, np.ndarray):
        return f"array{value.shape}{value.dtype}:{hashlib.sha256(np.ascontiguousarray(value).tobytes()).hexdigest()}"
    if isinstance(value, np.generic):
        return value.item()
    return repr(value)


def code_version():
    """sha256 of this repository's ``helpers`` sources: part of every unit's key, so that a unit
    is never resumed from a result that other code made."""
    h = hashlib.sha256()
    for path in sorted(Path(__file__).parent.glob("*.py")):
        h.update(path.name.encode() + b"\0" + path.read_bytes())
    return h.hexdigest()


def unit_key(fn, params, fixed=None, version=None):
    """The file name of a unit's result: a hash of the function's name, ``fixed``, ``params`` and
    the code ``version`` (default :func:`code_version`). Changing any of them makes a new unit, so
    a stale file is never mistaken for it."""
    text = json.dumps({"function": f"{fn.__module__}.{fn.__qualname__}", "fixed": fixed or {}, "params": params,
                       "code": code_version() if version is None else version}, sort_keys=True, default=_describe)
    return hashlib.sha256(text.encode()).hexdigest()[:20]


# ----------------------------------------------------------------------------- engine

def machine_workers():
    """Cores this process may use: the embedded cluster's default number of workers."""
    return len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else (os.cpu_count() or 1)


def scheduler_address(scheduler=None):
    """(address, where it was named) for an outside cluster, or (None, None) for a local one."""
    if scheduler:
        return scheduler, "the scheduler parameter"
    if os.environ.get(SCHEDULER_ENV):
        return os.environ[SCHEDULER_ENV], f"the environment variable {SCHEDULER_ENV}"
    return None, None


def connect(scheduler=None, n_workers=None, timeout=10, announce=True):
    """A Dask Client: to ``scheduler`` (or $GAN_RL_SCHEDULER), else to a new LocalCluster of
    ``n_workers`` processes (default: :func:`machine_workers`) with one thread each, which
    closes with the client (``with connect() as client: ...`` or ``client.close()``).

    An unreachable or malformed address is a :class:`SchedulerError` naming it and where it
    came from, after at most ``timeout`` seconds. ``announce`` prints the workers and the
    dashboard link.
    """
    from dask.distributed import Client

    address, source = scheduler_address(scheduler)
    if address is not None:
        try:
            client = Client(address, timeout=timeout, set_as_default=False)
        except (OSError, ValueError, TypeError) as err:
            why = str(err).strip().splitlines()[0] if str(err).strip() else type(err).__name__
            raise SchedulerError(
                f"cannot reach the Dask scheduler {address!r} (named by {source}): {why}. Start one there "
                f"(`dask scheduler`, then `dask worker {address}` on each machine), fix the address, "
                f"or leave both unset for a local cluster") from None
    else:
        with warnings.catch_warnings():
            warnings.filterwarnings("ignore", message="Port .* is already in use")
            client = Client(n_workers=n_workers or machine_workers(), threads_per_worker=1, processes=True,
                            dashboard_address=DASHBOARD_ADDRESS, set_as_default=False,
                            silence_logs=logging.CRITICAL)  # closing can log harmless heartbeat errors
    if announce:
        workers = len(client.scheduler_info().get("workers", {}))
        where = f"scheduler {address}" if address else "a local cluster"
        print(f"Dask: {workers} workers on {where}; dashboard: {client.dashboard_link}", flush=True)
    return client


_SHARED = {}  # (address, n_workers) -> the Client that calls without a client of their own share


def shared_client(scheduler=None, n_workers=None):
    """The Client that calls given no client use: made by :func:`connect` on first use, then kept
    for later calls in this process (an embedded cluster's workers start once, not once per call;
    they end with the process, or with :func:`close_shared`)."""
    key = (scheduler_address(scheduler)[0], n_workers or machine_workers())
    client = _SHARED.get(key)
    if client is None or client.status != "running":
        if not _SHARED:  # registered after Dask's own exit handlers, so it runs before them
            atexit.register(close_shared)
        client = _SHARED[key] = connect(scheduler, n_workers, announce=False)
    return client


def close_shared():
    """Close the shared clients (and their embedded clusters)."""
    while _SHARED:
        _SHARED.popitem()[1].close()


def map_units(fn, items, client=None, scheduler=None, n_workers=None, name=None, on_error=None):
    """Yield ``(i, fn(items[i]))`` for every item, in the order the units finish, computed on
    ``client`` (or on the :func:`shared_client`). An exception of a
    unit (or Dask's KilledWorker, for a unit whose workers died too often) propagates, or, with
    ``on_error``, is yielded as ``(i, on_error(exception))``. Units still pending are cancelled
    when the caller stops early (close the generator, e.g. with ``contextlib.closing``)."""
    from dask.distributed import as_completed

    items, prefix, tag = list(items), name or fn.__name__, uuid.uuid4().hex[:8]
    c = client or shared_client(scheduler, n_workers)
    futures = {c.submit(fn, item, key=f"{prefix}-{i}-{tag}", pure=False): i for i, item in enumerate(items)}
    try:
        for future in as_completed(futures, loop=c.loop):
            if future.status == "error" and on_error is not None:
                yield futures[future], on_error(future.exception())
            else:
                yield futures[future], future.result()
    finally:
        c.cancel(list(futures))


# ----------------------------------------------------------------------------- one unit

def _rows(result):
    """A unit's return value as a list of {column: plain value}."""
    if isinstance(result, pd.DataFrame):
        records = result.to_dict("records")
    elif isinstance(result, dict):
        records = [result]
    else:
        raise TypeError(f"a unit must return a dict of scalars or a DataFrame, not {type(result).__name__}")
    return [{str(k): _plain(v, f"result column {k}") for k, v in r.items()} for r in records]


def _call(job):
    """Run one unit on a worker; its exception is caught and returned with the traceback."""
    fn, fixed, params = job
    start = time.perf_counter()
    try:
        rows, error = _rows(fn(**fixed, **params)), None
        clash = sorted({c for r in rows for c in r} & (set(params) | set(RESERVED)))
        if clash:
            rows, error = [], f"ValueError: result columns {clash} clash with the unit's parameters or {RESERVED}"
    except Exception:  # noqa: BLE001 - any failure of a unit is reported in its row
        rows, error = [], traceback.format_exc()
    return {"rows": rows, "error": error, "seconds": time.perf_counter() - start}


def _lost(exc):
    """The record of a unit Dask could not finish (e.g. KilledWorker: its workers kept dying)."""
    return {"rows": [], "error": f"{type(exc).__name__}: {exc}", "seconds": float("nan")}


def _path(folder, key):
    return repo_path(folder) / "units" / f"{key}.json"


def _load(folder, key):
    """A unit's record, or None if it has none (or an unreadable one, which is then run again)."""
    try:
        return json.loads(_path(folder, key).read_text())
    except (OSError, ValueError):
        return None


def _save(folder, key, record):
    with atomic_path(_path(folder, key)) as tmp:
        tmp.write_text(json.dumps(record, indent=1))


# ----------------------------------------------------------------------------- the sweep

def run_sweep(fn, units, folder, client=None, fixed=None, scheduler=None, n_workers=None, progress=True,
              desc=None, version=None):
    """Run ``fn(**fixed, **params)`` for every ``params`` in ``units`` (see :func:`grid`) and
    return the table (module docstring). Units with a result in ``folder`` are not run again
    (those that raised are). ``client``: a Client to use (else the :func:`shared_client` for
    ``scheduler`` and ``n_workers``). ``progress``: True for a tqdm bar
    over units, False/None for none, or a tqdm-like object (``update(k)``). ``version``: the code
    version in the units' keys (default :func:`code_version`). The table's ``attrs`` say how many
    units there are, how many were resumed from ``folder`` and the unit time of those run now."""
    fixed = dict(fixed or {})
    units = [{k: _plain(v, k) for k, v in u.items()} for u in units]
    version = code_version() if version is None else version
    keys = [unit_key(fn, u, fixed, version) for u in units]
    if len(set(keys)) != len(keys):
        raise ValueError("the grid holds the same unit twice")
    clash = sorted(set(fixed) & {k for u in units for k in u})
    if clash:
        raise ValueError(f"{clash} are both fixed arguments and grid parameters")
    todo = [i for i, k in enumerate(keys) if (_load(folder, k) or {"error": "not run"})["error"] is not None]
    bar, own_bar = _bar(progress, len(units), desc or fn.__name__)
    seconds = 0.0
    try:
        bar.update(len(units) - len(todo))
        if todo:
            jobs = [(fn, fixed, units[i]) for i in todo]
            with closing(map_units(_call, jobs, client, scheduler, n_workers, fn.__name__, _lost)) as finished:
                for j, record in finished:
                    _save(folder, keys[todo[j]], {"params": units[todo[j]], **record})
                    seconds += record["seconds"]
                    bar.update(1)
    finally:
        if own_bar:
            bar.close()
    table = sweep_table(fn, units, folder, fixed, version)
    table.attrs.update(units=len(units), resumed=len(units) - len(todo), run_seconds=seconds)
    return table


def _bar(progress, total, desc):
    """(bar, whether it was made here) for run_sweep's ``progress``."""
    if progress is True:
        from tqdm import tqdm

        return tqdm(total=total, desc=desc, unit="unit", file=sys.stdout), True
    if not progress:
        return _NoBar(), False
    return progress, False


class _NoBar:
    def update(self, k=1):
        pass


def sweep_table(fn, units, folder, fixed=None, version=None):
    """The table of a sweep from the unit files in ``folder`` (every unit must have one)."""
    rows, result_columns, version = [], {}, code_version() if version is None else version
    for params in units:
        params = {k: _plain(v, k) for k, v in params.items()}
        record = _load(folder, unit_key(fn, params, fixed, version))
        if record is None:
            raise FileNotFoundError(f"{relative(folder)} has no result for the unit {params}: run the sweep first")
        for row in record["rows"] or [{}]:
            result_columns.update(dict.fromkeys(row))
            rows.append({**params, **row, "error": record["error"], "seconds": record["seconds"]})
    columns = list(dict.fromkeys(k for u in units for k in u)) + list(result_columns) + list(RESERVED)
    return pd.DataFrame(rows, columns=columns)


def unit_costs(folder):
    """One row per unit file in ``folder`` (any code version): the unit's parameters, ``seconds``
    and whether it raised. For estimating what a larger sweep of the same units would cost."""
    records = [json.loads(path.read_text()) for path in sorted(_path(folder, "*").parent.glob("*.json"))]
    rows = [{**r["params"], "seconds": r["seconds"], "failed": r["error"] is not None} for r in records]
    if not rows:
        raise FileNotFoundError(f"{relative(folder)}/units holds no unit results: run the sweep first")
    return pd.DataFrame(rows)


def failures(table):
    """The rows of units that raised: their parameters and the last line of their error."""
    bad = table[table["error"].notna()]
    return bad.assign(error=bad["error"].map(lambda e: e.strip().splitlines()[-1]))


def check_complete(table, what="sweep"):
    """Raise a one-line RuntimeError naming the units that raised (their parameters and error), if any."""
    bad = failures(table)
    if len(bad):
        first = bad.iloc[0]
        params = first.drop(list(RESERVED)).dropna().to_dict()  # a failed unit's row holds only its parameters
        raise RuntimeError(f"{len(bad)} units of the {what} raised, e.g. {params}: {first['error']} (their "
                           "tracebacks are in the table's error column; fix the cause and run the sweep again: "
                           "finished units are kept)")
