"""Where a Monte Carlo worker's compiled code spends its time, by function, with ``perf``:

    python runs/bench/mc_perf.py [N] [--out DATA]      # perf record of one batch of N (default 125); top functions
    python runs/bench/mc_perf.py --callers NRT_incref [--out DATA]    # which functions call a leaf function

Flies a warm-up batch of 2, then one batch of N dispersed ascents (seed 2026, default spec) in this process with
one numba thread, as a study's worker does (``flightsim.study.worker.run_batch``), under ``perf record -F 1999``
attached to this process for that batch only. numba's JIT code has no symbols for perf; this script writes the
map perf reads (``/tmp/perf-PID.map``): the names of the functions in the object code of numba's disk cache
(the ELF objects inside the ``.nbc`` files, listed by ``nm``) and their addresses in this process (the JIT
engine's symbol lookup). Functions inlined by numba or LLVM are counted in their caller.

``--callers SYMBOL`` records with the first 64 bytes of the user stack per sample and attributes the samples of
a leaf function (one that keeps the return address on top of the stack, as numba's ``NRT_incref`` /
``NRT_decref``) to the function it returns to. Needs ``perf`` and ``nm`` (binutils); the last line is a JSON
object of the top entries. CPU shares depend on the machine's load: compare within one run.
"""

from __future__ import annotations

import argparse
import bisect
import collections
import glob
import json
import os
import re
import struct
import subprocess
import sys
import tempfile
import time
from pathlib import Path

if __package__ in (None, ""):
    sys.path.insert(0, str(Path(__file__).resolve().parents[2]))


def _elf_objects(data: bytes):
    """The ELF objects embedded in a numba cache file (``.nbc``: a pickle holding the object code)."""
    i = 0
    while True:
        i = data.find(b"\x7fELF", i)
        if i < 0:
            return
        try:
            shoff = struct.unpack_from("<Q", data, i + 0x28)[0]
            shentsize, shnum = struct.unpack_from("<HH", data, i + 0x3A)
            end = i + shoff + shentsize * shnum
            if 0 < end - i < 500_000_000 and end <= len(data):
                yield data[i:end]
        except struct.error:
            pass
        i += 4


def _cached_function_names(cache_dir: str) -> set[str]:
    names: set[str] = set()
    for fn in glob.glob(os.path.join(cache_dir, "**", "*.nbc"), recursive=True):
        for obj in _elf_objects(Path(fn).read_bytes()):
            with tempfile.NamedTemporaryFile(suffix=".o") as tf:
                tf.write(obj)
                tf.flush()
                out = subprocess.run(["nm", "--defined-only", tf.name], capture_output=True, text=True).stdout
            for line in out.splitlines():
                p = line.split()
                if len(p) == 3 and p[1] in "tTwW":
                    names.add(p[2])
    return names


def write_perf_map() -> Path:
    """/tmp/perf-PID.map of the numba functions loaded in this process (address, size to the next one, name)."""
    from numba.core.registry import cpu_target
    eng = cpu_target.target_context.codegen()._engine
    syms: dict[int, str] = {}
    for nm in _cached_function_names(os.environ["NUMBA_CACHE_DIR"]):
        try:
            a = eng.get_function_address(nm)
        except Exception:  # noqa: BLE001 - a name of an object not loaded here
            a = 0
        if a:
            syms.setdefault(a, nm)
    ad = sorted(syms)
    path = Path(f"/tmp/perf-{os.getpid()}.map")
    with path.open("w") as fh:
        for i, a in enumerate(ad):
            size = min((ad[i + 1] - a) if i + 1 < len(ad) else 0x10000, 0x80000)
            fh.write(f"{a:x} {size:x} {syms[a]}\n")
    return path


def short(name: str) -> str:
    """A numba symbol without its mangled signature: module.function (``_ZN9flightsim6kernel4_rk4B3v61...``)."""
    if name.startswith("cfunc."):
        return "cfunc." + short(name[6:])
    if not name.startswith("_ZN"):
        return name[:80]
    s, out = name[3:], []
    while s and s[0].isdigit():
        m = re.match(r"\d+", s)
        n = int(m.group(0))
        out.append(s[m.end():m.end() + n])
        s = s[m.end() + n:]
    return ".".join(out) if out else name[:80]


def _callers(data: str, pid: int, symbol: str) -> collections.Counter:
    """Samples of the leaf function ``symbol`` by the function their return address (top of the user stack)
    lies in, from ``perf script -D`` of a recording with ``--call-graph dwarf,64``."""
    syms = []
    for line in open(f"/tmp/perf-{pid}.map"):
        a, s, n = line.split(None, 2)
        syms.append((int(a, 16), int(s, 16), n.strip()))
    syms.sort()
    starts = [s[0] for s in syms]
    lo = [s for s in syms if s[2] == symbol]
    if not lo:
        raise SystemExit(f"{symbol} is not in the perf map")

    def where(a):
        i = bisect.bisect_right(starts, a) - 1
        return short(syms[i][2]) if i >= 0 and a < syms[i][0] + syms[i][1] else "?"
    dump = subprocess.run(["perf", "script", "-i", data, "-D"], capture_output=True, text=True).stdout
    raw: list[int] = []
    ip = 0
    out: collections.Counter = collections.Counter()
    for line in dump.splitlines():
        if line.startswith(". ... raw event"):
            raw = []
        elif line.startswith(".  ") and ":" in line[:10]:
            raw += [int(h, 16) for h in line[9:9 + 48].split()]
        elif "PERF_RECORD_SAMPLE" in line:
            m = re.search(r": (0x[0-9a-f]+) period", line)
            ip = int(m.group(1), 16) if m else 0
        elif line.startswith("... ustack: size"):
            m = re.search(r"offset (0x[0-9a-f]+)", line)
            if m and any(a <= ip < a + s for a, s, _ in lo):
                off = int(m.group(1), 16) + 8           # after the size word: the stack pointer's word
                out[where(int.from_bytes(bytes(raw[off:off + 8]), "little"))] += 1
    return out


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("runs", nargs="?", type=int, default=125)
    p.add_argument("--out", default=None, help="perf data file (default: a temporary file)")
    p.add_argument("--callers", default=None, metavar="SYMBOL")
    p.add_argument("--top", type=int, default=25)
    a = p.parse_args(argv)
    import numba
    numba.set_num_threads(1)
    from flightsim.dispersions import load_spec
    from flightsim.study import worker as W
    from runs.commands.montecarlo import DEFAULT_SPEC
    from runs.wiring import mc_ascent as MA
    f = MA.AscentMC.design(dt=0.1, record_dt=0.1)
    spec = load_spec(DEFAULT_SPEC)
    W.run_batch(f, spec, 2026, [0, 1])                 # load the compiled code
    data = a.out or tempfile.mkstemp(suffix=".perf.data")[1]
    cg = ["--call-graph", "dwarf,64"] if a.callers else []
    rec = subprocess.Popen(["perf", "record", "-F", "1999", *cg, "-p", str(os.getpid()), "-o", data],
                           stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    time.sleep(1.0)                                    # perf attached
    c = time.process_time()
    W.run_batch(f, spec, 2026, list(range(a.runs)))
    cpu = time.process_time() - c
    rec.send_signal(2)
    rec.wait()
    write_perf_map()
    print(f"batch of {a.runs}: {1e3 * cpu / a.runs:.2f} CPU-ms per flight, load {os.getloadavg()[0]:.1f}; perf data {data}")
    if a.callers:
        cnt = _callers(data, os.getpid(), a.callers)
        tot = sum(cnt.values())
        for k, v in cnt.most_common(a.top):
            print(f"{100 * v / max(tot, 1):6.1f} %  {k}")
        print(json.dumps({"symbol": a.callers, "samples": tot, "callers": dict(cnt.most_common(a.top))}))
        return 0
    rep = subprocess.run(["perf", "report", "-i", data, "--no-children", "--sort", "sym", "--stdio", "-g", "none"],
                         capture_output=True, text=True).stdout
    top = []
    for line in rep.splitlines():
        m = re.match(r"\s+([0-9.]+)%\s+\[(.)\]\s+(\S+)", line)
        if m:
            top.append((float(m.group(1)), short(m.group(3))))
    for pct, nm in top[:a.top]:
        print(f"{pct:6.2f} %  {nm}")
    print(json.dumps({"runs": a.runs, "cpu_ms_per_flight": round(1e3 * cpu / a.runs, 2),
                      "load_avg_1min": round(os.getloadavg()[0], 2), "top": top[:a.top]}))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
