"""Linear stability margins of the pitch attitude loop (python-control), at flight conditions along a trajectory.

Plant (pitch plane, rigid body, small perturbations about a trimmed flight condition), states
``[theta, q, alpha, delta]``::

    theta' = q
    q'     = M_alpha alpha + M_q q + K_v delta         M_alpha = Q S CN_alpha (x_cp - x_cg) / I_yy   [1/s^2]
    alpha' = q - Z_alpha alpha                         Z_alpha = (Q S CN_alpha + T) / (m V)          [1/s]
    delta' = (delta_cmd - delta) / tau_act             K_v = T l / I_yy (thrust arm l = x_cg - x_engine)
                                                       M_q = k_damp rho V / I_yy (onboard rate damping) [1/s]

discretised with ZOH at the 0.1 s frame (the commands are held over a frame). The flight software is modelled
exactly as implemented: the rate estimator (first-order complementary filter on the attitude differences and the
predicted angular acceleration ``K_v delta + M_alpha alpha + M_q w_hat``, the onboard model's damping at the
estimate), the PI attitude law and the rate loop
``delta_cmd = (K_N / K_v) (K_P e + K_I sum(e) T - w_hat)``, and (phases 1-3, before the separation pre-trim)
the aerodynamic-moment feed-forward of the trim (``gnc.control.attitude.aero_trim_s``): the estimated moment
``J_yy M_alpha alpha`` low-passed, ``x+ = a x + (1 - a) k_ff M_alpha alpha`` (``a = exp(-T / tau)``), subtracted
as ``- x+ / K_v`` (an alpha feedback path: it cancels the unstable moment after the filter's lag), and the rate
damping's (``gnc.control.attitude.damping_trim_s``, every phase): ``- k_d M_q w_hat / K_v`` (a positive rate
feedback that cancels the plant's damping M_q < 0). The loop is broken at the nozzle command; gain
margins are reported on both sides (an aerodynamically unstable vehicle has a lower gain margin too: the loop
gain may neither rise nor fall by that factor), phase margin at the gain crossover(s).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .attitude import AttitudeGains


@dataclass(frozen=True)
class PitchCondition:
    """A flight condition for the pitch loop (SI): name, t [s], V [m/s] air-relative speed, Q [Pa], mach, m [kg],
    Iyy [kg m^2], T [N] total thrust, l_T [m] thrust arm (centre of mass ahead of the gimbals), S [m^2],
    CN_alpha [1/rad], x_cp, x_cg [m], tau_act [s] actuator lag, k_damp [m^4] the onboard model's pitch rate
    damping per unit ``rho V`` (``OnboardModel.damp[c, 1]``, ``S c^2 Cmq / 4``, negative; 0: none)."""

    name: str
    t: float
    V: float
    Q: float
    mach: float
    m: float
    Iyy: float
    T: float
    l_T: float
    S: float
    CN_alpha: float
    x_cp: float
    x_cg: float
    tau_act: float = 0.05
    k_damp: float = 0.0

    @property
    def K_v(self) -> float:
        return self.T * self.l_T / self.Iyy

    @property
    def M_alpha(self) -> float:
        return self.Q * self.S * self.CN_alpha * (self.x_cp - self.x_cg) / self.Iyy

    @property
    def M_q(self) -> float:
        """Pitch rate damping [1/s]: ``k_damp rho V / I_yy`` with ``rho = 2 Q / V^2``."""
        return 2.0 * self.k_damp * self.Q / (max(self.V, 5.0) * self.Iyy)

    @property
    def Z_alpha(self) -> float:
        return (self.Q * self.S * self.CN_alpha + self.T) / (self.m * max(self.V, 5.0))


def pitch_plant(c: PitchCondition):
    """Continuous state space: input delta_cmd [rad]; outputs [theta, delta, alpha] (rad).

    Arguments: c the PitchCondition.
    """
    import control

    A = np.array([[0.0, 1.0, 0.0, 0.0],
                  [0.0, c.M_q, c.M_alpha, c.K_v],
                  [0.0, 1.0, -c.Z_alpha, 0.0],
                  [0.0, 0.0, 0.0, -1.0 / c.tau_act]])
    B = np.array([[0.0], [0.0], [0.0], [1.0 / c.tau_act]])
    C = np.array([[1.0, 0, 0, 0], [0, 0, 0, 1.0], [0, 0, 1.0, 0]])
    return control.ss(A, B, C, np.zeros((3, 1)))


def fsw_pitch_controller(c: PitchCondition, gains: AttitudeGains, rate_coeffs, dt: float,
                         aero_ff: float = 0.0, aero_ff_tau_s: float = 0.5, damping_ff: float = 0.0):
    """Discrete state space of the pitch flight software: inputs [theta, delta_meas, alpha], output delta_cmd.

    States: previous theta, rate-filter state, integral of the error, the aerodynamic-moment feed-forward's
    low-pass (per unit J_yy). Error e = -theta (regulation about the condition); rate estimate
    ``w = a w + b1 (theta - theta_prev)/T + b2 (K_v delta + M_alpha alpha + M_q w)`` (``gnc.navigation.filters.
    estimate``: the damping at the previous estimate); feed-forward
    ``x+ = a_m x + (1 - a_m) aero_ff M_alpha alpha``, ``a_m = exp(-T / aero_ff_tau_s)``, in the command as
    ``- x+ / K_v`` (``gnc.control.attitude.aero_trim_s`` and ``control_law_w``: ``(J_yy wdot - M_ff) / b_y``),
    and the damping's ``- damping_ff M_q w+ / K_v`` (``damping_trim_s``, at the updated estimate).

    Arguments: c the PitchCondition; gains the AttitudeGains; rate_coeffs the RateFilterCoeffs (ZOH design of
    the rate filter); dt the frame [s]; aero_ff the feed-forward's fraction (0: none, the flight software's
    ``aero_moment_ff`` in phases 1-3 before the separation pre-trim, 0 after); aero_ff_tau_s its time constant
    [s] (0: unfiltered); damping_ff the fraction of the rate damping balanced (the flight software's
    ``rate_damping_ff``; 0: none).
    """
    import control

    a, b1, b2 = rate_coeffs.a, rate_coeffs.b1, rate_coeffs.b2
    Kn, Kp, Ki = gains.K_N[1], gains.K_P[1], gains.K_I[1]
    Kv, Ma, Mq = c.K_v, c.M_alpha, c.M_q
    am = math.exp(-dt / aero_ff_tau_s) if aero_ff_tau_s > 0 else 0.0
    # x = [theta_prev, w, I, m]; u = [theta, delta, alpha]
    # w+ = a w + b1/T theta - b1/T theta_prev + b2 Kv delta + b2 Ma alpha ; output uses w+ (as implemented)
    # I+ = I - theta T ; m+ = am m + (1 - am) k_ff Ma alpha ; delta_cmd = Kn/Kv (-Kp theta + Ki I+ - w+) - m+/Kv
    # (the damping: w+ also has b2 Mq w; delta_cmd also - damping_ff Mq w+ / Kv)
    A = np.array([[0.0, 0.0, 0.0, 0.0], [-b1 / dt, a + b2 * Mq, 0.0, 0.0], [0.0, 0.0, 1.0, 0.0],
                  [0.0, 0.0, 0.0, am]])
    B = np.array([[1.0, 0.0, 0.0], [b1 / dt, b2 * Kv, b2 * Ma], [-dt, 0.0, 0.0],
                  [0.0, 0.0, (1.0 - am) * aero_ff * Ma]])
    g = Kn / Kv
    kw = g + damping_ff * Mq / Kv          # the weight of w+ in the command: - (Kn + k_d Mq) / Kv
    # output with w+, I+ and m+ substituted
    C = (g * Ki * A[2] - kw * A[1] - A[3] / Kv)[None, :]
    D = (g * (np.array([-Kp, 0.0, 0.0]) + Ki * B[2]) - kw * B[1] - B[3] / Kv)[None, :]
    return control.ss(A, B, C, D, dt)


def loop_transfer(c: PitchCondition, gains: AttitudeGains, rate_coeffs, dt: float = 0.1, aero_ff: float = 0.0,
                  aero_ff_tau_s: float = 0.5, damping_ff: float = 0.0):
    """Open loop broken at the nozzle command, discrete SISO: ``L = -K P_d`` (negative feedback convention).

    Arguments: c the PitchCondition; gains the AttitudeGains; rate_coeffs the RateFilterCoeffs; dt the frame
    [s]; aero_ff, aero_ff_tau_s the aerodynamic-moment feed-forward, damping_ff the rate damping's
    (``fsw_pitch_controller``). The plant is
    discretised by ZOH at dt (python-control), so the margins include the frame's delay.
    """
    import control

    Pd = control.c2d(pitch_plant(c), dt, "zoh")
    K = fsw_pitch_controller(c, gains, rate_coeffs, dt, aero_ff, aero_ff_tau_s, damping_ff)
    return -(K * Pd)


def margins(L, w_min: float = 1e-3, n_points: int = 4000) -> dict:
    """Gain margins above and below (dB), phase margin (deg), crossover frequency (rad/s), closed-loop stability.

    Computed from python-control's frequency response of the state-space loop on a dense logarithmic grid up to
    the Nyquist frequency (crossings refined by linear interpolation), which avoids the ill-conditioned
    polynomial form of a loop with three poles at z = 1. Upper margin: smallest gain increase that reaches -1
    (phase crossings with |L| < 1); lower margin: smallest gain reduction that does (|L| > 1). Phase margin: the
    smallest distance of the phase from -180 deg at any gain crossover. Stability from the closed-loop poles.

    Arguments: L the discrete open loop; w_min the lowest frequency of the grid [rad/s]; n_points its size.
    """
    import control

    dt = L.dt if L.isdtime() else None
    w_max = math.pi / dt * 0.9999 if dt else 1e3
    w = np.logspace(math.log10(w_min), math.log10(w_max), n_points)
    fr = control.frequency_response(L, w)
    H = np.asarray(fr.complex).ravel()
    mag = np.abs(H)
    ph = np.unwrap(np.angle(H))
    # phase crossovers: ph = -pi (mod 2 pi)
    k = np.floor((ph + np.pi) / (2 * np.pi))
    up, lo = [], []
    for i in np.flatnonzero(np.diff(k) != 0):
        target = -np.pi + 2 * np.pi * max(k[i], k[i + 1])
        f = (target - ph[i]) / (ph[i + 1] - ph[i])
        g = math.exp(math.log(mag[i]) + f * (math.log(mag[i + 1]) - math.log(mag[i])))
        (up if g < 1.0 else lo).append(g)
    if dt:  # the Nyquist frequency itself: L(-1) is real; a negative value is a -180 deg crossing
        HN = complex(np.asarray(L(-1.0)).ravel()[0])
        if HN.real < 0:
            (up if abs(HN) < 1.0 else lo).append(abs(HN))
    pms, wgc = [], []
    lm = np.log(mag)
    for i in np.flatnonzero(np.sign(lm[:-1]) != np.sign(lm[1:])):
        f = -lm[i] / (lm[i + 1] - lm[i])
        phc = ph[i] + f * (ph[i + 1] - ph[i])
        pms.append(math.degrees(abs(((phc + np.pi) + np.pi) % (2 * np.pi) - np.pi)))
        wgc.append(w[i] * (w[i + 1] / w[i]) ** f)
    cl = control.feedback(L, 1, sign=-1)
    poles = control.poles(cl)
    stable = bool(np.all(np.abs(poles) < 1.0 - 1e-9)) if dt else bool(np.all(poles.real < 0))
    j = int(np.argmin(pms)) if pms else -1
    return {"gm_up_db": float(-20 * math.log10(max(up))) if up else math.inf,
            "gm_low_db": float(20 * math.log10(min(lo))) if lo else math.inf,
            "pm_deg": float(pms[j]) if pms else math.inf,
            "w_gc_rad_s": float(wgc[j]) if pms else math.nan,
            "stable": stable}


def condition_from_schedule(name: str, model, t: float, V: float, Q: float, mach: float, thrust_N: float,
                            tau_act: float = 0.05, after_separation: bool | None = None) -> PitchCondition:
    """A ``PitchCondition`` at time t [s] from the onboard model's mass schedule and aerodynamic tables, with the
    flight state (airspeed V [m/s], Q [Pa], Mach, total thrust [N]) supplied by the caller (e.g. a simulation).
    CN_alpha is the table slope over its first alpha interval at that Mach number; x_cp the centre of pressure
    there; the thrust arm is the distance of the centre of mass ahead of the mean gimbal station; k_damp the
    model's pitch rate damping of that configuration (``OnboardModel.damp``; 0 if it has none).

    Arguments: name the condition's label; model the OnboardModel; t [s]; V [m/s]; Q [Pa]; mach; thrust_N [N];
    tau_act the actuator lag [s]; after_separation: None takes the aerodynamic configuration of the schedule at
    t, True the last one (after separation), False the first.
    """
    row, cfg = model.mass_at(t)
    if after_separation is not None:
        cfg = int(model.cfg[-1]) if after_separation else 0
    S, M, A, CN, XCP = model.aero[cfg]
    x = min(max(mach, M[0]), M[-1])
    cna = float(np.interp(x, M, CN[:, 1])) / A[1]
    xcp = float(np.interp(x, M, XCP[:, 1]))
    l_T = row[1] - float(np.mean(model.pos[:, 0]))
    kd = 0.0 if getattr(model, "damp", None) is None else float(model.damp[cfg, 1])
    return PitchCondition(name, t, V, Q, mach, row[0], row[5], thrust_N, l_T, S, cna, xcp, row[1], tau_act, kd)
