"""Exports of simulation results: CSV series and JSON summaries."""

from .tables import extrema as extrema
from .tables import write_csv as write_csv
from .tables import write_summary as write_summary
