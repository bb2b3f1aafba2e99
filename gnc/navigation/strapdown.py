"""IMU processing of the flight software (thesis 3.4.1): attitude, sensed velocity increments, inertial velocity and
position by adding a gravity model, local geographic frame and Earth-relative velocity.

The flight software knows the launch site and the Earth model before lift-off (``NavEarth``, ``LaunchSite``);
after that it sees only ``Measurements``. Frames as in ``docs/interfaces.md``: ECI ``I`` (coincides with ECEF at
t = 0), ECEF ``E``, local north-east-down ``N`` (geodetic normal), body ``B``; ``q_BI`` scalar first.
All arrays are batched with a leading dimension N.

One source: the block ``navigate`` (scalar, compiled; parameters ``NAV_PARAMS``, state ``NAV_STATE``, output the
``gnc.fsw.messages.NAV`` record) is what the compiled flight-software frame calls; the batched functions below
(``gravity_I``, ``strapdown_step``, ``ned_from_eci``, ``rotation_vector_between``, ``pitch_in_plane``) and
``Navigator`` loop over the same scalar functions.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit

from flightsim import constants as K
from flightsim.frames import dcm_from_quat_s
from flightsim.errors import check_range
# the frames conventions of the truth side (flightsim.frames) are the flight software's too
from flightsim.frames import dcm_from_euler321, dcm_from_quat, euler321_from_dcm  # noqa: F401
from gnc.scalar import BLOCK_JIT


@dataclass(frozen=True)
class NavEarth:
    """Earth model of the flight software: ellipsoid (a [m], f), mu [m^3/s^2], J2, rotation rate omega [rad/s].

    Fields: a the equatorial radius [m], f the flattening, mu [m^3/s^2], j2 the J2 coefficient, omega [rad/s].
    """

    a: float = K.WGS84_A
    f: float = K.WGS84_F
    mu: float = K.WGS84_MU
    j2: float = K.WGS84_J2
    omega: float = K.WGS84_OMEGA

    @classmethod
    def sphere(cls, radius_m: float = K.NESC_SPHERE_RADIUS, mu: float = K.WGS84_MU, omega: float = K.WGS84_OMEGA):
        return cls(radius_m, 0.0, mu, 0.0, omega)

    @property
    def e2(self) -> float:
        return self.f * (2.0 - self.f)


@dataclass(frozen=True)
class LaunchSite:
    """Geodetic launch site: latitude, longitude [rad], altitude [m], launch azimuth from north [rad].

    Fields: lat_rad, lon_rad geodetic latitude and longitude [rad]; alt_m [m]; azimuth_rad [rad].
    """

    lat_rad: float
    lon_rad: float
    alt_m: float = 0.0
    azimuth_rad: float = math.pi / 2

    def __post_init__(self):
        check_range("launch_site.lat_rad", self.lat_rad, -math.pi / 2, math.pi / 2)
        check_range("launch_site.lon_rad", self.lon_rad, -2 * math.pi, 2 * math.pi)
        check_range("launch_site.alt_m", self.alt_m, -1000.0, 10000.0)
        check_range("launch_site.azimuth_rad", self.azimuth_rad, -2 * math.pi, 2 * math.pi)

    def r_E(self, earth: NavEarth) -> np.ndarray:
        """ECEF position [m] of the site."""
        sl, cl = math.sin(self.lat_rad), math.cos(self.lat_rad)
        Nn = earth.a / math.sqrt(1.0 - earth.e2 * sl * sl)
        return np.array([(Nn + self.alt_m) * cl * math.cos(self.lon_rad),
                         (Nn + self.alt_m) * cl * math.sin(self.lon_rad),
                         (Nn * (1.0 - earth.e2) + self.alt_m) * sl])


JIT = dict(BLOCK_JIT)   # no reference counting, no division checks: gnc.scalar.BLOCK_JIT

NAV_PARAMS = np.dtype([("a", "f8"), ("e2", "f8"), ("f", "f8"), ("mu", "f8"), ("j2", "f8"), ("omega", "f8"),
                       ("caz", "f8"), ("saz", "f8"), ("alt0", "f8")], align=True)
"""Navigation parameters: ellipsoid a [m], e2, f; mu [m^3/s^2], J2, omega [rad/s]; cos/sin of the launch azimuth;
altitude of the pad alt0 [m] (for the height of rise)."""

NAV_STATE = np.dtype([("r", "f8", (3,)), ("v", "f8", (3,)), ("C_prev", "f8", (3, 3)), ("has_prev", "b1"),
                      ("sc_Cn", "f8", (3, 3))],
                     align=True)
"""Navigation state: inertial r [m], v [m/s]; attitude DCM of the previous frame; the block's scratch (``sc_Cn``:
the local NED frame, written before it is read in every frame, so that the compiled block allocates nothing per
frame)."""


def nav_params(earth: "NavEarth", azimuth_rad: float, alt0_m: float = 0.0) -> np.ndarray:
    """(1,) NAV_PARAMS record for an Earth model and launch azimuth.

    Arguments: earth the NavEarth; azimuth_rad the launch azimuth [rad]; alt0_m the pad altitude [m] (h_rise is
    measured from it).
    """
    p = np.zeros(1, NAV_PARAMS)
    p["a"], p["e2"], p["f"], p["mu"], p["j2"], p["omega"] = earth.a, earth.e2, earth.f, earth.mu, earth.j2, earth.omega
    p["caz"], p["saz"], p["alt0"] = math.cos(azimuth_rad), math.sin(azimuth_rad), alt0_m
    return p


# ----------------------------------------------------------------------------------------------------------------
# scalar compiled laws (the one source)
# ----------------------------------------------------------------------------------------------------------------
@njit(**JIT)
def gravity_s(p, x, y, z):
    """Point mass plus J2 gravitational acceleration [m/s^2] at ECI (x, y, z) [m], z along the pole.

    Arguments: p the (1,) NAV_PARAMS record (mu, J2, a); x, y, z the ECI position [m].
    """
    r2 = x * x + y * y + z * z
    rn_ = math.sqrt(r2)
    kk = -p.mu / (r2 * rn_)
    cj = 1.5 * p.j2 * p.a * p.a / r2
    zz = 5.0 * z * z / r2
    fxy = kk * (1.0 + cj * (1.0 - zz))
    fz = kk * (1.0 + cj * (3.0 - zz))
    return fxy * x, fxy * y, fz * z


@njit(**JIT)
def strapdown_s(p, r, v, dv, dt):
    """Propagate r, v (3,) in place over one frame: ``v+ = v + dv + g(r_mid) dt``, ``r+ = r + (v + v+) dt/2``,
    ``r_mid = r + v dt/2 + dv dt/4`` (second order in dt; dv [m/s] the sensed increment).

    Arguments: p the NAV_PARAMS record (gravity model); r (3,) [m], v (3,) [m/s] ECI, updated in place; dv (3,)
    the frame's sensed increment in ECI [m/s]; dt the frame [s].
    """
    mx = r[0] + v[0] * 0.5 * dt + dv[0] * 0.25 * dt
    my = r[1] + v[1] * 0.5 * dt + dv[1] * 0.25 * dt
    mz = r[2] + v[2] * 0.5 * dt + dv[2] * 0.25 * dt
    gx, gy, gz = gravity_s(p, mx, my, mz)
    nvx = v[0] + dv[0] + gx * dt
    nvy = v[1] + dv[1] + gy * dt
    nvz = v[2] + dv[2] + gz * dt
    r[0] = r[0] + (v[0] + nvx) * (0.5 * dt)
    r[1] = r[1] + (v[1] + nvy) * (0.5 * dt)
    r[2] = r[2] + (v[2] + nvz) * (0.5 * dt)
    v[0], v[1], v[2] = nvx, nvy, nvz


@njit(**JIT)
def rotvec_s(C_old, C_new):
    """Body rotation vector [rad] taking attitude C_old to C_new: antisymmetric part of ``C_new C_old^T``
    (exact axis, magnitude sin|phi|; relative error |phi|^2/6)."""
    D12 = C_new[1, 0] * C_old[2, 0] + C_new[1, 1] * C_old[2, 1] + C_new[1, 2] * C_old[2, 2]
    D21 = C_new[2, 0] * C_old[1, 0] + C_new[2, 1] * C_old[1, 1] + C_new[2, 2] * C_old[1, 2]
    D20 = C_new[2, 0] * C_old[0, 0] + C_new[2, 1] * C_old[0, 1] + C_new[2, 2] * C_old[0, 2]
    D02 = C_new[0, 0] * C_old[2, 0] + C_new[0, 1] * C_old[2, 1] + C_new[0, 2] * C_old[2, 2]
    D01 = C_new[0, 0] * C_old[1, 0] + C_new[0, 1] * C_old[1, 1] + C_new[0, 2] * C_old[1, 2]
    D10 = C_new[1, 0] * C_old[0, 0] + C_new[1, 1] * C_old[0, 1] + C_new[1, 2] * C_old[0, 2]
    return 0.5 * (D12 - D21), 0.5 * (D20 - D02), 0.5 * (D01 - D10)


@njit(**JIT)
def ned_s(p, t, rx, ry, rz, Cn):
    """Fill Cn (3,3) = C_NI, the local geodetic NED frame at ECI position (rx, ry, rz) [m] at time t [s], and
    return the altitude [m] above the ellipsoid along the geocentric radius.

    The down axis is the ellipsoid normal at the scaled position ``(x, y, z/(1-e^2))`` (exact on the surface; at
    100 km within 5e-5 rad of the geodetic normal, ``e^2 h/R sin(2 lat)/2``); the altitude is under 1 m from the
    geodetic one below 100 km at mid latitudes.

    Arguments: p the NAV_PARAMS record (ellipsoid, rotation rate); t [s]; rx, ry, rz the ECI position [m]; Cn
    (3,3) filled in place.
    """
    th_e = p.omega * t
    ce = math.cos(th_e)
    se = math.sin(th_e)
    xe = ce * rx + se * ry
    ye = -se * rx + ce * ry
    ze = rz
    uz = ze / (1.0 - p.e2)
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
    bb = p.a * (1.0 - p.f)
    sphi = ze / rn
    Rr = p.a * bb / math.sqrt(bb * bb * (1.0 - sphi * sphi) + p.a * p.a * sphi * sphi)
    return rn - Rr


@njit(**JIT)
def pitch_in_plane_s(C_BN, caz, saz):
    """Pitch attitude [rad] of the body x axis in the vertical plane of the launch azimuth:
    ``atan2(x_B . up, x_B . h_az)`` (the 3-2-1 pitch while heading = azimuth and roll = 0, continuous past 90 deg).

    Arguments: C_BN (3,3) body from NED; caz, saz the cosine and sine of the launch azimuth.
    """
    return math.atan2(-C_BN[0, 2], C_BN[0, 0] * caz + C_BN[0, 1] * saz)


@njit(**JIT)
def navigate(p, s, t, dt, q, dv, nav):
    """Navigation block: one frame of strapdown navigation.

    p: NAV_PARAMS; s: NAV_STATE (updated); t [s]; dt [s] propagation time (0 on the first frame: no increment has
    been measured yet); q (4,) IMU attitude q_BI; dv (3,) sensed velocity increment of the frame, ECI [m/s].
    Fills nav (``gnc.fsw.messages.NAV``)."""
    strapdown_s(p, s.r, s.v, dv, dt)
    C = nav.C_BI
    dcm_from_quat_s(q[0], q[1], q[2], q[3], C)
    if s.has_prev:
        ph0, ph1, ph2 = rotvec_s(s.C_prev, C)
    else:
        ph0 = ph1 = ph2 = 0.0
    for a in range(3):
        for b in range(3):
            s.C_prev[a, b] = C[a, b]
    s.has_prev = True
    rx, ry, rz = s.r[0], s.r[1], s.r[2]
    vx, vy, vz = s.v[0], s.v[1], s.v[2]
    Cn = s.sc_Cn                 # scratch (no allocation per frame)
    alt = ned_s(p, t, rx, ry, rz, Cn)
    om = p.omega
    vrx = vx - (-om * ry)
    vry = vy - om * rx
    vrz = vz
    for a in range(3):
        nav.r_I[a] = s.r[a]
        nav.v_I[a] = s.v[a]
        nav.dv_I[a] = dv[a]
        nav.v_N[a] = Cn[a, 0] * vrx + Cn[a, 1] * vry + Cn[a, 2] * vrz
        nav.dv_N[a] = Cn[a, 0] * dv[0] + Cn[a, 1] * dv[1] + Cn[a, 2] * dv[2]
    CBN = nav.C_BN
    for a in range(3):
        for b in range(3):
            CBN[a, b] = C[a, 0] * Cn[b, 0] + C[a, 1] * Cn[b, 1] + C[a, 2] * Cn[b, 2]
    nav.dphi_B[0], nav.dphi_B[1], nav.dphi_B[2] = ph0, ph1, ph2
    nav.alt = alt
    nav.h_rise = alt - p.alt0
    nav.theta = pitch_in_plane_s(CBN, p.caz, p.saz)


# ----------------------------------------------------------------------------------------------------------------
# batched views of the same functions (tests, analysis)
# ----------------------------------------------------------------------------------------------------------------
@njit(**JIT)
def _gravity_batch(p, r, out):
    for i in range(r.shape[0]):
        out[i, 0], out[i, 1], out[i, 2] = gravity_s(p, r[i, 0], r[i, 1], r[i, 2])


@njit(**JIT)
def _strapdown_batch(p, r, v, dv, dt):
    for i in range(r.shape[0]):
        strapdown_s(p, r[i], v[i], dv[i], dt)


@njit(**JIT)
def _ned_batch(p, t, r, C, alt):
    for i in range(r.shape[0]):
        alt[i] = ned_s(p, t, r[i, 0], r[i, 1], r[i, 2], C[i])


@njit(**JIT)
def _rotvec_batch(C_old, C_new, out):
    for i in range(C_old.shape[0]):
        out[i, 0], out[i, 1], out[i, 2] = rotvec_s(C_old[i], C_new[i])


@njit(**JIT)
def _navigate_batch(p, S, t, dt, q, dv, nav):
    for i in range(S.shape[0]):
        navigate(p, S[i], t, dt, q[i], dv[i], nav[i])


def _rows(x, w):
    return np.ascontiguousarray(np.asarray(x, float).reshape(-1, w))


def rotation_vector_between(C_old: np.ndarray, C_new: np.ndarray) -> np.ndarray:
    """Body-axis rotation vector [rad] (N,3) taking body attitude ``C_old`` (v_B = C v_I) to ``C_new``
    (``rotvec_s``: antisymmetric part of ``C_new C_old^T``, exact axis, magnitude sin|phi|)."""
    a = np.ascontiguousarray(np.asarray(C_old, float).reshape(-1, 3, 3))
    b = np.ascontiguousarray(np.asarray(C_new, float).reshape(-1, 3, 3))
    out = np.empty((a.shape[0], 3))
    _rotvec_batch(a, b, out)
    return out


def gravity_I(r: np.ndarray, earth: NavEarth) -> np.ndarray:
    """Gravitational acceleration [m/s^2] (N,3) of a point mass plus J2 (``gravity_s``), r (N,3) ECI.

    Arguments: r (N,3) ECI position [m]; earth the NavEarth.
    """
    r = _rows(r, 3)
    out = np.empty_like(r)
    _gravity_batch(nav_params(earth, 0.0)[0], r, out)
    return out


def strapdown_step(r: np.ndarray, v: np.ndarray, dv_sensed: np.ndarray, dt: float, earth: NavEarth):
    """Propagate inertial position and velocity (ECI) over one frame (``strapdown_s``); returns new (r, v).

    Arguments: r (N,3) [m], v (N,3) [m/s] ECI; dv_sensed (N,3) the frame's sensed increment in ECI [m/s]; dt the
    frame [s]; earth the NavEarth.
    """
    r, v = _rows(r, 3).copy(), _rows(v, 3).copy()
    _strapdown_batch(nav_params(earth, 0.0)[0], r, v, _rows(dv_sensed, 3), float(dt))
    return r, v


def ned_from_eci(r_I: np.ndarray, t: float, earth: NavEarth):
    """Local geodetic NED frame at ECI position r_I [m] at time t [s] (``ned_s``).
    Returns ``(C_NI (N,3,3), alt_m (N,))``.

    Arguments: r_I (N,3) ECI [m]; t [s]; earth the NavEarth.
    """
    r = _rows(r_I, 3)
    C = np.empty((r.shape[0], 3, 3))
    alt = np.empty(r.shape[0])
    _ned_batch(nav_params(earth, 0.0)[0], float(t), r, C, alt)
    return C, alt


def pitch_in_plane(C_BN: np.ndarray, cos_az: float, sin_az: float) -> np.ndarray:
    """Pitch attitude [rad] (N,) of the body x axis in the vertical plane of the launch azimuth
    (``pitch_in_plane_s``).

    Arguments: C_BN (N,3,3) body from NED; cos_az, sin_az of the launch azimuth.
    """
    C = np.asarray(C_BN, float).reshape(-1, 3, 3)
    return np.array([pitch_in_plane_s(c, cos_az, sin_az) for c in C])


class Navigator:
    """The navigation block for a batch: ``reset(n, t0)`` at lift-off, then ``step(t, q_BI, dv_I, dt) -> NAV``
    records (N,) every frame (``navigate``). Initial conditions: at rest on the pad (``v_I = omega x r_I``).
    ``r``, ``v`` (N,3) are views of the state.

    Arguments: site the LaunchSite (the initial state and launch azimuth); earth the NavEarth (default WGS-84
    with J2).
    """

    def __init__(self, site: LaunchSite, earth: NavEarth | None = None):
        self.site = site
        self.caz, self.saz = math.cos(site.azimuth_rad), math.sin(site.azimuth_rad)
        self.earth = earth or NavEarth()
        self.params = nav_params(self.earth, site.azimuth_rad)

    def initial_state(self, n: int, t0: float) -> np.ndarray:
        """(n,) NAV_STATE records on the pad at t0; also sets ``alt0`` (the pad altitude) in the parameters."""
        th = self.earth.omega * t0
        c, s = math.cos(th), math.sin(th)
        rE = self.site.r_E(self.earth)
        rI = np.array([c * rE[0] - s * rE[1], s * rE[0] + c * rE[1], rE[2]])
        vI = np.cross([0.0, 0.0, self.earth.omega], rI)
        S = np.zeros(n, NAV_STATE)
        S["r"] = rI
        S["v"] = vI
        _, alt0 = ned_from_eci(S["r"], t0, self.earth)
        self.alt0 = alt0
        self.params["alt0"] = float(alt0[0])
        return S

    def reset(self, n: int, t0: float):
        self.state = self.initial_state(n, t0)
        self.r, self.v = self.state["r"], self.state["v"]
        self.out = np.zeros(n, _nav_msg())
        self.t = t0

    def step(self, t: float, q_BI: np.ndarray, dv_sensed_I: np.ndarray, dt: float) -> np.ndarray:
        _navigate_batch(self.params[0], self.state, float(t), float(dt), _rows(q_BI, 4), _rows(dv_sensed_I, 3),
                        self.out)
        return self.out


def _nav_msg():
    from gnc.fsw.messages import NAV
    return NAV
