"""Acceptance tests of the full closed-loop 6DOF ascent to orbit (issue 5): ``runs.wiring.ascent.fly`` and
``flightsim ascent``.

The insertion tolerances are the issue's (altitude < 100 m, speed < 0.3 m/s, flight-path angle < 0.01 deg,
inclination < 0.01 deg). They are checked twice: on the summary (errors at the cutoff instant, state propagated
back from the end of the run) and independently on the orbit of the final state (a, e, i are constants of the coast
after cutoff): perigee and apogee against the mission's 80 x 150 n.mi. and the inclination against the mission's.
Mass is checked by conservation: non-throttleable engines, so the core propellant left at cutoff is the initial
load minus the core mass flow times the cutoff time.

One design run (phases 1-3 in the 60 % design wind, nominal thrust) is shared by all flights: the stored steering
profile depends only on the vehicle, mission, design wind and shape -- a flight wind or a thrust dispersion is met
only in flight -- so sharing it is what ``fly`` itself would do for each case.
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from flightsim.constants import DEG, NMI
from runs.wiring.ascent import AscentSetup, build, design_profile, fly

TOL = {"altitude_error_m": 100.0, "speed_error_m_s": 0.3, "flight_path_angle_error_deg": 0.01,
       "inclination_error_deg": 0.01}

CASES = {
    "nominal": {},                                   # the mission's flight wind: 100 % of the Van69-like headwind
    "headwind 60 %": {"flight_wind_scale": 0.6},     # the design wind itself
    "thrust +2 %": {"thrust_scale": 1.02},
    "thrust -2 %": {"thrust_scale": 0.98},
}


@pytest.fixture(scope="module")
def built():
    return build(AscentSetup())


@pytest.fixture(scope="module")
def profile(built):
    prof, res = design_profile(built, AscentSetup())
    return prof


@pytest.fixture(scope="module")
def flights(profile):
    return {name: fly(AscentSetup(accel_profile=profile, **kw)) for name, kw in CASES.items()}


def test_nominal_is_the_full_headwind(built):
    # the issue asks for the nominal ascent and the 100 % headwind: with this mission they are one flight
    assert built.mission.flight_wind_scale == 1.0 and built.mission.design_wind_scale == 0.6
    assert built.flight_scale == 1.0


@pytest.mark.parametrize("case", list(CASES))
def test_insertion_errors_within_tolerance(flights, case):
    s = flights[case].summary
    assert s["status"] == "stopped by flight software" and s["reached_orbit"]
    ins = s["insertion"]
    for key, tol in TOL.items():
        assert abs(ins[key]) < tol, f"{case}: {key} = {ins[key]:+.5f} (tolerance {tol})"


def _orbit(x, mu):
    r, v = x[0:3], x[3:6]
    rn, vn = np.linalg.norm(r), np.linalg.norm(v)
    h = np.cross(r, v)
    a = 1.0 / (2.0 / rn - vn * vn / mu)
    e = np.linalg.norm(np.cross(v, h) / mu - r / rn)
    return a * (1 - e), a * (1 + e), math.acos(h[2] / np.linalg.norm(h))


@pytest.mark.parametrize("case", list(CASES))
def test_final_orbit_is_the_target_orbit(flights, built, case):
    """Independent of the summary: the two-body orbit of the last state (a coast of at most one frame after
    cutoff) against the mission's perigee/apogee heights and inclination. At 80 n.mi. perigee, 0.3 m/s of speed
    moves the apogee by about 1.1 km; 0.01 deg of flight-path angle at insertion moves the perigee by ~10 m."""
    mis = built.mission
    rp, ra, inc = _orbit(flights[case].result.final_x[0], mis.mu_m3_s2)
    assert abs(rp - mis.earth_radius_m - 80.0 * NMI) < 150.0
    assert abs(ra - mis.earth_radius_m - 150.0 * NMI) < 1500.0
    assert abs(inc - mis.inclination_rad) < 0.01 * DEG


@pytest.mark.parametrize("case", list(CASES))
def test_propellant_at_cutoff_matches_the_mass_flow(flights, built, case):
    """Non-throttleable core engines from lift-off to cutoff: propellant used = mdot * t_cutoff, and the on-orbit
    mass is the core's dry mass + payload + that remaining propellant. RK4 integrates a constant mass flow exactly
    and the kernel splits the last step at the commanded cutoff time, so what is left differs from the formula by
    the round-off of t_cut / dt additions to a number of the size of the load (bounded by n eps |m0|, x10 here:
    ~1e-4 kg); a cutoff rounded to the step would be off by up to mdot dt = 19 kg, one rounded to the frame by
    190 kg."""
    veh = built.vehicle
    out = flights[case]
    ic = [i for i, e in enumerate(veh.elements) if e.name == "core"][0]
    core = [g for g in veh.engine_groups if g.element == ic]
    mdot = sum(g.n_engines * g.mdot_kg_s for g in core)
    left = out.result.final_x[0][13 + ic]
    t_cut = out.summary["meco_s"]
    m0 = veh.elements[ic].prop_initial_kg
    roundoff = 10.0 * (t_cut / AscentSetup().dt) * np.finfo(float).eps * m0
    assert left == pytest.approx(m0 - mdot * t_cut, abs=roundoff)
    prop = np.zeros(len(veh.elements))
    prop[ic] = left
    attached = np.array([not e.jettison_on_depletion for e in veh.elements])
    m_expect, _, _ = veh.mass_properties(prop, attached)
    assert out.summary["on_orbit_mass_kg"] == pytest.approx(m_expect, rel=1e-9)
    assert out.summary["on_orbit_mass_kg"] > 100e3


def test_thrust_dispersion_changes_the_burn_not_the_orbit(flights):
    """More thrust at the same mass flow is more specific impulse: earlier cutoff, more mass on orbit (and the
    reverse); the booster still burns out at the same time (its mass flow is unchanged)."""
    nom, hi, lo = (flights[c].summary for c in ("nominal", "thrust +2 %", "thrust -2 %"))
    assert hi["meco_s"] < nom["meco_s"] < lo["meco_s"]
    assert hi["on_orbit_mass_kg"] > nom["on_orbit_mass_kg"] > lo["on_orbit_mass_kg"]
    # the same depletion time (test_events_separation_then_peg_then_cutoff: to round-off, ~5e-9 s)
    assert hi["booster_separation_s"] == pytest.approx(nom["booster_separation_s"], abs=1e-8)
    assert lo["booster_separation_s"] == pytest.approx(nom["booster_separation_s"], abs=1e-8)


@pytest.mark.parametrize("case", list(CASES))
def test_events_separation_then_peg_then_cutoff(flights, built, case):
    s = flights[case].summary
    names = [e["name"] for e in s["events"]]
    assert "jettison" in names and "phase 4: PEG engaged" in names and "engine cutoff command" in names
    t_sep, t_peg, t_cut = s["booster_separation_s"], s["peg_engaged_s"], s["meco_s"]
    # booster jettisoned at the depletion of its propellant (non-throttleable engines at their mass flow from
    # lift-off, none of the cases disperses it), located and recorded at its exact time inside the step: the
    # time differs from load / mass flow by the round-off of the propellant integral, n eps m0 / mdot for n steps
    # (x10 here: ~5e-9 s; a depletion rounded to the step would be up to 10 ms late). Then PEG, once Q is low
    veh = built.vehicle
    ib = [i for i, e in enumerate(veh.elements) if e.jettison_on_depletion]
    assert len(ib) == 1
    mdot = sum(g.n_engines * g.mdot_kg_s for g in veh.engine_groups if g.element == ib[0])
    m0 = veh.elements[ib[0]].prop_initial_kg
    t_dep = m0 / mdot
    roundoff = 10.0 * (t_dep / AscentSetup().dt) * np.finfo(float).eps * m0 / mdot
    assert t_sep == pytest.approx(t_dep, abs=roundoff)
    assert t_sep < t_peg < t_sep + 30.0
    assert 300.0 < t_cut < 600.0 and t_cut > t_peg
    # the trajectory ends at the first frame boundary after the precise cutoff
    assert 0.0 <= flights[case].result.t_end[0] - t_cut <= 0.1 + 1e-9


def test_qalpha_respected_in_the_design_wind(flights):
    s = flights["headwind 60 %"].summary
    assert s["max_qalpha_psf_deg"] < 1.1 * s["qalpha_limit_psf_deg"]


def test_cli_writes_summary_trajectory_and_plots(tmp_path, capsys):
    from runs.cli import main
    rc = main(["ascent", "--out", str(tmp_path)])
    assert rc == 0
    s = json.loads((tmp_path / "summary.json").read_text())
    for key in ("on_orbit_mass_kg", "max_q_Pa", "max_qalpha_psf_deg", "qalpha_limit_psf_deg", "booster_separation_s",
                "meco_s", "wall_time_s"):
        assert key in s and isinstance(s[key], (int, float)) and math.isfinite(s[key]), key
    for key in TOL:
        assert abs(s["insertion"][key]) < TOL[key], key
    assert s["qalpha_limit_psf_deg"] == pytest.approx(2750.0, rel=1e-9)     # vehicles/als/mission.toml
    assert 20e3 < s["max_q_Pa"] < 60e3
    head = (tmp_path / "trajectory.csv").read_text().splitlines()[0].split(",")
    assert "t_s" in head and "alt_m" in head and "peg_tgo_s" in head
    for png in ("ascent_trajectory.png", "ascent_loads_control.png", "ascent_ground_track.png"):
        assert (tmp_path / png).stat().st_size > 10_000
    out = capsys.readouterr().out
    assert "insertion errors" in out and "on-orbit mass" in out


def test_step_size_convergence(flights, profile):
    """The flight at a 0.02 s RK4 step (the same stored profile) agrees with the 0.01 s one to well inside what the
    insertion tolerances allow: 0.3 m/s of insertion speed is m x 0.3 m/s / ve ~ 12 kg of on-orbit mass (ve = 4.2 km/s,
    m ~ 166 t) and 6 ms of core burn, so the bounds (5 kg, 2 ms) keep the step's share below half of that. The
    differences are not in the asymptotic RK4 regime (the 0.01-0.005 s difference, 0.03 kg, is not 16x smaller
    than the 0.02-0.01 s one, 0.17 kg: frame-synchronous events dominate), so the bound is this requirement rather
    than a Richardson estimate; at 0.05 s the mass moves by ~230 kg."""
    ref = flights["nominal"].summary
    s = fly(AscentSetup(accel_profile=profile, dt=0.02, record_dt=0.5)).summary
    assert s["on_orbit_mass_kg"] == pytest.approx(ref["on_orbit_mass_kg"], abs=5.0)
    assert s["meco_s"] == pytest.approx(ref["meco_s"], abs=2e-3)
    for key, tol in TOL.items():
        assert abs(s["insertion"][key]) < tol, key


@pytest.mark.parametrize("case", list(CASES))
def test_sideslip_after_peg_engagement_within_the_bound(built, flights, case):
    """Issue 17's acceptance (peak sideslip after PEG engagement <= 3 deg, counted while Q >= 10 Pa; no gimbal
    saturation) in every case, not only the nominal. Without a bound PEG's yaw steering out of the relative wind
    grew the sideslip to 2.48 / 2.82 / 3.78 deg (thrust +2 % / nominal / thrust -2 %: the slower vehicle is still in
    the air at 226 s). The flight software bounds it (``gnc.control.attitude.peg_sideslip_limit_s``, 2 deg while
    Q_hat >= 10 Pa); what the truth may add to the commanded 2 deg: the attitude loop's overshoot as the direction
    reaches the bound (PEG's first yaw nominally, its 30 deg pitch-up at 145-155 s with thrust -2 %: <= 0.16 deg,
    measured 0.13-0.15), the roll error coupling through the angle of attack (sin(alpha) x roll error:
    sin 32 deg x 0.33 deg = 0.17 deg in the thrust -2 % flight, which PEG pitches up 30 deg) and the frozen wind
    estimate's cross component (0.4 m/s at 1.8 km/s: 0.014 deg), 0.35 deg in all; the law's share is checked to
    that and the issue's 3 deg on top."""
    from gnc.guidance.atmospheric import AtmosphericGuidanceConfig
    s = flights[case].summary
    b_cap = AtmosphericGuidanceConfig().peg_sideslip_max_rad / DEG
    assert s["max_sideslip_after_peg_deg"] <= b_cap + 0.35, case
    assert s["max_sideslip_after_peg_deg"] <= 3.0, case
    lim = min(g.gimbal_limit_rad for g in built.vehicle.engine_groups) / DEG
    assert s["max_gimbal_deg"] < 0.9 * lim, case
