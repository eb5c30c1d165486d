"""Wall time of a warm command, with and without the stored traced solves.

Usage (from the repository root):

    python benchmarks/start_up.py                      # jaxtether reproduce fig2a, 5 each
    python benchmarks/start_up.py --repeats 7 -- run experiments/seds2.toml

Runs the command (default `reproduce fig2a`) once to warm the compilation cache and the
stored solves, then `--repeats` times each way, interleaved: as shipped, and with
`JAXTETHER_STORED_SOLVES=0` (the compilation cache still warm, every solve traced again,
as before `jaxtether.persisted`). Each run is a fresh process timed from outside, output
into a temporary `--out`. Prints the best and median wall times, their ratio and the
load average, and the line to paste into docs/benchmarks.md.
"""

import argparse
import os
import statistics
import subprocess
import sys
import tempfile
import time


def wall(command: list[str], out: str, stored: bool) -> float:
    environment = dict(os.environ, JAXTETHER_STORED_SOLVES="1" if stored else "0")
    start = time.perf_counter()
    subprocess.run(
        [sys.executable, "-m", "jaxtether.cli", *command, "--out", out],
        check=True,
        stdout=subprocess.DEVNULL,
        env=environment,
    )
    return time.perf_counter() - start


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("command", nargs="*", default=["reproduce", "fig2a"])
    arguments = parser.parse_args()
    print(f"load average before: {os.getloadavg()[0]:.2f}")
    with tempfile.TemporaryDirectory() as out:
        wall(arguments.command, out, stored=True)  # warm both caches
        wall(arguments.command, out, stored=False)
        times: dict[bool, list[float]] = {True: [], False: []}
        for _ in range(arguments.repeats):
            for stored in (False, True):
                times[stored].append(wall(arguments.command, out, stored))
    rows = []
    for stored, label in (
        (False, "every solve traced (JAXTETHER_STORED_SOLVES=0)"),
        (True, "stored solves (as shipped)"),
    ):
        rows.append((label, min(times[stored]), statistics.median(times[stored])))
    ratio = rows[0][2] / rows[1][2]
    print(f"`jaxtether {' '.join(arguments.command)}`, warm, {arguments.repeats} runs each")
    print("| run | best (s) | median (s) |")
    print("|---|---|---|")
    for label, best, median in rows:
        print(f"| {label} | {best:.2f} | {median:.2f} |")
    print(f"median traced / stored: {ratio:.2f}x; load average after: {os.getloadavg()[0]:.2f}")


if __name__ == "__main__":
    main()
