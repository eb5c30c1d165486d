"""Run a benchmark script's child in fresh Python processes, one `XLA_FLAGS` setting
after another over several rounds (`compile_flags.py`, `cpu_scheduler.py`).

A fresh process per run, because XLA reads `XLA_FLAGS` once, when JAX starts, and
because a compile is only cold in a new process; no compilation cache
(`JAXTETHER_CACHE_DIR` is dropped); the settings alternating, so that a slow spell of
the shared machine falls on all of them alike.
"""

import json
import os
import subprocess
import sys


def alternating(script: str, settings: dict[str, str], rounds: int, repeats: int) -> dict:
    """`{name: [record, ...]}`: the last stdout line (JSON) of
    `python script --child --repeats N` under each setting's `XLA_FLAGS`, per round."""
    measured = {name: [] for name in settings}
    for _ in range(rounds):
        for name, flags in settings.items():
            environment = dict(os.environ, XLA_FLAGS=flags)
            environment.pop("JAXTETHER_CACHE_DIR", None)
            process = subprocess.run(
                [sys.executable, script, "--child", "--repeats", str(repeats)],
                capture_output=True,
                text=True,
                env=environment,
            )
            if process.returncode != 0:
                raise RuntimeError(f"{name}: the child process failed:\n{process.stderr[-4000:]}")
            measured[name].append(json.loads(process.stdout.strip().splitlines()[-1]))
    return measured
