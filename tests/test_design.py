"""A whole design run from the command line, on a user's own mission file.

One small mission written here (an eccentric inclined orbit, N = 2), designed with
`jaxtether optimise`, and the optimum replayed with `jaxtether run DIR/optimised.toml`.
It compiles one value-and-gradient and two forward solves. The same mission with drag in
a rotating atmosphere and a Pareto front (three and a half minutes on two cores, most of
it compiling the drag forces), and the same mission designed for the worst of two sampled
systems, are marked slow.
"""

import json

import numpy as np
import pytest
from helpers import replay_design

from jaxtether.cli import main
from jaxtether.io.safety import verify_digests

# The module's fixtures are computed once: its tests share one pytest-xdist worker
# (`--dist loadgroup`, pyproject.toml).
pytestmark = pytest.mark.xdist_group("design")

MISSION = """
[system]
num_modes = 2

[orbit]
perigee_altitude_km = 220.0
eccentricity = 0.01
inclination_deg = 28.5
argument_of_perigee_deg = 30.0

[law]
type = "combination"
initial_length_km = 1.0
rate_per_s = 1e-3
first_switch_length_km = 1.3
second_switch_length_km = 2.0

{atmosphere}[initial_state]
pitch_deg = 1.0
roll_deg = 0.5

[simulation]
duration_s = 600.0
num_saves = 61

[output]
name = "mine"
"""

DESIGN = """
mission = "mine.toml"

[design]
num_saves = 61
rtol = 1e-8

[verify]
num_modes = 2
rtol = 1e-9

[law]
family = "chebyshev_rate"
final_length_km = 1.6
deadline_s = 500.0
num_coefficients = 2

[objective]
peak_pitch = 1.0
peak_roll = 1.0
peak_b1 = 0.05

[constraints]
peak_b1_m = 1.0
max_reel_speed_m_per_s = 10.0

{front}[optimiser]
iterations = 2
"""

SUMMARY_KEYS = {
    "peak_pitch_deg",
    "peak_roll_deg",
    "peak_b1_m",
    "last_orbit_pitch_deg",
    "last_orbit_b1_amplitude_m",
    "final_length_m",
    "t99_s",
    "max_reel_speed_m_s",
    "min_tension_N",
}


DRAG = """[atmosphere]
model = "exponential_fit"

"""

FRONT = """[front]
peak_b1_m = [0.5]
iterations = 1

"""

# Two sampled systems and initial states: the robust objective and its statistics.
ROBUST = """[robust]
num_samples = 2
seed = 3
statistic = "worst"

[robust.uncertain.subsatellite_mass_kg]
distribution = "uniform"
low = 140.0
high = 160.0

[robust.uncertain.pitch_deg]
distribution = "normal"
mean = 1.0
std = 1.0

"""


@pytest.fixture(
    scope="module",
    # The robust design (four minutes on two cores: a vmapped value-and-gradient of its
    # own) is slow; its gradient stays in the default run
    # (tests/test_optimise.py::test_robust_gradient_matches_central_differences).
    params=[
        "vacuum",
        pytest.param("robust", marks=pytest.mark.slow),
        pytest.param("drag_and_front", marks=pytest.mark.slow),
    ],
)
def design(tmp_path_factory, request):
    folder = tmp_path_factory.mktemp("design")
    extended = request.param == "drag_and_front"
    extra = {"vacuum": "", "robust": ROBUST, "drag_and_front": FRONT}[request.param]
    (folder / "mine.toml").write_text(MISSION.format(atmosphere=DRAG if extended else ""))
    (folder / "design.toml").write_text(DESIGN.format(front=extra))
    out = folder / "out"
    status = main(["optimise", str(folder / "design.toml"), "--out", str(out)])
    return folder, out, status


def test_design_writes_a_complete_verified_summary(design):
    folder, out, status = design
    assert status == 0
    summary = json.loads((out / "summary.json").read_text())
    for side in ("start", "optimised"):
        assert SUMMARY_KEYS <= set(summary[side]), f"{side}: {sorted(summary[side])}"
    # The summary, written last, names every file of the set with its SHA-256.
    assert verify_digests(summary["files"], out) == []
    expected = {"optimised.toml", "optimised.csv", "optimised.nc", "before_after.png"}
    if (folder / "design.toml").read_text().count("[front]"):
        expected |= {"front.csv", "front.png"}
    assert expected <= set(summary["files"])
    # The designed law reaches 1.6 km exactly at 500 s (by construction) and stays.
    np.testing.assert_allclose(summary["optimised"]["final_length_m"], 1.6e3, rtol=1e-12)
    if "[robust]" in (folder / "design.toml").read_text():
        # Both laws over the same two samples at the verification fidelity: every
        # sample solved, and the worst case is the larger member, so not below the mean.
        for side in ("start", "optimised"):
            robust = summary["robust"][side]
            assert robust["succeeded"] == 2, robust
            for key in ("peak_pitch_deg", "peak_b1_m", "last_orbit_pitch_deg"):
                assert robust[key]["worst"] >= robust[key]["mean"] > 0.0, (side, key, robust)
        # The samples differ (initial pitch 1 +- 1 deg): the worst case is not the mean.
        start = summary["robust"]["start"]["peak_pitch_deg"]
        assert start["worst"] > start["mean"] + 1e-3, start
    # The line search accepts only decreases: the history's objective never rises.
    values = [
        json.loads(line)["value"] for line in (out / "history.jsonl").read_text().splitlines()
    ]
    assert all(b <= a for a, b in zip(values, values[1:])), values


# The replay reads only optimised.toml, the same for a robust design: not repeated for it.
@pytest.mark.parametrize(
    "design",
    ["vacuum", pytest.param("drag_and_front", marks=pytest.mark.slow)],
    indirect=True,
)
def test_replaying_the_optimum_gives_the_verified_trajectory(design):
    folder, out, status = design
    assert status == 0
    summary, table = replay_design(out, folder / "replay")
    # The CSV holds 10 significant digits.
    np.testing.assert_allclose(
        np.abs(table["pitch_deg"]).max(), summary["optimised"]["peak_pitch_deg"], rtol=1e-9
    )
    np.testing.assert_allclose(
        np.abs(table["roll_deg"]).max(), summary["optimised"]["peak_roll_deg"], rtol=1e-9
    )
