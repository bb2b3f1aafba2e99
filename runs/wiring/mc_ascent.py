"""The closed-loop A.L.S. ascent to orbit as a Monte Carlo flight function (``flightsim.study`` contract).

    from runs.wiring.mc_ascent import AscentMC
    flight = AscentMC.design()                 # the nominal design run, once per study (pre-flight design)
    Study(flight, load_spec("vehicles/dispersions/default.toml"), n_runs=1000, seed=1, out_dir="out/mc").run()

``AscentMC`` is a frozen, picklable object; ``flight(draws, run_indices)`` flies the whole batch as ONE batched
``Simulation.run`` (leading dimension N = len(draws)) with the full flight software of ``runs.wiring.ascent`` (phases
1-3 with the stored steering profile and Q-alpha load relief, booster separation, PEG to cutoff), and returns one
metrics dict per run.

The stored steering profile comes from the design run of ``runs.wiring.ascent.design_profile`` in the mission's design
wind. It is pre-flight design, not a dispersion: ``AscentMC.design()`` computes it once (at the mission's dt of
0.01 s) and the object carries it to every worker.

What each run's draws change (keys of ``vehicles/dispersions/default.toml``; absent keys take nominal values):

* wind: ``wind.profile.*`` -- the design profile (e.g. Van69, flown as a headwind along the launch azimuth)
  times the drawn ``scale``, or the synthetic random profile (``alt_m``, ``north_m_s``, ``east_m_s``), or none;
  ``wind.gust.t_s`` / ``wind.gust.ned_m_s``: discrete gust + Dryden turbulence, added by the core (per run);
* engines, per group (``flightsim.deltas.VehicleDeltas``; the group drawing from element ``core`` takes the keys
  ``vehicle.engines.core.*``): ``thrust_scale`` (vacuum thrust), ``isp_scale`` (mass flow = thrust scale / Isp
  scale), ``misalignment`` (pitch, yaw added to the installed cant). The flight software knows only nominal values;
  the reported ``thrust_multiplier`` / ``mdot_multiplier`` are their lift-off-thrust-weighted means;
* mass, per element: ``vehicle.mass.<element>.dry_mass_delta`` (added at the element's dry centre of mass) and
  ``cg_x_delta``, ``cg_z_delta`` (the dry structure moved), leaving with the element at jettison;
* aerodynamics: ``vehicle.aero.CA_scale``, ``CN_scale`` (multipliers), ``xcp_delta`` (centre of pressure moved
  along the body axis, positive towards the nose);
* sensors: IMU accelerometer bias, scale factor, platform misalignment, gyro bias (platform drift), random
  walks and the optional accelerometer pulse weight ``velocity_quantum`` (``sensors.imu.*``), each run from its own generator seeded by ``sensors.noise_seed`` (``RunIMU``);
* initial conditions: ``initial.azimuth_delta`` and ``initial.attitude_error`` (yaw, pitch, roll) on the pad;
* propellant: ``vehicle.mass.<element>.propellant_scale`` (the load, a fraction <= 1 of the capacity the mass
  table ends at) and the engines' ``mixture_ratio_scale`` against the ``nominal_mixture_ratio`` the tanks were
  loaded at (the unusable residual of the propellant left over stays aboard as dry mass);
* the wind model ``monthly_vector`` (``flightsim.wind_stats``): a statistical profile of the lift-off month.

Not flown: ``liftoff_delay`` (without effect: the target plane goes through the position at PEG engagement).

Outcome (``_metrics``; criteria from the data files, ``OutcomeCriteria``): every run's orbit comes from its final
truth state (at a PEG cutoff propagated back to the cutoff instant): perigee and apogee altitude, inclination. A
run is a success (status 'ok') only with the orbit inside the mission's ``[insertion_tolerance]`` bands (3-sigma
navigation budget + guidance error, ``runs/studies/nav_budget.py``) and Q-alpha below the vehicle's ``[structure]``
capability. Otherwise it is 'failed' with the reason ``"<class> at t = <time> s: <detail>"``, the class being the
first cause in time of ``flightsim.study.stats.FAILURE_CLASSES``: numerical (non-finite state, table out of
range), ground impact, structural load exceeded (first record above the capability), loss of control (first
record beyond the mission's ``[outcome]`` bounds on roll rate, pitch/yaw rate, the attitude error of phases 1-3
or the angle of attack while the dynamic pressure exceeds a floor), and for an orbit outside the bands propellant
depletion short of target (the orbiting stage ran dry before the cutoff), suborbital (perigee below the mission's
suborbital altitude) or orbit outside tolerance. Quantities that do not exist for a failed flight (on-orbit mass,
insertion errors, guidance errors) are not reported (NaN in runs.csv). A success also reports ``insertion_ok``
(issue 5's guidance-precision tolerances applied to the truth) and the guidance error against the navigated
state (``guidance_*``) beside the navigation error; every run with an orbit reports ``propellant_margin_kg``
(left at cutoff, or negative: what a run that ran dry lacked, by the rocket equation).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from flightsim.constants import DEG, PSF_DEG
from flightsim.fsw import FrameTruth, Measurements
from flightsim.sensors import PlatformIMU
from gnc.fsw.compiled_executive import attitude_monitor

# issue 5's insertion tolerances (the Monte Carlo success criterion ``insertion_ok``)
INSERTION_TOL = {"altitude_error_m": 100.0, "speed_error_m_s": 0.3, "flight_path_angle_error_deg": 0.01,
                 "inclination_error_deg": 0.01}
HISTORY = ("t_s", "qalpha_Pa_rad", "alt_m", "speed_m_s")


@dataclass(frozen=True)
class OutcomeCriteria:
    """What a successful flight is, from the data files (SI). ``OutcomeCriteria.load(vehicle, mission)`` reads
    the mission's ``[insertion_tolerance]`` (bands about the target orbit: 3-sigma navigation budget plus
    guidance error, derived in ``runs/studies/nav_budget.py``) and ``[outcome]`` (loss-of-control bounds, suborbital
    perigee) and the vehicle's ``[structure]`` (Q-alpha capability), each with its reason in the file."""

    perigee_band_m: float
    apogee_band_m: float
    inclination_band_rad: float
    qalpha_capability_Pa_rad: float
    qalpha_design_Pa_rad: float
    attitude_error_bound_rad: float
    pitch_yaw_rate_bound_rad_s: float
    roll_rate_bound_rad_s: float
    angle_of_attack_bound_rad: float
    angle_of_attack_qbar_floor_Pa: float
    suborbital_perigee_alt_m: float

    @classmethod
    def load(cls, vehicle_file: str, mission_file: str) -> "OutcomeCriteria":
        import tomllib

        from flightsim.errors import InputError
        from vehicles.loader import load_structure
        from vehicles.units import Fields
        with open(mission_file, "rb") as fh:
            mis = tomllib.load(fh)
        st = load_structure(vehicle_file)
        T = Fields(mis.get("insertion_tolerance", {}), f"{mission_file}: insertion_tolerance")
        O = Fields(mis.get("outcome", {}), f"{mission_file}: outcome")
        for key, v in (("qalpha_capability", st.qalpha_capability_Pa_rad),
                       ("qalpha_design_limit", st.qalpha_design_limit_Pa_rad)):
            if v is None:
                raise InputError(f"{vehicle_file}: structure.{key}", "missing",
                                 "a required field ([number, \"unit\"] in q_alpha): the Monte Carlo judges loads by it",
                                 problem="is")
        return cls(perigee_band_m=T.q("perigee_altitude", "length", lo=0.0, lo_open=True),
                   apogee_band_m=T.q("apogee_altitude", "length", lo=0.0, lo_open=True),
                   inclination_band_rad=T.q("inclination", "angle", lo=0.0, lo_open=True),
                   qalpha_capability_Pa_rad=st.qalpha_capability_Pa_rad,
                   qalpha_design_Pa_rad=st.qalpha_design_limit_Pa_rad,
                   attitude_error_bound_rad=O.q("attitude_error_bound", "angle", lo=0.0, lo_open=True),
                   pitch_yaw_rate_bound_rad_s=O.q("pitch_yaw_rate_bound", "angular_rate", lo=0.0, lo_open=True),
                   roll_rate_bound_rad_s=O.q("roll_rate_bound", "angular_rate", lo=0.0, lo_open=True),
                   angle_of_attack_bound_rad=O.q("angle_of_attack_bound", "angle", lo=0.0, lo_open=True),
                   angle_of_attack_qbar_floor_Pa=O.q("angle_of_attack_qbar_floor", "pressure", lo=0.0),
                   suborbital_perigee_alt_m=O.q("suborbital_perigee_altitude", "length"))


@dataclass(frozen=True)
class PerformanceReserve:
    """The mission's flight performance reserve (``[performance_reserve]`` of the mission file, issue 17.1), SI.

    As launch-vehicle performance is booked: the payload a mission may fly is the vehicle's capability net of a
    reserve held in propellant, sized so that the dispersed flights still reach the target orbit with the
    probability ``success_probability``. Here the reserve is sized from the Monte Carlo's propellant statistics:
    the ``1 - success_probability`` quantile of the propellant margin (left at cutoff, negative: what a depleted
    run lacked) of the default study flown with the vehicle file's payload, turned into payload by the measured
    exchange ratio (propellant margin gained per kg of payload given up). ``payload_offload_kg`` is the payload the
    mission gives up for it: the nominal ascent, the design, the re-plan and every Monte Carlo run fly the payload
    element that much lighter (``vehicles.loader.load_vehicle_for_mission``, the one loader), so the vehicle flies
    with the reserve. The sizing numbers are stated in the mission
    file next to the key; ``flightsim montecarlo`` reports, for a study (stats.json
    ``margins.performance_reserve``, ``flightsim.study.stats.reserve_for_probability``), the margin quantile at that
    probability and the runs short of propellant, i.e. the success probability the reserve bought."""

    success_probability: float
    payload_offload_kg: float
    payload_element: str = "payload"

    @classmethod
    def of(cls, mission) -> "PerformanceReserve":
        """The reserve of a loaded mission (``vehicles.loader.Mission``: payload_offload_kg, payload_element,
        reserve_success_probability; read and range-checked by the mission loader, the one reader)."""
        P = mission.reserve_success_probability
        return cls(success_probability=float("nan") if P is None else float(P),
                   payload_offload_kg=float(mission.payload_offload_kg), payload_element=mission.payload_element)

    @classmethod
    def load(cls, mission_file: str) -> "PerformanceReserve":
        """``of`` the mission file (path or name)."""
        from vehicles import load_mission
        return cls.of(load_mission(mission_file))


def _get(d: dict, key: str, default):
    v = d.get(key, default)
    return default if v is None else v


# the Monte Carlo's IMU (per-run errors and generators; errors on the attitude, velocity and angle increments)
RunIMU = PlatformIMU


class _PhaseOnlyTelemetry:
    """The ascent flight software with its telemetry cut to the flight phase (``flightsim.fsw.FlightSoftware``):
    the executive records every telemetry channel at every record, and a Monte Carlo run needs only the phase
    (25 channels cost about 40 % of the recording memory and time).

    It also keeps, per run, what the outcome classification needs from the flight software without recording
    it every frame: the navigated state (r_I, v_I) at the frame the flight software ends the run (``nav_stop``,
    NaN until then; the truth's final state is at the same instant) and the first time the attitude error of the
    atmospheric phases (pitch attitude error of the attitude controller, phases 1-3) exceeded
    ``att_bound_rad`` (``t_att``, inf if never), with its largest magnitude (``att_max_rad``)."""

    def __init__(self, fsw, att_bound_rad: float = math.inf):
        self.fsw = fsw
        self.peg4 = fsw.peg4
        self.att_bound = float(att_bound_rad)

    def reset(self, n: int, t0: float) -> None:
        self.fsw.reset(n, t0)
        self.nav_stop = np.full((n, 6), np.nan)
        self.t_att = np.full(n, np.inf)
        self.att_max_rad = np.zeros(n)

    def _nav(self):
        r, v = self.fsw.atm.navigated_state()
        return np.hstack([r, v])

    def step(self, t, meas):
        cmd = self.fsw.step(t, meas)
        tele = self.fsw.atm.tele
        e = tele.get("e_pitch_rad")
        if e is not None:
            attitude_monitor(float(t), e, tele["phase"], self.att_bound, self.att_max_rad, self.t_att)
        if cmd.stop is not None:
            new = np.asarray(cmd.stop, bool) & np.isnan(self.nav_stop[:, 0])
            if new.any():
                self.nav_stop[new] = self._nav()[new]
        return cmd

    def telemetry(self) -> dict:
        return {"phase": self.fsw.atm.telemetry()["phase"]}

    def compiled_executive(self, sensors):
        """The flights' frames in the compiled loop (``gnc.fsw.compiled_executive``) with this monitor, where it has one."""
        from gnc.fsw.compiled_executive import CompiledLoop
        if type(self).step is not _PhaseOnlyTelemetry.step:
            return None
        f = self.fsw
        return CompiledLoop.for_flight_software(f.atm, f, sensors, monitor=self)


class _BatchWind:
    """The onboard wind estimate of every run of a batch (``gnc.navigation.wind_estimator.OnboardWindEstimator``'s
    equations, vectorised): per run and component a random-walk Kalman filter (F = H = 1, Q = q dt, R = r^2,
    P0 = 30^2) on the flight software's air-data wind, stored against the navigated altitude in bins. Identity
    dynamics make the covariance the same for both components, so the filter is scalar per run (P (N,))."""

    def __init__(self, n: int, dt: float, q_m2_s3: float = 4.0, r_m_s: float = 3.0, bin_m: float = 250.0,
                 h_max_m: float = 30000.0):
        self.q, self.r2, self.dt, self.bin_m, self.h_max = q_m2_s3, r_m_s ** 2, dt, bin_m, h_max_m
        self.x = np.zeros((n, 2))
        self.P = np.full(n, 30.0 ** 2)
        self.bins = np.full((n, int(math.ceil(h_max_m / bin_m)) + 1, 2), np.nan)

    def update(self, alt, wn, we) -> None:
        self.P += self.q * self.dt
        ok = np.isfinite(alt) & np.isfinite(wn) & np.isfinite(we)
        if not ok.any():
            return
        K = self.P[ok] / (self.P[ok] + self.r2)
        z = np.stack([wn[ok], we[ok]], axis=1)
        self.x[ok] += K[:, None] * (z - self.x[ok])
        self.P[ok] *= 1.0 - K
        i = np.flatnonzero(ok & (alt >= 0.0) & (alt <= self.h_max))
        self.bins[i, (alt[i] // self.bin_m).astype(np.int64)] = self.x[i]

    def knowledge(self, j: int, alt_m: float, prelaunch):
        """Run j's wind knowledge: the binned estimate below ``alt_m``, the pre-launch profile above
        (``OnboardWindEstimator.knowledge``)."""
        from gnc.navigation.wind_estimator import splice_profiles
        b = self.bins[j]
        k = np.flatnonzero(np.isfinite(b[:, 0]))
        if k.size < 2:
            return prelaunch
        a = np.concatenate([[0.0], (k + 0.5) * self.bin_m])
        n = np.concatenate([[b[k[0], 0]], b[k, 0]])
        e = np.concatenate([[b[k[0], 1]], b[k, 1]])
        return splice_profiles((a, n, e), prelaunch, min(alt_m, float(a[-1])), name="onboard estimate")


class _Replanning:
    """In-flight re-planning in every run of a batch (thesis 6.2-6.4; ``gnc.planning.replan``): between two
    compiled frames, at the request time each run still in phase 3 calls the predictive simulation from its own
    navigated state with its own onboard wind estimate (``_BatchWind``; pre-launch profile above the current
    altitude) and picks its own Q-alpha limit (``Replanner``: the least limit meeting the fuel pad of eq.
    6.1-6.3), applied ``latency_frames`` later to that run only (``GUID_STATE.qa_run``). Deterministic: the
    budget is the number of predictive evaluations, not wall time (a study's runs must re-fly bit for bit).
    Records per run: the limit chosen, the predicted mass and whether the predicted pad was met."""

    def __init__(self, inner: "_PhaseOnlyTelemetry", replanner, prelaunch, vehicle, site, earth, times_s=(60.0,),
                 latency_frames: int = 1):
        self.inner, self.replanner, self.prelaunch = inner, replanner, prelaunch
        self.vehicle, self.site, self.earth = vehicle, site, earth
        self.times = tuple(sorted(float(t) for t in times_s))
        self.latency = int(latency_frames)
        self.peg4 = inner.peg4
        self.fsw = inner.fsw

    def __getattr__(self, k):            # nav_stop, t_att, att_max_rad, ... of the wrapped telemetry
        return getattr(self.__dict__["inner"], k)

    def reset(self, n: int, t0: float) -> None:
        self.inner.reset(n, t0)
        self.t0, self.k, self.n = t0, 0, n
        self.wind = _BatchWind(n, self.fsw.atm.dt)
        self.r0 = self.fsw.atm.navigated_state()[0][0].copy()
        self.todo = list(self.times)
        self.pending = []
        self.lim_started = np.zeros(n, bool)
        self.rp_qa = np.full(n, np.nan)
        self.rp_mass = np.full(n, np.nan)
        self.rp_req = np.full(n, np.nan)
        self.rp_pad = np.full(n, np.nan)
        self.rp_cur = np.full(n, np.nan)
        self.rp_ws = np.full(n, np.nan)

    def step(self, t, meas):
        cmd = self.inner.step(t, meas)
        atm = self.fsw.atm
        tele = atm.tele
        ts = t - self.t0
        self.lim_started |= np.nan_to_num(tele["load_relief"]) > 0.5
        good = np.nan_to_num(tele["airdata_weight"]) > 0.5
        self.wind.update(np.asarray(tele["alt_hat_m"], float), np.where(good, tele["wind_hat_N_m_s"], np.nan),
                         np.where(good, tele["wind_hat_E_m_s"], np.nan))
        for item in [p for p in self.pending if self.k >= p[0]]:
            self.pending.remove(item)
            _, j, qa = item
            if atm.phase[j] == 3.0:
                atm.set_run_qalpha_limit(j, qa)
        if self.todo and ts >= self.todo[0] - 1e-9:
            self.todo.pop(0)
            for j in np.flatnonzero(np.asarray(atm.phase) == 3.0):
                self._replan(int(j), ts, tele)
        self.k += 1
        return cmd

    def _replan(self, j, ts, tele) -> None:
        from gnc.planning.predictive import planar_state_from_inertial
        from gnc.planning.replan import element_propellant
        atm = self.fsw.atm
        r, v = atm.navigated_state()
        alt = float(tele["alt_hat_m"][j])
        prop, att = element_propellant(self.vehicle, ts)
        m = self.replanner.model
        st = planar_state_from_inertial(ts, r[j].copy(), v[j].copy(), self.r0, self.site.azimuth_rad,
                                        self.site.lat_rad, self.earth.omega, m.radius_m, prop, att, alt_m=alt,
                                        phase=3, limiting_started=bool(self.lim_started[j]))
        qa_now = atm.run_qalpha_limit(j)
        try:
            res, m_cur, _ = self.replanner.replan(st, self.wind.knowledge(j, alt, self.prelaunch), qa_now)
        except Exception:                 # noqa: BLE001 - a failed search keeps the current plan (recorded: NaN)
            return
        self.rp_qa[j], self.rp_mass[j], self.rp_req[j] = res.qalpha_limit_Pa_rad, res.predicted_mass_kg, \
            res.required_mass_kg
        self.rp_pad[j], self.rp_cur[j] = float(res.pad_met), m_cur
        self.rp_ws[j] = self.replanner.last_wind_scale
        if self.latency == 0:
            atm.set_run_qalpha_limit(j, res.qalpha_limit_Pa_rad)
        else:
            self.pending.append((self.k + self.latency, j, res.qalpha_limit_Pa_rad))

    def telemetry(self) -> dict:
        return self.inner.telemetry()


REPLAN_STATE = ("rp_qa", "rp_mass", "rp_req", "rp_pad", "rp_cur", "rp_ws")

RELIEF_LAWS = ("thesis", "bounded", "sideslip", "bounded+sideslip")
"""Load-relief laws a study can fly (``gnc.guidance.atmospheric``): the thesis' pitch relief, the bounded relief
(Q-alpha limit rising from 2,750 towards 3,300 psf-deg as the steering error grows from 5 to 15 deg), the sideslip
(total-angle) relief (the default: the flight software's, ``AtmosphericGuidanceConfig.relief_sideslip``), or
bounded and sideslip together."""


def _law(step_law) -> dict:
    """Guidance overrides of the law flown: {} (the default, the tracking set) or the former step law."""
    from gnc.guidance.atmospheric import STEP_LAW
    return dict(STEP_LAW) if step_law else {}


def relief_overrides(relief: str) -> dict:
    """AtmosphericGuidanceConfig settings of a load-relief law of ``RELIEF_LAWS``."""
    from flightsim.constants import DEG
    over = {}
    if "bounded" in relief:
        over.update(relief_steer_error_rad=(5.0 * DEG, 15.0 * DEG), relief_qalpha_ceiling=3300.0 * PSF_DEG)
    over["relief_sideslip"] = "sideslip" in relief
    return over


@dataclass(frozen=True)
class AscentMC:
    """Monte Carlo flight function of the full closed-loop ascent (module docstring). Build with ``design()``.

    profile_t_s, profile_pitch_rad: the stored acceleration-direction profile (design run). dt [s]: RK4 step of
    the dispersed flights (0.01-0.1; default one step per 0.1 s flight-software frame: the actuator is advanced
    exactly inside the step, ``flightsim.kernel.actuator_exact``; accuracy in ``runs/bench/montecarlo.py --check-dt``); record_dt [s]: recording interval
    (multiple of 0.1 s; maxima of Q, Q-alpha and gimbal are taken over the frames on this grid); history_dt [s]: spacing of
    the stored history; sensors: model the IMU errors of the draws (False: ideal IMU); faults: {run: 'raise' |
    'nan' | 'fail'} injected failures for tests.
    """

    profile_t_s: tuple
    profile_pitch_rad: tuple
    vehicle: str = "als"
    mission: str = "als"
    dt: float = 0.1
    record_dt: float = 0.1
    history_dt: float = 2.0
    t_final: float = 600.0
    sensors: bool = True
    qalpha_limit_psf_deg: float | None = None
    faults: dict = field(default_factory=dict)
    replan: bool = False
    replan_times_s: tuple = (60.0,)
    pad_fraction: float = 0.0015
    relief: str = "sideslip"
    payload_offload_kg: float | None = None
    step_law: bool = False      # fly the flight software's former step law (gnc.guidance.atmospheric.STEP_LAW)

    def __post_init__(self):
        if self.relief not in RELIEF_LAWS:
            from flightsim.errors import InputError
            raise InputError("relief", self.relief, ", ".join(RELIEF_LAWS))

    def check_spec(self, spec) -> None:
        """Refuse dispersions this flight function would not fly (module function ``check_spec``)."""
        check_spec(spec, self.vehicle)

    # the local pool of flightsim.study.Study forks its workers from the study's process after ``prepare``: they
    # inherit the imports, the built context and the loaded compiled code instead of starting an interpreter and
    # loading the numba cache each (about 2 s of CPU per worker). Safe because a worker with one numba thread
    # never enters the threading layer (flightsim.sim: serial advance with one thread)
    start_method = "fork"

    def prepare(self, spec, seed: int) -> None:
        """Build the context and load the compiled code in this process (a pool forked after it inherits
        both): one flight of run 0's draw whose result is discarded (the runs' draws come from their own
        generators; a worker's context is reused across its batches anyway)."""
        import dataclasses
        try:
            dataclasses.replace(self, faults={}).fly(spec.draw_batch([0], seed), [0])   # same context key
        except Exception:  # noqa: BLE001 - a warm-up only: the workers fly (and report) every run themselves
            pass

    def payload_offload(self, c=None) -> float:
        """Payload given up for the flight performance reserve [kg]: this object's ``payload_offload_kg``, or
        (None) the mission's ``[performance_reserve] payload_offload`` (``PerformanceReserve``), as the vehicle
        the runs fly was loaded with (``vehicles.loader.load_vehicle_for_mission`` in ``runs.wiring.ascent.build``:
        the vehicle, its onboard model and PEG's burnout mass all carry the payload net of it)."""
        return float((c or self._ctx())["b"].vehicle.metadata["performance_reserve"]["payload_offload_kg"])

    def qalpha_limit_Pa_rad(self) -> float:
        """The Q-alpha limit the flight software flies [Pa rad] (the mission's unless overridden)."""
        return float(self._ctx()["b"].qa_lim)

    # -- construction ------------------------------------------------------------------------------------------
    @classmethod
    def design(cls, vehicle: str = "als", mission: str = "als", **kw) -> "AscentMC":
        """Run the nominal design (``runs.wiring.ascent.design_profile`` at dt = 0.01 s in the design wind) once and
        return the flight function carrying its stored profile."""
        from runs.wiring.ascent import AscentSetup, build, design_profile
        # the profile is designed for the vehicle the runs fly: the payload net of the reserve (payload_offload_kg)
        setup = AscentSetup(vehicle=vehicle, mission=mission, qalpha_limit_psf_deg=kw.get("qalpha_limit_psf_deg"),
                            payload_offload_kg=kw.get("payload_offload_kg"),
                            guidance_overrides=_law(kw.get("step_law")))
        b = build(setup)
        prof, _ = design_profile(b, setup)
        return cls(tuple(np.asarray(prof.t_s, float).tolist()), tuple(np.asarray(prof.pitch_rad, float).tolist()),
                   vehicle=vehicle, mission=mission, **kw)

    def _ctx_key(self) -> tuple:
        """Everything the cached context is built from: the whole stored profile (times and pitch values; two
        designs on the same time grid differ only in the pitch), the flight settings and the relief law."""
        return (self.vehicle, self.mission, self.dt, self.record_dt, self.qalpha_limit_psf_deg,
                tuple(self.profile_t_s), tuple(self.profile_pitch_rad), self.replan, tuple(self.replan_times_s),
                self.pad_fraction, self.relief, self.payload_offload_kg, self.step_law)

    def _ctx(self):
        """Per-process cache of the built vehicle, mission and flight software (not pickled)."""
        key = self._ctx_key()
        c = _CACHE.get(key)
        if c is None:
            from gnc.guidance.atmospheric import AccelDirectionProfile
            from runs.wiring.ascent import AscentSetup, build, flight_software
            from vehicles import load_wind_profile
            setup = AscentSetup(vehicle=self.vehicle, mission=self.mission, dt=self.dt,
                                qalpha_limit_psf_deg=self.qalpha_limit_psf_deg,
                                guidance_overrides=dict(relief_overrides(self.relief), **_law(self.step_law)),
                                payload_offload_kg=self.payload_offload_kg)
            b = build(setup)
            prof = AccelDirectionProfile(np.array(self.profile_t_s), np.array(self.profile_pitch_rad))
            from vehicles.loader import _resolve
            crit = OutcomeCriteria.load(str(_resolve(self.vehicle, "vehicle.toml")), b.mission.file)
            fsw = _PhaseOnlyTelemetry(flight_software(b, setup, prof), crit.attitude_error_bound_rad)
            if self.replan:
                from gnc.planning.replan import ReplanConfig, Replanner
                from runs.wiring.replan import replan_parts
                model, steering, pad, _ = replan_parts(b, self.pad_fraction, tracking=not self.step_law)
                # the guard of gnc.planning.replan: the wind met (default) and the structure's limit load as ceiling
                cfg = ReplanConfig(times_s=tuple(self.replan_times_s), budget_s=math.inf,
                                   qa_ceiling=crit.qalpha_design_Pa_rad)
                fsw = _Replanning(fsw, Replanner(model, steering, pad, cfg), b.w_design, b.vehicle, b.site, b.earth,
                                  self.replan_times_s, cfg.latency_frames)
            from flightsim.sim import Simulation
            sim = Simulation(b.vehicle, b.earth, wind=None, dt=self.dt, fsw_dt=b.mission.gnc_dt_s,
                             flight_software=fsw, record_dt=self.record_dt)
            T = np.array([g.n_engines * g.thrust_vac_N for g in b.vehicle.engine_groups])
            w_group = {grp.name: T[g] / T.sum() for g, grp in enumerate(b.vehicle.engine_groups)}
            c = dict(b=b, setup=setup, fsw=fsw, sim=sim, w_group=w_group, wind_cache={}, load_wind=load_wind_profile,
                     crit=crit, ve=float(fsw.peg4.ve), reserve=PerformanceReserve.of(b.mission))
            _CACHE.clear()
            _CACHE[key] = c
        return c

    # -- the flight function ------------------------------------------------------------------------------------
    def __call__(self, draws: list[dict], run_indices: list[int]) -> list:
        return self.fly(draws, run_indices)[0]

    def fly(self, draws: list[dict], run_indices: list[int], keep: bool = False):
        """Fly a batch: (one metrics dict or exception per run, and with ``keep`` the ``FlownBatch`` holding the
        full SimResult (every state and output channel on the record grid) and what the metrics were made of,
        for re-flights and re-classification; None without ``keep``)."""
        kinds = [self.faults.get(int(i)) for i in run_indices]
        if "raise" in kinds:
            bad = [i for i, k in zip(run_indices, kinds) if k == "raise"]
            raise RuntimeError(f"injected failure in run(s) {bad}")
        c = self._ctx()
        b, sim, fsw = c["b"], c["sim"], c["fsw"]
        n = len(draws)
        winds, wind_peak = self._winds(c, draws)
        gust, gust_dt = self._gusts(draws)
        mult, deltas, mean, prop0 = self._vehicle(c, draws)
        ic = self._initial(c, draws, prop0)
        sim.sensors = self._sensors(draws) if self.sensors else None
        if sim.sensors is None:
            from flightsim.fsw import IdealSensors
            sim.sensors = IdealSensors()
        # a study's batch records only the channels _metrics reads (a kept batch: all, for re-flights and plots)
        res = sim.run(ic, self.t_final, wind=winds, gust_ned=gust, gust_dt=gust_dt, multipliers=mult,
                      deltas=deltas, record=None if keep else metric_channels(sim.state_names))
        out = []
        for j in range(n):
            try:
                out.append(self._metrics(c, res, j, draws[j], wind_peak[j], mean))
            except Exception as e:  # noqa: BLE001 - one run's bad numbers never cost the others
                out.append(e)
        for j, k in enumerate(kinds):
            if k == "nan" and isinstance(out[j], dict):
                out[j]["on_orbit_mass_kg"] = float("nan")
            elif k == "fail" and isinstance(out[j], dict):
                out[j].update(status="failed", reason="loss of control at t = 0.0 s: injected")
        if not keep:
            return out, None
        keys = ("nav_stop", "t_att", "att_max_rad") + (REPLAN_STATE if self.replan else ())
        return out, FlownBatch(res, list(draws), wind_peak, mean, {k: np.copy(getattr(fsw, k)) for k in keys},
                               np.copy(fsw.peg4.cutoff_time_s))

    def classify(self, batch: "FlownBatch", j: int, criteria: "OutcomeCriteria | None" = None) -> dict:
        """Run j's metrics of a kept batch again, optionally judged with other criteria (the attitude-error
        exceedance time is the flight's own, taken with the criteria it was flown with)."""
        c = dict(self._ctx())
        if criteria is not None:
            c["crit"] = criteria
        c["fsw"] = _Snapshot(batch.fsw_state, batch.cutoff_time_s)
        return self._metrics(c, batch.result, j, batch.draws[j], batch.wind_peak[j], batch.mean)

    # -- pieces --------------------------------------------------------------------------------------------------
    def _winds(self, c, draws):
        from flightsim.wind import WindProfile
        b = c["b"]
        az = math.degrees(b.mission.azimuth_rad)
        winds, peak = [], []
        for d in draws:
            model = _get(d, "wind.profile.model", "design_scaled")
            if model == "none":
                winds.append(None)
                peak.append(0.0)
                continue
            if model in ("random", "monthly_vector"):
                alt, nn, ee = (np.asarray(d[f"wind.profile.{k}"], float) for k in ("alt_m", "north_m_s", "east_m_s"))
                name = "random"
            elif model == "design_scaled":
                des = _get(d, "wind.profile.design", b.flight_wind_name)
                if des not in c["wind_cache"]:
                    c["wind_cache"][des] = c["load_wind"](des, scale=1.0, from_azimuth_deg=az)
                alt, n1, e1 = c["wind_cache"][des]
                s = float(_get(d, "wind.profile.scale", b.flight_scale))
                nn, ee, name = n1 * s, e1 * s, f"{des} x {s:.3f}"
            else:
                raise ValueError(f"wind.profile.model {model!r}")
            winds.append(WindProfile(alt, nn, ee, name=name))
            peak.append(float(np.max(np.hypot(nn, ee))))
        return winds, np.array(peak)

    @staticmethod
    def _gusts(draws):
        if not all("wind.gust.ned_m_s" in d for d in draws):
            return None, 0.1
        t = np.asarray(draws[0]["wind.gust.t_s"], float)
        g = _batch_of_views([d["wind.gust.ned_m_s"] for d in draws])
        if g is None:
            g = np.stack([np.asarray(d["wind.gust.ned_m_s"], float) for d in draws])
        if t.size < 2 or abs(t[0]) > 1e-12 or np.ptp(np.diff(t)) > 1e-9 * t[-1]:
            raise ValueError("wind.gust.t_s must start at 0 with a uniform step")
        return g, float(t[1] - t[0])

    def _vehicle(self, c, draws):
        """The batch's vehicle dispersions: (multipliers, VehicleDeltas, lift-off-thrust-weighted mean scales). The
        payload given up for the flight performance reserve is in the vehicle itself (``payload_offload``), known
        to the flight software as the mission's payload, not a dispersion."""
        from flightsim.deltas import VehicleDeltas
        veh = c["b"].vehicle

        def col(key, default=0.0, size=None):
            if size is None:
                return np.array([float(_get(d, key, default)) for d in draws])
            return np.array([np.broadcast_to(np.asarray(_get(d, key, default), float), (size,)) for d in draws])
        ts, ms, mis = {}, {}, {}
        mean = {"thrust": np.zeros(len(draws)), "mdot": np.zeros(len(draws))}
        for grp in veh.engine_groups:
            el = veh.elements[grp.element].name
            ts[grp.name] = col(f"vehicle.engines.{el}.thrust_scale", 1.0)
            ms[grp.name] = ts[grp.name] / col(f"vehicle.engines.{el}.isp_scale", 1.0)
            mis[grp.name] = col(f"vehicle.engines.{el}.misalignment", 0.0, 2)
            mean["thrust"] += c["w_group"][grp.name] * ts[grp.name]
            mean["mdot"] += c["w_group"][grp.name] * ms[grp.name]
        dm, dcg = {}, {}
        prop0 = np.zeros((len(draws), len(veh.elements)))
        for e, el in enumerate(veh.elements):
            dm[el.name] = col(f"vehicle.mass.{el.name}.dry_mass_delta")
            # propellant load (a fraction of the capacity the mass table ends at) and the unusable residual the
            # engines' mixture ratio leaves: burning at r = r0 (1 + eps) from a load mixed at r0, the propellant
            # that runs out first leaves the usable fraction u = (1 + r) / (1 + r0) min(1, r0 / r); the residual
            # stays aboard (booked at the element's dry centre of mass)
            load = col(f"vehicle.mass.{el.name}.propellant_scale", 1.0) * el.prop_initial_kg
            r0 = col(f"vehicle.engines.{el.name}.nominal_mixture_ratio", 6.0)
            r = r0 * col(f"vehicle.engines.{el.name}.mixture_ratio_scale", 1.0)
            u = (1.0 + r) / (1.0 + r0) * np.minimum(1.0, r0 / r)
            prop0[:, e] = load * u
            dm[el.name] = dm[el.name] + load * (1.0 - u)
            z = np.zeros(len(draws))
            dcg[el.name] = np.stack([col(f"vehicle.mass.{el.name}.cg_x_delta"), z,
                                     col(f"vehicle.mass.{el.name}.cg_z_delta")], axis=1)
        deltas = VehicleDeltas(thrust_scale=ts, mdot_scale=ms, misalignment_rad=mis, dry_mass_kg=dm, dry_cg_m=dcg,
                               xcp_m=col("vehicle.aero.xcp_delta"))
        mult = {"CA": col("vehicle.aero.CA_scale", 1.0), "CN": col("vehicle.aero.CN_scale", 1.0)}
        mean["usable_propellant_kg"] = prop0.sum(axis=1)
        return mult, deltas, mean, prop0

    @staticmethod
    def _initial(c, draws, prop0=None):
        from flightsim.sim import InitialState
        b = c["b"]
        s = b.site
        n = len(draws)
        eul = np.zeros((n, 3))
        for j, d in enumerate(draws):
            ae = np.asarray(_get(d, "initial.attitude_error", np.zeros(3)), float)
            eul[j] = (s.azimuth_rad + float(_get(d, "initial.azimuth_delta", 0.0)) + ae[0],
                      math.pi / 2 + b.eps + ae[1], ae[2])
        return InitialState.from_geodetic(np.full(n, s.lat_rad), np.full(n, s.lon_rad), np.full(n, s.alt_m),
                                          euler321_rad=eul, rates_relative_to_earth=True, prop_kg=prop0)

    @staticmethod
    def _sensors(draws):
        def vec(key):
            return np.array([np.broadcast_to(np.asarray(_get(d, key, 0.0), float), (3,)) for d in draws])
        d0 = draws[0]
        return RunIMU(vec("sensors.imu.accel_bias"), vec("sensors.imu.accel_scale_factor"),
                      vec("sensors.imu.misalignment"), vec("sensors.imu.gyro_bias"),
                      float(_get(d0, "sensors.imu.velocity_random_walk", 0.0)),
                      float(_get(d0, "sensors.imu.angle_random_walk", 0.0)),
                      [int(_get(d, "sensors.noise_seed", 0)) for d in draws],
                      float(_get(d0, "sensors.imu.velocity_quantum", 0.0)),
                      vec("sensors.imu.gyro_scale_factor"), vec("sensors.imu.gyro_misalignment"))

    def _metrics(self, c, res, j, draw, wind_peak, mean) -> dict:
        """One run's metrics and outcome (module docstring: "Outcome")."""
        from runs.wiring.ascent import insertion_errors
        b, fsw, crit = c["b"], c["fsw"], c["crit"]
        mis = b.mission
        t_cut = float(fsw.peg4.cutoff_time_s[j])
        reason = res.reason[j]
        t_end = float(res.t_end[j])
        alive = np.isfinite(res["alt_m"][j])
        # The executive adds out-of-cadence records whenever any run of the batch has stopped; maxima and the
        # history use only the records on the record_dt grid, so a run's results do not depend on its batch.
        kr = res.t / self.record_dt
        alive &= np.abs(kr - np.round(kr)) < 1e-6
        t = res.t[alive]
        ch = _RunRecords(res, j, alive)      # the run's rows on the grid, gathered once: ch(name) = res[name][j][alive]
        q = ch("qbar_Pa")
        qa = q * np.abs(ch("alpha_total_rad"))
        ph = ch("phase")
        alt = ch("alt_m")
        spd = np.sqrt(sum(ch(k) ** 2 for k in ("vx_m_s", "vy_m_s", "vz_m_s")))
        alpha = np.abs(ch("alpha_total_rad"))
        alpha_q = np.where(q > crit.angle_of_attack_qbar_floor_Pa, alpha, 0.0)
        roll = np.abs(ch("p_rad_s"))
        pyr = np.hypot(ch("q_rad_s"), ch("r_rad_s"))
        step = max(1, int(round(self.history_dt / self.record_dt)))
        keep = (np.round(t / self.record_dt).astype(np.int64) % step) == 0
        keep[-1] = True
        hist = {"t_s": t[keep].astype(np.float32), "qalpha_Pa_rad": qa[keep].astype(np.float32),
                "alt_m": alt[keep].astype(np.float32), "speed_m_s": spd[keep].astype(np.float32)}
        atm = ph < 4
        deltas = [nm for nm in res.state_names if nm.startswith("delta_")]
        m = {"max_q_Pa": float(np.max(q)), "t_max_q_s": float(t[np.argmax(q)]),
             "max_gimbal_deg": ch.nanmax_abs(deltas) / DEG,
             "max_roll_rate_deg_s": float(np.max(roll)) / DEG, "max_pitch_yaw_rate_deg_s": float(np.max(pyr)) / DEG,
             "max_attitude_error_deg": float(fsw.att_max_rad[j]) / DEG,
             "max_alpha_in_air_deg": float(np.max(alpha_q)) / DEG,
             "wind_peak_speed_m_s": float(wind_peak),
             "thrust_multiplier": float(mean["thrust"][j]), "mdot_multiplier": float(mean["mdot"][j]),
             "usable_propellant_kg": float(mean["usable_propellant_kg"][j]),
             "history": hist}
        if atm.any():
            m["max_qalpha_psf_deg"] = float(np.max(qa[atm])) / PSF_DEG
        # peak sideslip after PEG engagement while the air still loads the vehicle: the closed-loop ascent's metric
        # (runs.closedloop, the same Q floor), per run, so the phase-4 sideslip bound is judged in dispersed winds
        from runs.closedloop import SIDESLIP_QBAR_FLOOR_PA
        air4 = (ph >= 4) & (q >= SIDESLIP_QBAR_FLOOR_PA)
        m["max_sideslip_after_peg_deg"] = float(np.max(np.abs(ch("beta_rad")[air4]))) / DEG if air4.any() else math.nan
        if self.replan:         # the run's own re-plan (NaN: none made, e.g. phase 3 over or the search failed)
            m["replan_qalpha_psf_deg"] = float(fsw.rp_qa[j]) / PSF_DEG
            m["replan_predicted_mass_kg"] = float(fsw.rp_mass[j])
            m["replan_predicted_mass_current_plan_kg"] = float(fsw.rp_cur[j])
            m["replan_measured_wind_scale"] = float(fsw.rp_ws[j])    # NaN: not measurable (wind guard)
            m["replan_required_mass_kg"] = float(fsw.rp_req[j])
            m["replan_pad_met_predicted"] = float(fsw.rp_pad[j])
        sep = [e["t"] for e in res.events_of(j) if e["name"] == "jettison"]
        if sep:
            m["booster_separation_s"] = float(sep[0])
        cut = math.isfinite(t_cut) and reason == "stopped by flight software"
        if cut:
            m["meco_s"] = t_cut
        # -- causes of failure, each with the time it first happened -----------------------------------------
        causes = []
        if reason == "non-finite state (diverged)" or reason.startswith("aerodynamic table"):
            causes.append((t_end, "numerical", reason))
        if reason == "ground impact":
            causes.append((t_end, "ground impact", f"descending at {float(res['vD_m_s'][j][np.isfinite(res['vD_m_s'][j])][-1]):.0f} m/s"))
        over = np.flatnonzero(qa > crit.qalpha_capability_Pa_rad)
        if over.size:
            causes.append((float(t[over[0]]), "structural load exceeded",
                           f"Q-alpha {np.max(qa) / PSF_DEG:,.0f} psf-deg > capability "
                           f"{crit.qalpha_capability_Pa_rad / PSF_DEG:,.0f}"))
        k_rate = np.flatnonzero((roll > crit.roll_rate_bound_rad_s) | (pyr > crit.pitch_yaw_rate_bound_rad_s))
        k_aoa = np.flatnonzero(alpha_q > crit.angle_of_attack_bound_rad)
        loc = [(float(fsw.t_att[j]), f"attitude error above {crit.attitude_error_bound_rad / DEG:g} deg")]
        if k_rate.size:
            k = k_rate[0]
            loc.append((float(t[k]), f"roll rate {roll[k] / DEG:.1f} deg/s" if roll[k] > crit.roll_rate_bound_rad_s
                        else f"pitch/yaw rate {pyr[k] / DEG:.1f} deg/s"))
        if k_aoa.size:
            k = k_aoa[0]
            loc.append((float(t[k]), f"angle of attack {alpha[k] / DEG:.0f} deg at {q[k] / 1e3:.1f} kPa"))
        tl, what = min(loc, key=lambda x: x[0])
        if math.isfinite(tl):
            causes.append((tl, "loss of control", what))
        # -- the orbit from the final truth state (at cutoff: propagated back to the cutoff instant) -----------
        orbit = None
        if reason != "ground impact" and np.all(np.isfinite(res.final_x[j][:6])):
            orbit = insertion_errors(b, res, j, t_cut if cut else t_end)
            m["perigee_alt_km"], m["apogee_alt_km"] = orbit["perigee_alt_km"], orbit["apogee_alt_km"]
            m["inclination_deg"] = orbit["inclination_deg"]
        veh = b.vehicle
        orbiting = [e for e, el in enumerate(veh.elements) if not el.jettison_on_depletion]
        prop = sum(ch(f"prop_{veh.elements[e].name}_kg") for e in orbiting)
        dep = np.flatnonzero(prop < 1.0)
        t_dep = float(t[dep[0]]) if dep.size else math.inf
        in_band = False
        if orbit is not None:
            dp = orbit["perigee_alt_km"] * 1e3 - mis.perigee_alt_m
            da = orbit["apogee_alt_km"] * 1e3 - mis.apogee_alt_m
            di = orbit["inclination_error_deg"] * DEG
            in_band = (abs(dp) <= crit.perigee_band_m and abs(da) <= crit.apogee_band_m
                       and abs(di) <= crit.inclination_band_rad)
            left = sum(float(res.final_x[j][13 + e]) for e in orbiting)
            m["propellant_left_kg"] = left
            m["propellant_depleted"] = bool(left < 1.0)
            # propellant margin: what is left at cutoff, or (negative) the propellant a depleted run lacked to
            # reach the target orbit's energy (rocket equation with the core's exhaust speed)
            r = float(np.linalg.norm(res.final_x[j][0:3]))
            v = float(np.linalg.norm(res.final_x[j][3:6]))
            ra, rp = mis.apogee_radius_m, mis.perigee_radius_m
            de = -mis.mu_m3_s2 / (ra + rp) - (0.5 * v * v - mis.mu_m3_s2 / r)
            if left < 1.0 and de > 0:
                m["propellant_margin_kg"] = -_deficit_kg(float(ch("mass_kg")[-1]), de / v, c["ve"])
            else:
                m["propellant_margin_kg"] = left
            if not in_band:
                if left < 1.0:
                    # ran dry by the end (after the last record on the grid, or on the record of the stop frame
                    # itself): the shortfall of the orbit is the depletion's, dated no later than the cutoff
                    t_dep = min(t_dep if dep.size else t_end, t_cut if cut else t_end)
                if math.isfinite(t_dep) and (not cut or t_dep <= t_cut + 1e-6 or left < 1.0):
                    causes.append((t_dep, "propellant depletion short of target",
                                   f"{'core' if len(orbiting) else 'stage'} propellant exhausted, "
                                   f"orbit {orbit['perigee_alt_km']:.1f} x {orbit['apogee_alt_km']:.1f} km"))
                t_o = t_cut if cut else t_end
                if orbit["perigee_alt_km"] * 1e3 < crit.suborbital_perigee_alt_m:
                    causes.append((t_o, "suborbital", f"perigee {orbit['perigee_alt_km']:,.1f} km"))
                else:
                    causes.append((t_o, "orbit outside tolerance",
                                   f"{orbit['perigee_alt_km']:.1f} x {orbit['apogee_alt_km']:.1f} km, "
                                   f"inclination {orbit['inclination_deg']:.3f} deg"))
        elif reason not in ("ground impact",) and not causes:
            causes.append((t_end, "numerical", reason))
        hard = [cz for cz in causes if cz[1] in ("numerical", "ground impact", "structural load exceeded")]
        if in_band and cut and not hard:
            self._insertion(c, res, j, t_cut, orbit, m)
            return m
        if not causes:       # in band but not ended by the flight software's cutoff (e.g. t_final reached)
            causes.append((t_end, "numerical", f"ended '{reason}' without a PEG cutoff"))
        tf, cls, detail = min(causes, key=lambda x: x[0])
        m["failure_time_s"] = tf
        m.update(status="failed", reason=f"{cls} at t = {tf:.1f} s: {detail}")
        return m

    @staticmethod
    def _insertion(c, res, j, t_cut, ins, m) -> None:
        """Metrics that exist only for a flight that reached its orbit: the mass on orbit, the insertion errors
        of the truth against the target, and the guidance error (the navigated state against the target) beside
        the navigation error (truth minus navigated state) at the same instant."""
        from types import SimpleNamespace

        from runs.wiring.ascent import insertion_errors
        b, fsw = c["b"], c["fsw"]
        m["on_orbit_mass_kg"] = float(res["mass_kg"][j][np.isfinite(res["mass_kg"][j])][-1])
        for k in INSERTION_TOL:
            m[k] = ins[k]
        m["insertion_ok"] = bool(all(abs(ins[k]) < tol for k, tol in INSERTION_TOL.items()))
        nav = fsw.nav_stop[j]
        if np.all(np.isfinite(nav)):
            x = res.final_x[j].copy()
            x[0:6] = nav
            g = insertion_errors(b, SimpleNamespace(final_x={j: x}, t_end={j: res.t_end[j]}), j, t_cut)
            for k in INSERTION_TOL:
                m["guidance_" + k] = g[k]
            m["navigation_position_error_m"] = float(np.linalg.norm(res.final_x[j][0:3] - nav[0:3]))
            m["navigation_velocity_error_m_s"] = float(np.linalg.norm(res.final_x[j][3:6] - nav[3:6]))


class _RunRecords:
    """Run j's recorded channels at the record rows ``mask`` as ``ch(name)`` = ``res[name][j][mask]`` (the same
    values): the run's state and output rows are gathered once (two copies of the rows, in which a channel is a
    column) instead of one boolean gather over the batch's record per channel (``AscentMC._metrics`` reads about
    25 channels; issue 16)."""

    def __init__(self, res, j: int, mask):
        self.res, self.j, self.mask = res, j, mask
        self._x = self._y = None
        self._xi = {nm: c for c, nm in enumerate(res.state_names)}
        self._yi = {nm: c for c, nm in enumerate(res.y_names)}

    def nanmax_abs(self, names) -> float:
        """max over the channels names of nanmax(|ch(name)|) (states only, as the gimbal deflections), in one
        reduction over their columns: the same value (the largest of the channels' largest magnitudes)."""
        if any(nm in self._yi or nm not in self._xi for nm in names):
            return max(float(np.nanmax(np.abs(self(nm)))) for nm in names)
        cols = [self._xi[nm] for nm in names]
        return float(np.nanmax(np.abs(self._states()[:, cols])))

    def _states(self):
        if self._x is None:
            self._x = self.res.x[self.j][self.mask]
        return self._x

    def __call__(self, name: str):
        # the precedence of SimResult.__getitem__: outputs, states, telemetry
        if name in self._yi:
            if self._y is None:
                self._y = self.res.y[self.j][self.mask]
            return self._y[:, self._yi[name]]
        if name in self._xi:
            return self._states()[:, self._xi[name]]
        return self.res[name][self.j][self.mask]


def _batch_of_views(arrs):
    """The array whose consecutive rows arrs are (a batch's gust series as ``DispersionSpec.draw_batch`` makes
    them: views gust[j] of one C-contiguous float array), else None: then the caller stacks copies. The same
    values either way; this spares a copy of the batch's gust series (~12 MB for 125 runs)."""
    if not arrs or not all(isinstance(a, np.ndarray) for a in arrs):
        return None
    base = arrs[0].base
    if (not isinstance(base, np.ndarray) or base.dtype != np.float64 or not base.flags.c_contiguous
            or base.ndim != arrs[0].ndim + 1 or base.shape[0] != len(arrs) or base.shape[1:] != arrs[0].shape):
        return None
    p0, step = base.__array_interface__["data"][0], base.strides[0]
    for j, a in enumerate(arrs):
        if (a.base is not base or a.shape != base.shape[1:] or a.strides != base.strides[1:]
                or a.__array_interface__["data"][0] != p0 + j * step):
            return None
    return base


def _deficit_kg(m_final_kg: float, dv_m_s: float, ve_m_s: float) -> float:
    """Propellant a vehicle of final mass m_final would need for dv more (rocket equation)."""
    return m_final_kg * math.expm1(dv_m_s / ve_m_s)


_CACHE: dict = {}


@dataclass(frozen=True)
class FlownBatch:
    """A flown batch kept for re-flights (``AscentMC.fly(..., keep=True)``)."""

    result: object            # flightsim.sim.SimResult
    draws: list
    wind_peak: np.ndarray
    mean: dict
    fsw_state: dict
    cutoff_time_s: np.ndarray


class _Snapshot:
    """What ``AscentMC._metrics`` reads of the flight software, frozen at the end of a kept batch."""

    def __init__(self, state: dict, cutoff_time_s):
        from types import SimpleNamespace
        for k, v in state.items():
            setattr(self, k, v)
        self.peg4 = SimpleNamespace(cutoff_time_s=cutoff_time_s)


METRIC_OUTPUTS = ("alt_m", "qbar_Pa", "alpha_total_rad", "beta_rad", "vD_m_s", "mass_kg")
"""The output channels ``AscentMC._metrics`` reads (with ``metric_channels``' states)."""


def metric_channels(state_names) -> tuple:
    """The recorded channels a study's batch needs (``AscentMC._metrics``: velocity, body rates, gimbal
    deflections, propellant, and ``METRIC_OUTPUTS``); recording the other ~50 of the ~75 channels cost most of the
    batch's record memory and its page faults. A metric that reads another channel adds it here."""
    keep = ("vx_m_s", "vy_m_s", "vz_m_s", "p_rad_s", "q_rad_s", "r_rad_s")
    return tuple(nm for nm in state_names if nm in keep or nm.startswith(("delta_", "prop_"))) + METRIC_OUTPUTS


def insertion_success(metrics: dict) -> bool:
    """The 'insertion' criterion of a study (``flightsim montecarlo --success insertion``,
    ``ascent_monte_carlo(success='insertion')``): reached cutoff and met issue 5's guidance-precision tolerances
    (``INSERTION_TOL``) on the truth. A diagnostic of the guidance: a dispersed run's navigation error usually
    exceeds them; the default criterion is the run's outcome (status 'ok', the ``[insertion_tolerance]`` bands)."""
    return bool(metrics.get("insertion_ok", False))


def dispersion_variables(vehicle="als") -> dict:
    """The variables of the free dispersion sections this flight function flies (dotted name ->
    ``flightsim.dispersions.Variable``: SI unit, accepted range, vector sizes), for the vehicle's own element
    names. A dispersion file naming anything else is refused (``DispersionSpec.check_variables``) instead of
    being silently not flown. A new dispersed quantity is declared here next to the code that flies it."""
    from flightsim.dispersions import Variable as V
    from vehicles import load_vehicle
    veh = load_vehicle(vehicle) if isinstance(vehicle, (str, bytes)) or hasattr(vehicle, "__fspath__") else vehicle
    out = {
        "vehicle.aero.CA_scale": V("1", 0.0, 10.0), "vehicle.aero.CN_scale": V("1", 0.0, 10.0),
        "vehicle.aero.xcp_delta": V("m", -1e3, 1e3),
        "sensors.imu.accel_bias": V("m/s^2", -100.0, 100.0, sizes=(None, 3)),
        "sensors.imu.gyro_bias": V("rad/s", -1.0, 1.0, sizes=(None, 3)),
        "sensors.imu.accel_scale_factor": V("1", -0.5, 0.5, sizes=(None, 3)),
        "sensors.imu.misalignment": V("rad", -0.5, 0.5, sizes=(None, 3)),
        "sensors.imu.gyro_scale_factor": V("1", -0.5, 0.5, sizes=(None, 3)),
        "sensors.imu.gyro_misalignment": V("rad", -0.5, 0.5, sizes=(None, 3)),
        "sensors.imu.velocity_random_walk": V("m/s/sqrt(s)", 0.0, 10.0),
        "sensors.imu.angle_random_walk": V("rad/sqrt(s)", 0.0, 1.0),
        "sensors.imu.velocity_quantum": V("m/s", 0.0, 10.0),
        "initial.azimuth_delta": V("rad", -math.pi, math.pi),
        "initial.attitude_error": V("rad", -0.5, 0.5, sizes=(None, 3)),
        "initial.liftoff_delay": V("s", 0.0, 86400.0),
    }
    for el in {veh.elements[g.element].name for g in veh.engine_groups}:
        p = f"vehicle.engines.{el}."
        out[p + "thrust_scale"] = V("1", 0.0, 10.0, lo_open=True, doc="vacuum thrust multiplier")
        out[p + "isp_scale"] = V("1", 0.0, 10.0, lo_open=True, doc="Isp multiplier (mass flow = thrust / Isp)")
        out[p + "misalignment"] = V("rad", -0.5, 0.5, sizes=(None, 2), doc="pitch, yaw")
        out[p + "mixture_ratio_scale"] = V("1", 0.5, 2.0, doc="engines' mixture ratio / the loaded ratio")
        out[p + "nominal_mixture_ratio"] = V("1", 0.0, 100.0, lo_open=True, doc="loaded oxidizer/fuel ratio")
    for e in veh.elements:
        p = f"vehicle.mass.{e.name}."
        out[p + "dry_mass_delta"] = V("kg", -1e8, 1e8)
        out[p + "propellant_scale"] = V("1", 0.0, 1.0, lo_open=True, doc="load / capacity of the mass table")
        out[p + "cg_x_delta"] = V("m", -1e3, 1e3)
        out[p + "cg_z_delta"] = V("m", -1e3, 1e3)
    return out


def check_spec(spec, vehicle="als") -> None:
    """Refuse a dispersion specification naming a variable this flight function does not fly, or one with a
    wrong unit, range or size (InputError naming it, with the closest known name)."""
    spec.check_variables(dispersion_variables(vehicle))


# ------------------------------------------------------------------------------------------------------------
# re-flying one run of a study alone
# ------------------------------------------------------------------------------------------------------------
FLIGHT_FILE = "flight.json"      # the flight function's settings, written into the study directory


def save_flight(flight: AscentMC, out_dir) -> None:
    """Write what ``AscentMC`` a study flies (settings and stored profile) to ``out_dir/flight.json``."""
    import json
    from pathlib import Path
    d = {k: getattr(flight, k) for k in ("vehicle", "mission", "dt", "record_dt", "history_dt", "t_final", "sensors",
                                         "qalpha_limit_psf_deg", "replan", "replan_times_s", "pad_fraction",
                                         "relief", "payload_offload_kg")}
    d["replan_times_s"] = list(d["replan_times_s"])
    d["profile_t_s"], d["profile_pitch_rad"] = list(flight.profile_t_s), list(flight.profile_pitch_rad)
    p = Path(out_dir)
    p.mkdir(parents=True, exist_ok=True)
    (p / FLIGHT_FILE).write_text(json.dumps(d))


def load_flight(study_dir) -> AscentMC:
    import json
    from pathlib import Path
    p = Path(study_dir) / FLIGHT_FILE
    if not p.exists():
        from flightsim.errors import InputError
        raise InputError("study directory", str(study_dir), f"a study written by flightsim montecarlo (with {FLIGHT_FILE})")
    d = json.loads(p.read_text())
    if "replan_times_s" in d:
        d["replan_times_s"] = tuple(d["replan_times_s"])
    return AscentMC(tuple(d.pop("profile_t_s")), tuple(d.pop("profile_pitch_rad")), **d)


def study_flight(study_dir):
    """(the study in ``study_dir`` as read back, its dispersion spec checked against the digest it was run with,
    its flight function): what a re-flight of some of its runs needs."""
    from flightsim.dispersions import load_spec
    from flightsim.errors import InputError
    from flightsim.study import load_study
    st = load_study(study_dir)
    spec = load_spec(st.meta["spec_source"])
    if spec.digest() != st.meta.get("spec_digest"):
        raise InputError("dispersion file", st.meta["spec_source"], "the file the study was run with (digest differs)")
    return st, spec, load_flight(study_dir)


def refly(study_dir, run: int, out_dir=None, plots: bool = True) -> dict:
    """Fly run ``run`` of the study in ``study_dir`` again, alone, from its seed: the same draws, the same flight
    function, so the same metrics bit for bit (``identical``: compared with the study's record after the same
    checks the study applied). Writes to ``out_dir`` (default ``study_dir/refly_<run>``): ``trajectory.csv`` (every
    state and output channel at every 0.1 s record), ``history.npz``, ``refly.json`` (metrics, status, reason,
    draws, the comparison) and the ascent plots. Returns the refly.json content."""
    import json
    from pathlib import Path

    from flightsim.dispersions import flat_scalars
    from flightsim.errors import InputError
    from flightsim.study.store import write_json_atomic
    from flightsim.study.worker import check_result
    st, spec, flight = study_flight(study_dir)
    rec = next((r for r in st.records if r["run"] == int(run)), None)
    if rec is None:
        raise InputError("--refly", run, f"a run of the study in {study_dir} (0 .. {st.meta['n_runs'] - 1}, finished)")
    draws = spec.draw_batch([int(run)], int(st.meta["seed"]))
    out, batch = flight.fly(draws, [int(run)], keep=True)
    got = check_result(int(run), draws[0], out[0], 0.0)
    same = {"metrics": got["metrics"] == rec["metrics"], "status": got["status"] == rec["status"],
            "reason": got["reason"] == rec["reason"], "draws": got["draws"] == rec["draws"]}
    diff = {k: [rec["metrics"].get(k), got["metrics"].get(k)] for k in set(rec["metrics"]) | set(got["metrics"])
            if rec["metrics"].get(k) != got["metrics"].get(k)}
    od = Path(out_dir) if out_dir else Path(study_dir) / f"refly_{int(run)}"
    od.mkdir(parents=True, exist_ok=True)
    res = batch.result
    res.to_dataframe(0).to_csv(od / "trajectory.csv", index=False)
    if isinstance(out[0], dict) and out[0].get("history"):
        np.savez_compressed(od / "history.npz", **out[0]["history"])
    doc = {"run": int(run), "study": str(study_dir), "seed": st.meta["seed"], "status": got["status"],
           "reason": got["reason"], "metrics": got["metrics"], "identical": all(same.values()), "same": same,
           "differences": diff, "draws": flat_scalars({k: v for k, v in draws[0].items() if k != "run"})}
    files = []
    if plots:
        from runs.plots.ascent import plots as ascent_plots
        files = [str(p) for p in ascent_plots(od, res, {"events": res.events_of(0)}, flight.qalpha_limit_Pa_rad())]
    doc["files"] = ["trajectory.csv", "refly.json"] + [Path(f).name for f in files]
    write_json_atomic(od / "refly.json", doc)
    doc["out_dir"] = str(od)
    return doc
