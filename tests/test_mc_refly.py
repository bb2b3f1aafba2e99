"""``flightsim montecarlo --refly RUN --out DIR``: one run of a study flown again alone, from its seed, gives its
recorded metrics, status and reason bit for bit, with the full time histories and the ascent plots; the study's
plots mark the failed runs by class and the one-page report is written."""

from __future__ import annotations

import json

import numpy as np
import pandas as pd
import pytest

from runs import cli


@pytest.fixture(scope="module")
def study(tmp_path_factory):
    out = tmp_path_factory.mktemp("mc_refly")
    # the default spec with a 60 x wider core Isp dispersion (3-sigma 30 %), so that a study of 6 runs has both
    # outcomes: with the designed default trajectory (issue 17.1) the default spec's 6 runs all succeed
    from runs.commands.montecarlo import DEFAULT_SPEC
    from pathlib import Path
    txt = Path(DEFAULT_SPEC).read_text()
    isp = 'isp_scale = { dist = "normal", mean = 1.0, three_sigma = 0.005, unit = "1" }'
    assert isp in txt
    spec = out / "wide_isp.toml"
    spec.write_text(txt.replace(isp, isp.replace("0.005", "0.3"), 1))
    rc = cli.main(["montecarlo", "--runs", "6", "--batch-size", "3", "--workers", "0", "--seed", "11", "--quiet",
                   "--spec", str(spec), "--out", str(out)])
    assert rc == 0
    return out


def test_refly_a_failed_and_a_successful_run_bit_for_bit(study):
    t = pd.read_csv(study / "runs.csv")
    ok = t.run[t.outcome == "success"].tolist()
    bad = t.run[t.outcome == "failure"].tolist()
    assert ok and bad, t[["run", "outcome", "failure_class"]]
    recs = {json.loads(line)["run"]: json.loads(line) for line in (study / "runs.jsonl").read_text().splitlines()}
    for run in (ok[0], bad[0]):
        rc = cli.main(["montecarlo", "--refly", str(run), "--out", str(study)])
        assert rc == 0
        d = study / f"refly_{run}"
        doc = json.loads((d / "refly.json").read_text())
        assert doc["identical"] and doc["differences"] == {}
        assert doc["metrics"] == recs[run]["metrics"]           # bit for bit (floats through the same JSON)
        assert doc["status"] == recs[run]["status"] and doc["reason"] == recs[run]["reason"]
        tr = pd.read_csv(d / "trajectory.csv")
        assert len(tr) > 1000 and {"alt_m", "qbar_Pa", "mass_kg"} <= set(tr.columns)
        assert any(c.startswith("delta_") for c in tr.columns)
        assert (d / "ascent_trajectory.png").stat().st_size > 10_000
        assert (d / "ascent_loads_control.png").stat().st_size > 10_000
        assert np.isfinite(tr.alt_m).all()


def test_refly_refuses_a_run_not_in_the_study(study):
    from flightsim.errors import InputError
    from runs.wiring.mc_ascent import refly
    with pytest.raises(InputError, match="refly"):
        refly(study, 99)


def test_study_plots_mark_failures_and_report(study):
    for f in ("mc_report.png", "mc_histograms.png", "mc_alt_velocity.png", "mc_margins.png"):
        assert (study / f).stat().st_size > 10_000, f
    st = json.loads((study / "stats.json").read_text())
    assert {"success", "failure_classes", "margins"} <= set(st)
    assert {"propellant", "qalpha_psf_deg", "gimbal_deg"} <= set(st["margins"])


def test_size_reserve_says_when_no_offload_would_do(study):
    """``flightsim montecarlo --size-reserve --out DIR`` (runs/wiring/mc_reserve.py) on the 6-run study whose core
    Isp is dispersed 60 x wider: runs tens of tonnes short, which no payload offload can buy back; the
    recommendation is the whole payload element less 1 kg rounded down, marked not reachable."""
    rc = cli.main(["montecarlo", "--size-reserve", "--size-runs", "2", "--out", str(study)])
    assert rc == 0
    d = json.loads((study / "reserve_sizing.json").read_text())
    from flightsim.constants import LB
    r = d["recommended"]
    assert not r["reachable"] and r["predicted_margin_quantile_kg"] < 0.0
    whole = 100_000.0 * LB - 1.0                 # the vehicle file's payload element less 1 kg
    assert whole - 100.0 * LB < r["payload_offload_kg"] <= whole
    assert d["flown"]["short_of_propellant"] >= 1


@pytest.fixture(scope="module")
def default_study(tmp_path_factory):
    out = tmp_path_factory.mktemp("mc_size")
    rc = cli.main(["montecarlo", "--runs", "4", "--batch-size", "4", "--workers", "0", "--seed", "2026", "--quiet",
                   "--no-plots", "--out", str(out)])
    assert rc == 0
    return out


def test_size_reserve_from_the_study(default_study):
    """``flightsim montecarlo --size-reserve --out DIR`` on 4 runs of the default study: the two lowest-margin
    runs flown again 500 kg lighter (profile re-designed) give the exchange ratio; by the rocket equation it is
    positive and below 1 kg of margin per kg of payload (0.44 measured on the default study's 40 lowest, README
    Monte Carlo). The recommendation is the offload change that brings the margin's 1 - P quantile to 0 (here,
    4 runs with tonnes to spare, bounded by no offload), rounded up to 100 lb; flown at it, the tail's margins lie
    within 25 % of the change of the linear prediction (the ratio is not exactly constant: the profile changes
    with the vehicle)."""
    from vehicles import load_mission
    study = default_study
    rc = cli.main(["montecarlo", "--size-reserve", "--size-runs", "2", "--out", str(study)])
    assert rc == 0
    d = json.loads((study / "reserve_sizing.json").read_text())
    from flightsim.constants import LB
    e = d["exchange_ratio"]
    assert len(e["tail_runs"]) == 2 and 0.0 < e["min"] <= e["max"] < 1.0
    t = pd.read_csv(study / "runs.csv").dropna(subset=["propellant_margin_kg"]).sort_values("propellant_margin_kg")
    assert e["tail_runs"] == t.run.tolist()[:2]
    assert d["flown"]["payload_offload_kg"] == pytest.approx(load_mission("als").payload_offload_kg)
    r = d["recommended"]
    assert r["payload_offload_lb"] % 100.0 == 0.0
    assert r["payload_offload_kg"] >= d["flown"]["payload_offload_kg"] + d["offload_change_kg"] - 1e-6
    assert r["predicted_margin_quantile_kg"] >= -0.01
    change = abs(r["payload_offload_kg"] - d["flown"]["payload_offload_kg"])
    m0 = t.set_index("run").propellant_margin_kg
    for run, m in d["check"]["tail_margin_kg"].items():
        pred = m0[int(run)] + e["per_run"][run] * (r["payload_offload_kg"] - d["flown"]["payload_offload_kg"])
        assert abs(m - pred) <= 0.25 * change * e["max"] + 1.0, (run, m, pred)
    if r["payload_offload_kg"] == 0.0:          # bounded by no offload: the margin left over is reported
        assert d["payload_margin_kg"] > 0.0
    assert "payload_offload = [" in d["mission_file"]
