"""Cost of a closed-loop run against the open-loop run of the same case (issue 13).

The Fig. 4 mission open loop (its exponential law) and closed loop (`TrackingLaw` with
that law as reference and no libration feedback, so that both follow the same length
history and take comparable steps), timed after compilation, best of `--repeats`.

    python experiments/closed_loop_cost.py --orbits 1
"""

import argparse
import time

import jaxtether as jt
from jaxtether import io
from jaxtether.control import TrackingLaw
from jaxtether.runtime import enable_compilation_cache


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--orbits", type=float, default=1.0)
    parser.add_argument("--repeats", type=int, default=3)
    arguments = parser.parse_args(argv)
    enable_compilation_cache()
    mission = io.resolve_mission("fig4")
    options = mission.simulate_options()
    options.update(orbits=arguments.orbits, num_saves=201)
    laws = {
        "open loop": mission.law,
        "closed loop": TrackingLaw(mission.law, mission.orbit.mean_motion, 1.0, 10.0),
    }
    best = {}
    for name, law in laws.items():
        jt.simulate(mission.system, mission.orbit, law, mission.initial_state, **options)
        times = []
        for _ in range(arguments.repeats):
            start = time.perf_counter()
            result = jt.simulate(
                mission.system, mission.orbit, law, mission.initial_state, **options
            )
            times.append(time.perf_counter() - start)
        best[name] = min(times)
        print(
            f"{name}: best {best[name]:.3f} s of {arguments.repeats}, {int(result.num_steps)} steps"
        )
    print(f"closed / open = {best['closed loop'] / best['open loop']:.2f}")


if __name__ == "__main__":
    main()
