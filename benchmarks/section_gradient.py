"""Section `gradient`: value and gradient of the optimisation objective by each route, as
a multiple of a forward run (measured by `gradient_modes.py` in a fresh process)."""

from common import script_section


def measure() -> dict:
    """Value-and-gradient for (c, L1, L2) by each route, as a multiple of a forward run."""
    return script_section("gradient_modes.py")


def render(data) -> list[str]:
    """The section's lines on the page, ending with a blank line."""
    arguments = data["arguments"]
    lines = [
        "## Value and gradient",
        "",
        f"Machine: {data['machine']}.",
        "",
        f"`benchmarks/gradient_modes.py`: the optimisation objective for the "
        f"{arguments['law']} law's parameters, N = {arguments['num_modes']}, "
        f"{arguments['orbits']:g} orbit(s), rtol = {arguments['rtol']:g}, Dopri8; "
        f"best of {arguments['repeats']} interleaved rounds after compilation (one call of "
        "each evaluation per round, so that the machine's drift in speed reaches every row "
        "alike).",
        "",
        "| evaluation | best (s) | x forward run | compile + first call (s) | "
        "max rel. gradient difference vs forward mode |",
        "|---|---|---|---|---|",
    ]
    for name, row in data["rows"].items():
        lines.append(
            f"| {name} | {row['best_s']:.3f} | {row['ratio']:.2f} | "
            f"{row['compile_and_first_s']:.1f} | {row['gradient_difference']} |"
        )
    lines += [
        "",
        "`jaxtether.optimise` uses forward mode unless a config asks for reverse mode"
        " (docs/optimisation.md).",
        "",
    ]
    return lines
