"""In-flight re-planning (thesis 3.7, 6.2, 6.4): the predictive simulation called from the flight software.

After the launch manoeuvre, at configured times, the re-planner takes the flight software's **navigated** state
(never the truth), the wind known so far (``gnc.navigation.wind_estimator``), runs the predictive simulation
(``gnc.planning.predictive``) from that state for a batch of Q-alpha limits, and picks the limit that meets the
required on-orbit mass with the least load. The new limit is handed to phase-3 guidance after a configurable
latency (frames between the request and its use). If the search fails (exception, no inserted prediction) or
exceeds its budget (wall time or predictive evaluations), the flight keeps its current plan and the event is
recorded.

Fuel pad (thesis 6.2, eq. 6.1-6.3), masses [kg], times [s] since lift-off::

    fp_i  = m_f,TDinit - m_f,baseline                       (6.1)  pad carried by the pre-launch design
    fp(t) = fp_i (1 - t / t_winds)   (0 after t_winds)       (6.2)  dispersion still ahead shrinks linearly
    m_req(t) = m_f,baseline + fp(t)                          (6.3)  mass the re-planned trajectory must predict

``t_winds``: time at which the altitude where the winds vanish is reached (on the design trajectory).

Search (``search_qalpha_limit``): one batched predictive call on a grid of limits in ``[qa_min, qa_max]``, then
batched refinements of the bracket between the last limit that falls short and the first that meets ``m_req``:
the least limit that meets the requirement (so the limit rises when the predicted mass is short and falls when
there is margin, provided the mass grows with the limit); if no limit meets it, the one with the largest predicted
mass (best effort, recorded as ``pad_met = False``).

Guard for headwinds above the design (``ReplanConfig.wind_guard``, ``qa_ceiling``). The wind knowledge is measured
only below the current altitude; above it the prediction would fly the pre-launch profile. When the wind met so far
is stronger than that profile (``measured_wind_scale``: the least-squares ratio of the two in the pitch plane, > 1),
the prediction flies the pre-launch profile times that ratio above the current altitude (``extrapolated_wind``):
in a headwind stronger than the design a lower limit makes the relief align the vehicle with an air-relative
velocity that points below the flight path, the path flattens and PEG engages at a higher Q, which a prediction in
the weaker pre-launch wind does not see (it then finds margin and lowers the limit); in such a wind the limit is
not lowered below the current one either (the model's error grows as the limit falls there). And no re-planned
limit exceeds ``qa_ceiling`` (the wiring: the structure's limit load), unless the current one does: a higher limit
would plan the flight into the factor of safety the gusts need. ``ReplanConfig.bounds`` holds both bounds of the
search; README, re-planning, gives the numbers.

The flight's phase-3 steering follows a stored acceleration-direction profile; the predictive simulation flies the
angle-of-attack shape the profile was designed from (``steering`` parameters), with the same Q-alpha clip. Units SI;
Q-alpha [Pa rad] (``flightsim.constants.PSF_DEG``).
"""

from __future__ import annotations

import dataclasses
import math
import time
from dataclasses import dataclass, field

import numpy as np

from flightsim.constants import PSF_DEG
from flightsim.errors import InputError, check_positive, check_range
from flightsim.fsw import Commands, Measurements

from .predictive import PlanarState, planar_state_from_inertial, profile_rows


# ------------------------------------------------------------------------------------------------ wind guard
def measured_wind_scale(known, prelaunch, alt_m: float, azimuth_rad: float, h_min_m: float = 500.0,
                        n: int = 400) -> float:
    """How strong the wind met so far is against the pre-launch profile: the least-squares ratio
    ``s = int u_known u_pre dh / int u_pre^2 dh`` over ``[h_min_m, alt_m]`` of the wind components along the launch
    azimuth (the pitch plane, where a headwind flattens the path), ``known`` the wind knowledge (measured below the
    current altitude), ``prelaunch`` the profile the plan was designed in; uniform altitude samples, ``n`` of them.
    NaN when the altitude is below ``h_min_m`` or the pre-launch profile has no pitch-plane wind there."""
    if not alt_m > h_min_m:
        return float("nan")
    h = np.linspace(h_min_m, float(alt_m), int(n))
    c, s = math.cos(azimuth_rad), math.sin(azimuth_rad)

    def along(w):
        v = np.asarray(w.velocity_ned(h), float).reshape(-1, 3)
        return v[:, 0] * c + v[:, 1] * s
    up, uk = along(prelaunch), along(known)
    den = float(up @ up)
    if not den > 1e-6 * h.size:          # below ~1 mm/s rms: no pre-launch wind to compare with
        return float("nan")
    return float(uk @ up) / den


def extrapolated_wind(known, prelaunch, alt_m: float, scale: float):
    """The wind knowledge below ``alt_m`` [m] and the pre-launch profile times ``scale`` above it (the measured
    excess assumed to hold over the altitudes still ahead, with the pre-launch profile's shape)."""
    from flightsim.wind import WindProfile
    from gnc.navigation.wind_estimator import splice_profiles
    t = prelaunch.table()
    above = WindProfile(np.asarray(t.alt_m, float), scale * np.asarray(t.north_m_s, float),
                        scale * np.asarray(t.east_m_s, float), name=f"pre-launch x {scale:.2f}")
    return splice_profiles(known, above, alt_m, name=f"known to {alt_m / 1e3:.1f} km, pre-launch x {scale:.2f} above")


# ------------------------------------------------------------------------------------------------ fuel pad
@dataclass(frozen=True)
class FuelPad:
    """Eq. 6.1-6.3. m_design_kg: predicted on-orbit mass of the pre-launch design (m_f,TDinit); m_baseline_kg:
    mass mission planning needs on orbit; t_winds_s: time the winds-vanish altitude is reached [s]."""

    m_design_kg: float
    m_baseline_kg: float
    t_winds_s: float

    def __post_init__(self):
        check_positive("fuel_pad.m_design_kg", self.m_design_kg)
        check_positive("fuel_pad.m_baseline_kg", self.m_baseline_kg)
        check_positive("fuel_pad.t_winds_s", self.t_winds_s)

    @property
    def initial_kg(self) -> float:
        """fp_i (eq. 6.1)."""
        return self.m_design_kg - self.m_baseline_kg

    def pad_kg(self, t_s: float) -> float:
        """fp(t) (eq. 6.2), zero after t_winds."""
        return self.initial_kg * max(0.0, 1.0 - float(t_s) / self.t_winds_s)

    def required_kg(self, t_s: float) -> float:
        """m_req(t) (eq. 6.3)."""
        return self.m_baseline_kg + self.pad_kg(t_s)


# ------------------------------------------------------------------------------------------------ search
@dataclass(frozen=True)
class SearchResult:
    qalpha_limit_Pa_rad: float
    predicted_mass_kg: float
    required_mass_kg: float
    pad_met: bool
    evaluations: int
    grid_Pa_rad: np.ndarray
    grid_mass_kg: np.ndarray


def search_qalpha_limit(predict, m_required_kg: float, qa_min: float, qa_max: float, *, n_grid: int = 9,
                        n_refine: int = 2, n_per_refine: int = 6, max_evaluations: int | None = None) -> SearchResult:
    """Least Q-alpha limit in [qa_min, qa_max] whose predicted on-orbit mass meets ``m_required_kg``.

    predict(qa (N,) [Pa rad]) -> (mass (N,) [kg], status (N,), 0 = inserted). Feasible: status 0 and mass >= the
    requirement. Evaluates a uniform grid (one batch), then ``n_refine`` batches of ``n_per_refine`` points
    inside the bracket [last infeasible, first feasible] below the least feasible grid point. No feasible limit:
    the limit of largest predicted inserted mass (pad_met False). Raises RuntimeError when nothing was inserted or
    when ``max_evaluations`` would be exceeded.
    """
    if not qa_max >= qa_min > 0:
        raise InputError("qalpha bounds", (qa_min, qa_max), "0 < qa_min <= qa_max")
    budget = max_evaluations if max_evaluations is not None else 10 ** 9
    n_grid = max(2, int(n_grid))
    if n_grid > budget:
        raise RuntimeError(f"evaluation budget {budget} below the grid of {n_grid}")
    q = np.linspace(qa_min, qa_max, n_grid)
    m, st = predict(q)
    m, st = np.asarray(m, float), np.asarray(st, int)
    nev = q.size
    allq, allm, alls = [q], [m], [st]
    ok = (st == 0) & np.isfinite(m)
    if not np.any(ok):
        raise RuntimeError("no Q-alpha limit of the grid gives an inserted prediction")
    feas = ok & (m >= m_required_kg)
    if not np.any(feas):
        j = int(np.argmax(np.where(ok, m, -np.inf)))
        return SearchResult(float(q[j]), float(m[j]), m_required_kg, False, nev, q, m)
    j = int(np.argmax(feas))              # least feasible grid point
    best_q, best_m = float(q[j]), float(m[j])
    lo = float(q[j - 1]) if j > 0 else None
    hi = best_q
    for _ in range(n_refine if lo is not None else 0):
        if nev + n_per_refine > budget:
            break
        qq = np.linspace(lo, hi, n_per_refine + 2)[1:-1]
        mm, ss = predict(qq)
        mm, ss = np.asarray(mm, float), np.asarray(ss, int)
        nev += qq.size
        allq.append(qq)
        allm.append(mm)
        f = (ss == 0) & (mm >= m_required_kg)
        if np.any(f):
            k = int(np.argmax(f))
            best_q, best_m = float(qq[k]), float(mm[k])
            hi = best_q
            lo = float(qq[k - 1]) if k > 0 else lo
        else:
            lo = float(qq[-1])
    gq = np.concatenate(allq)
    gm = np.concatenate(allm)
    o = np.argsort(gq)
    return SearchResult(best_q, best_m, m_required_kg, True, nev, gq[o], gm[o])


# ------------------------------------------------------------------------------------------------ re-planner
@dataclass(frozen=True)
class SteeringShape:
    """Angle-of-attack shape the predictive simulation flies in phase 3 (the shape the stored profile was
    designed from): bucket alpha_1, alpha_2 [rad], theta_f [rad] (used only before the end of the kick), alpha
    cap [rad], kick duration [s]."""

    theta_f_rad: float
    alpha1_rad: float
    alpha2_rad: float
    alpha_max_rad: float = math.radians(30.0)
    t_kick_s: float = 8.0
    shape: str = "bucket"

    def rows(self, qa) -> np.ndarray:
        if self.shape == "bucket":
            return profile_rows(self.theta_f_rad, self.alpha1_rad, self.alpha2_rad, np.asarray(qa, float),
                                t_kick_s=self.t_kick_s, shape="bucket", alpha_max_rad=self.alpha_max_rad)
        return profile_rows(self.theta_f_rad, 1.0 if self.alpha1_rad >= 0 else -1.0, 0.0, np.asarray(qa, float),
                            t_kick_s=self.t_kick_s, shape="new_alpha", alpha_max_rad=self.alpha_max_rad)


@dataclass(frozen=True)
class ReplanConfig:
    """times_s: re-plan request times [s since lift-off] (e.g. (60.0,)); every_s: or a request every this many
    seconds after the kick (0: off) until t_stop_s; latency_frames: frames between the request and the use of
    the new limit; qa_min/qa_max: bounds of the search [Pa rad]; budget_s: wall-time budget of one re-plan
    (exceeded: the plan is rejected, the flight keeps its current one); max_evaluations: predictive runs per
    re-plan (deterministic budget); update_profile: also replace the stored acceleration-direction profile from
    the request time on by the predicted one of the chosen limit; wind_guard: when the wind met so far is stronger
    than the pre-launch profile the plan was designed in (``measured_wind_scale`` > 1), the prediction flies the
    pre-launch profile times that ratio above the current altitude instead of the profile itself, and the limit is
    not lowered below the current one (README,
    re-planning: the guard for headwinds above the design); qa_ceiling: no re-planned limit above this [Pa rad]
    (None: qa_max), unless the current limit already is: the wiring passes the structure's limit load (vehicle file
    ``[structure] qalpha_design_limit``), so that a re-plan never plans to fly into the factor of safety the gusts
    need."""

    times_s: tuple = (60.0,)
    every_s: float = 0.0
    t_stop_s: float = 110.0
    latency_frames: int = 1
    qa_min: float = 2000.0 * PSF_DEG
    qa_max: float = 4000.0 * PSF_DEG
    n_grid: int = 9
    n_refine: int = 2
    budget_s: float = 0.5
    max_evaluations: int = 40
    update_profile: bool = False
    wind_guard: bool = True
    qa_ceiling: float | None = None

    def __post_init__(self):
        if self.latency_frames < 0:
            raise InputError("replan.latency_frames", self.latency_frames, ">= 0")
        check_range("replan.every_s", self.every_s, 0.0, 1000.0)
        if not self.qa_max >= self.qa_min > 0:
            raise InputError("replan.qa_min/qa_max", (self.qa_min, self.qa_max), "0 < qa_min <= qa_max")
        if not self.budget_s > 0:
            raise InputError("replan.budget_s", self.budget_s, "> 0 [s] (inf: no wall-time budget)")
        if self.qa_ceiling is not None and not self.qa_ceiling > 0:
            raise InputError("replan.qa_ceiling", self.qa_ceiling, "> 0 [Pa rad] (None: qa_max)")

    def bounds(self, qa_current: float, wind_scale: float = float("nan")) -> tuple:
        """The search's bounds [Pa rad] for a flight flying ``qa_current``: [qa_min, qa_max], the top lowered to
        ``max(qa_ceiling, qa_current)`` (and the bottom with it when the ceiling is below qa_min); in a headwind
        stronger than the pre-launch profile (``wind_scale``, ``measured_wind_scale`` > 1; NaN: not measured) the
        bottom raised to ``qa_current`` (the guard: the limit is not lowered there; the relief's flattening, which a
        lower limit feeds, is where the model's error grows; README, re-planning)."""
        hi = self.qa_max if self.qa_ceiling is None else min(self.qa_max, max(self.qa_ceiling, float(qa_current)))
        lo = min(self.qa_min, hi)
        if wind_scale > 1.0:
            lo = max(lo, min(float(qa_current), hi))
        return lo, hi


@dataclass
class ReplanEvent:
    t_request_s: float
    t_apply_s: float | None
    accepted: bool
    reason: str
    qalpha_old_Pa_rad: float
    qalpha_new_Pa_rad: float | None
    predicted_mass_kg: float | None
    predicted_mass_current_plan_kg: float | None
    required_mass_kg: float
    pad_met: bool | None
    evaluations: int
    wall_time_s: float
    wind_source: str
    state: dict = field(default_factory=dict)


class Replanner:
    """Predictive model + Q-alpha search from a PlanarState.

    model: ``PredictiveModel`` (its wind is replaced at each call by the wind knowledge); steering:
    ``SteeringShape``; fuel_pad: ``FuelPad``; config: ``ReplanConfig``.
    """

    def __init__(self, model, steering: SteeringShape, fuel_pad: FuelPad, config: ReplanConfig, prelaunch=None):
        self.model = model
        self.steering = steering
        self.fuel_pad = fuel_pad
        self.config = config
        self.prelaunch = model.wind if prelaunch is None else prelaunch
        self.last_wind_scale = float("nan")

    def guarded_wind(self, state: PlanarState, wind):
        """The wind the prediction flies (``ReplanConfig.wind_guard``): ``wind`` (the knowledge: measured below the
        current altitude, pre-launch above), or, when the wind met so far is stronger than the pre-launch profile
        (ratio ``s = measured_wind_scale(...) > 1``), the knowledge below and the pre-launch profile times ``s``
        above. Sets ``last_wind_scale`` (s; NaN when not measurable)."""
        s = float("nan")
        if self.config.wind_guard and self.prelaunch is not None:
            s = measured_wind_scale(wind, self.prelaunch, state.alt_m, self.model.site.azimuth_rad)
        self.last_wind_scale = s
        if s > 1.0:             # NaN (not measurable) compares False
            return extrapolated_wind(wind, self.prelaunch, state.alt_m, s)
        return wind

    def replan(self, state: PlanarState, wind, qa_current: float):
        """Returns (SearchResult, predicted mass of the current limit [kg], recorded trajectory of the chosen
        limit or None). Raises on failure."""
        c = self.config
        m = self.model.with_wind(self.guarded_wind(state, wind))
        req = self.fuel_pad.required_kg(state.t_s)

        def predict(qa):
            r = m.run(self.steering.rows(qa), state)
            return r.on_orbit_mass_kg, r.status

        lo, hi = c.bounds(qa_current, self.last_wind_scale)
        res = search_qalpha_limit(predict, req, lo, hi, n_grid=c.n_grid, n_refine=c.n_refine,
                                  max_evaluations=c.max_evaluations - 1)
        cur = m.run(self.steering.rows([qa_current]), state, record=c.update_profile)
        traj = None
        if c.update_profile:
            rr = m.run(self.steering.rows([res.qalpha_limit_Pa_rad]), state, record=True)
            traj = rr.trajectory(0)
        return res, float(cur.on_orbit_mass_kg[0]), traj


def element_propellant(vehicle, t_since_liftoff: float):
    """Nominal propellant per element [kg] and attachment flags at t [s] (non-throttleable engines: the flight
    software's schedule, from the vehicle data it carries)."""
    prop, att = [], []
    for e, el in enumerate(vehicle.elements):
        md = sum(g.n_engines * g.mdot_kg_s for g in vehicle.engine_groups if g.element == e)
        p = max(0.0, el.prop_initial_kg - md * max(t_since_liftoff, 0.0))
        prop.append(p)
        att.append(not (el.jettison_on_depletion and md > 0 and p <= 0.0))
    return prop, att


class ReplanningFlightSoftware:
    """``flightsim.fsw.FlightSoftware`` wrapping ``gnc.fsw.full_ascent.FullAscentFlightSoftware`` with in-flight
    re-planning of the phase-3 Q-alpha limit (one trajectory: the limit is one parameter of the wrapped software).

    inner: FullAscentFlightSoftware; replanner: Replanner; wind: a wind-knowledge object
    (``gnc.navigation.wind_estimator``); vehicle: the vehicle data the flight software carries (propellant
    schedule); fail: optional callable(t) -> bool that makes the re-plan at t fail (fault injection for tests).
    Events recorded in the result: 'replan.accepted', 'replan.applied', 'replan.rejected'.
    """

    def __init__(self, inner, replanner: Replanner, wind, vehicle, fail=None, clock=time.perf_counter):
        self.inner = inner
        self.atm = inner.atm
        self.replanner = replanner
        self.wind = wind
        self.vehicle = vehicle
        self.fail = fail
        self.clock = clock
        self.cfg = replanner.config
        self.dt = self.atm.dt

    # -- the Q-alpha limit and profile of the wrapped guidance
    def qalpha_limit(self) -> float:
        return self.atm.qalpha_limit

    def _set_plan(self, qa: float, profile=None) -> None:
        g = dataclasses.replace(self.atm.guidance, qalpha_limit=float(qa),
                                **({"accel_profile": profile} if profile is not None else {}))
        self.atm.set_guidance(g)

    def reset(self, n: int, t0: float) -> None:
        if n != 1:
            raise InputError("n (trajectories)", n, "1 (the Q-alpha limit is one parameter of the flight software)")
        self.inner.reset(n, t0)
        self.t0 = t0
        self.k = 0
        self.wind.reset(n, t0)
        self.r0 = self.atm.navigated_state()[0].copy()
        self.pending = None
        self.events: list[ReplanEvent] = []
        self.lim_started = False
        self.qa_initial = self.qalpha_limit()
        c = self.cfg
        self.requests = sorted(float(x) for x in c.times_s)
        self.next_every = None
        self.qa_hist = []

    def telemetry(self) -> dict:
        tele = dict(self.inner.telemetry())
        tele["qalpha_limit_Pa_rad"] = np.array([self.qalpha_limit()])
        return tele

    def _nav(self):
        r, v = self.atm.navigated_state()
        return r[0].copy(), v[0].copy()

    def _due(self, ts: float, phase: float) -> bool:
        if phase != 3:
            return False
        due = False
        while self.requests and ts >= self.requests[0] - 1e-9:
            self.requests.pop(0)
            due = True
        c = self.cfg
        if c.every_s > 0 and ts <= c.t_stop_s:
            if self.next_every is None:
                self.next_every = ts
            if ts >= self.next_every - 1e-9:
                self.next_every += c.every_s
                due = True
        return due

    def step(self, t: float, meas: Measurements) -> Commands:
        cmd = self.inner.step(t, meas)
        tele = self.atm.telemetry()
        ts = t - self.t0
        events = list(cmd.events)
        phase = float(tele["phase"][0])
        if float(tele["load_relief"][0]) > 0.5:
            self.lim_started = True
        w = tele["airdata_weight"]
        good = np.asarray(w, float) > 0.5
        self.wind.update(ts, tele["alt_hat_m"], np.where(good, tele["wind_hat_N_m_s"], np.nan),
                         np.where(good, tele["wind_hat_E_m_s"], np.nan))
        # a decided plan is applied latency_frames after its request
        if self.pending is not None and self.k >= self.pending[0]:
            _, qa, prof, ev = self.pending
            if phase == 3:
                self._set_plan(qa, prof)
                ev.t_apply_s = ts
                events.append((0, "replan.applied", f"Q-alpha limit {qa:.1f} Pa rad"))
            else:
                ev.accepted = False
                ev.reason = "phase 3 ended before the plan could be used"
                events.append((0, "replan.rejected", ev.reason))
            self.pending = None
        if self._due(ts, phase):
            ev = self._replan(ts, tele)
            self.events.append(ev)
            if ev.accepted:
                events.append((0, "replan.accepted", f"Q-alpha limit {ev.qalpha_new_Pa_rad:.1f} Pa rad, predicted "
                               f"{ev.predicted_mass_kg:.0f} kg, {ev.wall_time_s * 1e3:.0f} ms"))
            else:
                events.append((0, "replan.rejected", ev.reason))
        self.k += 1
        return dataclasses.replace(cmd, events=events)

    def _replan(self, ts: float, tele) -> ReplanEvent:
        c = self.cfg
        qa_old = self.qalpha_limit()
        r, v = self._nav()
        alt = float(tele["alt_hat_m"][0])
        prop, att = element_propellant(self.vehicle, ts)
        m = self.replanner.model
        site = self.atm.site
        st = planar_state_from_inertial(ts, r, v, self.r0[0], site.azimuth_rad, site.lat_rad, self.atm.earth.omega,
                                        m.radius_m, prop, att, alt_m=alt, phase=3,
                                        limiting_started=self.lim_started)
        wind = self.wind.knowledge(ts, alt)
        req = self.replanner.fuel_pad.required_kg(ts)
        sd = {"downrange_m": st.downrange_m, "alt_m": st.alt_m, "v_horizontal_m_s": st.v_horizontal_m_s,
              "v_vertical_m_s": st.v_vertical_m_s}
        t0 = self.clock()
        try:
            if self.fail is not None and self.fail(ts):
                raise RuntimeError("injected optimizer failure")
            res, m_cur, traj = self.replanner.replan(st, wind, qa_old)
            err = None
            sd["measured_wind_scale"] = self.replanner.last_wind_scale
        except Exception as e:           # recorded; the flight keeps its plan
            res, m_cur, traj, err = None, None, None, f"{type(e).__name__}: {e}"
        wall = self.clock() - t0
        name = getattr(self.wind, "name", "wind")
        if err is not None:
            return ReplanEvent(ts, None, False, f"search failed ({err}); current plan kept", qa_old, None, None,
                               m_cur, req, None, 0, wall, name, sd)
        if wall > c.budget_s:
            return ReplanEvent(ts, None, False, f"over budget ({wall:.3f} s > {c.budget_s:g} s); current plan kept",
                               qa_old, res.qalpha_limit_Pa_rad, res.predicted_mass_kg, m_cur, req, res.pad_met,
                               res.evaluations, wall, name, sd)
        prof = None
        if traj is not None:
            prof = _spliced_profile(self.atm.guidance.accel_profile, traj, ts)
        sd["search_qalpha_Pa_rad"] = res.grid_Pa_rad.tolist()
        sd["search_mass_kg"] = res.grid_mass_kg.tolist()
        ev = ReplanEvent(ts, None, True, "accepted", qa_old, res.qalpha_limit_Pa_rad, res.predicted_mass_kg, m_cur,
                         req, res.pad_met, res.evaluations + 1 + (1 if traj is not None else 0), wall, name, sd)
        self.pending = (self.k + c.latency_frames, res.qalpha_limit_Pa_rad, prof, ev)
        if c.latency_frames == 0:
            self._set_plan(res.qalpha_limit_Pa_rad, prof)
            ev.t_apply_s = ts
            self.pending = None
        return ev


def _spliced_profile(old, traj: dict, t_from: float):
    """Stored profile: ``old`` before t_from, the predicted acceleration direction of phase 3 from t_from on."""
    from gnc.guidance.atmospheric import AccelDirectionProfile
    t = np.asarray(traj["t_s"])
    p = np.asarray(traj["accel_pitch_rad"])
    k = (np.asarray(traj["phase"]) == 3) & (t > t_from)
    tt, ii = np.unique(t[k], return_index=True)
    if tt.size < 2:
        return None
    keep = old.t_s <= t_from
    return AccelDirectionProfile(np.concatenate([old.t_s[keep], tt]), np.concatenate([old.pitch_rad[keep],
                                                                                     p[k][ii]]))
