"""Exports of simulation results and mission files."""

from .datasets import to_dataframe as to_dataframe
from .datasets import to_dataset as to_dataset
from .datasets import write_netcdf as write_netcdf
from .mission import Mission as Mission
from .mission import MissionError as MissionError
from .mission import dumps_mission as dumps_mission
from .mission import load_mission as load_mission
from .mission import loads_mission as loads_mission
from .mission import resolve_mission as resolve_mission
from .mission import save_mission as save_mission
from .mission import shipped_mission as shipped_mission
from .mission import shipped_names as shipped_names
from .mission import with_num_modes as with_num_modes
from .mission import with_overrides as with_overrides
from .tables import extrema as extrema
from .tables import write_csv as write_csv
from .tables import write_summary as write_summary
