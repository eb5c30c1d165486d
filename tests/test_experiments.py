"""Every shipped experiment file is read by the command that runs it, without error.

The files under `experiments/` are what the docs tell a user to run; a renamed key or a
moved mission would otherwise surface only when someone runs them. Mission files are
validated against the schema (no simulation); Monte Carlo and design configs are built
as their commands build them (which resolves and builds their missions).
"""

import pathlib
import tomllib

import pytest

from jaxtether.io.mission import validate
from jaxtether.montecarlo.config import load_config
from jaxtether.optimise import config as design_config

EXPERIMENTS = pathlib.Path(__file__).resolve().parent.parent / "experiments"
FILES = sorted(EXPERIMENTS.glob("*.toml"))
# Configs whose missions start at the static equilibrium of a closed-loop or damped
# retrieval: building them compiles that Newton solve twice (the mission's N and the
# study's), 50-85 s each on two cores; marked slow. Their mission files are validated in
# the default run (the mission entries of the same test).
SLOW = {
    "montecarlo_retrieval_closed_loop.toml",
    "montecarlo_retrieval_damped.toml",
    "optimise_retrieval_gains.toml",
}


def _kind(data: dict) -> str:
    if "mission" not in data:
        return "mission"
    return "montecarlo" if "study" in data else "optimise"


def test_the_experiments_folder_holds_each_kind():
    # Guards the glob: an empty or moved folder would make the test below vacuous.
    kinds = {_kind(tomllib.loads(path.read_text())) for path in FILES}
    assert kinds == {"mission", "montecarlo", "optimise"}, kinds


@pytest.mark.parametrize(
    "path",
    [pytest.param(path, marks=pytest.mark.slow) if path.name in SLOW else path for path in FILES],
    ids=[path.name for path in FILES],
)
def test_shipped_experiment_file_is_read_by_its_command(path):
    # Each reader raises (MissionError, ValueError, ConfigError) naming the bad key.
    data = tomllib.loads(path.read_text())
    kind = _kind(data)
    if kind == "mission":
        validate(data)
    elif kind == "montecarlo":
        load_config(path)
    else:
        design_config.build(design_config.load(path), path)
