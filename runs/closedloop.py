"""The scripting library of the closed-loop ascent: typed, documented, every component injectable.

This is the public Python API for closed-loop simulation scripts (the command line, ``runs/cli.py`` and
``runs/commands/*.py``, is built on it, never the other way round). ``docs/scripting.md`` has five runnable scripts.

    from runs.closedloop import AscentSetup, build_ascent
    asc = build_ascent(AscentSetup(flight_wind_scale=0.6, qalpha_limit_psf_deg=2500.0))
    flight = asc.fly()                        # Flight
    flight.summary.on_orbit_mass_kg           # AscentSummary (typed, SI); NaN when the orbit was not reached
    flight.summary.failure                    # '' or the first cause of failure with its time
    flight.result["alt_m"][0]                 # the core's SimResult (every state, output, telemetry channel)
    flight.qalpha_Pa_rad                      # truth Q|alpha| [Pa rad] on the record times flight.t

Components are injected through ``FlightSoftwareChoices``: the phase-4 guidance (any object of the
``gnc.fsw.atmospheric_phases.ExoGuidance`` protocol; default PEG, ``gnc.fsw.full_ascent.PegPhase4``), compiled blocks in any slot
of ``gnc.fsw.atmospheric_phases.BLOCKS`` (phase-3 steering / load relief, estimators, control, ...), the estimator time
constants, the attitude-control gains; the sensors through ``AscentSetup.sensors`` (any
``flightsim.fsw.Sensors``, e.g. ``flightsim.sensors.PlatformIMU``).

Outcome: a flight reached orbit when the Monte Carlo's physics-based classification says so (one source:
``runs.wiring.mc_ascent.AscentMC`` outcome -- the final truth orbit inside the mission's ``[insertion_tolerance]`` bands
at the guidance cutoff, no ground impact, no structural load above the vehicle's ``[structure]`` capability, no
loss of control, no numerical failure). Quantities that exist only on orbit (on-orbit mass, insertion errors)
are NaN for any other flight, and ``failure`` states why.

Dispersions and Monte Carlo: ``load_dispersions("default", overrides={"vehicle.engines.core.thrust_scale.three_sigma":
0.03})`` (a dotted path into the file's tables, validated by the same strict schema as the file),
``ascent_monte_carlo(...)`` -> ``MonteCarloResult`` (a pandas DataFrame of every run, statistics) in memory, with
no output directory. Mass properties: ``mass_properties_at(vehicle, "liftoff" | "booster_burnout" |
"separation" | t_s)``.
"""

from __future__ import annotations

import copy
import math
import time
import tomllib
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import Any, Callable, Mapping

import numpy as np

from flightsim.constants import DEG, G0, PSF_DEG, SLUG
from flightsim.errors import InputError
from flightsim.sim import SimResult, Simulation
from runs.wiring.ascent import AscentBuild, AscentSetup
from runs.wiring.mc_ascent import AscentMC

__all__ = ["AscentSetup", "AscentBuild", "FlightSoftwareChoices", "Ascent", "Flight", "AscentSummary",
           "build_ascent", "fly", "classify_flight", "load_dispersions", "ascent_monte_carlo", "MonteCarloResult",
           "MassProperties", "mass_properties_at", "AscentMC"]

NAN = float("nan")
# Sideslip after PEG engagement is counted while Q >= 10 Pa: at 10 Pa the side force of a 10 deg sideslip on the
# A.L.S. core (about 60 m^2, C_N_beta ~ 3 /rad) is ~300 N against ~1e7 N of thrust; higher up the angle between the
# body and the air-relative velocity is a matter of the Earth's rotation, not of load.
SIDESLIP_QBAR_FLOOR_PA = 10.0


# ------------------------------------------------------------------------------------------------------------
# flight-software choices
# ------------------------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class FlightSoftwareChoices:
    """What flight software flies, beyond the data files (every field optional: None/empty = the project's).

    Attributes
    ----------
    phase4 : object or None
        Phase-4 guidance after the end of phase 3 (booster separation + 5 s): an object of the
        ``gnc.fsw.atmospheric_phases.ExoGuidance`` protocol (``reset(n, t0)``; ``step(t, state) -> (U_I (N,3) unit thrust
        directions in ECI, engine_on (N,G) bool)``, ``state`` documented there). None: PEG to the mission's
        insertion target (``gnc.fsw.full_ascent.PegPhase4``). The flight ends one frame after the guidance commands
        every engine off.
    blocks : dict
        ``{slot: function}`` compiled (numba ``@njit``) or plain Python blocks in place of the defaults of
        ``gnc.fsw.atmospheric_phases.BLOCKS`` (slots ``navigation``, ``onboard``, ``air_data``, ``estimators``,
        ``phase_logic``, ``attitude_program``, ``steering`` (phase-3 steering with load relief),
        ``exo_guidance``, ``control``), with the block signatures of ``gnc.fsw.compiled_frame``.
    block_params : tuple of float
        Parameters handed to every user block as ``up`` (float64 array).
    block_state_size : int
        Length of the zeroed per-run float64 state row ``ux`` of the user blocks.
    estimators : gnc.fsw.atmospheric_phases.EstimatorConstants or None
        Filter time constants (rate, angle of attack, acceleration direction, wind).
    gains : gnc.control.attitude.AttitudeGains or None
        Attitude-control gains.
    """

    phase4: Any = None
    blocks: Mapping[str, Callable] = field(default_factory=dict)
    block_params: tuple = ()
    block_state_size: int = 1
    estimators: Any = None
    gains: Any = None


# ------------------------------------------------------------------------------------------------------------
# the typed summary
# ------------------------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class AscentSummary:
    """Summary of one flight (SI unless the name states another unit; NaN = does not exist for this flight).

    Attributes
    ----------
    vehicle, mission : str
        Names of the vehicle and mission files flown.
    status : str
        How the core ended the trajectory (``SimResult.reason``), e.g. 'stopped by flight software'.
    reached_orbit : bool
        The outcome classification's verdict (module docstring).
    failure : str
        '' when the orbit was reached, else the first cause in time, e.g. 'ground impact at t = 97.2 s: ...'.
    failure_class : str
        '' or one of 'ground impact', 'loss of control', 'structural load exceeded', 'propellant depletion short
        of target', 'suborbital', 'orbit outside tolerance', 'numerical'.
    failure_time_s : float
        Time of that first cause [s] (NaN when the orbit was reached).
    on_orbit_mass_kg, on_orbit_mass_slug : float
        Mass at cutoff [kg], [slug]; NaN unless ``reached_orbit``.
    final_mass_kg : float
        Mass at the end of the trajectory [kg], whatever happened (a crashed vehicle has one too).
    altitude_error_m, speed_error_m_s, flight_path_angle_error_deg, inclination_error_deg : float
        Insertion errors at the cutoff instant against the mission's target (radius minus the target radius,
        inertial speed, inertial flight-path angle, inclination); NaN unless ``reached_orbit``.
    insertion_ok : bool
        Issue 5's insertion tolerances met (100 m, 0.3 m/s, 0.01 deg, 0.01 deg); False unless ``reached_orbit``.
    perigee_alt_km, apogee_alt_km, inclination_deg : float
        Osculating orbit of the final truth state (at cutoff when there was one) [km above the mission's
        reference radius, deg]; NaN after a ground impact or a non-finite state.
    max_q_Pa, t_max_q_s : float
        Peak dynamic pressure [Pa] and its time [s].
    max_qalpha_Pa_rad, max_qalpha_psf_deg : float
        Peak truth Q|alpha_total| of phases 1-3 [Pa rad], [psf deg].
    qalpha_limit_Pa_rad, qalpha_limit_psf_deg : float
        Q-alpha limit flown by the load relief.
    booster_separation_s, peg_engaged_s, meco_s : float
        Event times [s]: jettison of the booster, start of phase 4, guidance cutoff; NaN if it did not happen.
    max_gimbal_deg : float
        Largest actual nozzle deflection of any group, any axis [deg].
    flight_wind, design_wind : str
        Names (with scale) of the flown and the design wind profiles.
    thrust_scale : float
        Thrust multiplier flown (1 = nominal).
    dt_s : float
        RK4 step [s].
    wall_time_s : float
        Wall time of the whole ``fly`` call (design run included) [s].
    events : tuple of dict
        Every recorded event: ``{"t": s, "name": str, "detail": str}``.
    max_roll_error_deg : float
        Largest roll error about the trimmed thrust axis over the flight [deg] (``roll_error_deg``).
    max_sideslip_after_peg_deg, max_qalpha_after_peg_psf_deg : float
        Peak truth sideslip [deg] from PEG engagement on while the dynamic pressure is at least
        ``SIDESLIP_QBAR_FLOOR_PA`` (above the atmosphere the angle to the air-relative velocity has no force
        behind it), and peak Q|alpha_total| [psf deg] from PEG engagement on (NaN without phase 4).
    """

    vehicle: str
    mission: str
    status: str
    reached_orbit: bool
    failure: str
    failure_class: str
    failure_time_s: float
    on_orbit_mass_kg: float
    on_orbit_mass_slug: float
    final_mass_kg: float
    altitude_error_m: float
    speed_error_m_s: float
    flight_path_angle_error_deg: float
    inclination_error_deg: float
    insertion_ok: bool
    perigee_alt_km: float
    apogee_alt_km: float
    inclination_deg: float
    max_q_Pa: float
    t_max_q_s: float
    max_qalpha_Pa_rad: float
    max_qalpha_psf_deg: float
    qalpha_limit_Pa_rad: float
    qalpha_limit_psf_deg: float
    booster_separation_s: float
    peg_engaged_s: float
    meco_s: float
    max_gimbal_deg: float
    flight_wind: str
    design_wind: str
    thrust_scale: float
    dt_s: float
    wall_time_s: float
    events: tuple = ()
    max_roll_error_deg: float = NAN
    max_sideslip_after_peg_deg: float = NAN
    max_qalpha_after_peg_psf_deg: float = NAN

    def as_dict(self) -> dict:
        """The fields as a plain dict (events as a list)."""
        d = {f.name: getattr(self, f.name) for f in fields(self)}
        d["events"] = list(self.events)
        return d


INSERTION_KEYS = ("altitude_error_m", "speed_error_m_s", "flight_path_angle_error_deg", "inclination_error_deg")


# ------------------------------------------------------------------------------------------------------------
# outcome: the Monte Carlo's classification, one source
# ------------------------------------------------------------------------------------------------------------
class _Mean(dict):
    """Per-run dispersion means handed to the Monte Carlo metrics: the nominal flight has none (NaN)."""

    def __missing__(self, key):
        return np.array([NAN])


def classify_flight(built: AscentBuild, result: SimResult, run: int = 0, fsw=None, record_dt: float | None = None,
                    thrust_scale: float = 1.0) -> dict:
    """The outcome of one run of a flown result, by the Monte Carlo's classification (``runs.wiring.mc_ascent``).

    built: the ``AscentBuild`` flown; result: its ``SimResult``; fsw: the flight software flown (its cutoff time
    and navigated state are read; None: the cutoff from the recorded events); record_dt: the record interval of
    the result [s] (None: the mission's frame). Returns the Monte Carlo metrics dict of the run: ``status``
    ('failed' with ``reason`` "<class> at t = ... s: <detail>" when the orbit was not reached), and, for a run
    that reached its orbit only, ``on_orbit_mass_kg``, the insertion errors and ``insertion_ok``.

    The attitude-error criterion is evaluated on the recorded telemetry (``e_pitch_rad`` on the record grid),
    where the Monte Carlo sees every frame. A vehicle or mission without outcome tables (``[structure]``,
    ``[insertion_tolerance]``, ``[outcome]``) is judged by the orbit alone: cutoff with the perigee within
    10 km of the target radius, stated in the reason."""
    from runs.wiring.mc_ascent import AscentMC, OutcomeCriteria
    from vehicles.loader import _resolve
    mis = built.mission
    rec = mis.gnc_dt_s if record_dt is None else float(record_dt)
    n = result.n
    t_cut = np.full(n, NAN)
    if getattr(fsw, "cutoff_time_s", None) is not None:
        t_cut[:] = fsw.cutoff_time_s              # FullAscentFlightSoftware: PEG's or the latched cutoff time
    if not math.isfinite(t_cut[run]):
        cut = [e["t"] for e in result.events_of(run) if e["name"] == "engine cutoff command"]
        if cut:
            t_cut[run] = cut[0]
    try:
        crit = OutcomeCriteria.load(str(_resolve(built.vehicle_source, "vehicle.toml")), mis.file)
    except (InputError, OSError):
        crit = None
    if crit is None:
        return _orbit_only(built, result, run, t_cut[run])
    att = np.inf * np.ones(n)
    att_max = np.zeros(n)
    if "e_pitch_rad" in result.telemetry:
        e = np.abs(np.nan_to_num(result["e_pitch_rad"][run], nan=0.0)) * (result["phase"][run] < 4)
        att_max[run] = float(np.max(e))
        over = np.flatnonzero(e > crit.attitude_error_bound_rad)
        if over.size:
            att[run] = float(result.t[over[0]])
    nav = np.full((n, 6), NAN)
    atm = getattr(fsw, "atm", fsw)
    if atm is not None and hasattr(atm, "navigated_state"):
        r, v = atm.navigated_state()
        nav[:, 0:3], nav[:, 3:6] = r, v
    from types import SimpleNamespace
    view = SimpleNamespace(t_att=att, att_max_rad=att_max, nav_stop=nav, peg4=SimpleNamespace(cutoff_time_s=t_cut))
    core = [g for g in built.vehicle.engine_groups if not built.vehicle.elements[g.element].jettison_on_depletion]
    ve = core[0].thrust_vac_N / core[0].mdot_kg_s if core else 4.0e3
    c = dict(b=built, fsw=view, crit=crit, ve=ve)
    judge = AscentMC((), (), vehicle=str(built.vehicle_source), mission=str(mis.file), dt=float(built.dt),
                     record_dt=rec)
    mean = _Mean(thrust=np.full(n, thrust_scale), mdot=np.full(n, thrust_scale))
    m = judge._metrics(c, result, run, {}, 0.0, mean)
    m.setdefault("status", "ok")
    m.setdefault("reason", "")
    return m


def _orbit_only(built, result, run, t_cut) -> dict:
    from runs.wiring.ascent import insertion_errors
    m = {"status": "failed", "reason": ""}
    reason = result.reason[run]
    if not math.isfinite(t_cut):
        m["reason"] = f"numerical at t = {float(result.t_end[run]):.1f} s: ended '{reason}' without a cutoff"
        m["failure_time_s"] = float(result.t_end[run])
        return m
    ins = insertion_errors(built, result, run, t_cut)
    m.update(perigee_alt_km=ins["perigee_alt_km"], apogee_alt_km=ins["apogee_alt_km"],
             inclination_deg=ins["inclination_deg"])
    if abs(ins["altitude_error_m"]) < 1e4 and reason != "ground impact":
        m.update(status="ok", on_orbit_mass_kg=float(result["mass_kg"][run][np.isfinite(result["mass_kg"][run])][-1]),
                 insertion_ok=False, **{k: ins[k] for k in INSERTION_KEYS})
        return m
    m["failure_time_s"] = t_cut
    m["reason"] = (f"orbit outside tolerance at t = {t_cut:.1f} s: insertion altitude "
                   f"{ins['altitude_error_m'] / 1e3:+.1f} km off (no [insertion_tolerance] in the mission: 10 km)")
    return m


# ------------------------------------------------------------------------------------------------------------
# the ascent: build, fly
# ------------------------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class Flight:
    """One flown ascent.

    Attributes
    ----------
    result : flightsim.sim.SimResult
        Time histories of the flight (N = 1): every state, derived output and flight-software telemetry channel.
    summary : AscentSummary
        The typed summary.
    design_result : SimResult or None
        The phase 1-3 design run that stored the steering profile (None when a profile was given).
    profile : gnc.guidance.atmospheric.AccelDirectionProfile or None
        The stored acceleration-direction steering profile flown in phase 3.
    metrics : dict
        The Monte Carlo metrics of this flight (``classify_flight``), for comparison with study tables.
    """

    result: SimResult
    summary: AscentSummary
    design_result: SimResult | None
    profile: Any
    metrics: dict

    @property
    def t(self) -> np.ndarray:
        """Record times [s] (K,)."""
        return self.result.t

    @property
    def qalpha_Pa_rad(self) -> np.ndarray:
        """Truth Q |alpha_total| [Pa rad] (K,): dynamic pressure times the total angle of attack of the truth."""
        return self.result["qbar_Pa"][0] * np.abs(self.result["alpha_total_rad"][0])

    @property
    def qalpha_psf_deg(self) -> np.ndarray:
        """Truth Q |alpha_total| [psf deg] (K,)."""
        return self.qalpha_Pa_rad / PSF_DEG

    def channel(self, name: str) -> np.ndarray:
        """A channel of the single run (K,): any ``SimResult`` channel, or 'qalpha_Pa_rad' / 'qalpha_psf_deg'."""
        if name in ("qalpha_Pa_rad", "qalpha_psf_deg"):
            return getattr(self, name)
        return self.result[name][0]

    def to_dataframe(self):
        """pandas DataFrame of the run: every channel plus ``qalpha_Pa_rad``."""
        df = self.result.to_dataframe(0)
        df["qalpha_Pa_rad"] = self.qalpha_Pa_rad
        return df


@dataclass
class Ascent:
    """A built ascent: data loaded, winds made, ready to design its steering profile and fly.

    Build with ``build_ascent(setup, choices)``. Attributes: ``setup`` (``AscentSetup``), ``choices``
    (``FlightSoftwareChoices``), ``built`` (``AscentBuild``: vehicle, mission, site, winds, onboard model,
    initial state, separation time, Q-alpha limit, design shape).
    """

    setup: AscentSetup
    choices: FlightSoftwareChoices
    built: AscentBuild

    def with_choices(self, choices: FlightSoftwareChoices) -> "Ascent":
        """The same built ascent (data, winds, initial state) with other flight-software choices."""
        return Ascent(self.setup, choices, self.built)

    def design_profile(self):
        """Phase 1-3 design run in the design wind -> ``(AccelDirectionProfile, SimResult)`` (the stored steering
        profile of the thesis; depends on vehicle, mission, design wind, shape, dt and guidance overrides)."""
        from runs.wiring.ascent import design_profile
        return design_profile(self.built, self.setup)

    def flight_software(self, profile=None):
        """The phases 1-4 flight software (``flightsim.fsw.FlightSoftware``) with the choices injected."""
        from gnc.fsw.full_ascent import FullAscentFlightSoftware
        from gnc.fsw.atmospheric_phases import AscentFlightSoftware, separation_pretrim
        from runs.wiring.ascent import guidance_config, peg_phase4
        s, ch, b = self.setup, self.choices, self.built
        if s.steering not in ("profile", "shape"):
            raise InputError("AscentSetup.steering", s.steering, "'profile' or 'shape'")
        mode = "accel" if s.steering == "profile" else s.design_shape_name
        kw = {}
        if ch.estimators is not None:
            kw["estimators"] = ch.estimators
        if ch.gains is not None:
            kw["gains"] = ch.gains
        if getattr(b, "attitude_reference", None) is not None:
            kw["attitude_reference"] = b.attitude_reference
        exo = ch.phase4 if ch.phase4 is not None else peg_phase4(b, s)
        if not (hasattr(exo, "reset") and hasattr(exo, "step")):
            raise InputError("FlightSoftwareChoices.phase4", type(exo).__name__,
                             "an object with reset(n, t0) and step(t, state) (gnc.fsw.atmospheric_phases.ExoGuidance)")
        atm = AscentFlightSoftware(b.model, b.site, guidance_config(b, mode, profile, **s.guidance_overrides),
                                   separation_pretrim=separation_pretrim(b.model), exo_guidance=exo,
                                   blocks=dict(ch.blocks), block_params=tuple(ch.block_params),
                                   block_state_size=int(ch.block_state_size), **kw)
        return FullAscentFlightSoftware(atm)

    def simulation(self, fsw) -> Simulation:
        """The ``flightsim.sim.Simulation`` of the flight (flight wind, dt, the mission's frame, sensors)."""
        s, b = self.setup, self.built
        return Simulation(b.vehicle, b.earth, wind=b.w_flight, dt=s.dt, fsw_dt=b.mission.gnc_dt_s,
                          flight_software=fsw, sensors=s.sensors,
                          record_dt=b.mission.gnc_dt_s if s.record_dt is None else s.record_dt)

    def fly(self, profile=None, progress: Callable[[float], None] | None = None, seed=None) -> Flight:
        """Design the steering profile (unless given here or in ``setup.accel_profile``, or steering='shape'),
        fly phases 1-4 in the flight wind and classify the outcome. progress(t) is called as the flight
        advances; seed: the sensors' noise seed."""
        t0 = time.perf_counter()
        s, b = self.setup, self.built
        design_res = None
        prof = profile if profile is not None else s.accel_profile
        if prof is None and s.steering == "profile":
            prof, design_res = self.design_profile()
        fsw = self.flight_software(prof)
        b.fsw = fsw
        res = self.simulation(fsw).run(b.ic, s.t_final, multipliers={"thrust": s.thrust_scale}, seed=seed,
                                       progress=progress)
        wall = time.perf_counter() - t0
        m = classify_flight(b, res, 0, fsw, s.record_dt, s.thrust_scale)
        return Flight(res, summary_of(b, s, res, m, wall), design_res, prof, m)


def roll_error_deg(res: SimResult, azimuth_rad: float, run: int = 0) -> np.ndarray:
    """Roll error [deg] per record of run ``run``: the rotation about the trimmed thrust axis (body x turned by
    the flight software's eps_T towards +z) that takes the body y axis onto the commanded one -- in phases 1-3
    horizontal and perpendicular to the launch azimuth ``azimuth_rad``, in phase 4 horizontal and perpendicular to
    the thrust axis (what ``gnc.control.attitude.attitude_errors_s`` commands). From the attitude matrix, so it has
    no Euler-angle singularity near the vertical (the 3-2-1 phi does)."""
    psi, th, ph = res["psi_rad"][run], res["theta_rad"][run], res["phi_rad"][run]
    cps, sps, cth, sth, cph, sph = np.cos(psi), np.sin(psi), np.cos(th), np.sin(th), np.cos(ph), np.sin(ph)
    xB = np.stack([cth * cps, cth * sps, -sth], -1)                               # rows of C_BN
    yB = np.stack([sph * sth * cps - cph * sps, sph * sth * sps + cph * cps, sph * cth], -1)
    zB = np.stack([cph * sth * cps + sph * sps, cph * sth * sps - sph * cps, cph * cth], -1)
    eps = np.nan_to_num(res["eps_thrust_rad"][run]) if "eps_thrust_rad" in res.telemetry else np.zeros_like(psi)
    xT = np.cos(eps)[:, None] * xB + np.sin(eps)[:, None] * zB
    yc = np.tile([-math.sin(azimuth_rad), math.cos(azimuth_rad), 0.0], (xT.shape[0], 1))
    if "phase" in res.telemetry:
        y4 = np.cross([0.0, 0.0, 1.0], xT)
        p4 = res["phase"][run] >= 4
        yc[p4] = (y4 / np.linalg.norm(y4, axis=1)[:, None])[p4]
    yb = yB - np.sum(yB * xT, 1)[:, None] * xT
    yc = yc - np.sum(yc * xT, 1)[:, None] * xT
    return np.degrees(np.arctan2(np.sum(np.cross(yb, yc) * xT, 1), np.sum(yb * yc, 1)))


def summary_of(b: AscentBuild, setup: AscentSetup, res: SimResult, metrics: dict, wall: float | None = None,
               run: int = 0) -> AscentSummary:
    """The typed summary of run ``run`` from its result and its outcome (``classify_flight``)."""
    ev = res.events_of(run)
    ok = metrics.get("status", "ok") == "ok"
    reason = "" if ok else str(metrics.get("reason", ""))
    fclass = reason.split(" at t = ")[0] if reason else ""
    q = res["qbar_Pa"][run]
    qa = q * np.abs(res["alpha_total_rad"][run])
    ph = res["phase"][run] if "phase" in res.telemetry else np.ones_like(q)
    atm = (ph < 4) & np.isfinite(qa)
    mass = res["mass_kg"][run][np.isfinite(res["mass_kg"][run])]
    m_final = float(mass[-1])
    m_orbit = float(metrics["on_orbit_mass_kg"]) if ok and "on_orbit_mass_kg" in metrics else NAN
    deltas = [nm for nm in res.state_names if nm.startswith("delta_")]
    max_gimbal = max(float(np.nanmax(np.abs(res[nm][run]))) for nm in deltas) / DEG if deltas else 0.0

    def t_of(pred):
        return next((float(e["t"]) for e in ev if pred(e["name"])), NAN)
    meco = float(metrics.get("meco_s", NAN))
    if not math.isfinite(meco):
        meco = t_of(lambda n: n == "engine cutoff command")
    qmax = float(np.nanmax(q))
    e_roll = np.abs(roll_error_deg(res, b.site.azimuth_rad, run))
    t_peg = t_of(lambda n: n.startswith("phase 4"))
    after = (res.t >= t_peg) & np.isfinite(qa)
    after_air = after & (q >= SIDESLIP_QBAR_FLOOR_PA)
    beta = np.abs(res["beta_rad"][run])
    return AscentSummary(
        vehicle=b.vehicle.name, mission=b.mission.name, status=res.reason[run], reached_orbit=ok,
        failure=reason, failure_class=fclass, failure_time_s=float(metrics.get("failure_time_s", NAN)) if not ok else NAN,
        on_orbit_mass_kg=m_orbit, on_orbit_mass_slug=m_orbit / SLUG, final_mass_kg=m_final,
        **{k: float(metrics[k]) if ok and k in metrics else NAN for k in INSERTION_KEYS},
        insertion_ok=bool(ok and metrics.get("insertion_ok", False)),
        perigee_alt_km=float(metrics.get("perigee_alt_km", NAN)), apogee_alt_km=float(metrics.get("apogee_alt_km", NAN)),
        inclination_deg=float(metrics.get("inclination_deg", NAN)),
        max_q_Pa=qmax, t_max_q_s=float(res.t[np.nanargmax(q)]),
        max_qalpha_Pa_rad=float(np.max(qa[atm])) if atm.any() else NAN,
        max_qalpha_psf_deg=float(np.max(qa[atm])) / PSF_DEG if atm.any() else NAN,
        qalpha_limit_Pa_rad=float(b.qa_lim), qalpha_limit_psf_deg=float(b.qa_lim) / PSF_DEG,
        booster_separation_s=t_of(lambda n: n == "jettison"), peg_engaged_s=t_of(lambda n: n.startswith("phase 4")),
        meco_s=meco, max_gimbal_deg=max_gimbal, flight_wind=b.w_flight.name, design_wind=b.w_design.name,
        thrust_scale=float(setup.thrust_scale), dt_s=float(setup.dt),
        wall_time_s=float(wall if wall is not None else res.wall_time_s),
        events=tuple({"t": round(float(e["t"]), 3), "name": e["name"], "detail": str(e["detail"])} for e in ev),
        max_roll_error_deg=float(np.nanmax(e_roll)) if np.isfinite(e_roll).any() else NAN,
        max_sideslip_after_peg_deg=float(np.nanmax(beta[after_air])) / DEG if after_air.any() else NAN,
        max_qalpha_after_peg_psf_deg=float(np.max(qa[after])) / PSF_DEG if after.any() else NAN)


def build_ascent(setup: AscentSetup | None = None, choices: FlightSoftwareChoices | None = None) -> Ascent:
    """Load the vehicle, mission and winds of ``setup`` (defaults: the A.L.S. from Vandenberg, Van69-like
    headwinds) and return the ``Ascent`` to fly with the flight-software ``choices``."""
    from runs.wiring.ascent import build
    setup = setup or AscentSetup()
    return Ascent(setup, choices or FlightSoftwareChoices(), build(setup))


def fly(setup: AscentSetup | None = None, choices: FlightSoftwareChoices | None = None,
        progress: Callable[[float], None] | None = None, seed=None) -> Flight:
    """``build_ascent(setup, choices).fly(...)``: design and fly one ascent, return the ``Flight``."""
    return build_ascent(setup, choices).fly(progress=progress, seed=seed)


# ------------------------------------------------------------------------------------------------------------
# dispersions and Monte Carlo
# ------------------------------------------------------------------------------------------------------------
def load_dispersions(name_or_path: str | Path = "default", overrides: Mapping[str, Any] | None = None):
    """A dispersion specification (``flightsim.dispersions.DispersionSpec``) by name (a file of
    ``vehicles/dispersions/``, e.g. 'default') or path, with ``overrides``: ``{dotted path: value}`` into the
    file's tables, e.g. ``{"vehicle.engines.core.thrust_scale.three_sigma": 0.03}`` (a field of a variable),
    ``{"wind.profile.model": "random"}`` or a whole variable ``{"vehicle.aero.CA_scale": {"dist": "normal",
    "mean": 1.0, "std": 0.05, "unit": "1"}}``. The edited tables are validated like the file (unknown keys,
    units, ranges refused with the field named); a path whose parent table does not exist is refused."""
    from flightsim.dispersions import DispersionSpec, load_spec
    p = Path(name_or_path)
    if not (p.suffix == ".toml" and p.exists()):
        cand = Path(__file__).resolve().parents[1] / "vehicles" / "dispersions" / f"{name_or_path}.toml"
        if not cand.exists():
            avail = sorted(x.stem for x in cand.parent.glob("*.toml"))
            raise InputError("dispersion name or path", str(name_or_path), f"a TOML file or one of {avail}")
        p = cand
    if not overrides:
        return load_spec(p)
    with p.open("rb") as fh:
        d = tomllib.load(fh)
    d = copy.deepcopy(d)
    for path, value in overrides.items():
        keys = str(path).split(".")
        node = d
        for i, k in enumerate(keys[:-1]):
            if not isinstance(node, dict) or k not in node:
                has = sorted(node) if isinstance(node, dict) else []
                from flightsim.schema import closest
                near = closest(k, has) if has else None
                raise InputError(f"override '{path}'", value,
                                 f"a path into the tables of {p.name}: '{'.'.join(keys[:i + 1])}' is not one "
                                 f"(there: {has}{f'; did you mean {near!r}?' if near else ''})")
            node = node[k]
        if not isinstance(node, dict):
            raise InputError(f"override '{path}'", value, f"a path into a table of {p.name}")
        node[keys[-1]] = value
    return DispersionSpec.from_dict(d, source=f"{p} with overrides {dict(overrides)}")


@dataclass(frozen=True)
class MonteCarloResult:
    """A Monte Carlo study held in memory.

    Attributes
    ----------
    table : pandas.DataFrame
        One row per run: ``run``, ``seed``, ``status`` ('ok' / 'failed'), ``reason``, the metrics (NaN where a
        metric does not exist for that run, e.g. ``on_orbit_mass_kg`` of a failed run) and the draws.
    stats : dict
        Statistics of every metric and the probability of success with its bounds (``flightsim.study``).
    records : tuple of dict
        The raw run records.
    """

    table: Any
    stats: dict
    records: tuple

    @property
    def success_rate(self) -> float:
        """Fraction of the runs with status 'ok' (reached orbit)."""
        return float(np.mean([r["status"] == "ok" for r in self.records])) if self.records else NAN


def ascent_monte_carlo(spec=None, n_runs: int = 50, seed: int = 2026, flight=None, workers: int = 0,
                       batch_size: int | None = None, out_dir=None, progress: bool = False, success="cutoff",
                       **flight_kw):
    """Fly ``n_runs`` dispersed closed-loop ascents (``AscentMC``) and return a ``MonteCarloResult``.

    spec: a ``DispersionSpec`` (``load_dispersions``; None: 'default'); flight: an ``AscentMC`` (None:
    ``AscentMC.design(**flight_kw)``, the nominal design run once); workers: 0 flies in this process, in batches
    of ``batch_size`` (default: all runs in one batch), nothing written; k > 0 uses ``flightsim.study.Study``
    with k processes in ``out_dir`` (None: a temporary directory, removed afterwards). Run i's draws come from
    its own generator, so the table is the same whatever the workers or batches. success: the criterion of
    ``stats['probability_of_success']``, as ``flightsim montecarlo --success``: 'cutoff' (default: the run's
    outcome, status 'ok': the orbit inside the mission's ``[insertion_tolerance]`` bands, structure intact, in
    control) or 'insertion' (also issue 5's guidance-precision tolerances applied to the truth, which the
    navigation errors of a dispersed run usually exceed; a diagnostic of the guidance, not of the mission)."""
    from flightsim.study import Study, compute_stats, records_to_table, run_batch
    from runs.wiring.mc_ascent import insertion_success
    criteria = {"cutoff": None, "insertion": insertion_success}
    if not isinstance(success, str) or success not in criteria:
        raise InputError("success", success, "'cutoff' (the run's outcome) or 'insertion' (issue 5's tolerances)")
    success_fn = criteria[success]
    spec = spec if spec is not None else load_dispersions("default")
    flight = flight if flight is not None else AscentMC.design(**flight_kw)
    if isinstance(n_runs, bool) or not isinstance(n_runs, (int, np.integer)) or n_runs < 1:
        raise InputError("n_runs", n_runs, "an integer >= 1")
    if workers == 0 and out_dir is None:
        flight.check_spec(spec)
        bs = int(batch_size or n_runs)
        recs = []
        for k in range(0, n_runs, bs):
            recs.extend(run_batch(flight, spec, int(seed), list(range(k, min(n_runs, k + bs)))))
        for r in recs:                    # the fields the study store adds to each record
            r["seed"], r["spawn_key"] = int(seed), [r["run"]]
        recs.sort(key=lambda r: r["run"])
        meta = {"seed": int(seed), "n_runs": int(n_runs), "spec_name": getattr(spec, "name", "")}
        st = compute_stats(tuple(recs), meta, success_fn)
        return MonteCarloResult(records_to_table(recs), st, tuple(recs))
    import tempfile
    with tempfile.TemporaryDirectory(prefix="flightsim_mc_") as tmp:
        st = Study(flight, spec, n_runs=int(n_runs), seed=int(seed), out_dir=out_dir or Path(tmp) / "study",
                   workers=int(workers), batch_size=batch_size, progress=progress, success=success_fn).run()
        return MonteCarloResult(st.table, st.stats, tuple(st.records))


# ------------------------------------------------------------------------------------------------------------
# mass properties
# ------------------------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class MassProperties:
    """Mass properties and thrust of the vehicle at one instant of its nominal burn (SI, body axes).

    Attributes
    ----------
    t_s : float
        Time after lift-off [s].
    event : str
        The event asked for ('' for a time).
    mass_kg : float
        Total mass [kg].
    cg_m : numpy.ndarray
        Centre of mass (3,) in body axes from the vehicle datum [m].
    inertia_kg_m2 : numpy.ndarray
        Inertia tensor (3,3) about the centre of mass [kg m^2].
    propellant_kg : dict
        Propellant left per element name [kg].
    attached : dict
        Element name -> still attached.
    thrust_N : float
        Thrust of the burning groups at ``ambient_pressure_Pa`` [N] (vacuum thrust minus pressure x exit area).
    ambient_pressure_Pa : float
        The ambient pressure that thrust is for [Pa].
    thrust_to_weight : float
        thrust_N / (mass_kg g0), g0 = 9.80665 m/s^2.
    """

    t_s: float
    event: str
    mass_kg: float
    cg_m: np.ndarray
    inertia_kg_m2: np.ndarray
    propellant_kg: dict
    attached: dict
    thrust_N: float
    ambient_pressure_Pa: float
    thrust_to_weight: float


EVENTS = ("liftoff", "booster_burnout", "separation")


def mass_properties_at(vehicle, when: float | str = "liftoff", ambient_pressure_Pa: float | None = None) -> MassProperties:
    """Mass properties, thrust and thrust-to-weight of ``vehicle`` (a ``flightsim.vehicle.VehicleModel`` or a
    vehicle name/path for ``vehicles.load_vehicle``) at ``when``: a time after lift-off [s], or 'liftoff'
    (t = 0, all propellant aboard), 'booster_burnout' (the first depletion of an element jettisoned on depletion,
    still attached, its engines still counted) or 'separation' (the same instant just after that element has
    left: the remaining engines and mass).

    The nominal burn: every engine group burns at its nominal mass flow from lift-off (engines are not
    throttleable) and an element jettisoned on depletion leaves at its depletion; a vehicle with its own flight
    sequence (``[[sequence]]``: later ignitions, coasts) is not modelled here. ambient_pressure_Pa: pressure the
    thrust is evaluated at (None: 101,325 Pa at lift-off, vacuum otherwise)."""
    if isinstance(vehicle, (str, Path)):
        from vehicles import load_vehicle
        vehicle = load_vehicle(vehicle)
    els = vehicle.elements
    md = np.zeros(len(els))
    for g in vehicle.engine_groups:
        md[g.element] += g.n_engines * g.mdot_kg_s
    p0 = np.array([e.prop_initial_kg for e in els])
    t_dep = np.where(md > 0, p0 / np.where(md > 0, md, 1.0), np.inf)
    jet = np.array([e.jettison_on_depletion for e in els])
    event = ""
    just_after = False
    if isinstance(when, str):
        if when not in EVENTS:
            raise InputError("mass_properties_at.when", when, f"a time [s] or one of {list(EVENTS)}")
        event = when
        if when == "liftoff":
            t = 0.0
        else:
            cand = t_dep[jet & np.isfinite(t_dep)]
            if not cand.size:
                raise InputError("mass_properties_at.when", when,
                                 "'liftoff' or a time: the vehicle has no element jettisoned at depletion")
            t = float(cand.min())
            just_after = when == "separation"
    else:
        t = float(when)
        if not (math.isfinite(t) and t >= 0.0):
            raise InputError("mass_properties_at.when", when, "a time >= 0 s or an event name")
    prop = np.maximum(p0 - md * t, 0.0)
    # an element jettisoned on depletion has left after its depletion time ('separation': at it)
    attached = ~(jet & ((t_dep < t) | ((t_dep <= t) & just_after)))
    # a group burns while its element is attached with propellant left ('booster_burnout': at the instant)
    burning = attached & ((prop > 0.0) | ((t_dep == t) & ~just_after))
    m, c, J = vehicle.mass_properties(prop, attached)
    pa = (101325.0 if t == 0.0 else 0.0) if ambient_pressure_Pa is None else float(ambient_pressure_Pa)
    T = sum(g.n_engines * (g.thrust_vac_N - pa * g.exit_area_m2) for g in vehicle.engine_groups
            if burning[g.element])
    return MassProperties(t, event, float(m), np.asarray(c, float), np.asarray(J, float),
                          {e.name: float(p) for e, p in zip(els, prop)},
                          {e.name: bool(a) for e, a in zip(els, attached)}, float(T), pa, float(T / (m * G0)))
