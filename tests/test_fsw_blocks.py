"""The blocks of the atmospheric flight software alone (gnc.fsw.atmospheric_phases.BLOCKS) and their composition.

Each block is a compiled scalar function with named parameter/state records and typed messages; these tests
drive one block with hand-made messages against an analytic result. The closed loop is in
tests/test_atmospheric_closed_loop.py and tests/test_ascent.py; the estimators' filter designs in
tests/test_estimators.py.
"""

import inspect
import math
import re

import numpy as np
import pytest
from numba import njit

from flightsim.errors import InputError
from gnc.fsw import compiled_frame as FK
from gnc.fsw import messages as MSG
from gnc.control import attitude as C
from gnc.control.onboard import ONB_STATE, OnboardModel, onboard, onboard_params, pack_onboard
from gnc.fsw.atmospheric_phases import BLOCKS
from gnc.guidance import atmospheric as G
from gnc.navigation import airdata as AD
from gnc.navigation import filters as F
from vehicles import load_vehicle

DEG = math.pi / 180


@pytest.fixture(scope="module")
def model():
    return OnboardModel.from_vehicle(load_vehicle("als"))


def test_frame_runs_the_slots_in_the_declared_order():
    """The frame code calls the slots in the order of BLOCKS (the documented reasons refer to that order)."""
    src = inspect.getsource(FK._frame_pre) + inspect.getsource(FK._frame_post)
    calls = [m.group(1) for m in re.finditer(r"\b(" + "|".join(FK.SLOTS) + r")\(", src)]
    assert [c.lower() for c in calls] == [b[0] for b in BLOCKS]
    with pytest.raises(InputError):
        FK.make_frame(no_such_slot=G.hold_attitude)


def test_onboard_block_thrust_mass_and_trimmed_resultant(model):
    """Thrust = Tvac - p Aexit per running group, shared equally by its actuators (engines with their own
    gimbal); mass row = the schedule; the trimmed resultant's moment is zero (eps_T is the angle of a force
    through the centre of mass)."""
    tab = pack_onboard(model)
    p = onboard_params(model, True).view(np.recarray)[0]
    s = MSG.record(ONB_STATE)
    onb = MSG.record(MSG.ONBOARD)
    G_ = model.n_groups
    A_ = model.n_act
    ag = model.actuator_group
    on = np.ones(G_, bool)
    on[-1] = False
    onboard(p, s, tab, 20.0, True, 0.1, 5000.0, np.zeros((A_, 2)), np.zeros((A_, 2)), on, onb, np.zeros(3))
    pa = model.atmosphere_at(np.array([5000.0]))[0, 0]
    Tg = np.maximum(model.Tvac - pa * model.Aexit, 0.0) * on
    T = Tg[ag] / np.bincount(ag)[ag]
    assert onb.n_act == A_ and onb.n_groups == G_
    assert np.allclose(onb.thrust[:A_], T, rtol=1e-15)
    assert np.allclose(np.bincount(ag, weights=onb.thrust[:A_]), Tg, rtol=1e-15)
    row, cfg = model.mass_at(20.0)
    assert np.allclose(onb.dy[:A_], model.actuator_positions[:, 1] - row[2], atol=1e-12)
    assert onb.m == row[0] and onb.cfg == cfg and onb.J[1] == row[5]
    # eps_T: the thrust at cant + trim passes through the centre of mass
    cant = model.cant_pitch[ag]
    d, _ = C.pitch_trim(T[None, :], onb.dx[:A_], onb.dz[:A_], cant)
    e = cant + d[0]
    M = np.sum(T * (onb.dz[:A_] * np.cos(e) - onb.dx[:A_] * np.sin(e)))
    assert abs(M) < 1e-9 * np.sum(T) * 40.0
    assert onb.eps_T == pytest.approx(math.atan2(np.sum(T * np.sin(e)), np.sum(T * np.cos(e))), abs=1e-15)



def test_onboard_block_thrust_force_with_distinct_deflections(model):
    """Every actuator at its own deflection, two of them equal (the block evaluates the cos/sin of a run of
    equal angles and the lag decay of equal time constants once): the thrust force and moment are the sums of
    each line's ``T (cos ep cos ey, sin ey, sin ep cos ey)`` at its frame-averaged deflection
    (``actuator_average_s``) and its moment about the centre of mass."""
    from gnc.control.onboard import actuator_average_s
    tab = pack_onboard(model)
    p = onboard_params(model, True).view(np.recarray)[0]
    s = MSG.record(ONB_STATE)
    onb = MSG.record(MSG.ONBOARD)
    A_ = model.n_act
    on = np.ones(model.n_groups, bool)
    rng = np.random.default_rng(5)
    d_start = rng.uniform(-2.0, 2.0, (A_, 2)) * DEG
    d_end = rng.uniform(-2.0, 2.0, (A_, 2)) * DEG
    cmd = rng.uniform(-3.0, 3.0, (A_, 2)) * DEG
    d_end[1], d_start[1], cmd[1] = d_end[0], d_start[0], cmd[0]
    onboard(p, s, tab, 19.9, True, 0.1, 5000.0, d_start, cmd, on, onb, np.zeros(3))
    onboard(p, s, tab, 20.0, False, 0.1, 5000.0, d_end, cmd, on, onb, np.zeros(3))
    acts = tab.acts
    F = np.zeros(3)
    Mt = np.zeros(3)
    for a in range(A_):
        dp = actuator_average_s(d_start[a, 0], cmd[a, 0], d_end[a, 0], acts[a, 6], acts[a, 7], 0.1)
        dyw = actuator_average_s(d_start[a, 1], cmd[a, 1], d_end[a, 1], acts[a, 6], acts[a, 7], 0.1)
        ep, ey = acts[a, 3] + dp, acts[a, 4] + dyw
        f = onb.thrust[a] * np.array([math.cos(ep) * math.cos(ey), math.sin(ey), math.sin(ep) * math.cos(ey)])
        F += f
        Mt += np.cross([onb.dx[a], onb.dy[a], onb.dz[a]], f)
    assert np.allclose(onb.F_thr, F, rtol=1e-13, atol=0.0)
    assert np.allclose(onb.M_thr, Mt, rtol=1e-12, atol=1e-9 * np.abs(Mt).max())


@pytest.mark.parametrize("e_deg", [0.3, -0.45, 0.8, -2.5, 6.0])
def test_actuator_average_is_the_mean_of_the_exact_lag(e_deg):
    """The onboard block's frame average of the actuator (``actuator_average_s``, closed form) is the mean over
    the frame of the truth's exact actuator solution (``flightsim.kernel.actuator_exact``, lag 0.05 s, rate 10
    deg/s, 0.1 s frame) plus half the measured end's difference from the model's end: inside the band (|e| <=
    0.5 deg), beyond it with the rate-limit corner inside the frame (0.8, -2.5 deg) and rate-limited all the frame
    (6 deg). Reference: the composite trapezoid of actuator_exact on 40,001 points (error ~h^2 |d''| T / 12 <
    1e-13 rad, the kink adds ~h^2 rate / 8 < 1e-11 rad); tolerance 1e-10 rad. The substep form of earlier
    sessions (``actuator_average_substeps``) converges to it: 10 substeps within 0.4 % of |e| (their trapezoid
    and the corner switched at a substep boundary), 100 within 0.005 %, and the error falls by >= 20 x."""
    from flightsim.kernel import actuator_exact
    from gnc.control.onboard import actuator_average_s, actuator_average_substeps
    tau, rate, T = 0.05, 10.0 * DEG, 0.1
    d0 = 0.4 * DEG
    c = d0 + e_deg * DEG
    s = np.linspace(0.0, T, 40001)
    dec = np.exp(-s / tau)
    d = np.array([actuator_exact(d0, c, si, tau, rate, di) for si, di in zip(s, dec)])
    mean_exact = np.trapezoid(d, s) / T
    d_end = d[-1] + 0.02 * DEG              # a measured end off the model's: half of it is added
    got = actuator_average_s(d0, c, d_end, tau, rate, T)
    assert got == pytest.approx(mean_exact + 0.5 * (d_end - d[-1]), abs=1e-10)
    err10 = abs(actuator_average_substeps(d0, c, d_end, tau, rate, T, 10) - got)
    err100 = abs(actuator_average_substeps(d0, c, d_end, tau, rate, T, 100) - got)
    e = abs(e_deg) * DEG
    assert err10 < 4e-3 * e and err100 < 5e-5 * e, (err10 / e, err100 / e)
    assert err100 < err10 / 20.0 or err10 < 1e-12


def _pitch_plane_climb(model, rho, a_snd, V, gam, alpha, wind_n):
    """The air-data tests' flight: unit mass, air-relative speed V at flight-path angle gam in the north-down pitch
    plane, body pitched gam + alpha, a horizontal wind wind_n (Earth-relative = air + wind). Returns the onboard
    table, the ONBOARD and NAV messages, C_BN and the Earth-relative velocity."""
    tab = pack_onboard(model)
    onb = MSG.record(MSG.ONBOARD)
    onb.m, onb.rho, onb.a_snd, onb.cfg, onb.n_groups = 1.0, rho, a_snd, 0, model.n_groups
    v_N = np.array([V * math.cos(gam) + wind_n, 0.0, -V * math.sin(gam)])
    th = gam + alpha
    CBN = np.array([[math.cos(th), 0.0, -math.sin(th)], [0.0, 1.0, 0.0], [math.sin(th), 0.0, math.cos(th)]])
    nav = MSG.record(MSG.NAV)
    nav.C_BN[:] = CBN
    nav.C_BI[:] = CBN
    nav.v_N[:] = v_N
    return tab, onb, nav, CBN, v_N


def test_air_data_block_recovers_alpha_and_wind(model):
    """A vehicle climbing at 30 deg through a 40 m/s horizontal headwind at 2 deg of aerodynamic alpha: the
    normal force of the CN table is handed in as the sensed aerodynamic force; the horizontal-wind closure
    returns that alpha and wind (two fixed-point iterations from zero wind: 1e-3 rad, 1 m/s; loop gain
    2 alpha cot(gamma_air) ~ 0.1 per iteration)."""
    gam, alpha, wind_n = 30 * DEG, 2 * DEG, -40.0
    V = 400.0
    tab, onb, nav, CBN, v_N = _pitch_plane_climb(model, 0.5, 320.0, V, gam, alpha, wind_n)
    S, M, A, CN, _ = model.aero[0]
    mach = V / 320.0
    cn = np.interp(alpha, A, np.array([np.interp(mach, M, CN[:, k]) for k in range(A.size)]))
    q = 0.5 * 0.5 * V * V
    air = MSG.record(MSG.AIR)
    s = AD.air_state(1).view(np.recarray)[0]
    p = AD.air_params(q_min_pa=500.0, staging_hold_s=0.0).view(np.recarray)[0]
    # the sensed increment that gives F_aero = -q S CN z_B (m = 1, no thrust, one frame of 0.1 s)
    dv_B = np.array([0.0, 0.0, -q * S * cn]) * 0.1
    nav.dv_I[:] = CBN.T @ dv_B
    AD.air_data(p, s, tab, 10.0, False, 0.1, nav, onb, np.zeros(3), np.zeros(model.n_groups, bool), air)
    assert air.weight == 1.0
    assert air.alpha_in == pytest.approx(alpha, abs=1e-3)
    assert air.wind_raw[0] == pytest.approx(wind_n, abs=1.0) and abs(air.wind_raw[2]) == 0.0


def test_air_data_block_below_q_min_returns_the_attitude_alpha_and_the_previous_wind(model):
    """Below the dynamic pressure q_min the closure's weight is zero: the block returns the attitude angle of
    attack, the previous wind estimate and the Mach number of the Earth-relative speed against that wind, exactly
    (the closure's iterations are skipped there; with zero weight they would add exact zeros). The same climb
    as above at 60 km (rho 3e-4 kg/m^3: q = 24 Pa), a previous wind of (12, -7, 0.5) m/s."""
    gam, alpha = 30 * DEG, 2 * DEG
    tab, onb, nav, CBN, v_N = _pitch_plane_climb(model, 3.0e-4, 315.0, 400.0, gam, alpha, 0.0)
    nav.dv_I[:] = CBN.T @ np.array([0.0, 0.0, -0.3])
    wind_prev = np.array([12.0, -7.0, 0.5])
    air = MSG.record(MSG.AIR)
    s = AD.air_state(1).view(np.recarray)[0]
    p = AD.air_params(q_min_pa=500.0, staging_hold_s=0.0).view(np.recarray)[0]
    AD.air_data(p, s, tab, 10.0, False, 0.1, nav, onb, wind_prev, np.zeros(model.n_groups, bool), air)
    alpha_att, _ = AD.alpha_attitude_s(CBN, v_N, p.v_min)
    r = v_N - wind_prev
    V0 = math.sqrt(r[0] * r[0] + r[1] * r[1] + r[2] * r[2])      # the block's air speed, in its order
    assert 0.5 * onb.rho * V0 ** 2 < p.q_min
    assert air.weight == 0.0
    assert air.alpha_in == alpha_att and air.alpha_att == alpha_att
    assert list(air.wind_raw) == list(wind_prev)
    assert air.mach == V0 / onb.a_snd


def test_estimator_block_steady_state_and_rate():
    """Constant inputs: alpha_hat -> alpha_in (unit DC gain of the complementary filter), the wind estimate ->
    the raw wind (low-pass), the rate estimate -> the differenced rate when the predicted acceleration is 0."""
    c_rate, c_alpha = F.design_rate_filter(), F.design_alpha_filter()
    c_dir, c_wind = F.design_lowpass(), F.design_lowpass(0.5)
    p = F.estimator_params(c_rate, c_alpha, c_dir, c_wind, 0.0).view(np.recarray)[0]
    s = MSG.record(F.EST_STATE)
    nav, onb, air, est = (MSG.record(d) for d in (MSG.NAV, MSG.ONBOARD, MSG.AIR, MSG.EST))
    onb.J[:] = 1e6
    onb.rho = 1.0
    air.alpha_in, air.alpha_att = 0.05, 0.03
    air.wind_raw[:] = (10.0, -5.0, 0.0)
    nav.dphi_B[:] = (0.0, 0.002, 0.0)
    nav.dv_N[:] = (1.0, 0.0, -1.0)
    for _ in range(300):
        F.estimate(p, s, False, 0.1, False, 0.0, nav, onb, air, 0.0, est)
    assert est.alpha_hat == pytest.approx(0.05, abs=1e-9)
    assert est.wind[0] == pytest.approx(10.0, abs=1e-9) and est.wind[1] == pytest.approx(-5.0, abs=1e-9)
    assert est.w_hat[1] == pytest.approx(0.02, rel=1e-9)
    assert est.acc_pitch == pytest.approx(45 * DEG, abs=1e-12)       # elevation of (1, 0, -1) NED


def test_rate_estimate_is_unbiased_with_the_aerodynamic_rate_damping(model):
    """Truth: a steady pitch rate w = -0.35 deg/s (the A.L.S. gravity turn at 20-30 s) with the thrust moment
    balancing the aerodynamic rate damping of the vehicle file, ``q S c^2 Cmq w / (2V)`` (flightsim.kernel's
    src_aero; 5.76e5 N m at rho 0.6 kg/m^3, 150 m/s, Cmq -4 on the 89.3 m length): the angular acceleration is zero. The onboard block
    hands the damping of its configuration (``k_damp``, ``M = k_damp rho V w``) to the estimator, whose predicted
    acceleration then is zero too: w_hat -> w (bound 1e-9 rad/s, the filter's steady state to rounding). Without
    the damping (k_damp 0, the former estimator) the prediction is the unbalanced thrust moment, and the estimate
    is off by tau M_d / J (tau 0.4 s: 3.8e-4 rad/s = 0.022 deg/s, checked to 1 %)."""
    tab = pack_onboard(model)
    po = onboard_params(model, True).view(np.recarray)[0]
    s_onb = MSG.record(ONB_STATE)
    onb = MSG.record(MSG.ONBOARD)
    A_ = model.n_act
    onboard(po, s_onb, tab, 25.0, True, 0.1, 6000.0, np.zeros((A_, 2)), np.zeros((A_, 2)),
            np.ones(model.n_groups, bool), onb, np.zeros(3))
    ac = load_vehicle("als").aero_configs[onb.cfg]
    assert onb.k_damp[1] == pytest.approx(0.25 * ac.S_ref_m2 * ac.c_ref_m ** 2 * ac.Cmq, rel=1e-12)
    c_rate, c_alpha = F.design_rate_filter(), F.design_alpha_filter()
    p = F.estimator_params(c_rate, c_alpha, F.design_lowpass(), F.design_lowpass(0.5), 0.0).view(np.recarray)[0]
    rho, V, w, J = 0.6, 150.0, -0.35 * DEG, 6.0e8
    M_d = 0.5 * rho * V ** 2 * ac.S_ref_m2 * ac.c_ref_m ** 2 * ac.Cmq * w / (2.0 * V)     # the truth's damping
    out = {}
    for case, kd in (("with damping", onb.k_damp[1]), ("without", 0.0)):
        s = MSG.record(F.EST_STATE)
        nav, air, est = (MSG.record(d) for d in (MSG.NAV, MSG.AIR, MSG.EST))
        o = MSG.record(MSG.ONBOARD)
        o.J[:] = J
        o.rho = rho
        o.k_damp[1] = kd
        o.M_thr[1] = -M_d                       # thrust moment + damping = 0: a steady rate
        nav.v_N[:] = (0.0, 0.0, -V)
        nav.dphi_B[:] = (0.0, w * 0.1, 0.0)
        nav.dv_N[:] = (0.0, 0.0, -1.0)
        for _ in range(300):
            F.estimate(p, s, False, 0.1, False, 0.0, nav, o, air, 0.0, est)
        out[case] = est.w_hat[1]
    assert abs(M_d) == pytest.approx(5.76e5, rel=0.01)
    assert abs(out["with damping"] - w) < 1e-9
    assert out["without"] - w == pytest.approx(c_rate.tau * (-M_d) / J, rel=0.01)


def test_control_block_zero_error_on_the_commanded_attitude(model):
    """Attitude mode: at the commanded attitude (azimuth, theta_cmd + eps_T, roll 0) the roll and yaw errors
    vanish; phase-4 mode: with u_I along the trimmed thrust axis the three errors vanish."""
    az, thc, eps = 30 * DEG, 70 * DEG, 5 * DEG
    nav, onb, cmd = (MSG.record(d) for d in (MSG.NAV, MSG.ONBOARD, MSG.CMD))
    th = thc + eps
    ca, sa, ct, st = math.cos(az), math.sin(az), math.cos(th), math.sin(th)
    CBN = np.array([[ct * ca, ct * sa, -st], [-sa, ca, 0.0], [st * ca, st * sa, ct]])
    nav.C_BN[:] = CBN
    nav.C_BI[:] = CBN                           # NED = ECI for the test
    onb.eps_T = eps
    cmd.theta_cmd, cmd.e_pitch = thc, 0.01
    e = C.attitude_errors_s(nav, onb, cmd, az, True)
    assert abs(e[0]) < 1e-15 and abs(e[2]) < 1e-15 and e[1] == 0.01
    cmd.steer_dir = True
    cmd.u_I[:] = CBN.T @ np.array([math.cos(eps), 0.0, math.sin(eps)])
    assert np.max(np.abs(C.attitude_errors_s(nav, onb, cmd, az, True))) < 1e-12


def test_control_block_reads_the_onboard_trim_and_gives_the_same_commands(model):
    """The onboard block hands its trim of this frame's thrust lines to the control block (onb.trim_ok,
    trim_d, trim_b): exactly ``pitch_trim_s`` of the lines in its message, and the control block's deflections
    and integrators are bit for bit those it computes without them (trim_ok False: it solves the trim itself).
    A wrong trim handed over changes the command (the block does read it)."""
    tab = pack_onboard(model)
    po = onboard_params(model, True).view(np.recarray)[0]
    s_onb = MSG.record(ONB_STATE)
    nav, onb, est, cmd = (MSG.record(d) for d in (MSG.NAV, MSG.ONBOARD, MSG.EST, MSG.CMD))
    A_ = model.n_act
    d_meas = np.full((A_, 2), 0.3 * DEG)
    onboard(po, s_onb, tab, 30.0, True, 0.1, 8000.0, d_meas, d_meas, np.ones(model.n_groups, bool), onb, np.zeros(3))
    assert onb.trim_ok
    assert (onb.trim_d, onb.trim_b) == C.pitch_trim_s(onb.thrust, onb.dx, onb.dz, onb.cant, onb.n_act)
    th = 80 * DEG
    CBN = np.array([[math.cos(th), 0.0, -math.sin(th)], [0.0, 1.0, 0.0], [math.sin(th), 0.0, math.cos(th)]])
    nav.C_BN[:] = CBN
    nav.C_BI[:] = CBN
    cmd.phase, cmd.theta_cmd, cmd.e_pitch, cmd.w_ff = 3.0, 79 * DEG, 0.5 * DEG, 0.01
    est.w_hat[:] = (0.001, -0.002, 0.003)
    pc = C.control_params(C.AttitudeGains(), 0.0).view(np.recarray)[0]
    out = {}
    for case in ("onboard", "solved", "wrong"):
        oa = np.zeros(1, MSG.ONBOARD)
        oa[0] = onb
        o = oa.view(np.recarray)[0]
        if case == "solved":
            o.trim_ok = False
        elif case == "wrong":
            o.trim_d = onb.trim_d + 0.01
        sc = MSG.record(C.CTRL_STATE)
        delta = np.zeros((A_, 2))
        r = C.control(pc, sc, tab, 30.0, 0.1, nav, o, est, cmd, delta)
        out[case] = (r, delta.tolist(), sc.integ.tolist())
    assert out["onboard"] == out["solved"]
    assert out["wrong"][1] != out["solved"][1]


@njit
def _user_steering(p, s, ts, nav, est, up, ux, cmd):
    """A user's block: the project's steering law, and a count of its calls in the user state."""
    G.steer_with_load_relief(p, s, ts, nav, est, up, ux, cmd)
    ux[0] += 1.0


def _user_steering_py(p, s, ts, nav, est, up, ux, cmd):
    G.steer_with_load_relief(p, s, ts, nav, est, up, ux, cmd)
    ux[0] += 1.0


def test_user_blocks_compiled_and_python_fill_the_same_slot():
    """A user's @njit block in the steering slot gives the default frame's commands (it calls the same law)
    and keeps its own state; the same block as plain Python runs the frame as Python with equal results."""
    import argparse

    from flightsim.sim import Simulation
    from gnc.fsw.atmospheric_phases import AscentFlightSoftware, separation_pretrim
    A = pytest.importorskip("runs.wiring.atmospheric_ascent")
    args = argparse.Namespace(vehicle="als", theta_f=89.0, alpha1=7.0, alpha2=6.5, t_end=40.0)
    veh, mis, site, winds, model = A.build(args)
    ic, _ = A.initial_state(site, model)
    cfg = A.guidance_config(args, mis, "bucket")
    out = {}
    for key, blocks in (("default", {}), ("njit", {"steering": _user_steering}),
                        ("python", {"steering": _user_steering_py})):
        fsw = AscentFlightSoftware(model, site, cfg, separation_pretrim=separation_pretrim(model), blocks=blocks)
        out[key] = (Simulation(veh, flight_software=fsw, wind=winds[1.0]).run(ic, 25.0), fsw)
    a = out["default"][0]
    for key in ("njit", "python"):
        b, fsw = out[key]
        assert np.array_equal(a.x, b.x, equal_nan=True), key
        assert fsw._ux[0, 0] == round(25.0 / 0.1) + 1           # called in every frame
