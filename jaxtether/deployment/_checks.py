"""Shared validation of deployment-law parameters (concrete values only)."""

import numpy as np

from .. import _validation


def check_rate_and_lengths(rate, initial_length, final_length) -> None:
    """Checks common to the single-phase laws (uniform, exponential)."""
    _validation.require_finite("rate", rate)
    _validation.require_positive("initial_length", initial_length, "m")
    _validation.require_finite("final_length", final_length)
    c = _validation.concrete(rate)
    if c is not None and np.any(c == 0):
        raise ValueError(
            "rate = 0 1/s gives no deployment; use c > 0 to deploy or c < 0 to retrieve."
        )
    final = _validation.concrete(final_length)
    if final is not None and np.any(final <= 0):
        raise ValueError(
            f"final_length = {final} m: a retrieval that passes through zero length; "
            "give a final_length > 0."
        )
    initial = _validation.concrete(initial_length)
    if c is not None and final is not None and initial is not None:
        if np.any(np.sign(final - initial) != np.sign(c)):
            raise ValueError(
                f"rate = {c} 1/s never reaches final_length = {final} m from "
                f"initial_length = {initial} m; use c > 0 with final_length > "
                "initial_length (deployment) or c < 0 with final_length < "
                "initial_length (retrieval)."
            )
