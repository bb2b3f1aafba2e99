"""Design sweep (thesis Tables 6.1-6.2, Figures 6.3-6.8): optimum on-orbit mass and parameters against the Q-alpha
limit for 60 % and 100 % of the Van69-like headwind, old (bucket) and new alpha profiles.

    python runs/studies/design_sweep.py [--out out/design_sweep] [--limits 2250 2375 ... 3000] [--sixdof]

Writes sweep.csv, sweep.png (mass vs Q-alpha limit, parameters vs Q-alpha limit), alpha_profiles.png and
comparison.md (against the thesis' tables). ``--sixdof`` flies every optimum in the 6DOF closed loop (when the
closed-loop ascent, runs.wiring.ascent.fly_design, exists).
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
import time
from pathlib import Path

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__)))))

# thesis Tables 6.1 (60 % Van69) and 6.2 (100 %), old alpha profile, as far as the OCR can be read:
# Q-alpha limit [psf-deg] -> (theta_f, alpha_1, alpha_2 [deg], m_f [slug]). Table 6.1: rows 2250, 2500, 2750, 3000
# (its in-flight example, 2,750 psf-deg in 60 % wind "predicted 11,076 slugs", is its third row, 11,075.8).
# Table 6.2's Q-alpha column is lost in the OCR; its three rows are mapped to 2250, 2500, 2750 psf-deg:
#  * the thesis says the 100 % headwind costs "about 9 slugs": with this mapping the costs are 8.6, 8.8, 9.0 slug
#    (11,061.5 - 11,052.9, 11,068.3 - 11,059.5, 11,075.8 - 11,066.8); mapped to 2500-3000 they would be 15.4,
#    16.3, 15.3 slug;
#  * its mass steps (6.6, 7.3 slug per row) repeat Table 6.1's first two steps (6.8, 7.5), not its last two
#    (7.5, 6.3): the same rising, not yet flattening, part of the curve.
THESIS_60 = {2250: (88.3, 14.5, 8.3, 11061.5), 2500: (87.0, 13.6, 8.6, 11068.3), 2750: (85.4, 14.0, 8.8, 11075.8),
             3000: (84.6, 13.8, 10.2, 11082.1)}
THESIS_100 = {2250: (89.1, 15.5, 9.0, 11052.9), 2500: (88.5, 15.1, 8.9, 11059.5), 2750: (88.0, 14.9, 9.9, 11066.8)}


def main(argv=None):
    ap = argparse.ArgumentParser()
    ap.add_argument("--out", default="out/design_sweep")
    ap.add_argument("--limits", type=float, nargs="+",
                    default=[2250, 2375, 2500, 2625, 2750, 2875, 3000, 3500, 4000, 5000])
    ap.add_argument("--winds", type=float, nargs="+", default=[0.6, 1.0])
    ap.add_argument("--shapes", nargs="+", default=["bucket", "new_alpha"])
    ap.add_argument("--sixdof", action="store_true")
    a = ap.parse_args(argv)
    import numpy as np
    import pandas as pd
    from flightsim.constants import PSF_DEG, SLUG
    from gnc.planning.design import DesignProblem, design_trajectory
    from runs.wiring.design import build_model, fly_sixdof
    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    rows = []
    trajs = {}
    t_all = time.perf_counter()
    import dataclasses
    from vehicles.loader import load_mission
    # the thesis' set-up (its Tables are what this sweep reproduces): pitch-plane model on the mission's sphere in
    # the plane of a due-south launch (the thesis' motion is in one pitch plane and its azimuth is not stated: 180
    # deg is the assumption the mass budget was calibrated with; the mission's own azimuth is designed for the
    # 6DOF, runs/studies/launch_azimuth.py), PEG engaged at peg_start (THESIS Fig. 3.1: about 120 s) and updated every
    # peg_update (THESIS: about 6 s), the kick fixed at the mission's kick_duration
    mis = dataclasses.replace(load_mission("als"), azimuth_rad=math.pi)
    for ws in a.winds:
        model = build_model(mission=mis, wind_scale=ws, t_peg_s=mis.peg_start_s, peg_dt_s=mis.peg_update_s)
        for shape in a.shapes:
            for ql in a.limits:
                p = DesignProblem(model, shape, ql * PSF_DEG, t_kick_s=mis.kick_duration_s)
                r = design_trajectory(p, n_starts=3)
                par = r.parameters_deg()
                six, note = fly_sixdof(r.trajectory, ws) if a.sixdof else (None, "not flown")
                row = {"wind_scale": ws, "shape": shape, "qalpha_limit_psf_deg": ql,
                       "on_orbit_mass_kg": r.on_orbit_mass_kg, "on_orbit_mass_slug": r.on_orbit_mass_kg / SLUG,
                       "status": r.status, "theta_f_deg": par["theta_f_deg"],
                       "alpha1_deg": par.get("alpha1_deg", float("nan")),
                       "alpha2_deg": par.get("alpha2_deg", float("nan")),
                       "alpha_max_deg": par.get("alpha_max_deg", float("nan")),
                       "iterations": r.optimizer.iterations, "function_evaluations": r.function_evaluations,
                       "optimizer_status": r.optimizer.status, "wall_time_s": r.wall_time_s,
                       "sixdof_on_orbit_mass_kg": six, "sixdof_note": note}
                rows.append(row)
                trajs[(ws, shape, ql)] = r.trajectory
                print(f"wind {ws:.1f} {shape:9s} QA {ql:6.0f}: m_f {row['on_orbit_mass_slug']:9.1f} slug  "
                      f"theta_f {row['theta_f_deg']:6.2f}  a1 {row['alpha1_deg']:6.2f}  a2 {row['alpha2_deg']:6.2f}  "
                      f"amax {row['alpha_max_deg']:6.2f}  it {row['iterations']:2d}  fev {row['function_evaluations']:4d}"
                      f"  {r.wall_time_s:5.2f} s", flush=True)
    df = pd.DataFrame(rows)
    df.to_csv(out / "sweep.csv", index=False)
    _plots(df, trajs, out)
    _comparison(df, out)
    print(f"{len(rows)} designs in {time.perf_counter() - t_all:.1f} s; wrote {out}/sweep.csv, sweep.png, "
          f"alpha_profiles.png, comparison.md")
    print(json.dumps({"designs": len(rows), "wall_time_s": round(time.perf_counter() - t_all, 2)}))


def _plots(df, trajs, out):
    import numpy as np
    from flightsim.constants import DEG
    from runs.plots import grid, save
    fig, ax = grid(4, 2, "Optimum designs vs Q-alpha limit (predictive simulation)")
    for (ws, shape), d in df.groupby(["wind_scale", "shape"]):
        ls = "-" if shape == "bucket" else "--"
        lab = f"{shape}, {ws:.0%} Van69"
        ax[0].plot(d.qalpha_limit_psf_deg, d.on_orbit_mass_slug, ls, marker="o", label=lab)
        ax[1].plot(d.qalpha_limit_psf_deg, d.theta_f_deg, ls, marker="o", label=lab)
        if shape == "bucket":
            ax[2].plot(d.qalpha_limit_psf_deg, d.alpha1_deg, ls, marker="o", label=f"alpha_1, {ws:.0%}")
            ax[2].plot(d.qalpha_limit_psf_deg, d.alpha2_deg, ":", marker="s", label=f"alpha_2, {ws:.0%}")
        else:
            ax[2].plot(d.qalpha_limit_psf_deg, d.alpha_max_deg, ls, marker="^", label=f"alpha_max, {ws:.0%}")
    for q, v in THESIS_60.items():
        ax[0].plot(q, v[3], "kx")
    for q, v in THESIS_100.items():
        ax[0].plot(q, v[3], "k+")
    ax[0].plot([], [], "kx", label="thesis Table 6.1 (60 %)")
    ax[0].plot([], [], "k+", label="thesis Table 6.2 (100 %)")
    ax[0].set(xlabel="Q-alpha limit [psf-deg]", ylabel="optimum on-orbit mass [slug]")
    ax[1].set(xlabel="Q-alpha limit [psf-deg]", ylabel="optimum theta_f [deg]")
    ax[2].set(xlabel="Q-alpha limit [psf-deg]", ylabel="optimum alpha [deg]")
    for x in ax[:3]:
        x.legend(fontsize=6)
    # headwind cost
    for shape, d in df.groupby("shape"):
        p = d.pivot(index="qalpha_limit_psf_deg", columns="wind_scale", values="on_orbit_mass_slug")
        if p.shape[1] >= 2:
            ax[3].plot(p.index, p.iloc[:, 0] - p.iloc[:, -1], marker="o", label=shape)
    ax[3].axhline(9.0, c="k", ls=":", lw=0.8, label="thesis: about 9 slug")
    ax[3].set(xlabel="Q-alpha limit [psf-deg]", ylabel="mass lost to the stronger headwind [slug]")
    ax[3].legend(fontsize=6)
    save(fig, out / "sweep.png")
    keys = sorted(trajs)
    fig, ax = grid(len(set((k[0], k[1]) for k in keys)), 2, "Optimum angle-of-attack histories")
    for i, (ws, shape) in enumerate(sorted(set((k[0], k[1]) for k in keys))):
        for k in keys:
            if k[0] == ws and k[1] == shape:
                h = trajs[k].history
                m = np.asarray(h["t_s"]) <= 125
                ax[i].plot(np.asarray(h["t_s"])[m], np.asarray(h["alpha_rad"])[m] / DEG, label=f"{k[2]:.0f}")
        ax[i].set(title=f"{shape}, {ws:.0%} Van69", xlabel="time [s]", ylabel="angle of attack [deg]")
        ax[i].legend(fontsize=6, title="Q-alpha limit", title_fontsize=6)
    save(fig, out / "alpha_profiles.png")


def _comparison(df, out):
    lines = ["# Design sweep against the thesis (Tables 6.1-6.2)", "",
             "| wind | Q-alpha [psf-deg] | m_f here [slug] | m_f thesis [slug] | residual | "
             "theta_f here / thesis [deg] | alpha_1 here / thesis | alpha_2 here / thesis |",
             "|---|---|---|---|---|---|---|---|"]
    for ws, ref in ((0.6, THESIS_60), (1.0, THESIS_100)):
        d = df[(df.wind_scale == ws) & (df["shape"] == "bucket")]
        for _, r in d.iterrows():
            t = ref.get(int(r.qalpha_limit_psf_deg))
            ts = (f"{t[3]:.1f}", f"{t[0]:.1f}", f"{t[1]:.1f}", f"{t[2]:.1f}") if t else ("-",) * 4
            res = f"{100 * (r.on_orbit_mass_slug / t[3] - 1):+.3f} %" if t else "-"
            lines.append(f"| {ws:.0%} | {r.qalpha_limit_psf_deg:.0f} | {r.on_orbit_mass_slug:.1f} | {ts[0]} | {res} | "
                         f"{r.theta_f_deg:.2f} / {ts[1]} | {r.alpha1_deg:.2f} / {ts[2]} | {r.alpha2_deg:.2f} / {ts[3]} |")
    lines += ["", "Trends: see sweep.png (mass vs Q-alpha limit per wind and shape; headwind cost panel)."]
    (out / "comparison.md").write_text("\n".join(lines) + "\n")


if __name__ == "__main__":
    main()
