"""Per-engine gimbals in the 6DOF kernel: each engine's thrust line about its own mount point.

The kernel's engine source (``flightsim.kernel.src_engine``) is checked against the closed-form sum of r x F over
the engines of the mount geometry, computed here independently in numpy; equal deflections of a per-engine group
must reproduce the lumped group (the resultant of parallel equal thrusts passes through the mounts' centroid).
Tolerances: both sides evaluate the same products in float64, so they agree to ~1e-15 relative; 1e-12 is used.
"""

import math

import numpy as np
import pytest

from flightsim import kernel as K
from flightsim.errors import InputError
from flightsim.sim import _pack_atmosphere, _pack_vehicle, _pack_winds, InitialState, Simulation
from flightsim.vehicle import EngineGroup, MassElement, VehicleModel, point_mass_props
from flightsim.deltas import run_parameters

T_ENG = 2.7e6             # vacuum thrust per engine [N]
R_RING = 2.44             # mount ring radius [m]
CANT = math.radians(5.0)
CG = np.array([40.0, 0.3, -1.2])
J = np.diag([2.0e7, 4.0e8, 4.1e8])


def _mounts(n=3, phase=0.3):
    ang = phase + 2 * np.pi * np.arange(n) / n
    return np.stack([np.zeros(n), R_RING * np.sin(ang), R_RING * np.cos(ang)], axis=1)


def _vehicle(per_engine=True):
    el = MassElement("stage", np.array([0.0]), point_mass_props(1.0e6, CG, J)[None], 0.0)
    eng = EngineGroup("core", 0, 3, T_ENG, 600.0, 0.0, np.zeros(3), cant_pitch_rad=CANT,
                      gimbal_limit_rad=math.radians(9.0), actuator_tau_s=0.05,
                      actuator_rate_rad_s=math.radians(10.0), mounts_m=_mounts() if per_engine else None)
    return VehicleModel("v", (el,), (eng,), ())


def _derivative(veh, deflections):
    """Body-rate derivative and specific force of the vehicle at rest in vacuum (1,000 km up: no air) with the
    actuators' actual deflections set to deflections (A, 2) [rad]."""
    sim = Simulation(veh, dt=0.01, fsw_dt=0.01, alt_min_m=None)
    ic = InitialState.from_geodetic(0.0, 0.0, 1.0e6)
    p = _pack_vehicle(veh)
    atm_s, atm_tab = _pack_atmosphere(sim.atmosphere)
    w_alt, w_ne, w_n = _pack_winds([None], 1)
    x = np.zeros(sim.nx)
    x[0:3], x[3:6], x[6:10] = ic.r_I[0], ic.v_I[0], ic.q_BI[0]
    iD = 13 + 1
    x[iD:iD + 2 * p["nA"]] = np.asarray(deflections, float).ravel()
    dx = np.empty(sim.nx)
    disc = np.array([0, 0, 0, 1, 1], np.int64)
    y = np.empty(K.NY)
    K.deriv(0.0, x, dx, disc, np.zeros((p["nA"], 2)), run_parameters(veh, 1)[0], p["mp_bp"], p["mp_rows"],
            p["mp_n"], p["eg_i"], p["eg_f"], p["ea_i"], p["ea_f"], p["ae_mach"], p["ae_alpha"], p["ae_tab"],
            p["ae_cd"], p["ae_s"], p["ae_n"], atm_s, atm_tab, w_alt[0], w_ne[0], w_n[0:1], np.zeros((1, 3)),
            np.array([0, 1.0, 0]), sim.earth.params, 1, 1, np.empty(64), True, y)
    return dx[10:13].copy(), y[K.YI["f_x_m_s2"]:K.YI["f_z_m_s2"] + 1].copy(), y[K.YI["thrust_N"]]


def _closed_form(deflections, mounts):
    """sum over engines of (mount - cg) x T u(cant + dp, dy), and the force sum (numpy, independent of the
    kernel)."""
    F = np.zeros(3)
    M = np.zeros(3)
    for (dp, dy), r in zip(deflections, mounts):
        ep, ey = CANT + dp, dy
        f = T_ENG * np.array([math.cos(ep) * math.cos(ey), math.sin(ey), math.sin(ep) * math.cos(ey)])
        F += f
        M += np.cross(r - CG, f)
    return F, M


@pytest.mark.parametrize("defl_deg", [
    [(0.0, 1.0), (0.0, 1.0), (0.0, 1.0)],             # common yaw: yaw moment, roll from the cg offset only
    [(0.0, 1.0), (0.0, -0.5), (0.0, -0.5)],           # differential yaw: roll
    [(2.0, -0.3), (-1.0, 0.7), (0.5, 2.5)],           # arbitrary
])
def test_differential_gimbal_roll_moment_matches_r_cross_f(defl_deg):
    d = np.radians(defl_deg)
    wdot, f, T = _derivative(_vehicle(), d)
    F, M = _closed_form(d, _mounts())
    # at rest w = 0: w' = J^-1 M exactly (J diagonal about the cg)
    assert np.allclose(wdot * np.diag(J), M, rtol=1e-12, atol=1e-9 * np.abs(M).max())
    assert np.allclose(f * 1.0e6, F, rtol=1e-12)
    assert T == pytest.approx(3 * T_ENG, rel=1e-14)


def test_differential_yaw_rolls_and_the_lumped_group_cannot():
    d = np.radians([(0.0, 1.0), (0.0, -0.5), (0.0, -0.5)])
    wdot, _, _ = _derivative(_vehicle(), d)
    # roll moment of the differential: -sum(dz_a T sin(dy_a)) about the cg (closed form of the ring)
    Mx = -sum((r[2] - CG[2]) * T_ENG * math.sin(dy) for (dp, dy), r in zip(d, _mounts())) \
        + sum((r[1] - CG[1]) * T_ENG * math.sin(CANT) * math.cos(dy) for (dp, dy), r in zip(d, _mounts()))
    assert wdot[0] * J[0, 0] == pytest.approx(Mx, rel=1e-12)
    assert abs(Mx) > 1e4                                 # a real roll moment (about 5e4 N m per degree here)


def test_equal_deflections_reproduce_the_lumped_group():
    d1 = np.radians([1.3, -0.7])
    w_per, f_per, _ = _derivative(_vehicle(True), np.tile(d1, (3, 1)))
    w_lump, f_lump, _ = _derivative(_vehicle(False), d1[None, :])
    assert np.allclose(w_per, w_lump, rtol=1e-12, atol=1e-15)
    assert np.allclose(f_per, f_lump, rtol=1e-12)


def test_mounts_must_be_centred_on_the_thrust_point():
    with pytest.raises(InputError, match="centroid"):
        EngineGroup("core", 0, 3, T_ENG, 600.0, 0.0, np.array([0.0, 0.0, 1.0]), mounts_m=_mounts())
    with pytest.raises(InputError, match="one mount per engine"):
        EngineGroup("core", 0, 3, T_ENG, 600.0, 0.0, np.zeros(3), mounts_m=_mounts(2))


def test_group_commands_drive_every_actuator_of_the_group():
    """A flight software that commands per group (N, G, 2) still flies a per-engine vehicle: each engine of the
    group takes the group's command (the same trajectory as the lumped vehicle to round-off)."""
    from flightsim.fsw import Commands

    class Hold:
        def reset(self, n, t0):
            self.n = n

        def step(self, t, meas):
            return Commands(np.full((self.n, 1, 2), math.radians(0.5)), np.ones((self.n, 1), bool))

    ic = InitialState.from_geodetic(0.0, 0.0, 1.0e6)
    out = []
    for per in (True, False):
        sim = Simulation(_vehicle(per), dt=0.01, fsw_dt=0.1, alt_min_m=None, flight_software=Hold())
        r = sim.run(ic, 1.0)
        out.append(r.final_x)
    assert np.allclose(out[0][0, 10:13], out[1][0, 10:13], rtol=1e-9, atol=1e-15)
    assert np.allclose(out[0][0, 0:6], out[1][0, 0:6], rtol=1e-13)


class _StepCommand:
    """A flight software that commands (pitch, yaw) = cmd [rad] from t = 0 and holds it (Python executive)."""

    def __init__(self, cmd):
        self.cmd = np.asarray(cmd, float)

    def reset(self, n, t0):
        self.n = n

    def step(self, t, meas):
        from flightsim.fsw import Commands
        return Commands(delta_cmd=np.broadcast_to(self.cmd, (self.n, 1, 2)).copy(),
                        engine_on=np.ones((self.n, 1), bool))


def _lag_rate_limited(d0, c, t, tau, rate):
    """The first-order lag with rate limit from d0 towards c, written from its two phases (numpy): the slew at
    the rate limit until |c - d| = rate tau, then the exponential decay with tau."""
    e = c - d0
    band = rate * tau
    if abs(e) <= band:
        return c - e * np.exp(-t / tau)
    t1 = (abs(e) - band) / rate
    sg = np.sign(e)
    return np.where(t <= t1, d0 + sg * rate * t, c - sg * band * np.exp(-(t - t1) / tau))


@pytest.mark.parametrize("dt", [0.1, 0.01])
def test_actuator_lag_and_rate_limit_are_exact_at_every_step(dt):
    """The stepper advances the deflections with the exact solution of the lag with rate limit (the command is
    held over a frame), so they equal the analytic response at every recorded time to round-off, whatever the
    step: here a 5 deg pitch step (0.45 s at the 10 deg/s limit, then the 0.05 s lag; tau/dt = 0.5 at dt = 0.1,
    where RK4 on the lag itself would be off by a factor 2.5 per step) and a 0.2 deg yaw step (inside the
    band rate tau = 0.5 deg: the lag alone). Tolerance 1e-12 rad: round-off of the sums over steps."""
    veh = _vehicle(per_engine=False)
    cmd = np.radians([5.0, 0.2])
    sim = Simulation(veh, dt=dt, fsw_dt=0.1, alt_min_m=None, flight_software=_StepCommand(cmd))
    ic = InitialState.from_geodetic(0.0, 0.0, 1.0e6)
    res = sim.run(ic, 1.5)
    iD = list(res.state_names).index("delta_core_pitch_rad")
    t = res.t - res.t[0]
    tau, rate = 0.05, math.radians(10.0)
    for k in range(2):
        got = res.x[0, :, iD + k]
        # the first frame's command acts from t = 0 (the recorded first row is before any step)
        want = _lag_rate_limited(0.0, cmd[k], t, tau, rate)
        np.testing.assert_allclose(got, want, rtol=0, atol=1e-12)
    assert res.x[0, -1, iD] == pytest.approx(cmd[0], abs=1e-6)     # settled after 1.5 s (exp(-21))
