"""Rigid-body and orbital dynamics of the core against conservation laws and analytic solutions."""

import math

import numpy as np
import pytest

from flightsim.constants import WGS84_MU
from flightsim.earth import Earth
from flightsim.frames import dcm_from_quat
from flightsim.sim import InitialState, Simulation
from flightsim.vehicle import (AeroConfig, EngineGroup, MassElement, VehicleModel, point_mass_props)


def _inert_body(J):
    el = MassElement("body", np.array([0.0]), point_mass_props(100.0, [0, 0, 0], J)[None], 0.0)
    return VehicleModel("body", (el,))


def _circular_state(r0, n=1, inc=0.3, ecc=0.0):
    mu = WGS84_MU
    rp = r0
    vp = math.sqrt(mu * (1 + ecc) / rp)
    r = np.array([rp, 0.0, 0.0])
    v = np.array([0.0, vp * math.cos(inc), vp * math.sin(inc)])
    return InitialState(np.tile(r, (n, 1)), np.tile(v, (n, 1)), np.tile([1.0, 0, 0, 0], (n, 1)), np.zeros((n, 3)))


def test_torque_free_asymmetric_body_conserves_energy_and_momentum():
    J = np.array([[120.0, 3.0, -2.0], [3.0, 200.0, 5.0], [-2.0, 5.0, 310.0]])
    sim = Simulation(_inert_body(J), Earth.sphere(rotating=False), dt=0.01, fsw_dt=1.0, alt_min_m=None)
    ic = _circular_state(7.0e6)  # above the atmosphere: no aerodynamic torque
    ic = InitialState(ic.r_I, ic.v_I, ic.q_BI, np.array([[0.2, -0.15, 0.1]]))
    res = sim.run(ic, 100.0)
    q = res.x[0, :, 6:10]
    w = res.x[0, :, 10:13]
    T = 0.5 * np.einsum("ki,ij,kj->k", w, J, w)
    H_I = np.einsum("kji,jl,kl->ki", dcm_from_quat(q), J, w)   # C_IB J w
    assert np.max(np.abs(T / T[0] - 1)) < 1e-10
    Hn = np.linalg.norm(H_I[0])
    assert np.max(np.linalg.norm(H_I - H_I[0], axis=1)) / Hn < 1e-10
    assert np.max(np.abs(np.linalg.norm(q, axis=1) - 1)) < 1e-12
    # the body really tumbles (the test could fail): the rates change by more than 10 %
    assert np.max(np.abs(w - w[0])) > 0.01


def _kepler(r0, v0, t, mu=WGS84_MU):
    """Analytic two-body propagation (universal variable via scipy root find on Kepler's equation)."""
    from scipy.optimize import brentq
    r0n = np.linalg.norm(r0)
    v0n = np.linalg.norm(v0)
    a = 1.0 / (2.0 / r0n - v0n**2 / mu)
    n = math.sqrt(mu / a**3)
    h = np.cross(r0, v0)
    e_vec = np.cross(v0, h) / mu - r0 / r0n
    e = np.linalg.norm(e_vec)
    p_hat = e_vec / e
    q_hat = np.cross(h / np.linalg.norm(h), p_hat)
    cosE0 = (1 - r0n / a) / e
    sinE0 = np.dot(r0, v0) / (e * math.sqrt(mu * a))
    E0 = math.atan2(sinE0, cosE0)
    M = E0 - e * math.sin(E0) + n * t
    E = brentq(lambda E: E - e * math.sin(E) - M, M - 2, M + 2, xtol=1e-15)
    b = a * math.sqrt(1 - e**2)
    return a * (math.cos(E) - e) * p_hat + b * math.sin(E) * q_hat


@pytest.fixture(scope="module")
def kepler_errors():
    veh = _inert_body(np.diag([1.0, 2.0, 3.0]))
    ic = _circular_state(6.778e6, ecc=0.2)
    mu = WGS84_MU
    a = 6.778e6 / 0.8
    period = 2 * math.pi * math.sqrt(a**3 / mu)
    t_end = 20.0 * round(period / 20.0)
    errs, final = {}, {}
    for dt in (20.0, 10.0, 5.0):
        sim = Simulation(veh, Earth.sphere(rotating=False), dt=dt, fsw_dt=dt * 4, alt_min_m=None)
        res = sim.run(ic, t_end)
        final[dt] = res.final_x[0, 0:3]
        errs[dt] = np.linalg.norm(final[dt] - _kepler(ic.r_I[0], ic.v_I[0], t_end))
    errs["final"] = final
    return errs


def test_two_body_matches_kepler(kepler_errors):
    """After one ~8,000 s orbit at a 10 s step the position agrees with Kepler within the RK4 truncation error
    estimated from the runs alone (Richardson: err(10 s) ~ |x(20 s) - x(10 s)| / 15), with a factor 2 for the
    estimate's own accuracy (the order test below allows ratios 14-18 for the 16 of fourth order). A wrong
    gravitational parameter or a missing term converges to another orbit and fails by far more."""
    x = kepler_errors["final"]
    estimate = np.linalg.norm(x[20.0] - x[10.0]) / 15.0
    assert kepler_errors[10.0] < 2.0 * estimate, (kepler_errors[10.0], estimate)


def test_rk4_fourth_order(kepler_errors):
    r1 = kepler_errors[20.0] / kepler_errors[10.0]
    r2 = kepler_errors[10.0] / kepler_errors[5.0]
    assert 14.0 <= r1 <= 18.0, kepler_errors
    assert 14.0 <= r2 <= 18.0, kepler_errors


def _rocket(prop=1000.0, dry=500.0):
    # propellant as a point mass at the centre: row varies linearly with propellant
    rows = np.array([point_mass_props(dry, [1.0, 0, 0], np.diag([50.0, 80.0, 80.0])),
                     point_mass_props(dry + prop, [1.0, 0, 0], np.diag([50.0, 80.0, 80.0]) * (1 + prop / dry))])
    el = MassElement("stage", np.array([0.0, prop]), rows, prop)
    eng = EngineGroup("main", 0, 2, 10000.0, 3.0, 0.1, np.array([0.0, 0.0, 0.0]), gimbal_limit_rad=0.1)
    return VehicleModel("rocket", (el,), (eng,))


def test_rocket_equation_in_vacuum():
    """Sensed delta-v of a full burn equals Isp g0 ln(m0/m1) (mass flow, thrust and IMU integrals together)."""
    veh = _rocket()
    sim = Simulation(veh, Earth.sphere(rotating=False), dt=0.01, fsw_dt=0.1, record_dt=0.1, alt_min_m=None)
    ic = _circular_state(7.5e6)
    res = sim.run(ic, 400.0)
    burn = 1000.0 / (2 * 3.0)
    dv = np.sum(res["dv_sensed_x_m_s"][0, 1:]), np.sum(res["dv_sensed_y_m_s"][0, 1:]), np.sum(res["dv_sensed_z_m_s"][0, 1:])
    dv_n = float(np.linalg.norm(dv))
    expect = 10000.0 / 3.0 * math.log(1500.0 / 500.0)
    # RK4 on F / (m0 - mdot t) has a relative global error ~ (dt mdot / m)^4 / 120 = 2e-18 here: what is left is the
    # round-off of n = burn / dt steps, bounded by n eps (x10); the depletion inside the step is located exactly
    # (its time within the round-off of the propellant integral, n eps m0 / mdot, x10)
    n_steps = burn / 0.01
    eps = np.finfo(float).eps
    assert abs(dv_n - expect) < 10.0 * n_steps * eps * expect
    dep = [e for e in res.events if e["name"] == "propellant depletion"]
    assert len(dep) == 1 and abs(dep[0]["t"] - burn) <= 10.0 * n_steps * eps * 1000.0 / 6.0
    assert res["mass_kg"][0, -1] == pytest.approx(500.0, rel=1e-12)


def test_batch_equals_single_bitwise():
    from runs.wiring import nesc
    s = nesc.build(7)
    rng = np.random.default_rng(1)
    n = 100
    lat = rng.uniform(-1.0, 1.0, n)
    lon = rng.uniform(-3.0, 3.0, n)
    ic = InitialState.from_geodetic(lat, lon, 9000.0, (50.0, -20.0, 5.0), (0.1, 0.2, 0.3), (0.1, 0.0, -0.1),
                                    earth=s.sim.earth)
    batch = s.sim.run(ic, 10.0)
    j = 37
    one = InitialState(ic.r_I[j:j + 1], ic.v_I[j:j + 1], ic.q_BI[j:j + 1], ic.omega_B[j:j + 1])
    alone = s.sim.run(one, 10.0)
    assert np.array_equal(batch.x[j], alone.x[0])
    assert np.array_equal(batch.y[j], alone.y[0])


class _CutoffFSW:
    """Commands a cutoff at an exact time inside a frame."""

    def __init__(self, t_cut):
        self.t_cut = t_cut

    def reset(self, n, t0):
        self.n = n

    def step(self, t, meas):
        from flightsim.fsw import Commands
        return Commands(np.zeros((self.n, 1, 2)), np.ones((self.n, 1), bool),
                        cutoff_time_s=np.full((self.n, 1), self.t_cut))


@pytest.mark.parametrize("t_cut", [1.234, 7.0, 12.3456])
def test_commanded_cutoff_inside_a_frame_is_exact(t_cut):
    veh = _rocket()
    sim = Simulation(veh, Earth.sphere(rotating=False), dt=0.01, fsw_dt=0.1, alt_min_m=None,
                     flight_software=_CutoffFSW(t_cut))
    res = sim.run(_circular_state(7.5e6), 20.0)
    dv = np.linalg.norm(np.nansum(res.x[0, 1:, -6:-3], axis=0))
    m0, mdot = 1500.0, 6.0
    expect = 10000.0 / 3.0 * math.log(m0 / (m0 - mdot * t_cut))
    # as in test_rocket_equation_in_vacuum: round-off of t_cut / dt steps (x10) bounds both; a cutoff at the step
    # or the frame instead of t_cut is off by up to mdot dt = 0.06 kg
    n_steps = t_cut / 0.01
    eps = np.finfo(float).eps
    assert abs(dv - expect) < 10.0 * n_steps * eps * expect
    assert res.final_x[0, 13] == pytest.approx(1000.0 - mdot * t_cut, abs=10.0 * n_steps * eps * 1000.0)
    assert any(e["name"] == "engine cutoff command" for e in res.events)


def test_coast_rk4_conserves_the_two_body_energy_and_runs_backwards():
    """``flightsim.earth.coast_rk4`` (the back-propagation of an insertion state to the cutoff instant): in the
    spherical field the specific energy and angular momentum are conserved to RK4's error (one orbit of 5 s steps:
    relative 1e-9, a step's truncation ~(n h)^5 with n h = 0.006); a coast forward then the same backwards returns
    to the start within twice one orbit's global error (RK4 is not time-symmetric: ~r (n h)^4 = 1e-4 m, 1e-3 m
    allowed); and each step is the textbook formula evaluated with numpy arrays, bit for bit."""
    from flightsim.earth import coast_rk4
    e = Earth.sphere()
    r0 = np.array([6.678e6, 1.0e5, -2.0e5])
    v0 = np.array([-120.0, 7.2e3, 1.5e3])
    energy = lambda r, v: 0.5 * v @ v - e.mu / np.linalg.norm(r)
    P = 2 * math.pi * math.sqrt((-e.mu / (2 * energy(r0, v0))) ** 3 / e.mu)
    n = int(P / 5.0)
    r1, v1 = coast_rk4(r0, v0, P / n, n, e.mu, e.a, e.J2)
    assert abs(energy(r1, v1) / energy(r0, v0) - 1) < 1e-9
    h0, h1 = np.cross(r0, v0), np.cross(r1, v1)
    assert np.linalg.norm(h1 - h0) / np.linalg.norm(h0) < 1e-9
    r2, v2 = coast_rk4(r1, v1, -P / n, n, e.mu, e.a, e.J2)
    assert np.linalg.norm(r2 - r0) < 1e-3 and np.linalg.norm(v2 - v0) < 1e-6
    # one step against the vector formula (WGS84 J2 field), bit for bit
    w = Earth.wgs84()
    h = -0.004
    k1r, k1v = v0, w.gravity(r0)
    k2r, k2v = v0 + 0.5 * h * k1v, w.gravity(r0 + 0.5 * h * k1r)
    k3r, k3v = v0 + 0.5 * h * k2v, w.gravity(r0 + 0.5 * h * k2r)
    k4r, k4v = v0 + h * k3v, w.gravity(r0 + h * k3r)
    r_ref = r0 + h / 6 * (k1r + 2 * k2r + 2 * k3r + k4r)
    v_ref = v0 + h / 6 * (k1v + 2 * k2v + 2 * k3v + k4v)
    r3, v3 = coast_rk4(r0, v0, h, 1, w.mu, w.a, w.J2)
    assert np.array_equal(r3, r_ref) and np.array_equal(v3, v_ref)
