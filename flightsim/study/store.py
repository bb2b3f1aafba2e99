"""The study's files in its output directory (written by the parent process only).

* ``study.json``  what the study is: seed, number of runs, dispersion digest and units, sessions (wall time).
* ``runs.jsonl``  one JSON line per finished run, appended and fsync'ed as each batch finishes, so a study killed
  at any moment keeps every run it had finished; a torn last line (SIGKILL during a write) is ignored on reading
  and cut off before appending again. A line that is not valid JSON or lacks a field of a final record (run,
  status 'ok'/'failed', reason, metrics, draws) does not count: ``read_records`` reports it with its line number
  (``RunStore.problems``) and its run is flown again; ``set_aside_bad_lines`` moves such lines to
  ``runs.rejected.jsonl`` (with their line numbers) before a resumed study appends.
* ``histories/h_<first run>_<token>.npz``  the small time histories a batch returned, keys ``r<run>/<name>``,
  written (atomically, by rename) before the lines that point to them.
* ``runs.csv`` (+ ``runs.parquet`` when pyarrow is installed) and ``stats.json``, written at the end (and on
  Ctrl-C) from the JSON lines.
"""

from __future__ import annotations

import json
import math
import os
import secrets
from pathlib import Path

import numpy as np

RUNS = "runs.jsonl"
REJECTED = "runs.rejected.jsonl"
STATUSES = ("ok", "failed")
META = "study.json"
HIST_DIR = "histories"


def _json_default(o):
    if isinstance(o, np.generic):
        return o.item()
    if isinstance(o, np.ndarray):
        return o.tolist()
    raise TypeError(type(o).__name__)


def _clean(v):
    if isinstance(v, float) and not math.isfinite(v):
        return None
    return v


def sanitize(obj):
    """Replace non-finite floats by None (JSON null), recursively."""
    if isinstance(obj, dict):
        return {k: sanitize(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [sanitize(v) for v in obj]
    if isinstance(obj, (float, np.floating)) and not math.isfinite(float(obj)):
        return None
    return obj


def record_problem(rec) -> str:
    """Why a parsed runs.jsonl line is not a final record ('' if it is one)."""
    if not isinstance(rec, dict):
        return f"not a record (a JSON {type(rec).__name__})"
    run = rec.get("run")
    if isinstance(run, bool) or not isinstance(run, int) or run < 0:
        return f"no valid run index (run = {run!r})"
    missing = [k for k in ("status", "reason", "metrics", "draws", "seed", "wall_s") if k not in rec]
    if missing:
        return f"incomplete record of run {run} (no {', '.join(missing)})"
    if rec["status"] not in STATUSES:
        return f"run {run}: status {rec['status']!r} (expected one of {list(STATUSES)})"
    if not isinstance(rec["metrics"], dict) or not isinstance(rec["draws"], dict):
        return f"run {run}: metrics and draws must be objects"
    if not isinstance(rec["reason"], str):
        return f"run {run}: reason must be a string"
    return ""


def write_json_atomic(path: Path, obj) -> None:
    tmp = path.with_suffix(path.suffix + ".tmp")
    with tmp.open("w") as fh:
        json.dump(sanitize(obj), fh, indent=1, default=_json_default, allow_nan=False)
        fh.flush()
        os.fsync(fh.fileno())
    os.replace(tmp, path)


class RunStore:
    """Append-only record of finished runs in ``out_dir``."""

    def __init__(self, out_dir: str | os.PathLike):
        self.dir = Path(out_dir)
        self.runs_path = self.dir / RUNS
        self.meta_path = self.dir / META
        self._fh = None

    # -- reading ---------------------------------------------------------------------------------------------
    def exists(self) -> bool:
        return self.meta_path.exists() or self.runs_path.exists()

    def read_meta(self) -> dict | None:
        if not self.meta_path.exists():
            return None
        try:
            meta = json.loads(self.meta_path.read_text())
        except (json.JSONDecodeError, UnicodeDecodeError) as e:
            from ..errors import InputError
            raise InputError(str(self.meta_path), "unreadable", "the study's metadata as JSON (restore it, or start "
                             "the study in a new directory)", str(e), problem="is") from None
        if not isinstance(meta, dict) or not isinstance(meta.get("n_runs"), int) or "seed" not in meta:
            from ..errors import InputError
            raise InputError(str(self.meta_path), "incomplete", "the study's metadata with n_runs and seed",
                             problem="is")
        return meta

    def read_records(self) -> list[dict]:
        """Every valid final record, first occurrence of each run kept (a run is never counted twice). Lines that
        are not records are listed in ``self.problems`` as (line number, why); a torn last line is not."""
        self.problems = []
        if not self.runs_path.exists():
            return []
        out, seen = [], set()
        with self.runs_path.open("rb") as fh:
            for lineno, raw in enumerate(fh, start=1):
                if not raw.endswith(b"\n"):
                    break  # torn last line of a killed study (cut before appending)
                if not raw.strip():
                    continue
                try:
                    rec = json.loads(raw)
                except (json.JSONDecodeError, UnicodeDecodeError):
                    self.problems.append((lineno, "not valid JSON"))
                    continue
                why = record_problem(rec)
                if why:
                    self.problems.append((lineno, why))
                    continue
                if rec["run"] in seen:
                    continue
                seen.add(rec["run"])
                out.append(rec)
        return out

    def set_aside_bad_lines(self) -> list[tuple[int, str]]:
        """Move the lines ``read_records`` did not accept (bad JSON, incomplete records) to
        ``runs.rejected.jsonl`` (each with its line number and why) and rewrite ``runs.jsonl`` without them
        (atomically). Returns the problems that were set aside."""
        self.read_records()
        probs = list(self.problems)
        if not probs:
            return []
        bad = {n for n, _ in probs}
        keep, rejected = [], []
        with self.runs_path.open("rb") as fh:
            for lineno, raw in enumerate(fh, start=1):
                if lineno in bad:
                    rejected.append(json.dumps({"line": lineno, "why": dict(probs)[lineno],
                                                "text": raw.decode("utf-8", "replace").rstrip("\n")}) + "\n")
                else:
                    keep.append(raw)
        with (self.dir / REJECTED).open("a") as fh:
            fh.writelines(rejected)
            fh.flush()
            os.fsync(fh.fileno())
        tmp = self.runs_path.with_suffix(".jsonl.tmp")
        with tmp.open("wb") as fh:
            fh.writelines(keep)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, self.runs_path)
        return probs

    # -- writing ---------------------------------------------------------------------------------------------
    def open_for_append(self) -> None:
        self.dir.mkdir(parents=True, exist_ok=True)
        (self.dir / HIST_DIR).mkdir(exist_ok=True)
        if self.runs_path.exists():  # cut a torn last line before appending
            data = self.runs_path.read_bytes()
            end = data.rfind(b"\n") + 1
            if end != len(data):
                with self.runs_path.open("r+b") as fh:
                    fh.truncate(end)
        self._fh = self.runs_path.open("ab")

    def close(self) -> None:
        if self._fh is not None:
            self._fh.close()
            self._fh = None

    def write_meta(self, meta: dict) -> None:
        self.dir.mkdir(parents=True, exist_ok=True)
        write_json_atomic(self.meta_path, meta)

    def append(self, records: list[dict], seed: int) -> list[dict]:
        """Store a finished batch: its histories first, then one line per run, then fsync. Returns the lines."""
        hist = {f"r{r['run']}/{k}": v for r in records if r.get("history") for k, v in r["history"].items()}
        hfile = None
        if hist:
            first = min(r["run"] for r in records)
            hfile = f"{HIST_DIR}/h_{first:07d}_{secrets.token_hex(4)}.npz"
            tmp = self.dir / (hfile + ".tmp.npz")
            np.savez(tmp, **hist)      # stored, not deflated: half the CPU of savez_compressed, 1.4 x the bytes
            os.replace(tmp, self.dir / hfile)
        lines = []
        for r in records:
            line = {"run": r["run"], "seed": seed, "spawn_key": [r["run"]], "status": r["status"],
                    "reason": r["reason"], "wall_s": r["wall_s"], "worker": r.get("worker", ""),
                    "metrics": {k: _clean(v) for k, v in r["metrics"].items()},
                    "draws": {k: _clean(v) for k, v in r["draws"].items()},
                    "history_file": hfile if r.get("history") else None}
            lines.append(line)
        payload = b"".join(json.dumps(x, default=_json_default, allow_nan=False).encode() + b"\n" for x in lines)
        self._fh.write(payload)
        self._fh.flush()
        os.fsync(self._fh.fileno())
        return lines


def load_history(out_dir: str | os.PathLike, record: dict) -> dict[str, np.ndarray]:
    """The time histories a run returned ({} if none)."""
    f = record.get("history_file")
    if not f:
        return {}
    pre = f"r{record['run']}/"
    with np.load(Path(out_dir) / f) as z:
        return {k[len(pre):]: z[k] for k in z.files if k.startswith(pre)}
