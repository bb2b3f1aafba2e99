"""Monte Carlo dispersions: a specification read from a TOML file, and the per-run draws it produces.

File format (every number states its unit; values are converted to SI once, here)::

    [vehicle.engines.core]
    thrust_scale = { dist = "normal", mean = 1.0, three_sigma = 0.015, unit = "1" }
    [sensors.imu]
    accel_bias = { dist = "normal", mean = 0.0, std = 100.0, unit = "ug", size = 3 }

A table with ``dist`` is a random variable:

* ``normal``: ``mean`` and ``std`` (or ``three_sigma``);
* ``uniform``: ``low`` and ``high``;
* ``truncnormal``: ``mean``, ``std`` (or ``three_sigma``) of the parent normal, bounds ``low``, ``high``;
* ``choice``: ``values`` (numbers, strings or booleans), optional ``weights`` (normalised here);
* ``constant``: ``value``.

Optional ``size = n`` draws n independent values (a vector, e.g. three IMU axes). A table with ``value`` and no
``dist`` is a constant; one with ``values`` and no ``dist`` is a constant array (e.g. a nominal path). Any section
other than ``[meta]`` and ``[wind]`` (``vehicle``, ``sensors``, ``initial``, ...) is a free tree of random
variables whose dotted paths become the draw's keys: the flight function decides what they mean.

``[wind]`` holds structured models (see ``vehicles/dispersions/default.toml`` for every field):

* ``[wind.profile]``: ``model = "design_scaled"`` (a named design profile, e.g. Van69, times a drawn ``scale``),
  ``"random"`` (a synthetic profile, ``[wind.random_profile]``) or ``"none"``;
* ``[wind.discrete_gust]``: a 1-cosine gust ``v = (A/2)(1 - cos(pi s / H))`` over ``0 <= s <= 2H`` of path,
  converted to time with the nominal airspeed at its onset; horizontal, towards a drawn azimuth;
* ``[wind.turbulence]``: Dryden turbulence (``flightsim.turbulence``) along a nominal path.

Gusts and turbulence are delivered as one time series of gust velocities in NED sampled at ``time_step`` so the
core can interpolate them: ``draw["wind.gust.t_s"]`` (K,) and ``draw["wind.gust.ned_m_s"]`` (K, 3).

Reproducibility: run i draws everything from ``numpy.random.default_rng(SeedSequence(seed, spawn_key=(i,)))``
(the i-th child of ``SeedSequence(seed).spawn``), in a fixed order, so its draws do not depend on which other runs
are drawn with it, on the batch size or on the worker count. ``draw["sensors.noise_seed"]`` is an integer from the
same generator for the sensor noise the core generates during flight.
"""

from __future__ import annotations

import copy
import hashlib
import json
import math
import os
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from statistics import NormalDist as _NormalDist

from . import turbulence as _turb
from .constants import DEG, FT, G0, IN, KNOT, LB, LBF, PSF, SLUG
from .errors import InputError
from .schema import check_keys, closest, unknown_key

# unit name -> factor to SI (value_SI = value * factor). Dimensionless multipliers use "1".
UNITS: dict[str, float] = {
    "1": 1.0, "-": 1.0, "%": 0.01,
    "m": 1.0, "km": 1000.0, "ft": FT, "in": IN,
    "kg": 1.0, "lb": LB, "slug": SLUG,
    "s": 1.0, "min": 60.0, "h": 3600.0,
    "m/s": 1.0, "ft/s": FT, "kt": KNOT, "km/h": 1000.0 / 3600.0,
    "rad": 1.0, "deg": DEG, "mrad": 1e-3, "arcsec": DEG / 3600.0,
    "rad/s": 1.0, "deg/s": DEG, "deg/h": DEG / 3600.0,
    "deg/km": DEG / 1000.0, "1/s": 1.0,
    "m/s^2": 1.0, "ft/s^2": FT, "g": G0, "mg": 1e-3 * G0, "ug": 1e-6 * G0,
    "N": 1.0, "kN": 1000.0, "lbf": LBF, "klbf": 1000.0 * LBF,
    "Pa": 1.0, "kPa": 1000.0, "psf": PSF,
    "kg*m^2": 1.0, "slug*ft^2": SLUG * FT**2,
    # noise densities: angle random walk, velocity random walk
    "rad/sqrt(s)": 1.0, "deg/sqrt(h)": DEG / 60.0, "m/s/sqrt(s)": 1.0, "m/s/sqrt(h)": 1.0 / 60.0,
    "ug/sqrt(Hz)": 1e-6 * G0, "deg/h/sqrt(Hz)": DEG / 3600.0,
}

# SI unit of each unit's quantity, for labels.
_SI_OF = {"1": "1", "-": "1", "%": "1", "m": "m", "km": "m", "ft": "m", "in": "m", "kg": "kg", "lb": "kg",
          "slug": "kg", "s": "s", "min": "s", "h": "s", "m/s": "m/s", "ft/s": "m/s", "kt": "m/s", "km/h": "m/s",
          "rad": "rad", "deg": "rad", "mrad": "rad", "arcsec": "rad", "rad/s": "rad/s", "deg/s": "rad/s",
          "deg/h": "rad/s", "deg/km": "rad/m", "1/s": "1/s", "m/s^2": "m/s^2", "ft/s^2": "m/s^2",
          "g": "m/s^2", "mg": "m/s^2", "ug": "m/s^2", "N": "N", "kN": "N", "lbf": "N", "klbf": "N",
          "Pa": "Pa", "kPa": "Pa", "psf": "Pa", "kg*m^2": "kg*m^2", "slug*ft^2": "kg*m^2",
          "rad/sqrt(s)": "rad/sqrt(s)", "deg/sqrt(h)": "rad/sqrt(s)", "m/s/sqrt(s)": "m/s/sqrt(s)",
          "m/s/sqrt(h)": "m/s/sqrt(s)", "ug/sqrt(Hz)": "m/s^2/sqrt(Hz)", "deg/h/sqrt(Hz)": "rad/s/sqrt(Hz)"}

# distribution kind -> its parameter keys (besides dist, unit, size, description). A new kind declares its keys
# here, its parameters in parse_distribution, its draw in Distribution.sample and its support in support().
DIST_KEYS: dict[str, set] = {
    "normal": {"mean", "std", "three_sigma"}, "uniform": {"low", "high"},
    "truncnormal": {"mean", "std", "three_sigma", "low", "high"}, "choice": {"values", "weights"},
    "constant": {"value"}}
DISTRIBUTIONS = tuple(DIST_KEYS)
_COMMON_KEYS = {"dist", "unit", "size", "description"}
# keys that make a table a random variable (not a group of them)
_VARIABLE_KEYS = _COMMON_KEYS | set().union(*DIST_KEYS.values())
NORMAL_TAIL_SIGMAS = 5.0   # a normal distribution's support is taken as mean +- 5 sd for range checks


def units_of(si_unit: str) -> list[str]:
    """File units whose quantity has this SI unit (for error messages)."""
    return [u for u, si in _SI_OF.items() if si == si_unit]


def _unit_factor(fieldname: str, unit: Any, si_unit: str | None = None) -> float:
    """Factor to SI of a file unit; with ``si_unit`` the unit must be of that quantity (e.g. 'm/s' for a speed)."""
    accepted = units_of(si_unit) if si_unit is not None else sorted(UNITS)
    if unit is None:
        raise InputError(f"{fieldname}.unit", None, f"a unit, one of {accepted}", "every number states its unit",
                         problem="is missing")
    if not isinstance(unit, str) or unit not in UNITS:
        near = closest(unit, accepted) if isinstance(unit, str) else None
        raise InputError(f"{fieldname}.unit", unit, f"one of {accepted}", f"did you mean '{near}'?" if near else "")
    if si_unit is not None and _SI_OF[unit] != si_unit:
        raise InputError(f"{fieldname}.unit", unit, f"a unit of {si_unit}: one of {accepted}")
    return UNITS[unit]


def _num(fieldname: str, value: Any) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise InputError(fieldname, value, "a finite number")
    return float(value)


@dataclass(frozen=True)
class Distribution:
    """One random variable, parameters in SI. ``sample(rng)`` returns a float/str/bool, or an array if size."""

    name: str
    kind: str
    params: dict
    unit: str = "1"             # the file's unit (for reports)
    size: int | None = None

    @property
    def si_unit(self) -> str:
        return _SI_OF.get(self.unit, self.unit)

    def frozen(self):
        """scipy.stats frozen distribution (numeric kinds other than choice/constant)."""
        from scipy import stats as _stats  # lazy: workers drawing runs need not import scipy.stats

        p = self.params
        if self.kind == "normal":
            return _stats.norm(p["mean"], p["std"])
        if self.kind == "uniform":
            return _stats.uniform(p["low"], p["high"] - p["low"])
        if self.kind == "truncnormal":
            a = (p["low"] - p["mean"]) / p["std"]
            b = (p["high"] - p["mean"]) / p["std"]
            return _stats.truncnorm(a, b, loc=p["mean"], scale=p["std"])
        raise InputError(f"{self.name}.dist", self.kind, "normal, uniform or truncnormal for a scipy distribution")

    def mean_var(self) -> tuple[float, float]:
        """Analytic mean and variance (numeric kinds)."""
        if self.kind == "constant":
            return float(self.params["value"]), 0.0
        if self.kind == "choice":
            v = np.asarray(self.params["values"], float)
            w = np.asarray(self.params["weights"], float)
            m = float(np.sum(w * v))
            return m, float(np.sum(w * (v - m) ** 2))
        f = self.frozen()
        return float(f.mean()), float(f.var())

    def sample(self, rng: np.random.Generator):
        n = self.size
        p = self.params
        if n is None and self.kind == "normal":      # the scalar cases in Python floats: the same draw and value
            return p["mean"] + p["std"] * rng.standard_normal()
        if n is None and self.kind == "uniform":
            return rng.uniform(p["low"], p["high"])
        shape = () if n is None else (n,)
        if self.kind == "constant":
            x = p["value"]
            return x if n is None else np.full(n, x)
        if self.kind == "normal":
            x = p["mean"] + p["std"] * rng.standard_normal(shape)
        elif self.kind == "uniform":
            x = rng.uniform(p["low"], p["high"], shape)
        elif self.kind == "truncnormal":
            # inverse-CDF sampling from the run's generator, in the lower tail for accuracy
            mu, sd = p["mean"], p["std"]
            a, b = (p["low"] - mu) / sd, (p["high"] - mu) / sd
            flip = a > 0
            if flip:
                a, b = -b, -a
            nd = _NormalDist()
            pa, pb = nd.cdf(a), nd.cdf(b)
            u = np.atleast_1d(pa + (pb - pa) * rng.uniform(0.0, 1.0, shape))
            z = np.clip([nd.inv_cdf(min(max(x, 1e-300), 1 - 1e-16)) for x in u], a, b)
            z = -z if flip else z
            x = mu + sd * (z if n is not None else z[0])
        elif self.kind == "choice":
            k = rng.choice(len(p["values"]), size=shape if n is not None else None, p=p["weights"])
            vals = p["values"]
            if n is None:
                return vals[int(k)]
            return np.asarray([vals[int(j)] for j in k])
        else:  # pragma: no cover - validated at parse time
            raise AssertionError(self.kind)
        return float(x) if n is None else np.asarray(x, float)


def parse_distribution(name: str, table: dict) -> Distribution:
    """Build a Distribution from a TOML table, converting to SI and validating (raises InputError)."""
    if not isinstance(table, dict):
        raise InputError(name, table, "a table such as { dist = \"normal\", mean = 0, std = 1, unit = \"m\" }")
    if "dist" not in table and "value" not in table:
        check_keys(name, table, _COMMON_KEYS | {"value"}, "key of a distribution")
    kind = table.get("dist", "constant" if "value" in table else None)
    if kind not in DISTRIBUTIONS:
        near = closest(kind, DISTRIBUTIONS) if isinstance(kind, str) else None
        raise InputError(f"{name}.dist", kind, f"one of {list(DISTRIBUTIONS)}", f"did you mean '{near}'?" if near else "")
    allowed = _COMMON_KEYS | DIST_KEYS[kind]
    check_keys(name, table, allowed, f"key of a {kind} distribution")
    size = table.get("size")
    if size is not None and (isinstance(size, bool) or not isinstance(size, int) or size < 1):
        raise InputError(f"{name}.size", size, "an integer >= 1")
    numeric_choice = kind == "choice" and all(
        isinstance(v, (int, float)) and not isinstance(v, bool) for v in table.get("values", [None]))
    needs_unit = kind in ("normal", "uniform", "truncnormal") or numeric_choice or (
        kind == "constant" and isinstance(table.get("value"), (int, float)) and not isinstance(table.get("value"), bool))
    unit = table.get("unit", "1" if not needs_unit else None)
    f = _unit_factor(name, unit) if needs_unit else 1.0
    p: dict[str, Any] = {}
    if kind in ("normal", "truncnormal"):
        p["mean"] = _num(f"{name}.mean", table.get("mean")) * f
        if ("std" in table) == ("three_sigma" in table):
            raise InputError(f"{name}.std", table.get("std"), "exactly one of std or three_sigma")
        s = _num(f"{name}.std", table["std"]) if "std" in table else _num(f"{name}.three_sigma", table["three_sigma"]) / 3
        if s <= 0:
            raise InputError(f"{name}.std", s, "> 0")
        p["std"] = s * f
    if kind in ("uniform", "truncnormal"):
        lo = _num(f"{name}.low", table.get("low")) * f
        hi = _num(f"{name}.high", table.get("high")) * f
        if not hi > lo:
            raise InputError(f"{name}.high", table.get("high"), f"> low = {table.get('low')}")
        p["low"], p["high"] = lo, hi
        if kind == "truncnormal" and not (lo <= p["mean"] <= hi):
            raise InputError(f"{name}.mean", table.get("mean"), f"within [{table['low']}, {table['high']}]")
        if kind == "truncnormal" and min(p["mean"] - lo, hi - p["mean"]) / p["std"] > 1e6:
            raise InputError(f"{name}.std", table.get("std", table.get("three_sigma")),
                             "a standard deviation not negligible against the bounds")
    if kind == "choice":
        vals = table.get("values")
        if not isinstance(vals, list) or not vals:
            raise InputError(f"{name}.values", vals, "a non-empty list")
        w = table.get("weights", [1.0] * len(vals))
        if not isinstance(w, list) or len(w) != len(vals):
            raise InputError(f"{name}.weights", w, f"a list of {len(vals)} non-negative numbers")
        w = np.array([_num(f"{name}.weights[{i}]", x) for i, x in enumerate(w)])
        kinds = {"number" if type(v) in (int, float) else type(v).__name__ for v in vals}
        if len(kinds) != 1 or not kinds <= {"number", "str", "bool"}:
            raise InputError(f"{name}.values", vals, "a list of numbers, or of strings, or of booleans (one kind)")
        if numeric_choice:
            for i, v in enumerate(vals):
                _num(f"{name}.values[{i}]", v)
        if np.any(w < 0) or w.sum() <= 0:
            raise InputError(f"{name}.weights", w.tolist(), "non-negative numbers with a positive sum")
        p["values"] = [float(v) * f for v in vals] if numeric_choice else list(vals)
        p["weights"] = (w / w.sum()).tolist()
    if kind == "constant":
        v = table.get("value")
        if needs_unit:
            p["value"] = _num(f"{name}.value", v) * f
        elif isinstance(v, (str, bool)):
            p["value"] = v
        else:
            raise InputError(f"{name}.value", v, "a number (with a unit), a string or a boolean")
    if "unit" in table and not needs_unit:
        raise InputError(f"{name}.unit", table["unit"], "no unit for a non-numeric value")
    return Distribution(name, kind, p, unit, size)


def support(d: Distribution) -> tuple[float, float] | None:
    """The range of values a numeric distribution draws (SI); a normal one's is mean +- 5 sd. None if not
    numeric (strings, booleans)."""
    p = d.params
    if d.kind == "constant":
        v = p["value"]
        return None if isinstance(v, (str, bool)) else (float(v), float(v))
    if d.kind == "choice":
        vals = p["values"]
        if any(isinstance(v, (str, bool)) for v in vals):
            return None
        return float(min(vals)), float(max(vals))
    if d.kind in ("uniform", "truncnormal"):
        return p["low"], p["high"]
    if d.kind == "normal":
        return p["mean"] - NORMAL_TAIL_SIGMAS * p["std"], p["mean"] + NORMAL_TAIL_SIGMAS * p["std"]
    raise AssertionError(d.kind)  # pragma: no cover - every kind declares its support here


@dataclass(frozen=True)
class Variable:
    """What a flight function accepts for one dispersed variable: the SI unit of its quantity, the range its draws
    must stay in (SI), the vector sizes it takes (None: a scalar) and whether it is numeric, a boolean or a string.
    ``DispersionSpec.check_variables`` checks a specification against a dict of these."""

    si_unit: str = "1"
    lo: float = -math.inf
    hi: float = math.inf
    lo_open: bool = False
    sizes: tuple = (None,)
    kind: str = "number"           # 'number' | 'bool' | 'string' | 'flag' (a boolean, or a number 0..1)
    choices: tuple = ()
    doc: str = ""

    def check(self, name: str, d: Distribution) -> None:
        if d.size not in self.sizes:
            raise InputError(f"{name}.size", d.size, " or ".join("absent (a scalar)" if s is None else str(s)
                                                                 for s in self.sizes))
        sup = support(d)
        if self.kind in ("bool", "string"):
            vals = d.params["values"] if d.kind == "choice" else [d.params.get("value")]
            typ = bool if self.kind == "bool" else str
            for v in vals:
                if not isinstance(v, typ) or (self.choices and v not in self.choices):
                    raise InputError(name, v, (f"one of {list(self.choices)}" if self.choices else
                                               f"a {'boolean' if typ is bool else 'string'} value"))
            return
        if self.kind == "flag" and sup is None:
            vals = d.params["values"] if d.kind == "choice" else [d.params.get("value")]
            if not all(isinstance(v, bool) for v in vals):
                raise InputError(name, vals, "booleans, or a number in [0, 1]")
            return
        if sup is None:
            raise InputError(name, d.params.get("values", d.params.get("value")), f"a number in {self.si_unit}")
        if d.si_unit != self.si_unit:
            raise InputError(f"{name}.unit", d.unit, f"a unit of {self.si_unit}: one of {units_of(self.si_unit)}")
        lo, hi = sup
        low_bad = lo <= self.lo if self.lo_open else lo < self.lo
        if low_bad or hi > self.hi:
            rng = f"{'(' if self.lo_open else '['}{self.lo:g}, {self.hi:g}] {self.si_unit}"
            if d.kind == "normal":
                raise InputError(name, f"normal mean {d.params['mean']:g}, sd {d.params['std']:g}",
                                 f"draws within {rng}: a normal distribution reaches mean +- "
                                 f"{NORMAL_TAIL_SIGMAS:g} sd = [{lo:g}, {hi:g}]; use a smaller sd, another mean or "
                                 "truncnormal with bounds in range")
            raise InputError(name, f"{d.kind} over [{lo:g}, {hi:g}] {self.si_unit}", f"draws within {rng}")


def _constant_array(name: str, table: dict, si_unit: str | None = None) -> np.ndarray:
    if not isinstance(table, dict):
        raise InputError(name, table, "a table {values = [...], unit = \"...\"}")
    check_keys(name, table, {"values", "unit", "description"})
    f = _unit_factor(name, table.get("unit"), si_unit)
    vals = table.get("values")
    if not isinstance(vals, list) or not vals:
        raise InputError(f"{name}.values", vals, "a non-empty list of numbers")
    return np.array([_num(f"{name}.values[{i}]", v) for i, v in enumerate(vals)]) * f


def _walk(prefix: str, tree: dict, out: dict[str, Distribution]):
    for key, val in tree.items():
        name = f"{prefix}.{key}" if prefix else key
        if isinstance(val, dict) and (set(val) & _VARIABLE_KEYS):
            out[name] = parse_distribution(name, val)
        elif isinstance(val, dict):
            _walk(name, val, out)
        else:
            raise InputError(name, val, "a table: a random variable {dist=..., unit=...} or a group of them")


def _const(name: str, table: dict, key: str, default=None, var: Variable | None = None):
    """A non-random setting in SI: {value=..., unit=...} (or a bare string/bool for non-numeric settings), checked
    against ``var`` (unit and range) when given."""
    if key not in table:
        if default is None:
            raise InputError(f"{name}.{key}", None, "a value (required)", problem="is missing")
        return default
    v = table[key]
    if isinstance(v, (str, bool)):
        return v
    d = parse_distribution(f"{name}.{key}", v)
    if d.kind != "constant":
        raise InputError(f"{name}.{key}.dist", d.kind, "a constant {value = ..., unit = ...} (not random)")
    if var is not None:
        var.check(f"{name}.{key}", d)
    return d.params["value"]


def _rv(name: str, table: dict, key: str, default: float | None = None, var: Variable | None = None) -> Distribution:
    """A random variable of a structured model, checked against ``var`` (unit, range, size) when given."""
    if key not in table:
        if default is None:
            raise InputError(f"{name}.{key}", None, "a distribution (required)", problem="is missing")
        return Distribution(f"{name}.{key}", "constant", {"value": default}, var.si_unit if var else "1")
    d = parse_distribution(f"{name}.{key}", table[key])
    if var is not None:
        var.check(f"{name}.{key}", d)
    return d


def _check_keys(name: str, table: dict, allowed: set):
    if not isinstance(table, dict):
        raise InputError(name, table, "a table")
    check_keys(name, table, allowed)


# what the structured [wind] models accept (SI); a new wind model declares its variables like these
WIND_VARIABLES: dict[str, Variable] = {
    "wind.time_step": Variable("s", 0.0, 10.0, lo_open=True),
    "wind.duration": Variable("s", 0.0, 1e5, lo_open=True),
    "wind.profile.scale": Variable("1", 0.0, 10.0, doc="multiplier of the design profile (never negative)"),
    "wind.random_profile.peak_speed": Variable("m/s", 0.0, 300.0),
    "wind.random_profile.peak_altitude": Variable("m", 0.0, 1e5, lo_open=True),
    "wind.random_profile.surface_speed": Variable("m/s", 0.0, 300.0),
    "wind.random_profile.direction_from": Variable("rad"),
    "wind.random_profile.veer": Variable("rad/m"),
    "wind.random_profile.perturbation_sigma": Variable("m/s", 0.0, 100.0),
    "wind.random_profile.perturbation_length": Variable("m", 0.0, 1e6, lo_open=True),
    "wind.random_profile.top_altitude": Variable("m", 0.0, 1e6, lo_open=True),
    "wind.random_profile.altitude_step": Variable("m", 0.0, 1e5, lo_open=True),
    "wind.monthly_vector.month": Variable("1", 0.0, 12.0, doc="lift-off date: months since 1 January"),
    "wind.monthly_vector.peak_month": Variable("1", 0.0, 12.0),
    "wind.monthly_vector.correlation_length": Variable("m", 0.0, 1e5, lo_open=True),
    "wind.monthly_vector.variance_kept": Variable("1", 0.0, 1.0, lo_open=True),
    "wind.monthly_vector.altitude_step": Variable("m", 0.0, 1e4, lo_open=True),
    "wind.monthly_vector.top_altitude": Variable("m", 0.0, 1e5, lo_open=True),
    "wind.discrete_gust.occurs": Variable("1", 0.0, 1.0, kind="flag"),
    "wind.discrete_gust.amplitude": Variable("m/s", 0.0, 200.0),
    "wind.discrete_gust.gradient_distance": Variable("m", 0.0, 1e5, lo_open=True),
    "wind.discrete_gust.onset": Variable("s", 0.0, 1e5),
    "wind.discrete_gust.azimuth": Variable("rad"),
    "wind.turbulence.severity": Variable(kind="string", choices=tuple(_turb.SEVERITY_POE)),
    "wind.turbulence.intensity_scale": Variable("1", 0.0, 100.0),
}


def _wv(section: str, key: str) -> Variable:
    return WIND_VARIABLES[f"{section}.{key}"]


# ----------------------------------------------------------------------------------------------------------------
# wind models
# ----------------------------------------------------------------------------------------------------------------

@dataclass(frozen=True)
class RandomProfileModel:
    """Synthetic horizontal wind profile with a jet-stream shape, veer and correlated shear.

    Mean speed: ``W(h) = Ws + (Wp - Ws) sin^2(pi/2 h/hp)`` below the peak altitude hp, ``Wp cos^2(pi/2 (h - hp) /
    (htop - hp))`` above, zero above htop (the thesis' winds vanish above 66,000 ft). Direction: blowing from
    ``direction_from + veer * h``. Shear/gustiness: independent exponentially correlated (first-order Gauss-Markov
    in altitude) perturbations of north and east with standard deviation ``perturbation_sigma`` and correlation
    length ``perturbation_length``, so the wind difference over dh has standard deviation
    ``sigma sqrt(2 (1 - exp(-dh/L)))`` per component; the perturbation is multiplied by ``W(h)/Wp`` so it vanishes
    where the mean wind does.
    """

    peak_speed: Distribution
    peak_altitude: Distribution
    surface_speed: Distribution
    direction_from: Distribution
    veer: Distribution
    perturbation_sigma: Distribution
    perturbation_length_m: float
    top_altitude_m: float
    altitude_step_m: float

    @property
    def alt_m(self) -> np.ndarray:
        n = int(math.ceil(self.top_altitude_m / self.altitude_step_m - 1e-9))
        return np.linspace(0.0, self.top_altitude_m, n + 1)   # the top is a grid point (wind zero there)

    def mean_speed(self, h, ws, wp, hp):
        h = np.asarray(h, float)
        up = ws + (wp - ws) * np.sin(0.5 * np.pi * np.clip(h / hp, 0, 1)) ** 2
        dn = wp * np.cos(0.5 * np.pi * np.clip((h - hp) / (self.top_altitude_m - hp), 0, 1)) ** 2
        return np.where(h <= hp, up, np.where(h <= self.top_altitude_m, dn, 0.0))


@dataclass(frozen=True)
class DiscreteGustModel:
    occurs: Distribution
    amplitude: Distribution
    gradient_distance: Distribution
    onset: Distribution
    azimuth: Distribution


@dataclass(frozen=True)
class TurbulenceModel:
    severity: Distribution
    intensity_scale: Distribution
    above_table: str


NOMINAL_PATH = {"t": Variable("s", 0.0, 1e5), "altitude": Variable("m", -1e3, 1e6),
                "airspeed": Variable("m/s", 0.0, 2e4), "flight_path_angle": Variable("rad", -math.pi / 2, math.pi / 2),
                "heading": Variable("rad", -2 * math.pi, 2 * math.pi)}


def _nominal_path(name: str, tab: dict) -> dict:
    _check_keys(name, tab, set(NOMINAL_PATH))
    if "t" not in tab:
        raise InputError(f"{name}.t", None, "a nominal time array {values = [...], unit = \"s\"}", problem="is missing")
    out = {}
    for key, var in NOMINAL_PATH.items():
        if key not in tab:
            raise InputError(f"{name}.{key}", None, "a value or an array the length of t", problem="is missing")
        v = tab[key]
        if isinstance(v, dict) and "values" in v:
            arr = _constant_array(f"{name}.{key}", v, var.si_unit)
        elif key == "t":
            raise InputError(f"{name}.t", v, "a nominal time array {values = [...], unit = \"s\"}")
        else:
            arr = np.full(out["t"].size, float(_const(name, tab, key, var=var)))
        if key == "t" and np.any(np.diff(arr) <= 0):
            raise InputError(f"{name}.t", arr.tolist(), "strictly increasing times")
        if key != "t" and arr.size != out["t"].size:
            raise InputError(f"{name}.{key}", f"{arr.size} values", f"{out['t'].size} values (one per time in t)")
        lo_bad = arr < var.lo
        if np.any(lo_bad | (arr > var.hi)):
            i = int(np.argmax(lo_bad | (arr > var.hi)))
            raise InputError(f"{name}.{key}.values[{i}]", float(v["values"][i]) if "values" in v else v,
                             f"[{var.lo:g}, {var.hi:g}] {var.si_unit}")
        out[key] = arr
    return out


@dataclass(frozen=True)
class DispersionSpec:
    """A validated dispersion specification (see the module docstring). Build with ``load_spec``/``from_dict``."""

    name: str
    variables: dict                       # dotted name -> Distribution (vehicle, sensors, initial, ...)
    profile_model: str                    # 'design_scaled' | 'random' | 'none'
    design_profile: str | None
    profile_scale: Distribution | None
    random_profile: RandomProfileModel | None
    gust: DiscreteGustModel | None
    turbulence: TurbulenceModel | None
    nominal_path: dict | None             # t, altitude [m], airspeed [m/s], flight_path_angle, heading [rad]
    time_step_s: float
    duration_s: float
    raw: dict = field(repr=False, default_factory=dict)
    source: str = ""
    monthly_vector: object = None          # flightsim.wind_stats.MonthlyVectorWindModel (model 'monthly_vector')
    month: Distribution | None = None      # its lift-off month

    # -- construction ----------------------------------------------------------------------------------------
    @classmethod
    def from_dict(cls, d: dict, source: str = "<dict>") -> "DispersionSpec":
        raw = copy.deepcopy(d)
        if not isinstance(d, dict):
            raise InputError(source, type(d).__name__, "a table of sections")
        meta = d.get("meta", {})
        _check_keys("meta", meta, {"name", "description"})
        for k in ("name", "description"):
            if k in meta and not isinstance(meta[k], str):
                raise InputError(f"meta.{k}", meta[k], "a string")
        variables: dict[str, Distribution] = {}
        for sec, tree in d.items():
            if sec in ("meta", "wind"):
                continue
            if not isinstance(tree, dict):
                raise InputError(sec, tree, "a section (table) of random variables")
            _walk(sec, tree, variables)
        w = d.get("wind", {})
        _check_keys("wind", w, {"time_step", "duration", "profile", "random_profile", "monthly_vector", "discrete_gust",
                                "turbulence", "nominal_path"})
        dt = float(_const("wind", w, "time_step", 0.05, _wv("wind", "time_step")))
        dur = float(_const("wind", w, "duration", 200.0, _wv("wind", "duration")))
        if not dt < dur:
            raise InputError("wind.duration", dur, f"> time_step = {dt} s")
        if dur / dt > 1e6:
            raise InputError("wind.time_step", dt, f">= duration / 1e6 = {dur / 1e6:g} s (at most 1e6 samples)")
        prof = w.get("profile", {"model": "none"})
        _check_keys("wind.profile", prof, {"model", "design", "scale"})
        model = prof.get("model", "none")
        models = ("design_scaled", "random", "monthly_vector", "none")
        if model not in models:
            near = closest(model, models) if isinstance(model, str) else None
            raise InputError("wind.profile.model", model, "'design_scaled', 'random', 'monthly_vector' or 'none'",
                             f"did you mean '{near}'?" if near else "")
        design = scale = rp = None
        if model == "design_scaled":
            design = prof.get("design")
            if not isinstance(design, str) or not design:
                raise InputError("wind.profile.design", design, "the name of a design wind profile, e.g. 'van69'")
            scale = _rv("wind.profile", prof, "scale", 1.0, _wv("wind.profile", "scale"))
        else:
            for k in ("design", "scale"):
                if k in prof:
                    raise InputError(f"wind.profile.{k}", prof[k], "only with model = 'design_scaled'")
        if model == "random" and "random_profile" not in w:
            raise InputError("wind.random_profile", None, "a [wind.random_profile] section when model = 'random'",
                             problem="is missing")
        if "random_profile" in w:
            t = w["random_profile"]
            n = "wind.random_profile"
            _check_keys(n, t, {"peak_speed", "peak_altitude", "surface_speed", "direction_from", "veer",
                               "perturbation_sigma", "perturbation_length", "top_altitude", "altitude_step"})
            rp = RandomProfileModel(
                _rv(n, t, "peak_speed", None, _wv(n, "peak_speed")),
                _rv(n, t, "peak_altitude", None, _wv(n, "peak_altitude")),
                _rv(n, t, "surface_speed", 0.0, _wv(n, "surface_speed")),
                _rv(n, t, "direction_from", 0.0, _wv(n, "direction_from")), _rv(n, t, "veer", 0.0, _wv(n, "veer")),
                _rv(n, t, "perturbation_sigma", 0.0, _wv(n, "perturbation_sigma")),
                float(_const(n, t, "perturbation_length", 1000.0, _wv(n, "perturbation_length"))),
                float(_const(n, t, "top_altitude", 66000 * FT, _wv(n, "top_altitude"))),
                float(_const(n, t, "altitude_step", 100.0, _wv(n, "altitude_step"))))
            if not (0 < rp.altitude_step_m < rp.top_altitude_m and rp.perturbation_length_m > 0):
                raise InputError(f"{n}.altitude_step", rp.altitude_step_m, f"(0, top_altitude = {rp.top_altitude_m} m)")
            if rp.top_altitude_m / rp.altitude_step_m > 1e6:
                raise InputError(f"{n}.altitude_step", rp.altitude_step_m, "at least top_altitude / 1e6")
            hi_peak = support(rp.peak_altitude)[1]
            if hi_peak >= rp.top_altitude_m:
                raise InputError(f"{n}.peak_altitude", f"up to {hi_peak:g} m",
                                 f"below top_altitude = {rp.top_altitude_m:g} m")
        if model == "monthly_vector" and "monthly_vector" not in w:
            raise InputError("wind.monthly_vector", None, "a [wind.monthly_vector] section when model = "
                             "'monthly_vector'", problem="is missing")
        mv = month = None
        if "monthly_vector" in w:
            mv, month = _monthly_vector("wind.monthly_vector", w["monthly_vector"])
        path = None
        if "nominal_path" in w:
            path = _nominal_path("wind.nominal_path", w["nominal_path"])
        elif "discrete_gust" in w or "turbulence" in w:
            raise InputError("wind.nominal_path", None, "a nominal path (t, altitude, airspeed, flight_path_angle, "
                             "heading) for the gust and turbulence time series", problem="is missing")
        gust = None
        if "discrete_gust" in w:
            t = w["discrete_gust"]
            n = "wind.discrete_gust"
            _check_keys(n, t, {"occurs", "amplitude", "gradient_distance", "onset", "azimuth"})
            gust = DiscreteGustModel(_rv(n, t, "occurs", 1.0, _wv(n, "occurs")),
                                     _rv(n, t, "amplitude", None, _wv(n, "amplitude")),
                                     _rv(n, t, "gradient_distance", None, _wv(n, "gradient_distance")),
                                     _rv(n, t, "onset", None, _wv(n, "onset")),
                                     _rv(n, t, "azimuth", 0.0, _wv(n, "azimuth")))
        turb = None
        if "turbulence" in w:
            t = w["turbulence"]
            n = "wind.turbulence"
            _check_keys(n, t, {"model", "severity", "intensity_scale", "above_table"})
            if t.get("model", "dryden") != "dryden":
                raise InputError(f"{n}.model", t.get("model"), "'dryden'")
            sev = _rv(n, t, "severity", None, _wv(n, "severity")) if "severity" in t else \
                Distribution(f"{n}.severity", "constant", {"value": "moderate"})
            above = t.get("above_table", "zero")
            if above not in ("zero", "error"):
                raise InputError(f"{n}.above_table", above, "'zero' or 'error'")
            turb = TurbulenceModel(sev, _rv(n, t, "intensity_scale", 1.0, _wv(n, "intensity_scale")), above)
        return cls(meta.get("name", Path(source).stem), variables, model, design, scale, rp, gust, turb, path,
                   float(dt), float(dur), raw, str(source), monthly_vector=mv, month=month)

    def check_variables(self, accepted: dict[str, Variable]) -> None:
        """Refuse a variable of the free sections (``vehicle``, ``sensors``, ``initial``, ...) that the flight
        function does not know (the closest known name is given: a misspelt ``[vehicle.engines.cor]`` would
        otherwise leave the core engines undispersed), and check each known one's unit, range and size.
        ``accepted``: dotted name -> :class:`Variable` (e.g. ``runs.wiring.mc_ascent.dispersion_variables(vehicle)``)."""
        for name, dist in self.variables.items():
            if name not in accepted:
                raise unknown_key("", name, "a random variable", accepted, "dispersed variable")
            accepted[name].check(name, dist)

    # -- identity --------------------------------------------------------------------------------------------
    def digest(self) -> str:
        """SHA-256 of the canonical JSON of the specification (used to refuse resuming with another spec)."""
        return hashlib.sha256(json.dumps(self.raw, sort_keys=True, default=str).encode()).hexdigest()

    @property
    def gust_t_s(self) -> np.ndarray:
        n = int(round(self.duration_s / self.time_step_s))
        return np.arange(n + 1) * self.time_step_s

    def all_variables(self) -> dict[str, Distribution]:
        """Every random variable the draws contain, dotted name -> Distribution (SI)."""
        out = dict(self.variables)
        if self.profile_scale is not None:
            out["wind.profile.scale"] = self.profile_scale
        rp = self.random_profile if self.profile_model == "random" else None
        for model, prefix in ((rp, "wind.random_profile"), (self.gust, "wind.discrete_gust")):
            if model is not None:
                for k, v in vars(model).items():
                    if isinstance(v, Distribution):
                        out[f"{prefix}.{k}"] = v
        if self.turbulence is not None:
            out["wind.turbulence.severity"] = self.turbulence.severity
            out["wind.turbulence.intensity_scale"] = self.turbulence.intensity_scale
        return out

    def units(self) -> dict[str, str]:
        """Dotted name -> SI unit of every drawn scalar (for labels)."""
        u = {k: d.si_unit for k, d in self.all_variables().items()}
        u.update({"wind.profile.peak_speed_m_s": "m/s", "wind.profile.max_shear_1km_s": "1/s"})
        return u

    # -- drawing ---------------------------------------------------------------------------------------------
    @staticmethod
    def generator(seed: int, run_index: int) -> np.random.Generator:
        """The generator of run ``run_index``: child ``run_index`` of ``SeedSequence(seed)``."""
        return np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(int(run_index),)))

    def draw(self, run_index: int, seed: int) -> dict:
        """The draws of one run (identical to its entry in any ``draw_batch`` containing it)."""
        return self.draw_batch([run_index], seed)[0]

    def draw_batch(self, run_indices, seed: int) -> list[dict]:
        """Draws of several runs, each from its own generator; the gust series are generated together."""
        idx = [int(i) for i in run_indices]
        out, prof_noise = [], []
        tg = self.gust_t_s
        K = tg.size
        # each run's turbulence noise is drawn from its generator straight into its slice of the batch's array
        # (the same numbers as a new array per run, without stacking them)
        turb_noise = np.empty((len(idx), *_turb.noise_shape(K))) if self.turbulence is not None else None
        for j, i in enumerate(idx):
            rng = self.generator(seed, i)
            d: dict[str, Any] = {"run": i}
            for name, dist in self.variables.items():
                d[name] = dist.sample(rng)
            d["wind.profile.model"] = self.profile_model
            if self.profile_model == "design_scaled":
                d["wind.profile.design"] = self.design_profile
                d["wind.profile.scale"] = self.profile_scale.sample(rng)
            rp = self.random_profile
            if rp is not None and self.profile_model == "random":
                for k, v in vars(rp).items():
                    if isinstance(v, Distribution):
                        d[f"wind.random_profile.{k}"] = v.sample(rng)
                prof_noise.append(rng.standard_normal((2, rp.alt_m.size)))
            mv = self.monthly_vector
            if mv is not None and self.profile_model == "monthly_vector":
                m = float(self.month.sample(rng))
                h, north, east = mv.profile(m, rng.standard_normal((2, mv.n_modes)))
                d["wind.monthly_vector.month"] = m
                _store_profile(d, h, north, east)
            g = self.gust
            if g is not None:
                for k, v in vars(g).items():
                    if isinstance(v, Distribution):
                        d[f"wind.discrete_gust.{k}"] = v.sample(rng)
            tb = self.turbulence
            if tb is not None:
                d["wind.turbulence.severity"] = tb.severity.sample(rng)
                d["wind.turbulence.intensity_scale"] = tb.intensity_scale.sample(rng)
                rng.standard_normal(out=turb_noise[j])
            d["sensors.noise_seed"] = int(rng.integers(0, 2**63 - 1))
            out.append(d)
        if self.random_profile is not None and self.profile_model == "random":
            self._profiles(out, np.stack(prof_noise))
        # the batch's gusts: zero, plus the turbulence (written in place: 0.0 + its values), plus the discrete
        # gusts (added in place to the runs that have one); run j's series is the view gust[j]
        gust = np.empty((len(idx), K, 3))
        if self.turbulence is not None:
            self._turbulence(out, turb_noise, tg, gust)
        else:
            gust[...] = 0.0
        if self.gust is not None:
            self._discrete_gusts(out, tg, gust)
        for j, d in enumerate(out):
            d["wind.gust.t_s"] = tg
            d["wind.gust.ned_m_s"] = gust[j]
        return out

    def nominal(self) -> dict:
        """A draw with every random variable at its mean (choices: the most likely value); no gusts."""
        d: dict[str, Any] = {"run": -1}
        for name, dist in self.all_variables().items():
            if dist.kind == "choice":
                v = dist.params["values"][int(np.argmax(dist.params["weights"]))]
            elif dist.kind == "constant":
                v = dist.params["value"]
            else:
                v = dist.mean_var()[0]
            d[name] = v if dist.size is None else np.full(dist.size, v)
        d["wind.profile.model"] = self.profile_model
        if self.profile_model == "design_scaled":
            d["wind.profile.design"] = self.design_profile
        d["wind.gust.t_s"] = self.gust_t_s
        d["wind.gust.ned_m_s"] = np.zeros((self.gust_t_s.size, 3))
        return d

    # -- wind generation (vectorised over the batch, element by element) ---------------------------------------
    def _profiles(self, draws: list[dict], noise: np.ndarray):
        rp = self.random_profile
        h = rp.alt_m
        beta = np.diff(h) / rp.perturbation_length_m
        N = len(draws)
        pn = _turb.unit_first_order_series(noise[:, 0, :], beta)
        pe = _turb.unit_first_order_series(noise[:, 1, :], beta)
        for j, d in enumerate(draws):
            p = "wind.random_profile."
            wp = max(float(d[p + "peak_speed"]), 0.0)
            hp = float(np.clip(d[p + "peak_altitude"], rp.altitude_step_m, rp.top_altitude_m - rp.altitude_step_m))
            ws = max(float(d[p + "surface_speed"]), 0.0)
            W = rp.mean_speed(h, ws, wp, hp)
            env = W / wp if wp > 0 else np.zeros_like(W)
            frm = d[p + "direction_from"] + d[p + "veer"] * h
            sig = d[p + "perturbation_sigma"]
            north = -W * np.cos(frm) + sig * env * pn[j]
            east = -W * np.sin(frm) + sig * env * pe[j]
            _store_profile(d, h, north, east)
        return N

    def _turbulence(self, draws: list[dict], noise: np.ndarray, tg: np.ndarray, out=None) -> np.ndarray:
        tb = self.turbulence
        p = self.nominal_path
        h = np.interp(tg, p["t"], p["altitude"])
        V = np.interp(tg, p["t"], p["airspeed"])
        gam = np.interp(tg, p["t"], p["flight_path_angle"])
        chi = np.interp(tg, p["t"], p["heading"])
        sev = np.array([d["wind.turbulence.severity"] for d in draws], dtype=object)
        scale = np.array([d["wind.turbulence.intensity_scale"] for d in draws], float)
        return _turb.dryden_series(noise, tg, h, V, gam, chi, sev, scale, tb.above_table, out=out)

    def _discrete_gusts(self, draws: list[dict], tg: np.ndarray, out=None) -> np.ndarray:
        """The runs' discrete gusts (1-cosine in path length, horizontal) added to out (N, K, 3) in place (a
        new zeroed array if None); returns out."""
        if out is None:
            out = np.zeros((len(draws), tg.size, 3))
        path = self.nominal_path
        # path length travelled along the nominal path, at its airspeed (floored at 1 m/s on the pad): one series
        # for the batch, each run's gust measured from its onset on it
        V = np.maximum(np.interp(tg, path["t"], path["airspeed"]), 1.0)
        s0 = np.concatenate([[0.0], np.cumsum(0.5 * (V[1:] + V[:-1]) * np.diff(tg))])
        for j, d in enumerate(draws):
            p = "wind.discrete_gust."
            if not bool(d[p + "occurs"]):
                continue
            t0 = float(d[p + "onset"])
            H = float(d[p + "gradient_distance"])
            s = s0 - np.interp(t0, tg, s0)
            shape = np.where((s >= 0) & (s <= 2 * H), 0.5 * (1 - np.cos(np.pi * s / H)), 0.0)
            A = float(d[p + "amplitude"])
            az = float(d[p + "azimuth"])
            out[j, :, 0] += A * shape * math.cos(az)
            out[j, :, 1] += A * shape * math.sin(az)
        return out


def _store_profile(d: dict, h, north, east) -> None:
    """A drawn profile into the run's draw: the arrays and its peak speed and largest 1-km shear."""
    d["wind.profile.alt_m"] = h
    d["wind.profile.north_m_s"] = north
    d["wind.profile.east_m_s"] = east
    d["wind.profile.peak_speed_m_s"] = float(np.max(np.hypot(north, east)))
    dz = h[1] - h[0]
    k = max(1, int(round(1000.0 / dz)))
    dv = np.hypot(north[k:] - north[:-k], east[k:] - east[:-k])
    d["wind.profile.max_shear_1km_s"] = float(np.max(dv) / (k * dz)) if dv.size else 0.0


def _monthly_vector(n: str, t: dict):
    """[wind.monthly_vector] -> (MonthlyVectorWindModel, month Distribution)."""
    from .wind_stats import MonthlyVectorWindModel
    arrays = ("altitude", "mean_east", "mean_east_annual_amplitude", "mean_north", "mean_north_annual_amplitude",
              "sigma", "sigma_annual_amplitude")
    _check_keys(n, t, set(arrays) | {"peak_month", "correlation_length", "variance_kept", "altitude_step",
                                     "top_altitude", "month", "source"})
    units = {"altitude": "m"}
    a = {}
    for k in arrays:
        if k not in t:
            raise InputError(f"{n}.{k}", None, "a table {values = [...], unit = \"...\"}", problem="is missing")
        a[k] = _constant_array(f"{n}.{k}", t[k], units.get(k, "m/s"))
    mv = MonthlyVectorWindModel(
        a["altitude"], a["mean_east"], a["mean_east_annual_amplitude"], a["mean_north"],
        a["mean_north_annual_amplitude"], a["sigma"], a["sigma_annual_amplitude"],
        peak_month=float(_const(n, t, "peak_month", 1.0, _wv(n, "peak_month"))),
        correlation_length_m=float(_const(n, t, "correlation_length", 2500.0, _wv(n, "correlation_length"))),
        variance_kept=float(_const(n, t, "variance_kept", 0.999, _wv(n, "variance_kept"))),
        altitude_step_m=float(_const(n, t, "altitude_step", 100.0, _wv(n, "altitude_step"))),
        top_altitude_m=float(_const(n, t, "top_altitude", 66000 * FT, _wv(n, "top_altitude"))))
    month = _rv(n, t, "month", 0.0, _wv(n, "month"))
    return mv, month


def load_spec(path: str | Path) -> DispersionSpec:
    """Read and validate a dispersion specification TOML file (raises InputError naming the bad field)."""
    if not isinstance(path, (str, os.PathLike)):
        raise InputError("dispersion file", path, "a path (str or os.PathLike) to a TOML file")
    p = Path(path)
    try:
        with p.open("rb") as fh:
            d = tomllib.load(fh)
    except FileNotFoundError:
        raise InputError("dispersion file", str(p), "an existing TOML file", problem="does not exist") from None
    except IsADirectoryError:
        raise InputError("dispersion file", str(p), "a TOML file, not a directory", problem="is a directory") from None
    except OSError as e:
        raise InputError("dispersion file", str(p), f"a readable TOML file ({e.strerror})",
                         problem="is unreadable") from None
    except UnicodeDecodeError:
        raise InputError("dispersion file", str(p), "a UTF-8 TOML file", problem="is not text") from None
    except tomllib.TOMLDecodeError as e:
        raise InputError(f"dispersion file {p}", "not valid TOML", f"TOML syntax ({e})", problem="is") from None
    return DispersionSpec.from_dict(d, str(p))


def flat_scalars(draw: dict, max_vector: int = 6) -> dict:
    """The scalar part of a draw for tables: numbers/strings/bools, short vectors as name[k]; arrays skipped."""
    out = {}
    for k, v in draw.items():
        if isinstance(v, (bool, np.bool_)):
            out[k] = bool(v)
        elif isinstance(v, (int, np.integer)):
            out[k] = int(v)
        elif isinstance(v, (float, np.floating)):
            out[k] = float(v)
        elif isinstance(v, str):
            out[k] = v
        elif isinstance(v, np.ndarray) and v.ndim == 1 and v.size <= max_vector:
            for i, x in enumerate(v.tolist()):
                out[f"{k}[{i}]"] = x
    return out
