"""Solves traced once and kept on disk, so that a warm command skips the trace.

JAX's persistent compilation cache saves the compile, not the trace: before it can look a
program up it has to trace it, and tracing diffrax's solver around the equations of
motion takes a second or more of Python on every run of a command. Here the traced
program of a solve is exported once (`jax.export`, StableHLO), written beside the
compilation cache, and on a later run with the same program read back and called: the
call lowers the stored module (no Python tracing) and finds its compilation in the
persistent cache. The numbers are those of the traced solve bit for bit
(tests/test_persisted.py), because it is the same program.

The commands turn this on with the compilation cache (`jaxtether.runtime.configure`);
`--no-cache` or `JAXTETHER_STORED_SOLVES=0` leaves it off, and so does the library
unless asked (`enable`). A stored program is used only for the same program: its name
is a SHA-256 of everything that decides it (this package's source; the versions of JAX,
jaxlib, equinox, diffrax, lineax, optimistix and NumPy; equinox's error mode; the JAX
options that change a trace (float64, matmul precision, rank and dtype promotion); the
backend; the solve's static options; the model's structure and constant fields; the
shapes and dtypes of its arrays). What the key cannot see is never stored: a solve
inside a trace (`jax.jit`, `jax.vmap`, a gradient), one with a progress bar (a host
callback, which cannot be exported), one that holds a class from outside this package
and those libraries (a user's own law or force, whose code could change under the same
name), a function, or an array among its static options (whose text is rounded). A
program that cannot be exported, read or called is traced as usual, with a
`RuntimeWarning`, and not tried again in the process; its file is removed, so that
another run stores it afresh.
"""

import dataclasses
import functools
import hashlib
import json
import os
import pathlib
import platform
import sys
import tempfile
import warnings
from importlib import metadata

import diffrax
import equinox as eqx
import jax
import jax.core

from .result import SimulationResult

_directory: pathlib.Path | None = None
# Programs read or exported in this process, and keys that failed (not retried).
_programs: dict = {}
_failed: set = set()
# The libraries whose code is in a traced solve but not in this package's source.
_LIBRARIES = ("jax", "jaxlib", "equinox", "diffrax", "lineax", "optimistix", "numpy")
# JAX options that change what a trace produces.
_TRACING_OPTIONS = (
    "jax_enable_x64",
    "jax_default_matmul_precision",
    "jax_numpy_rank_promotion",
    "jax_numpy_dtype_promotion",
)
# Only classes whose code the key covers: this package's (source digest) and the
# libraries' (versions). A user's own law or force could change its code under the
# same name, so a solve that holds one is not stored.
_KNOWN_MODULES = {"jaxtether", "diffrax", "equinox", "lineax", "optimistix", "builtins"}
# A stored program is one file: a line of JSON (the result's static fields and which
# optional fields are present), then the serialized module.
_SUFFIX = ".jaxexport"


def enable(directory: str | os.PathLike) -> pathlib.Path:
    """Keep traced solves in `directory` (created if missing) and reuse them."""
    global _directory
    _directory = pathlib.Path(directory)
    _directory.mkdir(parents=True, exist_ok=True)
    return _directory


def disable() -> None:
    """Trace every solve again (the default)."""
    global _directory
    _directory = None


def directory() -> pathlib.Path | None:
    """Where traced solves are kept, or `None` when off."""
    return _directory


@functools.cache
def _environment() -> str:
    """What decides the traced program besides the solve's own arguments."""
    package = pathlib.Path(__file__).parent
    digest = hashlib.sha256()
    for path in sorted(package.rglob("*.py")):
        digest.update(str(path.relative_to(package)).encode())
        digest.update(path.read_bytes())
    versions = {name: metadata.version(name) for name in _LIBRARIES}
    return json.dumps(
        dict(
            source=digest.hexdigest(),
            python=sys.version,
            machine=platform.machine(),
            **versions,
            eqx_on_error=os.environ.get("EQX_ON_ERROR", ""),
            backend=jax.default_backend(),
        )
    )


def _configuration() -> str:
    # Read at every solve: the promotion modes can change inside a context manager.
    return ";".join(f"{name}={getattr(jax.config, name)}" for name in _TRACING_OPTIONS)


def _classes(treedef):
    """The classes of a treedef's nodes, recursively."""
    data = treedef.node_data()
    if data is not None:
        yield data[0]
    for child in treedef.children():
        yield from _classes(child)


def _known(kind) -> bool:
    return kind.__module__.split(".")[0] in _KNOWN_MODULES


def _describe(tree) -> str | None:
    """Exact text of a pytree's structure and constant leaves, or `None` where there is
    none: a class from outside the known modules, a leaf that is not a plain number,
    string or known object, an array (whose text is rounded), or a function (whose text
    holds an address or only a name)."""
    leaves, treedef = jax.tree.flatten(tree, is_leaf=lambda x: x is None)
    if not all(_known(kind) for kind in _classes(treedef)):
        return None
    for leaf in leaves:
        if eqx.is_array(leaf) or not _known(type(leaf)) or callable(leaf):
            return None
    text = str(treedef) + "|" + "|".join(repr(leaf) for leaf in leaves)
    if any(mark in text for mark in (" at 0x", "<function", "<lambda", "array(", "Array(")):
        return None
    return text


def _aval(leaf) -> str:
    return f"{tuple(leaf.shape)}{leaf.dtype}{bool(getattr(leaf, 'weak_type', False))}"


def _pack(result: SimulationResult, static: dict) -> dict:
    """The arrays of a `SimulationResult`, by field; its static fields go to `static`."""
    arrays = {}
    for field in dataclasses.fields(SimulationResult):
        value = getattr(result, field.name)
        if field.metadata.get("static", False):
            static[field.name] = value
        elif value is not None:
            arrays[field.name] = jax.tree.leaves(value)
    static["present"] = sorted(arrays)
    return arrays


def _unpack(arrays, static: dict) -> SimulationResult:
    """The `SimulationResult` of `_pack`'s `arrays` (a dict by field) and `static`."""
    fields = {}
    for field in dataclasses.fields(SimulationResult):
        name = field.name
        if field.metadata.get("static", False):
            fields[name] = static[name]
        elif name not in arrays:
            fields[name] = None
        elif name == "result":
            # The solver's outcome is an enumeration item: rebuilt from its code.
            fields[name] = jax.tree.unflatten(
                jax.tree.structure(diffrax.RESULTS.successful), arrays[name]
            )
        else:
            (fields[name],) = arrays[name]
    return SimulationResult(**fields)


def _write(path: pathlib.Path, header: dict, blob: bytes | bytearray) -> None:
    # Atomic: a temporary file in the same folder, then a rename.
    handle, temporary = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(handle, "wb") as file:
            file.write(json.dumps(header).encode() + b"\n" + blob)
            file.flush()
            os.fsync(file.fileno())
        os.chmod(temporary, 0o644)  # as the compilation cache's files: others may read
        os.replace(temporary, path)
    except BaseException:
        pathlib.Path(temporary).unlink(missing_ok=True)
        raise


def solve(function, arguments: tuple, options: dict) -> SimulationResult | None:
    """`function(*arguments, **options)` through a stored program, or `None` if it
    cannot be (then the caller runs it as usual).

    `arguments` are the solve's traced inputs (model, initial state, duration,
    tolerances) and `options` its static ones; `function` is the jitted solve.
    """
    if _directory is None:
        return None
    dynamic, constant = eqx.partition(arguments, eqx.is_array)
    leaves, treedef = jax.tree.flatten(dynamic)
    if any(isinstance(leaf, jax.core.Tracer) for leaf in leaves):
        return None
    described = _describe((constant, options))
    if described is None:
        return None
    key = hashlib.sha256(
        "\n".join(
            [
                _environment(),
                _configuration(),
                str(treedef),
                described,
                ";".join(_aval(x) for x in leaves),
            ]
        ).encode()
    ).hexdigest()
    if key in _failed:
        return None
    path = _directory / f"{key}{_SUFFIX}"
    stored = key not in _programs and path.exists()
    try:
        if key in _programs:
            exported, static = _programs[key]
        elif stored:
            header, _, blob = path.read_bytes().partition(b"\n")
            static = json.loads(header)
            exported = jax.export.deserialize(bytearray(blob))
        else:
            static = {}

            def flat(*leaves):
                inputs = eqx.combine(jax.tree.unflatten(treedef, leaves), constant)
                return _pack(function(*inputs, **options), static)

            exported = jax.export.export(jax.jit(flat))(*leaves)
            _write(path, static, exported.serialize())
        result = _unpack(exported.call(*leaves), static)
    except Exception as error:
        # An unreadable or unexportable program (or static fields that are not JSON):
        # the ordinary path instead, which raises again if the error is the solve's
        # own. The file is removed, so that another run stores it afresh, and the key
        # is not tried again in this process.
        _failed.add(key)
        try:
            path.unlink(missing_ok=True)
        except OSError:
            pass
        warnings.warn(
            f"jaxtether: a stored solve could not be used ({type(error).__name__}: "
            f"{error}); the solve is traced instead.",
            RuntimeWarning,
            stacklevel=3,
        )
        return None
    _programs[key] = (exported, static)
    return result
