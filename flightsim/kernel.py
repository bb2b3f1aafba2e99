"""The compiled 6DOF kernel: equations of motion, force and moment sources, RK4 stepping, step-boundary events.

Everything here is numba ``njit(cache=True)`` over packed arrays (built by ``flightsim.sim``), so one RK4 step of
one trajectory costs about a microsecond and a batch of trajectories is advanced in parallel over threads
(``prange``) with exactly the same per-trajectory code, hence bitwise-identical results alone or in a batch.

State vector of one trajectory (``x``, float64)::

    0:3   r_I      position of the centre of mass, ECI [m]
    3:6   v_I      velocity of the centre of mass, ECI [m/s]
    6:10  q_BI     attitude quaternion, scalar first (flightsim.frames convention)
    10:13 omega_B  angular rate of B relative to I, body axes [rad/s]
    13:13+E        propellant remaining per mass element [kg]
    then 2A        actual gimbal deflections (pitch, yaw) per actuator [rad] (A actuators: an engine with its own
                   gimbal, or the lumped engines of a group; ``ea_i``/``ea_f`` below)
    then 3         integral of the specific force over the current frame, ECI [m/s]   (IMU velocity increments)
    then 3         integral of omega_B over the current frame [rad]                   (gyro angle increments)

Discrete state (``disc``, int64): [status, aero_config, clamp_count, group_on[G]..., attached[E]...].

Per-run parameters (``pm``, float64, one row per trajectory; built by ``flightsim.deltas.run_parameters``): the flown
vehicle's departures from its model, unknown to the flight software::

    0 thrust multiplier (all groups)   1 mass-flow multiplier (all groups)   2 CA and CD multiplier   3 CN multiplier
    4 shift of the centre of pressure along body x [m]
    5 + 6 g + (0..5)   group g: thrust multiplier, mass-flow multiplier, cos and sin of (cant + misalignment) in
                       pitch, cos and sin of (cant + misalignment) in yaw
    5 + 6 G + 10 e + (0..9)   element e: additive mass-property row (MASS_COLUMNS) added while it is attached

Engine groups and actuators: a group (``eg_i`` (G,) its element, ``eg_f`` (G, 12) = n Tvac, n mdot, n A_exit,
resultant thrust point x y z, cant pitch / yaw, limit, tau, rate, 0) is what burns, depletes, is cut off and is
dispersed (thrust and mass-flow scales, misalignment); an actuator (``ea_i`` (A,) its group, ``ea_f`` (A, 8) =
share of the group's thrust, mount point x y z [m], gimbal limit [rad], actuator lag [s], rate limit [rad/s], 0)
is one thrust line with its own gimbal: one per engine (so a differential deflection rolls the vehicle) or one
for a group's lumped engines. ``ucmd`` (A, 2) holds the commanded deflections per actuator.

Order of evaluation inside one derivative call (and why):
 1. mass properties from the propellant state (everything below needs m, c, J);
 2. position -> geodetic (altitude drives the atmosphere and the wind);
 3. atmosphere, then wind -> air-relative velocity in body axes;
 4. force and moment sources, each a function returning a body-frame force and a moment about the centre of
    mass: ``src_aero`` (needs qbar, Mach, alpha, the moving centre of mass), ``src_engine`` per running actuator
    (ambient pressure, its actuator state and mount point), ``src_gravity`` (position, mass);
 5. sums -> translational and rotational derivatives; propellant rates (the actuator rates: ``deriv`` only,
    ``actuator_rates``; the stepper solves the actuator exactly, below).
Sources never call each other; adding one is one function and one sum in ``deriv_cs``.

Equations: ``r' = v``, ``v' = g(r) + C_IB F_B / m``, ``q' = 0.5 Omega(w) q``,
``w' = J^-1 (M_B - w x J w)`` (quasi-rigid body: the J-dot and jet-damping terms are neglected, as in the thesis),
``p_e' = -sum(mdot of the running groups drawing from e)``,
``delta' = clip((clip(delta_cmd, +-lim) - delta) / tau, +-rate)`` per actuator. The actuator is not integrated
by RK4: its command is held over a step (it changes at frame boundaries only), so the stepper advances it with the
exact solution of that equation (``actuator_exact``) and gives the other states its exact value at each RK4 stage
time. RK4 on the lag itself would be unusable at the frame-long step (h / tau = 2: amplification 1/3 per step
instead of exp(-2) = 0.14, and the rate-limit corner is not smooth).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

from .earth import gravity_s
from .frames import JIT, dcm_from_quat_t, geodetic_from_ecef_s

# per-run parameter layout (pm columns; see the module docstring)
PM_XCP = 4
PM_GROUP = 5
PM_GROUP_W = 6
PM_ELEM_W = 10


def pm_width(nE, nG):
    """Number of per-run parameter columns for nE mass elements and nG engine groups."""
    return PM_GROUP + PM_GROUP_W * nG + PM_ELEM_W * nE


# status codes (disc[:, 0])
RUNNING = 0
ST_TFINAL = 1
ST_GROUND = 2
ST_BURNOUT = 3
ST_TABLE = 4
ST_NONFINITE = 5
ST_FSW = 6
STATUS_NAMES = {RUNNING: "running", ST_TFINAL: "t_final reached", ST_GROUND: "ground impact",
                ST_BURNOUT: "all engines off", ST_TABLE: "aerodynamic table out of range (policy 'error')",
                ST_NONFINITE: "non-finite state (diverged)", ST_FSW: "stopped by flight software"}

# event codes
EV_DEPLETION = 1
EV_JETTISON = 2
EV_CUTOFF = 3
EV_STATUS = 4
EV_SEQUENCE = 5
EV_CONDITION = 6
EVENT_NAMES = {EV_DEPLETION: "propellant depletion", EV_JETTISON: "jettison", EV_CUTOFF: "engine cutoff command",
               EV_STATUS: "stop", EV_SEQUENCE: "sequence", EV_CONDITION: "condition met"}

# sequence actions (act_i[a, 0]; see flightsim.sequence) and their triggers (act_i[a, 2]: 0 at a time, 1 after
# another action, 2 after a group's propellant depletion, 3 on a condition; act_i[a, 3] the reference)
SEQ_IGNITE = 1
SEQ_CUTOFF = 2
SEQ_JETTISON = 3
SEQ_COAST = 4

# output channels (y) computed at frame boundaries
Y_NAMES = ("alt_m", "lat_rad", "lon_rad", "vN_m_s", "vE_m_s", "vD_m_s", "mach", "qbar_Pa", "alpha_rad",
           "beta_rad", "alpha_total_rad", "airspeed_m_s", "mass_kg", "cg_x_m", "cg_y_m", "cg_z_m", "Ixx_kg_m2",
           "Iyy_kg_m2", "Izz_kg_m2", "thrust_N", "Fa_x_N", "Fa_y_N", "Fa_z_N", "Ma_x_Nm", "Ma_y_Nm", "Ma_z_Nm",
           "psi_rad", "theta_rad", "phi_rad", "g_down_m_s2", "rho_kg_m3", "p_Pa", "T_K", "a_m_s",
           "f_x_m_s2", "f_y_m_s2", "f_z_m_s2", "windN_m_s", "windE_m_s", "windD_m_s")
NY = len(Y_NAMES)
YI = {n: i for i, n in enumerate(Y_NAMES)}
# the output channels that need none of the force sources (position, velocity, air data, mass properties,
# attitude, atmosphere, wind): a record of only these evaluates the derivative up to the angle of attack
# (``deriv_cs`` with want_y = 2), not the aerodynamics, engines and gravitation
Y_LIGHT = tuple(nm for nm in Y_NAMES if nm not in ("thrust_N", "Fa_x_N", "Fa_y_N", "Fa_z_N", "Ma_x_Nm", "Ma_y_Nm",
                                                   "Ma_z_Nm", "g_down_m_s2", "f_x_m_s2", "f_y_m_s2", "f_z_m_s2"))
Y_LIGHT_MASK = np.array([nm in Y_LIGHT for nm in Y_NAMES])
# groups of light channels behind transcendental functions that a light evaluation can skip (want_y = 2 plus the
# bits of the groups not wanted; ``light_want``): latitude and longitude (two atan2), the angle of attack (atan2),
# the sideslip (asin; apart from the angle of attack because the Monte Carlo records the sideslip only; the total
# angle of attack is not in a group), the Euler angles (two atan2, an asin)
Y_SKIP_GEO, Y_SKIP_ALPHA, Y_SKIP_EULER, Y_SKIP_BETA = 4, 8, 16, 32
Y_SKIP_BITS = (Y_SKIP_GEO, Y_SKIP_ALPHA, Y_SKIP_EULER, Y_SKIP_BETA)
Y_GROUP = np.array([{"lat_rad": Y_SKIP_GEO, "lon_rad": Y_SKIP_GEO, "alpha_rad": Y_SKIP_ALPHA,
                     "beta_rad": Y_SKIP_BETA, "psi_rad": Y_SKIP_EULER, "theta_rad": Y_SKIP_EULER,
                     "phi_rad": Y_SKIP_EULER}.get(nm, 0) for nm in Y_NAMES], np.int64)
# a light want_y plus this bit: after the light channels the derivative goes on to dx (the force-source channels
# are not written): the frame start's output evaluation that the next step's first RK4 stage reuses (``frame_cache``)
Y_THEN_DX = 64


def light_want(ycols) -> int:
    """The want_y of ``deriv_cs`` that evaluates the output channels ycols (indices into Y_NAMES) and as few
    others as it can: 1 (every channel) if one of them needs a force source, else 2 (``Y_LIGHT``) plus the bit of
    every group of ``Y_GROUP`` none of them is in (those channels are then left as they were)."""
    ycols = np.asarray(ycols, np.int64)
    if not bool(np.all(Y_LIGHT_MASK[ycols])):
        return 1
    want = 2
    for b in Y_SKIP_BITS:
        if not bool(np.any(Y_GROUP[ycols] == b)):
            want += b
    return want

# hot path (derivative and stepper): compiled without numba's reference-counting runtime (_nrt=False). With it,
# every array reaching the inlined derivative (through the vehicle/environment tuples and the per-stage argument
# copies) cost an atomic incref and decref per RK4 stage, about 25 of each: measured with perf, NRT_incref/decref
# were 28 % of the single-thread step and, being atomic on arrays shared by all threads, they also stalled the
# batch on cache-line traffic. Without the runtime the stepper cannot allocate: scratch arrays come from the batch
# drivers (one block per trajectory, see advance_serial/advance_parallel). numpy's error model: a float division
# by zero gives inf/nan (caught by the non-finite-state stop) instead of raising. Not fastmath: IEEE semantics.
KJIT = dict(JIT, error_model="numpy", _nrt=False)

# the geodetic conversion is a chain of dependent square roots: inlined into the derivative, the processor overlaps
# it with the independent work around it (mass properties, attitude matrix, gravitation)
_geodetic_inl = njit(inline="always", **KJIT)(geodetic_from_ecef_s.py_func)
_dcm_bi = njit(inline="always", **KJIT)(dcm_from_quat_t.py_func)     # C_BI as nine scalars


# ----------------------------------------------------------------------------- tables
@njit(**JIT)
def _find(bp, n, v):
    """Segment index i with bp[i] <= v <= bp[i+1] (v already clamped into [bp[0], bp[n-1]])."""
    lo = 0
    hi = n - 1
    while hi - lo > 1:
        mid = (lo + hi) >> 1
        if bp[mid] <= v:
            lo = mid
        else:
            hi = mid
    return lo


@njit(inline="always", **KJIT)
def _find_from(bp, n, v, hint, j):
    """_find(bp, n, v) searched from the segment hint[j] of the previous call (stored as a float; written back):
    the same index (the largest i in [0, n-2] with bp[i] <= v) found by checking the hinted segment and its
    upper neighbour, with the bisection as the fallback. A derivative evaluation's table arguments (propellant,
    altitude, Mach, angle of attack) move by a small part of a segment per RK4 stage, so the bracket is almost
    always the previous one: four bisections of 5-7 levels per stage avoided."""
    i = int(hint[j]) if hint[j] >= 0.0 and hint[j] <= n - 2 else -1
    if i >= 0:
        if bp[i] <= v:
            if i == n - 2 or v < bp[i + 1]:
                return i
            i += 1
            if i == n - 2 or v < bp[i + 1]:
                hint[j] = i
                return i
        elif i > 0 and bp[i - 1] <= v:
            hint[j] = i - 1
            return i - 1
    i = _find(bp, n, v)
    hint[j] = i
    return i


@njit(inline="always", **KJIT)
def segment_from(bp, n, v, hint, j):
    """segment(bp, n, v) with the bracket searched from hint[j] (``_find_from``)."""
    if v < bp[0]:
        v = bp[0]
    if v > bp[n - 1]:
        v = bp[n - 1]
    i = _find_from(bp, n, v, hint, j)
    return i, (v - bp[i]) / (bp[i + 1] - bp[i])


@njit(inline="always", **KJIT)
def segment(bp, n, v):
    """(i, s): segment and fraction of v in the first n breakpoints bp, v clamped into [bp[0], bp[n-1]] (linear
    interpolation of a table that is held at its ends, e.g. mass properties against propellant)."""
    if v < bp[0]:
        v = bp[0]
    if v > bp[n - 1]:
        v = bp[n - 1]
    i = _find(bp, n, v)
    return i, (v - bp[i]) / (bp[i + 1] - bp[i])


@njit(**JIT)
def _slope(bp, n, y, k):
    """Finite-difference slope at breakpoint k (central inside, one-sided at the ends)."""
    if n < 2:
        return 0.0
    if k == 0:
        return (y[1] - y[0]) / (bp[1] - bp[0])
    if k == n - 1:
        return (y[n - 1] - y[n - 2]) / (bp[n - 1] - bp[n - 2])
    return (y[k + 1] - y[k - 1]) / (bp[k + 1] - bp[k - 1])


@njit(**JIT)
def _herm(bp, n, y, i, v):
    """Cubic Hermite (Catmull-Rom style slopes) on segment i; exact at breakpoints, C1."""
    h = bp[i + 1] - bp[i]
    s = (v - bp[i]) / h
    m0 = _slope(bp, n, y, i) * h
    m1 = _slope(bp, n, y, i + 1) * h
    s2 = s * s
    s3 = s2 * s
    return ((2 * s3 - 3 * s2 + 1) * y[i] + (s3 - 2 * s2 + s) * m0 + (-2 * s3 + 3 * s2) * y[i + 1]
            + (s3 - s2) * m1)


@njit(**JIT)
def interp2(xb, nx, yb, ny, tab, x, y, cubic, col):
    """2-D table lookup tab[ix, iy] at (x, y) already clamped; linear or cubic in each dimension.

    col is a scratch array of length >= nx.
    """
    i = _find(xb, nx, x)
    j = _find(yb, ny, y)
    if not cubic:
        sx = (x - xb[i]) / (xb[i + 1] - xb[i])
        sy = (y - yb[j]) / (yb[j + 1] - yb[j])
        a0 = tab[i, j] + sy * (tab[i, j + 1] - tab[i, j])
        a1 = tab[i + 1, j] + sy * (tab[i + 1, j + 1] - tab[i + 1, j])
        return a0 + sx * (a1 - a0)
    # cubic in y for the rows needed by the x stencil, then cubic in x
    lo = i - 1 if i > 0 else 0
    hi = i + 2 if i + 2 < nx else nx - 1
    for k in range(lo, hi + 1):
        col[k] = _herm(yb, ny, tab[k], j, y)
    # slopes in x need rows i-1..i+2 only: _herm reads col[i-1..i+2]
    return _herm(xb, nx, col, i, x)


@njit(**JIT)
def interp1(xb, n, y, x, cubic):
    i = _find(xb, n, x)
    if cubic:
        return _herm(xb, n, y, i, x)
    s = (x - xb[i]) / (xb[i + 1] - xb[i])
    return y[i] + s * (y[i + 1] - y[i])


@njit(inline="always", **KJIT)
def _exp_small(z):
    """exp(z): a degree-6 Taylor polynomial for |z| < 0.01 (truncation below 2e-18, i.e. exact to round-off),
    math.exp otherwise. The atmosphere table steps are 10 m, so |z| <= 0.002 there."""
    if -0.01 < z < 0.01:
        return 1.0 + z * (1.0 + z * (0.5 + z * (1.0 / 6.0 + z * (1.0 / 24.0 + z * (1.0 / 120.0 + z * (1.0 / 720.0))))))
    return math.exp(z)


@njit(inline="always", **KJIT)
def _cos_sin_small(d):
    """(cos d, sin d): Taylor polynomials to degree 14 / 13 for |d| < 0.5 (truncation below 3e-17, i.e. round-off),
    the library functions otherwise. Gimbal deflections are a few degrees."""
    if -0.5 < d < 0.5:
        d2 = d * d
        c = 1.0 + d2 * (-0.5 + d2 * (1.0 / 24.0 + d2 * (-1.0 / 720.0 + d2 * (1.0 / 40320.0 + d2 * (
            -1.0 / 3628800.0 + d2 * (1.0 / 479001600.0 + d2 * (-1.0 / 87178291200.0)))))))
        sn = d * (1.0 + d2 * (-1.0 / 6.0 + d2 * (1.0 / 120.0 + d2 * (-1.0 / 5040.0 + d2 * (1.0 / 362880.0 + d2 * (
            -1.0 / 39916800.0 + d2 * (1.0 / 6227020800.0)))))))
        return c, sn
    return math.cos(d), math.sin(d)


# ----------------------------------------------------------------------------- force and moment sources
# Each source returns its body-frame force [N] and its moment about the centre of mass (cx, cy, cz) [N m]; the
# derivative sums them. They are inlined into the derivative (no call overhead in the RK4 stage loop).
@njit(inline="always", **KJIT)
def src_aero(cfg, qbar, mach, V, ub, vb, wb, cross, alpha_t, cx, cy, cz, wx, wy, wz, ae_mach, ae_alpha, ae_tab,
             ae_cd, ae_s, ae_n, pm, work, hint):
    """Aerodynamic force and moment of configuration cfg: ``(Fx, Fy, Fz, Mx, My, Mz, status)``.

    Axial force ``-qbar S CA`` along -x, normal force ``qbar S CN`` against the cross-flow (vb, wb) at
    ``(xcp, 0, 0)``, drag ``qbar S CD`` along the air-relative velocity (ub, vb, wb) [m/s], rate damping
    (Clp, Cmq, Cnr) on (wx, wy, wz) [rad/s]; per-run multipliers pm[2] (CA, CD), pm[3] (CN) and the shift
    pm[PM_XCP] of the centre of pressure [m]. status: 0, -1 (table clamped, policy 'clamp') or 4 (out of the
    table, policy 'error'). work: scratch of length >= 19 + nM (cubic interpolation); hint: the bracket hints
    (``deriv_cs``), slots 1 (Mach) and 2 (angle of attack) used by the bilinear tables."""
    Fx = 0.0
    Fy = 0.0
    Fz = 0.0
    Mx = 0.0
    My = 0.0
    Mz = 0.0
    status = 0
    if qbar > 0.0 and ae_s.shape[0] > 0:
        S = ae_s[cfg, 0]
        nM = ae_n[cfg, 0]
        nA = ae_n[cfg, 1]
        cubic = ae_s[cfg, 6] > 0.5
        Mc = mach
        Ac = alpha_t
        out = False
        if Mc < ae_mach[cfg, 0]:
            Mc = ae_mach[cfg, 0]
            out = True
        if Mc > ae_mach[cfg, nM - 1]:
            Mc = ae_mach[cfg, nM - 1]
            out = True
        if Ac > ae_alpha[cfg, nA - 1]:
            Ac = ae_alpha[cfg, nA - 1]
            out = True
        if out:
            if ae_s[cfg, 7] > 0.5:
                status = -1        # clamp: counted by the caller (once per accepted step)
            else:
                status = 4
        if cubic:
            col = work[19:19 + ae_mach.shape[1]]
            CA = interp2(ae_mach[cfg], nM, ae_alpha[cfg], nA, ae_tab[cfg, 0], Mc, Ac, True, col) * pm[2]
            CN = interp2(ae_mach[cfg], nM, ae_alpha[cfg], nA, ae_tab[cfg, 1], Mc, Ac, True, col) * pm[3]
            xcp = interp2(ae_mach[cfg], nM, ae_alpha[cfg], nA, ae_tab[cfg, 2], Mc, Ac, True, col) + pm[PM_XCP]
            CD = interp1(ae_mach[cfg], nM, ae_cd[cfg], Mc, True) * pm[2]
        else:
            # bilinear: one index search and one set of weights for the three tables of the same grid
            im = _find_from(ae_mach[cfg], nM, Mc, hint, 1)
            ja = _find_from(ae_alpha[cfg], nA, Ac, hint, 2)
            sx = (Mc - ae_mach[cfg, im]) / (ae_mach[cfg, im + 1] - ae_mach[cfg, im])
            sy = (Ac - ae_alpha[cfg, ja]) / (ae_alpha[cfg, ja + 1] - ae_alpha[cfg, ja])
            w00 = (1.0 - sx) * (1.0 - sy)
            w01 = (1.0 - sx) * sy
            w10 = sx * (1.0 - sy)
            w11 = sx * sy
            CA = (w00 * ae_tab[cfg, 0, im, ja] + w01 * ae_tab[cfg, 0, im, ja + 1] + w10 * ae_tab[cfg, 0, im + 1, ja]
                  + w11 * ae_tab[cfg, 0, im + 1, ja + 1]) * pm[2]
            CN = (w00 * ae_tab[cfg, 1, im, ja] + w01 * ae_tab[cfg, 1, im, ja + 1] + w10 * ae_tab[cfg, 1, im + 1, ja]
                  + w11 * ae_tab[cfg, 1, im + 1, ja + 1]) * pm[3]
            xcp = (w00 * ae_tab[cfg, 2, im, ja] + w01 * ae_tab[cfg, 2, im, ja + 1]
                   + w10 * ae_tab[cfg, 2, im + 1, ja] + w11 * ae_tab[cfg, 2, im + 1, ja + 1]) + pm[PM_XCP]
            CD = (ae_cd[cfg, im] + sx * (ae_cd[cfg, im + 1] - ae_cd[cfg, im])) * pm[2]
        qS = qbar * S
        Fx = -qS * CA
        if cross > 1e-12:
            qcn = qS * CN / cross
            Fy = -qcn * vb
            Fz = -qcn * wb
        if CD != 0.0:
            qcd = qS * CD / V
            Fx -= qcd * ub
            Fy -= qcd * vb
            Fz -= qcd * wb
        # moment of the aerodynamic force applied at (xcp, 0, 0) about the centre of mass
        lx = xcp - cx
        ly = -cy
        lz = -cz
        Mx = ly * Fz - lz * Fy
        My = lz * Fx - lx * Fz
        Mz = lx * Fy - ly * Fx
        if V > 1e-6:
            b = ae_s[cfg, 1]
            c = ae_s[cfg, 2]
            q2v = qS / (2.0 * V)
            Mx += q2v * b * b * ae_s[cfg, 3] * wx
            My += q2v * c * c * ae_s[cfg, 4] * wy
            Mz += q2v * b * b * ae_s[cfg, 5] * wz
    return Fx, Fy, Fz, Mx, My, Mz, status


@njit(inline="always", **KJIT)
def engine_direction(a, g, x, iD, pm, ea_f):
    """Unit thrust direction (body axes) of actuator a of group g: ``u_B = (cos ep cos ey, sin ey, sin ep cos ey)``
    with ``ep``/``ey`` the group's (cant + misalignment) from the per-run parameters plus the actuator's actual
    deflection (state x[iD + 2a], limited to +-ea_f[a, 4])."""
    gb = PM_GROUP + PM_GROUP_W * g
    lim = ea_f[a, 4]
    dp = x[iD + 2 * a]
    dy = x[iD + 2 * a + 1]
    if dp > lim:
        dp = lim
    if dp < -lim:
        dp = -lim
    if dy > lim:
        dy = lim
    if dy < -lim:
        dy = -lim
    # direction of (cant + misalignment + deflection) by angle addition from the per-run cos/sin of
    # (cant + misalignment)
    cdp, sdp = _cos_sin_small(dp)
    cdy, sdy = _cos_sin_small(dy)
    cep = pm[gb + 2] * cdp - pm[gb + 3] * sdp
    sep = pm[gb + 3] * cdp + pm[gb + 2] * sdp
    cey = pm[gb + 4] * cdy - pm[gb + 5] * sdy
    sey = pm[gb + 5] * cdy + pm[gb + 4] * sdy
    return cep * cey, sey, sep * cey


@njit(inline="always", **KJIT)
def src_engine(a, g, ux, uy, uz, pm, eg_f, ea_f, p_a, cx, cy, cz):
    """Thrust of actuator a (an engine, or a group's lumped engines) of running group g along the unit direction
    (ux, uy, uz) (``engine_direction``): ``(Fx, Fy, Fz, Mx, My, Mz, T)``.

    ``T = share (n Tvac thrust_mult - p_a n A_exit)`` (>= 0) [N] with the actuator's share ea_f[a, 0] of its
    group, applied at its own mount point ea_f[a, 1:4] [m]: so engines of one group deflected differently give a
    roll moment ``r x F``."""
    gb = PM_GROUP + PM_GROUP_W * g
    T = eg_f[g, 0] * pm[0] * pm[gb] - p_a * eg_f[g, 2]
    if T < 0.0:
        T = 0.0
    T = T * ea_f[a, 0]
    tx = T * ux
    ty = T * uy
    tz = T * uz
    lx = ea_f[a, 1] - cx
    ly = ea_f[a, 2] - cy
    lz = ea_f[a, 3] - cz
    return tx, ty, tz, ly * tz - lz * ty, lz * tx - lx * tz, lx * ty - ly * tx, T


@njit(inline="always", **KJIT)
def src_gravity(rx, ry, rz, m, C00, C01, C02, C10, C11, C12, C20, C21, C22, mu, ea, J2):
    """Gravitational force in body axes [N] (J2 field at the centre of mass, ECI position r [m], attitude C_BI
    as nine scalars); its moment about the centre of mass is zero (gravity gradient neglected)."""
    gx, gy, gz = gravity_s(rx, ry, rz, mu, ea, J2)
    return (m * (C00 * gx + C01 * gy + C02 * gz), m * (C10 * gx + C11 * gy + C12 * gz),
            m * (C20 * gx + C21 * gy + C22 * gz))


# ----------------------------------------------------------------------------- derivative
@njit(**JIT)
def deriv(t, x, dx, disc, ucmd, pm,
          mp_bp, mp_rows, mp_n, eg_i, eg_f, ea_i, ea_f, ae_mach, ae_alpha, ae_tab, ae_cd, ae_s, ae_n,
          atm_s, atm_tab, w_alt, w_ne, w_n, gust, gust_s, earth_p,
          nE, nG, work, want_y, y):
    """Time derivative of one trajectory's state. Returns 0, or a status code (table out of range).

    t [s] is the time since the start of the run; the Earth-rotation angle is earth_p[4] * t + earth_p[5].
    """
    th = earth_p[4] * t + earth_p[5]
    cth = math.cos(th)
    sth = math.sin(th)
    vt = (mp_bp, mp_rows, mp_n, eg_i, eg_f, ea_i, ea_f, ae_mach, ae_alpha, ae_tab, ae_cd, ae_s, ae_n)
    et = (atm_s, atm_tab, w_alt, w_ne, w_n, gust, gust_s, earth_p)
    st = deriv_cs(t, cth, sth, x, dx, disc, ucmd, pm, vt, et, nE, nG, work, want_y, y, np.full(3 + nE, -1.0),
                  work[0:0], False)
    actuator_rates(x, dx, ucmd, ea_f, 13 + nE, ea_i.shape[0])
    return st


@njit(inline="always", **KJIT)
def clip_sym(v, lim):
    """v clipped to [-lim, lim] (NaN stays NaN): the limited gimbal command of the actuator equation, one source
    for the equation's rates (``actuator_rates``) and its exact solution (``_actuators_at``)."""
    if v > lim:
        v = lim
    if v < -lim:
        v = -lim
    return v


@njit(inline="always", **KJIT)
def actuator_rates(x, dx, ucmd, ea_f, iD, nA):
    """dx's deflection rows := the actuator equation ``delta' = clip((clip(delta_cmd, +-lim) - delta) / tau,
    +-rate)`` per actuator (every actuator, running or not) at state x; ucmd (A, 2) the commands, ea_f the
    actuator table, iD the first deflection row, nA the number of actuators. Only ``deriv`` needs them (the
    stepper solves the equation exactly, module docstring)."""
    for a in range(nA):
        lim = ea_f[a, 4]
        for k in range(2):
            dx[iD + 2 * a + k] = clip_sym((clip_sym(ucmd[a, k], lim) - x[iD + 2 * a + k]) / ea_f[a, 5], ea_f[a, 6])


@njit(inline="always", **KJIT)
def deriv_cs(t, cth, sth, x, dx, disc, ucmd, pm, vt, et, nE, nG, work, want_y, y, hint, ud, ud_in):
    """deriv with the Earth-rotation angle given as (cth, sth) = (cos, sin)(earth_p[4] * t + earth_p[5]) [-].

    The RK4 stepper evaluates the trigonometric functions once per step and obtains the stage values by angle
    addition; t [s] is still used for the gust table. The vehicle and environment arrays come as two tuples
    vt = (mp_bp, mp_rows, mp_n, eg_i, eg_f, ea_i, ea_f, ae_mach, ae_alpha, ae_tab, ae_cd, ae_s, ae_n) and
    et = (atm_s, atm_tab, w_alt, w_ne, w_n, gust, gust_s, earth_p) (as for deriv; ucmd (A, 2) the commanded
    deflections per actuator, A = ea_i.shape[0]): with at most 30 arguments the
    call is not a star-args call in the bytecode, so numba can inline it into the RK4 stage loop.
    hint (>= 3 + nE floats): the table brackets of the previous evaluation, read and written (``_find_from``:
    0 wind altitude, 1 Mach, 2 angle of attack, 3 + e propellant of element e; any value is valid, the result
    does not depend on it; -1: none).
    want_y: 0 / False no outputs, 1 / True every output channel into y, 2 only the channels of ``Y_LIGHT``
    (returns after writing them: dx is then not computed; the other rows of y are left as they were); 2 plus
    bits ``Y_SKIP_*``: those of ``Y_LIGHT`` outside the groups of the bits (``Y_GROUP``, ``light_want``); a light
    want_y plus ``Y_THEN_DX``: its channels, then dx (the force-source channels not written).
    ud, ud_in: the running actuators' unit thrust directions (3 per actuator, ``engine_direction``): read from ud
    if ud_in (the caller knows they are those of this state's deflections: the RK4 stages at t + h/2), else
    computed and written to ud (empty: not written).
    """
    mp_bp, mp_rows, mp_n, eg_i, eg_f, ea_i, ea_f, ae_mach, ae_alpha, ae_tab, ae_cd, ae_s, ae_n = vt
    atm_s, atm_tab, w_alt, w_ne, w_n, gust, gust_s, earth_p = et
    mu = earth_p[0]
    ea = earth_p[1]
    ef = earth_p[2]
    J2 = earth_p[3]
    om = earth_p[4]
    rx, ry, rz = x[0], x[1], x[2]
    vx, vy, vz = x[3], x[4], x[5]
    q0, q1, q2, q3 = x[6], x[7], x[8], x[9]
    wx, wy, wz = x[10], x[11], x[12]
    iP = 13
    iD = 13 + nE
    iS = iD + 2 * ea_i.shape[0]
    status = 0

    # 1. mass properties (additive rows about the datum, then parallel axis to the centre of mass)
    _mass_sum(x, disc, mp_bp, mp_rows, mp_n, nE, nG, work, pm, hint)
    m = work[0]
    inv_m = 1.0 / m
    cx = work[1] * inv_m
    cy = work[2] * inv_m
    cz = work[3] * inv_m
    cc = cx * cx + cy * cy + cz * cz
    Jxx = work[4] - m * (cc - cx * cx)
    Jyy = work[5] - m * (cc - cy * cy)
    Jzz = work[6] - m * (cc - cz * cz)
    Jxy = work[7] + m * cx * cy
    Jxz = work[8] + m * cx * cz
    Jyz = work[9] + m * cy * cz

    # 2. attitude DCM and geodetic position
    C00, C01, C02, C10, C11, C12, C20, C21, C22 = _dcm_bi(q0, q1, q2, q3)
    ex = cth * rx + sth * ry                      # ECEF position
    ey = -sth * rx + cth * ry
    sl, cl, slon, clon, h = _geodetic_inl(ex, ey, rz, ea, ef)

    # 3. atmosphere (uniform table: log-linear in p and rho; above the top p = rho = 0, T and a held)
    # grid coordinate xg = h / (1 + h / r0): geopotential altitude for the standard atmospheres (layer bases on
    # nodes), geometric for tabulated ones (1/r0 = 0); see flightsim.atmosphere.AtmosphereTable
    h0 = atm_s[0]
    dh = atm_s[1]
    na = int(atm_s[3])
    xg = h / (1.0 + h * atm_s[4])
    above = xg > atm_s[2]
    if above:
        xg = atm_s[2]          # T and a held at their values at the model top
    u = (xg - h0) / dh
    if u < 0.0:
        u = 0.0                # below the table: bottom values held (ground impact stops such runs)
    ia = int(u)
    if ia > na - 2:
        ia = na - 2
    fr = u - ia
    # atm_tab (N, 6): a node's six values in one row, so the two nodes read here are in one or two cache lines
    T_K = atm_tab[ia, 0] + fr * (atm_tab[ia + 1, 0] - atm_tab[ia, 0])
    a_s = atm_tab[ia, 1] + fr * (atm_tab[ia + 1, 1] - atm_tab[ia, 1])
    if above:
        p_a = 0.0              # the thesis' convention: no air above the model top
        rho = 0.0
    else:
        # log-linear: p = p_i exp(fr (ln p_i+1 - ln p_i)); columns 2-5 hold p_i, its log step, rho_i, its log step
        p_a = atm_tab[ia, 2] * _exp_small(fr * atm_tab[ia, 3])
        rho = atm_tab[ia, 4] * _exp_small(fr * atm_tab[ia, 5])

    # wind (NED, Earth-relative; piecewise linear in altitude, held below the first point, zero above the top)
    wN = 0.0
    wE = 0.0
    wD = 0.0
    nw = w_n[0]
    if nw > 0 and h <= w_alt[nw - 1]:
        if h <= w_alt[0]:
            wN = w_ne[0, 0]
            wE = w_ne[0, 1]
        else:
            iw = _find_from(w_alt, nw, h, hint, 0)
            s = (h - w_alt[iw]) / (w_alt[iw + 1] - w_alt[iw])
            wN = w_ne[iw, 0] + s * (w_ne[iw + 1, 0] - w_ne[iw, 0])
            wE = w_ne[iw, 1] + s * (w_ne[iw + 1, 1] - w_ne[iw, 1])
    ngu = int(gust_s[2])
    if ngu > 1:
        ug = (t - gust_s[0]) / gust_s[1]
        if ug >= 0.0:
            ig = int(ug)
            if ig > ngu - 2:
                ig = ngu - 2
                fg = 1.0
            else:
                fg = ug - ig
            wN += gust[ig, 0] + fg * (gust[ig + 1, 0] - gust[ig, 0])
            wE += gust[ig, 1] + fg * (gust[ig + 1, 1] - gust[ig, 1])
            wD += gust[ig, 2] + fg * (gust[ig + 1, 2] - gust[ig, 2])
    # NED -> ECEF -> ECI wind
    nx_, ny_, nz_ = -sl * clon, -sl * slon, cl
    exx, exy = -slon, clon
    dx_, dy_, dz_ = -cl * clon, -cl * slon, -sl
    weX = wN * nx_ + wE * exx + wD * dx_
    weY = wN * ny_ + wE * exy + wD * dy_
    weZ = wN * nz_ + wD * dz_
    wiX = cth * weX - sth * weY
    wiY = sth * weX + cth * weY
    wiZ = weZ
    # air-relative velocity, ECI then body
    ax_ = vx + om * ry - wiX
    ay_ = vy - om * rx - wiY
    az_ = vz - wiZ
    ub = C00 * ax_ + C01 * ay_ + C02 * az_
    vb = C10 * ax_ + C11 * ay_ + C12 * az_
    wb = C20 * ax_ + C21 * ay_ + C22 * az_
    V = math.sqrt(ub * ub + vb * vb + wb * wb)
    qbar = 0.5 * rho * V * V
    mach = V / a_s if a_s > 0.0 else 0.0
    cross = math.sqrt(vb * vb + wb * wb)
    # total angle of attack: needed by the aerodynamics only (no air above the atmosphere's top, about two
    # thirds of an ascent) and by the outputs
    alpha_t = math.atan2(cross, ub) if (qbar > 0.0 or want_y) else 0.0

    # the output channels that need no force source (Y_LIGHT), here so that want_y >= 2 stops after them (and
    # skips the groups of its bits)
    if want_y:
        wmask = int(want_y)
        y[0] = h
        if (wmask & Y_SKIP_GEO) == 0:
            y[1] = math.atan2(sl, cl)
            y[2] = math.atan2(slon, clon)
        # Earth-relative velocity in NED
        rvx = vx + om * ry
        rvy = vy - om * rx
        evx = cth * rvx + sth * rvy
        evy = -sth * rvx + cth * rvy
        evz = vz
        y[3] = nx_ * evx + ny_ * evy + nz_ * evz
        y[4] = exx * evx + exy * evy
        y[5] = dx_ * evx + dy_ * evy + dz_ * evz
        y[6] = mach
        y[7] = qbar
        if (wmask & Y_SKIP_ALPHA) == 0:
            y[8] = math.atan2(wb, ub)
        if (wmask & Y_SKIP_BETA) == 0:
            y[9] = math.asin(vb / V) if V > 0.0 else 0.0
        y[10] = alpha_t if V > 0.0 else 0.0
        y[11] = V
        y[12] = m
        y[13] = cx
        y[14] = cy
        y[15] = cz
        y[16] = Jxx
        y[17] = Jyy
        y[18] = Jzz
        # C_BN = C_BI C_IE C_EN ; rows of C_NE are (n, e, d) in ECEF; ECEF->ECI by angle th
        nIx, nIy, nIz = cth * nx_ - sth * ny_, sth * nx_ + cth * ny_, nz_
        eIx, eIy, eIz = cth * exx - sth * exy, sth * exx + cth * exy, 0.0
        dIx, dIy, dIz = cth * dx_ - sth * dy_, sth * dx_ + cth * dy_, dz_
        if (wmask & Y_SKIP_EULER) == 0:
            B00 = C00 * nIx + C01 * nIy + C02 * nIz
            B01 = C00 * eIx + C01 * eIy + C02 * eIz
            B02 = C00 * dIx + C01 * dIy + C02 * dIz
            B12 = C10 * dIx + C11 * dIy + C12 * dIz
            B22 = C20 * dIx + C21 * dIy + C22 * dIz
            y[26] = math.atan2(B01, B00)
            s = -B02
            if s > 1.0:
                s = 1.0
            if s < -1.0:
                s = -1.0
            y[27] = math.asin(s)
            y[28] = math.atan2(B12, B22)
        y[30] = rho
        y[31] = p_a
        y[32] = T_K
        y[33] = a_s
        y[37] = wN
        y[38] = wE
        y[39] = wD
        if wmask >= 2 and (wmask & Y_THEN_DX) == 0:
            return status

    # 4.-6. force and moment sources: each returns its body-frame force [N] and its moment about the centre of
    # mass [N m] (src_aero, src_engine per actuator, src_gravity); the sums drive the equations of motion. A new
    # source is one more function and one more sum here. Summation order (aerodynamics, then the engines in
    # actuator order) fixes the round-off.
    FAx, FAy, FAz, MAx, MAy, MAz, status = src_aero(disc[1], qbar, mach, V, ub, vb, wb, cross, alpha_t, cx, cy, cz,
                                                    wx, wy, wz, ae_mach, ae_alpha, ae_tab, ae_cd, ae_s, ae_n, pm,
                                                    work, hint)
    Fx, Fy, Fz, Mx, My, Mz = FAx, FAy, FAz, MAx, MAy, MAz
    # actuator dynamics: not here. Every caller of this function inside the kernel advances (or ignores) the
    # deflections itself: the RK4 stepper gives each stage and the step's end their exact values
    # (``_actuators_at``), the output channels and the sequence conditions read no derivative of them. ``deriv``
    # (the public derivative) adds the equation's rates (``actuator_rates``); here dx's deflection rows are left
    # as they were.
    nA = ea_i.shape[0]
    thrust_tot = 0.0
    for a in range(nA):
        g = ea_i[a]
        # a group runs while its on-flag is set: the stepper stops it exactly at depletion
        if disc[3 + g] == 0 or disc[3 + nG + eg_i[g]] == 0:
            continue
        if ud_in:
            ux, uy, uz = ud[3 * a], ud[3 * a + 1], ud[3 * a + 2]
        else:
            ux, uy, uz = engine_direction(a, g, x, iD, pm, ea_f)
            if ud.shape[0] > 0:
                ud[3 * a] = ux
                ud[3 * a + 1] = uy
                ud[3 * a + 2] = uz
        tx, ty, tz, mx, my, mz, T = src_engine(a, g, ux, uy, uz, pm, eg_f, ea_f, p_a, cx, cy, cz)
        Fx += tx
        Fy += ty
        Fz += tz
        Mx += mx
        My += my
        Mz += mz
        thrust_tot += T
    # propellant: each running group's mass flow from its element
    for e in range(nE):
        dx[iP + e] = 0.0
    for g in range(nG):
        e = eg_i[g]
        if disc[3 + g] == 0 or disc[3 + nG + e] == 0:
            continue
        dx[iP + e] -= eg_f[g, 1] * pm[1] * pm[PM_GROUP + PM_GROUP_W * g + 1]

    # gravitation (J2 field at the centre of mass; the gravity-gradient moment is neglected): a source like the
    # others, kept apart from the sum above because an accelerometer does not sense it
    GBx, GBy, GBz = src_gravity(rx, ry, rz, m, C00, C01, C02, C10, C11, C12, C20, C21, C22, mu, ea, J2)

    # 7. translational and rotational derivatives
    fIx = (C00 * Fx + C10 * Fy + C20 * Fz) * inv_m     # specific force (sensed), ECI
    fIy = (C01 * Fx + C11 * Fy + C21 * Fz) * inv_m
    fIz = (C02 * Fx + C12 * Fy + C22 * Fz) * inv_m
    gx = (C00 * GBx + C10 * GBy + C20 * GBz) * inv_m    # gravitational acceleration, ECI
    gy = (C01 * GBx + C11 * GBy + C21 * GBz) * inv_m
    gz = (C02 * GBx + C12 * GBy + C22 * GBz) * inv_m
    dx[0] = vx
    dx[1] = vy
    dx[2] = vz
    dx[3] = gx + fIx
    dx[4] = gy + fIy
    dx[5] = gz + fIz
    dx[6] = 0.5 * (-wx * q1 - wy * q2 - wz * q3)
    dx[7] = 0.5 * (wx * q0 + wz * q2 - wy * q3)
    dx[8] = 0.5 * (wy * q0 - wz * q1 + wx * q3)
    dx[9] = 0.5 * (wz * q0 + wy * q1 - wx * q2)
    # H = J w ; rhs = M - w x H ; w' = J^-1 rhs
    Hx = Jxx * wx + Jxy * wy + Jxz * wz
    Hy = Jxy * wx + Jyy * wy + Jyz * wz
    Hz = Jxz * wx + Jyz * wy + Jzz * wz
    bx = Mx - (wy * Hz - wz * Hy)
    by = My - (wz * Hx - wx * Hz)
    bz = Mz - (wx * Hy - wy * Hx)
    c00 = Jyy * Jzz - Jyz * Jyz
    c01 = Jxz * Jyz - Jxy * Jzz
    c02 = Jxy * Jyz - Jxz * Jyy
    c11 = Jxx * Jzz - Jxz * Jxz
    c12 = Jxy * Jxz - Jxx * Jyz
    c22 = Jxx * Jyy - Jxy * Jxy
    idet = 1.0 / (Jxx * c00 + Jxy * c01 + Jxz * c02)
    dx[10] = (c00 * bx + c01 * by + c02 * bz) * idet
    dx[11] = (c01 * bx + c11 * by + c12 * bz) * idet
    dx[12] = (c02 * bx + c12 * by + c22 * bz) * idet
    dx[iS] = fIx
    dx[iS + 1] = fIy
    dx[iS + 2] = fIz
    dx[iS + 3] = wx
    dx[iS + 4] = wy
    dx[iS + 5] = wz

    if want_y and int(want_y) < 2:
        # the channels of the force sources (the others above), with want_y 1 only
        y[19] = thrust_tot
        y[20] = FAx
        y[21] = FAy
        y[22] = FAz
        y[23] = MAx
        y[24] = MAy
        y[25] = MAz
        # gravitation along the local down (dI: the NED down axis in ECI, computed with the channels above)
        y[29] = gx * dIx + gy * dIy + gz * dIz
        y[34] = Fx * inv_m
        y[35] = Fy * inv_m
        y[36] = Fz * inv_m
    return status


# ----------------------------------------------------------------------------- stepping one trajectory
@njit(inline="always", **KJIT)
def actuator_exact(d0, dc, s, tau, rate, decay):
    """Deflection [rad] s [s] after d0 [rad] under the held (limited) command dc [rad]: the exact solution of
    d' = clip((dc - d) / tau, +-rate) (tau [s] > 0, rate [rad/s] > 0); decay = exp(-s / tau), given by the caller
    (one exp per step and time constant). Beyond the band |dc - d| > rate tau the actuator moves at the rate limit
    until it reaches the band at t1 = (|dc - d0| - rate tau) / rate, then decays towards dc with tau."""
    e = dc - d0
    band = rate * tau
    if e > band:
        t1 = (e - band) / rate
        if s <= t1:
            return d0 + rate * s
        return dc - band * math.exp(-(s - t1) / tau)
    if e < -band:
        t1 = (-e - band) / rate
        if s <= t1:
            return d0 - rate * s
        return dc + band * math.exp(-(s - t1) / tau)
    return dc - e * decay


@njit(inline="always", **KJIT)
def _actuators_at(xi, xt, iD, nA, ea_f, uc, s):
    """xt's deflections := the exact ones s [s] after xi's (``actuator_exact``, the commands uc held; actuators
    with one time constant share one exp)."""
    tau_m = -1.0
    decay = 1.0
    for a in range(nA):
        lim = ea_f[a, 4]
        tau = ea_f[a, 5]
        if tau != tau_m:
            tau_m = tau
            decay = math.exp(-s / tau)
        for k in range(2):
            xt[iD + 2 * a + k] = actuator_exact(xi[iD + 2 * a + k], clip_sym(uc[a, k], lim), s, tau, ea_f[a, 6],
                                                decay)


@njit(inline="always", **KJIT)
def _group_mdot(i, e, di, eg_i, eg_f, pm, nG):
    md = 0.0
    for g in range(nG):
        if eg_i[g] == e and di[3 + g] != 0:
            md += eg_f[g, 1] * pm[i, 1] * pm[i, PM_GROUP + PM_GROUP_W * g + 1]
    return md


@njit(**KJIT)
def _cond_value(t, xi, di, uc, pmi, vt, et, nE, nG, work, yv, dxs, hint, kind, thr):
    """Signed distance of a sequence condition at state xi, time t: >= 0 when it holds (kind > 0: the quantity
    above thr; kind < 0: below). Quantities (abs(kind)): 1 altitude [m], 2 dynamic pressure [Pa], 3 Earth-relative
    speed [m/s], 4 inertial speed [m/s], 5 Mach [-]."""
    q = abs(kind)
    if q == 4:
        v = math.sqrt(xi[3] * xi[3] + xi[4] * xi[4] + xi[5] * xi[5])
    else:
        th = et[7][4] * t + et[7][5]
        deriv_cs(t, math.cos(th), math.sin(th), xi, dxs, di, uc, pmi, vt, et, nE, nG, work, True, yv, hint,
                 work[0:0], False)
        if q == 1:
            v = yv[0]
        elif q == 2:
            v = yv[7]
        elif q == 3:
            v = math.sqrt(yv[3] * yv[3] + yv[4] * yv[4] + yv[5] * yv[5])
        else:
            v = yv[6]
    return v - thr if kind > 0 else thr - v


@njit(**KJIT)
def _fire(i, a, t_ev, k, xi, di, act_i, act_f, act_t, ev, ev_n, mp_bp, mp_rows, mp_n, el_i, eg_i, nE, nG, acc,
          pmi):
    """Sequence action a happens at t_ev [s]: its effect, its event, and the actions that wait for it armed."""
    kind = act_i[a, 0]
    tgt = act_i[a, 1]
    act_t[i, a] = math.nan                     # done
    if kind == SEQ_IGNITE:
        if di[3 + tgt] == 0 and di[3 + nG + eg_i[tgt]] != 0:
            di[3 + tgt] = 1
    elif kind == SEQ_CUTOFF:
        di[3 + tgt] = 0
    elif kind == SEQ_JETTISON:
        if di[3 + nG + tgt] != 0:
            for g in range(nG):
                if eg_i[g] == tgt:
                    di[3 + g] = 0
            _jettison(xi, di, tgt, mp_bp, mp_rows, mp_n, nE, nG, el_i, acc, pmi)
    _event(ev, ev_n, i, k, EV_SEQUENCE, a, t_ev)
    _arm(i, 1, a, t_ev, act_i, act_f, act_t)


@njit(**KJIT)
def _arm(i, trig, ref, t_ev, act_i, act_f, act_t):
    """Arm the actions waiting for trigger (trig, ref) that happened at t_ev: fire time t_ev + delay."""
    for b in range(act_i.shape[0]):
        if act_i[b, 2] == trig and act_i[b, 3] == ref and act_t[i, b] == math.inf:
            act_t[i, b] = t_ev + act_f[b, 0]


@njit(**KJIT)
def advance_one(i, nsteps, k0, dt, x, disc, ucmd, cut_t, pm, ev, ev_n, stop_s,
                mp_bp, mp_rows, mp_n, el_i, eg_i, eg_f, ea_i, ea_f, ae_mach, ae_alpha, ae_tab, ae_cd, ae_s, ae_n,
                atm_s, atm_tab, w_alt, w_ne, w_n, gust, gust_s, earth_p, nE, nG, act_i, act_f, act_t, act_g, sc):
    """Advance trajectory i by up to nsteps RK4 steps from step index k0 (t = k * dt). Returns steps taken.

    A step is split exactly at every event inside it: propellant depletion (non-throttleable engines: the time is
    known from the propellant and the mass flow), a commanded cutoff (cut_t), a sequence action at its armed time
    (act_t), and the crossing of a sequence condition (found by regula falsi on the RK4 sub-step from the step
    start, to 1e-10 s). Events carry their exact time.
    sc: scratch rows from _scratch (the stepper runs without the reference-counting runtime, so it does not
    allocate). The body is ``_advance`` (the arrays in three tuples), inlined here and into ``advance_serial_sc``.
    """
    return _advance_inl(i, nsteps, k0, dt, x, disc, ucmd, cut_t, pm, ev, ev_n, stop_s,
                        (mp_bp, mp_rows, mp_n, el_i, eg_i, eg_f, ea_i, ea_f, ae_mach, ae_alpha, ae_tab, ae_cd, ae_s,
                         ae_n), (atm_s, atm_tab, w_alt, w_ne, w_n, gust, gust_s, earth_p), nE, nG,
                        (act_i, act_f, act_t, act_g), sc, sc[0:0])


def _advance(i, nsteps, k0, dt, x, disc, ucmd, cut_t, pm, ev, ev_n, stop_s, vb, eb, nE, nG, sq, sc, fc):
    """``advance_one`` with the vehicle arrays vb = (mp_bp, mp_rows, mp_n, el_i, eg_i, eg_f, ea_i, ea_f, ae_mach,
    ae_alpha, ae_tab, ae_cd, ae_s, ae_n), the environment arrays eb = (atm_s, atm_tab, w_alt, w_ne, w_n, gust,
    gust_s, earth_p) and the sequence arrays sq = (act_i, act_f, act_t, act_g) as tuples: 18 arguments, so that a
    call is not a star-args call and numba can inline it (``_advance_inl``: a call passed the structures of ~40
    array arguments on the stack, for every run in every frame). fc: the frame start's derivatives
    (``frame_cache``; no rows: none), the first stage of a step that is provably the same evaluation uses them."""
    mp_bp, mp_rows, mp_n, el_i, eg_i, eg_f, ea_i, ea_f, ae_mach, ae_alpha, ae_tab, ae_cd, ae_s, ae_n = vb
    atm_s, atm_tab, w_alt, w_ne, w_n, gust, gust_s, earth_p = eb
    act_i, act_f, act_t, act_g = sq
    nx = x.shape[1]
    xi = x[i]
    di = disc[i]
    k1 = sc[0]
    k2 = sc[1]
    xt = sc[2]
    work = sc[3]
    ydummy = sc[4]
    xs = sc[5]
    yv = sc[6]
    dxs = sc[7]
    hint = sc[8]                # table brackets of the previous derivative (deriv_cs)
    ud = sc[9]                  # thrust directions of an RK4 stage (deriv_cs)
    iP = 13
    iS = 13 + nE + 2 * ea_i.shape[0]     # the rows after the state the derivative reads (the frame integrals)
    nA = act_i.shape[0]
    # per-trajectory views made once per call, not once per step
    uc = ucmd[i]
    pmi = pm[i]
    wa = w_alt[i]
    wne = w_ne[i]
    wn = w_n[i:i + 1]
    gu = gust[i]
    vt = (mp_bp, mp_rows, mp_n, eg_i, eg_f, ea_i, ea_f, ae_mach, ae_alpha, ae_tab, ae_cd, ae_s, ae_n)
    et = (atm_s, atm_tab, wa, wne, wn, gu, gust_s, earth_p)
    # engine cutoff commands: cut_t[i, g] is the commanded cutoff time [s] (+inf: keep running). A time at or
    # before the frame start stops the group now; a time inside the frame splits the step there, so a guidance
    # cutoff is not rounded to the frame or to the step
    for g in range(nG):
        if di[3 + g] != 0 and cut_t[i, g] <= k0 * dt + 1e-12:
            di[3 + g] = 0
            _event(ev, ev_n, i, k0, EV_CUTOFF, g, k0 * dt)
    # sequence conditions still waiting: evaluated at the start of the call (one that already holds happens now)
    n_cond = 0
    for a in range(nA):
        if act_i[a, 2] == 3 and act_t[i, a] == math.inf and di[0] == 0:
            if math.isnan(act_g[i, a]):
                act_g[i, a] = _cond_value(k0 * dt, xi, di, uc, pmi, vt, et, nE, nG, work, yv, dxs, hint, act_i[a, 3],
                                          act_f[a, 1])
            if act_g[i, a] >= 0.0:
                act_t[i, a] = k0 * dt + act_f[a, 0]
                _event(ev, ev_n, i, k0, EV_CONDITION, a, k0 * dt)
            else:
                n_cond += 1
    taken = 0
    for s in range(nsteps):
        if di[0] != 0:
            break
        k = k0 + s
        t = k * dt
        kn = k + 1
        used = 0.0                  # time of the step already integrated [s]
        while True:
            rem = dt - used
            tc0 = t + used
            # sequence actions due now (armed at or before the current time)
            for a in range(nA):
                ta = act_t[i, a]
                if ta - tc0 <= 1e-12:
                    _fire(i, a, tc0 if ta < tc0 else ta, k, xi, di, act_i, act_f, act_t, ev, ev_n, mp_bp, mp_rows,
                          mp_n, el_i, eg_i, nE, nG, work, pmi)
            # propellant depletion inside this sub-step is located exactly
            tau = rem
            e_dep = -1
            for e in range(nE):
                if di[3 + nG + e] == 0:
                    continue
                md = _group_mdot(i, e, di, eg_i, eg_f, pm, nG)
                if md > 0.0 and xi[iP + e] > 0.0 and xi[iP + e] < md * tau:
                    tau = xi[iP + e] / md
                    e_dep = e
            g_cut = -1
            for g in range(nG):
                if di[3 + g] != 0:
                    tc = cut_t[i, g] - tc0
                    if tc <= 0.0:
                        di[3 + g] = 0
                        _event(ev, ev_n, i, k, EV_CUTOFF, g, tc0)
                    elif tc < tau:
                        tau = tc
                        g_cut = g
                        e_dep = -1
            a_due = -1
            for a in range(nA):
                ta = act_t[i, a] - tc0
                if ta < tau:                     # (nan: done, never less)
                    tau = ta
                    a_due = a
                    g_cut = -1
                    e_dep = -1
            h1 = tau if tau < rem else rem
            if n_cond > 0:
                for j in range(nx):
                    xs[j] = xi[j]
            # the first stage's derivative: the frame start's output evaluation if it is the same (time, state
            # and discrete state; outputs_of_sc), else evaluated
            kc = fc[i] if fc.shape[0] > 0 and _cache_holds(fc[i], tc0, xi, di, iS) else xt[0:0]
            code = _rk4_inl(tc0, h1, xi, k1, k2, xt, di, uc, pmi, vt, et, nE, nG, work, ydummy, hint, kc, ud)
            if code == 4:
                _stop(di, ST_TABLE, k, i, ev, ev_n, tc0)
                break
            if code == -1 and used == 0.0:
                di[2] += 1
            # sequence conditions: a sign change over the sub-step is located by regula falsi (Illinois) on the
            # RK4 sub-step length from the saved start state; the sub-step is then redone to the crossing
            if n_cond > 0:
                a_hit = -1
                s_hit = h1
                for a in range(nA):
                    if act_i[a, 2] != 3 or act_t[i, a] != math.inf:
                        continue
                    gb = _cond_value(tc0 + h1, xi, di, uc, pmi, vt, et, nE, nG, work, yv, dxs, hint, act_i[a, 3],
                                     act_f[a, 1])
                    ga = act_g[i, a]
                    act_g[i, a] = gb
                    if gb >= 0.0 and ga < 0.0:
                        lo, hi, glo, ghi = 0.0, h1, ga, gb
                        side = 0
                        for it in range(60):
                            sm = lo - glo * (hi - lo) / (ghi - glo)
                            if not (lo < sm < hi):
                                sm = 0.5 * (lo + hi)
                            for j in range(nx):
                                xt[j] = xs[j]
                            _rk4(tc0, sm, xt, k1, k2, dxs, di, uc, pmi, vt, et, nE, nG, work, ydummy, hint, xs[0:0],
                                 ud)
                            gm = _cond_value(tc0 + sm, xt, di, uc, pmi, vt, et, nE, nG, work, yv, dxs, hint, act_i[a, 3],
                                             act_f[a, 1])
                            if gm >= 0.0:
                                hi, ghi = sm, gm
                                if side == 1:
                                    glo *= 0.5
                                side = 1
                            else:
                                lo, glo = sm, gm
                                if side == -1:
                                    ghi *= 0.5
                                side = -1
                            if hi - lo < 1e-10:
                                break
                        if hi < s_hit:
                            s_hit = hi
                            a_hit = a
                if a_hit >= 0:
                    # redo the sub-step to the crossing; the condition's actions are armed at that time
                    for j in range(nx):
                        xi[j] = xs[j]
                    if s_hit > 0.0:
                        _rk4(tc0, s_hit, xi, k1, k2, xt, di, uc, pmi, vt, et, nE, nG, work, ydummy, hint, xs[0:0], ud)
                    act_t[i, a_hit] = tc0 + s_hit + act_f[a_hit, 0]
                    _event(ev, ev_n, i, k, EV_CONDITION, a_hit, tc0 + s_hit)
                    n_cond -= 1
                    for a in range(nA):                  # the others are re-evaluated from the crossing
                        if act_i[a, 2] == 3 and act_t[i, a] == math.inf:
                            act_g[i, a] = _cond_value(tc0 + s_hit, xi, di, uc, pmi, vt, et, nE, nG, work, yv, dxs, hint,
                                                      act_i[a, 3], act_f[a, 1])
                    used += s_hit
                    if s_hit < rem:
                        continue
                    break
            if h1 < rem:
                # exact depletion (clear the round-off left in the tank), commanded cutoff or sequence action,
                # then go on with the rest of the step
                t_ev = tc0 + h1
                if g_cut >= 0:
                    di[3 + g_cut] = 0
                    _event(ev, ev_n, i, k, EV_CUTOFF, g_cut, t_ev)
                elif e_dep >= 0:
                    xi[iP + e_dep] = 0.0
                used += h1
                _step_events(xi, di, i, kn, ev, ev_n, mp_bp, mp_rows, mp_n, el_i, eg_i, nE, nG, dt, work, pmi,
                             t_ev, act_i, act_f, act_t)
                if a_due >= 0:
                    _fire(i, a_due, t_ev, k, xi, di, act_i, act_f, act_t, ev, ev_n, mp_bp, mp_rows, mp_n, el_i,
                          eg_i, nE, nG, work, pmi)
                continue
            break
        if di[0] != 0:
            break
        taken += 1
        _step_events(xi, di, i, kn, ev, ev_n, mp_bp, mp_rows, mp_n, el_i, eg_i, nE, nG, dt, work, pmi, kn * dt,
                     act_i, act_f, act_t)
        ok = True
        for j in range(nx):
            if not math.isfinite(xi[j]):
                ok = False
        if not ok:
            _stop(di, ST_NONFINITE, kn, i, ev, ev_n, kn * dt)
            break
        # stop conditions: stop_s = [k_final, alt_min, stop_on_burnout]
        if kn >= stop_s[0]:
            _stop(di, ST_TFINAL, kn, i, ev, ev_n, kn * dt)
            break
        if nG > 0 and stop_s[2] > 0.5:
            anyon = False
            for g in range(nG):
                if di[3 + g] != 0:
                    anyon = True
            for a in range(nA):                      # an ignition still to come is not burnout
                if act_i[a, 0] == SEQ_IGNITE and not math.isnan(act_t[i, a]):
                    anyon = True
            if not anyon:
                _stop(di, ST_BURNOUT, kn, i, ev, ev_n, kn * dt)
                break
        if stop_s[1] > -1e30:
            r = math.sqrt(xi[0] * xi[0] + xi[1] * xi[1] + xi[2] * xi[2])
            # cheap spherical bound and descent first; exact geodetic height only descending near the ground
            vr = (xi[0] * xi[3] + xi[1] * xi[4] + xi[2] * xi[5])
            if r - earth_p[1] < stop_s[1] + 30000.0 and vr < 0.0:
                th = earth_p[4] * kn * dt + earth_p[5]
                ex = math.cos(th) * xi[0] + math.sin(th) * xi[1]
                ey = -math.sin(th) * xi[0] + math.cos(th) * xi[1]
                hh = geodetic_from_ecef_s(ex, ey, xi[2], earth_p[1], earth_p[2])[4]
                if hh < stop_s[1]:
                    _stop(di, ST_GROUND, kn, i, ev, ev_n, kn * dt)
                    break
    return taken


@njit(**KJIT)
def _rk4(t, h, xi, k1, k2, xt, di, uc, pmi, vt, et, nE, nG, work, yd, hint, kc, ud):
    """One classical RK4 step of length h in place; returns 4 (table out of range), -1 (clamped) or 0.

    The four stages run in one loop around a single (inlined) derivative call: k1 holds the stage derivative, k2
    the weighted sum k1 + 2 k2 + 2 k3 + k4 of the textbook formula (accumulated in that order); xt the stage state.
    The actuator deflections are not RK4 states: their commands uc are held over the step, so each stage state
    and the step's end get their exact values (``actuator_exact``) at the stage time: evaluated once at t + h/2
    (stages 1 and 2) and once at t + h (stage 3 and the end of the step). yd: a scratch row (>= the state's
    length; no output is written here). kc: a row of ``frame_cache`` holding the first stage's derivative and the
    Earth-rotation cos/sin at t (the caller has checked that it is this evaluation: ``_cache_holds``), or empty
    (evaluate them). ud: scratch for the thrust directions (>= 3 per actuator; ``deriv_cs``).
    """
    ea_i, ea_f = vt[5], vt[6]
    earth_p = et[7]
    nx = xi.shape[0]
    nA = ea_i.shape[0]
    iD = 13 + nE
    om = earth_p[4]
    hh = 0.5 * h
    # Earth-rotation angle at the stage times t, t + h/2, t + h by angle addition (one cos/sin pair per step, the
    # frame start's when the first stage is its evaluation: the same time, the same expression)
    if kc.shape[0] > 0:
        c0 = kc[2]
        s0 = kc[3]
    else:
        c0 = math.cos(om * t + earth_p[5])
        s0 = math.sin(om * t + earth_p[5])
    ch, sh = _cos_sin_small(om * hh)
    cf = ch * ch - sh * sh
    sf = 2.0 * sh * ch
    c1 = c0 * ch - s0 * sh
    s1 = s0 * ch + c0 * sh
    c3 = c0 * cf - s0 * sf
    s3 = s0 * cf + c0 * sf
    for j in range(nx):
        xt[j] = xi[j]
    table_out = False
    clamped = False
    for st in range(4):
        if st == 0:
            ts = t
            cth = c0
            sth = s0
        elif st == 3:
            ts = t + h
            cth = c3
            sth = s3
        else:
            ts = t + hh
            cth = c1
            sth = s1
        if st == 0 and kc.shape[0] > 0:
            for j in range(nx):
                k1[j] = kc[FC_DX + j]
            a = int(kc[1])
        else:
            # stage 2's deflections are stage 1's (both the exact ones at t + h/2): so are its thrust directions
            a = deriv_cs(ts, cth, sth, xt, k1, di, uc, pmi, vt, et, nE, nG, work, False, yd, hint, ud, st == 2)
        if a == 4:
            table_out = True
        elif a == -1:
            clamped = True
        if st == 0:
            for j in range(nx):
                k2[j] = k1[j]
                xt[j] = xi[j] + hh * k1[j]
            _actuators_at(xi, xt, iD, nA, ea_f, uc, hh)
            for j in range(iD, iD + 2 * nA):
                yd[j] = xt[j]          # kept for stage 1 (yd: deriv_cs writes no output with want_y False)
        elif st == 1:
            for j in range(nx):
                k2[j] = k2[j] + 2.0 * k1[j]
                xt[j] = xi[j] + hh * k1[j]
            for j in range(iD, iD + 2 * nA):
                xt[j] = yd[j]          # the same exact solution at t + h/2 as stage 0's
        elif st == 2:
            for j in range(nx):
                k2[j] = k2[j] + 2.0 * k1[j]
                xt[j] = xi[j] + h * k1[j]
            _actuators_at(xi, xt, iD, nA, ea_f, uc, h)
        else:
            for j in range(nx):
                k2[j] = k2[j] + k1[j]
    if table_out:
        return 4
    h6 = h / 6.0
    for j in range(nx):
        xi[j] += h6 * k2[j]
    for j in range(iD, iD + 2 * nA):
        xi[j] = xt[j]          # the deflections at the step's end: stage 3's (t + h), still in xt
    # quaternion renormalisation (keeps |q| = 1 to round-off)
    qn = math.sqrt(xi[6] * xi[6] + xi[7] * xi[7] + xi[8] * xi[8] + xi[9] * xi[9])
    for j in range(6, 10):
        xi[j] /= qn
    if clamped:
        return -1
    return 0


_advance_inl = njit(inline="always", **KJIT)(_advance)


# the step inlined at the stepper's main call site (the same function with the same flags, so the same arithmetic;
# the other two sites, a sequence condition's location and its redo, are rare): a call copies the structures of
# its array arguments onto the stack, every step of every run (perf, twelfth session)
_rk4_inl = njit(inline="always", **KJIT)(_rk4.py_func)


@njit(**KJIT)
def _step_events(xi, di, i, kn, ev, ev_n, mp_bp, mp_rows, mp_n, el_i, eg_i, nE, nG, dt, acc, pmi, t_ev, act_i,
                 act_f, act_t):
    """Depletion and jettison at a step (or split-step) boundary at time t_ev [s]; sequence actions waiting for a
    group's depletion are armed."""
    iP = 13
    for e in range(nE):
        if xi[iP + e] < 0.0:
            xi[iP + e] = 0.0
    for g in range(nG):
        e = eg_i[g]
        if di[3 + g] != 0 and xi[iP + e] <= 0.0:
            di[3 + g] = 0
            _event(ev, ev_n, i, kn, EV_DEPLETION, g, t_ev)
            _arm(i, 2, g, t_ev, act_i, act_f, act_t)
    for e in range(nE):
        if el_i[e, 0] != 0 and di[3 + nG + e] != 0 and xi[iP + e] <= 0.0 and mp_n[e] > 1:
            _jettison(xi, di, e, mp_bp, mp_rows, mp_n, nE, nG, el_i, acc, pmi)
            _event(ev, ev_n, i, kn, EV_JETTISON, e, t_ev)


@njit(**JIT)
def _event(ev, ev_n, i, k, code, idx, t_ev):
    """Record an event: ev[i, n] = (step index, code, index, exact time [s] since the run start)."""
    if ev_n[i] < ev.shape[1]:
        ev[i, ev_n[i], 0] = k
        ev[i, ev_n[i], 1] = code
        ev[i, ev_n[i], 2] = idx
        ev[i, ev_n[i], 3] = t_ev
        ev_n[i] += 1


@njit(**JIT)
def _stop(di, code, k, i, ev, ev_n, t_ev):
    di[0] = code
    _event(ev, ev_n, i, k, EV_STATUS, code, t_ev)


@njit(inline="always", **KJIT)
def _mass_sum(xi, di, mp_bp, mp_rows, mp_n, nE, nG, acc, pmi, hint):
    """acc[0:10] = the additive mass-property rows (``flightsim.vehicle.MASS_COLUMNS``) of the attached elements,
    each interpolated linearly at its propellant (clamped into its table), plus each attached element's per-run
    mass-property delta (pmi, see the module docstring). Used by the derivative every stage and by the jettison
    event. hint: the table-bracket hints of ``deriv_cs`` (slot 3 + e), or an empty array (the bisection)."""
    for k in range(10):
        acc[k] = 0.0
    for e in range(nE):
        if di[3 + nG + e] == 0:
            continue
        eb = PM_GROUP + PM_GROUP_W * nG + PM_ELEM_W * e
        for k in range(10):
            acc[k] += pmi[eb + k]
        n = mp_n[e]
        if n == 1:
            for k in range(10):
                acc[k] += mp_rows[e, 0, k]
            continue
        if hint.shape[0] > 3 + e:
            i, s = segment_from(mp_bp[e], n, xi[13 + e], hint, 3 + e)     # propellant breakpoints start at 0
        else:
            i, s = segment(mp_bp[e], n, xi[13 + e])
        for k in range(10):
            acc[k] += mp_rows[e, i, k] + s * (mp_rows[e, i + 1, k] - mp_rows[e, i, k])


@njit(**KJIT)
def _jettison(xi, di, e, mp_bp, mp_rows, mp_n, nE, nG, el_i, acc, pmi):
    """Element e leaves: the state follows the new centre of mass (position and velocity of a body point).

    acc: scratch of length >= 10 (no allocation: the stepper runs without the reference-counting runtime)."""
    nohint = acc[10:10]           # empty: the bisection
    _mass_sum(xi, di, mp_bp, mp_rows, mp_n, nE, nG, acc, pmi, nohint)
    c0x = acc[1] / acc[0]
    c0y = acc[2] / acc[0]
    c0z = acc[3] / acc[0]
    di[3 + nG + e] = 0
    _mass_sum(xi, di, mp_bp, mp_rows, mp_n, nE, nG, acc, pmi, nohint)
    dBx = acc[1] / acc[0] - c0x
    dBy = acc[2] / acc[0] - c0y
    dBz = acc[3] / acc[0] - c0z
    q0, q1, q2, q3 = xi[6], xi[7], xi[8], xi[9]
    # r_I += C_IB dB ; v_I += C_IB (w x dB)
    C00, C01, C02, C10, C11, C12, C20, C21, C22 = _dcm_bi(q0, q1, q2, q3)
    wx, wy, wz = xi[10], xi[11], xi[12]
    wdx = wy * dBz - wz * dBy
    wdy = wz * dBx - wx * dBz
    wdz = wx * dBy - wy * dBx
    xi[0] += C00 * dBx + C10 * dBy + C20 * dBz
    xi[1] += C01 * dBx + C11 * dBy + C21 * dBz
    xi[2] += C02 * dBx + C12 * dBy + C22 * dBz
    xi[3] += C00 * wdx + C10 * wdy + C20 * wdz
    xi[4] += C01 * wdx + C11 * wdy + C21 * wdz
    xi[5] += C02 * wdx + C12 * wdy + C22 * wdz
    if el_i[e, 1] >= 0:
        di[1] = el_i[e, 1]


# ----------------------------------------------------------------------------- the frame start's derivative
# The compiled executive evaluates the output channels of each run at the start of every frame (outputs_of_sc),
# then, after the flight software, the next step's first RK4 stage evaluates the derivative at the same time and,
# unless an event came between (a cutoff, a sequence action, a jettison), the same state: the output evaluation
# goes on to dx (Y_THEN_DX) and keeps it in a row per run, and that stage uses it when the time, the state rows
# the derivative reads and its discrete state are bit for bit those of the evaluation (compared, not assumed:
# the commands, the frame integrals and the status are the only things the frame changes that it does not read,
# and the bracket hints never change a result). Row layout: t (NaN: empty), status, cos and sin of the
# Earth-rotation angle at t (the step's first cos/sin pair), dx (nx), x (nx), disc.
FC_DX = 4


@njit(**JIT)
def frame_cache(x, disc, on):
    """The frame start's derivatives of the runs of x (N, nx), disc (N, nd): every row empty; no rows if not on
    (the parallel drivers, which do not use it)."""
    fc = np.empty((x.shape[0] if on else 0, FC_DX + 2 * x.shape[1] + disc.shape[1]))
    fc[:, 0] = math.nan
    return fc


@njit(inline="always", **KJIT)
def _same_bits(a, b):
    """a and b the same float64 (signed zeros told apart; NaN never the same: no reuse)."""
    return a == b and (a != 0.0 or math.copysign(1.0, a) == math.copysign(1.0, b))


@njit(inline="always", **KJIT)
def _cache_store(fr, t, status, cth, sth, xi, di):
    """Row fr of ``frame_cache``: the derivative's time t, status, Earth-rotation cos/sin and inputs xi, di (its dx
    already in place)."""
    nx = xi.shape[0]
    fr[0] = t
    fr[1] = status
    fr[2] = cth
    fr[3] = sth
    for j in range(nx):
        fr[FC_DX + nx + j] = xi[j]
    for j in range(di.shape[0]):
        fr[FC_DX + 2 * nx + j] = di[j]


@njit(inline="always", **KJIT)
def _cache_holds(fr, t, xi, di, iS):
    """Row fr of ``frame_cache`` is the derivative at time t of state xi, discrete state di: the same time, state
    rows 0..iS-1 (``deriv_cs`` reads no other) and aero configuration, group and element flags (disc[1], disc[3:];
    it reads neither the status nor the clamp count)."""
    if not _same_bits(fr[0], t):
        return False
    nx = xi.shape[0]
    for j in range(iS):
        if not _same_bits(fr[FC_DX + nx + j], xi[j]):
            return False
    b = FC_DX + 2 * nx
    if fr[b + 1] != di[1]:
        return False
    for j in range(3, di.shape[0]):
        if fr[b + j] != di[j]:
            return False
    return True


# ----------------------------------------------------------------------------- batch drivers
@njit(**JIT)
def _scratch(x, ae_mach):
    """Scratch rows for advance_one: stage derivative, weighted sum, stage state, the derivative's work array,
    a dummy output, the saved sub-step start state, the outputs and derivative of a condition evaluation, the
    table-bracket hints (-1: none; deriv_cs), the thrust directions of an RK4 stage (3 per actuator: 2 x nx is
    enough, the state has two rows per actuator)."""
    sc = np.empty((10, max(2 * x.shape[1], 23 + ae_mach.shape[1], NY)))
    sc[8, :] = -1.0
    return sc


@njit(**JIT)
def advance_serial(idx, nsteps, k0, dt, x, disc, ucmd, cut_t, pm, ev, ev_n, stop_s,
                   mp_bp, mp_rows, mp_n, el_i, eg_i, eg_f, ea_i, ea_f, ae_mach, ae_alpha, ae_tab, ae_cd, ae_s, ae_n,
                   atm_s, atm_tab, w_alt, w_ne, w_n, gust, gust_s, earth_p, nE, nG, act_i, act_f, act_t, act_g):
    sc = _scratch(x, ae_mach)
    advance_serial_sc(idx, nsteps, k0, dt, x, disc, ucmd, cut_t, pm, ev, ev_n, stop_s, sc, frame_cache(x, disc, False),
                      mp_bp, mp_rows, mp_n, el_i, eg_i, eg_f, ea_i, ea_f, ae_mach, ae_alpha, ae_tab, ae_cd, ae_s, ae_n,
                      atm_s, atm_tab, w_alt, w_ne, w_n, gust, gust_s, earth_p, nE, nG, act_i, act_f, act_t, act_g)


@njit(**KJIT)
def advance_serial_sc(idx, nsteps, k0, dt, x, disc, ucmd, cut_t, pm, ev, ev_n, stop_s, sc, fc,
                      mp_bp, mp_rows, mp_n, el_i, eg_i, eg_f, ea_i, ea_f, ae_mach, ae_alpha, ae_tab, ae_cd, ae_s, ae_n,
                      atm_s, atm_tab, w_alt, w_ne, w_n, gust, gust_s, earth_p, nE, nG, act_i, act_f, act_t, act_g):
    """``advance_serial`` with the caller's scratch sc (``_scratch``; its hint row may hold any brackets), compiled
    without numba's reference-counting runtime: a driver compiled with it counts references to every one of its
    ~40 array arguments around each run's ``advance_one`` call (perf, eleventh session: 3-4 % of a Monte Carlo
    worker's CPU in the compiled executive, which calls this every frame). The per-run advance is inlined
    (``_advance_inl``), its array tuples built once per call. fc: the frame start's derivatives (``frame_cache``,
    filled by ``outputs_of_sc``; no rows: none)."""
    vb = (mp_bp, mp_rows, mp_n, el_i, eg_i, eg_f, ea_i, ea_f, ae_mach, ae_alpha, ae_tab, ae_cd, ae_s, ae_n)
    eb = (atm_s, atm_tab, w_alt, w_ne, w_n, gust, gust_s, earth_p)
    sq = (act_i, act_f, act_t, act_g)
    for jj in range(idx.shape[0]):
        _advance_inl(idx[jj], nsteps, k0, dt, x, disc, ucmd, cut_t, pm, ev, ev_n, stop_s, vb, eb, nE, nG, sq, sc, fc)


@njit(parallel=True, cache=True, nogil=True)
def advance_parallel(idx, nsteps, k0, dt, x, disc, ucmd, cut_t, pm, ev, ev_n, stop_s,
                     mp_bp, mp_rows, mp_n, el_i, eg_i, eg_f, ea_i, ea_f, ae_mach, ae_alpha, ae_tab, ae_cd, ae_s, ae_n,
                     atm_s, atm_tab, w_alt, w_ne, w_n, gust, gust_s, earth_p, nE, nG, act_i, act_f, act_t, act_g):
    for jj in prange(idx.shape[0]):
        sc = _scratch(x, ae_mach)
        advance_one(idx[jj], nsteps, k0, dt, x, disc, ucmd, cut_t, pm, ev, ev_n, stop_s, mp_bp, mp_rows, mp_n,
                    el_i, eg_i, eg_f, ea_i, ea_f, ae_mach, ae_alpha, ae_tab, ae_cd, ae_s, ae_n, atm_s, atm_tab, w_alt, w_ne,
                    w_n, gust, gust_s, earth_p, nE, nG, act_i, act_f, act_t, act_g, sc)


@njit(**KJIT)
def _outputs_one(i, k, dt, x, disc, ucmd, pm, y, mp_bp, mp_rows, mp_n, eg_i, eg_f, ea_i, ea_f, ae_mach, ae_alpha, ae_tab,
                 ae_cd, ae_s, ae_n, atm_s, atm_tab, w_alt, w_ne, w_n, gust, gust_s, earth_p, nE, nG, dx, work, hint,
                 want=1):
    """Output channels of trajectory i at step k: ``deriv`` at t = k dt (the same arithmetic: the Earth-rotation
    angle's cos/sin from earth_p[4] t + earth_p[5]), with the caller's scratch dx (>= nx) and work (>= 19 + nM),
    so that it neither allocates nor counts references (the output channels are evaluated every frame); want 1
    every channel, 2 those of ``Y_LIGHT`` only (``deriv_cs``). The body is ``_outputs_run`` (inlined)."""
    _outputs_run_inl(i, k, dt, x, disc, ucmd, pm, y,
                     (mp_bp, mp_rows, mp_n, eg_i, eg_f, ea_i, ea_f, ae_mach, ae_alpha, ae_tab, ae_cd, ae_s, ae_n),
                     (atm_s, atm_tab, w_alt, w_ne, w_n, gust, gust_s, earth_p), nE, nG, dx, work, hint, want)


def _outputs_run(i, k, dt, x, disc, ucmd, pm, y, vt, eb, nE, nG, dx, work, hint, want):
    """``_outputs_one`` with the vehicle tuple vt of ``deriv_cs`` and the batch's environment arrays eb = (atm_s,
    atm_tab, w_alt, w_ne, w_n, gust, gust_s, earth_p): 16 arguments, so that numba can inline it
    (``_outputs_run_inl``; the compiled executive's driver ``outputs_of_sc`` calls it for every run in every
    frame). Returns the derivative's status and the cos and sin of the Earth-rotation angle at t = k dt."""
    atm_s, atm_tab, w_alt, w_ne, w_n, gust, gust_s, earth_p = eb
    t = k * dt
    th = earth_p[4] * t + earth_p[5]
    cth = math.cos(th)
    sth = math.sin(th)
    et = (atm_s, atm_tab, w_alt[i], w_ne[i], w_n[i:i + 1], gust[i], gust_s, earth_p)
    st = deriv_cs(t, cth, sth, x[i], dx, disc[i], ucmd[i], pm[i], vt, et, nE, nG, work, want, y[i], hint,
                  work[0:0], False)
    return st, cth, sth


_outputs_run_inl = njit(inline="always", **KJIT)(_outputs_run)


@njit(**JIT)
def outputs(k, dt, x, disc, ucmd, pm, y,
            mp_bp, mp_rows, mp_n, eg_i, eg_f, ea_i, ea_f, ae_mach, ae_alpha, ae_tab, ae_cd, ae_s, ae_n,
            atm_s, atm_tab, w_alt, w_ne, w_n, gust, gust_s, earth_p, nE, nG):
    """Derived output channels (Y_NAMES) of every trajectory at step k."""
    sc = _scratch(x, ae_mach)
    dx, work, hint = sc[0], sc[3], sc[8]     # the rows' views once (a view per run costs reference counts)
    for i in range(x.shape[0]):
        _outputs_one(i, k, dt, x, disc, ucmd, pm, y, mp_bp, mp_rows, mp_n, eg_i, eg_f, ea_i, ea_f, ae_mach, ae_alpha, ae_tab,
                     ae_cd, ae_s, ae_n, atm_s, atm_tab, w_alt, w_ne, w_n, gust, gust_s, earth_p, nE, nG, dx, work, hint)


@njit(parallel=True, cache=True, nogil=True)
def outputs_parallel(k, dt, x, disc, ucmd, pm, y,
                     mp_bp, mp_rows, mp_n, eg_i, eg_f, ea_i, ea_f, ae_mach, ae_alpha, ae_tab, ae_cd, ae_s, ae_n,
                     atm_s, atm_tab, w_alt, w_ne, w_n, gust, gust_s, earth_p, nE, nG):
    for i in prange(x.shape[0]):
        sc = _scratch(x, ae_mach)
        _outputs_one(i, k, dt, x, disc, ucmd, pm, y, mp_bp, mp_rows, mp_n, eg_i, eg_f, ea_i, ea_f, ae_mach, ae_alpha, ae_tab,
                     ae_cd, ae_s, ae_n, atm_s, atm_tab, w_alt, w_ne, w_n, gust, gust_s, earth_p, nE, nG, sc[0], sc[3], sc[8])


@njit(**JIT)
def outputs_of(idx, k, dt, x, disc, ucmd, pm, y, light,
               mp_bp, mp_rows, mp_n, eg_i, eg_f, ea_i, ea_f, ae_mach, ae_alpha, ae_tab, ae_cd, ae_s, ae_n,
               atm_s, atm_tab, w_alt, w_ne, w_n, gust, gust_s, earth_p, nE, nG):
    """``outputs`` of the trajectories idx only (the compiled executive: the runs still flying; the rows of the
    others are left as they were, nothing reads them); light: False / 0 every channel, True only the channels of
    ``Y_LIGHT`` (the others left as they were: the caller records none of them), or an integer >= 2: that want_y
    of ``deriv_cs`` (``light_want``)."""
    sc = _scratch(x, ae_mach)
    outputs_of_sc(idx, k, dt, x, disc, ucmd, pm, y, light, sc, frame_cache(x, disc, False), mp_bp, mp_rows, mp_n,
                  eg_i, eg_f, ea_i, ea_f, ae_mach, ae_alpha, ae_tab, ae_cd, ae_s, ae_n, atm_s, atm_tab, w_alt, w_ne, w_n,
                  gust, gust_s, earth_p, nE, nG)


@njit(**KJIT)
def outputs_of_sc(idx, k, dt, x, disc, ucmd, pm, y, light, sc, fc,
                  mp_bp, mp_rows, mp_n, eg_i, eg_f, ea_i, ea_f, ae_mach, ae_alpha, ae_tab, ae_cd, ae_s, ae_n,
                  atm_s, atm_tab, w_alt, w_ne, w_n, gust, gust_s, earth_p, nE, nG):
    """``outputs_of`` with the caller's scratch sc (``_scratch``), without reference counting
    (``advance_serial_sc``); fc: ``frame_cache`` (no rows: none), each run's row := this evaluation, which then
    goes on to the derivative (``Y_THEN_DX``) for the next step's first stage."""
    want = light if light > 1 else (2 if light else 1)
    on = fc.shape[0] > 0
    if on and want >= 2:
        want += Y_THEN_DX
    dx, work, hint = sc[0], sc[3], sc[8]
    vt = (mp_bp, mp_rows, mp_n, eg_i, eg_f, ea_i, ea_f, ae_mach, ae_alpha, ae_tab, ae_cd, ae_s, ae_n)
    eb = (atm_s, atm_tab, w_alt, w_ne, w_n, gust, gust_s, earth_p)
    nx = x.shape[1]
    for jj in range(idx.shape[0]):
        i = idx[jj]
        st, cth, sth = _outputs_run_inl(i, k, dt, x, disc, ucmd, pm, y, vt, eb, nE, nG, dx, work, hint, want)
        if on:
            fr = fc[i]
            for j in range(nx):
                fr[FC_DX + j] = dx[j]
            _cache_store(fr, k * dt, st, cth, sth, x[i], disc[i])


@njit(parallel=True, cache=True, nogil=True)
def outputs_of_parallel(idx, k, dt, x, disc, ucmd, pm, y, light,
                        mp_bp, mp_rows, mp_n, eg_i, eg_f, ea_i, ea_f, ae_mach, ae_alpha, ae_tab, ae_cd, ae_s, ae_n,
                        atm_s, atm_tab, w_alt, w_ne, w_n, gust, gust_s, earth_p, nE, nG):
    want = light if light > 1 else (2 if light else 1)
    for jj in prange(idx.shape[0]):
        sc = _scratch(x, ae_mach)
        _outputs_one(idx[jj], k, dt, x, disc, ucmd, pm, y, mp_bp, mp_rows, mp_n, eg_i, eg_f, ea_i, ea_f, ae_mach,
                     ae_alpha, ae_tab, ae_cd, ae_s, ae_n, atm_s, atm_tab, w_alt, w_ne, w_n, gust, gust_s, earth_p, nE,
                     nG, sc[0], sc[3], sc[8], want)
