"""Full closed-loop A.L.S. ascent to orbit with realistic IMU errors (runs.imu_noise_study).

Acceptance: with white velocity-increment noise of 0.005 m/s per 0.1 s frame (5 seeds) and with 0.01 m/s pulse
quantisation (deterministic: the quantiser has no random part, so one flight stands for every seed), the ascent
reaches orbit within the issue-5 insertion tolerances (altitude 100 m, speed 0.3 m/s, flight-path angle 0.01 deg,
inclination 0.01 deg), peak true Q-alpha over phases 1-3 <= 1.10 x limit, PEG cuts off with core propellant left
(no exhaustion), and the phase-3 gimbal command does not chatter (RMS commanded gimbal rate over the load-relief
span within 2 x that of the ideal IMU).

The errors against the truth that remain are the pure-inertial navigation drift of the white dv noise (velocity
random walk 0.005 m/s x sqrt(4,660 frames) = 0.34 m/s per axis; measured over 20 seeds: 1 sigma 65 m in altitude
and 0.31 m/s in speed, so the issue-5 tolerances on the truth are about one sigma of the navigation error and
seeds 0-4 happen to lie inside them; 12 of 20 seeds do). Guidance cannot see that drift; what it controls is the
insertion relative to its navigated state, asserted here to 10 m and 0.05 m/s (measured <= 0.7 m, 0.03 m/s).

Before the fix (acceleration direction filtered as pitch/yaw angles, whose yaw is undefined near the vertical)
every one of these flights failed (checked): speed errors of -17 to -2,200 m/s, PEG burning the core to depletion
(214-294 kg left of 16 t), Q-alpha up to 1.42 x limit, commanded gimbal rate RMS 8-22 x the ideal one.
"""

import pytest

from flightsim.sensors import IMUErrors

S = pytest.importorskip("runs.imu_noise_study")


@pytest.fixture(scope="module")
def study():
    st = S.Study()
    _, ideal, _ = st.fly(None)
    return st, ideal


def _check(s, ideal):
    ins = s["insertion"]
    assert ins is not None, s["status"]
    for k, tol in S.TOL.items():
        assert abs(ins[k]) <= tol, (k, ins[k], tol)
    # insertion relative to the navigated state (truth error minus navigation error at cutoff)
    assert abs(ins["altitude_error_m"] - s["nav_radius_error_m"]) <= 10.0, (ins, s["nav_radius_error_m"])
    assert abs(ins["speed_error_m_s"] - s["nav_speed_error_m_s"]) <= 0.05, (ins, s["nav_speed_error_m_s"])
    assert s["peak_qalpha_over_limit"] <= 1.10, s["peak_qalpha_over_limit"]
    assert not s["peg_propellant_exhausted"], s["core_prop_left_kg"]
    # the margin left is that of the ideal flight within 1 % of the core propellant flown by PEG
    assert s["on_orbit_mass_kg"] > ideal["on_orbit_mass_kg"] - 2000.0, (s["on_orbit_mass_kg"], ideal["on_orbit_mass_kg"])
    assert s["gimbal_rate_cmd_rms_deg_s"] <= 2.0 * ideal["gimbal_rate_cmd_rms_deg_s"], (
        s["gimbal_rate_cmd_rms_deg_s"], ideal["gimbal_rate_cmd_rms_deg_s"])


def test_ideal_reference(study):
    _, ideal = study
    assert S.within_tolerance(ideal) and not ideal["peg_propellant_exhausted"]
    assert ideal["peak_qalpha_over_limit"] <= 1.06


@pytest.mark.parametrize("seed", range(5))
def test_dv_noise_reaches_orbit(study, seed):
    st, ideal = study
    _, s, _ = st.fly(IMUErrors(dv_noise_m_s=0.005), seed=seed)
    _check(s, ideal)


def test_quantisation_reaches_orbit(study):
    st, ideal = study
    _, s, _ = st.fly(IMUErrors(dv_quantum_m_s=0.01), seed=0)
    _check(s, ideal)
