"""On-disk layout of a study: one Parquet file per finished chunk, written atomically.

```
OUT/
  manifest.json                 config, fingerprint, chunk size, number of chunks
  chunks/summary-000012.parquet per-run summaries and drawn inputs of chunk 12
  chunks/traces-000012.parquet  pitch and B1 at `trace_points` times, every run of chunk 12
  chunks/series-000012.parquet  full saved series of the runs below `series_runs`
  summary.parquet               all summaries, sorted by run (written at the end)
```

A chunk counts as finished when its summary file exists: the traces and series files are
written first, and every file goes to a temporary name and is renamed into place
(`os.replace`, atomic on POSIX), so a run killed mid-write leaves no half file that could
pass for a finished chunk. Parquet is written with `pyarrow`.
"""

import json
import os
import pathlib

import pandas as pd

from .config import MonteCarloConfig

MANIFEST_VERSION = 1


def _write_parquet(frame: pd.DataFrame, path: pathlib.Path) -> None:
    temporary = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    frame.to_parquet(temporary, engine="pyarrow", index=False)
    os.replace(temporary, path)


class ResultStore:
    """The output directory of one study (layout in the module docstring)."""

    def __init__(self, directory: str | os.PathLike, config: MonteCarloConfig):
        self.directory = pathlib.Path(directory)
        self.chunks = self.directory / "chunks"
        self.config = config

    def open(self) -> None:
        """Create the directory, or check that an existing one holds the same study.

        **Raises:** `ValueError` if the directory belongs to a different study (other
        inputs, seed, case, solver options or chunk size), so that a resumed run can
        never mix results.
        """
        self.chunks.mkdir(parents=True, exist_ok=True)
        manifest_path = self.directory / "manifest.json"
        manifest = {
            "version": MANIFEST_VERSION,
            "fingerprint": self.config.fingerprint(),
            "chunk_size": self.config.chunk_size,
            "num_chunks": self.config.num_chunks,
            "config": self.config.to_dict(),
        }
        if manifest_path.exists():
            existing = json.loads(manifest_path.read_text())
            if existing.get("fingerprint") != manifest["fingerprint"]:
                raise ValueError(
                    f"{self.directory} holds a different study (its manifest.json has "
                    "another config or chunk_size); resume with the same config, or give a "
                    "new --out directory."
                )
            return
        temporary = manifest_path.with_name(".manifest.json.tmp")
        temporary.write_text(json.dumps(manifest, indent=2, sort_keys=True))
        os.replace(temporary, manifest_path)

    def _path(self, kind: str, chunk: int) -> pathlib.Path:
        return self.chunks / f"{kind}-{chunk:06d}.parquet"

    def finished_chunks(self) -> set[int]:
        """Chunks whose summary file exists (see the module docstring)."""
        done = set()
        for path in self.chunks.glob("summary-*.parquet"):
            done.add(int(path.stem.split("-")[1]))
        return done

    def write_chunk(
        self,
        chunk: int,
        summary: pd.DataFrame,
        traces: pd.DataFrame,
        series: pd.DataFrame | None,
    ) -> None:
        """Write one finished chunk; the summary last, as the chunk's commit."""
        if series is not None and len(series):
            _write_parquet(series, self._path("series", chunk))
        _write_parquet(traces, self._path("traces", chunk))
        _write_parquet(summary, self._path("summary", chunk))

    def _read_all(self, kind: str) -> pd.DataFrame:
        frames = [
            pd.read_parquet(self._path(kind, chunk))
            for chunk in sorted(self.finished_chunks())
            if self._path(kind, chunk).exists()
        ]
        if not frames:
            return pd.DataFrame()
        return pd.concat(frames, ignore_index=True)

    def read_summary(self) -> pd.DataFrame:
        """All finished runs' summaries, sorted by run index."""
        frame = self._read_all("summary")
        if frame.empty:
            return frame
        return frame.sort_values("run", kind="stable").reset_index(drop=True)

    def read_traces(self) -> pd.DataFrame:
        """Long table: run, point, orbits, pitch_deg, B1_m at the trace points."""
        frame = self._read_all("traces")
        if frame.empty:
            return frame
        return frame.sort_values(["run", "point"], kind="stable").reset_index(drop=True)

    def read_series(self) -> pd.DataFrame:
        """Long table of the full saved series of the runs below `series_runs`."""
        frame = self._read_all("series")
        if frame.empty:
            return frame
        return frame.sort_values(["run", "point"], kind="stable").reset_index(drop=True)

    def write_final(self, summary: pd.DataFrame) -> pathlib.Path:
        path = self.directory / "summary.parquet"
        _write_parquet(summary, path)
        return path
