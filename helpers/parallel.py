"""Dask distributed as this project's engine: a client, and one function mapped over items.

    with connect(scheduler=None, n_workers=2) as client:        # an embedded LocalCluster
        for i, result in map_units(fn, items, client): ...

:func:`connect` reaches the scheduler named by ``scheduler`` or by the environment variable
``GAN_RL_SCHEDULER``, else starts an embedded ``LocalCluster`` sized to this machine (one
process per core, one thread each). :func:`map_units` computes ``fn(item)`` for every item
(no files; exceptions propagate); ``helpers.learners.a2c.train.train_a2c`` deals its chunks of
runs through it, and ``helpers.run.sweeps`` builds resumable sweeps on it.
"""

import atexit
import logging
import os
import uuid
import warnings

SCHEDULER_ENV = "GAN_RL_SCHEDULER"
DASHBOARD_ADDRESS = ":8787"  # Dask's usual port; another free one if it is taken


class SchedulerError(RuntimeError):
    """The Dask scheduler named by a parameter or by GAN_RL_SCHEDULER cannot be reached."""

    def _render_traceback_(self):  # IPython (JupyterLab, papermill) shows this one line, not a traceback
        return [f"{type(self).__name__}: {self}"]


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
                f"or leave both unset for a local cluster"
            ) from None
    else:
        with warnings.catch_warnings():
            warnings.filterwarnings("ignore", message="Port .* is already in use")
            client = Client(
                n_workers=n_workers or machine_workers(),
                threads_per_worker=1,
                processes=True,
                dashboard_address=DASHBOARD_ADDRESS,
                set_as_default=False,
                silence_logs=logging.CRITICAL,
            )  # closing can log harmless heartbeat errors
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
