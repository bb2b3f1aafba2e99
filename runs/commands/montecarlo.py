"""``flightsim montecarlo``: a Monte Carlo dispersion study of the full closed-loop ascent to orbit.

    flightsim montecarlo --runs 1000 --workers 2 --out out/mc
    flightsim montecarlo --runs 5000 --scheduler tcp://10.0.0.5:8786 --out out/mc5k      # an existing Dask cluster
    flightsim montecarlo --runs 1000 --out out/mc --resume                                # complete an interrupted study
    flightsim montecarlo --size-reserve --out out/mc      # the flight performance reserve its propellant statistics ask for

The nominal design run (the stored steering profile) is flown once; then every run's dispersions are drawn from
``--spec`` (default ``vehicles/dispersions/default.toml``) by its own generator (``SeedSequence(seed,
spawn_key=(i,))``) and batches of runs are flown through the batched core (``runs.wiring.mc_ascent.AscentMC``) by the
study engine (``flightsim.study.Study``) on a local process pool (all cores by default) or a Dask cluster.

Writes to ``--out``: ``runs.jsonl`` (each finished run, appended as it finishes), ``runs.csv`` (seed, draws,
metrics, status, reason), ``stats.json``, the per-batch history files and the PNG plots (histograms, Q-alpha
envelope with the limit, altitude-velocity spaghetti, on-orbit mass against the wind scale).
"""

from __future__ import annotations

import json
import math
from pathlib import Path

from flightsim.errors import InputError

DEFAULT_SPEC = Path(__file__).resolve().parents[2] / "vehicles" / "dispersions" / "default.toml"


def add_arguments(p):
    p.add_argument("--runs", type=int, default=1000, help="number of runs (default 1000)")
    p.add_argument("--workers", type=int, default=None,
                   help="local worker processes (default: all cores; 0 = serially in this process)")
    p.add_argument("--scheduler", default=None,
                   help="Dask scheduler address (tcp://host:port), or 'local' for a LocalCluster of --workers "
                        "processes on 127.0.0.1 (default: a local process pool)")
    p.add_argument("--seed", type=int, default=2026, help="study seed (default 2026); run i is reproducible alone")
    p.add_argument("--spec", default=str(DEFAULT_SPEC), help="dispersion specification TOML (default: the A.L.S. "
                   "default, vehicles/dispersions/default.toml)")
    p.add_argument("--batch-size", type=int, default=None,
                   help="runs flown together in one batched simulation (default: runs / (2 x workers), at most 125)")
    p.add_argument("--resume", action="store_true", help="complete the study in --out without repeating its runs")
    p.add_argument("--out", default="out/montecarlo", help="output directory (default out/montecarlo)")
    p.add_argument("--vehicle", default="als", help="vehicle name or path (default als)")
    p.add_argument("--mission", default="als", help="mission name or path (default als)")
    p.add_argument("--dt", type=float, default=0.1,
                   help="RK4 step of the dispersed flights [s] (default 0.1, one step per frame; accuracy checked in "
                        "runs/bench/montecarlo.py --check-dt)")
    p.add_argument("--record-dt", type=float, default=0.1,
                   help="recording interval [s], a multiple of 0.1 (default 0.1: every flight-software frame); "
                        "maxima of Q, Q-alpha, gimbal are taken on this grid (0.5 s underestimates the peak "
                        "Q-alpha by 1.4 %% on average, up to 6 %%, and saves about 9 %% of the time)")
    p.add_argument("--timeout", type=float, default=120.0, help="wall-time budget per run [s] (default 120)")
    p.add_argument("--ideal-imu", action="store_true", help="ignore the IMU errors of the spec (ideal sensors)")
    p.add_argument("--success", choices=("cutoff", "insertion"), default="cutoff",
                   help="success criterion for probability_of_success: 'cutoff' (default: the run's outcome, i.e. "
                        "the orbit inside the mission's insertion tolerance bands with the structure intact) or "
                        "'insertion' (also issue 5's guidance-precision tolerances, applied to the truth)")
    p.add_argument("--refly", type=int, default=None, metavar="RUN",
                   help="re-fly run RUN of the study in --out alone (bit-identical to its record) and write its full "
                        "time histories and ascent plots to --out/refly_RUN")
    p.add_argument("--size-reserve", action="store_true",
                   help="size the flight performance reserve from the propellant margins of the study in --out "
                        "(runs/wiring/mc_reserve.py: the margin's 1 - P quantile >= 0, the exchange ratio measured "
                        "by re-flying its lowest-margin runs with a lighter payload); prints the recommended "
                        "[performance_reserve] payload_offload and writes --out/reserve_sizing.json")
    p.add_argument("--size-runs", type=int, default=40,
                   help="--size-reserve: lowest-margin runs re-flown for the exchange ratio (default 40)")
    p.add_argument("--probability", type=float, default=None,
                   help="--size-reserve: success probability P (default the mission's [performance_reserve] "
                        "success_probability)")
    p.add_argument("--replan", action="store_true",
                   help="fly the study twice with the same seeds, without and with in-flight re-planning (each run "
                        "its own onboard wind estimate and Q-alpha re-plan at --replan-time, thesis 6.2-6.4), into "
                        "--out/without_replan and --out/with_replan; --out/stats.json and mc_replan.png compare them")
    p.add_argument("--replan-time", type=float, nargs="+", default=[60.0],
                   help="re-plan request times [s] (default 60, the thesis')")
    p.add_argument("--relief", default="sideslip", choices=("thesis", "bounded", "sideslip", "bounded+sideslip"),
                   help="load-relief law (runs.wiring.mc_ascent.RELIEF_LAWS; default the flight software's total-angle "
                        "relief, 'thesis' the thesis' pitch relief alone)")
    p.add_argument("--no-plots", action="store_true", help="skip the PNG plots")
    p.add_argument("--quiet", action="store_true", help="no progress bar")


def check_arguments(args) -> None:
    """Every option checked before the nominal design flight (``runs.cli``): InputError naming the option, the
    value and what is accepted. The dispersion file is checked against what the flight function flies, the
    output directory against --resume, the scheduler address by connecting to it."""
    from flightsim.dispersions import load_spec
    from flightsim.study.engine import check_out_dir
    from runs.commands import checks as C
    from runs.wiring.mc_ascent import check_spec
    resize = getattr(args, "size_reserve", False)
    if getattr(args, "refly", None) is not None or resize:   # one study in --out: nothing else is used
        from flightsim.study.store import RunStore
        meta = RunStore(args.out).read_meta() if Path(args.out).is_dir() else None
        opt = "--size-reserve" if resize else "--refly"
        if meta is None:
            raise InputError("--out", args.out, f"the directory of a study (with study.json) for {opt}",
                             problem="holds no study")
        if resize:
            C.integer(args, "size_runs", 1, 10**6)
            if args.probability is not None and not 0.0 < args.probability < 1.0:
                raise InputError("--probability", args.probability, "a success probability in (0, 1)")
            return
        if not 0 <= args.refly < meta["n_runs"]:
            raise InputError("--refly", args.refly, f"a run of the study in {args.out}: 0 .. {meta['n_runs'] - 1}")
        return
    C.integer(args, "runs", 1, 10**7)
    C.integer(args, "workers", 0, 4096)
    C.integer(args, "seed", 0, 2**63 - 1)
    C.integer(args, "batch_size", 1, 10**6)
    C.number(args, "timeout", 0.0, 1e6, lo_open=True, unit="s")
    veh = C.vehicle(args)
    mis = C.mission(args)
    C.number(args, "dt", 0.0, mis.gnc_dt_s, lo_open=True, unit="s")
    C.divides(args, "dt", mis.gnc_dt_s, "the flight-software frame (mission gnc_dt)")
    C.number(args, "record_dt", 0.0, 600.0, lo_open=True, unit="s")
    C.multiple_of(args, "record_dt", mis.gnc_dt_s, "the flight-software frame (mission gnc_dt)")
    C.existing_file(args, "spec")
    try:
        spec = load_spec(args.spec)
    except InputError as e:
        raise InputError(f"--spec {args.spec}: {e.field}", e.value, e.accepted, e.hint, e.problem) from None
    check_spec(spec, veh)
    for t in getattr(args, "replan_time", [60.0]):
        if not (math.isfinite(t) and 0.0 < t < 1000.0):
            raise InputError("--replan-time", t, "request times in (0, 1000) s")
    for d in _study_dirs(args):
        check_out_dir(d, args.resume, args.seed, spec.digest(), args.runs,
                      names={"out_dir": "--out", "resume": "--resume", "seed": "--seed", "spec": "--spec",
                             "n_runs": "--runs"})
    if args.resume:
        _check_resumed_flight(args)
    C.out_dir(args)
    if args.scheduler is not None:
        C.scheduler_address(args.scheduler)


def _study_dirs(args) -> list:
    """The study directories of this call: --out, or its two sub-studies with --replan."""
    if getattr(args, "replan", False):
        return [str(Path(args.out) / "without_replan"), str(Path(args.out) / "with_replan")]
    return [args.out]


def _check_resumed_flight(args) -> None:
    """A resumed study must fly the runs it still lacks as it flew the others: the integration step, the record
    interval and the IMU model stored in its flight.json must equal this call's (else one study would mix runs
    flown two ways)."""
    from runs.wiring.mc_ascent import FLIGHT_FILE
    p = Path(args.out) / FLIGHT_FILE
    if not p.exists():
        return
    try:
        old = json.loads(p.read_text())
    except (OSError, ValueError):
        raise InputError("--out", str(p), f"a readable {FLIGHT_FILE} written by flightsim montecarlo",
                         problem="is") from None
    for opt, attr, new in (("--dt", "dt", args.dt), ("--record-dt", "record_dt", args.record_dt),
                           ("--ideal-imu", "sensors", not args.ideal_imu)):
        if attr in old and old[attr] != new:
            shown = (not new) if opt == "--ideal-imu" else new
            was = (not old[attr]) if opt == "--ideal-imu" else old[attr]
            raise InputError(opt, shown, f"{was!r} (the setting of the study being resumed, {p})", problem="differs")


def default_batch_size(n_runs: int, workers: int) -> int:
    """Large batches amortise the per-frame Python cost of the executive and flight software (about 0.5 ms per
    frame whatever N); two batches per worker keep both cores busy to the end. Capped at 125 for memory (1,000
    runs on 2 workers: peak 1.4 GB at 125, 2.3 GB at 250; runs/bench/montecarlo.py)."""
    return max(1, min(125, math.ceil(n_runs / (2 * max(1, workers)))))


def build_study(args, progress: bool = True, replan: bool | None = None, out_dir=None):
    """The Study and its flight function for these options (replan / out_dir: override --replan / --out)."""
    import os

    from flightsim.dispersions import load_spec
    from flightsim.study import Study
    from runs.wiring.mc_ascent import AscentMC, insertion_success

    spec = load_spec(args.spec)
    rp = bool(getattr(args, "replan", False)) if replan is None else replan
    flight = AscentMC.design(args.vehicle, args.mission, dt=args.dt, record_dt=args.record_dt,
                             sensors=not args.ideal_imu, replan=rp,
                             replan_times_s=tuple(getattr(args, "replan_time", [60.0])),
                             relief=getattr(args, "relief", "sideslip"))
    workers = args.workers if args.workers is not None else (os.cpu_count() or 1)
    bs = args.batch_size or default_batch_size(args.runs, workers)
    study = Study(flight, spec, n_runs=args.runs, seed=args.seed, out_dir=out_dir or args.out, batch_size=bs,
                  workers=args.workers, scheduler=args.scheduler, timeout_s=args.timeout, resume=args.resume,
                  progress=progress, success=insertion_success if args.success == "insertion" else None)
    return study, flight


def _fmt(st: dict, name: str, unit: str, f=1.0, nd=1) -> str:
    s = st["metrics"].get(name)
    if not s or not s.get("n"):
        return f"  {name}: no successful runs"
    return (f"  {name:<28s} mean {s['mean'] / f:,.{nd}f}  sd {s['std'] / f:,.{nd}f}  "
            f"p1 {s['p1'] / f:,.{nd}f}  p99 {s['p99'] / f:,.{nd}f}  max {s['max'] / f:,.{nd}f} {unit}")


def refly_main(args) -> int:
    from runs.wiring.mc_ascent import refly
    doc = refly(args.out, args.refly, plots=not args.no_plots)
    print(f"re-flew run {doc['run']} of {args.out} (seed {doc['seed']}): {doc['status']}"
          + (f" ({doc['reason']})" if doc["reason"] else ""))
    print("  identical to the study's record" if doc["identical"] else
          f"  DIFFERS from the study's record: {json.dumps(doc['differences'])[:400]}")
    print(f"  wrote {doc['out_dir']}: " + ", ".join(doc["files"]))
    return 0 if doc["identical"] else 1


def size_reserve_main(args) -> int:
    from runs.wiring.mc_reserve import SIZING_FILE, size_reserve
    d = size_reserve(args.out, probability=args.probability, tail_runs=args.size_runs)
    f, e, r = d["flown"], d["exchange_ratio"], d["recommended"]
    print(f"flight performance reserve from the study in {args.out} ({d['runs_with_margin']} runs with a propellant "
          f"margin of {d['runs']}; P = {d['success_probability']:g}; rule: {d['rule']})")
    print(f"  flown with {f['payload_offload_lb']:,.0f} lb ({f['payload_offload_kg']:,.0f} kg): margin median "
          f"{f['margin_median_kg']:,.0f} kg, 1 - P quantile {f['margin_quantile_kg']:,.0f} kg, min "
          f"{f['margin_min_kg']:,.0f} kg; {f['short_of_propellant']} short of propellant (no depletion "
          f"{f['probability_no_depletion']:.4%}, 90 % lower bound {f['lower_90']:.4%})")
    print(f"  exchange ratio ({len(e['tail_runs'])} lowest-margin runs re-flown {e['trial_kg']:,.0f} kg lighter, "
          f"profile re-designed): median {e['median']:.3f}, min {e['min']:.3f}, max {e['max']:.3f} kg of margin "
          f"per kg of payload" + (f"; failed at the trial offload: {e['not_ok']}" if e["not_ok"] else ""))
    print(f"  recommended payload_offload {r['payload_offload_lb']:,.0f} lb ({r['payload_offload_kg']:,.0f} kg; "
          f"change {d['offload_change_kg']:+,.0f} kg before rounding): predicted 1 - P quantile "
          f"{r['predicted_margin_quantile_kg']:,.0f} kg, min {r['predicted_margin_min_kg']:,.0f} kg"
          + ("" if r["reachable"] else "; NOT reachable by a payload offload (the whole payload would not do)")
          + (f"; payload margin: the vehicle file's payload plus {d['payload_margin_kg']:,.0f} kg would still meet P "
             "(linear prediction)" if d["payload_margin_kg"] > 0 else ""))
    if "check" in d:
        c = d["check"]
        print(f"  checked (the tail flown at it): tail min margin {c['tail_margin_min_kg']:,.0f} kg, 1 - P quantile "
              f"{c['margin_quantile_kg']:,.0f} kg, {c['tail_short_of_propellant']} short"
              + (f"; not ok: {c['tail_not_ok']}" if c["tail_not_ok"] else ""))
    print("  mission file [performance_reserve]:\n    " + d["mission_file"].replace("\n", "\n    "))
    print(f"  wrote {args.out}/{SIZING_FILE}")
    return 0


def main(args) -> int:
    if args.refly is not None:
        return refly_main(args)
    if getattr(args, "size_reserve", False):
        return size_reserve_main(args)
    if not getattr(args, "replan", False):
        return run_one(args)
    import copy
    rc, stats = 0, {}
    for name, rp in (("without_replan", False), ("with_replan", True)):
        a = copy.copy(args)
        a.out, a.replan = str(Path(args.out) / name), rp
        print(f"== {name} ({a.out})")
        rc |= run_one(a)
        stats[name] = json.loads((Path(a.out) / "stats.json").read_text())
    cmp_ = replan_comparison(stats["without_replan"], stats["with_replan"],
                             Path(args.out) / "without_replan", Path(args.out) / "with_replan")
    from flightsim.study.store import write_json_atomic
    write_json_atomic(Path(args.out) / "stats.json", cmp_)
    if not args.no_plots:
        from runs.plots import montecarlo as mc_plots
        mc_plots.replan_comparison(cmp_, Path(args.out) / "mc_replan.png")
    for name in ("without_replan", "with_replan"):
        c = cmp_[name]
        print(f"  {name}: success {c['success']['count']} of {c['success']['runs']} (90 % lower bound "
              f"{c['success']['lower_90']:.4f}); on-orbit mass of the successes {c['on_orbit_mass_kg']['mean']:,.0f} kg; "
              f"median propellant margin {c['propellant_margin_kg']['p50']:,.0f} kg; "
              + "; ".join(f"{k} x{v}" for k, v in c["failure_classes"].items() if v))
    print(f"  paired (same runs): {json.dumps(cmp_['paired'])}")
    print(f"  wrote {args.out}/stats.json" + ("" if args.no_plots else " and mc_replan.png"))
    return rc


def replan_comparison(st0: dict, st1: dict, dir0, dir1) -> dict:
    """stats.json of ``--replan``: success, failure classes, fuel pad (propellant margin) and payload (on-orbit
    mass) without and with re-planning, and the paired differences run by run (same seeds, same draws)."""
    import numpy as np
    import pandas as pd
    t0 = pd.read_csv(Path(dir0) / "runs.csv").set_index("run").sort_index()
    t1 = pd.read_csv(Path(dir1) / "runs.csv").set_index("run").sort_index()
    for t in (t0, t1):            # columns a study without any success (or re-plan) does not have
        for k in ("on_orbit_mass_kg", "propellant_margin_kg", "max_qalpha_psf_deg"):
            if k not in t:
                t[k] = np.nan

    def q(x):
        x = np.asarray(x, float)
        x = x[np.isfinite(x)]
        if not x.size:
            return {"n": 0}
        return {"n": int(x.size), "mean": float(x.mean()), "p1": float(np.percentile(x, 1)),
                "p50": float(np.percentile(x, 50)), "p99": float(np.percentile(x, 99))}

    def part(st, t):
        return {"success": st.get("success"), "failure_classes": st.get("failure_classes"),
                "on_orbit_mass_kg": q(t.get("on_orbit_mass_kg", [])),
                "propellant_margin_kg": q(t.get("propellant_margin_kg", [])),
                "max_qalpha_psf_deg": q(t.get("max_qalpha_psf_deg", []))}
    out = {"without_replan": part(st0, t0), "with_replan": part(st1, t1)}
    ok0, ok1 = t0["outcome"] == "success", t1["outcome"] == "success"
    dm = (t1["propellant_margin_kg"] - t0["propellant_margin_kg"]).to_numpy(float)
    out["paired"] = {"runs": int(len(t0)), "saved_by_replan": int((ok1 & ~ok0).sum()),
                     "lost_by_replan": int((ok0 & ~ok1).sum()),
                     "propellant_margin_change_kg": q(dm)}
    if "replan_qalpha_psf_deg" in t1 and "replan_predicted_mass_kg" in t1:
        out["with_replan"]["replan_qalpha_psf_deg"] = q(t1["replan_qalpha_psf_deg"])
        out["with_replan"]["replan_pad_met_predicted_fraction"] = float(np.nanmean(
            t1["replan_pad_met_predicted"].to_numpy(float))) if t1["replan_pad_met_predicted"].notna().any() else None
        out["with_replan"]["replan_predicted_minus_flown_kg"] = q(
            (t1["replan_predicted_mass_kg"] - t1["on_orbit_mass_kg"]).to_numpy(float))
    out["definition"] = ("same study twice (same seed, spec and draws per run): without and with the in-flight "
                         "re-plan; fuel pad = propellant_margin_kg (left at cutoff, negative: lacking), payload = "
                         "on_orbit_mass_kg of the successes")
    return out


def run_one(args) -> int:
    from flightsim.constants import PSF_DEG
    study, flight = build_study(args, progress=not args.quiet)
    from runs.wiring.mc_ascent import FLIGHT_FILE, save_flight
    out = Path(args.out)
    if not (out / "study.json").exists() or (args.resume and not (out / FLIGHT_FILE).exists()):
        save_flight(flight, out)        # what --refly flies again (never overwritten for an existing study)
    res = study.run()
    st = res.stats
    lims, gimbal = _limits(flight)
    st["margins"] = margins(res.table, lims, gimbal)
    st["margins"]["performance_reserve"] = performance_reserve(res.table, flight)
    from flightsim.study.store import write_json_atomic
    write_json_atomic(Path(args.out) / "stats.json", st)
    files = []
    if not args.no_plots and st["finished"]:
        from runs.plots import montecarlo as mc_plots
        lim = flight.qalpha_limit_Pa_rad()
        files = mc_plots.plot_all(res, metric="on_orbit_mass_kg", wind_param=_wind_param(res),
                                  qalpha_limit=lim, qalpha_display=("psf-deg", PSF_DEG), qalpha_limits=lims,
                                  gimbal_limit_deg=gimbal)
    ps = st["probability_of_success"]
    print(f"Monte Carlo: {st['runs']} runs, seed {st['seed']}, spec {args.spec}")
    print(f"  finished {st['finished']}, completed {st['completed']}, failed {st['failed']}, missing {st['missing']}; "
          f"wall {st['wall_time_s']:.1f} s ({st['flights_per_min'] or 0:,.0f} flights/min)")
    print(f"  probability of success ({st['success_definition']}): {json.dumps(ps)}")
    su = st.get("success")
    if su:
        print(f"  success (orbit in the tolerance bands, structure intact): {su['count']} of {su['runs']} = "
              f"{su['probability']:.3f} (90 % lower bound {su['lower_90']:.3f})")
        print("  failures by class: " + "; ".join(f"{k} x{v}" for k, v in st["failure_classes"].items() if v))
    ok = st["metrics"].get("insertion_ok", {})
    if ok.get("n"):
        print(f"  insertion within issue 5's tolerances (100 m, 0.3 m/s, 0.01 deg, 0.01 deg): "
              f"{ok['mean'] * 100:.1f} % of completed runs")
    for name, unit, f, nd in (("on_orbit_mass_kg", "kg", 1.0, 0), ("max_q_Pa", "kPa", 1e3, 2),
                              ("max_qalpha_psf_deg", "psf-deg", 1.0, 0), ("max_gimbal_deg", "deg", 1.0, 2),
                              ("max_sideslip_after_peg_deg", "deg", 1.0, 2),
                              ("altitude_error_m", "m", 1.0, 1), ("speed_error_m_s", "m/s", 1.0, 3),
                              ("flight_path_angle_error_deg", "deg", 1.0, 4),
                              ("inclination_error_deg", "deg", 1.0, 4)):
        print(_fmt(st, name, unit, f, nd))
    print(f"  wrote {args.out}/runs.csv, stats.json" + (f" and {len(files)} PNG plots" if files else ""))
    return 0 if st["complete"] else 1


def _limits(flight):
    """(Q-alpha design limit and structural capability [psf-deg], smallest gimbal limit [deg]) of the vehicle."""
    from flightsim.constants import DEG, PSF_DEG
    c = flight._ctx()
    crit = c["crit"]
    lims = {"design limit": crit.qalpha_design_Pa_rad / PSF_DEG, "capability": crit.qalpha_capability_Pa_rad / PSF_DEG}
    return lims, min(g.gimbal_limit_rad for g in c["b"].vehicle.engine_groups) / DEG


def margins(table, qalpha_limits: dict, gimbal_limit_deg: float) -> dict:
    """stats.json "margins": propellant at cutoff and the reserve a success probability needs, peak Q-alpha
    against the design limit and the capability, peak gimbal deflection against its limit (all runs)."""
    from flightsim.study.stats import exceedance_summary, reserve_for_probability

    def col(k):
        return table[k].to_numpy(float) if k in table else []
    return {"propellant": {**reserve_for_probability(col("propellant_margin_kg")),
                           "left_at_cutoff_kg": exceedance_summary(col("propellant_left_kg"), {})},
            "qalpha_psf_deg": exceedance_summary(col("max_qalpha_psf_deg"), qalpha_limits),
            "gimbal_deg": exceedance_summary(col("max_gimbal_deg"), {"limit": gimbal_limit_deg * 0.999}),
            "definition": "over all runs that have the quantity; propellant margin: left at cutoff, or (negative) "
                          "what a run that ran dry lacked to reach the target orbit's energy"}


def performance_reserve(table, flight) -> dict:
    """stats.json "margins.performance_reserve": the mission's flight performance reserve
    (``runs.wiring.mc_ascent.PerformanceReserve``: the payload given up for it, the success probability it is sized for)
    and what it bought in this study: the propellant margin's quantile at 1 - P, the runs short of propellant."""
    from flightsim.study.stats import reserve_for_probability
    r = flight._ctx()["reserve"]
    m = table["propellant_margin_kg"].to_numpy(float) if "propellant_margin_kg" in table else []
    P = r.success_probability
    out = {"payload_offload_kg": flight.payload_offload(), "success_probability": P if math.isfinite(P) else None,
           "payload_kg": flight._ctx()["b"].vehicle.metadata["performance_reserve"]["payload_kg"]}
    if math.isfinite(P):
        out.update(reserve_for_probability(m, (P,)))
    return out


def _wind_param(res) -> str:
    t = res.table
    for c in ("wind.profile.scale", "wind.random_profile.peak_speed", "wind.profile.peak_speed_m_s",
              "wind_peak_speed_m_s"):
        if c in t.columns:
            return c
    return "wind_peak_speed_m_s"
