"""Dask clusters: an existing ``dask.distributed`` scheduler, a local cluster, or neither.

With neither, galton runs embedded (its own threads, no Dask process). With a client, the
runners hand out batches of drops (and studies their points) as Dask tasks; each worker
runs the Numba kernel on its batch and sends the result back, and the calling process is the
one writer of the Zarr store, region by region as batches finish. Workers therefore need
galton installed, but no storage shared with the client. A worker lost mid-batch costs
that batch, which the scheduler runs again elsewhere; every drop's result depends on the
seed and its index alone, so the ensemble is the same drop for drop.
"""

import os
from contextlib import contextmanager

from .errors import ConfigError

#: Times a task that raised is retried before the run fails.
TASK_RETRIES = 2


@contextmanager
def dask_client(scheduler=None, workers=None):
    """A ``distributed.Client`` for the run, or None for the embedded runner.

    Parameters
    ----------
    scheduler : str, optional
        Address of a running scheduler (``tcp://host:8786``; ``dask scheduler`` prints it).
    workers : int, optional
        Start a local cluster of this many worker processes on the loopback interface, each
        with one task thread and an equal share of the cores for Numba, and close it after.

    The client is not made Dask's default scheduler: only galton's tasks go to the cluster,
    while the analyses read the store in this process.

    Raises
    ------
    ConfigError
        For both given, a worker count below 1 or a scheduler that does not answer.
    """
    if scheduler is None and workers is None:
        yield None
        return
    if scheduler is not None and workers is not None:
        raise ConfigError("--workers", workers, "give --scheduler (an existing cluster) or --workers (a local one), "
                          "not both")
    from distributed import Client, LocalCluster

    if scheduler is not None:
        try:
            client = Client(scheduler, timeout="10s", set_as_default=False)
        except (OSError, TimeoutError, ValueError) as exc:
            raise ConfigError("--scheduler", scheduler, f"no Dask scheduler answers there ({exc})") from None
        with client:
            yield client
        return
    if isinstance(workers, bool) or not isinstance(workers, int) or workers < 1:
        raise ConfigError("--workers", workers, "must be a whole number >= 1")
    threads = max(1, (os.cpu_count() or 1) // workers)
    with LocalCluster(n_workers=workers, threads_per_worker=1, processes=True, host="127.0.0.1",
                      dashboard_address=":0", env={"NUMBA_NUM_THREADS": str(threads)}) as cluster, \
            Client(cluster, set_as_default=False) as client:
        yield client


def unique_key(kind, first_drop):
    """A task key that no other run's task on a shared scheduler can have."""
    import uuid

    return f"galton-{kind}-{first_drop}-{uuid.uuid4().hex}"


def run_points(function, arguments, client=None, kind="point", per_worker=None, stop=None):
    """Yield ``(index, function(*arguments[index]))`` for every index: in order, here, or
    as a Dask cluster finishes them (each a task, retried if it raises, rerun elsewhere if
    its worker is lost). ``function`` must be importable by the workers (a module-level
    function); ``kind`` names the tasks on the scheduler's dashboard.

    ``per_worker`` bounds the tasks in flight to that many per worker (large results: a
    DEM batch's histories), None submits all at once. Once ``stop()`` is true no task is
    started; those in flight still arrive.
    """
    stop = stop or (lambda: False)
    if client is None:
        for index, args in enumerate(arguments):
            if stop():
                return
            yield index, function(*args)
        return
    from distributed import as_completed

    waiting = list(enumerate(arguments))
    waiting.reverse()  # popped from the end, in order
    limit = len(waiting) if per_worker is None else per_worker * max(1, len(client.nthreads()))
    index_of = {}

    def submit():
        index, args = waiting.pop()
        future = client.submit(function, *args, retries=TASK_RETRIES, key=unique_key(kind, index))
        index_of[future] = index
        return future

    running = as_completed([submit() for _ in range(min(limit, len(waiting)))], with_results=True,
                           loop=client.loop)
    for future, result in running:
        if waiting and not stop():
            running.add(submit())
        yield index_of.pop(future), result
        future.release()
