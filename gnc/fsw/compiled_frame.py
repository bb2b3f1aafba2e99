"""The compiled frame of the atmospheric flight software: the blocks of ``gnc.fsw.atmospheric_phases.BLOCKS`` in their
declared order, for every run of the batch, with typed messages between them (``gnc.fsw.messages``).

The frame holds no algorithm of its own: each step is a block function of its algorithm's module
(``navigation.strapdown.navigate``, ``control.onboard.onboard``, ``navigation.airdata.air_data``,
``navigation.filters.estimate``, ``guidance.atmospheric.phase_logic`` / ``rise_and_kick`` /
``steer_with_load_relief`` / ``hold_attitude``, ``control.attitude.control``). The slot names in capitals below
are module globals; ``make_frame`` builds the same frame code with other functions in the slots (a user's
``@njit`` block: compiled; a plain Python function: the frame runs as Python, same protocol).
"""

from __future__ import annotations

import math
import types
from collections import namedtuple

import numpy as np
from numba import njit

from gnc.control.attitude import control as _control
from gnc.control.onboard import bilinear_s, onboard as _onboard
from gnc.guidance.atmospheric import hold_attitude, phase_logic, rise_and_kick, steer_with_load_relief
from gnc.navigation.airdata import air_data as _air_data
from gnc.navigation.filters import estimate as _estimate
from gnc.navigation.strapdown import navigate as _navigate
from gnc.scalar import BLOCK_JIT

JIT = dict(BLOCK_JIT)   # no reference counting, no division checks: gnc.scalar.BLOCK_JIT

FswParams = namedtuple("FswParams", "nav onb air est guid ctl")
"""(1,) parameter records of each block."""
FswState = namedtuple("FswState", "nav onb air est guid ctl")
"""(N,) state records of each block."""
FswMessages = namedtuple("FswMessages", "nav onb air est cmd ev")
"""(N,) message records (``gnc.fsw.messages``): written by one block, read by the later ones."""

TELE = ("phase", "alpha_hat_rad", "alpha_aero_rad", "alpha_att_rad", "q_hat_Pa", "qalpha_hat_Pa_rad",
        "alpha_lim_rad", "load_relief", "mach_hat", "wind_hat_N_m_s", "wind_hat_E_m_s", "theta_hat_rad",
        "eps_thrust_rad", "theta_cmd_rad", "e_pitch_rad", "w_hat_y_rad_s", "accdir_pitch_hat_rad", "e_accdir_rad",
        "delta_trim_rad", "sat_pitch", "h_rise_m", "alt_hat_m", "airdata_weight")
IT = {n: i for i, n in enumerate(TELE)}

# the slots (module globals read by the frame code; make_frame rebinds them). The three blocks that read the
# onboard tables (``OnboardTables``: a namedtuple of 18 arrays, about 160 machine words) fill their slots inlined:
# the same Python function compiled into the frame with the same flags (``BLOCK_JIT``: no fastmath, so the same
# arithmetic, bit for bit), instead of a call that copies the tables' array structures onto the stack for every
# run in every frame (perf, twelfth session: those copies before the onboard-model and air-data calls were
# about 9 % of a Monte Carlo worker's CPU)
_inline = njit(inline="always", **JIT)
NAVIGATION = _navigate
ONBOARD = _inline(_onboard.py_func)
AIR_DATA = _inline(_air_data.py_func)
ESTIMATORS = _estimate
PHASE_LOGIC = phase_logic
ATTITUDE_PROGRAM = rise_and_kick
STEERING = steer_with_load_relief
EXO_GUIDANCE = hold_attitude
CONTROL = _inline(_control.py_func)
SLOTS = ("NAVIGATION", "ONBOARD", "AIR_DATA", "ESTIMATORS", "PHASE_LOGIC", "ATTITUDE_PROGRAM", "STEERING",
         "EXO_GUIDANCE", "CONTROL")


def _frame_pre(t, ts, dt, first, accel_ref, pe, q_BI, dv_I, delta_act, engine_on, P, S, M, tab, up, ux, delta_out):
    """First part of the frame, for all N runs: navigation to the phase-3 steering (the guidance command of
    phases 1-3 and the phase of this frame). delta_out (N,G,2) holds the previous frame's commands (the onboard
    model's actuator average). Returns the highest phase."""
    n = q_BI.shape[0]
    dtn = 0.0 if first else dt
    pn, po, pa, pe_, pg = P.nav[0], P.onb[0], P.air[0], P.est[0], P.guid[0]
    ph_max = 0.0
    for i in range(n):
        nav, onb, air, est, cmd, ev = M.nav[i], M.onb[i], M.air[i], M.est[i], M.cmd[i], M.ev[i]
        sg = S.guid[i]
        # navigation first: every other block works on the navigated state
        NAVIGATION(pn, S.nav[i], t, dtn, q_BI[i], dv_I[i], nav)
        # the onboard model at the navigated altitude (mass, atmosphere, thrust of the running groups)
        ONBOARD(po, S.onb[i], tab, ts, first, dt, nav.alt, delta_act[i], delta_out[i], engine_on[i], onb, nav.dv_I)
        # air data needs the modelled thrust and the previous wind estimate (updated by the estimators next)
        AIR_DATA(pa, S.air[i], tab, t, first, dt, nav, onb, S.est[i].wind, engine_on[i], air)
        cfg = onb.cfg
        xcp = bilinear_s(tab.a_mach[cfg], tab.a_alpha[cfg], tab.a_xcp[cfg], tab.a_n[cfg, 0], tab.a_n[cfg, 1],
                         air.mach, air.alpha_in)
        ESTIMATORS(pe_, S.est[i], first, dt, accel_ref, pe, nav, onb, air, xcp, est)
        # guidance: mode switches on this frame's estimates, then the law of the phase
        PHASE_LOGIC(pg, sg, ts, nav, est, ev)
        ATTITUDE_PROGRAM(pg, sg, ts, nav, est, up, ux[i], cmd)
        lr_prev = sg.lr_active
        STEERING(pg, sg, ts, nav, est, up, ux[i], cmd)
        ev.load_relief = cmd.load_relief != lr_prev
        sg.lr_active = cmd.load_relief
        cmd.phase = sg.phase
        cmd.steer_dir = False
        cmd.engine_on = True
        cmd.cutoff_time = math.nan
        cmd.stop = False
        if sg.phase > ph_max:
            ph_max = sg.phase
    return ph_max


def _frame_post(t, ts, dt, ext4, u_ext, P, S, M, tab, up, ux, delta_out, tele):
    """Second part of the frame: phase-4 guidance (the compiled slot, or the thrust direction u_ext (N,3) of a
    Python phase-4 block where ext4 (N,) is set), control, telemetry. Returns the number of events."""
    n = delta_out.shape[0]
    pg, pc = P.guid[0], P.ctl[0]
    n_ev = 0
    for i in range(n):
        nav, onb, air, est, cmd, ev = M.nav[i], M.onb[i], M.air[i], M.est[i], M.cmd[i], M.ev[i]
        sg = S.guid[i]
        if ext4[i]:
            cmd.steer_dir = True
            cmd.u_I[0], cmd.u_I[1], cmd.u_I[2] = u_ext[i, 0], u_ext[i, 1], u_ext[i, 2]
        elif sg.phase == 4.0:
            EXO_GUIDANCE(pg, sg, ts, t, nav, onb, est, up, ux[i], cmd)
        # control last: it needs the command, the rate estimate and the modelled thrust
        d_trim, sat_p = CONTROL(pc, S.ctl[i], tab, ts, dt, nav, onb, est, cmd, delta_out[i])
        n_ev += int(ev.kick) + int(ev.steer) + int(ev.exo) + int(ev.load_relief) + int(onb.sep_event)
        tl = tele[i]
        tl[0] = sg.phase
        tl[1] = est.alpha_hat
        tl[2] = air.alpha_in
        tl[3] = air.alpha_att
        tl[4] = est.q_hat
        tl[5] = est.q_hat * abs(est.alpha_hat)
        tl[6] = cmd.alpha_lim
        tl[7] = 1.0 if cmd.load_relief else 0.0
        tl[8] = air.mach
        tl[9] = est.wind[0]
        tl[10] = est.wind[1]
        tl[11] = nav.theta
        tl[12] = onb.eps_T
        tl[13] = cmd.theta_cmd
        tl[14] = cmd.e_pitch
        tl[15] = est.w_hat[1]
        tl[16] = est.acc_pitch
        tl[17] = est.e_acc
        tl[18] = d_trim
        tl[19] = 1.0 if sat_p else 0.0
        tl[20] = nav.h_rise
        tl[21] = nav.alt
        tl[22] = air.weight
    return n_ev


def _frame(t, ts, dt, first, accel_ref, pe, q_BI, dv_I, delta_act, engine_on, ext4, u_ext, P, S, M, tab, up, ux,
           delta_out, tele):
    """One frame for all N runs (S, M, delta_out, tele written in place): ``FRAME_PRE`` then ``FRAME_POST``.
    t [s] absolute, ts [s] since lift-off; accel_ref: the stored acceleration-direction profile is in use, pe
    [rad] its elevation now; ext4 (N,) bool and u_ext (N,3): runs whose phase-4 thrust direction comes from
    outside the frame. up (k,) / ux (N, m): parameters and per-run state of user blocks. Returns
    ``(number of events, highest phase)``."""
    ph_max = FRAME_PRE(t, ts, dt, first, accel_ref, pe, q_BI, dv_I, delta_act, engine_on, P, S, M, tab, up, ux,
                       delta_out)
    return FRAME_POST(t, ts, dt, ext4, u_ext, P, S, M, tab, up, ux, delta_out, tele), ph_max


# -- flat entry points: the same frames called with the records as separate arguments (numba's
# dispatch of a namedtuple of arrays costs about twice that of the same arrays passed flat: ~8 us against ~4 us)
def _pre_flat(t, ts, dt, first, accel_ref, pe, q_BI, dv_I, delta_act, engine_on, p0, p1, p2, p3, p4, p5, s0, s1, s2,
              s3, s4, s5, m0, m1, m2, m3, m4, m5, tab, up, ux, delta_out):
    return FRAME_PRE(t, ts, dt, first, accel_ref, pe, q_BI, dv_I, delta_act, engine_on,
                     FswParams(p0, p1, p2, p3, p4, p5), FswState(s0, s1, s2, s3, s4, s5),
                     FswMessages(m0, m1, m2, m3, m4, m5), tab,
                     up, ux, delta_out)


def _post_flat(t, ts, dt, ext4, u_ext, p0, p1, p2, p3, p4, p5, s0, s1, s2, s3, s4, s5, m0, m1, m2, m3, m4, m5, tab,
               up, ux, delta_out, tele):
    return FRAME_POST(t, ts, dt, ext4, u_ext, FswParams(p0, p1, p2, p3, p4, p5), FswState(s0, s1, s2, s3, s4, s5),
                      FswMessages(m0, m1, m2, m3, m4, m5), tab, up, ux, delta_out, tele)


def _frame_flat(t, ts, dt, first, accel_ref, pe, q_BI, dv_I, delta_act, engine_on, ext4, u_ext, p0, p1, p2, p3, p4,
                p5, s0, s1, s2, s3, s4, s5, m0, m1, m2, m3, m4, m5, tab, up, ux, delta_out, tele):
    return FRAME(t, ts, dt, first, accel_ref, pe, q_BI, dv_I, delta_act, engine_on, ext4, u_ext,
                 FswParams(p0, p1, p2, p3, p4, p5), FswState(s0, s1, s2, s3, s4, s5),
                 FswMessages(m0, m1, m2, m3, m4, m5), tab,
                 up, ux, delta_out, tele)


FRAME_PRE = frame_pre = njit(**JIT)(_frame_pre)
FRAME_POST = frame_post = njit(**JIT)(_frame_post)
FRAME = frame = njit(**JIT)(_frame)
frame_pre_flat = njit(**JIT)(_pre_flat)
frame_post_flat = njit(**JIT)(_post_flat)
frame_flat = njit(**JIT)(_frame_flat)


def make_frame(python: bool = False, **slots):
    """Flat entry points ``(pre, post, frame)`` (see ``frame_pre_flat``) with some slots filled by other functions (keys: ``SLOTS`` in lower or upper case).

    All compiled (numba dispatchers): a compiled frame, built in this process (not cached on disk: the user's
    functions are not the project's). Any plain Python function among them, or ``python=True``: the frame's code
    runs as Python (slower, same protocol; the compiled blocks are still called compiled)."""
    g = dict(globals())
    for k, f in slots.items():
        key = k.upper()
        if key not in SLOTS:
            from flightsim.errors import InputError
            raise InputError("blocks", k, f"one of {', '.join(s.lower() for s in SLOTS)}")
        g[key] = f
    from numba.core.registry import CPUDispatcher
    compiled = not python and all(isinstance(g[s], CPUDispatcher) for s in SLOTS)
    out = {}
    for name, code in (("pre", _frame_pre), ("post", _frame_post), ("frame", _frame), ("pre_flat", _pre_flat),
                       ("post_flat", _post_flat), ("frame_flat", _frame_flat)):
        fn = types.FunctionType(code.__code__, g, "_frame_" + name + "_user")
        out[name] = njit(nogil=True, fastmath=False)(fn) if compiled else fn
        glob = {"pre": "FRAME_PRE", "post": "FRAME_POST", "frame": "FRAME"}.get(name)
        if glob is not None:          # the later functions of the list call these
            g[glob] = out[name]
    return out["pre_flat"], out["post_flat"], out["frame_flat"]
