"""Integration of the lumped-mass model between bead releases, and its initial states.

The bead count changes only where $L(t)$ crosses a whole number of segments (eq. V1),
and $L(t)$ is prescribed, so those times are found before integrating
(`reel.release_schedule`). Between them the state has a fixed shape and a fixed count,
and one compiled `diffrax.diffeqsolve` serves every interval; at each boundary the
release (eq. V8) or take-back (eq. V9) map is applied.
"""

import diffrax
import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, Float, Int

from ...deployment import AbstractDeploymentLaw
from ...orbit import KeplerOrbit
from ...result import SimulationError, SimulationResult
from ...state import TetherState
from ...system import TetherSystem
from ..strain import gravity_gradient_strain
from . import reel
from .model import LumpedModel

DEFAULT_RTOL = 1e-8
"""Relative tolerance on positions (m) and rates (m/s); see docs/validation.md."""
DEFAULT_ATOL = 1e-6
"""Absolute tolerance (m, m/s): well below a segment's static stretch (cm)."""
DEFAULT_MAX_STEPS = 400_000


class LumpedState(eqx.Module):
    """Positions and rates of the subsatellite (node 0) and the beads (nodes 1..K).

    **Fields:**

    - `positions`: $R_k$ relative to S, orbital-frame components (m), `(K + 1, 3)`.
    - `velocities`: $W_k = \\dot R_k$, rates of those components (m/s), `(K + 1, 3)`.
    - `num_released`: beads out of the reel, $n$; nodes above $n$ are ignored.
    """

    positions: Float[Array, "nodes 3"]
    velocities: Float[Array, "nodes 3"]
    num_released: Int[Array, ""]

    @property
    def y(self):
        return self.positions, self.velocities


def _model_at(system, orbit, law, segment_length, duration, material_damping, drag):
    _, _, max_beads = reel.release_schedule(law, segment_length, duration)
    return LumpedModel(system, orbit, law, segment_length, max_beads, material_damping, drag)


def _pay_out_rates(model: LumpedModel, t, positions, num_released):
    """Rates of a chain that pays out rigidly at $\\dot s$ relative to A (eq. V6)."""
    reel_length, reel_rate, masses, shuttle_mass = model.reel(t, num_released)
    shuttle_position = -(masses @ positions) / shuttle_mass
    offset = positions[num_released] - shuttle_position
    # Every released node moves like the reel-exit material, w = (s_dot / s)(R_n - R_A);
    # A's rate then follows from eq. (V3): W_A = -(sum m w + m_dot (R_n - R_A)) / m.
    drift = (reel_rate / reel_length) * offset
    mass_flow = 0.5 * model.system.line_density * reel_rate
    active = (jnp.arange(model.num_nodes) <= num_released)[:, None]
    shuttle_rate = -(jnp.sum(masses) * drift + mass_flow * offset) / model.system.total_mass
    return jnp.where(active, shuttle_rate + drift, 0.0)


@eqx.filter_jit
def equilibrium_state(model: LumpedModel, t=0.0) -> LumpedState:
    """The chain along the downward local vertical in quasi-static equilibrium.

    Newton's method on the nodes' vertical positions sets each node's vertical
    acceleration to $-\\ddot L$ (the chain pays out rigidly with the reel, eq. V6), with
    the pay-out rates of `_pay_out_rates`; the reel's own acceleration of A is of relative
    size $m_b / m_a$ and ignored. This is the lumped counterpart of the modal model's
    static strain (docs/physics.md eq. P15).
    """
    t = jnp.asarray(t, dtype=float)
    history = model.law(t)
    num_released = reel.count_released(history.length, model.segment_length, model.max_beads)
    system = model.system
    nodes = jnp.arange(model.num_nodes)
    active = nodes <= num_released
    rough_strain = gravity_gradient_strain(system, model.orbit.mean_motion, history.length)
    from_shuttle = history.length - nodes.astype(float) * model.segment_length
    guess = jnp.where(active, -(1.0 + 2.0 * rough_strain) * from_shuttle, 0.0)

    def state_of(heights):
        positions = jnp.zeros((model.num_nodes, 3)).at[:, 1].set(heights)
        return positions, _pay_out_rates(model, t, positions, num_released)

    def residual(heights):
        positions, rates = state_of(heights)
        _, acceleration = model.vector_field(t, (positions, rates), num_released)
        scale = model.orbit.mean_motion**2 * history.length
        return jnp.where(active, (acceleration[:, 1] + history.acceleration) / scale, heights)

    def newton(_, heights):
        step = jnp.linalg.solve(jax.jacfwd(residual)(heights), residual(heights))
        return heights - step

    heights = jax.lax.fori_loop(0, 30, newton, guess)
    positions, rates = state_of(heights)
    return LumpedState(positions, rates, num_released)


@eqx.filter_jit
def state_from_modal(model: LumpedModel, modal_state: TetherState, strain, t=0.0) -> LumpedState:
    """Sample a modal-model state on the beads (for like-for-like comparisons).

    Bead $k$ is the material point at $\\xi_k = 1 - k\\ell/L$; its position relative to
    A is $\\xi L (1+\\epsilon) j_c + u(\\xi) i_c + v(\\xi) k_c$ (docs/physics.md eq. P4),
    and its rate the derivative of that along $(\\dot q, 1)$ in $(q, t)$, so that it
    includes the pay-out of material. A follows from eq. (V3). The uniform modal strain
    `strain` is imposed on every segment: a chain with non-uniform tension then starts
    with a small axial oscillation.
    """
    t = jnp.asarray(t, dtype=float)
    num_modes = model.system.num_modes
    length = model.law(t).length
    num_released = reel.count_released(length, model.segment_length, model.max_beads)
    nodes = jnp.arange(model.num_nodes)
    active = nodes <= num_released
    q = modal_state.coordinates(strain)
    qdot = modal_state.velocities()

    def relative(q_, time):
        pitch, roll, strain_, out_modes, in_modes = (
            q_[0],
            q_[1],
            q_[2],
            q_[3 : 3 + num_modes],
            q_[3 + num_modes :],
        )
        current = model.law(time).length
        xi = 1.0 - nodes.astype(float) * model.segment_length / current
        wavenumbers = jnp.pi * jnp.arange(1, num_modes + 1, dtype=float)
        shapes = jnp.sqrt(2.0) * jnp.sin(jnp.outer(xi, wavenumbers))
        along = jnp.stack(
            [
                jnp.sin(roll),
                -jnp.cos(roll) * jnp.cos(pitch),
                -jnp.cos(roll) * jnp.sin(pitch),
            ]
        )
        out_normal = jnp.stack(
            [jnp.cos(roll), jnp.sin(roll) * jnp.cos(pitch), jnp.sin(roll) * jnp.sin(pitch)]
        )
        in_normal = jnp.stack([jnp.zeros_like(pitch), jnp.sin(pitch), -jnp.cos(pitch)])
        return (
            (xi * current * (1.0 + strain_))[:, None] * along
            + (shapes @ out_modes)[:, None] * out_normal
            + (shapes @ in_modes)[:, None] * in_normal
        )

    offsets, offset_rates = jax.jvp(relative, (q, t), (qdot, jnp.ones_like(t)))
    offsets = jnp.where(active[:, None], offsets, 0.0)
    offset_rates = jnp.where(active[:, None], offset_rates, 0.0)
    reel_length, reel_rate, masses, _ = model.reel(t, num_released)
    total = model.system.total_mass
    shuttle_position = -(masses @ offsets) / total
    mass_flow = 0.5 * model.system.line_density * reel_rate
    shuttle_rate = -(masses @ offset_rates + mass_flow * offsets[num_released]) / total
    positions = jnp.where(active[:, None], offsets + shuttle_position, 0.0)
    velocities = jnp.where(active[:, None], offset_rates + shuttle_rate, 0.0)
    return LumpedState(positions, velocities, num_released)


def _vector_field(t, y, args):
    model, num_released = args
    return model.vector_field(t, y, num_released)


@eqx.filter_jit
def _solve_interval(model, y0, num_released, t0, t1, save_times, solver, rtol, atol, max_steps):
    """Integrate one interval of constant bead count; outputs at the clipped save times."""
    ts = jnp.clip(save_times, t0, t1)
    controller = diffrax.PIDController(rtol=rtol, atol=atol)
    jump_ts = model.law.switch_times
    # diffrax 0.7 fails on an empty jump_ts (a FixedLength law has no switches).
    if jump_ts.shape[0] > 0:
        controller = diffrax.ClipStepSizeController(controller, jump_ts=jump_ts)
    solution = diffrax.diffeqsolve(
        diffrax.ODETerm(_vector_field),
        solver,
        t0=t0,
        t1=t1,
        dt0=None,
        y0=y0,
        args=(model, num_released),
        saveat=diffrax.SaveAt(ts=ts),
        stepsize_controller=controller,
        max_steps=max_steps,
        throw=False,
    )
    outputs = jax.vmap(model.outputs, in_axes=(0, 0, None))(ts, solution.ys, num_released)
    final = jax.tree.map(lambda leaf: leaf[-1], solution.ys)
    return final, outputs, solution.result, solution.stats


@eqx.filter_jit
def _change_count(model: LumpedModel, t, y, num_released, new_count):
    """Apply the release (eq. V8) or take-back (eq. V9) map at a boundary time `t`."""
    positions, velocities = y
    reel_length, reel_rate, masses, _ = model.reel(t, num_released)
    shuttle_position, shuttle_rate = model.shuttle(t, y, num_released)

    def released():
        return reel.release(
            positions,
            velocities,
            num_released,
            shuttle_position,
            shuttle_rate,
            reel_rate / reel_length,
        )

    def taken_back():
        angular_velocity = model.orbit.state(t).anomaly_rate * jnp.array([1.0, 0.0, 0.0])
        half = 0.5 * model.system.line_density * model.segment_length
        return reel.take_back(positions, velocities, num_released, masses, half, angular_velocity)

    return jax.lax.cond(new_count > num_released, released, taken_back)


def solve_lumped(
    model: LumpedModel,
    initial_state: LumpedState,
    duration: float,
    *,
    num_saves: int = 1000,
    solver: diffrax.AbstractSolver | None = None,
    rtol: float = DEFAULT_RTOL,
    atol: float = DEFAULT_ATOL,
    max_steps: int = DEFAULT_MAX_STEPS,
) -> SimulationResult:
    """Integrate `model` from `initial_state` over `duration` (s); no error checks.

    The release schedule is computed from the concrete law first, so this runs eagerly
    (a Python loop over intervals, each a compiled solve); check `result.succeeded`.
    `num_steps` etc. are totals over the intervals.
    """
    solver = diffrax.Tsit5() if solver is None else solver
    boundaries, counts, _ = reel.release_schedule(
        model.law, float(model.segment_length), float(duration)
    )
    save_times = np.linspace(0.0, float(duration), num_saves)
    y = initial_state.y
    pieces = []
    totals = dict(num_steps=0, num_accepted_steps=0, num_rejected_steps=0)
    result = diffrax.RESULTS.successful
    for j, count in enumerate(counts):
        t0, t1 = float(boundaries[j]), float(boundaries[j + 1])
        if j > 0:
            y = _change_count(
                model, jnp.asarray(t0), y, jnp.asarray(counts[j - 1]), jnp.asarray(count)
            )
        if t1 <= t0:
            continue
        y, outputs, interval_result, stats = _solve_interval(
            model,
            y,
            jnp.asarray(count),
            jnp.asarray(t0),
            jnp.asarray(t1),
            jnp.asarray(save_times),
            solver,
            rtol,
            atol,
            max_steps,
        )
        inside = (save_times >= t0) & ((save_times < t1) | (j == len(counts) - 1))
        pieces.append((inside, outputs))
        for key in totals:
            totals[key] += int(stats[key])
        if interval_result != diffrax.RESULTS.successful:
            result = interval_result
            break
    names = ("coordinates", "velocities", "tension_shuttle", "tension_subsatellite", "jacobi")
    combined = {}
    for name_index, name in enumerate(names):
        template = np.asarray(pieces[0][1][name_index])
        merged = np.full_like(template, np.nan)
        for inside, outputs in pieces:
            merged[inside] = np.asarray(outputs[name_index])[inside]
        combined[name] = jnp.asarray(merged)
    # Pitch from atan2 lies in (-pi, pi]; unwrap it along the series, as the modal
    # model's pitch is a continuous coordinate (a tumbling tether keeps counting).
    coordinates = np.asarray(combined["coordinates"]).copy()
    finite = np.isfinite(coordinates[:, 0])
    coordinates[finite, 0] = np.unwrap(coordinates[finite, 0])
    combined["coordinates"] = jnp.asarray(coordinates)
    times = jnp.asarray(save_times)
    return SimulationResult(
        time=times,
        orbits=times / model.orbit.period,
        length=jax.vmap(lambda t: model.law(t).length)(times),
        num_steps=jnp.asarray(totals["num_steps"]),
        num_accepted_steps=jnp.asarray(totals["num_accepted_steps"]),
        num_rejected_steps=jnp.asarray(totals["num_rejected_steps"]),
        result=result,
        num_modes=model.system.num_modes,
        **combined,
    )


def simulate_lumped(
    system: TetherSystem,
    orbit: KeplerOrbit,
    law: AbstractDeploymentLaw,
    initial_state: TetherState | LumpedState | None = None,
    *,
    segment_length: float,
    duration: float | None = None,
    orbits: float | None = None,
    num_saves: int = 1000,
    material_damping: float = 0.0,
    drag: eqx.Module | None = None,
    solver: diffrax.AbstractSolver | None = None,
    rtol: float = DEFAULT_RTOL,
    atol: float = DEFAULT_ATOL,
    max_steps: int = DEFAULT_MAX_STEPS,
) -> SimulationResult:
    """Simulate the lumped-mass model; the counterpart of `jaxtether.simulate`.

    **Arguments:**

    - `system`, `orbit`, `law`: as for `simulate`.
    - `initial_state`: `None` (the chain along the local vertical in quasi-static
      equilibrium, paying out with the reel), a modal `TetherState` (sampled on the beads
      by `state_from_modal`, with the modal static strain if its strain is `None`), or a
      `LumpedState`.
    - `segment_length`: $\\ell$ (m); the number of beads grows as $L/\\ell$ (eq. V1).
    - `duration` (s) or `orbits`: exactly one.
    - `material_damping`: Kelvin-Voigt coefficient $c$ (N s).
    - `drag`: `None` or the modal model's `AerodynamicDrag` (eq. V16).
    - `solver`, `rtol`, `atol`, `max_steps`: diffrax options (per interval);
      default `Tsit5`, chosen by measurement (docs/validation.md).

    **Returns:** a `SimulationResult` with the modal model's coordinates measured on the
    chain (eq. V11), so that `result.pitch` etc. compare directly.

    **Raises:** `ValueError` for bad arguments, `SimulationError` on solver failure.
    """
    if (duration is None) == (orbits is None):
        raise ValueError("give exactly one of duration (s) or orbits (periods).")
    if orbits is not None:
        duration = float(orbits) * float(orbit.period)
    if not np.isfinite(duration) or duration <= 0:
        raise ValueError(f"duration = {duration} s; give a positive duration.")
    if not np.isfinite(segment_length) or segment_length <= 0:
        raise ValueError(f"segment_length = {segment_length} m; give a positive length.")
    if num_saves < 2:
        raise ValueError(f"num_saves = {num_saves}; save at least 2 points.")
    model = _model_at(system, orbit, law, segment_length, duration, material_damping, drag)
    if initial_state is None:
        initial_state = equilibrium_state(model)
    elif isinstance(initial_state, TetherState):
        strain = initial_state.strain
        if strain is None:
            from ..modal import ModalModel

            strain = ModalModel(system, orbit, law).static_strain(
                0.0, initial_state.pitch, initial_state.roll
            )
        initial_state = state_from_modal(model, initial_state, strain)
    if initial_state.positions.shape != (model.num_nodes, 3):
        raise ValueError(
            f"initial_state.positions has shape {initial_state.positions.shape}; this law "
            f"and segment_length need ({model.num_nodes}, 3)."
        )
    result = solve_lumped(
        model,
        initial_state,
        duration,
        num_saves=num_saves,
        solver=solver,
        rtol=rtol,
        atol=atol,
        max_steps=max_steps,
    )
    if not bool(result.succeeded):
        raise SimulationError(
            f"the lumped-model solver failed ({diffrax.RESULTS[result.result]}); raise "
            "max_steps, loosen rtol/atol, or lengthen segment_length."
        )
    return result
