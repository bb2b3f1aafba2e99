"""Predictive (3DOF) simulation against the 6DOF closed loop (thesis Tables 4.1-4.2, Figures 4.5-4.12).

    python runs/studies/predictive_vs_6dof.py [--out out/predictive_vs_6dof] [--wind-scale 0.6] [--partial-start 60]

1. a bucket design (A.L.S., Q-alpha 2,750 psf-deg, 60 % Van69 headwind) by the predictive optimiser, in the
   predictive model that is compared (by default ``flightsim design``'s, ``build_model(like_for_like=True)``);
2. the 6DOF closed loop (flightsim.sim + gnc.fsw.atmospheric_phases, estimators, attitude control, 0.01 s dynamics, 0.1 s
   flight software) flies phases 1-3 of that design in the same wind;
3. the predictive simulation of the same design at dt = 0.1, 0.3, 0.5, 1.0 s, (a) from lift-off ("entire boost")
   and (b) initialised from the 6DOF truth state at ``--partial-start`` s ("partial boost");
4. errors (predictive - 6DOF) in angle of attack, Earth-relative flight path angle, height and core nozzle
   deflection at the end of phase 3 (and their maxima over the compared span), and in on-orbit mass.

On-orbit mass: the reference is the 6DOF flight to orbit, ``runs.wiring.ascent.fly_design`` (phases 1-4 closed loop,
phase 3 flying the designed alpha shape to the design's t_end_s, then PEG ``gnc.fsw.full_ascent.PegPhase4``: thrust axis
on PEG's direction, target plane of the mission inclination through the position at engagement, two-phase plan
booster + core before separation); phases 1-3 above are compared against the same flight. Like for like (the
defaults): the predictive phase 4 in 3-D to that plane (``phase4_plane='target'``, thrust pointing, J2 of WGS-84),
the predictive sphere through the 6DOF's launch site (its geocentric radius on WGS-84; the insertion radius
unchanged). The run also prints the predictive on-orbit mass from the 6DOF state at the partial-boost start and at
the end of phase 3 with every phase-4 option, and (pitch-plane model) after separation, to show where the
difference arises. Without ``fly_design`` it falls back to the hybrid reference (6DOF phases 1-3 + predictive phase 4).
Writes table.csv, summary.json, entire_boost.png, partial_boost.png.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import os
import sys
import time
from pathlib import Path

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__)))))

STEPS = (0.1, 0.3, 0.5, 1.0)


def sixdof_phase123(traj, wind_scale, t_end):
    """Fly phases 1-3 of a DesignedTrajectory in the 6DOF closed loop; returns (SimResult, vehicle, mission)."""
    import numpy as np
    from flightsim.sim import Simulation
    from flightsim.wind import WindProfile
    from runs.wiring.atmospheric_ascent import build, initial_state
    from gnc.fsw.atmospheric_phases import AscentFlightSoftware
    from vehicles.loader import load_wind_profile
    veh, mis, site, winds, model = build(argparse.Namespace(vehicle="als"))
    alt, n, e = load_wind_profile(mis.design_wind, scale=wind_scale, from_azimuth_deg=math.degrees(mis.azimuth_rad))
    wind = WindProfile(alt, n, e)
    ic, eps = initial_state(site, model)
    fsw = AscentFlightSoftware(model, site, traj.to_guidance_config())
    res = Simulation(veh, flight_software=fsw, wind=wind).run(ic, t_end)
    return res, veh, mis


def state_at(res, veh, mis, pmodel, k, phase):
    """PlanarState of the 6DOF truth at record index k."""
    import numpy as np
    from gnc.planning.predictive import planar_state_from_inertial
    r = np.array([res["rx_m"][0, k], res["ry_m"][0, k], res["rz_m"][0, k]])
    v = np.array([res["vx_m_s"][0, k], res["vy_m_s"][0, k], res["vz_m_s"][0, k]])
    r0 = np.array([res["rx_m"][0, 0], res["ry_m"][0, 0], res["rz_m"][0, 0]])
    prop = [float(res[f"prop_{el.name}_kg"][0, k]) if el.prop_kg.size > 1 else 0.0 for el in veh.elements]
    att = [not (el.jettison_on_depletion and p <= 0.0) for el, p in zip(veh.elements, prop)]
    lr = res["load_relief"][0, : k + 1] > 0.5
    return planar_state_from_inertial(float(res.t[k]), r, v, r0, mis.azimuth_rad, mis.lat_rad, mis.omega_rad_s,
                                      pmodel.radius_m, prop, att, alt_m=float(res["alt_m"][0, k]), phase=phase,
                                      limiting_started=bool(lr.any()))


def sixdof_series(res, azimuth_rad=None):
    """The 6DOF's phase 1-3 channels compared with the predictive model's: angle of attack, flight-path angle,
    height, core pitch deflection. The flight-path angle is the model's, signed in the pitch plane:
    ``atan2(-v_D, v_N cos Az + v_E sin Az)`` from the Earth-relative NED velocity (geodetic vertical), above
    90 deg when the vehicle moves uprange (an unsigned ``atan2(-v_D, hypot(v_N, v_E))`` folds those values back
    below 90 deg). azimuth_rad: the pitch plane's azimuth (None: the A.L.S. mission's launch azimuth)."""
    import numpy as np
    if azimuth_rad is None:
        from vehicles.loader import load_mission
        azimuth_rad = load_mission("als").azimuth_rad
    vh = res["vN_m_s"][0] * np.cos(azimuth_rad) + res["vE_m_s"][0] * np.sin(azimuth_rad)
    g = np.arctan2(-res["vD_m_s"][0], vh)
    # the core's pitch deflection: its lumped gimbal, or the mean of its engines' own gimbals
    core = [n for n in res.state_names if n.startswith("delta_core engines") and n.endswith("_pitch_rad")]
    return {"t": res.t, "alpha": res["alpha_rad"][0], "gamma": g, "h": res["alt_m"][0],
            "delta": np.mean([res[n][0] for n in core], axis=0)}


def compare(tr, six, t0, t1):
    """Errors predictive - 6DOF: at t1 and max |.| over [t0, t1] (predictive interpolated onto the 6DOF times)."""
    import numpy as np
    m = (six["t"] >= t0) & (six["t"] <= t1)
    t = six["t"][m]
    out = {}
    for key, name in (("alpha", "alpha_rad"), ("gamma", "gamma_rad"), ("h", "alt_m"), ("delta", "delta_rad")):
        p = np.interp(t, tr["t_s"], tr[name])
        err = p - six[key][m]
        out[f"{key}_err_end"] = float(err[-1])
        out[f"{key}_err_max"] = float(err[np.argmax(np.abs(err))])
    return out


def main(argv=None):
    ap = argparse.ArgumentParser()
    ap.add_argument("--out", default="out/predictive_vs_6dof")
    ap.add_argument("--wind-scale", type=float, default=0.6)
    ap.add_argument("--qalpha-limit", type=float, default=2750.0)
    ap.add_argument("--partial-start", type=float, default=60.0)
    ap.add_argument("--phase4-plane", choices=("target", "pitch", "state"), default="target",
                    help="predictive phase 4: 'target' (default, like for like) = 3-D point mass to the plane of the "
                         "mission inclination (87.7 deg) through the position at PEG engagement, what the 6DOF's PEG "
                         "(gnc.fsw.full_ascent.PegPhase4) targets, plane change included; 'pitch' = pitch-plane model with "
                         "the cross-plane rotation velocity carried (the design default, no plane-change cost); "
                         "'state' = plane of the state at engagement (72 deg here; the old stand-in's plane)")
    ap.add_argument("--exo-pointing", choices=("body", "thrust"), default="thrust",
                    help="predictive phase-4 pointing: 'thrust' = thrust resultant on PEG's direction, what "
                         "gnc.fsw.atmospheric_phases does now (like-for-like); 'body' = body x axis on it (the old stand-in)")
    ap.add_argument("--sphere-radius", choices=("site", "equatorial"), default="site",
                    help="radius of the predictive model's sphere: 'site' = the 6DOF launch site's geocentric "
                         "radius on WGS-84 (like for like; target radius unchanged), 'equatorial' = the design "
                         "model of runs.commands.design.build_model (site 6.9 km too far from the Earth's centre)")
    ap.add_argument("--no-j2", action="store_true",
                    help="leave out the J2 term of the 3-D phase 4 (the 6DOF flies WGS-84 gravitation with J2)")
    ap.add_argument("--no-orbit", action="store_true",
                    help="no effect (kept for existing scripts): the reference is runs.wiring.ascent.fly_design")
    a = ap.parse_args(argv)
    import numpy as np
    import pandas as pd
    from flightsim.constants import DEG, PSF_DEG, SLUG
    from gnc.planning.design import DesignProblem, design_trajectory
    from gnc.planning.predictive import PlanarState
    from runs.wiring.design import build_model
    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    from vehicles.loader import load_mission, load_vehicle
    veh, mis = load_vehicle("als"), load_mission("als")
    # one model for the design and the comparison (the design is made in the model it is compared in: on the
    # narrow ridge of the objective a design made in another model, e.g. the thesis' pitch-plane model on the
    # equatorial sphere, lies a few hundredths of a degree across the ridge, hundreds of kg in either model)
    kw = dict(phase4_plane=a.phase4_plane, exo_pointing=a.exo_pointing, sphere_radius=a.sphere_radius,
              j2=not a.no_j2)
    base = build_predictive(a.wind_scale, **kw)
    problem = DesignProblem(base, "bucket", a.qalpha_limit * PSF_DEG, t_kick_s=mis.kick_duration_s)
    des = design_trajectory(problem)
    traj = des.trajectory
    rows = problem.rows(des.x[None, :])
    print(f"design: {des.parameters_deg()}, predicted m_f {des.on_orbit_mass_kg / SLUG:.1f} slug")
    t0 = time.perf_counter()
    outcome = None
    try:                                              # the project's ascent runner (phases 1-4, closed loop)
        from runs.wiring.ascent import fly_design
        m6, note, outcome = fly_design(traj, wind_scale=a.wind_scale, return_outcome=True)
        res = outcome.result
        print(f"6DOF to orbit (runs.wiring.ascent.fly_design): {note} in {time.perf_counter() - t0:.2f} s")
    except ImportError:
        m6, note = None, "runs.wiring.ascent.fly_design not available yet"
        res, veh, mis = sixdof_phase123(traj, a.wind_scale, problem.model.t_peg_s + 0.05)
    # like for like: the predictive sphere through the 6DOF's launch site (geocentric radius on WGS-84,
    # runs.commands.design.site_geocentric_radius: the 6DOF's initial |r| to 0.05 m), the insertion radius unchanged
    r_site = float(np.linalg.norm([res["rx_m"][0, 0], res["ry_m"][0, 0], res["rz_m"][0, 0]])) - float(res["alt_m"][0, 0])
    t_peg = base.t_peg_s
    six = sixdof_series(res, mis.azimuth_rad)
    k_end = int(np.argmin(np.abs(res.t - t_peg)))
    k_part = int(np.argmin(np.abs(res.t - a.partial_start)))

    def model_for(plane, point):
        return build_predictive(a.wind_scale, **dict(kw, phase4_plane=plane, exo_pointing=point))
    phases = _phase_table(res, veh, mis, base, rows, m6, model_for) if outcome is not None else []
    if outcome is not None:
        s6 = outcome.summary
        print(f"  6DOF: PEG engaged {s6['peg_engaged_s']:.1f} s, booster separation {s6['booster_separation_s']:.2f} s,"
              f" cut-off {s6['meco_s']:.2f} s, on-orbit mass {m6:.0f} kg")
    for p in phases:
        print(f"  from 6DOF state at {p['t_s']:6.1f} s ({p['label']:19s}, {p['phase4_plane']:6s}/{p['exo_pointing']:6s}):"
              f" 6DOF m {p['m_sixdof_kg']:8.0f} kg -> predictive m_f {p['m_f_pred_kg']:.0f} kg "
              f"({p['m_f_err_pct']:+.3f} %), cut-off {p['t_cut_pred_s']:.2f} s")
    st_end = state_at(res, veh, mis, base, k_end, phase=4)
    m_hybrid = float(base.run(rows, st_end).on_orbit_mass_kg[0])
    orbit = {}
    if m6 is not None:
        m_ref, ref_kind = float(m6), "6DOF closed loop to orbit (runs.wiring.ascent.fly_design)"
        orbit = {"sixdof_cutoff_s": outcome.summary["meco_s"], "sixdof_separation_s":
                 outcome.summary["booster_separation_s"], "insertion": outcome.summary["insertion"]}
    else:
        m_ref, ref_kind = m_hybrid, ("hybrid: 6DOF phases 1-3 + predictive phase 4 (PEG) from the 6DOF state at "
                                     "%.1f s" % res.t[k_end])
    table = []
    trs = {}
    for case, k0 in (("entire", None), ("partial", k_part)):
        for dt in STEPS:
            mod = base.with_step(dt)
            st = None if k0 is None else state_at(res, veh, mis, mod, k0, phase=3)
            pr = mod.run(rows, st, record=True)
            tr = pr.trajectory(0)
            trs[(case, dt)] = tr
            # compared span: from 1 s (alpha is undefined on the pad) or the partial-boost start, to the last
            # instant of phase 3 (at t_peg the predictive switches to PEG attitude)
            c = compare(tr, six, 1.0 if k0 is None else res.t[k0], t_peg - 1.0)
            c.update({"case": case, "dt_s": dt, "m_f_pred_kg": float(pr.on_orbit_mass_kg[0]), "m_f_ref_kg": m_ref,
                      "m_f_err_kg": float(pr.on_orbit_mass_kg[0]) - m_ref,
                      "m_f_err_pct": 100.0 * (float(pr.on_orbit_mass_kg[0]) - m_ref) / m_ref,
                      "status": int(pr.status[0])})
            table.append(c)
            print(f"{case:8s} dt {dt:.1f}: alpha {c['alpha_err_end'] / DEG:+.3f} deg, gamma "
                  f"{c['gamma_err_end'] / DEG:+.3f} deg, h {c['h_err_end']:+.1f} m, delta "
                  f"{c['delta_err_end'] / DEG:+.3f} deg at {t_peg - 1.0:.1f} s (max |.| alpha {abs(c['alpha_err_max']) / DEG:.2f}, "
                  f"gamma {abs(c['gamma_err_max']) / DEG:.2f} deg, h {abs(c['h_err_max']):.0f} m); "
                  f"m_f {c['m_f_err_pct']:+.3f} %")
    df = pd.DataFrame(table)
    df.to_csv(out / "table.csv", index=False)
    summary = {"design_deg": des.parameters_deg(), "wind_scale": a.wind_scale, "mass_reference": ref_kind,
               "phase4_plane": a.phase4_plane, "exo_pointing": a.exo_pointing, "sphere_radius": a.sphere_radius,
               "site_radius_m": r_site, "j2_phase4": bool(kw.get("j2", False)), "phase4_from_sixdof_states": phases,
               "sixdof_note": note, "m_f_reference_kg": m_ref, "m_f_predicted_kg": des.on_orbit_mass_kg,
               "m_f_hybrid_kg": m_hybrid, "partial_start_s": float(res.t[k_part]), "orbit": orbit,
               "rows": table}
    summary["alpha_budget"] = _alpha_budget(res, trs[("entire", 1.0)], t_peg)
    (out / "summary.json").write_text(json.dumps(summary, indent=2))
    _plots(trs, six, res, out, float(res.t[k_part]))
    ok = abs(df[(df.case == "partial") & (df.dt_s == 1.0)].m_f_err_pct.iloc[0]) <= 0.2
    print(f"partial boost, dt 1.0 s: on-orbit mass within 0.2 % of the reference ({ref_kind}): {ok}")
    print(json.dumps({"partial_dt1_m_f_err_pct": float(df[(df.case == 'partial') & (df.dt_s == 1.0)].m_f_err_pct.iloc[0]),
                      "entire_dt1_m_f_err_pct": float(df[(df.case == 'entire') & (df.dt_s == 1.0)].m_f_err_pct.iloc[0]),
                      "mass_reference": ref_kind}))


def build_predictive(wind_scale, sphere_radius="site", j2=True, **kw):
    """The predictive model compared: ``runs.commands.design.build_model(like_for_like=True)``, the model of
    ``flightsim design`` (sphere through the 6DOF's launch site, insertion radius unchanged, 3-D phase 4 with J2,
    PEG every 1 s), with the phase-4 options kw (phase4_plane, exo_pointing) passed on; sphere_radius
    'equatorial': the thesis' set-up of ``build_model(like_for_like=False)`` instead (equatorial sphere, PEG every
    ``peg_update`` of the mission); j2 False: no J2 term in the 3-D phase 4."""
    from runs.wiring.design import build_model
    if sphere_radius == "equatorial":
        return build_model(wind_scale=wind_scale, dt=1.0, **kw)
    return build_model(wind_scale=wind_scale, dt=1.0, like_for_like=True, j2=j2, **kw)


def _alpha_budget(res, tr, t_peg, times=(17.0, 19.0, 22.0, 26.0, 30.0, 33.0, 36.0, 40.0, 50.0, 60.0, 80.0)):
    """Where the 6DOF's angle of attack departs from the predictive model's (perfect attitude control) in phase 3:
    alpha (6DOF) - alpha (predictive) = estimate error (alpha - alpha_hat) + tracking error (alpha_hat - the
    command = -e_pitch) + the command's own difference (alpha_lim from Q_hat). The tracking error against a rising
    aerodynamic pitch moment M_a of the PI attitude loop (gnc.control.attitude: rate loop K_N, integrator K_I,
    the trim nulls the thrust moment only) is (dM_a/dt) / (J_yy K_N K_I) in steady state; printed beside it.
    Rows (dicts) for summary.json."""
    import numpy as np
    from flightsim.constants import DEG
    from gnc.control.attitude import AttitudeGains
    g = AttitudeGains()
    kn, ki = g.K_N[1], g.K_I[1]
    t = res.t
    rows = []
    print("  phase-3 angle of attack [deg]: 6DOF, predictive, estimate error, tracking error, ramp law "
          "(dM_a/dt)/(J K_N K_I)")
    for tq in times:
        if tq >= t_peg:
            break
        k = int(np.argmin(np.abs(t - tq)))
        k0, k1 = int(np.argmin(np.abs(t - tq + 1.0))), int(np.argmin(np.abs(t - tq - 1.0)))
        md = (res["Ma_y_Nm"][0, k1] - res["Ma_y_Nm"][0, k0]) / (t[k1] - t[k0])
        r = {"t_s": float(t[k]), "alpha_sixdof_deg": float(res["alpha_rad"][0, k] / DEG),
             "alpha_predictive_deg": float(np.interp(t[k], tr["t_s"], tr["alpha_rad"]) / DEG),
             "estimate_error_deg": float((res["alpha_rad"][0, k] - res["alpha_hat_rad"][0, k]) / DEG),
             "tracking_error_deg": float(-res["e_pitch_rad"][0, k] / DEG),
             "ramp_law_deg": float(md / (res["Iyy_kg_m2"][0, k] * kn * ki) / DEG)}
        rows.append(r)
        print("    %5.1f s: %7.3f %7.3f %+7.3f %+7.3f %+7.3f" % tuple(r.values()))
    return rows


def _phase_table(res, veh, mis, base, rows, m6, model_for):
    """Predictive from the 6DOF truth state: at the partial-boost start and at the end of phase 3 with every
    phase-4 option (where the difference in on-orbit mass arises and which options are like for like); after
    PEG engagement with the pitch-plane model only (a PlanarState carries no cross-plane velocity, so a 3-D
    phase 4 started there would re-choose its plane and its cross velocity)."""
    import numpy as np
    out = []
    t_sep = next((e["t"] for e in res.events_of(0) if e["name"] == "jettison"), float("nan"))
    cases = [(60.0, "partial-boost start", base.phase4_plane, base.exo_pointing)]
    for plane, point in (("target", "thrust"), ("pitch", "thrust"), ("pitch", "body"), ("state", "thrust"),
                         ("state", "body")):
        cases.append((base.t_peg_s, "end of phase 3", plane, point))
    for t in (t_sep + 1.0, 200.0, 300.0, 400.0):
        if np.isfinite(t):
            cases.append((t, "after separation" if t < 200.0 else "core", "pitch", "thrust"))
    for t, label, plane, point in cases:
        k = int(np.argmin(np.abs(res.t - t)))
        mod = model_for(plane, point)
        st = state_at(res, veh, mis, mod, k, phase=4 if res.t[k] >= mod.t_peg_s - 1e-9 else 3)
        pr = mod.run(rows, st)
        mp = float(pr.on_orbit_mass_kg[0])
        out.append({"t_s": float(res.t[k]), "label": label, "phase4_plane": plane, "exo_pointing": point,
                    "m_sixdof_kg": float(res["mass_kg"][0, k]), "m_f_pred_kg": mp,
                    "m_f_err_pct": 100.0 * (mp - m6) / m6, "t_cut_pred_s": float(pr.t_final_s[0])})
    return out


def _plots(trs, six, res, out, t_part):
    import numpy as np
    from flightsim.constants import DEG
    from runs.plots import grid, save
    for case, fname, t0 in (("entire", "entire_boost.png", 0.0), ("partial", "partial_boost.png", t_part)):
        fig, ax = grid(4, 2, f"Predictive (dashed, dt 0.1-1.0 s) vs 6DOF (solid): {case} boost")
        m = (six["t"] >= t0) & (six["t"] <= 121)
        for a_, key, name, sc, lab in ((ax[0], "alpha", "alpha_rad", 1 / DEG, "angle of attack [deg]"),
                                       (ax[1], "gamma", "gamma_rad", 1 / DEG, "flight path angle [deg]"),
                                       (ax[2], "h", "alt_m", 1e-3, "height [km]"),
                                       (ax[3], "delta", "delta_rad", 1 / DEG, "core nozzle deflection about cant [deg]")):
            a_.plot(six["t"][m], six[key][m] * sc, "k-", lw=1.5, label="6DOF")
            for dt in STEPS:
                tr = trs[(case, dt)]
                k = tr["t_s"] <= 121
                a_.plot(tr["t_s"][k], tr[name][k] * sc, "--", lw=1, label=f"3DOF dt {dt:g} s")
            a_.set(xlabel="time [s]", ylabel=lab)
            a_.legend(fontsize=6)
        save(fig, out / fname)


if __name__ == "__main__":
    main()
