"""Predictive 3DOF simulation: analytic vertical rise, moment balance, kinematics of the kick, conservation of
mass, Q-alpha limiting, batch = single, partial boost = entire boost, step convergence, bad input."""

import math
from types import SimpleNamespace

import numpy as np
import pytest

from flightsim.atmosphere import US76
from flightsim.constants import DEG, FT, LB, PSF_DEG
from flightsim.errors import InputError
from flightsim.vehicle import AeroConfig, EngineGroup, MassElement, VehicleModel, point_mass_props
from gnc.guidance.atmospheric import kick_attitude
from gnc.planning import predictive as P
from test_predictive_helpers import ENGINE_MDOT, ENGINE_T_VAC, SPHERE, als_like_vehicle, make_model

QA = 2750 * PSF_DEG


def _symmetric_vehicle(aero_zero=True):
    """One element on the axis, engines on the axis without cant, no aerodynamic force, no nozzle exit area."""
    ps = np.linspace(0, 500e3, 6)
    rows = [point_mass_props(50e3 + p, [20.0, 0.0, 0.0], np.diag([1e6, 5e7 + 100 * p, 5e7 + 100 * p])) for p in ps]
    el = MassElement("tank", ps, np.array(rows), 500e3)
    eg = EngineGroup("e", 0, 3, ENGINE_T_VAC, ENGINE_MDOT, 0.0, [0, 0, 0], 0.0, 0.0, 9 * DEG)
    mach = np.array([0.0, 10.0])
    alpha = np.array([0.0, 1.0])
    z = np.zeros((2, 2))
    aero = AeroConfig("none", 10.0, mach, alpha, z, z, z + 20.0, out_of_table="clamp")
    return VehicleModel("symmetric", (el,), (eg,), (aero,))


def _model(vehicle, **kw):
    nonrot = SimpleNamespace(mu=SPHERE.mu, a=SPHERE.a, f=0.0, omega=0.0)
    return P.PredictiveModel(vehicle, earth=nonrot, atmosphere=US76(), site=P.LaunchSite(0.0, math.pi / 2),
                             target=P.InsertionTarget(148e3, 7800.0), **kw)


def test_vertical_rise_matches_rocket_equation():
    # vertical flight, no aero, thrust along the axis: v = ve ln(m0/m) - g t, h = ve (t + m/mdot ln(m/m0)) - g t^2/2
    v = _symmetric_vehicle()
    mod = _model(v, earth_model="flat", dt_launch=0.1, h_tower_m=400 * FT)
    r = mod.run(P.profile_rows(88 * DEG, 5 * DEG, 5 * DEG, QA), record=True, max_records=4000)
    tr = r.trajectory(0)
    m0 = 550e3
    mdot = 3 * ENGINE_MDOT
    ve = ENGINE_T_VAC / ENGINE_MDOT
    g = SPHERE.mu / SPHERE.a ** 2

    def h(t):
        m = m0 - mdot * t
        return ve * (t + m / mdot * math.log(m / m0)) - 0.5 * g * t * t

    from scipy.optimize import brentq
    t_star = brentq(lambda t: h(t) - 400 * FT, 0.1, 60.0)
    i2 = int(np.argmax(tr["phase"] == 2))
    # gravity varies by 2h/R = 4e-5 over the rise; the tower-clearance step cut is exact to the RK4 error
    assert tr["t_s"][i2] == pytest.approx(t_star, abs=2e-3)
    assert tr["alt_m"][i2] == pytest.approx(400 * FT, abs=1e-3)
    assert tr["mass_kg"][i2] == pytest.approx(m0 - mdot * tr["t_s"][i2], rel=1e-12)
    k = i2 - 5
    vel = ve * math.log(m0 / (m0 - mdot * tr["t_s"][k])) - g * tr["t_s"][k]
    assert tr["v_m_s"][k] == pytest.approx(vel, rel=2e-4)
    assert np.all(np.abs(tr["delta_rad"][:i2]) < 1e-12)          # symmetric vehicle: no deflection needed


def test_balance_solves_the_moment_equation():
    eg_f = np.array([[3e6, 0, 0, 0.0, 0.0, 5 * DEG, 9 * DEG], [7e6, 0, 0, 0.0, -9.75, 5 * DEG, 9 * DEG]])
    Tg = eg_f[:, 0].copy()
    on = np.ones(2, bool)
    for cx, cz, D in [(30.6, -4.05, 0.0), (35.0, -2.0, 2e7), (40.0, -1.0, -3e7)]:
        d = P._balance(Tg, on, eg_f, cx, cz, D)
        M = sum(T * ((eg_f[g, 4] - cz) * math.cos(eg_f[g, 5] + d) - (eg_f[g, 3] - cx) * math.sin(eg_f[g, 5] + d))
                for g, T in enumerate(Tg))
        assert M == pytest.approx(D, abs=1e-6 * max(1.0, abs(D)))
        assert abs(d) <= 9 * DEG
    # lift-off geometry of the A.L.S.: with no demanded moment and one cant c for both groups the resultant passes
    # through the cg, tan(c + d) = sum T (z_g - cz) / sum T (x_g - cx) (about +0.18 deg about the 5 deg cant);
    # the moment residual of the solver (above) is 1e-6 N m against dM/dd ~ 3e8 N m/rad
    cx, cz = 30.6256, -4.0509
    d = P._balance(Tg, on, eg_f, cx, cz, 0.0)
    exact = math.atan(np.sum(Tg * (eg_f[:, 4] - cz)) / np.sum(Tg * (eg_f[:, 3] - cx))) - 5 * DEG
    assert d == pytest.approx(exact, abs=1e-12)
    # saturation at the gimbal limit
    assert P._balance(Tg, on, eg_f, 30.0, -4.0, 1e10) == pytest.approx(9 * DEG)


@pytest.fixture(scope="module")
def als_run():
    mod = make_model(dt=1.0)
    rows = P.profile_rows(88 * DEG, 6.25 * DEG, 9.0 * DEG, QA, alpha_max_rad=30 * DEG)
    return mod, rows, mod.run(rows, record=True)


def test_reaches_orbit_and_conserves_mass(als_run):
    mod, rows, r = als_run
    assert r.status[0] == 0, P.STATUS_NAMES[int(r.status[0])]
    v = mod.vehicle
    core, boost, pay = v.elements
    tf = r.t_final_s[0]
    mdot_core = 3 * ENGINE_MDOT
    # jettisoned booster (dry + all propellant), core propellant burnt at a constant rate from lift-off to cut-off
    m_expect = (core.props[0, 0] + pay.props[0, 0]) + (core.prop_initial_kg - mdot_core * tf)
    assert r.on_orbit_mass_kg[0] == pytest.approx(m_expect, rel=1e-9)
    tr = r.trajectory(0)
    # booster separation at its depletion time, 1,500,000 lb / (7 x 1,427 lb/s)
    i_sep = int(np.argmax(np.diff(tr["mass_kg"]) < -3e4))
    t_dep = boost.prop_initial_kg / (7 * ENGINE_MDOT)
    assert tr["t_s"][i_sep + 1] == pytest.approx(t_dep, abs=1e-6)
    # insertion: altitude and speed near the target (PEG cut-off)
    assert tr["alt_m"][-1] == pytest.approx(148e3, abs=500.0)


def test_kick_kinematics_match_the_flight_software(als_run):
    mod, rows, r = als_run
    tr = r.trajectory(0)
    k2 = np.flatnonzero(tr["phase"] == 2)
    t0 = tr["t_s"][k2[0]]
    th = kick_attitude(tr["t_s"][k2] - t0, 8.0, math.pi / 2, 88 * DEG)
    # default attitude reference 'thrust': the body follows the kick plus the flight software's eps_T, the offset
    # of the thrust resultant trimmed for the thrust moment alone (gnc.control.onboard), computed independently
    # here by vehicles.model.thrust_axis_offset from the mass properties of the nominal schedule (both groups are
    # the same engine, so eps_T does not depend on the ambient pressure); the predictive model interpolates its
    # mass-property tables linearly between 1-s rows: 1e-6 rad
    from vehicles.model import mass_properties_along, nominal_schedule, thrust_axis_offset
    v = mod.vehicle
    sch = nominal_schedule(v, tr["t_s"][k2])
    _, c_B, _ = mass_properties_along(v, sch.prop_kg, sch.attached)
    eps, _ = thrust_axis_offset(v, c_B, 101325.0)
    np.testing.assert_allclose(tr["theta_rad"][k2] - th, eps, atol=1e-6)
    assert np.all(eps > 4 * DEG)                                  # A.L.S.-like: eps_T of about 5 deg
    # the deflection flown balances the aerodynamic moment and the kick's pitch acceleration too, so the thrust
    # points off the command by their trim: 0.05 deg at the start of the kick, up to 0.2 deg as Q grows (the
    # 6DOF flies the same law: 0.16-0.24 deg in the A.L.S. kick)
    off = np.abs(tr["thrust_pitch_rad"][k2] - th)
    assert 0.01 * DEG < off.max() < 0.3 * DEG
    mod2 = make_model(dt=1.0, attitude_reference="body")
    r2 = mod2.run(P.profile_rows(86 * DEG, 19.7 * DEG, 14 * DEG, QA, alpha_max_rad=30 * DEG),
                  record=True).trajectory(0)
    k2 = np.flatnonzero(r2["phase"] == 2)
    th = kick_attitude(r2["t_s"][k2] - r2["t_s"][k2[0]], 8.0, math.pi / 2, 86 * DEG)
    np.testing.assert_allclose(r2["theta_rad"][k2], th, atol=1e-12)


def test_qalpha_limit_respected(als_run):
    mod, rows, r = als_run
    tr = r.trajectory(0)
    k3 = tr["phase"] == 3
    assert np.max(tr["qalpha_Pa_rad"][k3]) <= QA * (1 + 1e-9)
    # and it is reached (the limit binds around maximum dynamic pressure)
    assert np.max(tr["qalpha_Pa_rad"][k3]) >= 0.999 * QA
    # bucket: alpha_1 until limiting starts, alpha_2 at the end of phase 3 (unless limited)
    first = np.flatnonzero(k3)[0]
    assert tr["alpha_rad"][first] == pytest.approx(6.25 * DEG, abs=1e-9)
    assert tr["limiting_started"][np.flatnonzero(k3)[-1]] == 1.0


def test_batch_equals_single():
    mod = make_model(dt=1.0)
    rows = P.profile_rows(np.array([88, 88, 89]) * DEG, np.array([6.0, 6.25, 5.5]) * DEG, 9 * DEG, QA,
                          alpha_max_rad=30 * DEG)
    rb = mod.run(rows)
    for i in range(3):
        r1 = mod.run(rows[i:i + 1])
        assert r1.on_orbit_mass_kg[0] == rb.on_orbit_mass_kg[i]      # bitwise
    assert mod.evaluations == 6


def test_partial_boost_from_a_recorded_state(als_run):
    mod, rows, r = als_run
    tr = r.trajectory(0)
    v = mod.vehicle
    for t_start in (40.0, 80.0, 130.0):
        k = int(np.argmin(np.abs(tr["t_s"] - t_start)))
        t = tr["t_s"][k]
        gam = tr["gamma_rad"][k]
        prop = [v.elements[0].prop_initial_kg - 3 * ENGINE_MDOT * t,
                max(v.elements[1].prop_initial_kg - 7 * ENGINE_MDOT * t, 0.0), 0.0]
        att = (True, prop[1] > 0, True)
        st = P.PlanarState(t, tr["downrange_m"][k], tr["alt_m"][k], tr["v_m_s"][k] * math.cos(gam),
                           tr["v_m_s"][k] * math.sin(gam), tuple(prop), att, phase=int(tr["phase"][k]),
                           limiting_started=bool(tr["limiting_started"][k]))
        rp = mod.run(rows, st)
        assert rp.status[0] == 0
        # same trajectory continued. Before phase 4 (PEG from 120 s) it is the same computation from a state
        # rebuilt from the record on the same step grid: the same result to the round-off of that rebuild
        # (measured 1e-14; 1e-10 leaves room for the closed loop to amplify it). Inside phase 4 PEG cold-starts
        # and its 6-s update schedule shifts (1.9e-4 at 130 s); that is bounded by the earlier 6e-4 only
        tol = 1e-10 if t_start < 120 else 6e-4
        assert rp.on_orbit_mass_kg[0] == pytest.approx(r.on_orbit_mass_kg[0], rel=tol), t_start


def test_step_convergence():
    rows = P.profile_rows(88 * DEG, 6.25 * DEG, 9 * DEG, QA, alpha_max_rad=30 * DEG)
    m = {dt: make_model(dt=dt).run(rows).on_orbit_mass_kg[0] for dt in (0.1, 0.5, 1.0)}
    # converging (measured: 0.01 kg at 0.5 s, 0.27 kg at 1 s, ratio ~22 ~ 2^4), and the design step of 1 s within
    # the README's "steps of 0.1-1.0 s agree to 0.001 %" (measured 1.7e-4 %)
    assert abs(m[0.5] - m[0.1]) < abs(m[1.0] - m[0.1])
    assert m[1.0] == pytest.approx(m[0.1], rel=1e-5)


def test_failure_ranks_below_insertion():
    mod = make_model(dt=1.0)
    rows = P.profile_rows(88 * DEG, np.array([2.0, 6.25, 14.0]) * DEG, 9 * DEG, QA, alpha_max_rad=30 * DEG)
    r = mod.run(rows)
    assert r.status[0] != 0 and r.status[1] == 0 and r.status[2] != 0
    assert r.on_orbit_mass_kg[0] < r.on_orbit_mass_kg[1] and r.on_orbit_mass_kg[2] < r.on_orbit_mass_kg[1]


def test_bad_input():
    mod = make_model(dt=1.0)
    with pytest.raises(InputError):
        make_model(dt=2.0)
    with pytest.raises(InputError):
        mod.run(np.zeros((2, 3)))
    with pytest.raises(InputError):
        mod.run(P.profile_rows(88 * DEG, 0.1, 0.1, QA), P.PlanarState(0, 0, 0, 0, 0, (1.0,), (True,)))
    with pytest.raises(InputError):
        P.PlanarState(0, 0, 0, 0, 0, (1.0,), (True,), phase=7)
    with pytest.raises(InputError):
        P.profile_rows(88 * DEG, 0.1, 0.1, QA, shape="spiral")


def test_planar_state_from_inertial_geometry():
    # site on the equator at x, launch east: pitch plane = equatorial plane, downrange along +y at t = 0
    R = 6.4e6
    om = 7.292115e-5
    r0 = np.array([R, 0.0, 0.0])
    ang = 0.01
    h = 50e3
    r = (R + h) * np.array([math.cos(ang), math.sin(ang), 0.0])
    v_rel_h, v_rel_v = 1500.0, 300.0
    up = r / np.linalg.norm(r)
    e = np.array([-math.sin(ang), math.cos(ang), 0.0])
    v = v_rel_h * e + v_rel_v * up + np.cross([0, 0, om], r)
    st = P.planar_state_from_inertial(100.0, r, v, r0, math.pi / 2, 0.0, om, R, (1.0, 2.0), (True, False), phase=4)
    assert st.downrange_m == pytest.approx(R * ang, rel=1e-12)
    assert st.alt_m == pytest.approx(h, rel=1e-12)
    assert st.v_horizontal_m_s == pytest.approx(v_rel_h, rel=1e-12)
    assert st.v_vertical_m_s == pytest.approx(v_rel_v, rel=1e-12)
    assert st.phase == 4 and st.attached == (True, False)


def test_planar_state_from_inertial_uses_the_plumb_line_at_the_site():
    """The model's vertical at lift-off is the site's plumb line (its gravity lies along it; on WGS-84 with J2 and
    rotation the effective gravity is along the geodetic normal), so a vehicle rising along the geodetic normal
    at Vandenberg (34.63 deg, azimuth 186.2 deg) is a vertical rise in the model: v_horizontal 0. With the
    geocentric radial as the vertical (the former map) it is 0.180 deg off, v_horizontal = -30 sin(0.180 deg)
    cos(6.2 deg) = -0.093 m/s (uprange). Bound 1e-9 m/s (the map is exact; rounding of 6.4e6 m positions and
    30 m/s velocities is < 1e-8 m in position, 1e-12 in the unit vectors). A planar state put into ECI with
    the same frame maps back to itself (1e-6 m, 1e-9 m/s: float rounding of the 6.4e6 m positions)."""
    from flightsim.frames import ecef_from_geodetic
    from flightsim.earth import Earth
    E = Earth.wgs84()
    lat, lon, az = 34.632 * DEG, -120.611 * DEG, 186.2 * DEG
    r0 = np.asarray(ecef_from_geodetic(np.array([lat]), np.array([lon]), np.array([100.0]), E.a, E.f)).reshape(3)
    R = float(np.linalg.norm(r0)) - 100.0
    om = np.array([0.0, 0.0, E.omega])
    up0, d0, n = P.pitch_plane_frame(r0, az, lat)
    # geodetic normal: 0.180 deg from the geocentric radial at this latitude
    assert math.degrees(math.acos(float(up0 @ r0) / np.linalg.norm(r0))) == pytest.approx(0.1797, abs=5e-4)
    r = r0 + 100.0 * up0
    v = 30.0 * up0 + np.cross(om, r)
    st = P.planar_state_from_inertial(5.0, r, v, r0, az, lat, E.omega, R, (1.0,), (True,), phase=1)
    assert abs(st.v_horizontal_m_s) < 1e-9
    assert st.v_vertical_m_s == pytest.approx(30.0, abs=1e-9)
    assert abs(st.downrange_m) < 1e-6 and st.alt_m == pytest.approx(100.0, abs=1e-6)
    # round trip of a downrange state (phi, h, v_h, v_v) through the model frame
    phi, h, vh, vv = 0.004, 20e3, 600.0, 450.0
    u = math.sin(phi) * d0 + math.cos(phi) * up0
    e = math.cos(phi) * d0 - math.sin(phi) * up0
    r = r0 - R * up0 + (R + h) * u + 250.0 * n          # cross-range offset: projected out
    v = vh * e + vv * u + np.cross(om, r)
    st = P.planar_state_from_inertial(60.0, r, v, r0, az, lat, E.omega, R, (1.0,), (True,))
    assert st.downrange_m == pytest.approx(R * phi, abs=1e-6)
    assert st.alt_m == pytest.approx(h, abs=1e-6)
    assert st.v_horizontal_m_s == pytest.approx(vh, abs=1e-9)
    assert st.v_vertical_m_s == pytest.approx(vv, abs=1e-9)


def test_phase4_flies_about_the_geocentre():
    """Phases 1-3 fly the frame whose vertical at the site is its plumb line; phase 4 flies about the Earth's
    centre, which lies radius_m from the site along the geocentric radial, 0.180 deg off the plumb line at
    34.63 deg on WGS-84 (lat - atan((1 - f)^2 tan lat), exact for the ellipsoid's normal at zero height; checked
    against the angle between the WGS-84 site's position and its geodetic normal to 2e-6 deg). The model moves its
    state there when phase 4 begins (cfg C_GCX, C_GCZ), and planar_state_from_inertial maps a phase-4 state in
    those axes about the geocentre: the site on the radial at the model's offset angle (1e-6 m), a velocity along
    the geocentric radial vertical (1e-9 m/s). On a sphere the offset is zero."""
    from flightsim.frames import ecef_from_geodetic
    from flightsim.earth import Earth
    E = Earth.wgs84()
    lat, lon, az = 34.632 * DEG, -120.611 * DEG, 186.2 * DEG
    r0 = np.asarray(ecef_from_geodetic(np.array([lat]), np.array([lon]), np.array([0.0]), E.a, E.f)).reshape(3)
    R = float(np.linalg.norm(r0))
    up0, d0, n = P.pitch_plane_frame(r0, az, lat)
    dev = lat - math.atan((1 - E.f) ** 2 * math.tan(lat))
    assert math.degrees(dev) == pytest.approx(math.degrees(math.acos(float(up0 @ r0) / R)), abs=2e-6)
    mod = make_model(dt=1.0, geocentre_offset_rad=dev)
    assert mod.geocentre_offset_rad == dev and make_model(dt=1.0).geocentre_offset_rad == 0.0
    assert mod._cfg[P.C_GCX] == pytest.approx(mod.radius_m * math.sin(dev) * math.cos(mod.site.azimuth_rad), abs=1e-6)
    assert mod._cfg[P.C_GCZ] == pytest.approx(mod.radius_m * (1 - math.cos(dev)), rel=1e-12)
    cx, cz = math.sin(dev) * math.cos(az), 1 - math.cos(dev)         # the same offset for this site and azimuth
    om = np.array([0.0, 0.0, E.omega])
    r = r0 * (1.0 + 100e3 / R)
    v = 300.0 * r0 / R + np.cross(om, r)
    st = P.planar_state_from_inertial(150.0, r, v, r0, az, lat, E.omega, R, (1.0,), (True,), alt_m=100e3, phase=4)
    # the site's radial in the model's phase-4 frame: centre at (C_GCX, C_GCZ) below the site (0, R)
    assert st.downrange_m == pytest.approx(R * math.atan2(-cx, 1.0 - cz), abs=1e-6)
    # (the geocentric radial leaves the pitch plane by sin(0.18 deg) sin(Az) = 3.4e-4 rad: projected out)
    cn = float(r0 @ n) / R
    assert abs(st.v_horizontal_m_s) < 1e-9
    assert st.v_vertical_m_s == pytest.approx(300.0 * math.sqrt(1.0 - cn * cn), abs=1e-9)


def test_sixdof_series_flight_path_angle_is_signed_in_the_pitch_plane():
    """The 6DOF's flight-path angle compared with the model's is signed in the pitch plane: a vehicle moving
    uprange (north for the 186.2 deg launch), 89 deg up from the uprange horizontal, has 91 deg, not 89 (the
    unsigned atan2(-v_D, |v_h|) folds it back below 90). Exact geometry: bound 1e-12 rad."""
    from runs.studies.predictive_vs_6dof import sixdof_series
    az = 186.2 * DEG
    g = np.array([89.0, 91.0, 45.0, 135.0]) * DEG
    V = 50.0
    vh = V * np.cos(g)                                    # along the launch direction (negative: uprange)
    ch = {"vN_m_s": vh * math.cos(az), "vE_m_s": vh * math.sin(az), "vD_m_s": -V * np.sin(g),
          "alpha_rad": np.zeros(4), "alt_m": np.zeros(4), "delta_core engines_pitch_rad": np.zeros(4)}
    class Res(dict):
        t = np.arange(4.0)
        state_names = list(ch)
    out = sixdof_series(Res({k: v[None, :] for k, v in ch.items()}), az)
    assert np.max(np.abs(out["gamma"] - g)) < 1e-12


def test_body_pointing_in_phase_4_costs_mass(als_run):
    mod, rows, r = als_run
    body = make_model(dt=1.0, exo_pointing="body").run(rows)
    # the thrust then misses PEG's direction by eps_T (5-9 deg): a steering loss
    assert body.status[0] == 0
    assert body.on_orbit_mass_kg[0] < r.on_orbit_mass_kg[0]


def test_thrust_scale_moves_the_tower_clearance_as_the_rocket_equation_says():
    """``PredictiveModel.with_thrust_scale(k)``: every group's vacuum thrust times k at the nominal mass flow (the
    6DOF's thrust multiplier, T = k n T_vac - p A_exit). Checked on the vertical rise of the A.L.S. to 400 ft:
    the clearance time of the predictive model (event located inside its step) against a vertical point mass from
    rest with the same thrust law, integrated by solve_ivp. The point mass leaves out drag (< 0.3 % of the thrust
    below 40 m/s), the Earth's rotation and the round Earth: measured -0.008 / -0.010 s (0.1 %) on the times
    themselves (7.982 / 8.330 s against 7.990 / 8.339 s), nearly the same for both thrusts, so their ratio
    (1.0436 for k = 0.98) agrees to 1.2e-4; bound 5e-4."""
    from scipy.integrate import solve_ivp
    from flightsim.constants import G0
    from runs.commands.design import build_model
    m1 = build_model(wind_scale=0.0, like_for_like=True)
    atm = US76()
    veh = m1.vehicle
    m0 = veh.mass_properties([e.prop_initial_kg for e in veh.elements])[0]
    mdot = sum(g.n_engines * g.mdot_kg_s for g in veh.engine_groups)
    rows = P.profile_rows(86 * DEG, 8 * DEG, 8 * DEG, QA)

    def t_clear_model(k):
        tr = (m1 if k == 1.0 else m1.with_thrust_scale(k)).run(rows, record=True).trajectory(0)
        return float(tr["t_s"][np.argmax(tr["phase"] == 2)])

    def t_clear_ode(k):
        def f(t, y):
            p = float(atm.properties(max(y[0], 0.0))[1])
            T = sum(g.n_engines * (k * g.thrust_vac_N - p * g.exit_area_m2) for g in veh.engine_groups)
            return [y[1], T / (m0 - mdot * t) - G0]
        hit = lambda t, y: y[0] - m1.h_tower_m   # noqa: E731
        hit.terminal = True
        return float(solve_ivp(f, (0.0, 30.0), [0.0, 0.0], events=hit, rtol=1e-10, atol=1e-8).t_events[0][0])
    a1, a2 = t_clear_model(1.0), t_clear_model(0.98)
    b1, b2 = t_clear_ode(1.0), t_clear_ode(0.98)
    assert a1 == pytest.approx(b1, rel=5e-3) and a2 == pytest.approx(b2, rel=5e-3)
    assert a2 / a1 == pytest.approx(b2 / b1, abs=5e-4)
    assert b2 / b1 > 1.03                                 # the check has something to see: 4 % longer
    with pytest.raises(InputError):
        m1.with_thrust_scale(0.0)


def test_kick_end_blend_is_flown_as_the_flight_software_blends(als_run):
    """PredictiveModel(kick_blend_s=4): phase 3 starts on the kick's end attitude (the unblended model steps to
    gamma_air + alpha_1 there: 0.40 deg on this vehicle) and reaches the alpha law at the blend's end, a step
    boundary (alpha_1 exactly from there until Q-alpha limiting); in between the attitude is the blend
    (gnc.guidance.atmospheric.blend_weight_s) of the held attitude and gamma_air + alpha_1, off alpha_1."""
    from gnc.guidance import atmospheric as ga
    _, rows, r0 = als_run
    mod = make_model(dt=1.0, kick_blend_s=4.0)
    tr = mod.run(rows, record=True).trajectory(0)
    t0 = r0.trajectory(0)
    k3 = np.flatnonzero(tr["phase"] == 3)
    t_k = tr["t_s"][k3[0]]                            # the kick's end: the first record with the phase-3 law
    j2, j3 = np.flatnonzero(t0["phase"] == 2)[-1], np.flatnonzero(t0["phase"] == 3)[0]
    assert t0["t_s"][j3] == pytest.approx(t_k, abs=1e-9)
    step0 = t0["alpha_rad"][j3] - t0["alpha_rad"][j2]            # unblended: alpha_1 at once
    assert t0["alpha_rad"][j3] == pytest.approx(6.25 * DEG, abs=1e-9) and abs(step0) > 0.3 * DEG
    n_blend = 0
    for k in k3:
        if tr["limiting_started"][k] > 0.5:
            break
        w = ga.blend_weight_s(tr["t_s"][k] - t_k, 4.0)[0]
        if w >= 1.0:
            assert tr["alpha_rad"][k] == pytest.approx(6.25 * DEG, abs=1e-9)
        else:
            n_blend += 1
            # still on the way (the attitude is blended, not alpha: holding theta_f while the path turns down
            # raises alpha, 6.34 deg against alpha_1 = 6.25 on this vehicle)
            assert abs(tr["alpha_rad"][k] - 6.25 * DEG) > 1e-4
    assert n_blend >= 3
    assert np.any(np.isclose(tr["t_s"][k3], t_k + 4.0, atol=1e-9, rtol=0.0))   # the blend's end: a step boundary
