"""Per-run vehicle departures (flightsim.deltas): each against an analytic result or an equivalent modified vehicle."""

import math

import numpy as np
import pytest

from flightsim.deltas import VehicleDeltas, run_parameters
from flightsim.earth import Earth
from flightsim.errors import InputError
from flightsim.sim import InitialState, Simulation
from flightsim.vehicle import AeroConfig, EngineGroup, MassElement, VehicleModel, point_mass_props

def _vehicle(core_rows=None, booster_rows=None, cant=0.0):
    """Core (long burn) + booster (short burn, jettisoned) with an aero table: the kernel's paths in one vehicle."""
    core_rows = core_rows if core_rows is not None else np.array(
        [point_mass_props(4000.0, [5.0, 0.0, 0.1], np.diag([2e3, 3e4, 3e4])),
         point_mass_props(24000.0, [4.0, 0.0, 0.05], np.diag([1e4, 1.5e5, 1.5e5]))])
    booster_rows = booster_rows if booster_rows is not None else np.array(
        [point_mass_props(1000.0, [3.0, 0.0, -1.5], np.diag([3e2, 4e3, 4e3])),
         point_mass_props(6000.0, [3.0, 0.0, -1.5], np.diag([1e3, 1.5e4, 1.5e4]))])
    core = MassElement("core", np.array([0.0, 20000.0]), core_rows, 20000.0)
    boost = MassElement("booster", np.array([0.0, 5000.0]), booster_rows, 5000.0, jettison_on_depletion=True)
    g_core = EngineGroup("core engines", 0, 1, 4.0e5, 130.0, 0.5, np.array([0.0, 0.0, 0.0]), gimbal_limit_rad=0.1)
    g_boost = EngineGroup("booster engines", 1, 1, 3.0e5, 400.0, 0.5, np.array([0.0, 0.0, -1.5]),
                          cant_pitch_rad=cant, gimbal_limit_rad=0.1)
    mach = np.array([0.0, 1.0, 5.0])
    alpha = np.radians([0.0, 10.0, 180.0])
    aero = AeroConfig("body", 2.0, mach, alpha, np.full((3, 3), 0.4), np.outer(np.ones(3), 2.0 * np.sin(alpha)),
                      np.full((3, 3), 2.0), out_of_table="clamp")
    return VehicleModel("test", (core, boost), (g_core, g_boost), (aero,))


def _sim(v, **kw):
    return Simulation(v, Earth.wgs84(), dt=0.01, fsw_dt=0.1, record_dt=0.1, alt_min_m=None, stop_on_burnout=False,
                      **kw)


def _ic(n, speed=0.0, pitch=math.radians(90.0)):
    return InitialState.from_geodetic(np.full(n, 0.5), np.full(n, 0.2), np.full(n, 30000.0), (0.0, 0.0, -speed),
                                      (0.0, pitch, 0.0))


def test_nominal_parameters_are_the_model():
    v = _vehicle(cant=0.02)
    pm = run_parameters(v, 3)
    assert pm.shape == (3, 5 + 6 * 2 + 10 * 2)
    assert np.all(pm[:, 0:4] == 1.0) and np.all(pm[:, 4] == 0.0)
    assert np.allclose(pm[:, 5 + 6 + 2:5 + 6 + 4], [math.cos(0.02), math.sin(0.02)], rtol=0, atol=1e-16)
    assert np.all(pm[:, 5 + 12:] == 0.0)


def test_group_thrust_and_mdot_scales_follow_the_rocket_equation():
    """Core alone in vacuum: mass flow 130 s_m kg/s, sensed delta-v = (T s_T / (mdot s_m)) ln(m0 / m1)."""
    v = _vehicle()
    rows = np.array([point_mass_props(4000.0, [5.0, 0.0, 0.0], np.diag([2e3, 3e4, 3e4])),
                     point_mass_props(24000.0, [4.0, 0.0, 0.0], np.diag([1e4, 1.5e5, 1.5e5]))])
    core = MassElement("core", np.array([0.0, 20000.0]), rows, 20000.0)     # thrust line through the cg: no torque
    v1 = VehicleModel("core only", (core,), (v.engine_groups[0],), ())
    sim = Simulation(v1, Earth.wgs84(), dt=0.01, fsw_dt=0.1, record_dt=0.1, alt_min_m=None, stop_on_burnout=False)
    ic = InitialState.from_geodetic([0.5, 0.5], [0.2, 0.2], [300e3, 300e3], (0.0, 0.0, 0.0), (0.0, 1.5, 0.0))
    s_T, s_m = np.array([1.0, 1.03]), np.array([1.0, 0.98])
    T = 10.0
    res = sim.run(ic, T, deltas=VehicleDeltas(thrust_scale={"core engines": s_T}, mdot_scale={"core engines": s_m}))
    for j in range(2):
        m1 = float(res["mass_kg"][j, -1])
        assert m1 == pytest.approx(24000.0 - 130.0 * s_m[j] * T, rel=1e-12)
        # the IMU increments are per frame and recorded every frame: their sum is the sensed delta-v
        dv = np.linalg.norm(np.sum(np.stack([res[f"dv_sensed_{a}_m_s"][j, 1:] for a in "xyz"]), axis=1))
        assert dv == pytest.approx(4.0e5 * s_T[j] / (130.0 * s_m[j]) * math.log(24000.0 / m1), rel=1e-9)


def test_misalignment_tilts_the_thrust_line():
    """Specific force in body axes at t = 0 in vacuum: T (cos d, 0, sin d) / m."""
    v = _vehicle()
    sim = _sim(v)
    ic = InitialState.from_geodetic([0.5], [0.2], [300e3], (0.0, 0.0, 0.0), (0.0, 1.5, 0.0),
                                    prop_kg=np.array([[20000.0, 0.0]]))
    dmis = 0.01
    res = sim.run(ic, 0.1, deltas=VehicleDeltas(misalignment_rad={"core engines": [[dmis, 0.0]]}))
    m = float(res["mass_kg"][0, 0])
    assert res["f_x_m_s2"][0, 0] == pytest.approx(4.0e5 * math.cos(dmis) / m, rel=1e-12)
    assert res["f_z_m_s2"][0, 0] == pytest.approx(4.0e5 * math.sin(dmis) / m, rel=1e-12)
    assert abs(res["f_y_m_s2"][0, 0]) < 1e-12


def test_dry_mass_and_cg_deltas_equal_a_modified_mass_table():
    """A flown delta == flying the vehicle whose element table has the shifted dry structure and the added mass;
    after the booster's jettison its delta leaves with it."""
    dm, dc = 150.0, np.array([0.3, 0.0, -0.05])
    dmb, dcb = 40.0, np.array([-0.2, 0.0, 0.1])
    v = _vehicle()
    d = VehicleDeltas(dry_mass_kg={"core": dm, "booster": dmb}, dry_cg_m={"core": dc, "booster": dcb})
    res = _sim(v).run(_ic(1, 300.0), 20.0, deltas=d)

    def shifted(rows, dm, dc):
        m_d, c_d = rows[0, 0], rows[0, 1:4] / rows[0, 0]
        delta = (point_mass_props(m_d, c_d + dc, np.zeros((3, 3))) - point_mass_props(m_d, c_d, np.zeros((3, 3)))
                 + point_mass_props(dm, c_d + dc, np.zeros((3, 3))))
        return rows + delta
    v0 = _vehicle()
    v2 = _vehicle(shifted(v0.elements[0].props, dm, dc), shifted(v0.elements[1].props, dmb, dcb))
    ref = _sim(v2).run(_ic(1, 300.0), 20.0)
    for k in ("mass_kg", "cg_x_m", "cg_z_m", "Ixx_kg_m2", "Iyy_kg_m2", "Izz_kg_m2", "alt_m", "theta_rad"):
        assert np.allclose(res[k][0], ref[k][0], rtol=1e-12, atol=1e-9), k
    assert any(e["name"] == "jettison" for e in res.events)
    # after the jettison: core (with its delta) only
    core_full = 24000.0 + dm
    assert res["mass_kg"][0, -1] == pytest.approx(core_full - 130.0 * 20.0, rel=1e-9)
    # the core delta moves the centre of mass: analytic at t = 0 (booster full)
    S = v0.elements[0].props[1, 1] + v0.elements[1].props[1, 1] + 4000.0 * dc[0] + dm * (5.0 + dc[0]) \
        + 1000.0 * dcb[0] + dmb * (3.0 + dcb[0])
    M = 24000.0 + 6000.0 + dm + dmb
    assert res["cg_x_m"][0, 0] == pytest.approx(S / M, rel=1e-12)


def test_moved_dry_structure_keeps_its_own_inertia():
    """The dry row moved by dc equals the same body (mass, inertia about its own cg) placed at c + dc."""
    J = np.array([[300.0, 5.0, -2.0], [5.0, 4000.0, 1.0], [-2.0, 1.0, 4100.0]])
    c = np.array([2.0, 0.1, -0.3])
    rows = np.array([point_mass_props(500.0, c, J), point_mass_props(900.0, c, 1.5 * J)])
    v = _vehicle(booster_rows=rows)
    dc = np.array([0.4, -0.2, 0.25])
    pm = run_parameters(v, 1, deltas=VehicleDeltas(dry_cg_m={"booster": dc}, dry_mass_kg={"booster": 20.0}))
    eb = 5 + 12 + 10
    expect = point_mass_props(500.0, c + dc, J) + point_mass_props(20.0, c + dc, np.zeros((3, 3)))
    assert np.allclose(rows[0] + pm[0, eb:eb + 10], expect, rtol=1e-14, atol=1e-9)


def test_xcp_shift_changes_the_aerodynamic_moment_only():
    """Delta M_y = -dx F_z and Delta M_z = dx F_y for a centre of pressure moved by dx along body x."""
    v = _vehicle()
    ic = InitialState.from_geodetic([0.5], [0.2], [3000.0], (200.0, 0.0, -150.0), (0.0, 0.6, 0.1))
    a = _sim(v).run(ic, 0.1)
    b = _sim(v).run(ic, 0.1, deltas=VehicleDeltas(xcp_m=0.5))
    assert abs(a["Fa_z_N"][0, 0]) > 1e3
    assert b["Fa_z_N"][0, 0] == a["Fa_z_N"][0, 0]
    assert b["Ma_y_Nm"][0, 0] - a["Ma_y_Nm"][0, 0] == pytest.approx(-0.5 * a["Fa_z_N"][0, 0], rel=1e-9)
    assert b["Ma_z_Nm"][0, 0] - a["Ma_z_Nm"][0, 0] == pytest.approx(0.5 * a["Fa_y_N"][0, 0], rel=1e-9, abs=1e-6)


def test_batch_runs_fly_their_own_deltas():
    v = _vehicle()
    d = VehicleDeltas(thrust_scale={"booster engines": [1.0, 1.05]}, dry_mass_kg={"core": [0.0, 200.0]})
    both = _sim(v).run(_ic(2, 300.0), 5.0, deltas=d)
    alone = _sim(v).run(_ic(1, 300.0), 5.0, deltas=VehicleDeltas(thrust_scale={"booster engines": 1.05},
                                                                 dry_mass_kg={"core": 200.0}))
    assert np.array_equal(both.x[1], alone.x[0])
    assert np.max(np.abs(both.x[0, -1, :3] - both.x[1, -1, :3])) > 1.0      # metres apart after 5 s


@pytest.mark.parametrize("deltas, field", [
    (VehicleDeltas(thrust_scale={"main": 1.0}), r"deltas.thrust_scale\['main'\]"),
    (VehicleDeltas(mdot_scale={"core engines": -1.0}), r"deltas.mdot_scale\['core engines'\]"),
    (VehicleDeltas(misalignment_rad={"core engines": [0.2, 0.0]}), r"deltas.misalignment_rad"),
    (VehicleDeltas(misalignment_rad={"core engines": [0.0, 0.0, 0.0]}), r"deltas.misalignment_rad.*shape"),
    (VehicleDeltas(dry_mass_kg={"core": -5000.0}), r"deltas.dry_mass_kg\['core'\]"),
    (VehicleDeltas(dry_cg_m={"core": [np.nan, 0, 0]}), r"deltas.dry_cg_m\['core'\]"),
    (VehicleDeltas(dry_mass_kg={"engine": 1.0}), r"deltas.dry_mass_kg\['engine'\]"),
    (VehicleDeltas(xcp_m=[0.1, 0.2, 0.3]), r"deltas.xcp_m.shape"),
])
def test_bad_deltas_are_refused_with_the_field_named(deltas, field):
    with pytest.raises(InputError, match=field):
        _sim(_vehicle()).run(_ic(2), 0.1, deltas=deltas)
