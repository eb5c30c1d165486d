"""Checks on user input that raise readable errors.

Checks run only on concrete values: inside `jax.jit` or `jax.vmap` the fields of a
module are tracers, and a Python `if` on them is impossible. Structural checks therefore
run when a module is built from numbers, which is where users make mistakes.
"""

import jax
import numpy as np


def concrete(value):
    """Return `value` as a NumPy array, or `None` if it is a tracer."""
    if isinstance(value, jax.core.Tracer):
        return None
    return np.asarray(value)


def require_finite(name: str, value) -> None:
    """Raise `ValueError` if a concrete `value` holds NaN or infinity."""
    array = concrete(value)
    if array is not None and not np.all(np.isfinite(array)):
        raise ValueError(f"{name} = {array} is not finite; give a finite number.")


def require_positive(name: str, value, unit: str = "") -> None:
    """Raise `ValueError` unless a concrete `value` is finite and > 0."""
    require_finite(name, value)
    array = concrete(value)
    if array is not None and not np.all(array > 0):
        raise ValueError(f"{name} = {array} {unit}".rstrip() + f"; {name} must be positive (> 0).")


def require_nonnegative(name: str, value, unit: str = "") -> None:
    """Raise `ValueError` unless a concrete `value` is finite and >= 0."""
    require_finite(name, value)
    array = concrete(value)
    if array is not None and not np.all(array >= 0):
        raise ValueError(f"{name} = {array} {unit}".rstrip() + f"; {name} must be >= 0.")


def describe(instance, units: dict[str, str]) -> str:
    """`Name(field=value unit, ...)` for concrete fields; arrays by shape when traced."""
    parts = []
    for name, unit in units.items():
        value = getattr(instance, name)
        array = concrete(value)
        if array is None:
            text = f"traced{tuple(value.shape)}"
        elif array.ndim == 0:
            text = f"{float(array):.6g}"
        else:
            text = np.array2string(array, precision=4, separator=", ")
        parts.append(f"{name}={text}" + (f" {unit}" if unit else ""))
    return f"{type(instance).__name__}({', '.join(parts)})"
