"""Chunks over a Dask distributed cluster (`distributed.Client`).

Each task is one chunk: `(config, chunk) -> frames`, a pure function of its arguments,
so a chunk gives the same bits on any worker (`sampling.py` seeds by run index, never
by worker). The client (this process) writes each chunk to disk as its future
completes, in completion order; the storage layer makes the order irrelevant.
"""

from collections.abc import Callable, Iterable

from .config import MonteCarloConfig
from .runner import simulate_chunk


def _chunk_task(config: MonteCarloConfig, chunk: int):
    # Runs on a worker; the first chunk a worker process sees compiles the batch.
    return simulate_chunk(config, chunk)


def dask_client(scheduler: str | None = None, *, workers: int = 2, processes: bool = True):
    """A `distributed.Client`: to `scheduler` (e.g. `"tcp://host:8786"`) if given, else to
    a new `LocalCluster` of `workers` single-threaded workers (`processes=False` runs
    them as threads of this process, which share its compiled code).

    **Returns:** `(client, cluster)`; `cluster` is `None` for a remote scheduler. Close
    both when done.
    """
    from distributed import Client, LocalCluster

    if scheduler is not None:
        return Client(scheduler), None
    cluster = LocalCluster(
        n_workers=workers,
        threads_per_worker=1,
        processes=processes,
        dashboard_address=None,
    )
    return Client(cluster), cluster


def run_chunks_dask(
    config: MonteCarloConfig,
    chunks: Iterable[int],
    on_chunk: Callable[[int, tuple], None],
    client,
) -> None:
    """Submit one task per chunk to `client`; call `on_chunk(chunk, frames)` as each ends."""
    from distributed import as_completed

    chunks = list(chunks)
    futures = {
        client.submit(_chunk_task, config, chunk, key=f"jaxtether-chunk-{chunk}", pure=False): chunk
        for chunk in chunks
    }
    for future in as_completed(futures):
        on_chunk(futures[future], future.result())
        future.release()
