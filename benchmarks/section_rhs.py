"""Section `rhs`: one right-hand side evaluation, its kernel count and the time per step
against N, and the per-kernel floor of the CPU backend."""

import re

import diffrax
import jax
import jax.numpy as jnp

# benchmarks/rhs_speed.py: importable as the running script (run.py) is in this folder.
import rhs_speed
from common import best_of, run_solve, timed

import jaxtether as jt
from jaxtether import cases


def kernel_count(function, *arguments) -> int:
    """Kernels XLA launches per call of `function`: top-level ops of the compiled entry.

    Fusions, dots, custom calls and calls each run as one kernel on the CPU backend;
    parameters, constants, tuples and bitcasts cost nothing.
    """
    text = jax.jit(function).lower(*arguments).compile().as_text()
    entry = text[text.index("\nENTRY") :]
    return len(re.findall(r"= \S+ (?:fusion|dot|custom-call|call|while|convolution)\(", entry))


def kernel_floor(length=31, links=60, loops=2000):
    """Wall time per kernel (us) of a chain of tiny dependent fused kernels.

    Each link `y - 1e-3 sum(y^2)` on 31 float64s compiles to one fused kernel (the
    reduction fuses with its producer below 32 elements); the time per kernel is the
    launch cost of the CPU backend, the floor under any right-hand side made of kernels.
    """

    def chain(y):
        for _ in range(links):
            y = y - 1e-3 * jnp.sum(y * y)
        return y

    @jax.jit
    def repeated(y):
        return jax.lax.fori_loop(0, loops, lambda i, y_: chain(y_), y)

    y = jnp.linspace(0.0, 1.0, length)
    kernels = kernel_count(chain, y)
    wall = min(timed(lambda: repeated(y), repeats=1)[0] for _ in range(5))
    return dict(kernels_per_chain=kernels, us_per_kernel=wall / loops / kernels * 1e6)


def measure() -> dict:
    """One vector-field evaluation inside XLA (closed form and autodiff reference), its
    kernel count, and the time per step, against N."""
    case = cases.fig2a()
    rows = []
    for num_modes in (1, 2, 4, 8, 16):
        system = jt.TetherSystem.shuttle_subsatellite(num_modes=num_modes)
        model = jt.ModalModel(system, case.orbit, case.law)
        evaluation = rhs_speed.measure(num_modes, evaluations=2000, repeats=5)
        y = rhs_speed._state(model)
        kernels = kernel_count(lambda t, y_: model.vector_field(t, y_), jnp.asarray(3000.0), y)
        duration = 0.5 * float(case.orbit.period)
        # Best of 5: these runs take 0.1-0.3 s, and a shared machine's noise only adds.
        step_wall, result = best_of(
            lambda: run_solve(
                model, jt.TetherState(num_modes), duration, diffrax.Dopri8(), 1e-8, num_saves=11
            ),
            repeats=5,
        )
        rows.append(
            dict(
                num_modes=num_modes,
                rhs_us=evaluation["fast"],
                reference_rhs_us=evaluation["reference"],
                kernels=kernels,
                step_us=step_wall / int(result.num_steps) * 1e6,
                steps=int(result.num_steps),
            )
        )
        print(rows[-1], flush=True)
    floor = kernel_floor()
    print(floor, flush=True)
    return dict(rows=rows, floor=floor)


def render(data) -> list[str]:
    """The section's lines on the page, ending with a blank line."""
    floor = data.get("floor")
    lines = [
        "## Right-hand side cost against N",
        "",
        f"Machine: {data['machine']}.",
        "",
        "One vector-field evaluation inside XLA (`benchmarks/rhs_speed.py`: a jitted "
        "loop of 2000 dependent evaluations, divided; best of 5, the closed form and "
        "the autodiff reference interleaved), the number of kernels XLA launches per "
        "evaluation, and the wall time per Dopri8 step over half an orbit of Fig. 2(a) "
        "(best of 5).",
        "",
        "| N per plane | coordinates | closed form us | autodiff reference us | "
        "kernels | us / step | step time / N = 1 |",
        "|---|---|---|---|---|---|---|",
    ]
    first = data["rows"][0]["step_us"]
    for row in data["rows"]:
        lines.append(
            f"| {row['num_modes']} | {3 + 2 * row['num_modes']} | {row['rhs_us']:.2f} | "
            f"{row.get('reference_rhs_us', float('nan')):.2f} | {row.get('kernels', '-')} | "
            f"{row['step_us']:.0f} | {row['step_us'] / first:.1f} |"
        )
    if floor:
        lines += [
            "",
            f"The floor: a chain of tiny dependent fused kernels costs "
            f"{floor['us_per_kernel']:.2f} us per kernel on this machine "
            "(`kernel_floor` in `benchmarks/section_rhs.py`), whatever the arithmetic inside. "
            "The right-hand side at N = 4 is a few microseconds of kernel launches; a "
            "3 us evaluation would need fewer than about "
            f"{int(3.0 / floor['us_per_kernel'])} kernels in all, where the equations' "
            "chain of dependent steps (the interpolation to the nodes, the kinetic moments, "
            "gravity and the elastic energy at the nodes, the projections onto the modes, the "
            "Schur complement) already orders a few dozen.",
        ]
    lines.append("")
    return lines
