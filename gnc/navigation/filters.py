"""Complementary filters of the atmospheric flight software (thesis section 3.4), designed in continuous time.

Each filter is designed as a continuous transfer function pair whose halves sum to one (``low + high = 1`` at all
frequencies), discretised once with python-control ``c2d`` (zero-order hold) at the flight-software frame, and run
with precomputed coefficients. ZOH discretisation is linear in the system, so the discrete halves also sum to one.
Every filter is offered as a pure function ``*_step(coeffs, state, inputs) -> (state, output)`` over batched
arrays (leading dimension N) and as a small stateful class whose ``step`` calls the pure function.

Chosen constants (the reasons are in the docstrings of the designs and in the README):

* angular rate, first order: ``tau_w = 0.4 s``;
* angle of attack, second order: ``omega_n = 2.0 rad/s``, ``zeta = 0.7``;
* acceleration direction, first order on the components of the unit vector of the velocity increments (not on
  its pitch and yaw angles, see ``direction_filter_step``): ``tau_a = 0.5 s``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit

from flightsim.errors import check_positive, check_range
from gnc.scalar import BLOCK_JIT, rho_v as _rho_v

JIT = dict(BLOCK_JIT)   # no reference counting, no division checks: gnc.scalar.BLOCK_JIT


# ----------------------------------------------------------------------------------------------------------------
# scalar compiled steps (one source: the estimator block and the batched functions below call these)
# ----------------------------------------------------------------------------------------------------------------
@njit(**JIT)
def rate_filter_s(a, b1, b2, x, w_diff, wdot_pred):
    """Rate complementary filter, one axis: ``x+ = a x + b1 w_diff + b2 wdot_pred`` (= the estimate)."""
    return a * x + b1 * w_diff + b2 * wdot_pred


@njit(**JIT)
def alpha_filter_s(c1, c2, d, a11, a12, a21, a22, b1, b2, x, alpha_in, alpha_att):
    """Angle-of-attack complementary filter: returns alpha_hat (output before the update) and updates x (2,).

    Arguments: c1, c2, d the output row C and feed-through D, a11, a12, a21, a22 the state matrix A and b1, b2
    the input column B of the ZOH model of L (AlphaFilterCoeffs); x (2,) the state, updated in place (state
    layout: the controllable canonical form of L, x[0] the derivative-like state, x[1] the other); alpha_in the
    aerodynamic estimate and alpha_att the attitude-based estimate [rad]. Discrete behaviour: the output comes
    before the update (strictly proper L, D = 0 for the plain form), and a ramp lags by ramp_lag_s (0.75 s at
    0.1 s, not the continuous 0.70 s).
    """
    dl = alpha_in - alpha_att
    x1, x2 = x[0], x[1]
    y = alpha_att + c1 * x1 + c2 * x2 + d * dl
    x[0] = a11 * x1 + a12 * x2 + b1 * dl
    x[1] = a21 * x1 + a22 * x2 + b2 * dl
    return y


@njit(**JIT)
def lowpass_s(a, b, y, u):
    """First-order low-pass ``y+ = a y + b u``."""
    return a * y + b * u


@njit(**JIT)
def direction_filter_s(a, b, u, dv):
    """Acceleration-direction filter (see ``direction_filter_step``): u (3,) low-passed unit vector of the
    increments dv (3,); held where |dv| = 0. Returns True if it updated.

    Arguments: a, b the low-pass coefficients (LowPassCoeffs: y+ = a y + b u); u (3,) the filtered direction,
    updated in place; dv (3,) the frame's sensed velocity increment [m/s] (NED).
    """
    n = math.sqrt(dv[0] * dv[0] + dv[1] * dv[1] + dv[2] * dv[2])
    if not n > 0:
        return False
    for k in range(3):
        u[k] = a * u[k] + b * (dv[k] / n)
    return True


@njit(**JIT)
def accel_cross_scale_s(a0, a1, a2, e0, e1, e2):
    """``(U_A x U_E, asin|U_A x U_E| / |U_A x U_E|)``: the error rotation of eq. 3.17-3.19 is their product.

    Arguments: a0, a1, a2 the components of the unit acceleration direction U_A and e0, e1, e2 those of the
    stored-profile direction U_E (same frame, NED).
    """
    c0 = a1 * e2 - a2 * e1
    c1 = a2 * e0 - a0 * e2
    c2 = a0 * e1 - a1 * e0
    sn = math.sqrt(c0 * c0 + c1 * c1 + c2 * c2)
    beta = math.asin(min(sn, 1.0))
    sc = beta / sn if sn > 1e-15 else 1.0
    return c0, c1, c2, sc


@njit(**JIT)
def accel_direction_error_s(a0, a1, a2, e0, e1, e2):
    """Rotation vector ``asin|U_A x U_E| unit(U_A x U_E)`` that turns U_A onto U_E (eq. 3.17-3.19).

    Arguments: a0, a1, a2 the unit vector U_A (the filtered acceleration direction) and e0, e1, e2 the unit
    vector U_E (the profile's), in the same frame; returns the rotation vector components [rad] in that frame.
    """
    c0, c1, c2, sc = accel_cross_scale_s(a0, a1, a2, e0, e1, e2)
    return c0 * sc, c1 * sc, c2 * sc

TAU_RATE_S = 0.4
ALPHA_OMEGA_N = 2.0
ALPHA_ZETA = 0.7
TAU_ACCEL_DIR_S = 0.5
FRAME_S = 0.1


# ----------------------------------------------------------------------------------------------------------------
# Continuous designs (python-control objects; used for design, tests and the README, never per frame)
# ----------------------------------------------------------------------------------------------------------------
def first_order_pair(tau_s: float):
    """Continuous complementary pair ``(L, H) = (1/(tau s + 1), tau s/(tau s + 1))``; tau in seconds.

    Arguments: tau_s the time constant [s] (> 0).
    """
    import control

    tau_s = check_positive("tau_s", tau_s)
    L = control.tf([1.0], [tau_s, 1.0])
    H = control.tf([tau_s, 0.0], [tau_s, 1.0])
    return L, H


def alpha_pair(omega_n: float = ALPHA_OMEGA_N, zeta: float = ALPHA_ZETA, form: str = "plain"):
    """Continuous complementary pair ``(L, H)`` of the angle-of-attack estimator, ``H = 1 - L``; omega_n [rad/s].

    form 'plain' (the issue's form, default): ``L = wn^2/(s^2 + 2 zeta wn s + wn^2)``,
    ``H = s (s + 2 zeta wn)/(...)``. L has unit DC gain (a constant bias of the aerodynamic estimate passes); H
    has one zero at s = 0 (a constant bias of the attitude-based estimate is rejected; a ramp bias r leaves
    ``2 zeta r/wn``). A ramp in the aerodynamic input alone lags by ``2 zeta/wn`` times its slope.
    form 'type2' (thesis Figure 3.6): ``L = (2 zeta wn s + wn^2)/(...)``, ``H = s^2/(...)``: H has a double zero
    at s = 0 (constant and ramp biases of the attitude input rejected), L tracks ramps without lag but peaks
    above one near wn (noise of the aerodynamic estimate is amplified there).
    """
    import control

    wn = check_positive("omega_n", omega_n)
    z = check_range("zeta", zeta, 0.0, 5.0, lo_open=True)
    den = [1.0, 2 * z * wn, wn * wn]
    if form == "plain":
        return control.tf([wn * wn], den), control.tf([1.0, 2 * z * wn, 0.0], den)
    if form == "type2":
        return control.tf([2 * z * wn, wn * wn], den), control.tf([1.0, 0.0, 0.0], den)
    from flightsim.errors import InputError
    raise InputError("form", form, "'plain' or 'type2'")


def _ss_arrays(sys):
    return (np.asarray(sys.A, float), np.asarray(sys.B, float), np.asarray(sys.C, float), np.asarray(sys.D, float))


def zoh(A, B, dt: float):
    """Zero-order-hold discretisation ``(Ad, Bd) = (e^{A dt}, int_0^dt e^{A s} ds B)`` of ``x' = A x + B u``.

    The matrix exponential of the augmented matrix ``[[A, B], [0, 0]] dt`` (scipy.linalg.expm), the same
    computation as python-control's ``c2d(method='zoh')`` (through scipy.signal.cont2discrete), without
    importing python-control: the flight software designs its filters at construction, and importing
    python-control took about 2 s of the first construction. ``tests/test_estimators_doc.py`` checks the
    coefficients equal to ``control.c2d``."""
    from scipy.linalg import expm
    A = np.atleast_2d(np.asarray(A, float))
    B = np.asarray(B, float).reshape(A.shape[0], -1)
    n, m = B.shape
    M = np.zeros((n + m, n + m))
    M[:n, :n], M[:n, n:] = A * dt, B * dt
    E = expm(M)
    return E[:n, :n], E[:n, n:]


def tf2ss_controllable(num, den):
    """State space ``(A, B, C, D)`` of a proper transfer function num/den (coefficients in descending powers of
    s) in the controllable canonical form python-control's ``ss(tf)`` returns: ``A = [[-a1, -a2, ...], [1, 0,
    ...], ...]``, ``B = e_1``, state x_1 the highest derivative."""
    den = np.asarray(den, float)
    num = np.asarray(num, float)
    num = num / den[0]
    den = den / den[0]
    n = den.size - 1
    nump = np.r_[np.zeros(n + 1 - num.size), num]
    A = np.zeros((n, n))
    A[0, :] = -den[1:]
    A[1:, :-1] = np.eye(n - 1)
    B = np.zeros((n, 1))
    B[0, 0] = 1.0
    D = nump[0]
    C = (nump[1:] - D * den[1:]).reshape(1, n)
    return A, B, C, np.array([[D]])


# ----------------------------------------------------------------------------------------------------------------
# First-order complementary filter (angular rate, Figure 3.5)
# ----------------------------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class RateFilterCoeffs:
    """Discrete coefficients of the angular-rate complementary filter (frame ``dt`` [s], ``tau`` [s]).

    Continuous filter: ``w_hat = 1/(tau s+1) w_diff + tau s/(tau s+1) * (1/s) wdot_pred``, i.e. the state space
    ``x' = (-x + w_diff)/tau + wdot_pred``, ``w_hat = x``. ZOH: ``x[k+1] = a x[k] + b1 w_diff[k] + b2 wdot[k]``.
    """

    tau: float
    dt: float
    a: float
    b1: float
    b2: float


def design_rate_filter(tau_s: float = TAU_RATE_S, dt: float = FRAME_S) -> RateFilterCoeffs:
    """Design and discretise (python-control ``c2d``, ZOH) the first-order rate estimator.

    tau = 0.4 s: attitude differencing is exact at low frequency but amplifies attitude noise by sqrt(2)/dt and
    lags half a frame; the integrated model acceleration (nozzle deflections, aerodynamic moment) is smooth and
    lag-free but drifts with any model bias (steady rate error ``tau * bias``). A corner 1/tau = 2.5 rad/s sits
    above the attitude-loop crossover (about 1 rad/s) so loop-frequency motion is carried by both halves, and
    keeps the rate error of a 0.01 rad/s^2 moment-model bias to 0.004 rad/s.

    Arguments: tau_s the time constant [s]; dt the frame [s]. The coefficients are the ZOH discretisation (zoh,
    equal to control.c2d bit for bit).
    """
    tau = check_positive("tau_s", tau_s)
    dt = check_positive("dt", dt)
    A, B = zoh([[-1.0 / tau]], [[1.0 / tau, 1.0]], dt)
    return RateFilterCoeffs(tau, dt, float(A[0, 0]), float(B[0, 0]), float(B[0, 1]))


def rate_filter_step(c: RateFilterCoeffs, x: np.ndarray, w_diff: np.ndarray, wdot_pred: np.ndarray):
    """One frame of the rate estimator; returns ``(x_next, w_hat)`` with ``w_hat`` the estimate *after* the update.

    x, w_diff [rad/s], wdot_pred [rad/s^2]: arrays of equal shape (e.g. (N,3) body axes). The output is the
    state after the frame's inputs, so the differenced rate of the frame just ended and the predicted angular
    acceleration over it are both used.

    Arguments: c the coefficients (design_rate_filter); x the state (= the previous estimate) [rad/s]; w_diff
    the attitude-differenced rate dphi/dt of the frame [rad/s]; wdot_pred the modelled angular acceleration
    [rad/s^2]. Discrete behaviour: the ZOH holds w_diff and wdot_pred over the frame, so the differenced rate
    (the mean over the frame, half a frame old) enters as the continuous filter's input held constant.
    """
    xn = np.vectorize(lambda u, v, w: rate_filter_s(c.a, c.b1, c.b2, float(u), float(v), float(w)),
                      otypes=[float])(x, w_diff, wdot_pred)
    return xn, xn


class RateEstimator:
    """Stateful form of :func:`rate_filter_step` for (N,3) body rates [rad/s].

    Arguments: tau_s the time constant [s]; dt the frame [s]. reset(x0) sets the (N,3) estimate; step(w_diff,
    wdot_pred) returns the updated (N,3) estimate [rad/s] (state layout: the estimate itself, body axes x, y,
    z).
    """

    def __init__(self, tau_s: float = TAU_RATE_S, dt: float = FRAME_S):
        self.coeffs = design_rate_filter(tau_s, dt)
        self.x = None

    def reset(self, x0: np.ndarray):
        self.x = np.array(x0, dtype=float)

    def step(self, w_diff, wdot_pred):
        self.x, y = rate_filter_step(self.coeffs, self.x, w_diff, wdot_pred)
        return y


# ----------------------------------------------------------------------------------------------------------------
# Second-order complementary filter (angle of attack, eq. 3.8-3.11, Figures 3.6-3.7)
# ----------------------------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class AlphaFilterCoeffs:
    """Discrete coefficients of the angle-of-attack complementary filter.

    State space of ``alpha_hat = L alpha_aero + H alpha_att`` (with ``H = 1 - L``): ``alpha_hat = alpha_att + e``
    where ``e = L (alpha_aero - alpha_att)``; the 2-state ZOH model of L is run on the difference, so
    ``x[k+1] = A x[k] + B d[k]``, ``e[k] = C x[k] + D d[k]`` with ``d = alpha_aero - alpha_att``.
    A, B, C, D are stored as floats (2x2, 2, 2, 1) for speed.

    Fields: omega_n [rad/s], zeta, dt [s], form ('plain' or 'type2') of the design; a11, a12, a21, a22 the
    discrete state matrix, b1, b2 the input column, c1, c2 the output row, d the feed-through of the ZOH model
    of L (controllable canonical form, the realization of control.ss(L)).
    """

    omega_n: float
    zeta: float
    dt: float
    form: str
    a11: float
    a12: float
    a21: float
    a22: float
    b1: float
    b2: float
    c1: float
    c2: float
    d: float


def design_alpha_filter(omega_n: float = ALPHA_OMEGA_N, zeta: float = ALPHA_ZETA,
                        dt: float = FRAME_S, form: str = "plain") -> AlphaFilterCoeffs:
    """Design and discretise (``c2d``, ZOH) the second-order angle-of-attack estimator.

    omega_n = 2 rad/s, zeta = 0.7. The attitude-based increments (``d alpha = d theta - d gamma`` with the
    Earth-relative flight-path angle from navigation) miss only the change of the wind angle; a wind-shear ramp of
    0.3 deg/s (60 m/s over 10 km climbed at 350 m/s) leaves ``2 zeta/wn * 0.3 = 0.2 deg`` of error, inside the
    0.5 deg budget. The aerodynamic estimate is corrupted above ~2 rad/s by gimbal activity (the thrust normal
    component is removed with the measured deflection but not its lag) and by accelerometer noise, which L rolls
    off at -40 dB/decade. zeta = 0.7 gives the flattest plain L without a resonant peak (|L| <= 1 within 0.1 %)
    so neither source is amplified. ``form`` as in :func:`alpha_pair`.

    Arguments: omega_n [rad/s], zeta, form as in alpha_pair; dt the frame [s]. The coefficients are the ZOH
    discretisation (zoh of tf2ss_controllable(L), equal to control.c2d(control.ss(L)) bit for bit); the discrete
    filter lags a ramp by ramp_lag_s = 0.750 s at dt = 0.1 s (continuous design: 2 zeta / omega_n = 0.700 s), so
    the 0.3 deg/s wind-shear ramp leaves 0.225 deg instead of 0.21 deg.
    """
    wn = check_positive("omega_n", omega_n)
    z = check_range("zeta", zeta, 0.0, 5.0, lo_open=True)
    den = [1.0, 2 * z * wn, wn * wn]
    if form == "plain":
        num = [wn * wn]
    elif form == "type2":
        num = [2 * z * wn, wn * wn]
    else:
        from flightsim.errors import InputError
        raise InputError("form", form, "'plain' or 'type2'")
    Ac, Bc, C, D = tf2ss_controllable(num, den)          # the realization of control.ss(alpha_pair(...)[0])
    A, B = zoh(Ac, Bc, check_positive("dt", dt))
    return AlphaFilterCoeffs(float(omega_n), float(zeta), float(dt), form, float(A[0, 0]), float(A[0, 1]),
                             float(A[1, 0]), float(A[1, 1]), float(B[0, 0]), float(B[1, 0]), float(C[0, 0]),
                             float(C[0, 1]), float(D[0, 0]))


def ramp_lag_s(c) -> float:
    """Steady-state lag [s] of the *discrete* filter behind a ramp in its low-passed input, from its coefficients.

    c: ``AlphaFilterCoeffs`` (the low-pass half L acting on ``alpha_aero - alpha_att``) or ``LowPassCoeffs``. For
    a discrete transfer function G(z) with G(1) = 1 a ramp of slope r per frame leaves the output -G'(1) r behind:
    ``dt C (I - A)^-2 B`` for the state-space alpha filter (output before the update), ``dt a / (1 - a)`` for the
    low-pass ``y[k] = a y[k-1] + b u[k]`` (output after it). At the 0.1 s frame this differs from the continuous
    design by about half a frame: the angle-of-attack filter (wn = 2 rad/s, zeta = 0.7) lags 0.7500 s against the
    continuous ``2 zeta / wn`` = 0.7000 s (the zero-order hold delays by dt/2); the acceleration-direction low-pass
    (tau = 0.5 s) lags ``dt / (e^{dt/tau} - 1)`` = 0.4517 s against the continuous tau = 0.5 s (its output includes
    the frame's input: half a frame early); the type2 form lags 0.0523 s where the continuous one has none.
    ``tests/test_estimators_doc.py`` checks these against a simulated ramp."""
    if isinstance(c, LowPassCoeffs):
        return float(c.dt * c.a / (1.0 - c.a))
    A = np.array([[c.a11, c.a12], [c.a21, c.a22]])
    B = np.array([c.b1, c.b2])
    C = np.array([c.c1, c.c2])
    M = np.linalg.inv(np.eye(2) - A)
    return float(c.dt * (C @ M @ M @ B))


def alpha_filter_init(c: AlphaFilterCoeffs, d0) -> np.ndarray:
    """State (N,2) at the DC steady state for a constant difference ``d0 = alpha_aero - alpha_att`` [rad].

    Arguments: c the coefficients (design_alpha_filter); d0 (N,) the constant difference [rad]. Returns (N,2)
    states in the layout of AlphaFilterCoeffs.
    """
    d0 = np.asarray(d0, float)
    # steady state x = (I - A)^-1 B d0
    det = (1 - c.a11) * (1 - c.a22) - c.a12 * c.a21
    x1 = ((1 - c.a22) * c.b1 + c.a12 * c.b2) / det
    x2 = (c.a21 * c.b1 + (1 - c.a11) * c.b2) / det
    return np.stack([x1 * d0, x2 * d0], axis=-1)


def alpha_filter_step(c: AlphaFilterCoeffs, x: np.ndarray, alpha_aero, alpha_att):
    """One frame: returns ``(x_next, alpha_hat)``; x (N,2), alpha_aero and alpha_att (N,) [rad].

    ``alpha_hat = alpha_att + C x + D (alpha_aero - alpha_att)`` evaluated before the state update (the output
    of the frame's inputs), then ``x <- A x + B (alpha_aero - alpha_att)``.

    Arguments: c the coefficients (design_alpha_filter); x (N,2) the states (layout of AlphaFilterCoeffs),
    updated in place.
    """
    xn = np.array(x, float).reshape(-1, 2)
    aa = np.broadcast_to(np.asarray(alpha_aero, float), xn.shape[:1])
    at = np.broadcast_to(np.asarray(alpha_att, float), xn.shape[:1])
    y = np.array([alpha_filter_s(c.c1, c.c2, c.d, c.a11, c.a12, c.a21, c.a22, c.b1, c.b2, xn[i], aa[i], at[i])
                  for i in range(xn.shape[0])])
    return xn.reshape(np.shape(x)), y.reshape(np.shape(alpha_aero))


class AlphaEstimator:
    """Stateful form of :func:`alpha_filter_step` (batched, (N,) angles in rad).

    Arguments: omega_n [rad/s], zeta, form as in alpha_pair; dt the frame [s]. reset(n, d0) starts n runs at the
    DC steady state of a difference d0 [rad]; step(alpha_aero, alpha_att) returns alpha_hat (N,) [rad]. The
    discrete ramp lag is ramp_lag_s(self.coeffs) (0.75 s at 0.1 s).
    """

    def __init__(self, omega_n: float = ALPHA_OMEGA_N, zeta: float = ALPHA_ZETA, dt: float = FRAME_S,
                 form: str = "plain"):
        self.coeffs = design_alpha_filter(omega_n, zeta, dt, form)
        self.x = None

    def reset(self, n: int, d0=0.0):
        self.x = alpha_filter_init(self.coeffs, np.broadcast_to(np.asarray(d0, float), (n,)))

    def step(self, alpha_aero, alpha_att):
        self.x, y = alpha_filter_step(self.coeffs, self.x, alpha_aero, alpha_att)
        return y


# ----------------------------------------------------------------------------------------------------------------
# First-order low-pass (acceleration-direction pitch and yaw angles, eq. 3.14)
# ----------------------------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class LowPassCoeffs:
    """ZOH discretisation of ``1/(tau s + 1)``: ``y[k] = a y[k-1] + b u[k]`` (output includes the frame's input).

    Fields: tau [s], dt the frame [s], a = exp(-dt/tau), b = 1 - a. A ramp lags by dt a/(1 - a) = 0.4517 s for
    tau = 0.5 s at 0.1 s (continuous: tau), because the output includes the frame's input (ramp_lag_s).
    """

    tau: float
    dt: float
    a: float
    b: float


def design_lowpass(tau_s: float = TAU_ACCEL_DIR_S, dt: float = FRAME_S) -> LowPassCoeffs:
    """First-order low-pass ``1/(tau s+1)`` discretised with ``c2d`` (ZOH); tau [s], dt [s].

    For the acceleration direction tau = 0.5 s: the velocity increments of one frame swing with every gimbal
    motion (thrust direction moves by the deflection weighted by the group's share of thrust); 0.5 s removes that
    activity above 2 rad/s while the lag it adds to the steering loop (crossover ~0.5 rad/s) costs under 15 deg of
    phase.

    Arguments: tau_s the time constant [s]; dt the frame [s].
    """
    tau = check_positive("tau_s", tau_s)
    Ac, Bc, C, _ = tf2ss_controllable([1.0], [tau, 1.0])    # the realization of control.ss(1/(tau s + 1))
    A, B = zoh(Ac, Bc, check_positive("dt", dt))
    return LowPassCoeffs(tau, float(dt), float(A[0, 0]), float(B[0, 0] * C[0, 0]))


def lowpass_step(c: LowPassCoeffs, y, u):
    """``y_next = a y + b u`` (same shapes, ``lowpass_s``); returns y_next.

    Arguments: c the coefficients (design_lowpass); y the previous output; u the input of the frame (same
    shapes).
    """
    return np.vectorize(lambda yy, uu: lowpass_s(c.a, c.b, float(yy), float(uu)), otypes=[float])(y, u)


class LowPass:
    """Stateful form of lowpass_step. Arguments: tau_s the time constant [s]; dt the frame [s]. reset(y0) sets the
    output; step(u) returns the new output (state layout: the output itself). A ramp lags by
    ramp_lag_s(self.coeffs)."""
    def __init__(self, tau_s: float = TAU_ACCEL_DIR_S, dt: float = FRAME_S):
        self.coeffs = design_lowpass(tau_s, dt)
        self.y = None

    def reset(self, y0):
        self.y = np.array(y0, dtype=float)

    def step(self, u):
        self.y = lowpass_step(self.coeffs, self.y, u)
        return self.y


def accel_direction_angles(dv_N: np.ndarray):
    """Pitch and yaw angles [rad] of velocity increments given in the local NED frame (eq. 3.12-3.13).

    dv_N (N,3): pitch = elevation above the local horizontal ``atan2(-dv_d, hypot(dv_n, dv_e))``,
    yaw = azimuth from north ``atan2(dv_e, dv_n)``.
    """
    n, e, d = dv_N[..., 0], dv_N[..., 1], dv_N[..., 2]
    return np.arctan2(-d, np.hypot(n, e)), np.arctan2(e, n)


def direction_filter_step(c: LowPassCoeffs, u_f: np.ndarray, dv_N: np.ndarray) -> np.ndarray:
    """One frame of the acceleration-direction filter: the first-order low-pass ``c`` applied per component to the
    unit vector of the sensed increment ``dv_N`` (N,3) (any frame; NED here); returns the new state u_f (N,3),
    not normalised (its direction is the estimate). Where ``|dv_N| = 0`` the state is held.

    Why the unit vector and not its pitch and yaw angles (the form of eq. 3.12-3.16): near the vertical (the end
    of the kick, and wherever the acceleration passes through the local vertical in the launch plane) the yaw
    angle of the increment is undefined: its sensitivity to a cross-range error is 1/|horizontal part|, which
    falls to a few cm/s per frame. IMU noise of 0.005 m/s per frame (or 0.01 m/s quantisation) then swings the
    raw yaw by tens of degrees and across +-180 deg, an angle filter averages the wraps into a direction far out of
    the launch plane, and the pitch-plane error of the steering law picks up several degrees of bias and noise
    (measured: yaw estimate std 30-55 deg at 25-50 s after lift-off). The components of the unit vector are
    smooth through the vertical and white noise on them stays white and small (0.005/|dv| ~ 0.2 deg per frame),
    so the same 0.5 s filter attenuates it as designed. For a direction that changes slowly against tau the two
    forms agree to second order in the change over tau.
    """
    u = np.array(u_f, float).reshape(-1, 3)
    d = np.ascontiguousarray(np.broadcast_to(np.asarray(dv_N, float).reshape(-1, 3), u.shape))
    for i in range(u.shape[0]):
        direction_filter_s(c.a, c.b, u[i], d[i])
    return u.reshape(np.shape(u_f))


def launch_plane_elevation(u_N: np.ndarray, azimuth_rad: float) -> np.ndarray:
    """Elevation [rad] of NED vectors (N,3) in the launch plane: ``atan2(-u_d, u_n cos az + u_e sin az)``, in
    (-pi, pi] (above pi/2 the vector leans uprange). The stored acceleration-direction profile uses this angle,
    so that ``unit_from_angles(p, az)`` recovers the in-plane direction on either side of the vertical.

    Arguments: u_N (...,3) vectors in local north-east-down; azimuth_rad the launch azimuth [rad] from north.
    """
    return np.arctan2(-u_N[..., 2], u_N[..., 0] * math.cos(azimuth_rad) + u_N[..., 1] * math.sin(azimuth_rad))


def unit_from_angles(pitch, yaw) -> np.ndarray:
    """Unit vector in NED from elevation ``pitch`` and azimuth ``yaw`` [rad] (eq. 3.15-3.16)."""
    cp = np.cos(pitch)
    return np.stack([cp * np.cos(yaw), cp * np.sin(yaw), -np.sin(pitch)], axis=-1)


def accel_direction_error(U_A: np.ndarray, U_E: np.ndarray):
    """Error between estimated U_A and desired U_E acceleration directions (eq. 3.17-3.19).

    Returns ``(beta_A, e_vec)``: ``beta_A = asin|U_A x U_E|`` [rad] and the rotation vector
    ``beta_A * unit(U_A x U_E)`` (same frame as the inputs) that turns U_A onto U_E.
    """
    A = np.asarray(U_A, float)
    E = np.asarray(U_E, float)
    sh = np.broadcast_shapes(A.shape, E.shape)
    A2 = np.broadcast_to(A, sh).reshape(-1, 3)
    E2 = np.broadcast_to(E, sh).reshape(-1, 3)
    e = np.array([accel_direction_error_s(*A2[i], *E2[i]) for i in range(A2.shape[0])]).reshape(sh)
    return np.linalg.norm(e, axis=-1), e


def differencing_noise_gain(dt: float = FRAME_S) -> float:
    """Standard deviation of plain attitude differencing ``(theta[k]-theta[k-1])/dt`` per unit attitude noise."""
    return math.sqrt(2.0) / dt


# ----------------------------------------------------------------------------------------------------------------
# the estimator block (compiled; called by the flight-software frame)
# ----------------------------------------------------------------------------------------------------------------
EST_PARAMS = np.dtype([
    ("r_a", "f8"), ("r_b1", "f8"), ("r_b2", "f8"),                                   # rate filter
    ("a11", "f8"), ("a12", "f8"), ("a21", "f8"), ("a22", "f8"), ("ab1", "f8"), ("ab2", "f8"),
    ("ac1", "f8"), ("ac2", "f8"), ("ad", "f8"),                                      # angle-of-attack filter
    ("d_a", "f8"), ("d_b", "f8"),                                                    # acceleration direction
    ("w_a", "f8"), ("w_b", "f8"),                                                    # wind low-pass
    ("caz", "f8"), ("saz", "f8"), ("az", "f8")], align=True)
"""Discrete coefficients of the estimators (designs above) and the launch azimuth."""

EST_STATE = np.dtype([("x_rate", "f8", (3,)), ("x_alpha", "f8", (2,)), ("u_dir", "f8", (3,)), ("dir_init", "b1"),
                      ("wind", "f8", (3,))], align=True)
"""Estimator states: rate filter (body), angle-of-attack filter, acceleration direction (NED, not unit), wind."""


def estimator_params(c_rate, c_alpha, c_dir, c_wind, azimuth_rad: float) -> np.ndarray:
    """(1,) EST_PARAMS record from the filter designs.

    Arguments: c_rate (RateFilterCoeffs), c_alpha (AlphaFilterCoeffs), c_dir (LowPassCoeffs of the acceleration
    direction), c_wind (LowPassCoeffs of the wind estimate), azimuth_rad the launch azimuth [rad].
    """
    p = np.zeros(1, EST_PARAMS)
    vals = dict(r_a=c_rate.a, r_b1=c_rate.b1, r_b2=c_rate.b2, a11=c_alpha.a11, a12=c_alpha.a12, a21=c_alpha.a21,
                a22=c_alpha.a22, ab1=c_alpha.b1, ab2=c_alpha.b2, ac1=c_alpha.c1, ac2=c_alpha.c2, ad=c_alpha.d,
                d_a=c_dir.a, d_b=c_dir.b, w_a=c_wind.a, w_b=c_wind.b, caz=math.cos(azimuth_rad),
                saz=math.sin(azimuth_rad), az=azimuth_rad)
    for k, v in vals.items():
        p[k] = v
    return p


@njit(**JIT)
def estimate(p, s, first, dt, accel_ref, pe, nav, onb, air, xcp, est):
    """Estimator block: angle of attack (second-order complementary), wind (low-pass), dynamic pressure, body
    rate (complementary on attitude differences and the predicted angular acceleration of the modelled thrust
    and the estimated aerodynamic force at the centre of pressure ``xcp`` [m]), acceleration direction (low-pass
    of the unit vector of the increments) and, with ``accel_ref`` set, its pitch error towards the stored
    profile's elevation ``pe`` [rad]. Fills est (``gnc.fsw.messages.EST``).

    Block arguments: p the (1,) EST_PARAMS record (estimator_params); s this run's EST_STATE record (x_alpha
    (2,) alpha-filter state, wind (3,) NED [m/s], x_rate (3,) body rate estimate [rad/s], u_dir (3,) filtered
    unit acceleration direction NED, dir_init), updated in place; first True in the first frame (no differences
    yet); dt the frame [s]; accel_ref: the stored profile is flown (compute e_acc); pe the profile elevation
    [rad]; nav (gnc.fsw.messages.NAV), onb (ONBOARD: mass, cg, inertia, thrust moment, density) and air (AIR:
    alpha_in, alpha_att, wind_raw, F_aero) the messages of the earlier blocks; xcp the centre of pressure x [m];
    est the message it fills. Discrete behaviour: each filter is its ZOH discretisation at dt (ramp lags:
    ramp_lag_s).
    """
    est.alpha_hat = alpha_filter_s(p.ac1, p.ac2, p.ad, p.a11, p.a12, p.a21, p.a22, p.ab1, p.ab2, s.x_alpha,
                                   air.alpha_in, air.alpha_att)
    for k in range(3):
        s.wind[k] = lowpass_s(p.w_a, p.w_b, s.wind[k], air.wind_raw[k])
    r0 = nav.v_N[0] - s.wind[0]
    r1 = nav.v_N[1] - s.wind[1]
    r2 = nav.v_N[2] - s.wind[2]
    q_hat = 0.5 * onb.rho * (r0 * r0 + r1 * r1 + r2 * r2)
    est.q_hat = q_hat
    F = air.F_aero
    cgx, cgy, cgz = onb.cg[0], onb.cg[1], onb.cg[2]
    Max = -cgy * F[2] + cgz * F[1]
    May = -cgz * F[0] - (xcp - cgx) * F[2]
    Maz = (xcp - cgx) * F[1] + cgy * F[0]
    est.M_aero[0], est.M_aero[1], est.M_aero[2] = Max, May, Maz
    if first:
        wd0 = wd1 = wd2 = 0.0
        wp0 = wp1 = wp2 = 0.0
    else:
        wd0, wd1, wd2 = nav.dphi_B[0] / dt, nav.dphi_B[1] / dt, nav.dphi_B[2] / dt
        # the rate damping of the onboard aerodynamic model (Clp, Cmq, Cnr) at the estimated rate: a pure moment,
        # which the sensed force does not show (on the A.L.S. pitch axis 0.6-2.5e6 N m at 20-60 s; left out, the
        # estimate ran tau x its acceleration, 0.025-0.05 deg/s, below the true rate)
        rv = _rho_v(onb.rho, q_hat)
        wp0 = (onb.M_thr[0] + Max + onb.k_damp[0] * rv * s.x_rate[0]) / onb.J[0]
        wp1 = (onb.M_thr[1] + May + onb.k_damp[1] * rv * s.x_rate[1]) / onb.J[1]
        wp2 = (onb.M_thr[2] + Maz + onb.k_damp[2] * rv * s.x_rate[2]) / onb.J[2]
    s.x_rate[0] = rate_filter_s(p.r_a, p.r_b1, p.r_b2, s.x_rate[0], wd0, wp0)
    s.x_rate[1] = rate_filter_s(p.r_a, p.r_b1, p.r_b2, s.x_rate[1], wd1, wp1)
    s.x_rate[2] = rate_filter_s(p.r_a, p.r_b1, p.r_b2, s.x_rate[2], wd2, wp2)
    for k in range(3):
        est.w_hat[k] = s.x_rate[k]
        est.wind[k] = s.wind[k]
    # acceleration direction: low-pass of the unit vector of the increment (NED), direction_filter_step
    dN = nav.dv_N
    if not first:
        if not s.dir_init:
            dvn = math.sqrt(dN[0] * dN[0] + dN[1] * dN[1] + dN[2] * dN[2])
            dvs = dvn if dvn > 0 else 1.0
            for k in range(3):
                s.u_dir[k] = dN[k] / dvs
            s.dir_init = True
        else:
            direction_filter_s(p.d_a, p.d_b, s.u_dir, dN)
    u = s.u_dir
    est.acc_valid = s.dir_init
    for k in range(3):
        est.u_acc_N[k] = u[k]
    est.acc_pitch = math.atan2(-u[2], u[0] * p.caz + u[1] * p.saz) if s.dir_init else 0.5 * math.pi
    e_acc = 0.0
    if accel_ref:
        un_ = math.sqrt(u[0] * u[0] + u[1] * u[1] + u[2] * u[2]) if s.dir_init else 0.0
        if un_ > 0:
            UA0, UA1, UA2 = u[0] / un_, u[1] / un_, u[2] / un_
        else:
            cp_ = math.cos(0.5 * math.pi)
            UA0, UA1, UA2 = cp_ * math.cos(p.az), cp_ * math.sin(p.az), -1.0
        ce_ = math.cos(pe)
        UE0, UE1, UE2 = ce_ * math.cos(p.az), ce_ * math.sin(p.az), -math.sin(pe)
        c0, c1, c2, sc = accel_cross_scale_s(UA0, UA1, UA2, UE0, UE1, UE2)
        C = nav.C_BN
        e_acc = C[1, 0] * c0 * sc + C[1, 1] * c1 * sc + C[1, 2] * c2 * sc
    est.e_acc = e_acc
    vN = nav.v_N
    est.gamma = math.atan2(-vN[2], vN[0] * p.caz + vN[1] * p.saz)
    est.theta_T = nav.theta - onb.eps_T
