"""Monte Carlo study engine: identical results on every executor, failures recorded, kill + resume, statistics."""

import dataclasses
import json
import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from scipy.stats import binom

from flightsim.dispersions import DispersionSpec
from flightsim.errors import InputError
from flightsim.study import (Study, clopper_pearson, load_study, lower_bound_success, order_statistic_rank,
                             success_run_bound, summarize, tolerance_bounds)
from flightsim.study.toy import ToyFlight

ROOT = Path(__file__).resolve().parents[1]

SPEC = {
    "meta": {"name": "toy"},
    "toy": {"v0": {"dist": "normal", "mean": 300.0, "std": 10.0, "unit": "m/s"},
            "elevation": {"dist": "uniform", "low": 50.0, "high": 70.0, "unit": "deg"},
            "cd_scale": {"dist": "truncnormal", "mean": 1.0, "std": 0.1, "low": 0.8, "high": 1.2, "unit": "1"}},
    "wind": {"time_step": {"value": 0.5, "unit": "s"}, "duration": {"value": 60.0, "unit": "s"},
             "profile": {"model": "design_scaled", "design": "toy",
                         "scale": {"dist": "uniform", "low": 0.0, "high": 1.0, "unit": "1"}},
             "turbulence": {"severity": {"dist": "choice", "values": ["light", "moderate"]}},
             "nominal_path": {"t": {"values": [0, 60], "unit": "s"}, "altitude": {"values": [0, 2000], "unit": "m"},
                              "airspeed": {"values": [300, 150], "unit": "m/s"},
                              "flight_path_angle": {"value": 60.0, "unit": "deg"},
                              "heading": {"value": 0.0, "unit": "deg"}}},
}
N = 24
FAULTS = {3: "raise", 5: "nan", 7: "fail"}
# Per-run time budget of the timeout tests. An injected 'hang' blocks until the timeout kills it; a healthy toy run
# is compiled and takes about 1 ms (flightsim/study/toy.py), so a 1 s budget is ~1000x what it needs: a machine 50x
# slower than today still leaves a 20x margin, and nothing else in a run is inside the budget (draws and checks are
# outside it). No assertion below depends on how fast a run is.
TIMEOUT_S = 1.0


def spec():
    return DispersionSpec.from_dict(SPEC)


def _table(d):
    return pd.read_csv(Path(d) / "runs.csv").set_index("run").sort_index()


def _check_faults(t, extra=()):
    assert list(t.index) == list(range(N))
    assert t.loc[3, "reason"].startswith("exception RuntimeError: injected failure in run(s) [3]")
    assert "non-finite metric 'apogee_m'" in t.loc[5, "reason"]
    assert t.loc[7, "reason"] == "injected loss of control"
    bad = {3, 5, 7, *extra}
    assert set(t.index[t.status == "failed"]) == bad
    assert (t.loc[[i for i in range(N) if i not in bad], "status"] == "ok").all()
    # a failed run keeps its seed and its draws, so it can be replayed alone
    assert t.loc[3, "seed"] == 8 and t.loc[3, "spawn_key"] == "(3,)"
    assert np.isfinite(t.loc[3, "toy.v0"])


@pytest.fixture(scope="module")
def serial_dir(tmp_path_factory):
    d = tmp_path_factory.mktemp("serial")
    Study(ToyFlight(faults=FAULTS), spec(), N, seed=8, out_dir=d, batch_size=5, workers=0, progress=False).run()
    return d


def test_serial_records_failures_and_writes_outputs(serial_dir):
    t = _table(serial_dir)
    _check_faults(t)
    st = json.loads((serial_dir / "stats.json").read_text())
    assert (st["runs"], st["completed"], st["failed"], st["missing"]) == (N, N - 3, 3, 0)
    assert st["wall_time_s"] > 0
    m = st["metrics"]["apogee_m"]
    ok = t[t.status == "ok"]["apogee_m"]
    assert m["n"] == N - 3 and m["mean"] == pytest.approx(ok.mean()) and m["std"] == pytest.approx(ok.std())
    assert m["p50"] == pytest.approx(ok.median()) and m["mean_plus_3sigma"] == pytest.approx(ok.mean() + 3 * ok.std())
    ps = st["probability_of_success"]
    assert ps["successes"] == N - 3 and ps["runs"] == N
    assert ps["clopper_pearson_two_sided"] == pytest.approx(list(clopper_pearson(N - 3, N, 0.95)))
    # draws and metrics in the table; histories stored per batch
    assert {"seed", "spawn_key", "status", "reason", "toy.v0", "wind.profile.scale", "range_m"} <= set(t.columns)
    res = load_study(serial_dir)
    h = res.history(0)
    assert h["t_s"].ndim == 1 and h["alt_m"].shape == h["t_s"].shape and h["alt_m"].max() == pytest.approx(
        t.loc[0, "apogee_m"], rel=0.01)
    assert sum(1 for _ in res.histories()) == N - 3


def test_runs_csv_is_the_pandas_table_to_the_byte(serial_dir, tmp_path):
    # runs.csv is written without pandas (write_table_csv): the bytes records_to_table(...).to_csv writes, for a
    # study with failures (NaN metrics, empty failure classes, reasons with commas) and for records mixing ints
    # with floats and missing values, bools with missing values, text with quotes and newlines
    from flightsim.study.engine import records_to_table, write_table_csv
    recs = load_study(serial_dir).records
    records_to_table(recs).to_csv(tmp_path / "pandas.csv", index=False)
    assert (serial_dir / "runs.csv").read_bytes() == (tmp_path / "pandas.csv").read_bytes()
    base = {"seed": 1, "status": "ok", "reason": "", "wall_s": 0.5, "worker": "w"}
    mixed = [dict(base, run=2, metrics={"a": 1, "b": 1.5, "c": True, "big": 2**62, "z": None},
                  draws={"s": 'say "hi", then\nstop', "f": 1e-7, "i": 3}),
             dict(base, run=0, status="failed", reason="loss of control at t = 1.0 s: rate 3,700 deg/s",
                  metrics={"a": 2.25, "b": None, "c": False, "big": -5, "z": None, "x": -0.0},
                  draws={"s": "plain", "f": float("inf"), "i": 4}),
             dict(base, run=1, metrics={"a": 3, "c": None, "big": 7, "z": None, "x": 1e22},
                  draws={"s": None, "f": 123456789.125, "i": 5, "only": 2})]
    write_table_csv(mixed, tmp_path / "fast.csv")
    records_to_table(mixed).to_csv(tmp_path / "pandas2.csv", index=False)
    assert (tmp_path / "fast.csv").read_bytes() == (tmp_path / "pandas2.csv").read_bytes()
    # a column this writer does not cover (a list, here) is written by pandas: the same file either way
    odd = [dict(mixed[0], draws={"v": [1, 2]}), dict(mixed[1], draws={"v": 3.0})]
    write_table_csv(odd, tmp_path / "odd.csv")
    records_to_table(odd).to_csv(tmp_path / "odd_pandas.csv", index=False)
    assert (tmp_path / "odd.csv").read_bytes() == (tmp_path / "odd_pandas.csv").read_bytes()


def _assert_same(a, b, skip=()):
    keep = [i for i in a.index if i not in skip]
    a, b = a.loc[keep], b.loc[keep]
    assert (a.status == b.status).all()
    cols = [c for c in a.columns if c not in ("wall_s", "worker", "reason")]
    pd.testing.assert_frame_equal(a[cols], b[cols], check_exact=True)


def test_process_pool_gives_identical_runs_and_survives_a_killed_worker(serial_dir, tmp_path):
    faults = {**FAULTS, 11: "exit", 17: "hang"}
    Study(ToyFlight(faults=faults), spec(), N, seed=8, out_dir=tmp_path, batch_size=4, workers=2,
          timeout_s=TIMEOUT_S, progress=False).run()
    t = _table(tmp_path)
    _check_faults(t, extra=(11, 17))
    assert t.loc[11, "reason"].startswith("worker process died")
    assert t.loc[17, "reason"] == f"timeout after {TIMEOUT_S:g} s"
    _assert_same(_table(serial_dir), t, skip=(11, 17))
    assert t.loc[11, "toy.v0"] == _table(serial_dir).loc[11, "toy.v0"]   # draws of the lost run recorded


_PREPARED: dict = {}


@dataclasses.dataclass(frozen=True)
class _PreparedToy(ToyFlight):
    """ToyFlight asking for forked workers (``start_method``, a class attribute) with a ``prepare`` hook whose
    effect the workers inherit (as ``runs.wiring.mc_ascent.AscentMC``: context and compiled code built once)."""
    start_method = "fork"

    def prepare(self, spec, seed):
        _PREPARED["parent"] = os.getpid()

    def __call__(self, draws, run_indices):
        out = ToyFlight.__call__(self, draws, run_indices)
        for r in out:
            r["prepared"] = float(_PREPARED.get("parent") == os.getppid())
        return out


def test_forked_pool_after_prepare_gives_identical_runs_and_survives_a_killed_worker(serial_dir, tmp_path):
    """A flight function's start_method 'fork' is the pool's default; prepare runs in the study's process
    before the workers are forked (they see its state); the runs equal the serial ones and a killed worker or
    a hang is handled as with spawned workers (the replacement pool is forked again)."""
    faults = {**FAULTS, 11: "exit", 17: "hang"}
    study = Study(_PreparedToy(faults=faults), spec(), N, seed=8, out_dir=tmp_path, batch_size=4, workers=2,
                  timeout_s=TIMEOUT_S, progress=False, threads_per_worker=1)
    assert study.mp_context == "fork"
    assert Study(ToyFlight(), spec(), N, seed=8, out_dir=tmp_path / "s", workers=2).mp_context == "spawn"
    study.run()
    t = _table(tmp_path)
    _check_faults(t, extra=(11, 17))
    assert t.loc[11, "reason"].startswith("worker process died")
    ok = t.status == "ok"
    assert ok.sum() >= N - 5 and (t.loc[ok, "prepared"] == 1.0).all()
    _assert_same(_table(serial_dir), t, skip=(11, 17))


def test_fork_only_with_one_numba_thread_per_worker(tmp_path):
    """A forked worker must not run numba's parallel loops (GNU OpenMP terminates such a child): the flight
    function's 'fork' gives way to 'spawn' when a worker would get more than one thread; 'fork' asked for
    explicitly sets one thread per worker and refuses more, naming the field."""
    kw = dict(spec=spec(), n_runs=N, seed=8, progress=False)
    assert Study(_PreparedToy(), out_dir=tmp_path / "a", workers=2, threads_per_worker=1, **kw).mp_context == "fork"
    assert Study(_PreparedToy(), out_dir=tmp_path / "b", workers=1, threads_per_worker=2, **kw).mp_context == "spawn"
    forced = Study(ToyFlight(), out_dir=tmp_path / "c", workers=1, mp_context="fork", **kw)
    assert (forced.mp_context, forced.threads_per_worker) == ("fork", 1)
    with pytest.raises(InputError, match="threads_per_worker"):
        Study(ToyFlight(), out_dir=tmp_path / "d", workers=1, mp_context="fork", threads_per_worker=2, **kw)


_OPENMP_PARENT = textwrap.dedent("""
    import dataclasses, os, sys
    import numba
    import numpy as np
    from numba import njit, prange
    from flightsim.study import Study
    from flightsim.study.toy import ToyFlight
    sys.path.insert(0, {tests!r})
    from test_montecarlo import spec

    @njit(parallel=True, cache=False)
    def psum(x):
        s = 0.0
        for i in prange(x.size):
            s += x[i]
        return s

    @dataclasses.dataclass(frozen=True)
    class ParallelToy(ToyFlight):
        start_method = "fork"
        def __call__(self, draws, run_indices):
            out = ToyFlight.__call__(self, draws, run_indices)
            for r in out:
                r["psum"] = psum(np.ones(1000))      # a parallel region in the worker
            return out

    if __name__ == "__main__":
        numba.set_num_threads(2)
        psum(np.ones(1000))                          # the parent uses the threading layer first
        print("LAYER", numba.threading_layer())
        st = Study(ParallelToy(), spec(), 8, seed=3, out_dir=sys.argv[1], batch_size=4, workers=1,
                   threads_per_worker=2, progress=False).run().stats
        print("DONE", st["completed"], st["failed"])
""")


def test_forked_default_survives_a_parent_that_used_openmp(tmp_path):
    """The case behind the rule above, in a process of its own: the parent has run a parallel region, the flight
    function asks for 'fork' and runs parallel loops with 2 threads per worker. The study spawns instead, so no
    worker is terminated and every run is flown once by a live worker."""
    script = tmp_path / "openmp_parent.py"
    script.write_text(_OPENMP_PARENT.format(tests=str(ROOT / "tests")))
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    p = subprocess.run([sys.executable, str(script), str(tmp_path / "out")], capture_output=True, text=True,
                       env=env, timeout=600)
    assert p.returncode == 0, p.stderr[-2000:]
    assert "DONE 8 0" in p.stdout, p.stdout + p.stderr[-2000:]
    assert "Terminating" not in p.stderr, p.stderr[-2000:]
    assert not _table(tmp_path / "out").reason.astype(str).str.startswith("worker process died").any()


def test_dask_local_cluster_gives_identical_runs(serial_dir, tmp_path):
    import dask
    from distributed import Client, LocalCluster

    faults = {**FAULTS, 11: "exit", 17: "hang"}
    with dask.config.set({"distributed.scheduler.allowed-failures": 0}):
        cluster = LocalCluster(n_workers=2, threads_per_worker=1, processes=True, host="127.0.0.1",
                               dashboard_address=None, silence_logs=50)
    try:
        assert cluster.scheduler_address.startswith("tcp://127.0.0.1:")
        with Client(cluster) as client:
            Study(ToyFlight(faults=faults), spec(), N, seed=8, out_dir=tmp_path, batch_size=4, workers=2,
                  scheduler=client, timeout_s=TIMEOUT_S, progress=False).run()
        # the same cluster by its address (the study opens and closes its own client)
        Study(ToyFlight(faults=FAULTS), spec(), 8, seed=8, out_dir=tmp_path / "by_address", batch_size=3,
              scheduler=cluster.scheduler_address, progress=False).run()
    finally:
        cluster.close()
    _assert_same(_table(serial_dir).loc[:7], _table(tmp_path / "by_address"))
    t = _table(tmp_path)
    _check_faults(t, extra=(11, 17))
    assert t.loc[11, "reason"].startswith("worker process died")
    assert t.loc[17, "reason"].startswith("timeout")
    _assert_same(_table(serial_dir), t, skip=(11, 17))


def test_killed_study_resumes_with_every_run_exactly_once(serial_dir, tmp_path):
    """A study killed part-way (SIGKILL) resumes to exactly one record per run. The killed study blocks in run
    K_BLOCK until it is killed (the 'hang' fault, no timeout), so the kill always lands after exactly K_BLOCK
    records, however slow the machine."""
    out = tmp_path / "mc"
    K_BLOCK = 12                     # batches of 2: runs 0-11 are on disk, the batch (12, 13) never finishes
    script = textwrap.dedent(f"""
        import sys
        sys.path.insert(0, {str(ROOT)!r}); sys.path.insert(0, {str(Path(__file__).parent)!r})
        from test_montecarlo import spec, FAULTS, N
        from flightsim.study import Study
        from flightsim.study.toy import ToyFlight
        if __name__ == "__main__":
            Study(ToyFlight(faults={{**FAULTS, {K_BLOCK}: "hang"}}), spec(), N, seed=8, out_dir={str(out)!r},
                  batch_size=2, workers=0, progress=False).run()
    """)
    proc = subprocess.Popen([sys.executable, "-c", script])
    runs = out / "runs.jsonl"
    try:
        # no wall-clock budget of our own: the subprocess either writes its K_BLOCK records and blocks, or exits
        while proc.poll() is None and not (runs.exists() and runs.read_bytes().count(b"\n") >= K_BLOCK):
            time.sleep(0.05)
        assert proc.poll() is None, f"the study exited with {proc.returncode} before blocking in run {K_BLOCK}"
    finally:
        proc.send_signal(signal.SIGKILL)
        proc.wait()
    n_before = runs.read_bytes().count(b"\n")
    assert n_before == K_BLOCK, "the study must be killed part-way, in the blocked batch"
    with runs.open("ab") as fh:            # a line torn by the kill
        fh.write(b'{"run": 23, "status": "ok", "metr')
    with pytest.raises(InputError, match="resume"):
        Study(ToyFlight(faults=FAULTS), spec(), N, seed=8, out_dir=out, workers=0, progress=False).run()
    with pytest.raises(InputError, match="seed"):
        Study(ToyFlight(faults=FAULTS), spec(), N, seed=9, out_dir=out, workers=0, resume=True, progress=False).run()
    res = Study(ToyFlight(faults=FAULTS), spec(), N, seed=8, out_dir=out, batch_size=3, workers=0, resume=True,
                progress=False).run()
    lines = [json.loads(x) for x in runs.read_text().splitlines()]
    counts = np.bincount([x["run"] for x in lines], minlength=N)
    assert counts.tolist() == [1] * N
    assert res.stats["complete"] and len(res.meta["sessions"]) == 2
    _assert_same(_table(serial_dir), _table(out))
    # extending the study to more runs with the same seed keeps the first ones and adds the rest
    res2 = Study(ToyFlight(faults=FAULTS), spec(), N + 4, seed=8, out_dir=out, workers=0, resume=True,
                 progress=False).run()
    assert res2.stats["runs"] == N + 4 and len(res2.records) == N + 4


def test_ctrl_c_saves_what_finished(tmp_path):
    with pytest.raises(KeyboardInterrupt):
        Study(ToyFlight(faults={9: "interrupt"}), spec(), 16, seed=1, out_dir=tmp_path, batch_size=3, workers=0,
              progress=False).run()
    st = json.loads((tmp_path / "stats.json").read_text())
    assert st["finished"] == 9 and not st["complete"] and st["missing"] == 7
    assert len(pd.read_csv(tmp_path / "runs.csv")) == 9


def test_serial_timeout_and_input_errors(tmp_path):
    res = Study(ToyFlight(faults={1: "hang"}), spec(), 3, seed=1, out_dir=tmp_path, batch_size=3, workers=0,
                timeout_s=TIMEOUT_S, progress=False).run()
    rec = sorted(res.records, key=lambda r: r["run"])
    assert [r["status"] for r in rec] == ["ok", "failed", "ok"]
    assert rec[1]["reason"] == f"timeout after {TIMEOUT_S:g} s"
    for kw, field in (({"n_runs": 0}, "n_runs"), ({"seed": -1}, "seed"), ({"workers": -2}, "workers"),
                      ({"timeout_s": 0}, "timeout_s"), ({"batch_size": 0}, "batch_size")):
        args = dict(flight_fn=ToyFlight(), spec=spec(), n_runs=4, seed=1, out_dir=tmp_path / "x")
        args.update(kw)
        with pytest.raises(InputError) as e:
            Study(**args)
        assert e.value.field == field


# --- statistics against published values ---------------------------------------------------------------------

def test_binomial_confidence_bounds():
    # success-run theorem: 299 successes, no failure -> 99 % reliability at 95 % confidence; 230 -> 99 % at 90 %
    assert success_run_bound(299, 0.95) == pytest.approx(0.99, abs=1e-4)
    assert lower_bound_success(299, 299, 0.95) == pytest.approx(success_run_bound(299, 0.95), rel=1e-12)
    assert success_run_bound(230, 0.90) == pytest.approx(0.99, abs=1e-4)
    # Clopper-Pearson 95 % for 5/10 is (0.1871, 0.8129); for 0/10 the upper end is 1 - 0.025^(1/10) = 0.3085
    lo, hi = clopper_pearson(5, 10, 0.95)
    assert (lo, hi) == pytest.approx((0.187086, 0.812914), abs=1e-6)
    assert clopper_pearson(0, 10, 0.95) == pytest.approx((0.0, 1 - 0.025 ** 0.1))


def test_confidence_bounds_equal_scipy_stats():
    # the study's statistics use scipy.special (betaincinv, bdtr) instead of importing scipy.stats (~0.8 s after
    # the last run): the same numbers as scipy.stats' beta.ppf and binom.cdf (equal to the last bit with scipy
    # 1.17; held to 1e-12 relative here so that another scipy's implementation of either may differ in an ulp),
    # and the order-statistic ranks (integers) exactly
    from scipy import stats as st
    for n in (1, 2, 7, 10, 229, 230, 299, 500, 999, 1000, 2000, 5000):
        for k in sorted({1, 2, n // 2, n - 1, n} & set(range(1, n + 1))):
            for conf in (0.90, 0.95, 0.99, 0.9973):
                a = 1 - conf
                lo, hi = clopper_pearson(k, n, conf)
                assert lo == pytest.approx(float(st.beta.ppf(a / 2, k, n - k + 1)), rel=1e-12, abs=0)
                assert hi == pytest.approx(1.0 if k == n else float(st.beta.ppf(1 - a / 2, k + 1, n - k)),
                                           rel=1e-12, abs=0)
                assert lower_bound_success(k, n, conf) == pytest.approx(float(st.beta.ppf(1 - conf, k, n - k + 1)),
                                                                        rel=1e-12, abs=0)
        for p, conf in ((0.99, 0.90), (0.99, 0.95), (0.95, 0.90), (0.01, 0.90)):
            r = np.arange(1, n + 1)
            ok = np.flatnonzero(st.binom.cdf(r - 1, n, p) >= conf)
            assert order_statistic_rank(n, p, conf) == (int(r[ok[0]]) if ok.size else None)


def test_study_statistics_do_not_import_scipy_stats(tmp_path):
    # a fresh interpreter that runs a small serial study and its statistics never imports scipy.stats
    import subprocess
    import sys
    code = ("import sys\n"
            "from flightsim.dispersions import DispersionSpec\n"
            "from flightsim.study import Study\n"
            "from flightsim.study.toy import ToyFlight\n"
            f"Study(ToyFlight(), DispersionSpec.from_dict({SPEC!r}), 8, seed=3, out_dir={str(tmp_path / 's')!r}, "
            "workers=0, progress=False).run()\n"
            "print('scipy.stats' in sys.modules)\n")
    root = Path(__file__).resolve().parents[1]
    out = subprocess.run([sys.executable, "-c", code], cwd=root, capture_output=True, text=True, check=True,
                         env={**os.environ, "PYTHONPATH": str(root)})
    assert out.stdout.strip().splitlines()[-1] == "False"


def test_order_statistic_tolerance_bounds():
    # the maximum of n samples bounds the 99th percentile at 90 % confidence from n = 230 on (Wilks)
    assert order_statistic_rank(230, 0.99, 0.90) == 230
    assert order_statistic_rank(229, 0.99, 0.90) is None
    assert order_statistic_rank(299, 0.99, 0.95) == 299
    # with many samples the rank moves below the maximum; coverage check by simulation
    r = order_statistic_rank(1000, 0.99, 0.90)
    assert 990 < r < 1000
    rng = np.random.default_rng(0)
    achieved = binom.cdf(r - 1, 1000, 0.99)            # >= 0.90: the rank is discrete
    assert 0.90 <= achieved < binom.cdf(r, 1000, 0.99) and binom.cdf(r - 2, 1000, 0.99) < 0.90
    hits = np.mean([np.sort(rng.standard_normal(1000))[r - 1] >= 2.326348 for _ in range(2000)])
    assert hits == pytest.approx(achieved, abs=4 * np.sqrt(achieved * (1 - achieved) / 2000))
    lo, hi = tolerance_bounds(np.arange(1000.0), 0.99, 0.90)
    assert hi == r - 1 and lo == 1000 - r
    s = summarize(np.arange(1, 101.0))
    assert s["p50"] == 50.5 and s["std"] == pytest.approx(np.std(np.arange(1, 101.0), ddof=1))
    assert s["tolerance_upper_99/90"] is None
