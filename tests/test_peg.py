"""Powered Explicit Guidance: building blocks against analytic results, and closed-loop vacuum point-mass flights
to the insertion target (issue 5 acceptance: altitude < 100 m, speed < 0.3 m/s, flight-path angle < 0.01 deg,
inclination < 0.01 deg).

The truth model here is independent of PEG: a fixed-step RK4 point mass in an inverse-square field, thrust along
the commanded direction held over each 0.1 s frame, phase depletion (and mass drop) and engine cut-off handled
as events at their exact times inside a frame.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import quad, solve_ivp

from flightsim.constants import DEG, NMI, WGS84_A, WGS84_J2, WGS84_MU as MU
from flightsim.errors import InputError
from gnc.guidance import peg_kernel as K
from gnc.guidance.peg import (PEG, BurnPhase, PegSettings, PegStatus, PegTarget, orbit_elements, peg_solve,
                              plane_normal, plane_normal_through)

R_P = WGS84_A + 80 * NMI
R_A = WGS84_A + 150 * NMI
INC = 95 * DEG
RAAN = 0.3
H_T = plane_normal(INC, RAAN)
TARGET = PegTarget.from_apsides(R_P, R_A, H_T)
ISP = 428.9
CORE = BurnPhase.from_isp(3 * 2.72e6, ISP, m_end_kg=100e3)
TWO = [BurnPhase.from_isp(10 * 2.72e6, ISP, m_end_kg=700e3, drop_kg=60e3),
       BurnPhase.from_isp(3 * 2.72e6, ISP, m_end_kg=80e3)]


# ------------------------------------------------------------------------------------------ truth model
def _rk4(y, u, thrust, mdot, h, j2=0.0):
    """RK4 step of y = (r, v, m, integrated specific force) with the thrust direction u held."""
    def f(y):
        r = y[:3]
        rn = math.sqrt(r @ r)
        a_thrust = thrust / y[6] * u
        a = a_thrust - MU * r / rn**3
        if j2:
            z2 = (r[2] / rn) ** 2
            k = -1.5 * j2 * MU * WGS84_A**2 / rn**5
            a = a + k * np.array([r[0] * (1 - 5 * z2), r[1] * (1 - 5 * z2), r[2] * (3 - 5 * z2)])
        return np.concatenate([y[3:6], a, [-mdot], a_thrust])

    k1 = f(y)
    k2 = f(y + 0.5 * h * k1)
    k3 = f(y + 0.5 * h * k2)
    k4 = f(y + h * k3)
    return y + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)


def fly(peg, t0, r0, v0, m0, phases, dt=0.1, every=10, thrust_scale=1.0, give_accel=False, j2=0.0,
        give_dv_sensed=False, t_max=1500.0, switch=None):
    """Fly one vacuum point-mass trajectory under PEG. PEG is updated every `every` frames (and in every frame
    once terminal, to refine the cut-off time). j2 > 0 adds the Earth's oblateness to the truth (PEG models a
    point mass); give_dv_sensed hands PEG the exact sensed velocity increments (an ideal IMU); switch =
    (t_s, new_phases): at t_s the truth continues with new_phases and PEG is told (set_phases), e.g. engine out.
    Returns (t_cutoff, y, log of (t, status, t_go, iterations))."""
    y = np.concatenate([r0, v0, [m0], np.zeros(3)])
    t = t0
    k = 0
    peg.reset(1, t0)
    frame = 0
    out = None
    log = []
    while t < t0 + t_max:
        if switch is not None and t >= switch[0] - 1e-9:
            phases, k = switch[1], 0
            peg.set_phases(phases)
            switch = None
        ph = phases[k]
        thrust = ph.thrust_N * thrust_scale
        mdot = ph.mdot_kg_s * thrust_scale
        if frame % every == 0 or out.status[0] == PegStatus.TERMINAL:
            acc = [thrust / y[6]] if give_accel else None
            dvs = y[None, 7:10].copy() if give_dv_sensed else None
            out = peg.update(t, y[None, :3], y[None, 3:6], [y[6]], a_sensed=acc, dv_sensed_I=dvs)
            y[7:10] = 0.0
            log.append((t, int(out.status[0]), float(out.t_go[0]), int(out.iterations[0])))
            assert np.all(np.isfinite(out.u_I)) and np.isfinite(out.t_go).all()
        if out.cutoff[0]:
            break
        u = peg.direction(t + 0.5 * dt)[0]      # held over the frame: the law at mid-frame
        t_cut = out.t_cutoff[0] if out.status[0] == PegStatus.TERMINAL else math.inf
        t_dep = t + (y[6] - ph.m_end_kg) / mdot if ph.m_end_kg else math.inf
        te = min(t + dt, t_dep, t_cut)
        if te > t:
            y = _rk4(y, u, thrust, mdot, te - t, j2)
        t = te
        if te == t_cut:
            break
        if te == t_dep:
            y[6] -= ph.drop_kg
            k += 1
            if k >= len(phases):
                break
            continue
        frame += 1
    return t, y, log


def initial_state(alt, speed, fpa_deg, off_plane_deg=0.0, u=0.2):
    """Position in the target plane at argument of latitude u, velocity at fpa, yawed off-plane."""
    node = np.array([math.cos(RAAN), math.sin(RAAN), 0.0])
    rhat = math.cos(u) * node + math.sin(u) * np.cross(H_T, node)
    d = np.cross(H_T, rhat)
    a = off_plane_deg * DEG
    d = math.cos(a) * d + math.sin(a) * H_T
    return (WGS84_A + alt) * rhat, speed * (math.sin(fpa_deg * DEG) * rhat + math.cos(fpa_deg * DEG) * d)


def insertion_errors(y):
    el = orbit_elements(y[:3], y[3:6])
    return (abs(el["radius_m"] - R_P), abs(el["speed_m_s"] - TARGET.speed_m_s), abs(el["fpa_rad"]) / DEG,
            abs(el["inclination_rad"] - INC) / DEG)


def assert_on_target(y):
    dh, dv, dg, di = insertion_errors(y)
    assert dh < 100.0, dh
    assert dv < 0.3, dv
    assert dg < 0.01, dg
    assert di < 0.01, di


# ------------------------------------------------------------------------------------------ building blocks
@pytest.mark.parametrize("r0,v0,dt", [
    ([6.5e6, 0, 0], [0, 7.9e3, 0.5e3], 400.0),        # ellipse, short arc
    ([6.5e6, 1e5, 3e5], [200.0, 7.0e3, 3e3], 2500.0),  # ellipse, a large part of a revolution
    ([6.5e6, 0, 0], [3e3, 11.5e3, 0], 900.0),          # hyperbola
    ([7.0e6, 0, 0], [0, 7.5e3, 0], -300.0),            # backwards
])
def test_kepler_matches_numerical_integration(r0, v0, dt):
    r0 = np.array(r0, float)
    v0 = np.array(v0, float)
    r, v, ok = K.kepler(r0, v0, dt, MU)
    assert ok

    def f(t, y):
        return np.concatenate([y[3:], -MU * y[:3] / np.linalg.norm(y[:3]) ** 3])

    sol = solve_ivp(f, (0, dt), np.concatenate([r0, v0]), method="DOP853", rtol=1e-12, atol=1e-6)
    assert np.allclose(r, sol.y[:3, -1], atol=1e-3, rtol=0)
    assert np.allclose(v, sol.y[3:, -1], atol=1e-6, rtol=0)
    # conservation: energy and angular momentum
    e0 = 0.5 * v0 @ v0 - MU / np.linalg.norm(r0)
    e1 = 0.5 * v @ v - MU / np.linalg.norm(r)
    assert abs(e1 - e0) < 1e-9 * abs(e0)
    h0 = np.cross(r0, v0)
    assert np.linalg.norm(np.cross(r, v) - h0) < 1e-11 * np.linalg.norm(h0)


def test_burn_plan_single_phase_is_the_rocket_equation():
    ph = np.array([[8.16e6, ISP * 9.80665, 100e3, 0.0]])
    m0, dv = 500e3, 4000.0
    tgo, L, J, S, Q, reach, ok, seg = K.burn_plan(dv, m0, ph)
    ve = ISP * 9.80665
    tau = m0 / (8.16e6 / ve)
    assert ok and reach
    assert tgo == pytest.approx(tau * (1 - math.exp(-dv / ve)), rel=1e-13)
    assert L == pytest.approx(dv, rel=1e-13)


def test_burn_plan_two_phases_integrals_against_quadrature():
    K_TWO = np.array([[p.thrust_N, p.ve_m_s, p.m_end_kg, p.drop_kg] for p in TWO])
    m0, dv = 900e3, 7000.0
    tgo, L, J, S, Q, reach, ok, seg = K.burn_plan(dv, m0, K_TWO)
    assert ok and reach and len(seg) == 2
    # phase 1 lasts until the mass reaches 700 t
    assert seg[0, 1] == pytest.approx((900e3 - 700e3) / TWO[0].mdot_kg_s, rel=1e-13)
    t1 = seg[0, 1]

    def a(s):
        if s < t1:
            return TWO[0].thrust_N / (m0 - TWO[0].mdot_kg_s * s)
        return TWO[1].thrust_N / (640e3 - TWO[1].mdot_kg_s * (s - t1))

    qa = dict(points=[t1], epsabs=0, epsrel=1e-12, limit=200)
    assert L == pytest.approx(quad(a, 0, tgo, **qa)[0], rel=1e-10)
    assert L == pytest.approx(dv, rel=1e-12)
    assert J == pytest.approx(quad(lambda s: a(s) * s, 0, tgo, **qa)[0], rel=1e-10)
    assert S == pytest.approx(quad(lambda s: a(s) * (tgo - s), 0, tgo, **qa)[0], rel=1e-10)
    assert Q == pytest.approx(quad(lambda s: a(s) * s * (tgo - s), 0, tgo, **qa)[0], rel=1e-10)
    # too little propellant: flagged, burns both phases to depletion
    tgo2, L2, _, _, _, reach2, ok2, _ = K.burn_plan(20000.0, m0, K_TWO)
    assert ok2 and not reach2
    assert tgo2 == pytest.approx(200e3 / TWO[0].mdot_kg_s + 560e3 / TWO[1].mdot_kg_s, rel=1e-12)
    assert L2 == pytest.approx(TWO[0].ve_m_s * math.log(900 / 700) + TWO[1].ve_m_s * math.log(640 / 80), rel=1e-12)
    tgo3, _, _, _, _, reach3, ok3, seg3 = K.burn_plan(5000.0, 650e3, K_TWO)   # below phase 1's end mass
    assert ok3 and reach3 and seg3.shape[0] == 1                               # starts in phase 2
    assert tgo3 == pytest.approx(650e3 / TWO[1].mdot_kg_s * (1 - math.exp(-5000.0 / TWO[1].ve_m_s)), rel=1e-13)


def test_plane_normal_and_plane_through_a_site():
    n = plane_normal(INC, RAAN)
    assert np.linalg.norm(n) == pytest.approx(1.0, abs=1e-15)
    assert math.acos(n[2]) == pytest.approx(INC, abs=1e-14)
    assert n @ np.array([math.cos(RAAN), math.sin(RAAN), 0.0]) == pytest.approx(0.0, abs=1e-15)
    lat, lon = 34.74 * DEG, -120.57 * DEG   # Vandenberg (geocentric-ish; only geometry matters here)
    site = WGS84_A * np.array([math.cos(lat) * math.cos(lon), math.cos(lat) * math.sin(lon), math.sin(lat)])
    for asc in (True, False):
        h = plane_normal_through(site, INC, ascending=asc)
        assert h @ site == pytest.approx(0.0, abs=1e-6)
        assert math.acos(h[2]) == pytest.approx(INC, abs=1e-12)
        north_going = np.cross(h, site)[2] > 0      # direction of motion at the site
        assert north_going == asc
    with pytest.raises(InputError):
        plane_normal_through(site, 20 * DEG)


def test_bad_input_is_refused():
    with pytest.raises(InputError):
        BurnPhase(-1.0, 4000.0)
    with pytest.raises(InputError):
        PEG(TARGET, [BurnPhase(1e6, 4000.0), BurnPhase(1e6, 4000.0)])       # open phase not last
    with pytest.raises(InputError):
        PEG(TARGET, [BurnPhase(1e6, 4e3, 500e3, 600e3), BurnPhase(1e6, 4e3)])  # drop larger than the mass
    with pytest.raises(InputError):
        PegTarget(R_P, 7800.0, 0.0, (0.0, 0.0, 2.0))
    peg = PEG(TARGET, [CORE])
    with pytest.raises(InputError):
        peg.update(0.0, np.zeros(3), np.zeros(3), 1.0)        # (3,) instead of (N,3)


# ------------------------------------------------------------------------------------------ closed loop
STATES_1 = [(60e3, 2500.0, 20.0, 0.5, 500e3), (50e3, 2000.0, 30.0, -1.0, 550e3), (70e3, 3000.0, 10.0, 0.0, 450e3),
            (120e3, 4500.0, 5.0, 0.3, 300e3)]
STATES_2 = [(60e3, 2200.0, 25.0, 1.0, 900e3), (55e3, 1800.0, 35.0, -0.5, 1000e3)]


@pytest.mark.parametrize("every", [10, 20])
@pytest.mark.parametrize("state", STATES_1)
def test_one_phase_reaches_the_target(state, every):
    alt, spd, fpa, yaw, m0 = state
    r0, v0 = initial_state(alt, spd, fpa, yaw)
    t, y, log = fly(PEG(TARGET, [CORE]), 130.0, r0, v0, m0, [CORE], every=every)
    assert_on_target(y)
    assert log[0][1] == PegStatus.CONVERGED and log[0][3] <= 8          # cold start: a few passes
    assert all(s in (PegStatus.CONVERGED, PegStatus.CONVERGING, PegStatus.TERMINAL) for _, s, _, _ in log)
    # the cut-off time predicted at the first update is close to the one flown (consistency of the predictor)
    assert abs(log[0][0] + log[0][2] - t) < 1.0


@pytest.mark.parametrize("state", STATES_2)
def test_two_phases_with_a_mass_drop_reach_the_target(state):
    alt, spd, fpa, yaw, m0 = state
    r0, v0 = initial_state(alt, spd, fpa, yaw)
    t, y, log = fly(PEG(TARGET, TWO), 130.0, r0, v0, m0, TWO, every=10)
    assert_on_target(y)
    assert log[0][3] <= 8
    assert y[6] < 640e3                     # the drop happened and the core flew on


@pytest.mark.parametrize("give_accel", [False, True])
def test_thrust_two_percent_high_still_reaches_the_target(give_accel):
    """PEG carries the nominal engine model; the truth has +2 % thrust and mass flow (same Isp)."""
    r0, v0 = initial_state(60e3, 2500.0, 20.0, 0.5)
    t, y, log = fly(PEG(TARGET, [CORE]), 130.0, r0, v0, 500e3, [CORE], thrust_scale=1.02, give_accel=give_accel)
    assert_on_target(y)


@pytest.mark.parametrize("give_dv_sensed", [False, True])
def test_truth_with_j2_still_reaches_the_target(give_dv_sensed):
    """PEG predicts with a point mass; the truth has J2 (about 1e-3 g of unmodelled acceleration)."""
    r0, v0 = initial_state(60e3, 2500.0, 20.0, 0.5)
    t, y, log = fly(PEG(TARGET, [CORE]), 130.0, r0, v0, 500e3, [CORE], j2=WGS84_J2, give_dv_sensed=give_dv_sensed)
    assert_on_target(y)


def test_sensed_velocity_increments_match_the_navigation_derived_ones():
    """Without J2 the IMU increments and the navigation-derived thrust velocity agree: same flight to < 1 mm/s."""
    r0, v0 = initial_state(60e3, 2500.0, 20.0, 0.5)
    t1, y1, _ = fly(PEG(TARGET, [CORE]), 130.0, r0, v0, 500e3, [CORE])
    t2, y2, _ = fly(PEG(TARGET, [CORE]), 130.0, r0, v0, 500e3, [CORE], give_dv_sensed=True)
    assert abs(t1 - t2) < 1e-4
    assert np.linalg.norm(y1[3:6] - y2[3:6]) < 1e-3


def test_cold_start_converges_and_matches_the_pure_function():
    r0, v0 = initial_state(60e3, 2500.0, 20.0, 0.5)
    out, steer = peg_solve(130.0, r0, v0, 500e3, TARGET, [CORE])
    assert out.status[0] == PegStatus.CONVERGED and out.iterations[0] <= 8
    assert abs(steer["lambda"] @ steer["lambda_dot"]) < 1e-12         # lambda_dot normal to lambda
    # a second cold start from the same state gives the same solution; one more pass changes v_go very little
    peg = PEG(TARGET, [CORE])
    o1 = peg.update(130.0, r0[None], v0[None], [500e3])
    assert np.allclose(o1.u_I, out.u_I, atol=1e-14)
    vgo1 = peg.steering()["v_go"]
    peg.update(130.0, r0[None], v0[None], [500e3])
    assert np.linalg.norm(peg.steering()["v_go"] - vgo1) < 1.0
    # the predicted cut-off radius vector lies in the target plane at the target radius
    rd = peg.steering()["r_d"]
    assert np.linalg.norm(rd) == pytest.approx(R_P, rel=1e-12)
    assert abs(rd @ H_T) < 1e-6 * R_P


def test_batch_equals_single_runs():
    states = [initial_state(*s[:4]) for s in STATES_1]
    masses = np.array([s[4] for s in STATES_1])
    r = np.array([s[0] for s in states])
    v = np.array([s[1] for s in states])
    peg = PEG(TARGET, [CORE])
    peg.reset(len(states), 130.0)
    ob = peg.update(130.0, r, v, masses)
    ob2 = peg.update(131.0, r + v, v, masses - 1000.0)
    for i in range(len(states)):
        p1 = PEG(TARGET, [CORE])
        o = p1.update(130.0, r[i:i + 1], v[i:i + 1], masses[i:i + 1])
        o2 = p1.update(131.0, r[i:i + 1] + v[i:i + 1], v[i:i + 1], masses[i:i + 1] - 1000.0)
        assert np.array_equal(o.u_I[0], ob.u_I[i]) and o.t_go[0] == ob.t_go[i]
        assert np.array_equal(o2.u_I[0], ob2.u_I[i]) and o2.status[0] == ob2.status[i]
    # rows not active stay untouched
    peg.reset(len(states), 130.0)
    act = np.array([True, False, True, False])
    o = peg.update(130.0, r, v, masses, active=act)
    assert list(o.status[~act]) == [PegStatus.UNINITIALISED] * 2
    assert np.all(o.status[act] == PegStatus.CONVERGED)


def test_unreachable_target_gives_a_status_not_nan():
    short = BurnPhase.from_isp(3 * 2.72e6, ISP, m_end_kg=300e3)
    r0, v0 = initial_state(60e3, 2500.0, 20.0, 0.5)
    peg = PEG(TARGET, [short])
    out = peg.update(130.0, r0[None], v0[None], [500e3])
    assert out.status[0] == PegStatus.UNREACHABLE and not out.reachable[0]
    assert np.isfinite(out.u_I).all() and np.isfinite(out.t_go).all()
    assert out.t_go[0] == pytest.approx(200e3 / short.mdot_kg_s, rel=1e-9)   # burns to depletion
    t, y, log = fly(peg, 130.0, r0, v0, 500e3, [short])
    assert y[6] == pytest.approx(300e3, rel=1e-9)
    assert all(np.isfinite(x[2]) for x in log)


def test_numerical_failure_keeps_the_last_steering_and_no_nan():
    r0, v0 = initial_state(60e3, 2500.0, 20.0, 0.5)
    peg = PEG(TARGET, [CORE])
    o = peg.update(130.0, r0[None], v0[None], [500e3])
    u_good = peg.direction(131.0)
    bad = peg.update(131.0, np.full((1, 3), np.nan), v0[None], [499e3])      # broken navigation input
    assert bad.status[0] == PegStatus.FAILED
    assert np.isfinite(bad.u_I).all()
    assert np.allclose(peg.direction(131.0), u_good)
    # a target plane that cannot be reached because the state sits on its normal: fails cleanly
    peg2 = PEG(PegTarget(R_P, 7800.0, 0.0, tuple(r0 / np.linalg.norm(r0))), [CORE])
    o2 = peg2.update(130.0, r0[None], v0[None], [500e3])
    assert o2.status[0] == PegStatus.FAILED and np.isfinite(o2.u_I).all()
    assert o.status[0] == PegStatus.CONVERGED


def test_settings_change_behaviour():
    """Freezing earlier still meets the target (the frozen law is the converged linear-tangent law)."""
    r0, v0 = initial_state(60e3, 2500.0, 20.0, 0.5)
    peg = PEG(TARGET, [CORE], PegSettings(freeze_tgo_s=15.0))
    t, y, log = fly(peg, 130.0, r0, v0, 500e3, [CORE])
    assert_on_target(y)
    frozen = [x for x in log if x[1] == PegStatus.TERMINAL]
    assert 14.0 < frozen[0][2] < 15.0


def test_non_zero_flight_path_angle_target():
    """Insertion away from perigee: radius 160 km altitude, fpa +0.5 deg, speed from vis-viva on the same orbit."""
    r_d = WGS84_A + 160e3
    a = 0.5 * (R_P + R_A)
    tgt = PegTarget(r_d, math.sqrt(MU * (2 / r_d - 1 / a)), 0.5 * DEG, tuple(H_T))
    r0, v0 = initial_state(60e3, 2500.0, 20.0, 0.5)
    t, y, log = fly(PEG(tgt, [CORE]), 130.0, r0, v0, 500e3, [CORE])
    el = orbit_elements(y[:3], y[3:6])
    assert abs(el["radius_m"] - r_d) < 100.0
    assert abs(el["speed_m_s"] - tgt.speed_m_s) < 0.3
    assert abs(el["fpa_rad"] - 0.5 * DEG) / DEG < 0.01
    assert abs(el["inclination_rad"] - INC) / DEG < 0.01


def test_no_propellant_left_is_a_failure_not_a_nan():
    r0, v0 = initial_state(60e3, 2500.0, 20.0, 0.5)
    out = PEG(TARGET, [CORE]).update(130.0, r0[None], v0[None], [90e3])     # below the phase's end mass
    assert out.status[0] == PegStatus.FAILED
    assert np.isfinite(out.u_I).all() and out.t_go[0] == 0.0
    assert np.allclose(out.u_I[0], v0 / np.linalg.norm(v0))                  # prograde fallback


def test_seeded_sweep_of_initial_states():
    """12 seeded random phase-4 start states (one and two phases, 1 or 2 s updates): all on target, cold starts
    converge in a few passes."""
    rng = np.random.default_rng(20261212)
    for j in range(12):
        two = j % 3 == 2
        alt, spd = rng.uniform(50e3, 90e3), rng.uniform(2000.0, 3500.0)
        fpa, yaw = rng.uniform(10.0, 30.0), rng.uniform(-2.0, 2.0)
        m0 = rng.uniform(900e3, 1000e3) if two else rng.uniform(420e3, 600e3)
        ph = TWO if two else [CORE]
        r0, v0 = initial_state(alt, spd, fpa, yaw, u=rng.uniform(-1.0, 1.0))
        t, y, log = fly(PEG(TARGET, ph), 130.0, r0, v0, m0, ph, every=int(rng.choice([10, 20])))
        assert_on_target(y)
        assert log[0][1] == PegStatus.CONVERGED and log[0][3] <= 10, (j, log[0])


def test_engine_out_with_new_phases_still_reaches_the_target():
    """One of three core engines fails 40 s into PEG; PEG is given the two-engine phase and flies on."""
    r0, v0 = initial_state(60e3, 2500.0, 20.0, 0.5)
    two_eng = [BurnPhase.from_isp(2 * 2.72e6, ISP, m_end_kg=100e3)]
    t, y, log = fly(PEG(TARGET, [CORE]), 130.0, r0, v0, 500e3, [CORE], switch=(170.0, two_eng))
    assert_on_target(y)
    t_nom, y_nom, _ = fly(PEG(TARGET, [CORE]), 130.0, r0, v0, 500e3, [CORE])
    assert t > t_nom + 20.0                       # the burn is longer with two engines
    assert y[6] < y_nom[6]                        # and costs propellant (longer gravity loss)


def test_sensed_thrust_lifts_the_last_phase_end_mass():
    """With the thrust acceleration sensed, the last phase is planned as long as dv needs (the real depletion,
    not the onboard model's end mass, ends it): tgo = tau (1 - exp(-dv/ve)) with tau = ve / a_sens. A first
    phase (booster) stays capped at its end mass; without a_sens nothing changes."""
    K_CORE = np.array([[CORE.thrust_N, CORE.ve_m_s, CORE.m_end_kg, 0.0]])
    m, a = 130e3, 3 * 2.72e6 / 130e3
    dv_big = CORE.ve_m_s * math.log(130e3 / 100e3) + 500.0       # 500 m/s more than the model's propellant gives
    t0, _, _, _, _, r0, ok0, _ = K.burn_plan(dv_big, m, K_CORE)
    assert ok0 and not r0 and t0 == pytest.approx(30e3 / CORE.mdot_kg_s, rel=1e-12)   # model: burn to its depletion
    t1, L1, _, _, _, r1, ok1, _ = K.burn_plan(dv_big, m, K_CORE, a)
    tau = CORE.ve_m_s / a
    assert ok1 and r1 and L1 == pytest.approx(dv_big, rel=1e-12)
    assert t1 == pytest.approx(-tau * math.expm1(-dv_big / CORE.ve_m_s), rel=1e-12)
    # past the model's depletion (onboard mass at or below the end mass) the sensed thrust keeps the plan alive
    t2, _, _, _, _, r2, ok2, _ = K.burn_plan(100.0, 100e3, K_CORE, a)
    assert ok2 and r2 and t2 == pytest.approx(-tau * math.expm1(-100.0 / CORE.ve_m_s), rel=1e-12)
    assert not K.burn_plan(100.0, 100e3, K_CORE)[6]                  # without it: no phase left (not ok)
    # two phases, in the first (booster): both stay capped at their end masses (the sensed thrust is the current
    # phase's, and the plan's last phase is planned from the model), so too much dv is still unreachable
    K_TWO = np.array([[p.thrust_N, p.ve_m_s, p.m_end_kg, p.drop_kg] for p in TWO])
    tgo, L, _, _, _, reach, ok, seg = K.burn_plan(20000.0, 900e3, K_TWO, 10 * 2.72e6 / 900e3)
    assert ok and not reach and seg.shape[0] == 2
    assert seg[0, 1] == pytest.approx(200e3 / TWO[0].mdot_kg_s, rel=1e-9)
    assert seg[1, 1] == pytest.approx(560e3 / TWO[1].mdot_kg_s, rel=1e-9)
