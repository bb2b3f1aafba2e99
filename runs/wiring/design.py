"""The predictive model of the project's data files and the design's 6DOF check: the library half of
``flightsim design`` (``runs.commands.design``), also used by the wiring (``runs.wiring.ascent``,
``runs.wiring.replan``), the studies and the design benchmark.

``build_model`` assembles a PredictiveModel from the vehicle, the mission (site, azimuth, insertion target, PEG
start/update), the atmosphere (U.S. 1962, the thesis'), the Earth sphere of the mission and a Vandenberg headwind
profile at a scale; ``fly_sixdof`` flies a designed trajectory in the closed-loop 6DOF.
"""

from __future__ import annotations

import math

import numpy as np


# PEG update period [s] of the closed-loop 6DOF (``runs.wiring.ascent.AscentSetup.peg_update_s``), which a like-for-like
# prediction models
SIXDOF_PEG_UPDATE_S = 1.0


def site_geocentric_radius(lat_rad: float, alt_m: float = 0.0) -> float:
    """Distance [m] from the Earth's centre of a point at geodetic latitude lat_rad and height alt_m on WGS-84
    (the 6DOF's Earth, ``flightsim.earth.Earth.wgs84``)."""
    from flightsim.earth import Earth
    e = Earth.wgs84()
    a, f = float(e.a), float(e.f)
    e2 = f * (2.0 - f)
    s, c = math.sin(lat_rad), math.cos(lat_rad)
    n = a / math.sqrt(1.0 - e2 * s * s)
    return math.hypot((n + alt_m) * c, (n * (1.0 - e2) + alt_m) * s)


def build_model(vehicle="als", mission="als", wind_scale=None, wind_profile=None, dt=1.0, earth_model="round",
                peg_dt_s=None, t_peg_s=None, like_for_like=False, j2=True, tracking=True, reserve=None, **model_kw):
    """PredictiveModel for a vehicle/mission from the data files. wind_scale None: the mission's design scale;
    t_peg_s / peg_dt_s None: the mission's (PEG engagement by ``Mission.peg_start_time`` at the nominal booster
    separation, the rule the 6DOF flies); model_kw go to PredictiveModel (e.g. phase4_plane, exo_pointing;
    attitude_reference defaults to the mission's).

    like_for_like False (the thesis' set-up, used by the design sweep against Tables 6.1-6.2): a sphere of the
    mission's (equatorial) radius, phase 4 in the pitch plane, PEG updated every ``peg_update`` of the mission.
    True (what ``flightsim design`` uses, the model of the 6DOF it is checked against): the sphere through the
    launch site's geocentric radius on WGS-84 with the insertion radius unchanged (on the equatorial sphere the site
    lies 6.9 km too far from the Earth's centre: +0.9 % on-orbit mass), phase 4 in 3-D to the plane of the
    mission's inclination with the plane change and J2 (``phase4_plane='target'``, as ``gnc.fsw.full_ascent.PegPhase4``
    targets), and PEG updated every ``SIXDOF_PEG_UPDATE_S`` (the 6DOF's cycle; the mission's 6 s cycle flies the
    first, cold-start steering for 6 s: -0.65 %). j2 False: the like-for-like phase 4 without the J2 term.
    model_kw phase3_accel (default True here since session 12; ``PredictiveModel``'s own default is False): the
    phase-3 attitude law's own acceleration J theta'' in the moment balance, which the 6DOF's loop flies (the model
    of ``flightsim design`` and of the re-planner, ``runs.wiring.replan``; ``flightsim design --no-law-accel``
    leaves it out).
    tracking (default True): the blends of the flight software's default law (the tracking set,
    ``gnc.guidance.atmospheric.TRACKING``); False: the former step law (``STEP_LAW``), for a flight flown with it.

    reserve (None: ``like_for_like``): a vehicle given by name flies the mission's flight performance reserve
    (``vehicles.loader.load_vehicle_for_mission``: the payload net of ``[performance_reserve] payload_offload``),
    as the 6DOF's ``runs.wiring.ascent.build`` does; False: the vehicle file's payload (the thesis' vehicle of the
    design sweep against Tables 6.1-6.2, whose on-orbit masses carry no reserve). A VehicleModel is flown as given
    (e.g. ``build(setup).vehicle``, already the mission's)."""
    from flightsim.atmosphere import US76
    from flightsim.earth import Earth
    from flightsim.wind import WindProfile
    from gnc.planning.predictive import InsertionTarget, LaunchSite, PredictiveModel
    from vehicles.loader import load_mission, load_vehicle, load_vehicle_for_mission, load_wind_profile
    mis = load_mission(mission) if isinstance(mission, str) else mission
    if isinstance(vehicle, str):
        with_reserve = like_for_like if reserve is None else bool(reserve)
        veh = load_vehicle_for_mission(vehicle, mis) if with_reserve else load_vehicle(vehicle)
    else:
        veh = vehicle
    earth = Earth.sphere(mis.earth_radius_m, rotating=True, mu=mis.mu_m3_s2, omega=mis.omega_rad_s)
    wind = None
    prof = wind_profile or mis.design_wind
    scale = mis.design_wind_scale if wind_scale is None else float(wind_scale)
    if prof and scale > 0:
        alt, n, e = load_wind_profile(prof, scale=scale, from_azimuth_deg=math.degrees(mis.azimuth_rad))
        wind = WindProfile(alt, n, e, name=f"{prof} x {scale:g} (headwind)")
    model_kw.setdefault("attitude_reference", mis.attitude_reference)
    model_kw.setdefault("phase3_accel", True)
    if t_peg_s is None:
        t_peg_s = mis.peg_start_time(separation_time(veh))
    alt_target = mis.perigee_alt_m
    if like_for_like:
        r_site = site_geocentric_radius(mis.lat_rad)
        earth = Earth("WGS-84 mu, omega, J2 (phase 4); sphere through the site", mis.mu_m3_s2,
                      mis.earth_radius_m, 0.0, Earth.wgs84().J2 if j2 else 0.0, mis.omega_rad_s)
        model_kw.setdefault("radius_m", r_site)
        # the WGS-84 site's geocentric radial lies 0.18 deg off its plumb line: phase 4 flies about the geocentre
        f84 = Earth.wgs84().f
        model_kw.setdefault("geocentre_offset_rad", mis.lat_rad - math.atan((1.0 - f84) ** 2 * math.tan(mis.lat_rad)))
        model_kw.setdefault("phase4_plane", "target")
        alt_target = mis.perigee_radius_m - model_kw["radius_m"]
        if peg_dt_s is None:
            peg_dt_s = SIXDOF_PEG_UPDATE_S
    model_kw.setdefault("inclination_rad", mis.inclination_rad)   # the mission's target, not the azimuth's
    # the flight software's alpha cap around booster separation, as the 6DOF's guidance is configured with it
    from gnc.guidance.atmospheric import AtmosphericGuidanceConfig
    from runs.wiring.ascent import separation_window
    model_kw.setdefault("sep_window_s", separation_window(separation_time(veh)))
    model_kw.setdefault("alpha_sep_rad", AtmosphericGuidanceConfig().alpha_sep)
    # and its blended commands (the kick end, the separation cap's entry): the same durations (tracking: the
    # flight software's default, the tracking set; False: its former step law, gnc.guidance.atmospheric.STEP_LAW)
    from gnc.guidance.atmospheric import STEP_LAW
    gcfg = AtmosphericGuidanceConfig(**({} if tracking else STEP_LAW))
    model_kw.setdefault("kick_blend_s", gcfg.kick_blend_s)
    model_kw.setdefault("sep_blend_s", gcfg.sep_blend_s)
    return PredictiveModel(veh, earth=earth, atmosphere=US76(upper="1962"), wind=wind,
                           site=LaunchSite(mis.lat_rad, mis.azimuth_rad),
                           target=InsertionTarget(alt_target, mis.insertion_speed_m_s,
                                                  mis.flight_path_angle_rad),
                           dt=dt, earth_model=earth_model, h_tower_m=mis.tower_height_m,
                           t_peg_s=t_peg_s,
                           peg_dt_s=mis.peg_update_s if peg_dt_s is None else peg_dt_s, **model_kw)


def separation_time(vehicle) -> float:
    """Nominal depletion time [s] of the first element jettisoned at depletion (inf: none)."""
    from vehicles.model import nominal_schedule
    dep = nominal_schedule(vehicle, np.array([0.0])).depletion_s
    ts = [float(dep[k]) for k, e in enumerate(vehicle.elements) if e.jettison_on_depletion]
    return min(ts) if ts else math.inf


def fly_sixdof(traj, wind_scale, vehicle="als", mission="als", tracking=True):
    """Fly a DesignedTrajectory in the 6DOF closed loop (``runs.wiring.ascent.fly_design``); returns (on_orbit_mass_kg or
    None, note). Failures are recorded in the note, not raised. tracking: with the flight software's default law
    (the tracking set); False: its former step law (``gnc.guidance.atmospheric.STEP_LAW``)."""
    from runs.wiring.ascent import fly_design
    try:
        return fly_design(traj, wind_scale=wind_scale, vehicle=vehicle, mission=mission, tracking=tracking)
    except Exception as e:                           # recorded, not fatal
        return None, f"6DOF run failed: {type(e).__name__}: {e}"
