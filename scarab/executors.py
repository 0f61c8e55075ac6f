"""Where a sweep's runs execute: local processes, or a dask.distributed cluster.

Both are `concurrent.futures` executors, so the sweep submits and collects the same way:
`local` is a ProcessPoolExecutor (one process per core), `cluster` the executor of a
dask.distributed Client connected to a scheduler address. On a cluster each worker writes
its run folders at the path it is given (a file system the workers share) and sends the
results back.
"""

import os
from concurrent.futures import ProcessPoolExecutor
from contextlib import contextmanager

from .errors import SweepError

CONNECT_TIMEOUT_S = 10.0  # s a scheduler has to answer


@contextmanager
def local(workers=None, initializer=None):
    """A pool of `workers` processes (default: one per core), each starting with
    `initializer()` if given."""
    with ProcessPoolExecutor(max_workers=workers or os.cpu_count() or 1, initializer=initializer) as pool:
        yield pool


@contextmanager
def cluster(address):
    """The executor of a dask.distributed Client connected to the scheduler at `address`
    (e.g. tcp://10.0.0.5:8786); SweepError if dask is missing or the scheduler does not answer."""
    try:
        from distributed import Client
    except ImportError:
        raise SweepError("--scheduler needs dask.distributed: pip install 'scarab-dem[cluster]'") from None
    try:
        client = Client(address, timeout=CONNECT_TIMEOUT_S)
    except (OSError, TimeoutError, ValueError) as exc:
        raise SweepError(f"cannot reach the dask scheduler at {address!r}: {exc}") from None
    with client:
        yield client.get_executor()


def executor(scheduler=None, workers=None, initializer=None):
    """`cluster(scheduler)` when a scheduler address is given, else `local(workers,
    initializer)` (a cluster's workers start as the cluster starts them)."""
    return local(workers, initializer) if scheduler is None else cluster(scheduler)
