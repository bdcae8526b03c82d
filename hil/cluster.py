"""Dask distributed for the work that splits: a LocalCluster over this machine's cores
(loopback only) or a scheduler's address. Dask is an extra (``enps-hil[sweep]``); what uses
this runs in one process without it."""

from __future__ import annotations

import os
from contextlib import contextmanager

from hil.errors import HilError


def dask_available() -> bool:
    try:
        import dask.distributed  # noqa: F401
    except ImportError:
        return False
    return True


@contextmanager
def dask_client(what: str, workers: int | None = None, scheduler: str | None = None,
                dashboard: bool = True):
    """A ``dask.distributed.Client``: on ``scheduler`` if given, else on a LocalCluster of
    ``workers`` processes (None: one per core), closed on leaving.

    :raises HilError: Dask is not installed, or the scheduler cannot be reached
    """
    if not dask_available():
        where = f"--scheduler {scheduler}" if scheduler else f"--workers {workers}"
        raise HilError(f"{what} {where}: needs Dask (pip install 'enps-hil[sweep]')")
    from dask.distributed import Client, LocalCluster

    cluster = None
    if scheduler is None:
        n = workers or os.cpu_count() or 1
        # loopback only: this machine's cores, no listening on the network
        cluster = LocalCluster(n_workers=n, threads_per_worker=1, processes=True, host="127.0.0.1",
                               dashboard_address="127.0.0.1:0" if dashboard else None)
        client = Client(cluster)
    else:
        try:
            client = Client(scheduler, timeout=10)
        except (OSError, TimeoutError, ValueError) as exc:
            raise HilError(f"{what} --scheduler {scheduler}: cannot connect ({exc})") from None
    try:
        yield client
    finally:
        client.close()
        if cluster is not None:
            cluster.close()


def describe(client, dashboard: bool = True) -> str:
    """'N Dask workers (address), dashboard URL' for a progress line."""
    n = len(client.scheduler_info()["workers"])
    link = f", dashboard {client.dashboard_link}" if dashboard and client.dashboard_link else ""
    return f"{n} Dask workers ({client.scheduler.address}){link}"
