"""Objective terms and constraint penalties, each a small Equinox module.

Every term maps a simulation (its `SimulationResult` and the `ModalModel` that produced
it) to one number in a stated unit; the objective is $\\sum_k w_k J_k$. Units are chosen
so that weights read as exchange rates: pitch and roll terms are in degrees (peaks) or
degrees squared (mean squares), modal terms in metres (peaks) or square metres, so a
weight of 0.05 on `ModePeak` says "20 m of $B_1$ cost as much as 1 deg of pitch".
Constraint penalties are dimensionless (a violation relative to its bound, squared),
so a weight of 100 makes a 10 % violation cost 1 deg-equivalent.
"""

import abc
from typing import ClassVar

import equinox as eqx
import jax
import jax.numpy as jnp
from jaxtyping import Array, Float

from .. import _validation
from ..control import ClosedLoopModel
from ..models.modal import ModalModel
from ..simulate import SimulationResult


def smooth_peak(values: Float[Array, " n"], sharpness: float) -> Float[Array, ""]:
    """Smooth maximum of $|x|$: the power mean $(\\frac1n\\sum |x_i|^p)^{1/p}$, $p$ = `sharpness`.

    It is below $\\max|x|$ and tends to it as $p \\to \\infty$ (for a peak covering a
    fraction $\\phi$ of the samples, about $\\phi^{1/p} \\max|x|$); unlike a log-sum-exp it
    is scale-free, so $p$ means the same for degrees and metres. The samples are divided
    by $\\max|x|$ (held constant for the derivative, which leaves the value and the
    gradient unchanged) so that $|x|^p$ cannot overflow; $|x|^p = (x^2)^{p/2}$ is smooth
    at zero for $p \\ge 2$.
    """
    largest = jax.lax.stop_gradient(jnp.max(jnp.abs(values)))
    positive = largest > 0
    scale = jnp.where(positive, largest, 1.0)
    mean = jnp.mean(((values / scale) ** 2) ** (0.5 * sharpness))
    # Double `where`: an all-zero signal has peak 0 and a finite (zero) gradient.
    safe_mean = jnp.where(positive, mean, 1.0)
    return jnp.where(positive, scale * safe_mean ** (1.0 / sharpness), 0.0)


def length_rate(
    result: SimulationResult, model: ModalModel | ClosedLoopModel
) -> Float[Array, " times"]:
    """$\\dot L$ (m/s) at the saves: the state's under a feedback law, else the law's."""
    if result.length_rate is not None:
        return result.length_rate
    return jax.vmap(lambda t: model.law(t).rate)(result.time)


def time_mean(time: Float[Array, " n"], values: Float[Array, " n"]) -> Float[Array, ""]:
    """$\\frac{1}{t_n - t_0}\\int x\\,dt$ by the trapezoid rule on the save times."""
    return jnp.trapezoid(values, time) / (time[-1] - time[0])


def _check_weight(term) -> None:
    _validation.require_nonnegative(f"{type(term).__name__}.weight", term.weight)


class AbstractTerm(eqx.Module):
    """One weighted piece of the objective: `weight * value(result, model)`."""

    weight: eqx.AbstractVar[Float[Array, ""]]

    @abc.abstractmethod
    def value(self, result: SimulationResult, model: ModalModel) -> Float[Array, ""]:
        """The unweighted term, in the unit its docstring states."""


class AbstractConstraint(AbstractTerm):
    """A penalty $w \\cdot \\overline{\\max(g, 0)^2}$ on a normalised excess $g$ ($g \\le 0$ is ok).

    `excess` returns $g$ at each check point; the penalty is the time mean of
    $\\max(g, 0)^2$ (or its value for a single point), `violation` the worst $g^+$, which
    the optimiser reports each iteration.
    """

    @abc.abstractmethod
    def excess(self, result: SimulationResult, model: ModalModel) -> Float[Array, " points"]:
        """Normalised excess $g$ (dimensionless; $g > 0$ violates the constraint)."""

    def value(self, result, model):
        positive = jnp.maximum(self.excess(result, model), 0.0)
        if positive.shape[0] == 1:
            return positive[0] ** 2
        return time_mean(result.time, positive**2)

    def violation(self, result, model) -> Float[Array, ""]:
        return jnp.max(jnp.maximum(self.excess(result, model), 0.0))


# -- libration ----------------------------------------------------------------------------


class PitchPeak(AbstractTerm):
    """Smooth peak of $|\\alpha|$ (deg), `smooth_peak` with $p$ = `sharpness`."""

    weight: Float[Array, ""]
    sharpness: float = eqx.field(static=True)

    def __init__(self, weight=1.0, sharpness: float = 16.0):
        self.weight = jnp.asarray(weight, dtype=float)
        self.sharpness = float(sharpness)

    def __check_init__(self):
        _check_weight(self)
        _check_sharpness(self)

    def value(self, result, model):
        return smooth_peak(result.pitch_deg, self.sharpness)


class RollPeak(AbstractTerm):
    """Smooth peak of $|\\gamma|$ (deg)."""

    weight: Float[Array, ""]
    sharpness: float = eqx.field(static=True)

    def __init__(self, weight=1.0, sharpness: float = 16.0):
        self.weight = jnp.asarray(weight, dtype=float)
        self.sharpness = float(sharpness)

    def __check_init__(self):
        _check_weight(self)
        _check_sharpness(self)

    def value(self, result, model):
        return smooth_peak(result.roll_deg, self.sharpness)


class PitchMeanSquare(AbstractTerm):
    """Time mean of $\\alpha^2$ (deg^2): the integral of squares over the run, per second."""

    weight: Float[Array, ""]

    def __init__(self, weight=1.0):
        self.weight = jnp.asarray(weight, dtype=float)

    def __check_init__(self):
        _check_weight(self)

    def value(self, result, model):
        return time_mean(result.time, result.pitch_deg**2)


class RollMeanSquare(AbstractTerm):
    """Time mean of $\\gamma^2$ (deg^2)."""

    weight: Float[Array, ""]

    def __init__(self, weight=1.0):
        self.weight = jnp.asarray(weight, dtype=float)

    def __check_init__(self):
        _check_weight(self)

    def value(self, result, model):
        return time_mean(result.time, result.roll_deg**2)


class TerminalLibration(AbstractTerm):
    """Libration energy left at the end of the run, as an amplitude squared (deg^2).

    For small motion about the local vertical the rigid pitch and roll librations have
    frequencies $\\sqrt3\\Omega$ and $2\\Omega$ (reading notes), so
    $e = (\\dot\\alpha/\\Omega)^2 + 3\\sin^2\\alpha + (\\dot\\gamma/\\Omega)^2 + 4\\sin^2\\gamma$
    is conserved by each free oscillation; $e/3$ is the squared amplitude of the pitch
    oscillation with the same energy, returned here in deg^2 (it is not exact while the
    length still changes, which is why it is evaluated at the last save).
    """

    weight: Float[Array, ""]

    def __init__(self, weight=1.0):
        self.weight = jnp.asarray(weight, dtype=float)

    def __check_init__(self):
        _check_weight(self)

    def value(self, result, model):
        omega = model.orbit.mean_motion
        pitch, roll = result.coordinates[-1, 0], result.coordinates[-1, 1]
        pitch_rate, roll_rate = result.velocities[-1, 0], result.velocities[-1, 1]
        energy = (
            (pitch_rate / omega) ** 2
            + 3.0 * jnp.sin(pitch) ** 2
            + (roll_rate / omega) ** 2
            + 4.0 * jnp.sin(roll) ** 2
        )
        return jnp.rad2deg(1.0) ** 2 * energy / 3.0


# -- transverse vibration -----------------------------------------------------------------


def _modes(result, plane: str, modes):
    series = result.in_plane if plane == "in" else result.out_of_plane
    if modes is None:
        # All modes: the Euclidean norm of the modal amplitudes, an r.m.s.-type size
        # of the deflection shape (the modes are orthonormal with weight 1/L).
        return jnp.sqrt(jnp.sum(series**2, axis=-1) + 1e-300)
    return series[:, modes]


class ModePeak(AbstractTerm):
    """Smooth peak (m) of one transverse mode amplitude, $B_n$ (`plane="in"`) or $A_n$.

    `mode` is 1-based ($B_1$ is `mode=1`); `mode=None` takes the norm of all modes.
    """

    weight: Float[Array, ""]
    sharpness: float = eqx.field(static=True)
    mode: int | None = eqx.field(static=True)
    plane: str = eqx.field(static=True)

    def __init__(self, weight=1.0, sharpness: float = 16.0, mode: int | None = 1, plane="in"):
        self.weight = jnp.asarray(weight, dtype=float)
        self.sharpness = float(sharpness)
        self.mode = None if mode is None else int(mode)
        self.plane = plane

    def __check_init__(self):
        _check_weight(self)
        _check_sharpness(self)
        _check_mode(self)

    def value(self, result, model):
        index = None if self.mode is None else self.mode - 1
        return smooth_peak(_modes(result, self.plane, index), self.sharpness)


class ModeMeanSquare(AbstractTerm):
    """Time mean of a mode amplitude squared (m^2); `mode=None` sums all modes."""

    weight: Float[Array, ""]
    mode: int | None = eqx.field(static=True)
    plane: str = eqx.field(static=True)

    def __init__(self, weight=1.0, mode: int | None = 1, plane="in"):
        self.weight = jnp.asarray(weight, dtype=float)
        self.mode = None if mode is None else int(mode)
        self.plane = plane

    def __check_init__(self):
        _check_weight(self)
        _check_mode(self)

    def value(self, result, model):
        index = None if self.mode is None else self.mode - 1
        return time_mean(result.time, _modes(result, self.plane, index) ** 2)


# -- signals, the quiet end and bounds on peaks ------------------------------------------


def signal(result: SimulationResult, name: str) -> Float[Array, " times"]:
    """A named series of the result: `"pitch"`, `"roll"` (deg), `"B1"`.., `"A1"`.. (m)."""
    if name == "pitch":
        return result.pitch_deg
    if name == "roll":
        return result.roll_deg
    return _modes(result, "in" if name[0] == "B" else "out", int(name[1:]) - 1)


def _check_signal(term) -> None:
    name = term.signal
    modal = len(name) > 1 and name[0] in "AB" and name[1:].isdigit() and int(name[1:]) >= 1
    if name not in ("pitch", "roll") and not modal:
        raise ValueError(
            f"{type(term).__name__}.signal = {name!r}; use 'pitch', 'roll' (deg), or a mode "
            "amplitude 'B1', 'B2', .. (in-plane, m) or 'A1', .. (out-of-plane, m)."
        )


def smooth_peak_where(
    values: Float[Array, " n"], mask: Array, sharpness: float
) -> Float[Array, ""]:
    """`smooth_peak` over the samples where `mask` is true (the power mean over them)."""
    largest = jax.lax.stop_gradient(jnp.max(jnp.where(mask, jnp.abs(values), 0.0)))
    positive = largest > 0
    scale = jnp.where(positive, largest, 1.0)
    powers = jnp.where(mask, ((values / scale) ** 2) ** (0.5 * sharpness), 0.0)
    mean = jnp.sum(powers) / jnp.maximum(jnp.sum(mask, dtype=float), 1.0)
    safe_mean = jnp.where(positive, mean, 1.0)
    return jnp.where(positive, scale * safe_mean ** (1.0 / sharpness), 0.0)


def last_orbit(result: SimulationResult, model: ModalModel, window=None) -> Array:
    """Mask of the saves in the last `window` seconds (default one orbital period)."""
    span = model.orbit.period if window is None else window
    return result.time >= result.time[-1] - span


class Residual(AbstractTerm):
    """The quiet end: what is left of a signal over the last orbit (eq. O5).

    `kind="peak"`: smooth peak of $|x|$ over the saves of the last `window` seconds
    (default one orbital period): the residual libration, in deg for pitch and roll.
    `kind="oscillation"`: smooth peak of $|x - \\bar x|$ there, $\\bar x$ the time mean
    over the window: the amplitude of the oscillation about a (drag) bow, in m for
    $B_n$, $A_n$. The window should start after the reel stops.
    """

    weight: Float[Array, ""]
    signal: str = eqx.field(static=True)
    kind: str = eqx.field(static=True)
    sharpness: float = eqx.field(static=True)
    window: float | None = eqx.field(static=True)

    def __init__(self, weight=1.0, signal="pitch", kind="peak", sharpness=16.0, window=None):
        self.weight = jnp.asarray(weight, dtype=float)
        self.signal = signal
        self.kind = kind
        self.sharpness = float(sharpness)
        self.window = None if window is None else float(window)

    def __check_init__(self):
        _check_weight(self)
        _check_sharpness(self)
        _check_signal(self)
        if self.kind not in ("peak", "oscillation"):
            raise ValueError(f"Residual.kind = {self.kind!r}; use 'peak' or 'oscillation'.")
        if self.window is not None and not self.window > 0:
            raise ValueError(f"Residual.window = {self.window} s; give a positive duration.")

    def value(self, result, model):
        values = signal(result, self.signal)
        mask = last_orbit(result, model, self.window)
        if self.kind == "oscillation":
            count = jnp.maximum(jnp.sum(mask, dtype=float), 1.0)
            mean = jnp.sum(jnp.where(mask, values, 0.0)) / count
            values = values - mean
        return smooth_peak_where(values, mask, self.sharpness)


class PeakBound(AbstractConstraint):
    """A hard bound on a peak: $|x(t)| \\le$ `maximum` at every save (deg or m, by `signal`).

    $g_i = |x_i| / x_{max} - 1$ at each save $i$, penalised as
    $w\\,\\overline{\\max(g, 0)^2}$ (the time mean, as every path constraint): zero exactly
    when the true peak over the saves is within the bound (the smooth peak lies below the
    true one, so a bound on it would let the true peak exceed the bound), and, unlike a
    penalty on $\\max_i |x_i|$, continuously differentiable in the parameters. With the
    default $w = 10^4$ a 5 % excess over a fifth of the run costs 5 deg-equivalents.
    This is how an epsilon-constraint Pareto front is swept (docs/optimisation.md).
    """

    weight: Float[Array, ""]
    maximum: Float[Array, ""]
    signal: str = eqx.field(static=True)

    def __init__(self, signal, maximum, weight=1e4):
        self.weight = jnp.asarray(weight, dtype=float)
        self.maximum = jnp.asarray(maximum, dtype=float)
        self.signal = signal

    def __check_init__(self):
        _check_weight(self)
        _check_signal(self)
        _validation.require_positive("PeakBound.maximum", self.maximum)

    def excess(self, result, model):
        return jnp.abs(signal(result, self.signal)) / self.maximum - 1.0


# -- constraints --------------------------------------------------------------------------


class TensionFloor(AbstractConstraint):
    """Tension at both ends stays above `minimum` (N): no slack tether.

    $g = (T_{min} - T) / T_{ref}$ at each save and each end, $T_{ref}$ = `reference`
    (N; default `max(minimum, 1 N)`).
    """

    weight: Float[Array, ""]
    minimum: Float[Array, ""]
    reference: Float[Array, ""]

    def __init__(self, minimum=0.0, weight=100.0, reference=None):
        self.weight = jnp.asarray(weight, dtype=float)
        self.minimum = jnp.asarray(minimum, dtype=float)
        self.reference = jnp.maximum(
            jnp.asarray(1.0 if reference is None else reference, dtype=float), self.minimum
        )

    def __check_init__(self):
        _check_weight(self)
        _validation.require_nonnegative("TensionFloor.minimum", self.minimum, "N")

    def excess(self, result, model):
        lowest = jnp.minimum(result.tension_shuttle, result.tension_subsatellite)
        return (self.minimum - lowest) / self.reference


class AbstractUpperLimit(AbstractConstraint):
    """A bound `maximum` (in the subclass's `unit`) on a reel quantity, penalty `weight`."""

    weight: Float[Array, ""]
    maximum: Float[Array, ""]
    unit: ClassVar[str]

    def __init__(self, maximum, weight=100.0):
        self.weight = jnp.asarray(weight, dtype=float)
        self.maximum = jnp.asarray(maximum, dtype=float)

    def __check_init__(self):
        _check_weight(self)
        _validation.require_positive(f"{type(self).__name__}.maximum", self.maximum, self.unit)


class ReelSpeedLimit(AbstractUpperLimit):
    """$|\\dot L| \\le$ `maximum` (m/s); $g = |\\dot L| / \\dot L_{max} - 1$ at the saves."""

    unit: ClassVar[str] = "m/s"

    def excess(self, result, model):
        return jnp.abs(length_rate(result, model)) / self.maximum - 1.0


class ReelAccelerationLimit(AbstractUpperLimit):
    """$|\\ddot L| \\le$ `maximum` (m/s^2), checked at the saves.

    A prescribed law gives $\\ddot L$ at each save; under a feedback law the length is a
    state and $\\ddot L$ is taken between saves, $\\Delta\\dot L / \\Delta t$ (the mean
    over each save interval, so a shorter spike between two saves is missed).
    """

    unit: ClassVar[str] = "m/s^2"

    def excess(self, result, model):
        if result.length_rate is not None:
            acceleration = jnp.diff(result.length_rate) / jnp.diff(result.time)
            # One value per save interval; the time mean pairs it with the interval's start.
            acceleration = jnp.concatenate([acceleration, acceleration[-1:]])
        else:
            acceleration = jax.vmap(lambda t: model.law(t).acceleration)(result.time)
        return jnp.abs(acceleration) / self.maximum - 1.0


class FinalLength(AbstractConstraint):
    """$L$ at the end of the run within `tolerance` (relative) of `target` (m)."""

    weight: Float[Array, ""]
    target: Float[Array, ""]
    tolerance: Float[Array, ""]

    def __init__(self, target, weight=100.0, tolerance=0.0):
        self.weight = jnp.asarray(weight, dtype=float)
        self.target = jnp.asarray(target, dtype=float)
        self.tolerance = jnp.asarray(tolerance, dtype=float)

    def __check_init__(self):
        _check_weight(self)
        _validation.require_positive("FinalLength.target", self.target, "m")
        _validation.require_nonnegative("FinalLength.tolerance", self.tolerance)

    def excess(self, result, model):
        error = jnp.abs(result.length[-1] - self.target) / self.target - self.tolerance
        return jnp.reshape(error, (1,))


class FinalSpeed(AbstractTerm):
    """$|\\dot L|$ at the end of the run (m/s): the reel speed left when the run stops.

    A prescribed law that ends at rest has none by construction; under a feedback law the
    length is a state and the loop may leave the reel moving (issue targets: below
    1 m/s at the end of a retrieval). A weight reads as deg-equivalents per m/s.
    """

    weight: Float[Array, ""]

    def __init__(self, weight=1.0):
        self.weight = jnp.asarray(weight, dtype=float)

    def __check_init__(self):
        _check_weight(self)

    def value(self, result, model):
        # sqrt(x^2 + eps^2): |x| with a derivative at 0 (eps = 1 mm/s, far below the
        # speeds that matter), so a reel that stops exactly still has a gradient.
        return jnp.sqrt(length_rate(result, model)[-1] ** 2 + 1e-6)


class FinalSpeedLimit(AbstractUpperLimit):
    """$|\\dot L(T)| \\le$ `maximum` (m/s) at the end of the run.

    $g = |\\dot L(T)| / \\dot L_{max} - 1$ at the last save (the retrieval target of
    issue 13 is 1 m/s).
    """

    unit: ClassVar[str] = "m/s"

    def excess(self, result, model):
        final = length_rate(result, model)[-1]
        return jnp.reshape(jnp.abs(final) / self.maximum - 1.0, (1,))


class Deadline(AbstractConstraint):
    """$L(t_d) \\ge f L_f$: reach `fraction` of `target` (m) by `deadline` (s).

    $g = f - L(t_d) / L_f$, from a prescribed law itself (exact, not limited to save
    times); under a feedback law from the simulated length, interpolated linearly
    between the saves.
    """

    weight: Float[Array, ""]
    target: Float[Array, ""]
    deadline: Float[Array, ""]
    fraction: Float[Array, ""]

    def __init__(self, target, deadline, fraction=0.99, weight=100.0):
        self.weight = jnp.asarray(weight, dtype=float)
        self.target = jnp.asarray(target, dtype=float)
        self.deadline = jnp.asarray(deadline, dtype=float)
        self.fraction = jnp.asarray(fraction, dtype=float)

    def __check_init__(self):
        _check_weight(self)
        _validation.require_positive("Deadline.target", self.target, "m")
        _validation.require_positive("Deadline.deadline", self.deadline, "s")

    def excess(self, result, model):
        if result.length_rate is not None:
            reached = jnp.interp(self.deadline, result.time, result.length) / self.target
        else:
            reached = model.law(self.deadline).length / self.target
        return jnp.reshape(self.fraction - reached, (1,))


def _check_sharpness(term) -> None:
    if not term.sharpness >= 2.0:
        raise ValueError(
            f"{type(term).__name__}.sharpness = {term.sharpness}; use p >= 2 (the power "
            "mean is then smooth at zero); larger p is closer to the true maximum."
        )


def _check_mode(term) -> None:
    if term.plane not in ("in", "out"):
        raise ValueError(f"{type(term).__name__}.plane = {term.plane!r}; use 'in' or 'out'.")
    if term.mode is not None and term.mode < 1:
        raise ValueError(f"{type(term).__name__}.mode = {term.mode}; modes are numbered from 1.")


class Objective(eqx.Module):
    """$J = \\sum_k w_k J_k$ over `terms` (a tuple of `AbstractTerm`).

    `__call__` returns the total and a dictionary of the unweighted terms and of the
    constraint violations (keyed by class name and position), for progress reports.
    """

    terms: tuple[AbstractTerm, ...]

    def __check_init__(self):
        if len(self.terms) == 0:
            raise ValueError("Objective needs at least one term, e.g. Objective((PitchPeak(),)).")
        for term in self.terms:
            if not isinstance(term, AbstractTerm):
                raise ValueError(f"Objective.terms holds {term!r}; give AbstractTerm instances.")

    def names(self) -> list[str]:
        return [f"{index}:{type(term).__name__}" for index, term in enumerate(self.terms)]

    def __call__(self, result: SimulationResult, model: ModalModel):
        values = [term.value(result, model) for term in self.terms]
        total = sum(term.weight * v for term, v in zip(self.terms, values))
        names = self.names()
        details = {"terms": dict(zip(names, values))}
        details["violations"] = {
            name: term.violation(result, model)
            for name, term in zip(names, self.terms)
            if isinstance(term, AbstractConstraint)
        }
        return total, details
