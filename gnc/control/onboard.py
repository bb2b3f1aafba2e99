"""The flight software's own model of the vehicle (built once before lift-off from the vehicle data).

The flight software does not see the truth mass properties: it schedules them on the time since lift-off from the
nominal propellant depletion (non-throttleable engines with known mass flow), and computes thrust per engine group
from the standard atmosphere at its estimated altitude and the engine-running discretes. Everything is precomputed
into small arrays so the per-frame cost is a few vector operations.
"""

from __future__ import annotations

import math
from collections import namedtuple
from dataclasses import dataclass

import numpy as np
from numba import njit

from flightsim import vehicle as _vehicle_module
from flightsim.errors import InputError, check_positive
from flightsim.tablecache import disk_cached
from flightsim.vehicle import VehicleModel
from gnc.control.attitude import pitch_trim_s
from gnc.fsw.messages import G_MAX
from gnc.scalar import BLOCK_JIT, clip as _clip

def _monotonic_part(a):
    """(S, mach, alpha, CN, xcp) restricted to the angles of attack over which CN increases at every Mach number
    (tables that run to 180 deg fall back to zero normal force beyond ~90 deg; the inverse CN -> alpha used by
    the air data must stay on the rising branch)."""
    CN = np.asarray(a.CN, float)
    rising = np.all(np.diff(CN, axis=1) > 0, axis=0)        # (nA-1,)
    n = 1
    while n < a.alpha_rad.size and rising[n - 1]:
        n += 1
    if n < 3:
        raise InputError(f"aero config '{a.name}'.CN", CN[:, :3].round(4).tolist(),
                         "normal force increasing with alpha over at least the first three breakpoints")
    return (a.S_ref_m2, a.mach.copy(), a.alpha_rad[:n].copy(), CN[:, :n].copy(), np.asarray(a.xcp_m)[:, :n].copy())


# columns of the mass schedule
M_COLS = ("m", "cx", "cy", "cz", "Ixx", "Iyy", "Izz", "Ixz")


@disk_cached("onboard_schedule", sources=(__file__, _vehicle_module.__file__))    # the second process loads it
def _schedule(vehicle, t_tab, dt_tab, keep=frozenset(), drop=frozenset()):
    """Nominal mass schedule (K,8) ``M_COLS``, configuration (K,), time of the first jettison [s] (inf: none) (the exact depletion time)
    and the set of elements jettisoned then. keep: elements never jettisoned (held at their depleted mass); drop: elements
    absent from lift-off (their aerodynamic configuration after jettison applies from the start)."""
    els, grs = vehicle.elements, vehicle.engine_groups
    prop = np.array([e.prop_initial_kg for e in els], float)
    attached = np.array([i not in drop for i in range(len(els))], bool)
    cfg_now = 0
    for i in drop:
        if els[i].aero_config_after_jettison >= 0:
            cfg_now = els[i].aero_config_after_jettison
    rows, cfgs = [], []
    t_first, first = math.inf, set()
    for t in t_tab:
        m, c, J = vehicle.mass_properties(prop, attached)
        rows.append([m, c[0], c[1], c[2], J[0, 0], J[1, 1], J[2, 2], J[0, 2]])
        cfgs.append(cfg_now)
        now = set()
        for ei, e in enumerate(els):
            if not attached[ei]:
                continue
            burn = sum(g.n_engines * g.mdot_kg_s for g in grs if g.element == ei)
            if burn > 0 and prop[ei] > 0:
                t_dep = t + prop[ei] / burn
                prop[ei] = max(prop[ei] - burn * dt_tab, 0.0)
                if prop[ei] == 0.0 and e.jettison_on_depletion and ei not in keep:
                    attached[ei] = False
                    now.add(ei)
                    t_first = min(t_first, float(t_dep)) if not first else t_first
                    if e.aero_config_after_jettison >= 0:
                        cfg_now = e.aero_config_after_jettison
        if now and not first:
            first = now
    return np.array(rows), np.array(cfgs, int), t_first, frozenset(first)


@dataclass(frozen=True)
class OnboardModel:
    """Precomputed onboard vehicle model (SI, body frame of ``flightsim.vehicle``).

    t_tab (K,) [s] since lift-off, step ``dt_tab``; mass (K,8) columns ``M_COLS``; cfg (K,) aero configuration
    index; group arrays (G,): position (G,3) [m], cant_pitch, cant_yaw, limit [rad], Tvac [N] and Aexit [m^2]
    (whole group), tau_act [s] actuator lag; aero: per configuration (S_ref [m^2], mach (nM,), alpha (nA,), CN (nM,nA),
    xcp (nM,nA)); atmosphere table h_tab (H,) [m], p, rho, a (H,).

    Separation on the event: ``t_sep_nominal`` [s] is the first jettison of the nominal schedule (inf: none);
    ``mass_att``/``cfg_att`` the schedule with the elements of that jettison kept attached at every time (held
    at their depleted mass), ``mass_sep``/``cfg_sep`` with them gone at every time. The onboard block flies
    ``mass_att`` until it has detected the separation from the sensed acceleration, then ``mass_sep``; both
    equal ``mass`` on their side of ``t_sep_nominal``, so a separation detected at the nominal time flies the
    nominal schedule. ``sep_groups_on`` (G,): the groups still running after that separation.

    Fields also: dh_tab the altitude step of the atmosphere table [m]; atm (H,3) its rows (p [Pa], rho [kg/m^3],
    a [m/s]); rate_act (G,) actuator rate limits [rad/s]; pos (G,3) the thrust points [m].

    Actuators (gimbals; ``flightsim.vehicle.EngineGroup.mounts_m``): act_group (A,) the group of each, act_pos
    (A,3) its mount point [m] (None: one per group at the group's thrust point). Each has its group's cant,
    limit and actuator, and an equal share of the group's thrust.

    damp (C,3): per aerodynamic configuration the rate-damping moment per unit body rate and unit ``rho V``,
    ``S b^2 Clp / 4, S c^2 Cmq / 4, S b^2 Cnr / 4`` [m^4] (``M_k = damp[c, k] rho V w_k``, the truth's
    ``q S c^2 Cmq w / (2 V)``); None: no damping modelled.
    """

    t_tab: np.ndarray
    dt_tab: float
    mass: np.ndarray
    cfg: np.ndarray
    pos: np.ndarray
    cant_pitch: np.ndarray
    cant_yaw: np.ndarray
    limit: np.ndarray
    Tvac: np.ndarray
    Aexit: np.ndarray
    aero: tuple
    h_tab: np.ndarray
    dh_tab: float
    atm: np.ndarray
    tau_act: np.ndarray | None = None
    rate_act: np.ndarray | None = None
    mass_att: np.ndarray | None = None
    cfg_att: np.ndarray | None = None
    mass_sep: np.ndarray | None = None
    cfg_sep: np.ndarray | None = None
    t_sep_nominal: float = math.inf
    sep_groups_on: np.ndarray | None = None
    act_group: np.ndarray | None = None
    act_pos: np.ndarray | None = None
    damp: np.ndarray | None = None

    @classmethod
    def from_vehicle(cls, vehicle: VehicleModel, atmosphere=None, t_max_s: float = 700.0, dt_tab: float = 0.5,
                     h_max_m: float = 150e3, dh_m: float = 100.0) -> "OnboardModel":
        """Nominal schedule from the vehicle data: all groups run from lift-off until their element is empty."""
        if not isinstance(vehicle, VehicleModel):
            raise InputError("vehicle", type(vehicle).__name__, "a flightsim.vehicle.VehicleModel")
        if not vehicle.engine_groups:
            raise InputError("vehicle.engine_groups", 0, ">= 1 engine group (the attitude control needs gimbals)")
        if atmosphere is None:
            from flightsim.atmosphere import US76
            atmosphere = US76()
        dt_tab = check_positive("dt_tab", dt_tab)
        els, grs = vehicle.elements, vehicle.engine_groups
        t_tab = np.arange(0.0, t_max_s + dt_tab, dt_tab)
        mass, cfg, t_sep, first_set = _schedule(vehicle, t_tab, dt_tab)
        if first_set:
            mass_att, cfg_att, _, _ = _schedule(vehicle, t_tab, dt_tab, keep=first_set)
            mass_sep, cfg_sep, _, _ = _schedule(vehicle, t_tab, dt_tab, drop=first_set)
        else:
            mass_att, cfg_att, mass_sep, cfg_sep = mass, cfg, mass, cfg
        aero = tuple(_monotonic_part(a) for a in vehicle.aero_configs)
        h = np.arange(0.0, h_max_m + dh_m, dh_m)
        _T, p, rho, a_s = (np.asarray(v, float) for v in atmosphere.properties(h))
        return cls(t_tab, dt_tab, mass, cfg,
                   np.array([g.position_m for g in grs], float), np.array([g.cant_pitch_rad for g in grs]),
                   np.array([g.cant_yaw_rad for g in grs]), np.array([g.gimbal_limit_rad for g in grs]),
                   np.array([g.n_engines * g.thrust_vac_N for g in grs]),
                   np.array([g.n_engines * g.exit_area_m2 for g in grs]), aero, h, float(dh_m),
                   np.stack([p, rho, a_s], axis=1), np.array([g.actuator_tau_s for g in grs], float),
                   np.array([g.actuator_rate_rad_s for g in grs], float), mass_att, cfg_att, mass_sep, cfg_sep,
                   t_sep, np.array([g.element not in first_set for g in grs], bool), vehicle.actuator_group,
                   np.concatenate([g.actuator_positions_m for g in grs], axis=0),
                   np.array([[0.25 * c.S_ref_m2 * c.b_ref_m ** 2 * c.Clp, 0.25 * c.S_ref_m2 * c.c_ref_m ** 2 * c.Cmq,
                              0.25 * c.S_ref_m2 * c.b_ref_m ** 2 * c.Cnr] for c in vehicle.aero_configs], float))

    def frame_average_weight(self, dt: float) -> np.ndarray:
        """(G,) weight w with ``mean(delta over a frame) = delta_end + w (delta_start - delta_end)`` for the
        first-order actuator lag tau responding to a held command: ``w = ((tau/T)(1 - e) - e)/(1 - e)``,
        ``e = exp(-T/tau)`` (0.343 for tau = 0.05 s, T = 0.1 s; 0.5 would be a linear, rate-limited move)."""
        tau = self.tau_act if self.tau_act is not None else np.full(self.n_groups, 0.05)
        e = np.exp(-dt / tau)
        return ((tau / dt) * (1 - e) - e) / (1 - e)

    @property
    def n_groups(self) -> int:
        return self.pos.shape[0]

    @property
    def actuator_group(self) -> np.ndarray:
        """(A,) group of each actuator (one per group when the model has no actuator data)."""
        return np.arange(self.n_groups) if self.act_group is None else np.asarray(self.act_group, np.int64)

    @property
    def n_act(self) -> int:
        """Number of actuators (gimbals) A."""
        return int(self.actuator_group.size)

    @property
    def actuator_share(self) -> np.ndarray:
        """(A,) each actuator's share of its group's thrust."""
        ag = self.actuator_group
        return 1.0 / np.bincount(ag, minlength=self.n_groups)[ag]

    @property
    def actuator_positions(self) -> np.ndarray:
        """(A,3) mount points [m]."""
        return np.asarray(self.pos if self.act_pos is None else self.act_pos, float)

    def mass_at(self, t_since_liftoff: float):
        """(row (8,) ``M_COLS``, aero config index) at the time since lift-off [s] (linear interpolation, held at
        the end)."""
        row = np.empty(self.mass.shape[1])
        i = mass_row_s(np.ascontiguousarray(self.mass, float), float(self.dt_tab), float(t_since_liftoff), row)
        return row, int(self.cfg[i])

    def atmosphere_at(self, h_m: np.ndarray) -> np.ndarray:
        """(N,3) ambient pressure [Pa], density [kg/m^3], speed of sound [m/s] at altitudes h_m (N,)
        (``atmosphere_s``)."""
        h = np.atleast_1d(np.asarray(h_m, float))
        out = np.empty((h.size, 3))
        atm = np.ascontiguousarray(self.atm, float)
        for i in range(h.size):
            atmosphere_s(atm, float(self.h_tab[-1]), float(self.dh_tab), float(h[i]), out[i])
        return out

    def thrust(self, p_amb: np.ndarray, engine_on: np.ndarray) -> np.ndarray:
        """(N,G) thrust [N] of each group: ``(Tvac - p Aexit) * on`` (the onboard block's formula)."""
        return np.maximum(self.Tvac[None, :] - p_amb[:, None] * self.Aexit[None, :], 0.0) * engine_on

    def alpha_from_cn(self, cfg: int, mach: np.ndarray, cn: np.ndarray) -> np.ndarray:
        """Total angle of attack [rad] (N,) whose CN at the Mach number equals ``cn`` (``alpha_from_cn_s``)."""
        S, M, A, CN, _ = self.aero[cfg]
        return np.array([alpha_from_cn_s(M, A, CN, M.size, A.size, float(x), float(c))
                         for x, c in zip(np.atleast_1d(mach), np.atleast_1d(cn))])

    def xcp_small_alpha(self, cfg: int, mach: np.ndarray) -> np.ndarray:
        """Centre of pressure [m] at the first nonzero alpha breakpoint vs Mach (N,), for the aero moment model."""
        S, M, A, CN, XCP = self.aero[cfg]
        return np.interp(np.clip(mach, M[0], M[-1]), M, XCP[:, min(1, A.size - 1)])

    def xcp_at(self, cfg: int, mach: np.ndarray, alpha: np.ndarray) -> np.ndarray:
        """Centre of pressure [m] (N,) at Mach and total angle of attack |alpha| [rad] (``bilinear_s``)."""
        S, M, A, CN, XCP = self.aero[cfg]
        return np.array([bilinear_s(M, A, XCP, M.size, A.size, float(x), float(a))
                         for x, a in zip(np.atleast_1d(mach), np.atleast_1d(alpha))])


JIT = dict(BLOCK_JIT)   # no reference counting, no division checks: gnc.scalar.BLOCK_JIT


# ----------------------------------------------------------------------------------------------------------------
# the onboard-model block (compiled, one source; OnboardModel's batched methods call the same functions)
# ----------------------------------------------------------------------------------------------------------------
OnboardTables = namedtuple("OnboardTables",
                           "mass cfg groups thr atm a_mach a_alpha a_CN a_xcp a_n a_S mass_att cfg_att mass_sep cfg_sep "
                           "acts act_g a_damp")
"""Packed onboard model (``pack_onboard``): mass (K,8) ``M_COLS``; cfg (K,) int; groups (G,8) [x, y, z, cant_p,
cant_y, limit, actuator tau, actuator rate]; thr (G,2) [Tvac, Aexit]; atm (H,3) [p, rho, a]; per aerodynamic
configuration c: a_mach (C,nM), a_alpha (C,nA), a_CN and a_xcp (C,nM,nA) (padded), a_n (C,2) [nM, nA], a_S (C,);
mass_att/cfg_att, mass_sep/cfg_sep: the schedule before / after the detected separation (``OnboardModel``);
acts (A,9) per actuator [mount x, y, z, cant_p, cant_y, limit, tau, rate, share of the group's thrust], act_g (A,)
its group; a_damp (C,3) the rate damping per configuration (``OnboardModel.damp``; zeros if None)."""

ONB_PARAMS = np.dtype([("dt_tab", "f8"), ("h_top", "f8"), ("dh", "f8"), ("n_groups", "i8"), ("thrust_ref", "b1"),
                       ("sep_t_nom", "f8"), ("sep_arm_s", "f8"), ("sep_ratio", "f8"), ("sep_n", "i8"),
                       ("sep_backup_s", "f8"), ("n_act", "i8")], align=True)
"""Onboard-model parameters: schedule step [s], atmosphere table top and step [m], number of engine groups;
thrust_ref: report the attitude of the trimmed thrust resultant (eps_T), else 0; separation detector
(``separation_detect_s``): nominal separation [s] (inf: none), arming lead [s], threshold ratio, persistence
[frames], clock backup after the nominal time [s]; number of actuators (gimbals)."""

ONB_STATE = np.dtype([("d_prev", "f8", (G_MAX, 2)), ("a_prev", "f8"), ("a_prev2", "f8"), ("a_ref", "f8"),
                      ("a_sum", "f8"), ("n_sum", "i8"), ("n_low", "i8"), ("sep", "b1"), ("t_sep", "f8"),
                      ("sc_buf", "f8", (11,))],
                      align=True)
"""Measured deflections of the previous frame (for the frame average of the actuator model); separation
detector (``separation_detect_s``): sensed acceleration of the two previous frames, the level before the drop and
the sum of the frames since [m/s^2], their number, frames below the threshold, separation detected, its time [s];
the block's scratch (``sc_buf``: the mass-schedule row and the atmosphere, written before they are read in every
frame, so that the compiled block allocates nothing per frame)."""


def pack_onboard(md: "OnboardModel") -> OnboardTables:
    """The one packing of an ``OnboardModel`` for compiled code.

    Arguments: md the OnboardModel. Returns the namedtuple of contiguous arrays the compiled blocks read (mass
    schedule, engine groups, aerodynamic and atmosphere tables).
    """
    C = len(md.aero)
    nMx = max(a[1].size for a in md.aero)
    nAx = max(a[2].size for a in md.aero)
    am, aa = np.zeros((C, nMx)), np.zeros((C, nAx))
    acn, ax = np.zeros((C, nMx, nAx)), np.zeros((C, nMx, nAx))
    an, aS = np.zeros((C, 2), np.int64), np.zeros(C)
    for c, (S, M, A, CN, XCP) in enumerate(md.aero):
        am[c, :M.size] = M
        aa[c, :A.size] = A
        acn[c, :M.size, :A.size] = CN
        ax[c, :M.size, :A.size] = XCP
        an[c] = (M.size, A.size)
        aS[c] = S
    tau = md.tau_act if md.tau_act is not None else np.full(md.n_groups, 0.05)
    rate = md.rate_act if md.rate_act is not None else np.full(md.n_groups, np.inf)
    groups = np.column_stack([md.pos, md.cant_pitch, md.cant_yaw, md.limit, tau, rate])
    ma = md.mass if md.mass_att is None else md.mass_att
    ca = md.cfg if md.cfg_att is None else md.cfg_att
    ms = md.mass if md.mass_sep is None else md.mass_sep
    cs = md.cfg if md.cfg_sep is None else md.cfg_sep
    ag = md.actuator_group
    acts = np.column_stack([md.actuator_positions, groups[ag, 3:8], md.actuator_share])
    return OnboardTables(np.ascontiguousarray(md.mass, float), md.cfg.astype(np.int64), groups,
                         np.column_stack([md.Tvac, md.Aexit]), np.ascontiguousarray(md.atm, float), am, aa, acn, ax,
                         an, aS, np.ascontiguousarray(ma, float), np.asarray(ca).astype(np.int64),
                         np.ascontiguousarray(ms, float), np.asarray(cs).astype(np.int64),
                         np.ascontiguousarray(acts, float), np.ascontiguousarray(ag, np.int64),
                         np.ascontiguousarray(np.zeros((C, 3)) if md.damp is None else md.damp, float))


def separation_drop_ratio(md: "OnboardModel") -> float:
    """Expected ratio of the sensed vacuum thrust acceleration just after / just before the nominal separation:
    ``(T_remaining / m_after) / (T_all / m_before)`` (the groups whose scheduled mass row changes stop).

    Arguments: md the OnboardModel.
    """
    if not math.isfinite(md.t_sep_nominal) or md.mass_att is None:
        return 1.0
    k = min(int(md.t_sep_nominal / md.dt_tab), md.mass.shape[0] - 2)
    m_before, m_after = md.mass_att[k + 1, 0], md.mass_sep[k + 1, 0]
    T_all = float(np.sum(md.Tvac))
    T_rem = float(np.sum(md.Tvac[md.sep_groups_on])) if md.sep_groups_on is not None else T_all
    return (T_rem / m_after) / (T_all / m_before)


def onboard_params(md: "OnboardModel", thrust_ref: bool = True, sep_arm_s: float = 15.0, sep_persist: int = 2,
                   sep_backup_s: float = 10.0) -> np.ndarray:
    """Parameters of the onboard block. Separation detector: armed sep_arm_s before the nominal separation;
    declared after sep_persist frames with the sensed acceleration below ``(1 + r)/2`` of its highest armed value
    (r = ``separation_drop_ratio``: halfway between no drop and the expected drop); on the clock sep_backup_s
    after the nominal time if never detected.

    (1,) ONB_PARAMS record. Arguments: md the OnboardModel; thrust_ref: the attitude reference of phases 1-2 is
    the trimmed thrust resultant (True) or the body axis.
    """
    p = np.zeros(1, ONB_PARAMS)
    p["dt_tab"], p["h_top"], p["dh"], p["n_groups"], p["thrust_ref"] = (md.dt_tab, md.h_tab[-1], md.dh_tab,
                                                                         md.n_groups, thrust_ref)
    r = separation_drop_ratio(md)
    p["sep_t_nom"] = md.t_sep_nominal if r < 0.95 else math.inf
    p["sep_arm_s"], p["sep_ratio"], p["sep_n"], p["sep_backup_s"] = sep_arm_s, 0.5 * (1.0 + r), sep_persist, \
        sep_backup_s
    p["n_act"] = md.n_act
    return p


@njit(**JIT)
def mass_row_s(mass, dt_tab, ts, row):
    """row = the mass schedule at ts [s] since lift-off (linear, held at the end); returns the table index.

    Arguments: mass (K,C) the schedule (M_COLS); dt_tab its time step [s]; ts [s]; row (n,) written: the first
    min(n, C) columns.
    """
    K = mass.shape[0]
    x = max(ts, 0.0) / dt_tab
    it = int(x)
    if it > K - 2:
        it = K - 2
    fr = x - it
    if fr > 1.0:
        fr = 1.0
    for j in range(min(mass.shape[1], row.shape[0])):
        row[j] = mass[it, j] + fr * (mass[it + 1, j] - mass[it, j])
    return it


@njit(**JIT)
def atmosphere_s(atm, h_top, dh, alt, out):
    """out (3,) = ambient pressure [Pa], density, speed of sound at alt [m]: linear, pressure and density
    geometric between the table rows (they decay exponentially).

    Arguments: atm (H,3) the table rows (p, rho, a); h_top the top altitude [m]; dh the step [m]; alt [m]; out
    (3,) written.
    """
    H = atm.shape[0]
    xh = _clip(alt, 0.0, h_top) / dh
    ih = int(xh)
    if ih > H - 2:
        ih = H - 2
    fh = xh - ih
    for j in range(3):
        lo = atm[ih, j]
        hi = atm[ih + 1, j]
        out[j] = lo + fh * (hi - lo)
        if j < 2 and lo > 0 and hi > 0:
            out[j] = lo * (hi / lo) ** fh


@njit(**JIT)
def alpha_from_cn_s(M, A, CN, nM, nA, mach, cn):
    """Total angle of attack [rad] whose CN at the Mach number equals cn: the CN column interpolated linearly in
    Mach (clamped), inverted linearly in alpha (CN rising with alpha; clamped to the table's alpha range).

    Arguments: M (nM,) Mach breakpoints, A (nA,) alpha breakpoints [rad], CN (nM,nA) the table, nM, nA their
    lengths; mach the Mach number; cn the normal-force coefficient to invert.
    """
    x = _clip(mach, M[0], M[nM - 1])
    j = 0
    while j < nM and M[j] < x:
        j += 1
    j = j - 1
    if j < 0:
        j = 0
    if j > nM - 2:
        j = nM - 2
    f = (x - M[j]) / (M[j + 1] - M[j])
    cnt = 0
    for k in range(nA):
        if CN[j, k] + f * (CN[j + 1, k] - CN[j, k]) < cn:
            cnt += 1
    k = cnt - 1
    if k < 0:
        k = 0
    if k > nA - 2:
        k = nA - 2
    c0 = CN[j, k] + f * (CN[j + 1, k] - CN[j, k])
    c1 = CN[j, k + 1] + f * (CN[j + 1, k + 1] - CN[j, k + 1])
    w = (cn - c0) / (c1 - c0) if c1 > c0 else 0.0
    w = _clip(w, 0.0, 1.0)
    return A[k] + w * (A[k + 1] - A[k])


@njit(**JIT)
def bilinear_s(M, A, T, nM, nA, mach, alpha):
    """Bilinear interpolation of a (nM, nA) table at (Mach, |alpha|), clamped to the table.

    Arguments: M (nM,) Mach and A (nA,) alpha [rad] breakpoints; T (nM,nA) the table; nM, nA their lengths;
    mach, alpha the point.
    """
    x = _clip(mach, M[0], M[nM - 1])
    y = _clip(abs(alpha), A[0], A[nA - 1])
    j = 0
    while j < nM - 2 and M[j + 1] <= x:
        j += 1
    k = 0
    while k < nA - 2 and A[k + 1] <= y:
        k += 1
    fx = (x - M[j]) / (M[j + 1] - M[j])
    fy = (y - A[k]) / (A[k + 1] - A[k])
    return ((1 - fx) * ((1 - fy) * T[j, k] + fy * T[j, k + 1])
            + fx * ((1 - fy) * T[j + 1, k] + fy * T[j + 1, k + 1]))


@njit(**JIT)
def actuator_average_s(d0, c, d_end, tau, rate, T):
    """``actuator_average_e`` with its frame constants ``E = exp(-T / tau)`` and ``W = (tau / T) (1 - E)``: d0,
    c, d_end, tau, rate, T as there; returns the mean deflection over the frame [rad]."""
    E = math.exp(-T / tau)
    return actuator_average_e(d0, c, d_end, tau, rate, T, E, tau * (1.0 - E) / T)


@njit(**JIT)
def actuator_average_e(d0, c, d_end, tau, rate, T, E, W):
    """Mean deflection over a frame [rad] of the actuator model (first-order lag tau [s] with the rate limit
    [rad/s], the truth's ``d' = clip((c - d) / tau, +-rate)``) driven from the measured start d0 by the held
    command c, corrected by half the difference between the measured end d_end and the model's end value.

    Closed form (the exact solution of ``flightsim.kernel.actuator_exact`` integrated over the frame): inside the
    band ``|c - d0| <= rate tau`` the deflection is ``c - e exp(-s/tau)`` (e = c - d0), its mean ``c - e W`` and
    its end ``c - e E``; beyond the band it moves at the rate limit until ``t1 = (|e| - rate tau) / rate``, then
    decays towards c from ``c -+ rate tau`` (one exp). Earlier sessions averaged 10 substeps of the same model
    (``actuator_average_substeps``; its trapezoid and the rate-limit corner at a substep boundary differ from
    this by up to ~0.4 % of |e|, ``tests/test_fsw_blocks.py``).

    Arguments: d0, d_end the measured deflections at the start and end of the frame [rad]; c the held command
    [rad]; tau [s], rate [rad/s] of the actuator; T the frame [s]; E = ``exp(-T / tau)`` and W = ``(tau / T)
    (1 - E)``, constants of the frame and the time constant (the onboard block evaluates them once per time
    constant).
    """
    e = c - d0
    band = rate * tau
    if e > band or e < -band:
        sg = 1.0 if e > 0.0 else -1.0
        t1 = (abs(e) - band) / rate
        if T <= t1:
            d_T = d0 + sg * rate * T
            mean = d0 + 0.5 * sg * rate * T
        else:
            r = T - t1
            x = math.exp(-r / tau)
            d_T = c - sg * band * x
            mean = (d0 * t1 + 0.5 * sg * rate * t1 * t1 + c * r - sg * band * tau * (1.0 - x)) / T
    else:
        d_T = c - e * E
        mean = c - e * W
    return mean + 0.5 * (d_end - d_T)


@njit(**JIT)
def actuator_average_substeps(d0, c, d_end, tau, rate, T, nsub):
    """The actuator average of earlier sessions, kept as the reference of ``actuator_average_e``: nsub substeps
    of the lag (exact decay ``exp(-(T / nsub) / tau)`` inside the band, a rate-limited move beyond it, switched at
    substep boundaries), their trapezoidal mean, plus half the measured end's difference from the model's end.
    Converges to ``actuator_average_e`` as nsub grows (10 -> 100 substeps: the difference falls 100 x, inside
    the band and beyond it). Arguments: d0, d_end the measured deflections at the frame's start and end [rad]; c the
    held command [rad]; tau [s], rate [rad/s], T [s] as ``actuator_average_e``; nsub (>= 1) the substeps."""
    h = T / nsub
    e_sub = math.exp(-h / tau)
    d = d0
    acc = 0.5 * d
    for k in range(nsub):
        if abs(c - d) > rate * tau:
            step = min(rate * h, abs(c - d))
            d = d + (step if c > d else -step)
        else:
            d = c + (d - c) * e_sub
        acc += d if k < nsub - 1 else 0.5 * d
    return acc / nsub + 0.5 * (d_end - d)


@njit(**JIT)
def separation_detect_s(p, s, ts, first, dt, dv_I):
    """Booster separation on the event, from the sensed acceleration ``a = |dv_I|/dt`` of the frame (IMU
    increments), armed ``sep_arm_s`` before the nominal separation.

    A frame is low when ``a < sep_ratio a_ref`` with a_ref the acceleration two frames earlier (the frame just
    before may already hold part of the drop: an increment is the mean over its frame); at the first low frame
    a_ref is frozen as the level before the drop. After ``sep_n`` consecutive low frames (a drop that persists)
    the separation is declared and dated from the deficit of the frames since the one before the first low one:
    for a step from a_ref to the present level a, each frame's mean falls by the fraction of it after the drop,
    so ``D = sum(a_ref - a_i)/(a_ref - a)`` frames lie after it and ``t_sep = ts - D dt`` (exact for a step at
    constant levels; the acceleration changes by ~0.1 % per frame otherwise). If none is seen by
    ``sep_backup_s`` after the nominal time, on the clock. Returns True in the frame of the declaration (s.sep,
    s.t_sep set).

    Arguments: p the (1,) ONB_PARAMS record (the detector's settings); s this run's ONB_STATE record (detector
    state, sep, t_sep), updated; ts time since lift-off [s]; first True in the first frame; dt the frame [s];
    dv_I (3,) the frame's sensed increment [m/s].
    """
    if s.sep or first or dt <= 0.0:
        return False
    a = math.sqrt(dv_I[0] * dv_I[0] + dv_I[1] * dv_I[1] + dv_I[2] * dv_I[2]) / dt
    a1, a2 = s.a_prev, s.a_prev2          # one and two frames earlier
    s.a_prev2 = a1
    s.a_prev = a
    if not (ts >= p.sep_t_nom - p.sep_arm_s):
        return False
    ref = s.a_ref if s.n_low > 0 else a2
    if a2 > 0.0 and a < p.sep_ratio * ref:
        if s.n_low == 0:
            s.a_ref = a2
            s.a_sum = a1
            s.n_sum = 1
        s.a_sum += a
        s.n_sum += 1
        s.n_low += 1
        if s.n_low >= p.sep_n:
            D = (s.n_sum * s.a_ref - s.a_sum) / (s.a_ref - a)
            s.sep = True
            s.t_sep = ts - _clip(D, 0.0, s.n_sum) * dt
            return True
    else:
        s.n_low = 0
    if ts >= p.sep_t_nom + p.sep_backup_s:
        s.sep = True
        s.t_sep = ts
        return True
    return False


@njit(**JIT)
def onboard(p, s, tab, ts, first, dt, alt, delta_meas, delta_cmd_prev, engine_on, onb, dv_I):
    """Onboard-model block: scheduled mass properties at ts [s] since lift-off, atmosphere at the navigated
    altitude, thrust per group from the engine-running discretes (``Tvac - p Aexit``), the thrust force and
    moment with the frame-averaged measured deflections (actuator model between the measured start and end
    values: at low Q the normal thrust of a 1 deg deflection is several times the aerodynamic normal force, so
    the end-of-frame value would corrupt the aerodynamic estimate after every command change), and the angle
    eps_T of the trimmed thrust resultant. delta_meas, delta_cmd_prev (A,2) [rad] per actuator (gimbal; onb.thrust,
    dx, dy, dz, cant are per actuator too); engine_on (G,) per group; dv_I (3,) the
    frame's sensed increment [m/s] for the separation detector (``separation_detect_s``): the mass properties and
    aerodynamic configuration are the attached schedule until the separation is detected, then the separated one
    (not the clock). Fills onb.

    Block arguments: p the (1,) ONB_PARAMS record; s this run's ONB_STATE record, updated; tab the packed model
    (pack_onboard); ts time since lift-off [s]; first True in the first frame; dt the frame [s]; alt the
    navigated altitude [m]; delta_meas (G,2) the measured deflections (pitch, yaw) at the end of the frame [rad]
    (the start value is the state s.d_prev); delta_cmd_prev (G,2) the commands held over the frame [rad];
    engine_on (G,) the engine-running discretes; onb the message it fills (gnc.fsw.messages.ONBOARD).
    """
    onb.sep_event = separation_detect_s(p, s, ts, first, dt, dv_I)
    onb.separated = s.sep
    onb.t_sep = s.t_sep if s.sep else math.nan
    buf = s.sc_buf               # the mass-schedule row [0:8] and the atmosphere [8:11] (scratch, no allocation)
    row = buf[0:8]
    if s.sep:
        it = mass_row_s(tab.mass_sep, p.dt_tab, ts, row)
        cfg = tab.cfg_sep[it]
    else:
        it = mass_row_s(tab.mass_att, p.dt_tab, ts, row)
        cfg = tab.cfg_att[it]
    onb.cfg = cfg
    onb.k_damp[0], onb.k_damp[1], onb.k_damp[2] = tab.a_damp[cfg, 0], tab.a_damp[cfg, 1], tab.a_damp[cfg, 2]
    onb.m = row[0]
    cgx, cgy, cgz = row[1], row[2], row[3]
    onb.cg[0], onb.cg[1], onb.cg[2] = cgx, cgy, cgz
    onb.J[0], onb.J[1], onb.J[2] = row[4], row[5], row[6]
    onb.Jxz = row[7]
    atm_v = buf[8:11]
    atmosphere_s(tab.atm, p.h_top, p.dh, alt, atm_v)
    onb.p_amb, onb.rho, onb.a_snd = atm_v[0], atm_v[1], atm_v[2]
    onb.n_groups = p.n_groups
    G = p.n_act                  # the thrust lines below are the actuators (per engine, or a lumped group)
    onb.n_act = G
    acts, thr, ag = tab.acts, tab.thr, tab.act_g
    Fsx = Fsy = Fsz = 0.0
    Mtx = Mty = Mtz = 0.0
    # the last argument of each transcendental function and its value: actuators of one time constant, or at one
    # deflection, take the same value without evaluating it again (bit-identical)
    tau_l, E_fr, W_fr = math.nan, 0.0, 0.0
    ep_l, cep, sep_ = math.nan, 0.0, 0.0
    ey_l, cey, sey = math.nan, 0.0, 0.0
    for a in range(G):
        g = ag[a]
        Tg = max(thr[g, 0] - atm_v[0] * thr[g, 1], 0.0) * (1.0 if engine_on[g] else 0.0) * acts[a, 8]
        onb.thrust[a] = Tg
        d0 = delta_meas[a, 0]
        d1 = delta_meas[a, 1]
        if not first:
            if acts[a, 6] != tau_l:
                tau_l = acts[a, 6]
                E_fr = math.exp(-dt / tau_l)          # actuator_average_s's frame constants, once for both axes
                W_fr = tau_l * (1.0 - E_fr) / dt
            d0 = actuator_average_e(s.d_prev[a, 0], delta_cmd_prev[a, 0], d0, acts[a, 6], acts[a, 7], dt, E_fr, W_fr)
            d1 = actuator_average_e(s.d_prev[a, 1], delta_cmd_prev[a, 1], d1, acts[a, 6], acts[a, 7], dt, E_fr, W_fr)
        s.d_prev[a, 0] = delta_meas[a, 0]
        s.d_prev[a, 1] = delta_meas[a, 1]
        ep = acts[a, 3] + d0
        eyw = acts[a, 4] + d1
        if eyw != ey_l:
            ey_l = eyw
            cey, sey = math.cos(eyw), math.sin(eyw)
        if ep != ep_l:
            ep_l = ep
            cep, sep_ = math.cos(ep), math.sin(ep)
        f0 = Tg * cep * cey
        f1 = Tg * sey
        f2 = Tg * sep_ * cey
        ax_ = acts[a, 0] - cgx
        ay_ = acts[a, 1] - cgy
        az_ = acts[a, 2] - cgz
        onb.dx[a] = ax_
        onb.dy[a] = ay_
        onb.dz[a] = az_
        onb.cant[a] = acts[a, 3]
        onb.act_g[a] = g
        Mtx += ay_ * f2 - az_ * f1
        Mty += az_ * f0 - ax_ * f2
        Mtz += ax_ * f1 - ay_ * f0
        Fsx += f0
        Fsy += f1
        Fsz += f2
    onb.F_thr[0], onb.F_thr[1], onb.F_thr[2] = Fsx, Fsy, Fsz
    onb.M_thr[0], onb.M_thr[1], onb.M_thr[2] = Mtx, Mty, Mtz
    if p.thrust_ref:
        d_tr, _b = pitch_trim_s(onb.thrust, onb.dx, onb.dz, onb.cant, G)
        # the control block's trim of the same lines this frame (it reads them instead of solving again)
        onb.trim_ok, onb.trim_d, onb.trim_b = True, d_tr, _b
        sn_ = 0.0
        cs_ = 0.0
        e_l, s_e, c_e = math.nan, 0.0, 0.0
        for g in range(G):
            e_ = onb.cant[g] + d_tr
            if e_ != e_l:
                e_l = e_
                s_e, c_e = math.sin(e_), math.cos(e_)
            sn_ += onb.thrust[g] * s_e
            cs_ += onb.thrust[g] * c_e
        onb.eps_T = math.atan2(sn_, max(cs_, 1.0))
    else:
        onb.eps_T = 0.0
        onb.trim_ok = False


def actuator_frame_average(d0, c, d_end, tau, rate, T: float, n_sub: int | None = None):
    """Mean deflection over a frame [rad] of the actuator model on arrays (N,G,2): the closed form
    (``actuator_average_s``, n_sub None) or the reference of n_sub substeps (``actuator_average_substeps``);
    tau, rate (G,) given as (1,G,1) or (G,1) broadcast.

    Arguments: d0, d_end (N,G,2) measured deflections at the frame's start and end [rad]; c (N,G,2) held
    commands [rad]; tau [s], rate [rad/s] the actuator; T the frame [s]; n_sub None or the substeps (>= 1).
    """
    if n_sub is not None and (int(n_sub) != n_sub or n_sub < 1):
        raise InputError("n_sub", n_sub, "None (the closed form) or an integer >= 1 (substeps)")
    b = np.broadcast_arrays(np.asarray(d0, float), np.asarray(c, float), np.asarray(d_end, float),
                            np.asarray(tau, float), np.asarray(rate, float))
    out = np.empty(b[0].shape)
    for idx in np.ndindex(out.shape):
        args = (b[0][idx], b[1][idx], b[2][idx], b[3][idx], b[4][idx], float(T))
        out[idx] = (actuator_average_s(*args) if n_sub is None else
                    actuator_average_substeps(*args, int(n_sub)))
    return out
