"""The executive: ``Simulation(...).run(initial_state)`` -> immutable ``SimResult``.

One fixed-step loop owns the order of evaluation (module docstring of ``flightsim.kernel`` for the dynamics):

    for each flight-software frame (``fsw_dt`` = ``divider`` dynamics steps, integer step counter k, t = k dt):
        1. the kernel advances every running trajectory ``divider`` RK4 steps with the commands held (ZOH);
           engine depletion, jettison and stop conditions are checked at every step boundary;
        2. derived outputs (altitude, Mach, qbar, alpha, ...) are computed at the frame boundary;
        3. truth -> ``sensors.measure`` -> ``Measurements`` (the IMU increments of the frame are then zeroed);
        4. ``flight_software.step(t, meas)`` -> ``Commands`` for the next frame;
        5. the frame is recorded every ``record_dt``.

Time is never accumulated in floating point: it is always ``k * dt`` with k an integer, so a 0.1 s frame and a
0.01 s step cannot drift. The flight software sees only ``Measurements``; this module never imports ``gnc``.
"""

from __future__ import annotations

import math
import sys
import time as _time
from dataclasses import dataclass, field
from typing import Sequence

import numpy as np
from numba import njit

from . import kernel as K
from .earth import Earth
from .errors import InputError, check_finite, check_positive, check_range
from .frames import (dcm_from_euler321, dcm_ned_from_ecef, ecef_from_geodetic, quat_from_dcm)
from .fsw import Commands, FlightSoftware, FrameTruth, IdealSensors, Measurements, Sensors
from .deltas import VehicleDeltas, run_parameters
from .vehicle import VehicleModel

_I_ALT = K.YI["alt_m"]
STATE_NAMES_BASE = ("rx_m", "ry_m", "rz_m", "vx_m_s", "vy_m_s", "vz_m_s", "q0", "q1", "q2", "q3",
                    "p_rad_s", "q_rad_s", "r_rad_s")


# ----------------------------------------------------------------------------- initial state
@dataclass(frozen=True)
class InitialState:
    """Initial states of N trajectories (leading dimension N) at the start time ``t0_s``.

    r_I [m], v_I [m/s] of the centre of mass; q_BI; omega_B [rad/s] inertial rate in body axes;
    prop_kg (N, n_elements) or None for the vehicle's initial loads.
    t0_s [s]: the start time (mission time of the first sample; event, record and flight-software times follow it).
    earth_rotation_angle_rad: the angle of the Earth-fixed axes about the ECI z axis at t0 (0: ECI and ECEF
    coincide at the start, the default); at time t the angle is this + omega (t - t0).
    """

    r_I: np.ndarray
    v_I: np.ndarray
    q_BI: np.ndarray
    omega_B: np.ndarray
    prop_kg: np.ndarray | None = None
    t0_s: float = 0.0
    earth_rotation_angle_rad: float = 0.0

    def __post_init__(self):
        object.__setattr__(self, "t0_s", check_range("initial_state.t0_s", self.t0_s, -1e9, 1e9))
        object.__setattr__(self, "earth_rotation_angle_rad",
                           check_range("initial_state.earth_rotation_angle_rad", self.earth_rotation_angle_rad,
                                       -1e6, 1e6))
        for nm, w in (("r_I", 3), ("v_I", 3), ("q_BI", 4), ("omega_B", 3)):
            a = np.atleast_2d(check_finite(f"initial_state.{nm}", getattr(self, nm)))
            if a.shape[1] != w:
                raise InputError(f"initial_state.{nm}.shape", a.shape, f"(N, {w})")
            object.__setattr__(self, nm, a)
        n = {self.r_I.shape[0], self.v_I.shape[0], self.q_BI.shape[0], self.omega_B.shape[0]}
        if len(n) != 1:
            raise InputError("initial_state (batch sizes)", sorted(n), "the same N for r_I, v_I, q_BI, omega_B")
        qn = np.linalg.norm(self.q_BI, axis=1)
        if np.any(np.abs(qn - 1) > 1e-6):
            raise InputError("initial_state.q_BI (norm)", float(qn[np.argmax(np.abs(qn - 1))]), "1 +- 1e-6")
        if np.any(np.linalg.norm(self.r_I, axis=1) < 1.0):
            raise InputError("initial_state.r_I (norm)", float(np.min(np.linalg.norm(self.r_I, axis=1))),
                             "> 1 m (ECI position from the planet's centre)")
        if self.prop_kg is not None:
            p = np.atleast_2d(check_finite("initial_state.prop_kg", self.prop_kg))
            if p.shape[0] != self.n:
                raise InputError("initial_state.prop_kg.shape", p.shape, f"({self.n}, n_elements)")
            if np.any(p < 0):
                raise InputError("initial_state.prop_kg", float(p.min()), ">= 0")
            object.__setattr__(self, "prop_kg", p)

    @property
    def n(self) -> int:
        return self.r_I.shape[0]

    @classmethod
    def from_geodetic(cls, lat_rad, lon_rad, alt_m, v_ned_m_s=(0.0, 0.0, 0.0), euler321_rad=(0.0, 0.0, 0.0),
                      omega_B_rad_s=(0.0, 0.0, 0.0), earth: Earth | None = None, prop_kg=None,
                      rates_relative_to_earth: bool = False, t0_s: float = 0.0,
                      earth_rotation_angle_rad: float = 0.0) -> "InitialState":
        """From geodetic latitude/longitude [rad], height [m], Earth-relative velocity in NED [m/s], attitude
        (yaw, pitch, roll) relative to NED [rad] and body rates [rad/s], inertial by default; with
        ``rates_relative_to_earth`` the Earth's rotation is added (a vehicle at rest on the pad has
        ``omega_B_rad_s = 0`` relative to the Earth). Scalars or (N,) arrays. ``t0_s`` and
        ``earth_rotation_angle_rad``: the start time and the Earth-rotation angle then (the position and
        velocity are rotated into ECI by it)."""
        earth = earth or Earth.wgs84()
        lat = np.atleast_1d(np.asarray(lat_rad, float))
        if not np.all(np.isfinite(lat)) or np.any(np.abs(lat) > np.pi / 2):
            bad = lat[~(np.abs(lat) <= np.pi / 2)][0]
            raise InputError("initial_state.latitude_rad", float(bad), "[-pi/2, pi/2] (-90 to 90 deg)")
        lon = np.atleast_1d(check_finite("initial_state.longitude_rad", lon_rad))
        alt = np.atleast_1d(check_finite("initial_state.altitude_m", alt_m))
        if np.any(alt < -12000.0) or np.any(alt > 1e8):
            raise InputError("initial_state.altitude_m", float(alt[(alt < -12000) | (alt > 1e8)][0]),
                             "[-12000, 1e8] m")
        lat, lon, alt = np.broadcast_arrays(lat, lon, alt)
        n = lat.shape[0]
        v_ned = np.broadcast_to(check_finite("initial_state.v_ned_m_s", v_ned_m_s), (n, 3))
        eul = np.broadcast_to(check_finite("initial_state.euler321_rad", euler321_rad), (n, 3))
        w = np.broadcast_to(check_finite("initial_state.omega_B_rad_s", omega_B_rad_s), (n, 3))
        r_E = ecef_from_geodetic(lat, lon, alt, earth.a, earth.f)
        C_NE = dcm_ned_from_ecef(lat, lon)
        v_E = np.einsum("nji,nj->ni", C_NE, v_ned)
        om = np.array([0.0, 0.0, earth.omega])
        v_I = v_E + np.cross(om, r_E)
        C_BN = dcm_from_euler321(eul[:, 0], eul[:, 1], eul[:, 2])
        th = check_range("initial_state.earth_rotation_angle_rad", earth_rotation_angle_rad, -1e6, 1e6)
        c, s = math.cos(th), math.sin(th)
        C_IE = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
        C_BI = C_BN @ C_NE @ C_IE.T
        q = quat_from_dcm(C_BI)
        w = np.array(w, float)
        if rates_relative_to_earth:
            w = w + C_BI @ om
        return cls(r_E @ C_IE.T, v_I @ C_IE.T, q, w, prop_kg, t0_s=t0_s, earth_rotation_angle_rad=th)

    @classmethod
    def stack(cls, states: Sequence["InitialState"]) -> "InitialState":
        pk = None
        if all(s.prop_kg is not None for s in states):
            pk = np.concatenate([s.prop_kg for s in states])
        for f in ("t0_s", "earth_rotation_angle_rad"):
            vals = sorted({getattr(s, f) for s in states})
            if len(vals) > 1:
                raise InputError(f"initial_state.{f}", vals, "the same value for every stacked state")
        return cls(*(np.concatenate([getattr(s, f) for s in states]) for f in ("r_I", "v_I", "q_BI", "omega_B")),
                   prop_kg=pk, t0_s=states[0].t0_s, earth_rotation_angle_rad=states[0].earth_rotation_angle_rad)


# ----------------------------------------------------------------------------- result
@dataclass(frozen=True)
class SimResult:
    """Immutable result of one ``Simulation.run``.

    t (K,) [s] record times; x (N, K, nx) states (columns ``state_names``); y (N, K, NY) derived outputs (columns
    ``y_names``: ``flightsim.kernel.Y_NAMES``, or the ones asked for with ``Simulation.run(record=...)``);
    telemetry: dict name -> (N, K) flight-software telemetry; samples after a trajectory stopped are NaN.
    status (N,) int codes, reason (N,) str, t_end (N,) [s]; events: list of dicts (t, run, name, detail);
    table_clamps (N,) number of steps with a clamped aerodynamic table lookup; wall_time_s; channels names.
    """

    t: np.ndarray
    x: np.ndarray
    y: np.ndarray
    state_names: tuple
    telemetry: dict
    status: np.ndarray
    reason: tuple
    t_end: np.ndarray
    events: tuple
    table_clamps: np.ndarray
    wall_time_s: float
    final_x: np.ndarray
    y_names: tuple = K.Y_NAMES

    @property
    def n(self) -> int:
        return self.x.shape[0]

    @property
    def channels(self) -> tuple:
        return tuple(self.state_names) + tuple(self.y_names) + tuple(self.telemetry)

    def __getitem__(self, name: str) -> np.ndarray:
        """Channel as an (N, K) array: a state, a derived output or a telemetry channel."""
        if name in self.y_names:
            return self.y[:, :, self.y_names.index(name)]
        if name in self.state_names:
            return self.x[:, :, self.state_names.index(name)]
        if name in self.telemetry:
            return self.telemetry[name]
        raise KeyError(f"no channel {name!r}; available: {', '.join(self.channels)}")

    def events_of(self, run: int = 0) -> list:
        """The events of one trajectory, in the order of ``events``. The events are indexed by run on the first
        call (a batch's metrics ask for every run's: one pass over the events instead of one per run)."""
        by_run = self.__dict__.get("_events_by_run")
        if by_run is None:
            by_run = {}
            for e in self.events:
                by_run.setdefault(e["run"], []).append(e)
            object.__setattr__(self, "_events_by_run", by_run)     # a cache of the frozen result's own events
        return list(by_run.get(run, ()))

    def to_dataframe(self, run: int = 0):
        """Time histories of one trajectory as a pandas DataFrame (rows after its end dropped)."""
        import pandas as pd
        cols = {"t_s": self.t}
        for j, nm in enumerate(self.state_names):
            cols[nm] = self.x[run, :, j]
        for j, nm in enumerate(self.y_names):
            cols[nm] = self.y[run, :, j]
        for nm, v in self.telemetry.items():
            cols[nm] = v[run]
        df = pd.DataFrame(cols)
        return df[np.isfinite(df["rx_m"].to_numpy())].reset_index(drop=True)

    def save(self, path, run: int = 0) -> None:
        """Write one trajectory's time histories to CSV (``.csv``) or Parquet (``.parquet``)."""
        path = str(path)
        df = self.to_dataframe(run)
        if path.endswith(".parquet"):
            df.to_parquet(path)
        else:
            df.to_csv(path, index=False, float_format="%.10g")

    def summary(self, run: int = 0) -> dict:
        return {"status": self.reason[run], "t_end_s": float(self.t_end[run]),
                "events": [{k: v for k, v in e.items() if k != "run"} for e in self.events_of(run)],
                "table_clamps": int(self.table_clamps[run]), "wall_time_s": self.wall_time_s}


# ----------------------------------------------------------------------------- packing
def _pack_vehicle(v: VehicleModel):
    E = len(v.elements)
    G = len(v.engine_groups)
    kmax = max(e.prop_kg.size for e in v.elements)
    mp_bp = np.zeros((E, max(kmax, 2)))
    mp_rows = np.zeros((E, max(kmax, 2), 10))
    mp_n = np.zeros(E, np.int64)
    el_i = np.zeros((E, 2), np.int64)
    for i, e in enumerate(v.elements):
        n = e.prop_kg.size
        mp_n[i] = n
        mp_bp[i, :n] = e.prop_kg
        mp_rows[i, :n] = e.props
        el_i[i] = (1 if e.jettison_on_depletion else 0, e.aero_config_after_jettison)
    eg_i = np.zeros(max(G, 1), np.int64)
    eg_f = np.zeros((max(G, 1), 12))
    for g, grp in enumerate(v.engine_groups):
        eg_i[g] = grp.element
        # the kernel takes the thrust direction from the per-run parameters (cant + misalignment), see deltas.py
        eg_f[g] = (grp.n_engines * grp.thrust_vac_N, grp.n_engines * grp.mdot_kg_s, grp.n_engines * grp.exit_area_m2,
                   *grp.position_m, grp.cant_pitch_rad, grp.cant_yaw_rad, grp.gimbal_limit_rad, grp.actuator_tau_s,
                   grp.actuator_rate_rad_s, 0.0)
    # actuators (gimbals): per engine or one per lumped group, in group order (kernel module docstring)
    ea_i = v.actuator_group
    ea_f = np.zeros((ea_i.size, 8))
    a = 0
    for grp in v.engine_groups:
        k = grp.n_actuators
        for pos in grp.actuator_positions_m:
            ea_f[a] = (1.0 / k, *pos, grp.gimbal_limit_rad, grp.actuator_tau_s, grp.actuator_rate_rad_s, 0.0)
            a += 1
    ae_mach, ae_alpha, ae_tab, ae_cd, ae_s, ae_n = pack_aero(v.aero_configs)
    return dict(mp_bp=mp_bp, mp_rows=mp_rows, mp_n=mp_n, el_i=el_i, eg_i=eg_i, eg_f=eg_f, ea_i=ea_i, ea_f=ea_f,
                ae_mach=ae_mach, ae_alpha=ae_alpha, ae_tab=ae_tab, ae_cd=ae_cd, ae_s=ae_s, ae_n=ae_n, nE=E, nG=G,
                nA=int(ea_i.size))


def pack_aero(aero_configs):
    """The aerodynamic tables as the compiled models read them (the 6DOF kernel and the predictive model):
    (ae_mach (C, nM), ae_alpha (C, nA), ae_tab (C, 3, nM, nA) CA/CN/xcp, ae_cd (C, nM), ae_s (C, 8) = (S_ref,
    b_ref, c_ref, Clp, Cmq, Cnr, cubic, clamp), ae_n (C, 2) table sizes); shorter tables are zero-padded."""
    C = len(aero_configs)
    nM = max([a.mach.size for a in aero_configs] + [2])
    nA = max([a.alpha_rad.size for a in aero_configs] + [2])
    ae_mach = np.zeros((max(C, 1), nM))
    ae_alpha = np.zeros((max(C, 1), nA))
    ae_tab = np.zeros((max(C, 1), 3, nM, nA))
    ae_cd = np.zeros((max(C, 1), nM))
    ae_s = np.zeros((C, 8))
    ae_n = np.zeros((max(C, 1), 2), np.int64)
    for c, a in enumerate(aero_configs):
        m, n = a.mach.size, a.alpha_rad.size
        ae_mach[c, :m] = a.mach
        ae_alpha[c, :n] = a.alpha_rad
        ae_tab[c, 0, :m, :n] = a.CA
        ae_tab[c, 1, :m, :n] = a.CN
        ae_tab[c, 2, :m, :n] = a.xcp_m
        ae_cd[c, :m] = a.CD
        ae_s[c] = (a.S_ref_m2, a.b_ref_m, a.c_ref_m, a.Clp, a.Cmq, a.Cnr, 1.0 if a.interp == "cubic" else 0.0,
                   1.0 if a.out_of_table == "clamp" else 0.0)
        ae_n[c] = (m, n)
    return ae_mach, ae_alpha, ae_tab, ae_cd, ae_s, ae_n


def _log_steps(v):
    """ln v_i+1 - ln v_i per node (0 at the last)."""
    return np.append(np.diff(np.log(v)), 0.0)


def _pack_atmosphere(atm):
    tab = atm.table()
    T = np.asarray(tab.T, float)
    n = T.size
    p = np.maximum(np.asarray(tab.p, float), 1e-300)
    rho = np.maximum(np.asarray(tab.rho, float), 1e-300)
    # (n, 6), a row per node: T, a, and for the kernel's log-linear interpolation p_i, ln p_i+1 - ln p_i, rho_i,
    # ln rho_i+1 - ln rho_i (last node: step 0); a node's values in one row, so that the derivative's reads of two
    # adjacent nodes touch one or two cache lines (a table of rows per quantity: six)
    atm_tab = np.ascontiguousarray(np.column_stack([T, np.asarray(tab.a, float), p, _log_steps(p), rho,
                                                    _log_steps(rho)]))
    inv_r0 = 0.0 if not np.isfinite(tab.r0_m) else 1.0 / tab.r0_m
    x_top = tab.h_top_m * 1.0 / (1.0 + tab.h_top_m * inv_r0)
    atm_s = np.array([tab.h0_m, tab.dh_m, x_top, float(n), inv_r0])
    return atm_s, atm_tab


def _pack_winds(winds, n):
    tabs = []
    for w in winds:
        if w is None:
            tabs.append(None)
        else:
            tabs.append(w.table())
    nw = max([t.alt_m.size for t in tabs if t is not None] + [2])
    w_alt = np.zeros((n, nw))
    w_ne = np.zeros((n, nw, 2))
    w_n = np.zeros(n, np.int64)
    for i in range(n):
        t = tabs[i if len(tabs) > 1 else 0]
        if t is None:
            continue
        k = t.alt_m.size
        w_alt[i, :k] = t.alt_m
        w_ne[i, :k, 0] = t.north_m_s
        w_ne[i, :k, 1] = t.east_m_s
        w_n[i] = k
    return w_alt, w_ne, w_n


# ----------------------------------------------------------------------------- executive
# The loop state of a compiled executive (int64 array ``ctl``; ``gnc.fsw.compiled_executive``): step counter, frame counter,
# records written, running trajectories, stage of the frame (0: next frame, 1: resume after the flight software's
# Python set-up, 2: the first frame, at t0), why it returned (F_* bits), frames before a progress callback (-1:
# none), last step, record capacity, steps per frame, frames per record, state columns of the IMU increments and
# deflections, engine groups, parallel advance, parallel outputs, actuators (gimbals).
(C_K, C_FRAME, C_REC, C_ALIVE, C_STAGE, C_FLAGS, C_LEFT, C_KFINAL, C_NREC, C_DIV, C_RDIV, C_IS, C_ID, C_NG, C_PAR,
 C_OPAR, C_NA, C_N) = range(18)
# why it returned: kernel events to collect, flight-software events, non-finite commands, flight-software stops,
# the flight software's set-up (stage 1: inside the frame; stage 0: its events), sensor noise to draw, records
# to grow, the end, a progress callback
F_EVK, F_FSWEV, F_NONFIN, F_STOP, F_ENGAGE, F_NOISE, F_GROW, F_DONE, F_YIELD = (1 << i for i in range(9))


@njit(cache=True, nogil=True)
def _take_commands(d, on, ucmd, cut_t, t_now, src):
    """If every deflection command d (N,D,2) [rad] is finite: copy it into the actuator commands, ucmd[:, a] =
    d[:, src[a]] (src (A,): the actuator itself, or its group for a command given per group) and book the
    engine-off commands (on (N,G) False) as cutoff at t_now in cut_t (the earlier time wins); return True.
    Otherwise change nothing and return False (the caller then stops the offending runs)."""
    n, D = d.shape[0], d.shape[1]
    G = on.shape[1]
    for i in range(n):
        for g in range(D):
            if not (math.isfinite(d[i, g, 0]) and math.isfinite(d[i, g, 1])):
                return False
    for i in range(n):
        for a in range(src.shape[0]):
            ucmd[i, a, 0] = d[i, src[a], 0]
            ucmd[i, a, 1] = d[i, src[a], 1]
        for g in range(G):
            if not on[i, g] and t_now < cut_t[i, g]:
                cut_t[i, g] = t_now
    return True


@njit(cache=True, nogil=True)
def take_commands(d, on, ucmd, cut_t, t_now, src, status, bad):
    """The executive's take of the flight software's commands: ``_take_commands``; where a deflection is not
    finite, the runs with one that are still running get status ``ST_NONFINITE`` (and bad[i] = True: the caller
    books the event), the non-finite deflections are taken as 0 and the engine-off commands are booked.
    Returns the number of runs stopped."""
    if _take_commands(d, on, ucmd, cut_t, t_now, src):
        return 0
    n, D, G = d.shape[0], d.shape[1], on.shape[1]
    n_bad = 0
    for i in range(n):
        ok = True
        for r in range(D):
            if not (math.isfinite(d[i, r, 0]) and math.isfinite(d[i, r, 1])):
                ok = False
        for a in range(src.shape[0]):
            for c in range(2):
                v = d[i, src[a], c]
                ucmd[i, a, c] = v if math.isfinite(v) else 0.0
        for g in range(G):
            if not on[i, g] and t_now < cut_t[i, g]:
                cut_t[i, g] = t_now
        if not ok and status[i] == K.RUNNING:
            status[i] = K.ST_NONFINITE
            bad[i] = True
            n_bad += 1
    return n_bad


@njit(cache=True, nogil=True)
def book_cutoff(tc, t0, t_now, cut_t, G):
    """Commanded cutoff times tc (N, 1 or G) [s, absolute] into cut_t[:, :G] (kernel time): the earlier time
    wins, never before t_now; non-finite: none."""
    for i in range(cut_t.shape[0]):
        for g in range(G):
            c = tc[i, 0 if tc.shape[1] == 1 else g] - t0
            if math.isfinite(c):
                if c < t_now:
                    c = t_now
                if c < cut_t[i, g]:
                    cut_t[i, g] = c


class Simulation:
    """A configured 6DOF simulation; ``run`` may be called any number of times.

    vehicle: ``VehicleModel``; earth: ``Earth`` (default WGS-84 with J2); atmosphere: any model with
    ``table()`` (default U.S. Standard Atmosphere 1976); wind: a wind model with ``table()``, or None.
    dt [s]: RK4 step; fsw_dt [s]: flight-software frame, an integer multiple of dt; record_dt [s]: recording
    interval, an integer multiple of fsw_dt. flight_software: a ``FlightSoftware`` (None: commands held at
    zero deflection, engines on); sensors: a ``Sensors`` model (default ideal).
    alt_min_m: a descending trajectory below this height stops with 'ground impact' (None: never);
    stop_on_burnout: stop a trajectory when all its engine groups are off (and no ignition is still to come).
    sequence: a ``flightsim.sequence.Sequence`` of ignition, cutoff, jettison and coast events (None: every
    group with propellant burns from the start, elements leave only at their own depletion).
    executive: 'auto' (default): the frames run in one compiled loop when the flight software and the sensors
    offer a compiled form (``compiled_executive(sensors)``, e.g. ``gnc.fsw.compiled_executive``), else in the Python loop;
    'python': always the Python loop; 'compiled': the compiled loop or an InputError. Both give the same
    trajectories (the compiled loop calls the same compiled functions in the same order).
    """

    def __init__(self, vehicle: VehicleModel, earth: Earth | None = None, atmosphere=None, wind=None,
                 dt: float = 0.01, fsw_dt: float = 0.1, record_dt: float | None = None,
                 flight_software: FlightSoftware | None = None, sensors: Sensors | None = None,
                 alt_min_m: float | None = 0.0, stop_on_burnout: bool = False, threads: int | None = None,
                 sequence=None, executive: str = "auto"):
        if not isinstance(vehicle, VehicleModel):
            raise InputError("vehicle", type(vehicle).__name__, "a flightsim.vehicle.VehicleModel")
        self.vehicle = vehicle
        self.earth = earth or Earth.wgs84()
        if atmosphere is None:
            from .atmosphere import US76
            atmosphere = US76()
        self.atmosphere = atmosphere
        self.wind = wind
        self.dt = check_range("simulation.dt", dt, 1e-5, 60.0)
        self.fsw_dt = check_range("simulation.fsw_dt", fsw_dt, self.dt, 600.0)
        div = self.fsw_dt / self.dt
        if abs(div - round(div)) > 1e-9 * div:
            raise InputError("simulation.fsw_dt", fsw_dt,
                             f"an integer multiple of dt = {dt} s (e.g. {round(div) * dt:g} s)")
        self.divider = int(round(div))
        record_dt = self.fsw_dt if record_dt is None else record_dt
        rdiv = check_positive("simulation.record_dt", record_dt) / self.fsw_dt
        if abs(rdiv - round(rdiv)) > 1e-9 * max(rdiv, 1.0) or round(rdiv) < 1:
            raise InputError("simulation.record_dt", record_dt, f"an integer multiple of fsw_dt = {self.fsw_dt} s")
        self.record_div = int(round(rdiv))
        if flight_software is not None and not isinstance(flight_software, FlightSoftware):
            raise InputError("simulation.flight_software", type(flight_software).__name__,
                             "an object with reset(n, t0) and step(t, meas) -> Commands")
        self.flight_software = flight_software
        self.sensors = sensors or IdealSensors()
        if not isinstance(self.sensors, Sensors):
            raise InputError("simulation.sensors", type(self.sensors).__name__,
                             "an object with reset(n, seed) and measure(truth) -> Measurements")
        if executive not in ("auto", "python", "compiled"):
            raise InputError("simulation.executive", executive, "'auto', 'python' or 'compiled'")
        self.executive = executive
        self.alt_min_m = alt_min_m
        self.stop_on_burnout = stop_on_burnout
        self.threads = threads
        from .sequence import Sequence
        if sequence is not None and not isinstance(sequence, Sequence):
            raise InputError("simulation.sequence", type(sequence).__name__, "a flightsim.sequence.Sequence")
        self.sequence = sequence
        if sequence is not None:
            sequence.compile(vehicle)               # names checked now, where the input enters
        self._veh = _pack_vehicle(vehicle)
        self._atm = _pack_atmosphere(self.atmosphere)
        nE, nA = self._veh["nE"], self._veh["nA"]
        self.state_names = (STATE_NAMES_BASE + tuple(f"prop_{e.name}_kg" for e in vehicle.elements)
                            + tuple(f"delta_{nm}_{ax}_rad" for nm in vehicle.actuator_names for ax in ("pitch", "yaw"))
                            + ("dv_sensed_x_m_s", "dv_sensed_y_m_s", "dv_sensed_z_m_s", "dtheta_x_rad",
                               "dtheta_y_rad", "dtheta_z_rad"))
        self.nx = 13 + nE + 2 * nA + 6
        # which command row drives each actuator: its own (commands per actuator) or its group's (per group)
        self._src_act = np.arange(nA, dtype=np.int64)
        self._src_grp = np.ascontiguousarray(vehicle.actuator_group)

    # -- the run -----------------------------------------------------------------------------
    def run(self, initial: InitialState, t_final: float, wind=None, gust_ned=None, gust_dt: float = 0.1,
            multipliers: dict | None = None, seed=None, progress=None, deltas: VehicleDeltas | None = None,
            record=None) -> SimResult:
        """Fly N trajectories from ``initial`` until ``t_final`` [s] or their stop conditions.

        wind: overrides the simulation's wind: one model for all, or a sequence of N models.
        gust_ned: (N, nT, 3) [m/s] time series of gust velocities (NED) sampled every ``gust_dt`` from t = 0,
            added to the wind (e.g. Dryden turbulence from ``flightsim.turbulence``).
        multipliers: per-trajectory dispersion factors, each (N,) or scalar: ``thrust``, ``mdot``, ``CA``, ``CN``.
        deltas: per-trajectory departures of the flown vehicle from its model (``flightsim.deltas.VehicleDeltas``:
            per-group thrust and mass-flow scales and misalignments, per-element dry mass and centre-of-mass
            offsets, centre-of-pressure shift); the flight software does not know them.
        seed: passed to ``sensors.reset``. progress: callable(t) invoked every recorded frame (progress bars).
        record: names of the state and output channels to record (``state_names``, ``flightsim.kernel.Y_NAMES``;
            None: all); the result's x and y hold those columns in this order of kinds (states, then outputs).
            A Monte Carlo that reads a few channels keeps a fraction of the memory.
        """
        wall0 = _time.perf_counter()
        if not isinstance(initial, InitialState):
            raise InputError("initial", type(initial).__name__, "a flightsim.sim.InitialState")
        n = initial.n
        t0 = initial.t0_s
        t_final = check_range("run.t_final", t_final, t0, t0 + 1e7)
        v, veh = self.vehicle, self._veh
        nE, nG = veh["nE"], veh["nG"]
        x = np.zeros((n, self.nx))
        x[:, 0:3] = initial.r_I
        x[:, 3:6] = initial.v_I
        x[:, 6:10] = initial.q_BI
        x[:, 10:13] = initial.omega_B
        if initial.prop_kg is not None:
            if initial.prop_kg.shape[1] != nE:
                raise InputError("initial_state.prop_kg.shape", initial.prop_kg.shape, f"(N, {nE})")
            for e, el in enumerate(v.elements):
                top = el.prop_kg[-1]
                if np.any(initial.prop_kg[:, e] > top):
                    raise InputError(f"initial_state.prop_kg[:, {e}] ({el.name})", float(initial.prop_kg[:, e].max()),
                                     f"[0, {top:g}] kg (the element's table)")
            x[:, 13:13 + nE] = initial.prop_kg
        else:
            x[:, 13:13 + nE] = [e.prop_initial_kg for e in v.elements]
        disc = np.zeros((n, 3 + nG + nE), np.int64)
        # a group drawing from an empty tank does not start (it would otherwise burn until the first step boundary)
        for g, grp in enumerate(v.engine_groups):
            disc[:, 3 + g] = x[:, 13 + grp.element] > 0.0
        disc[:, 3 + nG:] = 1
        if self.sequence is not None:
            act_i, act_f, act_t0 = self.sequence.compile(v, t0)
            for g in self.sequence.ignited_groups(v):       # groups with an ignition event wait for it
                disc[:, 3 + g] = 0
        else:
            from .sequence import no_sequence
            act_i, act_f, act_t0 = no_sequence()
        act_t = np.empty((n, act_t0.size))
        act_t[:] = act_t0
        act_g = np.full((n, act_t0.size), np.nan)
        earth_p = self.earth.params.copy()
        earth_p[5] = initial.earth_rotation_angle_rad
        # jettison already-empty elements? No: the user's initial state defines what is attached.
        nA = veh["nA"]
        ucmd = np.zeros((n, max(nA, 1), 2))
        cut_t = np.full((n, max(nG, 1)), np.inf)
        pm = run_parameters(v, n, multipliers, deltas)
        winds = self.wind if wind is None else wind
        if winds is None or not isinstance(winds, (list, tuple)):
            winds = [winds]
        if len(winds) not in (1, n):
            raise InputError("run.wind", f"{len(winds)} models", f"1 or N = {n}")
        w_alt, w_ne, w_n = _pack_winds(winds, n)
        if gust_ned is not None:
            gust = check_finite("run.gust_ned", gust_ned)
            if gust.ndim != 3 or gust.shape[0] != n or gust.shape[2] != 3:
                raise InputError("run.gust_ned.shape", gust.shape, f"({n}, nT, 3)")
            gust_s = np.array([0.0, check_positive("run.gust_dt", gust_dt), float(gust.shape[1])])
        else:
            gust = np.zeros((n, 1, 3))
            gust_s = np.array([0.0, 1.0, 0.0])
        gust = np.ascontiguousarray(gust)
        k_final = int(math.floor((t_final - t0) / self.dt + 1e-9))
        stop_s = np.array([float(k_final), -1e31 if self.alt_min_m is None else float(self.alt_min_m),
                           1.0 if self.stop_on_burnout else 0.0])
        ev = np.zeros((n, 64, 4))
        ev_n = np.zeros(n, np.int64)
        atm_s, atm_tab = self._atm
        args_tail = (veh["mp_bp"], veh["mp_rows"], veh["mp_n"], veh["el_i"], veh["eg_i"], veh["eg_f"],
                     veh["ea_i"], veh["ea_f"], veh["ae_mach"], veh["ae_alpha"], veh["ae_tab"], veh["ae_cd"], veh["ae_s"], veh["ae_n"],
                     atm_s, atm_tab, w_alt, w_ne, w_n, gust, gust_s, earth_p, nE, nG, act_i, act_f, act_t, act_g)
        out_tail = (veh["mp_bp"], veh["mp_rows"], veh["mp_n"], veh["eg_i"], veh["eg_f"], veh["ea_i"], veh["ea_f"],
                    veh["ae_mach"],
                    veh["ae_alpha"], veh["ae_tab"], veh["ae_cd"], veh["ae_s"], veh["ae_n"], atm_s, atm_tab,
                    w_alt, w_ne, w_n, gust, gust_s, earth_p, nE, nG)
        fsw = self.flight_software
        sens = self.sensors
        sens.reset(n, seed)
        if fsw is not None:
            fsw.reset(n, t0)
        n_frames = -(-k_final // self.divider)
        n_rec = n_frames // self.record_div + 2
        xcols, ycols = self._record_columns(record)
        rec_t = np.empty(n_rec)
        tele: dict[str, np.ndarray] = {}   # name -> (n_rec, N) while recording (a row per record), (N, K) at the end
        y = np.zeros((n, K.NY))
        events: list[dict] = []
        t_end = np.full(n, np.nan)
        iS = 13 + nE + 2 * nA
        iD = 13 + nE
        import numba
        if self.threads is not None and n >= 4:
            numba.set_num_threads(int(self.threads))
        # the parallel advance and outputs only with more than one numba thread: with one (a Monte Carlo worker on
        # its own core) the serial loop does the same arithmetic per trajectory (bit-identical) without the
        # threading layer's dispatch and per-run scratch allocation each frame, and a worker started by fork never
        # enters the parent's OpenMP runtime (GNU OpenMP is not fork-safe)
        multi = numba.get_num_threads() > 1
        use_par = n >= 4 and multi
        advance = K.advance_parallel if use_par else K.advance_serial
        outputs = K.outputs_parallel if (n >= 64 and multi) else K.outputs
        k = 0
        rec_i = 0
        frame = 0
        self._t0 = t0
        dt, divider, record_div, running = self.dt, self.divider, self.record_div, K.RUNNING
        run_status = disc[:, 0]       # view: the kernel writes the status codes in place
        alive = disc[:, 0] == K.RUNNING
        n_alive = int(np.count_nonzero(alive))
        eng = self._compiled_engine(fsw, sens, n)
        if eng is not None:
            # the compiled loop writes every record row (NaN for the runs that had stopped): uninitialised arrays,
            # whose pages past the last record are never touched (the previous run's when nothing holds them)
            rec_x, rec_y = self._record_arrays(n, n_rec, xcols.size, ycols.size)
        else:
            rec_x = np.full((n, n_rec, self.nx), np.nan)
            rec_y = np.full((n, n_rec, K.NY), np.nan)
        if eng is not None:           # every frame, the first included, in the compiled loop
            kst = dict(k=k, frame=frame, rec_i=rec_i, n_alive=n_alive, k_final=k_final, n_rec=n_rec, iS=iS, iD=iD,
                       nG=nG, nA=nA, use_par=use_par, out_par=n >= 64 and multi)
            k, rec_i, rec_t, rec_x, rec_y, tele = self._run_compiled(
                eng, kst, alive, x, disc, ucmd, cut_t, pm, ev, ev_n, stop_s, y, args_tail, out_tail, rec_t, rec_x,
                rec_y, events, t_end, progress, xcols, ycols)
            # reused by the next run once this one's result is gone: the arrays that own the memory (a run
            # of fewer trajectories flies in the first rows of a bigger spare)
            self._rec_spare = tuple(r if r.base is None else r.base for r in (rec_x, rec_y))
            n_alive = 0
        else:
            # outputs at t = 0, first commands
            outputs(0, self.dt, x, disc, ucmd, pm, y, *out_tail)
            cmd = self._fsw_step(fsw, sens, t0, x, y, disc, iS, iD, nA, nG, n, events)
            if cmd is not None:
                self._apply(cmd, ucmd, cut_t, disc, n, nG, 0, events)
            rec_t[0] = t0
            rec_x[:, 0] = x
            rec_y[:, 0] = y
            self._record_tele(fsw, tele, 0, n, n_rec)
            rec_i = 1
            alive = disc[:, 0] == K.RUNNING
            n_alive = int(np.count_nonzero(alive))
        idx = np.nonzero(alive)[0].astype(np.int64)
        # per-frame cost matters (about 5,000 frames in an ascent to orbit): the index of the running
        # trajectories is rebuilt only when one stops, and the all-running case records without masks
        while k < k_final and n_alive:
            nsteps = min(divider, k_final - k)
            advance(idx, nsteps, k, dt, x, disc, ucmd, cut_t, pm, ev, ev_n, stop_s, *args_tail)
            k += nsteps
            frame += 1
            t = t0 + k * dt
            if np.count_nonzero(ev_n):
                self._collect_events(ev, ev_n, events, t_end)
            outputs(k, dt, x, disc, ucmd, pm, y, *out_tail)
            cmd = self._fsw_step(fsw, sens, t, x, y, disc, iS, iD, nA, nG, n, events)
            if cmd is not None:
                self._apply(cmd, ucmd, cut_t, disc, n, nG, k, events, t_end)
            was_alive, was_all = alive, n_alive == n
            alive = run_status == running
            n_new = int(np.count_nonzero(alive))
            stopped_now = n_new != n_alive
            if stopped_now:
                n_alive = n_new
                idx = np.nonzero(alive)[0].astype(np.int64)
            # a run that stops gets its last frame recorded out of cadence (only in the frame where it stopped,
            # so one early failure does not make the whole batch record every frame)
            if frame % record_div == 0 or stopped_now or k >= k_final:
                rec_t[rec_i] = t
                if was_all:
                    rec_x[:, rec_i] = x
                    rec_y[:, rec_i] = y
                    self._record_tele(fsw, tele, rec_i, n, n_rec)
                else:
                    rec_x[was_alive, rec_i] = x[was_alive]
                    rec_y[was_alive, rec_i] = y[was_alive]
                    self._record_tele(fsw, tele, rec_i, n, n_rec, was_alive)
                rec_i += 1
                if rec_i >= n_rec:  # grow (stops recorded out of cadence)
                    rec_t = np.concatenate([rec_t, np.empty(n_rec)])
                    rec_x = np.concatenate([rec_x, np.full((n, n_rec, self.nx), np.nan)], axis=1)
                    rec_y = np.concatenate([rec_y, np.full((n, n_rec, K.NY), np.nan)], axis=1)
                    for key in tele:
                        tele[key] = np.concatenate([tele[key], np.full((n_rec, n), np.nan)], axis=0)
                    n_rec *= 2
                if progress is not None:
                    progress(t)
            x[:, iS:iS + 6] = 0.0   # IMU increments are per frame (recorded above with the frame)
        # whatever is still running reached t_final
        for i in np.nonzero(disc[:, 0] == K.RUNNING)[0]:
            disc[i, 0] = K.ST_TFINAL
            t_end[i] = t0 + k * self.dt
        t_end = np.where(np.isnan(t_end), t0 + k * self.dt, t_end)
        status = disc[:, 0].copy()
        reason = tuple(K.STATUS_NAMES[int(s)] for s in status)
        events.sort(key=lambda e: (e["t"], e["run"]))
        tele = {kk: np.ascontiguousarray(vv[:rec_i].T) for kk, vv in tele.items()}
        rx, ry = rec_x[:, :rec_i], rec_y[:, :rec_i]
        if eng is None and record is not None:      # the Python executive records everything
            rx, ry = rx[:, :, xcols], ry[:, :, ycols]
        return SimResult(rec_t[:rec_i].copy(), rx, ry, tuple(self.state_names[c] for c in xcols), tele,
                         status, reason, t_end, tuple(events), disc[:, 2].copy(),
                         _time.perf_counter() - wall0, x.copy(), tuple(K.Y_NAMES[c] for c in ycols))

    def _record_arrays(self, n, n_rec, nxc, nyc):
        """Uninitialised record arrays (n, n_rec, nxc) and (n, n_rec, nyc) for the compiled loop: the previous
        run's if their shapes agree and nothing else holds them any more (its SimResult and every view of its
        records gone: a view keeps a reference to the array it was taken from), else new ones. Reuse spares the
        page faults and the kernel's zeroing of memory touched for the first time: a Monte Carlo batch of 125
        writes 120-170 MB of records, and that first touch was about 8 % of a worker's CPU (perf, tenth
        session). The contents never carry over: the loop writes every row it returns. Between runs the spare
        costs the memory of one run's records (the run's result, while kept, holds them anyway)."""
        spare = self.__dict__.pop("_rec_spare", None)
        if spare is not None:
            a, b = spare
            del spare
            # references: the name here and getrefcount's argument; one more is a result or view still alive
            # (a view of the first rows holds the array it was taken from). A run of fewer trajectories (a
            # study's last, split batches) takes the first n rows: C-contiguous like a new array
            if (a.ndim == 3 and b.ndim == 3 and a.shape[0] >= n and a.shape[1:] == (n_rec, nxc)
                    and b.shape[0] == a.shape[0] and b.shape[1:] == (n_rec, nyc) and a.flags.c_contiguous
                    and b.flags.c_contiguous and sys.getrefcount(a) == 2 and sys.getrefcount(b) == 2):
                return (a, b) if a.shape[0] == n else (a[:n], b[:n])
            del a, b
        return np.empty((n, n_rec, nxc)), np.empty((n, n_rec, nyc))

    def __getstate__(self):
        """Pickled without the spare record arrays (``_record_arrays``)."""
        d = dict(self.__dict__)
        d.pop("_rec_spare", None)
        return d

    def _record_columns(self, record):
        """(state columns, output columns) to record, int64 arrays, from the channel names (None: all)."""
        if record is None:
            return np.arange(self.nx, dtype=np.int64), np.arange(K.NY, dtype=np.int64)
        names = list(record)
        bad = [nm for nm in names if nm not in K.YI and nm not in self.state_names]
        if bad:
            raise InputError("run.record", bad, f"channels of the state ({', '.join(self.state_names)}) or outputs "
                             f"({', '.join(K.Y_NAMES)})")
        xc = [c for c, nm in enumerate(self.state_names) if nm in names]
        yc = [c for c, nm in enumerate(K.Y_NAMES) if nm in names]
        return np.array(xc, np.int64), np.array(yc, np.int64)

    # -- the compiled executive ------------------------------------------------------------------
    def _compiled_engine(self, fsw, sens, n):
        """The flight software's compiled loop (``compiled_executive(sensors)``) if it has one for these sensors
        and telemetry and the executive is not 'python'; else None."""
        if self.executive == "python" or fsw is None:
            return None
        # looked up on the class: a wrapper that forwards attributes to the flight software it wraps (and does
        # its own work in step) has no compiled form
        make = getattr(type(fsw), "compiled_executive", None)
        eng = make(fsw, sens) if make is not None else None
        keys = list(fsw.telemetry()) if hasattr(fsw, "telemetry") else []
        src = eng.tele_sources(keys) if eng is not None else None
        if src is None:
            if self.executive == "compiled":
                raise InputError("simulation.executive", "compiled",
                                 f"a flight software and sensors with a compiled form ({type(fsw).__name__}, "
                                 f"{type(sens).__name__} have none)")
            return None
        eng.start(n, self._veh["nG"], src, self._veh["nA"], self._src_act, self._src_grp)
        eng.tele_names = keys
        return eng

    def _run_compiled(self, eng, kst, alive, x, disc, ucmd, cut_t, pm, ev, ev_n, stop_s, y, args_tail, out_tail,
                      rec_t, rec_x, rec_y, events, t_end, progress, xcols, ycols):
        """The frames after the first in the compiled loop ``eng`` (same order and results as the Python loop of
        ``run``); Python only for events, stops, the flight software's set-ups, record growth and progress."""
        n = x.shape[0]
        keys = eng.tele_names
        n_rec = kst["n_rec"]
        tele3 = np.empty((len(keys), n_rec, n))         # every row written by the loop (rec_x above)
        ctl = np.zeros(C_N, np.int64)
        for c, v in ((C_K, kst["k"]), (C_FRAME, kst["frame"]), (C_REC, kst["rec_i"]), (C_ALIVE, kst["n_alive"]),
                     (C_KFINAL, kst["k_final"]), (C_NREC, n_rec), (C_DIV, self.divider), (C_RDIV, self.record_div),
                     (C_IS, kst["iS"]), (C_ID, kst["iD"]), (C_NG, kst["nG"]), (C_NA, kst["nA"]), (C_PAR, kst["use_par"]),
                     (C_OPAR, kst["out_par"])):
            ctl[c] = v
        ctl[C_STAGE] = 2                               # the first frame, at t0, is compiled too
        fl = np.array([self._t0, self.dt, self.fsw_dt])
        alive = np.array(alive, np.bool_)
        bad = np.zeros(n, np.bool_)
        stop_new = np.zeros(n, np.int8)
        every = max(1, int(round(1.0 / self.fsw_dt))) if progress is not None else -1
        while True:
            ctl[C_LEFT] = every
            eng.frames(ctl, fl, alive, x, disc, ucmd, cut_t, pm, ev, ev_n, stop_s, y, args_tail, out_tail, rec_t,
                       rec_x, rec_y, tele3, bad, stop_new, xcols, ycols)
            flags = int(ctl[C_FLAGS])
            k = int(ctl[C_K])
            t = self._t0 + k * self.dt
            # the first frame books no end time (as in the Python executive)
            t_end_now = t_end if ctl[C_FRAME] else np.full(n, np.nan)
            if flags & F_ENGAGE and ctl[C_STAGE] == 1:
                eng.engage(t)                # the rest of the frame follows in the next call
                continue
            if flags & F_NOISE:
                eng.refill()
            if flags & F_EVK:
                self._collect_events(ev, ev_n, events, t_end)
            if flags & F_NONFIN:
                for i in np.nonzero(bad)[0]:
                    events.append({"t": t, "run": int(i), "name": "stop",
                                   "detail": "non-finite gimbal command from flight software"})
                    t_end_now[i] = t
                bad[:] = False
            if flags & (F_FSWEV | F_ENGAGE):
                for i, name, detail in eng.frame_events(flags):
                    events.append({"t": t, "run": int(i), "name": str(name), "detail": detail})
            if flags & F_STOP:
                eng.on_stop(stop_new != 0)
                for i in np.nonzero(stop_new == 2)[0]:
                    events.append({"t": t, "run": int(i), "name": "stop", "detail": K.STATUS_NAMES[K.ST_FSW]})
                    t_end_now[i] = t
                stop_new[:] = 0
            if flags & F_GROW:
                rec_t = np.concatenate([rec_t, np.empty(n_rec)])
                rec_x = np.concatenate([rec_x, np.empty((n, n_rec, rec_x.shape[2]))], axis=1)
                rec_y = np.concatenate([rec_y, np.empty((n, n_rec, rec_y.shape[2]))], axis=1)
                tele3 = np.concatenate([tele3, np.empty((len(keys), n_rec, n))], axis=1)
                n_rec *= 2
                ctl[C_NREC] = n_rec
            if progress is not None and not flags & F_NOISE:
                progress(t)
            if flags & F_DONE:
                break
        rec_i = int(ctl[C_REC])
        return k, rec_i, rec_t, rec_x, rec_y, {kk: tele3[c] for c, kk in enumerate(keys)}

    # -- helpers -------------------------------------------------------------------------------
    def _fsw_step(self, fsw, sens, t, x, y, disc, iS, iD, nA, nG, n, events):
        if fsw is None:
            return None
        xc = x.copy()      # one private copy of the truth state; the FrameTruth fields are views of it
        truth = FrameTruth(t, self.fsw_dt, xc[:, 0:3], xc[:, 3:6], xc[:, 6:10], xc[:, 10:13], xc[:, iS:iS + 3],
                           xc[:, iS + 3:iS + 6], xc[:, iD:iD + 2 * nA].reshape(n, nA, 2),
                           disc[:, 3:3 + nG].astype(bool), y[:, _I_ALT].copy())
        meas = sens.measure(truth)
        cmd = fsw.step(t, meas)
        if not isinstance(cmd, Commands):
            raise TypeError(f"flight software step() returned {type(cmd).__name__}, expected flightsim.fsw.Commands")
        return cmd

    def _apply(self, cmd: Commands, ucmd, cut_t, disc, n, nG, k, events, t_end=None):
        if nG:
            d = cmd.delta_cmd
            if type(d) is not np.ndarray or d.dtype != np.float64:
                d = np.asarray(d, float)
            nA = self._veh["nA"]
            if d.shape == (n, nA, 2):
                src = self._src_act
            elif d.shape == (n, nG, 2):
                src = self._src_grp          # one command per group: every actuator of the group takes it
            else:
                raise ValueError(f"Commands.delta_cmd has shape {d.shape}, expected ({n}, {nA}, 2) (per actuator)"
                                 f" or ({n}, {nG}, 2) (per engine group)")
            t_now = k * self.dt              # kernel time (since the run start)
            on = cmd.engine_on
            if type(on) is not np.ndarray or on.dtype != np.bool_:
                on = np.asarray(on, bool)
            if on.shape != (n, nG):
                on = np.broadcast_to(on, (n, nG))
            bad = np.zeros(n, np.bool_)
            if take_commands(d, on, ucmd, cut_t, t_now, src, disc[:, 0], bad):
                for i in np.nonzero(bad)[0]:
                    events.append({"t": self._t0 + k * self.dt, "run": int(i), "name": "stop",
                                   "detail": "non-finite gimbal command from flight software"})
                    if t_end is not None:
                        t_end[i] = self._t0 + k * self.dt
            if cmd.cutoff_time_s is not None:
                tc = np.ascontiguousarray(np.broadcast_to(np.asarray(cmd.cutoff_time_s, float), (n, nG)))
                book_cutoff(tc, self._t0, t_now, cut_t, nG)
        for ev in cmd.events:
            i, name, detail = ev
            events.append({"t": self._t0 + k * self.dt, "run": int(i), "name": str(name), "detail": detail})
        if cmd.stop is not None and np.any(cmd.stop):
            st = np.asarray(cmd.stop, bool) & (disc[:, 0] == K.RUNNING)
            for i in np.nonzero(st)[0]:
                disc[i, 0] = K.ST_FSW
                events.append({"t": self._t0 + k * self.dt, "run": int(i), "name": "stop",
                               "detail": K.STATUS_NAMES[K.ST_FSW]})
                if t_end is not None:
                    t_end[i] = self._t0 + k * self.dt

    def _collect_events(self, ev, ev_n, events, t_end):
        v = self.vehicle
        seq = self.sequence.events if self.sequence is not None else ()
        for i in np.nonzero(ev_n)[0]:
            for j in range(ev_n[i]):
                _, code, idx, t_rel = ev[i, j]
                code, idx = int(code), int(idx)
                t = self._t0 + t_rel                # exact event time (inside a step where it happened there)
                if code == K.EV_SEQUENCE:
                    se = seq[idx]
                    detail = f"{se.name}: {se.action}" + (f" '{se.target}'" if se.target else "")
                elif code == K.EV_CONDITION:
                    se = seq[idx]
                    q, side, val = se.when
                    detail = f"{se.name}: {q} {side} {val:g}"
                elif code == K.EV_DEPLETION:
                    detail = f"engine group '{v.engine_groups[idx].name}' propellant depleted"
                elif code == K.EV_JETTISON:
                    detail = f"element '{v.elements[idx].name}' jettisoned"
                elif code == K.EV_CUTOFF:
                    detail = f"engine group '{v.engine_groups[idx].name}' cutoff commanded"
                else:
                    detail = K.STATUS_NAMES[int(idx)]
                    t_end[i] = t
                events.append({"t": t, "run": int(i), "name": K.EVENT_NAMES[int(code)], "detail": detail})
            ev_n[i] = 0

    @staticmethod
    def _record_tele(fsw, tele, j, n, n_rec, mask=None):
        if fsw is None or not hasattr(fsw, "telemetry"):
            return
        for key, val in fsw.telemetry().items():
            a = tele.get(key)
            if a is None:
                a = tele[key] = np.full((n_rec, n), np.nan)     # transposed: a record is one contiguous row
            if mask is None:
                a[j] = val
            else:
                a[j, mask] = np.asarray(val)[mask]
