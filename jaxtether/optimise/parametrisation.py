"""Maps from an unconstrained parameter vector to a deployment law.

An optimiser moves freely in $\\mathbb R^K$; each parametrisation keeps the law's
physical constraints (positive rate, ordered switch lengths, final length, deadline) by
construction, so that no step can produce an invalid law.
"""

import abc

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, ArrayLike, Float

from .. import _validation
from ..control import AbstractFeedbackLaw, TrackingLaw
from ..deployment import AbstractDeploymentLaw, CombinationLaw
from ..deployment.chebyshev import ChebyshevRateLaw


class AbstractParametrisation(eqx.Module):
    """A map `law(parameters)` from $\\mathbb R^K$ to a deployment law."""

    @property
    @abc.abstractmethod
    def num_parameters(self) -> int:
        """$K$, the length of the parameter vector."""

    @abc.abstractmethod
    def law(self, parameters: Float[Array, " K"]) -> AbstractDeploymentLaw | AbstractFeedbackLaw:
        """The law (prescribed, or a feedback law) for an unconstrained parameter vector."""


def combination_time_to_fraction(
    initial_length: ArrayLike,
    rate: ArrayLike,
    first_switch_length: ArrayLike,
    second_switch_length: ArrayLike,
    fraction: ArrayLike = 0.99,
) -> Float[Array, ""]:
    """Time (s) at which the combination law (eq. 15) reaches `fraction` of $L_1 + L_2$.

    With $L_f = L_1 + L_2$ and $(1 - f) L_f < L_1$ (the fraction is reached in the third
    phase, $L = L_f - L_1 e^{-c (t - t_2)}$):
    $t_f = [\\ln(L_1/L_i) + (L_2 - L_1)/L_1 + \\ln(L_1 / ((1 - f) L_f))] / c$.
    """
    final = first_switch_length + second_switch_length
    return (
        jnp.log(first_switch_length / initial_length)
        + (second_switch_length - first_switch_length) / first_switch_length
        + jnp.log(first_switch_length / ((1.0 - fraction) * final))
    ) / rate


class CombinationParametrisation(AbstractParametrisation):
    """The combination law's $(c, L_1, L_2)$, all free, positive and ordered.

    $c = c_{ref} e^{z_0}$, $L_1 = L_i (1 + e^{z_1})$, $L_2 = L_1 (1 + e^{z_2})$: every
    $z \\in \\mathbb R^3$ gives $c > 0$ and $L_i < L_1 < L_2$ (a cumulative, log-scaled
    parametrisation; each $z_k$ is a log-ratio, so unit steps mean the same everywhere).
    Final length and deadline are then penalties (`FinalLength`, `Deadline`).

    **Fields:** `initial_length` $L_i$ (m); `reference_rate` $c_{ref}$ (1/s).
    """

    initial_length: Float[Array, ""]
    reference_rate: Float[Array, ""]

    def __init__(self, initial_length: ArrayLike, reference_rate: ArrayLike = 5e-4):
        self.initial_length = jnp.asarray(initial_length, dtype=float)
        self.reference_rate = jnp.asarray(reference_rate, dtype=float)

    def __check_init__(self):
        _validation.require_positive("initial_length", self.initial_length, "m")
        _validation.require_positive("reference_rate", self.reference_rate, "1/s")

    @property
    def num_parameters(self) -> int:
        return 3

    def law(self, parameters: Float[Array, " 3"]) -> CombinationLaw:
        rate = self.reference_rate * jnp.exp(parameters[0])
        first = self.initial_length * (1.0 + jnp.exp(parameters[1]))
        second = first * (1.0 + jnp.exp(parameters[2]))
        return CombinationLaw(self.initial_length, rate, first, second)

    def parameters_of(self, rate, first_switch_length, second_switch_length) -> Float[Array, " 3"]:
        """The $z$ that gives a law $(c, L_1, L_2)$ (inverse of `law`)."""
        rate, first, second = (float(x) for x in (rate, first_switch_length, second_switch_length))
        li, reference = float(self.initial_length), float(self.reference_rate)
        if not (rate > 0 and li < first < second):
            raise ValueError(
                f"(c, L1, L2) = ({rate}, {first}, {second}) is not a deployment; give "
                f"c > 0 and initial_length = {li} m < L1 < L2."
            )
        return jnp.array(
            [np.log(rate / reference), np.log(first / li - 1.0), np.log(second / first - 1.0)]
        )


class FixedEndCombination(AbstractParametrisation):
    """The combination law at a fixed final length and time to reach `fraction` of it.

    With $L_1 + L_2 = L_f$ and $t_f$ fixed, the combination law has one degree of freedom
    (see `combination_time_to_fraction`). It is
    $L_1 = L_{lo} + (L_{hi} - L_{lo})\\,\\sigma(z)$, $\\sigma$ the logistic function,
    $L_{lo} = \\max(L_i, (1 - f) L_f)$, $L_{hi} = L_f / 2$ (so that $L_1 < L_2$ and the
    fraction is reached in the third phase); then $L_2 = L_f - L_1$ and $c$ follows from
    the deadline. Both constraints hold exactly for every $z$: no penalty, no tolerance.

    **Fields:** `initial_length` $L_i$ (m); `final_length` $L_f$ (m); `deadline` $t_f$ (s);
    `fraction` $f$.
    """

    initial_length: Float[Array, ""]
    final_length: Float[Array, ""]
    deadline: Float[Array, ""]
    fraction: Float[Array, ""]

    def __init__(self, initial_length, final_length, deadline, fraction=0.99):
        self.initial_length = jnp.asarray(initial_length, dtype=float)
        self.final_length = jnp.asarray(final_length, dtype=float)
        self.deadline = jnp.asarray(deadline, dtype=float)
        self.fraction = jnp.asarray(fraction, dtype=float)

    def __check_init__(self):
        _validation.require_positive("initial_length", self.initial_length, "m")
        _validation.require_positive("deadline", self.deadline, "s")
        li = _validation.concrete(self.initial_length)
        lf = _validation.concrete(self.final_length)
        f = _validation.concrete(self.fraction)
        if lf is not None and li is not None and not np.all(lf > 2 * li):
            raise ValueError(
                f"final_length = {lf} m must exceed 2 x initial_length = {2 * li} m for "
                "the combination law (L_i < L1 < L2 = L_f - L1)."
            )
        if f is not None and not np.all((f > 0) & (f < 1)):
            raise ValueError(f"fraction = {f}; give a number strictly between 0 and 1.")

    @property
    def num_parameters(self) -> int:
        return 1

    def _bounds(self):
        low = jnp.maximum(self.initial_length, (1.0 - self.fraction) * self.final_length)
        return low, 0.5 * self.final_length

    def law(self, parameters: Float[Array, " 1"]) -> CombinationLaw:
        low, high = self._bounds()
        first = low + (high - low) * jax.nn.sigmoid(parameters[0])
        second = self.final_length - first
        rate = (
            combination_time_to_fraction(self.initial_length, 1.0, first, second, self.fraction)
            / self.deadline
        )
        return CombinationLaw(self.initial_length, rate, first, second)

    def parameters_of(self, first_switch_length) -> Float[Array, " 1"]:
        """The $z$ that gives $L_1$ (inverse of `law`)."""
        low, high = (float(x) for x in self._bounds())
        first = float(first_switch_length)
        if not low < first < high:
            raise ValueError(
                f"first_switch_length L1 = {first} m; with final_length and fraction "
                f"fixed it must lie in ({low}, {high}) m."
            )
        share = (first - low) / (high - low)
        return jnp.array([np.log(share / (1.0 - share))])


class ChebyshevParametrisation(AbstractParametrisation):
    """`ChebyshevRateLaw` with its $K$ coefficients as the parameters (no transform).

    Any coefficient vector is a valid deployment that reaches $L_f$ exactly at $T$; with
    `end_order` $p \\ge 2$ the reel also comes to rest smoothly there (eq. O3).

    **Fields:** `initial_length` (m); `final_length` (m); `deadline` (s);
    `num_coefficients` $K$ (static); `end_order` $p$ (static).
    """

    initial_length: Float[Array, ""]
    final_length: Float[Array, ""]
    deadline: Float[Array, ""]
    num_coefficients: int = eqx.field(static=True)
    end_order: int = eqx.field(static=True)

    def __init__(
        self,
        initial_length,
        final_length,
        deadline,
        num_coefficients: int = 6,
        end_order: int = 0,
    ):
        self.initial_length = jnp.asarray(initial_length, dtype=float)
        self.final_length = jnp.asarray(final_length, dtype=float)
        self.deadline = jnp.asarray(deadline, dtype=float)
        self.num_coefficients = int(num_coefficients)
        self.end_order = int(end_order)

    def __check_init__(self):
        if self.num_coefficients < 1:
            raise ValueError(
                f"num_coefficients = {self.num_coefficients}; give K >= 1 coefficients."
            )
        _validation.require_positive("deadline", self.deadline, "s")
        li = _validation.concrete(self.initial_length)
        lf = _validation.concrete(self.final_length)
        if li is not None and lf is not None and not np.all(lf > li):
            raise ValueError(f"final_length = {lf} m <= initial_length = {li} m; this law deploys.")

    @property
    def num_parameters(self) -> int:
        return self.num_coefficients

    @property
    def fraction(self):
        # Reaching L_f at T reaches any fraction of it earlier: the deadline holds.
        return jnp.asarray(1.0)

    def law(self, parameters: Float[Array, " K"]) -> ChebyshevRateLaw:
        return ChebyshevRateLaw(
            self.initial_length, self.final_length, self.deadline, parameters, self.end_order
        )


TRACKING_GAINS = ("length_gain", "rate_gain", "pitch_gain", "pitch_rate_gain", "roll_gain")
"""The gains of `TrackingLaw` (eq. R7) that `TrackingGainsParametrisation` can tune."""


class TrackingGainsParametrisation(AbstractParametrisation):
    """The feedback gains of a `TrackingLaw` (eq. R7), and optionally its reference.

    Each tuned gain is $k = e^{z}$: every $z$ gives a positive gain, the condition for
    the length loop to be stable ($k_L, k_v > 0$, eq. R6's argument for the tracking
    law), and a unit step in $z$ scales a gain by $e$ whatever its size (the gains of
    the shipped missions span 0.15 to 5). With `tune_reference` the coefficients of a
    `ChebyshevRateLaw` reference follow the gains in the parameter vector, untransformed
    (as `ChebyshevParametrisation`): any coefficients keep the reference's final length
    and deadline exactly, so the feedback tracks a trajectory that still ends where the
    mission ends. Everything else of the law (reference pitch, feedforward, the
    untuned gains) stays the template's.

    **Fields:** `template` (the mission's `TrackingLaw`); `names` (static: the tuned
    gains, a subset of `TRACKING_GAINS` in that order); `tune_reference` (static).
    """

    template: TrackingLaw
    names: tuple[str, ...] = eqx.field(static=True)
    tune_reference: bool = eqx.field(static=True)

    def __init__(self, template, names, tune_reference: bool = False):
        self.template = template
        self.names = tuple(name for name in TRACKING_GAINS if name in set(names))
        self.tune_reference = bool(tune_reference)

    def __check_init__(self):
        if not isinstance(self.template, TrackingLaw):
            raise ValueError(
                f"template is a {type(self.template).__name__}; tracking gains need a "
                "TrackingLaw (mission law.type = 'tracking')."
            )
        if not self.names and not self.tune_reference:
            raise ValueError(f"no gain to tune; name at least one of {', '.join(TRACKING_GAINS)}.")
        if self.tune_reference and not isinstance(self.template.reference, ChebyshevRateLaw):
            raise ValueError(
                f"tune_reference: the reference is a {type(self.template.reference).__name__}; "
                "only a chebyshev_rate reference has free coefficients."
            )

    @property
    def initial_length(self):
        """$L(0)$ (m) of the reference (read by `DeploymentProblem`'s deadline checks)."""
        return self.template.initial_length

    @property
    def num_reference_coefficients(self) -> int:
        if not self.tune_reference:
            return 0
        return int(self.template.reference.coefficients.shape[0])

    @property
    def num_parameters(self) -> int:
        return len(self.names) + self.num_reference_coefficients

    def law(self, parameters: Float[Array, " K"]) -> TrackingLaw:
        count = len(self.names)
        gains = [jnp.exp(parameters[index]) for index in range(count)]
        law = eqx.tree_at(
            lambda law_: [getattr(law_, name) for name in self.names], self.template, gains
        )
        if self.tune_reference:
            law = eqx.tree_at(lambda law_: law_.reference.coefficients, law, parameters[count:])
        return law

    def parameters_of(self, law=None) -> Float[Array, " K"]:
        """The $z$ of `law` (default: the template), the inverse of `law`."""
        law = self.template if law is None else law
        values = []
        for name in self.names:
            gain = float(getattr(law, name))
            if not (gain > 0 and np.isfinite(gain)):
                raise ValueError(
                    f"{name} = {gain}; a tuned gain is e^z and must start positive and "
                    f"finite (give e.g. {name} = 0.01 in the mission to tune it from near "
                    "zero, or leave it out of the tuned gains)."
                )
            values.append(np.log(gain))
        if self.tune_reference:
            values += [float(c) for c in np.asarray(law.reference.coefficients)]
        return jnp.asarray(values, dtype=float)
