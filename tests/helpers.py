"""Shared test utilities and named tolerances (each with the reason for its size)."""

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

# Results of the same computation by two routes that differ only in the order of
# floating-point operations (jit vs loop, vmap vs loop): a few hundred ulps of float64.
ROUNDOFF_RTOL = 1e-10


def tree_allclose(x, y, *, rtol=ROUNDOFF_RTOL, atol=0.0) -> bool:
    """True if two pytrees have the same structure and allclose array leaves."""
    same_structure = jax.tree.structure(x) == jax.tree.structure(y)
    if not same_structure:
        return False
    leaves_x = jax.tree.leaves(eqx.filter(x, eqx.is_array))
    leaves_y = jax.tree.leaves(eqx.filter(y, eqx.is_array))
    return all(
        np.allclose(np.asarray(a), np.asarray(b), rtol=rtol, atol=atol)
        for a, b in zip(leaves_x, leaves_y)
    )


def dominant_frequency(times, signal) -> float:
    """Angular frequency (rad/s) of the strongest sinusoid in `signal`.

    The FFT peak (with a Hann window) gives a first estimate; a least-squares fit of
    a sinusoid plus offset refines it, so the estimate is not limited to the FFT bin
    width 2 pi / duration.
    """
    from scipy.optimize import least_squares

    times = np.asarray(times, dtype=float)
    signal = np.asarray(signal, dtype=float) - np.mean(signal)
    spacing = times[1] - times[0]
    spectrum = np.abs(np.fft.rfft(signal * np.hanning(len(signal))))
    frequencies = 2 * np.pi * np.fft.rfftfreq(len(signal), spacing)
    guess = frequencies[np.argmax(spectrum[1:]) + 1]

    def residual(parameters):
        omega, a, b, c = parameters
        return a * np.cos(omega * times) + b * np.sin(omega * times) + c - signal

    amplitude = np.max(np.abs(signal))
    fit = least_squares(residual, [guess, amplitude, amplitude, 0.0], x_scale="jac")
    return float(abs(fit.x[0]))


def as_numpy(x):
    return np.asarray(jnp.asarray(x))


def replay_design(out, replay):
    """`jaxtether run OUT/optimised.toml --out REPLAY`, checked against the design's files.

    `jaxtether run` simulates the designed mission through the same path as the design's
    verification, so the two CSV files must be identical, byte for byte. Returns the
    design's summary and the replayed CSV as a structured array.
    """
    import json

    from jaxtether.cli import main

    assert main(["run", str(out / "optimised.toml"), "--out", str(replay)]) == 0
    assert (replay / "optimised.csv").read_bytes() == (out / "optimised.csv").read_bytes()
    summary = json.loads((out / "summary.json").read_text())
    table = np.genfromtxt(replay / "optimised.csv", delimiter=",", names=True)
    return summary, table
