"""Attitude control laws (gnc.control.attitude) and pitch-loop margins (gnc.control.margins)."""

import math

import control
import numpy as np
import pytest

from flightsim.errors import InputError
from gnc.control import attitude as C
from gnc.control.margins import PitchCondition, loop_transfer, margins
from gnc.navigation.filters import design_rate_filter

DEG = math.pi / 180

# A.L.S.-like geometry: core (3 engines) on the axis, booster (7) at z = -9.75 m, both canted 5 deg in pitch
CANT = np.array([5 * DEG, 5 * DEG])
POS = np.array([[0.0, 0.0, 0.0], [0.0, 0.0, -9.7536]])
CG = np.array([30.6, 0.0, -4.05])


def _thrust_moment(T, dp, dy, cg=CG):
    """Exact moment about the centre of mass of the groups' thrust (N,3)."""
    M = np.zeros((T.shape[0], 3))
    for g in range(T.shape[1]):
        ep, ey = CANT[g] + dp[:, g], dy[:, g]
        F = T[:, g, None] * np.stack([np.cos(ep) * np.cos(ey), np.sin(ey), np.sin(ep) * np.cos(ey)], axis=1)
        M += np.cross(POS[g] - cg, F)
    return M


def test_pitch_trim_nulls_the_thrust_moment_and_b_y_is_its_slope():
    T = np.array([[0.3, 0.7], [1.0, 0.0], [0.5, 0.5]]) * 2.5e7
    dx, dz = POS[:, 0] - CG[0], POS[:, 2] - CG[2]
    d, b = C.pitch_trim(T, dx, dz, CANT)
    dd = np.repeat(d[:, None], 2, axis=1)
    M = _thrust_moment(T, dd, np.zeros_like(dd))
    assert np.max(np.abs(M[:, 1])) < 1e-6 * 2.5e7            # N m, against moments of ~1e9
    h = 1e-6
    Mp = _thrust_moment(T, dd + h, np.zeros_like(dd))[:, 1]
    Mm = _thrust_moment(T, dd - h, np.zeros_like(dd))[:, 1]
    assert b == pytest.approx((Mp - Mm) / (2 * h), rel=1e-6)
    # core alone on the axis with the cg on the axis: trim is minus the cant (thrust through the cg)
    d1, _ = C.pitch_trim(np.array([[1e7, 0.0]]), np.array([-40.0, -40.0]), np.array([0.0, -9.75]), CANT)
    assert d1[0] == pytest.approx(-5 * DEG, abs=1e-12)


def test_yaw_roll_allocation_gives_the_requested_moments():
    T = np.array([[0.3, 0.7]]) * 2.5e7
    dx, dz = POS[:, 0] - CG[0], POS[:, 2] - CG[2]
    Mx, Mz = np.array([2e6]), np.array([-5e6])
    dy = C.allocate_yaw_roll(T, dx, dz, Mx, Mz)
    # linear model (the allocation's): Mx = -sum dz T d, Mz = sum dx T d, exactly
    assert np.sum(-dz * T * dy) == pytest.approx(Mx[0], rel=1e-10)
    assert np.sum(dx * T * dy) == pytest.approx(Mz[0], rel=1e-10)
    # exact nonlinear moments agree to first order (deflections ~0.1 deg)
    d_tr, _ = C.pitch_trim(T, dx, dz, CANT)
    dp = np.repeat(d_tr[:, None], 2, axis=1)
    M = _thrust_moment(T, dp, dy) - _thrust_moment(T, dp, np.zeros_like(dy))
    assert M[0, 0] == pytest.approx(Mx[0], rel=0.02) and M[0, 2] == pytest.approx(Mz[0], rel=0.02)
    # one running group: yaw exact, no roll authority
    T1 = np.array([[2e7, 0.0]])
    dy1 = C.allocate_yaw_roll(T1, dx, dz, Mx, Mz)
    assert np.sum(dx * T1 * dy1) == pytest.approx(Mz[0], rel=1e-10)


def test_pitch_with_fixed_group_meets_the_moment():
    T = np.array([[0.3, 0.7], [0.3, 0.7]]) * 2.5e7
    dx, dz = POS[:, 0] - CG[0], POS[:, 2] - CG[2]
    My = np.array([0.0, 3e7])
    d = C.pitch_with_fixed_group(T, dx, dz, CANT, My, 0, np.array([-5 * DEG, -3 * DEG]))
    assert d[0, 0] == -5 * DEG and d[1, 0] == -3 * DEG
    M = _thrust_moment(T, d, np.zeros_like(d))
    assert M[:, 1] == pytest.approx(My, abs=1e-4 * 2.5e7 * 30)


def test_pi_rate_law_equation_and_rate_limit():
    e = np.array([[0.01, -0.02, 0.03]])
    wff = np.array([[0.0, 0.005, 0.0]])
    integ = np.array([[0.1, 0.2, -0.1]])
    wh = np.array([[0.001, -0.002, 0.0]])
    Kp, Ki, Kn = np.array([1.0, 1.2, 1.2]), np.array([0.1, 0.25, 0.25]), np.array([2.0, 3.0, 3.0])
    wdot, integ_n = C.pi_rate_law(e, wff, integ, wh, Kp, Ki, Kn, 0.1)
    assert integ_n == pytest.approx(integ + 0.1 * e)
    assert wdot == pytest.approx(Kn * (wff + Kp * e + Ki * (integ + 0.1 * e) - wh))
    wdot_l, _ = C.pi_rate_law(e, wff, integ, wh, Kp, Ki, Kn, 0.1, w_max=0.01)
    wc = np.clip(wff + Kp * e + Ki * (integ + 0.1 * e), -0.01, 0.01)
    assert wdot_l == pytest.approx(Kn * (wc - wh))


def _controller_inputs(n=1):
    T = np.full((n, 2), 0.0)
    T[:, 0], T[:, 1] = 0.3 * 2.5e7, 0.7 * 2.5e7
    dx, dz = POS[:, 0] - CG[0], POS[:, 2] - CG[2]
    return T, dx, dz


def test_controller_gain_schedule_is_K_N_over_K_v():
    """Small pitch error: the commanded deflection about trim times K_v equals the commanded angular acceleration."""
    ctrl = C.AttitudeController(dt=0.1)
    ctrl.reset(1)
    T, dx, dz = _controller_inputs()
    J = np.array([6e7, 6.5e8, 6.3e8])
    e = np.array([[0.0, 0.002, 0.0]])
    delta, info = ctrl.step(e, np.zeros((1, 3)), np.zeros((1, 3)), J, T, dx, dz, CANT, np.full(2, 9 * DEG))
    K_v = info["b_y"][0] / J[1]                                # T x_cg / Iyy
    assert K_v == pytest.approx(np.sum(T) * (CG[0] - 0.0) / J[1], rel=0.02)
    assert (delta[0, 0, 0] - info["delta_trim"][0]) * K_v == pytest.approx(info["wdot_c"][0, 1], rel=1e-9)
    assert delta[0, 0, 0] == delta[0, 1, 0]                    # common pitch deflection


def test_anti_windup_freezes_the_integrator_at_the_limit():
    ctrl = C.AttitudeController(dt=0.1)
    ctrl.reset(2)
    T, dx, dz = _controller_inputs(2)
    J = np.array([6e7, 6.5e8, 6.3e8])
    e = np.array([[0.0, 0.5, 0.0], [0.0, 0.001, 0.0]])        # run 0: huge error -> saturates
    lim = np.full(2, 9 * DEG)
    for _ in range(20):
        delta, info = ctrl.step(e, np.zeros((2, 3)), np.zeros((2, 3)), J, T, dx, dz, CANT, lim)
    assert info["sat_pitch"][0] and not info["sat_pitch"][1]
    assert np.all(np.abs(delta[0, :, 0]) <= lim[0] + 1e-15)
    assert ctrl.integ[0, 1] == 0.0                              # frozen while pushing into the limit
    assert ctrl.integ[1, 1] == pytest.approx(20 * 0.1 * 0.001)  # integrates normally
    # saturated the other way round (error reversed, command still at the positive limit): integration
    # resumes at once (unwinding)
    ctrl.integ[0, 1] = 1.0
    e2 = np.array([[0.0, -0.001, 0.0], [0.0, 0.0, 0.0]])
    wh = np.array([[0.0, -0.1, 0.0], [0.0, 0.0, 0.0]])
    delta, info = ctrl.step(e2, np.zeros((2, 3)), wh, J, T, dx, dz, CANT, lim)
    assert info["sat_pitch"][0] and delta[0, 0, 0] == pytest.approx(lim[0])
    assert ctrl.integ[0, 1] == pytest.approx(1.0 - 0.0001)


def test_margins_against_analytic_loops():
    # L = 2/(s(s+1)): |L| = 1 at w^2 = (sqrt(17)-1)/2, PM = 180 - 90 - atan(w)
    L = control.tf([2.0], [1.0, 1.0, 0.0])
    m = margins(L)
    w = math.sqrt((math.sqrt(17) - 1) / 2)
    assert m["w_gc_rad_s"] == pytest.approx(w, rel=1e-4)
    assert m["pm_deg"] == pytest.approx(90 - math.degrees(math.atan(w)), abs=1e-2)
    assert m["gm_up_db"] == math.inf and m["stable"]
    # L = 4/(s+1)^3: phase crossover at sqrt(3), |L| = 0.5 -> GM = 6.02 dB
    m = margins(control.tf([4.0], [1.0, 3.0, 3.0, 1.0]))
    assert m["gm_up_db"] == pytest.approx(20 * math.log10(2), abs=1e-3) and m["stable"]
    # conditionally stable: an unstable plant needs a minimum gain; L = k (s+1)/(s (s-1)) with k = 3
    m = margins(control.tf([3.0, 3.0], [1.0, -1.0, 0.0]))
    assert m["gm_low_db"] == pytest.approx(20 * math.log10(3), abs=1e-2) and m["stable"]


def test_pitch_loop_margins_meet_requirement_over_the_envelope():
    """GM >= 6 dB both sides and PM >= 30 deg from lift-off to max Q and after staging (A.L.S.-like numbers)."""
    rc = design_rate_filter()
    g = C.AttitudeGains()
    conds = [PitchCondition("lift-off", 1, 5, 1.0, 0.0, 1.82e6, 7.2e8, 2.3e7, 30.6, 131.3, 2.2, 64.0, 30.6),
             PitchCondition("max Q", 72, 450, 3.6e4, 1.4, 1.3e6, 6.0e8, 2.5e7, 31.5, 131.3, 2.5, 64.2, 31.5),
             PitchCondition("core", 151, 1600, 3e3, 5.8, 6.0e5, 2.5e8, 8.5e6, 45.0, 65.7, 2.4, 77.8, 45.0)]
    for c in conds:
        m = margins(loop_transfer(c, g, rc))
        assert m["stable"], c.name
        assert m["gm_up_db"] >= 6 and m["gm_low_db"] >= 6 and m["pm_deg"] >= 30, (c.name, m)
    # the same loop without the rate loop's scheduling (nozzle gain fixed at its lift-off value) loses margin
    # at max Q where K_v has grown: a check that the test can fail
    c0, c1 = conds[0], conds[1]
    K = c0.K_v / c1.K_v
    L = loop_transfer(c1, g, rc) * (1.0 / K)
    assert margins(L)["gm_up_db"] < margins(loop_transfer(c1, g, rc))["gm_up_db"]


def test_margin_model_feed_forward_is_the_flown_aero_trim():
    """The margins' aerodynamic-moment feed-forward path is the flight software's ``aero_trim_s`` + control law
    (``- M_ff / b_y``): driven by the same angle-of-attack history (the moment J_yy M_alpha alpha), the difference
    of the controller's commands with and without it equals what the flown block feeds forward, frame by frame
    (round-off: 1e-12 relative). A changed filter, fraction or sign in either fails it."""
    rc = design_rate_filter()
    g = C.AttitudeGains()
    c = PitchCondition("max Q", 66, 450, 3.2e4, 1.4, 1.3e6, 6.0e8, 2.5e7, 31.5, 131.3, 2.5, 64.2, 31.5)
    dt, k_ff, tau = 0.1, 0.8, 0.5
    from gnc.control.margins import fsw_pitch_controller
    Kf = fsw_pitch_controller(c, g, rc, dt, k_ff, tau)
    K0 = fsw_pitch_controller(c, g, rc, dt)
    n = 60
    alpha = 0.01 * np.sin(0.3 * np.arange(n)) + 0.002 * np.arange(n) / n
    u = np.zeros((3, n))
    u[2] = alpha
    yf = np.asarray(control.forced_response(Kf, U=u).outputs).ravel()
    y0 = np.asarray(control.forced_response(K0, U=u).outputs).ravel()
    p = np.zeros(1, C.CTRL_PARAMS).view(np.recarray)[0]
    p["ma_ff"], p["ma_tau"] = k_ff, tau
    s = np.zeros(1, C.CTRL_STATE).view(np.recarray)[0]
    b_y = c.K_v * c.Iyy
    flown = np.array([-C.aero_trim_s.py_func(p, s, dt, 2.0, c.Iyy * c.M_alpha * a) / b_y for a in alpha])
    assert np.max(np.abs(flown)) > 1e-3
    np.testing.assert_allclose(yf - y0, flown, rtol=1e-10, atol=1e-12 * np.max(np.abs(flown)))
    # the feed-forward cancels part of the unstable moment: the lower gain margin rises, the phase margin falls
    mf = margins(loop_transfer(c, g, rc, dt, 1.0, tau))
    m0 = margins(loop_transfer(c, g, rc, dt))
    assert mf["gm_low_db"] > m0["gm_low_db"] + 0.5 and mf["pm_deg"] < m0["pm_deg"] and mf["stable"]


def test_damping_trim_is_the_estimators_damping_moment_and_the_margin_models_path():
    """damping_trim_s: md_ff times the onboard model's rate damping ``k_damp[1] rho V w_hat_y`` with ``V = sqrt(2
    Q_hat / rho)`` (the rate estimator's moment, gnc.scalar.rho_v); 0 with md_ff = 0 (control_params' default)
    or rho = 0. The margins' path (fsw_pitch_controller's ``damping_ff``) is the same command: driven by the same
    attitude history, the difference of the commands with and without it is ``- k_d M_q w_hat / K_v`` of the
    controller's own rate estimate (round-off); and balancing the damping brings the phase margin back towards
    the undamped design's (the damped plant alone has more: M_q adds to K_N), stable."""
    from gnc.fsw import messages as MSG
    from gnc.scalar import rho_v
    p = C.control_params(C.AttitudeGains(), 0.0, damping_ff=0.7).view(np.recarray)[0]
    onb = MSG.record(MSG.ONBOARD)
    est = MSG.record(MSG.EST)
    onb.k_damp[1], onb.rho, est.q_hat, est.w_hat[1] = -1.8e6, 0.3, 3.0e4, 0.01
    V = math.sqrt(2 * 3.0e4 / 0.3)
    assert C.damping_trim_s.py_func(p, onb, est) == pytest.approx(0.7 * -1.8e6 * 0.3 * V * 0.01, rel=1e-12)
    assert rho_v.py_func(0.3, 3.0e4) == pytest.approx(0.3 * V, rel=1e-14) and rho_v.py_func(0.0, 0.0) == 0.0
    assert C.damping_trim_s.py_func(C.control_params(C.AttitudeGains(), 0.0).view(np.recarray)[0], onb, est) == 0.0
    with pytest.raises(InputError):
        C.control_params(C.AttitudeGains(), 0.0, damping_ff=1.5)
    # the margin model's path
    from gnc.control.margins import fsw_pitch_controller
    rc = design_rate_filter()
    g = C.AttitudeGains()
    c = PitchCondition("max Q", 66, 450, 3.2e4, 1.4, 1.3e6, 6.0e8, 2.5e7, 31.5, 131.3, 2.5, 64.2, 31.5, 0.05,
                       -1.8e6)
    assert c.M_q == pytest.approx(2 * -1.8e6 * 3.2e4 / (450 * 6.0e8), rel=1e-12) and c.M_q < -0.3
    dt, k_d = 0.1, 0.8
    Kd = fsw_pitch_controller(c, g, rc, dt, damping_ff=k_d)
    K0 = fsw_pitch_controller(c, g, rc, dt)
    n = 60
    theta = 0.01 * np.sin(0.3 * np.arange(n))
    u = np.zeros((3, n))
    u[0] = theta
    yd = np.asarray(control.forced_response(Kd, U=u).outputs).ravel()
    y0 = np.asarray(control.forced_response(K0, U=u).outputs).ravel()
    # the controller's rate estimate, flown as the estimator does (damping at the previous estimate)
    w, th_prev, w_hat = 0.0, 0.0, []
    for k in range(n):
        w = rc.a * w + rc.b1 * (theta[k] - th_prev) / dt + rc.b2 * c.M_q * w
        th_prev = theta[k]
        w_hat.append(w)
    flown = -k_d * c.M_q * np.array(w_hat) / c.K_v
    assert np.max(np.abs(flown)) > 1e-5
    np.testing.assert_allclose(yd - y0, flown, rtol=1e-9, atol=1e-10 * np.max(np.abs(flown)))
    import dataclasses
    m_design = margins(loop_transfer(dataclasses.replace(c, k_damp=0.0), g, rc, dt, 1.0, 0.5))
    m_damped = margins(loop_transfer(c, g, rc, dt, 1.0, 0.5))
    m_bal = margins(loop_transfer(c, g, rc, dt, 1.0, 0.5, 1.0))
    assert m_damped["pm_deg"] > m_design["pm_deg"] + 5 and m_bal["stable"]
    assert abs(m_bal["pm_deg"] - m_design["pm_deg"]) < 0.5 * (m_damped["pm_deg"] - m_design["pm_deg"])


def test_bad_gains_refused():
    with pytest.raises(InputError):
        C.AttitudeGains(K_N=(1.0, 2.0))
    with pytest.raises(InputError):
        C.AttitudeGains(K_P=(1.0, -2.0, 1.0))


def test_aero_trim_feed_forward_is_a_zoh_low_pass_of_the_estimated_moment():
    """aero_trim_s: ma_ff times the ZOH low-pass (a = exp(-dt/tau)) of the estimated aerodynamic pitch moment in
    phases 1-3 (after n frames of a constant M: M (1 - a^n)), decaying with the same filter once the phase is 4;
    ma_ff = 0 (the default of control_params): none."""
    p = C.control_params(C.AttitudeGains(), 0.0, aero_ff=1.0, aero_ff_tau_s=0.1)[0]
    s = np.zeros(1, C.CTRL_STATE).view(np.recarray)[0]
    a = math.exp(-1.0)
    M = 2.0e6
    for n in range(1, 6):
        m = C.aero_trim_s(p, s, 0.1, 3.0, M)
        assert m == pytest.approx(M * (1 - a ** n), rel=1e-12)
    m5 = m
    assert C.aero_trim_s(p, s, 0.1, 4.0, M) == pytest.approx(a * m5, rel=1e-12)
    p0 = C.control_params(C.AttitudeGains(), 0.0)[0]
    assert C.aero_trim_s(p0, np.zeros(1, C.CTRL_STATE)[0], 0.1, 3.0, M) == 0.0
