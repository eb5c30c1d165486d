"""On-disk layout of a study: one Parquet file per finished chunk, written atomically.

```
OUT/
  manifest.json                 config, fingerprint, chunk size, number of chunks
  chunks/summary-000012.parquet per-run summaries and drawn inputs of chunk 12
  chunks/traces-000012.parquet  pitch and B1 at `trace_points` times, every run of chunk 12
  chunks/series-000012.parquet  full saved series of the runs below `series_runs`
  summary.parquet               all summaries, sorted by run (written at the end)
```

A chunk counts as finished when every file it should have exists and has the SHA-256
recorded for it in `manifest.json` (`"chunks"`): the traces and series files are written
first, the summary last, every file to a temporary name renamed into place (`os.replace`,
atomic on POSIX), and the manifest's digests are updated (atomically too) once the
chunk's files are in place. On resume every chunk is verified: a missing, truncated or
altered file makes its chunk run again, and `ResultStore.redone` says which and why. A
chunk whose files are whole but not yet in the manifest (a run killed between the two
writes, or a study written before digests were kept) is read back in full and adopted
if its tables have the expected runs. Parquet is written with `pyarrow`.
"""

import json
import os
import pathlib

import pandas as pd

from ..io.safety import atomic_path, atomic_write_text, sha256_file
from .config import MonteCarloConfig

MANIFEST_VERSION = 2


def _write_parquet(frame: pd.DataFrame, path: pathlib.Path) -> None:
    with atomic_path(path) as temporary:
        frame.to_parquet(temporary, engine="pyarrow", index=False)


class ResultStore:
    """The output directory of one study (layout in the module docstring)."""

    def __init__(self, directory: str | os.PathLike, config: MonteCarloConfig):
        self.directory = pathlib.Path(directory)
        self.chunks = self.directory / "chunks"
        self.config = config
        self.redone: list[str] = []
        self._verified = None
        self._manifest = None

    @property
    def manifest(self) -> dict:
        """The study's manifest (read from disk if `open` was not called)."""
        if self._manifest is None:
            path = self.directory / "manifest.json"
            if not path.exists():
                raise ValueError(
                    f"{path} is missing: {self.directory} holds no study; run the study first."
                )
            self._manifest = read_manifest(path)
            self._manifest.setdefault("chunks", {})
        return self._manifest

    def open(self) -> None:
        """Create the directory, or check that an existing one holds the same study.

        **Raises:** `ValueError` if the directory belongs to a different study (other
        inputs, seed, case, solver options, summary subdivisions or chunk size), so that
        a resumed run can never mix results, or if its `manifest.json` cannot be read.
        """
        self.chunks.mkdir(parents=True, exist_ok=True)
        manifest_path = self.directory / "manifest.json"
        manifest = {
            "version": MANIFEST_VERSION,
            "fingerprint": self.config.fingerprint(),
            "chunk_size": self.config.chunk_size,
            "num_chunks": self.config.num_chunks,
            "config": self.config.to_dict(),
            "chunks": {},
        }
        self.redone = []
        if manifest_path.exists():
            existing = read_manifest(manifest_path)
            if existing.get("fingerprint") != manifest["fingerprint"]:
                raise ValueError(
                    f"{self.directory} holds a different study (its manifest.json has "
                    "another config or chunk_size); resume with the same config, or give a "
                    "new --out directory."
                )
            chunks = existing.get("chunks", {})
            manifest["chunks"] = chunks if isinstance(chunks, dict) else {}
        self._manifest = manifest
        self._verified = None
        self._write_manifest()

    def _write_manifest(self) -> None:
        atomic_write_text(
            self.directory / "manifest.json", json.dumps(self.manifest, indent=2, sort_keys=True)
        )

    def _path(self, kind: str, chunk: int) -> pathlib.Path:
        return self.chunks / f"{kind}-{chunk:06d}.parquet"

    def expected_kinds(self, chunk: int) -> tuple[str, ...]:
        """The files chunk `chunk` must have: traces and summary, series if it keeps any."""
        first = chunk * self.config.chunk_size
        keeps_series = first < self.config.series_runs
        return ("series", "traces", "summary") if keeps_series else ("traces", "summary")

    def _chunk_problem(self, chunk: int) -> str | None:
        """Why chunk `chunk` is not finished (`None`: it is, and is in the manifest)."""
        recorded = self.manifest["chunks"].get(str(chunk))
        kinds = self.expected_kinds(chunk)
        missing = [kind for kind in kinds if not self._path(kind, chunk).is_file()]
        if missing == list(kinds):
            return "not run yet"
        if missing:
            return ", ".join(self._path(kind, chunk).name for kind in missing) + " missing"
        if isinstance(recorded, dict):
            for kind in kinds:
                path = self._path(kind, chunk)
                if recorded.get(path.name) != sha256_file(path):
                    return f"{path.name} does not match its checksum in manifest.json"
            return None
        # Whole files not yet recorded: adopt them if they read back with every run.
        runs = min(self.config.chunk_size, self.config.num_runs - chunk * self.config.chunk_size)
        try:
            summary = pd.read_parquet(self._path("summary", chunk))
            traces = pd.read_parquet(self._path("traces", chunk))
        except Exception as error:  # pyarrow raises several types for a damaged file
            return f"unreadable ({type(error).__name__})"
        if len(summary) != runs or len(traces) != runs * self.config.trace_points:
            return "has the wrong number of rows"
        self._record(chunk)
        return None

    def _record(self, chunk: int) -> None:
        self.manifest["chunks"][str(chunk)] = {
            self._path(kind, chunk).name: sha256_file(self._path(kind, chunk))
            for kind in self.expected_kinds(chunk)
        }
        self._write_manifest()

    def finished_chunks(self) -> set[int]:
        """Chunks whose files are all present and match their checksums.

        The first call verifies every chunk and lists in `redone` each chunk that had
        files but must run again, with the reason; later calls reuse that answer.
        """
        if self._verified is None:
            done = set()
            for chunk in range(self.config.num_chunks):
                problem = self._chunk_problem(chunk)
                if problem is None:
                    done.add(chunk)
                elif problem != "not run yet":
                    self.redone.append(f"chunk {chunk}: {problem}; recomputing it")
            self._verified = done
        return set(self._verified)

    def write_chunk(
        self,
        chunk: int,
        summary: pd.DataFrame,
        traces: pd.DataFrame,
        series: pd.DataFrame | None,
    ) -> None:
        """Write one finished chunk; the summary last, then its checksums in the manifest."""
        if series is not None and len(series):
            _write_parquet(series, self._path("series", chunk))
        _write_parquet(traces, self._path("traces", chunk))
        _write_parquet(summary, self._path("summary", chunk))
        self._record(chunk)
        if self._verified is not None:
            self._verified.add(chunk)

    def _read_all(self, kind: str) -> pd.DataFrame:
        frames = [
            pd.read_parquet(self._path(kind, chunk))
            for chunk in sorted(self.finished_chunks())
            if kind in self.expected_kinds(chunk)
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


def read_manifest(path) -> dict:
    """The parsed `manifest.json` at `path`; a one-line `ValueError` if it is damaged."""
    path = pathlib.Path(path)
    directory = path.parent
    fix = (
        f"it records which study the chunks in {directory} belong to, so it cannot be "
        f"guessed: delete {directory} (or give a new --out) to start the study afresh"
    )
    try:
        manifest = json.loads(path.read_bytes().decode("utf-8"))
    except (UnicodeDecodeError, json.JSONDecodeError) as error:
        raise ValueError(f"{path} is corrupt ({error}); {fix}") from None
    except OSError as error:
        raise ValueError(f"{path}: cannot read it ({error.strerror})") from None
    if not isinstance(manifest, dict):
        raise ValueError(f"{path} is corrupt (not a JSON object); {fix}")
    return manifest
