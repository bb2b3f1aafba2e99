"""Attitude control of the atmospheric ascent (thesis 3.3, Figures 3.2 and 3.4): PI attitude loop, rate loop,
gain scheduling on the vehicle gain K_v, trim of the asymmetric thrust and gimbal allocation with anti-windup.

Per body axis ``i`` (roll x, pitch y, yaw z), with attitude (or steering) error ``e_i`` [rad]::

    w_c   = w_ff + K_P e + K_I integral(e)                     commanded rate [rad/s]
    wdot_c = K_N (w_c - w_hat)                                  commanded angular acceleration [rad/s^2]
    delta = delta_trim + J_ii wdot_c / b_i                       nozzle command [rad]

``b_y = dM_y/d delta`` [N m/rad] is the pitch moment per radian of common pitch deflection of the running groups,
so ``b_y / J_yy = K_v = T x_cg / I_yy`` of the thesis (eq. 3.4), recomputed every frame from the scheduled mass
properties and thrust. The nozzle gain is therefore ``K_N / K_v`` and the rate-loop gain stays ``K_N`` as K_v
grows: the thesis multiplies the rate error by a nozzle gain ``K_N K_v`` whose product with the vehicle gain is
kept scheduled; here the schedule divides by K_v so that ``K_N`` [1/s] is the rate-loop bandwidth itself.

The allocation works on thrust lines: the actuators (gimbals) of the onboard model, one per engine where the engines
gimbal alone, else one per lumped group. Pitch uses one common deflection for all running lines; the yaw and roll
moments go to every line's pitch and yaw deflections by the minimum-norm pseudo-inverse of the linearised mount
geometry (``allocate_s``: roll from differential yaw of lines at different z -- the booster's and the core's, or the
core's own engines on their ring -- and differential pitch of lines at different y). With a single lumped line on
the axis roll has no authority and is dropped, yaw is still exact. At a gimbal limit the roll part is given up first
(``roll_scale_s``).
Trim: ``delta_trim`` nulls the thrust moment about the scheduled centre of mass in closed form (below); the common
deflection also balances the fed-forward pitch moment ``M_ff`` (``(J_yy wdot_y - M_ff) / b_y``): the estimated
aerodynamic force's moment (``aero_trim_s``, phases 1-3) and the onboard model's aerodynamic rate damping at the
estimated rate (``damping_trim_s``); the rest is left to the feedback and its integrator.
Anti-windup: on an axis whose command is clipped at a gimbal limit, the integrator does not integrate errors of
the sign that pushes further into the limit (conditional integration).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit

from flightsim.errors import check_range
from gnc.fsw.messages import G_MAX
from gnc.scalar import ALLOC_JIT, BLOCK_JIT, clip as _clip, lowpass_rate as _lowpass_rate, rho_v as _rho_v, sign as _sign

JIT = dict(BLOCK_JIT)   # no reference counting, no division checks: gnc.scalar.BLOCK_JIT


@dataclass(frozen=True)
class AttitudeGains:
    """Gains per axis (roll, pitch, yaw): K_N [1/s] rate-loop bandwidth, K_P [1/s], K_I [1/s^2]; w_max [rad/s]
    limit of the commanded rate (feed-forward plus PI). The limit keeps large attitude errors (initial alignment,
    staging) from demanding more gimbal rate than the actuators have (10 deg/s for the A.L.S.): without it a 5 deg
    step saturates the gimbals and the rate-limited actuator turns the loop into a limit cycle."""

    K_N: tuple = (2.0, 3.0, 3.0)
    K_P: tuple = (1.0, 1.2, 1.2)
    K_I: tuple = (0.1, 0.25, 0.25)
    w_max: tuple = (0.05, 0.087, 0.087)

    def __post_init__(self):
        for nm in ("K_N", "K_P", "K_I", "w_max"):
            v = getattr(self, nm)
            if len(v) != 3:
                from flightsim.errors import InputError
                raise InputError(f"gains.{nm}", v, "three values (roll, pitch, yaw)")
            for i, x in enumerate(v):
                check_range(f"gains.{nm}[{i}]", x, 0.0, 100.0)


# ----------------------------------------------------------------------------------------------------------------
# scalar compiled laws and the control block (one source; the batched functions below call them)
# ----------------------------------------------------------------------------------------------------------------
CTRL_PARAMS = np.dtype([("K_N", "f8", (3,)), ("K_P", "f8", (3,)), ("K_I", "f8", (3,)), ("w_max", "f8", (3,)),
                        ("pt_t0", "f8"), ("pt_ramp", "f8"), ("pt_g", "i8"), ("pt_dpost", "f8"),
                        ("p4_thrust", "b1"), ("az", "f8"), ("u_rate", "f8"), ("u_acc", "f8"), ("ma_ff", "f8"),
                        ("ma_tau", "f8"), ("caz", "f8"), ("saz", "f8"), ("b4", "f8"), ("q4", "f8"), ("md_ff", "f8"), ("b4_kw", "f8")],
                       align=True)
"""Control parameters: gains per axis (roll, pitch, yaw), separation pre-trim (start [s], ramp [s], fixed group,
post-separation deflection [rad]; start +inf: none), phase-4 pointing of the trimmed thrust axis (else body x),
launch azimuth [rad] (the heading the attitude loop holds in phases 1-3); phase-4 engagement
(``blend_direction_s``): limit of the turn rate of the commanded thrust direction [rad/s] and of its angular
acceleration [rad/s^2] (inf: none); the aerodynamic-moment feed-forward of the pitch trim (``aero_trim_s``): its
fraction (0: none) and the time constant of its low-pass [s]; the cosine and sine of the azimuth (``cos_sin_s``,
the compiled functions of the frame: the same values it would compute every frame); the phase-4 sideslip bound
of the guidance direction, b4 [rad] (0: none) and the dynamic pressure q4 [Pa] below which it opens
(``peg_sideslip_limit_s``); the fraction of the onboard model's aerodynamic pitch rate damping the trim balances
(``damping_trim_s``; 0: none); the weight of the wind estimate in the phase-4 sideslip bound's relative wind (1: the
held estimate; 0: the navigated velocity, no wind)."""


@njit(**JIT)
def cos_sin_s(x):
    """``(cos x, sin x)``, compiled (the parameters' values equal those the compiled blocks compute)."""
    return math.cos(x), math.sin(x)

CTRL_STATE = np.dtype([("integ", "f8", (3,)), ("u_cmd", "f8", (3,)), ("u_valid", "b1"), ("u_w", "f8"),
                       ("yr", "f8"), ("yr_w", "f8"), ("k_roll", "f8"), ("bz_x", "f8"), ("bl_x", "f8"),
                       ("bz_on", "b1"), ("ma_x", "f8"),
                       ("sc_K", "f8", (3, 3)), ("sc_w", "f8", (36,)), ("sc_g2", "f8", (4, G_MAX, 2)),
                       ("sc_u", "f8", (3,))],
                      align=True)
"""PI integrators (roll, pitch, yaw) [rad s]; the rate-limited phase-4 thrust direction flown (ECI unit
vector), set, its turn rate [rad/s]; the yaw offset of the sideslip relief flown [rad] and its rate [rad/s]
(``yaw_relief_s``); the roll scale of the last allocation (``roll_scale_s``; 1: roll not given up); the
low-passed sideslip of the azimuth-hold attitude and of its limit [rad] (the states of their band-limited rates,
``yaw_relief_step_s``) and whether they are set; the low-passed estimated aerodynamic pitch moment [N m]
(``aero_trim_s``). Then the control block's scratch (``sc_``: the commanded attitude matrix, the allocation's
work, the per-line commands, the phase-4 direction): written before it is read in every frame, no state; kept
in the record so that the compiled block allocates nothing per frame."""


def control_params(gains: "AttitudeGains", azimuth_rad: float, pretrim: tuple = (), p4_thrust: bool = True,
                   u_rate_rad_s: float = 3.0 * math.pi / 180, u_acc_rad_s2: float = 2.0 * math.pi / 180,
                   aero_ff: float = 0.0, aero_ff_tau_s: float = 0.1, peg_beta_max: float = 0.0,
                   peg_beta_q_floor: float = 10.0, damping_ff: float = 0.0,
                   peg_beta_wind: float = 1.0) -> np.ndarray:
    """(1,) CTRL_PARAMS record. Arguments: gains the AttitudeGains; azimuth_rad the launch azimuth [rad]; pretrim
    () or the separation pre-trim (t_start_s, ramp_s, g_fix, delta_post_rad) of
    gnc.fsw.atmospheric_phases.separation_pretrim; p4_thrust: in phase 4 the trimmed thrust axis (True) or the body x axis
    (False) is turned onto the guidance direction; u_rate_rad_s, u_acc_rad_s2: turn-rate [rad/s] and
    angular-acceleration [rad/s^2] limits of the phase-4 direction flown (``blend_direction_s``; inf: none);
    aero_ff the fraction of the estimated aerodynamic pitch moment fed forward into the pitch trim in phases 1-3
    (``aero_trim_s``; 0: the trim nulls the thrust moment only), aero_ff_tau_s its low-pass time constant [s];
    peg_beta_max [rad] the phase-4 sideslip bound of the guidance direction (``peg_sideslip_limit_s``; 0: none) and
    peg_beta_q_floor [Pa] the dynamic pressure below which it opens as peg_beta_max q_floor / Q; damping_ff the
    fraction of the onboard model's aerodynamic pitch rate damping at the estimated rate the pitch trim balances
    (``damping_trim_s``; 0: none); peg_beta_wind the weight of the wind estimate in that bound's relative wind
    (1: the held estimate; 0: none, the navigated velocity)."""
    check_range("aero_ff", aero_ff, 0.0, 1.0)
    check_range("peg_beta_wind", peg_beta_wind, 0.0, 1.0)
    check_range("damping_ff", damping_ff, 0.0, 1.0)
    check_range("peg_beta_max", peg_beta_max, 0.0, math.pi / 2)
    check_range("peg_beta_q_floor", peg_beta_q_floor, 0.0, 1e5)
    check_range("aero_ff_tau_s", aero_ff_tau_s, 0.0, 10.0)
    p = np.zeros(1, CTRL_PARAMS)
    p["ma_ff"], p["ma_tau"] = aero_ff, aero_ff_tau_s
    p["md_ff"] = damping_ff
    p["b4_kw"] = peg_beta_wind
    p["b4"], p["q4"] = peg_beta_max, peg_beta_q_floor
    p["u_rate"], p["u_acc"] = u_rate_rad_s, u_acc_rad_s2
    p["az"] = azimuth_rad
    p["caz"], p["saz"] = cos_sin_s(float(azimuth_rad))
    p["K_N"], p["K_P"], p["K_I"], p["w_max"] = gains.K_N, gains.K_P, gains.K_I, gains.w_max
    p["pt_t0"] = pretrim[0] if pretrim else math.inf
    p["pt_ramp"] = pretrim[1] if pretrim else 1.0
    p["pt_g"] = pretrim[2] if pretrim else 0
    p["pt_dpost"] = pretrim[3] if pretrim else 0.0
    p["p4_thrust"] = p4_thrust
    return p


@njit(**JIT)
def pitch_trim_s(T, dx, dz, cant, G):
    """Common pitch deflection [rad] that nulls the thrust pitch moment of G groups and the pitch effectiveness
    there: moment of a group at ``ep = cant + delta``: ``T (dz cos ep - dx sin ep)``; summed
    ``A cos(delta) + B sin(delta)``, zero at ``delta = atan(-A/B)``. Returns ``(delta_trim, b_y [N m/rad])``."""
    A = 0.0
    B = 0.0
    c_l, cc, sc = math.nan, 0.0, 0.0
    for g in range(G):
        if cant[g] != c_l:        # lines of one cant (all of them, usually): its cos and sin once
            c_l = cant[g]
            cc = math.cos(c_l)
            sc = math.sin(c_l)
        A += T[g] * (dz[g] * cc - dx[g] * sc)
        B -= T[g] * (dz[g] * sc + dx[g] * cc)
    d = math.atan(-A / B) if abs(B) > 0 else 0.0
    return d, -A * math.sin(d) + B * math.cos(d)


@njit(**JIT)
def pitch_with_fixed_group_s(T, dx, dz, cant, G, M_y, g_fix, delta_fix, grp):
    """Common pitch deflection [rad] of the thrust lines not in group g_fix giving the thrust pitch moment M_y
    [N m] with those of g_fix held at delta_fix: ``A cos d + B sin d = M_y - M_fix`` (A, B over the others), two
    Newton steps from zero (the solution is a few degrees).

    Arguments: T (G,) thrusts of the G thrust lines (actuators, or lumped groups) [N]; dx, dz (G,) their offsets
    from the centre of mass along body x and z [m]; cant (G,) installed pitch cant [rad]; G their number; M_y
    [N m]; g_fix the held group; delta_fix its deflection [rad]; grp (G,) the group of each line.
    """
    Ao = 0.0
    Bo = 0.0
    R = M_y
    for g in range(G):
        if grp[g] != g_fix:
            cc_ = math.cos(cant[g])
            sc_ = math.sin(cant[g])
            Ao += T[g] * (dz[g] * cc_ - dx[g] * sc_)
            Bo -= T[g] * (dz[g] * sc_ + dx[g] * cc_)
        else:
            ef = cant[g] + delta_fix
            R -= T[g] * (dz[g] * math.cos(ef) - dx[g] * math.sin(ef))
    d = 0.0
    for _ in range(2):
        fv = Ao * math.cos(d) + Bo * math.sin(d) - R
        fp = -Ao * math.sin(d) + Bo * math.cos(d)
        d = d - fv / (fp if abs(fp) > 1.0 else 1.0)
    return d


@njit(**JIT)
def allocate_yaw_roll_s(T, dx, dz, G, Mx, Mz):
    """Minimum-norm yaw allocation: ``(l1, l2)`` with the yaw deflection of group g ``-dz T l1 + dx T l2``
    giving roll moment Mx and yaw moment Mz (``Mx = -dz T d``, ``Mz = dx T d`` per group); one effective group:
    yaw only (roll has no authority).

    Arguments: T (G,) thrusts [N]; dx, dz (G,) offsets from the centre of mass [m]; G the number of groups; Mx,
    Mz the roll and yaw moments [N m].
    """
    S11 = S12 = S22 = 0.0
    for g in range(G):
        b1 = -dz[g] * T[g]
        b2 = dx[g] * T[g]
        S11 += b1 * b1
        S12 += b1 * b2
        S22 += b2 * b2
    det = S11 * S22 - S12 * S12
    if det > 1e-6 * max(S11 * S22, 1e-300):
        return (S22 * Mx - S12 * Mz) / det, (S11 * Mz - S12 * Mx) / det
    return 0.0, Mz / (S22 if S22 > 0 else 1.0)


@njit(**JIT)
def allocate_w(T, dx, dy, dz, ep, G, Mx, My, Mz, u, w):
    """Minimum-norm allocation of body moment increments (Mx, My, Mz) [N m] to the pitch and yaw deflections of
    G thrust lines (the pseudo-inverse ``u = B^T (B B^T)^+ M`` of the linearised mount geometry).

    Thrust line a (thrust T[a] [N], mount offset (dx, dy, dz)[a] from the centre of mass [m], pitch angle ep[a]
    = cant + present pitch deflection [rad]) at small yaw: a yaw deflection adds the force ``T (0, 1, 0)`` and so
    the moment ``T (-dz, 0, dx)`` per radian; a pitch deflection adds ``T (-sin ep, 0, cos ep)``, the moment
    ``T (dy cos ep, -(dz sin ep + dx cos ep), dy sin ep)``. Differential deflection of engines at different dy
    (pitch) or dz (yaw) therefore rolls the vehicle. The 3x3 Gram matrix ``S = B B^T`` is factored in the order
    yaw, pitch, roll with a pivot dropped when it is below 1e-9 of its diagonal (a moment axis with no authority,
    e.g. roll with one lumped gimbal on the axis): that axis gets nothing and the others are still exact.
    Writes u (G,2) = (pitch, yaw) deflection increments [rad]; returns the number of axes with authority.
    w: scratch of >= 36 floats (the Gram matrix S, its factors L and D, the kept axes, the right-hand side and
    the solves; the control block calls this every frame, without allocating).
    """
    n_ok, e_l, ce, se = allocate_factor_w(T, dx, dy, dz, ep, G, w)
    allocate_solve_w(T, dx, dy, dz, ep, G, Mx, My, Mz, u, w, e_l, ce, se)
    return n_ok


@njit(**JIT)
def allocate_factor_w(T, dx, dy, dz, ep, G, w):
    """The moment-independent half of ``allocate_w``: the Gram matrix of the G thrust lines and its LDL^T factors
    with the pivots dropped, into the scratch w (>= 36 floats: S [0:9], L [9:18], D [18:21], kept axes [21:24];
    the rest zeroed). Returns ``(n_ok, e_l, ce, se)``: the number of axes with authority and the last pitch angle
    met with its cos and sin (``allocate_solve_w`` starts from them). T, dx, dy, dz, ep, G as ``allocate_w``. The
    control block factors once per frame and solves for yaw and roll (``control_law_w``)."""
    for k in range(36):
        w[k] = 0.0
    # lines at one pitch angle (every line but during the separation pre-trim): its cos and sin once
    e_l, ce, se = math.nan, 0.0, 0.0
    for a in range(G):
        if T[a] <= 0.0:
            continue
        if ep[a] != e_l:
            e_l = ep[a]
            ce, se = math.cos(e_l), math.sin(e_l)
        # columns of B for this line: pitch (bp0, bp1, bp2), yaw (by0, 0, by2)
        bp0, bp1, bp2 = T[a] * dy[a] * ce, -T[a] * (dz[a] * se + dx[a] * ce), T[a] * dy[a] * se
        by0, by2 = -T[a] * dz[a], T[a] * dx[a]
        w[0] += bp0 * bp0 + by0 * by0
        w[1] += bp0 * bp1
        w[2] += bp0 * bp2 + by0 * by2
        w[4] += bp1 * bp1
        w[5] += bp1 * bp2
        w[8] += bp2 * bp2 + by2 * by2
    w[3], w[6], w[7] = w[1], w[2], w[5]
    # LDL^T in the order (2, 1, 0) with pivots dropped: solve S lam = M on the axes with authority
    order = (2, 1, 0)
    # w: S [0:9], L [9:18], D [18:21], kept axes [21:24] (1.0), col [24:27], y [27:30], lam [30:33], m [33:36]
    n_ok = 0
    for ii in range(3):
        i = order[ii]
        # column i of the Schur complement: S[j, i] minus the kept pivots' parts (j = i gives the pivot)
        for jj in range(ii, 3):
            j = order[jj]
            v = w[3 * j + i]
            for kk in range(ii):
                k = order[kk]
                if w[21 + k] != 0.0:
                    v -= w[9 + 3 * j + k] * w[9 + 3 * i + k] * w[18 + k]
            w[24 + j] = v
        d = w[24 + i]
        if d > 1e-9 * w[4 * i] and d > 0.0:
            w[21 + i] = 1.0
            w[18 + i] = d
            n_ok += 1
            for jj in range(ii + 1, 3):
                w[9 + 3 * order[jj] + i] = w[24 + order[jj]] / d
    return n_ok, e_l, ce, se


@njit(**JIT)
def allocate_solve_w(T, dx, dy, dz, ep, G, Mx, My, Mz, u, w, e_l, ce, se):
    """The moment's half of ``allocate_w`` on the factors ``allocate_factor_w`` left in w: u (G,2) = the pitch
    and yaw deflection increments [rad] for the body moment (Mx, My, Mz) [N m] (w[24:36] written). T, dx, dy, dz,
    ep, G: the thrust lines as factored (``allocate_w``); e_l, ce, se: the pitch angle whose cos and sin are at
    hand (NaN: none)."""
    order = (2, 1, 0)
    w[33], w[34], w[35] = Mx, My, Mz
    # forward (L y = m), diagonal, backward (L^T lam = z) over the kept axes
    for ii in range(3):
        i = order[ii]
        if w[21 + i] == 0.0:
            continue
        v = w[33 + i]
        for kk in range(ii):
            k = order[kk]
            if w[21 + k] != 0.0:
                v -= w[9 + 3 * i + k] * w[27 + k]
        w[27 + i] = v
    for ii in range(2, -1, -1):
        i = order[ii]
        if w[21 + i] == 0.0:
            continue
        v = w[27 + i] / w[18 + i]
        for jj in range(ii + 1, 3):
            j = order[jj]
            if w[21 + j] != 0.0:
                v -= w[9 + 3 * j + i] * w[30 + j]
        w[30 + i] = v
    for a in range(G):
        if T[a] <= 0.0:
            u[a, 0] = 0.0
            u[a, 1] = 0.0
            continue
        if ep[a] != e_l:
            e_l = ep[a]
            ce, se = math.cos(e_l), math.sin(e_l)
        u[a, 0] = T[a] * (dy[a] * ce * w[30] - (dz[a] * se + dx[a] * ce) * w[31] + dy[a] * se * w[32])
        u[a, 1] = T[a] * (-dz[a] * w[30] + dx[a] * w[32])


@njit(**ALLOC_JIT)
def allocate_s(T, dx, dy, dz, ep, G, Mx, My, Mz, u):
    """``allocate_w`` with its own scratch: T, dx, dy, dz, ep, G, Mx, My, Mz, u as there (u (G,2) written;
    returns the number of axes with authority)."""
    return allocate_w(T, dx, dy, dz, ep, G, Mx, My, Mz, u, np.empty(36))


@njit(**JIT)
def roll_scale_s(base, roll, lim, on, G):
    """Largest k in [0, 1] with |base + k roll| <= lim for every running thrust line and both axes (base (G,2)
    the pitch and yaw commands without the roll part, roll (G,2) the roll part [rad], lim (G,) [rad], on (G,)
    thrust > 0): roll is the axis given up first at a gimbal limit (pitch and yaw keep their full command)."""
    k = 1.0
    for a in range(G):
        if not on[a]:
            continue
        for j in range(2):
            b = base[a, j]
            r = roll[a, j]
            if abs(b) >= lim[a]:
                if b * r > 0.0:
                    k = 0.0
                continue
            if r > 0.0:
                kk = (lim[a] - b) / r
            elif r < 0.0:
                kk = (-lim[a] - b) / r
            else:
                continue
            if kk < k:
                k = kk
    return max(k, 0.0)


@njit(**JIT)
def pi_rate_s(e, w_ff, integ, w_hat, Kp, Ki, Kn, dt, w_max):
    """PI + rate law, one axis: ``(wdot_c, integ_next)``: integrator first (``integ + e dt``), then
    ``w_c = clip(w_ff + K_P e + K_I integ_next, +-w_max)``, ``wdot_c = K_N (w_c - w_hat)``.

    Arguments: e the attitude error [rad]; w_ff the rate feed-forward [rad/s]; integ the integrator [rad s];
    w_hat the estimated rate [rad/s]; Kp [1/s], Ki [1/s^2], Kn [1/s] the gains; dt the frame [s]; w_max the
    commanded-rate limit [rad/s]. Discrete behaviour: the integrator is forward Euler over the frame (integ + e
    dt) and the command is held for the frame.
    """
    ii = integ + e * dt
    wc = _clip(w_ff + Kp * e + Ki * ii, -w_max, w_max)
    return Kn * (wc - w_hat), ii


@njit(**JIT)
def yaw_relief_target_s(beta_hat, beta_lim, e_yaw):
    """Yaw offset [rad] the sideslip relief asks for: ``beta_az - clip(beta_az, -beta_lim, beta_lim)``, where
    ``beta_az = beta_hat - e_yaw`` is the sideslip the azimuth-hold attitude would have (yawing the body by e_yaw
    moves the sideslip from beta_hat to beta_hat - e_yaw). Zero while that sideslip is inside +-beta_lim; else
    the turn into the relative wind that brings it to the limit. It depends on the wind and the velocity
    direction only (to first order), not on the attitude flown, so the relief adds no sideslip feedback to the
    yaw loop: the loop stays the attitude loop of the margins table, with a commanded offset.

    Arguments: beta_hat the estimated sideslip [rad]; beta_lim its limit [rad]
    (``gnc.guidance.atmospheric.sideslip_limit_s``); e_yaw the azimuth-hold yaw error [rad]."""
    b_az = beta_hat - e_yaw
    return b_az - _clip(b_az, -beta_lim, beta_lim)


@njit(**JIT)
def yaw_relief_s(yr, yw, target, rate, acc, size, dt):
    """The yaw offset of the sideslip relief flown this frame: ``(yr_next [rad], yw_next [rad/s])``. The offset
    yr moves towards ``clip(target, -size, size)`` with its rate yw limited to ``rate`` [rad/s] and the rate's
    change to ``acc`` [rad/s^2] per second, braking so that it stops on the target (the discrete form of w^2 <=
    2 acc |remaining|);
    dt the frame [s]. ``size`` bounds the turn the relief may make away from the launch azimuth.

    Why rate-limited, smooth and bounded: flown unlimited (the target itself), the offset stepped by the whole
    sideslip excess (4 deg in one frame) when the pitch relief took the total-angle allowance at alpha =
    alpha_lim; the yaw loop's rate command saturated (5 deg/s), the yaw gimbals reached their limits, the
    allocation gave roll up first (``roll_scale_s``) while the aerodynamic roll moment of the side force (acting
    on the core axis, 3.6 m from the stack's centre of mass: 1.4 MN m at 40 s) vanished with the sideslip, and
    30 of 1,000 dispersed runs departed in roll at 40-55 s (roll rate > 5 deg/s)."""
    tgt = _clip(target, -size, size)
    d = tgt - yr
    # braking curve of the discrete profile (the rate falls by acc dt per frame and covers |d| on the way down)
    adt = acc * dt
    w_brake = adt * (math.sqrt(0.25 + 2.0 * abs(d) / (adt * dt)) - 0.5) if adt > 0 else rate
    w_des = _sign(d) * min(rate, w_brake)
    dw = acc * dt
    w = yw + _clip(w_des - yw, -dw, dw)
    if abs(w * dt) >= abs(d) and w * d >= 0.0:
        return tgt, d / dt if dt > 0 else 0.0
    return yr + w * dt, w


@njit(**JIT)
def yaw_relief_lead_target_s(b_az, b_rate, beta_lim, lim_rate, lead_s):
    """Yaw offset [rad] the sideslip relief asks for, with a lead: the excess of the azimuth-hold sideslip
    ``b_az`` over ``+-beta_lim`` now, or the predicted excess ``lead_s`` ahead if that asks for more (larger
    magnitude): ``b_az + lead_s b_rate`` over ``+-max(beta_lim + lead_s min(lim_rate, 0), 0)`` (the limit's
    prediction only where it shrinks, i.e. where the pitch relief takes more of the total-angle circle).
    Arguments: b_az the sideslip of the azimuth-hold attitude [rad] (``beta_hat - e_yaw``); b_rate its
    band-limited rate [rad/s]; beta_lim the sideslip limit [rad] and lim_rate its band-limited rate [rad/s];
    lead_s the lead time [s] (0: the target of ``yaw_relief_target_s``).

    Why a lead: the offset is rate- and acceleration-limited (it must be: stepped, it rolled the vehicle through
    the product of inertia), so in a steep shear it starts too late. In the default study's shears (the wind
    changing by 5-8 m/s per s at 57-68 s, Q 30 kPa) the azimuth-hold sideslip grew at about 1 deg/s, or the
    limit shrank as fast while a headwind shear raised the angle of attack; the offset, starting only when the
    sideslip reached the limit, took about 1.5 s to match that rate, and the sideslip overshot the limit by
    1.5-2 deg: Q-alpha 3,870-3,960 psf-deg against the 3,850 capability (5 of the 7 structural failures of the
    2,000-run study at 13a8146; the other 2 were the offset's 8 deg bound). With the lead the relief turns when the
    sideslip is heading for the limit at that rate. The prediction is used only when it asks for more relief than
    the present excess, so a shear that reverses never unwinds the offset while the sideslip is still beyond the
    limit; in steady winds both rates are ~0 and the lead does nothing."""
    now = yaw_relief_target_s(b_az, beta_lim, 0.0)
    pred = yaw_relief_target_s(b_az + lead_s * b_rate, max(beta_lim + lead_s * min(lim_rate, 0.0), 0.0), 0.0)
    return pred if abs(pred) > abs(now) else now


@njit(**JIT)
def yaw_relief_step_s(s, cmd, e_yaw, dt):
    """One frame of the sideslip relief on the azimuth-hold yaw error ``e_yaw`` [rad]: ``(offset [rad], its rate
    [rad/s])`` to add to the yaw error and to feed forward to the yaw rate loop. Off (``cmd.yaw_relief`` False or
    phase 4): the offset and its filter are reset, (0, 0).

    The sideslip of the azimuth-hold attitude ``b_az = beta_hat - e_yaw`` (``yaw_relief_target_s``) and its
    limit ``beta_lim`` (capped at pi) are differentiated band-limited (``s/(tau s + 1)``, tau = cmd.yr_tau, states
    s.bz_x, s.bl_x; the same discrete filter as the pitch relief's alpha_lim rate,
    ``gnc.scalar.lowpass_rate``, as ``gnc.guidance.atmospheric.alpha_limit_rate_s``); the target is
    ``yaw_relief_lead_target_s`` with the lead cmd.yr_lead; the offset flies towards it limited by
    ``yaw_relief_s`` (cmd.yr_rate, yr_acc, yr_max), held while the last allocation gave roll up (s.k_roll < 1).
    Before PEG engagement the velocity-following yaw adds ``cmd.yr_follow clip(cmd.beta_vf - e_yaw, +-beta_lim)``
    to the target (``gnc.guidance.atmospheric.yaw_follow_weight_s``; beta_vf the sideslip with the wind estimate
    held from higher Q): at weight 1 (and beta_vf = beta_hat) the target is the whole sideslip b_az, so the offset
    turns the body onto the air-relative velocity's heading (zero sideslip) with the same rate, acceleration and
    size limits; at weight 0 it is the relief alone. The fixed point is exact, not first-order: the loop holds
    e_yaw = -yr, so yr = beta_vf - e_yaw leaves beta_vf = 0 whatever the geometry.

    Arguments: s this run's CTRL_STATE record (yr, yr_w, bz_x, bl_x, bz_on, k_roll), updated; cmd the guidance command
    (gnc.fsw.messages.CMD: yaw_relief, steer_dir, beta_hat, beta_lim, yr_rate, yr_acc, yr_max, yr_lead, yr_tau,
    yr_follow, beta_vf); e_yaw [rad]; dt the frame [s]."""
    if not cmd.yaw_relief or cmd.steer_dir:
        s.yr, s.yr_w, s.bz_on = 0.0, 0.0, False
        return 0.0, 0.0
    b_az = cmd.beta_hat - e_yaw
    b_lim = cmd.beta_lim if cmd.beta_lim < math.pi else math.pi
    if not s.bz_on:
        s.bz_x, s.bl_x, s.bz_on = b_az, b_lim, True
    rate, s.bz_x = _lowpass_rate(s.bz_x, b_az, dt, cmd.yr_tau)
    l_rate, s.bl_x = _lowpass_rate(s.bl_x, b_lim, dt, cmd.yr_tau)
    if s.k_roll >= 1.0:
        tgt = yaw_relief_lead_target_s(b_az, rate, b_lim, l_rate, cmd.yr_lead)
        if cmd.yr_follow > 0.0:
            tgt += cmd.yr_follow * _clip(cmd.beta_vf - e_yaw, -b_lim, b_lim)
        s.yr, s.yr_w = yaw_relief_s(s.yr, s.yr_w, tgt, cmd.yr_rate, cmd.yr_acc, cmd.yr_max, dt)
    else:
        s.yr_w = 0.0
    return s.yr, s.yr_w


@njit(**JIT)
def eci_to_ned_s(C_BI, C_BN, v0, v1, v2):
    """The NED components of an ECI vector (v0, v1, v2) through the body frame: C_BN^T (C_BI v); C_BI, C_BN the
    navigated body-from-ECI and body-from-NED matrices."""
    b0 = C_BI[0, 0] * v0 + C_BI[0, 1] * v1 + C_BI[0, 2] * v2
    b1 = C_BI[1, 0] * v0 + C_BI[1, 1] * v1 + C_BI[1, 2] * v2
    b2 = C_BI[2, 0] * v0 + C_BI[2, 1] * v1 + C_BI[2, 2] * v2
    return (C_BN[0, 0] * b0 + C_BN[1, 0] * b1 + C_BN[2, 0] * b2,
            C_BN[0, 1] * b0 + C_BN[1, 1] * b1 + C_BN[2, 1] * b2,
            C_BN[0, 2] * b0 + C_BN[1, 2] * b1 + C_BN[2, 2] * b2)


@njit(**JIT)
def ned_to_eci_s(C_BI, C_BN, n0, n1, n2, out):
    """The inverse of ``eci_to_ned_s``: out (3,) = C_BI^T (C_BN n), written in place, for the NED vector
    n = (n0, n1, n2); C_BI, C_BN as there."""
    b0 = C_BN[0, 0] * n0 + C_BN[0, 1] * n1 + C_BN[0, 2] * n2
    b1 = C_BN[1, 0] * n0 + C_BN[1, 1] * n1 + C_BN[1, 2] * n2
    b2 = C_BN[2, 0] * n0 + C_BN[2, 1] * n1 + C_BN[2, 2] * n2
    for k in range(3):
        out[k] = C_BI[0, k] * b0 + C_BI[1, k] * b1 + C_BI[2, k] * b2


@njit(**ALLOC_JIT)
def attitude_errors_s(nav, onb, cmd, az, p4_thrust):
    """``attitude_errors_w`` with its own 3x3 scratch: nav, onb, cmd, az, p4_thrust as there; returns the roll,
    pitch and yaw errors [rad]."""
    return attitude_errors_w(nav, onb, cmd, az, p4_thrust, np.empty((3, 3)))


@njit(**JIT)
def attitude_errors_w(nav, onb, cmd, az, p4_thrust, K, caz=math.nan, saz=0.0):
    """Body-axis attitude errors (roll, pitch, yaw) [rad]: roll and yaw against (launch azimuth, theta_cmd +
    eps_T, roll 0) with the pitch error from guidance; or, with ``cmd.steer_dir`` (phase 4), those that turn the
    trimmed thrust axis (the body x axis if not p4_thrust) onto cmd.u_I with the body y axis horizontal. The
    sideslip relief (``cmd.yaw_relief``) is not part of these errors: it is a yaw offset with its own dynamics
    (rate- and acceleration-limited, bounded, with a lead), flown by the control block on top of the azimuth-hold
    yaw error (``yaw_relief_step_s``), so every caller gets the same relief or none.

    Arguments: nav (gnc.fsw.messages.NAV: C_BI, C_BN), onb (ONBOARD: eps_T), cmd (CMD: e_pitch, theta_cmd,
    steer_dir, u_I) messages; az the launch azimuth [rad]; p4_thrust as in control_params; K (3,3) scratch (the
    commanded attitude matrix); caz, saz the cosine and sine of az if the caller has them (NaN: computed here).
    """
    CBN = nav.C_BN
    if not cmd.steer_dir:
        thc = cmd.theta_cmd + onb.eps_T
        cps, sps = (math.cos(az), math.sin(az)) if math.isnan(caz) else (caz, saz)
        cth, sth = math.cos(thc), math.sin(thc)
        # C_cmd = R2(thc) R3(az) (roll 0)
        K[0, 0], K[0, 1], K[0, 2] = cth * cps, cth * sps, -sth
        K[1, 0], K[1, 1], K[1, 2] = -sps, cps, 0.0
        K[2, 0], K[2, 1], K[2, 2] = sth * cps, sth * sps, cth
        e0, _e1, e2 = rotvec_s(CBN, K)
        return e0, cmd.e_pitch, e2
    # commanded body frame with the trimmed thrust axis on U and y horizontal: a1 = U, a2 = unit(down x U),
    # a3 = a1 x a2; x_c = cos(eps) a1 - sin(eps) a3, z_c = sin a1 + cos a3
    ui = cmd.u_I
    u0, u1, u2 = eci_to_ned_s(nav.C_BI, CBN, ui[0], ui[1], ui[2])
    b0, b1_, b2 = -u1, u0, 0.0
    nb = math.sqrt(b0 * b0 + b1_ * b1_)
    if nb > 1e-9:
        b0 /= nb
        b1_ /= nb
    else:
        b0, b1_ = CBN[1, 0], CBN[1, 1]
    c0_ = u1 * b2 - u2 * b1_
    c1_ = u2 * b0 - u0 * b2
    c2_ = u0 * b1_ - u1 * b0
    e4 = onb.eps_T if p4_thrust else 0.0
    ce_T = math.cos(e4)
    se_T = math.sin(e4)
    K[0, 0], K[0, 1], K[0, 2] = ce_T * u0 - se_T * c0_, ce_T * u1 - se_T * c1_, ce_T * u2 - se_T * c2_
    K[1, 0], K[1, 1], K[1, 2] = b0, b1_, b2
    K[2, 0], K[2, 1], K[2, 2] = se_T * u0 + ce_T * c0_, se_T * u1 + ce_T * c1_, se_T * u2 + ce_T * c2_
    return rotvec_s(CBN, K)


@njit(**ALLOC_JIT)
def control_law(p, s, limit, ts, dt, e0, e1, e2_, w_ff, T, dxg, dzg, cant, G, J0, J1, J2, wh, delta_out, dy_,
                gr_, w_ff_yaw=0.0, Jxz=0.0, M_ff=0.0):
    """``control_law_w`` with its own scratch: p, s, limit, ts, dt, e0, e1, e2_, w_ff, T, dxg, dzg, cant, G, J0,
    J1, J2, wh, delta_out, dy_, gr_, w_ff_yaw, Jxz, M_ff as there (delta_out written); returns ``(delta_trim, b_y,
    commanded pitch acceleration, pitch saturated)``."""
    return control_law_w(p, s, limit, ts, dt, e0, e1, e2_, w_ff, T, dxg, dzg, cant, G, J0, J1, J2, wh, delta_out,
                         dy_, gr_, np.empty(36), np.empty((4, max(G, 1), 2)), w_ff_yaw, Jxz, M_ff)


@njit(**JIT)
def control_law_w(p, s, limit, ts, dt, e0, e1, e2_, w_ff, T, dxg, dzg, cant, G, J0, J1, J2, wh, delta_out, dy_,
                  gr_, w, g2, w_ff_yaw=0.0, Jxz=0.0, M_ff=0.0, a_ff=0.0, trim_d=math.nan, trim_b=0.0):
    """PI attitude loop and rate loop scheduled on K_v (``b_y/J_yy``), trim of the asymmetric thrust, control
    allocation to the G thrust lines (actuators: one per engine, or a lumped group), separation pre-trim (from
    ``p.pt_t0``), gimbal limits (G,) [rad] and anti-windup, for body errors e [rad] and pitch feed-forward w_ff
    [rad/s]. Writes delta_out (G,2) [rad]; returns ``(delta_trim [rad], b_y [N m/rad], commanded pitch
    acceleration [rad/s^2], pitch saturated)``.

    Allocation: pitch is the common deflection ``delta_trim + J_yy wdot_y / b_y`` (or the pre-trim pair); the
    yaw and roll accelerations become moments through the inertia tensor with its product J_xz, ``(Mx, Mz) =
    (J_xz wdot_z, J_zz wdot_z)`` for yaw and ``(J_xx wdot_x, J_xz wdot_x)`` for roll, allocated apart by the
    minimum-norm pseudo-inverse of the mount geometry with zero moment on the other axes (``allocate_s``:
    differential yaw of lines at different z, differential pitch of lines at different y). The product matters:
    the A.L.S. stack's booster beside the core gives |J_xz| = 1.27e8 kg m^2 at lift-off against J_xx = 6.25e7
    (principal axes 11 deg off the body axes), so a yaw moment alone rolls the vehicle at -J_xz/J_xx = 2.0 times
    its yaw acceleration; the J_xz wdot_z roll moment belongs to the yaw command and is not given up with roll.
    At a gimbal limit the roll part is scaled back first (``roll_scale_s``), pitch and yaw keep their command,
    then every deflection is clipped.

    Arguments: p the (1,) CTRL_PARAMS record; s this run's CTRL_STATE record (integ (3,) the PI integrators [rad
    s]), updated; limit (G,) gimbal limits [rad]; ts time since reset [s]; dt the frame [s]; e0, e1, e2_ the
    roll, pitch, yaw errors [rad]; w_ff [rad/s]; T (G,) thrusts [N]; dxg, dzg (G,) thrust-point offsets from the
    centre of mass [m]; cant (G,) pitch cant [rad]; G the number of thrust lines; J0, J1, J2 the principal
    inertias [kg m^2]; wh (3,) the estimated body rate [rad/s]; delta_out (G,2) the commanded deflections (pitch,
    yaw) [rad], written; dy_ (G,) the offsets along y [m]; gr_ (G,) the engine group of each line (the pre-trim
    holds the lines of group p.pt_g); w (>= 36) and g2 (4, >= G, 2) scratch (the allocation's, and the base
    command, roll part, pitch angle and running flag of each line), so that the block does not allocate;
    w_ff_yaw the yaw-rate feed-forward [rad/s] (the sideslip relief's turn); Jxz the product of inertia [kg m^2]
    (0: principal body axes); M_ff the pitch moment [N m] the common deflection also balances (the aerodynamic
    moment feed-forward, ``aero_trim_s``; 0: none): the pitch command is ``delta_trim + (J_yy wdot_y - M_ff)/b_y``;
    a_ff [rad/s^2] the commanded pitch acceleration fed forward (the kick's and the blends', ``cmd.a_ff``):
    ``wdot_y = K_N (w_c - w_hat) + a_ff``, so the rate loop does not lag a changing rate by wdot/K_N.
    trim_d, trim_b: ``pitch_trim_s(T, dxg, dzg, cant, G)`` if the caller has it (the onboard block's of this
    frame, ``onb.trim_ok``); NaN: solved here.
    """
    if math.isnan(trim_d):
        d_trim, b_y = pitch_trim_s(T, dxg, dzg, cant, G)
    else:
        d_trim, b_y = trim_d, trim_b
    wdc0, ii0 = pi_rate_s(e0, 0.0, s.integ[0], wh[0], p.K_P[0], p.K_I[0], p.K_N[0], dt, p.w_max[0])
    wdc1, ii1 = pi_rate_s(e1, w_ff, s.integ[1], wh[1], p.K_P[1], p.K_I[1], p.K_N[1], dt, p.w_max[1])
    wdc1 += a_ff
    wdc2, ii2 = pi_rate_s(e2_, w_ff_yaw, s.integ[2], wh[2], p.K_P[2], p.K_I[2], p.K_N[2], dt, p.w_max[2])
    by = b_y if abs(b_y) > 1.0 else 1.0
    dp = d_trim + (J1 * wdc1 - M_ff) / by
    # separation pre-trim: group gf ramped to its post-separation trim, the others take the moment
    pre = False
    gf = p.pt_g
    if ts >= p.pt_t0:
        for g in range(G):
            if gr_[g] != gf and T[g] > 0:
                pre = True
    d_fix = 0.0
    d_oth = 0.0
    if pre:
        frac = _clip((ts - p.pt_t0) / p.pt_ramp, 0.0, 1.0)
        d_fix = d_trim + frac * (p.pt_dpost - d_trim)
        d_oth = pitch_with_fixed_group_s(T, dxg, dzg, cant, G, J1 * wdc1 - M_ff, gf, d_fix, gr_)
    # pitch: the common deflection (or the pre-trim pair); roll and yaw: the minimum-norm allocation of the
    # moments to every line's pitch and yaw deflections with no pitch moment (allocate_s), each axis apart so
    # that roll can be scaled back alone at a gimbal limit
    base = g2[0]
    rollp = g2[1]
    ep = g2[2, :, 0]
    on = g2[3, :, 0]              # 1.0: thrust > 0
    for g in range(G):
        rawp = dp
        if pre:
            rawp = d_fix if gr_[g] == gf else d_oth
        base[g, 0] = rawp
        ep[g] = cant[g] + rawp
        on[g] = 1.0 if T[g] > 0 else 0.0
    # the yaw and the roll moments on one factorisation of the lines' geometry (allocate_w = factor + solve)
    _n_ax, e_l, ce, se = allocate_factor_w(T, dxg, dy_, dzg, ep, G, w)
    allocate_solve_w(T, dxg, dy_, dzg, ep, G, Jxz * wdc2, 0.0, J2 * wdc2, delta_out, w, e_l, ce, se)
    for g in range(G):
        base[g, 0] += delta_out[g, 0]
        base[g, 1] = delta_out[g, 1]
    allocate_solve_w(T, dxg, dy_, dzg, ep, G, J0 * wdc0, 0.0, Jxz * wdc0, rollp, w, e_l, ce, se)
    k = roll_scale_s(base, rollp, limit, on, G)
    s.k_roll = k
    sat_p = False
    sat_y = False
    sat_r = k < 1.0
    for g in range(G):
        lim = limit[g]
        rawp = base[g, 0] + k * rollp[g, 0]
        rawy = base[g, 1] + k * rollp[g, 1]
        cp = _clip(rawp, -lim, lim)
        cy = _clip(rawy, -lim, lim)
        delta_out[g, 0] = cp
        delta_out[g, 1] = cy
        if T[g] > 0:
            if cp != rawp:
                sat_p = True
            if cy != rawy:
                sat_y = True
    # anti-windup: undo the integration on an axis clipped in the direction of its demand (roll: also when its
    # command was scaled back)
    s.integ[0] = s.integ[0] if ((sat_y or sat_r) and _sign(e0) == _sign(wdc0)) else ii0
    s.integ[1] = s.integ[1] if (sat_p and _sign(e1) == _sign(wdc1)) else ii1
    s.integ[2] = s.integ[2] if (sat_y and _sign(e2_) == _sign(wdc2)) else ii2
    return d_trim, b_y, wdc1, sat_p


@njit(**JIT)
def aero_trim_s(p, s, dt, phase, M_aero_y):
    """The aerodynamic pitch moment [N m] the pitch trim balances (feed-forward): ``p.ma_ff`` times the estimated
    aerodynamic moment (``gnc.navigation.filters.estimate``: the sensed aerodynamic force at the onboard centre of
    pressure) low-passed with ``p.ma_tau`` (ZOH, ``a = exp(-dt/tau)``), in phases 1-3 and before the separation
    pre-trim starts; after that the input is zero and the feed-forward decays with the same filter.

    Why: the trim nulls the thrust moment only, so the PI integrator carries the aerodynamic moment of the
    unstable vehicle; against its ramp (dM_a/dt = 0.75-1.7e6 N m/s at 22-36 s on the A.L.S.) the loop follows
    with the steady error (dM_a/dt) / (J_yy K_N K_I), 0.12-0.15 deg of angle of attack. Fed forward, the
    integrator carries only the filter's lag ``tau dM_a/dt``, a constant on a ramp: no steady error.

    Arguments: p the CTRL_PARAMS record (ma_ff, ma_tau, pt_t0); s this run's CTRL_STATE record (ma_x), updated;
    dt the frame [s]; phase the guidance phase (1-4); M_aero_y the estimated aerodynamic pitch moment [N m].
    Returns the moment fed forward [N m]."""
    if p.ma_ff <= 0.0:
        return 0.0
    u = M_aero_y if (phase <= 3.0 and math.isfinite(M_aero_y)) else 0.0
    a = math.exp(-dt / p.ma_tau) if p.ma_tau > 0 else 0.0
    s.ma_x = a * s.ma_x + (1.0 - a) * u
    return p.ma_ff * s.ma_x


@njit(**JIT)
def damping_trim_s(p, onb, est):
    """The aerodynamic pitch rate-damping moment [N m] the pitch trim balances (feed-forward, every phase):
    ``p.md_ff`` times the onboard model's damping at the estimated pitch rate, ``k_damp[1] rho V w_hat_y``
    (``gnc.scalar.rho_v``), the moment the rate estimator already predicts with.

    Why: the trim balances the thrust moment and the estimated aerodynamic force's moment (``aero_trim_s``) but
    not the damping, a pure moment the sensed force does not show (0.6-2.5e6 N m on the A.L.S. pitch axis at
    20-60 s along the gravity turn's pitch rate); the PI integrator carried it with a lag, the kick-end blend's
    pitch error. Balanced, the rate loop's closed-loop damping is K_N itself (the design's) instead of K_N + |M_q|:
    the margins study judges it with the damping in the plant (``gnc.control.margins``).

    Arguments: p the CTRL_PARAMS record (md_ff; ``control`` calls this only when md_ff > 0); onb, est the onboard
    and estimator messages (k_damp, rho; q_hat, w_hat)."""
    return p.md_ff * (onb.k_damp[1] * _rho_v(onb.rho, est.q_hat) * est.w_hat[1])


@njit(**JIT)
def blend_direction_s(p, s, dt, nav, onb, u_tgt, u_out):
    """Smooth phase-4 engagement: the thrust direction flown, u_out (3,) (ECI unit vector), turned from the one
    of the previous frame towards the guidance's u_tgt along the great circle with the turn rate w limited to
    ``p.u_rate`` and its change to ``p.u_acc`` per second (a trapezoidal rate profile that also brakes: w^2 <=
    2 u_acc * remaining angle); at the first phase-4 frame it starts from the present trimmed thrust axis (the
    phase-3 command), so the attitude loop never sees a step. Once the two agree it follows u_tgt (PEG's own
    rate, ~0.1 deg/s, is far below the limit).

    Arguments: p the CTRL_PARAMS record (u_rate, u_acc, p4_thrust); s this run's CTRL_STATE record (u_cmd,
    u_valid, u_w), updated; dt the frame [s]; nav, onb the navigation and onboard messages (attitude, eps_T);
    u_tgt (3,) the guidance's direction (ECI); u_out (3,) the direction flown, written."""
    if not s.u_valid:
        e4 = onb.eps_T if p.p4_thrust else 0.0
        C = nav.C_BI
        tb0, tb2 = math.cos(e4), math.sin(e4)
        for k in range(3):
            s.u_cmd[k] = C[0, k] * tb0 + C[2, k] * tb2
        s.u_valid = True
        s.u_w = 0.0
    a0, a1, a2 = s.u_cmd[0], s.u_cmd[1], s.u_cmd[2]
    b0, b1, b2 = u_tgt[0], u_tgt[1], u_tgt[2]
    nb = math.sqrt(b0 * b0 + b1 * b1 + b2 * b2)
    if nb > 0:
        b0, b1, b2 = b0 / nb, b1 / nb, b2 / nb
    cth = _clip(a0 * b0 + a1 * b1 + a2 * b2, -1.0, 1.0)
    ang = math.acos(cth)
    w = min(s.u_w + p.u_acc * dt, p.u_rate, math.sqrt(2.0 * p.u_acc * ang))
    step = w * dt
    if step >= ang or ang < 1e-12:
        u0, u1, u2 = b0, b1, b2
        w = ang / dt if dt > 0 else 0.0
    else:
        # rotate a towards b by `step` in their plane
        c0, c1, c2 = b0 - cth * a0, b1 - cth * a1, b2 - cth * a2
        nc = math.sqrt(c0 * c0 + c1 * c1 + c2 * c2)
        c0, c1, c2 = c0 / nc, c1 / nc, c2 / nc
        cs, sn = math.cos(step), math.sin(step)
        u0, u1, u2 = cs * a0 + sn * c0, cs * a1 + sn * c1, cs * a2 + sn * c2
    s.u_w = min(w, p.u_rate)
    s.u_cmd[0], s.u_cmd[1], s.u_cmd[2] = u0, u1, u2
    u_out[0], u_out[1], u_out[2] = u0, u1, u2


@njit(**JIT)
def peg_sideslip_limit_s(b_cap, q_floor, nav, est, u, wind, kw=1.0):
    """Yaw steering phased in as Q falls (phase 4): the guidance direction u (3,) (ECI unit vector) turned about
    the local vertical, in place, so that the sideslip of the attitude flown along it (trimmed thrust axis on u,
    body y horizontal: ``attitude_errors_w``) obeys ``|beta| <= b_cap max(1, q_floor / Q_hat)``; its elevation is
    kept.

    Why: PEG's direction leaves the air-relative velocity's vertical plane at engagement by about 2 deg in yaw (the
    target plane and the Earth's rotation) and then yaws further at ~0.03 deg/s; the angle between them is the
    sideslip, which grew until Q fell below 10 Pa (2.8 deg nominally at 183 s, 3.8 deg with thrust -2 % at 226 s,
    where the slower vehicle is still in the air). With the bound the yaw out of the relative wind is clipped to
    b_cap while the air loads the vehicle and released as Q falls below q_floor (the bound grows as 1/Q_hat, so
    the yaw is phased in continuously); PEG steers on from the state it meets. The lateral load at the bound is
    Q b_cap: 2 deg at the 2.3 kPa of the thrust -2 % flight's engagement is 4,700 Pa deg (98 psf-deg), 3.6 % of
    the 2,750 psf-deg Q-alpha limit.

    Exact for the commanded attitude: with body y = unit(down x u) horizontal, ``sin beta = cos(gamma) sin(chi -
    psi_u)`` (chi, gamma the heading and flight-path angle of the air-relative velocity v_N - wind, psi_u the
    heading of u), so the heading difference is clipped to ``asin(sin(beta_max) / cos(gamma))``.

    Arguments: b_cap the bound [rad] (<= 0: none), q_floor [Pa]; nav (C_BI, C_BN, v_N), est (q_hat) the messages;
    u (3,) the direction, updated; wind (3,) the wind estimate [m/s, NED]; kw the weight of the wind in the relative wind (1: wind; 0: the
    navigated velocity)."""
    q = est.q_hat
    if not (b_cap > 0.0 and q > 0.0 and math.isfinite(q)):
        return
    b_max = b_cap * max(1.0, q_floor / q)
    if b_max >= 0.5 * math.pi:
        return
    v0, v1, v2 = nav.v_N[0] - kw * wind[0], nav.v_N[1] - kw * wind[1], nav.v_N[2] - kw * wind[2]
    vh = math.sqrt(v0 * v0 + v1 * v1)
    V = math.sqrt(vh * vh + v2 * v2)
    if not (vh > 1.0):
        return
    s_lim = math.sin(b_max) * V / vh
    if s_lim >= 1.0:
        return
    d_max = math.asin(s_lim)
    n0, n1, n2 = eci_to_ned_s(nav.C_BI, nav.C_BN, u[0], u[1], u[2])
    h = math.sqrt(n0 * n0 + n1 * n1)
    if h < 1e-9:
        return
    chi = math.atan2(v1, v0)
    d = math.atan2(n1, n0) - chi
    d = math.atan2(math.sin(d), math.cos(d))
    if abs(d) <= d_max:
        return
    psi = chi + (d_max if d > 0 else -d_max)
    ned_to_eci_s(nav.C_BI, nav.C_BN, h * math.cos(psi), h * math.sin(psi), n2, u)


@njit(**JIT)
def control(p, s, tab, ts, dt, nav, onb, est, cmd, delta_out):
    """Control block: attitude errors from the guidance command (``attitude_errors_s``), then ``control_law``
    with the modelled thrust and the scheduled inertia; in phase 4 the guidance direction is first held near the
    relative wind while Q is up (``peg_sideslip_limit_s``) and rate-limited from the phase-3 command
    (``blend_direction_s``). Returns ``(delta_trim [rad], pitch saturated)``.

    Block arguments: p the (1,) CTRL_PARAMS record; s this run's CTRL_STATE record (integ (3,) [rad s], the
    phase-4 direction flown), updated; tab the onboard tables (pack_onboard: the engine groups' geometry, cant and
    limits); ts time since reset [s]; dt the frame [s]; nav, onb, est, cmd the messages of the earlier blocks
    (gnc.fsw.messages; cmd.u_I is replaced by the direction flown); delta_out (G,2) the commanded deflections [rad],
    written.
    """
    # the phase-4 sideslip bound: its relative wind is the navigated velocity minus p.b4_kw times the guidance's wind
    # estimate held from Q_hat 5 kPa (cmd.vf_wind, written by the steering block in every phase), or the estimator's
    # where none is held (no such steering block); the flight software's default weight is 0 (peg_sideslip_wind:
    # above 35 km the held estimate is air-data error, not wind)
    if cmd.steer_dir and p.b4 > 0.0:
        peg_sideslip_limit_s(p.b4, p.q4, nav, est, cmd.u_I, cmd.vf_wind if cmd.vf_held else est.wind, p.b4_kw)
    if cmd.steer_dir and p.u_rate < math.inf:
        u = s.sc_u
        blend_direction_s(p, s, dt, nav, onb, cmd.u_I, u)
        cmd.u_I[0], cmd.u_I[1], cmd.u_I[2] = u[0], u[1], u[2]
    # the scratch of the attitude errors and the control law: the state record's (no allocation per frame)
    K = s.sc_K
    w = s.sc_w
    g2 = s.sc_g2
    e0, e1, e2_ = attitude_errors_w(nav, onb, cmd, p.az, p.p4_thrust, K, p.caz, p.saz)
    # the sideslip relief: a yaw offset on the azimuth-hold yaw error, its rate fed forward to the yaw rate loop
    yr, w_ff_yaw = yaw_relief_step_s(s, cmd, e2_, dt)
    e2_ += yr
    # the aerodynamic pitch moment fed forward into the trim, before the separation pre-trim (its own pair of
    # deflections takes over there)
    M_ff = aero_trim_s(p, s, dt, cmd.phase if ts < p.pt_t0 else 4.0, est.M_aero[1])
    # and the onboard model's aerodynamic rate damping at the estimated pitch rate (every phase; 0 when md_ff = 0)
    if p.md_ff > 0.0:
        M_ff += damping_trim_s(p, onb, est)
    d_trim, _b, _w, sat_p = control_law_w(p, s, tab.acts[:, 5], ts, dt, e0, e1, e2_, cmd.w_ff, onb.thrust, onb.dx,
                                          onb.dz, onb.cant, onb.n_act, onb.J[0], onb.J[1], onb.J[2], est.w_hat,
                                          delta_out, onb.dy, onb.act_g, w, g2, w_ff_yaw, onb.Jxz, M_ff,
                                          cmd.a_ff if not cmd.steer_dir else 0.0,
                                          onb.trim_d if onb.trim_ok else math.nan, onb.trim_b)
    return d_trim, sat_p


from gnc.navigation.strapdown import rotvec_s  # noqa: E402


def _groups(x, n, G):
    return np.ascontiguousarray(np.broadcast_to(np.asarray(x, float), (n, G)))


def pitch_trim(T: np.ndarray, dx: np.ndarray, dz: np.ndarray, cant: np.ndarray):
    """``pitch_trim_s`` on a batch: T (N,G) [N]; dx, dz (N,G) or (G,) [m] thrust point minus centre of mass;
    cant (G,) [rad]. Returns ``(delta_trim (N,), b_y (N,) = dM_y/d delta [N m/rad])``."""
    T = np.atleast_2d(np.asarray(T, float))
    n, G = T.shape
    dx, dz, c = _groups(dx, n, G), _groups(dz, n, G), _groups(cant, n, G)
    out = np.array([pitch_trim_s(T[i], dx[i], dz[i], c[i], G) for i in range(n)]).reshape(n, 2)
    return out[:, 0], out[:, 1]


def pitch_with_fixed_group(T, dx, dz, cant, M_y, g_fix: int, delta_fix):
    """Pitch deflections (N,G) [rad] giving the thrust pitch moment M_y [N m] (N,) with group ``g_fix`` held at
    ``delta_fix`` (N,) and the other groups sharing one deflection (``pitch_with_fixed_group_s``).

    Arguments: T (N,G) thrusts [N]; dx, dz (N,G) thrust-point offsets from the centre of mass [m]; cant (G,)
    pitch cant [rad]; M_y (N,) [N m]; g_fix the held group; delta_fix (N,) [rad].
    """
    T = np.atleast_2d(np.asarray(T, float))
    n, G = T.shape
    dx, dz, c = _groups(dx, n, G), _groups(dz, n, G), _groups(cant, n, G)
    My = np.broadcast_to(np.asarray(M_y, float), (n,))
    df = np.broadcast_to(np.asarray(delta_fix, float), (n,))
    out = np.empty((n, G))
    for i in range(n):
        out[i] = pitch_with_fixed_group_s(T[i], dx[i], dz[i], c[i], G, My[i], int(g_fix), df[i],
                                          np.arange(G, dtype=np.int64))
        out[i, g_fix] = df[i]
    return out


def allocate_yaw_roll(T: np.ndarray, dx: np.ndarray, dz: np.ndarray, Mx: np.ndarray, Mz: np.ndarray):
    """Yaw deflections (N,G) [rad] giving roll moment Mx and yaw moment Mz [N m] (``allocate_yaw_roll_s``,
    minimum norm; one effective group: yaw only).

    Arguments: T (N,G) thrusts [N]; dx, dz (N,G) offsets from the centre of mass [m]; Mx, Mz (N,) roll and yaw
    moments [N m].
    """
    T = np.atleast_2d(np.asarray(T, float))
    n, G = T.shape
    dx, dz = _groups(dx, n, G), _groups(dz, n, G)
    Mx = np.broadcast_to(np.asarray(Mx, float), (n,))
    Mz = np.broadcast_to(np.asarray(Mz, float), (n,))
    out = np.empty((n, G))
    for i in range(n):
        l1, l2 = allocate_yaw_roll_s(T[i], dx[i], dz[i], G, Mx[i], Mz[i])
        out[i] = -dz[i] * T[i] * l1 + dx[i] * T[i] * l2
    return out


def pi_rate_law(e, w_ff, integ, w_hat, Kp, Ki, Kn, dt, w_max=np.inf):
    """``pi_rate_s`` on (N,3) arrays (gains (3,)): returns ``(wdot_c, integ_next)``.

    Arguments: e (N,3) attitude errors [rad]; w_ff (N,3) feed-forward [rad/s]; integ (N,3) integrators; w_hat
    (N,3) estimated rates [rad/s]; Kp, Ki, Kn (3,) gains [1/s, 1/s^2, 1/s]; dt the frame [s]; w_max (3,)
    [rad/s].
    """
    f = np.vectorize(lambda a, b, c, d, kp, ki, kn, wm: pi_rate_s(a, b, c, d, kp, ki, kn, float(dt), wm),
                     otypes=[float, float])
    return f(e, w_ff, integ, w_hat, Kp, Ki, Kn, w_max)


@njit(**ALLOC_JIT)
def _control_batch(p, S, limit, dt, e, w_ff, T, dx, dz, cant, J, wh, delta, info, dy, grp, Jxz):
    for i in range(S.shape[0]):
        d, b, w, sat = control_law(p, S[i], limit, -math.inf, dt, e[i, 0], e[i, 1], e[i, 2], w_ff[i, 1], T[i], dx,
                                   dz, cant, T.shape[1], J[0], J[1], J[2], wh[i], delta[i], dy, grp, w_ff[i, 2], Jxz)
        info[i, 0], info[i, 1], info[i, 2], info[i, 3] = d, b, w, 1.0 if sat else 0.0


class AttitudeController:
    """The control law (``control_law``) for a batch with given errors: ``reset(n)``, then
    ``step(e, w_ff, w_hat, J_diag, T, dx, dz, cant_pitch, limit) -> (delta_cmd (N,G,2), info)``.

    Arguments: gains the AttitudeGains; dt the frame [s].
    """

    def __init__(self, gains: AttitudeGains | None = None, dt: float = 0.1):
        self.g = gains or AttitudeGains()
        self.params = control_params(self.g, 0.0)
        self.dt = float(dt)

    def reset(self, n: int):
        self.state = np.zeros(n, CTRL_STATE)
        self.integ = self.state["integ"]

    def step(self, e, w_ff, w_hat, J_diag, T, dx, dz, cant_pitch, limit, dy=None, groups=None, Jxz=0.0):
        """e, w_ff, w_hat (N,3) [rad, rad/s] (w_ff: the pitch and yaw components are used); J_diag (3,) [kg m^2];
        T (N,G) [N] per thrust line (actuator); dx, dz (G,) [m] thrust points relative to the centre of mass;
        cant_pitch, limit (G,) [rad]; dy (G,) [m] (default 0); groups (G,) the engine group of each line
        (default: each its own), for the separation pre-trim; Jxz the product of inertia [kg m^2]."""
        T = np.ascontiguousarray(np.asarray(T, float))
        n, G = T.shape
        delta = np.zeros((n, G, 2))
        info = np.zeros((n, 4))
        f = lambda x: np.ascontiguousarray(np.asarray(x, float))
        dy = np.zeros(G) if dy is None else f(dy)
        grp = np.arange(G, dtype=np.int64) if groups is None else np.ascontiguousarray(groups, np.int64)
        _control_batch(self.params[0], self.state, f(limit), self.dt, f(e), f(w_ff), T, f(dx), f(dz), f(cant_pitch),
                       f(J_diag), f(w_hat), delta, info, dy, grp, float(Jxz))
        return delta, {"delta_trim": info[:, 0], "b_y": info[:, 1], "wdot_c": np.stack(
            [np.zeros(n), info[:, 2], np.zeros(n)], axis=1), "sat_pitch": info[:, 3] > 0.5}
