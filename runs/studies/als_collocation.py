"""The A.L.S. ascent's true optimum by direct collocation, against the thesis' parameterised conjugate-gradient design.

    python runs/studies/als_collocation.py [--wind-scale 0.6 1.0] [--qalpha-limit 2750 ...] [--method lgr|hs]
                                   [--tol 1e-6] [--out out/als_collocation] [--solves optimum_like_for_like ...]

For every (wind scale, Q-alpha limit):

1. the CG design as ``flightsim design`` runs it (``runs.commands.design.build_model`` + ``DesignProblem`` +
   ``design_trajectory``: bucket profile, mission defaults) in the predictive model's pitch-plane set-up of the
   design sweep (``like_for_like=False``: sphere of the mission radius, phase 4 in the pitch plane, the
   Earth-rotation velocity across the plane kept), which is the model transcribed here; its predicted on-orbit
   mass. For reference the JSON also has ``flightsim design``'s own figure (``like_for_like=True``: 3-D phase 4 to
   the mission plane with J2, site-radius sphere), a different model that is not transcribed;
2. the collocation optimum (``gnc.planning.ocp.vehicle_ascent.VehicleAscent``) of the same translational model,
   built from the same objects (the predictive model's VehicleModel, atmosphere, wind, Earth sphere, site, tower
   height, insertion target = the mission's 80 x 150 n.mi. orbit entered at perigee), with the steering free:
   * ``optimum_like_for_like``: the constraints the design has (Q-alpha limit and the |alpha| cap of the
     design's steering law until PEG engagement, as the predictive model applies them; none in the PEG phase);
   * ``optimum_qalpha_whole_flight``: the Q-alpha limit over the whole flight (the design's trajectory exceeds
     it where PEG engages; this is the optimum a load limit on the whole flight allows);
   * ``cg_steering_in_collocation_model``: the CG design's attitude history imposed until PEG engagement, the
     rest free: the parameterised design flown in the collocation model (the like-for-like check of the two
     models, and the gap to the optimum measured inside one model);
3. each collocation solution is re-integrated (``Solution.reintegrate``: DOP853 on the same dynamics under the
   interpolated controls, through the declared booster-drop linkage) and its final orbit compared with the target.

Writes ``als_collocation.json`` (every number above, per case) and ``als_collocation_<wind>_<qa>.png`` (steering
angle = pitch attitude from the local horizontal, angle of attack and Q-alpha against time, both solutions).
Nothing is hard-coded: the vehicle, mission, wind and atmosphere come from the data files through the same loaders
as ``flightsim design``.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__)))))


def design(wind_scale: float, qa_psf_deg: float, vehicle="als", mission="als", like_for_like=False):
    """The CG design (bucket) as ``flightsim design`` runs it, in the pitch-plane model of the design sweep
    (like_for_like False: the model the collocation problem transcribes) or in ``flightsim design``'s own
    like-for-like model (3-D phase 4 with J2 on the site-radius sphere): (mission, model, DesignProblem,
    DesignResult)."""
    from flightsim.constants import PSF_DEG
    from gnc.planning.design import DesignProblem, design_trajectory
    from runs.wiring.design import build_model
    from vehicles.loader import load_mission
    mis = load_mission(mission)
    # the design sweep's model engages PEG at the mission's peg_start (120 s, before booster separation: the
    # collocation problem's phase structure); flightsim design's like-for-like model uses the mission's rule
    # (Mission.peg_start_time: separation + 5 s)
    kw = {} if like_for_like else {"t_peg_s": mis.peg_start_s}
    model = build_model(vehicle, mis, wind_scale, None, dt=1.0, earth_model="round", like_for_like=like_for_like,
                        **kw)
    problem = DesignProblem(model, "bucket", qa_psf_deg * PSF_DEG,
                            t_kick_s=None if mis.kick_solve else mis.kick_duration_s,
                            t_kick_guess_s=mis.kick_duration_s)
    return mis, model, problem, design_trajectory(problem)


def inertial_history(model, hist) -> dict:
    """Predictive-model record -> planar inertial state (X, Z, VX, VZ), mass, body attitude theta_i, deflection."""
    R = model.radius_m
    phi = np.asarray(hist["downrange_m"]) / R
    r = R + np.asarray(hist["alt_m"])
    X, Z = r * np.sin(phi), r * np.cos(phi)
    v, g = np.asarray(hist["v_m_s"]), np.asarray(hist["gamma_rad"])
    vh, vv = v * np.cos(g), v * np.sin(g)
    VX = vh * np.cos(phi) + vv * np.sin(phi) + model.omega_plane * Z
    VZ = -vh * np.sin(phi) + vv * np.cos(phi) - model.omega_plane * X
    return dict(t=np.asarray(hist["t_s"]), x=np.vstack([X, Z, VX, VZ, np.asarray(hist["mass_kg"])]),
                u=np.vstack([np.asarray(hist["theta_rad"]) - phi, np.asarray(hist["delta_rad"])]),
                phase=np.asarray(hist["phase"]))


def builder(mis, model, problem, qalpha_whole_flight=False, degree=4):
    from gnc.planning.ocp.vehicle_ascent import VehicleAscent
    e = model.earth
    R = model.radius_m
    return VehicleAscent(model.vehicle, mu=float(e.mu), radius_m=R, omega_rad_s=float(e.omega),
                         lat_rad=model.site.lat_rad, azimuth_rad=model.site.azimuth_rad,
                         atmosphere=model.atmosphere, wind=model.wind, rp_m=R + mis.perigee_alt_m,
                         ra_m=R + mis.apogee_alt_m, h_tower_m=model.h_tower_m,
                         qalpha_limit_Pa_rad=problem.qalpha_limit_Pa_rad,
                         qalpha_until_s=None if qalpha_whole_flight else model.t_peg_s,
                         alpha_max_rad=problem.alpha_max_rad, alpha_max_until_s=model.t_peg_s,
                         extra_breaks_s=(model.t_peg_s,), degree=degree)


def guess_from(ih, va):
    """Phase guess from the predictive trajectory (interpolated in time; spans from its events)."""
    t, x, u, ph = ih["t"], ih["x"], ih["u"], ih["phase"]

    def f(tq):
        tq = np.atleast_1d(tq)
        return (np.vstack([np.interp(tq, t, row) for row in x]), np.vstack([np.interp(tq, t, row) for row in u]))
    t_tower = float(t[np.argmax(ph >= 2)])
    edges = [0.0, t_tower] + [info.t1 for info in va.phases_info[1:-1]] + [float(t[-1])]
    va.set_guess_spans(list(zip(edges[:-1], edges[1:])))
    return f, edges


def solve_case(va, guess, edges, method, tol, fixed=None, fixed_until=None, max_meshes=5):
    """Build and solve (adaptive mesh) one collocation problem; returns (Solution, Problem, summary dict)."""
    prob = va.problem(guess=guess, fixed_attitude=fixed, fixed_until_s=fixed_until)
    for ph, a, b in zip(prob.phases, edges[:-1], edges[1:]):
        ph.duration_guess = b - a
    t0, c0 = time.perf_counter(), time.process_time()
    sol = va.solve(prob, method=method, tol=tol, max_iterations=max_meshes)
    wall, cpu = time.perf_counter() - t0, time.process_time() - c0
    rei = sol.reintegrate(rtol=1e-10, atol=1e-6)
    xf = sol.phases[-1].x[:, -1]
    orb = va.orbit_of(xf)
    out = dict(status=sol.status, success=bool(sol.success), final_mass_kg=float(xf[4]),
               final_time_s=float(sol.phases[-1].t[-1]), iterations=sol.iterations,
               meshes=sol.mesh_history, wall_s=round(wall, 2), cpu_s=round(cpu, 2),
               max_mesh_error=float([h for h in sol.mesh_history if h["status"] == sol.status][-1]["max_error"]),
               orbit=orb, t_tower_s=float(sol.phases[0].t[-1]))
    if rei.get("ok"):
        xr = rei["x_final"]
        orr = va.orbit_of(xr)
        out["reintegrated"] = dict(
            final_position_error_m=float(np.hypot(*(xr[:2] - xf[:2]))),
            final_velocity_error_m_s=float(np.hypot(*(xr[2:4] - xf[2:4]))),
            final_mass_error_kg=float(xr[4] - xf[4]),
            perigee_alt_error_m=orr["perigee_alt_m"] - orb["perigee_alt_m"],
            apogee_alt_error_m=orr["apogee_alt_m"] - orb["apogee_alt_m"],
            max_scaled_error=float(rei["max_scaled_error"]))
    else:
        out["reintegrated"] = dict(failed=rei.get("message"))
    out.update(va.node_extremes(sol))
    return sol, prob, out


def attitude_function(ih, t_end):
    """CasADi B-spline of the design's body attitude theta_i(t) up to t_end (sampled every 0.1 s)."""
    import casadi as ca
    tt = np.arange(0.0, t_end + 1.0, 0.1)
    th = np.interp(tt, ih["t"], ih["u"][0])
    return ca.interpolant("theta_cg", "bspline", [tt], th)


SOLVES = ("optimum_like_for_like", "optimum_qalpha_whole_flight", "cg_steering_in_collocation_model")


def run_case(ws, qa, method, tol, out: Path, vehicle="als", mission="als", progress=print, solves=SOLVES):
    from flightsim.constants import PSF_DEG, SLUG
    t0 = time.perf_counter()
    mis, model, problem, res = design(ws, qa, vehicle, mission)
    t_design = time.perf_counter() - t0
    progress(f"  CG design: m_f {res.on_orbit_mass_kg:.1f} kg ({res.on_orbit_mass_kg / SLUG:.1f} slug), "
             f"{res.wall_time_s:.1f} s; parameters {res.parameters_deg()}")
    hist = res.trajectory.history
    ih = inertial_history(model, hist)
    # the design's own largest Q-alpha over the whole flight and until PEG engagement
    qa_d = np.abs(np.asarray(hist["qbar_Pa"]) * np.asarray(hist["alpha_rad"]))
    tt = np.asarray(hist["t_s"])
    case = dict(wind_scale=ws, qalpha_limit_psf_deg=qa, method=method, mesh_tol=tol,
                cg_design=dict(on_orbit_mass_kg=res.on_orbit_mass_kg, on_orbit_mass_slug=res.on_orbit_mass_kg / SLUG,
                               parameters_deg=res.parameters_deg(), status=res.status,
                               final_time_s=float(tt[-1]), wall_s=round(t_design, 2),
                               max_qalpha_until_peg_psf_deg=float(qa_d[tt <= model.t_peg_s].max() / PSF_DEG),
                               max_qalpha_whole_flight_psf_deg=float(qa_d.max() / PSF_DEG)),
                t_peg_s=model.t_peg_s)
    # for reference: flightsim design's own (like-for-like, 3-D phase 4) model, which is not transcribed here
    _, _, _, res3 = design(ws, qa, vehicle, mission, like_for_like=True)
    case["flightsim_design_like_for_like_model"] = dict(on_orbit_mass_kg=res3.on_orbit_mass_kg,
                                                        parameters_deg=res3.parameters_deg())
    sols = {}
    for key, whole, fixed in (("optimum_like_for_like", False, False),
                              ("optimum_qalpha_whole_flight", True, False),
                              ("cg_steering_in_collocation_model", False, True)):
        if key not in solves:
            continue
        va = builder(mis, model, problem, qalpha_whole_flight=whole)
        g, edges = guess_from(ih, va)
        fa = attitude_function(ih, model.t_peg_s) if fixed else None
        sol, prob, o = solve_case(va, g, edges, method, tol, fixed=fa, fixed_until=model.t_peg_s if fixed else None)
        o["max_node_qalpha_psf_deg"] = o.pop("max_node_qalpha_Pa_rad") / PSF_DEG
        o["final_mass_slug"] = o["final_mass_kg"] / SLUG
        case[key] = o
        sols[key] = (va, sol, prob)
        progress(f"  {key}: {o['status']}, m_f {o['final_mass_kg']:.1f} kg ({o['final_mass_slug']:.1f} slug), "
                 f"mesh error {o['max_mesh_error']:.2g}, {o['wall_s']} s wall / {o['cpu_s']} s CPU, "
                 f"re-integrated {o['reintegrated']}")
    m_cg = res.on_orbit_mass_kg
    case["gap"] = {}
    if "optimum_like_for_like" in case:
        m_opt = case["optimum_like_for_like"]["final_mass_kg"]
        case["gap"].update(optimum_minus_cg_predictive_kg=m_opt - m_cg,
                           optimum_minus_cg_predictive_percent=100 * (m_opt - m_cg) / m_opt)
    if "cg_steering_in_collocation_model" in case:
        m_cgc = case["cg_steering_in_collocation_model"]["final_mass_kg"]
        case["gap"]["model_difference_cg_collocation_minus_predictive_kg"] = m_cgc - m_cg
        if "optimum_like_for_like" in case:
            case["gap"].update(optimum_minus_cg_in_collocation_model_kg=m_opt - m_cgc,
                               optimum_minus_cg_in_collocation_model_percent=100 * (m_opt - m_cgc) / m_opt)
    _plot(case, sols, ih, hist, out / f"als_collocation_w{ws:g}_qa{qa:g}.png")
    return case


def _plot(case, sols, ih, hist, path):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from flightsim.constants import DEG, PSF_DEG
    fig, ax = plt.subplots(3, 1, figsize=(9, 10), sharex=True)
    t = np.asarray(hist["t_s"])
    lab = f"CG design (predictive), {case['cg_design']['on_orbit_mass_kg']:,.0f} kg"
    ax[0].plot(t, np.degrees(hist["theta_rad"]), "k-", lw=1.2, label=lab)
    ax[1].plot(t, np.degrees(hist["alpha_rad"]), "k-", lw=1.2, label=lab)
    ax[2].plot(t, np.asarray(hist["qbar_Pa"]) * np.degrees(np.asarray(hist["alpha_rad"])) / (PSF_DEG / DEG),
               "k-", lw=1.2, label=lab)
    styles = {"optimum_like_for_like": ("C0", "-", "collocation optimum (limits as the design)"),
              "optimum_qalpha_whole_flight": ("C3", "--", "collocation optimum (Q-alpha whole flight)")}
    for key, (col, ls, name) in styles.items():
        if key not in sols:
            continue
        va, sol, prob = sols[key]
        h = va.histories(sol, prob)
        lab = f"{name}, {case[key]['final_mass_kg']:,.0f} kg"
        ax[0].plot(h["t_s"], np.degrees(h["theta_local_rad"]), color=col, ls=ls, label=lab)
        ax[1].plot(h["t_s"], np.degrees(h["alpha_rad"]), color=col, ls=ls, label=lab)
        ax[2].plot(h["t_s"], h["qalpha_Pa_rad"] / PSF_DEG, color=col, ls=ls, label=lab)
    lim = case["qalpha_limit_psf_deg"]
    ax[2].axhline(lim, color="0.4", lw=0.8, ls=":", label=f"limit {lim:g} psf-deg")
    ax[2].axhline(-lim, color="0.4", lw=0.8, ls=":")
    for a in ax:
        a.axvline(case["t_peg_s"], color="0.7", lw=0.8)
        a.grid(alpha=0.3)
    ax[0].set(ylabel="pitch attitude from local horizontal [deg]",
              title=f"A.L.S. ascent, {case['wind_scale']:g} x Van69 headwind, Q-alpha limit {lim:g} psf-deg")
    ax[1].set(ylabel="angle of attack [deg]", ylim=(-40, 40))
    ax[2].set(ylabel="Q-alpha [psf-deg]", xlabel="time [s]", xlim=(0, 200))
    ax[0].legend(fontsize=7)
    ax[2].legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--wind-scale", type=float, nargs="+", default=[0.6, 1.0])
    p.add_argument("--qalpha-limit", type=float, nargs="+", default=[2750.0], help="[psf-deg]")
    p.add_argument("--method", choices=("lgr", "hs"), default="lgr")
    p.add_argument("--tol", type=float, default=1e-6, help="mesh error tolerance")
    p.add_argument("--out", default="out/als_collocation")
    p.add_argument("--solves", nargs="+", choices=SOLVES, default=list(SOLVES),
                   help="which collocation solves per case (default all three; the optimum alone is a third of the time)")
    a = p.parse_args(argv)
    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    cases = []
    for ws in a.wind_scale:
        for qa in a.qalpha_limit:
            print(f"wind {ws:g} x Van69, Q-alpha {qa:g} psf-deg", flush=True)
            cases.append(run_case(ws, qa, a.method, a.tol, out, progress=lambda s: print(s, flush=True),
                                  solves=a.solves))
            (out / "als_collocation.json").write_text(json.dumps(dict(cases=cases), indent=2, default=float))
    print(f"wrote {out}/als_collocation.json and PNGs")
    return 0


if __name__ == "__main__":
    sys.exit(main())
