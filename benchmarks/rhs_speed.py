"""Reference vs closed-form right-hand side of the modal model: time per evaluation.

Each vector field is compiled inside one `jax.lax.fori_loop` of evaluations in which every
iteration feeds its result into the next state (a data dependence, so XLA can neither
hoist nor batch the calls); the loop's wall time divided by its length is the cost of
one evaluation inside XLA, without Python dispatch. Both variants are timed side by side,
interleaved, in one process, and the best of several repeats is kept, because the
machine may be shared.

Run: `python benchmarks/rhs_speed.py [--modes 1 2 4 8 16] [--evaluations 2000]`.
"""

import argparse
import os
import platform
import time

import jax

jax.config.update("jax_enable_x64", True)

import equinox as eqx  # noqa: E402
import jax.numpy as jnp  # noqa: E402
import numpy as np  # noqa: E402

import jaxtether as jt  # noqa: E402


def _state(model, seed=0):
    """A generic state during deployment: every coordinate and rate nonzero."""
    num_modes = model.system.num_modes
    rng = np.random.default_rng(seed)
    size = 3 + 2 * num_modes
    q = rng.normal(size=size) * np.r_[0.3, 0.2, 1e-4, np.full(2 * num_modes, 5.0)]
    qdot = rng.normal(size=size) * np.r_[1e-3, 1e-3, 1e-6, np.full(2 * num_modes, 0.05)]
    return model.pack(jnp.asarray(q), jnp.asarray(qdot))


def _looped(vector_field, evaluations):
    @eqx.filter_jit
    def run(model, t, y):
        def body(i, y_):
            # A tiny explicit step: the next evaluation depends on this one's result. The
            # time advances too, so the orbit and the law are evaluated in every call, as
            # in an integration, instead of being hoisted out of the loop.
            return y_ + 1e-9 * vector_field(model, t + 1e-3 * i, y_)

        return jax.lax.fori_loop(0, evaluations, body, y)

    return run


def _reference_vector_field(model, t, y):
    # ModalModel.vector_field itself uses the closed form; the reference is the autodiff
    # path, packed the same way.
    q, qdot = model.unpack(y)
    qddot = model.reference_accelerations(t, q, qdot)
    scales = model.scales
    return jnp.concatenate([qdot / scales, qddot / (model.orbit.mean_motion * scales)])


def measure(num_modes, evaluations=2000, repeats=5):
    """Microseconds per evaluation (reference, fast) for `num_modes` modes per plane."""
    model = jt.ModalModel(
        jt.TetherSystem.shuttle_subsatellite(num_modes=num_modes),
        jt.KeplerOrbit.circular(220e3),
        jt.CombinationLaw(1e3, 5e-4, 10e3, 90e3),
    )
    t = jnp.asarray(3000.0)
    y = _state(model)
    runs = {
        "reference": _looped(_reference_vector_field, evaluations),
        "fast": _looped(lambda model_, t_, y_: model_.vector_field(t_, y_), evaluations),
    }
    for run in runs.values():
        jax.block_until_ready(run(model, t, y))  # compile
    best = {name: np.inf for name in runs}
    for _ in range(repeats):
        for name, run in runs.items():
            start = time.perf_counter()
            jax.block_until_ready(run(model, t, y))
            best[name] = min(best[name], time.perf_counter() - start)
    return {name: 1e6 * seconds / evaluations for name, seconds in best.items()}


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--modes", type=int, nargs="+", default=[1, 2, 4, 8, 16])
    parser.add_argument("--evaluations", type=int, default=2000)
    parser.add_argument("--repeats", type=int, default=5)
    arguments = parser.parse_args()
    print(
        f"Machine: {platform.processor() or platform.machine()}, {os.cpu_count()} CPUs; "
        f"jax {jax.__version__} on {jax.default_backend()}; "
        f"{arguments.evaluations} evaluations per loop, best of {arguments.repeats}."
    )
    print()
    print("| N | reference µs | fast µs | ratio |")
    print("|---:|---:|---:|---:|")
    for num_modes in arguments.modes:
        times = measure(num_modes, arguments.evaluations, arguments.repeats)
        ratio = times["reference"] / times["fast"]
        print(f"| {num_modes} | {times['reference']:.1f} | {times['fast']:.2f} | {ratio:.1f} |")


if __name__ == "__main__":
    main()
