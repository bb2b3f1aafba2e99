"""Benchmark of the predictive simulation and the design (A.L.S., 60 % Van69 headwind, Q-alpha 2,750 psf-deg).

    python runs/bench/design.py [--repeat 20]

Last line: JSON with eval_ms (one predictive evaluation, lift-off to insertion, dt = 1 s; median over repeats of a
single-row call), eval_batch_ms (per parameter set inside a batch of n+1 = 4, i.e. one gradient), design_s (one
full bucket design: start grid + conjugate gradient, median of 3), and the counts behind them. Compilation is
excluded (numba caches it on disk; the first run in a fresh checkout compiles for about 20-40 s).
Targets (issue 6): eval_ms <= 2, design_s <= 2.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import sys
import time

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__)))))


def main(argv=None):
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeat", type=int, default=20)
    a = ap.parse_args(argv)
    import numpy as np
    from flightsim.constants import DEG, PSF_DEG
    from gnc.planning.design import DesignProblem, design_trajectory
    from runs.wiring.design import build_model
    t = time.perf_counter()
    model = build_model(wind_scale=0.6)
    problem = DesignProblem(model, "bucket", 2750 * PSF_DEG)
    x = np.array([[90.0, 20.0, 15.0]]) * DEG
    problem.objective(x)
    compile_s = time.perf_counter() - t
    single = []
    for _ in range(a.repeat):
        t = time.perf_counter()
        problem.objective(x)
        single.append((time.perf_counter() - t) * 1e3)
    X4 = np.repeat(x, 4, axis=0) + np.diag([0.0, 0.01, 0.02, 0.03])[:, :3] * 0.0 + np.vstack(
        [np.zeros(3), np.eye(3) * 1e-3 * (problem.upper - problem.lower)])
    batch = []
    for _ in range(a.repeat):
        t = time.perf_counter()
        problem.objective(X4)
        batch.append((time.perf_counter() - t) * 1e3 / 4)
    designs = []
    for _ in range(3):
        r = design_trajectory(problem)
        designs.append(r.wall_time_s)
    out = {"eval_ms": round(statistics.median(single), 3), "eval_batch_ms": round(statistics.median(batch), 3),
           "design_s": round(statistics.median(designs), 3), "design_function_evaluations": r.function_evaluations,
           "design_iterations": r.optimizer.iterations, "on_orbit_mass_kg": round(r.on_orbit_mass_kg, 2),
           "first_call_s_incl_compile": round(compile_s, 2), "cpu_count": os.cpu_count(),
           "load_avg_1min": round(os.getloadavg()[0], 2)}
    print(f"one predictive evaluation {out['eval_ms']:.2f} ms (in a gradient batch {out['eval_batch_ms']:.2f} ms "
          f"per set); full design {out['design_s']:.2f} s with {out['design_function_evaluations']} evaluations "
          f"(load average {out['load_avg_1min']}, shared machine)")
    print(json.dumps(out))


if __name__ == "__main__":
    main()
