"""Benchmark of a Monte Carlo study of the full closed-loop ascent to orbit (``runs.wiring.mc_ascent``).

    python runs/bench/montecarlo.py                          # 1,000 wind-dispersed ascents, 2 workers; last line JSON
    python runs/bench/montecarlo.py --runs 200 --batch-size 50 100 --workers 1 2
    python runs/bench/montecarlo.py --check-dt               # 6 cases at dt = 0.01, 0.05, 0.1 s: insertion, Q-alpha
    python runs/bench/montecarlo.py --dt 0.01 --keep A; python runs/bench/montecarlo.py --keep B
    python runs/bench/montecarlo.py --compare A B            # per-run metric differences of two kept studies

Each configuration runs a fresh study (default spec ``vehicles/dispersions/default.toml``: Van69 scaled, Dryden
turbulence, discrete gust, thrust/Isp, CA/CN, IMU errors, initial attitude) into a temporary directory. Timed:
``wall_s`` = the study (``Study.run``: worker start-up, numba cache load, drawing, flying, writing, statistics),
without the one nominal design run (``design_s``, pre-flight, once per study) and without the plots. Peak memory
is the largest sum of proportional set sizes of this process and its workers (``PeakRSS``), sampled every 0.5 s.
Targets: issue 8, 1,000 flights in <= 30 s on this 2-core machine, peak memory <= 2 GB; issue 16, the study in <= 20 x
the wall time of JSBSim's J246 script measured in the same run (``/work/shared/peers/README.md``).
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import sys
import tempfile
import threading
import time
from pathlib import Path

if __package__ in (None, ""):
    sys.path.insert(0, str(Path(__file__).resolve().parents[2]))


class PeakRSS:
    """Peak memory of this process and all its descendants, sampled in a thread: ``peak`` = largest sum of
    proportional set sizes (PSS: shared pages such as numba's LLVM library split between the processes that map
    them, so the sum is the machine's real use) and ``peak_rss`` = largest sum of resident set sizes (counts
    shared pages once per process, an upper bound). The resident sizes are read every ``every_s``, the
    proportional ones (``/proc/PID/smaps_rollup``: 5-15 ms of CPU per process, which the study's cores would
    otherwise pay 2-3 times a second) every ``pss_every`` samples and at the start and end."""

    def __init__(self, every_s: float = 0.5, pss_every: int = 4):
        import psutil
        self.proc = psutil.Process()
        self.every = every_s
        self.pss_every = pss_every
        self.peak = 0
        self.peak_rss = 0
        self._n = 0
        self._stop = threading.Event()

    def _sample(self, pss=True):
        import psutil
        tot = rss = 0
        for p in [self.proc] + self.proc.children(recursive=True):
            try:
                if pss:
                    mi = p.memory_full_info()
                    tot += getattr(mi, "pss", mi.rss)
                else:
                    mi = p.memory_info()
                rss += mi.rss
            except psutil.Error:
                pass
        if pss:
            self.peak = max(self.peak, tot)
        self.peak_rss = max(self.peak_rss, rss)

    def _loop(self):
        while not self._stop.wait(self.every):
            self._n += 1
            self._sample(pss=self._n % self.pss_every == 0)

    def __enter__(self):
        self._sample()
        self._t = threading.Thread(target=self._loop, daemon=True)
        self._t.start()
        return self

    def __exit__(self, *exc):
        self._stop.set()
        self._t.join()
        self._sample()


def check_dt(dts=(0.01, 0.05, 0.1)) -> dict:
    """Insertion errors and Q-alpha peaks of a few undispersed cases (60 % / 100 % Van69 headwind, thrust
    0.98/1.00/1.02 at nominal mass flow, ideal IMU) flown at each dt; the differences of each dt from the first
    (the finest) are the step's error estimate (issue 5's insertion tolerances apply)."""
    import dataclasses

    from runs.wiring.mc_ascent import INSERTION_TOL, AscentMC

    f0 = AscentMC.design(sensors=False)
    cases = []
    for s in (0.6, 1.0):
        for th in (0.98, 1.0, 1.02):
            d = {"wind.profile.model": "design_scaled", "wind.profile.design": "van69", "wind.profile.scale": s}
            for el in ("core", "booster"):
                d[f"vehicle.engines.{el}.thrust_scale"] = th
                d[f"vehicle.engines.{el}.isp_scale"] = th      # mass flow nominal, as issue 5's +-2 % thrust case
            cases.append(d)
    keys = ("on_orbit_mass_kg", "max_qalpha_psf_deg", *INSERTION_TOL)
    out = {}
    for dt in dts:
        f = dataclasses.replace(f0, dt=dt)
        t0 = time.perf_counter()
        res = f(cases, list(range(len(cases))))
        rows = []
        for c, r in zip(cases, res):
            rows.append({"wind_scale": c["wind.profile.scale"], "thrust": c["vehicle.engines.core.thrust_scale"],
                         "status": r.get("status", "ok"), "on_orbit_mass_kg": round(r["on_orbit_mass_kg"], 1),
                         "max_qalpha_psf_deg": round(r["max_qalpha_psf_deg"], 2),
                         **{k: round(r.get(k, float("nan")), 5) for k in INSERTION_TOL},
                         "insertion_ok": r.get("insertion_ok")})
            print(f"dt {dt}: " + json.dumps(rows[-1]))
        out[str(dt)] = {"wall_s": round(time.perf_counter() - t0, 2), "cases": rows}
    a = out[str(dts[0])]["cases"]
    diff = {}
    for dt in dts[1:]:
        b = out[str(dt)]["cases"]
        diff[str(dt)] = {k: max(abs(x[k] - y[k]) for x, y in zip(a, b)) for k in keys}
        print("max |difference| between dt = %g and %g s: %s" % (dts[0], dt, json.dumps(diff[str(dt)])))
    out["max_abs_difference"] = diff
    return out


COMPARE = ("max_qalpha_psf_deg", "max_q_Pa", "max_alpha_in_air_deg", "max_attitude_error_deg", "max_gimbal_deg",
           "on_orbit_mass_kg", "propellant_margin_kg", "meco_s", "apogee_alt_km", "perigee_alt_km",
           "altitude_error_m", "speed_error_m_s", "flight_path_angle_error_deg", "inclination_error_deg")


def compare(dir_a, dir_b) -> dict:
    """Per-run differences of two kept studies of the same runs (for instance two steps dt, the first the finer):
    for each metric that decides success the largest, 99th-percentile and median |B - A| over the runs, both
    studies' 99th percentile and maximum, and the runs whose outcome or failure class differs."""
    import numpy as np
    import pandas as pd
    a = pd.read_csv(Path(dir_a) / "runs.csv").sort_values("run").set_index("run")
    b = pd.read_csv(Path(dir_b) / "runs.csv").sort_values("run").set_index("run")
    common = a.index.intersection(b.index)
    a, b = a.loc[common], b.loc[common]
    out = {"runs": int(len(common))}
    for k in COMPARE:
        if k not in a or k not in b:
            continue
        x, y = a[k].to_numpy(float), b[k].to_numpy(float)
        d = np.abs(y - x)
        out[k] = {"max_abs": float(np.nanmax(d)), "p99_abs": float(np.nanpercentile(d, 99)),
                  "median_abs": float(np.nanmedian(d)), "p99": [float(np.nanpercentile(x, 99)), float(np.nanpercentile(y, 99))],
                  "max": [float(np.nanmax(x)), float(np.nanmax(y))]}
    for k in ("outcome", "failure_class"):
        if k in a and k in b:
            # an empty cell (NaN) is the empty text on both sides (pandas keeps NaN through astype(str), and NaN
            # != NaN would count every run without a failure class as a difference)
            ta = a[k].astype(object).where(a[k].notna(), "").astype(str)
            tb = b[k].astype(object).where(b[k].notna(), "").astype(str)
            out[f"{k}_differs"] = int((ta != tb).sum())
    return out


def one(n_runs, workers, batch_size, seed, spec, dt, record_dt, keep=None) -> dict:
    from flightsim.dispersions import load_spec
    from flightsim.study import Study
    from runs.wiring.mc_ascent import AscentMC

    t0 = time.perf_counter()
    flight = AscentMC.design(dt=dt, record_dt=record_dt)
    design_s = time.perf_counter() - t0
    out = Path(keep) if keep else Path(tempfile.mkdtemp(prefix="bench_mc_"))
    if keep and out.exists():
        shutil.rmtree(out)
    try:
        study = Study(flight, load_spec(spec), n_runs=n_runs, seed=seed, out_dir=out, batch_size=batch_size,
                      workers=workers, progress=False, timeout_s=120.0)
        import resource
        ru0 = [resource.getrusage(w) for w in (resource.RUSAGE_SELF, resource.RUSAGE_CHILDREN)]
        with PeakRSS() as mem:
            t1 = time.perf_counter()
            res = study.run()
            wall = time.perf_counter() - t1
        ru1 = [resource.getrusage(w) for w in (resource.RUSAGE_SELF, resource.RUSAGE_CHILDREN)]
        cpu_parts = [(b.ru_utime + b.ru_stime) - (a.ru_utime + a.ru_stime) for a, b in zip(ru0, ru1)]
        cpu = sum(cpu_parts)
        st = res.stats
        return {"runs": n_runs, "workers": workers, "batch_size": batch_size, "dt_s": dt, "record_dt_s": record_dt,
                "wall_s": round(wall, 2), "flights_per_min": round(60.0 * n_runs / wall, 1),
                "design_s": round(design_s, 2),
                # CPU time of this process and its (finished) workers: independent of other jobs on the machine;
                # cpu_s / cores is what the study would take with the cores to itself
                "cpu_s": round(cpu, 1), "cpu_ms_per_flight": round(1e3 * cpu / n_runs, 1),
                # of which this process (the warm-up flight of prepare, the records, statistics and tables) and
                # the workers (drawing and flying)
                "cpu_parent_s": round(cpu_parts[0], 2), "cpu_workers_s": round(cpu_parts[1], 2),
                "idle_machine_wall_estimate_s": round(cpu / max(1, workers or 1), 1), "completed": st["completed"], "failed": st["failed"],
                "failure_reasons": st["failure_reasons"],
                # success as the study judges it: the orbit reached (the final state inside the mission's
                # tolerance bands) with the structure intact (runs.wiring.mc_ascent outcome classification)
                "success_fraction": (st.get("success") or {}).get("probability"),
                "failure_classes": {k: v for k, v in (st.get("failure_classes") or {}).items() if v},
                # issue 5's PEG insertion tolerances (100 m, 0.3 m/s, 0.01 deg): a guidance-accuracy figure of the
                # nominal flight, far tighter than the navigation-limited bands of a dispersed flight
                "insertion_ok_fraction": (st["metrics"].get("insertion_ok") or {}).get("mean"),
                "peak_memory_GB": round(mem.peak / 1e9, 3),
                "peak_rss_sum_GB": round(mem.peak_rss / 1e9, 3), "load_avg_1min": round(os.getloadavg()[0], 2)}
    finally:
        if not keep:
            shutil.rmtree(out, ignore_errors=True)


def main(argv=None) -> int:
    from runs.commands.montecarlo import DEFAULT_SPEC
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--runs", type=int, default=1000)
    p.add_argument("--workers", type=int, nargs="+", default=[2])
    p.add_argument("--batch-size", type=int, nargs="+", default=[125])
    p.add_argument("--seed", type=int, default=2026)
    p.add_argument("--spec", default=str(DEFAULT_SPEC))
    p.add_argument("--dt", type=float, default=0.1)
    p.add_argument("--record-dt", type=float, default=0.1)
    p.add_argument("--keep", default=None, help="keep the (last) study in this directory")
    p.add_argument("--check-dt", action="store_true", help="only the dt accuracy check")
    p.add_argument("--compare", nargs=2, metavar=("DIR_A", "DIR_B"), default=None,
                   help="only compare the per-run metrics of two kept studies")
    a = p.parse_args(argv)
    if a.compare:
        r = compare(*a.compare)
        for k, v in r.items():
            print(f"{k}: {json.dumps(v)}")
        return 0
    if a.check_dt:
        r = check_dt()
        print(json.dumps(r["max_abs_difference"]))
        return 0
    results = []
    for w in a.workers:
        for bs in a.batch_size:
            r = one(a.runs, w, bs, a.seed, a.spec, a.dt, a.record_dt, a.keep)
            print(json.dumps(r), flush=True)
            results.append(r)
    best = min(results, key=lambda r: r["wall_s"])
    meets = (bool(best["wall_s"] <= 30.0 and best["peak_memory_GB"] <= 2.0) if best["runs"] >= 1000
             else None)   # only a 1,000-run study is judged against the target
    best = dict(best, target_wall_s=30.0, meets_target=meets,
                configurations=[{k: r[k] for k in ("workers", "batch_size", "wall_s", "peak_memory_GB")} for r in results])
    print(json.dumps(best))
    return 0


if __name__ == "__main__":
    sys.exit(main())
