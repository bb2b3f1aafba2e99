"""The plots of one closed-loop ascent (``plots``): trajectory, loads and control, ground track. Written by
``flightsim ascent`` (``runs.commands.ascent``) and by the Monte Carlo's re-flight of a run
(``runs.wiring.mc_ascent``)."""

from __future__ import annotations

from pathlib import Path

import numpy as np


def plots(out: Path, res, summ, qa_lim_Pa_rad):
    from flightsim.constants import DEG, PSF_DEG
    from runs.plots import grid, save
    t = res.t
    r = 0
    gam = np.degrees(np.arctan2(-res["vD_m_s"][r], np.hypot(res["vN_m_s"][r], res["vE_m_s"][r])))
    speed_I = np.sqrt(res["vx_m_s"][r] ** 2 + res["vy_m_s"][r] ** 2 + res["vz_m_s"][r] ** 2)
    ev = [(e["t"], e["name"]) for e in summ["events"] if e["name"] in ("jettison", "phase 4: PEG engaged")]
    files = []

    def mark(ax):
        for te, nm in ev:
            ax.axvline(te, color="0.6", ls=":", lw=1)

    fig, ax = grid(6, 2, "A.L.S. closed-loop ascent to orbit: trajectory")
    ax[0].plot(t, res["alt_m"][r] / 1e3)
    ax[0].set_ylabel("altitude [km]")
    ax[1].plot(t, speed_I / 1e3, label="inertial")
    ax[1].plot(t, res["airspeed_m_s"][r] / 1e3, label="air-relative")
    ax[1].set_ylabel("speed [km/s]")
    ax[1].legend(fontsize=8)
    ax[2].plot(t, gam)
    ax[2].set_ylabel("flight-path angle (Earth-rel.) [deg]")
    ax[3].plot(t, res["alpha_rad"][r] / DEG, label="truth")
    if "alpha_hat_rad" in res.telemetry:
        ax[3].plot(t, res["alpha_hat_rad"][r] / DEG, "--", label="estimate")
    ax[3].set_ylabel("angle of attack [deg]")
    ax[3].set_ylim(-20, 20)
    ax[3].legend(fontsize=8)
    ax[4].plot(t, res["mass_kg"][r] / 1e3)
    ax[4].set_ylabel("mass [t]")
    if "peg_tgo_s" in res.telemetry:
        ax[5].plot(t, res["peg_tgo_s"][r])
    ax[5].set_ylabel("PEG time-to-go [s]")
    for a in ax:
        a.set_xlabel("time [s]")
        a.grid(alpha=0.3)
        mark(a)
    files.append(save(fig, out / "ascent_trajectory.png"))

    fig, ax = grid(4, 2, "A.L.S. closed-loop ascent: loads and control")
    q = res["qbar_Pa"][r]
    ax[0].plot(t, q / 1e3)
    ax[0].set_ylabel("dynamic pressure Q [kPa]")
    qa = q * np.abs(res["alpha_total_rad"][r])
    ax[1].plot(t, qa / PSF_DEG, label="Q |alpha| (truth)")
    ax[1].axhline(qa_lim_Pa_rad / PSF_DEG, color="r", ls="--", label="limit")
    ax[1].set_ylabel("Q-alpha [psf deg]")
    ax[1].set_xlim(0, min(t[-1], 200))
    ax[1].legend(fontsize=8)
    gone = {}       # a jettisoned element's gimbals are drawn only while it is attached
    for e in summ["events"]:
        if e["name"] == "jettison" and "'" in e.get("detail", ""):
            gone[e["detail"].split("'")[1]] = e["t"]
    for nm in [n for n in res.state_names if n.startswith("delta_")]:
        act = nm[6:].rsplit("_", 2)[0]
        d = res[nm][r] / DEG
        te = gone.get(summ.get("actuator_elements", {}).get(act))
        if te is not None:
            d = np.where(t <= te, d, np.nan)
        ax[2 if nm.endswith("pitch_rad") else 3].plot(t, d, label=act)
    ax[2].set_ylabel("nozzle pitch deflection [deg]")
    ax[3].set_ylabel("nozzle yaw deflection [deg]")
    for a in ax:
        a.set_xlabel("time [s]")
        a.grid(alpha=0.3)
        mark(a)
    ax[2].legend(fontsize=8)
    ax[3].legend(fontsize=8)
    files.append(save(fig, out / "ascent_loads_control.png"))

    fig, ax = grid(1, 1, "A.L.S. ascent ground track", size=(7, 5))
    ax[0].plot(np.degrees(res["lon_rad"][r]), np.degrees(res["lat_rad"][r]))
    ax[0].plot(np.degrees(res["lon_rad"][r][0]), np.degrees(res["lat_rad"][r][0]), "k^", label="launch")
    ax[0].set_xlabel("longitude [deg]")
    ax[0].set_ylabel("geodetic latitude [deg]")
    ax[0].grid(alpha=0.3)
    ax[0].legend()
    files.append(save(fig, out / "ascent_ground_track.png"))
    return files
