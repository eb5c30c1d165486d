"""A whole design run: optimise, sweep the Pareto front, verify, write what a designer uses.

`run_design(config, out)` is what `jaxtether optimise CONFIG --out DIR` does:

1. the design itself: L-BFGS on the config's objective at design fidelity (`[design]`),
   nominal or robust over a batch of uncertain inputs (`[robust]`), resumable from
   `DIR/history.jsonl`;
2. the Pareto front of peak pitch against peak $B_1$ (`[front] peak_b1_m`): one
   epsilon-constrained design per bound, loosest first, each warm-started from the one
   before (`DIR/front.csv`, `DIR/front.png`);
3. verification: the mission's own law and every optimum re-simulated at the
   verification fidelity (`[verify]`, more modes and a tighter tolerance) through the
   same path as `jaxtether run`, so that the improvement is shown to be physical;
4. outputs: `summary.json` (`start` and `optimised` at verification fidelity, and the
   design-fidelity numbers beside them), `optimised.toml` (a mission file that
   `jaxtether run` replays exactly), `optimised.csv` and `optimised.nc` (the verified
   trajectory), `before_after.png`.
"""

import json
import pathlib

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, Float

from ..control import AbstractFeedbackLaw, TrackingLaw
from ..deployment import AbstractDeploymentLaw, ChebyshevRateLaw, CombinationLaw
from ..io.mission import Mission, dumps_mission, loads_mission
from ..io.safety import atomic_path, atomic_write_text, file_digests
from ..simulate import simulate
from ..solvers import solver_named
from .config import DesignConfig
from .loop import DeploymentProblem, optimise, outcome
from .objectives import Objective, PeakBound
from .parametrisation import TRACKING_GAINS, AbstractParametrisation

OUTCOME_KEYS = (
    "peak_pitch_deg",
    "peak_roll_deg",
    "peak_b1_m",
    "peak_a1_m",
    "last_orbit_pitch_deg",
    "last_orbit_roll_deg",
    "last_orbit_b1_amplitude_m",
    "final_length_m",
    "t99_s",
    "max_reel_speed_m_s",
    "final_speed_m_s",
    "min_tension_N",
)


class FixedLaw(AbstractParametrisation):
    """A law with no free parameters: evaluates a given law through the design machinery."""

    fixed: AbstractDeploymentLaw | AbstractFeedbackLaw

    @property
    def num_parameters(self) -> int:
        return 0

    @property
    def initial_length(self):
        """$L(0)$ (m) of the law (read by `DeploymentProblem`'s deadline checks)."""
        return self.fixed.initial_length

    def law(self, parameters: Float[Array, " 0"]) -> AbstractDeploymentLaw | AbstractFeedbackLaw:
        return self.fixed


def law_table(law: AbstractDeploymentLaw | AbstractFeedbackLaw, base: dict | None = None) -> dict:
    """The `[law]` section of a mission file for a designed law (units of the format).

    A `TrackingLaw` is written over `base`, the mission's own `[law]` table: its gains
    and, for a `chebyshev_rate` reference, the reference's coefficients are replaced,
    everything else (reference type, lengths, deadline, reference pitch, feedforward)
    is kept as the mission wrote it.
    """
    if isinstance(law, TrackingLaw):
        if base is None or base.get("type") != "tracking":
            raise ValueError("a TrackingLaw is written over the mission's tracking [law] table")
        table = dict(base)
        for name in TRACKING_GAINS:
            table[name] = float(getattr(law, name))
        if isinstance(law.reference, ChebyshevRateLaw):
            table["coefficients"] = [float(c) for c in np.asarray(law.reference.coefficients)]
        return table
    if isinstance(law, ChebyshevRateLaw):
        table = {
            "type": "chebyshev_rate",
            "initial_length_km": float(law.initial_length) / 1e3,
            "final_length_km": float(law.final_length) / 1e3,
            "deadline_s": float(law.deadline),
            "coefficients": [float(c) for c in np.asarray(law.coefficients)],
            "end_order": int(law.end_order),
        }
        if law.start_order:
            table["start_order"] = int(law.start_order)
        return table
    if isinstance(law, CombinationLaw):
        return {
            "type": "combination",
            "initial_length_km": float(law.initial_length) / 1e3,
            "rate_per_s": float(law.rate),
            "first_switch_length_km": float(law.first_switch_length) / 1e3,
            "second_switch_length_km": float(law.second_switch_length) / 1e3,
        }
    raise ValueError(f"no mission-file form for {type(law).__name__}")


def mission_with_law(
    mission: Mission, law: AbstractDeploymentLaw | AbstractFeedbackLaw, name: str, title: str
):
    """`mission` with its `[law]` replaced, re-read from its TOML (as `jaxtether run` will)."""
    table = {section: dict(values) for section, values in mission.table.items()}
    table["law"] = law_table(law, table["law"])
    table["output"] = {**table["output"], "name": name, "title": title}
    import tomli_w

    # Through the text, so that the law verified is the law the file holds, bit for bit.
    return loads_mission(tomli_w.dumps(table))


def verify(mission: Mission):
    """Simulate a mission as `jaxtether run` does; `(result, numbers)` at its fidelity."""
    result = simulate(
        mission.system,
        mission.orbit,
        mission.law,
        mission.initial_state,
        **mission.simulate_options(),
    )
    numbers = {k: float(v) for k, v in outcome(result, mission.model).items()}
    return result, numbers


def _robust_statistics(problem: DeploymentProblem, law, robust: dict, mission: Mission) -> dict:
    """Mean and worst case over the robust batch, at `mission`'s fidelity, for one law."""
    simulation = mission.simulation
    verifying = DeploymentProblem(
        mission.system,
        mission.orbit,
        FixedLaw(law),
        problem.objective,
        problem.duration,
        forces=problem.forces,
        initial_state=mission.initial_state,
        rtol=simulation["rtol"],
        atol=simulation["atol"],
        num_saves=simulation["num_saves"],
        max_steps=simulation["max_steps"],
        solver=solver_named(simulation["solver"]),
        reel=mission.reel,
        limits=mission.limits,
    )

    @eqx.filter_jit
    def members(p, inputs):
        return jax.vmap(lambda i: p.value(jnp.zeros(0), None, i)[1])(inputs)

    details = members(verifying, robust["inputs"])
    statistics = {}
    for key in (
        "peak_pitch_deg",
        "peak_b1_m",
        "peak_roll_deg",
        "last_orbit_pitch_deg",
        "last_orbit_b1_amplitude_m",
    ):
        values = np.asarray(details[key])
        statistics[key] = {"mean": float(values.mean()), "worst": float(values.max())}
    statistics["succeeded"] = int(np.sum(np.asarray(details["succeeded"])))
    return statistics


def _with_b1_bound(problem: DeploymentProblem, bound: float) -> DeploymentProblem:
    """The problem with its peak-$B_1$ bound set to `bound` (m), same compiled structure."""
    index = _b1_bound_index(problem.objective)
    old = problem.objective.terms[index]
    new = PeakBound("B1", bound, old.weight if float(old.weight) > 0 else 1e4)
    terms = list(problem.objective.terms)
    terms[index] = new
    return eqx.tree_at(lambda p: p.objective, problem, Objective(tuple(terms)))


def _b1_bound_index(objective: Objective) -> int:
    for index, term in enumerate(objective.terms):
        if isinstance(term, PeakBound) and term.signal == "B1":
            return index
    raise ValueError("the problem has no peak-B1 bound")


def ensure_b1_bound(problem: DeploymentProblem) -> DeploymentProblem:
    """Give the problem an inactive peak-$B_1$ bound (weight 0) if it has none.

    The front changes only the bound's numbers, so the design and every point of the
    front share one compiled value-and-gradient.
    """
    try:
        _b1_bound_index(problem.objective)
        return problem
    except ValueError:
        # Weight 0 and a bound no tether reaches: no penalty, and no violation reported.
        terms = (*problem.objective.terms, PeakBound("B1", 1e12, weight=0.0))
        return eqx.tree_at(lambda p: p.objective, problem, Objective(terms))


def _design_numbers(record: dict) -> dict:
    return {k: record[k] for k in OUTCOME_KEYS if k in record}


def run_design(config: DesignConfig, out, *, iterations: int | None = None, log=print) -> dict:
    """Run the whole design of `config` into the directory `out`; returns the summary."""
    out = pathlib.Path(out)
    problem = ensure_b1_bound(config.problem)
    robust = config.robust or {}
    batch = dict(inputs=robust.get("inputs"), statistic=robust.get("statistic", "mean"))
    total_iterations = config.iterations if iterations is None else iterations

    log(
        f"design: {total_iterations} iterations at N = {problem.system.num_modes}, "
        f"rtol = {float(problem.rtol):g}"
        + (
            f", robust over {robust['num_samples']} samples ({batch['statistic']})"
            if robust
            else ""
        )
    )
    result = optimise(
        problem,
        config.start,
        iterations=total_iterations,
        history=out / config.history,
        max_step=config.max_step,
        callback=log,
        **batch,
    )
    optimum = result.parameters
    last = result.history[-1]

    front_rows = []
    if config.front_bounds:
        parameters = optimum
        for bound in config.front_bounds:
            log(f"front: peak |B1| <= {bound:g} m")
            point = optimise(
                _with_b1_bound(problem, bound),
                parameters,
                iterations=config.front_iterations,
                history=out / f"front_b1_{bound:g}m.jsonl",
                max_step=config.max_step,
                callback=log,
            )
            parameters = point.parameters
            record = point.history[-1]
            law = problem.parametrisation.law(parameters)
            verified = mission_with_law(config.verify_mission, law, "front", "front point")
            _, numbers = verify(verified)
            front_rows.append(
                dict(
                    bound_b1_m=bound,
                    design_peak_pitch_deg=record["peak_pitch_deg"],
                    design_peak_b1_m=record["peak_b1_m"],
                    **{k: numbers[k] for k in OUTCOME_KEYS},
                    objective=record["value"],
                    iterations=record["iteration"],
                    parameters=json.dumps(np.asarray(parameters).tolist()),
                )
            )

    log(
        f"verifying at N = {config.verify_mission.system.num_modes}, rtol = "
        f"{config.verify_mission.simulation['rtol']:g}"
    )
    start_result, start_numbers = verify(config.verify_mission)
    law = problem.parametrisation.law(optimum)
    optimised_mission = mission_with_law(
        config.verify_mission,
        law,
        "optimised",
        f"{config.verify_mission.output['title'] or 'mission'}: optimised law",
    )
    optimised_result, optimised_numbers = verify(optimised_mission)

    from ..io import write_csv, write_netcdf
    from .plots import plot_before_after, plot_front

    # Every file through a temporary name and a rename (jaxtether.io.safety).
    written = [atomic_write_text(out / "optimised.toml", dumps_mission(optimised_mission))]
    with atomic_path(out / "optimised.csv") as temporary:
        write_csv(optimised_result, temporary)
    with atomic_path(out / "optimised.nc") as temporary:
        write_netcdf(optimised_result, temporary, {"mission": dumps_mission(optimised_mission)})
    with atomic_path(out / "before_after.png") as temporary:
        plot_before_after(
            start_result, optimised_result, temporary, title=optimised_mission.output["title"]
        )
    written += [out / "optimised.csv", out / "optimised.nc", out / "before_after.png"]
    if front_rows:
        written.append(atomic_write_text(out / "front.csv", _csv(front_rows)))
        with atomic_path(out / "front.png") as temporary:
            plot_front(front_rows, start_numbers, temporary)
        written.append(out / "front.png")

    summary = dict(
        mission=config.raw["mission"],
        law_family=type(problem.parametrisation).__name__,
        start=start_numbers,
        optimised=optimised_numbers,
        improvement_percent={
            k: 100.0 * (1.0 - optimised_numbers[k] / start_numbers[k])
            for k in ("peak_pitch_deg", "peak_b1_m")
            if start_numbers[k] > 0
        },
        design_fidelity=dict(
            num_modes=problem.system.num_modes,
            rtol=float(problem.rtol),
            num_saves=problem.num_saves,
            solver=config.mission.simulation["solver"],
            optimised=_design_numbers(last),
        ),
        verify_fidelity=dict(
            num_modes=config.verify_mission.system.num_modes,
            rtol=config.verify_mission.simulation["rtol"],
            num_saves=config.verify_mission.simulation["num_saves"],
            solver=config.verify_mission.simulation["solver"],
        ),
        parameters=np.asarray(optimum).tolist(),
        objective=float(result.value),
        iterations=last["iteration"],
        converged=result.converged,
        evaluations_this_run=result.evaluations,
        wall_time_s_this_run=result.wall_time_s,
        front=front_rows,
        fingerprint=config.fingerprint,
    )
    if robust:
        log("verifying the robust batch")
        summary["robust"] = dict(
            num_samples=robust["num_samples"],
            seed=robust["seed"],
            statistic=robust["statistic"],
            start=_robust_statistics(
                problem, config.verify_mission.law, robust, config.verify_mission
            ),
            optimised=_robust_statistics(
                problem, optimised_mission.law, robust, config.verify_mission
            ),
        )
    # The summary last, naming its files with their SHA-256: the set is complete exactly
    # when every file it names has that digest (jaxtether.io.safety.verify_digests).
    summary["files"] = file_digests(sorted(written), out)
    atomic_write_text(out / "summary.json", json.dumps(summary, indent=2) + "\n")
    return summary


def _csv(rows: list[dict]) -> str:
    columns = list(rows[0])
    lines = [",".join(columns)]
    for row in rows:
        cells = []
        for name in columns:
            value = row[name]
            cells.append(f'"{value}"' if isinstance(value, str) else f"{value:.10g}")
        lines.append(",".join(cells))
    return "\n".join(lines) + "\n"
