"""A synthetic A.L.S.-like vehicle for the predictive-simulation and design tests (not the project's A.L.S. data:
round numbers of the right size built from the thesis' engine data, so the tests do not depend on vehicles/).

Imported by the other test_predictive*/test_design* files; the one test here checks its own construction.
"""

import math
from types import SimpleNamespace

import numpy as np
import pytest

from flightsim.atmosphere import US76
from flightsim.constants import DEG, FT, IN, LB, LBF, WGS84_MU, WGS84_OMEGA
from flightsim.vehicle import AeroConfig, EngineGroup, MassElement, VehicleModel, point_mass_props

SPHERE = SimpleNamespace(mu=WGS84_MU, a=6371.0e3, f=0.0, omega=WGS84_OMEGA)
ENGINE_T_VAC = 612e3 * LBF
ENGINE_MDOT = 1427.0 * LB
ENGINE_AEXIT = math.pi * (88.0 * IN / 2) ** 2


def _cyl_J(m, r, L):
    Iyy = m * (3 * r * r + L * L) / 12.0
    return np.diag([0.5 * m * r * r, Iyy, Iyy])


def _element(name, dry_kg, dry_c, prop_max, tank_x0, tank_len, z, r, jett, cfg_after=-1):
    ps = np.linspace(0.0, prop_max, 11)
    rows = []
    for p in ps:
        row = point_mass_props(dry_kg, dry_c, _cyl_J(dry_kg, r, 40.0))
        if p > 0:
            L = tank_len * p / prop_max               # propellant settles at the tank bottom
            row = row + point_mass_props(p, [tank_x0 + L / 2, 0.0, z], _cyl_J(p, r, L))
        rows.append(row)
    return MassElement(name, ps, np.array(rows), prop_max, jettison_on_depletion=jett,
                       aero_config_after_jettison=cfg_after)


def _aero(name, S, xcp0):
    mach = np.array([0.0, 0.6, 0.9, 1.1, 1.3, 2.0, 3.0, 5.0, 8.0])
    alpha = np.radians([0.0, 2.0, 4.0, 8.0, 12.0, 16.0, 20.0, 30.0])
    ca0 = np.array([0.30, 0.32, 0.45, 0.65, 0.62, 0.50, 0.40, 0.30, 0.25])
    cna = np.array([2.6, 2.7, 3.0, 3.4, 3.2, 2.8, 2.5, 2.3, 2.2])     # per rad
    CA = ca0[:, None] * (1.0 - 0.2 * np.sin(alpha[None, :]) ** 2)
    CN = cna[:, None] * np.sin(alpha[None, :]) * np.cos(alpha[None, :]) + 1.5 * np.sin(alpha[None, :]) ** 2
    xcp = xcp0 + 2.0 * np.outer(np.ones_like(mach), np.degrees(alpha) / 30.0)
    return AeroConfig(name, S, mach, alpha, CA, CN, xcp, interp="linear", out_of_table="clamp")


def als_like_vehicle():
    """Masses of the A.L.S. budget (core dry 221,000 lb, payload 100,000 lb, booster dry 170,000 lb, propellant
    2,030,000 lb core / 1,500,000 lb booster), booster centreline 32 ft to -z, all engines canted 5 deg."""
    zb = -32.0 * FT
    core = _element("core", 221_000 * LB, [138.0 * FT - 30.0, 0.0, 0.0], 2_030_000 * LB, 6.0, 45.0, 0.0, 4.5,
                    False)
    boost = _element("booster", 170_000 * LB, [63.5 * FT, 0.0, zb], 1_500_000 * LB, 6.0, 40.0, zb, 4.5, True, 1)
    payload = MassElement("payload", np.array([0.0]),
                          point_mass_props(100_000 * LB, [235 * FT, 0.0, 0.0],
                                           _cyl_J(100_000 * LB, 3.6, 12.0))[None, :], 0.0)
    eg = (EngineGroup("core engines", 0, 3, ENGINE_T_VAC, ENGINE_MDOT, ENGINE_AEXIT, [0.0, 0.0, 0.0],
                      cant_pitch_rad=5 * DEG, gimbal_limit_rad=9 * DEG),
          EngineGroup("booster engines", 1, 7, ENGINE_T_VAC, ENGINE_MDOT, ENGINE_AEXIT, [0.0, 0.0, zb],
                      cant_pitch_rad=5 * DEG, gimbal_limit_rad=9 * DEG))
    aero = (_aero("core+booster", 2 * math.pi * 4.57 ** 2, 60.0), _aero("core", math.pi * 4.57 ** 2, 62.0))
    return VehicleModel("ALS-like test vehicle", (core, boost, payload), eg, aero)


def make_model(**kw):
    from gnc.planning.predictive import InsertionTarget, LaunchSite, PredictiveModel
    r = SPHERE.a + 148e3
    ra = SPHERE.a + 278e3
    tgt = InsertionTarget(148e3, math.sqrt(SPHERE.mu * (2 / r - 2 / (r + ra))), 0.0)   # perigee of 80 x 150 nmi
    kw.setdefault("dt", 1.0)
    # the law of these tests entered at once (the analytic checks of alpha_1 from the kick's end on): the blends of
    # the flight software's default (4 s kick end, 10 s separation cap) are tested by name where they are passed
    kw.setdefault("kick_blend_s", 0.0)
    kw.setdefault("sep_blend_s", 0.0)
    return PredictiveModel(als_like_vehicle(), earth=SPHERE, atmosphere=US76(), site=LaunchSite(28.5 * DEG, 90 * DEG),
                           target=tgt, **kw)


def test_vehicle_builds():
    v = als_like_vehicle()
    m, c, J = v.mass_properties([2_030_000 * LB, 1_500_000 * LB, 0.0])
    assert m == pytest.approx(4_021_000 * LB, rel=1e-12)
    assert c[2] < 0 and J[1, 1] > 0
