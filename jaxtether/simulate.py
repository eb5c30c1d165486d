"""One entry point for a simulation, and the result it returns."""

import diffrax
import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, Float

from . import _validation, persisted, physical
from .control import AbstractFeedbackLaw, ClosedLoopModel, Reel, ReelLimits
from .defaults import DEFAULT_ATOL as DEFAULT_ATOL
from .defaults import DEFAULT_MAX_STEPS as DEFAULT_MAX_STEPS
from .defaults import DEFAULT_NUM_SAVES, STEP_INTEGRAL_COEFFICIENT, STEP_PROPORTIONAL_COEFFICIENT
from .defaults import DEFAULT_RTOL as DEFAULT_RTOL
from .deployment import AbstractDeploymentLaw
from .models.base import AbstractModel
from .models.modal import AbstractGeneralisedForce, LinearisedModel, ModalModel
from .orbit import KeplerOrbit
from .result import SimulationError as SimulationError
from .result import SimulationResult as SimulationResult
from .solvers import DEFAULT_SOLVER, solver_named
from .state import TetherState
from .system import TetherSystem

TOLERANCE_RANGE = (1e-14, 1e-2)
"""Accepted `rtol` and `atol`: below 1e-14 float64 round-off dominates the error
estimate, above 1e-2 the solution is not worth the name."""


def default_solver() -> diffrax.AbstractSolver:
    """Dopri8 (`solvers.DEFAULT_SOLVER`): chosen by measurement, see `docs/benchmarks.md`."""
    return solver_named(DEFAULT_SOLVER)


def _vector_field(t, y, model: AbstractModel):
    return model.vector_field(t, y)


def solve(
    model: AbstractModel,
    initial_state: TetherState,
    duration: float | Array,
    *,
    num_saves: int = DEFAULT_NUM_SAVES,
    solver: diffrax.AbstractSolver | None = None,
    rtol: float = DEFAULT_RTOL,
    atol: float = DEFAULT_ATOL,
    max_steps: int = DEFAULT_MAX_STEPS,
    adjoint: diffrax.AbstractAdjoint | None = None,
    progress: bool = False,
    jacobi_every: int = 1,
) -> SimulationResult:
    """Integrate `model` (any `AbstractModel`) from `initial_state` over `duration` (s).

    Unlike `simulate` it raises nothing on solver failure: check `result.succeeded`.
    Compiled with `equinox.filter_jit`; `num_saves`, `solver`, `max_steps` and
    `adjoint` fix the compiled shape, while `duration`, `rtol` and `atol` are traced,
    so changing them reuses the compilation. Works under `jax.jit`, `jax.vmap` (over
    models and states) and differentiation (pass `adjoint=diffrax.ForwardMode()` for
    forward-mode derivatives).

    Invalid numbers come back as a failure, never as a success: a concrete `duration`
    that is not finite and positive, or tolerances outside `TOLERANCE_RANGE`, raise
    `ValueError` before tracing; traced ones make `result.succeeded` false (with the
    `internal_error` code of diffrax) and the saved series NaN.

    `jacobi_every = k` evaluates the Jacobi integral (`result.jacobi`) at saves
    0, k, 2k, ... only, NaN at the others; every other series is unchanged. The
    integral is a derivative of the Lagrangian at each save, by far the costliest
    output (97 % of the outputs' floating-point operations for the Fig. 2(a) system at
    N = 2, `benchmarks/jacobi_every.py`), so a run saved densely for its tensions (as
    the Monte Carlo summaries are) skips it between the points it keeps.
    """
    _check_solve_arguments(duration, rtol, atol, num_saves, max_steps)
    _check_whole("jacobi_every", jacobi_every, 1)
    arguments = (
        model,
        initial_state,
        jnp.asarray(duration, dtype=float),
        jnp.asarray(rtol, dtype=float),
        jnp.asarray(atol, dtype=float),
    )
    options = dict(
        num_saves=num_saves,
        solver=default_solver() if solver is None else solver,
        max_steps=max_steps,
        adjoint=diffrax.RecursiveCheckpointAdjoint() if adjoint is None else adjoint,
        # A progress bar is a host callback: it keeps the solve out of JAX's persistent
        # compilation cache, so it is off unless asked for.
        progress_meter=diffrax.TqdmProgressMeter() if progress else diffrax.NoProgressMeter(),
        jacobi_every=int(jacobi_every),
    )
    if not progress:
        # The commands keep traced solves on disk (jaxtether.persisted); None: not here.
        result = persisted.solve(_solve, arguments, options)
        if result is not None:
            return result
    return _solve(*arguments, **options)


def _check_tolerance(name: str, value) -> None:
    array = _validation.concrete(value)
    if array is None:
        return
    low, high = TOLERANCE_RANGE
    if not np.all(np.isfinite(array)):
        raise ValueError(
            f"{name} = {array} is not finite; give a tolerance in {low:g} .. {high:g} "
            f"(the default is {DEFAULT_RTOL:g})."
        )
    if not np.all((array >= low) & (array <= high)):
        raise ValueError(
            f"{name} = {array} is outside {low:g} .. {high:g}; give a tolerance in that "
            f"range (the default is {DEFAULT_RTOL:g})."
        )


def _check_whole(name: str, value, least: int) -> None:
    if isinstance(value, bool) or not isinstance(value, int | np.integer) or value < least:
        raise ValueError(f"{name} = {value!r}; give a whole number >= {least}.")


def _check_solve_arguments(duration, rtol, atol, num_saves, max_steps) -> None:
    """Concrete checks of `solve`'s numbers (traced ones are checked in `_solve`)."""
    array = _validation.concrete(duration)
    if array is not None and not np.all(np.isfinite(array) & (array > 0)):
        raise ValueError(f"duration = {array} s; give a finite, positive duration.")
    _check_tolerance("rtol", rtol)
    _check_tolerance("atol", atol)
    _check_whole("num_saves", num_saves, 2)
    _check_whole("max_steps", max_steps, 1)


class _SwitchTimeMap(eqx.Module):
    """Physical time $t(\\tau) = \\tau + \\delta(\\tau)$ of the integration variable $\\tau$ (s).

    $\\delta$ is piecewise linear in $\\tau$ with knots at 0, at the law's switch times
    inside the run held constant ($\\tau_j$), and at the final time, and
    $\\delta(\\tau_j) = t_j(p) - \\tau_j$, $\\delta = 0$ at both ends: zero in value, with
    the tangent of each switch time (docs/physics.md, "Switch times under
    differentiation", eq. S1). So $t = \\tau$ and $dt/d\\tau = 1$ bit for bit, while a
    derivative sees every switch move with the parameters and the steps stay put.

    **Fields:** `knots` $\\tau_k$ (s), non-decreasing, no tangent; `displacement`
    $\\delta(\\tau_k)$ (s), zero in value.
    """

    knots: Float[Array, " knots"]
    displacement: Float[Array, " knots"]

    @classmethod
    def of(cls, switch_times: Float[Array, " switches"], duration: Float[Array, ""]):
        held = jax.lax.stop_gradient(switch_times)
        end = jax.lax.stop_gradient(duration)
        # A switch outside the run moves nothing inside it: it becomes a knot at 0 with no
        # displacement. (At 0 rather than at the end, because the last stage of the last
        # step lies exactly on the end knot and must see the segment below it.)
        inside = (held > 0.0) & (held < end)
        knots = jnp.where(inside, held, 0.0)
        moved = jnp.where(inside, switch_times - held, 0.0)
        order = jnp.argsort(knots)
        zero = jnp.zeros((1,))
        return cls(
            jnp.concatenate([zero, knots[order], end[None]]),
            jnp.concatenate([zero, moved[order], zero]),
        )

    def shift(self, tau):
        """$\\delta(\\tau)$ (s) and its slope $d\\delta/d\\tau$ at `tau` (s)."""
        # The segment whose left knot is the last one at or before tau: a step that ends
        # at prevbefore(tau_j) (diffrax's jump_ts) stays in the segment below tau_j.
        last = self.knots.shape[0] - 2
        segment = jnp.clip(jnp.searchsorted(self.knots, tau, side="right") - 1, 0, last)
        left, right = self.knots[segment], self.knots[segment + 1]
        width = right - left
        # Coincident knots (equal switches, or those moved to 0) make empty segments, which
        # the search skips and no stage lies inside.
        slope = (self.displacement[segment + 1] - self.displacement[segment]) / jnp.where(
            width > 0, width, 1.0
        )
        return self.displacement[segment] + (tau - left) * slope, slope

    def __call__(self, tau):
        """$t(\\tau)$ (s) and $dt/d\\tau$ (dimensionless) at `tau` (s)."""
        shift, slope = self.shift(tau)
        return tau + shift, 1.0 + slope


def _transformed_vector_field(tau, y, args):
    # dy/dtau = f(t(tau), y) dt/dtau (docs/physics.md eq. S2).
    model, time_map = args
    t, rate = time_map(tau)
    return model.vector_field(t, y) * rate


@eqx.filter_custom_jvp
def _at_physical_times(ys, times, model, time_map):
    """The saved states at the physical times `times` (s), from those at $\\tau$ = `times`.

    The value is `ys` itself ($t = \\tau$); the tangent adds the first-order shift
    $y(\\tau(t)) = y(t) - \\delta(t)\\,dy/d\\tau$ (docs/physics.md eq. S3). A custom JVP, so
    that a run that is not differentiated does not pay for the vector field at the saves.
    """
    return ys


@_at_physical_times.def_jvp
def _at_physical_times_jvp(primals, tangents):
    ys, times, model, time_map = primals
    ys_tangent, _, _, map_tangent = tangents
    if ys_tangent is None:
        ys_tangent = jnp.zeros_like(ys)
    if map_tangent is None or map_tangent.displacement is None:
        return ys, ys_tangent
    # delta is linear in the displacement at the knots, so its tangent at the saves is
    # the same interpolation of the displacement's tangent (knots have no tangent). The
    # rule must stay linear in the tangents (reverse mode transposes it), so non-finite
    # saves of a failed solve are cleaned in the primal quantities only: otherwise a
    # zero cotangent times inf would give NaN.
    times = jnp.where(jnp.isfinite(times), times, 0.0)
    rates = jax.vmap(lambda t, y: _transformed_vector_field(t, y, (model, time_map)))(times, ys)
    rates = jnp.where(jnp.isfinite(rates), rates, 0.0)
    shift_map = _SwitchTimeMap(time_map.knots, map_tangent.displacement)
    shift = jax.vmap(lambda t: shift_map.shift(t)[0])(times)
    correction = shift[:, None] * rates
    return ys, ys_tangent - correction


@eqx.filter_jit
def _solve(
    model,
    initial_state,
    duration,
    rtol,
    atol,
    *,
    num_saves,
    solver,
    max_steps,
    adjoint,
    progress_meter,
    jacobi_every=1,
):
    # Traced numbers cannot raise: an invalid duration or tolerance integrates a harmless
    # stand-in problem and is reported as a failure below. `jnp.where` returns the given
    # value bit for bit where it is valid.
    low, high = TOLERANCE_RANGE
    valid = jnp.isfinite(duration) & (duration > 0)
    for tolerance in (rtol, atol):
        valid = valid & (tolerance >= low) & (tolerance <= high)
    duration = jnp.where(valid, duration, 1.0)
    rtol = jnp.where(valid, rtol, DEFAULT_RTOL)
    atol = jnp.where(valid, atol, DEFAULT_ATOL)
    strain = initial_state.strain
    if strain is None:
        strain = model.static_strain(0.0, initial_state.pitch, initial_state.roll)
    q0 = initial_state.coordinates(strain)
    qdot0 = initial_state.velocities()
    y0 = model.initial_state(q0, qdot0)
    save_times = jnp.linspace(0.0, duration, num_saves)
    switch_times = model.switch_times
    has_switches = switch_times.shape[0] > 0  # a shape is static
    # Step onto the law's switches, where L_dot or L_ddot jumps. The switches move with
    # the law's parameters. Integrated in t, their motion would reach the derivative
    # only through diffrax's step locations: the steps that land on and follow a switch
    # move with it, which is right at the step ends but not at the saves, dense output
    # inside moved steps whose tangent no error estimate controls (up to 12 % of the
    # strain's tangent in the check case of tests/test_optimise.py, at any rtol);
    # holding the steps instead misses the jump of the vector field, an O(1) error. So
    # the ODE is integrated in tau, in which the switches and every step stay put and
    # t(tau) carries the motion (docs/physics.md, "Switch times under differentiation").
    if has_switches:
        time_map = _SwitchTimeMap.of(switch_times, duration)
        term = diffrax.ODETerm(_transformed_vector_field)
        args = (model, time_map)
        jump_ts = jax.lax.stop_gradient(switch_times)
    else:
        term, args, jump_ts = diffrax.ODETerm(_vector_field), model, None
    controller = diffrax.ClipStepSizeController(
        diffrax.PIDController(
            rtol=rtol,
            atol=atol,
            pcoeff=STEP_PROPORTIONAL_COEFFICIENT,
            icoeff=STEP_INTEGRAL_COEFFICIENT,
        ),
        jump_ts=jump_ts,
    )
    solution = diffrax.diffeqsolve(
        term,
        solver,
        t0=0.0,
        t1=duration,
        dt0=None,
        y0=y0,
        args=args,
        # The second save is how far the solver got (diffrax saves t1 at the time it
        # stopped), for the error message of a run that ran out of steps.
        saveat=diffrax.SaveAt(
            subs=(
                diffrax.SubSaveAt(ts=save_times),
                diffrax.SubSaveAt(t1=True, fn=lambda t, y, args: t),
            )
        ),
        stepsize_controller=controller,
        max_steps=max_steps,
        adjoint=adjoint,
        progress_meter=progress_meter,
        throw=False,
    )
    time_reached = jax.lax.stop_gradient(solution.ys[1][-1])
    nan = jnp.asarray(jnp.nan)
    solution = eqx.tree_at(
        lambda s: (s.ts, s.ys, s.result),
        solution,
        (
            jnp.where(valid, solution.ts[0], nan),
            jnp.where(valid, solution.ys[0], nan),
            diffrax.RESULTS.where(valid, solution.result, diffrax.RESULTS.internal_error),
        ),
    )
    if has_switches:
        ys = _at_physical_times(solution.ys, solution.ts, model, time_map)
        solution = eqx.tree_at(lambda s: s.ys, solution, ys)
    return _result(model, solution, jnp.where(valid, time_reached, 0.0), jacobi_every)


def _result(
    model: AbstractModel, solution, time_reached=None, jacobi_every: int = 1
) -> SimulationResult:
    times = solution.ts
    saved = jax.vmap(model.outputs)(times, solution.ys)
    jacobi = saved.jacobi
    if jacobi_every > 1:
        # Nothing reads the integral of the full grid then, so XLA drops its computation.
        every = jax.tree.map(lambda x: x[::jacobi_every], (times, solution.ys))
        kept = jax.vmap(model.outputs)(*every).jacobi
        jacobi = jnp.full_like(times, jnp.nan).at[::jacobi_every].set(kept)
    return SimulationResult(
        time=times,
        orbits=times / model.orbit.period,
        length=saved.length,
        coordinates=saved.coordinates,
        velocities=saved.velocities,
        tension_shuttle=saved.tension_shuttle,
        tension_subsatellite=saved.tension_subsatellite,
        jacobi=jacobi,
        num_steps=solution.stats["num_steps"],
        num_accepted_steps=solution.stats["num_accepted_steps"],
        num_rejected_steps=solution.stats["num_rejected_steps"],
        result=solution.result,
        num_modes=model.system.num_modes,
        time_reached=time_reached,
        command=saved.command,
        length_rate=saved.length_rate,
        command_name=getattr(model, "command_name", None),
    )


def simulate(
    system: TetherSystem,
    orbit: KeplerOrbit,
    law: AbstractDeploymentLaw | AbstractFeedbackLaw,
    initial_state: TetherState | None = None,
    *,
    duration: float | None = None,
    orbits: float | None = None,
    num_saves: int = DEFAULT_NUM_SAVES,
    forces: tuple[AbstractGeneralisedForce, ...] = (),
    solver: diffrax.AbstractSolver | None = None,
    rtol: float = DEFAULT_RTOL,
    atol: float = DEFAULT_ATOL,
    max_steps: int = DEFAULT_MAX_STEPS,
    equations: str = "nonlinear",
    reference_pitch: float = 0.0,
    progress: bool = False,
    reel: Reel | None = None,
    limits: ReelLimits | None = None,
) -> SimulationResult:
    """Simulate the modal model and check the outcome.

    **Arguments:**

    - `system`, `orbit`, `law`: the `TetherSystem`, `KeplerOrbit` and deployment law.
    - `initial_state`: a `TetherState`; default: along the local vertical, at rest
      relative to the orbital frame, with the quasi-static stretch (the tether moves
      out at the reel speed $\\dot L(0)$, which the kinematics carry).
    - `duration` (s) or `orbits` (in orbital periods): exactly one of them.
    - `num_saves`: number of equally spaced save times, ends included.
    - `forces`: external generalised forces (e.g. drag).
    - `solver`, `rtol`, `atol`, `max_steps`: integrator options (diffrax); tolerances
      apply to the scaled state of `ModalModel`.
    - `equations`: `"nonlinear"` (default) or `"linearised"`, the paper's comparison
      mode (`LinearisedModel`), linearised about `reference_pitch` (rad).
    - `progress`: show a progress bar (tqdm) while integrating.
    - `reel`, `limits`: for a feedback `law` (`jaxtether.control`): the `Reel` (tension
      control) and the `ReelLimits`; defaults `Reel()` and `ReelLimits()`. A feedback law
      makes the length a state (`ClosedLoopModel`); a prescribed law leaves the state
      vector, and every number, as it was.

    **Returns:** a `SimulationResult`.

    **Raises:** `ValueError` for bad arguments, `SimulationError` if the solver fails
    (for example it reaches `max_steps`) or the state becomes non-finite.
    """
    if (duration is None) == (orbits is None):
        raise ValueError("give exactly one of duration (s) or orbits (periods).")
    if orbits is not None:
        if not np.isfinite(orbits) or orbits <= 0:
            raise ValueError(f"orbits = {orbits}; give a positive number of orbits.")
        duration = float(orbits) * float(orbit.period)
    if not np.isfinite(duration) or duration <= 0:
        raise ValueError(f"duration = {duration} s; give a positive duration.")
    _check_whole("num_saves", num_saves, 2)
    _check_tolerance("rtol", rtol)
    _check_tolerance("atol", atol)
    if initial_state is None:
        initial_state = TetherState(system.num_modes)
    if initial_state.num_modes != system.num_modes:
        raise ValueError(
            f"initial_state has {initial_state.num_modes} modes per plane but the "
            f"system has num_modes = {system.num_modes}."
        )
    for name in (
        "pitch",
        "roll",
        "strain",
        "out_of_plane",
        "in_plane",
        "pitch_rate",
        "roll_rate",
        "strain_rate",
        "out_of_plane_rate",
        "in_plane_rate",
    ):
        value = getattr(initial_state, name)
        if value is not None and not np.all(np.isfinite(np.asarray(value))):
            raise ValueError(
                f"initial_state.{name} = {np.asarray(value)} is not finite; give finite numbers."
            )
    if isinstance(law, AbstractFeedbackLaw):
        if equations != "nonlinear":
            raise ValueError(
                f"equations = {equations!r} with a feedback law; closed-loop runs use the "
                "nonlinear equations: leave equations = 'nonlinear'."
            )
        model = ClosedLoopModel(
            system,
            orbit,
            law,
            tuple(forces),
            Reel() if reel is None else reel,
            ReelLimits() if limits is None else limits,
        )
    else:
        # The length of a prescribed law is known before the run: check it now.
        lengths = physical.law_lengths(law, duration)
        _check_law_over(lengths, system)
        _check_amplitudes(initial_state, float(lengths[0]))
        physical.check_before_run(system, orbit, law, duration, lengths=lengths)
        model = ModalModel(system, orbit, law, tuple(forces))
        if equations == "linearised":
            model = LinearisedModel(model, reference_pitch)
        elif equations != "nonlinear":
            raise ValueError(f"equations = {equations!r}; choose 'nonlinear' or 'linearised'.")
    result = solve(
        model,
        initial_state,
        duration,
        num_saves=num_saves,
        solver=solver,
        rtol=rtol,
        atol=atol,
        max_steps=max_steps,
        progress=progress,
    )
    _raise_on_failure(result, orbit, duration, max_steps)
    return result


def _check_law_over(lengths, system) -> None:
    """`lengths`: the law's lengths (m) over the run (`physical.law_lengths`)."""
    if not np.all(np.isfinite(lengths)) or np.min(lengths) <= 0:
        raise ValueError(
            "the deployment law reaches zero or non-finite length within the duration; "
            "shorten the duration or change the law."
        )
    stored = float(system.shuttle_mass) - float(system.line_density) * float(np.max(lengths))
    if stored <= 0:
        raise ValueError(
            f"shuttle_mass = {float(system.shuttle_mass)} kg is less than the deployed "
            "tether's mass; shuttle_mass includes the whole tether, so raise it."
        )


def _check_amplitudes(initial_state, length: float) -> None:
    """Initial modal amplitudes larger than the tether itself (`length`, m) describe no
    tether."""
    for name in ("in_plane", "out_of_plane"):
        value = getattr(initial_state, name)
        if value is None:
            continue
        largest = float(np.max(np.abs(np.asarray(value)), initial=0.0))
        if largest > length:
            raise ValueError(
                f"initial_state.{name} has an amplitude of {largest:.4g} m, more than the "
                f"initial tether length {length:.4g} m; give amplitudes below the length."
            )


def _raise_on_failure(result: SimulationResult, orbit, duration, max_steps) -> None:
    finite = np.all(np.isfinite(np.asarray(result.coordinates)), axis=-1) & np.all(
        np.isfinite(np.asarray(result.velocities)), axis=-1
    )
    period = float(orbit.period)
    if not bool(result.succeeded):
        if result.time_reached is not None:
            reached = float(result.time_reached)
        else:
            reached = float(np.asarray(result.time)[finite][-1]) if finite.any() else 0.0
        message = diffrax.RESULTS[result.result]
        if result.result == diffrax.RESULTS.max_steps_reached:
            raise SimulationError(
                f"the solver used max_steps = {max_steps} steps and reached only "
                f"t = {reached:.1f} s ({reached / period:.3f} orbits) of "
                f"{duration:.1f} s. Raise max_steps, loosen rtol/atol, or shorten "
                "the duration."
            )
        raise SimulationError(
            f"the solver failed ({message}) after t = {reached:.1f} s "
            f"({reached / period:.3f} orbits). Check the initial state and parameters, "
            "or tighten rtol/atol."
        )
    if not finite.all():
        first = float(np.asarray(result.time)[~finite][0])
        raise SimulationError(
            f"the state became non-finite at t = {first:.1f} s "
            f"({first / period:.3f} orbits); check the inputs for NaN or extreme values."
        )
