"""The Monte Carlo study engine: batches of runs on this process, a local process pool or a Dask cluster.

    study = Study(flight_fn, spec, n_runs=1000, seed=2026, out_dir="out/mc")
    result = study.run()          # StudyResult: .table (DataFrame), .stats (dict), .history(run)

Execution (``workers``/``scheduler``):

* ``workers=0``: serially in this process (no isolation from a run that kills the interpreter);
* ``workers=None`` (default: all cores) or ``k``: a ``concurrent.futures.ProcessPoolExecutor``;
* ``scheduler="local"``: a Dask ``LocalCluster`` of ``workers`` processes started here, listening on 127.0.0.1;
  ``scheduler="tcp://host:port"`` or a ``dask.distributed.Client``: an existing Dask cluster.

Each run's dispersions come from its own generator ``SeedSequence(seed, spawn_key=(i,))`` and are drawn on the
worker, so a run's result does not depend on the executor, the batch size or the worker count.

Robustness: a run that raises, returns NaN, reports failure or exceeds ``timeout_s`` is a recorded failure
(``flightsim.study.worker``). A worker process that dies (os._exit, segfault, out of memory) breaks only the
batches it held: they are flown again alone, then run by run, and the run that kills its worker when flown alone
is recorded as a failure ("worker process died"). Finished runs are appended to ``runs.jsonl`` with fsync as
each batch finishes; ``resume=True`` runs only the runs missing from it (a study may also be extended to more runs
with the same seed). Ctrl-C stops the study after writing the tables and statistics of what has finished.

Limitation: the timeout is enforced inside the worker at Python bytecode boundaries; a flight function stuck in a
single long native call is not interrupted.
"""

from __future__ import annotations

import collections
import gc
import logging
import concurrent.futures as cf
import math
import multiprocessing
import os
import re
import sys
import time
from dataclasses import dataclass, field
from datetime import datetime, timezone
from pathlib import Path
from typing import Any, Callable

import numpy as np

from .. import __version__
from ..errors import InputError
from . import stats as _stats
from .store import REJECTED, RunStore, load_history, write_json_atomic
from .worker import init_worker, pool_task, run_batch

FlightFn = Callable[[list, list], list]
CONNECT_TIMEOUT_S = 8.0     # a Dask scheduler that does not answer in this time is refused (Dask's default is 30 s)


class StudyConfigurationError(InputError):
    """The study cannot fly at all: its first runs all failed with the same exception (a setting of the flight
    function, not a dispersed run's failure). Raised instead of recording N identical failures."""

    def __init__(self, runs: list, reason: str):
        self.runs = runs
        span = f"{runs[0]}-{runs[-1]}" if len(runs) > 1 else str(runs[0])
        super().__init__("study", f"runs {span}", "flights that can start",
                         f"all {len(runs)} failed with the same error, a configuration error rather than run "
                         f"failures; nothing was recorded: {reason}", problem="failed")


def check_scheduler_address(address, timeout_s: float = 5.0, handshake: bool = False) -> None:
    """Refuse a Dask scheduler address that is malformed, does not resolve or does not accept a TCP connection
    within ``timeout_s`` (InputError naming it); with ``handshake`` also one that does not answer as a Dask
    scheduler within ``timeout_s`` (a Dask client connects and disconnects). 'local' and Client objects are not
    checked here."""
    import socket
    import threading
    from urllib.parse import urlsplit

    if not isinstance(address, str) or address == "local":
        return
    accepted = "'local' or a Dask scheduler address tcp://HOST:PORT"
    text = address if "://" in address else "tcp://" + address
    try:
        u = urlsplit(text)
        host, port = u.hostname, u.port
    except ValueError as e:
        raise InputError("scheduler", address, accepted, str(e), problem="is not an address") from None
    if u.scheme not in ("tcp", "tls") or not host or port is None or u.path not in ("", "/"):
        raise InputError("scheduler", address, accepted, problem="is not an address")
    found: dict = {}

    def resolve():
        try:
            found["addr"] = socket.getaddrinfo(host, port, type=socket.SOCK_STREAM)
        except OSError as e:
            found["err"] = e
    t = threading.Thread(target=resolve, daemon=True)
    t.start()
    t.join(timeout_s)
    if "addr" not in found:
        why = found["err"].strerror if "err" in found and found["err"].strerror else "no answer"
        raise InputError("scheduler", address, accepted + " whose host resolves", f"host {host!r}: {why}",
                         problem="does not resolve")
    try:
        fam, typ, proto, _, sa = found["addr"][0]
        with socket.socket(fam, typ, proto) as sock:
            sock.settimeout(timeout_s)
            sock.connect(sa)
    except OSError as e:
        raise InputError("scheduler", address, "the address of a running Dask scheduler",
                         f"{e.strerror or type(e).__name__} connecting to {host}:{port}",
                         problem="does not answer") from None
    if handshake:
        res: dict = {}

        def hello():
            try:
                from distributed import Client
                Client(address, timeout=timeout_s).close()
                res["ok"] = True
            except BaseException as e:  # noqa: BLE001 - reported below
                res["err"] = e
        t = threading.Thread(target=hello, name="flightsim-scheduler-check", daemon=True)
        t.start()
        t.join(2 * timeout_s + 1.0)    # Dask's own timeout does not cover a peer that accepts and never answers
        if not res.get("ok"):
            e = res.get("err")
            why = f"{type(e).__name__}: {e}" if e is not None else f"no answer in {2 * timeout_s + 1:g} s"
            raise InputError("scheduler", address, "the address of a running Dask scheduler", " ".join(why.split()),
                             problem="does not answer as a Dask scheduler")
def _quiet_preload() -> None:
    try:
        _stats.preload()
    except Exception:  # noqa: BLE001 - an import error shows where the statistics import it again
        pass


def _strip_location(reason: str) -> str:
    return re.sub(r" at [^ ]+:\d+$", "", reason or "")


_LOST = "worker process died while flying this run (os._exit, crash or out of memory)"


@dataclass(frozen=True)
class _Task:
    runs: tuple
    exclusive: bool = False     # fly with nothing else in flight (suspected of killing its worker)


@dataclass(frozen=True)
class StudyResult:
    """What a study produced (immutable). Rebuild from disk with ``load_study(out_dir)``."""

    out_dir: Path
    records: tuple
    stats: dict
    meta: dict

    @property
    def table(self):
        """Per-run table (pandas DataFrame), one row per finished run, sorted by run index."""
        return records_to_table(self.records)

    def history(self, run: int) -> dict[str, np.ndarray]:
        rec = next((r for r in self.records if r["run"] == run), None)
        return {} if rec is None else load_history(self.out_dir, rec)

    def histories(self, status: str | None = "ok"):
        """Iterate (run, history dict) over the runs that returned histories (default: successful runs)."""
        cache: dict[str, Any] = {}
        for r in self.records:
            f = r.get("history_file")
            if not f or (status is not None and r["status"] != status):
                continue
            if f not in cache:
                cache.clear()
                with np.load(self.out_dir / f) as z:
                    cache[f] = {k: z[k] for k in z.files}
            pre = f"r{r['run']}/"
            yield r["run"], {k[len(pre):]: v for k, v in cache[f].items() if k.startswith(pre)}


def records_to_table(records) -> "Any":
    import pandas as pd

    df = pd.DataFrame(_table_rows(records))
    if len(df):
        df = df.sort_values("run").reset_index(drop=True)
    return df


def _table_rows(records) -> list[dict]:
    """One dict per record: the per-run table's row (``records_to_table``, ``write_table_csv``)."""
    rows = []
    metric_names = {k for r in records for k in r["metrics"]}
    draw_names = {k for r in records for k in r["draws"]}
    clash = metric_names & (draw_names | {"run", "seed", "spawn_key", "status", "reason", "wall_s", "worker",
                                          "outcome", "failure_class"})
    for r in records:
        row = {"run": r["run"], "seed": r["seed"], "spawn_key": str(tuple(r.get("spawn_key", [r["run"]]))),
               "status": r["status"], "reason": r["reason"], "wall_s": r["wall_s"], "worker": r.get("worker", "")}
        fc = _stats.failure_class(r)
        row["outcome"], row["failure_class"] = ("success" if not fc else "failure"), fc
        for k, v in r["metrics"].items():
            row[f"metric:{k}" if k in clash else k] = np.nan if v is None else v
        row.update(r["draws"])
        rows.append(row)
    return rows


def _csv_column(vals: list) -> list[str] | None:
    """A table column's cells as ``records_to_table(...).to_csv(index=False)`` writes them (pandas' type
    inference of a column built from Python values, then its CSV formatting; missing = None), or None for a mix
    this does not cover (the caller then writes the table with pandas):
    bool only -> True/False (with a missing cell: the column is object, missing empty); int only -> decimal;
    int and float (missing: NaN) -> float64, each value as numpy's shortest repr (Python's repr), NaN empty;
    str (missing empty) -> the text."""
    kinds = set()
    for v in vals:
        if v is None:
            kinds.add("none")
        elif isinstance(v, (bool, np.bool_)):
            kinds.add("bool")
        elif isinstance(v, (int, np.integer)):
            kinds.add("int")
        elif isinstance(v, (float, np.floating)):
            kinds.add("nan" if v != v else "float")
        elif isinstance(v, str):
            kinds.add("str")
        else:
            return None
    present = kinds - {"none", "nan"}
    if present <= {"int", "float"}:
        if kinds == {"int"}:
            if not all(-2**63 <= int(v) < 2**63 for v in vals):
                return None                      # beyond int64: pandas keeps another dtype
            return [str(int(v)) for v in vals]
        return ["" if v is None or v != v else repr(float(v)) for v in vals]
    if present == {"bool"}:
        return ["" if v is None or v != v else str(bool(v)) for v in vals]
    if present == {"str"}:
        return [v if isinstance(v, str) else "" for v in vals]
    return None


def write_table_csv(records, path) -> None:
    """The per-run table as CSV (the file ``records_to_table(records).to_csv(path, index=False)`` writes, to
    the byte: tests/test_montecarlo.py), without pandas (its import and writer are ~0.4 s of the study's last,
    single-core, second); a column of mixed types this does not reproduce falls back to pandas."""
    import csv

    rows = _table_rows(records)
    names = list(dict.fromkeys(k for r in rows for k in r))      # pandas' columns: in order of first appearance
    rows.sort(key=lambda r: r["run"])
    cols = [_csv_column([r.get(k) for r in rows]) for k in names]
    if not rows or any(c is None for c in cols):
        records_to_table(records).to_csv(path, index=False)
        return
    with open(path, "w", newline="") as fh:
        w = csv.writer(fh, lineterminator="\n")
        w.writerow(names)
        w.writerows(zip(*cols))


def compute_stats(records, meta: dict, success: Callable[[dict], bool] | None = None,
                  conf: float = 0.95, coverage: float = 0.99, tol_conf: float = 0.90) -> dict:
    n_req = int(meta["n_runs"])
    # in run order: the file holds the batches in the order they finished, and the sums below must not depend
    # on it (the statistics of a study are then the same, to the last bit, whatever its workers' timing)
    records = sorted((r for r in records if 0 <= r["run"] < n_req), key=lambda r: r["run"])
    ok = [r for r in records if r["status"] == "ok"]
    failed = [r for r in records if r["status"] != "ok"]
    names = sorted({k for r in ok for k in r["metrics"]})
    metrics = {}
    for k in names:
        vals = [r["metrics"].get(k) for r in ok]
        vals = np.array([np.nan if v is None else float(v) for v in vals])
        metrics[k] = _stats.summarize(vals, coverage, tol_conf)
    n_succ = sum(1 for r in ok if (success is None or bool(success(r["metrics"]))))
    reasons = collections.Counter(r["reason"].split(" at ")[0][:120] for r in failed)
    wall = sum(s.get("wall_s", 0.0) for s in meta.get("sessions", []))
    return {
        "runs": n_req, "finished": len(records), "completed": len(ok), "failed": len(failed),
        "missing": n_req - len({r["run"] for r in records}),
        "complete": {r["run"] for r in records} >= set(range(n_req)),
        "wall_time_s": wall,
        "flights_per_min": (60.0 * len(records) / wall) if wall > 0 else None,
        "seed": meta["seed"], "spec_digest": meta.get("spec_digest"),
        "success_definition": ("status ok" if success is None else "status ok and the study's success criterion"),
        "probability_of_success": _stats.success_summary(n_succ, len(records), conf),
        "failure_reasons": dict(reasons.most_common()),
        **_stats.outcome_summary(records),
        "metrics": metrics,
    }


def check_out_dir(out_dir, resume: bool, seed: int, spec_digest, n_runs: int, names=None) -> dict | None:
    """Check a study directory before anything is flown: a new study needs an empty or new directory, a resumed one
    a study there with the same seed and dispersions and no more runs than asked. Returns the resumed study's
    metadata (None for a new study). ``names`` maps the Python argument names to the caller's (e.g. CLI options)."""
    nm = {"out_dir": "out_dir", "resume": "resume", "seed": "seed", "spec": "spec", "n_runs": "n_runs"}
    nm.update(names or {})
    p = Path(out_dir)
    if p.exists() and not p.is_dir():
        raise InputError(nm["out_dir"], str(out_dir), "a directory (this is a file)", problem="is not a directory")
    store = RunStore(p)
    old = store.read_meta()
    if old is None and not store.runs_path.exists():
        return None
    if not resume:
        raise InputError(nm["out_dir"], str(out_dir), f"an empty or new directory, or {nm['resume']} to complete "
                         "the study it holds", problem="already holds a study")
    if old is None:
        raise InputError(nm["out_dir"], str(out_dir), "a study directory with study.json to resume",
                         problem="has runs.jsonl without study.json")
    if old.get("seed") != seed:
        raise InputError(nm["seed"], seed, f"{old.get('seed')!r} (the seed of the study being resumed)",
                         problem="differs")
    if old.get("spec_digest") != spec_digest:
        raise InputError(nm["spec"], "another dispersion specification", "the specification of the study being "
                         f"resumed ({old.get('spec_source') or old.get('spec_name')})", problem="is")
    if n_runs < old["n_runs"]:
        raise InputError(nm["n_runs"], n_runs, f">= {old['n_runs']} (the study being resumed)")
    return old


def load_study(out_dir: str | os.PathLike) -> StudyResult:
    """Read a (possibly partial) study back from its directory."""
    store = RunStore(out_dir)
    meta = store.read_meta()
    if meta is None:
        raise InputError("out_dir", str(out_dir), "a study directory containing study.json")
    recs = tuple(store.read_records())
    st_path = Path(out_dir) / "stats.json"
    import json
    st = json.loads(st_path.read_text()) if st_path.exists() else compute_stats(recs, meta)
    return StudyResult(Path(out_dir), recs, st, meta)


class Study:
    """A Monte Carlo study of ``n_runs`` flights (see the module docstring). Nothing runs until ``run()``.

    flight_fn:  ``flight_fn(draws: list[dict], run_indices: list[int]) -> list[dict]`` (``flightsim.study.worker``)
                picklable (module-level function or an instance of a module-level class) for pools and Dask.
    spec:       the dispersions, anything with ``draw_batch(run_indices, seed)`` and ``digest()``
                (``flightsim.dispersions.DispersionSpec``).
    batch_size: runs per call of the flight function (default: up to 64, at least 4 batches per worker).
    workers:    0 serial, None all cores, k processes (or Dask LocalCluster workers with scheduler="local").
    scheduler:  None | "local" | "tcp://address" | dask.distributed.Client.
    timeout_s:  wall-time budget per run (a batch of n gets n times it); None: no limit.
    success:    optional predicate on a successful run's metrics for the probability of success.
    threads_per_worker: numba threads per worker process; default: cores // workers for the local pool (so
                two workers on two cores do not each start two threads), unchanged for serial and Dask.
    mp_context: start method of the local pool: 'spawn' (safe with threads), 'forkserver', 'fork'; None (default):
                the flight function's ``start_method`` attribute if it has one, else 'spawn'. With 'fork' the
                flight function's ``prepare(spec, seed)`` (if it has one) runs in this process before the pool
                starts, so that the workers inherit what it built (``runs.wiring.mc_ascent.AscentMC``: its context and
                compiled code, no interpreter start-up, imports or cache loads per worker).
    """

    def __init__(self, flight_fn: FlightFn, spec, n_runs: int, seed: int, out_dir, batch_size: int | None = None,
                 workers: int | None = None, scheduler=None, timeout_s: float | None = None, resume: bool = False,
                 progress: bool = True, success: Callable[[dict], bool] | None = None, mp_context: str | None = None,
                 confidence: float = 0.95, threads_per_worker: int | None = None):
        if not callable(flight_fn):
            raise InputError("flight_fn", flight_fn, "a callable flight_fn(draws, run_indices) -> list of dicts")
        if not hasattr(spec, "draw_batch"):
            raise InputError("spec", type(spec).__name__, "a dispersion spec with draw_batch(run_indices, seed)")
        if isinstance(n_runs, bool) or not isinstance(n_runs, (int, np.integer)) or n_runs < 1:
            raise InputError("n_runs", n_runs, "an integer >= 1")
        if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
            raise InputError("seed", seed, "an integer >= 0")
        if batch_size is not None and (isinstance(batch_size, bool) or not isinstance(batch_size, (int, np.integer))
                                       or batch_size < 1):
            raise InputError("batch_size", batch_size, "an integer >= 1 or None")
        if workers is not None and (not isinstance(workers, (int, np.integer)) or workers < 0):
            raise InputError("workers", workers, "None (all cores), 0 (serial) or a positive integer")
        if timeout_s is not None and not (isinstance(timeout_s, (int, float)) and timeout_s > 0):
            raise InputError("timeout_s", timeout_s, "a positive number of seconds or None")
        explicit_context = mp_context is not None
        if mp_context is None:
            mp_context = getattr(flight_fn, "start_method", None) or "spawn"
        if mp_context not in multiprocessing.get_all_start_methods():
            raise InputError("mp_context", mp_context, f"one of {multiprocessing.get_all_start_methods()}")
        if not (0 < confidence < 1):
            raise InputError("confidence", confidence, "(0, 1)")
        if threads_per_worker is not None and (not isinstance(threads_per_worker, (int, np.integer))
                                               or threads_per_worker < 1):
            raise InputError("threads_per_worker", threads_per_worker, "an integer >= 1 or None")
        if not (scheduler is None or isinstance(scheduler, str) or hasattr(scheduler, "submit")):
            raise InputError("scheduler", type(scheduler).__name__, "None, 'local', 'tcp://host:port' or a "
                             "dask.distributed.Client")
        check_scheduler_address(scheduler, CONNECT_TIMEOUT_S)
        check = getattr(flight_fn, "check_spec", None)
        if callable(check):     # the flight function refuses dispersions it would not fly (misspelt names, units)
            check(spec)
        self.flight_fn, self.spec = flight_fn, spec
        self.n_runs, self.seed = int(n_runs), int(seed)
        self.out_dir = Path(out_dir)
        self.batch_size, self.timeout_s = batch_size, timeout_s
        self.workers = (os.cpu_count() or 1) if workers is None else int(workers)
        # A forked worker must not enter numba's threading layer: the GNU OpenMP layer terminates a child forked
        # from a process that has used it as soon as the child runs a parallel region, and the pool then loses
        # (and re-flies alone) every batch. So 'fork' goes with one numba thread per worker (a worker with one
        # thread runs the serial loops, flightsim.sim). Asked for explicitly, it sets that default and refuses
        # more; chosen by the flight function (AscentMC.start_method), it gives way to 'spawn' when the default
        # thread count (cores // workers) is above one.
        if mp_context == "fork" and scheduler is None and self.workers > 0:
            default_threads = max(1, (os.cpu_count() or 1) // self.workers)
            if explicit_context:
                if threads_per_worker is not None and threads_per_worker > 1:
                    raise InputError("threads_per_worker", threads_per_worker,
                                     "1 (or None) with mp_context='fork': a forked worker must not run numba's "
                                     "parallel loops; use mp_context='spawn' for more threads per worker")
                threads_per_worker = 1
            elif (threads_per_worker or default_threads) > 1:
                mp_context = "spawn"
        self.scheduler, self.resume, self.progress = scheduler, resume, progress
        self.success, self.mp_context, self.confidence = success, mp_context, confidence
        self.threads_per_worker = threads_per_worker

    # -- public ----------------------------------------------------------------------------------------------
    def run(self) -> StudyResult:
        store = RunStore(self.out_dir)
        meta = self._prepare(store)
        rejected = store.set_aside_bad_lines() if store.runs_path.exists() else []
        for lineno, why in rejected:   # reported, set aside (runs.rejected.jsonl) and flown again
            print(f"{store.runs_path}: line {lineno}: {why}; set aside in {REJECTED}, its run is flown again",
                  file=sys.stderr)
        records = store.read_records()
        done = {r["run"] for r in records}
        pending = [i for i in range(self.n_runs) if i not in done]
        executor = self._executor_name()
        session = {"started": datetime.now(timezone.utc).isoformat(timespec="seconds"), "executor": executor,
                   "wall_s": 0.0, "runs_finished": 0}
        if rejected:
            session["rejected_lines"] = [{"line": n, "why": w} for n, w in rejected]
        meta.setdefault("sessions", []).append(session)
        t0 = time.perf_counter()
        bar = self._bar(len(done))
        counts = {"failed": sum(1 for r in records if r["status"] != "ok")}
        # this session's first records are checked for a configuration error before they are stored
        check = {"on": True, "held": []}

        def store_records(records):
            store.append(records, self.seed)
            session["runs_finished"] += len(records)
            counts["failed"] += sum(1 for r in records if r["status"] != "ok")
            if bar is not None:
                bar.update(len(records))
                bar.set_postfix(failed=counts["failed"], refresh=False)

        def sink(records):
            if check["on"]:
                both = check["held"] + records
                if not self._config_check(both):
                    check["held"] = both   # a single failure so far: decided with the next record
                    return
                check["on"], check["held"] = False, []
                records = both
            store_records(records)

        store.open_for_append()
        if pending:
            store.write_meta(meta)
        interrupted = None
        try:
            if pending:
                tasks = [_Task(tuple(b)) for b in self._batches(pending)]
                if self.scheduler is not None:
                    self._run_dask(tasks, sink)
                elif self.workers == 0:
                    for t in tasks:
                        sink(run_batch(self.flight_fn, self.spec, self.seed, t.runs, self.timeout_s))
                else:
                    self._run_pool(tasks, sink)
        except BaseException as e:  # Ctrl-C or a fatal executor error: save the tables of what finished
            interrupted = e
        finally:
            if check["held"] and not isinstance(interrupted, StudyConfigurationError):
                store_records(check["held"])
            store.close()
            if bar is not None:
                bar.close()
            session["wall_s"] = time.perf_counter() - t0
            if session["runs_finished"] == 0 and not rejected:   # nothing happened: no empty session
                meta["sessions"].remove(session)
            store.write_meta(meta)
        try:
            result = self._finish(store, meta)
        except Exception:
            if interrupted is not None:
                raise interrupted from None
            raise
        if interrupted is not None:
            raise interrupted
        return result

    def _config_check(self, records: list) -> bool:
        """Stop the study (StudyConfigurationError) if its first runs -- the first batch, or the first two records
        when batches hold one run -- all failed with the same exception: that is a setting of the flight
        function (a step of 0, a frame that is not a multiple, a missing file), not N dispersed failures.
        Returns False while undecided (a single failed record that the next one decides)."""
        if any(r["status"] == "ok" for r in records):
            return True
        if len(records) < 2 and len(records) < self.n_runs:
            return False
        reasons = {_strip_location(r["reason"]) for r in records}
        if len(records) >= 2 and len(reasons) == 1 and next(iter(reasons)).startswith(
                ("exception ", "dispersion draw exception ")):
            raise StudyConfigurationError(sorted(r["run"] for r in records), records[0]["reason"])
        return True

    # -- setup -----------------------------------------------------------------------------------------------
    def _executor_name(self) -> str:
        if self.scheduler is not None:
            return "dask:" + (self.scheduler if isinstance(self.scheduler, str) else "client")
        return "serial" if self.workers == 0 else f"process-pool:{self.workers}"

    def _prepare(self, store: RunStore) -> dict:
        digest = self.spec.digest() if hasattr(self.spec, "digest") else None
        old = check_out_dir(self.out_dir, self.resume, self.seed, digest, self.n_runs)
        if old is not None:
            old["n_runs"] = self.n_runs
            return old
        units = self.spec.units() if hasattr(self.spec, "units") else {}
        return {"flightsim_version": __version__, "seed": self.seed, "n_runs": self.n_runs,
                "spec_digest": digest, "spec_name": getattr(self.spec, "name", ""),
                "spec_source": getattr(self.spec, "source", ""), "units": units,
                "flight_fn": getattr(self.flight_fn, "__qualname__", type(self.flight_fn).__qualname__),
                "timeout_s": self.timeout_s, "created": datetime.now(timezone.utc).isoformat(timespec="seconds")}

    def _batches(self, pending: list) -> list:
        """The pending runs in batches of ``_batch_size``, in run order; with two or more workers (a pool or Dask)
        and batches of at least 8 runs, the last ``workers`` batches are each split in two halves, so that the
        workers finish nearer together (the tail of a study where one worker flies its last batch while the
        other waits; about 1 s of the 20 s of a 1,000-run study with batches of 125). A run's result does not
        depend on its batch (``flightsim.study.worker.run_batch``), so neither do the study's records."""
        bs = self._batch_size(len(pending))
        batches = [pending[k:k + bs] for k in range(0, len(pending), bs)]
        w = max(1, self.workers or 1)
        if w >= 2 and bs >= 8 and len(batches) > w:
            tail = [r for b in batches[-w:] for r in b]
            batches = batches[:-w]
            h = math.ceil(len(tail) / (2 * w))
            batches += [tail[k:k + h] for k in range(0, len(tail), h)]
        return batches

    def _batch_size(self, n_pending: int) -> int:
        if self.batch_size is not None:
            return int(self.batch_size)
        w = max(1, self.workers)
        return int(max(1, min(64, math.ceil(n_pending / (4 * w)))))

    def _bar(self, initial: int):
        if not self.progress:
            return None
        from tqdm.auto import tqdm
        return tqdm(total=self.n_runs, initial=initial, unit="run", desc="monte carlo", smoothing=0.05,
                    dynamic_ncols=True)

    def _finish(self, store: RunStore, meta: dict) -> StudyResult:
        recs = tuple(store.read_records())
        st = compute_stats(recs, meta, self.success, self.confidence)
        write_json_atomic(self.out_dir / "stats.json", st)
        tmp = self.out_dir / "runs.csv.tmp"
        write_table_csv(recs, tmp)
        os.replace(tmp, self.out_dir / "runs.csv")
        try:
            import pyarrow  # noqa: F401
            records_to_table(recs).to_parquet(self.out_dir / "runs.parquet", index=False)
        except ImportError:
            pass
        except Exception:  # noqa: BLE001 - mixed-type columns: the CSV is the table of record
            pass
        return StudyResult(self.out_dir, recs, st, meta)

    # -- local process pool ----------------------------------------------------------------------------------
    def _preload_when_idle(self, n_inflight: int) -> None:
        """Once a worker has nothing to do (the tail of the study), import what the statistics need in a thread
        of this process (``stats.preload``): on an idle core, instead of after the last run."""
        if getattr(self, "_preload", None) is None and n_inflight < self.workers:
            import threading
            self._preload = threading.Thread(target=_quiet_preload, name="flightsim-stats-preload", daemon=True)
            self._preload.start()

    def _join_preload(self) -> None:
        """Wait for the preload thread (before a fork, whose child must not inherit a half-done import, and
        before the statistics)."""
        t = getattr(self, "_preload", None)
        if t is not None:
            t.join()

    def _new_pool(self):
        self._join_preload()
        ctx = multiprocessing.get_context(self.mp_context)
        threads = self.threads_per_worker or max(1, (os.cpu_count() or 1) // self.workers)
        import threading
        main = threading.current_thread() is threading.main_thread()
        return cf.ProcessPoolExecutor(max_workers=self.workers, mp_context=ctx, initializer=init_worker,
                                      initargs=(self.flight_fn, self.spec, threads,
                                                os.getpid() if self.mp_context in ("spawn", "fork") else None, main))

    def _run_pool(self, tasks: list[_Task], sink) -> None:
        queue = collections.deque(tasks)
        excl: collections.deque = collections.deque()
        prepare = getattr(self.flight_fn, "prepare", None)
        if self.mp_context == "fork" and callable(prepare):
            prepare(self.spec, self.seed)          # built once here, inherited by every forked worker
        if self.mp_context == "fork":
            # the objects that exist now stay out of the workers' garbage collections, which would otherwise
            # write to (and so copy) every page of the inherited heap
            gc.freeze()
        state = {"pool": self._new_pool()}
        inflight: dict[cf.Future, _Task] = {}
        limit = 2 * self.workers

        def probe() -> bool:
            try:
                state["pool"].submit(os.getpid).result()
                return True
            except cf.process.BrokenProcessPool:
                state["pool"].shutdown(wait=True, cancel_futures=True)
                state["pool"] = self._new_pool()
                try:
                    state["pool"].submit(os.getpid).result()
                    return True
                except cf.process.BrokenProcessPool:
                    return False

        self._probe = probe
        try:
            while queue or excl or inflight:
                pool = state["pool"]
                broken = False
                try:
                    # suspects fly alone; otherwise keep the pool busy (a task leaves its queue once submitted)
                    if excl and not inflight:
                        inflight[pool.submit(pool_task, self.seed, excl[0].runs, self.timeout_s)] = excl[0]
                        excl.popleft()
                    alone = any(t.exclusive for t in inflight.values())
                    while not excl and not alone and queue and len(inflight) < limit:
                        inflight[pool.submit(pool_task, self.seed, queue[0].runs, self.timeout_s)] = queue[0]
                        queue.popleft()
                    if not queue and not excl:
                        self._preload_when_idle(len(inflight))
                except cf.process.BrokenProcessPool:
                    broken = True      # a worker died since the last wait: handled below with the others
                if not broken and inflight:
                    done, _ = cf.wait(list(inflight), return_when=cf.FIRST_COMPLETED)
                    for f in done:
                        t = inflight.pop(f)
                        try:
                            sink(f.result())
                        except cf.process.BrokenProcessPool:
                            broken = True
                            self._lost(t, excl, sink)
                if broken:
                    # every other task of the broken pool is lost too: all are suspects now
                    for f, t in list(inflight.items()):
                        try:
                            sink(f.result())
                        except cf.process.BrokenProcessPool:
                            self._lost(t, excl, sink)
                    inflight.clear()
                    if state["pool"] is pool:
                        pool.shutdown(wait=True, cancel_futures=True)
                        state["pool"] = self._new_pool()
        except BaseException:
            state["pool"].shutdown(wait=False, cancel_futures=True)
            raise
        else:
            state["pool"].shutdown(wait=True)
        finally:
            self._probe = None
            self._join_preload()
            self._preload = None
            if self.mp_context == "fork":
                gc.unfreeze()

    def _lost(self, t: _Task, excl: collections.deque, sink) -> None:
        """A task whose worker died. Flown with others: fly it alone (it may be innocent). Alone and still dying:
        a batch is split into single runs; a single run is recorded as a failure with its draws."""
        if not t.exclusive:
            excl.append(_Task(t.runs, exclusive=True))
        elif len(t.runs) > 1:
            excl.extend(_Task((i,), exclusive=True) for i in t.runs)
        else:
            self._check_executor_alive()
            from ..dispersions import flat_scalars
            try:
                d = flat_scalars({k: v for k, v in self.spec.draw_batch([t.runs[0]], self.seed)[0].items() if k != "run"})
            except Exception:  # noqa: BLE001
                d = {}
            sink([{"run": t.runs[0], "status": "failed", "reason": _LOST, "metrics": {}, "draws": d,
                   "history": None, "wall_s": 0.0, "worker": ""}])

    def _check_executor_alive(self) -> None:
        """Before blaming a run for its worker's death, check that a fresh worker can run anything at all."""
        probe = getattr(self, "_probe", None)
        if probe is not None and not probe():
            raise RuntimeError("the study's worker processes die even on an empty task (cannot start? a script "
                               "using process pools needs `if __name__ == '__main__':`); finished runs are saved, "
                               "resume=True continues")

    # -- Dask ------------------------------------------------------------------------------------------------
    def _client(self):
        import dask
        from distributed import Client, LocalCluster

        if not isinstance(self.scheduler, str):
            return self.scheduler, None
        if self.scheduler == "local":
            # a run that kills its worker is retried by our own isolation, not by the scheduler
            with dask.config.set({"distributed.scheduler.allowed-failures": 0}):
                cluster = LocalCluster(n_workers=max(1, self.workers), threads_per_worker=1, processes=True,
                                       host="127.0.0.1", dashboard_address=None, silence_logs=logging.CRITICAL)
            client = Client(cluster)
            return client, cluster
        check_scheduler_address(self.scheduler, CONNECT_TIMEOUT_S)
        try:
            return Client(self.scheduler, timeout=CONNECT_TIMEOUT_S), None
        except (OSError, TimeoutError) as e:
            raise InputError("scheduler", self.scheduler, "the address of a running Dask scheduler",
                             f"{type(e).__name__}: {e}", problem="does not answer") from None

    def _run_dask(self, tasks: list[_Task], sink) -> None:
        from distributed import as_completed
        from distributed.client import FutureCancelledError
        from distributed.scheduler import KilledWorker

        client, cluster = self._client()
        own_client = isinstance(self.scheduler, str)

        def probe() -> bool:
            try:
                client.submit(os.getpid, pure=False).result(timeout=120)
                return True
            except Exception:  # noqa: BLE001
                return False

        self._probe = probe
        from .dask_plugin import StudyPlugin, dask_task

        token = os.urandom(6).hex()
        plugin = StudyPlugin(token, self.flight_fn, self.spec, self.threads_per_worker,
                             watch_pid=os.getpid() if cluster is not None else None)
        try:
            # installed on every worker, and re-installed on restarted ones (scattered data dies with a worker)
            client.register_plugin(plugin)
            nw = max(1, len(client.scheduler_info().get("workers", {})) or self.workers)
            limit = 2 * nw
            queue = collections.deque(tasks)
            excl: collections.deque = collections.deque()
            inflight: dict = {}
            ac = as_completed()

            def submit(t):
                f = client.submit(dask_task, token, self.seed, list(t.runs), self.timeout_s, pure=False,
                                  key=f"flightsim-runs-{t.runs[0]}-{len(t.runs)}-{os.urandom(4).hex()}")
                inflight[f] = t
                ac.add(f)

            while queue or excl or inflight:
                if excl and not inflight:
                    submit(excl.popleft())
                alone = any(t.exclusive for t in inflight.values())
                while not excl and not alone and queue and len(inflight) < limit:
                    submit(queue.popleft())
                f = next(ac)
                t = inflight.pop(f)
                try:
                    sink(f.result())
                except (KilledWorker, FutureCancelledError):
                    self._lost(t, excl, sink)
                finally:
                    f.release()
        except KeyboardInterrupt:
            try:
                client.cancel(list(inflight))
            except Exception:  # noqa: BLE001
                pass
            raise
        finally:
            self._probe = None
            try:
                client.unregister_worker_plugin(plugin.name)
            except Exception:  # noqa: BLE001 - the cluster may be gone
                pass
            if own_client:
                client.close()
                if cluster is not None:
                    cluster.close()
