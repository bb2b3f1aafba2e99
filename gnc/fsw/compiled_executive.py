"""The compiled executive: the frames of a closed-loop flight in one compiled loop (issue 16).

``flightsim.sim.Simulation.run`` hands its frame loop to the object a flight software's
``compiled_executive(sensors)`` returns (``CompiledLoop``). For every frame of the batch the compiled loop ``_frames``
runs, in the order of the Python executive (``flightsim.sim``'s module docstring):

1. the 6DOF kernel's advance of the running trajectories (``flightsim.kernel.advance_serial`` / ``_parallel``);
2. the output channels of the runs still flying (``flightsim.kernel.outputs_of``; only up to the channels that
   need no force source, ``flightsim.kernel.Y_LIGHT``, when the record holds no other, and without the groups of
   those, ``flightsim.kernel.Y_GROUP``, it records none of);
3. the sensor model: ideal (a copy of the truth) or ``flightsim.sensors.platform_measure`` (``PlatformIMU``);
4. the flight software: ``gnc.fsw.compiled_frame.frame_pre``, the PEG cycle of ``gnc.fsw.full_ascent.PegPhase4``
   (``_peg4_frame``: sensed acceleration, PEG frame driver, cutoff latch), ``frame_post``;
5. the take of the commands (``flightsim.sim.take_commands``, ``book_cutoff``), the cutoff and stop of
   ``FullAscentFlightSoftware``, the attitude-error monitor of the Monte Carlo (``attitude_monitor``);
6. the recording of the chosen state and output columns into the preallocated record arrays.

No algorithm is written here: every step is a call of the compiled function the Python executive calls. The loop
returns to Python only for what is Python by nature and rare: a kernel or flight-software event (its text), PEG's
engagement set-up of a run (target plane, burn phases), a stop, a refill of the sensor noise (the runs' numpy
generators, every 256 frames), a record array to grow, the end, and every second of flight when a progress callback
is given. A flight software with a user's block, a Python phase-4 object other than ``PegPhase4``, a Python backend,
or sensors other than ``IdealSensors`` / ``PlatformIMU`` flies in the Python executive (``compiled_executive``
returns None).
"""

from __future__ import annotations

import math

import numba
import numpy as np
from numba import njit

from flightsim import kernel as K
from flightsim import sim as SIM
from flightsim.fsw import IdealSensors
from flightsim.sensors import PlatformIMU, platform_measure

from gnc.fsw import compiled_frame as FK
from gnc.fsw.full_ascent import _peg4_frame
from gnc.guidance.atmospheric import PHASE_DONE

SENS_IDEAL = 0
SENS_PLATFORM = 1

# the engine's own state (int64 array est): first frame, highest phase, runs with a latched cutoff, noise row
E_FIRST, E_NPEND, E_NOISE_J, E_NOISE_B, E_N = 0, 1, 2, 3, 4
_IT_E_PITCH, _IT_PHASE = FK.IT["e_pitch_rad"], FK.IT["phase"]


@njit(cache=True, nogil=True)
def attitude_monitor(t, e_pitch, phase, bound, att_max, t_att):
    """Per run: the largest |pitch attitude error| [rad] of phases 1-3 so far (att_max, NaN read as 0) and the
    first time t [s] it exceeded bound (t_att, inf until then); e_pitch, phase (N,) of this frame."""
    for i in range(att_max.shape[0]):
        e = e_pitch[i]
        if math.isnan(e):
            e = 0.0
        elif math.isinf(e):
            e = 1.7976931348623157e308 if e > 0 else -1.7976931348623157e308
        ea = abs(e) * (1.0 if phase[i] < 4.0 else 0.0)
        if ea > att_max[i]:
            att_max[i] = ea
        if ea > bound and not math.isfinite(t_att[i]):
            t_att[i] = t


@njit(cache=True, nogil=True)
def _frames(ctl, fl, est, alive, x, disc, ucmd, cut_t, pm, ev, ev_n, stop_s, y, karg, oarg, rec_t, rec_x, rec_y,
            xcols, ycols, want_y, rec_tel, tel_src, bad, stop_new, src,
            sens_kind, s_mis, s_gb, s_walk, s_ab, s_sf, s_gsf, s_gmis, s_carry, s_par, s_blk,
            q_m, dv_m, dth_m, tq, tdv, tdth, dl_m, on_m,
            P, S, M, tab, up, ux, delta, cmd_on, tele, ext, uext, prof_t, prof_p, fsw_f, tc_b,
            has_peg, engaged, active, r_b, v_b, m_b, count, dv_acc, cut, updated, tgt, ph, st, cfg, u, asens, zero3,
            cutoff_time, t_go, status, burning, peg_f,
            has_mon, att_max, t_att, mon_f):
    """Frames until Python is needed (module docstring); ctl (int64, ``flightsim.sim.C_*``) and est (``E_*``)
    carry the loop state in and out, the reason for returning is ctl[C_FLAGS] (``flightsim.sim.F_*``)."""
    n = x.shape[0]
    k = ctl[SIM.C_K]
    frame = ctl[SIM.C_FRAME]
    rec_i = ctl[SIM.C_REC]
    n_alive = ctl[SIM.C_ALIVE]
    stage = ctl[SIM.C_STAGE]
    left = ctl[SIM.C_LEFT]
    k_final, n_rec = ctl[SIM.C_KFINAL], ctl[SIM.C_NREC]
    divider, record_div = ctl[SIM.C_DIV], ctl[SIM.C_RDIV]
    iS, iD, nG, nA = ctl[SIM.C_IS], ctl[SIM.C_ID], ctl[SIM.C_NG], ctl[SIM.C_NA]
    use_par, out_par = ctl[SIM.C_PAR] != 0, ctl[SIM.C_OPAR] != 0
    t0, dt, fdt = fl[0], fl[1], fl[2]
    t0_fsw, is_accel, has_prof, coast = fsw_f[0], fsw_f[1] != 0.0, fsw_f[2] != 0.0, fsw_f[3]
    ph_max = fsw_f[4]
    has_exo = fsw_f[5] != 0.0
    flags = ctl[SIM.C_FLAGS] if stage == 1 else 0
    noisy = sens_kind == SENS_PLATFORM and s_par[3] != 0.0
    idx = np.nonzero(alive)[0]
    ncol = tel_src.shape[0]
    nxc, nyc = xcols.shape[0], ycols.shape[0]
    # a record of output channels that need no force source evaluates the derivative only up to them, and
    # skips the groups of them it does not record: want_y = flightsim.kernel.light_want(ycols), from the caller
    # (outputs_of's light: 0 every channel, else that want_y)
    light = want_y if want_y >= 2 else 0
    # the record arrays read per run, bound once: each evaluation of ``S.guid`` (a tuple's field) inside a loop
    # is an atomic reference count increment and decrement of numba's runtime, per run and frame
    s_guid, m_nav, m_onb = S.guid, M.nav, M.onb
    # one scratch for the kernel's drivers, for every frame of this call (its table-bracket hints carry over:
    # any value is valid, ``flightsim.kernel._find_from``)
    k_sc = K._scratch(x, karg[8])
    # the frame start's derivatives (the output evaluation's, reused by the next step's first RK4 stage when it is
    # the same evaluation: ``flightsim.kernel.frame_cache``), for the serial advance only (the parallel drivers do
    # not use it; the parallel outputs come only with the parallel advance)
    f_c = K.frame_cache(x, disc, not use_par)
    while True:
        if stage == 0 or stage == 2:         # 2: the first frame, at t0 (no advance before it)
            if noisy and est[E_NOISE_J] >= est[E_NOISE_B]:
                flags |= SIM.F_NOISE
                break
        if stage == 0:
            if k >= k_final or n_alive == 0:
                flags |= SIM.F_DONE
                break
            if left == 0:
                flags |= SIM.F_YIELD
                break
            nsteps = min(divider, k_final - k)
            if use_par:
                K.advance_parallel(idx, nsteps, k, dt, x, disc, ucmd, cut_t, pm, ev, ev_n, stop_s, *karg)
            else:
                K.advance_serial_sc(idx, nsteps, k, dt, x, disc, ucmd, cut_t, pm, ev, ev_n, stop_s, k_sc, f_c, *karg)
            k += nsteps
            frame += 1
            for i in range(n):
                if ev_n[i] != 0:
                    flags |= SIM.F_EVK
                    break
        if stage == 0 or stage == 2:
            t = t0 + k * dt
            # the output channels of the runs flying at the frame's start (the only rows recorded below)
            if out_par:
                K.outputs_of_parallel(idx, k, dt, x, disc, ucmd, pm, y, light, *oarg)
            else:
                K.outputs_of_sc(idx, k, dt, x, disc, ucmd, pm, y, light, k_sc, f_c, *oarg)
            # the sensors: the truth of the frame -> measurements
            for i in range(n):
                for c in range(4):
                    tq[i, c] = x[i, 6 + c]
                for c in range(3):
                    tdv[i, c] = x[i, iS + c]
                    tdth[i, c] = x[i, iS + 3 + c]
                for a in range(nA):           # measured deflections per actuator
                    dl_m[i, a, 0] = x[i, iD + 2 * a]
                    dl_m[i, a, 1] = x[i, iD + 2 * a + 1]
                for g in range(nG):
                    on_m[i, g] = disc[i, 3 + g] != 0
            if sens_kind == SENS_PLATFORM:
                j = 0
                if noisy:
                    j = est[E_NOISE_J]
                    est[E_NOISE_J] = j + 1
                platform_measure(tq, tdv, tdth, t, fdt, s_mis, s_gb, s_walk, s_ab, s_sf, s_gsf, s_gmis, s_carry,
                                 s_par, s_blk, j, q_m, dv_m, dth_m)
            else:
                q_m[:] = tq
                dv_m[:] = tdv
                dth_m[:] = tdth
            # the flight software's first half
            ts = t - t0_fsw
            flag = is_accel or ph_max >= PHASE_DONE
            pe = np.interp(ts, prof_t, prof_p) if (flag and has_prof) else 0.0
            ph_max = FK.frame_pre(t, ts, fdt, est[E_FIRST] != 0, flag, pe, q_m, dv_m, dl_m, on_m, P, S, M, tab, up,
                                  ux, delta)
            if has_exo and has_peg and ph_max >= PHASE_DONE:
                need = False
                for i in range(n):
                    active[i] = s_guid[i].phase == PHASE_DONE
                    if active[i] and not engaged[i]:
                        need = True
                if need:                  # PEG's set-up of the new runs (Python), then the rest of the frame
                    flags |= SIM.F_ENGAGE
                    stage = 1
                    break
            stage = 1
        # the rest of the frame (stage 1)
        t = t0 + k * dt
        ts = t - t0_fsw
        if has_exo and ph_max >= PHASE_DONE:
            for i in range(n):
                active[i] = s_guid[i].phase == PHASE_DONE
            if has_peg:
                for i in range(n):
                    nv = m_nav[i]
                    r_I, v_I = nv.r_I, nv.v_I
                    for c in range(3):
                        r_b[i, c] = r_I[c]
                        v_b[i, c] = v_I[c]
                    m_b[i] = m_onb[i].m
                pdt = peg_f[3]
                est[E_NPEND] = _peg4_frame(t, t, pdt, peg_f[0], np.int64(peg_f[1]), peg_f[2], 0.0 - 0.5 * pdt, False,
                                           True, r_b, v_b, m_b, dv_m, active, count, dv_acc, cut, updated, tgt, ph, st,
                                           cfg, u, asens, zero3, cutoff_time, t_go, status, burning)
                for i in range(n):
                    ext[i] = active[i]
                    for c in range(3):
                        uext[i, c] = u[i, c]
        n_ev = FK.frame_post(t, ts, fdt, ext, uext, P, S, M, tab, up, ux, delta, tele)
        est[E_FIRST] = 0
        if n_ev:
            flags |= SIM.F_FSWEV
        if has_mon:
            attitude_monitor(t, tele[:, _IT_E_PITCH], tele[:, _IT_PHASE], mon_f[0], att_max, t_att)
        # the take of the commands (engines on: a precise cutoff is booked below)
        t_now = k * dt
        if nG:
            if SIM.take_commands(delta, cmd_on, ucmd, cut_t, t_now, src, disc[:, 0], bad):
                flags |= SIM.F_NONFIN
            if has_peg and est[E_NPEND] > 0:
                # FullAscentFlightSoftware's precise cutoff: booked at PEG's time, the stop coast s after it
                for i in range(n):
                    tc_b[i, 0] = cutoff_time[i] if math.isfinite(cutoff_time[i]) else math.inf
                SIM.book_cutoff(tc_b, t0, t_now, cut_t, nG)
                any_stop = False
                for i in range(n):
                    tc = cutoff_time[i]
                    if math.isfinite(tc):
                        if t >= tc + coast:
                            stop_new[i] = 1
                            if disc[i, 0] == K.RUNNING:
                                disc[i, 0] = K.ST_FSW
                                stop_new[i] = 2
                            any_stop = True
                if any_stop:
                    flags |= SIM.F_STOP
        # alive runs, recording
        was_all = n_alive == n
        n_new = 0
        for i in range(n):
            if disc[i, 0] == K.RUNNING:
                n_new += 1
        stopped_now = n_new != n_alive
        if frame % record_div == 0 or stopped_now or k >= k_final:
            # the recorded columns xcols / ycols of the state and outputs; the record arrays come uninitialised
            # (``flightsim.sim``: pages never written are never touched), so a run that had stopped gets NaN
            rec_t[rec_i] = t
            for i in range(n):
                if was_all or alive[i]:
                    for c in range(nxc):
                        rec_x[i, rec_i, c] = x[i, xcols[c]]
                    for c in range(nyc):
                        rec_y[i, rec_i, c] = y[i, ycols[c]]
                    for c in range(ncol):
                        sc = tel_src[c]
                        rec_tel[c, rec_i, i] = tele[i, sc] if sc >= 0 else (t_go[i] if sc == -1 else status[i])
                else:
                    for c in range(nxc):
                        rec_x[i, rec_i, c] = math.nan
                    for c in range(nyc):
                        rec_y[i, rec_i, c] = math.nan
                    for c in range(ncol):
                        rec_tel[c, rec_i, i] = math.nan
            rec_i += 1
            if rec_i >= n_rec:
                flags |= SIM.F_GROW
        if stopped_now:
            n_alive = n_new
            for i in range(n):
                alive[i] = disc[i, 0] == K.RUNNING
            idx = np.nonzero(alive)[0]
        for i in range(n):
            for c in range(6):
                x[i, iS + c] = 0.0
        stage = 0
        if left > 0:
            left -= 1
        if flags & (SIM.F_EVK | SIM.F_FSWEV | SIM.F_NONFIN | SIM.F_STOP | SIM.F_GROW | SIM.F_ENGAGE):
            break
    ctl[SIM.C_K] = k
    ctl[SIM.C_FRAME] = frame
    ctl[SIM.C_REC] = rec_i
    ctl[SIM.C_ALIVE] = n_alive
    ctl[SIM.C_STAGE] = stage
    ctl[SIM.C_LEFT] = left
    ctl[SIM.C_FLAGS] = flags
    fsw_f[4] = ph_max


class CompiledLoop:
    """The Python side of the compiled executive for the blocks' flight software (module docstring).

    atm: the ``AscentFlightSoftware``; full: its ``FullAscentFlightSoftware`` (with a ``PegPhase4``) or None;
    sensors: ``IdealSensors`` or ``PlatformIMU``; monitor: an object with ``att_bound``, ``att_max_rad``,
    ``t_att`` and ``nav_stop`` arrays (the Monte Carlo's attitude-error monitor and navigated state at the stop)
    or None. Build with ``for_flight_software``."""

    def __init__(self, atm, full, sensors, monitor=None):
        self.atm, self.full, self.sensors, self.monitor = atm, full, sensors, monitor
        self.p4 = full.peg4 if full is not None else None
        self._new_peg_events = False
        self._light_want = None

    @classmethod
    def for_flight_software(cls, atm, full, sensors, monitor=None) -> "CompiledLoop | None":
        """The compiled loop for this flight software and sensors, or None where it runs in Python."""
        from gnc.fsw.full_ascent import FullAscentFlightSoftware, PegPhase4
        from gnc.fsw.atmospheric_phases import AscentFlightSoftware
        # a subclass that overrides a step would not be run by the loop: the Python executive flies it
        if type(atm).step is not AscentFlightSoftware.step or atm.backend != "numba" or atm.blocks or atm._py:
            return None
        if full is None:
            if atm.exo_guidance is not None:
                return None
        elif (type(full).step is not FullAscentFlightSoftware.step or type(atm.exo_guidance).step is not PegPhase4.step
              or not isinstance(atm.exo_guidance, PegPhase4) or full.peg4 is not atm.exo_guidance):
            return None
        if type(sensors) not in (IdealSensors, PlatformIMU):
            return None
        prof = atm.guidance.accel_profile
        if prof is not None and not hasattr(prof, "t_s"):
            return None
        return cls(atm, full, sensors, monitor)

    def tele_sources(self, keys) -> np.ndarray | None:
        """Column of each recorded telemetry channel in the frame's telemetry array (-1 PEG time to go, -2 PEG
        status), or None if one is not the flight software's own."""
        out = []
        for kk in keys:
            if kk in FK.IT:
                out.append(FK.IT[kk])
            elif kk == "peg_tgo_s" and self.p4 is not None:
                out.append(-1)
            elif kk == "peg_status" and self.p4 is not None:
                out.append(-2)
            else:
                return None
        return np.array(out, np.int64)

    def start(self, n, nG, tel_src, nA=None, src_act=None, src_grp=None) -> None:
        """Work arrays for n runs of a vehicle with nG engine groups and nA actuators; tel_src from
        ``tele_sources``; src_act / src_grp: the command row of each actuator for commands per actuator / per
        group (``flightsim.sim.Simulation``)."""
        # the loop links the kernel's parallel advance: numba's threading layer must be running before the
        # loop is called (a loop loaded from the disk cache does not start it; without it the call crashes)
        numba.get_num_threads()
        atm, p4 = self.atm, self.p4
        self.n = n
        self.tel_src = tel_src
        self.est = np.zeros(E_N, np.int64)
        self.est[E_FIRST] = 1 if atm.first else 0
        self.est[E_NPEND] = p4.n_pending if p4 is not None else 0
        nA = nG if nA is None else nA
        G = max(nG, 1)
        dshape = atm._delta.shape[1]
        if dshape == nA:
            self.src = src_act if src_act is not None else np.arange(nA, dtype=np.int64)
        elif dshape == nG:
            self.src = src_grp if src_grp is not None else np.arange(nG, dtype=np.int64)
        else:
            raise ValueError(f"flight software commands {dshape} deflections, expected {nA} (per actuator) or "
                             f"{nG} (per engine group)")
        self.src = np.ascontiguousarray(self.src, np.int64)
        self.q_m, self.dv_m, self.dth_m = np.zeros((n, 4)), np.zeros((n, 3)), np.zeros((n, 3))
        self.tq, self.tdv, self.tdth = np.zeros((n, 4)), np.zeros((n, 3)), np.zeros((n, 3))
        self.dl_m, self.on_m = np.zeros((n, max(nA, 1), 2)), np.zeros((n, G), np.bool_)
        gc = atm.guidance
        prof = gc.accel_profile
        self.prof_t = np.ascontiguousarray(prof.t_s, float) if prof is not None else np.zeros(2)
        self.prof_p = np.ascontiguousarray(prof.pitch_rad, float) if prof is not None else np.zeros(2)
        coast = self.full.coast if self.full is not None else 0.0
        self.fsw_f = np.array([atm.t0, 1.0 if atm._is_accel else 0.0, 1.0 if prof is not None else 0.0, coast,
                               atm._ph_max, 1.0 if atm.exo_guidance is not None else 0.0])
        self.r_b, self.v_b, self.m_b = np.zeros((n, 3)), np.zeros((n, 3)), np.zeros(n)
        self.tc_b = np.full((n, 1), np.inf)
        self.active = np.zeros(n, np.bool_)
        if p4 is None:      # arrays of the same types (one compiled loop serves every flight software)
            self._dummy_peg = (np.zeros(n, np.bool_), np.zeros(n, np.int64), np.zeros((n, 3)), np.zeros(n, np.bool_),
                               np.zeros(n, np.bool_), np.zeros((n, 7)), np.zeros((n, 1, 4)), np.zeros((n, 4)),
                               np.zeros(4), np.zeros((n, 3)), np.zeros(n), np.zeros((n, 3)), np.full(n, np.nan),
                               np.full(n, np.nan), np.zeros(n), np.zeros(n, np.bool_))
        m = self.monitor
        self.mon = ((True, m.att_max_rad, m.t_att, np.array([m.att_bound])) if m is not None else
                    (False, np.zeros(n), np.full(n, np.inf), np.array([math.inf])))
        s = self.sensors
        if type(s) is PlatformIMU:
            self.sens_kind = SENS_PLATFORM
            self.est[E_NOISE_B] = s._blk.shape[1] if s._noisy else 1
            self.est[E_NOISE_J] = s._j if s._noisy else 0
        else:
            self.sens_kind = SENS_IDEAL
            z = np.zeros((n, 3))
            self._sens = (z, z, z, z, z, z, z, z, np.zeros(4), np.zeros((n, 1, 6)))

    def _peg_args(self):
        p4 = self.p4
        if p4 is None:
            return (False, *self._dummy_peg[:1], self.active, self.r_b, self.v_b, self.m_b,
                    *self._dummy_peg[1:], np.zeros(4))
        d, peg = p4.driver, p4.peg
        return (True, p4.engaged, self.active, self.r_b, self.v_b, self.m_b, d._count, d._dv_acc, d._cut,
                d._updated, peg._tgt, peg._ph, peg._st, peg._cfg, p4._u, p4._asens, peg._zero3, p4.cutoff_time_s,
                p4.t_go, p4.status, p4._burning,
                np.array([d._t_hold, float(d.frames_per_update), p4.ve, p4.dt_frame]))

    def frames(self, ctl, fl, alive, x, disc, ucmd, cut_t, pm, ev, ev_n, stop_s, y, karg, oarg, rec_t, rec_x, rec_y,
               rec_tel, bad, stop_new, xcols=None, ycols=None) -> None:
        """Frames until Python is needed (``_frames``); xcols / ycols: the state and output columns recorded
        (rec_x (N, K, len(xcols)), rec_y (N, K, len(ycols)); None: all). The record arrays may come
        uninitialised: every record row is written (NaN for runs that had stopped)."""
        if xcols is None:
            xcols = np.arange(x.shape[1], dtype=np.int64)
        if ycols is None:
            ycols = np.arange(y.shape[1], dtype=np.int64)
        # the output channels' want_y, once per record (a flight returns here a few hundred times)
        lw = self._light_want
        if lw is None or lw[0] is not ycols:
            lw = self._light_want = (ycols, K.light_want(ycols))
        atm, s = self.atm, self.sensors
        if self.sens_kind == SENS_PLATFORM:
            sens = (*s.compiled_form(), s._blk if s._noisy else s._noblk)
        else:
            sens = self._sens
        _frames(ctl, fl, self.est, alive, x, disc, ucmd, cut_t, pm, ev, ev_n, stop_s, y, karg, oarg, rec_t, rec_x,
                rec_y, xcols, ycols, lw[1], rec_tel, self.tel_src, bad, stop_new, self.src,
                self.sens_kind, *sens, self.q_m, self.dv_m,
                self.dth_m, self.tq, self.tdv, self.tdth, self.dl_m, self.on_m, atm._P, atm._S, atm._M, atm.tables,
                atm._up, atm._ux, atm._delta, atm._on_all, atm._tele, atm._ext, atm._uext, self.prof_t, self.prof_p,
                self.fsw_f, self.tc_b, *self._peg_args(), *self.mon)
        self._sync()

    def _sync(self) -> None:
        """The Python objects' scalars from the loop state (they stay usable after the flight)."""
        atm, p4, s = self.atm, self.p4, self.sensors
        atm.first = bool(self.est[E_FIRST])
        atm._ph_max = float(self.fsw_f[4])
        if p4 is not None:
            p4.n_pending = int(self.est[E_NPEND])
            p4.dv_frame = self.dv_m
        if self.sens_kind == SENS_PLATFORM and s._noisy:
            s._j = int(self.est[E_NOISE_J])

    def refill(self) -> None:
        """The next block of the sensors' noise (their own generators)."""
        self.sensors.refill()
        self.est[E_NOISE_J] = self.sensors._j
        self.est[E_NOISE_B] = self.sensors._blk.shape[1]

    def engage(self, t: float) -> None:
        """PEG's engagement set-up of the runs that entered phase 4 in this frame (``PegPhase4.engage``)."""
        M = self.atm._M
        self.p4.engage(t, M.nav["r_I"], M.nav["v_I"], self.active.copy())
        self._new_peg_events = True

    def frame_events(self, flags) -> list:
        """The flight software's events of the frame, (run, name, detail) as its ``step`` gives them."""
        out = self.atm._events() if flags & SIM.F_FSWEV else []
        if self._new_peg_events:
            self._new_peg_events = False
            out = self.full._peg_events(list(out))
        return out

    def on_stop(self, stopped) -> None:
        """Runs whose stop the flight software commanded in this frame: the monitor's navigated state."""
        m = self.monitor
        if m is not None:
            new = stopped & np.isnan(m.nav_stop[:, 0])
            if new.any():
                m.nav_stop[new] = m._nav()[new]
