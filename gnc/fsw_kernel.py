"""Compiled frame of the atmospheric flight software (numba), the fast backend of ``gnc.fsw_ascent``.

One call runs steps 1-7 of ``gnc.fsw_ascent`` (navigation, onboard model, air data, estimators, guidance, control)
for every trajectory of the batch with plain float arithmetic, so a frame costs microseconds instead of the
~1 ms of the numpy reference. It is a line-by-line transcription of the numpy pure functions (``strapdown``,
``airdata``, ``filters``, ``guidance.atmospheric``, ``control.attitude``); ``tests/test_atmospheric_closed_loop``
checks that both backends give the same commands, estimates and events over a closed-loop flight.

Packing (built once by ``AscentFlightSoftware``):
  P (float64[NP]) scalar parameters, indices ``IP``; tables: mass (K,7), cfg (K,), groups (G,8) [x, y, z, cant_p,
  cant_y, limit, actuator tau, actuator rate], thr (G,2) [Tvac, Aexit], atm (H,3), aero mach (C,nM), alpha (C,nA), CN (C,nM,nA),
  xcp (C,nM,nA), aero_i (C,3) [nM, nA, -], aero_S (C,).
  State S (N, NS) float64, indices ``IS``.
Telemetry columns: ``TELE``.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from flightsim.frames import dcm_from_quat_s

JIT = dict(cache=True, nogil=True, fastmath=False)

_P_NAMES = ("a", "e2", "f", "mu", "j2", "omega", "caz", "saz", "az", "alt0", "dt_tab",
            "h_top", "dh", "v_min", "q_min", "ud_min", "wind_max", "n_iter",
            "r_a", "r_b1", "r_b2",
            "a11", "a12", "a21", "a22", "ab1", "ab2", "ac1", "ac2", "ad",
            "d_a", "d_b", "w_a", "w_b",
            "h_rise", "th0", "thf", "T_kick", "shape", "alpha1", "alpha2", "qa_lim", "alpha_max", "t_end", "q_end",
            "Kn0", "Kn1", "Kn2", "Kp0", "Kp1", "Kp2", "Ki0", "Ki1", "Ki2", "wm0", "wm1", "wm2", "thrust_ref",
            "acc_gain", "sep_t0", "sep_t1", "alpha_sep", "pt_t0", "pt_ramp", "pt_g", "pt_dpost",
            "stage_hold", "p4_thrust", "ff_tau")
IP = {n: i for i, n in enumerate(_P_NAMES)}
NP = len(_P_NAMES)

_S_NAMES = ("rx", "ry", "rz", "vx", "vy", "vz",
            "c00", "c01", "c02", "c10", "c11", "c12", "c20", "c21", "c22", "has_prev",
            "xr0", "xr1", "xr2", "xa0", "xa1", "dir_d", "wn", "we", "wd", "dir_n", "dir_e",
            "phase", "t_kick0", "lim_started", "lr_active", "q_max", "theta_hold", "i0", "i1", "i2",
            "gam_prev", "alim_x", "t_prev", "on_mask", "t_stage")
IS = {n: i for i, n in enumerate(_S_NAMES)}
NS = len(_S_NAMES)

TELE = ("phase", "alpha_hat_rad", "alpha_aero_rad", "alpha_att_rad", "q_hat_Pa", "qalpha_hat_Pa_rad",
        "alpha_lim_rad", "load_relief", "mach_hat", "wind_hat_N_m_s", "wind_hat_E_m_s", "theta_hat_rad",
        "eps_thrust_rad", "theta_cmd_rad", "e_pitch_rad", "w_hat_y_rad_s", "accdir_pitch_hat_rad", "e_accdir_rad",
        "delta_trim_rad", "sat_pitch", "h_rise_m", "alt_hat_m", "airdata_weight")
IT = {n: i for i, n in enumerate(TELE)}

SHAPES = {"accel": 0.0, "bucket": 1.0, "new_alpha": 2.0}


@njit(**JIT)
def _clip(x, lo, hi):
    return lo if x < lo else (hi if x > hi else x)


@njit(**JIT)
def _sign(x):
    return 1.0 if x > 0 else (-1.0 if x < 0 else 0.0)


@njit(**JIT)
def _alpha_from_cn(M, A, CN, nM, nA, mach, cn):
    x = _clip(mach, M[0], M[nM - 1])
    # searchsorted(M, x, 'left') - 1
    j = 0
    while j < nM and M[j] < x:
        j += 1
    j = j - 1
    if j < 0:
        j = 0
    if j > nM - 2:
        j = nM - 2
    f = (x - M[j]) / (M[j + 1] - M[j])
    cnt = 0
    for k in range(nA):
        if CN[j, k] + f * (CN[j + 1, k] - CN[j, k]) < cn:
            cnt += 1
    k = cnt - 1
    if k < 0:
        k = 0
    if k > nA - 2:
        k = nA - 2
    c0 = CN[j, k] + f * (CN[j + 1, k] - CN[j, k])
    c1 = CN[j, k + 1] + f * (CN[j + 1, k + 1] - CN[j, k + 1])
    w = (cn - c0) / (c1 - c0) if c1 > c0 else 0.0
    w = _clip(w, 0.0, 1.0)
    return A[k] + w * (A[k + 1] - A[k])


@njit(**JIT)
def _interp(xp, fp, n, x):
    x = _clip(x, xp[0], xp[n - 1])
    j = 0
    while j < n - 1 and xp[j + 1] <= x:
        j += 1
    if j > n - 2:
        return fp[n - 1]
    return fp[j] + (x - xp[j]) / (xp[j + 1] - xp[j]) * (fp[j + 1] - fp[j])


@njit(**JIT)
def _interp2(M, A, T, nM, nA, mach, alpha):
    x = _clip(mach, M[0], M[nM - 1])
    y = _clip(abs(alpha), A[0], A[nA - 1])
    j = 0
    while j < nM - 2 and M[j + 1] <= x:
        j += 1
    k = 0
    while k < nA - 2 and A[k + 1] <= y:
        k += 1
    fx = (x - M[j]) / (M[j + 1] - M[j])
    fy = (y - A[k]) / (A[k + 1] - A[k])
    return ((1 - fx) * ((1 - fy) * T[j, k] + fy * T[j, k + 1])
            + fx * ((1 - fy) * T[j + 1, k] + fy * T[j + 1, k + 1]))


@njit(**JIT)
def _act_avg(d0, c, d_end, tau, rate, T):
    """Scalar twin of gnc.control.onboard.actuator_frame_average (10 substeps)."""
    nsub = 10
    h = T / nsub
    d = d0
    acc = 0.5 * d
    e = math.exp(-h / tau)
    for k in range(nsub):
        if abs(c - d) > rate * tau:
            step = min(rate * h, abs(c - d))
            d = d + (step if c > d else -step)
        else:
            d = c + (d - c) * e
        acc += d if k < nsub - 1 else 0.5 * d
    return acc / nsub + 0.5 * (d_end - d)


@njit(**JIT)
def _pitch_trim(T, dx, dz, cant, G):
    A = 0.0
    B = 0.0
    for g in range(G):
        cc = math.cos(cant[g])
        sc = math.sin(cant[g])
        A += T[g] * (dz[g] * cc - dx[g] * sc)
        B -= T[g] * (dz[g] * sc + dx[g] * cc)
    d = math.atan(-A / B) if abs(B) > 0 else 0.0
    return d, -A * math.sin(d) + B * math.cos(d)


@njit(**JIT)
def frame(t, t0, dt, first, flag_acc, pe, ovr, q_BI, dv_I, delta_act, engine_on, P, mass, cfg_tab, groups,
          thr, atm, a_mach, a_alpha, a_CN, a_xcp1, a_n, a_S, S, delta_out, tele, e_B_io, events, dprev):
    """One frame for all N runs (arrays modified in place: S, delta_out, tele, events).

    ``events`` (N, 4) int flags: [phase 1->2, 2->3, 3->4, load-relief toggled] of this frame.
    Returns ``(number of events, highest phase)`` so the caller needs no array scans.
    ``ovr`` (N,) bool and ``e_B_io`` (N, 3): where ``ovr`` is set, the pitch and yaw errors of the attitude loop
    are those that turn the trimmed thrust axis onto the unit vector ``e_B_io`` (body axes, phase-4 plug-in)
    instead of the atmospheric guidance's.
    """
    n = q_BI.shape[0]
    G = groups.shape[0]
    n_ev = 0
    ph_max = 0.0
    a_e = P[0]
    e2 = P[1]
    f_e = P[2]
    om = P[5]
    caz = P[6]
    saz = P[7]
    az = P[8]
    dtn = 0.0 if first else dt
    ts = t - t0
    # --- onboard schedule (common to all runs) ---
    K = mass.shape[0]
    x = max(ts, 0.0) / P[10]
    it = int(x)
    if it > K - 2:
        it = K - 2
    fr = x - it
    if fr > 1.0:
        fr = 1.0
    row = np.empty(7)
    for j in range(7):
        row[j] = mass[it, j] + fr * (mass[it + 1, j] - mass[it, j])
    cfg = cfg_tab[it]
    m = row[0]
    cgx = row[1]
    cgy = row[2]
    cgz = row[3]
    J0 = row[4]
    J1 = row[5]
    J2 = row[6]
    nM = a_n[cfg, 0]
    nA = a_n[cfg, 1]
    Sref = a_S[cfg]
    th_e = om * t
    ce = math.cos(th_e)
    se = math.sin(th_e)
    C = np.empty((3, 3))
    Cn = np.empty((3, 3))
    CBN = np.empty((3, 3))
    Tg = np.empty(G)
    dxg = np.empty(G)
    dzg = np.empty(G)
    cant = np.empty(G)
    ept = np.empty(G)
    Fg = np.empty((G, 3))
    H = atm.shape[0]
    for i in range(n):
        s = S[i]
        # 1. navigation
        rx, ry, rz = s[0], s[1], s[2]
        vx, vy, vz = s[3], s[4], s[5]
        dvx, dvy, dvz = dv_I[i, 0], dv_I[i, 1], dv_I[i, 2]
        mx = rx + vx * 0.5 * dtn + dvx * 0.25 * dtn
        my = ry + vy * 0.5 * dtn + dvy * 0.25 * dtn
        mz = rz + vz * 0.5 * dtn + dvz * 0.25 * dtn
        r2 = mx * mx + my * my + mz * mz
        rn_ = math.sqrt(r2)
        kk = -P[3] / (r2 * rn_)
        cj = 1.5 * P[4] * a_e * a_e / r2
        zz = 5.0 * mz * mz / r2
        fxy = kk * (1.0 + cj * (1.0 - zz))
        fz = kk * (1.0 + cj * (3.0 - zz))
        nvx = vx + dvx + fxy * mx * dtn
        nvy = vy + dvy + fxy * my * dtn
        nvz = vz + dvz + fz * mz * dtn
        rx = rx + (vx + nvx) * (0.5 * dtn)
        ry = ry + (vy + nvy) * (0.5 * dtn)
        rz = rz + (vz + nvz) * (0.5 * dtn)
        vx, vy, vz = nvx, nvy, nvz
        s[0], s[1], s[2], s[3], s[4], s[5] = rx, ry, rz, vx, vy, vz
        dcm_from_quat_s(q_BI[i, 0], q_BI[i, 1], q_BI[i, 2], q_BI[i, 3], C)
        ph0 = ph1 = ph2 = 0.0
        if s[15] > 0.5:
            # D = C_new C_old^T
            D = np.empty((3, 3))
            for a in range(3):
                for b in range(3):
                    D[a, b] = C[a, 0] * s[6 + 3 * b] + C[a, 1] * s[7 + 3 * b] + C[a, 2] * s[8 + 3 * b]
            ph0 = 0.5 * (D[1, 2] - D[2, 1])
            ph1 = 0.5 * (D[2, 0] - D[0, 2])
            ph2 = 0.5 * (D[0, 1] - D[1, 0])
        for a in range(3):
            for b in range(3):
                s[6 + 3 * a + b] = C[a, b]
        s[15] = 1.0
        # local NED
        xe = ce * rx + se * ry
        ye = -se * rx + ce * ry
        ze = rz
        uz = ze / (1.0 - e2)
        nu = math.sqrt(xe * xe + ye * ye + uz * uz)
        upx, upy, upz = xe / nu, ye / nu, uz / nu
        rho_ = max(math.hypot(xe, ye), 1e-9)
        ex, ey_, ez = -ye / rho_, xe / rho_, 0.0
        nx = upy * ez - upz * ey_
        ny = upz * ex - upx * ez
        nz = upx * ey_ - upy * ex
        # C_NE rows: north, east, -up ; C_NI = C_NE C_EI, C_EI = [[c, s, 0], [-s, c, 0], [0, 0, 1]]
        Cn[0, 0] = nx * ce - ny * se
        Cn[0, 1] = nx * se + ny * ce
        Cn[0, 2] = nz
        Cn[1, 0] = ex * ce - ey_ * se
        Cn[1, 1] = ex * se + ey_ * ce
        Cn[1, 2] = ez
        Cn[2, 0] = -upx * ce + upy * se
        Cn[2, 1] = -upx * se - upy * ce
        Cn[2, 2] = -upz
        rn = math.sqrt(xe * xe + ye * ye + ze * ze)
        bb = a_e * (1.0 - f_e)
        sphi = ze / rn
        Rr = a_e * bb / math.sqrt(bb * bb * (1.0 - sphi * sphi) + a_e * a_e * sphi * sphi)
        alt = rn - Rr
        vrx = vx - (-om * ry)
        vry = vy - om * rx
        vrz = vz
        vN = np.empty(3)
        dN = np.empty(3)
        for a in range(3):
            vN[a] = Cn[a, 0] * vrx + Cn[a, 1] * vry + Cn[a, 2] * vrz
            dN[a] = Cn[a, 0] * dvx + Cn[a, 1] * dvy + Cn[a, 2] * dvz
        for a in range(3):
            for b in range(3):
                CBN[a, b] = C[a, 0] * Cn[b, 0] + C[a, 1] * Cn[b, 1] + C[a, 2] * Cn[b, 2]
        theta = math.atan2(-CBN[0, 2], CBN[0, 0] * caz + CBN[0, 1] * saz)
        # 2. onboard model
        xh = _clip(alt, 0.0, P[11]) / P[12]
        ih = int(xh)
        if ih > H - 2:
            ih = H - 2
        fh = xh - ih
        atm_v = np.empty(3)
        for j in range(3):
            lo = atm[ih, j]
            hi = atm[ih + 1, j]
            atm_v[j] = lo + fh * (hi - lo)
            if j < 2 and lo > 0 and hi > 0:
                atm_v[j] = lo * (hi / lo) ** fh
        p_amb = atm_v[0]
        rho = atm_v[1]
        a_snd = atm_v[2]
        Fsx = Fsy = Fsz = 0.0
        Mtx = Mty = Mtz = 0.0
        for g in range(G):
            Tg[g] = max(thr[g, 0] - p_amb * thr[g, 1], 0.0) * (1.0 if engine_on[i, g] else 0.0)
            d0 = delta_act[i, g, 0]
            d1 = delta_act[i, g, 1]
            if not first:
                d0 = _act_avg(dprev[i, g, 0], delta_out[i, g, 0], d0, groups[g, 6], groups[g, 7], dt)
                d1 = _act_avg(dprev[i, g, 1], delta_out[i, g, 1], d1, groups[g, 6], groups[g, 7], dt)
            dprev[i, g, 0] = delta_act[i, g, 0]
            dprev[i, g, 1] = delta_act[i, g, 1]
            ep = groups[g, 3] + d0
            eyw = groups[g, 4] + d1
            cey = math.cos(eyw)
            Fg[g, 0] = Tg[g] * math.cos(ep) * cey
            Fg[g, 1] = Tg[g] * math.sin(eyw)
            Fg[g, 2] = Tg[g] * math.sin(ep) * cey
            ax_ = groups[g, 0] - cgx
            ay_ = groups[g, 1] - cgy
            az_ = groups[g, 2] - cgz
            dxg[g] = ax_
            dzg[g] = az_
            cant[g] = groups[g, 3]
            Mtx += ay_ * Fg[g, 2] - az_ * Fg[g, 1]
            Mty += az_ * Fg[g, 0] - ax_ * Fg[g, 2]
            Mtz += ax_ * Fg[g, 1] - ay_ * Fg[g, 0]
            Fsx += Fg[g, 0]
            Fsy += Fg[g, 1]
            Fsz += Fg[g, 2]
        # 3. aerodynamic force
        if first:
            Fax = Fay = Faz = 0.0
        else:
            ux = C[0, 0] * dvx + C[0, 1] * dvy + C[0, 2] * dvz
            uy = C[1, 0] * dvx + C[1, 1] * dvy + C[1, 2] * dvz
            uz_ = C[2, 0] * dvx + C[2, 1] * dvy + C[2, 2] * dvz
            fbx = (ux + 0.5 * (ph1 * uz_ - ph2 * uy)) / dt
            fby = (uy + 0.5 * (ph2 * ux - ph0 * uz_)) / dt
            fbz = (uz_ + 0.5 * (ph0 * uy - ph1 * ux)) / dt
            Fax = m * fbx - Fsx
            Fay = m * fby - Fsy
            Faz = m * fbz - Fsz
        # 4. air data
        vbx = CBN[0, 0] * vN[0] + CBN[0, 1] * vN[1] + CBN[0, 2] * vN[2]
        vbz = CBN[2, 0] * vN[0] + CBN[2, 1] * vN[1] + CBN[2, 2] * vN[2]
        VE = math.sqrt(vN[0] * vN[0] + vN[1] * vN[1] + vN[2] * vN[2])
        alpha_att = math.atan2(vbz, max(vbx, 1e-9)) * _clip(VE / P[13], 0.0, 1.0)
        wpn, wpe, wpd = s[22], s[23], s[24]
        r0 = vN[0] - wpn
        r1 = vN[1] - wpe
        r2_ = vN[2] - wpd
        V = math.sqrt(r0 * r0 + r1 * r1 + r2_ * r2_)
        q = 0.5 * rho * V * V
        V0 = V
        q0_ = q
        Fn = math.hypot(Fay, Faz)
        Fns = max(Fn, 1e-9)
        cyf = -Fay / Fns
        czf = -Faz / Fns
        vd = vN[2]
        ok = True
        sa = 0.0
        at = 0.0
        uN0 = uN1 = uN2 = 0.0
        for _ in range(int(P[17])):
            mach = V / max(a_snd, 1.0)
            cn = Fn / (max(q, 1.0) * Sref)
            at = _alpha_from_cn(a_mach[cfg], a_alpha[cfg], a_CN[cfg], nM, nA, mach, cn)
            sa = math.sin(at)
            ub0 = math.cos(at)
            ub1 = sa * cyf
            ub2 = sa * czf
            uN0 = CBN[0, 0] * ub0 + CBN[1, 0] * ub1 + CBN[2, 0] * ub2
            uN1 = CBN[0, 1] * ub0 + CBN[1, 1] * ub1 + CBN[2, 1] * ub2
            uN2 = CBN[0, 2] * ub0 + CBN[1, 2] * ub1 + CBN[2, 2] * ub2
            ok = (abs(uN2) > P[15]) and (vd * uN2 > 0)
            Vn = vd / uN2 if ok else V
            V = _clip(Vn, 0.5 * V, 2.0 * V + 1.0)
            q = 0.5 * rho * V * V
        wrn = vN[0] - V * uN0
        wre = vN[1] - V * uN1
        ok = ok and (wrn * wrn + wre * wre < P[16] * P[16])
        mask = 0.0
        for g in range(G):
            if engine_on[i, g]:
                mask += 2.0 ** g
        if s[39] >= 0.0 and mask != s[39]:
            s[40] = t
        s[39] = mask
        if t - s[40] < P[66]:
            ok = False
        wgt = _clip(q0_ / P[14] - 1.0, 0.0, 1.0) * _clip(abs(uN2) / P[15] - 1.0, 0.0, 1.0) * (1.0 if ok else 0.0)
        V = wgt * V + (1.0 - wgt) * V0
        q = 0.5 * rho * V * V
        mach = V / max(a_snd, 1.0)
        alpha_aero = math.atan2(sa * czf, math.cos(at))
        wrn = wgt * wrn + (1.0 - wgt) * wpn
        wre = wgt * wre + (1.0 - wgt) * wpe
        wrd = (1.0 - wgt) * wpd
        alpha_in = wgt * alpha_aero + (1.0 - wgt) * alpha_att
        # 5. estimators
        dl = alpha_in - alpha_att
        x1, x2 = s[19], s[20]
        alpha_hat = alpha_att + P[27] * x1 + P[28] * x2 + P[29] * dl
        s[19] = P[21] * x1 + P[22] * x2 + P[25] * dl
        s[20] = P[23] * x1 + P[24] * x2 + P[26] * dl
        s[22] = P[32] * wpn + P[33] * wrn
        s[23] = P[32] * wpe + P[33] * wre
        s[24] = P[32] * wpd + P[33] * wrd
        r0 = vN[0] - s[22]
        r1 = vN[1] - s[23]
        r2_ = vN[2] - s[24]
        q_hat = 0.5 * rho * (r0 * r0 + r1 * r1 + r2_ * r2_)
        xcp = _interp2(a_mach[cfg], a_alpha[cfg], a_xcp1[cfg], nM, nA, mach, alpha_in)
        Max = -cgy * Faz + cgz * Fay
        May = -cgz * Fax - (xcp - cgx) * Faz
        Maz = (xcp - cgx) * Fay + cgy * Fax
        if first:
            wd0 = wd1 = wd2 = 0.0
            wp0 = wp1 = wp2 = 0.0
        else:
            wd0, wd1, wd2 = ph0 / dt, ph1 / dt, ph2 / dt
            wp0 = (Mtx + Max) / J0
            wp1 = (Mty + May) / J1
            wp2 = (Mtz + Maz) / J2
        s[16] = P[18] * s[16] + P[19] * wd0 + P[20] * wp0
        s[17] = P[18] * s[17] + P[19] * wd1 + P[20] * wp1
        s[18] = P[18] * s[18] + P[19] * wd2 + P[20] * wp2
        wh0, wh1, wh2 = s[16], s[17], s[18]
        # acceleration direction: low-pass of the unit vector of the increment (NED), filters.direction_filter_step
        dvn = math.sqrt(dN[0] * dN[0] + dN[1] * dN[1] + dN[2] * dN[2])
        if not first:
            dvs = dvn if dvn > 0 else 1.0
            ux, uy, uz = dN[0] / dvs, dN[1] / dvs, dN[2] / dvs
            if s[25] > 1e30:          # not initialised yet (dir_n holds +inf until then)
                s[25] = ux
                s[26] = uy
                s[21] = uz
            elif dvn > 0:
                s[25] = P[30] * s[25] + P[31] * ux
                s[26] = P[30] * s[26] + P[31] * uy
                s[21] = P[30] * s[21] + P[31] * uz
        if s[25] < 1e30:
            dpitch = math.atan2(-s[21], s[25] * caz + s[26] * saz)
        else:
            dpitch = 0.5 * math.pi
        e_acc = 0.0
        if flag_acc:
            un_ = math.sqrt(s[25] * s[25] + s[26] * s[26] + s[21] * s[21]) if s[25] < 1e30 else 0.0
            if un_ > 0:
                UA0, UA1, UA2 = s[25] / un_, s[26] / un_, s[21] / un_
            else:
                cp_ = math.cos(0.5 * math.pi)
                UA0, UA1, UA2 = cp_ * math.cos(az), cp_ * math.sin(az), -1.0
            ce_ = math.cos(pe)
            UE0, UE1, UE2 = ce_ * math.cos(az), ce_ * math.sin(az), -math.sin(pe)
            c0 = UA1 * UE2 - UA2 * UE1
            c1 = UA2 * UE0 - UA0 * UE2
            c2 = UA0 * UE1 - UA1 * UE0
            sn = math.sqrt(c0 * c0 + c1 * c1 + c2 * c2)
            beta = math.asin(min(sn, 1.0))
            sc = beta / sn if sn > 1e-15 else 1.0
            e_acc = CBN[1, 0] * c0 * sc + CBN[1, 1] * c1 * sc + CBN[1, 2] * c2 * sc
        # 6. guidance
        if P[57] > 0.5:
            d_tr, _b = _pitch_trim(Tg, dxg, dzg, cant, G)
            sn_ = 0.0
            cs_ = 0.0
            for g in range(G):
                e_ = cant[g] + d_tr
                sn_ += Tg[g] * math.sin(e_)
                cs_ += Tg[g] * math.cos(e_)
            eps_T = math.atan2(sn_, max(cs_, 1.0))
        else:
            eps_T = 0.0
        theta_T = theta - eps_T
        h_rise = alt - P[9]
        ph = s[27]
        ev0 = ev1 = ev2 = 0
        if ph == 1.0 and h_rise >= P[34]:
            s[28] = ts
            ph = 2.0
            ev0 = 1
        if ph == 2.0 and (ts - s[28] >= P[37] - 1e-9):
            ph = 3.0
            ev1 = 1
        s[31] = max(s[31], q_hat)
        if ph == 3.0 and ((ts >= P[43] - 1e-9) or (P[44] > 0 and s[31] > 2 * P[44] and q_hat < P[44])):
            ph = 4.0
            ev2 = 1
            s[32] = theta_T
        s[27] = ph
        tk = ts - s[28] if ph == 2.0 else 0.0
        tau = _clip(tk / P[37], 0.0, 1.0)
        th_k = P[35] + (P[36] - P[35]) * (tau - math.sin(2.0 * math.pi * tau) / (2.0 * math.pi))
        w_k = (P[36] - P[35]) / P[37] * (1.0 - math.cos(2.0 * math.pi * tk / P[37])) if (tk >= 0.0 and tk <= P[37]) else 0.0
        if ph == 1.0:
            theta_cmd = P[35]
        elif ph == 2.0:
            theta_cmd = th_k
        elif ph == 4.0:
            theta_cmd = s[32]
        else:
            theta_cmd = theta_T
        w_ff = w_k if ph == 2.0 else 0.0
        e_att = theta_cmd - theta_T
        a_lim = min(P[41] / max(q_hat, 1e-9), P[42])
        if P[59] <= ts <= P[60]:
            a_lim = min(a_lim, P[61])
        steer = ph == 3.0
        if P[38] == 0.0:
            e_prim = P[58] * e_acc
        elif P[38] == 1.0:
            e_prim = (P[40] if (s[29] > 0.5 and q_hat < s[31]) else P[39]) - alpha_hat
        else:
            e_prim = (1.0 if P[39] >= 0 else -1.0) * a_lim - alpha_hat
        target = alpha_hat + e_prim
        clipped = _clip(target, -a_lim, a_lim)
        e_lr = clipped - alpha_hat
        active = (clipped != target) and steer
        if P[38] == 1.0 and active:
            s[29] = 1.0
        lr_prev = s[30] > 0.5
        ev3 = 1 if (active != lr_prev) else 0
        s[30] = 1.0 if active else 0.0
        e_pitch = e_lr if steer else e_att
        gam = math.atan2(-vN[2], vN[0] * caz + vN[1] * saz)
        dtg = ts - s[38] if s[38] == s[38] else 0.0
        if s[36] == s[36] and dtg > 0:
            ff = (gam - s[36]) / dtg
            # band-limited derivative of alpha_lim (guidance.atmospheric.alpha_limit_rate)
            af = math.exp(-dtg / P[68]) if P[68] > 0 else 0.0
            if active and lr_prev:
                ff += _sign(alpha_hat) * ((1.0 - af) / dtg * (a_lim - s[37]))
            if steer:
                w_ff = ff
            s[37] = af * s[37] + (1.0 - af) * a_lim
        else:
            s[37] = a_lim
        s[38] = ts
        s[36] = gam
        events[i, 0] = ev0
        events[i, 1] = ev1
        events[i, 2] = ev2
        events[i, 3] = ev3
        n_ev += ev0 + ev1 + ev2 + ev3
        if ph > ph_max:
            ph_max = ph
        # 7. control errors: roll and yaw against (az, theta_cmd + eps_T, 0)
        thc = theta_cmd + eps_T
        cps, sps = math.cos(az), math.sin(az)
        cth, sth = math.cos(thc), math.sin(thc)
        # C_cmd = R2(thc) R3(az) (roll 0)
        K00, K01, K02 = cth * cps, cth * sps, -sth
        K10, K11, K12 = -sps, cps, 0.0
        K20, K21, K22 = sth * cps, sth * sps, cth
        # D = C_cmd C_BN^T ; e = 0.5 (D12 - D21, D20 - D02, D01 - D10)
        D12 = K10 * CBN[2, 0] + K11 * CBN[2, 1] + K12 * CBN[2, 2]
        D21 = K20 * CBN[1, 0] + K21 * CBN[1, 1] + K22 * CBN[1, 2]
        D01 = K00 * CBN[1, 0] + K01 * CBN[1, 1] + K02 * CBN[1, 2]
        D10 = K10 * CBN[0, 0] + K11 * CBN[0, 1] + K12 * CBN[0, 2]
        e0 = 0.5 * (D12 - D21)
        e1 = e_pitch
        e2_ = 0.5 * (D01 - D10)
        f0, f1, f2 = 0.0, w_ff, 0.0
        if ovr[i]:
            # phase-4 plug-in: commanded body frame with the trimmed thrust axis on U and y horizontal,
            # a1 = U, a2 = unit(down x U), a3 = a1 x a2; x_c = cos(eps) a1 - sin(eps) a3, z_c = sin a1 + cos a3
            u0 = CBN[0, 0] * e_B_io[i, 0] + CBN[1, 0] * e_B_io[i, 1] + CBN[2, 0] * e_B_io[i, 2]
            u1 = CBN[0, 1] * e_B_io[i, 0] + CBN[1, 1] * e_B_io[i, 1] + CBN[2, 1] * e_B_io[i, 2]
            u2 = CBN[0, 2] * e_B_io[i, 0] + CBN[1, 2] * e_B_io[i, 1] + CBN[2, 2] * e_B_io[i, 2]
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
            e4 = eps_T if P[67] > 0.5 else 0.0
            ce_T = math.cos(e4)
            se_T = math.sin(e4)
            K00, K01, K02 = ce_T * u0 - se_T * c0_, ce_T * u1 - se_T * c1_, ce_T * u2 - se_T * c2_
            K10, K11, K12 = b0, b1_, b2
            K20, K21, K22 = se_T * u0 + ce_T * c0_, se_T * u1 + ce_T * c1_, se_T * u2 + ce_T * c2_
            D12 = K10 * CBN[2, 0] + K11 * CBN[2, 1] + K12 * CBN[2, 2]
            D21 = K20 * CBN[1, 0] + K21 * CBN[1, 1] + K22 * CBN[1, 2]
            D20 = K20 * CBN[0, 0] + K21 * CBN[0, 1] + K22 * CBN[0, 2]
            D02 = K00 * CBN[2, 0] + K01 * CBN[2, 1] + K02 * CBN[2, 2]
            D01 = K00 * CBN[1, 0] + K01 * CBN[1, 1] + K02 * CBN[1, 2]
            D10 = K10 * CBN[0, 0] + K11 * CBN[0, 1] + K12 * CBN[0, 2]
            e0 = 0.5 * (D12 - D21)
            e1 = 0.5 * (D20 - D02)
            e2_ = 0.5 * (D01 - D10)
        d_trim, b_y = _pitch_trim(Tg, dxg, dzg, cant, G)
        if True:
            ii0 = s[33] + e0 * dt
            ii1 = s[34] + e1 * dt
            ii2 = s[35] + e2_ * dt
            wc0 = _clip(f0 + P[48] * e0 + P[51] * ii0, -P[54], P[54])
            wc1 = _clip(f1 + P[49] * e1 + P[52] * ii1, -P[55], P[55])
            wc2 = _clip(f2 + P[50] * e2_ + P[53] * ii2, -P[56], P[56])
            wdc0 = P[45] * (wc0 - wh0)
            wdc1 = P[46] * (wc1 - wh1)
            wdc2 = P[47] * (wc2 - wh2)
            by = b_y if abs(b_y) > 1.0 else 1.0
            dp = d_trim + J1 * wdc1 / by
            Mx = J0 * wdc0
            Mz = J2 * wdc2
            S11 = S12 = S22 = 0.0
            for g in range(G):
                b1 = -dzg[g] * Tg[g]
                b2 = dxg[g] * Tg[g]
                S11 += b1 * b1
                S12 += b1 * b2
                S22 += b2 * b2
            det = S11 * S22 - S12 * S12
            okd = det > 1e-6 * max(S11 * S22, 1e-300)
            if okd:
                l1 = (S22 * Mx - S12 * Mz) / det
                l2 = (S11 * Mz - S12 * Mx) / det
            else:
                l1 = 0.0
                l2 = Mz / (S22 if S22 > 0 else 1.0)
            # separation pre-trim: group gf ramped to its post-separation trim, the others take the moment
            pre = False
            gf = int(P[64])
            if ts >= P[62] and G >= 2:
                for g in range(G):
                    if g != gf and Tg[g] > 0:
                        pre = True
            d_fix = 0.0
            d_oth = 0.0
            if pre:
                frac = _clip((ts - P[62]) / P[63], 0.0, 1.0)
                d_fix = d_trim + frac * (P[65] - d_trim)
                Ao = 0.0
                Bo = 0.0
                for g in range(G):
                    if g != gf:
                        cc_ = math.cos(cant[g])
                        sc_ = math.sin(cant[g])
                        Ao += Tg[g] * (dzg[g] * cc_ - dxg[g] * sc_)
                        Bo -= Tg[g] * (dzg[g] * sc_ + dxg[g] * cc_)
                ef = cant[gf] + d_fix
                Rr = J1 * wdc1 - Tg[gf] * (dzg[gf] * math.cos(ef) - dxg[gf] * math.sin(ef))
                d_oth = 0.0
                for _ in range(2):
                    fv = Ao * math.cos(d_oth) + Bo * math.sin(d_oth) - Rr
                    fp = -Ao * math.sin(d_oth) + Bo * math.cos(d_oth)
                    d_oth = d_oth - fv / (fp if abs(fp) > 1.0 else 1.0)
            sat_p = False
            sat_y = False
            for g in range(G):
                lim = groups[g, 5]
                rawp = dp
                if pre:
                    rawp = d_fix if g == gf else d_oth
                rawy = -dzg[g] * Tg[g] * l1 + dxg[g] * Tg[g] * l2
                cp = _clip(rawp, -lim, lim)
                cy = _clip(rawy, -lim, lim)
                delta_out[i, g, 0] = cp
                delta_out[i, g, 1] = cy
                if Tg[g] > 0:
                    if cp != rawp:
                        sat_p = True
                    if cy != rawy:
                        sat_y = True
            s[33] = s[33] if (sat_y and _sign(e0) == _sign(wdc0)) else ii0
            s[34] = s[34] if (sat_p and _sign(e1) == _sign(wdc1)) else ii1
            s[35] = s[35] if (sat_y and _sign(e2_) == _sign(wdc2)) else ii2
            tele[i, 19] = 1.0 if sat_p else 0.0
        # telemetry
        tele[i, 0] = ph
        tele[i, 1] = alpha_hat
        tele[i, 2] = alpha_in
        tele[i, 3] = alpha_att
        tele[i, 4] = q_hat
        tele[i, 5] = q_hat * abs(alpha_hat)
        tele[i, 6] = a_lim
        tele[i, 7] = 1.0 if active else 0.0
        tele[i, 8] = mach
        tele[i, 9] = s[22]
        tele[i, 10] = s[23]
        tele[i, 11] = theta
        tele[i, 12] = eps_T
        tele[i, 13] = theta_cmd
        tele[i, 14] = e_pitch
        tele[i, 15] = wh1
        tele[i, 16] = dpitch
        tele[i, 17] = e_acc
        tele[i, 18] = d_trim
        tele[i, 20] = h_rise
        tele[i, 21] = alt
        tele[i, 22] = wgt
    return n_ev, ph_max


@njit(**JIT)
def inertial_to_body(q, u, out):
    """out (N,3) = C(q_BI) u: inertial vectors u (N,3) in body axes, q (N,4) scalar-first (the core's DCM,
    ``flightsim.frames.dcm_from_quat_s``; used for the phase-4 plug-in's thrust direction)."""
    C = np.empty((3, 3))
    for i in range(q.shape[0]):
        dcm_from_quat_s(q[i, 0], q[i, 1], q[i, 2], q[i, 3], C)
        u0 = u[i, 0]
        u1 = u[i, 1]
        u2 = u[i, 2]
        out[i, 0] = C[0, 0] * u0 + C[0, 1] * u1 + C[0, 2] * u2
        out[i, 1] = C[1, 0] * u0 + C[1, 1] * u1 + C[1, 2] * u2
        out[i, 2] = C[2, 0] * u0 + C[2, 1] * u1 + C[2, 2] * u2
