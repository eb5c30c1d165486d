"""Write a study's statistics and plots next to its results."""

import json
import pathlib

from .config import MonteCarloConfig
from .plots import fan_chart, histograms
from .statistics import exceedance_table, outcome_counts, percentile_table
from .storage import ResultStore


def write_report(config: MonteCarloConfig, out) -> dict:
    """Write `statistics.json`, `percentiles.csv`, `exceedance.csv`, `fan_chart.png`
    and `histograms.png` under `out` from its stored chunks.

    **Returns:** the content of `statistics.json`.
    """
    out = pathlib.Path(out)
    store = ResultStore(out, config)
    summary = store.read_summary()
    percentiles = percentile_table(summary)
    exceedance = exceedance_table(summary, dict(config.thresholds))
    percentiles.to_csv(out / "percentiles.csv", index=False)
    exceedance.to_csv(out / "exceedance.csv", index=False)
    statistics = {
        "config": config.to_dict(),
        "outcomes": outcome_counts(summary),
        "percentiles": percentiles.to_dict(orient="records"),
        "exceedance": exceedance.to_dict(orient="records"),
    }
    (out / "statistics.json").write_text(json.dumps(statistics, indent=2, default=float))
    title = config.title
    if summary["succeeded"].any():
        fan_chart(summary, store.read_traces(), out / "fan_chart.png", title=title)
        histograms(summary, out / "histograms.png", title=title)
    return statistics
