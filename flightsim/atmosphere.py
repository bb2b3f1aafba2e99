"""Atmosphere models: U.S. Standard Atmosphere 1976 (optionally with the 1962 layers above 51 km), a generic
tabulated atmosphere, and the uniform lookup table the 6DOF kernel consumes.

Every model answers ``properties(h_m) -> (T_K, p_Pa, rho_kg_m3, a_m_s)`` for a geometric altitude ``h_m`` (m above
mean sea level, any array shape; the outputs have the same shape) and ``table(dh) -> AtmosphereTable``.

U.S. Standard Atmosphere 1976 (NOAA-S/T 76-1562, NASA-TM-X-74335), part 1 (below 86 km):
  * Geopotential altitude ``H = r0 h / (r0 + h)``, r0 = 6,356,766 m.
  * The molecular-scale temperature ``T_M`` is linear in H in seven layers with bases H_b = 0, 11, 20, 32, 47, 51,
    71 km' and gradients L_b = -6.5, 0, +1.0, +2.8, 0, -2.8, -2.0 K/km'; T_M(0) = 288.15 K, p(0) = 101,325 Pa.
  * Hydrostatic pressure with ``g0 M0 / R* = g0 / R_air``:  ``p = p_b (T_b / T_M)^(g0 / (R L_b))`` or, in an
    isothermal layer, ``p = p_b exp(-g0 (H - H_b) / (R T_b))``. The layer-base pressures are computed, not copied,
    so the published values (22,632.06 Pa at 11 km', ...) are a test of the implementation.
  * ``rho = p / (R T_M)``, ``a = sqrt(gamma R T_M)``.
  * Kinetic temperature ``T = T_M (M / M0)``; M/M0 = 1 below 80 km geometric and falls to 0.999579 at 86 km (the
    standard's Table 8, interpolated linearly in geometric altitude). Density and speed of sound depend on T_M only.
  * Lower extension: the standard's tables start at -5 km geometric; the first layer's formulas are used there.
    Altitudes below -5 km raise ``InputError``.

U.S. Standard Atmosphere 1962 (option ``upper="1962"``): identical to 1976 up to 51 km' (both have an isothermal
layer from 47 km' at 270.65 K); above, the 1962 molecular-scale temperature has its own bases. Layer table
(geopotential km', T_M at the base, gradient to the next base), as published in U.S. Standard Atmosphere 1962
(COESA, U.S. Government Printing Office, 1962) and reproduced in the documentation of
``poliastro.earth.atmosphere.coesa62`` (whose gradient column is shifted by one row there; the gradients below
follow from the base temperatures):

    H_b km'   0       11      20      32      47      52      61      79      (88.743 = 90 km geometric)
    T_M K     288.15  216.65  216.65  228.65  270.65  270.65  252.65  180.65  180.65
    L  K/km'  -6.5    0       +1.0    +2.8    0       -2.0    -4.0    0

Published base pressures for a check: 59.0005 Pa at 52 km', 18.2099 Pa at 61 km', 1.0377 Pa at 79 km',
0.16438 Pa at 88.743 km'. M = M0 below 90 km in the 1962 model, so T = T_M. The same r0 = 6,356,766 m is used.

Above the model top (the thesis' convention): pressure and density are zero; temperature and speed of sound are
held at their values at the top. The top is configurable: 86 km geometric for 1976 (the standard's part-1 limit,
the default), and by default 282,000 ft geometric for the 1962 option (the thesis' value); ``h_top_m`` may be set
anywhere in (0, 86 km] (1976) or (0, 90 km] (1962).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Protocol, runtime_checkable

import numpy as np

from .constants import FT, GAMMA_AIR, US76_G0, US76_R0
from .errors import InputError, check_altitude, check_finite, check_increasing, check_range

# The 1976 standard's own gas constants (NOAA-S/T 76-1562, Table 2): R* = 8314.32 J/(kmol K), M0 = 28.9644
# kg/kmol, so R = R*/M0 = 287.05307 J/(kg K). (ISO 2533 uses M0 = 28.96442, R = 287.05287; with that value the
# computed base pressures miss the published 1976 ones in the 6th-7th digit, e.g. 22632.04 instead of 22632.06.)
R_STAR = 8314.32
M0_KG_KMOL = 28.9644
R_AIR_US76 = R_STAR / M0_KG_KMOL
R_AIR = R_AIR_US76

H_MIN_M = -5000.0                 # m geometric: lower end of the 1976 (and 1962) standard tables
US76_TOP_M = 86000.0              # m geometric: top of the 1976 standard's part 1 (84,852 m')
US62_TOP_MAX_M = 90000.0          # m geometric: top of the 1962 layers implemented here (88,743 m')
THESIS_TOP_1962_M = 282000.0 * FT  # m geometric: the thesis' 1962-atmosphere top (density zero above)

# geopotential layer bases (m') and molecular-scale temperature gradients (K/m')
_US76_HB = np.array([0.0, 11000.0, 20000.0, 32000.0, 47000.0, 51000.0, 71000.0])
_US76_L = np.array([-6.5, 0.0, 1.0, 2.8, 0.0, -2.8, -2.0]) * 1e-3
_US62_HB = np.array([0.0, 11000.0, 20000.0, 32000.0, 47000.0, 52000.0, 61000.0, 79000.0])
_US62_L = np.array([-6.5, 0.0, 1.0, 2.8, 0.0, -2.0, -4.0, 0.0]) * 1e-3
_T0_K = 288.15
_P0_PA = 101325.0

# U.S. Standard Atmosphere 1976, Table 8: molecular-weight ratio M/M0 from 80 to 86 km geometric, every 0.5 km
_MRATIO_Z_M = np.arange(80000.0, 86000.0 + 1.0, 500.0)
_MRATIO = np.array([1.000000, 0.999996, 0.999989, 0.999971, 0.999941, 0.999909, 0.999870,
                    0.999829, 0.999786, 0.999741, 0.999694, 0.999641, 0.999579])


def geopotential_altitude(h_m, r0_m: float = US76_R0):
    """Geopotential altitude H [m'] of a geometric altitude h [m]: ``H = r0 h / (r0 + h)``."""
    h = np.asarray(h_m, dtype=float)
    return r0_m * h / (r0_m + h)


def _layer_bases(hb: np.ndarray, lapse: np.ndarray):
    """Base molecular-scale temperatures and pressures of each layer, integrated upward from sea level."""
    n = hb.size
    tb = np.empty(n)
    pb = np.empty(n)
    tb[0], pb[0] = _T0_K, _P0_PA
    for i in range(n - 1):
        dH = hb[i + 1] - hb[i]
        tb[i + 1] = tb[i] + lapse[i] * dH
        if lapse[i] == 0.0:
            pb[i + 1] = pb[i] * math.exp(-US76_G0 * dH / (R_AIR * tb[i]))
        else:
            pb[i + 1] = pb[i] * (tb[i] / tb[i + 1]) ** (US76_G0 / (R_AIR * lapse[i]))
    return tb, pb


def _frozen_positive(field: str, v: np.ndarray) -> np.ndarray:
    """A read-only copy of the node values v, refused where one is not > 0 (the node is named)."""
    if np.any(v <= 0):
        i = int(np.argmax(v <= 0))
        raise InputError(f"{field}[{i}]", float(v[i]), "> 0")
    v = v.copy()
    v.flags.writeable = False
    return v


@dataclass(frozen=True, eq=False)
class AtmosphereTable:
    """A uniform lookup table of an atmosphere: what the 6DOF kernel interpolates (see ``interp_table``).

    Grid coordinate ``x = h / (1 + h / r0_m)`` with h the geometric altitude [m]: the geopotential altitude for
    ``r0_m = 6,356,766`` (U.S. standard atmospheres, whose layer bases then fall on grid nodes, so the table is
    exact to interpolation error), the geometric altitude itself for ``r0_m = inf`` (tabulated atmospheres).

    h0_m:    grid coordinate of node 0 [m]
    dh_m:    uniform node spacing in the grid coordinate [m]
    T:       (n,) kinetic temperature at the nodes [K]          -- linear interpolation
    p:       (n,) pressure [Pa], > 0                             -- log-linear interpolation
    rho:     (n,) density [kg/m^3], > 0                          -- log-linear interpolation
    a:       (n,) speed of sound [m/s]                           -- linear interpolation
    h_top_m: model top, geometric altitude [m]; above it p = rho = 0 and T, a are held at their top values.
    r0_m:    radius of the grid coordinate [m] (inf: geometric grid)
    """

    h0_m: float
    dh_m: float
    T: np.ndarray
    p: np.ndarray
    rho: np.ndarray
    a: np.ndarray
    h_top_m: float
    r0_m: float = US76_R0

    def __post_init__(self):
        check_finite("AtmosphereTable.h0_m", self.h0_m)
        check_range("AtmosphereTable.dh_m", self.dh_m, 0.0, math.inf, lo_open=True)
        r0 = float(self.r0_m)
        if not (r0 > 0.0):                     # inf is allowed (geometric grid); NaN and <= 0 are not
            raise InputError("AtmosphereTable.r0_m", self.r0_m, "> 0 m, or inf for a geometric grid")
        arrs = {}
        n = None
        for name in ("T", "p", "rho", "a"):
            v = check_finite(f"AtmosphereTable.{name}", getattr(self, name))
            if v.ndim != 1 or v.size < 2:
                raise InputError(f"AtmosphereTable.{name}", v.shape, "a 1-D array of at least 2 nodes")
            if n is not None and v.size != n:
                raise InputError(f"AtmosphereTable.{name}", v.size, f"{n} nodes (same as T)")
            n = v.size
            arrs[name] = _frozen_positive(f"AtmosphereTable.{name}", v)
        x_top = self.x_top_m_of(self.h_top_m)
        x_last = self.h0_m + (n - 1) * self.dh_m
        if not (self.h0_m <= x_top <= x_last + 1e-9 * max(1.0, abs(x_last))):
            raise InputError("AtmosphereTable.h_top_m", self.h_top_m,
                             f"a top inside the grid (grid coordinate {self.h0_m:g} to {x_last:g} m)")
        for name, v in arrs.items():
            object.__setattr__(self, name, v)

    def x_top_m_of(self, h_m: float) -> float:
        return float(h_m / (1.0 + h_m / self.r0_m))

    @property
    def n(self) -> int:
        return int(self.T.size)

    @property
    def x_top_m(self) -> float:
        """The model top in the grid coordinate [m]."""
        return self.x_top_m_of(self.h_top_m)

    @property
    def log_p(self) -> np.ndarray:
        """ln(p / 1 Pa) at the nodes (what the kernel interpolates linearly)."""
        return np.log(self.p)

    @property
    def log_rho(self) -> np.ndarray:
        """ln(rho / 1 kg m^-3) at the nodes."""
        return np.log(self.rho)


def interp_table(tab: AtmosphereTable, h_m):
    """Atmosphere at geometric altitude ``h_m`` [m] (any shape) from a table, exactly as the kernel does it.

    Per altitude:
        x  = h / (1 + h / r0)                      # grid coordinate (geopotential, or geometric if r0 = inf)
        xt = h_top / (1 + h_top / r0)
        xc = min(max(x, h0), xt)                   # below the grid bottom: bottom values held (the executive's
                                                   #   ground-impact event must catch that); above the top: clamp
        s  = (xc - h0) / dh;  i = min(floor(s), n - 2);  w = s - i
        T  = T[i] + w (T[i+1] - T[i]);      a likewise
        p  = exp(ln p[i] + w (ln p[i+1] - ln p[i]));   rho likewise
        if x > xt:  p = rho = 0                    # the thesis' convention above the top; T and a held
    No validation here (the kernel does none): NaN in gives NaN-derived garbage out.
    Returns (T_K, p_Pa, rho_kg_m3, a_m_s), each of the shape of ``h_m``.
    """
    h = np.asarray(h_m, dtype=float)
    x = h / (1.0 + h / tab.r0_m)
    xt = tab.h_top_m / (1.0 + tab.h_top_m / tab.r0_m)
    xc = np.minimum(np.maximum(x, tab.h0_m), xt)
    s = (xc - tab.h0_m) / tab.dh_m
    i = np.minimum(np.floor(s).astype(np.int64), tab.T.size - 2)
    w = s - i
    T = tab.T[i] + w * (tab.T[i + 1] - tab.T[i])
    a = tab.a[i] + w * (tab.a[i + 1] - tab.a[i])
    lp, lr = tab.log_p, tab.log_rho
    p = np.exp(lp[i] + w * (lp[i + 1] - lp[i]))
    rho = np.exp(lr[i] + w * (lr[i + 1] - lr[i]))
    above = x > xt
    p = np.where(above, 0.0, p)
    rho = np.where(above, 0.0, rho)
    return T, p, rho, a


@runtime_checkable
class AtmosphereModel(Protocol):
    """What the simulation needs from an atmosphere (plug in any model with these two methods).

    properties(h_m): geometric altitude [m], any shape -> (T_K, p_Pa, rho_kg_m3, a_m_s), each of that shape.
    table(dh):       an ``AtmosphereTable`` that ``interp_table`` (and the kernel) evaluates.
    """

    def properties(self, h_m): ...

    def table(self, dh: float = 10.0) -> AtmosphereTable: ...


class US76:
    """U.S. Standard Atmosphere 1976, geometric altitude -5 to 86 km (see the module docstring).

    ``US76()``: the 1976 standard, top 86 km.  ``US76(upper="1962")``: the 1962 layers above 51 km', top
    282,000 ft by default (the thesis).  ``h_top_m`` [m geometric] moves the top (p = rho = 0 above it, T and a
    held).
    """

    def __init__(self, upper: str = "1976", h_top_m: float | None = None):
        if upper not in ("1976", "1962"):
            raise InputError("US76.upper", upper, "'1976' or '1962'")
        self.upper = upper
        if upper == "1976":
            self._hb, self._lapse = _US76_HB, _US76_L
            hmax, default_top = US76_TOP_M, US76_TOP_M
        else:
            self._hb, self._lapse = _US62_HB, _US62_L
            hmax, default_top = US62_TOP_MAX_M, THESIS_TOP_1962_M
        self.h_top_m = default_top if h_top_m is None else check_range(
            "US76.h_top_m", h_top_m, 0.0, hmax, lo_open=True)
        self._tb, self._pb = _layer_bases(self._hb, self._lapse)

    def __repr__(self) -> str:
        return f"US76(upper={self.upper!r}, h_top_m={self.h_top_m!r})"

    @property
    def layer_bases(self):
        """(H_b [m'], T_M,b [K], p_b [Pa], L_b [K/m']) of each layer, as computed from sea level."""
        return self._hb.copy(), self._tb.copy(), self._pb.copy(), self._lapse.copy()

    def _evaluate(self, h: np.ndarray):
        """The model without the top cut (layers extend beyond their top; used for table nodes too)."""
        H = geopotential_altitude(h)
        i = np.clip(np.searchsorted(self._hb, H, side="right") - 1, 0, self._hb.size - 1)
        hb, tb, pb, L = self._hb[i], self._tb[i], self._pb[i], self._lapse[i]
        tm = tb + L * (H - hb)
        iso = L == 0.0
        Ls = np.where(iso, 1.0, L)
        with np.errstate(over="ignore", divide="ignore", invalid="ignore"):
            p_grad = pb * (tb / tm) ** (US76_G0 / (R_AIR * Ls))
            p_iso = pb * np.exp(-US76_G0 * (H - hb) / (R_AIR * tb))
        p = np.where(iso, p_iso, p_grad)
        rho = p / (R_AIR * tm)
        a = np.sqrt(GAMMA_AIR * R_AIR * tm)
        if self.upper == "1976":
            T = tm * np.interp(h, _MRATIO_Z_M, _MRATIO)   # 1 below 80 km, 0.999579 held above 86 km
        else:
            T = tm
        return T, p, rho, a

    def properties(self, h_m):
        """(T_K, p_Pa, rho_kg_m3, a_m_s) at geometric altitude ``h_m`` [m] (any shape, >= -5000 m).

        Above ``h_top_m``: p = rho = 0, T and a held at the top. NaN/inf or below -5 km -> InputError.
        """
        h = check_altitude("alt_m", h_m)
        if h.size and float(h.min()) < H_MIN_M:
            raise InputError("alt_m", float(h.min()), f">= {H_MIN_M:g} m (lower end of the standard's tables)")
        T, p, rho, a = self._evaluate(np.minimum(h, self.h_top_m))   # T and a held above the top
        above = h > self.h_top_m
        return T, np.where(above, 0.0, p), np.where(above, 0.0, rho), a

    def table(self, dh: float = 10.0) -> AtmosphereTable:
        """Uniform table in geopotential altitude, spacing ``dh`` [m'] (choose dh dividing 1000 m so that the
        layer bases fall on nodes), from below -5 km geometric to just above the top."""
        dh = check_range("US76.table.dh", dh, 0.0, 10000.0, lo_open=True)
        x_lo = float(geopotential_altitude(H_MIN_M))
        x_hi = float(geopotential_altitude(self.h_top_m))
        h0 = math.floor(x_lo / dh) * dh
        n = int(math.ceil((x_hi - h0) / dh - 1e-9)) + 1
        n = max(n, 2)
        x = h0 + dh * np.arange(n)
        h = US76_R0 * x / (US76_R0 - x)          # geometric altitude of each node
        T, p, rho, a = self._evaluate(h)
        return AtmosphereTable(h0_m=float(h0), dh_m=float(dh), T=T, p=p, rho=rho, a=a,
                               h_top_m=float(self.h_top_m), r0_m=US76_R0)


class TabulatedAtmosphere:
    """An atmosphere given as a profile: geometric altitudes ``h`` [m] (strictly increasing) with temperature
    ``T`` [K], pressure ``p`` [Pa], density ``rho`` [kg/m^3] and speed of sound ``a`` [m/s], all > 0.

    Between breakpoints: log-linear in p and rho, linear in T and a. Below ``h[0]``: InputError (nothing is
    extrapolated). Above ``h_top_m`` (default ``h[-1]``, must be <= ``h[-1]``): p = rho = 0, T and a held.
    Useful for Mars profiles (e.g. from MarsGRAM output) or measured soundings.
    """

    def __init__(self, h, T, p, rho, a, h_top_m: float | None = None, name: str = "TabulatedAtmosphere"):
        self.name = name
        self.h = check_increasing(f"{name}.h", h)
        n = self.h.size
        cols = {}
        for fld, v in (("T", T), ("p", p), ("rho", rho), ("a", a)):
            arr = check_finite(f"{name}.{fld}", v)
            if arr.shape != (n,):
                raise InputError(f"{name}.{fld}", list(arr.shape), f"shape ({n},) like {name}.h")
            cols[fld] = _frozen_positive(f"{name}.{fld}", arr)
        self.T, self.p, self.rho, self.a = cols["T"], cols["p"], cols["rho"], cols["a"]
        self.h.flags.writeable = False
        self.h_top_m = float(self.h[-1]) if h_top_m is None else check_range(
            f"{name}.h_top_m", h_top_m, float(self.h[0]), float(self.h[-1]), lo_open=True)
        self._lp, self._lr = np.log(self.p), np.log(self.rho)

    def __repr__(self) -> str:
        return f"{self.name}({self.h.size} levels, {self.h[0]:g} to {self.h_top_m:g} m)"

    def _evaluate(self, h: np.ndarray):
        hc = np.clip(h, self.h[0], self.h[-1])
        T = np.interp(hc, self.h, self.T)
        a = np.interp(hc, self.h, self.a)
        p = np.exp(np.interp(hc, self.h, self._lp))
        rho = np.exp(np.interp(hc, self.h, self._lr))
        return T, p, rho, a

    def properties(self, h_m):
        """(T_K, p_Pa, rho_kg_m3, a_m_s) at geometric altitude ``h_m`` [m], any shape, >= h[0]."""
        h = check_altitude("alt_m", h_m)
        if h.size and float(h.min()) < self.h[0]:
            raise InputError("alt_m", float(h.min()), f">= {self.h[0]:g} m (bottom of {self.name})")
        T, p, rho, a = self._evaluate(np.minimum(h, self.h_top_m))
        above = h > self.h_top_m
        return T, np.where(above, 0.0, p), np.where(above, 0.0, rho), a

    def table(self, dh: float = 10.0) -> AtmosphereTable:
        """Uniform table in geometric altitude from h[0], spacing ``dh`` [m]. Exact at breakpoints that fall on
        nodes; elsewhere the table adds interpolation error of order the profile's curvature times dh^2."""
        dh = check_range(f"{self.name}.table.dh", dh, 0.0, math.inf, lo_open=True)
        h0 = float(self.h[0])
        n = max(int(math.ceil((self.h_top_m - h0) / dh - 1e-9)) + 1, 2)
        x = h0 + dh * np.arange(n)
        T, p, rho, a = self._evaluate(x)
        return AtmosphereTable(h0_m=h0, dh_m=float(dh), T=T, p=p, rho=rho, a=a,
                               h_top_m=self.h_top_m, r0_m=math.inf)
