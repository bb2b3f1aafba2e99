"""``flightsim ascent``: the full closed-loop 6DOF A.L.S. ascent to orbit insertion (phases 1-4), the main job.

Writes to ``--out``: ``trajectory.csv`` (time histories, SI), ``summary.json`` (on-orbit mass, insertion errors,
max Q and Q-alpha, events, wall time) and PNG plots (altitude, speed, flight-path angle, angle of attack, Q and
Q-alpha with the limit, nozzle deflections, mass, ground track, PEG time-to-go).
"""

from __future__ import annotations

import json
import math
import time
from pathlib import Path

import numpy as np

# the plots live in runs.plots.ascent; the name stays importable from here
from runs.plots.ascent import plots  # noqa: E402,F401


def add_arguments(p):
    p.add_argument("--vehicle", default="als", help="vehicle name or path (default als)")
    p.add_argument("--mission", default="als", help="mission name or path (default als)")
    p.add_argument("--wind", default=None, help="flight wind profile name (default: the mission's, van69)")
    p.add_argument("--wind-scale", type=float, default=None, help="flight wind scale (default: the mission's, 1.0)")
    p.add_argument("--design-wind-scale", type=float, default=None,
                   help="wind scale the stored steering profile is designed for (default: the mission's, 0.6)")
    p.add_argument("--theta-f", type=float, default=None, help="design: attitude at the end of the kick [deg]")
    p.add_argument("--alpha1", type=float, default=None, help="design: bucket alpha_1 [deg]")
    p.add_argument("--alpha2", type=float, default=None, help="design: bucket alpha_2 [deg]")
    p.add_argument("--qalpha-limit", type=float, default=None, help="Q-alpha limit [psf-deg] (default: mission)")
    p.add_argument("--design", default=None, help="designed_trajectory.json from 'flightsim design' to fly")
    p.add_argument("--thrust-scale", type=float, default=1.0, help="thrust multiplier (dispersion), default 1")
    p.add_argument("--dt", type=float, default=0.01, help="RK4 step [s] (default 0.01)")
    p.add_argument("--out", default="out/ascent", help="output directory (default out/ascent)")
    p.add_argument("--no-plots", action="store_true", help="skip the PNG plots")


def check_arguments(args) -> None:
    """Every option checked before the flight (``runs.cli``): InputError naming the option."""
    from runs.commands import checks as C
    C.vehicle(args)
    mis = C.mission(args)
    C.wind(args, "wind")
    C.number(args, "wind_scale", 0.0, 10.0)
    C.number(args, "design_wind_scale", 0.0, 10.0)
    C.angle_deg(args, "theta_f", 45.0, 90.0)
    C.angle_deg(args, "alpha1", -30.0, 30.0)
    C.angle_deg(args, "alpha2", -30.0, 30.0)
    C.number(args, "qalpha_limit", 0.0, 1e5, lo_open=True, unit="psf-deg")
    C.number(args, "thrust_scale", 0.0, 10.0, lo_open=True)
    C.number(args, "dt", 0.0, mis.gnc_dt_s, lo_open=True, unit="s")
    C.divides(args, "dt", mis.gnc_dt_s, "the flight-software frame (mission gnc_dt)")
    C.design_file(args)
    C.out_dir(args)


def setup_from_args(args):
    from runs.wiring.ascent import AscentSetup
    s = AscentSetup(vehicle=args.vehicle, mission=args.mission, flight_wind=args.wind,
                    flight_wind_scale=args.wind_scale, design_wind_scale=args.design_wind_scale,
                    theta_f_deg=args.theta_f, alpha1_deg=args.alpha1, alpha2_deg=args.alpha2,
                    qalpha_limit_psf_deg=args.qalpha_limit, thrust_scale=args.thrust_scale, dt=args.dt)
    if args.design:
        from flightsim.constants import DEG, PSF_DEG
        from gnc.planning.design import DesignedTrajectory
        traj = DesignedTrajectory.from_json(Path(args.design).read_text())
        cfg = traj.to_guidance_config()
        s.theta_f_deg, s.alpha1_deg, s.alpha2_deg = cfg.theta_f / DEG, cfg.alpha_1 / DEG, cfg.alpha_2 / DEG
        s.qalpha_limit_psf_deg = cfg.qalpha_limit / PSF_DEG
    return s


def _jsonable(o):
    if isinstance(o, dict):
        return {k: _jsonable(v) for k, v in o.items()}
    if isinstance(o, (list, tuple)):
        return [_jsonable(v) for v in o]
    if isinstance(o, (np.floating, float)):
        return None if not math.isfinite(float(o)) else float(o)
    if isinstance(o, (np.integer,)):
        return int(o)
    if isinstance(o, np.bool_):
        return bool(o)
    return o


def main(args) -> int:
    from tqdm import tqdm
    from runs.wiring.ascent import fly
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    setup = setup_from_args(args)
    t0 = time.perf_counter()
    print("ascent: preparing the flight (the first run on a machine compiles the dynamics and flight software, "
          "about 5 min; later runs load them from the disk cache)", flush=True)
    bar = []        # made at the first simulated second, so its rate and time left exclude the preparation
    last = [0.0]

    def progress(t):
        if not bar:
            bar.append(tqdm(total=600, unit="s sim", desc="ascent",
                            bar_format="{l_bar}{bar}| {n:.0f}/{total:.0f} s simulated [{elapsed}<{remaining}]"))
        if t - last[0] >= 1.0:
            bar[0].update(t - last[0])
            last[0] = t
    outc = fly(setup, progress=progress)
    if bar:
        bar[0].total = last[0]
        bar[0].refresh()
        bar[0].close()
    s = outc.summary
    s["wall_time_s"] = time.perf_counter() - t0
    res = outc.result
    res.save(out / "trajectory.csv")
    if not args.no_plots:
        s["plots"] = [str(p) for p in plots(out, res, s, s["qalpha_limit_psf_deg"] * __import__("flightsim.constants", fromlist=["PSF_DEG"]).PSF_DEG)]
    (out / "summary.json").write_text(json.dumps(_jsonable(s), indent=2))
    ins = s["insertion"] or {}
    print(f"{s['vehicle']}: {s['mission']}; flight wind {s['flight_wind']}, steering profile designed for "
          f"{s['design_wind']}")
    fmt = lambda v: "-" if v is None else f"{v:.2f}"
    print(f"  status: {s['status']}; booster separation {fmt(s['booster_separation_s'])} s; PEG from "
          f"{fmt(s['peg_engaged_s'])} s; cutoff {fmt(s['meco_s'])} s")
    if s["reached_orbit"]:
        print(f"  on-orbit mass {s['on_orbit_mass_kg']:,.0f} kg ({s['on_orbit_mass_slug']:,.0f} slug)")
    r = s.get("performance_reserve") or {}
    if r.get("payload_kg") is not None:
        print("  " + reserve_line(r))
    if not s["reached_orbit"]:  # no on-orbit mass and no insertion errors exist for a flight that did not reach orbit
        print(f"  DID NOT REACH ORBIT: {s['failure']}; on-orbit mass and insertion errors: none "
              f"(final mass {s['final_mass_kg']:,.0f} kg)")
    if ins and s["reached_orbit"]:
        print(f"  insertion errors: altitude {ins['altitude_error_m']:+.2f} m, speed {ins['speed_error_m_s']:+.4f} m/s, "
              f"flight-path angle {ins['flight_path_angle_error_deg']:+.5f} deg, inclination "
              f"{ins['inclination_error_deg']:+.5f} deg; orbit {ins['perigee_alt_km']:.1f} x {ins['apogee_alt_km']:.1f} km")
    print(f"  max Q {s['max_q_Pa'] / 1e3:.1f} kPa at {s['t_max_q_s']:.1f} s; max Q-alpha {s['max_qalpha_psf_deg']:.0f} "
          f"psf-deg (limit {s['qalpha_limit_psf_deg']:.0f}); max gimbal {s['max_gimbal_deg']:.2f} deg")
    if s.get("max_roll_error_deg") is not None and s.get("max_sideslip_after_peg_deg") is not None:
        print(f"  max roll error {s['max_roll_error_deg']:.2f} deg; after PEG engagement: sideslip "
              f"{s['max_sideslip_after_peg_deg']:.1f} deg, Q-alpha {s['max_qalpha_after_peg_psf_deg']:.0f} psf-deg")
    print(f"  wall time {s['wall_time_s']:.2f} s (flight {s['flight_wall_time_s']:.2f} s); wrote {out}/summary.json, "
          f"trajectory.csv and PNG plots")
    return 0 if s["reached_orbit"] else 1


def reserve_line(r: dict) -> str:
    """The summary's line on the payload flown and the flight performance reserve (``performance_reserve`` of
    summary.json): the payload flown, the offload, and where it comes from: the mission file's
    ``[performance_reserve]`` (whose comment states how the value was obtained; the A.L.S. file's is the fixed point
    of ``flightsim montecarlo --size-reserve`` on the default study)."""
    p = r.get("success_probability")
    src = (f"the mission file's [performance_reserve] payload_offload for P(no depletion) = {p:g}; its comment "
           f"says how it was sized" if p is not None and math.isfinite(p) else "no reserve stated by the mission")
    if r["payload_offload_kg"] > 0.0:
        return (f"payload flown {r['payload_kg']:,.0f} kg: the vehicle file's {r['payload_file_kg']:,.0f} kg less the "
                f"flight performance reserve's {r['payload_offload_kg']:,.0f} kg ({src})")
    return (f"payload flown {r['payload_kg']:,.0f} kg: the vehicle file's, no payload offloaded for a flight "
            f"performance reserve ({src}); the propellant left at cutoff is the margin")
