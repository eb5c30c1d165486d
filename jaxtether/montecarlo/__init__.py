"""Monte Carlo studies: uncertain inputs, batched runs, resumable storage, statistics."""

from .config import MonteCarloConfig as MonteCarloConfig
from .config import config_from_dict as config_from_dict
from .config import load_config as load_config
from .distributions import AbstractDistribution as AbstractDistribution
from .distributions import LogNormal as LogNormal
from .distributions import Normal as Normal
from .distributions import Truncated as Truncated
from .distributions import Uniform as Uniform
from .report import write_report as write_report
from .sampling import known_parameters as known_parameters
from .sampling import sample as sample
from .study import run_montecarlo as run_montecarlo


def main(argv=None) -> int:
    """`jaxtether montecarlo CONFIG --out DIR [...]` (see `jaxtether.montecarlo.command`)."""
    # Imported here so that `python -m jaxtether.montecarlo.command` does not find the
    # module already imported by the package.
    from .command import main as command_main

    return command_main(argv)
