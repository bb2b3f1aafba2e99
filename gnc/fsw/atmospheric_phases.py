"""Flight software of the atmospheric ascent, phases 1-3 (``flightsim.fsw.FlightSoftware``), composed of blocks.

The flight software is the ordered list ``BLOCKS`` below (the reason for each position next to it, as in the
executive of JSBSim); each block is a compiled scalar function of its algorithm's module with its parameters and
state in named records and typed messages between blocks (``gnc.fsw.messages``: navigated state, onboard model, air
data, estimates, guidance command, events). ``gnc.fsw.compiled_frame.frame`` runs the list for every run of the batch
in one compiled call; phases and mode switches are the declared events ``PHASE_EVENTS``.

Any slot can be filled by a user's block with the same signature (``AscentFlightSoftware(blocks={...})``):
a numba ``@njit`` function keeps the whole frame compiled (built in the process, no project file edited); a
plain Python function runs the same frame code as Python (slower, same protocol).

The flight software sees only ``Measurements``. Its prior knowledge is the launch site, the Earth model, the
vehicle data (as an ``OnboardModel``) and the standard atmosphere. After phase 3 the phase-4 slot supplies the
thrust direction: a compiled block in the frame (``blocks={"exo_guidance": f}``), or an ``exo_guidance`` object
in Python (e.g. PEG, ``gnc.fsw.full_ascent.PegPhase4``); without either, the attitude at the end of phase 3 is held.
"""

from __future__ import annotations

import inspect
import math
import types
from dataclasses import dataclass, field
from typing import Protocol

import numpy as np

from flightsim.errors import InputError
from flightsim.fsw import Commands, Measurements

from gnc.fsw import compiled_frame as FK
from gnc.fsw import messages as MSG
from gnc.control.attitude import AttitudeGains, control_params, pitch_trim
from gnc.control.onboard import ONB_STATE, OnboardModel, onboard_params, pack_onboard
from gnc.guidance.atmospheric import (PHASE_DONE, AtmosphericGuidanceConfig, guidance_params, guidance_state)
from gnc.navigation import filters as F
from gnc.navigation.airdata import air_params, air_state
from gnc.navigation.strapdown import LaunchSite, NavEarth, Navigator
from gnc.control.attitude import CTRL_STATE

BLOCKS = (
    ("navigation", "navigation.strapdown.navigate",
     "first: every other block works on the navigated state (position, velocity, attitude, local frame)"),
    ("onboard", "control.onboard.onboard",
     "needs the navigated altitude (atmosphere, thrust); gives mass, thrust and its moment to all after it"),
    ("air_data", "navigation.airdata.air_data",
     "needs the sensed increment (navigation) minus the modelled thrust (onboard), and the previous wind estimate"),
    ("estimators", "navigation.filters.estimate",
     "need air data (alpha, wind), navigation (attitude differences, increments) and the modelled moments"),
    ("phase_logic", "guidance.atmospheric.phase_logic",
     "mode switches on this frame's estimates, before the laws so that a new phase acts in its first frame"),
    ("attitude_program", "guidance.atmospheric.rise_and_kick",
     "phases 1-2 (and the attitude references of 3-4): needs the phase"),
    ("steering", "guidance.atmospheric.steer_with_load_relief",
     "phase 3: needs alpha_hat, Q_hat, the acceleration-direction error; overrides the attitude program's error"),
    ("exo_guidance", "guidance.atmospheric.hold_attitude",
     "phase 4: a thrust direction (or a Python exo_guidance object, e.g. PEG, run before the frame)"),
    ("control", "control.attitude.control",
     "last: needs the guidance command, the rate estimate and the modelled thrust; writes the gimbal commands"),
)
"""The flight software: (slot, default block, why it sits there), in the order the frame runs them."""

PHASE_EVENTS = (
    ("guidance.phase2_kick", 1, 2, "guidance.atmospheric.enter_kick: height above the pad >= h_rise"),
    ("guidance.phase3_steer", 2, 3, "guidance.atmospheric.enter_steer: kick duration T_kick elapsed"),
    ("guidance.phase3_end", 3, 4, "guidance.atmospheric.enter_exo: t >= t_end, or Q_hat past its maximum < q_end"),
)
"""Declared mode switches (event name, from phase, to phase, entry condition), evaluated in this order each
frame by ``guidance.atmospheric.phase_logic``; load relief on/off is reported when the steering block's flag
changes."""

def separation_pretrim(model: OnboardModel, g_fix: int = 0, lead_s: float = 6.0, ramp_s: float = 4.0) -> tuple:
    """``(t_start, ramp_s, g_fix, delta_post)`` for ``AscentFlightSoftware.separation_pretrim`` from the onboard
    schedule: nominal separation = first change of aerodynamic configuration; delta_post = the pitch deflection
    that puts group g_fix's thrust through the centre of mass of what remains (thrust magnitude cancels).

    Arguments: model the OnboardModel; g_fix the group that trims alone after separation; lead_s how long before
    the nominal separation the ramp starts [s]; ramp_s its duration [s].
    """
    i = np.flatnonzero(np.diff(model.cfg) != 0)
    if not i.size:
        return ()
    t_sep = float(model.t_tab[i[0] + 1])
    row, _ = model.mass_at(t_sep + model.dt_tab)
    T = np.zeros((1, model.n_groups))
    T[0, g_fix] = 1.0
    d, _ = pitch_trim(T, model.pos[:, 0] - row[1], model.pos[:, 2] - row[3], model.cant_pitch)
    return (t_sep - lead_s, ramp_s, int(g_fix), float(d[0]))


class ExoGuidance(Protocol):
    """Phase-4 plug-in in Python (e.g. PEG). Once a run has finished phase 3, ``step(t, state)`` returns the
    desired thrust direction ``U_I`` (N,3) unit vectors in ECI and the engine-on commands (N,G) (False =
    cutoff). ``state`` holds the flight software's navigation and estimates: ``r_I``, ``v_I`` (N,3) [m, m/s],
    ``alpha_hat`` [rad], ``q_hat`` [Pa], ``phase`` (N,), ``mass_kg`` (N,) the onboard mass estimate,
    ``dv_frame_I`` (N,3) the frame's sensed increment [m/s]. The attitude loop then turns the trimmed thrust
    axis onto U_I (``phase4_pointing='body'``: the body x axis) and holds the body y axis horizontal (3-2-1 roll
    zero; the heading follows U_I). It runs inside the frame, after the phase logic (``gnc.fsw.compiled_frame``:
    between ``frame_pre`` and ``frame_post``), on this frame's navigation: ``state['t_nav'] = t``.
    ``state['active']`` (N,) marks the runs in phase 4. An object whose ``step`` takes ``(t, nav, est)``
    (``gnc.guidance.peg_frame.PegExoGuidance``) gets ``nav`` with ``r_I``, ``v_I`` and this dict as ``est``."""

    def reset(self, n: int, t0: float) -> None: ...

    def step(self, t: float, state: dict) -> tuple: ...


@dataclass(frozen=True)
class EstimatorConstants:
    """Time constants of the estimators (``gnc.navigation.filters`` explains the choices).

    Fields: tau_rate_s the rate filter's time constant [s]; alpha_omega_n [rad/s], alpha_zeta and alpha_form
    ('plain' or 'type2') of the angle-of-attack filter; tau_accel_dir_s the acceleration-direction low-pass [s];
    tau_wind_s the wind low-pass [s]; q_min_airdata_pa the dynamic pressure [Pa] below which the aerodynamic
    angle of attack is not used; staging_hold_s the air-data hold after an engine discrete changes [s]. Each
    filter is flown as its ZOH discretisation at the frame (ramp lags differ from the continuous values by about
    half a frame: gnc.navigation.filters.ramp_lag_s).
    """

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
    """Atmospheric ascent flight software (phases 1-3; optional phase 4 plug-in), the blocks of ``BLOCKS``.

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
    phase4_pointing: 'thrust' (default): the phase-4 direction is given to the trimmed thrust axis; 'body': to
    the body x axis.
    blocks: {slot: function} user blocks in place of the defaults of ``BLOCKS`` (same signature; see
    ``gnc.fsw.compiled_frame``); block_params (k,) float64 handed to every block as ``up``; block_state_size m: each run
    gets a zeroed float64 row ``ux`` (m,) for the user blocks' state.
    backend: 'numba' (default: the frame compiled, a few microseconds per frame) or 'python' (the same frame
    code run by Python calling the compiled blocks: for debugging; about 1 ms per frame).

    estimators: EstimatorConstants; earth: the onboard gravity model NavEarth; exo_guidance: the phase-4 plug-in
    (ExoGuidance) or None.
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
    blocks: dict = field(default_factory=dict)
    block_params: tuple = ()
    block_state_size: int = 1

    def __post_init__(self):
        e = self.estimators
        if self.attitude_reference not in ("thrust", "body"):
            raise InputError("attitude_reference", self.attitude_reference, "'thrust' or 'body'")
        if self.phase4_pointing not in ("thrust", "body"):
            raise InputError("phase4_pointing", self.phase4_pointing, "'thrust' or 'body'")
        if self.backend not in ("numba", "python"):
            raise InputError("backend", self.backend, "'numba' or 'python'")
        if self.model.n_groups > MSG.G_MAX:
            raise InputError("model.n_groups", self.model.n_groups, f"1..{MSG.G_MAX} engine groups")
        if self.model.n_act > MSG.G_MAX:
            raise InputError("model.n_act", self.model.n_act, f"1..{MSG.G_MAX} actuators (gimbals)")
        self.c_rate = F.design_rate_filter(e.tau_rate_s, self.dt)
        self.c_alpha = F.design_alpha_filter(e.alpha_omega_n, e.alpha_zeta, self.dt, e.alpha_form)
        self.c_dir = F.design_lowpass(e.tau_accel_dir_s, self.dt)
        self.c_wind = F.design_lowpass(e.tau_wind_s, self.dt)
        self.nav = Navigator(self.site, self.earth)
        self.az = self.site.azimuth_rad
        self.tables = pack_onboard(self.model)
        if not self.guidance.rate_damping_model:        # the former law's rate estimator (no aerodynamic damping)
            self.tables = self.tables._replace(a_damp=np.zeros_like(self.tables.a_damp))
        self._P = FK.FswParams(self.nav.params,
                               onboard_params(self.model, self.attitude_reference == "thrust"),
                               air_params(e.q_min_airdata_pa, e.staging_hold_s),
                               F.estimator_params(self.c_rate, self.c_alpha, self.c_dir, self.c_wind, self.az),
                               self._guidance_params(self.guidance),
                               control_params(self.gains, self.az, self.separation_pretrim,
                                              self.phase4_pointing == "thrust",
                                              aero_ff=self.guidance.aero_moment_ff,
                                              aero_ff_tau_s=self.guidance.aero_moment_ff_tau_s,
                                              peg_beta_max=self.guidance.peg_sideslip_max_rad,
                                              peg_beta_q_floor=self.guidance.peg_sideslip_q_floor_pa,
                                              damping_ff=self.guidance.rate_damping_ff,
                                              peg_beta_wind=self.guidance.peg_sideslip_wind))
        self._up = np.ascontiguousarray(np.asarray(self.block_params if len(self.block_params) else (0.0,), float))
        if self.blocks or self.backend == "python":
            self._pre, self._post, self._frame = FK.make_frame(python=self.backend == "python", **self.blocks)
        else:
            self._pre, self._post, self._frame = FK.frame_pre_flat, FK.frame_post_flat, FK.frame_flat
        self._py = isinstance(self._frame, types.FunctionType)      # the frame code runs as Python
        ex = self.exo_guidance
        if ex is not None and not (callable(getattr(ex, "reset", None)) and callable(getattr(ex, "step", None))):
            raise InputError("exo_guidance", type(ex).__name__, "an object with reset(n, t0) and step(t, state)")
        # step(t, state) (ExoGuidance) or step(t, nav, est) (gnc.guidance.peg_frame.PegExoGuidance)
        self._exo_nav_est = ex is not None and len(inspect.signature(ex.step).parameters) == 3

    # -- settings that may change in flight (re-planning) ----------------------------------------------------
    @property
    def qalpha_limit(self) -> float:
        """The Q-alpha limit flown [Pa rad]."""
        return float(self._P.guid["qalpha_limit"][0])

    def set_guidance(self, cfg: AtmosphericGuidanceConfig) -> None:
        """Fly another configuration from the next frame (state kept: phase, filters, integrators)."""
        self.guidance = cfg
        self._P.guid[:] = self._guidance_params(cfg)

    def _guidance_params(self, cfg: AtmosphericGuidanceConfig) -> np.ndarray:
        """The guidance record of cfg with the ramp lag of this flight software's angle-of-attack filter
        (``GUID_PARAMS.alpha_lag``, taken back from the estimate by the alpha shapes' steering)."""
        p = guidance_params(cfg)
        p["alpha_lag"] = F.ramp_lag_s(self.c_alpha)
        return p

    def set_run_qalpha_limit(self, run: int, qa: float) -> None:
        """Fly the Q-alpha limit qa [Pa rad] in run ``run`` only from the next frame (an in-flight re-plan of one
        run of a batch; ``GUID_STATE.qa_run``)."""
        self._S.guid["qa_run"][run] = float(qa)

    def run_qalpha_limit(self, run: int) -> float:
        """The Q-alpha limit run ``run`` flies [Pa rad] (its own after a re-plan, else the configuration's)."""
        q = float(self._S.guid["qa_run"][run])
        return q if q > 0 else self.qalpha_limit

    def navigated_state(self) -> tuple:
        """(r_I, v_I) (N,3) views of the navigation state [m, m/s]."""
        return self._S.nav["r"], self._S.nav["v"]

    # -- protocol -------------------------------------------------------------------------------
    def reset(self, n: int, t0: float) -> None:
        self.n, self.t0 = n, t0
        nav_s = self.nav.initial_state(n, t0)
        est_s = np.zeros(n, F.EST_STATE)
        S = FK.FswState(nav_s, np.zeros(n, ONB_STATE), air_state(n), est_s, guidance_state(n),
                        np.zeros(n, CTRL_STATE))
        M = FK.FswMessages(np.zeros(n, MSG.NAV), np.zeros(n, MSG.ONBOARD), np.zeros(n, MSG.AIR), np.zeros(n, MSG.EST),
                           np.zeros(n, MSG.CMD), np.zeros(n, MSG.EVENTS))
        if self._py:                        # attribute access to the fields in Python
            S = FK.FswState(*(a.view(np.recarray) for a in S))
            M = FK.FswMessages(*(a.view(np.recarray) for a in M))
            self._P = FK.FswParams(*(a.view(np.recarray) for a in self._P))
        self._S, self._M = S, M
        self._flat = (*self._P, *S, *M, self.tables)       # the frame's records flat (faster dispatch)
        G = self.model.n_groups
        self._delta = np.zeros((n, self.model.n_act, 2))      # gimbal commands per actuator
        self._tele = np.full((n, len(FK.TELE)), np.nan)
        self._uext = np.zeros((n, 3))
        self._ext = np.zeros(n, bool)
        self._ux = np.zeros((n, max(1, int(self.block_state_size))))
        self.tele = {k: self._tele[:, j] for j, k in enumerate(FK.TELE)}
        self.first = True
        self._on_all = np.ones((n, G), bool)
        self.phase = S.guid["phase"]           # view, for callers that inspect the phase
        self._ph_max = 1.0
        self._is_accel = self.guidance.shape == "accel"
        self._mass_col = np.ascontiguousarray(self.model.mass[:, 0])
        # the state handed to a Python phase-4 block: views of the messages (no copies per frame)
        self._exo_state = {"r_I": M.nav["r_I"], "v_I": M.nav["v_I"], "alpha_hat": M.est["alpha_hat"],
                           "q_hat": M.est["q_hat"], "phase": S.guid["phase"], "mass_kg": M.onb["m"]}
        self._exo_nav = types.SimpleNamespace(r_I=M.nav["r_I"], v_I=M.nav["v_I"])
        if self.exo_guidance is not None:
            self.exo_guidance.reset(n, t0)

    def telemetry(self) -> dict:
        return self.tele

    def compiled_executive(self, sensors):
        """The compiled frame loop of this flight software with these sensors (``gnc.fsw.compiled_executive.CompiledLoop``),
        or None where it flies in the Python executive (user blocks, a phase-4 object, the Python backend)."""
        from gnc.fsw.compiled_executive import CompiledLoop
        return CompiledLoop.for_flight_software(self, None, sensors)

    def messages(self) -> "FK.FswMessages":
        """The messages of the latest frame ((N,) records: nav, onb, air, est, cmd, ev)."""
        return self._M

    def step(self, t: float, meas: Measurements) -> Commands:
        if meas.delta_actual.shape[1:] != self._delta.shape[1:]:      # the compiled blocks index it unchecked
            raise InputError("measurements.delta_actual.shape", meas.delta_actual.shape,
                             f"(N, {self._delta.shape[1]}, 2): one row per actuator (gimbal) of the onboard model")
        gc = self.guidance
        flag = self._is_accel or self._ph_max >= PHASE_DONE
        pe = gc.accel_profile(t - self.t0) if (flag and gc.accel_profile is not None) else 0.0
        cmd_on = self._on_all
        S, M = self._S, self._M
        ts = t - self.t0
        if self.exo_guidance is None:
            n_ev, self._ph_max = self._frame(t, ts, meas.dt_frame, self.first, flag, pe, meas.q_BI, meas.dv_sensed_I,
                                             meas.delta_actual, meas.engine_on, self._ext, self._uext, *self._flat,
                                             self._up, self._ux, self._delta, self._tele)
        else:
            # a phase-4 block in Python runs between the two halves of the frame, on this frame's navigation
            self._ph_max = self._pre(t, ts, meas.dt_frame, self.first, flag, pe, meas.q_BI, meas.dv_sensed_I,
                                     meas.delta_actual, meas.engine_on, *self._flat, self._up, self._ux, self._delta)
            if self._ph_max >= PHASE_DONE:
                est = self._exo_state          # views of the messages, filled by frame_pre
                done = est["phase"] == PHASE_DONE
                est["active"] = done
                est["dv_frame_I"] = meas.dv_sensed_I
                est["t_nav"] = t
                if self._exo_nav_est:
                    U_I, cmd_on4 = self.exo_guidance.step(t, self._exo_nav, est)
                else:
                    U_I, cmd_on4 = self.exo_guidance.step(t, est)
                self._uext[:] = U_I
                self._ext[:] = done
                cmd_on = np.where(done[:, None], np.asarray(cmd_on4, bool), True)
            n_ev = self._post(t, ts, meas.dt_frame, self._ext, self._uext, *self._flat, self._up, self._ux,
                              self._delta, self._tele)
        self.first = False
        cmd = M.cmd
        if self.blocks.get("exo_guidance") is not None and self._ph_max >= PHASE_DONE:
            return self._compiled_exo_commands(t, cmd, cmd_on, n_ev)
        return Commands(self._delta, cmd_on, self._events() if n_ev else [])

    def _compiled_exo_commands(self, t, cmd, cmd_on, n_ev):
        """Commands of a compiled phase-4 block: engine on/off, precise cutoff time and stop from its message."""
        ph4 = cmd["phase"] == PHASE_DONE
        on = np.where((ph4 & ~cmd["engine_on"])[:, None], False, cmd_on)
        tc = np.where(ph4, cmd["cutoff_time"], np.nan)
        stop = ph4 & cmd["stop"]
        return Commands(self._delta, on, self._events() if n_ev else [], stop=stop if stop.any() else None,
                        cutoff_time_s=tc[:, None] if np.isfinite(tc).any() else None)

    def _events(self):
        ev, tl = self._M.ev, self.tele
        out = []
        for i in np.flatnonzero(ev["kick"]):
            out.append((int(i), "guidance.phase2_kick", f"h = {tl['h_rise_m'][i]:.1f} m"))
        for i in np.flatnonzero(ev["steer"]):
            th = tl["theta_hat_rad"][i] - tl["eps_thrust_rad"][i]
            out.append((int(i), "guidance.phase3_steer", f"theta = {math.degrees(th):.2f} deg"))
        for i in np.flatnonzero(ev["exo"]):
            out.append((int(i), "guidance.phase3_end", f"Q_hat = {tl['q_hat_Pa'][i]:.0f} Pa"))
        onb = self._M.onb
        for i in np.flatnonzero(onb["sep_event"]):
            out.append((int(i), "onboard.separation_detected", f"t_sep = {onb['t_sep'][i]:.2f} s (sensed acceleration)"))
        for i in np.flatnonzero(ev["load_relief"]):
            on = tl["load_relief"][i] > 0.5
            out.append((int(i), "guidance.load_relief_on" if on else "guidance.load_relief_off",
                        f"Q_hat = {tl['q_hat_Pa'][i]:.0f} Pa, alpha_lim = {math.degrees(tl['alpha_lim_rad'][i]):.2f} deg"))
        return out
