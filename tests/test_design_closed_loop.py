"""Feedback-gain design: `jaxtether optimise` tuning a `TrackingLaw` through the simulation.

One small closed-loop retrieval written here (3 km -> 2 km in 900 s on an eccentric
inclined orbit, N = 2, rate control with reel limits), designed from the command line
and the optimum replayed with `jaxtether run DIR/optimised.toml`; the value and
gradient of the closed-loop objective (tuned gains and the reference's coefficients,
the final-speed terms, the closed-loop reel-speed and acceleration limits) checked
against central differences.
"""

import json
import tomllib

import jax.numpy as jnp
import numpy as np
import pytest
from helpers import replay_design

from jaxtether.cli import main
from jaxtether.io.safety import verify_digests
from jaxtether.optimise import config as design_config
from jaxtether.optimise import objective_value, value_and_grad

pytestmark = pytest.mark.xdist_group("design_closed_loop")

MISSION = """
[system]
num_modes = 2

[orbit]
perigee_altitude_km = 220.0
eccentricity = 0.01
inclination_deg = 28.5

[law]
type = "tracking"
reference = "chebyshev_rate"
initial_length_km = 3.0
final_length_km = 2.0
deadline_s = 900.0
coefficients = [0.0]
end_order = 2
start_order = 2
length_gain = 4.0
rate_gain = 3.0
pitch_rate_gain = 0.5
roll_gain = 2.0

[reel]
max_speed_m_per_s = 30.0

[initial_state]
pitch_deg = 3.0
roll_deg = 2.0

[simulation]
duration_s = 1000.0
num_saves = 101

[output]
name = "mine"
"""

DESIGN = """
mission = "mine.toml"

[design]
num_saves = 101
rtol = 1e-8

[verify]
num_modes = 2
rtol = 1e-9

[law]
family = "tracking_gains"

[objective]
peak_pitch = 1.0
peak_roll = 1.0
final_speed = 1.0
terminal_libration = 0.1

[constraints]
max_reel_speed_m_per_s = 5.0
final_speed_m_per_s = 1.0

[optimiser]
iterations = 2
"""

TUNED = ("length_gain", "rate_gain", "pitch_rate_gain", "roll_gain")


@pytest.fixture(scope="module")
def design(tmp_path_factory):
    folder = tmp_path_factory.mktemp("closed_loop_design")
    (folder / "mine.toml").write_text(MISSION)
    (folder / "design.toml").write_text(DESIGN)
    out = folder / "out"
    status = main(["optimise", str(folder / "design.toml"), "--out", str(out)])
    return folder, out, status


def test_gain_design_writes_the_tuned_gains_as_a_mission(design):
    folder, out, status = design
    assert status == 0
    summary = json.loads((out / "summary.json").read_text())
    assert verify_digests(summary["files"], out) == []
    assert summary["law_family"] == "TrackingGainsParametrisation"
    # The default tuned gains are the mission's positive ones (pitch_gain is 0 there).
    law = tomllib.loads((out / "optimised.toml").read_text())["law"]
    gains = np.exp(np.asarray(summary["parameters"]))
    # The file holds XLA's exp(z) written by Python's float repr (exact); NumPy's exp
    # here may differ from XLA's in the last bit: 2 ulp.
    np.testing.assert_allclose([law[name] for name in TUNED], gains, rtol=4.5e-16, atol=0)
    assert law["pitch_gain"] == 0.0
    # The rest of the law is the mission's: the reference and the untuned gains.
    mission_law = tomllib.loads(MISSION)["law"]
    for key in ("reference", "initial_length_km", "final_length_km", "deadline_s"):
        assert law[key] == mission_law[key], key
    assert law["coefficients"] == mission_law["coefficients"]
    # Armijo steps only: the objective never rises, and the two accepted steps moved.
    history = [json.loads(line) for line in (out / "history.jsonl").read_text().splitlines()]
    values = [record["value"] for record in history]
    assert all(b <= a for a, b in zip(values, values[1:])), values
    assert values[-1] < values[0], values
    # The closed-loop outcome reads the state's rate: the final speed is |L'(T)|, and
    # the reel-speed maximum is at least it.
    for side in ("start", "optimised"):
        numbers = summary[side]
        assert 0.0 <= numbers["final_speed_m_s"] <= numbers["max_reel_speed_m_s"], numbers


def test_replaying_the_tuned_gains_gives_the_verified_trajectory(design):
    folder, out, status = design
    assert status == 0
    summary, table = replay_design(out, folder / "replay")
    # The CSV holds 10 significant digits.
    np.testing.assert_allclose(
        table["length_m"][-1], summary["optimised"]["final_length_m"], rtol=1e-9
    )
    np.testing.assert_allclose(
        np.abs(table["pitch_deg"]).max(), summary["optimised"]["peak_pitch_deg"], rtol=1e-9
    )


def test_closed_loop_design_gradient_against_central_differences(tmp_path):
    # Forward-mode derivatives through the closed-loop solve, against central
    # differences of the same objective (h = 1e-4 in each z: gains change by 0.01 %).
    # At rtol = atol = 1e-10 the truncation error O(h^2 J''') and the solver's
    # step-selection noise (~1e-10 J / h) are both below 1e-6 relative, so 1e-6 on a
    # derivative of O(1-100) separates a correct derivative from a wrong term (any
    # missing piece of the chain shows at 1e-2 or more).
    (tmp_path / "mine.toml").write_text(
        MISSION.replace("duration_s = 1000.0", "duration_s = 600.0")
    )
    raw = dict(
        mission="mine.toml",
        design=dict(num_saves=31, rtol=1e-10),
        law=dict(family="tracking_gains", tune_reference=True),
        objective=dict(
            peak_pitch=1.0,
            peak_roll=1.0,
            roll_mean_square=0.1,
            final_speed=1.0,
            terminal_libration=0.1,
        ),
        # Bounds that bind (violations > 0), so that their gradients are in the sum.
        constraints=dict(
            max_reel_speed_m_per_s=1.0,
            max_reel_acceleration_m_per_s2=0.002,
            final_speed_m_per_s=0.2,
            final_length_tolerance=0.0,
        ),
    )
    config = design_config.build(raw, tmp_path / "design.toml")
    problem, start = config.problem, config.start
    assert start.shape == (5,)  # four gains and the reference's one coefficient
    value, gradient, details = value_and_grad(problem, start)
    for name, violation in details["violations"].items():
        assert float(violation) > 0, (name, float(violation))
    step = 1e-4
    for index in range(start.shape[0]):
        shift = jnp.zeros_like(start).at[index].set(step)
        up = float(objective_value(problem, start + shift)[0])
        down = float(objective_value(problem, start - shift)[0])
        central = (up - down) / (2 * step)
        np.testing.assert_allclose(float(gradient[index]), central, rtol=1e-6, atol=1e-8)


@pytest.mark.parametrize(
    ("law", "message"),
    [
        (dict(family="chebyshev_rate"), "use family = 'tracking_gains'"),
        (dict(gains=["length_gain", "spring_gain"]), "law.gains"),
        (dict(gains=["pitch_gain"]), "pitch_gain = 0.0"),
        (dict(deadline_s=800.0), "law.deadline_s: not for family = 'tracking_gains'"),
        (dict(tune_reference="yes"), "law.tune_reference"),
    ],
)
def test_bad_gain_design_configs_are_refused_naming_the_key(tmp_path, law, message):
    (tmp_path / "mine.toml").write_text(MISSION)
    raw = dict(mission="mine.toml", law=law, objective=dict(peak_pitch=1.0))
    with pytest.raises(design_config.ConfigError, match=message.replace("(", r"\(")):
        design_config.build(raw, tmp_path / "design.toml")


def test_tracking_gains_need_a_feedback_mission(tmp_path):
    prescribed = MISSION.split("[law]")[0] + (
        '[law]\ntype = "uniform"\ninitial_length_km = 1.0\nrate_per_s = 1e-3\n'
        "final_length_km = 2.0\n\n[simulation]" + MISSION.split("[simulation]")[1]
    )
    (tmp_path / "mine.toml").write_text(prescribed)
    raw = dict(mission="mine.toml", law=dict(family="tracking_gains"))
    with pytest.raises(design_config.ConfigError, match="needs a mission with a feedback law"):
        design_config.build(raw, tmp_path / "design.toml")
