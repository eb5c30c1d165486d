"""The reel scheme of the lumped-mass model: bead count, masses, release and take-back.

`docs/validation.md`, section "Reel scheme", eqs. (V1)-(V4) and (V8)-(V9). The tether is
cut, from the subsatellite B towards the Shuttle A, into segments of one unstretched
length $\\ell$; bead $k$ is the material point at unstretched distance $k\\ell$ from B.
The segment between the last released bead $n$ and A is the *reel segment*, whose
unstretched length $s = L(t) - n\\ell$ follows the deployment law and is kept in
$[\\ell, 2\\ell)$ (eq. V1): a bead is released at the midpoint of the reel segment when
$s$ reaches $2\\ell$ and taken back into the reel when $s$ falls to $\\ell$.

Node arrays have the fixed shape `(max_beads + 1, ...)`: node 0 is the subsatellite,
nodes $1..n$ the released beads, and nodes $n+1..$`max_beads` wait in the reel (masked).
"""

import jax
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, Float, Int

from ...system import TetherSystem

# Tolerance on L / l when counting whole segments, so that a fixed length that is an
# exact multiple of the segment length counts that many segments despite round-off.
_COUNT_SLACK = 1e-9


def count_released(length, segment_length, max_beads: int) -> Int[Array, ""]:
    """Released beads $n = \\max(\\lfloor L / \\ell \\rfloor - 1, 0)$, eq. (V1).

    This keeps the reel segment $s = L - n \\ell$ in $[\\ell, 2\\ell)$ once $L \\ge \\ell$;
    below that the subsatellite hangs on the reel segment alone ($n = 0$, $s = L$).
    """
    whole = jnp.floor(length / segment_length + _COUNT_SLACK) - 1.0
    return jnp.clip(whole, 0.0, float(max_beads)).astype(int)


def node_masses(
    system: TetherSystem, segment_length, num_released, reel_length, max_beads: int
) -> Float[Array, " nodes"]:
    """Lumped masses (kg) of the subsatellite and beads, eq. (V2).

    Each segment's mass, $\\rho$ times its unstretched length, is split equally between
    its two end nodes (hat-function lumping); the half of the reel segment at A belongs
    to the Shuttle lump, whose mass is the total minus these (`shuttle_lump_mass`).
    Nodes still in the reel get zero mass.
    """
    index = jnp.arange(max_beads + 1)
    half_segment = 0.5 * system.line_density * segment_length
    half_reel = 0.5 * system.line_density * reel_length
    toward_subsatellite = jnp.where((index >= 1) & (index <= num_released), half_segment, 0.0)
    toward_shuttle = jnp.where(
        index < num_released, half_segment, jnp.where(index == num_released, half_reel, 0.0)
    )
    body = jnp.where(index == 0, system.subsatellite_mass, 0.0)
    return body + toward_subsatellite + toward_shuttle


def shuttle_lump_mass(system: TetherSystem, masses) -> Float[Array, ""]:
    """$m_A = m_a + m_b - \\sum_k m_k = m_a - \\rho L + \\rho s / 2$ (kg), eq. (V2)."""
    return system.total_mass - jnp.sum(masses)


def shuttle_state(masses, shuttle_mass, positions, velocities, num_released, mass_flow):
    """Position and rate of A from the centre-of-mass condition, eq. (V3).

    $m_A R_A + \\sum m_k R_k = 0$ at all times (paper eq. 1a). Differentiating, with the
    mass flow $\\dot m = \\rho \\dot s / 2$ from the Shuttle lump into the last node $n$:
    $m_A \\dot R_A = -\\sum m_k \\dot R_k - \\dot m (R_n - R_A)$. Components in the
    orbital frame; rates are rates of those components (the $\\omega \\times R$ terms
    cancel because $\\sum m R = 0$).
    """
    position = -(masses @ positions) / shuttle_mass
    last = positions[num_released]
    rate = -(masses @ velocities + mass_flow * (last - position)) / shuttle_mass
    return position, rate


def release(positions, velocities, num_released, shuttle_position, shuttle_rate, reel_speed):
    """Release bead $n + 1$ at the midpoint of the reel segment, eq. (V8).

    At release $s = 2\\ell$. The new bead takes the material position and velocity of
    the reel segment's midpoint: $R = (R_n + R_A)/2$ and
    $\\dot R = (\\dot R_n + \\dot R_{exit})/2$ with the exit rate
    $\\dot R_{exit} = \\dot R_A + (\\dot s / s)(R_n - R_A)$ (eq. V6). It takes mass
    $\\rho\\ell/2$ from bead $n$ and $\\rho\\ell/2$ from the Shuttle lump, so mass, first
    moment and momentum are unchanged, and so are $R_A$, $\\dot R_A$ (eq. V3).
    `reel_speed` is $\\dot s / s$ (1/s) just before the release.
    """
    last = positions[num_released]
    last_rate = velocities[num_released]
    exit_rate = shuttle_rate + reel_speed * (last - shuttle_position)
    new = num_released + 1
    positions = positions.at[new].set(0.5 * (last + shuttle_position))
    velocities = velocities.at[new].set(0.5 * (last_rate + exit_rate))
    return positions, velocities


def take_back(positions, velocities, num_released, masses, half_segment_mass, angular_velocity):
    """Take bead $n$ back into the reel when $s$ falls to $\\ell$, eq. (V9).

    Its mass $\\rho\\ell$ goes half to bead $n - 1$ and half to the Shuttle lump. The half
    given to bead $n - 1$ keeps its inertial momentum (bead $n - 1$ takes the
    mass-weighted mean velocity); its first moment moves from $R_n$ to $R_{n-1}$ and
    $R_A$, which is exact when bead $n$ lies at the midpoint of its two segments (both
    have unstretched length $\\ell$ at that moment) and otherwise moves A by
    $\\rho\\ell\\,|R_n - (R_{n-1} + R_A)/2| / m_A$, sub-millimetre here.
    `masses` are the node masses just before (reel length $\\ell$).
    """
    previous = num_released - 1

    def inertial(index):
        return velocities[index] + jnp.cross(angular_velocity, positions[index])

    blended = (
        masses[previous] * inertial(previous) + half_segment_mass * inertial(num_released)
    ) / (masses[previous] + half_segment_mass)
    velocities = velocities.at[previous].set(
        blended - jnp.cross(angular_velocity, positions[previous])
    )
    return positions, velocities


def _crossing_time(law, target, low, high):
    """Bisection for $L(t) = $ `target` on `[low, high]` (s), 80 halvings: round-off."""

    def step(_, bracket):
        low, high = bracket
        middle = 0.5 * (low + high)
        start_side = jnp.sign(law(low).length - target)
        same = jnp.sign(law(middle).length - target) == start_side
        return jnp.where(same, middle, low), jnp.where(same, high, middle)

    low, high = jax.lax.fori_loop(0, 80, step, (low, high))
    return 0.5 * (low + high)


def release_schedule(law, segment_length: float, duration: float, samples: int = 20001):
    """Times where the bead count changes, and the count on each interval (host-side).

    **Returns:** `(boundaries, counts, max_beads)`: `boundaries` (s), shape
    `(intervals + 1,)`, from 0 to `duration`; `counts[j]` beads are released on
    `[boundaries[j], boundaries[j+1]]`; `max_beads` the largest count. The count changes
    by one at each inner boundary, where $L = (n + 2)\\ell$ (eq. V1).
    """
    times = np.linspace(0.0, duration, samples)
    lengths = np.asarray(jax.vmap(lambda t: law(t).length)(jnp.asarray(times)))
    whole = np.floor(lengths / segment_length + _COUNT_SLACK) - 1.0
    counts = np.clip(whole, 0, None).astype(int)
    targets, lows, highs, new_counts = [], [], [], []
    for i in np.nonzero(np.diff(counts))[0]:
        step = 1 if counts[i + 1] > counts[i] else -1
        for count in range(counts[i], counts[i + 1], step):
            # Between counts c and c + 1 the boundary is L = (c + 2) l.
            boundary_count = count if step > 0 else count - 1
            targets.append((boundary_count + 2) * segment_length)
            lows.append(times[i])
            highs.append(times[i + 1])
            new_counts.append(count + step)
    if targets:
        crossings = jax.jit(jax.vmap(lambda a, b, c: _crossing_time(law, a, b, c)))(
            jnp.asarray(targets), jnp.asarray(lows), jnp.asarray(highs)
        )
        crossings = list(np.asarray(crossings))
    else:
        crossings = []
    boundaries = np.asarray([0.0, *crossings, duration])
    counts_out = np.asarray([counts[0], *new_counts], dtype=int)
    return boundaries, counts_out, int(counts.max())
