"""The flight performance reserve sized from a Monte Carlo study's propellant statistics (issue 17.1).

    flightsim montecarlo --runs 2000 --workers 2 --out out/mc2k          # the default study
    flightsim montecarlo --size-reserve --out out/mc2k                   # the reserve its statistics ask for

As launch-vehicle performance is booked, the payload a mission flies is the vehicle's capability net of a reserve
held in propellant, sized so that the dispersed flights reach the orbit with a stated probability P (the mission's
``[performance_reserve] success_probability``). The rule, from a study flown with the offload ``m_off``:

1. Propellant margin of every run that has one (``propellant_margin_kg``: left at cutoff, or negative what a run
   that ran dry lacked by the rocket equation). Runs without one (a break-up before cutoff) are left out and
   counted.
2. The margin's ``1 - P`` quantile by the plotting position ``i / (n + 1)`` (``numpy.quantile(...,
   method="weibull")``): the i-th smallest of n margins has expected exceedance probability i / (n + 1), so a
   quantile >= 0 means an expected fraction of dispersed flights short of propellant of at most 1 - P. (For
   P = 0.9995 and n = 2,000 it is the study's worst run: (n + 1)(1 - P) = 1.0005.)
3. The exchange ratio, measured, not assumed: the ``tail_runs`` lowest-margin runs are flown again, the same draws,
   with the payload ``trial_kg`` lighter and the stored profile designed for that vehicle (``AscentMC.design``, as
   every study designs it); each run's ratio ``e_i = (margin' - margin) / trial_kg``. The ratio depends on the
   vehicle and the steering (0.86 kg of margin per kg of payload with the profile held, 0.44 with the default
   shape's profile re-designed for the lighter vehicle, seventh session), which is why it is measured per study.
4. The offload change ``d`` solving ``quantile(m_i + e_i d) = 0`` (each tail run by its own ratio, the others by the
   smallest ratio of the tail; monotone in d, bisection), rounded up to ``round_lb`` pounds. A study with margin
   to spare gives ``d < 0`` (the reserve may shrink), bounded by no offload at all; a study that would need more
   than the whole payload is reported ``reachable: false`` (the payload element less 1 kg recommended). A study
   that would allow a negative offload reports it as ``payload_margin_kg``: how much heavier than the vehicle
   file's payload the vehicle could fly at P (by the same linear ratios, beyond what was flown).
5. Checked: the tail runs flown again at the recommended offload (profile re-designed); the quantile of the
   measured tail margins with the others predicted, and the runs short of propellant.

What the reserve buys is then measured by the study flown with it (``stats.json`` ``margins.performance_reserve``:
the runs short of propellant k of n; the probability of no depletion (n - k) / n and its one-sided 90 % lower
bound, Clopper-Pearson: 99.885 % for 0 of 2,000). ``size_reserve`` writes ``reserve_sizing.json`` into the
study directory and returns its content, with the mission-file lines to paste.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from flightsim.constants import LB

SIZING_FILE = "reserve_sizing.json"


def margin_quantile(margin, P: float) -> float:
    """The propellant margin's ``1 - P`` quantile by the plotting position i / (n + 1) (module docstring, step 2)
    [kg]; NaN margins are left out. Below the smallest plotting position (n + 1 < 1 / (1 - P)) the smallest margin."""
    m = np.sort(np.asarray(margin, float))
    m = m[np.isfinite(m)]
    if not m.size:
        return float("nan")
    return float(np.quantile(m, 1.0 - P, method="weibull"))


def probability_bought(margin, conf: float = 0.90) -> dict:
    """What a study flown with a reserve says it bought: runs short of propellant k of the n runs with a margin,
    the probability of no depletion (n - k) / n and its one-sided lower bound at ``conf`` (Clopper-Pearson)."""
    from flightsim.study.stats import lower_bound_success
    m = np.asarray(margin, float)
    m = m[np.isfinite(m)]
    n, k = int(m.size), int(np.sum(m < 0.0))
    return {"runs": n, "short_of_propellant": k, "probability_no_depletion": (n - k) / n if n else float("nan"),
            f"lower_{round(conf * 100)}": lower_bound_success(n - k, n, conf) if n else float("nan")}


def offload_change(margin, tail_index, tail_ratio, P: float, lo_kg: float, hi_kg: float = 2.0e5) -> float:
    """Step 4: the offload change d [kg] with ``margin_quantile(m + e d, P) = 0``, e the tail runs' own exchange
    ratios (``tail_index`` into ``margin``) and the smallest of them for the other runs; d in [lo_kg, hi_kg]."""
    m = np.asarray(margin, float)
    e = np.full(m.shape, float(np.min(tail_ratio)))
    e[np.asarray(tail_index, int)] = np.asarray(tail_ratio, float)
    if np.min(tail_ratio) <= 0.0:
        from flightsim.errors import InputError
        raise InputError("exchange ratio", float(np.min(tail_ratio)), "> 0 kg of margin per kg of payload",
                         problem="is not positive on the study's tail runs: a lighter payload does not buy propellant")

    def f(d):
        return margin_quantile(m + e * d, P)
    if f(lo_kg) >= 0.0:
        return float(lo_kg)
    if f(hi_kg) < 0.0:
        return float(hi_kg)
    a, b = float(lo_kg), float(hi_kg)
    while b - a > 0.01:
        c = 0.5 * (a + b)
        a, b = (c, b) if f(c) < 0.0 else (a, c)
    return b


def _settings(flight) -> dict:
    """The AscentMC settings of a study's flight function, without its stored profile (which is re-designed)."""
    skip = {"profile_t_s", "profile_pitch_rad", "vehicle", "mission", "faults", "payload_offload_kg"}
    return {f.name: getattr(flight, f.name) for f in dataclasses.fields(flight) if f.name not in skip}


def _fly_at(flight, offload_kg: float, draws, runs):
    """The runs flown again with the payload ``offload_kg`` lighter than the vehicle file's, the profile designed
    for that vehicle: their propellant margins and (status, reason)."""
    from runs.wiring.mc_ascent import AscentMC
    f = AscentMC.design(flight.vehicle, flight.mission, payload_offload_kg=float(offload_kg), **_settings(flight))
    out = f(draws, runs)
    m = np.array([o.get("propellant_margin_kg", np.nan) if isinstance(o, dict) else np.nan for o in out], float)
    st = [(o.get("status", "ok"), o.get("reason", "")) if isinstance(o, dict) else ("failed", repr(o)) for o in out]
    return m, st


def size_reserve(study_dir, probability: float | None = None, tail_runs: int = 40, trial_kg: float = 500.0,
                 round_lb: float = 100.0, check: bool = True) -> dict:
    """Size the flight performance reserve from the study in ``study_dir`` (module docstring); write and return
    ``reserve_sizing.json``. probability: the success probability P (default the mission's); tail_runs: the
    lowest-margin runs re-flown for the exchange ratio; trial_kg: their trial offload increase; round_lb: the
    recommendation rounded up to this many pounds; check: fly the tail at the recommendation."""
    from pathlib import Path

    from flightsim.errors import InputError
    from flightsim.study.store import write_json_atomic
    from runs.wiring.mc_ascent import PerformanceReserve, study_flight
    st, spec, flight = study_flight(study_dir)
    P = PerformanceReserve.load(flight.mission).success_probability if probability is None else float(probability)
    if not (0.0 < P < 1.0):
        raise InputError("success probability", P, "in (0, 1): the mission's [performance_reserve] "
                         "success_probability or --probability")
    recs = sorted(st.records, key=lambda r: r["run"])
    runs = np.array([r["run"] for r in recs], int)
    m0 = np.array([(r.get("metrics") or {}).get("propellant_margin_kg", np.nan) for r in recs], float)
    m0[~np.isfinite(m0)] = np.nan
    have = np.isfinite(m0)
    if have.sum() < 2:
        raise InputError("study", str(study_dir), "a study with propellant margins (finished runs)")
    no_margin = [{"run": int(r["run"]), "status": r.get("status"), "reason": r.get("reason")}
                 for r, h in zip(recs, have) if not h]
    runs, m0 = runs[have], m0[have]
    off0 = flight.payload_offload()
    k = int(min(tail_runs, m0.size))
    tail = np.argsort(m0, kind="stable")[:k]
    tail_runs_ = [int(i) for i in runs[tail]]
    draws = spec.draw_batch(tail_runs_, int(st.meta["seed"]))
    m1, st1 = _fly_at(flight, off0 + trial_kg, draws, tail_runs_)
    ok = np.isfinite(m1)
    if not ok.any():
        raise InputError("--size-runs", k, "tail runs that keep a propellant margin with the trial offload")
    e = (m1 - m0[tail]) / trial_kg
    ok &= np.isfinite(e)
    # the most a payload offload can give: the whole payload element less 1 kg (with_payload_offload's range)
    top = off0 + float(flight._ctx()["b"].vehicle.metadata["performance_reserve"]["payload_kg"]) - 1.0
    d = offload_change(m0, tail[ok], e[ok], P, lo_kg=-off0, hi_kg=top - off0)
    # unbounded below: how much heavier than the vehicle file's payload the study says the vehicle could fly at P
    # (the payload margin; linear in the measured ratios, a prediction beyond what was flown)
    d_free = offload_change(m0, tail[ok], e[ok], P, lo_kg=-off0 - 2.0e5, hi_kg=top - off0)
    rec_lb = math.ceil((off0 + d) / LB / round_lb - 1e-9) * round_lb
    reachable = rec_lb * LB <= top
    if not reachable:
        rec_lb = math.floor(top / LB / round_lb) * round_lb
    rec_kg = rec_lb * LB
    pred = m0.copy()
    ee = np.full(m0.shape, float(np.min(e[ok])))
    ee[tail[ok]] = e[ok]
    pred += ee * (rec_kg - off0)
    out = {
        "study": str(study_dir), "seed": st.meta["seed"], "runs": int(len(recs)), "runs_with_margin": int(m0.size),
        "runs_without_margin": no_margin, "success_probability": P,
        "rule": "margin's 1 - P quantile by the plotting position i/(n+1) >= 0 (runs/wiring/mc_reserve.py)",
        "flown": {"payload_offload_kg": off0, "payload_offload_lb": off0 / LB,
                  "margin_median_kg": float(np.median(m0)), "margin_quantile_kg": margin_quantile(m0, P),
                  "margin_min_kg": float(m0.min()), **probability_bought(m0)},
        "exchange_ratio": {"tail_runs": tail_runs_, "trial_kg": trial_kg, "median": float(np.median(e[ok])),
                           "min": float(np.min(e[ok])), "max": float(np.max(e[ok])),
                           "per_run": {str(i): float(x) for i, x in zip(tail_runs_, e)},
                           "not_ok": [{"run": i, "status": s[0], "reason": s[1]}
                                              for i, s in zip(tail_runs_, st1) if s[0] != "ok"]},
        "offload_change_kg": d,
        "payload_margin_kg": max(0.0, -(off0 + d_free)),
        "recommended": {"payload_offload_lb": rec_lb, "payload_offload_kg": rec_kg, "reachable": reachable,
                        "predicted_margin_quantile_kg": margin_quantile(pred, P),
                        "predicted_margin_min_kg": float(pred.min()), **{f"predicted_{k_}": v for k_, v in
                                                                         probability_bought(pred).items()}},
    }
    if check:
        m2, st2 = _fly_at(flight, rec_kg, draws, tail_runs_)
        chk = pred.copy()
        chk[tail] = m2
        out["check"] = {"payload_offload_kg": rec_kg, "tail_margin_min_kg": float(np.nanmin(m2)),
                        "margin_quantile_kg": margin_quantile(chk, P), "tail_short_of_propellant": int(np.sum(m2 < 0)),
                        "tail_not_ok": [{"run": i, "status": s[0], "reason": s[1]}
                                        for i, s in zip(tail_runs_, st2) if s[0] != "ok"],
                        "tail_margin_kg": {str(i): float(x) for i, x in zip(tail_runs_, m2)}}
    out["mission_file"] = (f'success_probability = [{P:g}, "-"]  # SIZED: flightsim montecarlo --size-reserve '
                           f'(runs/wiring/mc_reserve.py)\npayload_offload = [{rec_lb:.1f}, "lb"]')
    write_json_atomic(Path(study_dir) / SIZING_FILE, out)
    return out
