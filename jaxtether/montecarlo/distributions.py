"""Probability distributions of the uncertain inputs, and their validation.

Each distribution draws one float64 scalar from a JAX PRNG key. Draws go through
`jax.random` (threefry), so a key gives the same bits on every machine and in every
batch: the run's key, not the batch it runs in, fixes its inputs (`sampling.py`).
"""

import abc
import math

import equinox as eqx
import jax
import jax.numpy as jnp
from jaxtyping import Array, Float, PRNGKeyArray

TAIL_SIGMAS = 6.0
"""Standard deviations from the centre to the ends of an unbounded `draw_range`: the
normal tail beyond 6 sigma holds 1e-9, so a study of a million runs draws outside with
probability 1e-3."""


def _number(label: str, value) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ValueError(f"{label} = {value!r}; give a number.")
    value = float(value)
    if not math.isfinite(value):
        raise ValueError(f"{label} = {value}; give a finite number.")
    return value


class AbstractDistribution(eqx.Module):
    """A distribution of one scalar input; values are in the input's own unit."""

    @abc.abstractmethod
    def sample(self, key: PRNGKeyArray) -> Float[Array, ""]:
        """One draw (float64) from `key`."""

    @abc.abstractmethod
    def describe(self) -> str:
        """A short human-readable form, e.g. `normal(mean=0, std=0.01)`."""

    @abc.abstractmethod
    def draw_range(self) -> tuple[float, float]:
        """The interval the draws fall in: the support where it is bounded, else the
        mean (or median) +- `TAIL_SIGMAS` standard deviations, outside which a draw
        falls with probability 2e-9 (1e-9 per tail)."""


class Normal(AbstractDistribution):
    """Normal distribution $\\mathcal N(\\mu, \\sigma^2)$.

    **Fields:** `mean` $\\mu$ and `std` $\\sigma \\ge 0$, in the input's unit
    ($\\sigma = 0$ gives the constant $\\mu$).
    """

    mean: float
    std: float

    def __check_init__(self):
        _number("mean", self.mean)
        std = _number("std", self.std)
        if std < 0:
            raise ValueError(f"std = {std} is negative; give a standard deviation >= 0.")

    def sample(self, key):
        return float(self.mean) + float(self.std) * jax.random.normal(key, (), dtype=float)

    def describe(self):
        return f"normal(mean={self.mean:g}, std={self.std:g})"

    def draw_range(self):
        spread = TAIL_SIGMAS * float(self.std)
        return float(self.mean) - spread, float(self.mean) + spread


class Uniform(AbstractDistribution):
    """Uniform distribution on $[a, b)$.

    **Fields:** `low` $a$ and `high` $b \\ge a$, in the input's unit.
    """

    low: float
    high: float

    def __check_init__(self):
        low = _number("low", self.low)
        high = _number("high", self.high)
        if low > high:
            raise ValueError(
                f"low = {low} > high = {high}; the lower bound must not exceed the upper bound."
            )

    def sample(self, key):
        return jax.random.uniform(
            key, (), dtype=float, minval=float(self.low), maxval=float(self.high)
        )

    def describe(self):
        return f"uniform(low={self.low:g}, high={self.high:g})"

    def draw_range(self):
        return float(self.low), float(self.high)


class LogNormal(AbstractDistribution):
    """Log-normal distribution: $\\ln X \\sim \\mathcal N(\\ln m, s^2)$.

    Parametrised by the median $m$ rather than $\\mu = \\ln m$, because a factor such
    as the density scale is naturally "median 1, spread s".

    **Fields:** `median` $m > 0$ (the input's unit) and `sigma` $s \\ge 0$ (the standard
    deviation of $\\ln X$, dimensionless).
    """

    median: float
    sigma: float

    def __check_init__(self):
        median = _number("median", self.median)
        sigma = _number("sigma", self.sigma)
        if median <= 0:
            raise ValueError(f"median = {median}; a log-normal median must be positive (> 0).")
        if sigma < 0:
            raise ValueError(f"sigma = {sigma} is negative; give a log standard deviation >= 0.")

    def sample(self, key):
        return float(self.median) * jnp.exp(
            float(self.sigma) * jax.random.normal(key, (), dtype=float)
        )

    def describe(self):
        return f"lognormal(median={self.median:g}, sigma={self.sigma:g})"

    def draw_range(self):
        factor = math.exp(TAIL_SIGMAS * float(self.sigma))
        return float(self.median) / factor, float(self.median) * factor


class Truncated(AbstractDistribution):
    """A `Normal` or `LogNormal` restricted to $[a, b]$ (renormalised, not clipped).

    Drawn exactly, by `jax.random.truncated_normal` on the standardised bounds (in log
    space for `LogNormal`), so no draw is rejected and the key-to-value map stays one
    draw per key.

    **Fields:** `distribution` (a `Normal` or `LogNormal`), `low` $a$ and `high`
    $b > a$ in the input's unit (`low` > 0 for a `LogNormal`; use `-inf`/`inf` for a
    one-sided truncation).
    """

    distribution: Normal | LogNormal
    low: float
    high: float

    def __check_init__(self):
        if not isinstance(self.distribution, (Normal, LogNormal)):
            raise ValueError(
                f"distribution = {self.distribution!r}; truncate a Normal or a LogNormal."
            )
        for label, value in (("low", self.low), ("high", self.high)):
            if isinstance(value, bool) or not isinstance(value, (int, float)) or math.isnan(value):
                raise ValueError(f"{label} = {value!r}; give a number (or +-inf).")
        if not self.low < self.high:
            raise ValueError(
                f"low = {self.low} >= high = {self.high}; the lower bound must be below "
                "the upper bound."
            )
        if isinstance(self.distribution, LogNormal) and self.low < 0:
            raise ValueError(f"low = {self.low}; a truncated log-normal needs low >= 0.")
        lower, upper = self._standard_bounds()
        # Mass of the kept interval: below ~1e-12 the standardised bounds sit far in
        # one tail, where the truncated draw would be all round-off.
        mass = 0.5 * (math.erf(upper / math.sqrt(2)) - math.erf(lower / math.sqrt(2)))
        if not mass > 1e-12:
            raise ValueError(
                f"[low, high] = [{self.low}, {self.high}] holds probability {mass:.1e} of "
                f"{self.distribution.describe()}; move the bounds toward the centre."
            )

    def _standard_bounds(self) -> tuple[float, float]:
        if isinstance(self.distribution, Normal):
            centre, spread = self.distribution.mean, self.distribution.std
            low, high = self.low, self.high
        else:
            centre, spread = math.log(self.distribution.median), self.distribution.sigma
            low = math.log(self.low) if self.low > 0 else -math.inf
            high = math.log(self.high)
        if spread == 0:
            inside = low <= centre <= high
            return (-math.inf, math.inf) if inside else (math.inf, math.inf)
        return (low - centre) / spread, (high - centre) / spread

    def sample(self, key):
        lower, upper = self._standard_bounds()
        z = jax.random.truncated_normal(key, lower, upper, (), dtype=float)
        if isinstance(self.distribution, Normal):
            return float(self.distribution.mean) + float(self.distribution.std) * z
        return float(self.distribution.median) * jnp.exp(float(self.distribution.sigma) * z)

    def describe(self):
        return f"{self.distribution.describe()} truncated to [{self.low:g}, {self.high:g}]"

    def draw_range(self):
        low, high = self.distribution.draw_range()
        low, high = max(low, float(self.low)), min(high, float(self.high))
        if low > high:  # [low, high] lies beyond the base's range: every draw is in it
            return float(self.low), float(self.high)
        return low, high


_FIELDS = {
    "normal": ({"mean", "std"}, {"low", "high"}),
    "uniform": ({"low", "high"}, set()),
    "lognormal": ({"median", "sigma"}, {"low", "high"}),
}


def from_config(name: str, table: dict) -> AbstractDistribution:
    """Build a distribution from a config table, e.g. `{distribution = "normal", ...}`.

    `normal` takes `mean`, `std`; `uniform` takes `low`, `high`; `lognormal` takes
    `median`, `sigma`. Giving `low` and/or `high` to `normal` or `lognormal` truncates it.
    Errors name the entry `name`.
    """
    if not isinstance(table, dict):
        raise ValueError(
            f"uncertain parameter {name!r}: expected a table such as "
            f"{{distribution = 'normal', mean = 0.0, std = 0.01}}, got {table!r}."
        )
    table = dict(table)
    kind = table.pop("distribution", None)
    if kind == "log-normal":
        kind = "lognormal"
    if kind not in _FIELDS:
        raise ValueError(
            f"uncertain parameter {name!r}: distribution = {kind!r}; use one of "
            f"{', '.join(sorted(_FIELDS))}."
        )
    required, optional = _FIELDS[kind]
    missing = required - set(table)
    unknown = set(table) - required - optional
    if missing or unknown:
        parts = []
        if missing:
            parts.append(f"missing {', '.join(sorted(missing))}")
        if unknown:
            parts.append(f"unknown key(s) {', '.join(sorted(unknown))}")
        raise ValueError(
            f"uncertain parameter {name!r} ({kind}): {'; '.join(parts)}; a {kind} takes "
            f"{', '.join(sorted(required | optional))}."
        )
    try:
        if kind == "uniform":
            return Uniform(table["low"], table["high"])
        base = (
            Normal(table["mean"], table["std"])
            if kind == "normal"
            else LogNormal(table["median"], table["sigma"])
        )
        if "low" in table or "high" in table:
            return Truncated(base, table.get("low", -math.inf), table.get("high", math.inf))
        return base
    except ValueError as error:
        raise ValueError(f"uncertain parameter {name!r} ({kind}): {error}") from None
