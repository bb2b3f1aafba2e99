"""Dryden continuous turbulence (MIL-F-8785C section 3.7, MIL-HDBK-1797 appendix) as sampled time series.

Scale lengths and intensities (MIL-F-8785C; altitude h above ground in ft inside the formulas, converted at the
edge):

* low altitude, h <= 1000 ft (h clipped at 10 ft below):
  ``L_w = h``, ``L_u = L_v = h / (0.177 + 0.000823 h)^1.2``,
  ``sigma_w = 0.1 W20``, ``sigma_u = sigma_v = sigma_w / (0.177 + 0.000823 h)^0.4``,
  W20 the wind speed at 20 ft: 15 kt light, 30 kt moderate, 45 kt severe;
* medium/high altitude, h >= 2000 ft: ``L_u = L_v = L_w = 1750 ft`` (Dryden), ``sigma_u = sigma_v = sigma_w``
  read from the probability-of-exceedance curves of MIL-F-8785C figure 7 (MIL-HDBK-1797 figure 266), linear in
  altitude between the tabulated points, light = 1e-2, moderate = 1e-3, severe = 1e-5;
* 1000 ft < h < 2000 ft: linear interpolation between the values at 1000 ft and at 2000 ft.

The table ends at 80,000 ft; above it the intensity is zero by default (``above_table="zero"``) or the input is
refused (``"error"``). Nothing is extrapolated silently.

Spectra (one-sided in spatial frequency Omega [rad/m], integrating to sigma^2 over 0..inf)::

    Phi_u(Omega) = sigma_u^2 (2 L_u / pi) / (1 + (L_u Omega)^2)
    Phi_v(Omega) = sigma_v^2 (L_v / pi) (1 + 3 (L_v Omega)^2) / (1 + (L_v Omega)^2)^2      (same for w)

with autocorrelations along the path ``R_u(xi) = sigma^2 exp(-xi/L)`` and
``R_v(xi) = sigma^2 (1 - xi/(2L)) exp(-xi/L)``. In time, Omega = omega / V and Phi(omega) = Phi(Omega) / V.

Generation: the forming filters ``sqrt(2L/(pi V)) / (1 + (L/V) s)`` and
``sqrt(L/(pi V)) (1 + sqrt(3) (L/V) s) / (1 + (L/V) s)^2`` are discretised exactly (zero-order-hold-free: the
transition matrix and the integrated process noise over each step, written in closed form in the normalised
path step ``beta = V dt / L``). The filter states are kept at unit stationary variance and the output is scaled by
sigma(h), so the local variance is exact even while V, L and sigma change along the trajectory. The first sample is
drawn from the stationary distribution, so the series is stationary from t = 0.

Axes: u along the nominal air-relative velocity, v horizontal to the right, w completing the triad (downwards for
level flight); ``dryden_series`` rotates them to north-east-down (``_wind_to_ned``) with the flight-path angle gamma
and heading chi of the nominal path. Only the translational gust velocities are generated (no rotary p, q, r gusts).

Batching: every function takes noise arrays with a leading run dimension N and works element by element, so a
run's series does not depend on which other runs share its batch (bit-for-bit).
"""

from __future__ import annotations

import math

import numba
import numpy as np

from .constants import FT, KNOT
from .errors import InputError

SQRT3 = math.sqrt(3.0)

# MIL-F-8785C figure 7 (MIL-HDBK-1797 figure 266): sigma [ft/s] of the medium/high-altitude turbulence against
# altitude [ft] for seven probabilities of exceedance.
POE_ALT_FT = np.array([500.0, 1750.0, 3750.0, 7500.0, 15000.0, 25000.0, 35000.0, 45000.0, 55000.0, 65000.0,
                       75000.0, 80000.0])
POE_LEVELS = (2e-1, 1e-1, 1e-2, 1e-3, 1e-4, 1e-5, 1e-6)
POE_SIGMA_FT_S = np.array([
    [3.2, 2.2, 1.5, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
    [4.2, 3.6, 3.3, 1.6, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
    [6.6, 6.9, 7.4, 6.7, 4.6, 2.7, 0.4, 0.0, 0.0, 0.0, 0.0, 0.0],
    [8.6, 9.6, 10.6, 10.1, 8.0, 6.6, 5.0, 4.2, 2.7, 0.0, 0.0, 0.0],
    [11.8, 13.0, 16.0, 15.1, 11.6, 9.7, 8.1, 8.2, 7.9, 4.9, 3.2, 2.1],
    [15.6, 17.6, 23.0, 23.6, 22.1, 20.0, 16.0, 15.1, 12.1, 7.9, 6.2, 5.1],
    [18.7, 21.5, 28.4, 30.2, 30.7, 31.0, 25.2, 23.1, 17.5, 10.7, 8.4, 7.2],
])
SEVERITY_POE = {"light": 1e-2, "moderate": 1e-3, "severe": 1e-5}
SEVERITY_W20_KT = {"light": 15.0, "moderate": 30.0, "severe": 45.0}

_LOW_FT = 1000.0
_HIGH_FT = 2000.0
_CLIP_FT = 10.0
_L_HIGH_FT = 1750.0


def _poe_row(poe: float) -> np.ndarray:
    for k, p in enumerate(POE_LEVELS):
        if math.isclose(poe, p, rel_tol=1e-9):
            return POE_SIGMA_FT_S[k]
    raise InputError("turbulence.poe", poe, f"one of {POE_LEVELS} (MIL-F-8785C figure 7 curves)")


def _severity(severity: str) -> tuple[float, float]:
    if severity not in SEVERITY_POE:
        raise InputError("turbulence.severity", severity, "'light', 'moderate' or 'severe'")
    return SEVERITY_POE[severity], SEVERITY_W20_KT[severity] * KNOT


def scale_lengths_m(h_m) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Dryden scale lengths (L_u, L_v, L_w) [m] at altitude above ground h_m [m] (any shape)."""
    h = np.maximum(np.asarray(h_m, float) / FT, _CLIP_FT)
    hl = np.minimum(h, _LOW_FT)
    lw_low = hl
    lu_low = hl / (0.177 + 0.000823 * hl) ** 1.2
    frac = np.clip((h - _LOW_FT) / (_HIGH_FT - _LOW_FT), 0.0, 1.0)
    # at 1000 ft the low-altitude formulas give L_u = L_w = 1000 ft, so both blend to 1750 ft
    lu = np.where(h <= _LOW_FT, lu_low, _LOW_FT + frac * (_L_HIGH_FT - _LOW_FT))
    lw = np.where(h <= _LOW_FT, lw_low, _LOW_FT + frac * (_L_HIGH_FT - _LOW_FT))
    return lu * FT, lu * FT, lw * FT


def intensities_m_s(h_m, severity: str | None = "moderate", poe: float | None = None,
                    w20_m_s: float | None = None, above_table: str = "zero"):
    """Turbulence intensities (sigma_u, sigma_v, sigma_w) [m/s] at altitude above ground h_m [m].

    Either a severity ('light', 'moderate', 'severe': sets both the probability of exceedance and W20) or an
    explicit ``poe`` (one of ``POE_LEVELS``) with ``w20_m_s`` (wind speed at 20 ft [m/s]) for the low-altitude
    model. ``above_table``: 'zero' (sigma = 0 above 80,000 ft) or 'error'.
    """
    if poe is None:
        poe, w20_default = _severity(severity)
        w20 = w20_default if w20_m_s is None else float(w20_m_s)
    else:
        if w20_m_s is None:
            raise InputError("turbulence.w20_m_s", None, "a wind speed at 20 ft [m/s] when poe is given")
        w20 = float(w20_m_s)
    if above_table not in ("zero", "error"):
        raise InputError("turbulence.above_table", above_table, "'zero' or 'error'")
    row = _poe_row(poe)
    h = np.maximum(np.asarray(h_m, float) / FT, _CLIP_FT)
    top = POE_ALT_FT[-1]
    if above_table == "error" and np.any(h > top):
        raise InputError("turbulence altitude [ft]", float(np.max(h)), f"<= {top:g} ft (MIL-F-8785C figure 7)")
    sig_hi = np.interp(h, POE_ALT_FT, row) * FT
    sig_hi = np.where(h > top, 0.0, sig_hi)
    hl = np.minimum(h, _LOW_FT)
    sw_low = 0.1 * w20 * np.ones_like(h)
    su_low = sw_low / (0.177 + 0.000823 * hl) ** 0.4
    sig_2000 = float(np.interp(_HIGH_FT, POE_ALT_FT, row)) * FT
    frac = np.clip((h - _LOW_FT) / (_HIGH_FT - _LOW_FT), 0.0, 1.0)
    blend = 0.1 * w20 + frac * (sig_2000 - 0.1 * w20)   # sigma_u = sigma_w = 0.1 W20 at 1000 ft
    su = np.where(h <= _LOW_FT, su_low, np.where(h < _HIGH_FT, blend, sig_hi))
    sw = np.where(h <= _LOW_FT, sw_low, np.where(h < _HIGH_FT, blend, sig_hi))
    return su, su.copy(), sw


def dryden_psd(omega_rad_s, airspeed_m_s: float, L_m: float, sigma_m_s: float, component: str):
    """One-sided temporal PSD [(m/s)^2 / (rad/s)] of a Dryden component ('u', 'v' or 'w') seen at airspeed V."""
    w = np.asarray(omega_rad_s, float)
    Om = w / airspeed_m_s
    x = (L_m * Om) ** 2
    if component == "u":
        phi = sigma_m_s**2 * (2 * L_m / math.pi) / (1 + x)
    elif component in ("v", "w"):
        phi = sigma_m_s**2 * (L_m / math.pi) * (1 + 3 * x) / (1 + x) ** 2
    else:
        raise InputError("component", component, "'u', 'v' or 'w'")
    return phi / airspeed_m_s


def dryden_autocorrelation(lag_m, L_m: float, sigma_m_s: float, component: str):
    """Autocorrelation [(m/s)^2] of a Dryden component at a separation along the path lag_m [m]."""
    r = np.abs(np.asarray(lag_m, float)) / L_m
    if component == "u":
        return sigma_m_s**2 * np.exp(-r)
    if component in ("v", "w"):
        return sigma_m_s**2 * (1 - r / 2) * np.exp(-r)
    raise InputError("component", component, "'u', 'v' or 'w'")


def _second_order_noise_chol(beta: np.ndarray):
    """Cholesky factor entries (l11, l21, l22) of the integrated process noise of the unit second-order filter.

    The normalised filter is dx/dtau = [[-1, 1], [0, -1]] x + [0, 1] n (n unit white noise), output
    y = (1 - sqrt3) x1 + sqrt3 x2, i.e. (1 + sqrt3 s) / (1 + s)^2, whose stationary output variance is 1 and whose
    output autocorrelation is (1 - tau/2) exp(-tau). Over a step beta the noise covariance is
    Q = integral_0^beta exp(-2 t) [[t^2, t], [t, 1]] dt.
    """
    b = np.asarray(beta, float)
    e = np.exp(-2 * b)
    q22 = -0.5 * np.expm1(-2 * b)
    q12 = 0.25 - e * (0.25 + 0.5 * b)
    q11 = 0.25 - e * (0.25 + 0.5 * b + 0.5 * b * b)
    small = b < 0.1
    if np.any(small):  # series of the integrals: no cancellation for short steps
        bs = b[small]
        s11 = np.zeros_like(bs)
        s12 = np.zeros_like(bs)
        term = np.ones_like(bs)  # (-2 b)^n / n!
        for n in range(14):
            s11 += term * bs**3 / (n + 3)
            s12 += term * bs**2 / (n + 2)
            term = term * (-2 * bs) / (n + 1)
        q11 = q11.copy(); q12 = q12.copy()
        q11[small] = s11
        q12[small] = s12
    l11 = np.sqrt(np.maximum(q11, 0.0))
    with np.errstate(divide="ignore", invalid="ignore"):
        l21 = np.where(l11 > 0, q12 / np.where(l11 > 0, l11, 1.0), 0.0)
    l22 = np.sqrt(np.maximum(q22 - l21 * l21, 0.0))
    return l11, l21, l22


@numba.njit(cache=True)
def _first_order_kernel(n, a, g, x):  # pragma: no cover - compiled
    N, K = n.shape
    for i in range(N):
        r = i if a.shape[0] > 1 else 0     # coefficients per run, or shared by the batch
        x[i, 0] = n[i, 0]
        for k in range(K - 1):
            x[i, k + 1] = a[r, k] * x[i, k] + g[r, k] * n[i, k + 1]


@numba.njit(cache=True)
def _second_order_kernel(n, e, b, l11, l21, l22, c1, c2, y):  # pragma: no cover - compiled
    N, K = n.shape[0], n.shape[1]
    for i in range(N):
        r = i if e.shape[0] > 1 else 0     # coefficients per run, or shared by the batch
        # stationary start: P = [[1/4, 1/4], [1/4, 1/2]] = L L^T with L = [[1/2, 0], [1/2, 1/2]]
        x1 = 0.5 * n[i, 0, 0]
        x2 = 0.5 * n[i, 0, 0] + 0.5 * n[i, 0, 1]
        y[i, 0] = c1 * x1 + c2 * x2
        for k in range(K - 1):
            w1 = l11[r, k] * n[i, k + 1, 0]
            w2 = l21[r, k] * n[i, k + 1, 0] + l22[r, k] * n[i, k + 1, 1]
            x1n = e[r, k] * (x1 + b[r, k] * x2) + w1
            x2 = e[r, k] * x2 + w2
            x1 = x1n
            y[i, k + 1] = c1 * x1 + c2 * x2


def _rows(arr, N, K):
    """(K,) coefficients shared by the batch -> (1, K); (N, K) per-run coefficients kept; C-contiguous."""
    a = np.asarray(arr, float)
    if a.ndim == 1:
        a = a[None, :]
    if a.shape not in ((1, K), (N, K)):
        raise InputError("turbulence step shape", a.shape, f"({K},) or ({N}, {K})")
    return np.ascontiguousarray(a)


def unit_first_order_series(noise: np.ndarray, beta: np.ndarray) -> np.ndarray:
    """Unit-variance exponentially correlated series: x_0 = n_0, x_{k+1} = a_k x_k + sqrt(1 - a_k^2) n_{k+1}.

    noise (N, K) standard normal; beta (K-1,) or (N, K-1) normalised steps (V dt / L), a = exp(-beta).
    Returns (N, K). Exact discretisation of R(xi) = exp(-xi/L).
    """
    n = np.asarray(noise, dtype=float)       # a strided view of a run's noise is read in place (no copy)
    N, K = n.shape
    b = np.asarray(beta, float)
    a = _rows(np.exp(-b), N, K - 1)
    g = _rows(np.sqrt(-np.expm1(-2 * b)), N, K - 1)
    x = np.empty((N, K))
    _first_order_kernel(n, a, g, x)
    return x


def unit_second_order_series(noise: np.ndarray, beta: np.ndarray) -> np.ndarray:
    """Unit-variance Dryden lateral/vertical shaped series (1 + sqrt3 s)/(1 + s)^2 in normalised time.

    noise (N, K, 2) standard normal; beta (K-1,) or (N, K-1). Returns y (N, K) with R(xi) = (1 - xi/2L) e^(-xi/L)
    exactly at the sample points when beta is constant.
    """
    n = np.asarray(noise, dtype=float)       # a strided view of a run's noise is read in place (no copy)
    N, K, _ = n.shape
    b = np.asarray(beta, float)
    l11, l21, l22 = _second_order_noise_chol(b)
    y = np.empty((N, K))
    _second_order_kernel(n, _rows(np.exp(-b), N, K - 1), _rows(b, N, K - 1), _rows(l11, N, K - 1),
                         _rows(l21, N, K - 1), _rows(l22, N, K - 1), 1.0 - SQRT3, SQRT3, y)
    return y


@numba.njit(inline="always")
def _wind_to_ned(u, v, w, cg, sg, cc, sc):  # pragma: no cover - compiled
    """A gust in wind axes (u along the velocity, v right, w below) in north-east-down, with cg, sg / cc, sc the
    cos / sin of the flight-path angle gamma and of the heading chi: (north, east, down)."""
    return cg * cc * u - sc * v + sg * cc * w, cg * sc * u + cc * v + sg * sc * w, -sg * u + cg * w


@numba.njit(cache=True)
def _scaled_to_ned(scale, su, sv, sw, row, yu, yv, yw, cg, sg, cc, sc, out):  # pragma: no cover - compiled
    """The scaled unit series (scale su yu, scale sv yv, scale sw yw) in NED (``_wind_to_ned``) added to zero, into
    out (N, K, 3), element by element (no (N, K) temporaries; ``0.0 +`` as the sum into a zeroed gust array: no
    negative zeros). su/sv/sw (M, K): run i's intensities are row row[i]; cg, sg, cc, sc (1, K) shared or (N, K)
    per run."""
    N, K = yu.shape
    for i in range(N):
        ri = row[i]
        rp = i if cg.shape[0] > 1 else 0
        si = scale[i]
        for k in range(K):
            u = si * su[ri, k] * yu[i, k]
            v = si * sv[ri, k] * yv[i, k]
            w = si * sw[ri, k] * yw[i, k]
            north, east, down = _wind_to_ned(u, v, w, cg[rp, k], sg[rp, k], cc[rp, k], sc[rp, k])
            out[i, k, 0] = 0.0 + north
            out[i, k, 1] = 0.0 + east
            out[i, k, 2] = 0.0 + down


def noise_shape(n_samples: int) -> tuple[int, int]:
    """Shape of the standard-normal noise one run needs for ``dryden_series``: (K, 5) (u: 1, v: 2, w: 2)."""
    return (n_samples, 5)


def dryden_series(noise: np.ndarray, t_s: np.ndarray, alt_m: np.ndarray, airspeed_m_s: np.ndarray,
                  gamma_rad: np.ndarray, chi_rad: np.ndarray, severity: str | np.ndarray = "moderate",
                  intensity_scale=1.0, above_table: str = "zero", w20_m_s=None, out=None) -> np.ndarray:
    """Dryden gust velocities in NED [m/s], shape (N, K, 3), along a nominal path sampled at t_s (K,).

    noise (N, K, 5) standard normal (one slice per run, from that run's own generator); alt_m [m above ground],
    airspeed_m_s [m/s], gamma_rad (flight-path angle, up positive), chi_rad (heading from north) are (K,) or
    (N, K). ``severity`` is one string or an (N,) array of strings; ``intensity_scale`` multiplies sigma (scalar
    or (N,)); ``w20_m_s`` overrides the severity's wind at 20 ft (scalar or (N,)). ``out``: an (N, K, 3) float
    array to write the gusts into (returned), else a new one; the values are those of a zeroed array plus the
    gusts (+0.0 where a product is -0.0), as a caller summing gust sources into a zeroed array gets them.
    """
    noise = np.asarray(noise, float)
    if noise.ndim != 3 or noise.shape[2] != 5:
        raise InputError("turbulence noise shape", noise.shape, "(N, K, 5)")
    N, K, _ = noise.shape
    t = np.asarray(t_s, float)
    if t.shape != (K,):
        raise InputError("turbulence t_s shape", t.shape, f"({K},) matching the noise")
    dt = np.diff(t)
    if np.any(dt <= 0):
        raise InputError("turbulence t_s", t.tolist()[:5], "strictly increasing times")
    h = np.asarray(alt_m, float)
    V = np.asarray(airspeed_m_s, float)
    if h.shape not in ((K,), (N, K)) or V.shape not in ((K,), (N, K)):
        raise InputError("turbulence alt_m/airspeed_m_s shape", (h.shape, V.shape), f"({K},) or ({N}, {K})")
    if np.any(V < 0):
        raise InputError("turbulence airspeed_m_s", float(np.min(V)), ">= 0")
    Lu, Lv, Lw = scale_lengths_m(h)
    sev = np.broadcast_to(np.asarray(severity, dtype=object), (N,))
    w20 = np.broadcast_to(np.asarray(w20_m_s if w20_m_s is not None else np.nan, float), (N,))
    # the intensities along the path: one row per distinct (severity, W20) when the path is shared, else per run
    hN = np.broadcast_to(h, (N, K))
    rows: list = []
    row = np.empty(N, np.int64)
    cache: dict = {}
    for i in range(N):
        w = None if not np.isfinite(w20[i]) else float(w20[i])
        key = (sev[i], w) if h.ndim == 1 else None
        if key is None or key not in cache:
            rows.append(intensities_m_s(hN[i], sev[i], w20_m_s=w, above_table=above_table))
            if key is not None:
                cache[key] = len(rows) - 1
            row[i] = len(rows) - 1
        else:
            row[i] = cache[key]
    su, sv, sw = (np.ascontiguousarray(np.array([np.broadcast_to(r[c], (K,)) for r in rows], float))
                  for c in range(3))
    scale = np.ascontiguousarray(np.broadcast_to(np.asarray(intensity_scale, float), (N,)))
    # path step over [t_k, t_k+1] with the mean airspeed and the scale length at the start
    Vm = 0.5 * (V[..., 1:] + V[..., :-1])
    yu = unit_first_order_series(noise[:, :, 0], Vm * dt / Lu[..., :-1])
    yv = unit_second_order_series(noise[:, :, 1:3], Vm * dt / Lv[..., :-1])
    yw = unit_second_order_series(noise[:, :, 3:5], Vm * dt / Lw[..., :-1])
    g = np.asarray(gamma_rad, float)
    c = np.asarray(chi_rad, float)
    if g.shape not in ((K,), (N, K)) or c.shape not in ((K,), (N, K)):
        raise InputError("turbulence gamma_rad/chi_rad shape", (g.shape, c.shape), f"({K},) or ({N}, {K})")
    path = [np.ascontiguousarray(np.broadcast_to(f(a), np.broadcast_shapes(g.shape, c.shape)).reshape(-1, K))
            for f, a in ((np.cos, g), (np.sin, g), (np.cos, c), (np.sin, c))]
    if out is None:
        out = np.empty((N, K, 3))
    elif out.shape != (N, K, 3) or out.dtype != np.float64 or not out.flags.c_contiguous:
        raise InputError("turbulence out", (out.shape, str(out.dtype)), f"a C-contiguous float64 array ({N}, {K}, 3)")
    _scaled_to_ned(scale, su, sv, sw, row, yu, yv, yw, *path, out)
    return out


class GustSeries:
    """Gust velocities of a batch of runs on one uniform time grid, for the core to sample each step.

    ``GustSeries.from_draws(draws)`` stacks ``draw["wind.gust.ned_m_s"]`` (K, 3) of each run (all on the grid
    ``draw["wind.gust.t_s"]``); ``at(t)`` returns the (N, 3) NED gust velocities [m/s] at mission time t [s],
    linear between samples. Outside the grid (t < t_0 or t > t_end) the gust is zero: the series covers the
    dispersion file's ``wind.duration``; choose it longer than the atmospheric flight.
    """

    def __init__(self, t0_s: float, dt_s: float, ned_m_s: np.ndarray):
        g = np.ascontiguousarray(ned_m_s, dtype=float)
        if g.ndim != 3 or g.shape[2] != 3 or g.shape[1] < 2:
            raise InputError("gust ned_m_s shape", g.shape, "(N, K >= 2, 3)")
        if not dt_s > 0:
            raise InputError("gust dt_s", dt_s, "> 0")
        self.t0_s, self.dt_s, self.ned_m_s = float(t0_s), float(dt_s), g
        self.t_end_s = self.t0_s + (g.shape[1] - 1) * self.dt_s

    @classmethod
    def from_draws(cls, draws) -> "GustSeries":
        ts = [np.asarray(d["wind.gust.t_s"], float) for d in draws]
        t = ts[0]
        dt = np.diff(t)
        if t.size < 2 or np.ptp(dt) > 1e-9 * max(1.0, t[-1]):
            raise InputError("wind.gust.t_s", t[:3].tolist(), "a uniform time grid of at least 2 samples")
        for i, ti in enumerate(ts[1:], 1):
            if ti.shape != t.shape or np.max(np.abs(ti - t)) > 1e-9:
                raise InputError(f"draws[{i}]['wind.gust.t_s']", ti[:3].tolist(), "the same grid as draws[0]")
        return cls(t[0], float(dt.mean()), np.stack([d["wind.gust.ned_m_s"] for d in draws]))

    def at(self, t: float) -> np.ndarray:
        N, K, _ = self.ned_m_s.shape
        if t < self.t0_s or t > self.t_end_s:
            return np.zeros((N, 3))
        x = (t - self.t0_s) / self.dt_s
        k = min(int(x), K - 2)
        f = x - k
        return (1.0 - f) * self.ned_m_s[:, k, :] + f * self.ned_m_s[:, k + 1, :]
