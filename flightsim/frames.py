"""Frames, attitude and coordinate conversions.

Conventions (used everywhere in the toolkit):

* ``q_BI``: unit quaternion, scalar first ``(q0, q1, q2, q3)``, that maps components in frame I into frame B:
  ``v_B = dcm_from_quat(q_BI) @ v_I``. Kinematics ``q_dot = 0.5 * Omega(omega_B) q`` with ``omega_B`` the rate of
  B relative to I in B axes (Shuster's convention; the DCM obeys ``C_dot = -[omega x] C``).
* ECI ``I`` and ECEF ``E`` coincide at t = 0; E rotates about the common z axis at ``omega`` [rad/s].
* Local north-east-down ``N`` at geodetic latitude ``lat`` and longitude ``lon`` [rad].
* Euler 3-2-1 ``(psi, theta, phi)`` = (yaw, pitch, roll) of B relative to N: ``C_BN = R1(phi) R2(theta) R3(psi)``.

The scalar kernels are numba ``njit`` functions (cached) so the 6DOF kernel calls them directly; the public
functions below them accept arrays with any leading batch shape.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from .constants import WGS84_A, WGS84_F
from .errors import InputError, check_finite

JIT = dict(cache=True, nogil=True, fastmath=False)


# ----------------------------------------------------------------------------- scalar kernels (njit)
@njit(**JIT)
def dcm_from_quat_t(q0, q1, q2, q3):
    """The DCM of q (maps the reference frame into the body frame) as nine scalars, row by row."""
    return (q0 * q0 + q1 * q1 - q2 * q2 - q3 * q3, 2.0 * (q1 * q2 + q0 * q3), 2.0 * (q1 * q3 - q0 * q2),
            2.0 * (q1 * q2 - q0 * q3), q0 * q0 - q1 * q1 + q2 * q2 - q3 * q3, 2.0 * (q2 * q3 + q0 * q1),
            2.0 * (q1 * q3 + q0 * q2), 2.0 * (q2 * q3 - q0 * q1), q0 * q0 - q1 * q1 - q2 * q2 + q3 * q3)


@njit(**JIT)
def dcm_from_quat_s(q0, q1, q2, q3, C):
    """Fill C (3x3) with the DCM of q (maps the reference frame into the body frame)."""
    (C[0, 0], C[0, 1], C[0, 2], C[1, 0], C[1, 1], C[1, 2], C[2, 0], C[2, 1],
     C[2, 2]) = dcm_from_quat_t(q0, q1, q2, q3)


@njit(**JIT)
def quat_from_dcm_s(C, q):
    """Shepperd's method: q (4,) from a DCM, scalar first, q0 >= 0."""
    tr = C[0, 0] + C[1, 1] + C[2, 2]
    v0 = 1.0 + tr
    v1 = 1.0 + 2.0 * C[0, 0] - tr
    v2 = 1.0 + 2.0 * C[1, 1] - tr
    v3 = 1.0 + 2.0 * C[2, 2] - tr
    if v0 >= v1 and v0 >= v2 and v0 >= v3:
        s = 2.0 * math.sqrt(v0)
        q[0] = 0.25 * s
        q[1] = (C[1, 2] - C[2, 1]) / s
        q[2] = (C[2, 0] - C[0, 2]) / s
        q[3] = (C[0, 1] - C[1, 0]) / s
    elif v1 >= v2 and v1 >= v3:
        s = 2.0 * math.sqrt(v1)
        q[0] = (C[1, 2] - C[2, 1]) / s
        q[1] = 0.25 * s
        q[2] = (C[0, 1] + C[1, 0]) / s
        q[3] = (C[2, 0] + C[0, 2]) / s
    elif v2 >= v3:
        s = 2.0 * math.sqrt(v2)
        q[0] = (C[2, 0] - C[0, 2]) / s
        q[1] = (C[0, 1] + C[1, 0]) / s
        q[2] = 0.25 * s
        q[3] = (C[1, 2] + C[2, 1]) / s
    else:
        s = 2.0 * math.sqrt(v3)
        q[0] = (C[0, 1] - C[1, 0]) / s
        q[1] = (C[2, 0] + C[0, 2]) / s
        q[2] = (C[1, 2] + C[2, 1]) / s
        q[3] = 0.25 * s
    if q[0] < 0.0:
        for k in range(4):
            q[k] = -q[k]


@njit(**JIT)
def geodetic_from_ecef_s(x, y, z, a, f):
    """ECEF position [m] -> (sin lat, cos lat, sin lon, cos lon, h) on the ellipsoid (a, f).

    Bowring's closed form followed by one fixed-point refinement; algebraic (no trig): sub-millimetre from the ground
    to orbital altitudes. f = 0 gives the sphere of radius a exactly.

    The hot path of the 6DOF kernel calls this four times per RK4 step and it is a chain of dependent square roots
    and divisions, so both steps are written as unnormalised direction vectors (one square root and one reciprocal
    each): with nu^2 = a^2 z^2 + b^2 p^2, Bowring's tan(lat) = z (nu^3 + e'^2 b a^3 z^2) / (p (nu^3 - e^2 a b^3 p^2));
    the refinement tan(lat) = z / (p (1 - e^2 N / (N + h))) with N = a / w, w = sqrt(1 - e^2 sin^2 lat), i.e.
    tan(lat) = z (a + h w) / (p (a (1 - e^2) + h w)).
    """
    e2 = f * (2.0 - f)
    p2 = x * x + y * y
    p = math.sqrt(p2)
    if p > 1e-9:
        ip = 1.0 / p
        slon = y * ip
        clon = x * ip
    else:
        slon = 0.0
        clon = 1.0
    if e2 == 0.0:
        r = math.sqrt(p2 + z * z)
        return z / r, p / r, slon, clon, r - a
    b = a * (1.0 - f)
    ep2 = e2 / (1.0 - e2)
    z2 = z * z
    nu2 = a * a * z2 + b * b * p2
    nu3 = nu2 * math.sqrt(nu2)
    X = p * (nu3 - e2 * a * b * b * b * p2)
    Y = z * (nu3 + ep2 * b * a * a * a * z2)
    rn = 1.0 / math.sqrt(X * X + Y * Y)
    sl = Y * rn
    cl = X * rn
    w = math.sqrt(1.0 - e2 * sl * sl)
    h = p * cl + z * sl - a * w
    hw = h * w
    X = p * (a * (1.0 - e2) + hw)
    Y = z * (a + hw)
    rn = 1.0 / math.sqrt(X * X + Y * Y)
    sl = Y * rn
    cl = X * rn
    h = p * cl + z * sl - a * math.sqrt(1.0 - e2 * sl * sl)
    return sl, cl, slon, clon, h


@njit(**JIT)
def ned_basis_s(sl, cl, slon, clon, Nrow):
    """Rows of C_NE (unit vectors north, east, down in ECEF components)."""
    Nrow[0, 0] = -sl * clon
    Nrow[0, 1] = -sl * slon
    Nrow[0, 2] = cl
    Nrow[1, 0] = -slon
    Nrow[1, 1] = clon
    Nrow[1, 2] = 0.0
    Nrow[2, 0] = -cl * clon
    Nrow[2, 1] = -cl * slon
    Nrow[2, 2] = -sl


# ----------------------------------------------------------------------------- public (vectorised) API
def _as3(field, v):
    a = check_finite(field, v)
    if a.shape[-1:] != (3,):
        raise InputError(f"{field}.shape", a.shape, "(..., 3)")
    return a


def dcm_from_quat(q):
    """(..., 4) scalar-first quaternions -> (..., 3, 3) DCMs mapping reference into body components."""
    q = np.asarray(q, float)
    q0, q1, q2, q3 = q[..., 0], q[..., 1], q[..., 2], q[..., 3]
    C = np.empty(q.shape[:-1] + (3, 3))
    C[..., 0, 0] = q0 * q0 + q1 * q1 - q2 * q2 - q3 * q3
    C[..., 0, 1] = 2 * (q1 * q2 + q0 * q3)
    C[..., 0, 2] = 2 * (q1 * q3 - q0 * q2)
    C[..., 1, 0] = 2 * (q1 * q2 - q0 * q3)
    C[..., 1, 1] = q0 * q0 - q1 * q1 + q2 * q2 - q3 * q3
    C[..., 1, 2] = 2 * (q2 * q3 + q0 * q1)
    C[..., 2, 0] = 2 * (q1 * q3 + q0 * q2)
    C[..., 2, 1] = 2 * (q2 * q3 - q0 * q1)
    C[..., 2, 2] = q0 * q0 - q1 * q1 - q2 * q2 + q3 * q3
    return C


def quat_from_dcm(C):
    """(..., 3, 3) DCMs -> (..., 4) quaternions, scalar first and non-negative."""
    C = np.asarray(C, float)
    flat = C.reshape(-1, 3, 3)
    out = np.empty((flat.shape[0], 4))
    for i in range(flat.shape[0]):
        quat_from_dcm_s(np.ascontiguousarray(flat[i]), out[i])
    return out.reshape(C.shape[:-2] + (4,))


def quat_multiply(p, q):
    """Hamilton product p*q (scalar first). With this library's convention q_CA = q_BA * q_CB... see tests:
    dcm_from_quat(quat_multiply(q_CB, q_BA)) == dcm_from_quat(q_CB) @ dcm_from_quat(q_BA)."""
    p = np.asarray(p, float)
    q = np.asarray(q, float)
    p0, pv = p[..., :1], p[..., 1:]
    q0, qv = q[..., :1], q[..., 1:]
    s = p0 * q0 - np.sum(pv * qv, axis=-1, keepdims=True)
    v = p0 * qv + q0 * pv - np.cross(pv, qv)
    return np.concatenate([s, v], axis=-1)


def _rot(axis, ang):
    c, s = np.cos(ang), np.sin(ang)
    shape = np.shape(ang) + (3, 3)
    R = np.zeros(shape)
    i, j = [(1, 2), (2, 0), (0, 1)][axis]
    R[..., axis, axis] = 1.0
    R[..., i, i] = c
    R[..., j, j] = c
    R[..., i, j] = s
    R[..., j, i] = -s
    return R


def dcm_from_euler321(psi, theta, phi):
    """C_BN = R1(phi) R2(theta) R3(psi) for yaw psi, pitch theta, roll phi [rad] (arrays broadcast), closed form."""
    psi, theta, phi = np.broadcast_arrays(*(np.asarray(a, float) for a in (psi, theta, phi)))
    cps, sps = np.cos(psi), np.sin(psi)
    cth, sth = np.cos(theta), np.sin(theta)
    cph, sph = np.cos(phi), np.sin(phi)
    C = np.empty(psi.shape + (3, 3))
    C[..., 0, 0] = cth * cps
    C[..., 0, 1] = cth * sps
    C[..., 0, 2] = -sth
    C[..., 1, 0] = sph * sth * cps - cph * sps
    C[..., 1, 1] = sph * sth * sps + cph * cps
    C[..., 1, 2] = sph * cth
    C[..., 2, 0] = cph * sth * cps + sph * sps
    C[..., 2, 1] = cph * sth * sps - sph * cps
    C[..., 2, 2] = cph * cth
    return C


def euler321_from_dcm(C):
    """(..., 3, 3) C_BN -> (psi, theta, phi) [rad]; theta in [-pi/2, pi/2]."""
    C = np.asarray(C, float)
    theta = -np.arcsin(np.clip(C[..., 0, 2], -1.0, 1.0))
    psi = np.arctan2(C[..., 0, 1], C[..., 0, 0])
    phi = np.arctan2(C[..., 1, 2], C[..., 2, 2])
    return psi, theta, phi


def ecef_from_geodetic(lat, lon, h, a=WGS84_A, f=WGS84_F):
    """Geodetic latitude, longitude [rad] and height above the ellipsoid [m] -> ECEF [m], shape (..., 3)."""
    lat = check_finite("latitude_rad", lat)
    if np.any(np.abs(lat) > np.pi / 2):
        raise InputError("latitude_rad", float(np.max(np.abs(lat))), "[-pi/2, pi/2]")
    lon = check_finite("longitude_rad", lon)
    h = check_finite("altitude_m", h)
    e2 = f * (2 - f)
    N = a / np.sqrt(1 - e2 * np.sin(lat) ** 2)
    x = (N + h) * np.cos(lat) * np.cos(lon)
    y = (N + h) * np.cos(lat) * np.sin(lon)
    z = (N * (1 - e2) + h) * np.sin(lat)
    return np.stack(np.broadcast_arrays(x, y, z), axis=-1)


def geodetic_from_ecef(r_E, a=WGS84_A, f=WGS84_F):
    """ECEF (..., 3) [m] -> (lat, lon, h) [rad, rad, m] (same algorithm as the 6DOF kernel)."""
    r = _as3("r_E", r_E)
    flat = r.reshape(-1, 3)
    out = np.empty((flat.shape[0], 3))
    for i, (x, y, z) in enumerate(flat):
        sl, cl, slon, clon, h = geodetic_from_ecef_s(x, y, z, a, f)
        out[i] = math.atan2(sl, cl), math.atan2(slon, clon), h
    out = out.reshape(r.shape[:-1] + (3,))
    return out[..., 0], out[..., 1], out[..., 2]


def dcm_ned_from_ecef(lat, lon):
    """C_NE (..., 3, 3): rows are north, east, down in ECEF components."""
    lat, lon = np.broadcast_arrays(np.asarray(lat, float), np.asarray(lon, float))
    sl, cl, so, co = np.sin(lat), np.cos(lat), np.sin(lon), np.cos(lon)
    C = np.empty(lat.shape + (3, 3))
    C[..., 0, :] = np.stack([-sl * co, -sl * so, cl], -1)
    C[..., 1, :] = np.stack([-so, co, np.zeros_like(so)], -1)
    C[..., 2, :] = np.stack([-cl * co, -cl * so, -sl], -1)
    return C


def dcm_ecef_from_eci(t, omega):
    """C_EI at time t [s] for rotation rate omega [rad/s] (axes coincide at t = 0)."""
    return _rot(2, np.asarray(t, float) * omega)


def eci_from_ecef(r_E, t, omega):
    """ECEF position (..., 3) at time t -> ECI."""
    C_EI = dcm_ecef_from_eci(t, omega)
    return np.einsum("...ji,...j->...i", C_EI, np.asarray(r_E, float))


def ecef_from_eci(r_I, t, omega):
    C_EI = dcm_ecef_from_eci(t, omega)
    return np.einsum("...ij,...j->...i", C_EI, np.asarray(r_I, float))
