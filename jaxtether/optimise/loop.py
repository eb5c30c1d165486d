"""The optimisation problem, its value and gradient, and the L-BFGS loop.

The objective is differentiated through the whole nonlinear flexible simulation
(diffrax, discretise-then-optimise). The differentiation mode is a field of the problem:
forward mode (`jax.jacfwd` with `diffrax.ForwardMode`) costs about one extra tangent per
parameter and needs no checkpoints; reverse mode (`diffrax.RecursiveCheckpointAdjoint`)
costs a fixed multiple of a forward run whatever the number of parameters.
`benchmarks/gradient_modes.py` measures both; docs/optimisation.md records the choice.
"""

import json
import math
import pathlib
import time
from collections.abc import Callable

import diffrax
import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import optax
from jaxtyping import Array, Float

from .. import _validation
from ..control import AbstractFeedbackLaw, ClosedLoopModel, Reel, ReelLimits
from ..models.modal import AbstractGeneralisedForce, ModalModel
from ..orbit import KeplerOrbit
from ..simulate import DEFAULT_RTOL, SimulationResult, default_solver, solve
from ..state import TetherState
from ..system import TetherSystem
from .objectives import Deadline, Objective, ReelSpeedLimit, length_rate, smooth_peak
from .parametrisation import AbstractParametrisation

MODES = ("forward", "reverse")


class DeploymentProblem(eqx.Module):
    """What to optimise: system, orbit, law parametrisation, objective and run options.

    **Fields:**

    - `system`, `orbit`: the `TetherSystem` and `KeplerOrbit` (nominal; a batch of
      uncertain systems, or of uncertain inputs, can be passed to `value` instead).
    - `initial_state`: the `TetherState` at $t = 0$ (default: at rest on the local
      vertical, quasi-static strain).
    - `parametrisation`: an `AbstractParametrisation` (the law's free parameters).
    - `objective`: an `Objective`.
    - `duration`: simulated time (s), from the start of deployment.
    - `forces`: external generalised forces (e.g. `AerodynamicDrag`), a tuple.
    - `rtol`, `atol`: integrator tolerances on the scaled state.
    - `num_saves`: save points (static); peaks and means are taken over them.
    - `max_steps`: integrator step limit (static); it also sizes reverse-mode checkpoints.
    - `mode`: `"forward"` or `"reverse"` differentiation (static).
    - `solver`: a diffrax solver (default Dopri8, as `simulate`).
    - `reel`, `limits`: the `Reel` and `ReelLimits` of a feedback law (a parametrisation
      whose law is an `AbstractFeedbackLaw`, e.g. `TrackingGainsParametrisation`): the
      run is then a `ClosedLoopModel`, as in `jaxtether run`. Defaults `Reel()` and
      `ReelLimits()`; unused by prescribed laws.
    """

    system: TetherSystem
    orbit: KeplerOrbit
    parametrisation: AbstractParametrisation
    objective: Objective
    duration: Float[Array, ""]
    forces: tuple[AbstractGeneralisedForce, ...]
    initial_state: TetherState
    rtol: Float[Array, ""]
    atol: Float[Array, ""]
    num_saves: int = eqx.field(static=True)
    max_steps: int = eqx.field(static=True)
    mode: str = eqx.field(static=True)
    solver: diffrax.AbstractSolver = eqx.field(static=True)
    reel: Reel
    limits: ReelLimits

    def __init__(
        self,
        system: TetherSystem,
        orbit: KeplerOrbit,
        parametrisation: AbstractParametrisation,
        objective: Objective,
        duration,
        *,
        forces: tuple[AbstractGeneralisedForce, ...] = (),
        initial_state: TetherState | None = None,
        rtol=DEFAULT_RTOL,
        atol=None,
        num_saves: int = 600,
        max_steps: int = 50_000,
        mode: str = "forward",
        solver: diffrax.AbstractSolver | None = None,
        reel: Reel | None = None,
        limits: ReelLimits | None = None,
    ):
        self.system = system
        self.orbit = orbit
        self.parametrisation = parametrisation
        self.objective = objective
        self.duration = jnp.asarray(duration, dtype=float)
        self.forces = tuple(forces)
        self.initial_state = (
            TetherState(system.num_modes) if initial_state is None else initial_state
        )
        self.rtol = jnp.asarray(rtol, dtype=float)
        self.atol = jnp.asarray(rtol if atol is None else atol, dtype=float)
        self.num_saves = int(num_saves)
        self.max_steps = int(max_steps)
        self.mode = mode
        self.solver = default_solver() if solver is None else solver
        self.reel = Reel() if reel is None else reel
        self.limits = ReelLimits() if limits is None else limits

    def __check_init__(self):
        # Everything a user can get wrong is checked here, on concrete numbers, so that a
        # bad configuration fails in milliseconds rather than after a compile.
        if self.mode not in MODES:
            raise ValueError(f"mode = {self.mode!r}; use 'forward' or 'reverse'.")
        _validation.require_positive("duration", self.duration, "s")
        _validation.require_positive("rtol", self.rtol)
        _validation.require_positive("atol", self.atol)
        if self.num_saves < 2:
            raise ValueError(f"num_saves = {self.num_saves}; save at least 2 points.")
        if not isinstance(self.objective, Objective):
            raise ValueError("objective must be a jaxtether.optimise.Objective.")
        if not isinstance(self.parametrisation, AbstractParametrisation):
            raise ValueError("parametrisation must be an AbstractParametrisation.")
        self._check_deadlines()

    def _check_deadlines(self):
        speeds = [t.maximum for t in self.objective.terms if isinstance(t, ReelSpeedLimit)]
        deadlines = [
            (t.target, t.deadline, t.fraction)
            for t in self.objective.terms
            if isinstance(t, Deadline)
        ]
        law = self.parametrisation
        if hasattr(law, "deadline") and hasattr(law, "final_length"):
            deadlines.append((law.final_length, law.deadline, law.fraction))
        initial = _validation.concrete(law.initial_length)
        duration = _validation.concrete(self.duration)
        for target, deadline, fraction in deadlines:
            target, deadline, fraction = (
                _validation.concrete(x) for x in (target, deadline, fraction)
            )
            if any(x is None for x in (target, deadline, fraction, initial, duration)):
                continue
            if np.any(deadline > duration):
                raise ValueError(
                    f"deadline = {deadline} s is after the end of the run (duration = "
                    f"{duration} s); lengthen duration or bring the deadline forward."
                )
            for speed in speeds:
                speed = _validation.concrete(speed)
                if speed is None:
                    continue
                # Even at full reel speed from t = 0 the tether needs this long.
                shortest = (fraction * target - initial) / speed
                if np.any(deadline < shortest):
                    raise ValueError(
                        f"deadline = {deadline} s is shorter than physically possible: "
                        f"paying out {fraction * target - initial} m at the reel speed "
                        f"bound {speed} m/s takes at least {shortest} s. Lengthen the "
                        "deadline or raise ReelSpeedLimit.maximum."
                    )

    @property
    def adjoint(self) -> diffrax.AbstractAdjoint:
        if self.mode == "forward":
            return diffrax.ForwardMode()
        return diffrax.RecursiveCheckpointAdjoint()

    def model(self, law, system: TetherSystem) -> ModalModel | ClosedLoopModel:
        """The model of one run: a `ClosedLoopModel` for a feedback law, else modal."""
        if isinstance(law, AbstractFeedbackLaw):
            return ClosedLoopModel(system, self.orbit, law, self.forces, self.reel, self.limits)
        return ModalModel(system, self.orbit, law, self.forces)

    def simulate(self, parameters, system: TetherSystem | None = None, inputs=None):
        """The `SimulationResult` and the model (`ModalModel` or `ClosedLoopModel`).

        `system` replaces the nominal system; `inputs` (a dict of scalars named as the
        Monte Carlo inputs, `jaxtether.montecarlo.known_parameters`) perturbs the model
        and the initial state, as a Monte Carlo run does.
        """
        system = self.system if system is None else system
        model = self.model(self.parametrisation.law(parameters), system)
        state = self.initial_state
        if inputs:
            from ..montecarlo.sampling import apply_inputs

            model, state = apply_inputs(model, state, inputs)
        result = solve(
            model,
            state,
            self.duration,
            num_saves=self.num_saves,
            solver=self.solver,
            rtol=self.rtol,
            atol=self.atol,
            max_steps=self.max_steps,
            adjoint=self.adjoint,
        )
        return result, model

    def value(
        self, parameters: Float[Array, " K"], system: TetherSystem | None = None, inputs=None
    ):
        """Objective (deg-equivalents) and a dictionary of details, for one system.

        A failed solve returns `+inf`, which the line search rejects. Under
        `jax.vmap(problem.value, in_axes=(None, 0))` over a batch of systems, the robust
        (expected-value) objective is the mean of the first output.
        """
        result, model = self.simulate(parameters, system, inputs)
        total, details = self.objective(result, model)
        total = jnp.where(result.succeeded, total, jnp.inf)
        details.update(outcome(result, model))
        details["succeeded"] = result.succeeded
        return total, details


def outcome(result: SimulationResult, model: ModalModel | ClosedLoopModel) -> dict:
    """The numbers a designer reads (true maxima, not smooth peaks), as arrays.

    `peak_pitch_deg`, `peak_roll_deg`, `peak_b1_m`, `peak_a1_m` over the run;
    `last_orbit_pitch_deg` (largest $|\\alpha|$ over the last orbital period),
    `last_orbit_roll_deg`, `last_orbit_b1_amplitude_m` (half the peak-to-peak of $B_1$
    there); `final_length_m`; `t99_s` (first save within 1 % of the final length: at
    which $L \\ge 0.99\\,L_{final}$ for a deployment, $L \\le 1.01\\,L_{final}$ for a
    retrieval); `max_reel_speed_m_s` ($\\max |\\dot L|$ over the saves);
    `final_speed_m_s` ($|\\dot L|$ at the last save); `min_tension_N` (both ends).
    """
    window = result.time >= result.time[-1] - model.orbit.period
    b1 = result.in_plane[:, 0]
    a1 = result.out_of_plane[:, 0]
    final = result.length[-1]
    reached = jnp.where(
        final >= result.length[0], result.length >= 0.99 * final, result.length <= 1.01 * final
    )
    rate = length_rate(result, model)
    return dict(
        peak_pitch_deg=jnp.max(jnp.abs(result.pitch_deg)),
        peak_roll_deg=jnp.max(jnp.abs(result.roll_deg)),
        peak_b1_m=jnp.max(jnp.abs(b1)),
        peak_a1_m=jnp.max(jnp.abs(a1)),
        last_orbit_pitch_deg=jnp.max(jnp.where(window, jnp.abs(result.pitch_deg), 0.0)),
        last_orbit_roll_deg=jnp.max(jnp.where(window, jnp.abs(result.roll_deg), 0.0)),
        last_orbit_b1_amplitude_m=0.5
        * (jnp.max(jnp.where(window, b1, -jnp.inf)) - jnp.min(jnp.where(window, b1, jnp.inf))),
        final_length_m=final,
        t99_s=result.time[jnp.argmax(reached)],
        max_reel_speed_m_s=jnp.max(jnp.abs(rate)),
        final_speed_m_s=jnp.abs(rate[-1]),
        min_tension_N=jnp.minimum(
            jnp.min(result.tension_shuttle), jnp.min(result.tension_subsatellite)
        ),
    )


def expected_value(
    problem: DeploymentProblem,
    parameters,
    systems: TetherSystem | None = None,
    inputs: dict | None = None,
    statistic: str = "mean",
):
    """Robust objective over a batch: of `systems` and/or of uncertain `inputs`.

    Every array of the batch has a leading axis of the same size. `statistic="mean"`
    gives the expected value, `"worst"` the smooth maximum over the members (power mean
    of order 16, `smooth_peak`). The details are means over the batch, with the worst
    member's true peaks added as `worst_peak_pitch_deg` and `worst_peak_b1_m`.
    """
    batch_axes = (None, 0 if systems is not None else None, 0 if inputs is not None else None)
    totals, details = jax.vmap(problem.value, in_axes=batch_axes)(parameters, systems, inputs)
    if statistic == "mean":
        total = jnp.mean(totals)
    elif statistic == "worst":
        total = smooth_peak(totals, 16.0)
    else:
        raise ValueError(f"statistic = {statistic!r}; use 'mean' or 'worst'.")
    summary = jax.tree.map(jnp.mean, details)
    summary["worst_peak_pitch_deg"] = jnp.max(details["peak_pitch_deg"])
    summary["worst_peak_b1_m"] = jnp.max(details["peak_b1_m"])
    return total, summary


def stack_systems(systems) -> TetherSystem:
    """A batch (leading axis) from a list of `TetherSystem`s with the same static fields."""
    return jax.tree.map(lambda *leaves: jnp.stack(leaves), *systems)


@eqx.filter_jit
def value_and_grad(
    problem: DeploymentProblem,
    parameters,
    systems: TetherSystem | None = None,
    inputs: dict | None = None,
    statistic: str = "mean",
):
    """`(value, gradient, details)` of the objective, in the problem's mode; jitted.

    With `systems` and/or `inputs` (a batch) the objective is `expected_value` with the
    given `statistic`. Forward mode builds the gradient from $K$ tangents (`jax.jacfwd`,
    batched by vmap), reverse mode from one backward pass through diffrax's recursive
    checkpoints.
    """

    def objective(p):
        if systems is None and inputs is None:
            total, details = problem.value(p)
        else:
            total, details = expected_value(problem, p, systems, inputs, statistic)
        return total, (total, details)

    if problem.mode == "forward":
        gradient, (total, details) = jax.jacfwd(objective, has_aux=True)(parameters)
    else:
        gradient, (total, details) = jax.grad(objective, has_aux=True)(parameters)
    return total, gradient, details


@eqx.filter_jit
def objective_value(
    problem: DeploymentProblem,
    parameters,
    systems: TetherSystem | None = None,
    inputs: dict | None = None,
    statistic: str = "mean",
):
    """The objective and its details without a gradient (one forward run); jitted."""
    if systems is None and inputs is None:
        return problem.value(parameters)
    return expected_value(problem, parameters, systems, inputs, statistic)


# -- the loop ----------------------------------------------------------------------------


class OptimisationResult(eqx.Module):
    """Outcome of `optimise`.

    **Fields:** `parameters` (the best, shape `(K,)`); `value`; `history` (a list of
    per-iteration records: iteration, value, gradient norm, step, parameters, gradient,
    terms, violations, peaks, wall time); `converged` (bool); `evaluations` (number of
    value-and-gradient evaluations, this run); `wall_time_s` (this run).
    """

    parameters: Array
    value: float
    history: list
    converged: bool
    evaluations: int
    wall_time_s: float


def _to_python(tree):
    return jax.tree.map(lambda x: np.asarray(x).tolist(), tree)


def _record(iteration, value, gradient, details, parameters, step, wall) -> dict:
    details = _to_python(details)
    return dict(
        iteration=iteration,
        value=float(value),
        gradient_norm=float(np.linalg.norm(np.asarray(gradient))),
        step=float(step),
        parameters=np.asarray(parameters).tolist(),
        gradient=np.asarray(gradient).tolist(),
        terms=details["terms"],
        violations=details["violations"],
        **{k: v for k, v in details.items() if k not in ("terms", "violations")},
        wall_time_s=wall,
    )


class HistoryError(ValueError):
    """A history file cannot be resumed from; the message says how to start afresh."""


def read_history(path) -> list[dict]:
    """The records of a history file (JSON lines).

    An unfinished last line (the process was killed while writing it) is dropped; a
    damaged line before the last raises `HistoryError`, since the records after it
    cannot be trusted to continue the ones before.
    """
    path = pathlib.Path(path)
    if not path.exists():
        return []
    lines = path.read_text().splitlines()
    records = []
    for number, line in enumerate(lines, start=1):
        try:
            record = json.loads(line)
            if not isinstance(record, dict) or "parameters" not in record:
                raise ValueError("not a record")
        except ValueError as error:
            if number == len(lines):
                break  # the process was killed while writing this line
            raise HistoryError(
                f"{path}: line {number} of {len(lines)} is not a valid record ({error}); "
                "the history is damaged. Delete it to start the optimisation afresh."
            ) from error
        records.append(record)
    return records


def optimise(
    problem: DeploymentProblem,
    initial_parameters,
    *,
    iterations: int = 30,
    systems: TetherSystem | None = None,
    inputs: dict | None = None,
    statistic: str = "mean",
    history: str | pathlib.Path | None = None,
    gradient_tolerance: float = 1e-4,
    value_tolerance: float = 1e-6,
    max_step: float = 1.0,
    memory_size: int = 10,
    max_backtracks: int = 8,
    callback: Callable[[dict], None] | None = print,
) -> OptimisationResult:
    """Minimise the problem's objective with L-BFGS (optax) and a backtracking line search.

    Directions come from `optax.scale_by_lbfgs`; the step along them is found on the
    host by Armijo backtracking (halving, at most `max_backtracks` times), capped at
    `max_step` in parameter space (the parameters are log-ratios or Chebyshev
    coefficients, so 1 is a large step). Each trial is one jitted value-and-gradient
    evaluation, and the accepted trial's gradient is the next iteration's, so an
    iteration usually costs one evaluation and everything shares one compilation.

    **Arguments:**

    - `problem`: a `DeploymentProblem`; `initial_parameters`: shape `(K,)`.
    - `iterations`: the total number of accepted iterations, counting resumed ones.
    - `systems`, `inputs`, `statistic`: a batch of uncertain systems and/or uncertain
      inputs (see `expected_value`) for the robust objective, its mean or its worst case.
    - `history`: a JSON-lines file written after every iteration. If it exists, the run
      resumes from its last record; L-BFGS's memory is rebuilt exactly by replaying
      the recorded (parameters, gradient) pairs, which costs no simulation.
    - `gradient_tolerance`: stop when $\\|\\nabla J\\|_\\infty$ is below it.
    - `value_tolerance`: stop when an accepted step lowers $J$ by less than this
      (relative to $\\max(|J|, 1)$).
    - `callback`: called with each record (default: print a one-line summary).

    **Returns:** an `OptimisationResult`.
    """
    if not isinstance(problem, DeploymentProblem):
        raise ValueError(f"problem = {problem!r}; give a jaxtether.optimise.DeploymentProblem.")
    if iterations < 0:
        raise ValueError(f"iterations = {iterations}; give a number >= 0.")
    for name, value in (
        ("gradient_tolerance", gradient_tolerance),
        ("value_tolerance", value_tolerance),
        ("max_step", max_step),
    ):
        if not (math.isfinite(value) and value > 0):
            raise ValueError(f"{name} = {value}; give a positive number.")
    parameters = jnp.asarray(initial_parameters, dtype=float)
    expected = problem.parametrisation.num_parameters
    if parameters.shape != (expected,):
        raise ValueError(
            f"initial_parameters has shape {parameters.shape}; the parametrisation "
            f"takes {expected} parameters, shape ({expected},)."
        )
    direction_transform = optax.chain(
        optax.scale_by_lbfgs(memory_size=memory_size), optax.scale(-1.0)
    )
    compiled_update = jax.jit(direction_transform.update)

    def update(gradient, state, parameters):
        # optax's L-BFGS mixes int32 counters with int64 indices under x64; allow the
        # standard (implicit) promotion inside it even where callers run strict.
        with jax.numpy_dtype_promotion("standard"):
            return compiled_update(gradient, state, parameters)

    state = direction_transform.init(parameters)
    records = read_history(history) if history is not None else []
    for record in records:
        if len(record["parameters"]) != expected:
            raise HistoryError(
                f"{history}: its records have {len(record['parameters'])} parameters, the "
                f"problem {expected}; it belongs to another design. Delete it to start "
                "afresh, or write the history elsewhere."
            )
    if history is not None:
        pathlib.Path(history).parent.mkdir(parents=True, exist_ok=True)
        # Rewrite the valid records, so that a line torn by a kill is dropped before
        # the next record is appended.
        pathlib.Path(history).write_text("".join(json.dumps(r) + "\n" for r in records))
    # Replay: the L-BFGS state is a function of the (parameters, gradient) sequence only.
    for record in records[:-1]:
        _, state = update(jnp.asarray(record["gradient"]), state, jnp.asarray(record["parameters"]))

    start = time.perf_counter()
    evaluations = 0

    def evaluate(p):
        nonlocal evaluations
        evaluations += 1
        value, gradient, details = value_and_grad(problem, p, systems, inputs, statistic)
        return float(value), gradient, details

    if records:
        last = records[-1]
        parameters = jnp.asarray(last["parameters"])
        value, gradient = last["value"], jnp.asarray(last["gradient"])
        iteration = last["iteration"]
    else:
        value, gradient, details = evaluate(parameters)
        iteration = 0
        record = _record(0, value, gradient, details, parameters, 0.0, time.perf_counter() - start)
        _write(history, record)
        records.append(record)
        if callback is not None:
            callback(_summary(record))
    converged = bool(np.max(np.abs(np.asarray(gradient))) < gradient_tolerance)
    while iteration < iterations and not converged:
        direction, new_state = update(gradient, state, parameters)
        norm = float(jnp.linalg.norm(direction))
        scale = min(1.0, max_step / norm) if norm > 0 else 1.0
        slope = float(jnp.dot(gradient, direction))
        if not slope < 0:
            # Not a descent direction (a curvature pair was bad): fall back to steepest.
            direction, slope = -gradient, -float(jnp.dot(gradient, gradient))
            scale = min(1.0, max_step / float(jnp.linalg.norm(direction)))
        accepted = False
        for _ in range(max_backtracks + 1):
            trial = parameters + scale * direction
            trial_value, trial_gradient, trial_details = evaluate(trial)
            if math.isfinite(trial_value) and trial_value <= value + 1e-4 * scale * slope:
                accepted = True
                break
            scale *= 0.5
        if not accepted:
            break
        iteration += 1
        state = new_state
        decrease = value - trial_value
        parameters, value, gradient = trial, trial_value, trial_gradient
        record = _record(
            iteration,
            value,
            gradient,
            trial_details,
            parameters,
            scale,
            time.perf_counter() - start,
        )
        _write(history, record)
        records.append(record)
        if callback is not None:
            callback(_summary(record))
        converged = bool(np.max(np.abs(np.asarray(gradient))) < gradient_tolerance) or (
            decrease < value_tolerance * max(abs(value), 1.0)
        )
    return OptimisationResult(
        parameters=parameters,
        value=float(value),
        history=records,
        converged=converged,
        evaluations=evaluations,
        wall_time_s=time.perf_counter() - start,
    )


def _write(history, record) -> None:
    if history is None:
        return
    with open(history, "a") as file:
        file.write(json.dumps(record) + "\n")
        file.flush()


def _summary(record) -> str:
    violations = max(record["violations"].values(), default=0.0)
    return (
        f"iter {record['iteration']:3d}  J = {record['value']:.6g}  |grad| = "
        f"{record['gradient_norm']:.3g}  step = {record['step']:.3g}  max violation = "
        f"{violations:.3g}  peak |pitch| = {record['peak_pitch_deg']:.3f} deg  peak |B1| = "
        f"{record['peak_b1_m']:.2f} m  last orbit |pitch| = "
        f"{record['last_orbit_pitch_deg']:.2f} deg, "
        f"B1 amplitude = {record['last_orbit_b1_amplitude_m']:.2f} m  t = "
        f"{record['wall_time_s']:.1f} s"
    )


def simulation_result(problem: DeploymentProblem, parameters) -> SimulationResult:
    """Re-run the simulation at `parameters` (for plots and verification)."""
    return eqx.filter_jit(lambda pr, p: pr.simulate(p)[0])(problem, parameters)
