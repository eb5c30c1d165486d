"""Monte Carlo studies: uncertain inputs, batched runs, resumable storage, statistics.

The public names are imported on first use (module `__getattr__`), so that the command
line can build its parser from `jaxtether.montecarlo.command` without the batched
runner, pandas and pyarrow.
"""

import importlib
from typing import TYPE_CHECKING

_EXPORTS = {
    "MonteCarloConfig": ".config",
    "config_from_dict": ".config",
    "load_config": ".config",
    "AbstractDistribution": ".distributions",
    "LogNormal": ".distributions",
    "Normal": ".distributions",
    "Truncated": ".distributions",
    "Uniform": ".distributions",
    "write_report": ".report",
    "known_parameters": ".sampling",
    "sample": ".sampling",
    "run_montecarlo": ".study",
}
__all__ = sorted([*_EXPORTS, "main"])


def __getattr__(name: str):
    if name not in _EXPORTS:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    value = getattr(importlib.import_module(_EXPORTS[name], __name__), name)
    globals()[name] = value
    return value


def __dir__():
    return sorted([*globals(), *__all__])


def main(argv=None) -> int:
    """`jaxtether montecarlo CONFIG --out DIR [...]` (see `jaxtether.montecarlo.command`)."""
    from .command import main as command_main

    return command_main(argv)


if TYPE_CHECKING:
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
