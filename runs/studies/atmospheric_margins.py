"""Linear stability margins of the pitch attitude loop, and of the yaw loop that the sideslip relief commands, at
flight conditions of the nominal A.L.S. ascent (python-control; README tables).

    python -m runs.studies.atmospheric_margins [--out out/atmospheric_margins]

The flight conditions (airspeed, Q, Mach, thrust) come from the nominal closed-loop ascent of
``runs.wiring.atmospheric_ascent`` (the mission file's design shape flown as the bucket profile in 60 % Van69, the
default law); mass properties, thrust arm and aerodynamic derivatives from the flight software's onboard model. The
control law is the one flown at each condition: with the aerodynamic-moment feed-forward of the trim
(``aero_moment_ff``, low-passed ``aero_moment_ff_tau_s``) in phases 1-3 before the separation pre-trim, without
it after (``gnc.control.attitude.aero_trim_s``), and the rate damping's (``rate_damping_ff``, every phase,
``damping_trim_s``); the plant has the onboard model's rate damping (``PitchCondition.k_damp``); the table also gives
the loop without the aerodynamic-moment feed-forward and without the damping's. Requirement: gain margin >= 6 dB on
both sides (the vehicle is aerodynamically unstable, so the loop is conditionally stable) and phase margin >= 30 deg.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path

import numpy as np

from flightsim.sim import Simulation
from gnc.control.attitude import AttitudeGains
from gnc.control.margins import condition_from_schedule, loop_transfer, margins
from gnc.fsw.atmospheric_phases import AscentFlightSoftware, separation_pretrim
from gnc.navigation.filters import design_rate_filter

from runs.wiring import atmospheric_ascent as A


def flight_conditions(args=None, with_model: bool = False):
    """Fly the nominal ascent and return the six pitch-loop conditions and the aerodynamic-moment feed-forward
    flown at each, ``[(aero_ff, aero_ff_tau_s, rate_damping_ff), ...]`` (with ``with_model``: and the onboard model they were taken
    from). args: vehicle, theta_f, alpha1, alpha2 [deg] (None: the mission file's shape), t_end [s]."""
    args = args or argparse.Namespace(vehicle="als", theta_f=None, alpha1=None, alpha2=None, t_end=None)
    veh, mis, site, winds, model = A.build(args)
    for k, v in (("theta_f", mis.kick_theta_f_rad), ("alpha1", mis.alpha1_rad), ("alpha2", mis.alpha2_rad)):
        if getattr(args, k, None) is None:
            setattr(args, k, math.degrees(v))
    t_sep = A.booster_separation_time(model)
    if args.t_end is None:
        args.t_end = mis.peg_start_time(t_sep)         # the mission's PEG-engagement rule
    ic, _ = A.initial_state(site, model)
    cfg = A.guidance_config(args, mis, "bucket", t_sep=t_sep)
    pretrim = separation_pretrim(model)
    fsw = AscentFlightSoftware(model, site, cfg, separation_pretrim=pretrim)
    res = Simulation(veh, flight_software=fsw, wind=winds[mis.design_wind_scale]).run(ic, args.t_end + 0.5)
    t = res.t
    mach = res["mach"][0]
    Q = res["qbar_Pa"][0]
    tau = veh.engine_groups[0].actuator_tau_s

    def at(name, k, after=None):
        return condition_from_schedule(name, model, float(t[k]), float(res["airspeed_m_s"][0, k]), float(Q[k]),
                                       float(mach[k]), float(res["thrust_N"][0, k]), tau, after)

    k_lo = int(np.searchsorted(t, 1.0))
    k_tr = int(np.argmax(mach >= 1.0))
    k_q = int(np.nanargmax(Q))
    k_sb = int(np.searchsorted(t, t_sep - 0.5))
    k_sa = int(np.searchsorted(t, t_sep + 0.5))
    k_end = int(np.searchsorted(t, args.t_end - 0.5))
    conds = [at("lift-off (+1 s)", k_lo), at("transonic (M = 1)", k_tr), at("max Q", k_q),
             at("booster separation (-0.5 s)", k_sb, False), at("booster separation (+0.5 s, core)", k_sa, True),
             at("end of phase 3", k_end, True)]
    t_pre = pretrim[0] if pretrim else math.inf
    kd = cfg.rate_damping_ff if cfg.rate_damping_model else 0.0
    ffs = [(cfg.aero_moment_ff if c.t < t_pre else 0.0, cfg.aero_moment_ff_tau_s, kd) for c in conds]
    return (conds, ffs, model) if with_model else (conds, ffs)


def table(conds, ffs=None, gains=None, dt=0.1):
    """Margins at each condition with the feed-forwards flown there (ffs, ``flight_conditions``: (aero_ff, tau,
    rate_damping_ff), a missing third 0; None: none); where the aerodynamic-moment one is flown, without it (keys
    ``*_no_ff``, the damping's kept); where the damping's is flown, without that one (``*_no_dff``: the law before
    session 12). The plant has the onboard model's rate damping (``PitchCondition.k_damp``)."""
    gains = gains or AttitudeGains()
    rc = design_rate_filter(dt=dt)
    rows = []
    for c, ff in zip(conds, ffs or [(0.0, 0.5, 0.0)] * len(conds)):
        k_ff, tau, k_d = (tuple(ff) + (0.0,))[:3]
        m = margins(loop_transfer(c, gains, rc, dt, k_ff, tau, k_d))
        m0 = margins(loop_transfer(c, gains, rc, dt, damping_ff=k_d)) if k_ff else m
        md = margins(loop_transfer(c, gains, rc, dt, k_ff, tau)) if k_d else m
        rows.append({"condition": c.name, "t_s": c.t, "mach": c.mach, "Q_kPa": c.Q / 1e3, "K_v_1_s2": c.K_v,
                     "M_alpha_1_s2": c.M_alpha, "M_q_1_s": c.M_q, "aero_ff": k_ff, "aero_ff_tau_s": tau,
                     "damping_ff": k_d, **m, **{k + "_no_ff": v for k, v in m0.items()},
                     **{k + "_no_dff": v for k, v in md.items()}})
    return rows


def yaw_conditions(conds, model):
    """The yaw-loop conditions at the pitch loop's flight conditions: the same plant with J_zz for J_yy (the core's
    engines and the booster thrust in the body x-z plane, so a common yaw deflection has the pitch deflection's
    arm), two bounds for the aerodynamic moment: roll held by the roll loop (the allocation supplies the J_xz
    roll moment, so a yaw moment N accelerates yaw by N / J_zz) and roll free (N / (J_zz - J_xz^2 / J_xx), the
    yaw-roll inertia with the product of inertia of the asymmetric stack). The control part is exact in both: the
    allocation turns the commanded yaw acceleration into the moment pair (J_xz, J_zz) wdot_z
    (``gnc.control.attitude.control_law``)."""
    import dataclasses
    out = []
    for c in conds:
        row, cfg = model.mass_at(c.t)
        Jxx, Jzz, Jxz = row[4], row[6], row[7]
        Jeff = Jzz - Jxz * Jxz / Jxx
        # the yaw rate damping of the onboard model (Cnr; the pitch one's place in the PitchCondition)
        kdz = 0.0 if getattr(model, "damp", None) is None else float(model.damp[cfg, 2])
        held = dataclasses.replace(c, name=c.name + ", roll held", Iyy=Jzz, k_damp=kdz)
        # roll free: M_beta = Q S CN_a (x_cp - x_cg) / J_eff, K_v = T l / J_zz and Z_beta unchanged; in the
        # PitchCondition's terms CN_a, m and T times k = J_zz / J_eff and the thrust arm over k
        k = Jzz / Jeff
        free = dataclasses.replace(c, name=c.name + ", roll free", Iyy=Jzz, CN_alpha=c.CN_alpha * k, m=c.m * k,
                                   T=c.T * k, l_T=c.l_T / k, k_damp=kdz * k)
        out.append((held, free, Jxz, Jeff))
    return out


def yaw_table(conds, model, gains=None, dt=0.1):
    """Yaw attitude-loop margins at the pitch conditions (``yaw_conditions``): the sideslip relief flies a yaw
    offset commanded to this loop (``gnc.control.attitude.yaw_relief_s``), its target depends on the wind and the
    velocity direction, not on the attitude flown, so the relief adds no sideslip feedback inside the loop."""
    gains = gains or AttitudeGains(K_N=(AttitudeGains().K_N[0], AttitudeGains().K_N[2], AttitudeGains().K_N[2]),
                                   K_P=(AttitudeGains().K_P[0], AttitudeGains().K_P[2], AttitudeGains().K_P[2]),
                                   K_I=(AttitudeGains().K_I[0], AttitudeGains().K_I[2], AttitudeGains().K_I[2]))
    rc = design_rate_filter(dt=dt)
    rows = []
    for held, free, Jxz, Jeff in yaw_conditions(conds, model):
        for c, case in ((held, "roll held"), (free, "roll free")):
            m = margins(loop_transfer(c, gains, rc, dt))
            rows.append({"condition": c.name, "case": case, "t_s": c.t, "mach": c.mach, "Q_kPa": c.Q / 1e3,
                         "J_xz_kg_m2": float(Jxz), "J_eff_kg_m2": float(Jeff), "K_v_1_s2": held.K_v,
                         "M_alpha_1_s2": c.M_alpha, **m})
    return rows


def markdown(rows) -> str:
    ff = any("aero_ff" in r for r in rows)
    dff = any(r.get("damping_ff") for r in rows)
    out = ["| condition | t [s] | Mach | Q [kPa] | K_v [1/s^2] | M_alpha [1/s^2] | GM up [dB] | GM down [dB] | "
           "PM [deg] | crossover [rad/s] | stable |" + (" aero-moment ff | without it: GM up / down [dB], PM [deg] |"
                                                        if ff else "")
           + (" M_q [1/s] | without the damping ff: GM up / down [dB], PM [deg] |" if dff else ""),
           "|---|---|---|---|---|---|---|---|---|---|---|" + ("---|---|" if ff else "") + ("---|---|" if dff else "")]
    for r in rows:
        line = (f"| {r['condition']} | {r['t_s']:.1f} | {r['mach']:.2f} | {r['Q_kPa']:.1f} | {r['K_v_1_s2']:.3f} | "
                f"{r['M_alpha_1_s2']:.3f} | {r['gm_up_db']:.1f} | {r['gm_low_db']:.1f} | {r['pm_deg']:.1f} | "
                f"{r['w_gc_rad_s']:.2f} | {'yes' if r['stable'] else 'NO'} |")
        if ff:
            line += (f" {r['aero_ff']:g} (tau {r['aero_ff_tau_s']:g} s) | {r['gm_up_db_no_ff']:.1f} / "
                     f"{r['gm_low_db_no_ff']:.1f}, {r['pm_deg_no_ff']:.1f} |" if r.get("aero_ff") else " none | |")
        if dff:
            line += (f" {r['M_q_1_s']:.3f} | {r['gm_up_db_no_dff']:.1f} / {r['gm_low_db_no_dff']:.1f}, "
                     f"{r['pm_deg_no_dff']:.1f} |" if r.get("damping_ff") else f" {r['M_q_1_s']:.3f} | |")
        out.append(line)
    return "\n".join(out)


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--out", default="out/atmospheric_margins")
    a = p.parse_args(argv)
    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    conds, ffs, model = flight_conditions(with_model=True)
    rows = table(conds, ffs)
    md = markdown(rows)
    print(md)
    (out / "margins.md").write_text(md + "\n")
    (out / "margins.json").write_text(json.dumps(rows, indent=2, default=float))
    ok = all(r["gm_up_db"] >= 6 and r["gm_low_db"] >= 6 and r["pm_deg"] >= 30 and r["stable"] for r in rows)
    print(f"requirement GM >= 6 dB (both sides), PM >= 30 deg: {'met' if ok else 'NOT met'}; wrote {out}")
    yrows = yaw_table(conds, model)
    ymd = markdown(yrows)
    print("\nyaw loop (the sideslip relief's yaw offset is a command to it):\n" + ymd)
    (out / "yaw_margins.md").write_text(ymd + "\n")
    (out / "yaw_margins.json").write_text(json.dumps(yrows, indent=2, default=float))
    ok = all(r["gm_up_db"] >= 6 and r["gm_low_db"] >= 6 and r["pm_deg"] >= 30 and r["stable"] for r in yrows)
    print(f"yaw: requirement GM >= 6 dB (both sides), PM >= 30 deg: {'met' if ok else 'NOT met'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
