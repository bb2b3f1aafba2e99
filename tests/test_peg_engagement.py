"""Smooth PEG engagement (issue 17): the phase-4 thrust direction flown by the control block is turned from the
phase-3 command towards the guidance's direction with a limited turn rate and angular acceleration
(``gnc.control.attitude.blend_direction_s``), so the attitude loop never sees the ~20 deg step of PEG's first
command."""

from __future__ import annotations

import math

import numpy as np
import pytest

from gnc.fsw import messages as MSG
from gnc.control.attitude import CTRL_STATE, AttitudeGains, blend_direction_s, control_params

DEG = math.pi / 180
DT = 0.1


def _angle(a, b):
    return math.acos(max(-1.0, min(1.0, float(np.dot(a, b)))))


@pytest.mark.parametrize("step_deg", [20.0, 0.3])
def test_blend_starts_on_the_thrust_axis_and_turns_within_its_limits(step_deg):
    """Body x along ECI x, eps_T = 5 deg: the first direction flown is the trimmed thrust axis
    (cos 5, 0, sin 5 in body = ECI here); a target step_deg away is then reached along the great circle with the
    turn rate <= u_rate, its change per frame <= u_acc dt (+ round-off), without overshoot, and held exactly."""
    rate, acc = 1.0 * DEG, 0.5 * DEG
    p = control_params(AttitudeGains(), 0.0, u_rate_rad_s=rate, u_acc_rad_s2=acc).view(np.recarray)[0]
    s = MSG.record(CTRL_STATE)
    nav = MSG.record(MSG.NAV)
    nav.C_BI[:] = np.eye(3)
    onb = MSG.record(MSG.ONBOARD)
    onb.eps_T = 5.0 * DEG
    axis = np.array([math.cos(5 * DEG), 0.0, math.sin(5 * DEG)])
    # the target: the thrust axis turned by step_deg about ECI z
    c, sn = math.cos(step_deg * DEG), math.sin(step_deg * DEG)
    tgt = np.array([c * axis[0] - sn * axis[1], sn * axis[0] + c * axis[1], axis[2]])
    u = np.empty(3)
    prev = axis.copy()
    w_prev = 0.0
    n_frames = 0
    for k in range(1000):
        blend_direction_s(p, s, DT, nav, onb, tgt, u)
        w = _angle(prev, u) / DT
        assert w <= rate + 1e-9
        assert w - w_prev <= acc * DT + 1e-9
        # on the great circle from the axis to the target: angle(axis, u) + angle(u, tgt) = angle(axis, tgt)
        assert _angle(axis, u) + _angle(u, tgt) == pytest.approx(_angle(axis, tgt), abs=1e-9)
        prev, w_prev = u.copy(), w
        n_frames = k + 1
        if np.array_equal(u, tgt / np.linalg.norm(tgt)):
            break
    assert np.array_equal(u, tgt / np.linalg.norm(tgt))
    # trapezoidal profile: at least the time of the rate-limited turn, at most that plus the ramps (+2 frames)
    T_min = step_deg * DEG / rate
    T_max = T_min + rate / acc + 2 * DT
    t_turn = n_frames * DT
    if step_deg * DEG > rate * rate / acc:
        assert T_min <= t_turn <= T_max
    else:                                # triangular: 2 sqrt(angle/acc)
        assert t_turn <= 2.0 * math.sqrt(step_deg * DEG / acc) + 2 * DT
    # then it follows the guidance
    blend_direction_s(p, s, DT, nav, onb, tgt, u)
    assert np.array_equal(u, tgt / np.linalg.norm(tgt))


def _sideslip_along(u_I, C_BI, C_BN, v_air_N):
    """The sideslip [rad] of the attitude flown along u_I (thrust axis on it, body y = unit(down x u) horizontal,
    as ``attitude_errors_w`` commands it) in the air-relative velocity v_air_N (NED), from the definition
    beta = asin(v . y_B / |v|)."""
    u_N = C_BN.T @ (C_BI @ u_I)
    y = np.cross([0.0, 0.0, 1.0], u_N)
    y /= np.linalg.norm(y)
    return math.asin(float(np.dot(v_air_N, y)) / float(np.linalg.norm(v_air_N)))


def _messages(q_hat, v_N, wind):
    from gnc.fsw import messages as MSG
    # an attitude with the body frame turned from ECI and from NED (nothing axis-aligned)
    def rot(ax, a):
        c, s = math.cos(a), math.sin(a)
        i, j = [(1, 2), (2, 0), (0, 1)][ax]
        R = np.eye(3)
        R[i, i], R[i, j], R[j, i], R[j, j] = c, s, -s, c
        return R
    nav = MSG.record(MSG.NAV)
    nav.C_BI[:] = rot(2, 0.7) @ rot(1, -0.4) @ rot(0, 1.1)
    nav.C_BN[:] = rot(0, 0.05) @ rot(1, 0.5) @ rot(2, -3.0)
    nav.v_N[:] = v_N
    est = MSG.record(MSG.EST)
    est.q_hat = q_hat
    est.wind[:] = wind
    return nav, est


@pytest.mark.parametrize("q_hat", [2300.0, 10.0, 5.0])
@pytest.mark.parametrize("yaw_deg", [12.0, -4.0, 1.0])
def test_peg_sideslip_limit_holds_the_bound_and_keeps_the_elevation(q_hat, yaw_deg):
    """peg_sideslip_limit_s (issue 17.5, yaw steering phased in as Q falls): a direction yaw_deg out of the
    relative wind's vertical plane is turned about the local vertical until the sideslip of the attitude flown along
    it is the bound b_cap max(1, q_floor / Q_hat) exactly (from the definition beta = asin(v.y_B/|v|), not the
    law's closed form; round-off ~1e-12 rad), its elevation unchanged, on the side it came from; within the bound
    (here 1 deg of yaw anywhere, 4 deg below 10 Pa where the bound opens) it is left alone."""
    from gnc.control.attitude import peg_sideslip_limit_s
    b_cap, q_floor = 2.5 * DEG, 10.0
    v_N, wind = np.array([-1700.0, -190.0, -520.0]), np.array([31.0, 4.0, 0.0])
    # the message's wind estimate is off by a low-Q air-data error (160 m/s, Monte Carlo run 1918's size): the bound
    # is held against the wind the call is given (the guidance's held estimate), not est.wind
    nav, est = _messages(q_hat, v_N, wind + np.array([160.0, -70.0, 0.0]))
    v_air = v_N - wind
    chi, gam = math.atan2(v_air[1], v_air[0]), math.atan2(-v_air[2], math.hypot(v_air[0], v_air[1]))
    el = gam + 6.0 * DEG                                             # a direction above the velocity, yawed
    psi = chi + yaw_deg * DEG
    u_N = np.array([math.cos(el) * math.cos(psi), math.cos(el) * math.sin(psi), -math.sin(el)])
    u_I = nav.C_BI.T @ (nav.C_BN @ u_N)
    beta0 = _sideslip_along(u_I, nav.C_BI, nav.C_BN, v_air)
    u = u_I.copy()
    peg_sideslip_limit_s(b_cap, q_floor, nav, est, u, wind)
    beta = _sideslip_along(u, nav.C_BI, nav.C_BN, v_air)
    b_max = b_cap * max(1.0, q_floor / q_hat)
    assert np.linalg.norm(u) == pytest.approx(1.0, abs=1e-12)
    u_N1 = nav.C_BN.T @ (nav.C_BI @ u)
    assert u_N1[2] == pytest.approx(u_N[2], abs=1e-12)              # elevation kept
    if abs(beta0) > b_max:
        assert abs(beta) == pytest.approx(b_max, abs=1e-12)
        assert math.copysign(1.0, beta) == math.copysign(1.0, beta0)
    else:
        assert np.array_equal(u, u_I)


def test_peg_sideslip_limit_wind_weight_zero_bounds_against_the_navigated_velocity():
    """kw = 0 (``peg_sideslip_wind``, the default): the relative wind of the bound is the navigated velocity, whatever
    wind is passed (a held air-data error of 46 m/s, Monte Carlo run 1379's): the sideslip against v_N is the bound
    exactly (round-off), and with kw = 0 the call equals a call with zero wind bit for bit; kw = 1 is the call
    without kw, bit for bit."""
    from gnc.control.attitude import control_params, AttitudeGains, peg_sideslip_limit_s
    from gnc.guidance.atmospheric import AtmosphericGuidanceConfig
    assert AtmosphericGuidanceConfig().peg_sideslip_wind == 0.0
    assert control_params(AttitudeGains(), 0.0)["b4_kw"][0] == 1.0
    b_cap = 2.0 * DEG
    v_N, held = np.array([-1480.0, -190.0, -520.0]), np.array([41.3, -20.4, 0.0])
    nav, est = _messages(300.0, v_N, held)
    chi, gam = math.atan2(v_N[1], v_N[0]), math.atan2(-v_N[2], math.hypot(v_N[0], v_N[1]))
    el, psi = gam + 6.0 * DEG, chi - 5.5 * DEG
    u_N = np.array([math.cos(el) * math.cos(psi), math.cos(el) * math.sin(psi), -math.sin(el)])
    u_I = nav.C_BI.T @ (nav.C_BN @ u_N)
    u0, uz, u1, u1d = u_I.copy(), u_I.copy(), u_I.copy(), u_I.copy()
    peg_sideslip_limit_s(b_cap, 10.0, nav, est, u0, held, 0.0)
    peg_sideslip_limit_s(b_cap, 10.0, nav, est, uz, np.zeros(3), 1.0)
    peg_sideslip_limit_s(b_cap, 10.0, nav, est, u1, held, 1.0)
    peg_sideslip_limit_s(b_cap, 10.0, nav, est, u1d, held)
    assert np.array_equal(u0, uz) and np.array_equal(u1, u1d)
    assert abs(_sideslip_along(u0, nav.C_BI, nav.C_BN, v_N)) == pytest.approx(b_cap, abs=1e-12)
    # against the held wind the truth (no wind) sees more: the frame error of the held estimate
    assert abs(_sideslip_along(u1, nav.C_BI, nav.C_BN, v_N)) > b_cap + 0.5 * DEG


def test_peg_sideslip_limit_off_without_air():
    """No bound (b_cap 0), no air (Q_hat 0, NaN) or a bound past 90 deg: the direction is PEG's own, bit for bit."""
    from gnc.control.attitude import peg_sideslip_limit_s
    u0 = np.array([0.6, 0.0, 0.8])
    for b_cap, q in ((0.0, 600.0), (2.5 * DEG, 0.0), (2.5 * DEG, math.nan), (2.5 * DEG, 0.2)):
        nav, est = _messages(q, np.array([-1700.0, -190.0, -520.0]), np.zeros(3))
        u = u0.copy()
        peg_sideslip_limit_s(b_cap, 10.0, nav, est, u, est.wind)
        assert np.array_equal(u, u0)
