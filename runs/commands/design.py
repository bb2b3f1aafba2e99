"""``flightsim design``: pre-launch trajectory design (predictive simulation + conjugate-gradient optimiser).

    flightsim design --wind-scale 0.6 --qalpha-limit 2750 --out out/design

writes ``summary.json`` (on_orbit_mass_kg predicted, sixdof_on_orbit_mass_kg, parameters, iterations,
function_evaluations, wall_time_s, ...), ``designed_trajectory.json`` (the stored profile for the flight software),
``iterations.txt`` (the optimiser's log), ``trajectory.csv`` and PNG plots.

The predictive model it designs with (``build_model``) and the 6DOF check (``fly_sixdof``) live in
``runs.wiring.design`` (the wiring, the studies and the benchmark use them too); their names stay importable from
here.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np

# the library half lives in runs.wiring.design (the wiring must not import a command module); these names stay
# importable from here
from runs.wiring.design import (SIXDOF_PEG_UPDATE_S, build_model, fly_sixdof,  # noqa: E402,F401
                                separation_time, site_geocentric_radius)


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
                        "stronger winds; default: the mission's design_q_end_max, 30 psf for the A.L.S.)"),
    p.add_argument("--q-end-thrust-scale", type=float, default=None,
                   help="the --q-end-max bound holds for the vehicle with every engine's thrust times this (a "
                        "dispersed case, e.g. 0.98; default: the mission's design_q_end_thrust_scale, 0.98 for the "
                        "A.L.S., else nominal)")
    p.add_argument("--dt", type=float, default=1.0, help="predictive integration step [s], 0.1-1.0 (default 1)")
    p.add_argument("--earth-model", choices=("round", "flat"), default="round")
    p.add_argument("--no-sixdof", action="store_true", help="do not fly the design in the 6DOF")
    p.add_argument("--law-accel", action="store_true",
                   help="the predictive model's phase-3 balance carries the attitude law's own acceleration J theta'' "
                        "(PredictiveModel(phase3_accel=True)): the default since session 12, the option kept for "
                        "scripts that pass it")
    p.add_argument("--no-law-accel", action="store_true",
                   help="leave the attitude law's own acceleration out of the predictive model's phase-3 balance "
                        "(the model before session 12)")
    p.add_argument("--tracking", action="store_true",
                   help="the flight software's tracking set (gnc.guidance.atmospheric.TRACKING: blended kick end and "
                        "separation cap in the model and the 6DOF, feed-forwards in the 6DOF); the default since "
                        "session 8, the option kept for scripts that pass it")
    p.add_argument("--step-law", action="store_true",
                   help="design and fly with the flight software's former law (gnc.guidance.atmospheric.STEP_LAW: "
                        "the kick end and the separation cap as steps, no feed-forwards)")
    p.add_argument("--out", default="out/design", help="output directory")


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
    if getattr(args, "tracking", False) and getattr(args, "step_law", False):
        from flightsim.errors import InputError
        raise InputError("--step-law", True, "not together with --tracking (the tracking set is the default law)")
    if getattr(args, "law_accel", False) and getattr(args, "no_law_accel", False):
        from flightsim.errors import InputError
        raise InputError("--no-law-accel", True, "not together with --law-accel")


def design_problem(model, mis, shape="bucket", qalpha_limit_Pa_rad=None, q_end_max_Pa=None, q_end_thrust_scale=None):
    """The DesignProblem ``flightsim design`` solves: the kick by the mission's rule (solved, or its duration), the
    bound on Q at the end of phase 3 (q_end_max_Pa [Pa], None: none) holding for the vehicle with every thrust
    times q_end_thrust_scale (None or 1: the nominal one). qalpha_limit_Pa_rad None: the mission's limit."""
    from gnc.planning.design import DesignProblem
    qa = mis.q_alpha_limit_Pa_rad if qalpha_limit_Pa_rad is None else qalpha_limit_Pa_rad
    kq = q_end_thrust_scale
    return DesignProblem(model, shape, qa, t_kick_s=None if mis.kick_solve else mis.kick_duration_s,
                         t_kick_guess_s=mis.kick_duration_s, q_end_max_Pa=q_end_max_Pa,
                         q_end_model=model.with_thrust_scale(kq) if (kq is not None and kq != 1.0
                                                                     and q_end_max_Pa is not None) else None)


def main(args) -> int:
    from flightsim.constants import DEG, PSF, PSF_DEG, SLUG
    from gnc.planning.design import design_trajectory
    from vehicles.loader import load_mission
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    mis = load_mission(args.mission)
    qa = mis.q_alpha_limit_Pa_rad if args.qalpha_limit is None else args.qalpha_limit * PSF_DEG
    ws = mis.design_wind_scale if args.wind_scale is None else args.wind_scale
    tracking = not bool(getattr(args, "step_law", False))
    model = build_model(args.vehicle, mis, ws, args.wind_profile, dt=args.dt, earth_model=args.earth_model,
                        like_for_like=True, tracking=tracking, phase3_accel=not bool(getattr(args, "no_law_accel", False)))
    kq = mis.design_q_end_thrust_scale if args.q_end_thrust_scale is None else args.q_end_thrust_scale
    q_end_max = mis.design_q_end_max_Pa if args.q_end_max is None else args.q_end_max * PSF
    if args.q_end_thrust_scale is not None and q_end_max is None:
        from flightsim.errors import InputError
        raise InputError("--q-end-thrust-scale", args.q_end_thrust_scale,
                         "together with --q-end-max (or the mission's design_q_end_max): it says where that bound holds")
    problem = design_problem(model, mis, args.shape, qa, q_end_max, kq)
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
        "gradient_norm_final": res.optimizer.grad_norm_final,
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
          f"{res.wall_time_s:.2f} s; {summary['optimizer_message']}")
    if sixdof is not None and math.isfinite(sixdof):
        print(f"6DOF closed loop flying it: {sixdof:,.0f} kg on orbit, "
              f"{100.0 * (sixdof / res.on_orbit_mass_kg - 1.0):+.2f} % against the prediction")
    else:
        print(f"6DOF closed loop flying it: {note}")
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
