"""Statistics of a Monte Carlo study: pure functions on arrays (no I/O).

* ``summarize(x)``: count, mean, standard deviation (ddof = 1), min/max, percentiles 1, 5, 50, 95, 99, the
  mean +- 3 sigma, the empirical 0.135 % / 99.865 % points (the two-sided 3-sigma coverage of a normal), and
  non-parametric one-sided tolerance bounds from order statistics (default 99 % coverage at 90 % confidence).
* ``clopper_pearson(k, n, conf)``: exact binomial confidence interval on a probability (e.g. of success);
  ``lower_bound_success(k, n, conf)`` its one-sided lower bound. With zero failures (k = n) the lower bound is
  the "success-run" result ``(1 - conf)^(1/n)`` (299 successes in 299 runs show 99 % at 95 % confidence).
* ``order_statistic_rank(n, p, conf)``: the rank r such that the r-th smallest of n samples exceeds the
  p-quantile with probability >= conf: the smallest r with ``BinomCDF(r - 1; n, p) >= conf`` (Wilks 1941). With
  r = n (the maximum) this needs ``1 - p^n >= conf`` (230 runs for 99/90, 299 for 99/95).
"""

from __future__ import annotations

import math

import numpy as np

PERCENTILES = (1, 5, 50, 95, 99)


def preload() -> None:
    """Import what the study's statistics need (scipy.special: 0.05 s once scipy.linalg is loaded), so that a
    study can do it while its workers fly instead of after the last run (``flightsim.study.Study``). The beta
    quantiles and the binomial CDF below are scipy.special's ``betaincinv`` and ``bdtr``: the same numbers as
    scipy.stats' ``beta.ppf`` and ``binom.cdf`` (equal to the last bit with scipy 1.17; tests/test_montecarlo.py
    holds them within 1e-12 and the ranks equal, across scipy versions) without importing
    scipy.stats (0.8 s, most of it building its distributions' docstrings). The per-run table is written without
    pandas (``engine.write_table_csv``)."""
    from scipy import special  # noqa: F401


def _beta_ppf(q: float, a: float, b: float) -> float:
    """The q-quantile of the Beta(a, b) distribution (scipy.special.betaincinv: the inverse of the regularised
    incomplete beta function, which scipy.stats' ``beta.ppf`` calls)."""
    from scipy import special

    return float(special.betaincinv(a, b, q))


def clopper_pearson(k: int, n: int, conf: float = 0.95) -> tuple[float, float]:
    """Exact two-sided (central) confidence interval on a binomial probability with k successes in n trials."""
    if n <= 0:
        return (0.0, 1.0)
    a = 1.0 - conf
    lo = 0.0 if k == 0 else _beta_ppf(a / 2, k, n - k + 1)
    hi = 1.0 if k == n else _beta_ppf(1 - a / 2, k + 1, n - k)
    return lo, hi


def lower_bound_success(k: int, n: int, conf: float = 0.95) -> float:
    """One-sided Clopper-Pearson lower bound on the success probability (k successes in n runs)."""
    if n <= 0 or k == 0:
        return 0.0
    return _beta_ppf(1 - conf, k, n - k + 1)


def success_run_bound(n: int, conf: float = 0.95) -> float:
    """Reliability demonstrated at confidence ``conf`` by n successes and no failure: (1 - conf)^(1/n)."""
    return (1.0 - conf) ** (1.0 / n) if n > 0 else 0.0


def order_statistic_rank(n: int, p: float, conf: float) -> int | None:
    """Smallest 1-based rank r with P(X_(r) >= x_p) >= conf, or None if n is too small."""
    from scipy import special

    if n <= 0:
        return None
    r = np.arange(1, n + 1)
    cdf = special.bdtr(r - 1, n, p)          # the binomial CDF (scipy.stats' binom.cdf)
    ok = np.flatnonzero(cdf >= conf)
    return int(r[ok[0]]) if ok.size else None


def tolerance_bounds(x: np.ndarray, coverage: float = 0.99, conf: float = 0.90) -> tuple[float | None, float | None]:
    """Non-parametric one-sided (lower, upper) tolerance bounds: with confidence ``conf`` at least ``coverage``
    of the population lies above the lower bound (resp. below the upper bound). None when n is too small."""
    xs = np.sort(np.asarray(x, float))
    n = xs.size
    r = order_statistic_rank(n, coverage, conf)
    if r is None:
        return None, None
    return float(xs[n - r]), float(xs[r - 1])


def summarize(x, coverage: float = 0.99, conf: float = 0.90) -> dict:
    """Summary of one metric over the successful runs (NaNs refused upstream)."""
    v = np.asarray(x, float)
    v = v[np.isfinite(v)]
    n = int(v.size)
    if n == 0:
        return {"n": 0}
    mean = float(np.mean(v))
    std = float(np.std(v, ddof=1)) if n > 1 else 0.0
    out = {"n": n, "mean": mean, "std": std, "min": float(np.min(v)), "max": float(np.max(v))}
    for p in PERCENTILES:
        out[f"p{p}"] = float(np.percentile(v, p))
    out["mean_minus_3sigma"] = mean - 3 * std
    out["mean_plus_3sigma"] = mean + 3 * std
    out["p0.135"] = float(np.percentile(v, 0.135))
    out["p99.865"] = float(np.percentile(v, 99.865))
    lo, hi = tolerance_bounds(v, coverage, conf)
    tag = f"{coverage * 100:g}/{conf * 100:g}"
    out[f"tolerance_lower_{tag}"] = lo
    out[f"tolerance_upper_{tag}"] = hi
    return out


def success_summary(k: int, n: int, conf: float = 0.95) -> dict:
    """Probability of success with its exact confidence statements."""
    lo, hi = clopper_pearson(k, n, conf)
    return {
        "successes": int(k), "runs": int(n),
        "p_hat": (k / n) if n else math.nan,
        "confidence": conf,
        "clopper_pearson_two_sided": [lo, hi],
        "lower_bound_one_sided": lower_bound_success(k, n, conf),
        "success_run_bound_if_no_failure": success_run_bound(n, conf) if k == n else None,
        "method": ("Clopper-Pearson exact binomial interval (beta quantiles); the one-sided lower bound "
                   "equals the success-run bound (1 - C)^(1/n) when no run failed"),
    }


# ------------------------------------------------------------------------------------------------------------
# outcome of each run: success, or the class of the first cause of failure
# ------------------------------------------------------------------------------------------------------------
FAILURE_CLASSES = {
    "ground impact": "the vehicle came down through the ground (the trajectory's altitude fell below 0)",
    "loss of control": "an angular rate or the attitude error left its bounds (mission file [outcome])",
    "structural load exceeded": "Q-alpha above the vehicle file's structural capability ([structure])",
    "propellant depletion short of target": "the orbiting stage ran dry before the guidance reached its target",
    "suborbital": "the final orbit's perigee is below the mission's suborbital perigee altitude",
    "orbit outside tolerance": "an orbit, but outside the mission's insertion tolerance bands",
    "numerical": "the simulation failed: non-finite state, exception, timeout, lost worker, no cutoff",
}
"""The documented failure classes (a flight function names the first cause in time at the start of the
reason: ``"<class> at t = 123.4 s: detail"``); anything else a study records as failed (an exception, a timeout,
a lost worker, a non-finite metric) is 'numerical'."""


def failure_class(record: dict) -> str:
    """'' for a successful run (status ok), else the failure class (``FAILURE_CLASSES``) of its reason."""
    if record.get("status") == "ok":
        return ""
    reason = str(record.get("reason") or "")
    for c in FAILURE_CLASSES:
        if reason.startswith(c):
            return c
    return "numerical"


def outcome_summary(records, conf_lower: float = 0.90) -> dict:
    """``success`` {count, runs, probability, lower_90 (one-sided Clopper-Pearson lower bound at conf_lower),
    interval_95} and ``failure_classes`` {class: count} (every documented class, zeros included)."""
    recs = list(records)
    n = len(recs)
    cls = [failure_class(r) for r in recs]
    k = sum(1 for c in cls if c == "")
    counts = {c: 0 for c in FAILURE_CLASSES}
    for c in cls:
        if c:
            counts[c] += 1
    tag = f"lower_{conf_lower * 100:g}"
    return {"success": {"count": int(k), "runs": int(n), "probability": (k / n) if n else math.nan,
                        tag: lower_bound_success(k, n, conf_lower), "interval_95": list(clopper_pearson(k, n, 0.95)),
                        "definition": "orbit inside the mission's insertion tolerance bands and structure intact"},
            "failure_classes": counts}


def reserve_for_probability(margin, probabilities=(0.90, 0.99, 0.997)) -> dict:
    """Propellant reserve a success probability needs, from each run's propellant margin [kg] (left at cutoff,
    or negative: what a run that ran dry lacked). For probability P the margin's (1 - P) quantile q: the vehicle
    needs ``extra_kg = max(0, -q)`` more propellant for P of the runs not to run dry, and the flight performance
    reserve above the median run's needs is ``median - q`` (what the median flight must still have at cutoff)."""
    m = np.asarray(margin, float)
    m = m[np.isfinite(m)]
    if m.size == 0:
        return {"n": 0}
    med = float(np.median(m))
    out = {"n": int(m.size), "median_margin_kg": med, "runs_short_of_propellant": int(np.sum(m < 0))}
    for p in probabilities:
        q = float(np.quantile(m, 1.0 - p))
        out[f"P{p:g}"] = {"margin_quantile_kg": q, "extra_propellant_kg": max(0.0, -q),
                          "reserve_above_median_kg": med - q}
    return out


def exceedance_summary(x, limits: dict) -> dict:
    """Distribution of a peak quantity (percentiles) and the fraction of runs above each named limit."""
    v = np.asarray(x, float)
    v = v[np.isfinite(v)]
    if v.size == 0:
        return {"n": 0}
    out = {"n": int(v.size), **{f"p{p}": float(np.percentile(v, p)) for p in (50, 90, 99)}, "max": float(v.max())}
    for name, lim in limits.items():
        out[f"fraction_above_{name}"] = float(np.mean(v > lim))
        out[f"{name}"] = float(lim)
    return out
