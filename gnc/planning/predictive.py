"""Predictive (reduced-order) ascent simulation of thesis chapter 4, batched and compiled.

What it models (and what it leaves out), for one trajectory-shape parameter set per run:

* **Pitch-plane 3DOF** point-mass translation of the centre of mass, with the vehicle's attitude *given*
  (idealised, perfect control, eq. 4.17-4.21) instead of integrated:
    phase 1 vertical rise: pitch attitude 90 deg until the altitude ``h_tower_m`` (400 ft);
    phase 2 launch manoeuvre (pitch-rate kick, eq. 3.20-3.21): a one-minus-cosine pitch rate over ``t_kick_s``
      taking the attitude from 90 deg to ``theta_f``:
      ``theta = 90deg - D (tau/T - sin(2 pi tau/T)/(2 pi))``, ``D = 90deg - theta_f``;
    phase 3 angle-of-attack steering: the attitude follows the commanded angle of attack about the air-relative
      flight path (``theta = gamma_air + alpha_cmd``, eq. 4.21) with Q-alpha limiting
      ``|alpha| <= alpha_lim = min(Qalpha_lim / qbar, alpha_max)``: bucket profile (``alpha_1`` until the limit
      first binds, then ``alpha_2``, clipped) or the new alpha profile (``alpha_lim`` with the sign of
      ``alpha_1``: steer to the Q-alpha limit right after the kick) -- the same rules as the flight software of
      ``gnc.guidance.atmospheric``, including its cap ``|alpha| <= alpha_sep`` in the window around booster
      separation (``sep_window_s``);
    phase 4 (from ``t_peg_s``): exoatmospheric guidance as a point mass: the project's PEG
      (``gnc.guidance.peg_kernel``, the same code the 6DOF flight software flies) with the planar trajectory
      embedded in 3-D as (X, 0, Z), updated every ``peg_dt_s``; its burn phases are built from the vehicle at the
      start of phase 4 (remaining propellant per element, staging, resultant thrust with the balancing deflection);
      the vehicle flies the steering direction between updates; cut-off at PEG's predicted cut-off time inside
      the step (fractional last step).
  ``alpha`` is the pitch-plane angle of attack ``theta - gamma_air`` (eq. 4.20: positive with the nose above the
  air-relative velocity), which equals the 6DOF's body-axis ``alpha = atan2(w, u)`` of ``flightsim.vehicle``
  (z_B pointing downrange at lift-off); the Q-alpha limit applies to its magnitude.
* **Nozzle deflection that balances the commanded moment** (eq. 4.22-4.26): all engine groups deflect by the same
  pitch angle ``delta`` about their installed cant so that thrust moment + aerodynamic moment about the moving
  centre of mass equals ``Iyy theta_ddot_cmd`` (``theta_ddot`` of the kick in phase 2, zero otherwise); solved in
  closed form (``P cos delta - Q sin delta = D``) and limited to the gimbal range. The resulting thrust direction
  (cant included) drives the translation.
* The **same VehicleModel** as the 6DOF: mass properties interpolated from the element tables (m, first moments,
  Jyy about the datum, parallel-axis to the centre of mass), engine groups (thrust ``n T_vac - p A_exit``, mass
  flow, position, cant, gimbal limit), aerodynamic configurations (CA, CN, xcp on Mach and total angle of attack,
  linear or cubic as the table says, clamped at the table edges; axial and normal force applied at ``(xcp, 0)``
  like the 6DOF kernel), jettison of depleted elements and the aero configuration that follows. The atmosphere is
  the model's own ``table()`` (same interpolation as the kernel) and the wind is the profile's component along the
  launch azimuth (tailwind positive).
* Earth: ``earth="round"`` (default): planar inertial frame centred on the Earth, inverse-square gravitation,
  the atmosphere rotating with the in-plane component of the Earth's rate ``omega cos(lat) sin(Az)``;
  ``earth="flat"``: the thesis' flat, non-rotating Earth for phases 1-3 (gravity ``mu/(R+h)^2`` straight down),
  mapped onto the round frame (with the in-plane Earth rotation added) at the start of phase 4. The component of
  the Earth-rotation velocity across the pitch plane, ``u = omega R cos(lat) cos(Az)``, is kept by the vehicle:
  it relieves gravity by ``u^2/r`` (round model) and the in-plane insertion speed is ``sqrt(V^2 - u^2)``. The J2
  term is not modelled.
* Integration: classical RK4 with the step ``dt`` (0.1 to 1.0 s), ``dt_launch`` in phases 1-2; steps are cut at
  the known events (end of kick, start of phase 4, element depletion, tower clearance, cutoff) so the result is a
  smooth function of the parameters.

Units: SI, angles in rad; ``qalpha_limit`` in Pa rad (``flightsim.constants.PSF_DEG`` converts psf-deg).

The on-orbit mass returned is the mass at cutoff, corrected for the small velocity-to-go left after the last
fractional step by the rocket equation (``m exp(-v_res / v_e)``), which keeps it smooth for finite differences.
If the propellant runs out before the target is reached the same correction extends the mass below the
burn-out mass ("equivalent on-orbit mass") and ``status`` is 2.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit

from flightsim.constants import FT
from flightsim.errors import InputError, check_range
from gnc.guidance import atmospheric as _ga
from gnc.guidance import peg_kernel as _pk

JIT = dict(cache=True, nogil=True, fastmath=False, error_model="numpy")

# kernel parameter columns (one row per run)
P_THETA_F, P_ALPHA1, P_ALPHA2, P_QALIM, P_TKICK, P_SHAPE, P_AMAX = range(7)
N_PARAM = 7
SHAPE_BUCKET = 0
SHAPE_NEW_ALPHA = 1

# configuration vector
(C_MU, C_R, C_OMN, C_FLAT, C_HTOWER, C_TPEG, C_DT, C_DTL, C_RT, C_VT, C_GT, C_TMAX, C_PEGDT, C_THRREF,
 C_UPERP, C_EXOPT, C_P4PLANE, C_VFULL, C_LAT, C_AZ, C_INCL, C_J2, C_AEQ, C_GMAX, C_SEP0, C_SEP1, C_ASEP,
 C_INSEP, C_KBL, C_SBL, C_P3RATE, C_GCX, C_GCZ, C_P3ACC, C_ATMOFF, C_ARH, C_QBR) = range(37)
# C_ARH: the signed time step [s] of the phase-3 alpha command's rate (a one-sided difference, set by the driver
# per RK stage so that it stays inside the step: events, where the command's branch changes, are step boundaries)
# C_ATMOFF: phase 4's latch "above the atmosphere table's top" (set by the driver, ``simulate_batch``: the top's
# crossing is a located event, see there); phases 1-3 read the table's top directly
# diagnostics slots of _rhs beyond the recorded ones: the rate of the phase-3 law's attitude [rad/s] (output) and
# its acceleration [rad/s^2] (input, set by the driver before a stage's final evaluation; NaN: none)
D_LAWD, D_LAWDD, N_DIAG = 19, 20, 21

# recorded channels
REC_NAMES = ("t_s", "downrange_m", "alt_m", "v_m_s", "gamma_rad", "theta_rad", "alpha_rad", "delta_rad",
             "qbar_Pa", "mach", "mass_kg", "phase", "gamma_air_rad", "qalpha_Pa_rad", "accel_pitch_rad",
             "alpha_lim_rad", "limiting_started", "thrust_pitch_rad", "cross_m", "cross_v_m_s")
NREC = len(REC_NAMES)

# kick-duration search (params[:, P_TKICK] <= 0): range [s], first guess and first step [s], tolerance on the angle of
# attack at the end of the kick [rad], iteration cap (secant on a smooth function: 4-7 iterations in practice)
KICK_MIN_S, KICK_MAX_S, KICK_GUESS_S, KICK_STEP_S, KICK_TOL_RAD, KICK_MAXIT = 4.0, 60.0, 30.0, 4.0, 1e-10, 40

STATUS_NAMES = {0: "inserted", 1: "not finished (time limit)", 2: "propellant depleted before insertion",
                3: "ground impact", 4: "non-finite state"}


# ----------------------------------------------------------------------------- small numerics
# table lookups: the 6DOF kernel's own functions, so the predictive model interpolates the same vehicle tables
# exactly as the truth does
from flightsim.kernel import _find, interp1 as _interp1, interp2 as _interp2, segment as _segment  # noqa: E402
from flightsim.sim import pack_aero  # noqa: E402


# ----------------------------------------------------------------------------- vehicle pieces
@njit(**JIT)
def _mass(prop, att, mp_bp, mp_rows, mp_n, out):
    """out = [m, cg_x, cg_z, Iyy_cm] from propellant per element and attachment flags."""
    m = 0.0
    sx = 0.0
    sz = 0.0
    jy = 0.0
    for e in range(mp_n.shape[0]):
        if att[e] == 0:
            continue
        n = mp_n[e]
        if n == 1:
            m += mp_rows[e, 0, 0]
            sx += mp_rows[e, 0, 1]
            sz += mp_rows[e, 0, 2]
            jy += mp_rows[e, 0, 3]
            continue
        i, s = _segment(mp_bp[e], n, prop[e])
        m += mp_rows[e, i, 0] + s * (mp_rows[e, i + 1, 0] - mp_rows[e, i, 0])
        sx += mp_rows[e, i, 1] + s * (mp_rows[e, i + 1, 1] - mp_rows[e, i, 1])
        sz += mp_rows[e, i, 2] + s * (mp_rows[e, i + 1, 2] - mp_rows[e, i, 2])
        jy += mp_rows[e, i, 3] + s * (mp_rows[e, i + 1, 3] - mp_rows[e, i, 3])
    cx = sx / m
    cz = sz / m
    out[0] = m
    out[1] = cx
    out[2] = cz
    out[3] = jy - m * (cx * cx + cz * cz)


@njit(**JIT)
def _thrust_offset(Tg, on, eg_f, delta):
    """Pitch angle of the thrust resultant from the body x axis [rad] with every running group deflected by delta
    about its cant (0 with no thrust)."""
    Fbx = 0.0
    Fbz = 0.0
    for g in range(Tg.shape[0]):
        if on[g]:
            Fbx += Tg[g] * math.cos(eg_f[g, 5] + delta)
            Fbz += Tg[g] * math.sin(eg_f[g, 5] + delta)
    return math.atan2(Fbz, Fbx) if (Fbx != 0.0 or Fbz != 0.0) else 0.0


@njit(**JIT)
def _balance(Tg, on, eg_f, cx, cz, D):
    """Common pitch deflection delta with sum_g T_g [lz cos(c+d) - lx sin(c+d)] = D, limited to the gimbal."""
    P = 0.0
    Q = 0.0
    lim = 1e9
    for g in range(Tg.shape[0]):
        if not on[g]:
            continue
        lx = eg_f[g, 3] - cx
        lz = eg_f[g, 4] - cz
        c = eg_f[g, 5]
        P += Tg[g] * (lz * math.cos(c) - lx * math.sin(c))
        Q += Tg[g] * (lz * math.sin(c) + lx * math.cos(c))
        if eg_f[g, 6] < lim:
            lim = eg_f[g, 6]
    R = math.sqrt(P * P + Q * Q)
    if R <= 0.0:
        return 0.0
    phi = math.atan2(Q, P)
    r = D / R
    if r > 1.0:
        r = 1.0
    if r < -1.0:
        r = -1.0
    a = math.acos(r)
    d1 = a - phi
    d2 = -a - phi
    # wrap to (-pi, pi] and pick the smaller deflection
    d1 = math.atan2(math.sin(d1), math.cos(d1))
    d2 = math.atan2(math.sin(d2), math.cos(d2))
    d = d1 if abs(d1) < abs(d2) else d2
    if d > lim:
        d = lim
    if d < -lim:
        d = -lim
    return d


# ----------------------------------------------------------------------------- right-hand side
WIND_SLOPE_DH_M = 500.0
LAW_ACCEL_DT_S = 1.0
ATM_SLOPE_DH_M = 250.0
# forward-difference step [s] of the phase-3 alpha command's rate along the rate of Q (round-off ~1e-10 rad/s)
ALPHA_RATE_DT_S = 1e-6


@njit(**JIT)
def _atm_segment(atm_s, xg):
    """(u, ia, fr) of the uniform atmosphere table at the geopotential coordinate xg = h / (1 + h / r0): the grid
    coordinate u (>= 0), the row below and the fraction to the next (the first row below the table, the last
    segment's end above its top)."""
    na = int(atm_s[3])
    u = (xg - atm_s[0]) / atm_s[1]
    if u < 0.0:
        u = 0.0
    ia = int(u)
    if ia > na - 2:
        ia = na - 2
    fr = u - ia
    if fr > 1.0:
        fr = 1.0
    return u, ia, fr


@njit(**JIT)
def _ln_rho_at(atm_s, atm_tab, h):
    """ln of the density [kg/m^3] of the log-linear atmosphere table at altitude h [m] (the table's own lookup,
    _atm_segment: the first row below it, the last row's value above its top; only differences are taken)."""
    _u, ia, fr = _atm_segment(atm_s, h / (1.0 + h * atm_s[4]))
    return atm_tab[2, ia] + fr * (atm_tab[2, ia + 1] - atm_tab[2, ia])


@njit(**JIT)
def _wind_at(w_alt, w_tail, h):
    """Tailwind [m/s] of the piecewise-linear table at altitude h [m] (constant below the first row, zero above
    the last)."""
    nw = w_alt.shape[0]
    if nw < 2 or h > w_alt[nw - 1]:
        return 0.0
    if h <= w_alt[0]:
        return w_tail[0]
    iw = _find(w_alt, nw, h)
    return w_tail[iw] + (h - w_alt[iw]) / (w_alt[iw + 1] - w_alt[iw]) * (w_tail[iw + 1] - w_tail[iw])


@njit(**JIT)
def _wind_slope_smooth(w_alt, w_tail, h):
    """The wind's altitude gradient [1/s] averaged over h +- WIND_SLOPE_DH_M (a continuous function of h, where the
    table's own slope jumps at every node): the gradient the phase-3 attitude rate is computed with."""
    if w_alt.shape[0] < 2:
        return 0.0
    d = WIND_SLOPE_DH_M
    return (_wind_at(w_alt, w_tail, h + d) - _wind_at(w_alt, w_tail, h - d)) / (2.0 * d)


@njit(**JIT)
def _alpha_cmd(t, qbar, pr, cfg, lim_started):
    """Phase 3: the flight software's angle-of-attack command [rad] and its limit alpha_lim [rad] at time t [s]
    and dynamic pressure qbar [Pa] (gnc.guidance.atmospheric, one source): alpha_lim = min(QA_lim / Q, alpha_max);
    bucket: alpha_1 until limiting has begun and Q has passed its maximum, then alpha_2; new alpha: alpha_lim
    with the sign of alpha_1; clipped to +-alpha_lim (load relief). lim_started is the latch code: 0 not limited
    yet, 1 limited, 2 limited and past maximum Q (the events are located inside the step by the driver); then
    the cap around booster separation, blended in before the window (steer_with_load_relief:
    separation_weight_s, separation_cap_s; the flag C_INSEP is set by the driver at step starts: the blend's
    start, the window's start and end are step boundaries, the weight is a smooth function of the time inside).

    cfg[C_QBR] (set by the driver at every phase-3 step start): the side of the step's Q-alpha threshold
    (``_kink_q``: the clip's start or end, the new-alpha law's alpha_max cap) the step flies, 1 above (the limit
    QA_lim / Q binds), 0 below; -1: none, the law as the flight software evaluates it. The threshold's crossings
    are located (step boundaries), so the law inside a step is one branch; its RK stages (predicted states) are
    flown on that branch, continued past the threshold: a stage whose predicted Q lands across it (within the
    predictor's error of the threshold, when the crossing is 1e-4 s after the step's end) does not switch the
    law (it did: the located crossing jumped 8e-5 s and the objective 3.2 kg between theta_f 1e-5 deg apart).
    The command is the flight software's wherever the stage's own Q lies on the step's side (checked by
    tests/test_design_smooth.py)."""
    alim = _ga.alpha_limit_s(pr[P_QALIM], qbar, pr[P_AMAX])
    ac = _ga.alpha_primary_s(1 if pr[P_SHAPE] == SHAPE_BUCKET else 2, pr[P_ALPHA1], pr[P_ALPHA2], alim,
                             lim_started >= 1, lim_started >= 2)
    if cfg[C_QBR] < -0.5:
        ac = ac + _ga.load_relief_s(ac, 0.0, alim)[0]
    else:
        # the commanded magnitude is min(a, QA_lim / Q) with a = min(|alpha_1 or alpha_2|, alpha_max) (bucket) or
        # alpha_max (new alpha), its sign the primary's: the branch of the step
        sg = 1.0 if (ac >= 0.0 if pr[P_SHAPE] == SHAPE_BUCKET else pr[P_ALPHA1] >= 0.0) else -1.0
        if cfg[C_QBR] > 0.5:
            ac = sg * pr[P_QALIM] / max(qbar, 1e-9)
        else:
            a = abs(ac) if pr[P_SHAPE] == SHAPE_BUCKET else pr[P_AMAX]
            ac = sg * min(a, pr[P_AMAX])
    if cfg[C_INSEP] > 0.5:
        ws = 1.0 if cfg[C_SBL] <= 0.0 else _ga.separation_weight_s(t, cfg[C_SEP0], cfg[C_SEP1], cfg[C_SBL])[0]
        if ws >= 1.0:               # the cap itself (without a blend: the whole window, as the flag says)
            ac = min(max(ac, -cfg[C_ASEP]), cfg[C_ASEP])
            alim = min(alim, cfg[C_ASEP])
        else:
            ac = _ga.separation_cap_s(ac, cfg[C_ASEP], ws)
    return ac, alim


@njit(**JIT)
def _rhs(t, X, Z, VX, VZ, prop, att, phase, flat, pr, cfg, t_kick0, lim_started, cfgi, steer,
         mp_bp, mp_rows, mp_n, eg_el, eg_f, ae_mach, ae_alpha, ae_tab, ae_cd, ae_s, ae_n,
         atm_s, atm_tab, w_alt, w_tail, mp, Tg, on, col, diag):
    """Acceleration (inertial planar) of one run. diag receives [alpha, theta_loc, delta, qbar, mach, gamma_air,
    h, m, gamma_rel, v_rel] for recording and for the phase logic."""
    mu = cfg[C_MU]
    R = cfg[C_R]
    omn = cfg[C_OMN]
    if flat:
        phi = 0.0
        h = Z - R
        rr = Z
        gX = 0.0
        gZ = -mu / (Z * Z)
        ex, ez = 1.0, 0.0
        ux, uz = 0.0, 1.0
        VXr = VX
        VZr = VZ
    else:
        rr = math.sqrt(X * X + Z * Z)
        phi = math.atan2(X, Z)
        h = rr - R
        # gravitation, relieved by the centripetal term of the constant cross-plane velocity (Earth rotation)
        k = -mu / (rr * rr * rr) + cfg[C_UPERP] * cfg[C_UPERP] / (rr * rr)
        gX = k * X
        gZ = k * Z
        ux, uz = X / rr, Z / rr
        ex, ez = uz, -ux
        VXr = VX - omn * Z
        VZr = VZ + omn * X
    _mass(prop, att, mp_bp, mp_rows, mp_n, mp)
    m = mp[0]
    cx = mp[1]
    cz = mp[2]
    Iyy = mp[3]
    # atmosphere (uniform table in x = h/(1 + h/r0); log-linear p, rho; zero above the top)
    xg = h / (1.0 + h * atm_s[4])
    na = int(atm_s[3])
    dlr = 0.0               # d ln(rho) / dh [1/m] (the phase-3 rate of Q)
    # above the table's top pressure and density are zero (the thesis' convention, as the 6DOF's atmosphere): a
    # step in the right-hand side. Phase 4 crosses it: there the driver locates the crossing (a step boundary) and
    # latches C_ATMOFF, and below the latch the table's last row holds (continuous) for a stage that the located
    # crossing's round-off puts a millimetre above the top
    if cfg[C_ATMOFF] > 0.5 or (phase < 4 and xg > atm_s[2]):
        p_a = 0.0
        rho = 0.0
        a_s = atm_tab[3, na - 1]
    else:
        u, ia, fr = _atm_segment(atm_s, xg)        # below the table's top: fr's clamp idle (but for round-off)
        p_a = math.exp(atm_tab[1, ia] + fr * (atm_tab[1, ia + 1] - atm_tab[1, ia]))
        rho = math.exp(atm_tab[2, ia] + fr * (atm_tab[2, ia + 1] - atm_tab[2, ia]))
        a_s = atm_tab[3, ia] + fr * (atm_tab[3, ia + 1] - atm_tab[3, ia])
        if u > 0.0 and phase == 3 and cfg[C_P3ACC] > 0.5:
            # smoothed over +-ATM_SLOPE_DH_M (log-linear table: its slope jumps at every 50 m node, and the
            # phase-3 law's rate with it; _law_accel differences that rate)
            dlr = (_ln_rho_at(atm_s, atm_tab, h + ATM_SLOPE_DH_M)
                   - _ln_rho_at(atm_s, atm_tab, h - ATM_SLOPE_DH_M)) / (2.0 * ATM_SLOPE_DH_M)
        elif u > 0.0:
            dxh = 1.0 / (1.0 + h * atm_s[4])
            dlr = (atm_tab[2, ia + 1] - atm_tab[2, ia]) / atm_s[1] * dxh * dxh
    # wind along the downrange horizontal (tailwind positive) and its altitude gradient
    wt = 0.0
    dwt = 0.0
    nw = w_alt.shape[0]
    if nw > 1 and h <= w_alt[nw - 1]:
        if h <= w_alt[0]:
            wt = w_tail[0]
        else:
            iw = _find(w_alt, nw, h)
            s = (h - w_alt[iw]) / (w_alt[iw + 1] - w_alt[iw])
            wt = w_tail[iw] + s * (w_tail[iw + 1] - w_tail[iw])
            dwt = (w_tail[iw + 1] - w_tail[iw]) / (w_alt[iw + 1] - w_alt[iw])
    vaX = VXr - wt * ex
    vaZ = VZr - wt * ez
    Va = math.sqrt(vaX * vaX + vaZ * vaZ)
    qbar = 0.5 * rho * Va * Va
    mach = Va / a_s
    gam_a = math.atan2(vaX * ux + vaZ * uz, vaX * ex + vaZ * ez) if Va > 1e-9 else 0.5 * math.pi
    # thrust of the running groups
    nG = eg_el.shape[0]
    for g in range(nG):
        e = eg_el[g]
        on[g] = att[e] != 0 and prop[e] > 0.0
        T = eg_f[g, 0] - p_a * eg_f[g, 2]
        Tg[g] = T if (on[g] and T > 0.0) else 0.0
    # attitude (local pitch from the local horizontal) and commanded pitch acceleration
    thdd = 0.0
    thd = 0.0
    ac = 0.0
    th_h = 0.0
    wk, wdk, wddk = 1.0, 0.0, 0.0
    if phase == 1:
        th_loc = 0.5 * math.pi
    elif phase == 2:
        # the flight software's kick law (gnc.guidance.atmospheric, one source): attitude, rate, acceleration
        tau = t - t_kick0
        th_loc = _ga.kick_attitude_s(tau, pr[P_TKICK], 0.5 * math.pi, pr[P_THETA_F])
        thd = _ga.kick_rate_s(tau, pr[P_TKICK], 0.5 * math.pi, pr[P_THETA_F])
        thdd = _ga.kick_accel_s(tau, pr[P_TKICK], 0.5 * math.pi, pr[P_THETA_F])
    elif phase == 3:
        # the flight software's angle-of-attack law (_alpha_cmd: gnc.guidance.atmospheric, one source)
        ac, alim = _alpha_cmd(t, qbar, pr, cfg, lim_started)
        diag[13] = alim
        th_law = gam_a + ac
        th_loc = th_law
        # the kick end blended (the flight software's kick_blend): from holding the kick's end attitude theta_f
        # (of the thrust resultant when phases 1-2 command it: body = theta_f + eps_T) to the alpha law, with the
        # blend's own rate and acceleration (w' (law - hold), w'' (law - hold): the flight software feeds them
        # forward, cmd.w_ff / cmd.a_ff); the law's rate is added below (p3_rate)
        wk, wdk, wddk = _ga.blend_weight_s(t - (t_kick0 + pr[P_TKICK]), cfg[C_KBL]) if t_kick0 == t_kick0 \
            else (1.0, 0.0, 0.0)
        if wk < 1.0:
            th_h = pr[P_THETA_F]
            if cfg[C_THRREF] > 0.5:
                th_h += _thrust_offset(Tg, on, eg_f, _balance(Tg, on, eg_f, cx, cz, 0.0))
            th_loc = wk * th_law + (1.0 - wk) * th_h
            if cfg[C_P3RATE] > 0.5:
                thd = wdk * (th_law - th_h)
                thdd = wddk * (th_law - th_h)
    else:
        th_loc = 0.0        # set from the steering direction below
    # nozzle deflection balancing the commanded moment, aerodynamic moment included
    S = ae_s[cfgi, 0]
    nM = ae_n[cfgi, 0]
    nA = ae_n[cfgi, 1]
    cubic = ae_s[cfgi, 6] > 0.5
    delta = 0.0
    Fxa = 0.0
    Fza = 0.0
    Fxt = 0.0
    Fzt = 0.0
    th_i = 0.0
    thr_ref = (phase == 4 and cfg[C_EXOPT] < 0.5) or (phase <= 2 and cfg[C_THRREF] > 0.5)
    if phase <= 2 and thr_ref:
        th_thr_i = th_loc - phi           # phases 1-2 command the attitude of the thrust resultant
    else:
        th_thr_i = math.atan2(steer[1], steer[0])
    if phase == 4 and not thr_ref:
        th_loc = th_thr_i + phi           # body x axis along the steering direction (thrust offset by eps_T)
    d_tr = 0.0
    if thr_ref:
        # body attitude = commanded thrust direction + eps_T, the flight software's offset of the thrust resultant
        # (gnc.control.onboard: the common deflection that nulls the thrust moment alone about the centre of mass,
        # gnc.control.attitude.pitch_trim_s; no aerodynamic moment, no commanded acceleration). The deflection
        # actually flown balances the aerodynamic moment and the commanded acceleration as well (below), so the
        # thrust points off the command by the difference, as in flight: 0.16-0.24 deg during the A.L.S. kick
        d_tr = _balance(Tg, on, eg_f, cx, cz, 0.0)
    if thr_ref:
        th_i = th_thr_i + _thrust_offset(Tg, on, eg_f, d_tr)
        th_loc = th_i + phi
    else:
        th_i = th_loc - phi
    bxX = math.cos(th_i)
    bxZ = math.sin(th_i)
    bzX = bxZ
    bzZ = -bxX
    ub = vaX * bxX + vaZ * bxZ
    wb = vaX * bzX + vaZ * bzZ
    cross = abs(wb)
    alpha_t = math.atan2(cross, ub)
    Fxa = 0.0
    Fza = 0.0
    Ma = 0.0
    kq = 0.0                 # pitch-damping moment per body rate [N m s/rad] (Cmq, as the 6DOF's src_aero)
    if qbar > 0.0:
        Mc = mach
        Ac = alpha_t
        if Mc < ae_mach[cfgi, 0]:
            Mc = ae_mach[cfgi, 0]
        if Mc > ae_mach[cfgi, nM - 1]:
            Mc = ae_mach[cfgi, nM - 1]
        if Ac > ae_alpha[cfgi, nA - 1]:
            Ac = ae_alpha[cfgi, nA - 1]
        CA = _interp2(ae_mach[cfgi], nM, ae_alpha[cfgi], nA, ae_tab[cfgi, 0], Mc, Ac, cubic, col)
        CN = _interp2(ae_mach[cfgi], nM, ae_alpha[cfgi], nA, ae_tab[cfgi, 1], Mc, Ac, cubic, col)
        xcp = _interp2(ae_mach[cfgi], nM, ae_alpha[cfgi], nA, ae_tab[cfgi, 2], Mc, Ac, cubic, col)
        CD = _interp1(ae_mach[cfgi], nM, ae_cd[cfgi], Mc, cubic)
        qS = qbar * S
        Fxa = -qS * CA
        if cross > 1e-12:
            Fza = -qS * CN * wb / cross
        if CD != 0.0:
            Fxa -= qS * CD * ub / Va
            Fza -= qS * CD * wb / Va
        Ma = (-cz) * Fxa - (xcp - cx) * Fza
        if Va > 1e-6:
            c = ae_s[cfgi, 2]
            kq = qS * c * ae_s[cfgi, 4] * c / (2.0 * Va)
    # the body's inertial pitch rate is the attitude's local rate minus the rate of the local vertical
    phid = 0.0 if flat else (Z * VX - X * VZ) / (rr * rr)
    npass = 2 if (phase == 3 and cfg[C_P3RATE] > 0.5) else 1
    aX = 0.0
    aZ = 0.0
    Fx = 0.0
    Fz = 0.0
    for it in range(npass):
        if it == 1:
            # phase 3: the attitude's rate and acceleration from the law theta = gamma_air + alpha_cmd (perfect
            # control, as the 6DOF's loop tracks it): d(gamma_air)/dt from the first pass's acceleration (the
            # air-relative velocity turned by the acceleration, the wind's altitude gradient and the local
            # vertical's rotation), d(alpha_cmd)/dt by a difference of _alpha_cmd along the rate of Q; blended
            # like the attitude. They enter the balance through the pitch damping (Cmq: 0.6-2.5e6 N m at 20-60 s
            # on the A.L.S., 10-15 % of the aerodynamic moment) and J_yy theta'' (the blend's 2 w' d(law)/dt)
            if flat:
                hd = VZ
                vdX = aX
                vdZ = aZ
            else:
                hd = (X * VX + Z * VZ) / rr
                vdX = aX - omn * VZ
                vdZ = aZ + omn * VX
            # the wind's altitude gradient smoothed over +-WIND_SLOPE_DH_M (the table is piecewise linear: its
            # slope jumps at the nodes, and the law's rate with it; _law_accel differences that rate)
            wd_ = (_wind_slope_smooth(w_alt, w_tail, h) if cfg[C_P3ACC] > 0.5 else dwt) * hd
            vdX += -wd_ * ex + wt * phid * ux
            vdZ += -wd_ * ez + wt * phid * uz
            va_e = vaX * ex + vaZ * ez
            va_u = vaX * ux + vaZ * uz
            gd = phid
            if Va > 1e-6:
                gd += (va_e * (vdX * ux + vdZ * uz) - va_u * (vdX * ex + vdZ * ez)) / (Va * Va)
            qd = qbar * dlr * hd + rho * (vaX * vdX + vaZ * vdZ)
            # (a one-sided difference over cfg[C_ARH], forward at an RK step's first three stages, backward at its
            # last, never longer than a quarter of the step: it stays inside the step, so on the command's branch
            # of the step's events. A forward 1e-3 s difference read the Q-alpha clip's rate within 1e-3 s before
            # the clip's start, at the last stage of the step located there: the objective kinked where that step
            # was 1e-3 s long and jumped (3.2 kg) where the located start crossed a step boundary)
            hh = cfg[C_ARH]
            acp, _al = _alpha_cmd(t + hh, qbar + qd * hh, pr, cfg, lim_started)
            law_d = gd + (acp - ac) / hh
            diag[D_LAWD] = law_d
            # the law's own acceleration d(law_d)/dt (the driver's difference along the state's rate,
            # _law_accel; NaN: not given, 0): the attitude's J theta'' outside the blend too
            ldd = diag[D_LAWDD] if diag[D_LAWDD] == diag[D_LAWDD] else 0.0
            thd = wk * law_d + wdk * ((gam_a + ac) - th_h) if wk < 1.0 else law_d
            thdd = (wddk * ((gam_a + ac) - th_h) + 2.0 * wdk * law_d + wk * ldd) if wk < 1.0 else ldd
        delta = _balance(Tg, on, eg_f, cx, cz, Iyy * thdd - Ma - kq * (thd - phid))
        Fxt = 0.0
        Fzt = 0.0
        for g in range(nG):
            if on[g]:
                ep = eg_f[g, 5] + delta
                Fxt += Tg[g] * math.cos(ep)
                Fzt += Tg[g] * math.sin(ep)
        Fx = Fxa + Fxt
        Fz = Fza + Fzt
        aX = (Fx * bxX + Fz * bzX) / m + gX
        aZ = (Fx * bxZ + Fz * bzZ) / m + gZ
    # diagnostics
    diag[0] = th_loc - gam_a
    diag[1] = th_loc
    diag[2] = delta
    diag[3] = qbar
    diag[4] = mach
    diag[5] = gam_a
    diag[6] = h
    diag[7] = m
    vr = math.sqrt(VXr * VXr + VZr * VZr)
    diag[8] = math.atan2(VXr * ux + VZr * uz, VXr * ex + VZr * ez) if vr > 1e-9 else 0.5 * math.pi
    diag[9] = vr
    diag[10] = math.sqrt(Fxt * Fxt + Fzt * Fzt)
    diag[11] = phi
    fX = (Fx * bxX + Fz * bzX)
    fZ = (Fx * bxZ + Fz * bzZ)
    diag[12] = math.atan2(fX * ux + fZ * uz, fX * ex + fZ * ez)
    tX = Fxt * bxX + Fzt * bzX
    tZ = Fxt * bxZ + Fzt * bzZ
    diag[14] = math.atan2(tX * ux + tZ * uz, tX * ex + tZ * ez)
    diag[15] = tX / m            # thrust acceleration, planar inertial components [m/s^2]
    diag[16] = tZ / m
    return aX, aZ


@njit(**JIT)
def _kink_q(pr, lim_started):
    """Dynamic pressure [Pa] at which the phase-3 angle-of-attack command has a kink: the commanded alpha (bucket:
    alpha_1 until maximum Q has passed after limiting began (latch code lim_started 2), alpha_2 after; new alpha:
    alpha_max) meets the limit
    ``Qalpha_lim / Q`` (the clip begins or ends there; for the bucket before limiting, the alpha_1 -> alpha_2
    switch). The limit is also capped at alpha_max, so the threshold uses min(|alpha_cmd|, alpha_max)."""
    if pr[P_SHAPE] == SHAPE_BUCKET:
        a = abs(pr[P_ALPHA2]) if lim_started >= 2 else abs(pr[P_ALPHA1])
    else:
        a = pr[P_AMAX]
    if a > pr[P_AMAX]:
        a = pr[P_AMAX]
    if a <= 0.0:
        return 1e30
    return pr[P_QALIM] / a


@njit(**JIT)
def _q_and_rate(t, X, Z, VX, VZ, prop, att, phase, flat, pr, cfg, t_kick0, limc, cfgi, steer,
                mp_bp, mp_rows, mp_n, eg_el, eg_f, ae_mach, ae_alpha, ae_tab, ae_cd, ae_s, ae_n,
                atm_s, atm_tab, w_alt, w_tail, mp, Tg, on, col, diag):
    """Dynamic pressure [Pa] and its time derivative [Pa/s] at a state: the derivative by a central difference
    along the state's own rate (+-0.01 s: error 1.7e-5 s^2 times d3q/dt3, a smooth function of the state)."""
    aX, aZ = _rhs(t, X, Z, VX, VZ, prop, att, phase, flat, pr, cfg, t_kick0, limc, cfgi, steer,
                  mp_bp, mp_rows, mp_n, eg_el, eg_f, ae_mach, ae_alpha, ae_tab, ae_cd, ae_s, ae_n,
                  atm_s, atm_tab, w_alt, w_tail, mp, Tg, on, col, diag)
    q = diag[3]
    e = 0.01
    _rhs(t + e, X + e * VX, Z + e * VZ, VX + e * aX, VZ + e * aZ, prop, att, phase, flat, pr, cfg, t_kick0, limc,
         cfgi, steer, mp_bp, mp_rows, mp_n, eg_el, eg_f, ae_mach, ae_alpha, ae_tab, ae_cd, ae_s, ae_n,
         atm_s, atm_tab, w_alt, w_tail, mp, Tg, on, col, diag)
    qp = diag[3]
    _rhs(t - e, X - e * VX, Z - e * VZ, VX - e * aX, VZ - e * aZ, prop, att, phase, flat, pr, cfg, t_kick0, limc,
         cfgi, steer, mp_bp, mp_rows, mp_n, eg_el, eg_f, ae_mach, ae_alpha, ae_tab, ae_cd, ae_s, ae_n,
         atm_s, atm_tab, w_alt, w_tail, mp, Tg, on, col, diag)
    qm = diag[3]
    diag[3] = q
    return q, (qp - qm) / (2.0 * e)


@njit(**JIT)
def _law_accel(t, X, Z, VX, VZ, prop, p2, mdot_e, eb, att, phase, flat, pr, cfg, t_kick0, limc, cfgi, steer,
               mp_bp, mp_rows, mp_n, eg_el, eg_f, ae_mach, ae_alpha, ae_tab, ae_cd, ae_s, ae_n,
               atm_s, atm_tab, w_alt, w_tail, mp, Tg, on, col, diag):
    """Phase 3: the acceleration [rad/s^2] of the attitude law theta = gamma_air + alpha_cmd that the model flies
    with perfect control, d(law_d)/dt, by the backward difference (law_d(t) - law_d(t - eb)) / eb [s] along the
    state's own rate (position and velocity by the velocity and the acceleration, propellant by the mass flows
    mdot_e). The law's rate law_d comes from _rhs (diag[D_LAWD]; these evaluations leave the acceleration term
    out). Its moment J theta'' enters the balance (the 6DOF's loop flies it: the gravity turn's -0.014 to -0.018
    deg/s^2 at 20-25 s on the A.L.S. design, the Q-alpha limit's transients). The offset is 1 s, not a small
    step, so that kinks of the law's rate inside a step (the aerodynamic tables' nodes) are spread over 1 s
    instead of read as spikes where the RK stages happen to fall; the driver shortens it so that it never
    crosses a located event (the Q-alpha clip's start and end, maximum Q, the blends' and the separation cap's
    edges: step boundaries where the law's rate jumps). The wind's and the density's altitude gradients in law_d
    are smoothed (_wind_slope_smooth, ATM_SLOPE_DH_M) so that law_d has no jumps between events. p2
    (n_elements,) scratch. Returns 0 if eb < 1e-6 s."""
    diag[D_LAWDD] = np.nan
    aX, aZ = _rhs(t, X, Z, VX, VZ, prop, att, phase, flat, pr, cfg, t_kick0, limc, cfgi, steer,
                  mp_bp, mp_rows, mp_n, eg_el, eg_f, ae_mach, ae_alpha, ae_tab, ae_cd, ae_s, ae_n,
                  atm_s, atm_tab, w_alt, w_tail, mp, Tg, on, col, diag)
    if eb < 1e-6:
        return 0.0
    l0 = diag[D_LAWD]
    h = -eb
    # the law's rate at the window's start differenced forward (into the window: the start may be a located event)
    arh = cfg[C_ARH]
    cfg[C_ARH] = min(abs(arh), 0.25 * eb)
    for k in range(prop.shape[0]):
        p2[k] = prop[k] - mdot_e[k] * h
        if mdot_e[k] > 0.0 and p2[k] < 1e-12 * mdot_e[k]:
            p2[k] = 1e-12 * mdot_e[k]
    _rhs(t + h, X + h * VX + 0.5 * h * h * aX, Z + h * VZ + 0.5 * h * h * aZ, VX + h * aX, VZ + h * aZ, p2, att,
         phase, flat, pr, cfg, t_kick0, limc, cfgi, steer, mp_bp, mp_rows, mp_n, eg_el, eg_f, ae_mach, ae_alpha,
         ae_tab, ae_cd, ae_s, ae_n, atm_s, atm_tab, w_alt, w_tail, mp, Tg, on, col, diag)
    cfg[C_ARH] = arh
    return (l0 - diag[D_LAWD]) / eb


@njit(**JIT)
def _top_crossing(d, v, a, dt, above):
    """Time [s] in (0, dt) at which the altitude d + v tau + a tau^2 / 2 above the atmosphere's top [m] (d < 0:
    below it) changes sign in the direction that leaves the side the latch says (above False: upwards), the first
    such root; -1 if none inside the step."""
    if (d >= 0.0) != above:
        return -1.0                # on the other side already (within the driver's 1 m: no crossing to locate)
    fe = d + v * dt + 0.5 * a * dt * dt
    if (fe >= 0.0) == (d >= 0.0):
        return -1.0
    # one sign change on [0, dt]: Newton's method from the linear root, safeguarded by the bracket (a step that
    # leaves it bisects), to round-off
    lo, hi = 0.0, dt
    tau = -d / v if v != 0.0 else 0.5 * dt
    if not (lo < tau < hi):
        tau = 0.5 * dt
    for _ in range(30):
        f = d + v * tau + 0.5 * a * tau * tau
        if (f >= 0.0) == (d >= 0.0):
            lo = tau
        else:
            hi = tau
        fp = v + a * tau
        tn = tau - f / fp if fp != 0.0 else 0.5 * (lo + hi)
        if not (lo < tn < hi):
            tn = 0.5 * (lo + hi)
        if abs(tn - tau) <= 1e-15 * dt:
            tau = tn
            break
        tau = tn
    return tau if 0.0 < tau < dt else -1.0


# ----------------------------------------------------------------------------- PEG (planar, point mass)
@njit(**JIT)
def _burn_segments(prop, att, mp_bp, mp_rows, mp_n, eg_el, eg_f, el_jett, mp, Tg, on, seg):
    """Remaining burn as segments [duration, m_start, thrust_eff, mdot] (vacuum, cant losses with the balanced
    deflection). Returns the number of segments."""
    nE = mp_n.shape[0]
    nG = eg_el.shape[0]
    p = prop.copy()
    a = att.copy()
    ns = 0
    for _ in range(nE + 1):
        md = 0.0
        # burning elements and their flows
        tmin = 1e30
        emin = -1
        mdot_e = np.zeros(nE)
        for g in range(nG):
            e = eg_el[g]
            on[g] = a[e] != 0 and p[e] > 0.0
            if on[g]:
                mdot_e[e] += eg_f[g, 1]
                md += eg_f[g, 1]
            Tg[g] = eg_f[g, 0] if on[g] else 0.0
        if md <= 0.0:
            break
        for e in range(nE):
            if mdot_e[e] > 0.0:
                te = p[e] / mdot_e[e]
                if te < tmin:
                    tmin = te
                    emin = e
        _mass(p, a, mp_bp, mp_rows, mp_n, mp)
        d = _balance(Tg, on, eg_f, mp[1], mp[2], 0.0)
        Fx = 0.0
        Fz = 0.0
        for g in range(nG):
            if on[g]:
                Fx += Tg[g] * math.cos(eg_f[g, 5] + d)
                Fz += Tg[g] * math.sin(eg_f[g, 5] + d)
        seg[ns, 0] = tmin
        seg[ns, 1] = mp[0]
        seg[ns, 2] = math.sqrt(Fx * Fx + Fz * Fz)
        seg[ns, 3] = md
        ns += 1
        for e in range(nE):
            p[e] -= mdot_e[e] * tmin
        p[emin] = 0.0
        if el_jett[emin]:
            a[emin] = 0
    return ns


@njit(**JIT)
def _target_normal(X, Y, Z, VX, VY, VZ, lat, az, incl, out):
    """Unit normal (along r x v) of the orbit plane of inclination incl [rad] through the position (X, Y, Z) of
    the kernel frame (X downrange, Z up at the launch site at t = 0, Y = Z x X: the pitch plane's normal along
    r x v of downrange motion), on the pass (ascending / descending) of the velocity; the Earth's
    axis in this frame is (cos lat cos Az, cos lat sin Az, sin lat). Returns False if |latitude| > incl."""
    kx = math.cos(lat) * math.cos(az)
    ky = math.cos(lat) * math.sin(az)
    kz = math.sin(lat)
    rn = math.sqrt(X * X + Y * Y + Z * Z)
    rx, ry, rz = X / rn, Y / rn, Z / rn
    c = kx * rx + ky * ry + kz * rz                  # sin(latitude)
    px, py, pz = kx - c * rx, ky - c * ry, kz - c * rz
    pn = math.sqrt(px * px + py * py + pz * pz)      # cos(latitude)
    px, py, pz = px / pn, py / pn, pz / pn
    qx, qy, qz = ry * pz - rz * py, rz * px - rx * pz, rx * py - ry * px
    al = math.cos(incl) / pn
    if abs(al) > 1.0:
        return False
    be = math.sqrt(1.0 - al * al)
    if VX * kx + VY * ky + VZ * kz < 0.0:
        be = -be                                     # descending pass: the velocity has a southward component
    out[0] = al * px + be * qx
    out[1] = al * py + be * qy
    out[2] = al * pz + be * qz
    return True


@njit(**JIT)
def _j2_accel(X, Y, Z, lat, az, j2, a_eq, mu, out):
    """out = J2 part of the gravitational acceleration [m/s^2] at (X, Y, Z) [m] of the kernel frame (Earth's
    axis k = (cos lat cos Az, cos lat sin Az, sin lat)): -1.5 J2 mu a^2 / r^5 [(1 - 5 z^2/r^2) r + 2 z k],
    z = r.k (as flightsim.earth)."""
    kx = math.cos(lat) * math.cos(az)
    ky = math.cos(lat) * math.sin(az)
    kz = math.sin(lat)
    r = math.sqrt(X * X + Y * Y + Z * Z)
    zz = X * kx + Y * ky + Z * kz
    c = -1.5 * j2 * mu * a_eq * a_eq / r ** 5
    f = 1.0 - 5.0 * zz * zz / (r * r)
    out[0] = c * (f * X + 2.0 * zz * kx)
    out[1] = c * (f * Y + 2.0 * zz * ky)
    out[2] = c * (f * Z + 2.0 * zz * kz)


# ----------------------------------------------------------------------------- batch driver
@njit(**JIT)
def simulate_batch(params, init, init_prop, init_att, cfg,
                   mp_bp, mp_rows, mp_n, el_jett, el_cfg, eg_el, eg_f,
                   ae_mach, ae_alpha, ae_tab, ae_cd, ae_s, ae_n, atm_s, atm_tab, w_alt, w_tail, peg_cfg,
                   record, rec, nrec, out):
    """Run every parameter row. init (N, 9): [t, X, Z, VX, VZ, phase, limiting_started, flat, t_kick_start] in the
    kernel frame;
    out (N, 6): [on-orbit mass, status, t_final, velocity residual, kick duration flown (solved when the row's
    P_TKICK <= 0: -P_TKICK is the first guess, 0 the default guess), flight-path excess [rad^2 s], dynamic pressure
    at the end of phase 3 [Pa] (0 for a run started in phase 4)]."""
    N = params.shape[0]
    nE = mp_n.shape[0]
    nG = eg_el.shape[0]
    mp = np.zeros(4)
    Tg = np.zeros(nG)
    on = np.zeros(nG, np.bool_)
    col = np.zeros(ae_mach.shape[1] + 1)
    diag = np.zeros(N_DIAG)
    diag[D_LAWDD] = np.nan
    p2 = np.zeros(nE)
    seg = np.zeros((nE + 2, 4))
    # PEG (gnc.guidance.peg_kernel), one row, planar trajectory embedded in 3-D as (X, 0, Z)
    p_st = np.zeros((1, _pk.NS))
    p_tgt = np.zeros((1, _pk.NT))
    p_ph = np.zeros((1, nE + 2, _pk.NP_COL))
    p_r = np.zeros((1, 3))
    p_v = np.zeros((1, 3))
    p_m = np.zeros(1)
    p_as = np.zeros(1)
    p_dvs = np.zeros((1, 3))
    p_act = np.ones(1, np.bool_)
    p_u = np.zeros((1, 3))
    sv = np.zeros(5)
    sv_prop = np.zeros(nE)
    sv_att = np.zeros(nE, np.int64)
    steer = np.zeros(2)
    mdot_e = np.zeros(nE)
    prop = np.zeros(nE)
    att = np.zeros(nE, np.int64)
    p1 = np.zeros(nE)
    kX = np.zeros(4)
    kZ = np.zeros(4)
    kVX = np.zeros(4)
    kVZ = np.zeros(4)
    kY = np.zeros(4)
    kVY = np.zeros(4)
    nrm3 = np.zeros(3)
    gj3 = np.zeros(3)
    prl = np.zeros(params.shape[1])
    ks_prop = np.zeros(nE)
    ks_att = np.zeros(nE, np.int64)
    ks = np.zeros(8)
    mu = cfg[C_MU]
    R = cfg[C_R]
    omn = cfg[C_OMN]
    tmax = cfg[C_TMAX]
    h_top = atm_s[2] / (1.0 - atm_s[2] * atm_s[4])     # the atmosphere table's top, geometric [m]
    cf = cfg.copy()
    for i in range(N):
        # local copy of the row: a solved kick duration is written into it (and returned in out[i, 4])
        for cc in range(params.shape[1]):
            prl[cc] = params[i, cc]
        pr = prl
        solving = pr[P_TKICK] <= 0.0 and int(init[i, 5]) == 1
        if pr[P_TKICK] <= 0.0:
            pr[P_TKICK] = -pr[P_TKICK] if pr[P_TKICK] < 0.0 else KICK_GUESS_S
            if pr[P_TKICK] < KICK_MIN_S:
                pr[P_TKICK] = KICK_MIN_S
            if pr[P_TKICK] > KICK_MAX_S:
                pr[P_TKICK] = KICK_MAX_S
        ks_it = 0
        ks_rec = 0
        ks_t = 0.0
        ks_X = 0.0
        ks_Z = 0.0
        ks_VX = 0.0
        ks_VZ = 0.0
        ks_cfgi = 0
        for cc in range(cfg.shape[0]):
            cf[cc] = cfg[cc]
        top_rest = 0.0             # the rest of a nominal phase-4 step cut at the atmosphere's top (below)
        top_cut = False
        t = init[i, 0]
        X = init[i, 1]
        Z = init[i, 2]
        VX = init[i, 3]
        VZ = init[i, 4]
        Y = 0.0                    # cross-plane position and velocity: used in phase 4 with phase4_plane 'target'
        VY = 0.0
        three_d = False
        phase = int(init[i, 5])
        lim_started = init[i, 6] > 0.5
        fold = phase == 4          # a run started in phase 4 gets the phase-4 plane treatment at once
        pen = 0.0
        sv_pen = 0.0
        q_end = 0.0
        g_rel0 = 0.0
        ev_active = False          # phase-3 event search in progress (``_kink_q``, maximum Q)
        t_ev = 0.0                 # the last located event passed (the law's acceleration, _law_accel)
        cut_end = False
        ev_kind = 0
        ev_qd0 = 0.0
        limc = 1 if lim_started else 0
        ev_dt = 0.0
        ev_q0 = 0.0
        ev_qk = 0.0
        ev_lo = 0.0
        ev_flo = 0.0
        ev_hi = 0.0
        ev_fhi = 0.0
        ev_side = 0
        ev_it = 0
        sv_cfgi = 0
        sv_rec = 0
        flat = init[i, 7] > 0.5
        t_kick0 = init[i, 8]
        for e in range(nE):
            prop[e] = init_prop[i, e]
            att[e] = init_att[i, e]
        cfgi = 0
        for e in range(nE):
            if att[e] == 0 and el_cfg[e] >= 0:
                cfgi = el_cfg[e]
        status = 1
        m_final = 0.0
        vres = 0.0
        peg_init = False
        ve_last = 0.0
        for g in range(nG):
            ve_last += eg_f[g, 0]
        md_all = 0.0
        for g in range(nG):
            md_all += eg_f[g, 1]
        ve_last = ve_last / md_all
        az_last = 0.0
        k = 0
        if record:
            nrec[i] = 0
        nsteps = 0
        while t < tmax and nsteps < 100000:
            nsteps += 1
            # --- phase transitions at the start of a step
            if solving and phase == 2 and t >= t_kick0 + pr[P_TKICK] - 1e-9:
                # kick-duration search (thesis p. 47): the pitch-over must end at the profile's angle of attack.
                # f(T) = alpha(end of kick) - alpha target; safeguarded secant on T in [KICK_MIN_S, KICK_MAX_S],
                # each trial re-flies phase 2 from the state saved at tower clearance (phase 1 does not depend
                # on T). ks = [T_prev, f_prev, T_lo, f_lo, T_hi, f_hi, have_lo, have_hi]
                _rhs(t, X, Z, VX, VZ, prop, att, phase, flat, pr, cf, t_kick0, limc, cfgi, steer,
                     mp_bp, mp_rows, mp_n, eg_el, eg_f, ae_mach, ae_alpha, ae_tab, ae_cd, ae_s, ae_n,
                     atm_s, atm_tab, w_alt, w_tail, mp, Tg, on, col, diag)
                if pr[P_SHAPE] == SHAPE_BUCKET:
                    a_tgt = pr[P_ALPHA1]
                else:
                    a_tgt = pr[P_QALIM] / diag[3] if diag[3] > 1e-9 else 1e9
                    if a_tgt > pr[P_AMAX]:
                        a_tgt = pr[P_AMAX]
                    if pr[P_ALPHA1] < 0.0:
                        a_tgt = -a_tgt
                fT = diag[0] - a_tgt           # decreasing in T: a longer kick turns the flight path further
                Tc = pr[P_TKICK]
                done = abs(fT) < KICK_TOL_RAD or ks_it >= KICK_MAXIT
                if not done:
                    if fT > 0.0:                   # kick too short: a lower bound of the root
                        if ks[6] < 0.5 or Tc > ks[2]:
                            ks[2] = Tc
                            ks[3] = fT
                            ks[6] = 1.0
                    else:                          # too long: an upper bound
                        if ks[7] < 0.5 or Tc < ks[4]:
                            ks[4] = Tc
                            ks[5] = fT
                            ks[7] = 1.0
                    if ks_it == 0:
                        Tn = Tc + (KICK_STEP_S if fT > 0.0 else -KICK_STEP_S)
                    else:
                        den = fT - ks[1]
                        Tn = Tc - fT * (Tc - ks[0]) / den if den != 0.0 else Tc + KICK_STEP_S
                    lo = ks[2] if ks[6] > 0.5 else KICK_MIN_S
                    hi = ks[4] if ks[7] > 0.5 else KICK_MAX_S
                    if ks[6] > 0.5 and ks[7] > 0.5:
                        if not (lo < Tn < hi):
                            Tn = 0.5 * (lo + hi)   # secant left the bracket: bisect
                    else:
                        if Tn < KICK_MIN_S:
                            Tn = KICK_MIN_S
                        if Tn > KICK_MAX_S:
                            Tn = KICK_MAX_S
                    if (Tn == Tc) or (hi - lo < 1e-9 and ks[6] > 0.5 and ks[7] > 0.5):
                        done = True                # at a bound (no root inside the range) or bracket closed
                    else:
                        ks[0] = Tc
                        ks[1] = fT
                        ks_it += 1
                        pr[P_TKICK] = Tn
                        t = ks_t
                        X = ks_X
                        Z = ks_Z
                        VX = ks_VX
                        VZ = ks_VZ
                        for e in range(nE):
                            prop[e] = ks_prop[e]
                            att[e] = ks_att[e]
                        cfgi = ks_cfgi
                        if record:
                            nrec[i] = ks_rec
                        continue
                solving = False
            if phase == 2 and t >= t_kick0 + pr[P_TKICK] - 1e-9:
                phase = 3
                t_ev = t                   # the kick's end (the blend's start) is an event
            if phase == 3 and t >= cf[C_TPEG] - 1e-9:
                _rhs(t, X, Z, VX, VZ, prop, att, phase, flat, pr, cf, t_kick0, limc, cfgi, steer,
                     mp_bp, mp_rows, mp_n, eg_el, eg_f, ae_mach, ae_alpha, ae_tab, ae_cd, ae_s, ae_n,
                     atm_s, atm_tab, w_alt, w_tail, mp, Tg, on, col, diag)
                q_end = diag[3]           # dynamic pressure at the end of phase 3 (PEG engagement)
                phase = 4
                if flat:
                    # map the flat-Earth state onto the round frame, add the in-plane Earth rotation
                    h = Z - R
                    ph = X / R
                    rr = R + h
                    sp = math.sin(ph)
                    cp = math.cos(ph)
                    vx = VX
                    vz = VZ
                    X = rr * sp
                    Z = rr * cp
                    VX = vx * cp + vz * sp + omn * Z
                    VZ = -vx * sp + vz * cp - omn * X
                    flat = False
                # phases 1-3 fly the frame whose vertical at the site is its plumb line (gravity along the model's
                # radial, as the effective gravity is along the geodetic normal); phase 4 (vacuum, inverse-square
                # gravitation with J2 about the Earth's centre) flies about the geocentre: the state is put
                # relative to it (its position in the model frame (C_GCX, C_GCZ): the geocentric radial at the
                # site is 0.18 deg off the plumb line at 34.6 deg latitude); velocities are unchanged (inertial)
                X -= cf[C_GCX]
                Z -= cf[C_GCZ]
                fold = True
            if fold:
                fold = False
                if 0.5 < cf[C_P4PLANE] < 1.5 and cf[C_UPERP] != 0.0:
                    # phase 4 in the plane of the inertial state (cross-plane velocity folded into the
                    # horizontal velocity), the plane PEG targets when its target plane is that of this state
                    rr = math.sqrt(X * X + Z * Z)
                    uX = X / rr
                    uZ = Z / rr
                    vr = VX * uX + VZ * uZ
                    vh = VX * uZ - VZ * uX
                    vh = math.copysign(math.sqrt(vh * vh + cf[C_UPERP] * cf[C_UPERP]), vh)
                    VX = vr * uX + vh * uZ
                    VZ = vr * uZ - vh * uX
                    cf[C_UPERP] = 0.0
                    cf[C_VT] = cf[C_VFULL]
                elif cf[C_P4PLANE] > 1.5:
                    # phase 4 in 3-D: the cross-plane velocity (the Earth's rotation, -u along +Y) becomes a state,
                    # PEG targets the plane of the mission inclination through the current position
                    Y = 0.0
                    VY = -cf[C_UPERP]
                    cf[C_UPERP] = 0.0
                    cf[C_VT] = cf[C_VFULL]
                    three_d = True
            # --- step length: nominal, cut at known events
            dt = cf[C_DTL] if phase <= 2 else cf[C_DT]
            if phase == 2:
                rem = t_kick0 + pr[P_TKICK] - t
                if rem < dt:
                    dt = rem
            if phase == 3:
                rem = cf[C_TPEG] - t
                if rem < dt:
                    dt = rem
                # the separation window's alpha cap: on for the whole step when it starts inside the window; its
                # start and end (known times) are step boundaries
                cf[C_INSEP] = 1.0 if cf[C_SEP0] - cf[C_SBL] - 1e-9 <= t < cf[C_SEP1] - 1e-9 else 0.0
                rem = cf[C_SEP0] - cf[C_SBL] - t
                if 1e-9 < rem < dt:
                    dt = rem
                rem = cf[C_SEP0] - t
                if 1e-9 < rem < dt:
                    dt = rem
                rem = t_kick0 + pr[P_TKICK] + cf[C_KBL] - t       # end of the kick-end blend
                if 1e-9 < rem < dt:
                    dt = rem
                rem = cf[C_SEP1] - t
                if 1e-9 < rem < dt:
                    dt = rem
                # Kinks of the angle-of-attack command (the bucket's alpha_1 -> alpha_2 switch where Q-alpha
                # limiting begins, and every later start or end of the clip |alpha| <= Qalpha_lim / Q) happen where Q
                # crosses a threshold q_k (``_kink_q``). A step that crosses it is redone from its saved start with
                # the step length solved (Illinois regula falsi on Q(end of step) - q_k, to 1e-11 relative) so that the
                # kink falls on a step boundary: the switch time and the state are then smooth functions of the
                # parameters, with no integer-step quantisation.
                if ev_active:
                    dt = ev_dt
                else:
                    ev_q0, ev_qd0 = _q_and_rate(t, X, Z, VX, VZ, prop, att, phase, flat, pr, cf, t_kick0, limc, cfgi, steer,
                         mp_bp, mp_rows, mp_n, eg_el, eg_f, ae_mach, ae_alpha, ae_tab, ae_cd, ae_s, ae_n,
                         atm_s, atm_tab, w_alt, w_tail, mp, Tg, on, col, diag)
                    ev_qk = _kink_q(pr, limc)
                    if pr[P_SHAPE] == SHAPE_BUCKET and limc == 0 and ev_q0 >= ev_qk:
                        limc = 1                    # already limited at the start of phase 3 (or at a boundary)
                        ev_qk = _kink_q(pr, limc)
                    if pr[P_SHAPE] == SHAPE_BUCKET and limc == 1 and ev_qd0 < 0.0:
                        limc = 2                    # limited with Q already past its maximum
                        ev_qk = _kink_q(pr, limc)
                    # the branch of the alpha law this step flies (C_QBR, _alpha_cmd): the side of the threshold at
                    # its start, at the threshold (a located crossing) the side Q moves to
                    fq0 = ev_q0 - ev_qk
                    if abs(fq0) > 1e-9 * ev_qk:
                        cf[C_QBR] = 1.0 if fq0 > 0.0 else 0.0
                    else:
                        cf[C_QBR] = 1.0 if ev_qd0 > 0.0 else 0.0
                    sv[0] = t
                    sv[1] = X
                    sv[2] = Z
                    sv[3] = VX
                    sv[4] = VZ
                    for e in range(nE):
                        sv_prop[e] = prop[e]
                        sv_att[e] = att[e]
                    sv_cfgi = cfgi
                    sv_pen = pen
                    sv_rec = nrec[i] if record else 0
            if phase == 1 and az_last > 0.0:
                # cut at tower clearance (constant vertical acceleration over the step)
                if flat:
                    hh = Z - R
                    vv = VZ
                else:
                    rr0 = math.sqrt(X * X + Z * Z)
                    hh = rr0 - R
                    vv = (X * VX + Z * VZ) / rr0
                dh_ = cf[C_HTOWER] - hh
                disc_ = vv * vv + 2.0 * az_last * dh_
                if dh_ > 0.0 and disc_ >= 0.0:
                    tau_ = (-vv + math.sqrt(disc_)) / az_last
                    if tau_ < dt:
                        dt = tau_
            for e in range(nE):
                mdot_e[e] = 0.0
            for g in range(nG):
                e = eg_el[g]
                if att[e] != 0 and prop[e] > 0.0:
                    mdot_e[e] += eg_f[g, 1]
            for e in range(nE):
                if mdot_e[e] > 0.0 and prop[e] / mdot_e[e] < dt:
                    dt = prop[e] / mdot_e[e]
            final = False
            if phase == 4:
                _mass(prop, att, mp_bp, mp_rows, mp_n, mp)
                burning = False
                for e in range(nE):
                    if mdot_e[e] > 0.0:
                        burning = True
                if not burning:
                    # propellant exhausted before cut-off: equivalent on-orbit mass by the rocket equation
                    vres = p_st[0, _pk.S_VGOMAG] if peg_init else 0.0
                    m_final = mp[0] * math.exp(-vres / ve_last)
                    status = 2
                    break
                if not peg_init:
                    ns = _burn_segments(prop, att, mp_bp, mp_rows, mp_n, eg_el, eg_f, el_jett, mp, Tg, on, seg)
                    if ns == 0:
                        status = 2
                        m_final = mp[0]
                        break
                    for kk in range(p_ph.shape[1]):
                        for cc in range(_pk.NP_COL):
                            p_ph[0, kk, cc] = 0.0
                    for kk in range(ns):
                        m_end = seg[kk, 1] - seg[kk, 3] * seg[kk, 0]
                        p_ph[0, kk, _pk.P_THRUST] = seg[kk, 2]
                        p_ph[0, kk, _pk.P_VE] = seg[kk, 2] / seg[kk, 3]
                        p_ph[0, kk, _pk.P_MEND] = m_end
                        p_ph[0, kk, _pk.P_DROP] = (m_end - seg[kk + 1, 1]) if kk + 1 < ns else 0.0
                    ve_last = seg[ns - 1, 2] / seg[ns - 1, 3]
                    p_tgt[0, _pk.T_RD] = cf[C_RT]
                    p_tgt[0, _pk.T_VD] = cf[C_VT]
                    p_tgt[0, _pk.T_GAM] = cf[C_GT]
                    p_tgt[0, _pk.T_IH] = 0.0
                    p_tgt[0, _pk.T_IH + 1] = 1.0
                    p_tgt[0, _pk.T_IH + 2] = 0.0
                    if three_d:
                        if _target_normal(X, Y, Z, VX, VY, VZ, cf[C_LAT], cf[C_AZ], cf[C_INCL], nrm3):
                            for cc in range(3):
                                p_tgt[0, _pk.T_IH + cc] = nrm3[cc]
                    for cc in range(_pk.NS):
                        p_st[0, cc] = 0.0
                    p_st[0, _pk.S_UOUT] = 1.0
                    peg_init = True
                    t_upd = -1e30
                # terminal rule: no update whose predicted time to go is shorter than the update period (the last
                # update has t_go in [peg_dt, 2 peg_dt)): an update with t_go -> 0 steers the thrust far off the
                # velocity for the last milliseconds (the linear-tangent law's lambda_dot grows as t_go shrinks), a
                # jump in the objective each time the cut-off crosses an update time (2.6 kg over 2e-3 deg of
                # theta_f at the bounded 0.6 x design, where the central-difference gradient then reads 3e4)
                if t - t_upd >= cf[C_PEGDT] - 1e-9 and (t_upd < -1e29 or p_st[0, _pk.S_TCUT] - t >= cf[C_PEGDT]):
                    p_r[0, 0] = X
                    p_r[0, 1] = Y
                    p_r[0, 2] = Z
                    p_v[0, 0] = VX
                    p_v[0, 1] = VY
                    p_v[0, 2] = VZ
                    p_m[0] = mp[0]
                    _pk.update_batch(t, p_r, p_v, p_m, p_as, p_dvs, False, p_act, p_tgt, p_ph, p_st, peg_cfg)
                    t_upd = t
                pstat = int(p_st[0, _pk.S_STATUS])
                tgo = p_st[0, _pk.S_TCUT] - t
                if pstat == _pk.ST_CUTOFF or tgo <= 0.0:
                    m_final = mp[0]
                    vres = p_st[0, _pk.S_VGOMAG]
                    status = 0
                    break
                if tgo <= dt:
                    dt = tgo
                    final = True
                # the top of the atmosphere table (pressure and density step to zero there) is a located event:
                # the step that crosses it ends at the crossing (the altitude's quadratic along the step, with the
                # last stage-0 acceleration: the crossing time a smooth function of the state), the latch
                # C_ATMOFF toggles there, and the next step ends where the uncut one would have (the grid, and PEG's
                # update times with it, unchanged). Without it the objective jumped wherever an RK stage crossed
                # the top (measured: 4e-3 kg for 1e-13 deg of theta_f, 176 s, the 15 Pa drag step)
                if top_rest > 0.0:
                    if top_rest < dt:
                        dt = top_rest
                        final = False
                    top_rest = 0.0
                rr0 = math.sqrt(X * X + Z * Z)
                dtop = rr0 - R - h_top
                above = cf[C_ATMOFF] > 0.5
                if above and dtop < -1.0:
                    cf[C_ATMOFF] = 0.0             # back below the top without a located crossing (falling)
                    above = False
                elif not above and dtop > 1.0:
                    cf[C_ATMOFF] = 1.0             # above it without one (a start or a phase-3 end above it)
                    above = True
                hd0 = (X * VX + Z * VZ) / rr0
                hdd0 = (VX * VX + VZ * VZ - hd0 * hd0) / rr0 + (X * kVX[0] + Z * kVZ[0]) / rr0
                tau = _top_crossing(dtop, hd0, hdd0, dt, above)
                if tau > 0.0:
                    top_rest = dt - tau if not final else 0.0
                    dt = tau
                    final = False
                    top_cut = True
            if dt <= 1e-9:
                dt = 1e-9
            # --- RK4
            cut_end = dt < (cf[C_DTL] if phase <= 2 else cf[C_DT]) - 1e-12      # this step ends at an event
            for e in range(nE):
                p1[e] = prop[e]
            for s in range(4):
                if s == 0:
                    ts = 0.0
                    Xs, Zs, VXs, VZs = X, Z, VX, VZ
                    Ys, VYs = Y, VY
                elif s == 3:
                    ts = dt
                    Xs = X + dt * kX[2]
                    Zs = Z + dt * kZ[2]
                    VXs = VX + dt * kVX[2]
                    VZs = VZ + dt * kVZ[2]
                    Ys = Y + dt * kY[2]
                    VYs = VY + dt * kVY[2]
                else:
                    ts = 0.5 * dt
                    Xs = X + ts * kX[s - 1]
                    Zs = Z + ts * kZ[s - 1]
                    VXs = VX + ts * kVX[s - 1]
                    VZs = VZ + ts * kVZ[s - 1]
                    Ys = Y + ts * kY[s - 1]
                    VYs = VY + ts * kVY[s - 1]
                for e in range(nE):
                    p1[e] = prop[e] - mdot_e[e] * ts
                    if mdot_e[e] > 0.0 and p1[e] < 1e-12 * mdot_e[e]:
                        p1[e] = 1e-12 * mdot_e[e]      # still burning at the step end (depletion boundary)
                if phase == 4:
                    _pk.steer_batch(t + ts, p_st, p_u)
                    nn = math.sqrt(p_u[0, 0] * p_u[0, 0] + p_u[0, 2] * p_u[0, 2])
                    steer[0] = p_u[0, 0] / nn
                    steer[1] = p_u[0, 2] / nn
                if phase == 3:
                    # the alpha command's rate differenced inside this step (C_ARH): forward from the first three
                    # stages, backward from the last (at the step's end, possibly a located event)
                    hs = min(ALPHA_RATE_DT_S, 0.25 * dt)
                    cf[C_ARH] = -hs if s == 3 else hs
                if phase == 3 and cf[C_P3ACC] > 0.5 and cf[C_P3RATE] > 0.5:
                    # the attitude law's acceleration at this stage (_law_accel): over the past LAW_ACCEL_DT_S,
                    # not before the last located event (the next one is not known yet)
                    eb = min(LAW_ACCEL_DT_S, t + ts - t_ev)
                    diag[D_LAWDD] = _law_accel(t + ts, Xs, Zs, VXs, VZs, p1, p2, mdot_e, eb, att, phase, flat, pr, cf, t_kick0, limc,
                                               cfgi, steer, mp_bp, mp_rows, mp_n, eg_el, eg_f, ae_mach, ae_alpha,
                                               ae_tab, ae_cd, ae_s, ae_n, atm_s, atm_tab, w_alt, w_tail, mp, Tg,
                                               on, col, diag)
                aX, aZ = _rhs(t + ts, Xs, Zs, VXs, VZs, p1, att, phase, flat, pr, cf, t_kick0, limc,
                              cfgi, steer, mp_bp, mp_rows, mp_n, eg_el, eg_f, ae_mach, ae_alpha, ae_tab,
                              ae_cd, ae_s, ae_n, atm_s, atm_tab, w_alt, w_tail, mp, Tg, on, col, diag)
                diag[D_LAWDD] = np.nan
                cf[C_ARH] = ALPHA_RATE_DT_S
                if s == 0 and phase == 3:
                    # maximum dynamic pressure passed (checked at step starts)
                    pass
                aY = 0.0
                if three_d:
                    # 3-D point mass: the thrust of the planar model (magnitude, and its small in-plane offset dth
                    # from the commanded direction left by the aerodynamic trim) turned onto PEG's 3-D direction U:
                    # aT (cos dth U + sin dth w), w the unit vector normal to U towards the in-plane normal of U's
                    # projection -- exactly the planar thrust when U lies in the pitch plane; the aerodynamic force
                    # kept in the pitch plane; inverse-square gravitation of the 3-D position
                    r2 = math.sqrt(Xs * Xs + Zs * Zs)
                    k2 = -mu / (r2 * r2 * r2)
                    aT = math.sqrt(diag[15] * diag[15] + diag[16] * diag[16])
                    u3 = math.sqrt(p_u[0, 0] * p_u[0, 0] + p_u[0, 1] * p_u[0, 1] + p_u[0, 2] * p_u[0, 2])
                    Ux = p_u[0, 0] / u3
                    Uy = p_u[0, 1] / u3
                    Uz = p_u[0, 2] / u3
                    dth = math.atan2(diag[16], diag[15]) - math.atan2(Uz, Ux)
                    w0x = -Uz
                    w0z = Ux
                    wu = w0x * Ux + w0z * Uz
                    wx = w0x - wu * Ux
                    wy = -wu * Uy
                    wz = w0z - wu * Uz
                    wn = math.sqrt(wx * wx + wy * wy + wz * wz)
                    cd = math.cos(dth)
                    sd = math.sin(dth) / wn if wn > 0.0 else 0.0
                    r3 = math.sqrt(Xs * Xs + Ys * Ys + Zs * Zs)
                    k3 = -mu / (r3 * r3 * r3)
                    gj3[0] = 0.0
                    gj3[1] = 0.0
                    gj3[2] = 0.0
                    if cf[C_J2] != 0.0:
                        _j2_accel(Xs, Ys, Zs, cf[C_LAT], cf[C_AZ], cf[C_J2], cf[C_AEQ], mu, gj3)
                    aX = aX - k2 * Xs - diag[15] + aT * (cd * Ux + sd * wx) + k3 * Xs + gj3[0]
                    aZ = aZ - k2 * Zs - diag[16] + aT * (cd * Uz + sd * wz) + k3 * Zs + gj3[2]
                    aY = aT * (cd * Uy + sd * wy) + k3 * Ys + gj3[1]
                kX[s] = VXs
                kZ[s] = VZs
                kVX[s] = aX
                kVZ[s] = aZ
                kY[s] = VYs
                kVY[s] = aY
                if s == 0:
                    g_rel0 = diag[8]
                if record and s == 0:
                    diag[17] = Y
                    diag[18] = VY
                    j = nrec[i]
                    if j < rec.shape[1]:
                        _store(rec, i, j, t, X, Z, flat, R, diag, phase, pr, 1.0 if limc >= 1 else 0.0)
                        nrec[i] = j + 1
            if phase == 1:
                # net vertical acceleration at the step start, for the tower-clearance cut of the next step
                if flat:
                    az_last = kVZ[0]
                else:
                    az_last = (X * kVX[0] + Z * kVZ[0]) / math.sqrt(X * X + Z * Z)
            X += dt / 6.0 * (kX[0] + 2 * kX[1] + 2 * kX[2] + kX[3])
            Z += dt / 6.0 * (kZ[0] + 2 * kZ[1] + 2 * kZ[2] + kZ[3])
            VX += dt / 6.0 * (kVX[0] + 2 * kVX[1] + 2 * kVX[2] + kVX[3])
            VZ += dt / 6.0 * (kVZ[0] + 2 * kVZ[1] + 2 * kVZ[2] + kVZ[3])
            if three_d:
                Y += dt / 6.0 * (kY[0] + 2 * kY[1] + 2 * kY[2] + kY[3])
                VY += dt / 6.0 * (kVY[0] + 2 * kVY[1] + 2 * kVY[2] + kVY[3])
            t += dt
            for e in range(nE):
                prop[e] -= mdot_e[e] * dt
                if mdot_e[e] > 0.0 and prop[e] <= 1e-9 * mdot_e[e] + 1e-9:
                    prop[e] = 0.0
                    if el_jett[e]:
                        att[e] = 0
                        if el_cfg[e] >= 0:
                            cfgi = el_cfg[e]
            if phase == 3 and g_rel0 > cf[C_GMAX]:
                # flyability: Earth-relative flight path past gamma_max (tilting back past the vertical) is
                # penalised, a smooth measure (integral of the squared excess [rad^2 s]) returned beside the mass
                pen += dt * (g_rel0 - cf[C_GMAX]) ** 2
            if phase == 3 and ev_qk > 0.0:
                q1, qd1 = _q_and_rate(t, X, Z, VX, VZ, prop, att, phase, flat, pr, cf, t_kick0, limc, cfgi, steer,
                                      mp_bp, mp_rows, mp_n, eg_el, eg_f, ae_mach, ae_alpha, ae_tab, ae_cd, ae_s, ae_n,
                                      atm_s, atm_tab, w_alt, w_tail, mp, Tg, on, col, diag)
                redo = False
                if ev_active:
                    f1 = q1 - ev_qk if ev_kind == 0 else qd1
                    ftol = 1e-11 * ev_qk if ev_kind == 0 else 1e-9 * ev_qk
                    if abs(f1) <= ftol or ev_it >= 60 or ev_hi - ev_lo <= 1e-13:
                        ev_active = False       # converged: the event is at the end of this step
                        if ev_kind == 0 and pr[P_SHAPE] == SHAPE_BUCKET and limc == 0:
                            limc = 1            # Q-alpha limiting begins
                        elif ev_kind == 1:
                            limc = 2            # maximum Q passed (bucket: alpha_1 -> alpha_2)
                    else:
                        if (f1 > 0.0) == (ev_fhi > 0.0):
                            ev_hi = dt
                            ev_fhi = f1
                            if ev_side == 1:
                                ev_flo *= 0.5
                            ev_side = 1
                        else:
                            ev_lo = dt
                            ev_flo = f1
                            if ev_side == -1:
                                ev_fhi *= 0.5
                            ev_side = -1
                        redo = True
                else:
                    # which event falls inside the step (the earlier one by linear interpolation)
                    fa0 = ev_q0 - ev_qk
                    fa1 = q1 - ev_qk
                    cross_a = abs(fa0) > 1e-9 * ev_qk and (fa0 > 0.0) != (fa1 > 0.0)
                    cross_b = (pr[P_SHAPE] == SHAPE_BUCKET and limc == 1 and ev_qd0 > 1e-9 * ev_qk
                               and qd1 <= 0.0)
                    if cross_a and cross_b:
                        if fa0 / (fa0 - fa1) <= ev_qd0 / (ev_qd0 - qd1):
                            cross_b = False
                        else:
                            cross_a = False
                    if cross_a or cross_b:
                        ev_active = True        # bracket [0, dt]
                        ev_kind = 0 if cross_a else 1
                        ev_lo = 0.0
                        ev_flo = fa0 if cross_a else ev_qd0
                        ev_hi = dt
                        ev_fhi = fa1 if cross_a else qd1
                        ev_side = 0
                        ev_it = 0
                        redo = True
                if redo:
                    ev_it += 1
                    ev_dt = ev_lo - ev_flo * (ev_hi - ev_lo) / (ev_fhi - ev_flo)
                    if not (ev_lo < ev_dt < ev_hi):
                        ev_dt = 0.5 * (ev_lo + ev_hi)
                    t = sv[0]
                    X = sv[1]
                    Z = sv[2]
                    VX = sv[3]
                    VZ = sv[4]
                    for e in range(nE):
                        prop[e] = sv_prop[e]
                        att[e] = sv_att[e]
                    cfgi = sv_cfgi
                    pen = sv_pen
                    if record:
                        nrec[i] = sv_rec
                    continue
            if cut_end:
                t_ev = t                   # the step accepted ended at an event
            if top_cut:
                top_cut = False
                cf[C_ATMOFF] = 0.0 if cf[C_ATMOFF] > 0.5 else 1.0     # the located crossing of the top
            if not (math.isfinite(X) and math.isfinite(Z) and math.isfinite(VX) and math.isfinite(VZ)):
                status = 4
                break
            if flat:
                h = Z - R
            else:
                h = math.sqrt(X * X + Z * Z) - R
            if phase == 1:
                if h >= cf[C_HTOWER] - 1e-6:
                    phase = 2
                    t_kick0 = t
                    if solving:
                        ks_t = t
                        ks_X = X
                        ks_Z = Z
                        ks_VX = VX
                        ks_VZ = VZ
                        for e in range(nE):
                            ks_prop[e] = prop[e]
                            ks_att[e] = att[e]
                        ks_cfgi = cfgi
                        ks_rec = nrec[i] if record else 0
                        for cc in range(8):
                            ks[cc] = 0.0
                elif h < -1.0 and t > 5.0:
                    status = 3
                    break
            elif h < -1.0:
                status = 3
                break
            if final:
                _mass(prop, att, mp_bp, mp_rows, mp_n, mp)
                m_final = mp[0]
                status = 0
                break
        if status == 0:
            # Inserted: cut-off is at the time predicted by the last PEG update (t_go 1-2 update periods before
            # it), which leaves a speed error of its prediction (0.01 m/s here; where the last update moves from one
            # update time to the next it changes by that much). The speed left to (or past) the target, converted by
            # the rocket equation with the last burn's exhaust speed (dm = -m dV / v_e), makes the on-orbit mass
            # first-order insensitive to where the cut-off falls: the mass of a vehicle cut off at the target speed
            vres = cf[C_VT] - math.sqrt(VX * VX + VY * VY + VZ * VZ)
            m_final = m_final * math.exp(-vres / ve_last)
        if status != 0:
            # Not inserted: an "equivalent on-orbit mass" that ranks every failure below every insertion and
            # still improves as the end state gets closer to the target: the dry mass (all propellant removed)
            # times exp(-dv / ve), dv = PEG velocity to go if it had a solution, else the velocity difference to
            # the target plus the speed equivalent of the missing potential energy.
            for e in range(nE):
                p1[e] = 0.0
            _mass(p1, att, mp_bp, mp_rows, mp_n, mp)
            m_dry = mp[0]
            if status == 2 and peg_init:
                dv = p_st[0, _pk.S_VGOMAG]
            else:
                rr = math.sqrt(X * X + Z * Z) if not flat else Z
                vx_ = VX
                vz_ = VZ
                if flat:
                    vx_ = VX + omn * Z
                de = 2.0 * mu * (1.0 / rr - 1.0 / cf[C_RT])
                dv = abs(cf[C_VT] - math.sqrt(vx_ * vx_ + vz_ * vz_)) + (math.sqrt(de) if de > 0.0 else 0.0)
            if not math.isfinite(dv):
                dv = 2.0 * cf[C_VT]
            vres = dv
            m_final = m_dry * math.exp(-dv / ve_last)
        if record:
            j = nrec[i]
            if j < rec.shape[1]:
                diag[7] = m_final
                _store(rec, i, j, t, X, Z, flat, R, diag, phase, pr, 1.0 if limc >= 1 else 0.0)
                nrec[i] = j + 1
        out[i, 0] = m_final
        out[i, 1] = status
        out[i, 2] = t
        out[i, 3] = vres
        out[i, 4] = pr[P_TKICK]
        out[i, 5] = pen
        out[i, 6] = q_end


@njit(**JIT)
def _store(rec, i, j, t, X, Z, flat, R, diag, phase, pr, lim):
    if flat:
        dr = X
    else:
        dr = R * math.atan2(X, Z)
    rec[i, j, 0] = t
    rec[i, j, 1] = dr
    rec[i, j, 2] = diag[6]
    rec[i, j, 3] = diag[9]
    rec[i, j, 4] = diag[8]
    rec[i, j, 5] = diag[1]
    rec[i, j, 6] = diag[0]
    rec[i, j, 7] = diag[2]
    rec[i, j, 8] = diag[3]
    rec[i, j, 9] = diag[4]
    rec[i, j, 10] = diag[7]
    rec[i, j, 11] = phase
    rec[i, j, 12] = diag[5]
    rec[i, j, 13] = diag[3] * abs(diag[0])
    rec[i, j, 14] = diag[12]
    rec[i, j, 15] = diag[13] if phase == 3 else 0.0
    rec[i, j, 16] = lim
    rec[i, j, 17] = diag[14]
    rec[i, j, 18] = diag[17]
    rec[i, j, 19] = diag[18]


# ============================================================================= Python API
@dataclass(frozen=True)
class LaunchSite:
    """Launch site and direction: geodetic latitude [rad], launch azimuth [rad, clockwise from north]."""
    lat_rad: float
    azimuth_rad: float

    def __post_init__(self):
        check_range("LaunchSite.lat_rad", self.lat_rad, -math.pi / 2, math.pi / 2)
        check_range("LaunchSite.azimuth_rad", self.azimuth_rad, -2 * math.pi, 2 * math.pi)


@dataclass(frozen=True)
class InsertionTarget:
    """PEG insertion conditions: altitude above the model sphere [m], inertial speed [m/s], inertial flight path
    angle [rad] (0: horizontal)."""
    alt_m: float
    speed_m_s: float
    gamma_rad: float = 0.0

    def __post_init__(self):
        check_range("InsertionTarget.alt_m", self.alt_m, 50e3, 2000e3)
        check_range("InsertionTarget.speed_m_s", self.speed_m_s, 5000.0, 12000.0)
        check_range("InsertionTarget.gamma_rad", self.gamma_rad, -0.2, 0.2)


@dataclass(frozen=True)
class PlanarState:
    """Start state of a predictive run (lift-off or later in flight, e.g. the navigated state for re-planning).

    t_s: mission time [s]; downrange_m: distance along the surface from the launch site [m]; alt_m [m];
    v_horizontal_m_s / v_vertical_m_s: Earth-relative velocity along the local downrange horizontal and the local
    vertical [m/s]; prop_kg (E,) propellant per mass element [kg]; attached (E,) bools; phase 1..4;
    limiting_started: Q-alpha limiting has begun (phase 3 bucket logic); t_kick_start_s: start of the
    kick (needed only when starting inside phase 2).
    """
    t_s: float
    downrange_m: float
    alt_m: float
    v_horizontal_m_s: float
    v_vertical_m_s: float
    prop_kg: tuple
    attached: tuple
    phase: int = 1
    limiting_started: bool = False
    t_kick_start_s: float = 0.0

    def __post_init__(self):
        for nm in ("t_s", "downrange_m", "alt_m", "v_horizontal_m_s", "v_vertical_m_s", "t_kick_start_s"):
            check_range(f"PlanarState.{nm}", getattr(self, nm))
        if int(self.phase) not in (1, 2, 3, 4):
            raise InputError("PlanarState.phase", self.phase, "1, 2, 3 or 4")
        object.__setattr__(self, "prop_kg", tuple(float(p) for p in self.prop_kg))
        object.__setattr__(self, "attached", tuple(bool(a) for a in self.attached))


@dataclass(frozen=True)
class PredictiveResult:
    """on_orbit_mass_kg (N,), status (N,) (STATUS_NAMES), t_final_s (N,), v_residual_m_s (N,) (inserted: the
    target speed less the cut-off speed [m/s], by which on_orbit_mass_kg is corrected; not inserted: the velocity
    to go of the equivalent mass), t_kick_s (N,) the
    kick duration flown (solved for rows given t_kick_s <= 0, see ``profile_rows``); flight_path_excess (N,)
    [rad^2 s]: integral over phase 3 of the squared excess of the Earth-relative flight-path angle over the model's
    ``gamma_max_rad`` (0 for a trajectory that never tilts back past it; the design's flyability constraint);
    q_end_Pa (N,): dynamic pressure at the end of phase 3 (PEG engagement) [Pa];
    with record=True: rec (N, K, NREC) channels REC_NAMES and n_rec (N,)."""
    on_orbit_mass_kg: np.ndarray
    status: np.ndarray
    t_final_s: np.ndarray
    v_residual_m_s: np.ndarray
    rec: np.ndarray | None = None
    n_rec: np.ndarray | None = None
    t_kick_s: np.ndarray | None = None
    flight_path_excess: np.ndarray | None = None
    q_end_Pa: np.ndarray | None = None

    def trajectory(self, i: int = 0) -> dict:
        """Recorded time histories of run i as 1-D arrays keyed by REC_NAMES (SI, rad)."""
        if self.rec is None:
            raise InputError("record", False, "True (run with record=True to get trajectories)")
        k = int(self.n_rec[i])
        return {nm: self.rec[i, :k, j].copy() for j, nm in enumerate(REC_NAMES)}


def profile_rows(theta_f_rad, alpha1_rad, alpha2_rad, qalpha_limit_Pa_rad, *, t_kick_s=8.0,
                 shape="bucket", alpha_max_rad=math.radians(20.0)) -> np.ndarray:
    """Kernel parameter rows (N, 7) from trajectory-shape parameters (broadcast over N).

    t_kick_s > 0: the kick (pitch-over) duration [s]; <= 0: solved per row so that the pitch-over ends at the
    profile's angle of attack (bucket: alpha_1; new alpha: the Q-alpha-limited alpha), the thesis' one-dimensional
    search (p. 47), with -t_kick_s as the first guess (0: KICK_GUESS_S). Runs starting in phase 2 need t_kick_s > 0.
    """
    if shape not in ("bucket", "new_alpha"):
        raise InputError("shape", shape, "'bucket' or 'new_alpha'")
    b = np.broadcast_arrays(np.atleast_1d(np.asarray(theta_f_rad, float)), np.asarray(alpha1_rad, float),
                            np.asarray(alpha2_rad, float), np.asarray(qalpha_limit_Pa_rad, float),
                            np.asarray(t_kick_s, float), np.asarray(alpha_max_rad, float))
    n = b[0].shape[0]
    rows = np.empty((n, N_PARAM))
    rows[:, P_THETA_F] = b[0]
    rows[:, P_ALPHA1] = b[1]
    rows[:, P_ALPHA2] = b[2]
    rows[:, P_QALIM] = b[3]
    rows[:, P_TKICK] = b[4]
    rows[:, P_SHAPE] = SHAPE_BUCKET if shape == "bucket" else SHAPE_NEW_ALPHA
    rows[:, P_AMAX] = b[5]
    return rows


def _pack_vehicle(vehicle):
    els = vehicle.elements
    nE = len(els)
    kmax = max(e.prop_kg.size for e in els)
    mp_bp = np.zeros((nE, kmax))
    mp_rows = np.zeros((nE, kmax, 4))
    mp_n = np.zeros(nE, np.int64)
    el_jett = np.zeros(nE, np.int64)
    el_cfg = np.full(nE, -1, np.int64)
    for e, el in enumerate(els):
        k = el.prop_kg.size
        mp_n[e] = k
        mp_bp[e, :k] = el.prop_kg
        mp_rows[e, :k] = el.props[:, [0, 1, 3, 5]]       # m, Sx, Sz, Jyy (about the datum)
        el_jett[e] = int(el.jettison_on_depletion)
        el_cfg[e] = int(el.aero_config_after_jettison)
    gs = vehicle.engine_groups
    if not gs:
        raise InputError(f"vehicle '{vehicle.name}'.engine_groups", 0, ">= 1 engine group")
    eg_el = np.array([g.element for g in gs], np.int64)
    eg_f = np.array([[g.n_engines * g.thrust_vac_N, g.n_engines * g.mdot_kg_s, g.n_engines * g.exit_area_m2,
                      g.position_m[0], g.position_m[2], g.cant_pitch_rad, g.gimbal_limit_rad] for g in gs], float)
    cs = vehicle.aero_configs
    if not cs:
        raise InputError(f"vehicle '{vehicle.name}'.aero_configs", 0, ">= 1 aerodynamic configuration")
    ae_mach, ae_alpha, ae_tab, ae_cd, ae_s, ae_n = pack_aero(cs)    # the 6DOF kernel's packing (ae_s columns there)
    return (mp_bp, mp_rows, mp_n, el_jett, el_cfg, eg_el, eg_f, ae_mach, ae_alpha, ae_tab, ae_cd, ae_s, ae_n)


def _pack_atmosphere(atmosphere, dh=50.0):
    tab = atmosphere.table(dh)
    atm_s = np.array([tab.h0_m, tab.dh_m, tab.x_top_m, tab.n, 0.0 if math.isinf(tab.r0_m) else 1.0 / tab.r0_m])
    atm_tab = np.vstack([tab.T, np.log(tab.p), np.log(tab.rho), tab.a]).astype(float)
    return atm_s, atm_tab


def _pack_wind(wind, azimuth_rad):
    """(alt (n,), tailwind along the launch azimuth (n,)) from a WindModel (None: no wind)."""
    if wind is None:
        return np.zeros(1), np.zeros(1)
    tab = wind.table()
    tail = tab.north_m_s * math.cos(azimuth_rad) + tab.east_m_s * math.sin(azimuth_rad)
    return np.asarray(tab.alt_m, float).copy(), np.asarray(tail, float).copy()


class PredictiveModel:
    """The reduced-order predictive simulation for one vehicle, environment and mission (module docstring).

    vehicle:     flightsim.vehicle.VehicleModel (the same object the 6DOF flies)
    earth:       object with mu [m^3/s^2], a [m] (radius used for the sphere), f, omega [rad/s]
                 (flightsim.earth.Earth); the local radius at the site latitude is used
    atmosphere:  object with table(dh) -> flightsim.atmosphere.AtmosphereTable (US76, TabulatedAtmosphere)
    wind:        None or a flightsim.wind model with table() -> WindTable (its scale already applied)
    site:        LaunchSite; target: InsertionTarget
    dt:          integration step [s] in phases 3-4, 0.1 to 1.0 (values down to 0.01 allowed for studies)
    dt_launch:   step [s] in phases 1-2 (default 0.1)
    earth_model: 'round' (default) or 'flat' (the thesis' phases 1-3)
    h_tower_m:   end of the vertical rise [m] (400 ft); t_peg_s: start of phase 4 [s]
    peg_dt_s:    PEG update interval [s] in phase 4 (steering evaluated at every RK4 stage between updates)
    attitude_reference: 'thrust' (default, as gnc.fsw.atmospheric_phases): the 90 deg of the vertical rise and the kick are
                 the attitude of the trimmed thrust resultant (body axis = that + its offset eps_T); 'body': the body
                 x axis itself (the vehicle then drifts downrange in the 'vertical' rise)
    exo_pointing: phase 4: 'thrust' (default) points the thrust resultant along PEG's direction; 'body' points the
                 body x axis along it (what gnc.fsw.atmospheric_phases does today: the thrust is then off by eps_T, 5-9 deg)
    phase4_plane: 'pitch' (default): the orbit plane is the pitch plane, the cross-plane Earth-rotation velocity is
                 carried along (gravity relief, in-plane insertion speed sqrt(V^2 - u^2)); 'state': from the start
                 of phase 4 the plane of the inertial state (cross velocity folded in; full insertion speed), what a
                 PEG targeting the plane of its initial state flies; 'target': phase 4 in 3-D (thrust along PEG's
                 3-D direction, the cross-plane Earth-rotation velocity as the initial cross velocity) to the plane
                 of ``inclination_rad`` through the position at the start of phase 4, what gnc.fsw.full_ascent's PegPhase4
                 flies (the plane change is then paid for, as in the 6DOF; requires exo_pointing='thrust'); this
                 3-D phase 4 includes the J2 term of ``earth`` (attribute ``J2``, equatorial radius ``a``), the
                 rest of the model does not
    inclination_rad: target inclination for phase4_plane='target' [rad]; None: from the inertial azimuth of the
                 insertion speed at the site (cos i = cos(lat) sin(az_I), as vehicles.loader.Mission)
    radius_m:    radius [m] of the model's sphere (ground, zero altitude, the launch site); None: the geocentric
                 radius of ``earth`` at the site latitude, ``a (1 - f sin^2 lat)``. The insertion radius is
                 ``radius_m + target.alt_m``. For a like-for-like check against the 6DOF on an ellipsoid, pass the
                 site's geocentric radius (and the target altitude above it): on a sphere of the equatorial radius
                 the launch site is ~6.6 km too high at 34.6 deg latitude (about +1 % of on-orbit mass)
    peg_settings: gnc.guidance.peg.PegSettings (default: this Earth's mu, 2 passes per update, no tolerance stop)
    sep_window_s, alpha_sep_rad: the flight software's cap of the phase-3 angle of attack around booster
                 separation (``AtmosphericGuidanceConfig.sep_window_s`` / ``alpha_sep``): |alpha| <= alpha_sep for
                 start <= t <= end; () none (the step is cut at the window's start, a known time)
    kick_blend_s, sep_blend_s: the flight software's blends of the kick end and of the separation cap's entry
                 [s] (None, the default: ``AtmosphericGuidanceConfig.kick_blend_s`` / ``sep_blend_s``'s defaults,
                 4 s / 10 s, the flight software's tracking set; 0: the steps of the old law, ``STEP_LAW``):
                 phase 3 starts holding the kick's end attitude and moves to the alpha law with the weight
                 ``gnc.guidance.atmospheric.blend_weight_s``; the cap is blended in over sep_blend_s before the window
    geocentre_offset_rad: the angle [rad] of the site's geocentric radial from its plumb line, towards the equator
                 (None: from ``earth.f``, ``lat - atan((1 - f)^2 tan lat)``; a sphere standing in for an ellipsoid,
                 as ``runs.wiring.design.build_model(like_for_like=True)``'s, passes the ellipsoid's, 0.180 deg for
                 WGS-84 at 34.6 deg). Phases 1-3 fly the frame whose vertical at the site is the plumb line; phase 4
                 (vacuum, gravitation with J2 about the Earth's centre) flies about the geocentre, which lies
                 ``radius_m`` from the site along the geocentric radial: the state is moved there when phase 4
                 begins (position only; ``planar_state_from_inertial`` maps phase-4 states the same way)
    phase3_rate: True (default): the phase-3 moment balance includes the attitude's rate and acceleration, as
                 the 6DOF flies them: the pitch damping (Cmq) of the body rate d(gamma_air + alpha_cmd)/dt (blended
                 at the kick end) and J_yy theta'' of the kick-end blend (w'' (law - hold) + 2 w' d(law)/dt, the
                 flight software's cmd.a_ff); False: the former balance (no rate, no acceleration in phase 3)
    phase3_accel: False (this class's default; ``runs.wiring.design.build_model``, the model of ``flightsim design``
                 and of the re-planner, defaults to True since session 12): outside the kick-end blend the balance
                 has no J_yy theta''. True: also the law's own acceleration d^2(gamma_air + alpha_cmd)/dt^2
                 (``_law_accel``: a backward difference of the law's rate over the past 1 s, never across a located
                 event; the gravity turn's -0.014 to -0.018 deg/s^2 at 20-25 s, the Q-alpha limit's transients),
                 with the wind's and the density's altitude gradients smoothed in the law's rate (no jumps at the
                 tables' nodes), the law's rate differenced inside the RK step and the law flown on the step's
                 branch (``_alpha_cmd``, C_QBR). At the command's session-10 design (89.3985 / 6.4055 / 4.0694 deg)
                 the prediction falls from 157,204 to 156,891 kg (the 6DOF with session 12's pitch trim on the
                 rate damping 156,879 kg: +0.008 %; before the trim 156,760 kg); the command's session-12 design
                 89.3935 / 6.3711 / 4.0978 deg: 157,291 kg, 6DOF 157,280 kg (+0.007 %; 157,175 kg before the
                 trim), converged (tests/test_design_smooth.py). Session 11 had it off by default: its objective kinked
                 (0.4-2.9 kg third differences at 2e-4 deg) where the law's acceleration, read over the second after
                 the Q-alpha clip's located start, took its Taylor-extrapolated back point onto the other branch,
                 and where the RK stages switched that branch on their own predicted Q.
    """

    def __init__(self, vehicle, *, earth, atmosphere, wind=None, site: LaunchSite, target: InsertionTarget,
                 dt: float = 1.0, dt_launch: float = 0.1, earth_model: str = "round",
                 h_tower_m: float = 400.0 * FT, t_peg_s: float = 120.0, t_max_s: float = 2000.0,
                 peg_dt_s: float = 1.0, peg_settings=None, attitude_reference: str = "thrust",
                 exo_pointing: str = "thrust", phase4_plane: str = "pitch", radius_m: float | None = None,
                 inclination_rad: float | None = None, gamma_max_rad: float = 0.5 * math.pi,
                 sep_window_s: tuple = (), alpha_sep_rad: float = 1.0 * math.pi / 180.0,
                 kick_blend_s: float | None = None, sep_blend_s: float | None = None, phase3_rate: bool = True,
                 geocentre_offset_rad: float | None = None, phase3_accel: bool = False):
        self.phase3_accel = bool(phase3_accel)
        check_range("dt", dt, 0.01, 1.0)
        _gdef = _ga.AtmosphericGuidanceConfig      # the flight software's defaults (one source)
        kick_blend_s = _gdef.kick_blend_s if kick_blend_s is None else kick_blend_s
        sep_blend_s = _gdef.sep_blend_s if sep_blend_s is None else sep_blend_s
        self.kick_blend_s = check_range("kick_blend_s", kick_blend_s, 0.0, 60.0)
        self.sep_blend_s = check_range("sep_blend_s", sep_blend_s, 0.0, 60.0)
        self.phase3_rate = bool(phase3_rate)
        if sep_window_s:
            if len(sep_window_s) != 2 or not sep_window_s[0] < sep_window_s[1]:
                raise InputError("sep_window_s", sep_window_s, "() or (start, end) [s] with start < end")
        check_range("alpha_sep_rad", alpha_sep_rad, 0.0, 0.5 * math.pi)
        self.sep_window_s = tuple(float(v) for v in sep_window_s)
        self.alpha_sep_rad = float(alpha_sep_rad)
        check_range("gamma_max_rad", gamma_max_rad, 0.0, math.pi)
        self.gamma_max_rad = float(gamma_max_rad)
        check_range("dt_launch", dt_launch, 0.001, 1.0)
        if attitude_reference not in ("thrust", "body"):
            raise InputError("attitude_reference", attitude_reference, "'thrust' or 'body'")
        self.attitude_reference = attitude_reference
        if exo_pointing not in ("thrust", "body"):
            raise InputError("exo_pointing", exo_pointing, "'thrust' or 'body'")
        self.exo_pointing = exo_pointing
        if phase4_plane not in ("pitch", "state", "target"):
            raise InputError("phase4_plane", phase4_plane, "'pitch', 'state' or 'target'")
        if phase4_plane == "target" and exo_pointing != "thrust":
            raise InputError("exo_pointing", exo_pointing, "'thrust' with phase4_plane='target'")
        self.phase4_plane = phase4_plane
        if earth_model not in ("round", "flat"):
            raise InputError("earth_model", earth_model, "'round' or 'flat'")
        check_range("h_tower_m", h_tower_m, 0.0, 5000.0)
        check_range("t_peg_s", t_peg_s, 10.0, 1000.0)
        self.vehicle = vehicle
        self.earth = earth
        self.atmosphere = atmosphere
        self.site = site
        self.target = target
        self.dt = float(dt)
        self.dt_launch = float(dt_launch)
        self.earth_model = earth_model
        self.h_tower_m = float(h_tower_m)
        self.t_peg_s = float(t_peg_s)
        self.peg_dt_s = float(peg_dt_s)
        self._veh = _pack_vehicle(vehicle)
        self._atm = _pack_atmosphere(atmosphere)
        self.wind = wind
        self._wind = _pack_wind(wind, site.azimuth_rad)
        lat = site.lat_rad
        f = float(getattr(earth, "f", 0.0))
        # geocentric radius of the ellipsoid at the site latitude (sphere: a)
        self.radius_m = float(earth.a) * (1.0 - f * math.sin(lat) ** 2)
        if radius_m is not None:
            self.radius_m = check_range("radius_m", radius_m, 0.5 * float(earth.a), 1.5 * float(earth.a))
        self.omega_plane = float(earth.omega) * math.cos(lat) * math.sin(site.azimuth_rad)
        R = self.radius_m
        # the Earth-rotation velocity across the pitch plane is kept by the vehicle (no out-of-plane thrust):
        # the in-plane insertion speed is reduced to sqrt(V^2 - u^2), and u^2/r relieves gravity on the way
        self.u_cross = float(earth.omega) * R * math.cos(lat) * math.cos(site.azimuth_rad)
        v_in = math.sqrt(max(target.speed_m_s ** 2 - self.u_cross ** 2, 1.0))
        if inclination_rad is None:
            # the plane of the insertion velocity when the Earth-relative velocity points along the launch
            # azimuth (vehicles.loader.Mission.inclination_rad): cos i = cos(lat) sin(az_I)
            ue = float(earth.omega) * R * math.cos(lat)
            b = site.azimuth_rad
            vr = -ue * math.sin(b) + math.sqrt(max(target.speed_m_s ** 2 - (ue * math.cos(b)) ** 2, 1.0))
            az_i = math.atan2(vr * math.sin(b) + ue, vr * math.cos(b))
            inclination_rad = math.acos(max(-1.0, min(1.0, math.cos(lat) * math.sin(az_i))))
        self.inclination_rad = check_range("inclination_rad", inclination_rad, 0.0, math.pi)
        # the angle of the site's geocentric radial from its plumb line (geodetic normal), towards the equator:
        # lat - atan((1 - f)^2 tan lat) of the earth's flattening (0.180 deg at 34.6 deg on WGS-84; 0 on a sphere)
        dev = lat - math.atan((1.0 - f) ** 2 * math.tan(lat)) if geocentre_offset_rad is None \
            else check_range("geocentre_offset_rad", geocentre_offset_rad, -0.01, 0.01)
        self.geocentre_offset_rad = float(dev)
        self._cfg = np.array([earth.mu, R, self.omega_plane, 1.0 if earth_model == "flat" else 0.0,
                              self.h_tower_m, self.t_peg_s, self.dt, self.dt_launch, R + target.alt_m,
                              v_in, target.gamma_rad, float(t_max_s), float(peg_dt_s),
                              1.0 if attitude_reference == "thrust" else 0.0, self.u_cross,
                              0.0 if exo_pointing == "thrust" else 1.0,
                              {"pitch": 0.0, "state": 1.0, "target": 2.0}[phase4_plane], target.speed_m_s,
                              lat, site.azimuth_rad, self.inclination_rad,
                              float(getattr(earth, "J2", 0.0)) if phase4_plane == "target" else 0.0,
                              float(earth.a), float(gamma_max_rad),
                              self.sep_window_s[0] if self.sep_window_s else math.inf,
                              self.sep_window_s[1] if self.sep_window_s else -math.inf, self.alpha_sep_rad,
                              0.0, self.kick_blend_s, self.sep_blend_s, 1.0 if phase3_rate else 0.0,
                              R * math.sin(dev) * math.cos(site.azimuth_rad), R * (1.0 - math.cos(dev)),
                              1.0 if self.phase3_accel else 0.0, 0.0, ALPHA_RATE_DT_S, -1.0])
        from gnc.guidance.peg import PegSettings
        # a fixed number of predictor-corrector passes per update (tolerances 0): a tolerance-based stop would
        # make the steering, hence the on-orbit mass, jump between parameter sets that differ by a difference step
        # and no terminal count-down (freeze 0): cut-off is the predicted cut-off time inside the last step
        self.peg_settings = peg_settings or PegSettings(mu=float(earth.mu), freeze_tgo_s=0.0, tol_rel=0.0,
                                                        tol_abs_m_s=0.0, max_iter_update=2)
        self._peg_cfg = self.peg_settings.as_row()
        self.evaluations = 0

    # -- convenience
    def with_wind(self, wind) -> "PredictiveModel":
        """Same model with another wind (e.g. the winds measured so far, for in-flight re-planning)."""
        new = object.__new__(PredictiveModel)
        new.__dict__.update(self.__dict__)
        new.wind = wind
        new._wind = _pack_wind(wind, self.site.azimuth_rad)
        new.evaluations = 0
        return new

    def with_thrust_scale(self, k: float) -> "PredictiveModel":
        """Same model with every engine's vacuum thrust times k at the nominal mass flow (a thrust dispersion as the
        6DOF flies it: ``flightsim.deltas.run_parameters`` multiplier ``thrust``, T = k n T_vac - p A_exit)."""
        check_range("thrust scale k", k, 0.5, 1.5)
        new = object.__new__(PredictiveModel)
        new.__dict__.update(self.__dict__)
        veh = list(self._veh)
        eg_f = veh[6].copy()
        eg_f[:, 0] *= k
        veh[6] = eg_f
        new._veh = tuple(veh)
        new.evaluations = 0
        return new

    def with_step(self, dt: float) -> "PredictiveModel":
        check_range("dt", dt, 0.01, 1.0)
        new = object.__new__(PredictiveModel)
        new.__dict__.update(self.__dict__)
        new.dt = float(dt)
        new._cfg = self._cfg.copy()
        new._cfg[C_DT] = dt
        new.evaluations = 0
        return new

    def liftoff_state(self) -> PlanarState:
        els = self.vehicle.elements
        return PlanarState(0.0, 0.0, 0.0, 0.0, 0.0, tuple(e.prop_initial_kg for e in els),
                           tuple(True for _ in els), phase=1)

    def _init_arrays(self, states, n):
        nE = len(self.vehicle.elements)
        if states is None:
            states = self.liftoff_state()
        if isinstance(states, PlanarState):
            states = [states] * n
        if len(states) != n:
            raise InputError("state", len(states), f"one PlanarState or {n} (one per parameter row)")
        init = np.zeros((n, 9))
        prop = np.zeros((n, nE))
        att = np.zeros((n, nE), np.int64)
        R = self.radius_m
        flat = self.earth_model == "flat"
        for i, s in enumerate(states):
            if len(s.prop_kg) != nE or len(s.attached) != nE:
                raise InputError("PlanarState.prop_kg", len(s.prop_kg), f"{nE} values (one per mass element)")
            if s.phase == 4 or not flat:
                ph = s.downrange_m / R
                rr = R + s.alt_m
                X, Z = rr * math.sin(ph), rr * math.cos(ph)
                VX = s.v_horizontal_m_s * math.cos(ph) + s.v_vertical_m_s * math.sin(ph) + self.omega_plane * Z
                VZ = -s.v_horizontal_m_s * math.sin(ph) + s.v_vertical_m_s * math.cos(ph) - self.omega_plane * X
                fl = 0.0
            else:
                X, Z, VX, VZ, fl = s.downrange_m, R + s.alt_m, s.v_horizontal_m_s, s.v_vertical_m_s, 1.0
            init[i] = [s.t_s, X, Z, VX, VZ, s.phase, float(s.limiting_started), fl, s.t_kick_start_s]
            prop[i] = s.prop_kg
            att[i] = s.attached
        return init, prop, att

    def run(self, rows, state=None, *, record: bool = False, max_records: int = 4000) -> PredictiveResult:
        """Evaluate N parameter rows (``profile_rows``) in one compiled call.

        state: None (lift-off), one PlanarState for all rows, or a list of N states.
        """
        rows = np.ascontiguousarray(np.atleast_2d(np.asarray(rows, float)))
        if rows.shape[1] != N_PARAM:
            raise InputError("rows.shape", rows.shape, f"(N, {N_PARAM}) from profile_rows()")
        n = rows.shape[0]
        init, prop, att = self._init_arrays(state, n)
        bad = (init[:, 5] == 2) & (rows[:, P_TKICK] <= 0.0)
        if np.any(bad):
            raise InputError("t_kick_s", float(rows[np.argmax(bad), P_TKICK]),
                             "> 0 for a run that starts inside the kick (phase 2): the search needs the tower state")
        out = np.zeros((n, 7))
        K = max_records if record else 1
        rec = np.zeros((n if record else 1, K, NREC))
        nrec = np.zeros(n if record else 1, np.int64)
        simulate_batch(rows, init, prop, att, self._cfg, *self._veh, *self._atm, *self._wind, self._peg_cfg,
                       record, rec, nrec, out)
        self.evaluations += n
        return PredictiveResult(out[:, 0].copy(), out[:, 1].astype(int), out[:, 2].copy(), out[:, 3].copy(),
                                rec if record else None, nrec if record else None, out[:, 4].copy(),
                                out[:, 5].copy(), out[:, 6].copy())

    def on_orbit_mass(self, rows, state=None) -> np.ndarray:
        """(N,) predicted on-orbit mass [kg] for N parameter rows (the optimiser's batch objective)."""
        return self.run(rows, state).on_orbit_mass_kg


def planar_state_from_inertial(t_s: float, r_I, v_I, r0_I, azimuth_rad: float, lat_rad: float, omega_rad_s: float,
                               radius_m: float, prop_kg, attached, *, alt_m: float | None = None, phase: int = 3,
                               limiting_started: bool = False, t_kick_start_s: float = 0.0) -> PlanarState:
    """A PlanarState from a navigated (or true) inertial state, for re-planning from any point in flight.

    r_I, v_I: position [m] and velocity [m/s] in the inertial frame whose z axis is the Earth's rotation axis
    (ECI); r0_I: the launch site's ECI position at t = 0; azimuth_rad: launch azimuth (the pitch plane);
    lat_rad: the site's geodetic latitude; radius_m: the model's sphere radius (``PredictiveModel.radius_m``).

    The model's frame is placed as it is defined at lift-off: its vertical at the site is the site's plumb line,
    the geodetic normal ``n0`` (the model's gravity, gravitation plus the Earth rotation's centrifugal part, is
    along its own vertical; on WGS-84 with J2 and rotation the real effective gravity is along the geodetic
    normal to 1e-4 deg, while the geocentric radial is 0.18 deg off it at 34.6 deg latitude). The map is rigid:
    the site at (0, radius_m), the model's vertical axis along ``n0``, its downrange axis along the launch
    direction ``d0`` (horizontal of ``n0`` at the azimuth), the pitch plane their span; the position relative to
    the site is projected on it, the downrange angle ``phi`` is taken about the model's centre (``radius_m``
    below the site along ``n0``), and the Earth-relative velocity ``v - omega x r`` is split along the model's
    local vertical and downrange horizontal at ``phi``. So a vehicle rising along the plumb line is a vertical
    rise in the model, and a planar state mapped into ECI by the same frame maps back to itself.
    ``alt_m`` (default: the model's ``|(x, z)| - radius_m``) lets the caller pass the 6DOF's geodetic altitude.

    phase 4: the model flies phase 4 about the geocentre (``PredictiveModel`` moves its state there when phase 4
    begins, axes unchanged), so a phase-4 state is mapped into the same axes with the centre at the Earth's
    centre: the vertical is then the geocentric radial, and the downrange angle counts from the axis (the site
    itself lies at 0.18 deg there on WGS-84 at 34.6 deg, as in the model).
    """
    r = np.asarray(r_I, float).reshape(3)
    v = np.asarray(v_I, float).reshape(3)
    r0 = np.asarray(r0_I, float).reshape(3)
    up0, d0, _ = pitch_plane_frame(r0, azimuth_rad, lat_rad)
    p, z0 = (r, 0.0) if phase == 4 else (r - r0, radius_m)
    x = float(p @ d0)
    z = z0 + float(p @ up0)
    phi = math.atan2(x, z)
    u = math.sin(phi) * d0 + math.cos(phi) * up0
    e = math.cos(phi) * d0 - math.sin(phi) * up0
    v_rel = v - np.cross(np.array([0.0, 0.0, omega_rad_s]), r)
    h = float(math.hypot(x, z) - radius_m) if alt_m is None else float(alt_m)
    return PlanarState(float(t_s), radius_m * phi, h, float(v_rel @ e), float(v_rel @ u), tuple(prop_kg),
                       tuple(attached), phase=phase, limiting_started=limiting_started,
                       t_kick_start_s=t_kick_start_s)


def pitch_plane_frame(r0_I, azimuth_rad: float, lat_rad: float):
    """(up0, d0, n) unit vectors in ECI of the predictive model's frame at lift-off (``planar_state_from_inertial``):
    up0 the geodetic normal (plumb line) at the site r0_I of geodetic latitude lat_rad, d0 the launch direction
    (horizontal, at azimuth_rad from north), n = up0 x d0 the pitch plane's normal."""
    r0 = np.asarray(r0_I, float).reshape(3)
    lon = math.atan2(float(r0[1]), float(r0[0]))
    cl = math.cos(lat_rad)
    up0 = np.array([cl * math.cos(lon), cl * math.sin(lon), math.sin(lat_rad)])
    east0 = np.array([-math.sin(lon), math.cos(lon), 0.0])
    north0 = np.cross(up0, east0)
    d0 = math.cos(azimuth_rad) * north0 + math.sin(azimuth_rad) * east0
    return up0, d0, np.cross(up0, d0)
