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

:func:`map_units` is the lower level (no files, exceptions propagate): ``helpers.learners.a2c.train.train_a2c``
deals its chunks of runs through it.
"""

import dataclasses
import hashlib
import itertools
import json
import sys
import time
import traceback
from contextlib import closing
from pathlib import Path

import numpy as np
import pandas as pd

from helpers.artifacts import atomic_path, digest, require
from helpers.parallel import map_units
from helpers.paths import relative, repo_path

RESERVED = ("error", "seconds")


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
    return [
        dict(zip(lists, (_plain(v, n) for n, v in zip(lists, combo)))) for combo in itertools.product(*lists.values())
    ]


def _describe(value):
    """A stable JSON-able stand-in for a fixed argument (dataclasses, arrays, numpy scalars)."""
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        return {type(value).__name__: dataclasses.asdict(value)}
    if isinstance(value, np.ndarray):
        return f"array{value.shape}{value.dtype}:{hashlib.sha256(np.ascontiguousarray(value).tobytes()).hexdigest()}"
    if isinstance(value, np.generic):
        return value.item()
    return repr(value)


def code_version(package=None):
    """sha256 of every ``.py`` file under ``package`` (default: this repository's ``helpers``, every
    subpackage included, each file named by its path): part of every unit's key, so that a unit
    is never resumed from a result that other code made."""
    package = Path(__file__).resolve().parents[1] if package is None else Path(package)
    h = hashlib.sha256()
    for path in sorted(package.rglob("*.py")):
        h.update(path.relative_to(package).as_posix().encode() + b"\0" + path.read_bytes())
    return h.hexdigest()


def input_digests(paths):
    """{repository-relative path: sha256} of the files a sweep's units read (each must exist)."""
    return {relative(require(p)): digest(p) for p in sorted(map(str, paths))}


def unit_key(fn, params, fixed=None, version=None, inputs=None):
    """The file name of a unit's result: a hash of the function's name, ``fixed``, ``params``, the
    code ``version`` (default :func:`code_version`) and ``inputs`` ({path: sha256} of the files the
    units read, :func:`input_digests`). Changing any of them makes a new unit, so a stale file is
    never mistaken for it: a retrained model upstream reruns every unit that reads it."""
    text = json.dumps(
        {
            "function": f"{fn.__module__}.{fn.__qualname__}",
            "fixed": fixed or {},
            "params": params,
            **({"inputs": inputs} if inputs else {}),
            "code": code_version() if version is None else version,
        },
        sort_keys=True,
        default=_describe,
    )
    return hashlib.sha256(text.encode()).hexdigest()[:20]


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


def run_sweep(
    fn,
    units,
    folder,
    client=None,
    fixed=None,
    scheduler=None,
    n_workers=None,
    progress=True,
    desc=None,
    version=None,
    inputs=(),
):
    """Run ``fn(**fixed, **params)`` for every ``params`` in ``units`` (see :func:`grid`) and
    return the table (module docstring). Units with a result in ``folder`` are not run again
    (those that raised are). ``client``: a Client to use (else the :func:`shared_client` for
    ``scheduler`` and ``n_workers``). ``progress``: True for a tqdm bar
    over units, False/None for none, or a tqdm-like object (``update(k)``). ``version``: the code
    version in the units' keys (default :func:`code_version`). ``inputs``: the files the units
    read (models, data), whose sha256s are part of every key. The table's ``attrs`` say how many
    units there are, how many were resumed from ``folder`` and the unit time of those run now."""
    fixed = dict(fixed or {})
    units = [{k: _plain(v, k) for k, v in u.items()} for u in units]
    version = code_version() if version is None else version
    digests = input_digests(inputs)
    keys = [unit_key(fn, u, fixed, version, digests) for u in units]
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
    table = sweep_table(fn, units, folder, fixed, version, inputs)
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


def sweep_table(fn, units, folder, fixed=None, version=None, inputs=()):
    """The table of a sweep from the unit files in ``folder`` (every unit must have one)."""
    rows, result_columns, version = [], {}, code_version() if version is None else version
    digests = input_digests(inputs)
    for params in units:
        params = {k: _plain(v, k) for k, v in params.items()}
        record = _load(folder, unit_key(fn, params, fixed, version, digests))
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
        raise RuntimeError(
            f"{len(bad)} units of the {what} raised, e.g. {params}: {first['error']} (their "
            "tracebacks are in the table's error column; fix the cause and run the sweep again: "
            "finished units are kept)"
        )
