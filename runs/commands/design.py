"""``flightsim design``: pre-launch trajectory design (predictive simulation + conjugate-gradient optimiser).

    flightsim design --wind-scale 0.6 --qalpha-limit 2750 --out out/design

writes ``summary.json`` (on_orbit_mass_kg predicted, sixdof_on_orbit_mass_kg, parameters, iterations,
function_evaluations, wall_time_s, ...), ``designed_trajectory.json`` (the stored profile for the flight software),
``iterations.txt`` (the optimiser's log), ``trajectory.csv`` and PNG plots.

``build_model`` (also used by the studies and the benchmark) assembles a PredictiveModel from the project's data
files: vehicle, mission (site, azimuth, insertion target, PEG start/update), atmosphere (U.S. 1962, the thesis'),
Earth sphere of the mission, and a Vandenberg headwind profile at a scale.
"""

from __future__ import annotations

import json
import math
import time
from pathlib import Path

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
                peg_dt_s=None, t_peg_s=None, like_for_like=False, j2=True, tracking=False, reserve=None, **model_kw):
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
    if t_peg_s is None:
        t_peg_s = mis.peg_start_time(separation_time(veh))
    alt_target = mis.perigee_alt_m
    if like_for_like:
        r_site = site_geocentric_radius(mis.lat_rad)
        earth = Earth("WGS-84 mu, omega, J2 (phase 4); sphere through the site", mis.mu_m3_s2,
                      mis.earth_radius_m, 0.0, Earth.wgs84().J2 if j2 else 0.0, mis.omega_rad_s)
        model_kw.setdefault("radius_m", r_site)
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
    # flight software's tracking set, gnc.guidance.atmospheric.TRACKING)
    from gnc.guidance.atmospheric import TRACKING
    gcfg = AtmosphericGuidanceConfig(**(TRACKING if tracking else {}))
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


def add_arguments(p):
    p.add_argument("--vehicle", default="als", help="vehicle name or path (default als)")
    p.add_argument("--mission", default="als", help="mission name or path (default als)")
    p.add_argument("--wind-scale", type=float, default=None,
                   help="scale of the design headwind profile (default: the mission's, 0.6 for the A.L.S.)")
    p.add_argument("--wind-profile", default=None, help="wind profile name (default: the mission's, van69)")
    p.add_argument("--qalpha-limit", type=float, default=None, help="Q-alpha limit [psf-deg] (default: mission)")
    p.add_argument("--shape", choices=("bucket", "new_alpha"), default="bucket", help="trajectory shape")
    p.add_argument("--q-end-max", type=float, default=None,
                   help="bound on the dynamic pressure at the end of phase 3 in the design wind [psf] (flyability in "
                        "stronger winds; default: the mission's design_q_end_max, none for the A.L.S.)"),
    p.add_argument("--q-end-thrust-scale", type=float, default=None,
                   help="the --q-end-max bound holds for the vehicle with every engine's thrust times this (a "
                        "dispersed case, e.g. 0.98; default: the mission's design_q_end_thrust_scale, else nominal)")
    p.add_argument("--dt", type=float, default=1.0, help="predictive integration step [s], 0.1-1.0 (default 1)")
    p.add_argument("--earth-model", choices=("round", "flat"), default="round")
    p.add_argument("--no-sixdof", action="store_true", help="do not fly the design in the 6DOF")
    p.add_argument("--tracking", action="store_true",
                   help="design and fly with the flight software's tracking set (gnc.guidance.atmospheric.TRACKING: "
                        "blended kick end and separation cap in the model and the 6DOF, feed-forwards in the 6DOF)")
    p.add_argument("--out", default="out/design", help="output directory")


def fly_sixdof(traj, wind_scale, vehicle="als", mission="als", tracking=False):
    """Fly a DesignedTrajectory in the 6DOF closed loop (``runs.wiring.ascent.fly_design``); returns (on_orbit_mass_kg or
    None, note). Failures are recorded in the note, not raised. tracking: with the flight software's tracking set."""
    from runs.wiring.ascent import fly_design
    try:
        return fly_design(traj, wind_scale=wind_scale, vehicle=vehicle, mission=mission, tracking=tracking)
    except Exception as e:                           # recorded, not fatal
        return None, f"6DOF run failed: {type(e).__name__}: {e}"


def check_arguments(args) -> None:
    """Every option checked before the design (``runs.cli``): InputError naming the option."""
    from runs.commands import checks as C
    C.vehicle(args)
    C.mission(args)
    C.wind(args, "wind_profile")
    C.number(args, "wind_scale", 0.0, 10.0)
    C.number(args, "qalpha_limit", 0.0, 1e5, lo_open=True, unit="psf-deg")
    C.number(args, "dt", 0.1, 1.0, unit="s")
    C.number(args, "q_end_max", 0.0, 1e5, lo_open=True, unit="psf")
    C.number(args, "q_end_thrust_scale", 0.5, 1.5)
    C.out_dir(args)


def main(args) -> int:
    from flightsim.constants import DEG, PSF, PSF_DEG, SLUG
    from gnc.planning.design import DesignProblem, design_trajectory
    from vehicles.loader import load_mission
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    mis = load_mission(args.mission)
    qa = mis.q_alpha_limit_Pa_rad if args.qalpha_limit is None else args.qalpha_limit * PSF_DEG
    ws = mis.design_wind_scale if args.wind_scale is None else args.wind_scale
    tracking = bool(getattr(args, "tracking", False))
    model = build_model(args.vehicle, mis, ws, args.wind_profile, dt=args.dt, earth_model=args.earth_model,
                        like_for_like=True, tracking=tracking)
    kq = mis.design_q_end_thrust_scale if args.q_end_thrust_scale is None else args.q_end_thrust_scale
    q_end_max = mis.design_q_end_max_Pa if args.q_end_max is None else args.q_end_max * PSF
    if args.q_end_thrust_scale is not None and q_end_max is None:
        from flightsim.errors import InputError
        raise InputError("--q-end-thrust-scale", args.q_end_thrust_scale,
                         "together with --q-end-max (or the mission's design_q_end_max): it says where that bound holds")
    problem = DesignProblem(model, args.shape, qa, t_kick_s=None if mis.kick_solve else mis.kick_duration_s,
                            t_kick_guess_s=mis.kick_duration_s, q_end_max_Pa=q_end_max,
                            q_end_model=model.with_thrust_scale(kq) if (kq is not None and kq != 1.0
                                                                        and q_end_max is not None) else None)
    problem.objective(problem.lower[None, :])       # compile outside the timed design
    print(f"design: {args.shape} profile, Q-alpha limit {qa / PSF_DEG:.0f} psf-deg, wind {ws:g} x "
          f"{args.wind_profile or mis.design_wind}, dt {args.dt:g} s")
    res = design_trajectory(problem, callback=lambda r: print(
        f"  it {r.iteration:3d}  m_f {-r.f / SLUG:10.2f} slug  |g| {r.grad_norm:9.3g}  x(deg) "
        + " ".join(f"{math.degrees(v):.4f}" for v in r.x)))
    traj = res.trajectory
    # burn-out mass: every element that reaches orbit with no propellant left (core dry + payload); the difference
    # to the on-orbit mass is the core propellant left at cutoff, the flight performance reserve the design carries
    veh = model.vehicle
    from vehicles.loader import performance_reserve_summary
    reserve = performance_reserve_summary(veh)          # the payload flown and the reserve it is net of
    kept = np.array([not e.jettison_on_depletion for e in veh.elements])
    burnout = float(veh.mass_properties(np.zeros(len(veh.elements)), kept)[0])
    sixdof, note = (None, "skipped (--no-sixdof)") if args.no_sixdof else fly_sixdof(traj, ws, args.vehicle,
                                                                                      args.mission, tracking)
    summary = {
        "shape": args.shape,
        "qalpha_limit_psf_deg": qa / PSF_DEG,
        "wind": {"profile": args.wind_profile or mis.design_wind, "scale": ws},
        "dt_s": args.dt,
        "earth_model": args.earth_model,
        "on_orbit_mass_kg": res.on_orbit_mass_kg,
        "on_orbit_mass_slug": res.on_orbit_mass_kg / SLUG,
        "predictive_status": res.status,
        "sixdof_on_orbit_mass_kg": sixdof,
        "sixdof_note": note,
        "parameters": res.parameters_deg(),
        "start_point_deg": {n.replace("_rad", "_deg"): float(np.degrees(v)) for n, v in
                            zip(problem.names, res.x0)},
        "iterations": res.optimizer.iterations,
        "function_evaluations": res.function_evaluations,
        "grid_evaluations": res.grid_evaluations,
        "optimizer_status": res.optimizer.status,
        "optimizer_message": res.optimizer.message,
        "gradient_norm_start": res.optimizer.grad_norm_start,
        "gradient_norm_final": (res.optimizer.log[-1].grad_norm if res.optimizer.log
                                else res.optimizer.grad_norm_start),
        "flight_path_excess_rad2_s": float(problem.evaluate(res.x[None, :]).flight_path_excess[0]),
        "q_end_Pa": float(problem.evaluate(res.x[None, :]).q_end_Pa[0]),
        "q_end_max_Pa": problem.q_end_max_Pa,
        "q_end_thrust_scale": kq if problem.q_end_model is not None else None,
        "q_end_bounded_Pa": float((problem.q_end_model or problem.model).run(problem.rows(res.x[None, :]))
                                  .q_end_Pa[0]),
        "burnout_mass_kg": burnout,
        "payload_kg": reserve["payload_kg"],
        "performance_reserve": reserve,
        "propellant_at_cutoff_kg": res.on_orbit_mass_kg - burnout,
        "predictive_model": {"like_for_like": True, "radius_m": model.radius_m,
                             "phase4_plane": model.phase4_plane, "peg_update_s": model.peg_dt_s},
        "wall_time_s": res.wall_time_s,
        "tracking": tracking,
    }
    (out / "summary.json").write_text(json.dumps(summary, indent=2))
    (out / "designed_trajectory.json").write_text(traj.to_json())
    (out / "iterations.txt").write_text(res.optimizer.log_table() + "\n")
    h = traj.history
    import pandas as pd
    pd.DataFrame({k: np.asarray(v) for k, v in h.items()}).to_csv(out / "trajectory.csv", index=False)
    _plots(h, summary, out)
    print(f"optimum: " + ", ".join(f"{k} {v:.3f}" for k, v in summary["parameters"].items())
          + f"; m_f {summary['on_orbit_mass_slug']:.1f} slug ({res.on_orbit_mass_kg:.0f} kg); "
          f"{summary['iterations']} iterations, {summary['function_evaluations']} evaluations, "
          f"{res.wall_time_s:.2f} s; 6DOF: {sixdof if sixdof is not None else note}")
    print(f"wrote {out}/summary.json, designed_trajectory.json, trajectory.csv, design_*.png")
    return 0 if res.status == 0 else 1


def _plots(h, summary, out):
    from flightsim.constants import DEG, FT, PSF, PSF_DEG, SLUG
    from runs.plots import grid, save
    t = np.asarray(h["t_s"])
    fig, ax = grid(6, 2, f"Designed trajectory ({summary['shape']}, Q-alpha {summary['qalpha_limit_psf_deg']:.0f} "
                         f"psf-deg, wind x{summary['wind']['scale']:g}): m_f {summary['on_orbit_mass_slug']:.1f} slug")
    ax[0].plot(t, np.asarray(h["alpha_rad"]) / DEG)
    ax[0].set(xlabel="time [s]", ylabel="angle of attack [deg]")
    ax[1].plot(t, np.asarray(h["theta_rad"]) / DEG, label="pitch attitude")
    ax[1].plot(t, np.asarray(h["gamma_rad"]) / DEG, label="flight path (Earth-rel.)")
    ax[1].set(xlabel="time [s]", ylabel="angle [deg]")
    ax[1].legend()
    ax[2].plot(t, np.asarray(h["alt_m"]) / FT / 1e3)
    ax[2].set(xlabel="time [s]", ylabel="altitude [kft]")
    q = np.asarray(h["qbar_Pa"])
    ax[3].plot(t, q / PSF, label="Q")
    ax[3].plot(t, q * np.abs(np.asarray(h["alpha_rad"])) / PSF_DEG / 10, label="Q-alpha / 10 [psf-deg]")
    ax[3].axhline(summary["qalpha_limit_psf_deg"] / 10, ls="--", c="k", lw=0.8, label="limit / 10")
    ax[3].set(xlabel="time [s]", ylabel="[psf]", xlim=(0, 180))
    ax[3].legend(fontsize=7)
    ax[4].plot(t, np.asarray(h["delta_rad"]) / DEG)
    ax[4].set(xlabel="time [s]", ylabel="nozzle deflection about cant [deg]")
    ax[5].plot(t, np.asarray(h["mass_kg"]) / SLUG / 1e3)
    ax[5].set(xlabel="time [s]", ylabel="mass [1000 slug]")
    save(fig, out / "design_trajectory.png")
