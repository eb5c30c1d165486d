"""Percentiles and exceedance probabilities of the per-run summaries."""

import math

import numpy as np
import pandas as pd

from ..physical import FLAG_NAMES

PERCENTILES = (1, 5, 25, 50, 75, 95, 99)
"""Percentiles (%) reported for every summary column."""

SUMMARY_COLUMNS = (
    "peak_pitch_deg",
    "peak_roll_deg",
    "peak_B1_m",
    "peak_A1_m",
    "min_tension_N",
    "final_pitch_deg",
    "final_roll_deg",
    "final_B1_m",
    "last_orbit_peak_pitch_deg",
    "final_length_m",
    "final_speed_m_per_s",
    "num_steps",
)

# Two-sided 95 % normal quantile, for Wilson score intervals.
_Z95 = 1.959963984540054


def wilson_interval(successes: int, trials: int) -> tuple[float, float]:
    """95 % Wilson score interval of a binomial proportion (Wilson 1927).

    Unlike the normal approximation it stays inside [0, 1] and is sensible at 0 or n
    exceedances, which is where small studies of rare events sit.
    """
    if trials == 0:
        return math.nan, math.nan
    p = successes / trials
    z2 = _Z95**2
    centre = (p + z2 / (2 * trials)) / (1 + z2 / trials)
    half = _Z95 * math.sqrt(p * (1 - p) / trials + z2 / (4 * trials**2)) / (1 + z2 / trials)
    return max(0.0, centre - half), min(1.0, centre + half)


def percentile_table(summary: pd.DataFrame) -> pd.DataFrame:
    """One row per summary column: count, mean, std, min, percentiles, max.

    Over the runs that succeeded (a failed run's peaks cover only the time it reached).
    """
    good = summary[usable(summary)]
    rows = []
    for column in SUMMARY_COLUMNS:
        if column not in good:
            continue
        values = good[column].to_numpy(dtype=float)
        values = values[np.isfinite(values)]
        row = {"quantity": column, "count": len(values)}
        if len(values):
            row.update(mean=values.mean(), std=values.std(ddof=1) if len(values) > 1 else 0.0)
            row["min"] = values.min()
            for q, value in zip(PERCENTILES, np.percentile(values, PERCENTILES)):
                row[f"p{q}"] = value
            row["max"] = values.max()
        rows.append(row)
    return pd.DataFrame(rows)


def exceedance_table(summary: pd.DataFrame, thresholds: dict) -> pd.DataFrame:
    """$P(X > x)$ for each column and threshold, with a 95 % Wilson interval.

    For `min_tension_N` the event is $X < x$ (tension falling below a floor).
    """
    good = summary[usable(summary)]
    rows = []
    for column, values in thresholds.items():
        if column not in good:
            raise ValueError(
                f"statistics.thresholds names {column!r}, which is not a summary column; "
                f"use one of {', '.join(SUMMARY_COLUMNS)}."
            )
        data = good[column].to_numpy(dtype=float)
        below = column == "min_tension_N"
        for threshold in values:
            hits = int(np.sum(data < threshold) if below else np.sum(data > threshold))
            low, high = wilson_interval(hits, len(data))
            rows.append(
                {
                    "quantity": column,
                    "event": f"{'<' if below else '>'} {threshold:g}",
                    "threshold": float(threshold),
                    "count": hits,
                    "runs": len(data),
                    "probability": hits / len(data) if len(data) else math.nan,
                    "wilson95_low": low,
                    "wilson95_high": high,
                }
            )
    return pd.DataFrame(rows)


def usable(summary: pd.DataFrame) -> pd.Series:
    """The runs the statistics cover: solved to the end and physically possible.

    A run flagged by `jaxtether.physical` (column `physical` false: ground impact,
    compression without `tension_only`, excess strain or tumbling) describes nothing
    real, so its numbers are kept in the summary but enter no percentile, exceedance or
    plot. Studies stored before the column existed count every successful run.
    """
    good = summary["succeeded"].astype(bool)
    if "physical" in summary:
        good = good & summary["physical"].fillna(True).astype(bool)
    return good


def outcome_counts(summary: pd.DataFrame) -> dict:
    """Runs, successes, physically impossible runs, failures by solver result, slack runs.

    `not_physical_by_flag` counts, for each flag of `jaxtether.physical.FLAG_NAMES` that
    the summary holds, the runs that raised it (a run can raise several).
    """
    not_physical = 0
    if "physical" in summary:
        not_physical = int((~summary["physical"].fillna(True).astype(bool)).sum())
    by_flag = {
        name: int(summary[name].fillna(False).astype(bool).sum())
        for name in FLAG_NAMES
        if name in summary
    }
    return {
        "runs": int(len(summary)),
        "succeeded": int(summary["succeeded"].sum()),
        "not_physical": not_physical,
        "not_physical_by_flag": by_flag,
        "in_statistics": int(usable(summary).sum()),
        "results": {k: int(v) for k, v in summary["result"].value_counts().items()},
        "slack": int(summary["slack"].sum()),
        "slack_fraction": float(summary["slack"].mean()) if len(summary) else math.nan,
    }


def fan_bands(traces: pd.DataFrame, succeeded_runs, column: str, percentiles=(5, 25, 50, 75, 95)):
    """Percentiles over runs of a trace `column` at each trace point.

    **Returns:** `(orbits, bands)` with `bands` of shape `(len(percentiles), points)`.
    """
    kept = traces[traces["run"].isin(set(succeeded_runs))]
    table = kept.pivot(index="point", columns="run", values=column).sort_index()
    orbits = kept.groupby("point")["orbits"].first().sort_index().to_numpy()
    return orbits, np.percentile(table.to_numpy(dtype=float), percentiles, axis=1)


def success_table(summary: pd.DataFrame, success) -> dict:
    """The fraction of runs that succeed, with its 95 % Wilson interval.

    A run succeeds when the solver finished it, it is physically possible (`usable`) and
    every bound of `success` holds: `column <= bound` for each of `success["upper"]`,
    `column >= bound` for each of `success["lower"]` (NaN fails). Over **all** runs: a
    run that failed or was flagged counts as a failure, not as missing.

    **Returns:** `{"runs", "successes", "probability", "wilson95_low", "wilson95_high",
    "failures"}`, `failures` holding, per bound, the runs that broke it (a run can break
    several), and `"solver_or_physical"` for the runs outside `usable`.
    """
    ok = usable(summary).to_numpy()
    failures = {"solver_or_physical": int((~ok).sum())}
    for side, bounds in success.items():
        for column, bound in bounds.items():
            values = summary[column].to_numpy(dtype=float)
            with np.errstate(invalid="ignore"):
                holds = values <= bound if side == "upper" else values >= bound
            holds &= np.isfinite(values)
            failures[f"{column} {'<=' if side == 'upper' else '>='} {bound:g}"] = int(
                (~holds).sum()
            )
            ok = ok & holds
    runs = len(summary)
    successes = int(ok.sum())
    low, high = wilson_interval(successes, runs)
    return {
        "runs": runs,
        "successes": successes,
        "probability": successes / runs if runs else math.nan,
        "wilson95_low": low,
        "wilson95_high": high,
        "failures": failures,
    }
