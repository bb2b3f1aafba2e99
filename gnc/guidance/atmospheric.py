"""Atmospheric guidance of the A.L.S. ascent, phases 1-3 (thesis 3.3, 3.5).

Phase 1 vertical rise: pitch attitude 90 deg, pitch rate zero, until the estimated height above the pad reaches
``h_rise_m`` (400 ft by default, eq. 3.1).
Phase 2 launch manoeuvre (pitch-rate kick) of duration ``T_kick`` from 90 deg to ``theta_f`` (eq. 3.20-3.21)::

    w_c(t') = (theta_f - theta_0)/T_kick * (1 - cos(2 pi t'/T_kick))
    theta_c(t') = theta_0 + (theta_f - theta_0) * (t'/T_kick - sin(2 pi t'/T_kick)/(2 pi))

with ``t'`` the time since the end of phase 1; w_c and its derivative are zero at both ends.
Phase 3 endoatmospheric steering with dual-mode Q-alpha load relief (eq. 3.6-3.7). The primary mode follows a
stored profile: acceleration direction ('accel' shape, the flight mode) or angle of attack ('bucket' or
'new_alpha' shapes, the design mode of Figure 3.9). Load relief is the clip of the target angle of attack at
``alpha_lim = QA_lim / Q_hat``: the pitch error handed to the attitude loop is
``clip(alpha_hat + e_primary, -alpha_lim, alpha_lim) - alpha_hat``, which equals the primary error while following
it keeps ``Q_hat |alpha|`` below the limit and holds ``|alpha_hat| = alpha_lim`` otherwise (the switch is
bumpless because both errors agree at the boundary).
Bounded relief (issue 17): in the 'accel' mode the limit is ``QA_lim + w(|e_A|) (QA_ceil - QA_lim)``, w rising
linearly from 0 at a steering error |e_A| = e1 to 1 at e2 (``bounded_qalpha_limit_s``), so relief cannot drive the
path away from the stored profile without bound (flatter path -> higher Q -> smaller alpha_lim -> flatter path):
it trades load margin up to the ceiling for the trajectory. Sideslip relief: the same limit holds on the total
angle, pitch first, the sideslip limited to ``sqrt(alpha_lim^2 - alpha_cmd^2)`` (``sideslip_limit_s``), the yaw
channel turning into the relative wind when a cross-wind would pass it: a yaw offset from the launch azimuth that
brings the sideslip of the azimuth-hold attitude to the limit, flown rate- and acceleration-limited and bounded
(``gnc.control.attitude.yaw_relief_s``; 2 deg/s, 1 deg/s^2, 15 deg) towards the excess predicted 1.5 s ahead
(``yaw_relief_lead_target_s``: steep shears), with the roll moment that the product of
inertia J_xz couples to the yaw acceleration allocated with the yaw command (``gnc.control.attitude.control_law``).
Velocity-following yaw before PEG engagement (``yaw_follow_weight_s``): over the last seconds of phase 3 the same
offset turns the body onto the air-relative velocity's heading (zero sideslip), so that PEG engages on the relative
wind and not on the launch azimuth the velocity was turned away from by the cross winds.

All angles rad, rates rad/s, dynamic pressure Pa, Q-alpha Pa*rad (``flightsim.constants.PSF_DEG`` converts
psf-deg). Arrays batched (N,).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from numba import njit

from flightsim import constants as K
from flightsim.errors import InputError, check_positive, check_range
from gnc.scalar import BLOCK_JIT, clip as _clip, lowpass_rate as _lowpass_rate, sign as _sign

PHASE_RISE, PHASE_KICK, PHASE_STEER, PHASE_DONE = 1, 2, 3, 4


# ----------------------------------------------------------------------------------------------------------------
# the blocks: scalar compiled laws (one source; the batched functions and AtmosphericGuidance call them)
# ----------------------------------------------------------------------------------------------------------------
JIT = dict(BLOCK_JIT)   # no reference counting, no division checks: gnc.scalar.BLOCK_JIT

GUID_PARAMS = np.dtype([
    ("h_rise", "f8"), ("th0", "f8"), ("thf", "f8"), ("T_kick", "f8"),
    ("shape", "i8"),                                   # SHAPES: 0 accel, 1 bucket, 2 new_alpha
    ("alpha1", "f8"), ("alpha2", "f8"), ("qalpha_limit", "f8"), ("alpha_max", "f8"),
    ("t_end", "f8"), ("q_end", "f8"), ("accel_gain", "f8"),
    ("sep_t0", "f8"), ("sep_t1", "f8"), ("alpha_sep", "f8"), ("ff_tau", "f8"),
    ("lr_e1", "f8"), ("lr_e2", "f8"), ("lr_qa_ceil", "f8"), ("lr_lat", "f8"),
    ("lr_lat_qa", "f8"), ("lr_yr_rate", "f8"), ("lr_yr_acc", "f8"), ("lr_yr_max", "f8"),
    ("lr_yr_lead", "f8"), ("lr_yr_tau", "f8"), ("lr_lat_k", "f8"), ("kick_blend", "f8"), ("sep_blend", "f8"),
    ("alpha_lag", "f8"), ("trk_ff", "f8"),
    ("vf_on", "f8"), ("vf_r1", "f8"), ("vf_r2", "f8"), ("vf_qmin", "f8"), ("vf_qw", "f8")],
    align=True)
"""Parameters of the phase 1-3 guidance blocks (``AtmosphericGuidanceConfig`` in SI, see ``guidance_params``;
``alpha_lag`` [s], the ramp lag of the flight software's angle-of-attack filter, is set by the flight software that
owns the filter, ``gnc.fsw.atmospheric_phases``; 0 here). ``vf_on`` (1: on), ``vf_r1``, ``vf_r2``, ``vf_qmin``, ``vf_qw`` [Pa]:
the phase-3 velocity-following yaw before PEG engagement (``yaw_follow_weight_s``)."""

GUID_STATE = np.dtype([
    ("phase", "f8"), ("t_kick0", "f8"), ("lim_started", "b1"), ("lr_active", "b1"), ("q_max", "f8"),
    ("theta_hold", "f8"), ("gam_prev", "f8"), ("alim_x", "f8"), ("t_prev", "f8"), ("qa_run", "f8"),
    ("lr_w", "f8"), ("gw_x", "f8"), ("vf_wind", "f8", (3,)), ("vf_held", "b1")], align=True)
"""State of the guidance blocks (phase, kick start, bucket latch, load-relief flag, max Q_hat, held attitude,
flight-path angle / low-passed alpha_lim / time of the previous frame for the rate feed-forward; ``qa_run`` this
run's own Q-alpha limit [Pa rad] when > 0 (set by an in-flight re-plan, ``gnc.planning.replan``; 0: the
configuration's), ``lr_w`` the weight of the primary mode in the bounded load relief of the last frame, ``gw_x``
the low-passed difference of the air-relative and the Earth-relative flight-path angles [rad], the state of its
band-limited rate (the alpha shapes' rate feed-forward)), ``vf_wind`` the wind estimate [m/s, NED] the
velocity-following yaw uses, held (``vf_held``) once Q_hat has fallen below ``vf_qw`` after its maximum)."""

SHAPES = {"accel": 0, "bucket": 1, "new_alpha": 2}


@njit(**JIT)
def kick_rate_s(t_rel, T_kick, theta0, theta_f):
    """Commanded pitch rate [rad/s] of the kick (eq. 3.20) at ``t_rel`` [s] after its start; zero outside.

    Arguments: t_rel time since the kick started [s]; T_kick its duration [s]; theta0 the attitude at its start
    and theta_f at its end [rad].
    """
    if t_rel >= 0.0 and t_rel <= T_kick:
        return (theta_f - theta0) / T_kick * (1.0 - math.cos(2.0 * math.pi * t_rel / T_kick))
    return 0.0


@njit(**JIT)
def kick_attitude_s(t_rel, T_kick, theta0, theta_f):
    """Commanded pitch attitude [rad] of the kick (eq. 3.21, the integral of ``kick_rate_s``).

    Arguments: t_rel time since the kick started [s]; T_kick its duration [s]; theta0, theta_f the attitudes at
    its start and end [rad].
    """
    tau = _clip(t_rel / T_kick, 0.0, 1.0)
    return theta0 + (theta_f - theta0) * (tau - math.sin(2.0 * math.pi * tau) / (2.0 * math.pi))


@njit(**JIT)
def kick_accel_s(t_rel, T_kick, theta0, theta_f):
    """Commanded pitch acceleration [rad/s^2] of the kick (the derivative of ``kick_rate_s``); zero outside
    (used by the predictive model's moment balance, gnc.planning.predictive).

    Arguments: t_rel time since the kick started [s]; T_kick its duration [s]; theta0 the attitude at its start
    and theta_f at its end [rad].
    """
    if t_rel >= 0.0 and t_rel <= T_kick:
        w = 2.0 * math.pi / T_kick
        return (theta_f - theta0) / T_kick * w * math.sin(w * t_rel)
    return 0.0


@njit(**JIT)
def blend_weight_s(t_rel, T_blend):
    """Weight ``w``, its rate ``dw/dt`` [1/s] and acceleration [1/s^2] of a smooth blend that starts ``t_rel`` [s] ago and lasts
    ``T_blend`` [s]: the kick's shape (eq. 3.21 with theta from 0 to 1), ``w = u - sin(2 pi u)/(2 pi)``,
    ``u = t_rel/T_blend`` clipped to [0, 1]; w and its first two derivatives are continuous, the rate and the
    acceleration are zero at both ends (peak rate 2/T_blend, peak acceleration 2 pi/T_blend^2). T_blend <= 0:
    no blend (w = 1: the blend's start is the switch itself, whatever the rounding of t_rel). The one law of the guidance's blended commands (the kick end and the
    separation cap, ``steer_with_load_relief``) and of the predictive model that flies them
    (``gnc.planning.predictive``)."""
    if T_blend <= 0.0:
        return 1.0, 0.0, 0.0
    if t_rel <= 0.0:
        return 0.0, 0.0, 0.0
    if t_rel >= T_blend:
        return 1.0, 0.0, 0.0
    return (kick_attitude_s(t_rel, T_blend, 0.0, 1.0), kick_rate_s(t_rel, T_blend, 0.0, 1.0),
            kick_accel_s(t_rel, T_blend, 0.0, 1.0))


@njit(**JIT)
def separation_weight_s(ts, sep_t0, sep_t1, T_blend):
    """Weight [-], its rate [1/s] and acceleration [1/s^2] of the separation cap at time ``ts`` [s]: the blend
    (``blend_weight_s``) from ``sep_t0 - T_blend`` to 1 at the window's start ``sep_t0``, 1 until its end
    ``sep_t1``, 0 outside (a window that is not set has sep_t0 = inf)."""
    if ts < sep_t0 - T_blend or ts > sep_t1:
        return 0.0, 0.0, 0.0
    return blend_weight_s(ts - (sep_t0 - T_blend), T_blend)


@njit(**JIT)
def separation_cap_s(alpha_tgt, alpha_sep, w):
    """The angle of attack [rad] commanded with the separation cap blended in: ``alpha_tgt + w (clip(alpha_tgt,
    +-alpha_sep) - alpha_tgt)`` (w = 1: the cap |alpha| <= alpha_sep itself). The command is blended, not the
    limit: a limit descending through the command would switch at a time that moves with the trajectory (a kink
    the predictive model's objective would see as integer-step quantisation).

    Arguments: alpha_tgt the target after the load relief [rad]; alpha_sep the cap [rad]; w the weight
    (``separation_weight_s``)."""
    return alpha_tgt + w * (_clip(alpha_tgt, -alpha_sep, alpha_sep) - alpha_tgt)


@njit(**JIT)
def alpha_primary_s(shape, alpha1, alpha2, a_lim, lim_started, past_max_q):
    """Angle of attack [rad] the primary mode of the alpha shapes asks for, before load relief: bucket
    (shape 1): alpha_1 until Q-alpha limiting has begun and Q has passed its maximum, then alpha_2; new alpha
    (shape 2): the limit a_lim itself with the sign of alpha_1. The one source of the law for the flight
    software (``steer_with_load_relief``) and the predictive model (``gnc.planning.predictive``).

    Arguments: shape (SHAPES code, 1 or 2); alpha1, alpha2 [rad]; a_lim the Q-alpha limit [rad]
    (``alpha_limit_s``); lim_started: the limit has bound; past_max_q: Q is below its maximum so far.
    """
    if shape == 1:
        return alpha2 if (lim_started and past_max_q) else alpha1
    return (1.0 if alpha1 >= 0 else -1.0) * a_lim


@njit(**JIT)
def alpha_limit_s(qalpha_limit, q_hat, alpha_max):
    """``alpha_lim = QA_lim / Q_hat`` [rad] (eq. 3.7), capped at alpha_max (Q_hat -> 0 at lift-off, in vacuum).

    Arguments: qalpha_limit [Pa rad]; q_hat the estimated dynamic pressure [Pa]; alpha_max the cap [rad].
    """
    return min(qalpha_limit / max(q_hat, 1e-9), alpha_max)


@njit(**JIT)
def load_relief_s(alpha_hat, e_primary, alpha_lim):
    """Dual-mode load relief: ``(e_pitch, active)``. The primary mode asks for alpha = alpha_hat + e_primary; the
    target is clipped to +-alpha_lim; active where the clip binds."""
    target = alpha_hat + e_primary
    clipped = _clip(target, -alpha_lim, alpha_lim)
    return clipped - alpha_hat, clipped != target


@njit(**JIT)
def relief_weight_s(e_steer, e1, e2):
    """Weight of the primary mode in the bounded load relief: 0 while the steering error ``|e_steer|`` is at
    most ``e1``, 1 from ``e2`` on, linear between [rad]; e1 = inf keeps the unbounded relief (weight 0)."""
    a = abs(e_steer)
    if not a > e1:
        return 0.0
    if not e2 > e1:
        return 1.0
    return min(1.0, (a - e1) / (e2 - e1))


@njit(**JIT)
def sideslip_limit_s(alpha_cmd, alpha_lim):
    """Sideslip limit of the total-angle load relief [rad]: ``sqrt(max(alpha_lim^2 - alpha_cmd^2, 0))``.

    Pitch has priority (alpha_cmd is the angle of attack the pitch relief commands, ``load_relief_s``); the
    sideslip gets the rest of the circle ``|(alpha, beta)| <= alpha_lim``, so Q |alpha_total| <= QA_lim when both
    clip. The limit depends on the pitch command only, never on the sideslip it limits (a limit computed from the
    measured sideslip would shrink as the relief reduces it: a positive feedback that made the yaw loop
    oscillate at +-11 deg in the first trial). The yaw channel (``gnc.control.attitude.attitude_errors_s``) holds
    the launch azimuth while the sideslip of that attitude is inside +-beta_lim, and the sideslip at the limit
    otherwise (it turns into the relative wind).
    """
    d = alpha_lim * alpha_lim - alpha_cmd * alpha_cmd
    return math.sqrt(d) if d > 0 else 0.0


@njit(**JIT)
def sideslip_s(C_BN, v_N, wind_N):
    """Estimated sideslip [rad]: ``asin(v_y / |v|)`` of the air-relative velocity ``C_BN (v_N - wind_N)`` in body
    axes (navigated velocity, estimated wind); 0 at zero airspeed."""
    r0, r1, r2 = v_N[0] - wind_N[0], v_N[1] - wind_N[1], v_N[2] - wind_N[2]
    vy = C_BN[1, 0] * r0 + C_BN[1, 1] * r1 + C_BN[1, 2] * r2
    vv = math.sqrt(r0 * r0 + r1 * r1 + r2 * r2)
    return math.asin(_clip(vy / vv, -1.0, 1.0)) if vv > 1e-6 else 0.0


@njit(**JIT)
def yaw_follow_weight_s(ts, t_end, t1, t2, q_hat, q_min):
    """Weight [0, 1] of the phase-3 velocity-following yaw (the zero-sideslip turn before PEG engagement): 0 until
    ``t1`` [s] before the end of phase 3 ``t_end`` [s], rising linearly to 1 at ``t2`` before it (t1 > t2 >= 0),
    and 0 without air (Q_hat < q_min [Pa], or not finite: no sideslip to follow) or without a scheduled end
    (t_end not finite). ts the time since the flight software's reset [s]; q_hat the estimated dynamic pressure
    [Pa]."""
    if not (q_hat >= q_min and math.isfinite(t_end)):
        return 0.0
    if t1 <= t2:
        return 1.0 if ts >= t_end - t2 else 0.0
    return _clip((ts - (t_end - t1)) / (t1 - t2), 0.0, 1.0)


@njit(**JIT)
def bounded_qalpha_limit_s(qalpha_limit, qalpha_ceiling, e_steer, e1, e2):
    """Q-alpha limit of the bounded load relief [Pa rad]: ``QA_lim + w (QA_ceil - QA_lim)``, ``w =
    relief_weight_s(e_steer, e1, e2)``. Arguments: qalpha_limit QA_lim, the design limit flown [Pa rad];
    qalpha_ceiling QA_ceil [Pa rad]; e_steer the steering error towards the stored profile [rad]; e1, e2 [rad]. While the path is within e1 of the stored profile the relief holds the
    design limit (eq. 3.7); as the steering error grows to e2 the limit rises to the ceiling (below the structural
    capability), so the relief gives up load margin, never the trajectory, until the ceiling is reached: the loop
    "flatter path -> higher Q -> smaller alpha_lim -> flatter path" is opposed by a limit that grows with the
    path's deviation. A ceiling below the design limit is not used (the design limit holds)."""
    w = relief_weight_s(e_steer, e1, e2)
    return qalpha_limit + w * max(qalpha_ceiling - qalpha_limit, 0.0)


@njit(**JIT)
def alpha_limit_rate_s(x, a_lim, dt, tau_s):
    """Band-limited derivative of alpha_lim for the load-relief rate feed-forward: ``(rate, x_next)``.

    ``D(s) = s/(tau s + 1)`` on the ZOH discretisation of ``1/(tau s + 1)`` (``a = exp(-dt/tau)``, the c2d result
    of ``gnc.navigation.filters.design_lowpass``): x is the low-passed alpha_lim of the frames before,
    ``rate = (1 - a)/dt (a_lim - x)`` (a ramp is differentiated without gain error), then
    ``x <- a x + (1 - a) a_lim``; tau = 0 gives the plain difference.

    Why: alpha_lim = QA_lim/Q_hat and Q_hat carries the noise of the air-data wind estimate; differenced over one
    0.1 s frame that noise is amplified by sqrt(2)/dt ~ 14 and went straight to the nozzles. For white noise of
    std sigma on alpha_lim the output std is ``(1 - a)/dt sqrt(2/(1 + a)) sigma``, 0.069 x the plain difference's
    (tau = 1 s, dt = 0.1 s); alpha_lim changes over tens of seconds, so the ~1 s lag costs nothing.

    Arguments: x the filter state (the low-passed alpha_lim) [rad]; a_lim this frame's alpha_lim [rad]; dt the
    frame [s]; tau_s the filter time constant [s].
    """
    return _lowpass_rate(x, a_lim, dt, tau_s)


# -- declared mode switches: entry conditions (gnc.fsw.atmospheric_phases.PHASE_EVENTS lists them in order) ------------------
@njit(**JIT)
def enter_kick(p, s, ts, nav, est):
    """Phase 1 -> 2: the estimated height above the pad reaches h_rise.

    Block arguments
    (the signature of its slot in gnc.fsw.atmospheric_phases.BLOCKS, one run per call): p the (1,) guidance parameter record
    GUID_PARAMS of the configuration (guidance_params) read by field; s this run's GUID_STATE record (phase 1-4,
    kick start time, load-relief flag, ...), updated in place; ts time since the flight software's reset [s];
    nav the navigated state (gnc.fsw.messages.NAV: r_I, v_I [m, m/s] ECI, C_BN, alt and h_rise [m], theta [rad]);
    est the estimates (gnc.fsw.messages.EST: alpha_hat [rad], q_hat [Pa], theta_T [rad], e_acc [rad], gamma [rad]).
    """
    return s.phase == 1.0 and nav.h_rise >= p.h_rise


@njit(**JIT)
def enter_steer(p, s, ts, nav, est):
    """Phase 2 -> 3: the kick has lasted T_kick.

    Block arguments (the signature of its
    slot in gnc.fsw.atmospheric_phases.BLOCKS, one run per call): p the (1,) guidance parameter record GUID_PARAMS of the
    configuration (guidance_params) read by field; s this run's GUID_STATE record (phase 1-4, kick start time,
    load-relief flag, ...), updated in place; ts time since the flight software's reset [s]; nav the navigated
    state (gnc.fsw.messages.NAV: r_I, v_I [m, m/s] ECI, C_BN, alt and h_rise [m], theta [rad]); est the estimates
    (gnc.fsw.messages.EST: alpha_hat [rad], q_hat [Pa], theta_T [rad], e_acc [rad], gamma [rad]).
    """
    return s.phase == 2.0 and (ts - s.t_kick0 >= p.T_kick - 1e-9)


@njit(**JIT)
def enter_exo(p, s, ts, nav, est):
    """Phase 3 -> 4: t_end reached, or Q_hat has passed its maximum and fallen below q_end (q_end > 0).

    Block
    arguments (the signature of its slot in gnc.fsw.atmospheric_phases.BLOCKS, one run per call): p the (1,) guidance
    parameter record GUID_PARAMS of the configuration (guidance_params) read by field; s this run's GUID_STATE
    record (phase 1-4, kick start time, load-relief flag, ...), updated in place; ts time since the flight
    software's reset [s]; nav the navigated state (gnc.fsw.messages.NAV: r_I, v_I [m, m/s] ECI, C_BN, alt and h_rise
    [m], theta [rad]); est the estimates (gnc.fsw.messages.EST: alpha_hat [rad], q_hat [Pa], theta_T [rad], e_acc
    [rad], gamma [rad]).
    """
    return s.phase == 3.0 and ((ts >= p.t_end - 1e-9) or (p.q_end > 0 and s.q_max > 2 * p.q_end
                                                           and est.q_hat < p.q_end))


@njit(**JIT)
def phase_logic(p, s, ts, nav, est, ev):
    """Evaluate the mode switches in their declared order on this frame's estimates; entry actions: the kick
    clock starts, the attitude at the end of phase 3 is held. Fills ev (``gnc.fsw.messages.EVENTS``).

    Block arguments (the signature of its slot in gnc.fsw.atmospheric_phases.BLOCKS, one run per call): p the (1,) guidance
    parameter record GUID_PARAMS of the configuration (guidance_params) read by field; s this run's GUID_STATE
    record (phase 1-4, kick start time, load-relief flag, ...), updated in place; ts time since the flight
    software's reset [s]; nav the navigated state (gnc.fsw.messages.NAV: r_I, v_I [m, m/s] ECI, C_BN, alt and h_rise
    [m], theta [rad]); est the estimates (gnc.fsw.messages.EST: alpha_hat [rad], q_hat [Pa], theta_T [rad], e_acc
    [rad], gamma [rad]); ev the events message (gnc.fsw.messages.EVENTS: kick, steer, exo) it fills.
    """
    s.q_max = max(s.q_max, est.q_hat)
    ev.kick = enter_kick(p, s, ts, nav, est)
    if ev.kick:
        s.t_kick0 = ts
        s.phase = 2.0
    ev.steer = enter_steer(p, s, ts, nav, est)
    if ev.steer:
        s.phase = 3.0
    ev.exo = enter_exo(p, s, ts, nav, est)
    if ev.exo:
        s.phase = 4.0
        s.theta_hold = est.theta_T


@njit(**JIT)
def rise_and_kick(p, s, ts, nav, est, up, ux, cmd):
    """Guidance block of phases 1-2 (and the attitude reference of the others): vertical rise at theta_0, the
    sinusoidal pitch-rate kick (eq. 3.20-3.21), the measured attitude in phase 3, the held attitude after it.

    Block arguments (the signature of its slot in gnc.fsw.atmospheric_phases.BLOCKS, one run per call): p the (1,) guidance
    parameter record GUID_PARAMS of the configuration (guidance_params) read by field; s this run's GUID_STATE
    record (phase 1-4, kick start time, load-relief flag, ...), updated in place; ts time since the flight
    software's reset [s]; nav the navigated state (gnc.fsw.messages.NAV: r_I, v_I [m, m/s] ECI, C_BN, alt and h_rise
    [m], theta [rad]); est the estimates (gnc.fsw.messages.EST: alpha_hat [rad], q_hat [Pa], theta_T [rad], e_acc
    [rad], gamma [rad]); up the user parameters (k,) float64 and ux this run's user state row (m,) float64
    (unused by the default); cmd the guidance command it fills (gnc.fsw.messages.CMD: e_pitch [rad], w_ff [rad/s],
    alpha_lim [rad], load_relief, steer_dir, u_dir_I).
    """
    ph = s.phase
    tk = ts - s.t_kick0 if ph == 2.0 else 0.0
    if ph == 1.0:
        cmd.theta_cmd = p.th0
    elif ph == 2.0:
        cmd.theta_cmd = kick_attitude_s(tk, p.T_kick, p.th0, p.thf)
    elif ph == 4.0:
        cmd.theta_cmd = s.theta_hold
    else:
        cmd.theta_cmd = est.theta_T
    cmd.w_ff = kick_rate_s(tk, p.T_kick, p.th0, p.thf) if ph == 2.0 else 0.0
    cmd.a_ff = p.trk_ff * kick_accel_s(tk, p.T_kick, p.th0, p.thf) if ph == 2.0 else 0.0
    cmd.e_pitch = cmd.theta_cmd - est.theta_T


@njit(**JIT)
def steer_with_load_relief(p, s, ts, nav, est, up, ux, cmd):
    """Guidance block of phase 3: the primary mode (stored acceleration direction 'accel', or the 'bucket' /
    'new_alpha' angle-of-attack shapes) clipped by the dual-mode Q-alpha load relief (eq. 3.6-3.7), with the
    rate feed-forward ``d(gamma)/dt`` (+ the band-limited rate of alpha_lim while the limit holds). Writes
    alpha_lim and load_relief every frame; e_pitch and w_ff only in phase 3.

    Block arguments (the signature of its slot in gnc.fsw.atmospheric_phases.BLOCKS, one run per call): p the (1,) guidance
    parameter record GUID_PARAMS of the configuration (guidance_params) read by field; s this run's GUID_STATE
    record (phase 1-4, kick start time, load-relief flag, ...), updated in place; ts time since the flight
    software's reset [s]; nav the navigated state (gnc.fsw.messages.NAV: r_I, v_I [m, m/s] ECI, C_BN, alt and h_rise
    [m], theta [rad]); est the estimates (gnc.fsw.messages.EST: alpha_hat [rad], q_hat [Pa], theta_T [rad], e_acc
    [rad], gamma [rad]); up the user parameters (k,) float64 and ux this run's user state row (m,) float64
    (unused by the default); cmd the guidance command it fills (gnc.fsw.messages.CMD: e_pitch [rad], w_ff [rad/s],
    alpha_lim [rad], load_relief, steer_dir, u_dir_I).
    """
    steer = s.phase == 3.0
    alpha_hat = est.alpha_hat
    # the alpha shapes hold alpha about the air-relative path, whose rate differs from the Earth-relative one by
    # the rate of the wind's angle alpha_w (a headwind shear: ~0.1 deg/s at 20-30 s on the A.L.S.): r_w, the
    # band-limited rate of gamma_air - gamma = -alpha_w (filtered like alpha_lim's: the wind estimate is noisy), is
    # fed forward, and the estimate's own lag behind that ramp (the alpha filter's ramp lag ``alpha_lag``,
    # gnc.navigation.filters.ramp_lag_s: 0.75 s) is taken back, alpha_hat - alpha_lag r_w; without them the
    # loop followed the shear 0.08 deg late on an estimate 0.075 deg low, and the 6DOF flew 0.15 deg more alpha
    # than the command its design predicted
    r_w = 0.0
    dtg = ts - s.t_prev if s.t_prev == s.t_prev else 0.0
    if p.shape != 0 and p.trk_ff > 0:
        gw = nav.theta - alpha_hat - est.gamma
        if s.gw_x == s.gw_x and dtg > 0:
            r_w, s.gw_x = alpha_limit_rate_s(s.gw_x, gw, dtg, p.ff_tau)
        else:
            s.gw_x = gw
        alpha_hat = alpha_hat - p.alpha_lag * r_w
    q_hat = est.q_hat
    e_steer = est.e_acc if p.shape == 0 else 0.0
    w = relief_weight_s(e_steer, p.lr_e1, p.lr_e2)
    qa = s.qa_run if s.qa_run > 0 else p.qalpha_limit
    a_lim = alpha_limit_s(qa + w * max(p.lr_qa_ceil - qa, 0.0), q_hat, p.alpha_max)
    a_lim_r = a_lim
    s.lr_w = w
    # the load limit of the sideslip relief: Q-alpha over Q without the alpha_max cap (a cap on the pitch
    # angle, not a load) and without the separation cap below (for the pitch moment only)
    a_lim_q = p.lr_lat_k * max(qa + w * max(p.lr_qa_ceil - qa, 0.0), p.lr_lat_qa) / max(q_hat, 1e-9)
    if p.shape == 0:
        e_prim = p.accel_gain * est.e_acc
    else:
        e_prim = alpha_primary_s(p.shape, p.alpha1, p.alpha2, a_lim, s.lim_started, q_hat < s.q_max) - alpha_hat
    e_lr, clip_r = load_relief_s(alpha_hat, e_prim, a_lim)
    # the separation cap |alpha| <= alpha_sep, blended in over sep_blend before the window (separation_cap_s)
    w_s, wd_s, wdd_s = separation_weight_s(ts, p.sep_t0, p.sep_t1, p.sep_blend)
    tgt = alpha_hat + e_lr
    capped = _clip(tgt, -p.alpha_sep, p.alpha_sep)
    clip_s = w_s > 0.0 and capped != tgt
    if w_s >= 1.0:
        if clip_s:                      # the cap itself (as the limit min(alpha_lim, alpha_sep) of the old law)
            e_lr = capped - alpha_hat
        a_lim = min(a_lim, p.alpha_sep)
    elif w_s > 0.0:
        e_lr = separation_cap_s(tgt, p.alpha_sep, w_s) - alpha_hat
    clip = clip_r or clip_s
    # the velocity-following yaw above the winds (yaw_follow_weight_s): its weight on the whole sideslip of the
    # azimuth-hold attitude, added to the relief's target (gnc.control.attitude.yaw_relief_step_s)
    w_vf = yaw_follow_weight_s(ts, p.t_end, p.vf_r1, p.vf_r2, q_hat, p.vf_qmin) if p.vf_on > 0 else 0.0
    b_hat = sideslip_s(nav.C_BN, nav.v_N, est.wind) if p.lr_lat > 0 else 0.0
    b_lim = sideslip_limit_s(alpha_hat + e_lr, a_lim_q) if p.lr_lat > 0 else math.inf
    b_vf = 0.0
    if p.vf_on > 0:
        # the air-relative velocity with the wind estimate held once Q_hat has fallen below vf_qw after its
        # maximum: at lower Q the air-data wind solution is dominated by the error of the modelled thrust in the
        # small aerodynamic force (a 4 deg false sideslip, 160 m/s, at 0.5-1 kPa in Monte Carlo run 1918)
        if not s.vf_held and q_hat < p.vf_qw and q_hat < s.q_max:
            s.vf_wind[0], s.vf_wind[1], s.vf_wind[2] = est.wind[0], est.wind[1], est.wind[2]
            s.vf_held = True
        b_vf = sideslip_s(nav.C_BN, nav.v_N, s.vf_wind if s.vf_held else est.wind)
    if not (b_hat == b_hat):
        b_hat = 0.0
    if not (b_vf == b_vf):
        b_vf, w_vf = 0.0, 0.0
    active = clip and steer
    cmd.yaw_relief = steer and (p.lr_lat > 0 or p.vf_on > 0)
    cmd.yr_follow = w_vf
    cmd.beta_vf = b_vf
    cmd.vf_held = s.vf_held
    cmd.vf_wind[0], cmd.vf_wind[1], cmd.vf_wind[2] = s.vf_wind[0], s.vf_wind[1], s.vf_wind[2]
    cmd.beta_hat = b_hat
    cmd.beta_lim = b_lim
    cmd.yr_rate = p.lr_yr_rate
    cmd.yr_acc = p.lr_yr_acc
    cmd.yr_max = p.lr_yr_max
    cmd.yr_lead = p.lr_yr_lead
    cmd.yr_tau = p.lr_yr_tau
    if p.shape == 1 and active:
        s.lim_started = True
    lr_prev = s.lr_active
    s.lr_active = active
    # the kick end blended (alpha shapes): the attitude error moves from holding the kick's end attitude theta_f
    # to the angle-of-attack law over kick_blend (blend_weight_s): target attitude w (gamma_air + alpha_tgt) +
    # (1 - w) theta_f, so the loop never sees the step alpha_tgt - (theta_f - gamma_air) at once
    w_k, wd_k, wdd_k = 1.0, 0.0, 0.0
    e_hold = 0.0
    if p.shape != 0 and s.t_kick0 == s.t_kick0:
        w_k, wd_k, wdd_k = blend_weight_s(ts - (s.t_kick0 + p.T_kick), p.kick_blend)
        e_hold = p.thf - est.theta_T
    if steer:
        cmd.e_pitch = w_k * e_lr + (1.0 - w_k) * e_hold
    gam = est.gamma
    if s.gam_prev == s.gam_prev and dtg > 0:
        # feed-forward: the rate of the target attitude, d(gamma)/dt + the rate of the target angle of attack
        # (the band-limited rate of alpha_lim while the relief holds it; the separation cap's blend), weighted by
        # the kick-end blend, plus the blend's own rate times the difference of the two attitudes it blends
        # (and the acceleration: the blends' second derivatives, the rate loop's lag wdot/K_N is not left to
        # the attitude error, ``gnc.control.attitude.control_law_w``)
        ff_a = 0.0
        acc_a = 0.0
        # (sep_blend = 0, the cap switched at the window's start: the rate of the capped limit, as before the blend)
        a_f = a_lim if p.sep_blend <= 0 else a_lim_r
        rate, xn = alpha_limit_rate_s(s.alim_x, a_f, dtg, p.ff_tau)
        if (clip_r or (clip_s and p.sep_blend <= 0)) and lr_prev:
            ff_a = _sign(alpha_hat) * rate
        if clip_s and p.sep_blend > 0:
            ff_a = (1.0 - w_s) * ff_a + wd_s * (capped - tgt)
            acc_a = wdd_s * (capped - tgt)
        gd = (gam - s.gam_prev) / dtg + r_w
        ff = w_k * (gd + ff_a) + wd_k * (e_lr - e_hold)
        if steer:
            cmd.w_ff = ff
            cmd.a_ff = p.trk_ff * (w_k * acc_a + 2.0 * wd_k * (gd + ff_a) + wdd_k * (e_lr - e_hold))
        s.alim_x = xn
    else:
        s.alim_x = a_lim if p.sep_blend <= 0 else a_lim_r
    s.t_prev = ts
    s.gam_prev = gam
    cmd.alpha_lim = a_lim
    cmd.load_relief = active


@njit(**JIT)
def hold_attitude(p, s, ts, t, nav, onb, est, up, ux, cmd):
    """Default phase-4 block: keep the attitude held at the end of phase 3 (``rise_and_kick``), engines on.

    Block arguments (the signature of its slot in gnc.fsw.atmospheric_phases.BLOCKS, one run per call): p the (1,) guidance
    parameter record GUID_PARAMS of the configuration (guidance_params) read by field; s this run's GUID_STATE
    record (phase 1-4, kick start time, load-relief flag, ...), updated in place; ts time since the flight
    software's reset [s]; nav the navigated state (gnc.fsw.messages.NAV: r_I, v_I [m, m/s] ECI, C_BN, alt and h_rise
    [m], theta [rad]); est the estimates (gnc.fsw.messages.EST: alpha_hat [rad], q_hat [Pa], theta_T [rad], e_acc
    [rad], gamma [rad]); t the time [s]; onb the onboard model message (ONBOARD); up the user parameters (k,)
    float64 and ux this run's user state row (m,) float64 (unused by the default); cmd the guidance command it
    fills (gnc.fsw.messages.CMD: e_pitch [rad], w_ff [rad/s], alpha_lim [rad], load_relief, steer_dir, u_dir_I).
    """
    cmd.steer_dir = False


def guidance_params(c: "AtmosphericGuidanceConfig") -> np.ndarray:
    """(1,) GUID_PARAMS record of a configuration.

    Arguments: c the configuration (AtmosphericGuidanceConfig: angles [rad], times [s], Q-alpha [Pa rad]).
    """
    p = np.zeros(1, GUID_PARAMS)
    vals = dict(h_rise=c.h_rise_m, th0=c.theta_0, thf=c.theta_f, T_kick=c.T_kick, shape=SHAPES[c.shape],
                alpha1=c.alpha_1, alpha2=c.alpha_2, qalpha_limit=c.qalpha_limit, alpha_max=c.alpha_max,
                t_end=c.t_end_s, q_end=c.q_end_pa, accel_gain=c.accel_gain,
                sep_t0=c.sep_window_s[0] if c.sep_window_s else math.inf,
                sep_t1=c.sep_window_s[1] if c.sep_window_s else -math.inf, alpha_sep=c.alpha_sep,
                ff_tau=c.alim_rate_tau_s, lr_e1=c.relief_steer_error_rad[0], lr_e2=c.relief_steer_error_rad[1],
                lr_qa_ceil=c.relief_qalpha_ceiling, lr_lat=1.0 if c.relief_sideslip else 0.0,
                lr_lat_qa=c.relief_sideslip_qalpha, lr_yr_rate=c.relief_yaw_rate_rad_s,
                lr_yr_acc=c.relief_yaw_acc_rad_s2, lr_yr_max=c.relief_yaw_max_rad,
                lr_yr_lead=c.relief_yaw_lead_s, lr_yr_tau=c.relief_yaw_rate_tau_s,
                lr_lat_k=c.relief_sideslip_fraction, kick_blend=c.kick_blend_s, sep_blend=c.sep_blend_s,
                trk_ff=1.0 if c.tracking_ff else 0.0, vf_on=1.0 if c.yaw_follow else 0.0,
                vf_r1=c.yaw_follow_window_s[0], vf_r2=c.yaw_follow_window_s[1], vf_qmin=c.yaw_follow_q_min_pa,
                vf_qw=c.yaw_follow_wind_q_pa)
    for k, v in vals.items():
        p[k] = v
    return p


def guidance_state(n: int) -> np.ndarray:
    """(n,) GUID_STATE records at lift-off (phase 1)."""
    s = np.zeros(n, GUID_STATE)
    s["phase"] = 1.0
    for k in ("t_kick0", "theta_hold", "gam_prev", "t_prev", "gw_x"):
        s[k] = np.nan
    return s


# -- batched views (tests, analysis) -----------------------------------------------------------------------------
_kick_rate_v = np.vectorize(lambda t, T, a, b: kick_rate_s(float(t), float(T), float(a), float(b)), otypes=[float])
_kick_att_v = np.vectorize(lambda t, T, a, b: kick_attitude_s(float(t), float(T), float(a), float(b)),
                           otypes=[float])


def kick_rate(t_rel, T_kick: float, theta0: float, theta_f: float):
    """``kick_rate_s`` on arrays.

    Batched kick_rate_s. Arguments: t_rel time since the kick started [s] (array); T_kick its duration [s];
    theta0, theta_f the attitudes at its start and end [rad].
    """
    return _kick_rate_v(t_rel, T_kick, theta0, theta_f)


def kick_attitude(t_rel, T_kick: float, theta0: float, theta_f: float):
    """``kick_attitude_s`` on arrays.

    Batched kick_attitude_s. Arguments: t_rel [s] (array); T_kick [s]; theta0, theta_f [rad].
    """
    return _kick_att_v(t_rel, T_kick, theta0, theta_f)


def alpha_limit(qalpha_limit: float, q_hat, alpha_max: float):
    """``alpha_limit_s`` on arrays.

    Batched alpha_limit_s. Arguments: qalpha_limit [Pa rad]; q_hat (N,) [Pa]; alpha_max [rad].
    """
    return np.vectorize(lambda q: alpha_limit_s(float(qalpha_limit), float(q), float(alpha_max)),
                        otypes=[float])(q_hat)


def load_relief(alpha_hat, e_primary, alpha_lim):
    """``load_relief_s`` on arrays: ``(e_pitch, active)``.

    Batched load_relief_s. Arguments: alpha_hat (N,) the estimated angle of attack [rad]; e_primary (N,) the
    primary-mode pitch error [rad]; alpha_lim (N,) the limit [rad]. Returns (e_pitch (N,) [rad], active (N,)
    bool).
    """
    e, a = np.vectorize(lambda x, y, z: load_relief_s(float(x), float(y), float(z)), otypes=[float, bool])(
        alpha_hat, e_primary, alpha_lim)
    return e, a


def alpha_limit_rate(x, a_lim, dt: float, tau_s: float):
    """``alpha_limit_rate_s`` on arrays: ``(rate, x_next)``.

    Batched alpha_limit_rate_s. Arguments: x (N,) filter state [rad]; a_lim (N,) [rad]; dt the frame [s]; tau_s
    [s]. Returns (rate (N,) [rad/s], x_next).
    """
    return np.vectorize(lambda u, v: alpha_limit_rate_s(float(u), float(v), float(dt), float(tau_s)),
                        otypes=[float, float])(x, a_lim)


@dataclass(frozen=True)
class AccelDirectionProfile:
    """Stored phase-3 profile: elevation of the sensed acceleration above the local horizontal [rad] vs time [s]
    (as produced by a design run); the azimuth is the launch azimuth. Linear interpolation, held at the ends.

    Fields: t_s (K,) strictly increasing times since the flight software's reset [s]; pitch_rad (K,) the
    elevations [rad] (launch_plane_elevation). Calling it with t [s] interpolates.
    """

    t_s: np.ndarray
    pitch_rad: np.ndarray

    def __post_init__(self):
        from flightsim.errors import check_finite, check_increasing
        t = check_increasing("accel_profile.t_s", self.t_s)
        p = check_finite("accel_profile.pitch_rad", self.pitch_rad)
        if p.shape != t.shape:
            raise InputError("accel_profile.pitch_rad.shape", p.shape, f"{t.shape} (same as t_s)")
        object.__setattr__(self, "t_s", t)
        object.__setattr__(self, "pitch_rad", p)

    def __call__(self, t: float) -> float:
        return float(np.interp(t, self.t_s, self.pitch_rad))


@dataclass(frozen=True)
class AtmosphericGuidanceConfig:
    """Trajectory-shape parameters of phases 1-3.

    h_rise_m: vertical-rise height above the pad [m] (400 ft). theta_0, theta_f: attitude at the start / end of
    the kick [rad]. T_kick: kick duration [s]. shape: 'accel' (follow ``accel_profile``), 'bucket' (alpha_1,
    Q-alpha limiting, alpha_2) or 'new_alpha' (steer to the Q-alpha limit after the kick, |alpha| <= alpha_max,
    sign of ``alpha_1``). qalpha_limit: [Pa rad]. alpha_max: cap of alpha_lim [rad]. t_end_s: end of phase 3
    (start of exoatmospheric guidance) [s]; q_end_pa: phase 3 also ends once Q_hat has passed its maximum and
    fallen below this value (0 disables). accel_gain: gain on the acceleration-direction error in the 'accel'
    mode (the error handed to the attitude loop is ``accel_gain * e_A``). Below one because the acceleration
    direction answers a gimbal command first the wrong way (the deflected thrust) before the vehicle turns (a
    non-minimum-phase path) and through the 0.5 s direction filter; with 1.0 the steering loop oscillates
    (period ~4 s, +-5 deg of nozzle in the closed loop at lift-off + 20 s); 0.4 keeps the outer crossover near
    0.5 rad/s.
    sep_window_s: (t_start, t_stop) [s] around the expected booster separation (empty: none). Inside it the
    angle-of-attack limit is also capped at ``alpha_sep`` [rad]: at separation the thrust (and the centre of
    mass) jump and the gimbals need ~0.8 s at their rate limit to reach the new trim; an aerodynamic moment at
    the same time exceeds the core's remaining authority (A.L.S.: 100 % wind, alpha 8.7 deg at Q = 15 kPa made
    the core tumble).
    alim_rate_tau_s: time constant [s] of the band-limited derivative of alpha_lim that feeds the load-relief
    rate feed-forward (:func:`alpha_limit_rate`; 0 = the plain frame difference).
    relief_steer_error_rad: (e1, e2) [rad] of the bounded load relief in the 'accel' mode
    (:func:`bounded_qalpha_limit_s`): the relief acts fully while the steering error towards the stored profile is
    below e1; as it grows to e2 the Q-alpha limit rises to relief_qalpha_ceiling [Pa rad]
    (:func:`bounded_qalpha_limit_s`; (inf, inf), the default: the unbounded relief of eq. 3.7). Measured with
    (5, 15) deg and 3,300 psf-deg (1.2 x the 2,750 design limit, 14 % below the 3,850 capability of
    vehicles/als/vehicle.toml): in 1.5 x Van69 the unbounded relief dives (ground impact), the bounded one reaches
    orbit (tests/test_load_relief_bounded.py). relief_sideslip: also relieve the sideslip (:func:`sideslip_limit_s`:
    the yaw channel turns into the relative wind when Q |alpha_total| would pass the limit; the Monte Carlo
    default, ``runs.wiring.mc_ascent.AscentMC.relief``: it removed the 15 structural failures of cross-wind sideslip at
    55-68 s of the default study, 1,000 of 1,000 succeeded at fd19f34's budget); False (the default here, the
    nominal ascent commands): pitch-plane relief only (the thesis'). With the designed launch azimuth (186.2 deg)
    the nominal 100 % Van69 headwind has a 6 deg cross component; there the sideslip relief acts, costs 39 kg and
    leaves 3.5 deg of sideslip after PEG engagement (2.2 deg without it), not resolved yet. relief_sideslip_qalpha: the Q-alpha limit of the total angle [Pa rad]
    (0: the pitch relief's own limit; a larger value lets the sideslip take more before the yaw channel acts).
    relief_yaw_rate_rad_s, relief_yaw_acc_rad_s2, relief_yaw_max_rad: rate [rad/s], acceleration [rad/s^2] and
    size [rad] limits of the yaw offset the sideslip relief flies (``gnc.control.attitude.yaw_relief_s``; 15 deg:
    at the former 8 deg two runs of the 2,000-run study broke up in 45-59 m/s cross winds with the offset on its
    bound). relief_yaw_lead_s [s], relief_yaw_rate_tau_s [s]: lead time of the target and the time constant of the
    band-limited rates it is predicted from (``gnc.control.attitude.yaw_relief_lead_target_s``; 1.5 s and 0.5 s: in
    5-8 m/s per s cross-wind shears the offset, starting only at the limit, overshot by 1.5-2 deg).
    relief_sideslip_fraction: the total-angle limit of the sideslip relief as a fraction of the pitch relief's
    (1: the same limit; 0.9 was measured and rejected, README Monte Carlo).
    kick_blend_s [s]: the alpha shapes ('bucket', 'new_alpha') enter phase 3 blended (``blend_weight_s``) from
    holding the kick's end attitude theta_f to the angle-of-attack law over this time (default 4 s; 0: at once, the step
    alpha_1 - (theta_f - gamma_air) that the PI loop overshot by 0.6 deg on the A.L.S.). sep_blend_s [s]: the
    separation cap is blended in (``separation_cap_s``) over this time before ``sep_window_s`` starts (default 10 s; 0: the
    step at the window's start, a 14 deg step of the alpha_2 = 15 deg design flown at the loop's rate limit with
    a 4.6 deg overshoot). The predictive model flies the same blends (``gnc.planning.predictive``,
    ``runs.commands.design.build_model`` passes these values). tracking_ff: the pitch loop's feed-forwards that
    make the flight follow the command the predictive model flies perfectly: the commanded angular acceleration
    (the kick's, the blends'; ``cmd.a_ff``), and for the alpha shapes the rate of the wind's angle and the alpha
    filter's lag behind it (``steer_with_load_relief``; default True); False: none of them. aero_moment_ff: fraction of the
    estimated aerodynamic pitch moment the pitch trim balances in phases 1-3 (``gnc.control.attitude.aero_trim_s``;
    default 1; 0: the trim nulls the thrust moment only, the integrator carries the aerodynamic moment).
    aero_moment_ff_tau_s [s]: the low-pass time constant of that estimate (default 0.5 s: the estimate is made from
    the sensed specific force, and at 0.1 s the IMU's 0.005 m/s-per-frame velocity noise doubled the commanded
    gimbal rate RMS, 2.18 x the ideal IMU's against 1.27 x without the trim, tests/test_imu_noise_robustness.py;
    0.5 s: 1.47 x for 15 kg of the nominal on-orbit mass, 1.0 s: 1.37 x for 34 kg; the integrator removes the
    lag's constant residual tau dM/dt on a moment ramp). rate_damping_model: the body-rate estimator's predicted
    angular acceleration includes the onboard model's aerodynamic rate damping (``gnc.navigation.filters.estimate``,
    ``OnboardModel.damp``; default True since session 9; without it the estimate ran 0.025-0.05 deg/s below the
    true pitch rate at 20-60 s on the A.L.S.). rate_damping_ff: fraction of that damping moment at the estimated
    pitch rate the pitch trim balances, in every phase (``gnc.control.attitude.damping_trim_s``; default 1; 0: the
    integrator carries it, the flight before session 12; no effect without rate_damping_model, whose damping table
    is then zero). peg_sideslip_max_rad [rad], peg_sideslip_q_floor_pa [Pa]: phase
    4's yaw out of the relative wind is bounded while the air loads the vehicle and phased in as Q falls: PEG's
    direction is turned about the local vertical so that the sideslip of the attitude flown along it stays within
    ``peg_sideslip_max_rad max(1, q_floor / Q_hat)`` (``gnc.control.attitude.peg_sideslip_limit_s``; default 2 deg
    and 10 Pa, the Q floor of the sideslip counted after PEG engagement; 0: PEG's direction as it comes; the
    relative wind with the wind estimate held at yaw_follow_wind_q_pa when yaw_follow is on). Without it
    the sideslip grew with PEG's yaw steering to 3.8 deg at Q = 21 Pa in the thrust -2 % flight; with it the four
    acceptance cases keep <= 2.13 deg for 1-17 kg of on-orbit mass, README closed-loop ascent). peg_sideslip_wind: the weight
    of the held wind estimate in that bound's relative wind (0, default: the navigated velocity, no wind; 1: the
    estimate held at yaw_follow_wind_q_pa): at Q_hat 5 kPa (35 km) the held estimate is air-data error, not wind (the
    dispersed winds vanish above 66,000 ft; Monte Carlo run 1379: 46 m/s held, turning the bound's frame by 0.97 deg
    from the true relative wind, 3.10 deg of true sideslip at a 2 deg bound).
    yaw_follow, yaw_follow_window_s (t1, t2) [s], yaw_follow_q_min_pa [Pa]: the velocity-following yaw before PEG
    engagement (``yaw_follow_weight_s``, ``gnc.control.attitude.yaw_relief_step_s``): the sideslip relief's yaw
    offset also takes ``w b_az``, the whole sideslip of the azimuth-hold attitude times a weight rising from 0 at
    t1 to 1 at t2 before the scheduled end of phase 3 (default 10 s and 3 s), with the relief's rate,
    acceleration and size limits (2 deg/s, 1 deg/s^2, 15 deg), so the body is on the air-relative velocity's heading
    when PEG engages; off below q_min (default 10 Pa) or without a scheduled end. yaw_follow_wind_q_pa [Pa]: the
    followed sideslip is the navigated velocity's against the wind estimate held once Q_hat has fallen below this
    after its maximum (default 5 kPa: at 0.5-1 kPa the air-data wind solution is dominated by the modelled
    thrust's error in the small aerodynamic force, a 4 deg false sideslip in Monte Carlo run 1918). Why only then: the cross winds
    of the lower atmosphere turn the velocity out of the azimuth plane through the relief (Monte Carlo run 1010:
    heading 212 deg at 90 s against 186.2); above the winds the azimuth hold turns it back (196 deg at PEG
    engagement) at the price of sideslip (8.5 deg at engagement, 14 deg at 110 s, Q-alpha_total inside the relief's
    limit), which the metric counts after engagement. Following the velocity from the end of the winds (Q below
    half its maximum, 90 s) instead removed the phase-3 sideslip but left the heading at 207 deg: PEG's plane
    change cost 13.6 t and run 1010 depleted its propellant; turning over the last 10 s costs 9-394 kg of margin
    in runs 1010 and 1096 (README Monte Carlo). These defaults are the tracking set ``TRACKING``; ``STEP_LAW`` gives the former law.
    """

    h_rise_m: float = 400.0 * K.FT
    theta_0: float = math.pi / 2
    theta_f: float = 87.0 * K.DEG
    T_kick: float = 8.0
    shape: str = "bucket"
    alpha_1: float = 4.0 * K.DEG
    alpha_2: float = 2.0 * K.DEG
    qalpha_limit: float = 2750.0 * K.PSF_DEG
    alpha_max: float = 15.0 * K.DEG
    accel_profile: AccelDirectionProfile | None = None
    t_end_s: float = 120.0
    q_end_pa: float = 0.0
    accel_gain: float = 0.4
    sep_window_s: tuple = ()
    alpha_sep: float = 1.0 * K.DEG
    alim_rate_tau_s: float = 1.0
    relief_steer_error_rad: tuple = (math.inf, math.inf)
    relief_qalpha_ceiling: float = 3300.0 * K.PSF_DEG
    relief_sideslip: bool = False
    relief_sideslip_qalpha: float = 0.0
    relief_sideslip_fraction: float = 1.0
    relief_yaw_rate_rad_s: float = 2.0 * K.DEG
    relief_yaw_acc_rad_s2: float = 1.0 * K.DEG
    relief_yaw_max_rad: float = 15.0 * K.DEG
    relief_yaw_lead_s: float = 1.5
    relief_yaw_rate_tau_s: float = 0.5
    kick_blend_s: float = 4.0
    sep_blend_s: float = 10.0
    tracking_ff: bool = True
    aero_moment_ff: float = 1.0
    aero_moment_ff_tau_s: float = 0.5
    rate_damping_model: bool = True
    rate_damping_ff: float = 1.0
    peg_sideslip_max_rad: float = 2.0 * K.DEG
    peg_sideslip_q_floor_pa: float = 10.0
    peg_sideslip_wind: float = 0.0
    yaw_follow: bool = True
    yaw_follow_window_s: tuple = (10.0, 3.0)
    yaw_follow_q_min_pa: float = 10.0
    yaw_follow_wind_q_pa: float = 5000.0

    def __post_init__(self):
        check_range("guidance.h_rise_m", self.h_rise_m, 0.0, 5000.0)
        check_range("guidance.theta_0", self.theta_0, 0.0, math.pi / 2)
        check_range("guidance.theta_f", self.theta_f, 30 * K.DEG, math.pi / 2)
        check_range("guidance.T_kick", self.T_kick, 0.5, 60.0)
        if self.shape not in ("accel", "bucket", "new_alpha"):
            raise InputError("guidance.shape", self.shape, "'accel', 'bucket' or 'new_alpha'")
        if self.shape == "accel" and self.accel_profile is None:
            raise InputError("guidance.accel_profile", None, "an AccelDirectionProfile when shape = 'accel'")
        check_range("guidance.alpha_1", self.alpha_1, -30 * K.DEG, 30 * K.DEG)
        check_range("guidance.alpha_2", self.alpha_2, -30 * K.DEG, 30 * K.DEG)
        check_positive("guidance.qalpha_limit", self.qalpha_limit)
        check_range("guidance.alpha_max", self.alpha_max, 0.0, 30 * K.DEG, lo_open=True)
        check_range("guidance.t_end_s", self.t_end_s, 1.0, 1000.0)
        check_range("guidance.q_end_pa", self.q_end_pa, 0.0, 1e5)
        check_range("guidance.accel_gain", self.accel_gain, 0.0, 2.0, lo_open=True)
        check_range("guidance.alim_rate_tau_s", self.alim_rate_tau_s, 0.0, 30.0)
        check_positive("guidance.relief_qalpha_ceiling", self.relief_qalpha_ceiling)
        check_range("guidance.relief_sideslip_qalpha", self.relief_sideslip_qalpha, 0.0, 1e6)
        check_range("guidance.relief_sideslip_fraction", self.relief_sideslip_fraction, 0.5, 1.0)
        check_range("guidance.relief_yaw_rate_rad_s", self.relief_yaw_rate_rad_s, 0.0, 100.0, lo_open=True)
        check_range("guidance.relief_yaw_acc_rad_s2", self.relief_yaw_acc_rad_s2, 0.0, 1e4, lo_open=True)
        check_range("guidance.relief_yaw_max_rad", self.relief_yaw_max_rad, 0.0, math.pi / 2, lo_open=True)
        check_range("guidance.relief_yaw_lead_s", self.relief_yaw_lead_s, 0.0, 10.0)
        check_range("guidance.relief_yaw_rate_tau_s", self.relief_yaw_rate_tau_s, 0.0, 10.0)
        check_range("guidance.kick_blend_s", self.kick_blend_s, 0.0, 60.0)
        check_range("guidance.sep_blend_s", self.sep_blend_s, 0.0, 60.0)
        check_range("guidance.aero_moment_ff", self.aero_moment_ff, 0.0, 1.0)
        check_range("guidance.aero_moment_ff_tau_s", self.aero_moment_ff_tau_s, 0.0, 10.0)
        check_range("guidance.rate_damping_ff", self.rate_damping_ff, 0.0, 1.0)
        check_range("guidance.peg_sideslip_max_rad", self.peg_sideslip_max_rad, 0.0, math.pi / 2)
        check_range("guidance.peg_sideslip_q_floor_pa", self.peg_sideslip_q_floor_pa, 0.0, 1e5)
        check_range("guidance.peg_sideslip_wind", self.peg_sideslip_wind, 0.0, 1.0)
        check_range("guidance.yaw_follow_q_min_pa", self.yaw_follow_q_min_pa, 0.0, 1e5)
        check_range("guidance.yaw_follow_wind_q_pa", self.yaw_follow_wind_q_pa, 0.0, 1e6)
        fr = tuple(self.yaw_follow_window_s)
        if len(fr) != 2 or not (0.0 <= fr[1] < fr[0] <= 600.0):
            raise InputError("guidance.yaw_follow_window_s", self.yaw_follow_window_s,
                             "(t1, t2) [s] before the end of phase 3 with 0 <= t2 < t1 <= 600")
        rb = tuple(self.relief_steer_error_rad)
        if len(rb) != 2 or not (0.0 < rb[0] <= rb[1]) or (math.isinf(rb[0]) != math.isinf(rb[1])):
            raise InputError("guidance.relief_steer_error_rad", self.relief_steer_error_rad,
                             "(e1, e2) [rad] with 0 < e1 <= e2, both finite (bounded relief) or both inf (unbounded)")


TRACKING = dict(kick_blend_s=4.0, sep_blend_s=10.0, tracking_ff=True, aero_moment_ff=1.0, aero_moment_ff_tau_s=0.5,
                rate_damping_model=True, rate_damping_ff=1.0, peg_sideslip_max_rad=2.0 * K.DEG, yaw_follow=True)
"""The tracking set of the flight software (issue 20), the DEFAULT of ``AtmosphericGuidanceConfig`` since session 8:
the blended kick end (4 s) and separation-cap entry (10 s), shared with the predictive model (which reads them from
``AtmosphericGuidanceConfig``'s defaults, one source), the acceleration, wind-angle and alpha-lag feed-forwards and
the aerodynamic-moment trim. Measured on ``flightsim design --wind-scale 0.6 --qalpha-limit 2750`` (README,
trajectory design): the 6DOF flying the design within 0.55 % of the prediction, against 1.12 % with ``STEP_LAW``.
The mission's default shape is designed with it (vehicles/als/mission.toml [guidance])."""

STEP_LAW = dict(kick_blend_s=0.0, sep_blend_s=0.0, tracking_ff=False, aero_moment_ff=0.0, rate_damping_model=False,
                rate_damping_ff=0.0, peg_sideslip_max_rad=0.0, yaw_follow=False)
"""The former law (the default before session 8), kept as an option (``flightsim design --step-law``,
``guidance_overrides=STEP_LAW``): the kick end and the separation cap entered as steps, no feed-forward of the
commanded acceleration, the wind angle's rate or the alpha filter's lag, the trim nulling the thrust moment only,
the rate estimator without the aerodynamic damping, PEG's direction not held near the relative wind (the stories
found with this law fly as they were found).
The mission's default shape was not designed for it: with it that shape is off its optimum."""


@dataclass
class GuidanceInputs:
    """What guidance needs each frame (flight-software estimates only), (N,) arrays unless stated.

    t [s]; h_rise_m [m]; theta [rad] measured pitch attitude; alpha_hat [rad]; q_hat [Pa];
    e_accel_pitch [rad]: pitch (body y) component of the acceleration-direction error rotation
    (``gnc.navigation.filters.accel_direction_error``) for the stored profile at t; gamma [rad] Earth-relative
    flight-path angle in the launch plane (for the phase-3 rate feed-forward; None: no feed-forward).
    """

    t: float
    h_rise_m: np.ndarray
    theta: np.ndarray
    alpha_hat: np.ndarray
    q_hat: np.ndarray
    e_accel_pitch: np.ndarray | None = None
    gamma: np.ndarray | None = None


@dataclass
class GuidanceOutput:
    """phase (N,) int; theta_cmd [rad] attitude reference (phase 3: the measured attitude; after phase 3: the
    attitude at its end, held until a phase-4 plug-in takes over); w_ff [rad/s] pitch-rate
    feed-forward; e_pitch [rad] pitch error for the attitude loop; load_relief (N,) bool; alpha_lim [rad];
    events [(run, name, detail)]."""

    phase: np.ndarray
    theta_cmd: np.ndarray
    w_ff: np.ndarray
    e_pitch: np.ndarray
    load_relief: np.ndarray
    alpha_lim: np.ndarray
    events: list = field(default_factory=list)


@njit(**JIT)
def _guidance_batch(p, S, ts, nav, est, up, ux, cmd, ev):
    for i in range(S.shape[0]):
        phase_logic(p, S[i], ts, nav[i], est[i], ev[i])
        rise_and_kick(p, S[i], ts, nav[i], est[i], up, ux[i], cmd[i])
        lr_prev = S[i].lr_active
        steer_with_load_relief(p, S[i], ts, nav[i], est[i], up, ux[i], cmd[i])
        ev[i].load_relief = cmd[i].load_relief != lr_prev


class AtmosphericGuidance:
    """The phase 1-3 guidance blocks for a batch (``phase_logic``, ``rise_and_kick``, ``steer_with_load_relief``,
    the functions the compiled frame calls). ``reset(n, t0)``, then ``step(inputs) -> GuidanceOutput``.
    ``phase`` (N,) is a writable view of the state.

    Arguments: config the AtmosphericGuidanceConfig flown.
    """

    def __init__(self, config: AtmosphericGuidanceConfig):
        self.cfg = config
        self.params = guidance_params(config)

    def reset(self, n: int, t0: float):
        from gnc.fsw import messages as M
        self.n = n
        self.state = guidance_state(n)
        self.phase = self.state["phase"]
        self._nav = np.zeros(n, M.NAV)
        self._est = np.zeros(n, M.EST)
        self._cmd = np.zeros(n, M.CMD)
        self._ev = np.zeros(n, M.EVENTS)
        self._ux = np.zeros((n, 1))

    def step(self, g: GuidanceInputs) -> GuidanceOutput:
        n = self.n
        self._nav["h_rise"] = g.h_rise_m
        self._nav["theta"] = g.theta
        e = self._est
        e["theta_T"] = g.theta
        e["alpha_hat"] = g.alpha_hat
        e["q_hat"] = g.q_hat
        e["e_acc"] = 0.0 if g.e_accel_pitch is None else g.e_accel_pitch
        e["gamma"] = np.nan if g.gamma is None else g.gamma
        _guidance_batch(self.params[0], self.state, float(g.t), self._nav, e, np.zeros(1), self._ux, self._cmd,
                        self._ev)
        c, ev = self._cmd, self._ev
        out = []
        for i in np.flatnonzero(ev["kick"]):
            out.append((int(i), "guidance.phase2_kick", f"h = {g.h_rise_m[i]:.1f} m"))
        for i in np.flatnonzero(ev["steer"]):
            out.append((int(i), "guidance.phase3_steer", f"theta = {math.degrees(g.theta[i]):.2f} deg"))
        for i in np.flatnonzero(ev["exo"]):
            out.append((int(i), "guidance.phase3_end", f"Q_hat = {g.q_hat[i]:.0f} Pa"))
        for i in np.flatnonzero(ev["load_relief"]):
            out.append((int(i), "guidance.load_relief_on" if c["load_relief"][i] else "guidance.load_relief_off",
                        f"Q_hat = {g.q_hat[i]:.0f} Pa, alpha_lim = {math.degrees(c['alpha_lim'][i]):.2f} deg"))
        return GuidanceOutput(self.phase.astype(int), c["theta_cmd"].copy(), c["w_ff"].copy(), c["e_pitch"].copy(),
                              c["load_relief"].copy(), c["alpha_lim"].copy(), out)
