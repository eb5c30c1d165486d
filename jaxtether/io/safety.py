"""Safe outputs: paths confined to `--out`, atomic writes, checks before a run.

Every command of the package writes only inside its output directory (`--out`), and
every file it writes appears whole or not at all: it is written to a temporary name in
the same directory, flushed to disk (`os.fsync`) and renamed into place (`os.replace`,
atomic on POSIX and on Windows for files of one volume). A run killed at any moment
therefore leaves either the previous file or the new one, never a truncated file, and a
temporary file `.NAME.PID.tmp` at worst. The JSON summary of a set of outputs is written
last and names the files of its set with their SHA-256 (`file_digests`), so a set is
complete exactly when every file it names has the digest it records (`verify_digests`).

These helpers are shared by `jaxtether run`, `reproduce`, `montecarlo` and `optimise`.
"""

import contextlib
import hashlib
import json
import math
import os
import pathlib
from collections.abc import Iterable, Iterator, Mapping


class OutputError(ValueError):
    """An output path or directory is unusable; the message names it and the fix."""


def confined_path(out_dir, relative_name, key_name: str) -> pathlib.Path:
    """The path `out_dir / relative_name`, checked to stay inside `out_dir`.

    **Arguments:**

    - `out_dir`: the command's output directory (`--out`); it need not exist yet.
    - `relative_name`: a relative path a config gives for an output (a string).
    - `key_name`: the config key that gave it (e.g. `"optimiser.history"`), named in
      the error.

    **Returns:** the joined path (not resolved: symlinks inside `out_dir` are kept).

    **Raises:** `OutputError` if the name is empty, absolute, holds `..`, or resolves
    (following symlinks that exist) to a place outside `out_dir`.
    """
    if not isinstance(relative_name, str | os.PathLike) or not str(relative_name).strip():
        raise OutputError(
            f"{key_name} = {relative_name!r}: give a file name relative to --out, "
            "e.g. 'history.jsonl'"
        )
    name = pathlib.PurePath(relative_name)
    if name.is_absolute() or pathlib.PureWindowsPath(str(relative_name)).is_absolute():
        raise OutputError(
            f"{key_name} = {str(relative_name)!r}: an absolute path; outputs stay inside "
            "--out, so give a name relative to it (e.g. 'history.jsonl')"
        )
    if ".." in name.parts:
        raise OutputError(
            f"{key_name} = {str(relative_name)!r}: '..' would leave --out; give a name "
            "inside it (e.g. 'history.jsonl')"
        )
    out = pathlib.Path(out_dir)
    path = out / name
    root = out.resolve()
    target = path.resolve()  # follows the symlinks that exist, strict=False
    if target != root and root not in target.parents:
        raise OutputError(
            f"{key_name} = {str(relative_name)!r}: resolves to {target}, outside --out "
            f"{out} (through a symbolic link); remove the link or give another name"
        )
    return path


def check_writable_output_dir(out) -> pathlib.Path:
    """Create `out` if needed and check that files can be written in it; fails fast.

    Call it before any simulation, so that a bad `--out` costs nothing.

    **Returns:** `out` as a `pathlib.Path`.

    **Raises:** `OutputError` (a `ValueError`) naming `--out` and the fix when `out`
    is a file, lies under a file, cannot be created, or is not writable.
    """
    out = pathlib.Path(out)
    if out.exists() and not out.is_dir():
        raise OutputError(f"--out {out}: is a file, not a directory; give a directory path")
    for parent in out.parents:
        if parent.exists() and not parent.is_dir():
            raise OutputError(
                f"--out {out}: {parent} is a file, so no directory can be made under it; "
                "give another directory"
            )
        if parent.is_dir():
            break
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as error:
        raise OutputError(
            f"--out {out}: cannot create the directory ({error.strerror}); give a "
            "directory you can write to"
        ) from error
    probe = out / f".jaxtether-write-test.{os.getpid()}"
    try:
        with open(probe, "wb") as file:
            file.write(b"")
        probe.unlink()
    except OSError as error:
        raise OutputError(
            f"--out {out}: cannot write there ({error.strerror}); give a directory you can "
            "write to, or fix its permissions"
        ) from error
    return out


def temporary_name(path) -> pathlib.Path:
    """The temporary name `path` is written under before the rename: `.NAME.PID.tmp`."""
    path = pathlib.Path(path)
    return path.with_name(f".{path.name}.{os.getpid()}.tmp")


def _fsync_directory(directory: pathlib.Path) -> None:
    # Makes the rename itself durable; not possible on every platform (Windows).
    try:
        descriptor = os.open(directory, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(descriptor)
    except OSError:
        pass
    finally:
        os.close(descriptor)


@contextlib.contextmanager
def atomic_path(path) -> Iterator[pathlib.Path]:
    """Context manager for writers that take a path: yields a temporary path to write.

    On a normal exit the temporary file is flushed to disk and renamed to `path`
    (replacing any old file in one step); on an exception it is removed and `path` is
    left as it was. The temporary file lies in the same directory, so the rename never
    crosses file systems. Example: `with atomic_path(out / "a.png") as tmp:
    figure.savefig(tmp, format="png")` (give the format: the temporary suffix is `.tmp`).
    """
    path = pathlib.Path(path)
    temporary = temporary_name(path)
    try:
        yield temporary
        with open(temporary, "rb+") as file:
            os.fsync(file.fileno())
        os.replace(temporary, path)
    except BaseException:
        with contextlib.suppress(OSError):
            temporary.unlink()
        raise
    _fsync_directory(path.parent)


def atomic_write_bytes(path, data: bytes) -> pathlib.Path:
    """Write `data` to `path` atomically (see `atomic_path`); returns `path`."""
    path = pathlib.Path(path)
    with atomic_path(path) as temporary, open(temporary, "wb") as file:
        file.write(data)
    return path


def atomic_write_text(path, text: str, encoding: str = "utf-8") -> pathlib.Path:
    """Write `text` to `path` atomically (see `atomic_path`); returns `path`."""
    return atomic_write_bytes(path, text.encode(encoding))


def sha256_file(path) -> str:
    """Hex SHA-256 of a file's bytes."""
    digest = hashlib.sha256()
    with open(path, "rb") as file:
        for block in iter(lambda: file.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()


def file_digests(paths: Iterable, relative_to) -> dict[str, str]:
    """`{name relative to relative_to: sha256}` of `paths`, for a summary's `files` entry."""
    base = pathlib.Path(relative_to)
    return {pathlib.Path(path).relative_to(base).as_posix(): sha256_file(path) for path in paths}


def verify_digests(digests: Mapping[str, str], relative_to) -> list[str]:
    """The names in `digests` whose file is missing or has another SHA-256 (empty: all good)."""
    base = pathlib.Path(relative_to)
    bad = []
    for name, expected in digests.items():
        path = base / name
        if not path.is_file() or sha256_file(path) != expected:
            bad.append(name)
    return bad


def _canonical(value):
    """Plain JSON types, with floats that survive a round trip and keys sorted later."""
    if isinstance(value, Mapping):
        return {str(key): _canonical(item) for key, item in value.items()}
    if isinstance(value, list | tuple):
        return [_canonical(item) for item in value]
    if isinstance(value, bool) or value is None or isinstance(value, str | int):
        return value
    if isinstance(value, float):
        # NaN and infinities are not JSON; spell them so that the digest is still defined.
        return value if math.isfinite(value) else repr(value)
    if hasattr(value, "tolist"):  # NumPy scalars and arrays
        return _canonical(value.tolist())
    return repr(value)


def canonical_json(*parts) -> str:
    """A canonical JSON text of `parts` (sorted keys, no spaces), for fingerprints."""
    return json.dumps(
        _canonical(list(parts)), sort_keys=True, separators=(",", ":"), allow_nan=False
    )


def fingerprint(config: Mapping, mission: Mapping | None = None) -> str:
    """Hex SHA-256 of the canonical JSON of a normalised `config` and `mission` table.

    Two jobs have the same fingerprint exactly when their normalised tables are equal;
    key order does not matter, while `1` and `1.0` differ (TOML keeps integers and floats
    apart, and so do the validators). Store it beside a resumable output and refuse to resume when
    the fingerprint of the new job differs.
    """
    text = canonical_json(config, mission)
    return hashlib.sha256(text.encode()).hexdigest()
