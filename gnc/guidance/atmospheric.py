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

All angles rad, rates rad/s, dynamic pressure Pa, Q-alpha Pa*rad (``flightsim.constants.PSF_DEG`` converts
psf-deg). Arrays batched (N,).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from flightsim import constants as K
from flightsim.errors import InputError, check_positive, check_range

PHASE_RISE, PHASE_KICK, PHASE_STEER, PHASE_DONE = 1, 2, 3, 4


# ----------------------------------------------------------------------------------------------------------------
# pure laws
# ----------------------------------------------------------------------------------------------------------------
def kick_rate(t_rel, T_kick: float, theta0: float, theta_f: float):
    """Commanded pitch rate [rad/s] of the kick (eq. 3.20) at ``t_rel`` [s] after its start; zero outside."""
    t_rel = np.asarray(t_rel, float)
    w = (theta_f - theta0) / T_kick * (1.0 - np.cos(2.0 * math.pi * t_rel / T_kick))
    return np.where((t_rel >= 0.0) & (t_rel <= T_kick), w, 0.0)


def kick_attitude(t_rel, T_kick: float, theta0: float, theta_f: float):
    """Commanded pitch attitude [rad] of the kick (eq. 3.21, the integral of :func:`kick_rate`)."""
    tau = np.clip(np.asarray(t_rel, float) / T_kick, 0.0, 1.0)
    return theta0 + (theta_f - theta0) * (tau - np.sin(2.0 * math.pi * tau) / (2.0 * math.pi))


def alpha_limit(qalpha_limit: float, q_hat, alpha_max: float):
    """``alpha_lim = QA_lim / Q_hat`` [rad] (eq. 3.7), capped at alpha_max (Q_hat -> 0 at lift-off and in vacuum)."""
    q_hat = np.asarray(q_hat, float)
    return np.minimum(qalpha_limit / np.maximum(q_hat, 1e-9), alpha_max)


def load_relief(alpha_hat, e_primary, alpha_lim):
    """Dual-mode load relief: returns ``(e_pitch, active)``.

    The primary mode asks the vehicle to rotate by ``e_primary`` (so alpha would become ``alpha_hat + e``); the
    target is clipped to ``[-alpha_lim, alpha_lim]``. ``active`` is True where the clip binds.
    """
    target = alpha_hat + e_primary
    clipped = np.clip(target, -alpha_lim, alpha_lim)
    return clipped - alpha_hat, clipped != target


def bucket_alpha(alpha_1: float, alpha_2: float, limiting_started):
    """Primary angle of attack [rad] of the 'bucket' shape: alpha_1 until Q-alpha limiting has begun and the
    dynamic pressure has passed its maximum (``limiting_started``), then alpha_2.

    Combined with the clip of :func:`load_relief` this gives constant alpha_1, Q-alpha limiting (alpha_lim falls
    while Q rises and rises after max Q), constant alpha_2 once alpha_lim exceeds it (Figure 3.8).
    """
    return np.where(limiting_started, alpha_2, alpha_1)


def alpha_limit_rate(x, a_lim, dt: float, tau_s: float):
    """Band-limited derivative of alpha_lim for the load-relief rate feed-forward: returns ``(rate, x_next)``.

    ``D(s) = s/(tau s + 1)`` built on the ZOH discretisation of ``1/(tau s + 1)`` (``a = exp(-dt/tau)``, the
    c2d result of ``gnc.navigation.filters.design_lowpass``): ``x`` is the low-passed alpha_lim of the frames
    before, ``rate = (1 - a)/dt (a_lim - x)`` [rad/s] (scaled so that a ramp is differentiated without gain
    error), then ``x <- a x + (1 - a) a_lim``. tau = 0 gives the plain difference ``(a_lim[k] - a_lim[k-1])/dt``.

    Why: alpha_lim = QA_lim/Q_hat and Q_hat carries the noise of the air-data wind estimate (solved each frame
    from the sensed normal acceleration); differenced over one 0.1 s frame that noise is amplified by
    sqrt(2)/dt ~ 14 and went straight to the nozzles (with IMU noise of 0.005 m/s per frame the RMS commanded
    gimbal rate over the load-relief span was 3 x that of an ideal IMU; 1.2 x with tau = 1 s). For white noise
    of std sigma on alpha_lim the output std is ``(1 - a)/dt sqrt(2/(1 + a)) sigma`` against ``sqrt(2)/dt sigma``
    for the plain difference: ``(1 - a)/sqrt(1 + a)`` = 0.069 times (tau = 1 s, dt = 0.1 s). alpha_lim itself
    changes over tens of seconds, so the ~1 s lag costs nothing in a feed-forward whose only job is to remove the
    PI's lag behind a ramp of the limit (a ramp is differentiated exactly once the transient has decayed).
    """
    a = math.exp(-dt / tau_s) if tau_s > 0 else 0.0
    rate = (1.0 - a) / dt * (a_lim - x)
    return rate, a * x + (1.0 - a) * a_lim


@dataclass(frozen=True)
class AccelDirectionProfile:
    """Stored phase-3 profile: elevation of the sensed acceleration above the local horizontal [rad] vs time [s]
    (as produced by a design run); the azimuth is the launch azimuth. Linear interpolation, held at the ends."""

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


class AtmosphericGuidance:
    """Phase 1-3 guidance (batched). ``reset(n, t0)``, then ``step(inputs) -> GuidanceOutput`` every frame."""

    def __init__(self, config: AtmosphericGuidanceConfig):
        self.cfg = config

    def reset(self, n: int, t0: float):
        self.n = n
        self.phase = np.full(n, PHASE_RISE, int)
        self.t_kick0 = np.full(n, np.nan)
        self.limiting_started = np.zeros(n, bool)
        self.lr_active = np.zeros(n, bool)
        self.q_max = np.zeros(n)
        self.theta_hold = np.full(n, np.nan)
        self.gamma_prev = None
        self.alim_x = None
        self.t_prev = None
        self.lr_prev = np.zeros(n, bool)

    def needs_accel_error(self) -> bool:
        return self.cfg.shape == "accel" and bool(np.any(self.phase == PHASE_STEER))

    def step(self, g: GuidanceInputs) -> GuidanceOutput:
        c = self.cfg
        t = g.t
        ev = []
        # -- phase transitions (evaluated on this frame's estimates) --
        rise_done = (self.phase == PHASE_RISE) & (g.h_rise_m >= c.h_rise_m)
        for i in np.flatnonzero(rise_done):
            ev.append((int(i), "guidance.phase2_kick", f"h = {g.h_rise_m[i]:.1f} m"))
        self.t_kick0 = np.where(rise_done, t, self.t_kick0)
        self.phase = np.where(rise_done, PHASE_KICK, self.phase)
        kick_done = (self.phase == PHASE_KICK) & (t - self.t_kick0 >= c.T_kick - 1e-9)
        for i in np.flatnonzero(kick_done):
            ev.append((int(i), "guidance.phase3_steer", f"theta = {math.degrees(g.theta[i]):.2f} deg"))
        self.phase = np.where(kick_done, PHASE_STEER, self.phase)
        self.q_max = np.maximum(self.q_max, g.q_hat)
        end = (self.phase == PHASE_STEER) & ((t >= c.t_end_s - 1e-9) |
                                             ((c.q_end_pa > 0) & (self.q_max > 2 * c.q_end_pa) & (g.q_hat < c.q_end_pa)))
        for i in np.flatnonzero(end):
            ev.append((int(i), "guidance.phase3_end", f"Q_hat = {g.q_hat[i]:.0f} Pa"))
        self.phase = np.where(end, PHASE_DONE, self.phase)
        self.theta_hold = np.where(end, g.theta, self.theta_hold)

        # -- phase 1 and 2: attitude commands --
        t_rel = np.where(self.phase == PHASE_KICK, t - self.t_kick0, 0.0)
        th_k = kick_attitude(t_rel, c.T_kick, c.theta_0, c.theta_f)
        w_k = kick_rate(t_rel, c.T_kick, c.theta_0, c.theta_f)
        theta_cmd = np.where(self.phase == PHASE_RISE, c.theta_0, np.where(self.phase == PHASE_KICK, th_k,
                             np.where(self.phase == PHASE_DONE, self.theta_hold, g.theta)))
        w_ff = np.where(self.phase == PHASE_KICK, w_k, 0.0)
        e_att = theta_cmd - g.theta

        # -- phase 3: primary mode with Q-alpha load relief --
        a_lim = alpha_limit(c.qalpha_limit, g.q_hat, c.alpha_max)
        if c.sep_window_s and c.sep_window_s[0] <= t <= c.sep_window_s[1]:
            a_lim = np.minimum(a_lim, c.alpha_sep)
        steer = self.phase == PHASE_STEER
        if c.shape == "accel":
            e_prim = c.accel_gain * (g.e_accel_pitch if g.e_accel_pitch is not None else np.zeros(self.n))
        elif c.shape == "bucket":
            e_prim = bucket_alpha(c.alpha_1, c.alpha_2, self.limiting_started & (g.q_hat < self.q_max)) - g.alpha_hat
        else:  # new_alpha: steer to the limit (capped at alpha_max) with the sign of alpha_1
            e_prim = math.copysign(1.0, c.alpha_1) * a_lim - g.alpha_hat
        e_lr, active = load_relief(g.alpha_hat, e_prim, a_lim)
        active &= steer
        if c.shape == "bucket":
            self.limiting_started |= active
        for i in np.flatnonzero(active != self.lr_active):
            ev.append((int(i), "guidance.load_relief_on" if active[i] else "guidance.load_relief_off",
                       f"Q_hat = {g.q_hat[i]:.0f} Pa, alpha_lim = {math.degrees(a_lim[i]):.2f} deg"))
        self.lr_active = active
        e_pitch = np.where(steer, e_lr, e_att)
        # phase-3 rate feed-forward: the body must turn with the flight path (theta = alpha + gamma), and with
        # the limit while load relief holds |alpha| = alpha_lim; without it the PI lags a falling alpha_lim
        # (Q rising) by ~0.4 deg, 5 % of Q-alpha
        dtg = t - self.t_prev if self.t_prev is not None else 0.0
        # (alpha_lim's rate through a band-limited derivative, see alpha_limit_rate)
        if g.gamma is not None and self.gamma_prev is not None and dtg > 0:
            ff = (g.gamma - self.gamma_prev) / dtg
            alim_rate, self.alim_x = alpha_limit_rate(self.alim_x, a_lim, dtg, c.alim_rate_tau_s)
            ff = ff + np.where(active & self.lr_prev, np.sign(g.alpha_hat) * alim_rate, 0.0)
            w_ff = np.where(steer, ff, w_ff)
        else:
            self.alim_x = np.array(a_lim, float)
        self.t_prev = t
        self.gamma_prev = None if g.gamma is None else np.array(g.gamma, float)
        self.lr_prev = active
        return GuidanceOutput(self.phase.copy(), theta_cmd, w_ff, e_pitch, active, a_lim, ev)
