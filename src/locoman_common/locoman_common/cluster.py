"""The Dask cluster that dispersion studies and batches of goals run on (docs/dispersions.md).

With no address, a ``LocalCluster`` is started on demand: one worker process per core, one
thread each, listening on 127.0.0.1, no dashboard. With an address (``tcp://host:8786``),
the client joins that cluster's scheduler, started with ``dask scheduler`` and fed by
``dask worker`` processes on any machines that have locoman installed.
"""

from __future__ import annotations

import logging
import os

from distributed import Client, LocalCluster

from locoman_common.errors import ErrorCode, Outcome


def open_client(address: str, timeout: float, workers: int = 0) -> Outcome[Client]:
    """A client of the cluster at ``address`` ("" = a new LocalCluster of ``workers``
    processes, default one per core); NOT_AVAILABLE, naming the address, when no scheduler
    answers there within ``timeout`` s."""
    if not address:
        cluster = LocalCluster(n_workers=workers or os.cpu_count() or 1, threads_per_worker=1,
                               processes=True, host="127.0.0.1", dashboard_address=None,
                               silence_logs=logging.ERROR)
        return Outcome.success(Client(cluster, set_as_default=False))
    try:
        return Outcome.success(Client(address, timeout=timeout, set_as_default=False))
    except (OSError, TimeoutError, ValueError) as error:
        return Outcome.failure(
            ErrorCode.NOT_AVAILABLE,
            f"No Dask scheduler answered at {address} within {timeout:g} s ({error}). Start "
            "one there (dask scheduler) with workers (dask worker ADDRESS), or give no "
            "address for a cluster on this machine.")


def close_client(client: Client) -> None:
    """Close ``client``, and the LocalCluster it started, if it did."""
    cluster = client.cluster
    client.close()
    if isinstance(cluster, LocalCluster):
        cluster.close()
