"""The full closed-loop 6DOF ascent of the A.L.S. to orbit insertion (phases 1-4): wiring of truth and flight software.

    from runs.wiring.ascent import AscentSetup, fly
    setup = AscentSetup()                      # built-in defaults: vehicles/als, its mission, Van69-like winds
    out = fly(setup)                           # AscentOutcome: .result (SimResult), .summary (dict)

The typed scripting API on the same wiring is ``runs.closedloop`` (``build_ascent(setup, choices).fly()`` ->
``Flight`` with an ``AscentSummary``; components injectable); ``fly`` here is a thin alias of it that returns the
summary as the dict ``summary.json`` is written from.

Sequence (thesis Figure 3.1):
1. trajectory design, unless a designed profile is given: the 'bucket' angle-of-attack shape (theta_f, alpha_1,
   alpha_2) is flown through phases 1-3 in the *design* wind, and the flight software's filtered acceleration
   direction is stored as the steering profile (the thesis' stored acceleration-direction profile);
2. the flight, in the *flight* wind: vertical rise, pitch-rate kick, acceleration-direction steering along the
   stored profile with dual-mode Q-alpha load relief, booster separation at booster propellant depletion, then
   PEG (phase 4) from the end of phase 3 to cutoff at the insertion target (``gnc.fsw.full_ascent``).

Insertion errors are evaluated at the cutoff instant (the final state is propagated back over the coast of at most
one frame with the same gravity model); altitude means radius minus the mission's reference radius.
"""

from __future__ import annotations

import dataclasses
import math
import time
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from flightsim.constants import DEG, G0, PSF_DEG, SLUG
from flightsim.earth import Earth, coast_rk4
from flightsim.errors import InputError, check_range
from flightsim.sim import InitialState, SimResult, Simulation
from flightsim.wind import WindProfile


@dataclass
class AscentSetup:
    """Everything a flight needs, on built-in defaults (SI; angles in degrees where the name says so).

    guidance_overrides: fields of ``gnc.guidance.atmospheric.AtmosphericGuidanceConfig`` replacing those built
    from the mission (e.g. ``{"T_kick": 12.0}`` the kick duration [s], ``{"h_rise_m": 150.0}``). steering:
    'profile' (phase 3 flies the stored acceleration-direction profile with load relief: guidance mode
    'accel') or 'shape' (flies the design alpha shape itself, mode ``design_shape_name``).

    vehicle, mission: names or paths (``vehicles.load_vehicle`` / ``load_mission``). flight_wind, design_wind:
    wind-profile names (``vehicles/winds``), flown as headwinds along the launch azimuth; *_wind_scale: factors
    (None: the mission's). theta_f_deg, alpha1_deg, alpha2_deg: the bucket design shape used to build the stored
    steering profile (None: the mission file's, ``default_shape``). qalpha_limit_psf_deg: None =
    the mission's. thrust_scale: multiplier on every engine's thrust (dispersion). dt: RK4 step [s]; peg_update_s:
    PEG cycle [s]; sensors: a ``flightsim.fsw.Sensors`` (None: ideal). accel_profile: a stored
    ``AccelDirectionProfile`` to fly instead of designing one. record_dt: recording interval of the flight [s], a
    multiple of the 0.1 s GNC frame (None: every frame; 0.5 s makes the flight ~15-20 % faster, for Monte
    Carlo and benchmarks; the summary's max Q / Q-alpha are then taken from the coarser samples).
    """

    vehicle: str = "als"
    mission: str = "als"
    flight_wind: str | None = None
    flight_wind_scale: float | None = None
    design_wind: str | None = None
    design_wind_scale: float | None = None
    theta_f_deg: float | None = None
    alpha1_deg: float | None = None
    alpha2_deg: float | None = None
    qalpha_limit_psf_deg: float | None = None
    thrust_scale: float = 1.0
    dt: float = 0.01
    peg_update_s: float | None = 1.0       # PEG cycle [s] (None: the mission's peg_update)
    t_final: float = 800.0
    sensors: object = None
    accel_profile: object = None
    record_dt: float | None = None
    guidance_overrides: dict = field(default_factory=dict)
    design_shape_name: str = "bucket"      # 'bucket' or 'new_alpha': the alpha shape of the design run
    t_end_s: float | None = None           # end of phase 3 / PEG engagement [s] (None: the mission's rule,
                                           # Mission.peg_start_time: peg_start, or no earlier than
                                           # peg_after_separation after the nominal booster separation)
    t_kick_s: float | None = None          # kick duration [s] (None: the mission's: solved when kick_solve)
    attitude_reference: str | None = None  # phases 1-2 'thrust' or 'body' (None: the mission's)
    azimuth_deg: float | None = None       # launch azimuth [deg] flown to the SAME target orbit (None: the
                                           # mission's); the target inclination stays the mission's
    steering: str = "profile"              # phase 3: 'profile' = stored acceleration direction + load relief
                                           # (the thesis' flight mode); 'shape' = fly the alpha shape itself
    payload_offload_kg: float | None = None  # payload given up for the flight performance reserve [kg] (None:
                                           # the mission's [performance_reserve]; 0: the vehicle file's payload)

    def __post_init__(self):
        check_setup(self)


def check_setup(s: "AscentSetup") -> None:
    """Refuse a setting out of range (InputError naming the AscentSetup field): checked on construction."""
    from flightsim.errors import InputError, check_range
    rng = {"flight_wind_scale": (0.0, 10.0, False), "design_wind_scale": (0.0, 10.0, False),
           "theta_f_deg": (45.0, 90.0, False), "alpha1_deg": (-30.0, 30.0, False), "alpha2_deg": (-30.0, 30.0, False),
           "qalpha_limit_psf_deg": (0.0, 1e5, True), "thrust_scale": (0.0, 10.0, True), "dt": (0.0, 0.1, True),
           "peg_update_s": (0.0, 600.0, True), "t_final": (0.0, 1e5, True), "record_dt": (0.0, 600.0, True),
           "t_end_s": (0.0, 3600.0, True), "t_kick_s": (0.0, 600.0, True), "payload_offload_kg": (0.0, 1e7, False)}
    for name, (lo, hi, lo_open) in rng.items():
        v = getattr(s, name)
        if v is not None:
            check_range(f"AscentSetup.{name}", v, lo, hi, lo_open=lo_open)
    for name, choices in (("design_shape_name", ("bucket", "new_alpha")), ("steering", ("profile", "shape")),
                          ("attitude_reference", (None, "thrust", "body"))):
        if getattr(s, name) not in choices:
            raise InputError(f"AscentSetup.{name}", getattr(s, name), f"one of {list(choices)}")


def default_shape(mission) -> dict:
    """The bucket design shape [deg] the mission file states (``[guidance] kick_theta_f, alpha_1, alpha_2``): the one
    source of the steering defaults of every command."""
    return dict(theta_f_deg=mission.kick_theta_f_rad / DEG, alpha1_deg=mission.alpha1_rad / DEG,
                alpha2_deg=mission.alpha2_rad / DEG)


@dataclass(frozen=True)
class AscentOutcome:
    result: SimResult
    summary: dict
    design_result: SimResult | None
    target: dict


class AscentBuild:
    """What ``build(setup)`` loads and derives (the flight-software factories below take it).

    vehicle: ``flightsim.vehicle.VehicleModel``; vehicle_source: the name or path it was loaded from; mission:
    ``vehicles.loader.Mission``; site: ``gnc.navigation.strapdown.LaunchSite``; flight_wind_name,
    design_wind_name, flight_scale, design_scale; w_flight, w_design: ``flightsim.wind.WindProfile`` (headwinds
    along the launch azimuth); model: ``gnc.control.onboard.OnboardModel``; t_sep [s]: nominal booster
    separation (inf without one); t_end3 [s]: end of phase 3; t_end_override: ``setup.t_end_s``; ic:
    ``flightsim.sim.InitialState`` on the pad; eps [rad]: thrust tilt on the pad; qa_lim [Pa rad]: Q-alpha
    limit flown; shape: the design shape {theta_f_deg, alpha1_deg, alpha2_deg}; earth: ``flightsim.earth.Earth``;
    dt [s]: RK4 step; attitude_reference: 'thrust' or 'body' (phases 1-2); peg_update_s [s]: PEG cycle; t_kick [s]:
    kick duration; fsw: the flight software last flown (None before a flight).
    """

    vehicle: Any
    vehicle_source: Any
    mission: Any
    site: Any
    flight_wind_name: str
    design_wind_name: str
    flight_scale: float
    design_scale: float
    w_flight: WindProfile
    w_design: WindProfile
    model: Any
    t_sep: float
    t_end3: float
    t_end_override: float | None
    ic: InitialState
    eps: float
    qa_lim: float
    shape: dict
    earth: Earth
    dt: float
    attitude_reference: str
    peg_update_s: float
    t_kick: float
    fsw: Any = None


_Built = AscentBuild      # the former private name


def build(setup: AscentSetup):
    """Load data and build the simulation pieces (vehicle, mission, winds, onboard model, site, initial state)."""
    from gnc.control.onboard import OnboardModel
    from gnc.navigation.strapdown import LaunchSite
    from runs.wiring.atmospheric_ascent import booster_separation_time, initial_state
    from vehicles import load_mission, load_vehicle_for_mission, load_wind_profile

    b = AscentBuild()
    b.mission = mis = load_mission(setup.mission)
    # the vehicle the mission flies: its payload net of the flight performance reserve (issue 17.1), the one
    # loader of the design, the re-plan and the Monte Carlo too
    b.vehicle = load_vehicle_for_mission(setup.vehicle, mis, setup.payload_offload_kg)
    b.vehicle_source, b.dt = setup.vehicle, setup.dt
    if setup.azimuth_deg is not None:
        az = check_range("AscentSetup.azimuth_deg", setup.azimuth_deg, 0.0, 360.0) * DEG
        b.mission = mis = dataclasses.replace(mis, azimuth_rad=az, inclination_target_rad=mis.inclination_rad)
    b.site = LaunchSite(mis.lat_rad, mis.lon_rad, mis.alt_m, mis.azimuth_rad)
    az_deg = math.degrees(mis.azimuth_rad)

    def wind(name, scale):
        if scale < 0:
            raise InputError("wind scale", scale, ">= 0")
        alt, n, e = load_wind_profile(name, scale=scale, from_azimuth_deg=az_deg)
        return WindProfile(alt, n, e, name=f"{name} x {scale:g}")

    b.flight_wind_name = setup.flight_wind or mis.flight_wind
    b.design_wind_name = setup.design_wind or mis.design_wind
    b.flight_scale = mis.flight_wind_scale if setup.flight_wind_scale is None else setup.flight_wind_scale
    b.design_scale = mis.design_wind_scale if setup.design_wind_scale is None else setup.design_wind_scale
    b.w_flight = wind(b.flight_wind_name, b.flight_scale)
    b.w_design = wind(b.design_wind_name, b.design_scale)
    b.model = OnboardModel.from_vehicle(b.vehicle)
    b.t_sep = booster_separation_time(b.model)
    # PEG engagement: the mission's rule (Mission.peg_start_time), the one the design and the re-plan use
    b.t_end3 = mis.peg_start_time(b.t_sep)
    b.t_end_override = setup.t_end_s
    b.ic, b.eps = initial_state(b.site, b.model)
    b.qa_lim = (mis.q_alpha_limit_Pa_rad if setup.qalpha_limit_psf_deg is None
                else check_range("qalpha_limit_psf_deg", setup.qalpha_limit_psf_deg, 100.0, 20000.0) * PSF_DEG)
    shape = default_shape(mis)
    for k in shape:
        if getattr(setup, k) is not None:
            shape[k] = getattr(setup, k)
    b.shape = shape
    b.earth = Earth.wgs84()
    b.attitude_reference = setup.attitude_reference or mis.attitude_reference
    if b.attitude_reference not in ("thrust", "body"):
        raise InputError("AscentSetup.attitude_reference", b.attitude_reference, "'thrust' or 'body'")
    b.peg_update_s = mis.peg_update_s if setup.peg_update_s is None else check_range(
        "AscentSetup.peg_update_s", setup.peg_update_s, mis.gnc_dt_s, 600.0)
    if setup.t_kick_s is not None:
        b.t_kick = check_range("AscentSetup.t_kick_s", setup.t_kick_s, 0.5, 60.0)
    elif mis.kick_solve:
        b.t_kick = solve_kick(b, setup)
    else:
        b.t_kick = mis.kick_duration_s
    return b


def solve_kick(b, setup: AscentSetup) -> float:
    """Kick duration [s] that ends the pitch-over at alpha_1 (thesis p. 47), solved by the predictive model
    (``gnc.planning.predictive``, the same search the design makes) for the design wind and the design shape."""
    from gnc.guidance.atmospheric import AtmosphericGuidanceConfig
    from gnc.planning.predictive import profile_rows
    from runs.wiring.design import build_model
    m = build_model(b.vehicle, b.mission, b.design_scale, b.design_wind_name,
                    attitude_reference=b.attitude_reference)
    sh = b.shape
    r = m.run(profile_rows(sh["theta_f_deg"] * DEG, sh["alpha1_deg"] * DEG, sh["alpha2_deg"] * DEG, b.qa_lim,
                           t_kick_s=-b.mission.kick_duration_s, shape=setup.design_shape_name,
                           alpha_max_rad=setup.guidance_overrides.get(
                               "alpha_max", AtmosphericGuidanceConfig().alpha_max)))
    return float(r.t_kick_s[0])


def separation_window(t_sep: float) -> tuple:
    """The window [s] around the nominal booster separation t_sep in which the phase-3 angle of attack is capped
    (``AtmosphericGuidanceConfig.sep_window_s`` / ``alpha_sep``): 8 s before it to 5 s after it (the separation
    transient has settled, the mission's peg_after_separation); () without a separation. The 6DOF's guidance and
    the predictive model of the design (``runs.wiring.design.build_model``) both take it from here."""
    return (t_sep - 8.0, t_sep + 5.0) if math.isfinite(t_sep) else ()


def guidance_config(b, shape_name: str, profile=None, **over):
    from gnc.guidance.atmospheric import AtmosphericGuidanceConfig
    mis = b.mission
    win = separation_window(b.t_sep)
    kw = dict(h_rise_m=mis.tower_height_m, theta_f=b.shape["theta_f_deg"] * DEG, T_kick=b.t_kick,
              shape=shape_name, alpha_1=b.shape["alpha1_deg"] * DEG, alpha_2=b.shape["alpha2_deg"] * DEG,
              qalpha_limit=b.qa_lim, accel_profile=profile, t_end_s=b.t_end3, sep_window_s=win)
    if getattr(b, "t_end_override", None) is not None:
        kw["t_end_s"] = b.t_end_override
    kw.update(over)
    return AtmosphericGuidanceConfig(**kw)


def peg_phase4(b, setup: AscentSetup):
    """PEG for the core alone after booster separation: vacuum thrust of the core groups, their exhaust velocity,
    burnout mass = everything that remains when the core's propellant is gone."""
    from gnc.fsw.full_ascent import PegPhase4
    veh, mis = b.vehicle, b.mission
    core_groups = [g for g, grp in enumerate(veh.engine_groups) if not veh.elements[grp.element].jettison_on_depletion]
    if not core_groups:
        raise InputError("vehicle.engine_groups", [g.name for g in veh.engine_groups],
                         "at least one group on an element that is not jettisoned (the stage PEG flies)")
    grp = veh.engine_groups[core_groups[0]]
    # the flight software's knowledge is nominal: a thrust dispersion is seen only through the sensed
    # acceleration (PEG's update), never through these constants
    ve = grp.thrust_vac_N / grp.mdot_kg_s
    attached = np.array([not e.jettison_on_depletion for e in veh.elements])
    m_bo, _, _ = veh.mass_properties(np.zeros(len(veh.elements)), attached)
    model = b.model
    # two-phase plan when PEG engages before booster separation: booster + core until booster depletion
    t_sep = b.t_sep
    booster_phase = None
    if math.isfinite(t_sep):
        md = np.zeros(len(veh.elements))
        for grp in veh.engine_groups:
            md[grp.element] += grp.n_engines * grp.mdot_kg_s
        prop_dep = np.array([max(e.prop_initial_kg - md[i] * t_sep, 0.0) for i, e in enumerate(veh.elements)])
        m_dep, _, _ = veh.mass_properties(prop_dep)
        drop = sum(e.props[0, 0] for e in veh.elements if e.jettison_on_depletion)
        T_all = sum(g.n_engines * g.thrust_vac_N for g in veh.engine_groups)
        booster_phase = (t_sep, T_all, float(m_dep), float(drop))
    return PegPhase4(model, mis.perigee_radius_m, mis.insertion_speed_m_s, mis.flight_path_angle_rad,
                     mis.inclination_rad, core_groups, ve, m_bo, mis.mu_m3_s2,
                     frames_per_update=max(1, int(round(b.peg_update_s / mis.gnc_dt_s))), dt_frame=mis.gnc_dt_s,
                     booster_phase=booster_phase)


def design_profile(b, setup: AscentSetup, seed=None):
    """Phase 1-3 design run of the bucket shape in the design wind, nominal thrust -> stored
    acceleration-direction profile. It depends on the vehicle, mission, design wind, shape, dt and guidance
    overrides only, so one profile may be shared by flights that differ in flight wind or thrust dispersion."""
    from gnc.fsw.atmospheric_phases import AscentFlightSoftware, separation_pretrim
    from runs.wiring.atmospheric_ascent import design_profile as _store
    fsw = AscentFlightSoftware(b.model, b.site, guidance_config(b, setup.design_shape_name, **setup.guidance_overrides),
                               separation_pretrim=separation_pretrim(b.model), attitude_reference=b.attitude_reference)
    sim = Simulation(b.vehicle, b.earth, wind=b.w_design, dt=setup.dt, fsw_dt=b.mission.gnc_dt_s,
                     flight_software=fsw, record_dt=b.mission.gnc_dt_s)
    # the design is made before flight for the nominal vehicle: a thrust dispersion (setup.thrust_scale) is
    # met only in flight, like the flight wind
    res = sim.run(b.ic, b.t_end3 + 1.0)
    return _store(res), res


def flight_software(b, setup: AscentSetup, profile, blocks=None, block_params=(), block_state_size: int = 1):
    """Phases 1-4 flight software (``FullAscentFlightSoftware`` around PEG); blocks: {slot: function} user
    blocks of ``gnc.fsw.atmospheric_phases.BLOCKS`` (``runs/examples/custom_guidance.py``), block_params and
    block_state_size as in ``AscentFlightSoftware``."""
    from gnc.fsw.full_ascent import FullAscentFlightSoftware
    from gnc.fsw.atmospheric_phases import AscentFlightSoftware, separation_pretrim
    if setup.steering not in ("profile", "shape"):
        raise InputError("AscentSetup.steering", setup.steering, "'profile' or 'shape'")
    mode = "accel" if setup.steering == "profile" else setup.design_shape_name
    atm = AscentFlightSoftware(b.model, b.site, guidance_config(b, mode, profile, **setup.guidance_overrides),
                               separation_pretrim=separation_pretrim(b.model), exo_guidance=peg_phase4(b, setup),
                               blocks=dict(blocks or {}), block_params=tuple(block_params),
                               block_state_size=block_state_size, attitude_reference=b.attitude_reference)
    return FullAscentFlightSoftware(atm)


def _cross3(a, b) -> np.ndarray:
    """a x b of two 3-vectors: numpy.cross's products and differences (cp0 = a1 b2 - a2 b1, ...) in floats, the
    same numbers without its ~70 us of axis handling (two per insertion, two insertions per Monte Carlo run)."""
    a0, a1, a2 = float(a[0]), float(a[1]), float(a[2])
    b0, b1, b2 = float(b[0]), float(b[1]), float(b[2])
    return np.array([a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0])


def insertion_errors(b, res: SimResult, run: int, t_cut: float) -> dict:
    """Errors at the cutoff instant against the mission target (radius, inertial speed, inertial flight-path
    angle, inclination), the state propagated back from the end of the run to t_cut."""
    mis = b.mission
    x = res.final_x[run]
    r, v = x[0:3].copy(), x[3:6].copy()
    t_end = float(res.t_end[run])
    dtb = t_cut - t_end
    if math.isfinite(dtb) and dtb < 0:
        nst = max(1, int(math.ceil(-dtb / 0.005)))
        e = b.earth      # RK4 steps of 5 ms, gravity only (engines are off during the coast), compiled
        r, v = coast_rk4(r, v, dtb / nst, nst, e.mu, e.a, e.J2)
    rn, vn = np.linalg.norm(r), np.linalg.norm(v)
    fpa = math.asin(float(np.dot(r, v)) / (rn * vn))
    hvec = _cross3(r, v)
    inc = math.acos(hvec[2] / np.linalg.norm(hvec))
    a = 1.0 / (2.0 / rn - vn**2 / mis.mu_m3_s2)
    e = np.linalg.norm(_cross3(v, hvec) / mis.mu_m3_s2 - r / rn)
    return {"altitude_m": float(rn - mis.earth_radius_m), "altitude_error_m": float(rn - mis.perigee_radius_m),
            "speed_m_s": float(vn), "speed_error_m_s": float(vn - mis.insertion_speed_m_s),
            "flight_path_angle_deg": fpa / DEG, "flight_path_angle_error_deg": (fpa - mis.flight_path_angle_rad) / DEG,
            "inclination_deg": inc / DEG, "inclination_error_deg": (inc - mis.inclination_rad) / DEG,
            "perigee_alt_km": float(a * (1 - e) - mis.earth_radius_m) / 1e3,
            "apogee_alt_km": float(a * (1 + e) - mis.earth_radius_m) / 1e3}


INSERTION_FIELDS = ("altitude_m", "altitude_error_m", "speed_m_s", "speed_error_m_s", "flight_path_angle_deg",
                    "flight_path_angle_error_deg", "inclination_deg", "inclination_error_deg", "perigee_alt_km",
                    "apogee_alt_km")


def summarize(b: AscentBuild, setup: AscentSetup, res: SimResult, run: int = 0, wall: float | None = None,
              fsw=None) -> dict:
    """The summary dict of ``summary.json`` for run ``run`` (fsw: the flight software flown, default
    ``b.fsw``). The outcome is the Monte Carlo's classification (``runs.closedloop.classify_flight``); for a
    flight that did not reach orbit ``on_orbit_mass_kg`` and every ``insertion`` value are NaN, and
    ``outcome`` = 'failed' with ``failure`` naming the first cause and its time."""
    from runs.closedloop import classify_flight, summary_of
    fsw = fsw if fsw is not None else b.fsw
    m = classify_flight(b, res, run, fsw, setup.record_dt, setup.thrust_scale)
    t = summary_of(b, setup, res, m, wall, run)
    nan = float("nan")
    ins = (insertion_errors(b, res, run, t.meco_s) if t.reached_orbit and math.isfinite(t.meco_s)
           else {k: nan for k in INSERTION_FIELDS})

    def opt(x):
        return x if math.isfinite(x) else None
    return {
        "vehicle": t.vehicle, "mission": t.mission, "status": t.status, "reached_orbit": t.reached_orbit,
        "outcome": "ok" if t.reached_orbit else "failed", "failure": t.failure, "failure_class": t.failure_class,
        "failure_time_s": t.failure_time_s,
        "on_orbit_mass_kg": t.on_orbit_mass_kg, "on_orbit_mass_slug": t.on_orbit_mass_slug,
        "final_mass_kg": t.final_mass_kg, "insertion": ins, "insertion_ok": t.insertion_ok,
        "final_orbit": {"perigee_alt_km": t.perigee_alt_km, "apogee_alt_km": t.apogee_alt_km,
                        "inclination_deg": t.inclination_deg},
        "max_q_Pa": t.max_q_Pa, "t_max_q_s": t.t_max_q_s,
        "max_qalpha_psf_deg": t.max_qalpha_psf_deg, "max_qalpha_Pa_rad": t.max_qalpha_Pa_rad,
        "qalpha_limit_psf_deg": t.qalpha_limit_psf_deg,
        "booster_separation_s": opt(t.booster_separation_s), "meco_s": opt(t.meco_s),
        "peg_engaged_s": opt(t.peg_engaged_s), "max_gimbal_deg": t.max_gimbal_deg,
        "max_roll_error_deg": opt(t.max_roll_error_deg), "max_sideslip_after_peg_deg": opt(t.max_sideslip_after_peg_deg),
        "max_qalpha_after_peg_psf_deg": opt(t.max_qalpha_after_peg_psf_deg),
        "flight_wind": t.flight_wind, "design_wind": t.design_wind,
        "design_shape": b.shape, "t_kick_s": b.t_kick, "attitude_reference": b.attitude_reference,
        "peg_update_s": b.peg_update_s, "thrust_scale": t.thrust_scale, "dt_s": t.dt_s,
        "wall_time_s": t.wall_time_s, "events": list(t.events),
        **_reserve_keys(b.vehicle),
    }


def _reserve_keys(vehicle) -> dict:
    """summary.json's payload_kg (the payload flown) and performance_reserve (vehicles.loader)."""
    from vehicles.loader import performance_reserve_summary
    r = performance_reserve_summary(vehicle)
    return {"payload_kg": r["payload_kg"], "performance_reserve": r}


def fly(setup: AscentSetup | None = None, progress=None, seed=None) -> AscentOutcome:
    """Design (unless ``setup.accel_profile``) and fly the full ascent; returns result and summary dict
    (``summarize``). A thin alias of ``runs.closedloop.build_ascent(setup).fly()`` (the typed ``Flight``)."""
    from runs.closedloop import build_ascent
    t0 = time.perf_counter()
    asc = build_ascent(setup or AscentSetup())
    f = asc.fly(progress=progress, seed=seed)
    b = asc.built
    summ = summarize(b, asc.setup, f.result, 0, time.perf_counter() - t0)
    summ["flight_wall_time_s"] = f.result.wall_time_s
    v = b.vehicle       # which mass element carries each gimbal (the plots stop a jettisoned element's traces)
    summ["actuator_elements"] = {nm: v.elements[v.engine_groups[g].element].name
                                 for nm, g in zip(v.actuator_names, v.actuator_group)}
    target = {"perigee_radius_m": b.mission.perigee_radius_m, "speed_m_s": b.mission.insertion_speed_m_s,
              "inclination_deg": b.mission.inclination_rad / DEG}
    return AscentOutcome(f.result, summ, f.design_result, target)


def fly_design(traj, wind_scale: float, vehicle: str = "als", mission: str = "als", steering: str = "shape",
               return_outcome: bool = False, tracking: bool = True):
    """On-orbit mass [kg] of the 6DOF flying a designed trajectory (``gnc.planning.design.DesignedTrajectory``)
    in ``wind_scale`` x the mission's flight wind; returns (mass_kg, note). steering 'shape' (default) flies the
    designed alpha shape itself, the like-for-like check of the predictive model; 'profile' first stores the
    acceleration-direction profile of the shape in the same wind and flies that with load relief.
    return_outcome: also return the AscentOutcome (mass_kg, note, outcome), for state-by-state comparisons.
    tracking: fly the flight software's default law, the tracking set (``gnc.guidance.atmospheric.TRACKING``); False:
    its former step law (``STEP_LAW``; the design must have been made with it, ``build_model(tracking=False)``)."""
    cfg = traj.to_guidance_config()
    setup = AscentSetup(vehicle=vehicle, mission=mission, flight_wind_scale=wind_scale, design_wind_scale=wind_scale,
                        steering=steering, t_end_s=getattr(traj, "t_end_s", None), t_kick_s=traj.t_kick_s,
                        attitude_reference=getattr(traj, "attitude_reference", None))
    shape = getattr(cfg, "shape", "bucket")
    if shape in ("bucket", "new_alpha"):
        setup.design_shape_name = shape
    if getattr(cfg, "accel_profile", None) is not None:
        setup.accel_profile = cfg.accel_profile
    setup.theta_f_deg = cfg.theta_f / DEG
    setup.alpha1_deg = cfg.alpha_1 / DEG
    setup.alpha2_deg = cfg.alpha_2 / DEG
    setup.qalpha_limit_psf_deg = cfg.qalpha_limit / PSF_DEG
    # the cap the design flew (bucket: the flight software's own; new alpha: the designed alpha_max)
    setup.guidance_overrides = dict(setup.guidance_overrides, alpha_max=cfg.alpha_max)
    if not tracking:
        from gnc.guidance.atmospheric import STEP_LAW
        setup.guidance_overrides.update(STEP_LAW)
    out = fly(setup)
    note = (f"6DOF closed loop (runs.wiring.ascent.fly, steering={steering}): {out.summary['status']}; "
            f"reached orbit {out.summary['reached_orbit']}")
    if return_outcome:
        return out.summary["on_orbit_mass_kg"], note, out
    return out.summary["on_orbit_mass_kg"], note
