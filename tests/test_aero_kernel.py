"""Aerodynamic force and moment sources of the kernel against hand calculations; table lookups and policies."""

import math

import numpy as np
import pytest

from flightsim import kernel as K
from flightsim.atmosphere import US76
from flightsim.earth import Earth
from flightsim.sim import InitialState, Simulation
from flightsim.vehicle import AeroConfig, MassElement, VehicleModel, point_mass_props


def _vehicle(interp="linear", policy="error", mach_top=8.0):
    mach = np.array([0.0, 0.5, 1.0, mach_top])
    alpha = np.radians([0.0, 5.0, 10.0, 20.0])
    CA = np.add.outer(np.array([0.3, 0.5, 0.4, 0.25]), np.array([0.0, 0.01, 0.02, 0.05]))
    CN = np.outer(np.array([2.0, 2.5, 2.2, 2.0]), np.sin(alpha) * 1.0) + 0.0
    xcp = np.full((4, 4), 30.0)
    aero = AeroConfig("a", 10.0, mach, alpha, CA, CN, xcp, interp=interp, out_of_table=policy)
    el = MassElement("m", np.array([0.0]), point_mass_props(1e4, [20.0, 0.0, -1.0], np.diag([1e4, 1e5, 1e5]))[None], 0.0)
    return VehicleModel("v", (el,), (), (aero,))


def _state(alt, speed, alpha, earth):
    # level flight heading north at the equator-ish, pitch = alpha so that the body is at alpha to the air
    return InitialState.from_geodetic(0.2, 0.3, alt, (speed, 0.0, 0.0), (0.0, alpha, 0.0), (0.0, 0.0, 0.0),
                                      earth=earth)


def test_aero_force_and_moment_hand_calculation():
    earth = Earth.wgs84()
    veh = _vehicle()
    sim = Simulation(veh, earth, dt=0.01, fsw_dt=0.01, alt_min_m=None)
    alt, V, alpha = 10000.0, 400.0, math.radians(4.0)
    res = sim.run(_state(alt, V, alpha, earth), 0.01)
    T, p, rho, a = US76().properties(alt)
    qbar = 0.5 * rho * V**2
    M = V / a
    # hand bilinear interpolation between the breakpoints around (M, 4 deg)
    aer = veh.aero_configs[0]
    def bilin(tab):
        return float(np.interp(alpha, aer.alpha_rad, [np.interp(M, aer.mach, tab[:, j]) for j in range(4)]))

    CA, CN = bilin(aer.CA), bilin(aer.CN)
    y0 = res.y[0, 0]
    # the kernel's atmosphere is the 10 m table (1e-7 of the model, tests/test_atmosphere.py)
    assert y0[K.YI["mach"]] == pytest.approx(M, rel=1e-7)
    assert y0[K.YI["qbar_Pa"]] == pytest.approx(qbar, rel=1e-7)
    assert y0[K.YI["alpha_rad"]] == pytest.approx(alpha, abs=1e-12)
    Fx, Fz = y0[K.YI["Fa_x_N"]], y0[K.YI["Fa_z_N"]]
    qb = y0[K.YI["qbar_Pa"]]
    M = y0[K.YI["mach"]]
    CA, CN = bilin(aer.CA), bilin(aer.CN)
    assert Fx == pytest.approx(-qb * 10.0 * CA, rel=1e-12)
    assert Fz == pytest.approx(-qb * 10.0 * CN, rel=1e-12)      # normal force against the cross-flow (+w)
    # moment about the centre of mass (20, 0, -1) of the force applied at (30, 0, 0): M_y = lz Fx - lx Fz
    My = 1.0 * Fx - 10.0 * Fz
    assert y0[K.YI["Ma_y_Nm"]] == pytest.approx(My, rel=1e-12)


def test_out_of_table_error_stops_the_run_with_a_reason():
    earth = Earth.wgs84()
    sim = Simulation(_vehicle(policy="error", mach_top=2.0), earth, dt=0.01, fsw_dt=0.1, alt_min_m=None)
    res = sim.run(_state(10000.0, 900.0, 0.02, earth), 1.0)          # Mach ~3 > 2
    assert res.status[0] == K.ST_TABLE
    assert "table out of range" in res.reason[0]


def test_out_of_table_clamp_is_counted():
    earth = Earth.wgs84()
    sim = Simulation(_vehicle(policy="clamp", mach_top=2.0), earth, dt=0.01, fsw_dt=0.1, alt_min_m=None)
    res = sim.run(_state(10000.0, 900.0, 0.02, earth), 1.0)
    assert res.status[0] == K.ST_TFINAL
    assert res.table_clamps[0] == 100


@pytest.mark.parametrize("cubic", [False, True])
def test_table_interpolation_exact_at_breakpoints(cubic):
    xb = np.array([0.0, 0.5, 1.2, 2.0, 4.0])
    yb = np.array([0.0, 0.1, 0.3])
    tab = np.random.default_rng(3).normal(size=(5, 3))
    col = np.empty(5)
    for i, x in enumerate(xb):
        for j, y in enumerate(yb):
            assert K.interp2(xb, 5, yb, 3, tab, x, y, cubic, col) == pytest.approx(tab[i, j], abs=1e-14)


def test_cubic_reproduces_quadratic_inside_and_linear_is_bilinear():
    xb = np.linspace(0.0, 4.0, 9)
    yb = np.linspace(0.0, 1.0, 6)
    tab = np.add.outer(xb**2, 3 * yb)
    col = np.empty(9)
    # Catmull-Rom slopes are exact for quadratics on a uniform grid: interior values exact
    v = K.interp2(xb, 9, yb, 6, tab, 1.73, 0.37, True, col)
    assert v == pytest.approx(1.73**2 + 3 * 0.37, abs=1e-12)
    lin = K.interp2(xb, 9, yb, 6, tab, 1.75, 0.37, False, col)
    assert lin == pytest.approx(0.5 * (1.5**2 + 2.0**2) + 3 * 0.37, abs=1e-12)


def test_rk4_agrees_with_solve_ivp():
    """The fixed-step RK4 stepper against scipy's DOP853 at tight tolerance on the same derivative (NESC case 3,
    a tumbling brick with damping: rotational and translational coupling)."""
    from scipy.integrate import solve_ivp
    from runs import nesc
    from flightsim.deltas import run_parameters
    from flightsim.sim import _pack_vehicle, _pack_atmosphere, _pack_winds
    s = nesc.build(3)
    sim, ic = s.sim, s.initial
    res = sim.run(ic, 10.0)
    veh = _pack_vehicle(sim.vehicle)
    atm_s, atm_tab = _pack_atmosphere(sim.atmosphere)
    w_alt, w_ne, w_n = _pack_winds([None], 1)
    disc = np.array([0, 0, 0, 1], np.int64)
    work = np.empty(64)
    dx = np.empty(sim.nx)
    pm = run_parameters(sim.vehicle, 1)[0]

    def f(t, x):
        K.deriv(t, x, dx, disc, np.zeros((1, 2)), pm, veh["mp_bp"], veh["mp_rows"], veh["mp_n"],
                veh["eg_i"], veh["eg_f"], veh["ae_mach"], veh["ae_alpha"], veh["ae_tab"], veh["ae_cd"], veh["ae_s"],
                veh["ae_n"], atm_s, atm_tab, w_alt[0], w_ne[0], w_n[0:1], np.zeros((1, 3)), np.array([0, 1.0, 0]),
                sim.earth.params, 1, 0, work, False, np.empty(1))
        return dx.copy()

    x0 = res.x[0, 0].copy()
    sol = solve_ivp(f, (0.0, 10.0), x0, method="DOP853", rtol=1e-12, atol=1e-12)
    xe = sol.y[:, -1]
    xr = res.final_x[0]
    assert np.max(np.abs(xr[0:3] - xe[0:3])) < 1e-6          # m
    assert np.max(np.abs(xr[3:6] - xe[3:6])) < 1e-7          # m/s
    qe = xe[6:10] / np.linalg.norm(xe[6:10])
    assert np.max(np.abs(xr[6:10] - qe)) < 1e-9
    assert np.max(np.abs(xr[10:13] - xe[10:13])) < 1e-9      # rad/s
