"""The compiled executive (gnc.fsw.compiled_executive) against the Python executive of flightsim.sim.

The compiled loop calls the same compiled functions in the same order as the Python loop (kernel advance,
outputs, sensor model, frame_pre, PEG frame, frame_post, command take, recording), so the bound derived for the
difference is zero: every recorded state, output, telemetry sample, event, status and end time is required bit
for bit. Flights: the nominal ascent to orbit (phases 1-4, PEG engagement and precise cutoff, stop by the flight
software); a Monte Carlo batch with the platform IMU (per-run errors, random walks, pulse quantisation with carry,
noise refills every 256 frames), the attitude monitor and the navigated state at the stop; a user's plain-Python
block, which has no compiled form and flies in the Python executive ('auto' falls back, 'compiled' is refused).
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from flightsim.errors import InputError
from flightsim.fsw import IdealSensors
from flightsim.sim import Simulation


def _same_result(a, b):
    for f in ("t", "x", "y", "t_end", "status", "final_x", "table_clamps"):
        assert np.array_equal(getattr(a, f), getattr(b, f), equal_nan=True), f
    assert list(a.telemetry) == list(b.telemetry)
    for k in a.telemetry:
        assert np.array_equal(a.telemetry[k], b.telemetry[k], equal_nan=True), k
    assert a.events == b.events
    assert a.reason == b.reason


@pytest.fixture(scope="module")
def nominal():
    from runs.wiring.ascent import AscentSetup, build, design_profile
    # the default step: a build at another dt earlier in the process changes a later default build slightly
    # (runs.wiring.ascent.build's kick solve; seen with the Python executive too), which other test files would see
    setup = AscentSetup()
    b = build(setup)
    prof, _ = design_profile(b, setup)
    return b, AscentSetup(accel_profile=prof), prof


def _fly(nominal, executive, blocks=None, t_final=None, record_dt=0.3, record=None):
    from runs.wiring.ascent import flight_software
    b, setup, prof = nominal
    fsw = flight_software(b, setup, prof, blocks=blocks)
    sim = Simulation(b.vehicle, b.earth, wind=b.w_flight, dt=setup.dt, fsw_dt=b.mission.gnc_dt_s,
                     flight_software=fsw, record_dt=record_dt, executive=executive)
    calls = []
    res = sim.run(b.ic, t_final or setup.t_final, multipliers={"thrust": setup.thrust_scale}, progress=calls.append,
                  record=record)
    return res, fsw, calls


def test_nominal_ascent_compiled_equals_python_bit_for_bit(nominal):
    rp, fp, _ = _fly(nominal, "python")
    rc, fc, calls = _fly(nominal, "compiled")
    _same_result(rp, rc)
    assert rc.reason == ("stopped by flight software",)
    names = [e["name"] for e in rc.events]
    assert "phase 4: PEG engaged" in names and "engine cutoff command" in names
    # the flight software's objects are left as the Python executive leaves them
    assert np.array_equal(fp.peg4.cutoff_time_s, fc.peg4.cutoff_time_s)
    assert fp.atm._ph_max == fc.atm._ph_max and fp.peg4.n_pending == fc.peg4.n_pending
    # progress: at least every second of flight
    assert np.max(np.diff(calls)) <= 1.0 + 1e-9 and calls[-1] == pytest.approx(rc.t_end[0], abs=0.1)


def test_monte_carlo_batch_with_imu_errors_compiled_equals_python(nominal):
    from flightsim.dispersions import load_spec
    from runs.commands.montecarlo import DEFAULT_SPEC
    from runs.wiring.mc_ascent import AscentMC
    b, setup, prof = nominal
    flight = AscentMC(tuple(np.asarray(prof.t_s, float)), tuple(np.asarray(prof.pitch_rad, float)), dt=0.05)
    idx = [0, 1, 2]
    draws = load_spec(DEFAULT_SPEC).draw_batch(idx, 5)
    for d in draws:                      # pulse quantisation too (off in the default spec)
        d["sensors.imu.velocity_quantum"] = 0.01
    out = {}
    for ex in ("python", "compiled"):
        c = flight._ctx()
        c["sim"].executive = ex
        out[ex] = flight.fly(draws, idx, keep=True)
    (mp, bp), (mc, bc) = out["python"], out["compiled"]
    _same_result(bp.result, bc.result)
    assert bc.result.t[-1] > 300.0                     # past PEG engagement and 256-frame noise blocks
    for k in bp.fsw_state:                             # attitude monitor, navigated state at the stop
        assert np.array_equal(bp.fsw_state[k], bc.fsw_state[k], equal_nan=True), k
    assert np.array_equal(bp.cutoff_time_s, bc.cutoff_time_s, equal_nan=True)
    for a, c in zip(mp, mc):
        assert {k: v for k, v in a.items() if k != "history"} == {k: v for k, v in c.items() if k != "history"}
    # a study's batch records only the channels its metrics read (runs.wiring.mc_ascent.metric_channels): the same
    # metrics, history included, in both executives (the compiled one fills its uninitialised record arrays
    # with NaN for the runs that had stopped, which the metrics use to find a run's end)
    for ex in ("python", "compiled"):
        flight._ctx()["sim"].executive = ex
        m_sub, _ = flight.fly(draws, idx)
        for a, c in zip(mc, m_sub):
            assert {k: v for k, v in a.items() if k != "history"} == {k: v for k, v in c.items() if k != "history"}
            for k in a["history"]:
                assert np.array_equal(a["history"][k], c["history"][k], equal_nan=True), k
    flight._ctx()["sim"].executive = "auto"


def test_recorded_channels_are_columns_of_the_full_record(nominal):
    """Simulation.run(record=names) keeps only those channels (states, then outputs, in their own order), each
    equal bit for bit to the same column of the full record, in both executives; an unknown name is refused."""
    names = ("mass_kg", "vx_m_s", "qbar_Pa", "p_rad_s", "phase")
    full, _, _ = _fly(nominal, "compiled", t_final=60.0, record_dt=0.1)
    for ex in ("python", "compiled"):
        sub, _, _ = _fly(nominal, ex, t_final=60.0, record_dt=0.1, record=names[:4])
        assert sub.state_names == ("vx_m_s", "p_rad_s") and sub.y_names == ("qbar_Pa", "mass_kg")
        assert sub.x.shape[:2] == full.x.shape[:2] and sub.x.shape[2] == 2 and sub.y.shape[2] == 2
        for nm in names:
            assert np.array_equal(sub[nm], full[nm], equal_nan=True), (ex, nm)
        assert np.array_equal(sub.final_x, full.final_x) and np.array_equal(sub.t, full.t)
    # with a channel of the force sources the compiled loop evaluates every output (not only flightsim.kernel's
    # Y_LIGHT, as for the record above): the same columns again
    heavy = ("thrust_N", "alt_m", "f_x_m_s2")
    sub, _, _ = _fly(nominal, "compiled", t_final=60.0, record_dt=0.1, record=heavy)
    assert sub.y_names == ("alt_m", "thrust_N", "f_x_m_s2")
    for nm in heavy:
        assert np.array_equal(sub[nm], full[nm], equal_nan=True), nm
    with pytest.raises(InputError, match="run.record"):
        _fly(nominal, "compiled", t_final=1.0, record=("mass_kg", "no_such_channel"))


def test_record_arrays_are_reused_only_when_nothing_holds_them(nominal):
    """Simulation._record_arrays: a second run of the same simulation while the first result is alive writes
    into new record arrays (the first result stays as it was, bit for bit); once the result and every view of it
    are gone the next run of the same shape writes into the same memory, and its result equals the first flight
    bit for bit (the loop writes every row it returns, so nothing carries over). Fails if a live result were
    overwritten (the first check) or if the reuse carried stale rows into a result (the last)."""
    from runs.wiring.ascent import flight_software
    b, setup, prof = nominal
    sim = Simulation(b.vehicle, b.earth, wind=b.w_flight, dt=setup.dt, fsw_dt=b.mission.gnc_dt_s,
                     flight_software=flight_software(b, setup, prof), record_dt=0.1, executive="compiled")

    def run():
        return sim.run(b.ic, 20.0, multipliers={"thrust": setup.thrust_scale})
    r1 = run()
    x1, y1 = r1.x.copy(), r1.y.copy()
    r2 = run()
    assert not np.shares_memory(r1.x, r2.x) and not np.shares_memory(r1.y, r2.y)
    assert np.array_equal(r1.x, x1, equal_nan=True) and np.array_equal(r1.y, y1, equal_nan=True)
    assert np.array_equal(r2.x, x1, equal_nan=True) and np.array_equal(r2.y, y1, equal_nan=True)
    alt = r2["alt_m"]            # a view keeps the arrays from reuse
    del r2
    r3 = run()
    assert not np.shares_memory(alt, r3.y)
    p3 = (r3.x.__array_interface__["data"][0], r3.y.__array_interface__["data"][0])
    del alt, r3
    r4 = run()
    assert (r4.x.__array_interface__["data"][0], r4.y.__array_interface__["data"][0]) == p3
    assert np.array_equal(r4.x, x1, equal_nan=True) and np.array_equal(r4.y, y1, equal_nan=True)



def test_fewer_runs_fly_in_the_first_rows_of_a_bigger_spare(nominal):
    """Simulation._record_arrays: after a run of 3 trajectories whose result is gone, a run of 2 writes into the
    first rows of the 3-run record arrays (a study's last batches are split in halves) and equals a run of 2 into
    new arrays bit for bit; while its result is alive, a third run (3 trajectories) gets new memory and leaves
    it as it was. Fails if the smaller run were not given the spare's memory, or if a live result were
    overwritten."""
    from flightsim.sim import InitialState
    from runs.wiring.ascent import flight_software
    b, setup, prof = nominal

    def sim_():
        return Simulation(b.vehicle, b.earth, wind=b.w_flight, dt=setup.dt, fsw_dt=b.mission.gnc_dt_s,
                          flight_software=flight_software(b, setup, prof), record_dt=0.1, executive="compiled")
    ic2, ic3 = InitialState.stack([b.ic] * 2), InitialState.stack([b.ic] * 3)
    th2, th3 = setup.thrust_scale * np.array([1.0, 1.01]), setup.thrust_scale * np.array([1.0, 1.01, 0.99])
    fresh = sim_().run(ic2, 15.0, multipliers={"thrust": th2})
    sim = sim_()
    r3 = sim.run(ic3, 15.0, multipliers={"thrust": th3})
    p3 = (r3.x.__array_interface__["data"][0], r3.y.__array_interface__["data"][0])
    del r3
    r2 = sim.run(ic2, 15.0, multipliers={"thrust": th2})
    assert (r2.x.__array_interface__["data"][0], r2.y.__array_interface__["data"][0]) == p3
    _same_result(fresh, r2)
    x2, y2 = r2.x.copy(), r2.y.copy()
    r3b = sim.run(ic3, 15.0, multipliers={"thrust": th3})
    assert not np.shares_memory(r2.x, r3b.x) and not np.shares_memory(r2.y, r3b.y)
    assert np.array_equal(r2.x, x2, equal_nan=True) and np.array_equal(r2.y, y2, equal_nan=True)

def test_light_outputs_are_the_full_outputs_columns():
    """The derivative with want_y = 2 (flightsim.kernel's outputs_of with light=True) writes exactly the Y_LIGHT
    channels, bit for bit those of the full evaluation (want_y = 1), and leaves the other rows as they were; the
    force-source channels are not in Y_LIGHT; plus Y_THEN_DX it also gives the derivative, bit for bit. State: NESC
    case 3 (a tumbling brick in the air) after 5 s."""
    from flightsim import kernel as K
    from flightsim.deltas import run_parameters
    from flightsim.sim import _pack_atmosphere, _pack_vehicle, _pack_winds
    from runs.wiring import nesc
    assert "thrust_N" not in K.Y_LIGHT and "alt_m" in K.Y_LIGHT and len(K.Y_LIGHT) == 29
    assert np.array_equal(K.Y_LIGHT_MASK, np.array([nm in K.Y_LIGHT for nm in K.Y_NAMES]))
    s = nesc.build(3)
    res = s.sim.run(s.initial, 5.0)
    veh = _pack_vehicle(s.sim.vehicle)
    atm_s, atm_tab = _pack_atmosphere(s.sim.atmosphere)
    w_alt, w_ne, w_n = _pack_winds([None], 1)
    pm = run_parameters(s.sim.vehicle, 1)[0]
    out = {}
    skip_all = 2 + sum(K.Y_SKIP_BITS)
    dxs = {}
    for want in (0, 1, 2, skip_all, 2 + K.Y_THEN_DX, skip_all + K.Y_THEN_DX):
        y = np.full(K.NY, -7.0)
        dxs[want] = dx = np.full(s.sim.nx, -7.0)
        K.deriv(5.0, res.final_x[0].copy(), dx, np.array([0, 0, 0, 1], np.int64), np.zeros((1, 2)),
                pm, veh["mp_bp"], veh["mp_rows"], veh["mp_n"], veh["eg_i"], veh["eg_f"], veh["ea_i"], veh["ea_f"],
                veh["ae_mach"], veh["ae_alpha"], veh["ae_tab"], veh["ae_cd"], veh["ae_s"], veh["ae_n"], atm_s, atm_tab,
                w_alt[0], w_ne[0], w_n[0:1], np.zeros((1, 3)), np.array([0, 1.0, 0]), s.sim.earth.params, 1, 0,
                np.empty(64), want, y)
        out[want] = y
    m = K.Y_LIGHT_MASK
    assert out[1][m].tolist() == out[2][m].tolist() and out[1][7] > 0.0       # flying in the air: qbar > 0
    assert np.all(out[2][~m] == -7.0) and np.all(out[1][~m] != -7.0)
    # the light evaluation without its four skippable groups (latitude/longitude, alpha, beta, Euler angles):
    # the other light channels bit for bit, the skipped ones left as they were
    g = K.Y_GROUP != 0
    assert sorted(np.array(K.Y_NAMES)[g]) == ["alpha_rad", "beta_rad", "lat_rad", "lon_rad", "phi_rad", "psi_rad",
                                              "theta_rad"]
    assert out[skip_all][m & ~g].tolist() == out[1][m & ~g].tolist()
    assert np.all(out[skip_all][g | ~m] == -7.0) and np.all(out[1][g] != -7.0)
    # a light want_y plus Y_THEN_DX (the frame start's evaluation that the next RK4 step reuses): the light
    # channels as without it, no force-source channel, and dx bit for bit that of the evaluation without outputs
    assert np.array_equal(out[2 + K.Y_THEN_DX], out[2]) and np.array_equal(out[skip_all + K.Y_THEN_DX], out[skip_all])
    for want in (1, 2 + K.Y_THEN_DX, skip_all + K.Y_THEN_DX):
        assert dxs[want].tobytes() == dxs[0].tobytes(), want
    assert np.all(dxs[2][:13] == -7.0)                # the light evaluation alone computes no derivative


def test_light_want_skips_only_the_groups_nothing_recorded_needs():
    """flightsim.kernel.light_want: every channel (1) when a recorded channel needs a force source; else the
    light evaluation (2) plus the bit of each skippable group with no recorded channel (the Monte Carlo's record:
    the geodetic, angle-of-attack and Euler groups; it records the sideslip for its after-PEG metric)."""
    from flightsim import kernel as K
    from runs.wiring.mc_ascent import METRIC_OUTPUTS
    cols = lambda *names: [K.YI[n] for n in names]
    assert K.light_want(cols("alt_m", "thrust_N")) == 1
    assert K.light_want(cols(*METRIC_OUTPUTS)) == 2 + K.Y_SKIP_GEO + K.Y_SKIP_ALPHA + K.Y_SKIP_EULER
    assert K.light_want(cols("alt_m", "lat_rad")) == 2 + K.Y_SKIP_ALPHA + K.Y_SKIP_BETA + K.Y_SKIP_EULER
    assert K.light_want(cols("beta_rad", "theta_rad")) == 2 + K.Y_SKIP_GEO + K.Y_SKIP_ALPHA
    assert K.light_want(cols("alpha_rad", "theta_rad")) == 2 + K.Y_SKIP_GEO + K.Y_SKIP_BETA
    assert K.light_want(cols("lon_rad", "alpha_rad", "beta_rad", "phi_rad")) == 2
    assert K.light_want([]) == 2 + K.Y_SKIP_GEO + K.Y_SKIP_ALPHA + K.Y_SKIP_EULER + K.Y_SKIP_BETA



def test_python_block_flies_in_the_python_executive(nominal):
    """A plain-Python block has no compiled form: 'auto' flies it in the Python executive (same flight as the
    default block in the compiled executive: the block calls the default law), 'compiled' refuses it."""
    from gnc.guidance.atmospheric import steer_with_load_relief

    def my_steering(pg, sg, ts, nav, est, up, ux, cmd):
        steer_with_load_relief(pg, sg, ts, nav, est, up, ux, cmd)

    res_py, fsw_py, _ = _fly(nominal, "auto", blocks={"steering": my_steering}, t_final=40.0, record_dt=0.1)
    assert fsw_py.compiled_executive(IdealSensors()) is None
    res_c, _, _ = _fly(nominal, "compiled", t_final=40.0, record_dt=0.1)
    _same_result(res_py, res_c)
    with pytest.raises(InputError, match="executive"):
        _fly(nominal, "compiled", blocks={"steering": my_steering}, t_final=1.0)


def test_subclass_with_its_own_step_flies_in_the_python_executive(nominal):
    from gnc.fsw.full_ascent import FullAscentFlightSoftware
    from runs.wiring.ascent import flight_software
    b, setup, prof = nominal
    calls = []

    class Logged(FullAscentFlightSoftware):
        def step(self, t, meas):
            calls.append(t)
            return super().step(t, meas)

    fsw = Logged(flight_software(b, setup, prof).atm)
    assert fsw.compiled_executive(IdealSensors()) is None
    Simulation(b.vehicle, b.earth, wind=b.w_flight, dt=setup.dt, fsw_dt=b.mission.gnc_dt_s,
               flight_software=fsw).run(b.ic, 1.0)
    assert len(calls) == 11                   # every frame through the subclass's step


def test_executive_setting_is_checked(nominal):
    b, setup, _ = nominal
    with pytest.raises(InputError, match="simulation.executive"):
        Simulation(b.vehicle, b.earth, executive="fast")
