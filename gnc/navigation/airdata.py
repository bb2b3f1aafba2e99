"""Air data from the IMU (thesis 3.4.3-3.4.4): aerodynamic angle of attack, horizontal wind and dynamic pressure.

No air-data probe: the aerodynamic force is what the accelerometers sense minus the thrust the flight software
computes from its own model (``F_aero_B = m f_B - sum T_g u_g(cant + delta_measured)``). Its normal component
``|F_N| = Q S CN(alpha, M)`` fixes the *product* of dynamic pressure and normal-force coefficient; the direction of
``F_N`` in the body y-z plane gives the plane of the cross-flow. Two unknowns remain, Q and alpha. They are
closed by the assumption that the wind is horizontal (Earth-relative, as in the simulation and the thesis): the
air-relative velocity ``V_rel u_rel`` and the navigated Earth-relative velocity ``v_E`` have the same vertical
component, so ``V_rel = v_E,down / u_rel,down``. A few fixed-point iterations solve the pair

    alpha = CN^-1(|F_N| / (Q S), M),   u_rel = C_NB (cos alpha, sin alpha c_B),   Q = rho (v_E,d / u_rel,d)^2 / 2

(loop gain ``2 alpha cot(gamma_air)``, about 0.2 at max Q, so two iterations from the previous frame's value give
well under 1 % in Q). The horizontal wind follows as ``w = v_E - V_rel u_rel``. When the normal force is too small
to be measured (low Q, lift-off) or the flight is nearly horizontal, the estimates fall back smoothly to the
no-wind values (``alpha = alpha_att``, ``Q = rho |v_E - w_prev|^2/2``).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from gnc.control.onboard import alpha_from_cn_s
from gnc.scalar import BLOCK_JIT, clip as _clip

JIT = dict(BLOCK_JIT)   # no reference counting, no division checks: gnc.scalar.BLOCK_JIT

AIR_PARAMS = np.dtype([("v_min", "f8"), ("q_min", "f8"), ("ud_min", "f8"), ("wind_max", "f8"), ("n_iter", "i8"),
                       ("stage_hold", "f8")], align=True)
"""Air-data parameters: speed [m/s] over which alpha_att is faded in; dynamic pressure [Pa] below which the
aerodynamic solution is not used (faded in up to twice it); min |vertical component| of u_rel for the
horizontal-wind closure; largest plausible wind [m/s]; fixed-point iterations; hold [s] after an engine-running
discrete changes (staging: the sensed force of that frame does not match the schedule)."""

AIR_STATE = np.dtype([("on_mask", "f8"), ("t_stage", "f8")], align=True)
"""Engine-running discretes of the previous frame (bit mask; -1 before the first) and the time they changed."""


def air_params(q_min_pa: float = 500.0, staging_hold_s: float = 1.0, v_min: float = 30.0, ud_min: float = 0.2,
               wind_max_m_s: float = 120.0, n_iter: int = 2) -> np.ndarray:
    """(1,) AIR_PARAMS record. Arguments: q_min_pa the dynamic pressure [Pa] below which the aerodynamic solution
    is not used (faded in up to twice it); staging_hold_s the hold [s] after the engine-running discretes
    change; v_min the speed [m/s] over which alpha_att is faded in; ud_min the smallest |vertical component| of
    the relative-velocity direction for the horizontal-wind closure; wind_max_m_s the largest plausible wind
    [m/s]; n_iter the fixed-point iterations of the closure."""
    p = np.zeros(1, AIR_PARAMS)
    p["v_min"], p["q_min"], p["ud_min"], p["wind_max"], p["n_iter"], p["stage_hold"] = (
        v_min, q_min_pa, ud_min, wind_max_m_s, n_iter, staging_hold_s)
    return p


def air_state(n: int) -> np.ndarray:
    """(n,) AIR_STATE records at their initial values (no engine discretes seen, no staging). Arguments: n the
    number of runs."""
    s = np.zeros(n, AIR_STATE)
    s["on_mask"] = -1.0
    s["t_stage"] = -np.inf
    return s


@njit(**JIT)
def _finite33(C):
    """All nine entries of the 3x3 matrix C finite."""
    for i in range(3):
        for j in range(3):
            if not math.isfinite(C[i, j]):
                return False
    return True


@njit(**JIT)
def alpha_attitude_s(C_BN, v_N, v_min):
    """Attitude (no-wind) pitch-plane angle of attack [rad] ``atan2(v_z, v_x)`` of the Earth-relative velocity
    in body axes (eq. 3.8 with alpha_w = 0), faded in from 0 at rest to full weight at v_min [m/s]; and |v_N|.

    Arguments: C_BN (3,3) body from north-east-down; v_N (3,) Earth-relative velocity NED [m/s]; v_min [m/s].
    """
    vbx = C_BN[0, 0] * v_N[0] + C_BN[0, 1] * v_N[1] + C_BN[0, 2] * v_N[2]
    vbz = C_BN[2, 0] * v_N[0] + C_BN[2, 1] * v_N[1] + C_BN[2, 2] * v_N[2]
    VE = math.sqrt(v_N[0] * v_N[0] + v_N[1] * v_N[1] + v_N[2] * v_N[2])
    return math.atan2(vbz, max(vbx, 1e-9)) * _clip(VE / v_min, 0.0, 1.0), VE


@njit(**JIT)
def air_data(p, s, tab, t, first, dt, nav, onb, wind_prev, engine_on, air):
    """Air-data block: aerodynamic force = sensed specific force (mid-frame body axes) x mass - modelled
    thrust; the horizontal-wind closure for Q and alpha (module text); the weight of that solution (faded in
    with Q and with |u_rel,d|, zero while implausible or in the staging hold). wind_prev (3,) the previous wind
    estimate (NED); engine_on (G,). Fills air (``gnc.fsw.messages.AIR``).

    Block arguments: p the (1,) AIR_PARAMS record; s this run's AIR_STATE record, updated; tab the onboard
    tables (gnc.control.onboard.pack_onboard: CN table for the angle of attack); t the time [s]; first True in
    the first frame; dt the frame [s]; nav (gnc.fsw.messages.NAV) and onb (ONBOARD) the messages of the earlier
    blocks.
    """
    C = nav.C_BI
    dv = nav.dv_I
    if first:
        Fax = Fay = Faz = 0.0
    else:
        ph0, ph1, ph2 = nav.dphi_B[0], nav.dphi_B[1], nav.dphi_B[2]
        ux = C[0, 0] * dv[0] + C[0, 1] * dv[1] + C[0, 2] * dv[2]
        uy = C[1, 0] * dv[0] + C[1, 1] * dv[1] + C[1, 2] * dv[2]
        uz_ = C[2, 0] * dv[0] + C[2, 1] * dv[1] + C[2, 2] * dv[2]
        # the vehicle turned by dphi over the frame: the increment in the mid-frame body axes
        fbx = (ux + 0.5 * (ph1 * uz_ - ph2 * uy)) / dt
        fby = (uy + 0.5 * (ph2 * ux - ph0 * uz_)) / dt
        fbz = (uz_ + 0.5 * (ph0 * uy - ph1 * ux)) / dt
        Fax = onb.m * fbx - onb.F_thr[0]
        Fay = onb.m * fby - onb.F_thr[1]
        Faz = onb.m * fbz - onb.F_thr[2]
    air.F_aero[0], air.F_aero[1], air.F_aero[2] = Fax, Fay, Faz
    CBN = nav.C_BN
    vN = nav.v_N
    alpha_att, _VE = alpha_attitude_s(CBN, vN, p.v_min)
    wpn, wpe, wpd = wind_prev[0], wind_prev[1], wind_prev[2]
    r0 = vN[0] - wpn
    r1 = vN[1] - wpe
    r2_ = vN[2] - wpd
    V = math.sqrt(r0 * r0 + r1 * r1 + r2_ * r2_)
    rho = onb.rho
    a_snd = onb.a_snd
    q = 0.5 * rho * V * V
    V0 = V
    q0_ = q
    Fn = math.hypot(Fay, Faz)
    Fns = max(Fn, 1e-9)
    cyf = -Fay / Fns
    czf = -Faz / Fns
    vd = vN[2]
    cfg = onb.cfg
    Sref = tab.a_S[cfg]
    nM = tab.a_n[cfg, 0]
    nA = tab.a_n[cfg, 1]
    ok = True
    sa = 0.0
    at = 0.0
    uN0 = uN1 = uN2 = 0.0
    # below q_min the solution's weight is zero (wgt below), so the closure's values are multiplied by zero: with
    # finite inputs (finite products) and non-zero values to add them to (no signed-zero question) the outputs
    # are exactly V0, the previous wind and alpha_att, and the iterations are skipped (about two thirds of an
    # ascent is above the air); anything else runs them
    n_it = p.n_iter
    if (q0_ <= p.q_min and wpn != 0.0 and wpe != 0.0 and alpha_att != 0.0 and V0 != 0.0
            and math.isfinite(Fn) and math.isfinite(V0) and math.isfinite(a_snd) and math.isfinite(vN[0])
            and math.isfinite(vN[1]) and math.isfinite(vd) and _finite33(CBN)):
        n_it = 0
    for _ in range(n_it):
        mach = V / max(a_snd, 1.0)
        cn = Fn / (max(q, 1.0) * Sref)
        at = alpha_from_cn_s(tab.a_mach[cfg], tab.a_alpha[cfg], tab.a_CN[cfg], nM, nA, mach, cn)
        sa = math.sin(at)
        ub0 = math.cos(at)
        ub1 = sa * cyf
        ub2 = sa * czf
        uN0 = CBN[0, 0] * ub0 + CBN[1, 0] * ub1 + CBN[2, 0] * ub2
        uN1 = CBN[0, 1] * ub0 + CBN[1, 1] * ub1 + CBN[2, 1] * ub2
        uN2 = CBN[0, 2] * ub0 + CBN[1, 2] * ub1 + CBN[2, 2] * ub2
        ok = (abs(uN2) > p.ud_min) and (vd * uN2 > 0)
        Vn = vd / uN2 if ok else V
        V = _clip(Vn, 0.5 * V, 2.0 * V + 1.0)
        q = 0.5 * rho * V * V
    if n_it == 0:          # what the iterations would give here (their weight is zero: the comment above them)
        wrn, wre, ok = wpn, wpe, False
    else:
        wrn = vN[0] - V * uN0
        wre = vN[1] - V * uN1
        ok = ok and (wrn * wrn + wre * wre < p.wind_max * p.wind_max)
    mask = 0.0
    for g in range(onb.n_groups):
        if engine_on[g]:
            mask += 2.0 ** g
    if s.on_mask >= 0.0 and mask != s.on_mask:
        s.t_stage = t
    s.on_mask = mask
    if t - s.t_stage < p.stage_hold:
        ok = False
    wgt = _clip(q0_ / p.q_min - 1.0, 0.0, 1.0) * _clip(abs(uN2) / p.ud_min - 1.0, 0.0, 1.0) * (1.0 if ok else 0.0)
    V = wgt * V + (1.0 - wgt) * V0
    air.mach = V / max(a_snd, 1.0)
    alpha_aero = math.atan2(sa * czf, math.cos(at))
    air.wind_raw[0] = wgt * wrn + (1.0 - wgt) * wpn
    air.wind_raw[1] = wgt * wre + (1.0 - wgt) * wpe
    air.wind_raw[2] = (1.0 - wgt) * wpd
    air.alpha_in = wgt * alpha_aero + (1.0 - wgt) * alpha_att
    air.alpha_att = alpha_att
    air.weight = wgt


def alpha_attitude(v_rel_N: np.ndarray, C_BN: np.ndarray, v_min: float = 30.0):
    """Attitude-based (no-wind) pitch-plane angle of attack [rad] (N,) and Earth-relative speed [m/s]
    (``alpha_attitude_s``): at lift-off the angle of attack is undefined and is reported as zero.

    Arguments: v_rel_N (N,3) Earth-relative velocity NED [m/s]; C_BN (N,3,3) body from NED; v_min [m/s] the
    speed over which the angle is faded in from zero.
    """
    v = np.asarray(v_rel_N, float).reshape(-1, 3)
    C = np.asarray(C_BN, float).reshape(-1, 3, 3)
    out = np.array([alpha_attitude_s(C[i], v[i], float(v_min)) for i in range(v.shape[0])]).reshape(-1, 2)
    return out[:, 0], out[:, 1]


