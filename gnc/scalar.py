"""Scalar helpers shared by the compiled flight-software blocks (one source instead of a copy per module)."""

from __future__ import annotations

import math

from numba import njit

# The compiled flight-software blocks (navigation, onboard model, air data, estimators, guidance, control and the
# frame that calls them; every file names its JIT from this) and these helpers: without numba's reference-counting
# runtime (_nrt=False) and with numpy's error model. Measured (perf, one Monte Carlo batch in one process, issue
# 16, tenth session): the atomic increfs and decrefs of the arrays and array views the blocks pass each other
# (q_BI[i], delta_out[i], the records' array fields, ...) were about 12 % of a worker's CPU. Without the runtime a
# block cannot allocate (the few that do, wrappers for tests and the Python path, keep ALLOC_JIT) and must not
# return an array (every block returns scalars or writes into arrays it was given). numpy's error model: a float
# division by zero gives inf/nan (caught by the executive's non-finite-command stop) instead of raising, so a
# division needs no check and branch; where no division by zero happens (every flight so far), the arithmetic is
# the same IEEE operations: results are bit-identical (1,000-run Monte Carlo and nominal ascent compared). As the
# 6DOF kernel (flightsim.kernel.KJIT). Not fastmath: reassociation would change results.
BLOCK_JIT = dict(cache=True, nogil=True, fastmath=False, error_model="numpy", _nrt=False)
# compiled functions that allocate (their arrays need the runtime)
ALLOC_JIT = dict(cache=True, nogil=True, fastmath=False)
JIT = dict(BLOCK_JIT)


@njit(**JIT)
def clip(x, lo, hi):
    """x held in [lo, hi]."""
    return lo if x < lo else (hi if x > hi else x)


@njit(**JIT)
def sign(x):
    """+1, -1 or 0 with the sign of x."""
    return 1.0 if x > 0 else (-1.0 if x < 0 else 0.0)


@njit(**JIT)
def lowpass_rate(x, u, dt, tau_s):
    """Band-limited derivative ``s/(tau s + 1)`` of the signal u: ``(rate, x_next)``, on the ZOH discretisation of
    ``1/(tau s + 1)`` (``a = exp(-dt/tau)``): x is the low-passed u of the frames before, ``rate = (1 - a)/dt (u -
    x)`` (a ramp is differentiated without gain error), then ``x <- a x + (1 - a) u``; tau = 0 gives the plain
    difference. dt the frame [s] (> 0), tau_s the time constant [s]."""
    a = math.exp(-dt / tau_s) if tau_s > 0 else 0.0
    return (1.0 - a) / dt * (u - x), a * x + (1.0 - a) * u


@njit(**JIT)
def rho_v(rho, q_hat):
    """``rho V`` [kg/(m^2 s)] with the airspeed ``V = sqrt(2 Q_hat / rho)`` from the onboard density rho [kg/m^3]
    and the estimated dynamic pressure q_hat [Pa]; 0 where rho is 0. The onboard model's rate damping is ``M_k =
    k_damp[k] rho V w_k`` (``OnboardModel.damp``): one source for the rate estimator's predicted acceleration
    (``gnc.navigation.filters.estimate``) and the pitch trim (``gnc.control.attitude.damping_trim_s``)."""
    return rho * math.sqrt(2.0 * q_hat / rho) if rho > 0.0 else 0.0
