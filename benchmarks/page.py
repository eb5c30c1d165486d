"""The page docs/benchmarks.md: measured sections and hand-written ones, in one order.

A measured section is rendered from its stored numbers, `benchmarks/results/NAME.json`,
by `section_NAME.render`; a section missing from the results is left out. A section
measured by hand lives in `benchmarks/written/NAME.md` and is copied onto the page as it
stands, so that rebuilding the page keeps it. `benchmarks/written/targets.md` holds
hand-measured rows of the Targets table.
"""

import json

import section_batch
import section_compile
import section_controller
import section_gradient
import section_montecarlo
import section_rhs
import section_scipy
import section_solvers
from common import RESULTS, ROOT, fastest_below

WRITTEN = ROOT / "benchmarks" / "written"

# The measured sections, in the order `run.py` measures them when none is named.
SECTIONS = {
    "solvers": section_solvers,
    "controller": section_controller,
    "scipy": section_scipy,
    "rhs": section_rhs,
    "compile": section_compile,
    "batch": section_batch,
    "gradient": section_gradient,
    "montecarlo": section_montecarlo,
}

# The page after the Targets table: a measured section by its name, a hand-written one by
# its file in `benchmarks/written/`.
LAYOUT = (
    "solvers",
    "controller",
    "scipy",
    "rhs",
    "compile",
    "compile_flags.md",
    "cpu_scheduler.md",
    "start_up.md",
    "batch",
    "gradient",
    "gradient_state.md",  # a subsection of "Value and gradient"
    "design_cost.md",  # a subsection of "Value and gradient"
    "closed_loop_cost.md",
    "montecarlo",
    "batched_rhs.md",
    "scipy_baselines.md",
    "ensemble_baselines.md",
)

HEADER = [
    "# Benchmarks",
    "",
    "Measured by `python benchmarks/run.py` (see its docstring): the generated sections' "
    "numbers come from `benchmarks/results/*.json`, written by that script; the sections "
    "measured by hand (each says so and names its command) are kept as written in "
    "`benchmarks/written/*.md`. Each section "
    "names the machine and its load average when the section started: the machine is "
    "shared, so compare ratios measured in one section, not absolute times across "
    "sections.",
    "",
]


def written(name) -> list[str]:
    """The lines of `benchmarks/written/NAME`, as it stands."""
    return (WRITTEN / name).read_text(encoding="utf-8").rstrip("\n").split("\n")


def _row(target, aim, measured) -> str:
    """One row of the Targets table."""
    return f"| {target} | {aim} | {measured} |"


def targets(stored) -> list[str]:
    """The issue's targets against what the stored sections and the written rows measured."""
    rows = []
    scipy = stored.get("scipy", {}).get("cases", {}).get("Fig. 2(a), no drag")
    if scipy:
        ours = fastest_below([r for r in scipy if r["library"] == "diffrax"])
        theirs = fastest_below([r for r in scipy if r["method"] == "DOP853"])
        if ours and theirs:
            rows.append(
                _row(
                    "Fig. 2(a) forward, N = 4, pitch error < 1e-3 deg: wall after compile",
                    "< 0.1 s",
                    f"{ours['wall_s']:.3f} s ({ours['method']}, rtol {ours['rtol']:.0e})",
                )
            )
            rows.append(
                _row(
                    "same, against SciPy DOP853 at equal accuracy (each at its fastest "
                    "setting below 1e-3 deg)",
                    ">= 30x",
                    f"{theirs['wall_s'] / ours['wall_s']:.0f}x ({theirs['wall_s']:.2f} s at "
                    f"rtol {theirs['rtol']:.0e})",
                )
            )
    # The hand-measured rows compare with the SciPy rows above them.
    rows += written("targets.md")
    drag = stored.get("scipy", {}).get("cases", {}).get("Fig. 2(c), with drag")
    ours = fastest_below([r for r in drag or [] if r["library"] == "diffrax"])
    if ours:
        rows.append(
            _row(
                "Fig. 2(c) forward (drag), N = 4, pitch error < 1e-3 deg: wall after compile",
                "< 0.3 s",
                f"{ours['wall_s']:.3f} s ({ours['method']}, rtol {ours['rtol']:.0e})",
            )
        )
    if "rhs" in stored:
        by_modes = {row["num_modes"]: row for row in stored["rhs"]["rows"]}
        if 4 in by_modes:
            floor = stored["rhs"].get("floor")
            floor_text = (
                f"; {by_modes[4]['kernels']} kernels x {floor['us_per_kernel']:.2f} us floor"
                if floor and "kernels" in by_modes[4]
                else ""
            )
            rows.append(
                _row(
                    "one RHS evaluation in XLA, N = 4",
                    "<= 3 us",
                    f"{by_modes[4]['rhs_us']:.1f} us" + floor_text,
                )
            )
        if 1 in by_modes and 16 in by_modes:
            growth = by_modes[16]["step_us"] / by_modes[1]["step_us"]
            rows.append(
                _row("time per step, N = 1 to 16", "no faster than N^2 (256x)", f"{growth:.1f}x")
            )
    if "gradient" in stored:
        forward = [
            row
            for name, row in stored["gradient"]["rows"].items()
            if name.startswith("forward mode")
        ]
        if forward:
            rows.append(
                _row(
                    "value-and-gradient for (c, L1, L2)",
                    "<= 5x a forward run",
                    f"{forward[0]['ratio']:.2f}x (forward mode; the ratio moves with the "
                    "machine's state: section \"The ratio and the machine's state\")",
                )
            )
    if "compile" in stored:
        cold, warm = stored["compile"]["rows"][0], stored["compile"]["rows"][1]
        rows.append(
            _row(
                "cold compile, forward / gradient",
                "< 5 s / < 15 s",
                f"{cold['forward_s']:.1f} s / {cold['gradient_s']:.1f} s",
            )
        )
        rows.append(
            _row(
                "warm cache, forward / gradient",
                "< 1 s each",
                f"{warm['forward_s']:.1f} s / {warm['gradient_s']:.1f} s",
            )
        )
    if "montecarlo" in stored:
        for row in stored["montecarlo"]["rows"]:
            scipy = row["scipy_loop"]["runs_per_s"]
            measured = f"{row['vmap']['runs_per_s'] / scipy:.0f}x (one process)"
            if row.get("two_devices"):
                two = row["two_devices"]["runs_per_s"] / scipy
                measured += f", {two:.0f}x (2 host devices, one process)"
            if row.get("dask"):
                measured += f", {row['dask']['runs_per_s'] / scipy:.0f}x (Dask, 2 processes)"
            rows.append(
                _row(
                    f"Monte Carlo throughput, N = {row['num_modes']}, vs a SciPy loop",
                    ">= 50x",
                    measured,
                )
            )
    return ["## Targets", "", "| target | aim | measured |", "|---|---|---|", *rows, ""]


def render() -> str:
    """The page, from the stored results and the written sections."""
    placed = {entry for entry in LAYOUT if entry.endswith(".md")} | {"targets.md"}
    unplaced = sorted(path.name for path in WRITTEN.glob("*.md") if path.name not in placed)
    if unplaced:
        # A written section not in LAYOUT would silently fall off the page.
        raise ValueError(f"benchmarks/written/ files not placed in page.LAYOUT: {unplaced}")
    stored = {p.stem: json.loads(p.read_text()) for p in sorted(RESULTS.glob("*.json"))}
    lines = HEADER + targets(stored)
    for entry in LAYOUT:
        if entry.endswith(".md"):
            lines += [*written(entry), ""]
        elif entry in stored:
            lines += SECTIONS[entry].render(stored[entry])
    # Every part ends with a blank line; the page ends with one newline.
    return "\n".join(lines).rstrip("\n") + "\n"
