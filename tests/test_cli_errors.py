"""Bad input on the command line (issue 14): one line on stderr naming the option or file, the value and what is
accepted, exit status 2, no traceback (``--debug`` shows it), every argument checked before any flight is flown.
And the Monte Carlo study's robustness: a configuration error stops the study, ``complete`` only with every run,
``--resume`` reports and re-flies bad lines of runs.jsonl, workers exit when their parent is killed.

Every command is run as a subprocess (``sys.executable -m runs.cli``), as a user runs it. No timing assertion is
tight: the checks run in about a second, the tests allow a minute (a busy machine)."""

from __future__ import annotations

import json
import os
import re
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest

from flightsim.dispersions import DispersionSpec
from flightsim.errors import InputError
from flightsim.study import Study, load_study
from flightsim.study.engine import StudyConfigurationError, compute_stats
from flightsim.study.toy import ToyFlight

ROOT = Path(__file__).resolve().parents[1]
SPEC_FILE = ROOT / "vehicles" / "dispersions" / "default.toml"


def _cli(args, cwd, timeout=240, env_extra=None):
    env = dict(os.environ, PYTHONPATH=str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", ""), MPLBACKEND="Agg")
    env.update(env_extra or {})
    return subprocess.run([sys.executable, "-m", "runs.cli", *args], cwd=cwd, env=env, capture_output=True,
                          text=True, timeout=timeout)


def _one_line_error(p, *fragments):
    lines = [ln for ln in p.stderr.splitlines() if ln.strip()]
    assert p.returncode == 2, (p.returncode, p.stdout[-2000:], p.stderr[-3000:])
    assert "Traceback" not in p.stderr, p.stderr
    assert len(lines) == 1, p.stderr
    for f in fragments:
        assert f in lines[0], (f, lines[0])
    assert p.stdout.strip() == "", p.stdout          # refused before anything ran (no summary, no progress)
    return lines[0]


@pytest.fixture()
def files(tmp_path):
    (tmp_path / "a_file").write_text("x")
    (tmp_path / "corrupt.json").write_text('{"theta_f_rad": 1.5, ')
    (tmp_path / "wrong.json").write_text('{"something": 1}')
    (tmp_path / "bad.toml").write_text("[vehicle\n")
    s = SPEC_FILE.read_text()
    (tmp_path / "misspelt.toml").write_text(s.replace("[vehicle.engines.core]", "[vehicle.engines.cor]"))
    model = next(ln for ln in s.splitlines() if ln.startswith("model = ") and "design_scaled" in ln)
    neg = s.replace(model, 'model = "design_scaled"\ndesign = "van69"\n'
                           'scale = { dist = "normal", mean = -0.8, std = 0.25, unit = "1" }', 1)
    assert neg != s
    (tmp_path / "negwind.toml").write_text(neg)
    veh = tmp_path / "veh"
    veh.mkdir()
    for f in (ROOT / "vehicles" / "simple").iterdir():
        (veh / f.name).write_bytes(f.read_bytes())
    (veh / "vehicle.toml").write_text((veh / "vehicle.toml").read_text().replace(
        'mass = [800.0, "kg"]', 'mass = [-800.0, "kg"]'))
    mis = tmp_path / "mis"
    mis.mkdir()
    (mis / "mission.toml").write_text((ROOT / "vehicles" / "als" / "mission.toml").read_text().replace(
        'latitude = [34.63, "deg"]', 'latitude = [200.0, "deg"]'))
    ro = tmp_path / "readonly"
    ro.mkdir()
    study = tmp_path / "study"
    study.mkdir()
    (study / "study.json").write_text('{"n_runs": 4, "seed": 2026, "spec_digest": "x"}')
    return tmp_path


CASES = [
    # (argv, fragments the one line must contain)
    (["ascent", "--wind-scale", "-1"], ["--wind-scale", "-1.0", "[0, 10]"]),
    (["ascent", "--qalpha-limit", "0"], ["--qalpha-limit", "0.0"]),
    (["ascent", "--dt", "0"], ["--dt", "0.0"]),
    (["ascent", "--dt", "0.03"], ["--dt", "0.03", "dividing"]),
    (["ascent", "--dt", "nan"], ["--dt", "nan"]),
    (["ascent", "--thrust-scale", "-1"], ["--thrust-scale"]),
    (["ascent", "--theta-f", "120"], ["--theta-f", "120"]),
    (["ascent", "--vehicle", "alss"], ["--vehicle", "alss", "did you mean 'als'"]),
    (["ascent", "--wind", "van96"], ["--wind", "van96", "did you mean 'van69'"]),
    (["ascent", "--vehicle", "{files}/veh"], ["vehicle.toml", ".mass", "-800"]),
    (["ascent", "--mission", "{files}/mis"], ["launch.latitude", "200"]),
    (["ascent", "--out", "{files}/a_file"], ["--out", "a_file", "not a directory"]),
    (["ascent", "--out", "/proc/flightsim/out"], ["--out", "/proc/flightsim/out", "not writable"]),
    (["ascent", "--design", "{files}/missing.json"], ["--design", "missing.json", "does not exist"]),
    (["ascent", "--design", "{files}/corrupt.json"], ["--design", "corrupt.json", "JSON"]),
    (["ascent", "--design", "{files}/wrong.json"], ["--design", "wrong.json", "design"]),
    (["ascent", "--runs", "3"], ["unrecognized arguments: --runs 3"]),
    (["ascent", "--dt", "abc"], ["--dt", "invalid float value: 'abc'"]),
    (["montecarlo", "--runs", "0"], ["--runs", "0", "[1, "]),
    (["montecarlo", "--runs", "-5"], ["--runs", "-5"]),
    (["montecarlo", "--dt", "0"], ["--dt", "0.0"]),
    (["montecarlo", "--record-dt", "0.15"], ["--record-dt", "0.15", "multiple"]),
    (["montecarlo", "--record-dt", "0"], ["--record-dt", "0.0"]),
    (["montecarlo", "--batch-size", "0"], ["--batch-size", "0"]),
    (["montecarlo", "--replan", "--replan-time", "0"], ["--replan-time", "0.0", "(0, 1000) s"]),
    (["montecarlo", "--relief", "none"], ["--relief", "invalid choice: 'none'"]),
    (["montecarlo", "--workers", "-1"], ["--workers", "-1"]),
    (["montecarlo", "--timeout", "0"], ["--timeout", "0.0"]),
    (["montecarlo", "--seed", "-1"], ["--seed", "-1"]),
    (["montecarlo", "--spec", "{files}/missing.toml"], ["--spec", "missing.toml", "does not exist"]),
    (["montecarlo", "--spec", "{files}/bad.toml"], ["bad.toml", "TOML"]),
    (["montecarlo", "--spec", "{files}/misspelt.toml"], ["vehicle.engines.cor.thrust_scale",
                                                         "did you mean 'vehicle.engines.core.thrust_scale'"]),
    (["montecarlo", "--spec", "{files}/negwind.toml"], ["wind.profile.scale", "normal mean -0.8"]),
    (["montecarlo", "--out", "{files}/study"], ["--out", "already holds a study", "--resume"]),
    (["montecarlo", "--out", "{files}/a_file"], ["--out", "not a directory"]),
    (["montecarlo", "--size-reserve", "--out", "{files}/a_file"], ["--out", "--size-reserve", "holds no study"]),
    (["montecarlo", "--size-reserve", "--size-runs", "0", "--out", "{files}/study"], ["--size-runs", "0"]),
    (["montecarlo", "--size-reserve", "--probability", "1.5", "--out", "{files}/study"], ["--probability", "1.5"]),
    (["montecarlo", "--scheduler", "tcp://127.0.0.1:1"], ["--scheduler", "127.0.0.1:1", "does not answer"]),
    (["montecarlo", "--scheduler", "no-such-host.invalid:8786"], ["--scheduler", "no-such-host.invalid"]),
    (["montecarlo", "--scheduler", "http//wrong"], ["--scheduler", "http//wrong"]),
    (["design", "--dt", "5"], ["--dt", "5.0", "[0.1, 1]"]),
    (["design", "--wind-scale", "-0.6"], ["--wind-scale"]),
    (["design", "--wind-profile", "van96"], ["--wind-profile", "van96"]),
    (["design", "--tracking", "--step-law"], ["--step-law", "--tracking"]),
    (["design", "--law-accel", "--no-law-accel"], ["--no-law-accel", "--law-accel"]),
    (["replan", "--qalpha-min", "5000"], ["--qalpha-max", "--qalpha-min"]),
    (["replan", "--times", "-1"], ["--times", "-1.0"]),
    (["replan", "--design-shape", "88", "14", "45"], ["--design-shape ALPHA_2", "45"]),
    (["replan", "--budget", "0"], ["--budget"]),
    (["replan", "--qalpha-ceiling", "0"], ["--qalpha-ceiling", "psf-deg"]),
    (["nesc", "--case", "abc"], ["--case", "'abc'", "1-10"]),
    (["nesc", "--case", "11"], ["--case", "'11'"]),
    (["nesc", "--dt", "-0.01"], ["--dt"]),
    (["atmospheric", "--t-final", "-5"], ["--t-final", "-5.0"]),
    (["atmospheric", "--t-final", "100", "--t-end", "150"], ["--t-final", "--t-end"]),
    (["atmospheric", "--t-final", "100"], ["--t-final", "100.0", "end of phase 3"]),
    (["fly", "no_such_vehicle"], ["VEHICLE_DIR", "no_such_vehicle", "not found"]),
    (["fly", "two_stage", "--flight", "{files}/missing.toml"], ["--flight", "does not exist"]),
    (["mav", "--case", "9"], ["--case", "'9'"]),
    (["mav", "--subcase", "0"], ["--subcase", "0"]),
    (["mav", "--data", "{files}/missing.toml"], ["--data", "does not exist"]),
]


@pytest.mark.parametrize("argv,frags", CASES, ids=[" ".join(a) for a, _ in CASES])
def test_bad_argument_gives_one_line_and_status_2(files, argv, frags):
    argv = [a.replace("{files}", str(files)) for a in argv]
    if "--out" not in argv:
        argv += ["--out", str(files / "out")]
    _one_line_error(_cli(argv, files), *[f.replace("{files}", str(files)) for f in frags])
    assert not (files / "out" / "summary.json").exists() and not (files / "out" / "study.json").exists()


def test_debug_shows_the_traceback(tmp_path):
    p = _cli(["ascent", "--wind-scale", "-1", "--debug", "--out", str(tmp_path)], tmp_path)
    assert p.returncode != 0 and "Traceback" in p.stderr and "InputError" in p.stderr


def test_montecarlo_checks_before_the_design_flight(tmp_path):
    """The argument errors of montecarlo surface before the nominal design flight: nothing is flown or written."""
    p = _cli(["montecarlo", "--runs", "4", "--record-dt", "0.25", "--out", str(tmp_path / "mc")], tmp_path)
    _one_line_error(p, "--record-dt")
    assert not (tmp_path / "mc" / "study.json").exists()


# ------------------------------------------------------------------------------------------------ Monte Carlo study
TOY = {
    "meta": {"name": "toy"},
    "toy": {"v0": {"dist": "normal", "mean": 300.0, "std": 10.0, "unit": "m/s"}},
}


def toy_spec():
    return DispersionSpec.from_dict(TOY)


class BrokenFlight:
    """A flight function with a setting error: every call raises the same exception."""

    def __call__(self, draws, run_indices):
        raise InputError("simulation.dt", 0.0, "(0, 0.1] s")


def test_configuration_error_stops_the_study_at_once(tmp_path):
    with pytest.raises(StudyConfigurationError) as e:
        Study(BrokenFlight(), toy_spec(), 50, seed=1, out_dir=tmp_path, batch_size=5, workers=0,
              progress=False).run()
    assert "simulation.dt" in str(e.value) and "configuration error" in str(e.value)
    assert isinstance(e.value, ValueError)
    st = json.loads((tmp_path / "stats.json").read_text())
    assert st["finished"] == 0 and st["complete"] is False and st["missing"] == 50
    assert (tmp_path / "runs.jsonl").read_text() == ""
    # one-run batches: decided by the first two records
    with pytest.raises(StudyConfigurationError):
        Study(BrokenFlight(), toy_spec(), 50, seed=1, out_dir=tmp_path / "b", batch_size=1, workers=0,
              progress=False).run()


def test_different_run_failures_are_recorded_not_a_configuration_error(tmp_path):
    res = Study(ToyFlight(faults={0: "raise", 1: "raise", 2: "fail"}), toy_spec(), 6, seed=1, out_dir=tmp_path,
                batch_size=3, workers=0, progress=False).run()
    assert res.stats["complete"] and res.stats["failed"] == 3


def test_complete_only_when_every_run_has_a_final_record():
    rec = {"status": "ok", "reason": "", "metrics": {}, "draws": {}, "seed": 1, "wall_s": 0.0}
    meta = {"n_runs": 3, "seed": 1}
    recs = [dict(rec, run=0), dict(rec, run=1), dict(rec, run=5)]     # run 2 missing, run 5 out of the study
    st = compute_stats(recs, meta)
    assert st["complete"] is False and st["missing"] == 1 and st["finished"] == 2
    assert compute_stats([dict(rec, run=i) for i in range(3)], meta)["complete"] is True


def test_resume_reports_bad_lines_refiles_them_and_adds_no_empty_session(tmp_path):
    out = tmp_path / "mc"
    Study(ToyFlight(), toy_spec(), 6, seed=3, out_dir=out, batch_size=2, workers=0, progress=False).run()
    runs = out / "runs.jsonl"
    lines = runs.read_text().splitlines()
    lines[1] = '{"run": 1}'                 # valid JSON, incomplete record
    lines[3] = 'this is not JSON'           # unreadable
    lines.insert(4, '{"run": 2, "status": "weird", "reason": "", "metrics": {}, "draws": {}, "seed": 3, '
                    '"wall_s": 0}')
    runs.write_text("\n".join(lines) + "\n")
    script = textwrap.dedent(f"""
        import sys
        sys.path.insert(0, {str(ROOT)!r})
        from flightsim.dispersions import DispersionSpec
        from flightsim.study import Study
        from flightsim.study.toy import ToyFlight
        spec = DispersionSpec.from_dict({TOY!r})
        r = Study(ToyFlight(), spec, 6, seed=3, out_dir={str(out)!r}, workers=0, resume=True, progress=False).run()
        print(r.stats["complete"], r.stats["finished"])
    """)
    p = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=240)
    assert p.returncode == 0, p.stderr
    assert p.stdout.split() == ["True", "6"]
    for n in (2, 4, 5):
        assert re.search(rf"runs\.jsonl: line {n}: ", p.stderr), p.stderr
    assert "incomplete record of run 1" in p.stderr and "not valid JSON" in p.stderr
    recs = [json.loads(x) for x in runs.read_text().splitlines()]
    assert sorted(r["run"] for r in recs) == list(range(6))                 # exactly one final record per run
    assert len((out / "runs.rejected.jsonl").read_text().splitlines()) == 3
    meta = json.loads((out / "study.json").read_text())
    n_sessions = len(meta["sessions"])
    res = Study(ToyFlight(), toy_spec(), 6, seed=3, out_dir=out, workers=0, resume=True, progress=False).run()
    assert res.stats["complete"]
    assert len(json.loads((out / "study.json").read_text())["sessions"]) == n_sessions   # no empty session


def test_resume_through_the_cli_refuses_an_unreadable_study_json(tmp_path):
    out = tmp_path / "mc"
    out.mkdir()
    (out / "study.json").write_text("{not json")
    p = _cli(["montecarlo", "--runs", "4", "--resume", "--out", str(out)], tmp_path)
    _one_line_error(p, "study.json", "JSON")


KILL_SCRIPT = """
import sys
sys.path.insert(0, {root!r})
from flightsim.dispersions import DispersionSpec
from flightsim.study import Study
from flightsim.study.toy import ToyFlight
if __name__ == "__main__":
    spec = DispersionSpec.from_dict({toy!r})
    hang = {{k: "hang" for k in range(4, 100)}}       # runs 0-3 finish, then both workers block in a run
    Study(ToyFlight(faults=hang, hang_max_s=600.0), spec, 100, seed=1, out_dir={out!r}, batch_size=1, workers=2,
          scheduler={scheduler!r}, progress=False).run()
"""


def _children(pid: int) -> set[int]:
    out = set()
    for d in Path("/proc").iterdir():
        if d.name.isdigit():
            try:
                stat = (d / "stat").read_text()
            except OSError:
                continue
            if int(stat.rsplit(")", 1)[1].split()[1]) == pid:
                out.add(int(d.name))
    return out


def _alive(pids) -> set[int]:
    alive = set()
    for p in pids:
        try:
            st = Path(f"/proc/{p}/stat").read_text().rsplit(")", 1)[1].split()[0]
        except OSError:
            continue
        if st != "Z":
            alive.add(p)
    return alive


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="reads /proc")
@pytest.mark.parametrize("scheduler", [None, "local"])
def test_workers_exit_when_the_study_process_is_killed(tmp_path, scheduler):
    out = tmp_path / "mc"
    script = KILL_SCRIPT.format(root=str(ROOT), toy=TOY, out=str(out), scheduler=scheduler)
    proc = subprocess.Popen([sys.executable, "-c", script], stderr=subprocess.DEVNULL)
    runs = out / "runs.jsonl"
    t0 = time.time()
    while time.time() - t0 < 180:        # until both workers have flown something
        if runs.exists() and runs.read_bytes().count(b"\n") >= 4:
            break
        time.sleep(0.2)
    kids = _children(proc.pid)
    kids |= {g for k in kids for g in _children(k)}
    assert len(kids) >= 2, "the workers must be running"
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    t0 = time.time()
    while _alive(kids) and time.time() - t0 < 30:
        time.sleep(0.25)
    left = _alive(kids)
    for p in left:                       # clean up before failing
        os.kill(p, signal.SIGKILL)
    assert not left, f"processes of the killed study still alive: {left}"
    assert load_study(out).stats is not None


def test_resume_refuses_other_flight_settings(tmp_path):
    """A resumed study flies its missing runs as it flew the others: another --dt, --record-dt or IMU model is
    refused (one study must not mix runs flown two ways)."""
    out = tmp_path / "mc"
    p = _cli(["montecarlo", "--runs", "2", "--workers", "0", "--no-plots", "--quiet", "--out", str(out)], tmp_path,
             timeout=900)
    assert p.returncode == 0, p.stderr[-3000:]
    for extra, frags in ((["--dt", "0.025"], ["--dt", "0.025", "differs"]),
                         (["--ideal-imu"], ["--ideal-imu", "differs"])):
        p = _cli(["montecarlo", "--runs", "3", "--resume", "--out", str(out), *extra], tmp_path)
        _one_line_error(p, *frags)
