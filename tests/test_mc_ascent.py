"""The closed-loop ascent as a Monte Carlo flight function (runs.wiring.mc_ascent) inside the study engine.

Small studies (6 runs of the default dispersion spec, batches of 3) of the full ascent to orbit: the same study
serially, on a local process pool and on a Dask LocalCluster gives identical per-run records; a run flown alone equals itself inside a
batch; an injected exception and an injected NaN end as recorded failures while the other runs complete with
unchanged results; an undispersed run meets issue 5's insertion tolerances and a vehicle that cannot lift off is
a recorded 'ground impact'.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from flightsim.dispersions import load_spec
from flightsim.errors import InputError
from flightsim.fsw import FrameTruth
from flightsim.study import Study
from runs.commands.montecarlo import DEFAULT_SPEC
from runs.wiring.mc_ascent import INSERTION_TOL, AscentMC, RunIMU

N_RUNS, BS, SEED = 6, 3, 11


@pytest.fixture(scope="module")
def flight():
    return AscentMC.design()


@pytest.fixture(scope="module")
def spec():
    return load_spec(DEFAULT_SPEC)


@pytest.fixture(scope="module")
def serial(flight, spec, tmp_path_factory):
    out = tmp_path_factory.mktemp("mc_serial")
    return Study(flight, spec, N_RUNS, SEED, out, batch_size=BS, workers=0, progress=False).run()


def _by_run(res):
    return {r["run"]: r for r in res.records}


def _same(a, b):
    assert a["status"] == b["status"] and a["reason"] == b["reason"]
    assert a["draws"] == b["draws"]
    assert a["metrics"] == b["metrics"]          # bit for bit


def test_serial_study_completes_with_sane_metrics(serial):
    st = serial.stats
    assert st["finished"] == N_RUNS and st["completed"] >= 1, st["failure_reasons"]
    assert st["success"]["count"] == st["completed"] and sum(st["failure_classes"].values()) == st["failed"]
    full = serial.table
    assert set(full.outcome) <= {"success", "failure"}
    assert np.all((full.outcome == "success") == (full.status == "ok"))
    assert full.on_orbit_mass_kg[full.outcome != "success"].isna().all()      # no orbit, no mass on orbit
    t = full[full.outcome == "success"]
    # every successful run reached PEG cutoff near the nominal time and carries a plausible mass to orbit
    assert np.all((t.meco_s > 440) & (t.meco_s < 500))
    assert np.all((t.on_orbit_mass_kg > 1.2e5) & (t.on_orbit_mass_kg < 1.9e5))
    assert np.all(np.abs(t.altitude_error_m) < 2e3)
    # the Q-alpha limit is ~2,750 psf-deg; load relief holds the peak within tens of percent of it
    assert np.all((t.max_qalpha_psf_deg > 1500) & (t.max_qalpha_psf_deg < 4500))
    assert np.all(t.max_gimbal_deg <= 9.0 + 1e-6)
    h = serial.history(0)
    assert set(h) == {"t_s", "qalpha_Pa_rad", "alt_m", "speed_m_s"}
    assert h["alt_m"][-1] > 1.4e5 and h["speed_m_s"][-1] > 7.5e3


def test_process_pool_identical_to_serial(flight, spec, serial, tmp_path):
    pool = Study(flight, spec, N_RUNS, SEED, tmp_path / "pool", batch_size=BS, workers=2, progress=False).run()
    a, b = _by_run(serial), _by_run(pool)
    assert sorted(a) == sorted(b) == list(range(N_RUNS))
    assert all(r["worker"] for r in pool.records)          # every record names the worker that flew it
    for i in a:
        _same(a[i], b[i])


def test_dask_local_cluster_identical_to_serial(flight, spec, serial, tmp_path):
    """The same study of real closed-loop ascents on a Dask LocalCluster (2 worker processes on 127.0.0.1)
    gives the serial per-run records bit for bit."""
    pytest.importorskip("distributed")
    res = Study(flight, spec, N_RUNS, SEED, tmp_path / "dask", batch_size=BS, workers=2, scheduler="local",
                progress=False).run()
    a, b = _by_run(serial), _by_run(res)
    assert sorted(a) == sorted(b) == list(range(N_RUNS))
    for i in a:
        _same(a[i], b[i])


def test_run_alone_equals_run_in_batch(flight, spec, serial):
    i = 4
    d = spec.draw_batch([i], SEED)
    alone = flight(d, [i])[0]
    inb = _by_run(serial)[i]["metrics"]
    for k, v in inb.items():
        assert alone[k] == v, k
    assert np.array_equal(alone["history"]["qalpha_Pa_rad"], serial.history(i)["qalpha_Pa_rad"])


def test_injected_failures_are_recorded_others_complete(flight, spec, serial, tmp_path):
    broken = dataclasses.replace(flight, faults={1: "raise", 5: "nan"})
    res = Study(broken, spec, N_RUNS, SEED, tmp_path / "broken", batch_size=BS, workers=0, progress=False).run()
    recs = _by_run(res)
    ref = _by_run(serial)
    ok_ref = {i for i, r in ref.items() if r["status"] == "ok"}
    assert res.stats["completed"] == len(ok_ref - {1, 5})
    assert recs[1]["status"] == "failed" and "injected failure" in recs[1]["reason"]
    assert recs[5]["status"] == "failed" and "non-finite metric 'on_orbit_mass_kg'" in recs[5]["reason"]
    for i in (0, 2, 3, 4):        # flown again alone (0, 2) or in their own batch: same results
        _same(recs[i], ref[i])


def test_nominal_meets_insertion_tolerances_and_no_liftoff_is_ground_impact(flight):
    nominal = {"wind.profile.model": "design_scaled", "wind.profile.design": "van69", "wind.profile.scale": 1.0}
    weak = dict(nominal, **{"vehicle.engines.core.thrust_scale": 0.5, "vehicle.engines.booster.thrust_scale": 0.5})
    ok, bad = flight([nominal, weak], [0, 1])
    assert ok.get("status", "ok") == "ok" and ok["insertion_ok"], {k: ok[k] for k in INSERTION_TOL}
    for k, tol in INSERTION_TOL.items():
        assert abs(ok[k]) < tol, k
    assert bad["status"] == "failed" and bad["reason"].startswith("ground impact at t = ")


def test_vehicle_dispersions_are_flown(flight):
    """Per-group mass flow and per-element dry mass reach the truth (flightsim.deltas), unknown to the flight
    software: the booster's tank empties 1 / 0.97 later; 500 kg more core dry mass arrives in orbit diluted by
    the rocket equation (m_f / m_0 of it: 9 % from lift-off, 46 kg, up to ~16 % from separation; measured 36 kg with
    the default shape and law of session 8, the heavier vehicle's larger gravity loss on the same profile; at least
    4 %, 20 kg, is the bound: a dispersion not flown gives 0) and the vehicle still reaches its target."""
    nominal = {"wind.profile.model": "design_scaled", "wind.profile.design": "van69", "wind.profile.scale": 1.0}
    slow = dict(nominal, **{"vehicle.engines.booster.thrust_scale": 0.97})
    heavy = dict(nominal, **{"vehicle.mass.core.dry_mass_delta": 500.0, "vehicle.mass.core.cg_z_delta": 0.05})
    a, b, c = flight([nominal, slow, heavy], [0, 1, 2])
    assert b["booster_separation_s"] == pytest.approx(a["booster_separation_s"] / 0.97, abs=2 * flight.dt)
    assert a["on_orbit_mass_kg"] + 20.0 < c["on_orbit_mass_kg"] < a["on_orbit_mass_kg"] + 500.0
    assert c.get("status", "ok") == "ok" and abs(c["altitude_error_m"]) < INSERTION_TOL["altitude_error_m"]


def test_engines_burn_past_the_onboard_models_depletion_time(flight):
    """A 0.5 % higher core Isp (mass flow 0.5 % lower, unknown to the flight software) leaves propellant in the
    tank at the onboard model's depletion time. PEG plans the last phase from the sensed thrust, not the model's
    end mass, so the burn goes on to the target: it meets issue 5's tolerances with propellant left, cutting off
    later than the model's tank would allow (the nominal-Isp flight's margin is 0.2 s). Before, PEG declared the
    target unreachable and cut at the model's depletion, about 1.5 s (70 m/s) short."""
    base = {"wind.profile.model": "design_scaled", "wind.profile.design": "van69", "wind.profile.scale": 0.3}
    nom, hi = flight([base, dict(base, **{"vehicle.engines.core.isp_scale": 1.005})], [0, 1])
    assert hi.get("status", "ok") == "ok" and hi["insertion_ok"], {k: hi[k] for k in INSERTION_TOL}
    assert hi["meco_s"] > nom["meco_s"] + 1.0 and hi["propellant_left_kg"] > 500.0


def test_run_imu_errors():
    """PlatformIMU (the Monte Carlo's IMU): the platform tilted by theta = misalignment + gyro_bias * t from ECI;
    the velocity increment resolved on it (dv - theta x dv), then scale factor and bias; the attitude read against
    it (C_BP = C_BI (I + [theta x])); the angle increments with gyro misalignment, scale factor and bias."""
    from flightsim.frames import dcm_from_quat
    rng = np.random.default_rng(3)
    n = 5
    q = rng.standard_normal((n, 4))
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    phi = rng.standard_normal((n, 3)) * 1e-4
    phi[0] = 0.0
    ab = rng.standard_normal((n, 3)) * 1e-3
    sf = rng.standard_normal((n, 3)) * 1e-4
    gb = rng.standard_normal((n, 3)) * 1e-6
    gsf = rng.standard_normal((n, 3)) * 1e-4
    gm = rng.standard_normal((n, 3)) * 1e-4
    dv = rng.standard_normal((n, 3))
    dth = rng.standard_normal((n, 3)) * 1e-2
    truth = FrameTruth(2.0, 0.1, np.zeros((n, 3)), np.zeros((n, 3)), q, np.zeros((n, 3)), dv, dth,
                       np.zeros((n, 2, 2)), np.ones((n, 2), bool), np.zeros(n))
    imu = RunIMU(ab, sf, phi, gb, 0.0, 0.0, range(n), gyro_sf=gsf, gyro_misalign=gm)
    imu.reset(n)
    m = imu.measure(truth)
    th = phi + gb * 2.0
    assert np.allclose(m.dv_sensed_I, (dv - np.cross(th, dv)) * (1 + sf) + ab * 0.1, rtol=0, atol=1e-15)
    assert np.allclose(m.dtheta_B, (dth - np.cross(gm, dth)) * (1 + gsf) + gb * 0.1, rtol=0, atol=1e-17)
    for i in range(n):
        sk = np.array([[0, -th[i, 2], th[i, 1]], [th[i, 2], 0, -th[i, 0]], [-th[i, 1], th[i, 0], 0]])
        want = dcm_from_quat(q[i]) @ (np.eye(3) + sk)
        assert np.allclose(dcm_from_quat(m.q_BI[i]), want, rtol=0, atol=1e-7)     # small-angle: O(theta^2)
        # misaligned platform: the attitude error is |theta| (1e-4 rad), not zero, for all but run 0
        assert np.linalg.norm(dcm_from_quat(m.q_BI[i]) - dcm_from_quat(q[i])) > (1e-6 if i else -1)
    # noise of a run depends on its own seed only (alone == inside a batch)
    noisy = RunIMU(ab, sf, phi, gb, 0.03 / 60, 0.005 * np.pi / 180 / 60, [7, 8, 9, 10, 11])
    noisy.reset(n)
    alone = RunIMU(ab[2:3], sf[2:3], phi[2:3], gb[2:3], 0.03 / 60, 0.005 * np.pi / 180 / 60, [9])
    alone.reset(1)
    t1 = dataclasses.replace(truth, q_BI=q[2:3], dv_sensed_I=dv[2:3], dtheta_B=np.zeros((1, 3)),
                             delta_actual=np.zeros((1, 2, 2)), engine_on=np.ones((1, 2), bool))
    truth = dataclasses.replace(truth, dtheta_B=np.zeros((n, 3)))
    for _ in range(3):
        a, b = noisy.measure(truth), alone.measure(t1)
    assert np.array_equal(a.dv_sensed_I[2], b.dv_sensed_I[0]) and np.array_equal(a.q_BI[2], b.q_BI[0])
    assert not np.allclose(a.dv_sensed_I[2], ((dv - np.cross(th, dv)) * (1 + sf) + ab * 0.1)[2], rtol=0, atol=1e-9)


def test_run_imu_quantisation_counts_pulses_without_drift():
    """velocity_quantum: every increment is a whole number of pulses and the running sum stays within half a
    pulse of the true sum (the counter carries its remainder); a negative pulse weight is refused."""
    rng = np.random.default_rng(5)
    n, qv = 3, 0.01
    q = np.tile([1.0, 0.0, 0.0, 0.0], (n, 1))
    imu = RunIMU(np.zeros((n, 3)), np.zeros((n, 3)), np.zeros((n, 3)), np.zeros((n, 3)), 0.0, 0.0, range(n), qv)
    imu.reset(n)
    true_sum = np.zeros((n, 3))
    meas_sum = np.zeros((n, 3))
    for k in range(200):
        dv = rng.normal(0.0, 0.05, (n, 3)) + 0.3
        truth = FrameTruth(0.1 * k, 0.1, np.zeros((n, 3)), np.zeros((n, 3)), q, np.zeros((n, 3)), dv,
                           np.zeros((n, 3)), np.zeros((n, 2, 2)), np.ones((n, 2), bool), np.zeros(n))
        m = imu.measure(truth)
        assert np.allclose(m.dv_sensed_I / qv, np.round(m.dv_sensed_I / qv), rtol=0, atol=1e-9)
        true_sum += dv
        meas_sum += m.dv_sensed_I
        assert np.max(np.abs(meas_sum - true_sum)) <= 0.5 * qv + 1e-12
    with pytest.raises(InputError, match="velocity_quantum"):
        RunIMU(np.zeros((1, 3)), np.zeros((1, 3)), np.zeros((1, 3)), np.zeros((1, 3)), 0.0, 0.0, [0], -0.01)


def test_library_study_success_is_the_run_outcome_unless_asked(flight, spec):
    """``runs.closedloop.ascent_monte_carlo`` counts probability_of_success as ``flightsim montecarlo`` does by
    default (the run's outcome, status 'ok'), and issue 5's guidance-precision tolerances only when asked; a
    dispersed run's navigation error (perigee 0.2 km 1 sigma) usually exceeds the 100 m of those tolerances, so the
    two counts differ on a dispersed study and the default must be the outcome."""
    from runs.closedloop import ascent_monte_carlo
    mc = ascent_monte_carlo(spec, n_runs=4, seed=SEED, flight=flight)
    ok = [r for r in mc.records if r["status"] == "ok"]
    assert mc.stats["probability_of_success"]["successes"] == len(ok)
    assert mc.stats["probability_of_success"]["p_hat"] == pytest.approx(mc.success_rate)
    ins = ascent_monte_carlo(spec, n_runs=4, seed=SEED, flight=flight, success="insertion")
    assert ins.stats["probability_of_success"]["successes"] == sum(bool(r["metrics"].get("insertion_ok")) for r in ok)
    with pytest.raises(InputError, match="success"):
        ascent_monte_carlo(spec, n_runs=4, seed=SEED, flight=flight, success="orbit")


def test_batch_gust_views_are_passed_without_a_copy_and_anything_else_is_stacked():
    """runs.wiring.mc_ascent._batch_of_views: the rows of one C-contiguous batch array (as DispersionSpec.draw_batch
    hands each run its gust series) give that array back; separate arrays, a subset, rows out of order or
    transposed views give None (the caller then stacks copies: the same values)."""
    from flightsim.dispersions import load_spec
    from runs.commands.montecarlo import DEFAULT_SPEC
    from runs.wiring.mc_ascent import _batch_of_views
    draws = load_spec(DEFAULT_SPEC).draw_batch([3, 4, 5], 2026)
    g = _batch_of_views([d["wind.gust.ned_m_s"] for d in draws])
    assert g is not None and g.shape == (3, *draws[0]["wind.gust.ned_m_s"].shape)
    assert all(np.array_equal(g[j], d["wind.gust.ned_m_s"]) for j, d in enumerate(draws))
    g = np.arange(4 * 5 * 3, dtype=float).reshape(4, 5, 3).copy()
    assert _batch_of_views([g[j] for j in range(4)]) is g
    assert _batch_of_views([g[j].copy() for j in range(4)]) is None
    assert _batch_of_views([g[j] for j in range(3)]) is None
    assert _batch_of_views([g[j] for j in (1, 0, 2, 3)]) is None
    sq = np.zeros((2, 3, 3))
    assert _batch_of_views([sq[j].T for j in range(2)]) is None
    assert _batch_of_views([]) is None
