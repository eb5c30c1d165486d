"""Cost of a closed-loop run against the open-loop run of the same case (issue 13).

Two cases, each timed after compilation, best of `--repeats` with the open and the closed
loop alternating, through `jt.simulate` with the commands' XLA flags (the path
`jaxtether run` takes):

- `fig4`: the Fig. 4 mission open loop (its exponential law) and closed loop
  (`TrackingLaw` with that law as reference and no libration feedback, so that both
  follow the same length history and take comparable steps);
- `fig2a`: the shipped pair `experiments/deploy_fig2a_optimised.toml` (the open-loop
  optimum) and `experiments/deploy_fig2a_closed_loop.toml` (tracking it with pitch
  feedback, its gains as shipped), at `--num-modes`.

    python benchmarks/closed_loop_cost.py --case fig4 --orbits 1
    python benchmarks/closed_loop_cost.py --case fig2a --num-modes 2
"""

import argparse
import pathlib
import time

import jaxtether as jt
from jaxtether import io
from jaxtether.control import TrackingLaw
from jaxtether.runtime import enable_compilation_cache, request_xla_flags

EXPERIMENTS = pathlib.Path(__file__).resolve().parent.parent / "experiments"


def _cases(arguments) -> dict:
    """name -> (mission, its law, simulate options)."""
    if arguments.case == "fig4":
        mission = io.resolve_mission("fig4")
        options = mission.simulate_options()
        options.update(orbits=arguments.orbits, num_saves=201)
        closed = TrackingLaw(mission.law, mission.orbit.mean_motion, 1.0, 10.0)
        return {
            "open loop": (mission, mission.law, options),
            "closed loop": (mission, closed, options),
        }
    cases = {}
    for name, file in (
        ("open loop", "deploy_fig2a_optimised.toml"),
        ("closed loop", "deploy_fig2a_closed_loop.toml"),
    ):
        mission = io.with_num_modes(io.load_mission(EXPERIMENTS / file), arguments.num_modes)
        options = mission.simulate_options()
        if arguments.orbits is not None:
            options.update(orbits=arguments.orbits)
        cases[name] = (mission, mission.law, options)
    return cases


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--case", choices=("fig4", "fig2a"), default="fig4")
    parser.add_argument("--orbits", type=float, default=None, help="default: fig4 1, fig2a 6")
    parser.add_argument("--num-modes", type=int, default=2, help="fig2a only")
    parser.add_argument("--repeats", type=int, default=3)
    arguments = parser.parse_args(argv)
    if arguments.case == "fig4" and arguments.orbits is None:
        arguments.orbits = 1.0
    request_xla_flags()  # as the commands do, before JAX starts
    enable_compilation_cache()
    runs = {}
    for name, (mission, law, options) in _cases(arguments).items():

        def run(mission=mission, law=law, options=options):
            return jt.simulate(mission.system, mission.orbit, law, mission.initial_state, **options)

        runs[name] = run
        run()  # compile
    # Alternating, so that a slow spell of the shared machine falls on both runs alike.
    times = {name: [] for name in runs}
    steps = {}
    for _ in range(arguments.repeats):
        for name, run in runs.items():
            start = time.perf_counter()
            result = run()
            times[name].append(time.perf_counter() - start)
            steps[name] = int(result.num_steps)
    best = {name: min(values) for name, values in times.items()}
    for name, values in times.items():
        shown = ", ".join(f"{value:.3f}" for value in values)
        print(
            f"{name}: best {best[name]:.3f} s of {arguments.repeats} ({shown}), {steps[name]} steps"
        )
    print(f"closed / open = {best['closed loop'] / best['open loop']:.2f}")


if __name__ == "__main__":
    main()
