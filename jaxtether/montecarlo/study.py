"""`run_montecarlo`: a whole study, resumable, on this machine or a Dask cluster."""

import os
import sys
import time

import pandas as pd

from .config import MonteCarloConfig
from .runner import Progress, local_mesh, run_chunks
from .storage import ResultStore


class _ProgressBar:
    """tqdm bar (done/total, runs per second, time left), or `None` when disabled."""

    def __init__(self, total: int, initial: int, enabled: bool):
        self.bar = None
        if enabled:
            from tqdm.auto import tqdm

            self.bar = tqdm(total=total, initial=initial, unit="run", desc="Monte Carlo")

    def update(self, count: int) -> None:
        if self.bar is not None:
            self.bar.update(count)

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()


def study_mesh(config: MonteCarloConfig, backend: str = "local", devices: int | None = 1):
    """The device mesh that `run_montecarlo` splits each batch over (`None`: one device).

    Raises `ValueError`, naming the option, for an unknown `backend`, `devices` below 1,
    more `devices` than JAX sees, or a `config.batch_size` that does not split evenly over
    them; called before anything is written.
    """
    if backend not in ("local", "dask"):
        raise ValueError(f"backend = {backend!r}; use 'local' or 'dask'.")
    if devices is not None and devices < 1:
        raise ValueError(f"devices = {devices}; give 1 or more local devices to split over.")
    mesh = local_mesh(devices) if backend == "local" else None
    if mesh is not None and config.batch_size % mesh.size:
        raise ValueError(
            f"batch_size = {config.batch_size} does not split over devices = {mesh.size};"
            f" use a batch_size that is a multiple of {mesh.size}."
        )
    return mesh


def run_montecarlo(
    config: MonteCarloConfig,
    out: str | os.PathLike,
    *,
    backend: str = "local",
    client=None,
    scheduler: str | None = None,
    workers: int = 2,
    processes: bool = True,
    devices: int | None = 1,
    progress: bool = True,
    on_chunk=None,
) -> pd.DataFrame:
    """Run (or resume) the study `config`, writing every finished chunk under `out`.

    **Arguments:**

    - `config`: a `MonteCarloConfig`.
    - `out`: output directory (`storage.py` has the layout). If it already holds this
      study, the finished chunks are kept and only the others run: a killed run
      restarted with the same arguments resumes and ends with the same results.
    - `backend`: `"local"` (chunks one after another in this process) or `"dask"`.
    - `client`: a `distributed.Client` to use (backend `"dask"`); else one is made for
      `scheduler` (an address) or, if that is `None`, for a new `LocalCluster` of
      `workers` workers (`processes` as in `distributed.LocalCluster`).
    - `devices`: local JAX devices to split each chunk over (`None`: all; local backend).
    - `progress`: show a progress bar.
    - `on_chunk`: optional `callback(chunk, progress)` after each chunk is on disk.

    **Returns:** the summary table of all runs, sorted by run (also `out/summary.parquet`).
    """
    mesh = study_mesh(config, backend, devices)
    store = ResultStore(out, config)
    store.open()
    done = store.finished_chunks()
    for line in store.redone:
        print(f"{out}: {line}", file=sys.stderr, flush=True)
    remaining = [chunk for chunk in range(config.num_chunks) if chunk not in done]
    done_runs = sum(
        min(config.chunk_size, config.num_runs - chunk * config.chunk_size) for chunk in done
    )
    state = Progress(config.num_runs, done_runs, done_runs, time.perf_counter())
    bar = _ProgressBar(config.num_runs, done_runs, progress)

    def finished(chunk, frames):
        summary, traces, series = frames
        store.write_chunk(chunk, summary, traces, series)
        state.done += len(summary)
        bar.update(len(summary))
        if on_chunk is not None:
            on_chunk(chunk, state)

    try:
        if backend == "local":
            run_chunks(config, remaining, finished, mesh=mesh)
        else:
            from .cluster import dask_client, run_chunks_dask

            cluster = None
            own = client is None
            if own:
                client, cluster = dask_client(scheduler, workers=workers, processes=processes)
            try:
                run_chunks_dask(config, remaining, finished, client)
            finally:
                if own:
                    client.close()
                    if cluster is not None:
                        cluster.close()
    finally:
        bar.close()
    summary = store.read_summary()
    if len(summary) != config.num_runs or set(summary["run"]) != set(range(config.num_runs)):
        raise RuntimeError(
            f"{out}: the stored chunks hold {len(summary)} of the study's {config.num_runs} "
            "runs after the study finished; run the same command again to recompute the "
            "missing chunks."
        )
    store.write_final(summary)
    return summary
