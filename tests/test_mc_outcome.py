"""Monte Carlo outcome from physics (runs.wiring.mc_ascent, flightsim.study.stats) and the navigation budget
(runs.studies.nav_budget) behind the mission's insertion tolerance bands.

* A misaligned platform (only a misalignment, 20 arcsec per axis) gives the navigation error the analytic
  inertial-drift estimate predicts, as a vector, within 10 % (the estimate is linear in the error and flies the
  nominal trajectory at dt 0.01 s, the study dt 0.05 s: a few per cent apart).
* The classification names the first cause in time: the same flown nominal run judged with a lower structural
  capability is 'structural load exceeded' at the time Q-alpha first passes it; with a tiny roll-rate bound it
  is 'loss of control'; with shrunken bands 'orbit outside tolerance' or (perigee threshold above the orbit)
  'suborbital'; a vehicle that cannot lift off is 'ground impact'; the quantities that do not exist for a failed
  flight (on-orbit mass, insertion errors) are absent (NaN in runs.csv).
* stats.outcome_summary: counts, the one-sided 90 % Clopper-Pearson bound, unknown reasons -> 'numerical'.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from flightsim.constants import DEG, PSF_DEG
from flightsim.study import stats
from runs.wiring.mc_ascent import INSERTION_TOL, AscentMC, OutcomeCriteria

NOMINAL = {"wind.profile.model": "design_scaled", "wind.profile.design": "van69", "wind.profile.scale": 0.8}
ARCSEC = DEG / 3600.0


@pytest.fixture(scope="module")
def flight():
    return AscentMC.design()


@pytest.fixture(scope="module")
def flown(flight):
    weak = dict(NOMINAL, **{"vehicle.engines.core.thrust_scale": 0.5, "vehicle.engines.booster.thrust_scale": 0.5})
    out, batch = flight.fly([NOMINAL, weak], [0, 1], keep=True)
    return out, batch


def test_misaligned_platform_gives_the_predicted_velocity_error(flight):
    from runs.studies import nav_budget
    theta = np.array([20.0, -20.0, 20.0]) * ARCSEC
    d = dict(NOMINAL, **{"sensors.imu.misalignment": theta})
    out, batch = flight.fly([d], [0], keep=True)
    assert out[0].get("status", "ok") == "ok", out[0].get("reason")
    nav = batch.fsw_state["nav_stop"][0]
    x = batch.result.final_x[0]
    err_r, err_v = nav[0:3] - x[0:3], nav[3:6] - x[3:6]
    fr = nav_budget.nominal_frames(wind_scale=0.8)
    S = nav_budget.error_sensitivities(fr[0], fr[1], fr[2], fr[6].mu_m3_s2)["misalignment"]
    pred = S @ theta
    # the prediction: about 0.9 m/s and 150 m per 20 arcsec axis (8.5 km/s sensed)
    assert 1.0 < np.linalg.norm(pred[3:]) < 3.0
    assert np.linalg.norm(err_v - pred[3:]) < 0.10 * np.linalg.norm(pred[3:]), (err_v, pred[3:])
    assert np.linalg.norm(err_r - pred[:3]) < 0.10 * np.linalg.norm(pred[:3]), (err_r, pred[:3])
    # an ideal platform navigates to centimetres per second: the error above is the misalignment's
    ideal = flight.fly([NOMINAL], [0], keep=True)[1]
    e0 = ideal.fsw_state["nav_stop"][0][3:6] - ideal.result.final_x[0][3:6]
    assert np.linalg.norm(e0) < 0.05 * np.linalg.norm(pred[3:])


def test_nav_budget_matches_the_bands_of_the_mission_file(flight):
    """The mission's bands are at least the budget (3 sigma nav + guidance) and at most 1 km / 0.005 deg more."""
    from runs.studies import nav_budget
    b = nav_budget.budget()["band_3sigma_plus_guidance"]
    crit = flight._ctx()["crit"]
    for band, need, slack in ((crit.perigee_band_m / 1e3, b["perigee_alt_km"], 0.6),
                              (crit.apogee_band_m / 1e3, b["apogee_alt_km"], 0.6),
                              (crit.inclination_band_rad / DEG, b["inclination_deg"], 0.006)):
        assert need <= band <= need + slack


def test_nominal_is_a_success_inside_the_bands(flight, flown):
    out, _ = flown
    ok = out[0]
    crit = flight._ctx()["crit"]
    mis = flight._ctx()["b"].mission
    assert ok.get("status", "ok") == "ok", ok.get("reason")
    assert abs(ok["perigee_alt_km"] * 1e3 - mis.perigee_alt_m) <= crit.perigee_band_m
    assert abs(ok["apogee_alt_km"] * 1e3 - mis.apogee_alt_m) <= crit.apogee_band_m
    assert ok["max_qalpha_psf_deg"] * PSF_DEG < crit.qalpha_capability_Pa_rad
    assert ok["on_orbit_mass_kg"] > 1.2e5 and ok["propellant_margin_kg"] == ok["propellant_left_kg"] > 0
    for k in INSERTION_TOL:     # guidance error against the navigated state: issue 5's precision
        assert abs(ok["guidance_" + k]) < INSERTION_TOL[k], k
    # the phase-4 sideslip bound (2 deg while Q >= 10 Pa; tests/test_ascent.py's budget: + 0.35 deg) in the study's
    # own metric: measured, finite, and within it
    assert 0.0 < ok["max_sideslip_after_peg_deg"] <= 2.35


def test_ground_impact_has_no_orbit_quantities(flown):
    bad = flown[0][1]
    assert math.isnan(bad.get("max_sideslip_after_peg_deg", math.nan))     # never reached PEG
    assert bad["status"] == "failed" and bad["reason"].startswith("ground impact at t = ")
    assert stats.failure_class({"status": "failed", "reason": bad["reason"]}) == "ground impact"
    for k in ("on_orbit_mass_kg", "perigee_alt_km", "altitude_error_m", "insertion_ok", "meco_s",
              "propellant_left_kg"):
        assert k not in bad, k


def test_first_cause_in_time(flight, flown):
    _, batch = flown
    crit = flight._ctx()["crit"]
    res = batch.result
    # structural: a capability of 2,000 psf-deg is passed on the way to max Q
    low = dataclasses.replace(crit, qalpha_capability_Pa_rad=2000 * PSF_DEG)
    m = flight.classify(batch, 0, low)
    assert m["status"] == "failed" and m["reason"].startswith("structural load exceeded")
    qa = res["qbar_Pa"][0] * np.abs(res["alpha_total_rad"][0])
    t_first = res.t[np.argmax(qa > 2000 * PSF_DEG)]
    assert m["failure_time_s"] == pytest.approx(t_first, abs=0.11)
    assert "on_orbit_mass_kg" not in m and math.isfinite(m["perigee_alt_km"])
    # a roll-rate bound below the flight's own roll rate: loss of control, earlier than the structural cause
    both = dataclasses.replace(low, roll_rate_bound_rad_s=1e-6)
    m2 = flight.classify(batch, 0, both)
    assert m2["reason"].startswith("loss of control") and m2["failure_time_s"] < m["failure_time_s"]
    # bands shrunk below the achieved accuracy: an orbit outside tolerance; suborbital above 200 km perigee
    tight = dataclasses.replace(crit, perigee_band_m=1e-3, apogee_band_m=1e-3)
    assert flight.classify(batch, 0, tight)["reason"].startswith("orbit outside tolerance")
    sub = dataclasses.replace(tight, suborbital_perigee_alt_m=200e3)
    assert flight.classify(batch, 0, sub)["reason"].startswith("suborbital")
    # the criteria of the file: success again
    assert flight.classify(batch, 0).get("status", "ok") == "ok"


def test_outcome_summary_and_classes():
    recs = ([{"status": "ok", "reason": ""}] * 95
            + [{"status": "failed", "reason": "ground impact at t = 40.0 s: x"}] * 2
            + [{"status": "failed", "reason": "suborbital at t = 470.0 s: perigee -30 km"}]
            + [{"status": "failed", "reason": "exception ValueError: boom at x.py:3"},
               {"status": "failed", "reason": "timeout after 120 s"}])
    s = stats.outcome_summary(recs)
    assert s["success"]["count"] == 95 and s["success"]["probability"] == 0.95
    from scipy import stats as ss
    assert s["success"]["lower_90"] == pytest.approx(ss.beta.ppf(0.10, 95, 6), rel=1e-12)
    assert s["failure_classes"]["ground impact"] == 2 and s["failure_classes"]["suborbital"] == 1
    assert s["failure_classes"]["numerical"] == 2 and set(s["failure_classes"]) == set(stats.FAILURE_CLASSES)


def test_criteria_come_from_the_data_files(flight):
    c = flight._ctx()["crit"]
    assert isinstance(c, OutcomeCriteria)
    assert c.qalpha_capability_Pa_rad == pytest.approx(1.4 * c.qalpha_design_Pa_rad, rel=1e-12)
    assert c.qalpha_design_Pa_rad == pytest.approx(flight.qalpha_limit_Pa_rad(), rel=1e-12)


@pytest.fixture(scope="module")
def handpicked_flight(tmp_path_factory, assumed_budget_vehicle, als_mission_copy):
    """The Monte Carlo flight with the former hand-picked default shape (86 / 9.5 / 12 deg), flown due south, on the
    vehicle with the earlier ASSUMED mass budget (tests/conftest.py), with which the default study ran dry in 720 of
    1,000 runs: the mission file with only those four lines changed. The case is about the classification of a run
    that ends dry on the stop frame, so it keeps the vehicle, heading and shape it was found with."""
    p = als_mission_copy(tmp_path_factory.mktemp("handpicked"), kick_theta_f=86.0, alpha_1=9.5, alpha_2=12.0,
                     azimuth=180.0)
    # without the mission's flight performance reserve (added later, issue 17.1: the payload 1,361 kg lighter), with
    # the flight software's former step law it was found with (with the tracking set the run keeps 18.3 t)
    return AscentMC.design(vehicle=assumed_budget_vehicle, mission=p, payload_offload_kg=0.0, step_law=True)


def test_a_run_dry_at_cutoff_outside_the_bands_is_a_depletion(handpicked_flight):
    """Run 79 of the default study (seed 2026) flown with the former hand-picked shape runs dry on the stop frame:
    0 kg left, ~170 kg short of the target orbit's energy, apogee ~16 km low. Its first dry record is the stop
    frame's (after the cutoff instant), so a classification by the first record in time called it 'orbit outside
    tolerance'; physically the orbit is short because the propellant ran out: 'propellant depletion short of
    target', dated no later than the cutoff. (With the designed default shape of the assumed budget the same run kept 10.5 t.)"""
    from flightsim.dispersions import load_spec
    spec = load_spec("vehicles/dispersions/default.toml")
    m = handpicked_flight(spec.draw_batch([79], 2026), [79])[0]
    assert m["propellant_left_kg"] < 1.0 and m["propellant_margin_kg"] < 0
    assert m["reason"].startswith("propellant depletion short of target"), m["reason"]
    assert m["failure_time_s"] <= m["meco_s"] + 1e-9
