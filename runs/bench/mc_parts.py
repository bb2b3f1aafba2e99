"""Where a Monte Carlo worker's CPU goes, without a profiler: ``python runs/bench/mc_parts.py [N] [BATCHES]``.

Flies BATCHES (default 2) batches of N (default 125) dispersed ascents of the default study (seed 2026, default
spec) in this process with one numba thread, as a study's worker does (``flightsim.study.worker.run_batch``), with
a process-CPU clock around each Python part: drawing the dispersions, the winds and vehicle dispersions, the
simulation's run, inside it the compiled loop (``gnc.fsw.compiled_executive._frames``), the sensors' noise
refills and PEG's engagement set-ups, the metrics and the record checks. Prints CPU-ms per flight of each part
(parts nest: the compiled loop is inside the run); the last line is a JSON object of the last batch. The second batch reuses the first one's record arrays
(``flightsim.sim.Simulation._record_arrays``). CPU times grow with the machine's load: compare parts within a run.
"""

from __future__ import annotations

import json
import os
import sys
import time
from pathlib import Path

if __package__ in (None, ""):
    sys.path.insert(0, str(Path(__file__).resolve().parents[2]))


def main(argv=None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    n = int(argv[0]) if argv else 125
    batches = int(argv[1]) if len(argv) > 1 else 2
    import numba
    numba.set_num_threads(1)
    from flightsim import sim as SIM
    from flightsim.dispersions import load_spec
    from flightsim.study import worker as W
    from gnc.fsw import compiled_executive as CE
    from runs.commands.montecarlo import DEFAULT_SPEC
    from runs.wiring import mc_ascent as MA
    f = MA.AscentMC.design(dt=0.1, record_dt=0.1)
    spec = load_spec(DEFAULT_SPEC)
    W.run_batch(f, spec, 2026, [0, 1])           # load the compiled code
    acc: dict[str, float] = {}

    def wrap(obj, name, key):
        orig = getattr(obj, name)

        def timed(*a, **k):
            c = time.process_time()
            try:
                return orig(*a, **k)
            finally:
                acc[key] = acc.get(key, 0.0) + time.process_time() - c
        setattr(obj, name, timed)
    wrap(type(spec), "draw_batch", "draw the dispersions")
    wrap(MA.AscentMC, "_winds", "winds")
    wrap(MA.AscentMC, "_vehicle", "vehicle dispersions")
    wrap(SIM.Simulation, "run", "simulation run")
    wrap(SIM.Simulation, "_run_compiled", "  compiled loop and returns")
    wrap(CE, "_frames", "    compiled loop (_frames)")
    wrap(CE.CompiledLoop, "refill", "    noise refills")
    wrap(CE.CompiledLoop, "engage", "    PEG engagement set-ups")
    wrap(MA.AscentMC, "_metrics", "metrics")
    wrap(W, "check_result", "record checks")
    out = {}
    for r in range(batches):
        acc.clear()
        c = time.process_time()
        W.run_batch(f, spec, 2026, list(range(r * n, (r + 1) * n)))
        tot = time.process_time() - c
        print(f"batch {r} ({n} runs), load {os.getloadavg()[0]:.1f}: {1e3 * tot / n:.2f} CPU-ms per flight")
        for k, v in acc.items():
            print(f"   {k:32s} {1e3 * v / n:6.2f}")
        out = {"runs": n, "batch": r, "cpu_ms_per_flight": round(1e3 * tot / n, 2),
               "parts_cpu_ms_per_flight": {k.strip(): round(1e3 * v / n, 2) for k, v in acc.items()},
               "load_avg_1min": round(os.getloadavg()[0], 2)}
    print(json.dumps(out))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
