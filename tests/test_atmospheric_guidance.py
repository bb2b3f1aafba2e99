"""Atmospheric guidance (gnc.guidance.atmospheric) against its equations (thesis eq. 3.1, 3.6-3.7, 3.20-3.21)."""

import math

import numpy as np
import pytest

from flightsim.constants import DEG, FT, PSF_DEG
from flightsim.errors import InputError
from gnc.guidance import atmospheric as G


def test_kick_rate_integrates_to_kick_attitude():
    T, th0, thf = 8.0, math.pi / 2, 86.0 * DEG
    t = np.linspace(0.0, T, 80001)
    w = G.kick_rate(t, T, th0, thf)
    integral = th0 + np.concatenate([[0.0], np.cumsum(0.5 * (w[1:] + w[:-1]) * np.diff(t))])
    assert np.max(np.abs(integral - G.kick_attitude(t, T, th0, thf))) < 1e-9
    # end points, zero rate (and zero rate derivative) at both ends, peak 2 dtheta/T at T/2
    assert G.kick_attitude(0.0, T, th0, thf) == pytest.approx(th0, abs=1e-15)
    assert G.kick_attitude(T, T, th0, thf) == pytest.approx(thf, abs=1e-15)
    assert abs(G.kick_rate(0.0, T, th0, thf)) < 1e-15 and abs(G.kick_rate(T, T, th0, thf)) < 1e-15
    assert G.kick_rate(T / 2, T, th0, thf) == pytest.approx(2 * (thf - th0) / T, rel=1e-12)
    assert G.kick_rate(-1.0, T, th0, thf) == 0.0 and G.kick_rate(T + 1.0, T, th0, thf) == 0.0


def test_alpha_limit_and_load_relief_clip():
    lim = 2750 * PSF_DEG
    q = np.array([0.0, 10e3, 30e3])
    a = G.alpha_limit(lim, q, 15 * DEG)
    assert a[0] == pytest.approx(15 * DEG)                      # capped at lift-off (Q -> 0)
    assert a[1] == pytest.approx(lim / 10e3, rel=1e-12)         # eq. 3.7
    assert a[2] == pytest.approx(lim / 30e3, rel=1e-12)
    # primary error kept while the target is inside the limit, else |alpha_hat + e| = alpha_lim
    ah = np.array([0.02, 0.02, -0.02, 0.05])
    ep = np.array([0.01, 0.05, -0.05, -0.2])
    al = np.full(4, 0.04)
    e, act = G.load_relief(ah, ep, al)
    assert e[0] == pytest.approx(0.01) and not act[0]
    assert ah[1] + e[1] == pytest.approx(0.04) and act[1]
    assert ah[2] + e[2] == pytest.approx(-0.04) and act[2]
    assert ah[3] + e[3] == pytest.approx(-0.04) and act[3]
    # the two errors agree at the boundary (bumpless switch)
    e_b, _ = G.load_relief(np.array([0.0]), np.array([0.04]), np.array([0.04]))
    assert e_b[0] == pytest.approx(0.04)


def _fly(cfg, q_of_t, alpha_follows=True, t_final=60.0, gamma=None):
    """Drive the guidance with synthetic estimates; alpha_hat follows the commanded target (perfect control)."""
    g = G.AtmosphericGuidance(cfg)
    g.reset(1, 0.0)
    t, h, theta, ah = 0.0, 0.0, math.pi / 2, np.zeros(1)
    out = []
    for k in range(int(t_final / 0.1) + 1):
        t = k * 0.1
        h = 30.0 * t                      # climbs 30 m/s
        gi = G.GuidanceInputs(t, np.array([h]), np.array([theta]), ah.copy(), np.array([q_of_t(t)]),
                              np.zeros(1), None if gamma is None else np.array([gamma(t)]))
        o = g.step(gi)
        if o.phase[0] in (G.PHASE_RISE, G.PHASE_KICK):
            theta = float(o.theta_cmd[0])
        if alpha_follows and o.phase[0] == G.PHASE_STEER:
            ah = ah + o.e_pitch                  # the vehicle reaches the target within the frame
        out.append((t, o))
    return out


def test_phases_events_and_bucket_shape():
    lim = 2750 * PSF_DEG
    cfg = G.AtmosphericGuidanceConfig(h_rise_m=400 * FT, theta_f=87 * DEG, T_kick=8.0, shape="bucket",
                                      alpha_1=5 * DEG, alpha_2=4 * DEG, qalpha_limit=lim, t_end_s=55.0,
                                      kick_blend_s=0.0)     # the law itself, entered at once (blend: below)
    qprof = lambda t: 40e3 * math.exp(-((t - 35.0) / 10.0) ** 2)     # max Q 40 kPa at 35 s
    res = _fly(cfg, qprof)
    events = [(t, e[1]) for t, o in res for e in o.events]
    names = [n for _, n in events]
    t_rise = 400 * FT / 30.0
    assert names[0] == "guidance.phase2_kick" and events[0][0] == pytest.approx(math.ceil(t_rise * 10) / 10, abs=1e-9)
    assert "guidance.phase3_steer" in names and "guidance.phase3_end" in names
    t_kick_end = [t for t, n in events if n == "guidance.phase3_steer"][0]
    assert t_kick_end - events[0][0] == pytest.approx(8.0, abs=1e-9)
    assert [t for t, n in events if n == "guidance.phase3_end"][0] == pytest.approx(55.0, abs=1e-9)
    assert "guidance.load_relief_on" in names and "guidance.load_relief_off" in names
    # alpha sequence in phase 3: alpha_1, then alpha_lim = QA/Q while limiting, then alpha_2
    steer = [(t, o) for t, o in res if o.phase[0] == G.PHASE_STEER]
    t_on = [t for t, n in events if n == "guidance.load_relief_on"][0]
    t_off = [t for t, n in events if n == "guidance.load_relief_off"][0]
    # reconstruct the achieved alpha (alpha_hat after the step) frame by frame
    ah = 0.0
    for t, o in steer:
        ah = ah + o.e_pitch[0]
        if t < t_on - 1e-9:
            assert ah == pytest.approx(5 * DEG, abs=1e-12)
        elif t_on + 1e-9 < t < t_off - 1e-9:
            assert ah == pytest.approx(min(lim / qprof(t), 15 * DEG), rel=1e-9)
            assert qprof(t) * ah == pytest.approx(lim, rel=1e-9)
        elif t > t_off + 1e-9:
            assert ah == pytest.approx(4 * DEG, abs=1e-12)
    # limiting begins when Q alpha_1 reaches the limit (Q rising) and ends when Q alpha_2 falls below it
    # (after max Q)
    assert qprof(t_on) * 5 * DEG == pytest.approx(lim, rel=0.02) and t_on < 35.0
    assert qprof(t_off) * 4 * DEG == pytest.approx(lim, rel=0.02) and t_off > 35.0
    # phases 1-2: theta command 90 deg then the kick, rate feed-forward = eq. 3.20
    for t, o in res:
        if o.phase[0] == G.PHASE_KICK:
            assert o.w_ff[0] == pytest.approx(float(G.kick_rate(t - events[0][0], 8.0, math.pi / 2, 87 * DEG)), abs=1e-12)
        if o.phase[0] == G.PHASE_RISE:
            assert o.theta_cmd[0] == pytest.approx(math.pi / 2) and o.w_ff[0] == 0.0


def test_new_alpha_profile_steers_to_the_limit():
    lim = 2500 * PSF_DEG
    cfg = G.AtmosphericGuidanceConfig(shape="new_alpha", alpha_1=-1 * DEG, qalpha_limit=lim, alpha_max=12 * DEG,
                                      t_end_s=50.0, kick_blend_s=0.0)
    qprof = lambda t: 35e3 * math.exp(-((t - 35.0) / 12.0) ** 2)
    res = _fly(cfg, qprof)
    ah = 0.0
    for t, o in res:
        if o.phase[0] == G.PHASE_STEER:
            ah += o.e_pitch[0]
            assert ah == pytest.approx(-min(lim / qprof(t), 12 * DEG), rel=1e-9)   # sign of alpha_1


def test_blend_weight_is_the_kick_shape_with_its_derivatives():
    """blend_weight_s: 0 -> 1 with the kick's shape; its rate and acceleration are the derivatives of the weight
    (central differences, error O(h^2) ~ 1e-8 at h = 1e-4 s) and vanish at both ends; T <= 0: no blend."""
    T = 4.0
    h = 1e-4
    for t in (0.3, 1.0, 2.0, 3.1, 3.9):
        w, wd, wdd = G.blend_weight_s(t, T)
        wp, wdp, _ = G.blend_weight_s(t + h, T)
        wm, wdm, _ = G.blend_weight_s(t - h, T)
        assert wd == pytest.approx((wp - wm) / (2 * h), abs=1e-7)
        assert wdd == pytest.approx((wdp - wdm) / (2 * h), abs=1e-6)
    assert G.blend_weight_s(2.0, T)[0] == pytest.approx(0.5, abs=1e-15)       # symmetric about the middle
    assert G.blend_weight_s(-1.0, T) == (0.0, 0.0, 0.0) and G.blend_weight_s(5.0, T) == (1.0, 0.0, 0.0)
    for t in (1e-6, T - 1e-6):                                                # rate, acceleration -> 0 at the ends
        _, wd, wdd = G.blend_weight_s(t, T)
        assert abs(wd) < 1e-9 and abs(wdd) < 1e-4
    assert G.blend_weight_s(-1e-12, 0.0) == (1.0, 0.0, 0.0)
    # the separation cap's weight: rises over T before the window, 1 inside it, 0 after
    assert G.separation_weight_s(89.0, 100.0, 110.0, 10.0)[0] == 0.0
    assert G.separation_weight_s(95.0, 100.0, 110.0, 10.0)[0] == pytest.approx(0.5)
    assert G.separation_weight_s(105.0, 100.0, 110.0, 10.0)[0] == 1.0
    assert G.separation_weight_s(110.5, 100.0, 110.0, 10.0)[0] == 0.0
    assert G.separation_cap_s(0.2, 0.02, 0.5) == pytest.approx(0.11) and G.separation_cap_s(0.01, 0.02, 0.7) == 0.01


def test_kick_end_blend_moves_from_the_held_attitude_to_the_alpha_law():
    """With kick_blend_s the phase-3 attitude target is w (gamma_air + alpha_tgt) + (1 - w) theta_f: the pitch error is
    w (alpha_tgt - alpha_hat) + (1 - w) (theta_f - theta), and the rate feed-forward holds the target's rate
    w dgamma/dt + dw/dt ((alpha_tgt - alpha_hat) - (theta_f - theta)) (checked frame by frame against the formula
    with the weight of blend_weight_s; synthetic estimates: attitude, alpha and gamma given)."""
    cfg = G.AtmosphericGuidanceConfig(h_rise_m=400 * FT, theta_f=87 * DEG, T_kick=8.0, shape="bucket",
                                      alpha_1=5 * DEG, alpha_2=4 * DEG, qalpha_limit=2750 * PSF_DEG, t_end_s=40.0,
                                      kick_blend_s=4.0, tracking_ff=True)
    g = G.AtmosphericGuidance(cfg)
    g.reset(1, 0.0)
    g.phase[:] = G.PHASE_STEER
    g.state["t_kick0"] = 10.0                   # the kick ended at 18 s
    ah = 2.0 * DEG
    gam = lambda t: 84.5 * DEG - 0.002 * (t - 18.0)
    for k in range(60):
        t = 18.0 + 0.1 * k
        th = gam(t) + ah                        # no wind: the air-relative path is the Earth-relative one
        o = g.step(G.GuidanceInputs(t, np.array([1e3]), np.array([th]), np.array([ah]), np.array([2e3]),
                                    np.zeros(1), np.array([gam(t)])))
        w, wd, wdd = G.blend_weight_s(t - 18.0, 4.0)
        e_a, e_h = 5 * DEG - ah, 87 * DEG - th
        assert o.e_pitch[0] == pytest.approx(w * e_a + (1 - w) * e_h, abs=1e-12)
        if k > 0:
            assert o.w_ff[0] == pytest.approx(w * -0.002 + wd * (e_a - e_h), abs=1e-9)
        assert g._cmd["a_ff"][0] == pytest.approx(2 * wd * -0.002 + wdd * (e_a - e_h) if k > 0 else 0.0, abs=1e-9)
    assert w == 1.0


def test_accel_mode_gain_and_rate_feed_forward():
    prof = G.AccelDirectionProfile(np.array([0.0, 100.0]), np.array([1.5, 0.5]))
    cfg = G.AtmosphericGuidanceConfig(shape="accel", accel_profile=prof, accel_gain=0.4, t_end_s=40.0)
    g = G.AtmosphericGuidance(cfg)
    g.reset(2, 0.0)
    g.phase[:] = G.PHASE_STEER
    gam = lambda t: 1.2 - 0.01 * t
    for k in range(5):
        t = 20.0 + 0.1 * k
        gi = G.GuidanceInputs(t, np.full(2, 1e3), np.full(2, 1.3), np.array([0.01, -0.01]), np.full(2, 5e3),
                              np.array([0.02, -0.005]), np.full(2, gam(t)))
        o = g.step(gi)
    assert o.e_pitch[0] == pytest.approx(0.4 * 0.02) and o.e_pitch[1] == pytest.approx(0.4 * -0.005)
    assert o.w_ff == pytest.approx(np.full(2, -0.01), rel=1e-9)          # d(gamma)/dt
    assert prof(50.0) == pytest.approx(1.0) and prof(-5.0) == pytest.approx(1.5) and prof(500.0) == 0.5


def test_separation_window_caps_alpha():
    cfg = G.AtmosphericGuidanceConfig(shape="bucket", alpha_1=6 * DEG, alpha_2=6 * DEG, sep_window_s=(30.0, 40.0),
                                      alpha_sep=1 * DEG, t_end_s=60.0)
    res = _fly(cfg, lambda t: 3e3)
    ah = 0.0
    for t, o in res:
        if o.phase[0] == G.PHASE_STEER:
            ah += o.e_pitch[0]
            if 30.0 <= t <= 40.0:
                assert abs(ah) == pytest.approx(1 * DEG, abs=1e-12)
            elif t > 40.0 + 1e-9:
                assert ah == pytest.approx(6 * DEG, abs=1e-12)


def test_bad_configuration_refused():
    with pytest.raises(InputError):
        G.AtmosphericGuidanceConfig(shape="accel")                 # no profile
    with pytest.raises(InputError):
        G.AtmosphericGuidanceConfig(shape="zigzag")
    with pytest.raises(InputError):
        G.AtmosphericGuidanceConfig(T_kick=-1.0)
    with pytest.raises(InputError):
        G.AtmosphericGuidanceConfig(qalpha_limit=0.0)
    with pytest.raises(InputError):
        G.AccelDirectionProfile(np.array([0.0, 1.0]), np.array([0.0]))


def test_alpha_limit_rate_band_limited_derivative():
    """alpha_limit_rate: tau = 0 is the plain frame difference; a ramp is differentiated exactly after the
    transient; white noise passes with the gain (1 - a)/dt sqrt(2/(1+a)) (analytic), 0.069 x the plain
    difference's sqrt(2)/dt at tau = 1 s, dt = 0.1 s."""
    dt = 0.1
    x = np.array([0.2])
    r, xn = G.alpha_limit_rate(x, np.array([0.25]), dt, 0.0)
    assert r[0] == pytest.approx(0.5, rel=1e-12) and xn[0] == 0.25
    slope = -0.003                       # rad/s, alpha_lim falling while Q rises
    x = np.array([0.2])
    for k in range(1, 200):
        r, x = G.alpha_limit_rate(x, np.array([0.2 + slope * k * dt]), dt, 1.0)
    assert r[0] == pytest.approx(slope, rel=1e-6)
    rng = np.random.default_rng(1)
    sig = 1e-3
    u = sig * rng.standard_normal(200_000)
    x = np.zeros(1)
    out = np.empty_like(u)
    for k, uk in enumerate(u):
        r, x = G.alpha_limit_rate(x, np.array([uk]), dt, 1.0)
        out[k] = r[0]
    a = math.exp(-dt / 1.0)
    expect = (1 - a) / dt * math.sqrt(2 / (1 + a)) * sig
    assert np.std(out[100:]) == pytest.approx(expect, rel=0.02)
    assert expect / (math.sqrt(2) / dt * sig) == pytest.approx(0.069, abs=0.001)
