"""The phase-3 velocity-following yaw before PEG engagement (issue 17, the dispersed sideslip after PEG).

In the cross winds of the lower atmosphere the sideslip relief turns the vehicle into the relative wind and the
Earth-relative velocity follows it out of the launch-azimuth plane; above the winds the relief's target returns to
zero and the body went back to the azimuth, so at PEG engagement the sideslip was the velocity's heading error (the
2,000-run study: up to 8.5 deg, 20 runs above 3 deg with re-planning). The law
(``gnc.guidance.atmospheric.yaw_follow_weight_s``, ``gnc.control.attitude.yaw_relief_step_s``) adds ``w b_az`` to
the relief's yaw-offset target, w rising 0 -> 1 from 10 s to 3 s before the scheduled end of phase 3, so the body
turns onto the air-relative velocity's heading (zero sideslip, against the wind estimate held from 5 kPa) with the
relief's rate, acceleration and size limits, and PEG engages on the relative wind.

* the weight in closed form (the window, no action without air or without a scheduled end);
* the law alone, on a plant whose attitude loop holds the commanded yaw exactly (e_yaw = -offset, so the sideslip
  is b_az - offset): the offset converges to the velocity heading error b_az in the time of the trapezoidal
  profile (rate 2 deg/s, 1 deg/s^2; closed form +-2 frames), never faster, never beyond the 15 deg bound, and the
  sideslip left is exactly 0 (or b_az - 15 deg beyond the bound); at weight 0 it is the relief alone;
* the closed loop: run 1010 of the default 2,000-run study (seed 2026, its own draws), whose broad cross winds left
  5.03 deg of sideslip at PEG engagement with the former law (re-flown, identical to the study's record): with the
  law <= 3 deg, and with the law switched off > 3 deg again;
* the guidance block: the followed sideslip uses the wind estimate held once Q_hat falls below 5 kPa after max Q.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from flightsim.constants import DEG
from flightsim.errors import InputError
from gnc.control import attitude as C
from gnc.fsw import messages as MSG
from gnc.guidance import atmospheric as A

T_END = 143.5


@pytest.mark.parametrize("ts, want", [
    (120.0, 0.0), (T_END - 10.0, 0.0),                      # before the window
    (T_END - 6.5, 0.5), (T_END - 8.6, 0.2),                 # linear inside it
    (T_END - 3.0, 1.0), (T_END, 1.0), (T_END + 5.0, 1.0),   # held at 1 after it
])
def test_weight_window_closed_form(ts, want):
    got = A.yaw_follow_weight_s(ts, T_END, 10.0, 3.0, 500.0, 10.0)
    assert got == pytest.approx(want, abs=1e-12)


@pytest.mark.parametrize("q_hat, t_end", [(5.0, T_END), (0.0, T_END), (math.nan, T_END), (500.0, math.inf)])
def test_no_action_without_air_or_without_a_scheduled_end(q_hat, t_end):
    assert A.yaw_follow_weight_s(T_END, t_end, 10.0, 3.0, q_hat, 10.0) == 0.0


def test_window_is_checked_where_it_enters():
    with pytest.raises(InputError, match="yaw_follow_window_s"):
        A.AtmosphericGuidanceConfig(yaw_follow_window_s=(3.0, 10.0))
    with pytest.raises(InputError, match="yaw_follow_q_min_pa"):
        A.AtmosphericGuidanceConfig(yaw_follow_q_min_pa=-1.0)
    p = A.guidance_params(A.AtmosphericGuidanceConfig())
    assert (p["vf_on"][0], p["vf_r1"][0], p["vf_r2"][0], p["vf_qmin"][0], p["vf_qw"][0]) == (1.0, 10.0, 3.0, 10.0,
                                                                                           5000.0)
    with pytest.raises(InputError, match="yaw_follow_wind_q_pa"):
        A.AtmosphericGuidanceConfig(yaw_follow_wind_q_pa=-1.0)
    assert A.guidance_params(A.AtmosphericGuidanceConfig(**A.STEP_LAW))["vf_on"][0] == 0.0


def _follow(b_az, w=1.0, beta_lim=math.pi, n=200, dt=0.1):
    """Fly the offset on a plant whose attitude loop holds the commanded yaw exactly (e_yaw = -offset): the
    sideslip is b_az - offset. Returns the offsets, their rates and the sideslips, one per frame."""
    s = np.zeros(1, C.CTRL_STATE)[0]
    s["k_roll"] = 1.0
    cmd = MSG.record(MSG.CMD)
    cmd.yaw_relief, cmd.beta_lim, cmd.yr_follow = True, beta_lim, w
    cmd.yr_rate, cmd.yr_acc, cmd.yr_max, cmd.yr_lead, cmd.yr_tau = 2 * DEG, DEG, 15 * DEG, 1.5, 0.5
    yr, out = 0.0, []
    for _ in range(n):
        e_yaw = -yr
        cmd.beta_hat = cmd.beta_vf = b_az + e_yaw
        yr, yw = C.yaw_relief_step_s(s, cmd, e_yaw, dt)
        out.append((yr, yw, b_az - yr))
    return np.array(out)


@pytest.mark.parametrize("b_az_deg", [8.5, -11.6, 3.0])
def test_offset_converges_to_the_velocity_heading_with_the_rate_and_acceleration_limits(b_az_deg):
    b_az, dt, rate, acc = b_az_deg * DEG, 0.1, 2 * DEG, DEG
    h = _follow(b_az)
    yr, yw, beta = h[:, 0], h[:, 1], h[:, 2]
    assert np.all(np.abs(yw) <= rate + 1e-15)
    assert np.all(np.abs(np.diff(np.r_[0.0, yw])) <= 1.2 * acc * dt)     # as the relief's (test_sideslip_relief)
    assert np.all(np.abs(yr) <= abs(b_az) + 1e-15)                       # no overshoot
    k = int(np.argmax(np.abs(yr - b_az) < 1e-15))
    assert np.all(np.abs(beta[k:]) < 1e-15)                              # zero sideslip, exactly
    d = abs(b_az)
    # trapezoid (rate reached when d > rate^2 / acc) or triangle
    t_min = rate / acc * 2 + (d - rate ** 2 / acc) / rate if d > rate ** 2 / acc else 2 * math.sqrt(d / acc)
    assert (k + 1) * dt == pytest.approx(t_min, abs=2 * dt)


def test_offset_is_bounded_at_the_relief_size():
    h = _follow(20.0 * DEG)
    assert np.max(h[:, 0]) == pytest.approx(15.0 * DEG, abs=1e-15)
    assert h[-1, 2] == pytest.approx(5.0 * DEG, abs=1e-15)


def test_weight_zero_is_the_relief_alone_and_a_half_weight_halves_the_sideslip_inside_the_limit():
    # weight 0, relief limit 4 deg: the offset takes the excess over the limit only (8.5 - 4)
    h0 = _follow(8.5 * DEG, w=0.0, beta_lim=4 * DEG)
    assert h0[-1, 0] == pytest.approx(4.5 * DEG, abs=1e-15) and h0[-1, 2] == pytest.approx(4 * DEG, abs=1e-15)
    # weight 0, no relief (limit pi): nothing
    assert np.all(_follow(8.5 * DEG, w=0.0)[:, 0] == 0.0)
    # weight 0.5, limit 4: the excess plus half the allowance, sideslip 2 deg
    h5 = _follow(8.5 * DEG, w=0.5, beta_lim=4 * DEG)
    assert h5[-1, 2] == pytest.approx(2 * DEG, abs=1e-15)


# -- closed loop: run 1010 of the default study -------------------------------------------------------------------
@pytest.fixture(scope="module")
def run_1010():
    """Run 1010 of the default study (``flightsim montecarlo --runs 2000``, seed 2026, vehicles/dispersions/
    default.toml), without re-planning, with the law and with it switched off (``yaw_follow=False``)."""
    from pathlib import Path

    import runs.wiring.mc_ascent as M
    from flightsim.dispersions import load_spec
    spec = load_spec(Path(__file__).resolve().parents[1] / "vehicles" / "dispersions" / "default.toml")
    draws = spec.draw_batch([1010], 2026)
    flight = M.AscentMC.design()
    out = {"law": flight(draws, [1010])[0]}
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(M, "relief_overrides", lambda r, _o=M.relief_overrides: {**_o(r), "yaw_follow": False})
        M._CACHE.clear()
        out["off"] = flight(draws, [1010])[0]
    M._CACHE.clear()
    return out


def test_run_1010_sideslip_after_peg_within_3_deg_with_the_law(run_1010):
    """Measured: 1.56 deg with the law (-0.09 deg at the engagement instant, the peak 4 s later in PEG's bounded
    yaw), 5.03 deg with it off (at the engagement instant, 143.5 s, the body still at the azimuth); margin 8,169
    against 8,179 kg (the 200 kg allowance: the turn's cost in the worst of runs 1010 / 1096 with re-planning was
    394 kg, without re-planning 9-56 kg)."""
    on, off = run_1010["law"], run_1010["off"]
    assert on.get("status", "ok") == "ok" and off.get("status", "ok") == "ok", (on.get("reason"), off.get("reason"))
    assert off["max_sideslip_after_peg_deg"] > 3.0
    assert on["max_sideslip_after_peg_deg"] <= 3.0
    assert on["max_gimbal_deg"] < 9.0 * 0.9
    assert on["propellant_margin_kg"] > off["propellant_margin_kg"] - 200.0


def test_guidance_block_holds_the_wind_estimate_below_its_q_and_commands_the_weight():
    """``steer_with_load_relief`` in phase 3: above vf_qw (5 kPa) after max Q the followed sideslip uses the present
    wind estimate; once Q_hat falls below it the estimate is held, so a later (low-Q, untrustworthy) wind estimate
    changes beta_hat but not beta_vf. The velocity 2,000 m/s north, body along it (C_BN = I): a 100 m/s east wind
    estimate is a sideslip asin(100 / |v - w|) to the west (negative)."""
    cfg = A.AtmosphericGuidanceConfig(t_end_s=T_END, relief_sideslip=True)
    p = A.guidance_params(cfg)[0]
    s = A.guidance_state(1)[0]
    s["phase"], s["q_max"] = 3.0, 30e3
    nav, est, cmd = MSG.record(MSG.NAV), MSG.record(MSG.EST), MSG.record(MSG.CMD)
    nav.C_BN[:] = np.eye(3)
    nav.v_N[:] = (2000.0, 0.0, 0.0)
    est.alpha_hat, est.theta_T, est.gamma = 0.0, 0.0, 0.0
    ux = np.zeros(1)

    def frame(ts, q, wind_e):
        est.q_hat = q
        est.wind[:] = (0.0, wind_e, 0.0)
        A.steer_with_load_relief(p, s, ts, nav, est, np.zeros(1), ux, cmd)
        return cmd.beta_hat, cmd.beta_vf, cmd.yr_follow

    b = math.asin(-100.0 / math.hypot(2000.0, 100.0))
    bh, bv, w = frame(120.0, 8000.0, 100.0)                 # above vf_qw: the present estimate, before the window
    assert bh == pytest.approx(b, abs=1e-12) and bv == pytest.approx(b, abs=1e-12) and w == 0.0 and not s["vf_held"]
    bh, bv, w = frame(125.0, 4000.0, 100.0)                 # below: held
    assert s["vf_held"] and bv == pytest.approx(b, abs=1e-12)
    bh, bv, w = frame(T_END - 6.5, 800.0, 0.0)              # a new estimate: beta_hat follows it, beta_vf does not
    assert bh == pytest.approx(0.0, abs=1e-12) and bv == pytest.approx(b, abs=1e-12) and w == pytest.approx(0.5)
    assert cmd.yaw_relief
    bh, bv, w = frame(T_END - 1.0, 5.0, 0.0)                # no air: no weight
    assert w == 0.0
    # the held estimate goes out in the command, in phase 4 too (the block runs every frame): the control block
    # bounds PEG's sideslip against it (gnc.control.attitude.control, peg_sideslip_limit_s)
    s["phase"] = 4.0
    frame(T_END + 20.0, 50.0, -40.0)
    assert cmd.vf_held and tuple(cmd.vf_wind) == (0.0, 100.0, 0.0)
