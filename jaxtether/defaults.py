"""Defaults of the modal simulation, defined once: `simulate`, `solve`, mission files and
the jobs built on them import them from here.

A module of constants with no imports, so that reading a default loads nothing.
"""

DEFAULT_RTOL = 1e-8
"""Default relative tolerance, chosen in `benchmarks/` (docs/benchmarks.md)."""
DEFAULT_ATOL = 1e-8
"""Default absolute tolerance on the scaled state (rad; 1e-3 strain; m)."""
STEP_PROPORTIONAL_COEFFICIENT = 0.2
"""`pcoeff` of the step-size controller (`diffrax.PIDController`): a PI controller.

The explicit solver's step is bounded by the stability of the fast axial and transverse
oscillations, not by accuracy (docs/benchmarks.md, "Solver choice"); there the plain
integral controller (pcoeff 0, icoeff 1) overshoots the boundary and has a fifth of its
steps rejected. The PI controller (Gustafsson, ACM TOMS 17 (4), 1991) smooths the
step-size sequence; (0.2, 0.3) lies in the range diffrax's documentation recommends
(pcoeff >= 0.2, icoeff >= 0.3, sum <= 0.7) and took the fewest steps of it on the paper's
cases, 0.83-0.90x the integral controller's; on the closed-loop retrieval mission, whose
steps are seldom rejected, it takes 1.09x as many (docs/benchmarks.md, "Step-size
controller")."""
STEP_INTEGRAL_COEFFICIENT = 0.3
"""`icoeff` of the step-size controller; see `STEP_PROPORTIONAL_COEFFICIENT`."""
DEFAULT_MAX_STEPS = 400_000
"""Default step budget of one solve: about 100 times what Fig. 2(a) needs (docs/benchmarks.md)."""
DEFAULT_NUM_SAVES = 1000
"""Saved points of `simulate` and `solve` when none are given (ends included)."""
MISSION_NUM_SAVES = 1201
"""Saved points of a mission file without `simulation.num_saves`: 200 per orbit over the
paper's 6-orbit cases."""
