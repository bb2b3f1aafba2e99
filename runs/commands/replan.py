"""``flightsim replan``: the same closed-loop 6DOF ascent flown without and with in-flight re-planning.

    flightsim replan --design-wind-scale 0.6 --flight-wind-scale 1.0 --out out/replan

Sequence: the pre-launch plan (stored acceleration-direction profile, ``runs.wiring.ascent``) is made in the design wind;
the predictive simulation (``runs.wiring.design.build_model``) gives its predicted on-orbit mass m_f,TDinit in the
design wind; the fuel pad (``gnc.planning.replan.FuelPad``) is ``fp_i = pad_fraction x m_f,TDinit`` unless a
baseline is given; both flights meet the flight wind; the re-planned one calls ``Replanner`` from its navigated
state at the request times with the chosen wind knowledge. Writes summary.json, replan_events.csv and
replan_compare.png.
"""

from __future__ import annotations

import json
import math
import time
from pathlib import Path

import numpy as np

# the library half lives in runs.wiring.replan; the name stays importable from here
from runs.wiring.replan import replan_parts  # noqa: E402,F401


def add_arguments(p):
    p.add_argument("--design-wind-scale", type=float, default=0.6, help="pre-launch (design) headwind scale")
    p.add_argument("--flight-wind-scale", type=float, default=1.0, help="headwind scale met in flight")
    p.add_argument("--wind-source", choices=("radar", "onboard", "prelaunch"), default="radar",
                   help="wind knowledge of the re-plan (default radar: measured below the current altitude)")
    p.add_argument("--times", type=float, nargs="+", default=[60.0], help="re-plan request times [s]")
    p.add_argument("--every", type=float, default=0.0, help="or re-plan every N s after the kick (0: off)")
    p.add_argument("--latency-frames", type=int, default=1, help="frames between request and use")
    p.add_argument("--qalpha-min", type=float, default=2000.0, help="search bounds [psf-deg]")
    p.add_argument("--qalpha-max", type=float, default=4000.0, help="search bounds [psf-deg]")
    p.add_argument("--pad-fraction", type=float, default=0.0015,
                   help="initial fuel pad as a fraction of the predicted design mass (default 0.0015: the "
                        "thesis' ~16 of 11,076 slugs, inferred from its surviving numbers)")
    p.add_argument("--baseline-kg", type=float, default=None, help="required on-orbit mass [kg] (overrides)")
    p.add_argument("--update-profile", action="store_true",
                   help="also replace the stored steering profile by the predicted one from the request on")
    p.add_argument("--design-shape", type=float, nargs=3, default=None, metavar=("THETA_F", "ALPHA_1", "ALPHA_2"),
                   help="bucket shape [deg] of the stored profile (default: the mission file's [guidance] "
                        "kick_theta_f, alpha_1, alpha_2)")
    p.add_argument("--budget", type=float, default=0.5, help="wall-time budget of one re-plan [s]")
    p.add_argument("--qalpha-ceiling", type=float, default=None,
                   help="no re-planned limit above this [psf-deg] (default: the structure's limit load, the vehicle "
                        "file's [structure] qalpha_design_limit, 2,750 for the A.L.S.; a value >= --qalpha-max: none)")
    p.add_argument("--no-wind-guard", action="store_true",
                   help="predict the pre-launch profile above the current altitude even when the wind met so far is "
                        "stronger than it (default: that profile times the measured ratio; gnc.planning.replan "
                        "ReplanConfig.wind_guard)")
    p.add_argument("--out", default="out/replan", help="output directory")


def prepare(design_wind_scale=0.6, flight_wind_scale=1.0, pad_fraction=0.0015, baseline_kg=None, shape_deg=None,
            vehicle="als", mission="als", step_law=False):
    """Pre-launch plan, predictive model, fuel pad. shape_deg: (theta_f, alpha_1, alpha_2) [deg] of the bucket
    shape the stored profile is designed from (None: the mission file's, ``runs.wiring.ascent.default_shape``); vehicle,
    mission: names or paths (``runs.wiring.ascent.AscentSetup``); step_law: fly and predict the flight software's
    former step law (``gnc.guidance.atmospheric.STEP_LAW``; default: its default law, the tracking set). Returns a
    dict (``qa_ceiling``: the structure's limit load [Pa rad], ``runs.wiring.replan.structure_limit_Pa_rad``)."""
    from runs.wiring.ascent import AscentSetup, build, design_profile
    kw = {} if shape_deg is None else dict(zip(("theta_f_deg", "alpha1_deg", "alpha2_deg"), map(float, shape_deg)))
    if step_law:
        from gnc.guidance.atmospheric import STEP_LAW
        kw["guidance_overrides"] = dict(STEP_LAW)
    setup = AscentSetup(vehicle=vehicle, mission=mission, design_wind_scale=design_wind_scale,
                        flight_wind_scale=flight_wind_scale, **kw)
    b = build(setup)
    prof, _ = design_profile(b, setup)
    setup.accel_profile = prof
    model, steering, pad, h_calm = replan_parts(b, pad_fraction, baseline_kg, tracking=not step_law)
    from runs.wiring.replan import structure_limit_Pa_rad
    return dict(setup=setup, b=b, profile=prof, model=model, steering=steering, pad=pad, h_calm_m=h_calm,
                qa_ceiling=structure_limit_Pa_rad(vehicle))


def fly_pair(prep, config, wind_source="radar", fail=None):
    """Fly without and with re-planning; returns (outcome_without, (result, summary, fsw) with)."""
    from flightsim.sim import Simulation
    from gnc.navigation.wind_estimator import make_wind_knowledge
    from gnc.planning.replan import Replanner, ReplanningFlightSoftware
    from runs.wiring.ascent import fly, flight_software, summarize
    setup, b = prep["setup"], prep["b"]
    t0 = time.perf_counter()
    without = fly(setup)
    w0 = time.perf_counter() - t0
    inner = flight_software(b, setup, prep["profile"])
    b.fsw = inner
    wk = make_wind_knowledge(wind_source, b.w_design, measured=b.w_flight, dt=b.mission.gnc_dt_s)
    fsw = ReplanningFlightSoftware(inner, Replanner(prep["model"], prep["steering"], prep["pad"], config), wk,
                                   b.vehicle, fail=fail)
    sim = Simulation(b.vehicle, b.earth, wind=b.w_flight, dt=setup.dt, fsw_dt=b.mission.gnc_dt_s,
                     flight_software=fsw, sensors=setup.sensors, record_dt=b.mission.gnc_dt_s)
    t1 = time.perf_counter()
    res = sim.run(b.ic, setup.t_final, multipliers={"thrust": setup.thrust_scale})
    s = summarize(b, setup, res, 0, time.perf_counter() - t1)
    return without, (res, s, fsw), w0


def event_rows(fsw):
    from flightsim.constants import PSF_DEG
    out = []
    for e in fsw.events:
        out.append({"time_s": e.t_request_s, "t_apply_s": e.t_apply_s, "accepted": e.accepted, "reason": e.reason,
                    "qalpha_old_psf_deg": e.qalpha_old_Pa_rad / PSF_DEG,
                    "new_qalpha_limit_psf_deg": None if e.qalpha_new_Pa_rad is None else e.qalpha_new_Pa_rad / PSF_DEG,
                    "predicted_mass_kg": e.predicted_mass_kg,
                    "predicted_mass_current_plan_kg": e.predicted_mass_current_plan_kg,
                    "required_mass_kg": e.required_mass_kg, "pad_met_predicted": e.pad_met,
                    "evaluations": e.evaluations, "wall_time_s": e.wall_time_s, "wind_source": e.wind_source,
                    "measured_wind_scale": e.state.get("measured_wind_scale"),
                    "navigated_state": e.state})
    return out


def check_arguments(args) -> None:
    """Every option checked before the flights (``runs.cli``): InputError naming the option."""
    from flightsim.errors import InputError
    from runs.commands import checks as C
    C.number(args, "design_wind_scale", 0.0, 10.0)
    C.number(args, "flight_wind_scale", 0.0, 10.0)
    for t in args.times:
        if not (math.isfinite(t) and 0.0 <= t <= 1000.0):
            raise InputError("--times", t, "request times in [0, 1000] s")
    C.number(args, "every", 0.0, 1000.0, unit="s")
    C.integer(args, "latency_frames", 0, 1000)
    C.number(args, "qalpha_min", 0.0, 1e5, lo_open=True, unit="psf-deg")
    C.number(args, "qalpha_max", 0.0, 1e5, lo_open=True, unit="psf-deg")
    if args.qalpha_max <= args.qalpha_min:
        raise InputError("--qalpha-max", args.qalpha_max, f"> --qalpha-min = {args.qalpha_min:g} psf-deg")
    C.number(args, "qalpha_ceiling", 0.0, 1e5, lo_open=True, unit="psf-deg")
    C.number(args, "pad_fraction", 0.0, 0.5)
    C.number(args, "baseline_kg", 0.0, 1e8, lo_open=True, unit="kg")
    if args.design_shape is not None:
        for name, v, lo, hi in zip(("THETA_F", "ALPHA_1", "ALPHA_2"), args.design_shape, (45, -30, -30),
                                   (90, 30, 30)):
            if not (math.isfinite(v) and lo <= v <= hi):
                raise InputError(f"--design-shape {name}", v, f"[{lo}, {hi}] deg")
    C.number(args, "budget", 0.0, 3600.0, lo_open=True, unit="s")
    C.out_dir(args)


def main(args) -> int:
    from flightsim.constants import PSF_DEG, SLUG
    from gnc.planning.replan import ReplanConfig
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    prep = prepare(args.design_wind_scale, args.flight_wind_scale, args.pad_fraction, args.baseline_kg,
                   args.design_shape)
    pad = prep["pad"]
    cfg = ReplanConfig(times_s=tuple(args.times), every_s=args.every, latency_frames=args.latency_frames,
                       qa_min=args.qalpha_min * PSF_DEG, qa_max=args.qalpha_max * PSF_DEG,
                       budget_s=args.budget, update_profile=args.update_profile,
                       wind_guard=not getattr(args, "no_wind_guard", False),
                       qa_ceiling=prep["qa_ceiling"] if getattr(args, "qalpha_ceiling", None) is None
                       else args.qalpha_ceiling * PSF_DEG)
    # compile the predictive kernel outside the timed re-plan
    prep["model"].run(prep["steering"].rows([prep["b"].qa_lim]))
    print(f"replan: design wind x{args.design_wind_scale:g}, flight wind x{args.flight_wind_scale:g}, "
          f"wind knowledge '{args.wind_source}', requests {list(args.times)} s")
    print(f"  fuel pad: m_f,TDinit {pad.m_design_kg:.0f} kg (predicted), baseline {pad.m_baseline_kg:.0f} kg, "
          f"fp_i {pad.initial_kg:.0f} kg, winds vanish at {prep['h_calm_m']:.0f} m, t_winds {pad.t_winds_s:.1f} s")
    # calibration of the predictive simulation against the 6DOF: the plan flown in its own (design) wind
    from runs.wiring.ascent import AscentSetup, fly
    import dataclasses as _dc
    cal = fly(_dc.replace(prep["setup"], flight_wind_scale=args.design_wind_scale)).summary
    m6_design = cal["on_orbit_mass_kg"] if cal["reached_orbit"] else float("nan")
    base6 = m6_design * pad.m_baseline_kg / pad.m_design_kg
    print(f"  6DOF in the design wind: {m6_design:.0f} kg (predictive {pad.m_design_kg:.0f} kg); "
          f"6DOF baseline {base6:.0f} kg (same relative pad)")
    without, (res, s_with, fsw), _ = fly_pair(prep, cfg, args.wind_source)
    s0 = without.summary
    ev = event_rows(fsw)

    t_req = min(args.times) if args.times else 0.0

    def qa_after(r):
        k = (r.t >= t_req) & (r["phase"][0] < 4)
        return float(np.nanmax(r["qbar_Pa"][0][k] * np.abs(r["alpha_total_rad"][0][k]))) / PSF_DEG

    def part(s, r):
        m = s["on_orbit_mass_kg"] if s["reached_orbit"] else None
        return {"max_qalpha_after_first_request_psf_deg": qa_after(r), "on_orbit_mass_kg": m,
                "on_orbit_mass_slug": None if m is None else m / SLUG, "final_mass_kg": s["on_orbit_mass_kg"],
                "max_qalpha_psf_deg": s["max_qalpha_psf_deg"],
                "fuel_pad_met": bool(s["reached_orbit"] and s["on_orbit_mass_kg"] >= base6),
                "fuel_pad_met_predictive_baseline": bool(s["reached_orbit"] and s["on_orbit_mass_kg"] >=
                                                         pad.m_baseline_kg),
                "reached_orbit": s["reached_orbit"], "insertion": s["insertion"], "meco_s": s["meco_s"],
                "status": s["status"]}
    summary = {"design_shape_deg": prep["b"].shape, "design_wind_scale": args.design_wind_scale, "flight_wind_scale": args.flight_wind_scale,
               "wind_source": args.wind_source,
               "fuel_pad": {"m_design_predicted_kg": pad.m_design_kg, "m_baseline_kg": pad.m_baseline_kg,
                            "initial_pad_kg": pad.initial_kg, "t_winds_s": pad.t_winds_s,
                            "h_winds_vanish_m": prep["h_calm_m"], "m_design_6dof_kg": m6_design,
                            "m_baseline_6dof_kg": base6},
               "qalpha_limit_design_psf_deg": prep["b"].qa_lim / PSF_DEG,
               "qalpha_ceiling_psf_deg": None if cfg.qa_ceiling is None else cfg.qa_ceiling / PSF_DEG,
               "wind_guard": cfg.wind_guard,
               "without_replan": part(s0, without.result), "with_replan": part(s_with, res), "replan_events": ev,
               "payload_kg": s0["payload_kg"], "performance_reserve": s0["performance_reserve"],
               "note": "fuel_pad_met of a flight: reached orbit and its 6DOF on-orbit mass >= m_baseline_6dof_kg "
                       "(the pad is zero after t_winds): the baseline with the same relative pad as the predictive "
                       "one, scaled to the 6DOF mass of the plan flown in its design wind (the predictive "
                       "simulation's bias against the 6DOF is calibrated out); fuel_pad_met_predictive_baseline "
                       "compares with the predictive baseline itself"}
    (out / "summary.json").write_text(json.dumps(summary, indent=2, default=float))
    import pandas as pd
    pd.DataFrame([{k: v for k, v in e.items() if k != "navigated_state"} for e in ev]).to_csv(
        out / "replan_events.csv", index=False)
    _plots(without.result, res, summary, out)
    for e in ev:
        print(f"  t {e['time_s']:.1f} s: {e['reason']}; Q-alpha {e['qalpha_old_psf_deg']:.0f} -> "
              f"{e['new_qalpha_limit_psf_deg'] if e['new_qalpha_limit_psf_deg'] is None else round(e['new_qalpha_limit_psf_deg'])}"
              f" psf-deg, predicted {e['predicted_mass_kg']} kg (current plan {e['predicted_mass_current_plan_kg']}),"
              f" required {e['required_mass_kg']:.0f} kg, {e['wall_time_s'] * 1e3:.0f} ms; wind met "
              f"{e['measured_wind_scale'] if e['measured_wind_scale'] is None else round(e['measured_wind_scale'], 3)}"
              f" x the pre-launch profile")
    for k in ("without_replan", "with_replan"):
        p = summary[k]
        print(f"  {k}: {p['status']}, {p['final_mass_kg']:.0f} kg final mass (on orbit: {p['reached_orbit']}), max Q-alpha {p['max_qalpha_psf_deg']:.0f} psf-deg, "
              f"fuel pad met {p['fuel_pad_met']}")
    print(f"wrote {out}/summary.json, replan_events.csv, replan_compare.png")
    return 0


def _plots(r0, r1, summary, out):
    from flightsim.constants import DEG, FT, PSF, PSF_DEG
    from runs.plots import grid, save
    fig, ax = grid(4, 2, f"Re-planning: design wind x{summary['design_wind_scale']:g}, flight wind "
                         f"x{summary['flight_wind_scale']:g} ({summary['wind_source']} wind knowledge)")
    for r, lab in ((r0, "without re-plan"), (r1, "with re-plan")):
        t = r.t
        q = r["qbar_Pa"][0]
        atm = r["phase"][0] < 4
        ax[0].plot(t[atm], (q * np.abs(r["alpha_total_rad"][0]))[atm] / PSF_DEG, label=lab)
        ax[1].plot(t, r["alt_m"][0] / FT / 1e3, label=lab)
        ax[2].plot(t[atm], r["alpha_total_rad"][0][atm] / DEG, label=lab)
    for e in summary["replan_events"]:
        st = e["navigated_state"]
        if "search_qalpha_Pa_rad" in st:
            ax[3].plot(np.asarray(st["search_qalpha_Pa_rad"]) / PSF_DEG, np.asarray(st["search_mass_kg"]) / 1e3,
                       "o-", ms=3, label=f"predicted from t = {e['time_s']:.0f} s")
            ax[3].axhline(e["required_mass_kg"] / 1e3, ls="--", lw=0.8, c="k")
            if e["accepted"]:
                ax[3].axvline(e["new_qalpha_limit_psf_deg"], ls=":", lw=0.8, c="C3")
    for e in summary["replan_events"]:
        if e["accepted"] and e["new_qalpha_limit_psf_deg"] is not None:
            ax[0].axhline(e["new_qalpha_limit_psf_deg"], ls=":", c="C1", lw=0.8)
        ax[0].axvline(e["time_s"], ls="--", c="k", lw=0.6)
    ax[0].axhline(summary["qalpha_limit_design_psf_deg"], ls=":", c="C0", lw=0.8)
    lims = [summary["qalpha_limit_design_psf_deg"]] + [e["new_qalpha_limit_psf_deg"] or 0.0
                                                        for e in summary["replan_events"]]
    ax[0].set(xlabel="time [s]", ylabel="Q-alpha (truth) [psf-deg]", xlim=(0, 170), ylim=(0, 1.3 * max(lims)))
    ax[1].set(xlabel="time [s]", ylabel="altitude [kft]", xlim=(0, 200), ylim=(0, 300))
    ax[2].set(xlabel="time [s]", ylabel="total angle of attack [deg]", xlim=(0, 170), ylim=(0, 20))
    ax[3].set(xlabel="Q-alpha limit [psf-deg]", ylabel="predicted on-orbit mass [t]",
              ylim=(summary["fuel_pad"]["m_baseline_kg"] / 1e3 - 15, summary["fuel_pad"]["m_baseline_kg"] / 1e3 + 8))
    ax[3].set_title("re-plan search (dashed: required mass, dotted: chosen limit)", fontsize=8)
    for a in ax:
        a.legend(fontsize=7)
    save(fig, out / "replan_compare.png")
