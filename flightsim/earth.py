"""Earth (planet) models: shape for altitude, gravitation, rotation.

* ``Earth.wgs84()``: WGS-84 ellipsoid (NIMA TR8350.2) with J2 gravitation; the NESC check cases' J2 value.
* ``Earth.sphere(radius_m)``: spherical, inverse-square gravitation, rotating or not (the thesis' model).

Gravitation (no centrifugal term) in ECI, whose z axis is the rotation axis::

    g = -mu r / |r|^3 [1 + 1.5 J2 (a/|r|)^2 (1 - 5 z^2/|r|^2)]           (x, y)
    g_z = -mu z / |r|^3 [1 + 1.5 J2 (a/|r|)^2 (3 - 5 z^2/|r|^2)]
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit

from . import constants as K
from .errors import check_positive, check_range
from .frames import JIT


@dataclass(frozen=True)
class Earth:
    """Planet model in SI: mu [m^3/s^2], a [m] equatorial radius, f flattening, J2, omega [rad/s]."""

    name: str
    mu: float
    a: float
    f: float = 0.0
    J2: float = 0.0
    omega: float = 0.0

    def __post_init__(self):
        check_positive(f"earth '{self.name}'.mu", self.mu)
        check_positive(f"earth '{self.name}'.a", self.a)
        check_range(f"earth '{self.name}'.f", self.f, 0.0, 0.1)
        check_range(f"earth '{self.name}'.J2", self.J2, -0.1, 0.1)
        check_range(f"earth '{self.name}'.omega", self.omega, -1e-3, 1e-3)

    @classmethod
    def wgs84(cls, rotating: bool = True, j2: bool = True) -> "Earth":
        return cls("WGS-84", K.WGS84_MU, K.WGS84_A, K.WGS84_F, K.WGS84_J2 if j2 else 0.0,
                   K.WGS84_OMEGA if rotating else 0.0)

    @classmethod
    def sphere(cls, radius_m: float = K.NESC_SPHERE_RADIUS, rotating: bool = True,
               mu: float = K.WGS84_MU, omega: float = K.WGS84_OMEGA) -> "Earth":
        return cls("sphere", mu, radius_m, 0.0, 0.0, omega if rotating else 0.0)

    @property
    def params(self) -> np.ndarray:
        """Packed for the kernel: [mu, a, f, J2, omega, Earth-rotation angle at the run start (0 here; the
        executive sets it from ``InitialState.earth_rotation_angle_rad``)]."""
        return np.array([self.mu, self.a, self.f, self.J2, self.omega, 0.0])

    def gravity(self, r_I) -> np.ndarray:
        """Gravitational acceleration [m/s^2] at ECI positions (..., 3)."""
        r = np.asarray(r_I, float)
        out = np.empty_like(r)
        flat, of = r.reshape(-1, 3), out.reshape(-1, 3)
        for i in range(flat.shape[0]):
            of[i] = gravity_s(flat[i, 0], flat[i, 1], flat[i, 2], self.mu, self.a, self.J2)
        return out


@njit(**JIT)
def gravity_s(x, y, z, mu, a, J2):
    r2 = x * x + y * y + z * z
    r = math.sqrt(r2)
    k = -mu / (r2 * r)
    if J2 != 0.0:
        t = 1.5 * J2 * a * a / r2
        zz = 5.0 * z * z / r2
        kxy = k * (1.0 + t * (1.0 - zz))
        kz = k * (1.0 + t * (3.0 - zz))
        return kxy * x, kxy * y, kz * z
    return k * x, k * y, k * z


@njit(**JIT)
def coast_rk4(r, v, h, nst, mu, a, J2):
    """(r, v) advanced by nst classical RK4 steps of h [s] (h < 0: backwards) in the gravity field alone
    (``gravity_s``; a coast with the engines off). r, v (3,) [m, m/s] ECI, not modified; returns new arrays.
    Each stage is evaluated component by component in the order of the vector formula
    ``r + h/6 (k1 + 2 k2 + 2 k3 + k4)``, so it equals that formula written with numpy arrays."""
    r = r.copy()
    v = v.copy()
    hh = 0.5 * h
    h6 = h / 6
    for _ in range(nst):
        g1 = gravity_s(r[0], r[1], r[2], mu, a, J2)
        r2 = (r[0] + hh * v[0], r[1] + hh * v[1], r[2] + hh * v[2])
        v2 = (v[0] + hh * g1[0], v[1] + hh * g1[1], v[2] + hh * g1[2])
        g2 = gravity_s(r2[0], r2[1], r2[2], mu, a, J2)
        r3 = (r[0] + hh * v2[0], r[1] + hh * v2[1], r[2] + hh * v2[2])
        v3 = (v[0] + hh * g2[0], v[1] + hh * g2[1], v[2] + hh * g2[2])
        g3 = gravity_s(r3[0], r3[1], r3[2], mu, a, J2)
        r4 = (r[0] + h * v3[0], r[1] + h * v3[1], r[2] + h * v3[2])
        v4 = (v[0] + h * g3[0], v[1] + h * g3[1], v[2] + h * g3[2])
        g4 = gravity_s(r4[0], r4[1], r4[2], mu, a, J2)
        for c in range(3):
            nr = r[c] + h6 * (v[c] + 2 * v2[c] + 2 * v3[c] + v4[c])
            nv = v[c] + h6 * (g1[c] + 2 * g2[c] + 2 * g3[c] + g4[c])
            r[c] = nr
            v[c] = nv
    return r, v
