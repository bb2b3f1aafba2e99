"""The scripting library (runs/closedloop.py): typed summary, truth Q-alpha channel, honest failed flights,
injected phase-4 guidance, mass properties, dispersions by name with overrides."""

from __future__ import annotations

import math

import numpy as np
import pytest

from flightsim.constants import G0, PSF_DEG
from flightsim.errors import InputError
from runs.closedloop import (AscentSetup, AscentSummary, FlightSoftwareChoices, build_ascent, load_dispersions,
                             mass_properties_at)


@pytest.fixture(scope="module")
def nominal():
    return build_ascent(AscentSetup(record_dt=0.5)).fly()


@pytest.fixture(scope="module")
def crashed(assumed_budget_vehicle):
    # the design wind's optimum shape flown open loop in the full headwind dives into the ground (README): found
    # with the earlier ASSUMED mass budget, which this case keeps (tests/conftest.py; with the calibrated budget
    # the same shape is not the optimum and does not hit the ground)
    return build_ascent(AscentSetup(theta_f_deg=84.0, alpha1_deg=10.5, alpha2_deg=14.0, record_dt=0.5,
                                    vehicle=assumed_budget_vehicle)).fly()


def test_nominal_summary_typed_and_consistent(nominal):
    s = nominal.summary
    assert isinstance(s, AscentSummary)
    assert s.reached_orbit and s.failure == "" and s.failure_class == "" and math.isnan(s.failure_time_s)
    # the on-orbit mass is the recorded mass at the end of the flight (one frame after cutoff, engines off)
    assert s.on_orbit_mass_kg == s.final_mass_kg == nominal.result["mass_kg"][0][-1]
    assert abs(s.altitude_error_m) < 100.0 and abs(s.speed_error_m_s) < 0.3 and s.insertion_ok
    # the truth Q-alpha channel is Q |alpha_total| of the truth, and the summary's peak is its phase 1-3 maximum
    qa = nominal.qalpha_Pa_rad
    np.testing.assert_array_equal(qa, nominal.result["qbar_Pa"][0] * np.abs(nominal.result["alpha_total_rad"][0]))
    atm = nominal.result["phase"][0] < 4
    assert s.max_qalpha_Pa_rad == pytest.approx(np.nanmax(qa[atm]), rel=1e-15)
    assert s.max_qalpha_psf_deg == pytest.approx(s.max_qalpha_Pa_rad / PSF_DEG, rel=1e-15)
    assert "qalpha_Pa_rad" in nominal.to_dataframe().columns
    assert nominal.metrics["status"] == "ok" and nominal.metrics["on_orbit_mass_kg"] == s.on_orbit_mass_kg


def test_failed_flight_has_no_orbit_quantities(crashed):
    s = crashed.summary
    assert not s.reached_orbit and s.status == "ground impact"
    # the first cause in time (the Monte Carlo's classification): here the load of the dive after separation
    assert s.failure.startswith(f"{s.failure_class} at t = ") and s.failure_class in (
        "ground impact", "loss of control", "structural load exceeded")
    assert 0.0 < s.failure_time_s <= crashed.result.t_end[0] + 1e-9
    for k in ("on_orbit_mass_kg", "on_orbit_mass_slug", "altitude_error_m", "speed_error_m_s",
              "flight_path_angle_error_deg", "inclination_error_deg", "perigee_alt_km", "apogee_alt_km"):
        assert math.isnan(getattr(s, k)), k
    assert not s.insertion_ok and s.final_mass_kg > 5e5          # the mass it crashed with is still reported


def test_legacy_dict_is_honest_too(crashed, assumed_budget_vehicle):
    from runs.wiring.ascent import summarize
    asc = build_ascent(AscentSetup(theta_f_deg=84.0, alpha1_deg=10.5, alpha2_deg=14.0, record_dt=0.5,
                                   vehicle=assumed_budget_vehicle))
    d = summarize(asc.built, asc.setup, crashed.result, 0, fsw=None)
    assert d["outcome"] == "failed" and not d["reached_orbit"] and d["failure"] == crashed.summary.failure
    assert math.isnan(d["on_orbit_mass_kg"]) and all(math.isnan(v) for v in d["insertion"].values())


class HoldThenCut:
    """A user's phase-4 guidance: thrust along the inertial velocity, cutoff at the target speed."""

    def __init__(self, v_cut):
        self.v_cut = v_cut

    def reset(self, n, t0):
        self.on = np.ones((n, 2), bool)

    def step(self, t, state):
        v = state["v_I"]
        sp = np.linalg.norm(v, axis=1)
        self.on[sp >= self.v_cut] = False
        return v / sp[:, None], self.on


def test_injected_phase4_flies_and_is_judged():
    # (thrust along the inertial velocity from PEG engagement is a gravity turn at the core's T/W of ~0.85: from the
    # default shape's path it peaks at 6.6 km/s and falls back, so the cut is at 5 km/s, reached at 355 s)
    f = build_ascent(AscentSetup(record_dt=0.5), FlightSoftwareChoices(phase4=HoldThenCut(5000.0))).fly()
    s = f.summary
    sp = np.sqrt(sum(f.result[k][0] ** 2 for k in ("vx_m_s", "vy_m_s", "vz_m_s")))
    assert s.status == "stopped by flight software" and math.isfinite(s.meco_s)
    assert sp[np.isfinite(sp)][-1] == pytest.approx(5000.0, abs=30.0)    # cut within a frame (~0.5 m/s^2 x 0.1 s x g's)
    assert not s.reached_orbit and math.isnan(s.on_orbit_mass_kg) and s.failure       # 5 km/s is suborbital


def test_mass_properties_at_events():
    from vehicles import load_vehicle
    veh = load_vehicle("als")
    lo = mass_properties_at(veh, "liftoff")
    full = np.array([e.prop_initial_kg for e in veh.elements])
    m0, c0, _ = veh.mass_properties(full)
    assert lo.mass_kg == m0 and lo.t_s == 0.0 and np.all(lo.cg_m == c0)
    T0 = sum(g.n_engines * (g.thrust_vac_N - 101325.0 * g.exit_area_m2) for g in veh.engine_groups)
    assert lo.thrust_to_weight == pytest.approx(T0 / (m0 * G0), rel=1e-12)
    bo, sep = mass_properties_at(veh, "booster_burnout"), mass_properties_at(veh, "separation")
    assert bo.t_s == sep.t_s and bo.attached["booster"] and not sep.attached["booster"]
    drop = next(e for e in veh.elements if e.jettison_on_depletion).props[0, 0]     # the empty booster
    assert bo.mass_kg - sep.mass_kg == pytest.approx(drop, rel=1e-12)
    assert sep.thrust_N < bo.thrust_N and sep.propellant_kg["booster"] == 0.0
    with pytest.raises(InputError, match="when"):
        mass_properties_at(veh, "staging")


def test_mass_properties_match_the_flown_mass(nominal):
    """Same burn model as the core (non-throttleable engines): the mass at a record time equals the flown mass
    to the round-off of the propellant integral (RK4 of a constant mass flow is exact). The vehicle flown is the
    mission's (payload net of the flight performance reserve, ``vehicles.load_vehicle_for_mission``); the vehicle
    file's is heavier by the mission's offload at every time (0 lb since session 9: the reserve's fixed point), and
    a vehicle flying a 3,000 lb reserve 1,360.8 kg lighter."""
    from flightsim.constants import LB
    from vehicles import load_mission, load_vehicle_for_mission
    r = nominal.result
    veh = load_vehicle_for_mission("als", "als")
    off = load_mission("als").payload_offload_kg
    light = load_vehicle_for_mission("als", "als", payload_offload_kg=3000.0 * LB)
    for t in (0.0, 50.0, 100.0, 149.0, 152.0, 300.0):
        k = int(np.argmin(np.abs(r.t - t)))
        assert mass_properties_at(veh, float(r.t[k])).mass_kg == pytest.approx(r["mass_kg"][0][k], rel=1e-9), t
        assert mass_properties_at("als", float(r.t[k])).mass_kg - r["mass_kg"][0][k] == pytest.approx(
            off, abs=1e-6 * r["mass_kg"][0][k]), t
        assert r["mass_kg"][0][k] - mass_properties_at(light, float(r.t[k])).mass_kg == pytest.approx(
            3000.0 * LB - off, abs=1e-6 * r["mass_kg"][0][k]), t


def test_dispersions_by_name_with_overrides():
    base = load_dispersions("default")
    spec = load_dispersions("default", overrides={"vehicle.engines.core.thrust_scale.three_sigma": 0.06})
    d0 = np.array([d["vehicle.engines.core.thrust_scale"] for d in base.draw_batch(range(400), 1)])
    d1 = np.array([d["vehicle.engines.core.thrust_scale"] for d in spec.draw_batch(range(400), 1)])
    # same generator streams: the deviations scale by exactly 0.06 / 0.015
    np.testing.assert_allclose(d1 - 1.0, 4.0 * (d0 - 1.0), rtol=1e-12, atol=1e-15)
    with pytest.raises(InputError, match="did you mean 'core'"):
        load_dispersions("default", overrides={"vehicle.engines.cor.thrust_scale.std": 0.01})
    with pytest.raises(InputError):
        load_dispersions("default", overrides={"vehicle.engines.core.thrust_scale.sigmaa": 0.01})
    with pytest.raises(InputError, match="dispersion name"):
        load_dispersions("nope")
