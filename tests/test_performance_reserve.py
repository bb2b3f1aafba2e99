"""The flight performance reserve (issue 17.1): the mission's ``[performance_reserve]`` read in SI, refused when out
of range, flown by every Monte Carlo run as a lighter payload element, and the study's statistics it is sized from.

Sizing (stated in vehicles/als/mission.toml): payload given up = shortfall of the propellant margin at the 1 - P
quantile / exchange ratio (kg of margin per kg of payload). The exchange ratio is checked here by flying the nominal
run with and without the offload: by the rocket equation a kg taken off the payload saves the propellant that would
have accelerated it, 1 - m_cutoff / m_0 of it per stage burn, so the margin gain is between 0.8 and 0.95 of the
offload for this vehicle (core mass ratio ~4.6 from separation to cutoff, plus the booster phase); measured on 10
dispersed runs 0.85-0.90.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from flightsim.constants import LB
from flightsim.errors import InputError


def test_the_mission_states_the_reserve_in_si(tmp_path):
    """One reader, the mission loader (vehicles.loader.Mission); the Monte Carlo's view of it is built from that."""
    from runs.wiring.mc_ascent import PerformanceReserve
    from vehicles import load_mission
    # the A.L.S. file's reserve is its sizing's fixed point, 0 lb (session 9; its comment): the reader is checked on
    # a copy stating 3,000 lb too, so that a unit slip cannot hide behind a zero
    m = load_mission("als")
    assert m.payload_offload_kg == 0.0 and m.reserve_success_probability == 0.9995
    r = PerformanceReserve.load("vehicles/als/mission.toml")
    assert r.success_probability == 0.9995 and r.payload_offload_kg == 0.0
    assert r.payload_element == "payload"
    p = tmp_path / "m.toml"
    txt = open("vehicles/als/mission.toml").read()
    line = next(x for x in txt.splitlines() if x.startswith("payload_offload = "))
    p.write_text(txt.replace(line, 'payload_offload = [3000.0, "lb"]'))
    assert load_mission(str(p)).payload_offload_kg == pytest.approx(3000.0 * LB, rel=1e-12)
    assert PerformanceReserve.load(str(p)).payload_offload_kg == pytest.approx(3000.0 * LB, rel=1e-12)


def test_no_section_no_reserve_and_bad_values_refused(tmp_path):
    from runs.wiring.mc_ascent import PerformanceReserve
    base = open("vehicles/als/mission.toml").read()
    head = base[:base.index("[performance_reserve]")]
    p = tmp_path / "m.toml"
    p.write_text(head)
    r = PerformanceReserve.load(str(p))
    assert r.payload_offload_kg == 0.0 and math.isnan(r.success_probability)
    for bad, field in (('success_probability = [1.2, "-"]\npayload_offload = [1.0, "lb"]', "success_probability"),
                       ('success_probability = [0.99, "-"]\npayload_offload = [-1.0, "lb"]', "payload_offload")):
        p.write_text(head + "[performance_reserve]\n" + bad + "\n")
        with pytest.raises(InputError, match=field):
            PerformanceReserve.load(str(p))


def test_reserve_statistics_closed_form():
    """reserve_for_probability at P = 0.9995 on margins 0..1999 kg shifted by -5 kg: the 0.05 % quantile by linear
    interpolation between order statistics is -5 + 0.9995 (position 0.0005 x 1999), 5 runs short of propellant."""
    from flightsim.study.stats import reserve_for_probability
    m = np.arange(2000.0) - 5.0
    r = reserve_for_probability(m, (0.9995,))
    assert r["runs_short_of_propellant"] == 5
    assert r["P0.9995"]["margin_quantile_kg"] == pytest.approx(-5.0 + 0.0005 * 1999, abs=1e-9)
    assert r["P0.9995"]["extra_propellant_kg"] == pytest.approx(5.0 - 0.0005 * 1999, abs=1e-9)


def test_monte_carlo_flies_the_payload_lighter_by_the_offload():
    """The nominal run (Van69 x 1.0, nothing else dispersed) with a 3,000 lb reserve against the same run (same
    stored profile) with the mission's (0 lb, its fixed point): the vehicle the runs fly is the mission loader's
    (payload element 1,361 kg lighter, known to the flight software; no mass delta of the truth), the margin at
    cutoff gains 0.8-0.95 of it (rocket equation, module docstring) and the on-orbit mass drops by the rest (the
    payload is on orbit)."""
    import dataclasses

    from runs.wiring.mc_ascent import AscentMC
    from vehicles import load_vehicle, load_vehicle_for_mission
    mission_flight = AscentMC.design()
    assert mission_flight.payload_offload() == 0.0                      # the mission file's fixed point
    flight = dataclasses.replace(mission_flight, payload_offload_kg=3000.0 * LB)
    off = flight.payload_offload()
    assert off == pytest.approx(3000.0 * LB)
    c = flight._ctx()
    _, deltas, _, _ = flight._vehicle(c, [{}])
    assert deltas.dry_mass_kg["payload"][0] == 0.0                      # not a dispersion: in the vehicle
    ref = load_vehicle_for_mission("als", "als", payload_offload_kg=off)
    for e_mc, e_ref, e_file in zip(c["b"].vehicle.elements, ref.elements, load_vehicle("als").elements):
        np.testing.assert_array_equal(e_mc.props, e_ref.props)          # one source: the mission loader
        if e_mc.name == "payload":
            assert e_file.props[0, 0] - e_mc.props[0, 0] == pytest.approx(off, rel=1e-12)
    assert c["fsw"].peg4.m_burnout == pytest.approx(float(c["b"].vehicle.mass_properties(
        np.zeros(3), np.array([True, True, False]))[0]), rel=1e-12)   # PEG's burnout mass is the flown one
    nominal = {"wind.profile.model": "design_scaled", "wind.profile.design": "van69", "wind.profile.scale": 1.0}
    a = flight([nominal], [0])[0]
    full = dataclasses.replace(flight, payload_offload_kg=0.0)
    assert full.payload_offload() == 0.0
    b = full([nominal], [0])[0]
    gain = (a["propellant_margin_kg"] - b["propellant_margin_kg"]) / off
    assert 0.8 < gain < 0.95, gain                      # measured 0.861 (a: 157,169 kg, b: 157,359 kg on orbit)
    assert a["on_orbit_mass_kg"] - b["on_orbit_mass_kg"] == pytest.approx(-(1.0 - gain) * off, abs=1.0)


def test_loader_takes_the_offload_off_the_payload_body():
    """load_vehicle_for_mission: the payload element's every mass-property column (mass, first and second moments
    about the datum, MASS_COLUMNS) times k = 1 - offload / payload: the same solid cylinder, lighter; its centre
    of mass unchanged; the other elements bit-identical; the offload recorded for the summaries."""
    from vehicles import load_vehicle, load_vehicle_for_mission, load_mission
    from vehicles.loader import performance_reserve_summary, with_payload_offload
    full, mis = load_vehicle("als"), load_mission("als")
    off = 3000.0 * LB
    v = load_vehicle_for_mission("als", mis, payload_offload_kg=off)
    for a, b in zip(full.elements, v.elements):
        if a.name == "payload":
            k = 1.0 - off / a.props[0, 0]
            np.testing.assert_allclose(b.props, k * a.props, rtol=1e-14, atol=1e-9)
            np.testing.assert_allclose(b.props[0, 1:4] / b.props[0, 0], a.props[0, 1:4] / a.props[0, 0], rtol=1e-14)
        else:
            np.testing.assert_array_equal(a.props, b.props)
    p = full.elements[0].prop_initial_kg
    m_full = full.mass_properties(np.array([p, 0.0, 0.0]))[0]
    assert m_full - v.mass_properties(np.array([p, 0.0, 0.0]))[0] == pytest.approx(off, rel=1e-12)
    r = performance_reserve_summary(v)
    assert r["payload_kg"] == pytest.approx(100000.0 * LB - off, rel=1e-12)
    assert r["payload_offload_kg"] == pytest.approx(off) and r["success_probability"] == 0.9995
    # the design records of the element are the lighter component too
    des = {e.name: e for e in v.metadata["design"].elements}
    assert des["payload"].dry_mass_kg == pytest.approx(r["payload_kg"], rel=1e-12)
    # no offload: the vehicle file's payload, bit for bit
    z = load_vehicle_for_mission("als", mis, payload_offload_kg=0.0)
    for a, b in zip(full.elements, z.elements):
        np.testing.assert_array_equal(a.props, b.props)
    # an element with propellant keeps its propellant rows: the dry row is taken off each (core, 1 t lighter)
    c = with_payload_offload(full, 1000.0, "core")
    dry = full.elements[0].props[0]
    d = c.elements[0].props - full.elements[0].props
    np.testing.assert_allclose(d, np.broadcast_to(-1000.0 / dry[0] * dry, d.shape), rtol=1e-9, atol=1e-6)
    assert c.elements[0].props[-1, 0] - c.elements[0].props[0, 0] == pytest.approx(full.elements[0].prop_initial_kg)
    for bad, field in ((lambda: with_payload_offload(full, 1.0, "fairing"), "payload_element"),
                       (lambda: with_payload_offload(full, -1.0), "payload_offload"),
                       (lambda: with_payload_offload(full, 1e6), "payload_offload"),
                       (lambda: with_payload_offload(v, 1.0), "payload_offload")):
        with pytest.raises(InputError, match=field):
            bad()


def test_one_vehicle_for_the_ascent_the_design_and_the_replan():
    """The nominal ascent (runs.wiring.ascent.build), flightsim design's model (build_model like-for-like) and the
    re-plan's model (replan_parts: build's vehicle) fly the same vehicle, the mission's; the thesis' design-sweep
    set-up (build_model like_for_like False) the vehicle file's (Table 6.1 carries no reserve)."""
    from runs.commands.design import build_model
    from runs.wiring.ascent import AscentSetup, build
    from vehicles import load_vehicle, load_vehicle_for_mission
    ref = load_vehicle_for_mission("als", "als")
    b = build(AscentSetup())
    lfl = build_model(wind_scale=0.6, like_for_like=True)
    for veh in (b.vehicle, lfl.vehicle):
        for e, r in zip(veh.elements, ref.elements):
            np.testing.assert_array_equal(e.props, r.props)
    thesis = build_model(wind_scale=0.6)
    for e, r in zip(thesis.vehicle.elements, load_vehicle("als").elements):
        np.testing.assert_array_equal(e.props, r.props)
    assert build_model(b.vehicle, b.mission, 0.6).vehicle is b.vehicle        # a loaded vehicle flies as given
    # the summary states the payload flown and the reserve (flightsim ascent's summary.json)
    from runs.wiring.ascent import fly
    s = fly(AscentSetup(record_dt=0.5)).summary
    assert s["payload_kg"] == pytest.approx(100000.0 * LB, rel=1e-12)          # the fixed point: no offload
    assert s["performance_reserve"]["payload_offload_kg"] == 0.0
    assert s["performance_reserve"]["payload_file_kg"] == pytest.approx(100000.0 * LB, rel=1e-12)
    assert s["performance_reserve"]["success_probability"] == 0.9995


def test_a_study_records_the_offload_it_flew(tmp_path):
    """flight.json keeps payload_offload_kg, so a re-flight (runs.wiring.mc_ascent.refly) flies the payload the study
    flew (0 = the vehicle file's), not the mission's current reserve."""
    from runs.wiring.mc_ascent import AscentMC, load_flight, save_flight
    f = AscentMC((0.0, 1.0), (1.5, 1.4), payload_offload_kg=0.0)
    save_flight(f, tmp_path)
    assert load_flight(tmp_path).payload_offload_kg == 0.0
    save_flight(AscentMC((0.0, 1.0), (1.5, 1.4)), tmp_path)
    assert load_flight(tmp_path).payload_offload_kg is None


def test_reserve_sizing_rule_closed_form():
    """runs/wiring/mc_reserve.py: the 1 - P quantile by the plotting position i/(n+1) (numpy 'weibull'), the offload
    change that brings it to 0 and the probability a study's count short of propellant demonstrates.
    Margins 0..1999 kg shifted by -5.5 kg, P = 0.9995: position (n+1)(1-P) = 1.0005, so the quantile is
    -5.5 + 0.0005 = -5.4995 kg; with every run gaining 0.5 kg per kg of payload the change is 10.999 kg; with the
    two lowest runs gaining 0.25 and 0.4 (the others the tail's smallest, 0.25) the lowest needs 5.5 / 0.25 = 22 kg
    (the quantile then 0.0005 of the way to the second run, which is above 0 at that change: exact to the bisection's
    0.01 kg). 0 of 2,000 short: the one-sided 90 % lower bound 0.1^(1/2000) = 99.885 %."""
    from runs.wiring.mc_reserve import margin_quantile, offload_change, probability_bought
    m = np.arange(2000.0) - 5.5
    assert margin_quantile(m, 0.9995) == pytest.approx(-5.5 + 0.0005, abs=1e-9)
    assert margin_quantile(m[::-1], 0.9995) == pytest.approx(-5.5 + 0.0005, abs=1e-9)     # order does not matter
    d = offload_change(m, [0, 1], [0.5, 0.5], 0.9995, lo_kg=-1000.0)
    assert d == pytest.approx(5.4995 / 0.5, abs=0.02)
    d = offload_change(m, [0, 1], [0.25, 0.4], 0.9995, lo_kg=-1000.0)
    q = margin_quantile(np.r_[m[0] + 0.25 * d, m[1] + 0.4 * d, m[2:] + 0.25 * d], 0.9995)
    assert q == pytest.approx(0.0, abs=0.01) and d == pytest.approx(5.5 / 0.25, rel=1e-3)
    assert offload_change(m + 100.0, [0], [0.5], 0.9995, lo_kg=-50.0) == -50.0        # bounded below: no offload
    with pytest.raises(InputError, match="exchange ratio"):
        offload_change(m, [0], [-0.1], 0.9995, lo_kg=0.0)
    b = probability_bought(np.r_[np.arange(1999.0), np.nan])
    assert b["runs"] == 1999 and b["short_of_propellant"] == 0
    assert probability_bought(np.arange(2000.0))["lower_90"] == pytest.approx(0.1 ** (1 / 2000), rel=1e-9)
    b = probability_bought(np.arange(2000.0) - 2.0)
    assert b["short_of_propellant"] == 2 and b["probability_no_depletion"] == pytest.approx(0.999)
