"""The launch azimuth (``runs.studies.launch_azimuth``): the mission's heading is the maximum of the closed-loop 6DOF's
on-orbit mass, and flying another heading keeps the target orbit.

Due south from Vandenberg (180 deg) the Earth's eastward 381 m/s carries the early inertial path east of the plane
of the 87.7 deg target orbit; PEG then yaws 15 deg at engagement to turn the velocity into it (measured with the
calibrated budget and the flight performance reserve: 880 kg less on orbit, 156,347 against 157,226 kg, and a
12.3 deg sideslip step; 156,818 against 157,686 kg without the reserve). The mission's 186.20 deg is the maximum
found by Brent's method to 0.05 deg. The mass is smooth in the heading (about 23 kg/deg^2: 157,080 / 157,226 /
157,081 kg at 183.7 / 186.2 / 188.7 deg, with the reserve), so 2.5 deg either side costs about 145 kg:
a bound of 50 kg catches an optimum moved by more than ~1.3 deg, and it is far above the flight's own noise
(cutoff interpolated inside the step: masses agree to < 1 kg between azimuths 0.03 deg apart).
"""

import math

import pytest

from flightsim.constants import DEG


@pytest.fixture(scope="module")
def sweep():
    from runs.wiring.ascent import AscentSetup, fly
    from vehicles import load_mission
    mis = load_mission("als")
    az = mis.azimuth_rad / DEG
    out = {}
    for d in (-2.5, 0.0, 2.5):
        out[d] = fly(AscentSetup(azimuth_deg=az + d)).summary
    out["south"] = fly(AscentSetup(azimuth_deg=180.0)).summary
    return mis, out


def test_mission_azimuth_is_the_mass_maximum(sweep):
    mis, out = sweep
    for d in (-2.5, 2.5):
        assert out[d]["reached_orbit"]
        assert out[0.0]["on_orbit_mass_kg"] - out[d]["on_orbit_mass_kg"] > 50.0
    assert out[0.0]["on_orbit_mass_kg"] - out["south"]["on_orbit_mass_kg"] > 500.0


def test_other_headings_fly_to_the_same_orbit(sweep):
    mis, out = sweep
    for k, s in out.items():
        assert s["insertion_ok"], k
        assert abs(s["insertion"]["inclination_error_deg"]) < 0.01, k
        assert abs(s["final_orbit"]["inclination_deg"] - mis.inclination_rad / DEG) < 0.01, k
    # the cross-plane turn due south (a 15 deg yaw at PEG engagement, 12.3 deg of sideslip at Q = 166 Pa with PEG's
    # direction as it came) is held near the relative wind while the air loads the vehicle and phased in as Q falls
    # (gnc.control.attitude.peg_sideslip_limit_s): the sideslip stays within issue 17's 3 deg at every heading
    for k, s in out.items():
        assert s["max_sideslip_after_peg_deg"] <= 3.0, k


def test_cross_plane_speed_of_a_flight_in_the_plane():
    """cross_plane_speed against its definition: zero for a velocity in the plane through the position."""
    import numpy as np
    from gnc.guidance.peg import plane_normal_through
    from runs.studies.launch_azimuth import cross_plane_speed

    class R:
        t = np.array([0.0, 1.0])
        def __init__(self, r, v):
            self.d = {"rx_m": r[0], "ry_m": r[1], "rz_m": r[2], "vx_m_s": v[0], "vy_m_s": v[1], "vz_m_s": v[2]}
        def __getitem__(self, k):
            return np.full((1, 2), self.d[k])

    class O:
        pass
    i = 87.7 * DEG
    r = 6.5e6 * np.array([math.cos(30 * DEG), 0.0, math.sin(30 * DEG)])
    n = plane_normal_through(r, i, ascending=False)
    t = np.cross(n, r / np.linalg.norm(r))                     # in-plane, horizontal
    v = -2500.0 * t if (-2500.0 * t)[2] < 0 else 2500.0 * t     # going south (descending pass)
    o = O(); o.result = R(r, v); o.summary = {"peg_engaged_s": 1.0}
    assert cross_plane_speed(o, i) == pytest.approx(0.0, abs=1e-9)
    o.result = R(r, v + 40.0 * n)
    assert cross_plane_speed(o, i) == pytest.approx(40.0, abs=1e-9)
