"""Numerical core of Powered Explicit Guidance (numba-compiled, one trajectory per call, batched by a loop).

Everything here works on plain floats and small float64 arrays so that one guidance cycle costs a few
microseconds. The public, documented API is in :mod:`gnc.guidance.peg`; this module holds the mathematics:

* ``_burn_plan``: time-to-go from the rocket equation over the remaining burn phases, and the thrust integrals
  L, J, S, Q of the acceleration profile ``a(s) = ve / (tau - s)`` of each phase (s = time from now);
* ``_kepler``: universal-variable conic propagation in an inverse-square field (the gravity predictor);
* ``_cycle``: one predictor-corrector pass (steering, thrust integrals of the actual steering law, gravity
  prediction, velocity-to-go correction);
* ``_update_one`` / ``update_batch``: the guidance update with cold start, convergence test, terminal count-down,
  cut-off and failure handling.

Units SI (m, m/s, s, kg, N); vectors in the inertial frame (ECI for Earth).

State row layout (``NS`` floats per trajectory) -- see the ``S_*`` indices below.
"""

from __future__ import annotations

import math
import os

import numpy as np

try:  # numba is a declared dependency; the fallback keeps the module importable (and debuggable) without it.
    if os.environ.get("GNC_PEG_NO_JIT"):
        raise ImportError
    from numba import njit as _numba_njit

    def _jit(f):
        return _numba_njit(cache=True, nogil=True)(f)
except ImportError:  # pragma: no cover
    def _jit(f):
        return f

# ---- status codes (mirrored by gnc.guidance.peg.PegStatus) ----
ST_UNINITIALISED = 0
ST_CONVERGED = 1
ST_CONVERGING = 2
ST_TERMINAL = 3
ST_CUTOFF = 4
ST_UNREACHABLE = 5
ST_NOT_CONVERGED = 6
ST_FAILED = 7

# ---- state row indices ----
S_VGO = 0        # 0..2  velocity to go (linear-steering model, includes the bias) [m/s]
S_RGRAV = 3      # 3..5  gravity position integral over t_go [m]
S_RBIAS = 6      # 6..8  position bias (linear model minus quadrature of the real steering law) [m]
S_RD = 9         # 9..11 desired cut-off position vector [m]
S_LAM = 12       # 12..14 lambda (unit) [-]
S_LAMD = 15      # 15..17 lambda_dot [1/s]
S_TLAM = 18      # absolute time of lambda [s]
S_TGO = 19       # time to go [s]
S_TPREV = 20     # time of the previous update [s]
S_RPREV = 21     # 21..23 navigated position at the previous update [m]
S_VPREV = 24     # 24..26 navigated velocity at the previous update [m/s]
S_STATUS = 27
S_TCUT = 28      # predicted absolute cut-off time [s]
S_ITER = 29      # predictor-corrector passes used in the last update
S_VBIAS = 30     # 30..32 velocity bias [m/s]
S_INIT = 33      # 1.0 once a valid steering solution exists
S_UC = 34        # 34..36 terminal count-down direction (unit)
S_VREM = 37      # terminal: velocity still to be gained along S_UC [m/s]
S_DVGO = 38      # |change of v_go| in the last corrector pass [m/s]
S_UOUT = 39      # 39..41 last commanded thrust direction (unit)
S_NFAIL = 42     # consecutive failed updates
S_VGOMAG = 43    # |v_go| [m/s]
S_REACH = 44     # 1.0 if the remaining phases can deliver v_go, else 0.0
NS = 45

# ---- settings vector indices ----
C_MU = 0            # gravitational parameter [m^3/s^2]
C_FREEZE = 1        # freeze the steering when t_go falls below this [s]
C_TOL_REL = 2       # convergence: |delta v_go| <= max(tol_rel*|v_go|, tol_abs)
C_TOL_ABS = 3       # [m/s]
C_MAXIT_COLD = 4    # predictor-corrector passes allowed at a cold start
C_MAXIT_UPD = 5     # passes allowed in one in-flight update
C_NC = 6

# ---- target vector indices ----
T_RD = 0            # cut-off radius [m]
T_VD = 1            # cut-off speed [m/s]
T_GAM = 2           # cut-off flight-path angle [rad]
T_IH = 3            # 3..5 unit normal of the target orbital plane (along r x v) [-]
NT = 6

# phase table columns: thrust [N], effective exhaust velocity [m/s], mass at phase end [kg] (0 = open),
# mass dropped at the end of the phase [kg]. A row with thrust 0 pads the table.
P_THRUST = 0
P_VE = 1
P_MEND = 2
P_DROP = 3
NP_COL = 4

_xg, _wg = np.polynomial.legendre.leggauss(8)
GL_X = 0.5 * (_xg + 1.0)     # Gauss-Legendre nodes on [0, 1]
GL_W = 0.5 * _wg


# ------------------------------------------------------------------------------------------------ vectors
@_jit
def _dot(a0, a1, a2, b0, b1, b2):
    return a0 * b0 + a1 * b1 + a2 * b2


@_jit
def _norm(a0, a1, a2):
    return math.sqrt(a0 * a0 + a1 * a1 + a2 * a2)


@_jit
def _cross(a0, a1, a2, b0, b1, b2):
    return a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0


@_jit
def _unit(a0, a1, a2):
    n = math.sqrt(a0 * a0 + a1 * a1 + a2 * a2)
    if n > 0.0 and n < math.inf:
        return a0 / n, a1 / n, a2 / n, True
    return 0.0, 0.0, 0.0, False


# ------------------------------------------------------------------------------------------------ gravity
@_jit
def _stumpff(z):
    """Stumpff functions C(z), S(z) of the universal-variable Kepler problem."""
    if z > 1e-3:
        s = math.sqrt(z)
        return (1.0 - math.cos(s)) / z, (s - math.sin(s)) / (s * z)
    if z < -1e-3:
        s = math.sqrt(-z)
        return (math.cosh(s) - 1.0) / (-z), (math.sinh(s) - s) / (s * (-z))
    return (0.5 - z / 24.0 + z * z / 720.0 - z * z * z / 40320.0,
            1.0 / 6.0 - z / 120.0 + z * z / 5040.0 - z * z * z / 362880.0)


@_jit
def _kepler(r0x, r0y, r0z, v0x, v0y, v0z, dt, mu):
    """Propagate a Keplerian (inverse-square) state by dt with universal variables (f and g functions).

    Returns (rx, ry, rz, vx, vy, vz, ok). Valid for ellipses, parabolas and hyperbolas; dt may be negative.
    """
    r0 = _norm(r0x, r0y, r0z)
    if not (r0 > 0.0) or not (mu > 0.0):
        return r0x, r0y, r0z, v0x, v0y, v0z, False
    sqmu = math.sqrt(mu)
    v02 = v0x * v0x + v0y * v0y + v0z * v0z
    sig0 = _dot(r0x, r0y, r0z, v0x, v0y, v0z) / sqmu
    alpha = 2.0 / r0 - v02 / mu                 # 1 / semi-major axis
    chi = sqmu * dt / r0                         # short-arc first guess
    ok = False
    C = 0.5
    S = 1.0 / 6.0
    z = 0.0
    for _ in range(60):
        z = alpha * chi * chi
        C, S = _stumpff(z)
        chi2 = chi * chi
        rr = chi2 * C + sig0 * chi * (1.0 - z * S) + r0 * (1.0 - z * C)
        F = sig0 * chi2 * C + (1.0 - alpha * r0) * chi2 * chi * S + r0 * chi - sqmu * dt
        if not (rr > 0.0) or not math.isfinite(F):
            return r0x, r0y, r0z, v0x, v0y, v0z, False
        d = F / rr
        chi -= d
        if abs(d) <= 1e-12 * (1.0 + abs(chi)):
            ok = True
            break
    z = alpha * chi * chi
    C, S = _stumpff(z)
    chi2 = chi * chi
    f = 1.0 - chi2 * C / r0
    g = dt - chi2 * chi * S / sqmu
    rx = f * r0x + g * v0x
    ry = f * r0y + g * v0y
    rz = f * r0z + g * v0z
    rn = _norm(rx, ry, rz)
    if not (rn > 0.0):
        return r0x, r0y, r0z, v0x, v0y, v0z, False
    fd = sqmu / (rn * r0) * chi * (z * S - 1.0)
    gd = 1.0 - chi2 * C / rn
    return (rx, ry, rz, fd * r0x + gd * v0x, fd * r0y + gd * v0y, fd * r0z + gd * v0z,
            ok and math.isfinite(rx + ry + rz))


# ------------------------------------------------------------------------------------------------ burn plan
@_jit
def _first_phase(m, ph):
    """Index of the phase the vehicle of mass m is in (first phase whose end mass is below m); -1 if none."""
    n = ph.shape[0]
    for i in range(n):
        if ph[i, P_THRUST] <= 0.0:
            return -1
        mend = ph[i, P_MEND]
        if mend <= 0.0 or m > mend * (1.0 + 1e-12):
            return i
    return -1


@_jit
def _burn_plan(dv, m, ph, a_sens, seg):
    """Time to go for a thrust velocity dv [m/s] over the remaining phases, and the thrust integrals.

    Fills ``seg[k] = (T0, tb, tau, ve)`` for each burn segment used (T0 start time from now [s], tb duration,
    tau = m/mdot at segment start, ve exhaust velocity). a_sens > 0 replaces the model acceleration of the
    current phase (tau = ve / a_sens); in the LAST phase it also lifts the phase's end mass: the burn is planned
    as long as dv needs, because the sensed thrust, not the onboard propellant model (nominal mass flow), tells
    whether the engines still burn, and the real depletion ends the burn if it comes first (non-throttleable
    engines, dispersed mass flow: the model's depletion time is not the tank's). Returns (tgo, nseg, L, J, S, Q,
    reachable, ok); when the phases cannot supply dv, all propellant is used (reachable False).
    """
    i0 = _first_phase(m, ph)
    nph = ph.shape[0]
    if i0 < 0 and a_sens > 0.0:
        # the onboard mass says the last phase is spent, but thrust is sensed: still in the last phase
        for k in range(nph):
            if ph[k, P_THRUST] > 0.0:
                i0 = k
    if i0 < 0:
        return 0.0, 0, 0.0, 0.0, 0.0, 0.0, False, False
    mi = m
    lrem = dv
    T0 = 0.0
    nseg = 0
    reachable = False
    for i in range(i0, nph):
        thrust = ph[i, P_THRUST]
        if thrust <= 0.0:
            break
        ve = ph[i, P_VE]
        mend = ph[i, P_MEND]
        mdot = thrust / ve
        tau = mi / mdot
        sensed = i == i0 and a_sens > 0.0
        if sensed:
            tau = ve / a_sens
        last = (i + 1 >= nph) or (ph[i + 1, P_THRUST] <= 0.0)
        if mend > 0.0 and not (last and sensed):
            tbmax = (mi - mend) / mdot
            if tbmax > tau * (1.0 - 1e-12):
                tbmax = tau * (1.0 - 1e-12)
            lmax = -ve * math.log1p(-tbmax / tau)
        else:
            tbmax = math.inf
            lmax = math.inf
        reachable = lrem <= lmax
        tb = -tau * math.expm1(-lrem / ve) if reachable else tbmax
        seg[nseg, 0] = T0
        seg[nseg, 1] = tb
        seg[nseg, 2] = tau
        seg[nseg, 3] = ve
        nseg += 1
        T0 += tb
        if reachable or last:
            break
        lrem -= lmax
        mi = mend - ph[i, P_DROP]
        if not (mi > 0.0):
            break
    tgo = T0
    L = 0.0
    J = 0.0
    H = 0.0
    for k in range(nseg):
        t0 = seg[k, 0]
        tb = seg[k, 1]
        tau = seg[k, 2]
        ve = seg[k, 3]
        l0 = -ve * math.log1p(-tb / tau)
        l1 = tau * l0 - ve * tb
        l2 = tau * l1 - 0.5 * ve * tb * tb
        L += l0
        J += l1 + t0 * l0
        H += l2 + 2.0 * t0 * l1 + t0 * t0 * l0
    S = tgo * L - J
    Q = tgo * J - H
    ok = nseg > 0 and tgo > 0.0 and math.isfinite(L + J + S + Q)
    return tgo, nseg, L, J, S, Q, reachable, ok


@_jit
def _thrust_quadrature(seg, nseg, tgo, lx, ly, lz, ldx, ldy, ldz, tlr):
    """Velocity and position gained over t_go by the real steering law u(s) = unit(lam + lamdot (s - tlr)).

    Gauss-Legendre quadrature (8 nodes) on each burn segment; returns (vx, vy, vz, rx, ry, rz).
    """
    vx = vy = vz = 0.0
    rx = ry = rz = 0.0
    for k in range(nseg):
        t0 = seg[k, 0]
        tb = seg[k, 1]
        tau = seg[k, 2]
        ve = seg[k, 3]
        for j in range(GL_X.shape[0]):
            u = tb * GL_X[j]
            s = t0 + u
            w = tb * GL_W[j] * ve / (tau - u)
            dx = lx + ldx * (s - tlr)
            dy = ly + ldy * (s - tlr)
            dz = lz + ldz * (s - tlr)
            n = _norm(dx, dy, dz)
            w /= n
            vx += w * dx
            vy += w * dy
            vz += w * dz
            w2 = w * (tgo - s)
            rx += w2 * dx
            ry += w2 * dy
            rz += w2 * dz
    return vx, vy, vz, rx, ry, rz


# ------------------------------------------------------------------------------------------------ one cycle
@_jit
def _gravity_accel(x, y, z, mu):
    r = _norm(x, y, z)
    k = -mu / (r * r * r)
    return k * x, k * y, k * z


@_jit
def _cycle(t, r, v, m, a_sens, tgt, ph, st, cfg, seg):
    """One predictor-corrector pass on the state row ``st`` (modified in place only on success).

    Returns (code, dvgo): code 0 ok, 1 unreachable (burned to depletion), -1 numerical failure.
    """
    mu = cfg[C_MU]
    vgx = st[S_VGO]
    vgy = st[S_VGO + 1]
    vgz = st[S_VGO + 2]
    vgo = _norm(vgx, vgy, vgz)
    # 1. time to go and thrust integrals from the rocket equation over the remaining phases
    tgo, nseg, L, J, S, Q, reachable, ok = _burn_plan(vgo, m, ph, a_sens, seg)
    if not ok or not (L > 0.0):
        return -1, 0.0
    # 2. steering: lambda along v_go, lambda_dot from the position still to be gained
    lx, ly, lz, ok = _unit(vgx, vgy, vgz)
    if not ok:
        return -1, 0.0
    tlr = J / L                                   # time of lambda, relative to now [s]
    ihx = tgt[T_IH]
    ihy = tgt[T_IH + 1]
    ihz = tgt[T_IH + 2]
    rdx = st[S_RD]
    rdy = st[S_RD + 1]
    rdz = st[S_RD + 2]
    sc = 1.0
    if st[S_TGO] > 0.0:
        sc = (tgo / st[S_TGO]) ** 2               # gravity position integral scales ~ t_go^2
    rgx = st[S_RGRAV] * sc
    rgy = st[S_RGRAV + 1] * sc
    rgz = st[S_RGRAV + 2] * sc
    # position to go (still with a free down-range component)
    rox = rdx - (r[0] + v[0] * tgo + rgx)
    roy = rdy - (r[1] + v[1] * tgo + rgy)
    roz = rdz - (r[2] + v[2] * tgo + rgz)
    # down-range direction at the cut-off point: iz = ih x unit(rd)
    izx, izy, izz = _cross(ihx, ihy, ihz, rdx, rdy, rdz)
    izx, izy, izz, ok = _unit(izx, izy, izz)
    if not ok:
        return -1, 0.0
    c = _dot(rox, roy, roz, izx, izy, izz)
    rox -= c * izx
    roy -= c * izy
    roz -= c * izz
    rbx = st[S_RBIAS]
    rby = st[S_RBIAS + 1]
    rbz = st[S_RBIAS + 2]
    liz = _dot(lx, ly, lz, izx, izy, izz)
    if abs(liz) < 1e-3:
        return -1, 0.0
    # free down-range component chosen so that lambda . (r_go + r_bias) = S (lambda_dot normal to lambda)
    zc = (S - _dot(lx, ly, lz, rox + rbx, roy + rby, roz + rbz)) / liz
    rlx = rox + zc * izx + rbx
    rly = roy + zc * izy + rby
    rlz = roz + zc * izz + rbz
    den = Q - S * tlr
    if not (abs(den) > 1e-300):
        return -1, 0.0
    ldx = (rlx - S * lx) / den
    ldy = (rly - S * ly) / den
    ldz = (rlz - S * lz) / den
    # 3. what the real (normalised) steering law delivers; biases close the linearisation gap
    vtx, vty, vtz, rtx, rty, rtz = _thrust_quadrature(seg, nseg, tgo, lx, ly, lz, ldx, ldy, ldz, tlr)
    vbx = vgx - vtx
    vby = vgy - vty
    vbz = vgz - vtz
    rbx = rlx - rtx
    rby = rly - rty
    rbz = rlz - rtz
    # 4. gravity: conic from a pseudo-state that is the least-squares straight-line fit of the powered path
    #    (thrust displacement modelled as a*t^2 + b*t^3 matching r_thrust, v_thrust at t_go)
    c1x = r[0] - 0.1 * rtx - tgo / 30.0 * vtx
    c1y = r[1] - 0.1 * rty - tgo / 30.0 * vty
    c1z = r[2] - 0.1 * rtz - tgo / 30.0 * vtz
    w1x = v[0] + 1.2 * rtx / tgo - 0.1 * vtx
    w1y = v[1] + 1.2 * rty / tgo - 0.1 * vty
    w1z = v[2] + 1.2 * rtz / tgo - 0.1 * vtz
    c2x, c2y, c2z, w2x, w2y, w2z, ok = _kepler(c1x, c1y, c1z, w1x, w1y, w1z, tgo, mu)
    if not ok:
        return -1, 0.0
    vgrx = w2x - w1x
    vgry = w2y - w1y
    vgrz = w2z - w1z
    rgx = c2x - c1x - w1x * tgo
    rgy = c2y - c1y - w1y * tgo
    rgz = c2z - c1z - w1z * tgo
    # 5. predicted cut-off state, desired state on the target, velocity-to-go correction
    rpx = r[0] + v[0] * tgo + rgx + rtx
    rpy = r[1] + v[1] * tgo + rgy + rty
    rpz = r[2] + v[2] * tgo + rgz + rtz
    c = _dot(rpx, rpy, rpz, ihx, ihy, ihz)
    ixx, ixy, ixz, ok = _unit(rpx - c * ihx, rpy - c * ihy, rpz - c * ihz)
    if not ok:
        return -1, 0.0
    rd = tgt[T_RD]
    vd = tgt[T_VD]
    gam = tgt[T_GAM]
    izx, izy, izz = _cross(ihx, ihy, ihz, ixx, ixy, ixz)
    sg = math.sin(gam)
    cg = math.cos(gam)
    vdx = vd * (sg * ixx + cg * izx)
    vdy = vd * (sg * ixy + cg * izy)
    vdz = vd * (sg * ixz + cg * izz)
    nvx = vdx - v[0] - vgrx + vbx
    nvy = vdy - v[1] - vgry + vby
    nvz = vdz - v[2] - vgrz + vbz
    dvgo = _norm(nvx - vgx, nvy - vgy, nvz - vgz)
    allv = nvx + nvy + nvz + ldx + ldy + ldz + rbx + rby + rbz + rgx + rgy + rgz + tgo
    if not math.isfinite(allv):
        return -1, 0.0
    # commit
    st[S_VGO] = nvx
    st[S_VGO + 1] = nvy
    st[S_VGO + 2] = nvz
    st[S_RGRAV] = rgx
    st[S_RGRAV + 1] = rgy
    st[S_RGRAV + 2] = rgz
    st[S_RBIAS] = rbx
    st[S_RBIAS + 1] = rby
    st[S_RBIAS + 2] = rbz
    st[S_VBIAS] = vbx
    st[S_VBIAS + 1] = vby
    st[S_VBIAS + 2] = vbz
    st[S_RD] = rd * ixx
    st[S_RD + 1] = rd * ixy
    st[S_RD + 2] = rd * ixz
    st[S_LAM] = lx
    st[S_LAM + 1] = ly
    st[S_LAM + 2] = lz
    st[S_LAMD] = ldx
    st[S_LAMD + 1] = ldy
    st[S_LAMD + 2] = ldz
    st[S_TLAM] = t + tlr
    st[S_TGO] = tgo
    st[S_DVGO] = dvgo
    st[S_VGOMAG] = _norm(nvx, nvy, nvz)
    if reachable:
        return 0, dvgo
    return 1, dvgo


@_jit
def _steer(st, t):
    """Thrust direction of the stored linear-tangent law at time t: unit(lam + lamdot (t - t_lam))."""
    dt = t - st[S_TLAM]
    ux, uy, uz, ok = _unit(st[S_LAM] + st[S_LAMD] * dt, st[S_LAM + 1] + st[S_LAMD + 1] * dt,
                           st[S_LAM + 2] + st[S_LAMD + 2] * dt)
    if not ok:
        return st[S_UOUT], st[S_UOUT + 1], st[S_UOUT + 2]
    return ux, uy, uz


@_jit
def _cold_start(t, r, v, m, a_sens, tgt, ph, st, mu, seg):
    """Initial guesses. The cut-off point lies in the target plane, ahead of the current position by the range
    angle flown in a t_go at the mean of the current horizontal and the target speeds; v_go is the target
    velocity there minus the current velocity and the mean gravity over t_go; t_go follows from |v_go| by the
    rocket equation (two fixed-point passes). The gravity position integral starts as g t_go^2 / 2."""
    ihx = tgt[T_IH]
    ihy = tgt[T_IH + 1]
    ihz = tgt[T_IH + 2]
    c = _dot(r[0], r[1], r[2], ihx, ihy, ihz)
    i0x, i0y, i0z, ok = _unit(r[0] - c * ihx, r[1] - c * ihy, r[2] - c * ihz)
    if not ok:
        return False
    j0x, j0y, j0z = _cross(ihx, ihy, ihz, i0x, i0y, i0z)       # down-range at the current position
    gam = tgt[T_GAM]
    vd = tgt[T_VD]
    rd = tgt[T_RD]
    rn = _norm(r[0], r[1], r[2])
    vh = _dot(v[0], v[1], v[2], j0x, j0y, j0z)
    gx, gy, gz = _gravity_accel(r[0], r[1], r[2], mu)
    tgo = 0.0
    for it in range(3):
        th = 0.5 * (max(vh, 0.0) + vd) * tgo / (0.5 * (rn + rd))
        ct = math.cos(th)
        sn = math.sin(th)
        ixx = ct * i0x + sn * j0x
        ixy = ct * i0y + sn * j0y
        ixz = ct * i0z + sn * j0z
        izx, izy, izz = _cross(ihx, ihy, ihz, ixx, ixy, ixz)
        vdx = vd * (math.sin(gam) * ixx + math.cos(gam) * izx)
        vdy = vd * (math.sin(gam) * ixy + math.cos(gam) * izy)
        vdz = vd * (math.sin(gam) * ixz + math.cos(gam) * izz)
        g2x, g2y, g2z = _gravity_accel(rd * ixx, rd * ixy, rd * ixz, mu)
        gmx = 0.5 * (gx + g2x)
        gmy = 0.5 * (gy + g2y)
        gmz = 0.5 * (gz + g2z)
        vgx = vdx - v[0] - gmx * tgo
        vgy = vdy - v[1] - gmy * tgo
        vgz = vdz - v[2] - gmz * tgo
        tg, nseg, L, J, S, Q, reach, ok = _burn_plan(_norm(vgx, vgy, vgz), m, ph, a_sens, seg)
        if not ok:
            return False
        tgo = tg
    st[S_RD] = rd * ixx
    st[S_RD + 1] = rd * ixy
    st[S_RD + 2] = rd * ixz
    st[S_VGO] = vgx
    st[S_VGO + 1] = vgy
    st[S_VGO + 2] = vgz
    for k in range(3):
        st[S_RBIAS + k] = 0.0
        st[S_VBIAS + k] = 0.0
    # gravity position integral for a unit t_go; the first pass scales it by (t_go / 1)^2 (S_TGO = 1)
    st[S_RGRAV] = 0.5 * gmx
    st[S_RGRAV + 1] = 0.5 * gmy
    st[S_RGRAV + 2] = 0.5 * gmz
    st[S_TGO] = 1.0
    return True


@_jit
def _terminal_tgo(st, m, ph, a_sens, seg):
    vrem = st[S_VREM]
    if vrem <= 0.0:
        return 0.0, True
    tgo, nseg, L, J, S, Q, reachable, ok = _burn_plan(vrem, m, ph, a_sens, seg)
    if not ok:
        return 0.0, False
    return tgo, reachable


@_jit
def _update_one(t, r, v, m, a_sens, dvs, use_dvs, tgt, ph, st, cfg, seg, backup):
    """Guidance update of one trajectory (state row st modified in place). dvs: sensed thrust velocity
    increment since the previous update (used when use_dvs, else derived from navigation)."""
    mu = cfg[C_MU]
    status = int(st[S_STATUS])
    if status == ST_CUTOFF:
        return
    first = st[S_INIT] < 0.5
    # ---------------- navigated thrust velocity since the last update (gravity removed, trapezoid rule)
    # (in the terminal count-down always from navigation: it then also absorbs gravity-model errors such as J2
    #  over the last seconds, because what must be met is the navigated velocity)
    dvx = dvy = dvz = 0.0
    if not first and use_dvs and status != ST_TERMINAL:
        dvx = dvs[0]
        dvy = dvs[1]
        dvz = dvs[2]
    elif not first:
        dt = t - st[S_TPREV]
        if dt > 0.0:
            g1x, g1y, g1z = _gravity_accel(st[S_RPREV], st[S_RPREV + 1], st[S_RPREV + 2], mu)
            g2x, g2y, g2z = _gravity_accel(r[0], r[1], r[2], mu)
            dvx = v[0] - st[S_VPREV] - 0.5 * (g1x + g2x) * dt
            dvy = v[1] - st[S_VPREV + 1] - 0.5 * (g1y + g2y) * dt
            dvz = v[2] - st[S_VPREV + 2] - 0.5 * (g1z + g2z) * dt
    st[S_TPREV] = t
    for k in range(3):
        st[S_RPREV + k] = r[k]
        st[S_VPREV + k] = v[k]
    # ---------------- terminal count-down: steering frozen, cut off when the velocity to go is met
    if status == ST_TERMINAL:
        st[S_VREM] -= _dot(dvx, dvy, dvz, st[S_UC], st[S_UC + 1], st[S_UC + 2])
        tgo, reach = _terminal_tgo(st, m, ph, a_sens, seg)
        st[S_TGO] = tgo
        st[S_REACH] = 1.0 if reach else 0.0
        st[S_TCUT] = t + tgo
        ux, uy, uz = _steer(st, t)
        st[S_UOUT] = ux
        st[S_UOUT + 1] = uy
        st[S_UOUT + 2] = uz
        st[S_ITER] = 0.0
        if tgo <= 0.0:
            st[S_STATUS] = ST_CUTOFF
        return
    # ---------------- predictor-corrector
    for k in range(NS):
        backup[k] = st[k]
    if first:
        if not _cold_start(t, r, v, m, a_sens, tgt, ph, st, mu, seg):
            for k in range(NS):
                st[k] = backup[k]
            st[S_STATUS] = ST_FAILED
            st[S_NFAIL] += 1.0
            ux, uy, uz, ok = _unit(v[0], v[1], v[2])      # no solution yet: prograde
            if ok:
                st[S_UOUT] = ux
                st[S_UOUT + 1] = uy
                st[S_UOUT + 2] = uz
            return
        maxit = int(cfg[C_MAXIT_COLD])
    else:
        st[S_VGO] -= dvx
        st[S_VGO + 1] -= dvy
        st[S_VGO + 2] -= dvz
        maxit = int(cfg[C_MAXIT_UPD])
    code = 0
    conv = False
    nit = 0
    for it in range(maxit):
        code, dvgo = _cycle(t, r, v, m, a_sens, tgt, ph, st, cfg, seg)
        nit = it + 1
        if code < 0:
            break
        tol = max(cfg[C_TOL_REL] * st[S_VGOMAG], cfg[C_TOL_ABS])
        if dvgo <= tol:
            conv = True
            break
    st[S_ITER] = nit
    if code < 0:
        # numerical failure: keep the last good steering law (if any), count the failure
        nfail = backup[S_NFAIL] + 1.0
        for k in range(NS):
            st[k] = backup[k]
        st[S_TPREV] = t
        for k in range(3):
            st[S_RPREV + k] = r[k]
            st[S_VPREV + k] = v[k]
        if not first:
            st[S_VGO] -= dvx
            st[S_VGO + 1] -= dvy
            st[S_VGO + 2] -= dvz
        st[S_NFAIL] = nfail
        st[S_STATUS] = ST_FAILED
        st[S_ITER] = nit
        if st[S_INIT] > 0.5:
            ux, uy, uz = _steer(st, t)
        else:
            ux, uy, uz, ok = _unit(v[0], v[1], v[2])
            if not ok:
                ux, uy, uz = 1.0, 0.0, 0.0
        st[S_UOUT] = ux
        st[S_UOUT + 1] = uy
        st[S_UOUT + 2] = uz
        return
    st[S_NFAIL] = 0.0
    st[S_INIT] = 1.0
    ux, uy, uz = _steer(st, t)
    st[S_UOUT] = ux
    st[S_UOUT + 1] = uy
    st[S_UOUT + 2] = uz
    st[S_TCUT] = t + st[S_TGO]
    st[S_REACH] = 1.0 if code == 0 else 0.0
    if code == 1:
        st[S_STATUS] = ST_UNREACHABLE
    elif conv:
        st[S_STATUS] = ST_CONVERGED
    elif first:
        st[S_STATUS] = ST_NOT_CONVERGED
    else:
        st[S_STATUS] = ST_CONVERGING
    # ---------------- enter the terminal phase once converged and close to cut-off
    if st[S_TGO] < cfg[C_FREEZE] and (conv or code == 1 or st[S_TGO] < 0.5 * cfg[C_FREEZE]):
        # thrust velocity still to be delivered by the frozen law: v_go minus the linearisation bias
        ucx, ucy, ucz, ok = _unit(st[S_VGO] - st[S_VBIAS], st[S_VGO + 1] - st[S_VBIAS + 1],
                                  st[S_VGO + 2] - st[S_VBIAS + 2])
        if ok:
            st[S_UC] = ucx
            st[S_UC + 1] = ucy
            st[S_UC + 2] = ucz
            st[S_VREM] = _norm(st[S_VGO] - st[S_VBIAS], st[S_VGO + 1] - st[S_VBIAS + 1],
                               st[S_VGO + 2] - st[S_VBIAS + 2])
            st[S_STATUS] = ST_TERMINAL


@_jit
def update_batch(t, r, v, m, a_sens, dvs, use_dvs, active, tgt, ph, st, cfg):
    """Guidance update of all active trajectories: r, v (N,3), m (N,), a_sens (N,) (<= 0: unused),
    dvs (N,3) sensed thrust velocity since the last update (used if use_dvs), active (N,) bool, tgt (N,NT),
    ph (N,P,4), st (N,NS) modified in place, cfg (C_NC,)."""
    n = r.shape[0]
    seg = np.empty((ph.shape[1] + 1, 4))
    backup = np.empty(NS)
    for i in range(n):
        if active[i]:
            fin = m[i] > 0.0 and math.isfinite(m[i]) and math.isfinite(a_sens[i])
            for k in range(3):
                fin = fin and math.isfinite(r[i, k]) and math.isfinite(v[i, k]) and math.isfinite(dvs[i, k])
            if not fin:
                st[i, S_STATUS] = ST_FAILED     # bad navigation input: keep the state, fly the last law
                continue
            _update_one(t, r[i], v[i], m[i], a_sens[i], dvs[i], use_dvs, tgt[i], ph[i], st[i], cfg, seg, backup)


@_jit
def steer_batch(t, st, out):
    """Commanded thrust direction at time t for every row (frozen after cut-off, last output if invalid)."""
    for i in range(st.shape[0]):
        s = int(st[i, S_STATUS])
        if st[i, S_INIT] > 0.5 and s != ST_CUTOFF:
            ux, uy, uz = _steer(st[i], t)
        else:
            ux = st[i, S_UOUT]
            uy = st[i, S_UOUT + 1]
            uz = st[i, S_UOUT + 2]
        out[i, 0] = ux
        out[i, 1] = uy
        out[i, 2] = uz


def kepler(r0, v0, dt, mu):
    """Python wrapper of the conic propagator: (r (3,), v (3,), ok)."""
    out = _kepler(float(r0[0]), float(r0[1]), float(r0[2]), float(v0[0]), float(v0[1]), float(v0[2]),
                  float(dt), float(mu))
    return np.array(out[:3]), np.array(out[3:6]), bool(out[6])


def burn_plan(dv, m, ph, a_sens=0.0):
    """Python wrapper of the burn plan: (tgo, L, J, S, Q, reachable, segments (nseg,4))."""
    ph = np.ascontiguousarray(ph, dtype=float)
    seg = np.zeros((ph.shape[0] + 1, 4))
    tgo, nseg, L, J, S, Q, reach, ok = _burn_plan(float(dv), float(m), ph, float(a_sens), seg)
    return tgo, L, J, S, Q, reach, ok, seg[:nseg].copy()


@_jit
def frame_batch(t, dt_frame, t_hold, fpu, r, v, m, a_sens, dvs, use_dvs, active, count, dv_acc, cut, updated,
                tgt, ph, st, cfg, u_out):
    """One flight-software frame for every row (see gnc.guidance.peg_frame.PegFrameDriver).

    count (N,) int64 frames since activation (-1 never active), dv_acc (N,3) IMU increments since the last
    update, cut (N,) latched cut-off flags, updated (N,) bool output; u_out (N,3) thrust directions, evaluated
    at t + t_hold (half a frame compensates the zero-order hold of the command over the frame).
    """
    n = r.shape[0]
    seg = np.empty((ph.shape[1] + 1, 4))
    backup = np.empty(NS)
    for i in range(n):
        updated[i] = False
        if active[i] and not cut[i]:
            count[i] += 1
            if count[i] == 0:
                dv_acc[i, 0] = 0.0
                dv_acc[i, 1] = 0.0
                dv_acc[i, 2] = 0.0
            elif use_dvs:
                dv_acc[i, 0] += dvs[i, 0]
                dv_acc[i, 1] += dvs[i, 1]
                dv_acc[i, 2] += dvs[i, 2]
            if count[i] % fpu == 0 or int(st[i, S_STATUS]) == ST_TERMINAL:
                fin = m[i] > 0.0 and math.isfinite(m[i]) and math.isfinite(a_sens[i])
                for k in range(3):
                    fin = fin and math.isfinite(r[i, k]) and math.isfinite(v[i, k]) and math.isfinite(dv_acc[i, k])
                if fin:
                    _update_one(t, r[i], v[i], m[i], a_sens[i], dv_acc[i], use_dvs, tgt[i], ph[i], st[i], cfg,
                                seg, backup)
                else:
                    st[i, S_STATUS] = ST_FAILED
                updated[i] = True
                dv_acc[i, 0] = 0.0
                dv_acc[i, 1] = 0.0
                dv_acc[i, 2] = 0.0
            s = int(st[i, S_STATUS])
            if s == ST_CUTOFF or (s == ST_TERMINAL and st[i, S_TCUT] <= t + dt_frame):
                cut[i] = True
        s = int(st[i, S_STATUS])
        if st[i, S_INIT] > 0.5 and s != ST_CUTOFF and not cut[i]:
            ux, uy, uz = _steer(st[i], t + t_hold)
            st[i, S_UOUT] = ux
            st[i, S_UOUT + 1] = uy
            st[i, S_UOUT + 2] = uz
        u_out[i, 0] = st[i, S_UOUT]
        u_out[i, 1] = st[i, S_UOUT + 1]
        u_out[i, 2] = st[i, S_UOUT + 2]
