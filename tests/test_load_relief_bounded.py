"""Bounded load relief and sideslip relief (issue 17.4): the laws against their closed forms, the yaw channel's
relief against the geometry, and the strong-headwind flight that the unbounded relief dives in."""

import math

import numpy as np
import pytest

from flightsim.constants import DEG, PSF_DEG
from gnc.fsw import messages as MSG
from gnc.control import attitude as C
from gnc.guidance import atmospheric as A


def test_relief_weight_is_zero_below_e1_one_above_e2_and_linear_between():
    e1, e2 = 5 * DEG, 15 * DEG
    assert A.relief_weight_s(0.0, e1, e2) == 0.0
    assert A.relief_weight_s(-e1, e1, e2) == 0.0
    assert A.relief_weight_s(10 * DEG, e1, e2) == pytest.approx(0.5, abs=1e-15)
    assert A.relief_weight_s(-12.5 * DEG, e1, e2) == pytest.approx(0.75, abs=1e-15)
    assert A.relief_weight_s(40 * DEG, e1, e2) == 1.0
    assert A.relief_weight_s(1.0, math.inf, math.inf) == 0.0          # unbounded relief: never fades
    assert A.relief_weight_s(6 * DEG, e1, e1) == 1.0                  # a step at e1


def test_bounded_limit_runs_from_the_design_limit_to_the_ceiling():
    qa, ceil = 2750 * PSF_DEG, 3300 * PSF_DEG
    e1, e2 = 5 * DEG, 15 * DEG
    assert A.bounded_qalpha_limit_s(qa, ceil, 2 * DEG, e1, e2) == qa
    assert A.bounded_qalpha_limit_s(qa, ceil, 10 * DEG, e1, e2) == pytest.approx(0.5 * (qa + ceil), rel=1e-15)
    assert A.bounded_qalpha_limit_s(qa, ceil, 30 * DEG, e1, e2) == pytest.approx(ceil, rel=1e-15)
    assert A.bounded_qalpha_limit_s(qa, 0.5 * qa, 30 * DEG, e1, e2) == qa     # a ceiling below never lowers it


def test_sideslip_limit_completes_the_circle():
    lim = 4 * DEG
    for a in (0.0, 1 * DEG, -3 * DEG, 3.999 * DEG):
        b = A.sideslip_limit_s(a, lim)
        assert math.hypot(a, b) == pytest.approx(lim, rel=1e-12)
    assert A.sideslip_limit_s(5 * DEG, lim) == 0.0


def test_sideslip_estimate_of_a_yawed_body():
    """Body yawed by psi from the air-relative velocity (level, wind-free): v_B = (V cos psi, -V sin psi, 0), so
    beta = -psi exactly; a cross-wind W across a velocity V along north gives beta = atan(W / V) for the body along
    north (sign: the air comes from the right, v_air,y = -W... here the wind blows towards east, so the body sees
    the air moving to the west relative to it, v_y = -W / |v|)."""
    for psi in (-10 * DEG, 3 * DEG, 25 * DEG):
        c, s = math.cos(psi), math.sin(psi)
        CBN = np.array([[c, s, 0.0], [-s, c, 0.0], [0.0, 0.0, 1.0]])
        assert A.sideslip_s(CBN, np.array([300.0, 0.0, 0.0]), np.zeros(3)) == pytest.approx(-psi, abs=1e-14)
    b = A.sideslip_s(np.eye(3), np.array([400.0, 0.0, 0.0]), np.array([0.0, 60.0, 0.0]))
    assert b == pytest.approx(math.asin(-60.0 / math.hypot(400.0, 60.0)), abs=1e-14)


def _attitude_case(beta_hat, beta_lim, e_yaw_of_attitude):
    """(Attitude errors with the sideslip relief flagged, the azimuth-hold errors without it) for the body yawed by
    e_yaw_of_attitude about its z axis from the commanded attitude."""
    az, thc = 30 * DEG, 70 * DEG
    nav, onb, cmd = (MSG.record(d) for d in (MSG.NAV, MSG.ONBOARD, MSG.CMD))
    ca, sa, ct, st = math.cos(az), math.sin(az), math.cos(thc), math.sin(thc)
    K = np.array([[ct * ca, ct * sa, -st], [-sa, ca, 0.0], [st * ca, st * sa, ct]])
    d = -e_yaw_of_attitude                  # body rotated by d about its z axis from the command frame
    Rz = np.array([[math.cos(d), math.sin(d), 0.0], [-math.sin(d), math.cos(d), 0.0], [0.0, 0.0, 1.0]])
    nav.C_BN[:] = Rz @ K
    nav.C_BI[:] = nav.C_BN
    cmd.theta_cmd = thc
    ref = C.attitude_errors_s(nav, onb, cmd, az, True)
    cmd.yaw_relief, cmd.beta_hat, cmd.beta_lim = True, beta_hat, beta_lim
    return C.attitude_errors_s(nav, onb, cmd, az, True), ref


def test_yaw_channel_holds_the_azimuth_inside_the_limit_and_the_sideslip_at_it_outside():
    """Yawing by e2 moves the sideslip to beta_hat - e2 (a body-z rotation, derivation in
    gnc.control.attitude.yaw_relief_target_s). The attitude errors are the azimuth hold's whatever the relief flag
    (the relief is a yaw offset the control block flies, ``yaw_relief_step_s``: every caller gets it or none); the
    relief's target on that yaw error keeps it inside the limit and puts the sideslip on the limit outside it."""
    e_att = 2 * DEG
    e, ref = _attitude_case(1 * DEG, 3 * DEG, e_att)     # beta after the azimuth hold: about -1 deg, inside +-3
    assert ref[2] == pytest.approx(e_att, rel=1e-3)      # (the attitude error of a 2 deg yaw: sin 2 deg)
    assert tuple(e) == tuple(ref) and e[0] == pytest.approx(0.0, abs=1e-15)
    assert C.yaw_relief_target_s(1 * DEG, 3 * DEG, e[2]) == 0.0
    e, ref = _attitude_case(8 * DEG, 3 * DEG, e_att)     # would be about 6 deg: held at 3 deg
    assert tuple(e) == tuple(ref)
    assert e[2] + C.yaw_relief_target_s(8 * DEG, 3 * DEG, e[2]) == pytest.approx(8 * DEG - 3 * DEG, abs=1e-15)
    e, ref = _attitude_case(-8 * DEG, 0.0, -e_att)       # no sideslip left in the circle: turn into the wind
    assert e[2] + C.yaw_relief_target_s(-8 * DEG, 0.0, e[2]) == pytest.approx(-8 * DEG, abs=1e-15)


def test_default_relief_is_the_unbounded_pitch_relief():
    """Defaults of the configuration: the thesis' unbounded pitch relief (the bounded and the sideslip relief are
    settings; the Monte Carlo flies the sideslip relief by default, ``runs.wiring.mc_ascent.AscentMC.relief``), the
    sideslip relief's yaw offset limited to 2 deg/s, 1 deg/s^2, 15 deg with a 1.5 s lead (rates filtered with 0.5 s)
    on the pitch relief's own limit (the whole circle: fraction 1)."""
    c = A.AtmosphericGuidanceConfig()
    p = A.guidance_params(c)[0]
    assert math.isinf(p["lr_e1"]) and math.isinf(p["lr_e2"]) and p["lr_lat"] == 0.0 and p["lr_lat_qa"] == 0.0
    assert p["lr_yr_rate"] == pytest.approx(2 * DEG) and p["lr_yr_acc"] == pytest.approx(DEG)
    assert p["lr_yr_max"] == pytest.approx(15 * DEG)
    assert p["lr_yr_lead"] == 1.5 and p["lr_yr_tau"] == 0.5 and p["lr_lat_k"] == 1.0
    assert A.guidance_params(A.AtmosphericGuidanceConfig(relief_sideslip=True))[0]["lr_lat"] == 1.0
    from runs.wiring.mc_ascent import AscentMC, relief_overrides
    assert AscentMC.__dataclass_fields__["relief"].default == "sideslip"
    assert relief_overrides("sideslip")["relief_sideslip"] and not relief_overrides("thesis")["relief_sideslip"]


def test_config_refuses_a_half_bounded_relief():
    from flightsim.errors import InputError
    with pytest.raises(InputError, match="relief_steer_error_rad"):
        A.AtmosphericGuidanceConfig(relief_steer_error_rad=(5 * DEG, math.inf))
    with pytest.raises(InputError, match="relief_steer_error_rad"):
        A.AtmosphericGuidanceConfig(relief_steer_error_rad=(10 * DEG, 5 * DEG))


@pytest.fixture(scope="module")
def headwind_flights():
    """The ascent in 1.5 x Van69 (the issue's load-relief dive), unbounded and bounded relief, with the mission's
    vehicle, default shape and the flight software's default law (the tracking set). (The dive was found with the
    earlier ASSUMED mass budget and the hand-picked 86 / 9.5 / 12 deg shape, flown with the former step law; with the
    tracking set that pinned case breaks up with the bounded relief too, at 88.5 s: see the session-8 notes.)"""
    from runs.wiring.ascent import AscentSetup, build, design_profile, fly
    setup = AscentSetup(flight_wind_scale=1.5, dt=0.05)
    b = build(setup)
    prof, _ = design_profile(b, setup)
    out = {}
    for name, e in (("unbounded", (math.inf, math.inf)), ("bounded", (5 * DEG, 15 * DEG))):
        over = {"relief_steer_error_rad": e, "relief_qalpha_ceiling": 3300 * PSF_DEG}
        out[name] = fly(AscentSetup(flight_wind_scale=1.5, dt=0.05, accel_profile=prof, guidance_overrides=over))
    return out


def test_strong_headwind_dives_with_the_unbounded_relief_and_reaches_orbit_bounded(headwind_flights):
    """1.5 x Van69: the unbounded relief flattens the path until Q at separation is 12.7 kPa and the vehicle
    breaks up after it (149.7 s, structural); the bounded relief keeps the steering error and Q at separation small, reaches the target orbit
    and keeps Q-alpha under the ceiling within the transient overshoot (measured at dt 0.01 s 3,388 psf-deg against
    3,300: 3 %; bound 3,850, the structural capability)."""
    un, bd = headwind_flights["unbounded"], headwind_flights["bounded"]
    assert not un.summary["reached_orbit"]
    assert bd.summary["reached_orbit"], bd.summary["failure"]
    r = bd.result
    atm = r["phase"][0] < 4
    qa = (r["qbar_Pa"][0] * np.abs(r["alpha_total_rad"][0]))[atm] / PSF_DEG
    assert np.nanmax(qa) < 3850.0
    # Q at booster separation (138.2 s; the unbounded flight breaks up at 149.7 s): measured 4.7 against 12.7 kPa
    # (with the assumed budget and the step law: 50 kPa unbounded at 150 s); half of the unbounded's is the bound
    k = np.searchsorted(r.t, 138.0)
    q_un = un.result["qbar_Pa"][0][np.searchsorted(un.result.t, 138.0)]
    assert r["qbar_Pa"][0][k] < 0.5 * q_un
