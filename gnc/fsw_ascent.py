"""Flight software of the atmospheric ascent, phases 1-3 (``flightsim.fsw.FlightSoftware``).

Order of evaluation in one 0.1 s frame (each step needs the ones before it):

1. navigation: attitude, sensed velocity increments -> inertial r, v (gravity model), local NED frame, Earth-relative
   velocity, body rotation over the frame (``gnc.navigation.strapdown``);
2. onboard model: scheduled mass properties, ambient pressure/density at the estimated altitude, thrust per group
   from the engine-running discretes (``gnc.control.onboard``);
3. aerodynamic force = sensed specific force * mass - modelled thrust (measured nozzle deflections);
4. air data: aerodynamic alpha, wind-corrected dynamic pressure and Mach, horizontal wind (``airdata``);
5. estimators: angle of attack (second-order complementary), wind (first-order low-pass), angular rate
   (first-order complementary on attitude differences and predicted angular acceleration), acceleration direction
   (first-order low-pass of the unit vector of the velocity increments, not of its angles: the yaw angle is
   undefined near the vertical; ``filters.direction_filter_step``) (``filters``);
6. guidance: phase logic, kick, steering with Q-alpha load relief (``gnc.guidance.atmospheric``);
7. control: PI attitude loop, rate loop scheduled on K_v, trim, allocation, anti-windup (``gnc.control``).

The flight software sees only ``Measurements``. Its prior knowledge is the launch site, the Earth model, the
vehicle data (as an ``OnboardModel``) and the standard atmosphere. After phase 3 an optional ``exo_guidance``
plug-in (phase 4, e.g. PEG) supplies the desired thrust direction; without one, the attitude at the end of phase 3
is held.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Protocol

import numpy as np

from flightsim.fsw import Commands, Measurements

from .control.attitude import AttitudeController, AttitudeGains, pitch_trim
from .control.onboard import OnboardModel, actuator_frame_average
from .guidance.atmospheric import (PHASE_DONE, PHASE_STEER, AtmosphericGuidance, AtmosphericGuidanceConfig,
                                   GuidanceInputs)
from .navigation import filters as F
from .navigation.airdata import air_data_solve, alpha_attitude
from .navigation.strapdown import LaunchSite, NavEarth, Navigator, dcm_from_euler321, rotation_vector_between


def separation_pretrim(model: OnboardModel, g_fix: int = 0, lead_s: float = 6.0, ramp_s: float = 4.0) -> tuple:
    """``(t_start, ramp_s, g_fix, delta_post)`` for ``AscentFlightSoftware.separation_pretrim`` from the onboard
    schedule: nominal separation = first change of aerodynamic configuration; delta_post = the pitch deflection
    that puts group g_fix's thrust through the centre of mass of what remains (thrust magnitude cancels)."""
    i = np.flatnonzero(np.diff(model.cfg) != 0)
    if not i.size:
        return ()
    t_sep = float(model.t_tab[i[0] + 1])
    row, _ = model.mass_at(t_sep + model.dt_tab)
    T = np.zeros((1, model.n_groups))
    T[0, g_fix] = 1.0
    d, _ = pitch_trim(T, model.pos[:, 0] - row[1], model.pos[:, 2] - row[3], model.cant_pitch)
    return (t_sep - lead_s, ramp_s, int(g_fix), float(d[0]))


def phase4_attitude(U_N: np.ndarray, eps_T: np.ndarray, C_BN: np.ndarray) -> np.ndarray:
    """Commanded C_BN (N,3,3) for a desired thrust direction U_N (NED unit vectors): the trimmed thrust axis
    (eps_T [rad] from x_B towards +z_B) on U, the body y axis horizontal (``unit(down x U)``; the current y axis
    if U is vertical)."""
    a1 = U_N / np.linalg.norm(U_N, axis=1, keepdims=True)
    a2 = np.stack([-a1[:, 1], a1[:, 0], np.zeros(a1.shape[0])], axis=1)
    nb = np.linalg.norm(a2, axis=1, keepdims=True)
    a2 = np.where(nb > 1e-9, a2 / np.where(nb > 1e-9, nb, 1.0), C_BN[:, 1, :])
    a3 = np.cross(a1, a2)
    c, s = np.cos(eps_T)[:, None], np.sin(eps_T)[:, None]
    return np.stack([c * a1 - s * a3, a2, s * a1 + c * a3], axis=1)


class ExoGuidance(Protocol):
    """Phase-4 plug-in (e.g. PEG). Once a run has finished phase 3, ``step(t, state)`` returns the desired thrust
    direction ``U_I`` (N,3) unit vectors in ECI and the engine-on commands (N,G) (False = cutoff). ``state`` holds
    the flight software's navigation: ``r_I``, ``v_I`` (N,3) [m, m/s], ``alpha_hat`` [rad], ``q_hat`` [Pa],
    ``phase`` (N,). The attitude loop then turns the trimmed thrust axis onto U_I (pitch and yaw; with
    ``attitude_reference='body'`` the body x axis) and holds the body y axis horizontal (3-2-1 roll zero; the
    heading follows U_I, which for an inertial direction differs from the launch azimuth).
    With the numba backend the state is that of the previous frame (0.1 s latency)."""

    def reset(self, n: int, t0: float) -> None: ...

    def step(self, t: float, state: dict) -> tuple: ...


@dataclass(frozen=True)
class EstimatorConstants:
    """Time constants of the estimators (``gnc.navigation.filters`` explains the choices)."""

    tau_rate_s: float = F.TAU_RATE_S
    alpha_omega_n: float = F.ALPHA_OMEGA_N
    alpha_zeta: float = F.ALPHA_ZETA
    alpha_form: str = "plain"
    tau_accel_dir_s: float = F.TAU_ACCEL_DIR_S
    tau_wind_s: float = 0.5
    q_min_airdata_pa: float = 500.0
    staging_hold_s: float = 1.0


@dataclass
class AscentFlightSoftware:
    """Atmospheric ascent flight software (phases 1-3; optional phase 4 plug-in).

    model: ``OnboardModel`` (``OnboardModel.from_vehicle(vehicle)``); site: ``LaunchSite`` (its azimuth is the
    launch azimuth); guidance: ``AtmosphericGuidanceConfig``; gains: ``AttitudeGains``; dt: frame [s].
    attitude_reference: 'thrust' (default): the pitch attitude that phases 1-2 command (90 deg in the vertical
    rise, then the kick) is that of the trimmed thrust resultant, ``theta_body - eps_T`` with eps_T the angle of
    the resultant towards +z_B (about 5 deg for the A.L.S.: cant plus trim, so that it passes through the centre
    of mass). Commanding the body axis vertical would tilt the thrust by eps_T and the vehicle would drift
    downrange during the 'vertical' rise. 'body': the body x axis itself.
    separation_pretrim: () or ``(t_start_s, ramp_s, g_fix, delta_post_rad)`` (see ``separation_pretrim``): from
    t_start the pitch gimbal of group g_fix (the core) is ramped over ramp_s to the trim it will need alone after
    the booster leaves, the other groups balancing the moment, so that separation does not start with a gimbal
    slew of ~9 deg against the full core thrust.
    phase4_pointing: 'thrust' (default): the plug-in's direction is given to the trimmed thrust axis; 'body': to
    the body x axis (the behaviour before 2026-12-12 20:00, the thrust then points eps_T ~5.5 deg off).
    backend: 'numba' (default; ``gnc.fsw_kernel``, a few microseconds per frame) or 'numpy' (the reference
    composition of the pure functions, about 1 ms per frame); both give the same commands (tested).
    """

    model: OnboardModel
    site: LaunchSite
    guidance: AtmosphericGuidanceConfig = field(default_factory=AtmosphericGuidanceConfig)
    gains: AttitudeGains = field(default_factory=AttitudeGains)
    estimators: EstimatorConstants = field(default_factory=EstimatorConstants)
    earth: NavEarth = field(default_factory=NavEarth)
    dt: float = 0.1
    exo_guidance: ExoGuidance | None = None
    attitude_reference: str = "thrust"
    backend: str = "numba"
    separation_pretrim: tuple = ()
    phase4_pointing: str = "thrust"

    def __post_init__(self):
        e = self.estimators
        self.c_rate = F.design_rate_filter(e.tau_rate_s, self.dt)
        self.c_alpha = F.design_alpha_filter(e.alpha_omega_n, e.alpha_zeta, self.dt, e.alpha_form)
        self.c_dir = F.design_lowpass(e.tau_accel_dir_s, self.dt)
        self.c_wind = F.design_lowpass(e.tau_wind_s, self.dt)
        self.nav = Navigator(self.site, self.earth)
        self.guid = AtmosphericGuidance(self.guidance)
        self.ctrl = AttitudeController(self.gains, self.dt)
        self.az = self.site.azimuth_rad
        from flightsim.errors import InputError
        if self.attitude_reference not in ("thrust", "body"):
            raise InputError("attitude_reference", self.attitude_reference, "'thrust' or 'body'")
        if self.phase4_pointing not in ("thrust", "body"):
            raise InputError("phase4_pointing", self.phase4_pointing, "'thrust' or 'body'")
        if self.backend not in ("numba", "numpy"):
            raise InputError("backend", self.backend, "'numba' or 'numpy'")
        if self.backend == "numba":
            self._pack()

    # -- protocol -------------------------------------------------------------------------------
    def reset(self, n: int, t0: float) -> None:
        self.n, self.t0 = n, t0
        if self.backend == "numba":
            self._reset_numba(n, t0)
            if self.exo_guidance is not None:
                self.exo_guidance.reset(n, t0)
            return
        self.nav.reset(n, t0)
        self.guid.reset(n, t0)
        self.ctrl.reset(n)
        self.first = True
        self.x_rate = np.zeros((n, 3))
        self.x_alpha = F.alpha_filter_init(self.c_alpha, np.zeros(n))
        self.wind = np.zeros((n, 3))
        self.dir_pitch = np.full(n, math.pi / 2)
        self.dir_u = np.zeros((n, 3))
        self.dir_init = False
        self.delta_cmd = np.zeros((n, self.model.n_groups, 2))
        self.on_prev = None
        self.t_stage = np.full(n, -np.inf)
        self.tele = {}
        if self.exo_guidance is not None:
            self.exo_guidance.reset(n, t0)

    def telemetry(self) -> dict:
        return self.tele

    def step(self, t: float, meas: Measurements) -> Commands:
        if self.backend == "numba":
            return self._step_numba(t, meas)
        n, md, dt = self.n, self.model, meas.dt_frame
        on = meas.engine_on
        # 1. navigation (no propagation on the first call: no increment has been measured yet)
        nav = self.nav.step(t, meas.q_BI, meas.dv_sensed_I, 0.0 if self.first else dt)
        # 2. onboard model
        row, cfg = md.mass_at(t - self.t0)
        m, cx, cy, cz = row[0], row[1], row[2], row[3]
        J = row[4:7]
        atm = md.atmosphere_at(nav.alt_m)
        T = md.thrust(atm[:, 0], on)                                      # (N,G)
        # 3. thrust and aerodynamic force in body axes
        # deflections averaged over the frame (actuator lag model between the measured start and end values):
        # at low Q the thrust normal component of a 1 deg deflection is several times the aerodynamic normal
        # force, so the end-of-frame value would corrupt the aerodynamic estimate after every command change
        d_end = meas.delta_actual
        if self.first:
            d_av = d_end
        else:
            d_av = actuator_frame_average(self.delta_prev, self.delta_cmd, d_end, md.tau_act[None, :, None],
                                          md.rate_act[None, :, None], dt)
        self.delta_prev = d_end.copy()
        ep = md.cant_pitch[None, :] + d_av[..., 0]
        ey = md.cant_yaw[None, :] + d_av[..., 1]
        cey = np.cos(ey)
        Fg = np.stack([T * np.cos(ep) * cey, T * np.sin(ey), T * np.sin(ep) * cey], axis=-1)   # (N,G,3)
        arm = md.pos[None, :, :] - np.array([cx, cy, cz])[None, None, :]
        M_thr = np.sum(np.cross(arm, Fg), axis=1)
        # sensed increment in body axes at the middle of the frame: the vehicle turned by dphi over the frame,
        # and the end-of-frame attitude would rotate the (body-fixed) thrust by dphi/2 into the normal force
        u = np.einsum("nij,nj->ni", nav.C_BI, meas.dv_sensed_I)
        f_B = (u + 0.5 * np.cross(nav.dphi_B, u)) / dt if not self.first else np.zeros((n, 3))
        F_aero = m * f_B - np.sum(Fg, axis=1)
        if self.first:
            F_aero[:] = 0.0
        # 4. air data
        alpha_att, V_E = alpha_attitude(nav.v_rel_N, nav.C_BN)
        # staging hold: air data ignored for staging_hold_s after any engine-running discrete changes
        changed = np.any(on != self.on_prev, axis=1) if self.on_prev is not None else np.zeros(n, bool)
        self.t_stage = np.where(changed, t, self.t_stage)
        self.on_prev = np.array(on, bool)
        hold = (t - self.t_stage) < self.estimators.staging_hold_s
        ad = air_data_solve(md, cfg, F_aero, nav.C_BN, nav.v_rel_N, atm[:, 1], atm[:, 2], self.wind,
                            q_min_pa=self.estimators.q_min_airdata_pa, hold=hold)
        w = ad["weight"]
        alpha_in = w * ad["alpha_aero"] + (1.0 - w) * alpha_att
        # 5. estimators
        self.x_alpha, alpha_hat = F.alpha_filter_step(self.c_alpha, self.x_alpha, alpha_in, alpha_att)
        self.wind = F.lowpass_step(self.c_wind, self.wind, ad["wind_N"])
        vr = nav.v_rel_N - self.wind
        q_hat = 0.5 * atm[:, 1] * np.sum(vr * vr, axis=1)
        # aerodynamic moment of the estimated normal force at the centre of pressure
        xcp = md.xcp_at(cfg, ad["mach"], alpha_in)
        M_aero = np.stack([-cy * F_aero[:, 2] + cz * F_aero[:, 1],
                           -cz * F_aero[:, 0] - (xcp - cx) * F_aero[:, 2],
                           (xcp - cx) * F_aero[:, 1] + cy * F_aero[:, 0]], axis=1)
        wdot_pred = (M_thr + M_aero) / J
        w_diff = nav.dphi_B / dt
        if self.first:
            w_diff = np.zeros((n, 3))
            wdot_pred = np.zeros((n, 3))
        self.x_rate, w_hat = F.rate_filter_step(self.c_rate, self.x_rate, w_diff, wdot_pred)
        # acceleration direction: low-pass of the unit vector of the velocity increments (NED), its elevation in
        # the launch plane for the stored profile (``filters.direction_filter_step`` explains why not the angles)
        if not self.first:
            if not self.dir_init:
                dvn = np.linalg.norm(nav.dv_N, axis=1)
                self.dir_u = nav.dv_N / np.where(dvn > 0, dvn, 1.0)[:, None]
                self.dir_init = True
            else:
                self.dir_u = F.direction_filter_step(self.c_dir, self.dir_u, nav.dv_N)
            self.dir_pitch = F.launch_plane_elevation(self.dir_u, self.az)
        e_acc = np.zeros(n)
        if self.guidance.shape == "accel" or self.guid.phase.max() >= PHASE_DONE:
            un = np.linalg.norm(self.dir_u, axis=1)
            U_A = np.where((un > 0)[:, None], self.dir_u / np.where(un > 0, un, 1.0)[:, None],
                           F.unit_from_angles(np.full(n, math.pi / 2), np.full(n, self.az)))
            prof = self.guidance.accel_profile
            pe = prof(t - self.t0) if prof is not None else 0.0
            U_E = F.unit_from_angles(np.full(n, pe), np.full(n, self.az))
            _, e_vec_N = F.accel_direction_error(U_A, U_E)
            e_acc = np.einsum("nij,nj->ni", nav.C_BN, e_vec_N)[:, 1]
        # 6. guidance (on the attitude of the trimmed thrust axis, see attitude_reference)
        dx = arm[0, :, 0]
        dz = arm[0, :, 2]
        if self.attitude_reference == "thrust":
            d_tr, _ = pitch_trim(T, dx, dz, md.cant_pitch)
            ept = md.cant_pitch[None, :] + d_tr[:, None]
            eps_T = np.arctan2(np.sum(T * np.sin(ept), axis=1), np.maximum(np.sum(T * np.cos(ept), axis=1), 1.0))
        else:
            eps_T = np.zeros(n)
        theta_T = nav.theta - eps_T
        gamma = np.arctan2(-nav.v_rel_N[:, 2], nav.v_rel_N[:, 0] * math.cos(self.az) + nav.v_rel_N[:, 1] * math.sin(self.az))
        g = self.guid.step(GuidanceInputs(t - self.t0, nav.h_rise_m, theta_T, alpha_hat, q_hat, e_acc, gamma))
        # 7. control: roll and yaw errors against (azimuth, theta_cmd, roll 0); pitch error from guidance
        C_cmd = dcm_from_euler321(np.full(n, self.az), g.theta_cmd + eps_T, np.zeros(n))
        e_B = rotation_vector_between(nav.C_BN, C_cmd)
        e_B[:, 1] = g.e_pitch
        w_ff = np.zeros((n, 3))
        w_ff[:, 1] = g.w_ff
        cmd_on = np.ones_like(on, bool)
        events = list(g.events)
        if self.exo_guidance is not None and np.any(g.phase == PHASE_DONE):
            U_I, cmd_on4 = self.exo_guidance.step(t, {"r_I": nav.r_I, "v_I": nav.v_I, "alpha_hat": alpha_hat,
                                                      "q_hat": q_hat, "phase": g.phase})
            U_N = np.einsum("nij,nj->ni", nav.C_NI, np.asarray(U_I, float))
            eps4 = eps_T if self.phase4_pointing == "thrust" else np.zeros(n)
            e4 = rotation_vector_between(nav.C_BN, phase4_attitude(U_N, eps4, nav.C_BN))
            done = g.phase == PHASE_DONE
            e_B = np.where(done[:, None], e4, e_B)
            cmd_on = np.where(done[:, None], cmd_on4, cmd_on)
        pre = None
        if self.separation_pretrim:
            t_pt, ramp, gf, dpost = self.separation_pretrim
            ts = t - self.t0
            others = np.delete(T, gf, axis=1)
            act = (ts >= t_pt) & np.any(others > 0, axis=1)
            d_now, _ = pitch_trim(T, dx, dz, md.cant_pitch)
            frac = min(max((ts - t_pt) / ramp, 0.0), 1.0)
            pre = (gf, d_now + frac * (dpost - d_now), act)
        delta, info = self.ctrl.step(e_B, w_ff, w_hat, J, T, dx, dz, md.cant_pitch, md.limit, pre)
        self.delta_cmd = delta
        self.first = False
        qa = q_hat * np.abs(alpha_hat)
        self.tele = {"phase": g.phase.astype(float), "alpha_hat_rad": alpha_hat, "alpha_aero_rad": alpha_in,
                     "alpha_att_rad": alpha_att, "q_hat_Pa": q_hat, "qalpha_hat_Pa_rad": qa,
                     "alpha_lim_rad": g.alpha_lim, "load_relief": g.load_relief.astype(float),
                     "mach_hat": ad["mach"], "wind_hat_N_m_s": self.wind[:, 0], "wind_hat_E_m_s": self.wind[:, 1],
                     "theta_hat_rad": nav.theta, "eps_thrust_rad": eps_T, "theta_cmd_rad": g.theta_cmd, "e_pitch_rad": g.e_pitch,
                     "w_hat_y_rad_s": w_hat[:, 1], "accdir_pitch_hat_rad": self.dir_pitch,
                     "e_accdir_rad": e_acc, "delta_trim_rad": info["delta_trim"],
                     "sat_pitch": info["sat_pitch"].astype(float), "h_rise_m": nav.h_rise_m,
                     "alt_hat_m": nav.alt_m, "airdata_weight": w}
        return Commands(delta, cmd_on, events)

    # -- compiled backend ---------------------------------------------------------------------------
    def _pack(self):
        from . import fsw_kernel as FK

        md, e, gc, cr, ca = self.model, self.earth, self.guidance, self.c_rate, self.c_alpha
        est, gn = self.estimators, self.gains
        P = np.zeros(FK.NP)
        vals = dict(a=e.a, e2=e.e2, f=e.f, mu=e.mu, j2=e.j2, omega=e.omega, caz=math.cos(self.az),
                    saz=math.sin(self.az), az=self.az, alt0=0.0, dt_tab=md.dt_tab, h_top=md.h_tab[-1], dh=md.dh_tab,
                    v_min=30.0, q_min=est.q_min_airdata_pa, ud_min=0.2, wind_max=120.0, n_iter=2,
                    r_a=cr.a, r_b1=cr.b1, r_b2=cr.b2, a11=ca.a11, a12=ca.a12, a21=ca.a21, a22=ca.a22, ab1=ca.b1,
                    ab2=ca.b2, ac1=ca.c1, ac2=ca.c2, ad=ca.d, d_a=self.c_dir.a, d_b=self.c_dir.b,
                    w_a=self.c_wind.a, w_b=self.c_wind.b, h_rise=gc.h_rise_m, th0=gc.theta_0, thf=gc.theta_f,
                    T_kick=gc.T_kick, shape=FK.SHAPES[gc.shape], alpha1=gc.alpha_1, alpha2=gc.alpha_2,
                    qa_lim=gc.qalpha_limit, alpha_max=gc.alpha_max, t_end=gc.t_end_s, q_end=gc.q_end_pa,
                    thrust_ref=1.0 if self.attitude_reference == "thrust" else 0.0, acc_gain=gc.accel_gain,
                    stage_hold=est.staging_hold_s, ff_tau=gc.alim_rate_tau_s, p4_thrust=1.0 if self.phase4_pointing == "thrust" else 0.0,
                    sep_t0=gc.sep_window_s[0] if gc.sep_window_s else math.inf,
                    sep_t1=gc.sep_window_s[1] if gc.sep_window_s else -math.inf, alpha_sep=gc.alpha_sep,
                    pt_t0=self.separation_pretrim[0] if self.separation_pretrim else math.inf,
                    pt_ramp=self.separation_pretrim[1] if self.separation_pretrim else 1.0,
                    pt_g=self.separation_pretrim[2] if self.separation_pretrim else 0,
                    pt_dpost=self.separation_pretrim[3] if self.separation_pretrim else 0.0)
        for i, nm in enumerate(("Kn", "Kp", "Ki", "wm")):
            src = (gn.K_N, gn.K_P, gn.K_I, gn.w_max)[i]
            for ax in range(3):
                vals[f"{nm}{ax}"] = src[ax]
        for k, v in vals.items():
            P[FK.IP[k]] = v
        self._P = P
        C = len(md.aero)
        nMx = max(a[1].size for a in md.aero)
        nAx = max(a[2].size for a in md.aero)
        self._am = np.zeros((C, nMx))
        self._aa = np.zeros((C, nAx))
        self._acn = np.zeros((C, nMx, nAx))
        self._ax1 = np.zeros((C, nMx, nAx))
        self._an = np.zeros((C, 2), np.int64)
        self._aS = np.zeros(C)
        for c, (S, M, A, CN, XCP) in enumerate(md.aero):
            self._am[c, :M.size] = M
            self._aa[c, :A.size] = A
            self._acn[c, :M.size, :A.size] = CN
            self._ax1[c, :M.size, :A.size] = XCP
            self._an[c] = (M.size, A.size)
            self._aS[c] = S
        self._groups = np.column_stack([md.pos, md.cant_pitch, md.cant_yaw, md.limit, md.tau_act, md.rate_act])
        self._thr = np.column_stack([md.Tvac, md.Aexit])
        self._cfg = md.cfg.astype(np.int64)
        self._FK = FK     # the per-frame step needs it (a function-level import costs microseconds per frame)

    def _reset_numba(self, n, t0):
        from . import fsw_kernel as FK

        self.nav.reset(n, t0)
        S = np.zeros((n, FK.NS))
        S[:, 0:3] = self.nav.r
        S[:, 3:6] = self.nav.v
        S[:, FK.IS["dir_n"]] = np.inf
        S[:, FK.IS["phase"]] = 1.0
        S[:, FK.IS["t_kick0"]] = np.nan
        S[:, FK.IS["theta_hold"]] = np.nan
        S[:, FK.IS["gam_prev"]] = np.nan
        S[:, FK.IS["t_prev"]] = np.nan
        S[:, FK.IS["on_mask"]] = -1.0
        S[:, FK.IS["t_stage"]] = -np.inf
        self._P[FK.IP["alt0"]] = float(self.nav.alt0[0])
        self._S = S
        G = self.model.n_groups
        self._delta = np.zeros((n, G, 2))
        self._dprev = np.zeros((n, G, 2))
        self._tele = np.full((n, len(FK.TELE)), np.nan)
        self._eio = np.zeros((n, 3))
        self._ovr = np.zeros(n, bool)
        self._ev = np.zeros((n, 4), np.int64)
        self.tele = {k: self._tele[:, j] for j, k in enumerate(FK.TELE)}
        self.first = True
        self._on_all = np.ones((n, G), bool)
        self.guid.phase = S[:, FK.IS["phase"]]   # view, for callers that inspect the phase
        self._ph_max = 1.0
        self._is_accel = self.guidance.shape == "accel"

    def _step_numba(self, t, meas):
        FK = self._FK

        gc = self.guidance
        ip = FK.IS["phase"]
        flag = self._is_accel or self._ph_max >= PHASE_DONE
        pe = gc.accel_profile(t - self.t0) if (flag and gc.accel_profile is not None) else 0.0
        cmd_on = self._on_all
        if self.exo_guidance is not None and self._ph_max >= PHASE_DONE:
            # phase 4: the plug-in sees the navigation state of the previous frame (one frame of latency)
            done = self._S[:, ip] == PHASE_DONE
            U_I, cmd_on4 = self.exo_guidance.step(t, {"r_I": self._S[:, 0:3], "v_I": self._S[:, 3:6],
                                                      "alpha_hat": self.tele["alpha_hat_rad"],
                                                      "q_hat": self.tele["q_hat_Pa"], "phase": self._S[:, ip]})
            FK.inertial_to_body(meas.q_BI, np.asarray(U_I, float), self._eio)     # C(q_BI) U_I
            self._ovr[:] = done
            cmd_on = np.where(done[:, None], np.asarray(cmd_on4, bool), True)
        n_ev, self._ph_max = FK.frame(t, self.t0, meas.dt_frame, self.first, flag, pe, self._ovr, meas.q_BI,
                                      meas.dv_sensed_I, meas.delta_actual, meas.engine_on, self._P, self.model.mass,
                                      self._cfg, self._groups, self._thr, self.model.atm, self._am, self._aa,
                                      self._acn, self._ax1, self._an, self._aS, self._S, self._delta, self._tele,
                                      self._eio, self._ev, self._dprev)
        self.first = False
        return Commands(self._delta, cmd_on, self._events() if n_ev else [])

    def _events(self):
        ev, tl = self._ev, self.tele
        out = []
        for i in np.flatnonzero(ev[:, 0]):
            out.append((int(i), "guidance.phase2_kick", f"h = {tl['h_rise_m'][i]:.1f} m"))
        for i in np.flatnonzero(ev[:, 1]):
            th = tl["theta_hat_rad"][i] - tl["eps_thrust_rad"][i]
            out.append((int(i), "guidance.phase3_steer", f"theta = {math.degrees(th):.2f} deg"))
        for i in np.flatnonzero(ev[:, 2]):
            out.append((int(i), "guidance.phase3_end", f"Q_hat = {tl['q_hat_Pa'][i]:.0f} Pa"))
        for i in np.flatnonzero(ev[:, 3]):
            on = tl["load_relief"][i] > 0.5
            out.append((int(i), "guidance.load_relief_on" if on else "guidance.load_relief_off",
                        f"Q_hat = {tl['q_hat_Pa'][i]:.0f} Pa, alpha_lim = {math.degrees(tl['alpha_lim_rad'][i]):.2f} deg"))
        return out
