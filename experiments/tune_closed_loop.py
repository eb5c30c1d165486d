"""Tune the closed-loop retrieval gains by gradient through the simulation.

The objective is that of a deployment design (docs/optimisation.md), for a retrieval:
mean squared roll and pitch deviation over the run, plus the squared final roll,
pitch (relative to the drag equilibrium) and length rate, all in units that make each
term O(1) at the targets of issue 13 (10 deg, 1 m/s). The gains of `TrackingLaw`
(eq. R7) are array fields, so `jax.value_and_grad` differentiates `jaxtether.solve`
through diffrax (forward mode: five gains) and optax's Adam takes the steps; gains are
optimised in log space so that they stay positive.

    python experiments/tune_closed_loop.py --steps 10            # gradient descent
    python experiments/tune_closed_loop.py --evaluate 1,10,0,0.5,5  # one gain set

`jaxtether optimise` could run the same loop: it needs a `TrackingLaw` parametrisation
(the five gains, in log space) beside the prescribed-law families, the closed-loop
model in place of `ModalModel` (`jaxtether.control.ClosedLoopModel`), and the final
length rate (`result.length_rate`) among its objectives.
"""

import argparse
import pathlib
import sys

import diffrax
import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import optax

import jaxtether as jt
from jaxtether import io
from jaxtether.control import ClosedLoopModel

HERE = pathlib.Path(__file__).parent
GAIN_NAMES = ("length_gain", "rate_gain", "pitch_gain", "pitch_rate_gain", "roll_gain")


def setup(num_modes: int):
    mission = io.load_mission(HERE / "retrieval_closed_loop.toml")
    system = eqx.tree_at(lambda s: s.num_modes, mission.system, num_modes)
    state = mission.initial_state
    state = jt.TetherState(
        num_modes,
        pitch=state.pitch,
        roll=state.roll,
        out_of_plane=None if state.out_of_plane is None else state.out_of_plane[:num_modes],
    )
    return mission, system, state


def run(mission, system, state, gains, num_saves=201, adjoint=None):
    law = eqx.tree_at(
        lambda law_: [getattr(law_, name) for name in GAIN_NAMES],
        mission.law,
        [gains[i] for i in range(5)],
    )
    model = ClosedLoopModel(
        system, mission.orbit, law, mission.forces, mission.reel, mission.limits
    )
    duration = float(mission.simulation["orbits"]) * float(mission.orbit.period)
    return jt.solve(model, state, duration, num_saves=num_saves, adjoint=adjoint)


def objective(result, reference_pitch):
    scale = jnp.deg2rad(10.0)
    pitch = (result.pitch - reference_pitch) / scale
    roll = result.roll / scale
    return (
        jnp.mean(pitch**2)
        + jnp.mean(roll**2)
        + pitch[-1] ** 2
        + roll[-1] ** 2
        + result.length_rate[-1] ** 2
    )


def report(result):
    pitch, roll = np.asarray(result.pitch_deg), np.asarray(result.roll_deg)
    return (
        f"final L {float(result.length[-1]) / 1e3:.3f} km, rate "
        f"{float(result.length_rate[-1]):+.3f} m/s; peak |pitch| {np.max(np.abs(pitch)):.2f}, "
        f"|roll| {np.max(np.abs(roll)):.2f} deg; final pitch {pitch[-1]:+.2f}, roll "
        f"{roll[-1]:+.2f} deg; least tension {float(np.min(result.tension_shuttle)):.3f} N"
    )


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=0)
    parser.add_argument("--modes", type=int, default=1, help="modes per plane in the loop")
    parser.add_argument("--learning-rate", type=float, default=0.1)
    parser.add_argument("--evaluate", default=None, help="comma-separated five gains")
    arguments = parser.parse_args(argv)
    from jaxtether.runtime import enable_compilation_cache

    enable_compilation_cache()
    mission, system, state = setup(arguments.modes)
    reference_pitch = float(state.pitch)
    if arguments.evaluate:
        gains = jnp.asarray([float(x) for x in arguments.evaluate.split(",")])
        print(report(run(mission, system, state, gains)))
        return 0
    start = jnp.asarray([float(getattr(mission.law, name)) for name in GAIN_NAMES])
    # The pitch gain starts at 0 (no stiffening): optimise log(gain + 1e-3) for all.
    parameters = jnp.log(start + 1e-3)

    def loss(log_gains):
        gains = jnp.exp(log_gains) - 1e-3
        result = run(mission, system, state, gains, adjoint=diffrax.ForwardMode())
        return objective(result, reference_pitch)

    value_and_grad = eqx.filter_jit(jax.value_and_grad(loss))
    optimiser = optax.adam(arguments.learning_rate)
    optimiser_state = optimiser.init(parameters)
    for step in range(arguments.steps):
        value, gradient = value_and_grad(parameters)
        updates, optimiser_state = optimiser.update(gradient, optimiser_state)
        parameters = optax.apply_updates(parameters, updates)
        gains = np.exp(np.asarray(parameters)) - 1e-3
        print(f"step {step}: objective {float(value):.4f}, gains {np.round(gains, 4).tolist()}")
        sys.stdout.flush()
    gains = jnp.exp(parameters) - 1e-3
    print("gains", dict(zip(GAIN_NAMES, np.asarray(gains).round(4).tolist())))
    print(report(run(mission, system, state, gains)))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
