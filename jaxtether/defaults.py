"""Defaults of the modal simulation, defined once: `simulate`, `solve`, mission files and
the jobs built on them import them from here.

A module of constants with no imports, so that reading a default loads nothing.
"""

DEFAULT_RTOL = 1e-8
"""Default relative tolerance, chosen in `benchmarks/` (docs/benchmarks.md)."""
DEFAULT_ATOL = 1e-8
"""Default absolute tolerance on the scaled state (rad; 1e-3 strain; m)."""
DEFAULT_MAX_STEPS = 400_000
"""Default step budget of one solve: about 100 times what Fig. 2(a) needs (docs/benchmarks.md)."""
DEFAULT_NUM_SAVES = 1000
"""Saved points of `simulate` and `solve` when none are given (ends included)."""
MISSION_NUM_SAVES = 1201
"""Saved points of a mission file without `simulation.num_saves`: 200 per orbit over the
paper's 6-orbit cases."""
