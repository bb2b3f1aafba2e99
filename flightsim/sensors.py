"""Truth-side sensor models implementing ``flightsim.fsw.Sensors`` (the flight software sees only their output).

``IMUSensors`` models a stable-platform IMU (thesis 3.4.1): attitude ``q_BI`` from the platform gimbals and
integrating accelerometers on the platform giving sensed velocity increments in ECI (gravity excluded), plus gyro
angle increments and the actuator position transducers. Every error is optional and off by default:

* attitude: constant misalignment (rotation vector, rad, per axis, drawn once per run with std
  ``att_bias_rad``) and white noise per frame (``att_noise_rad``), applied as a small body-axis rotation;
* velocity increments: accelerometer bias [m/s^2] times the frame (drawn once per run, ``accel_bias_m_s2``),
  white noise per frame [m/s] (``dv_noise_m_s``) and pulse quantisation (``dv_quantum_m_s``); the quantiser keeps
  its remainder so that the summed increments never drift (as a real pulse counter does);
* gyro increments: bias [rad/s] times the frame and white noise [rad];
* nozzle deflection: white noise [rad] (``delta_noise_rad``).

Each run draws from its own ``numpy.random.Generator`` spawned from one ``SeedSequence`` (so any run of a batch is
reproducible alone); noise is drawn in blocks of frames to keep the per-frame cost small.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit

from .errors import check_range
from .frames import quat_multiply
from .fsw import FrameTruth, Measurements

_BLOCK = 256
_COLS = 3 + 3 + 3  # attitude noise, dv noise, gyro noise (per frame)


@dataclass(frozen=True)
class IMUErrors:
    """One-sigma error levels (SI; module docstring). All zero: an ideal IMU (but still quantised if asked)."""

    att_bias_rad: float = 0.0
    att_noise_rad: float = 0.0
    accel_bias_m_s2: float = 0.0
    dv_noise_m_s: float = 0.0
    dv_quantum_m_s: float = 0.0
    gyro_bias_rad_s: float = 0.0
    gyro_noise_rad: float = 0.0
    delta_noise_rad: float = 0.0

    def __post_init__(self):
        for name in self.__dataclass_fields__:
            check_range(f"imu_errors.{name}", getattr(self, name), 0.0, 1.0)


def _quat_small_rotation(q: np.ndarray, phi_B: np.ndarray) -> np.ndarray:
    """q_B'I of a body B' rotated from B by the rotation vector phi_B [rad] (body axes): q_B'B * q_BI."""
    ang = np.linalg.norm(phi_B, axis=-1)
    half = 0.5 * ang
    s = np.where(ang > 1e-15, np.sin(half) / np.where(ang > 1e-15, ang, 1.0), 0.5)
    dq = np.concatenate([np.cos(half)[:, None], phi_B * s[:, None]], axis=1)
    out = quat_multiply(dq, q)
    return out / np.linalg.norm(out, axis=1, keepdims=True)


def quantize_with_carry(x: np.ndarray, carry: np.ndarray, quantum: float):
    """Pulse quantisation of increments with remainder carry: returns ``(counted, new_carry)``.

    ``counted = quantum * round((x + carry)/quantum)``; ``new_carry = x + carry - counted``, so the running sum
    of ``counted`` equals the running sum of ``x`` to within half a quantum at every frame.
    """
    tot = x + carry
    out = quantum * np.round(tot / quantum)
    return out, tot - out


class IMUSensors:
    """IMU and actuator position sensors with optional errors (``IMUErrors``); ``flightsim.fsw.Sensors``."""

    def __init__(self, errors: IMUErrors | None = None):
        self.err = errors or IMUErrors()
        self.n = 0

    def reset(self, n: int, seed: int | np.random.SeedSequence | None = None) -> None:
        ss = seed if isinstance(seed, np.random.SeedSequence) else np.random.SeedSequence(seed)
        self.rngs = [np.random.default_rng(s) for s in ss.spawn(n)]
        self.n = n
        e = self.err
        # constant errors drawn once per run
        draws = np.array([g.standard_normal(9) for g in self.rngs]).reshape(n, 9)
        self.att_bias = draws[:, 0:3] * e.att_bias_rad
        self.accel_bias = draws[:, 3:6] * e.accel_bias_m_s2
        self.gyro_bias = draws[:, 6:9] * e.gyro_bias_rad_s
        self.carry = np.zeros((n, 3))
        self._block = None
        self._j = _BLOCK
        self._noisy = any(getattr(e, k) > 0 for k in ("att_noise_rad", "dv_noise_m_s", "gyro_noise_rad"))
        self._has_att = e.att_bias_rad > 0 or e.att_noise_rad > 0

    def _noise(self) -> np.ndarray:
        if self._j >= _BLOCK:
            self._block = np.stack([g.standard_normal((_BLOCK, _COLS)) for g in self.rngs])  # (n, B, cols)
            self._j = 0
        out = self._block[:, self._j]
        self._j += 1
        return out

    def measure(self, truth: FrameTruth) -> Measurements:
        e = self.err
        dt = truth.dt_frame
        q = truth.q_BI
        dv = truth.dv_sensed_I
        dth = truth.dtheta_B
        if self._noisy:
            w = self._noise()
            att_err = self.att_bias + w[:, 0:3] * e.att_noise_rad
            dv = dv + self.accel_bias * dt + w[:, 3:6] * e.dv_noise_m_s
            dth = dth + self.gyro_bias * dt + w[:, 6:9] * e.gyro_noise_rad
        else:
            att_err = self.att_bias
            dv = dv + self.accel_bias * dt
            dth = dth + self.gyro_bias * dt
        if self._has_att:
            q = _quat_small_rotation(q, att_err)
        else:
            q = q.copy()
        if e.dv_quantum_m_s > 0:
            dv, self.carry = quantize_with_carry(dv, self.carry, e.dv_quantum_m_s)
        delta = truth.delta_actual
        if e.delta_noise_rad > 0:
            delta = delta + np.stack([g.standard_normal(delta.shape[1:]) for g in self.rngs]) * e.delta_noise_rad
        else:
            delta = delta.copy()
        return Measurements(truth.t, dt, q, dv.copy(), dth.copy(), delta, truth.engine_on.copy())


# ------------------------------------------------------------------------------------------------------------
# Stable-platform IMU with per-run errors acting where a real one's do (the Monte Carlo's sensor model)
# ------------------------------------------------------------------------------------------------------------
@njit(cache=True)
def _platform_frame(q, dv, dth, t, dt, mis, gb, walk, ab, sf, gsf, gmis, gbb, q_out, dv_out, dth_out):
    """One frame of ``PlatformIMU`` for N runs (see its docstring for the error model)."""
    n = q.shape[0]
    for i in range(n):
        # platform misalignment relative to ECI (inertial axes): initial + gyro drift + angle random walk
        t0 = mis[i, 0] + gb[i, 0] * t + walk[i, 0]
        t1 = mis[i, 1] + gb[i, 1] * t + walk[i, 1]
        t2 = mis[i, 2] + gb[i, 2] * t + walk[i, 2]
        # velocity increment resolved on the tilted platform, C_PI = I - [theta x]: dv_P = dv - theta x dv,
        # then the accelerometer scale factor and bias (platform axes)
        v0, v1, v2 = dv[i, 0], dv[i, 1], dv[i, 2]
        p0 = v0 - (t1 * v2 - t2 * v1)
        p1 = v1 - (t2 * v0 - t0 * v2)
        p2 = v2 - (t0 * v1 - t1 * v0)
        dv_out[i, 0] = p0 * (1.0 + sf[i, 0]) + ab[i, 0] * dt
        dv_out[i, 1] = p1 * (1.0 + sf[i, 1]) + ab[i, 1] * dt
        dv_out[i, 2] = p2 * (1.0 + sf[i, 2]) + ab[i, 2] * dt
        # attitude read against the platform: q_BP = q_BI * q_IP, q_IP the inverse of the small rotation theta
        a = math.sqrt(t0 * t0 + t1 * t1 + t2 * t2)
        s = math.sin(0.5 * a) / a if a > 1e-15 else 0.5
        w, x, y, z = math.cos(0.5 * a), -t0 * s, -t1 * s, -t2 * s
        a0, a1, a2, a3 = q[i, 0], q[i, 1], q[i, 2], q[i, 3]
        r0 = a0 * w - (a1 * x + a2 * y + a3 * z)
        r1 = a0 * x + w * a1 - (a2 * z - a3 * y)       # the library's product: p0 qv + q0 pv - pv x qv
        r2 = a0 * y + w * a2 - (a3 * x - a1 * z)
        r3 = a0 * z + w * a3 - (a1 * y - a2 * x)
        nn = math.sqrt(r0 * r0 + r1 * r1 + r2 * r2 + r3 * r3)
        q_out[i, 0], q_out[i, 1], q_out[i, 2], q_out[i, 3] = r0 / nn, r1 / nn, r2 / nn, r3 / nn
        # body rate gyros: axis misalignment (body axes), scale factor, bias
        g0, g1, g2 = dth[i, 0], dth[i, 1], dth[i, 2]
        m0, m1, m2 = gmis[i, 0], gmis[i, 1], gmis[i, 2]
        e0 = g0 - (m1 * g2 - m2 * g1)
        e1 = g1 - (m2 * g0 - m0 * g2)
        e2 = g2 - (m0 * g1 - m1 * g0)
        dth_out[i, 0] = e0 * (1.0 + gsf[i, 0]) + gbb[i, 0] * dt
        dth_out[i, 1] = e1 * (1.0 + gsf[i, 1]) + gbb[i, 1] * dt
        dth_out[i, 2] = e2 * (1.0 + gsf[i, 2]) + gbb[i, 2] * dt


class PlatformIMU:
    """Stable-platform IMU with per-run constant errors and per-run noise generators (``flightsim.fsw.Sensors``).

    The errors act where a real inertial platform's do:

    * the platform is misaligned from ECI by the small rotation ``theta(t) = misalign + gyro_bias * t + ARW walk``
      (inertial axes: the platform drifts at the gyro bias rate); both outputs are read against the tilted
      platform, so the attitude is ``q_BP = q_BI * q_IP`` and each velocity increment is resolved in platform
      axes, ``dv_P = dv_I - theta x dv_I`` (a misalignment of 20 arcsec over 9.5 km/s of sensed velocity is
      0.9 m/s of navigation error);
    * accelerometers (platform axes): ``dv_meas = (1 + accel_sf) * dv_P + accel_bias * dt`` + velocity random walk
      + optional pulse quantisation with remainder carry (``quantize_with_carry``);
    * body rate gyros (the angle increments ``dtheta_B``): axis misalignment ``gyro_misalign`` (small rotation,
      body axes), scale factor ``gyro_sf``, bias ``gyro_bias`` (the same instruments' drift).

    accel_bias (N,3) [m/s^2], accel_sf (N,3) [1], misalign (N,3) [rad], gyro_bias (N,3) [rad/s], vrw
    [m/s/sqrt(s)], arw [rad/sqrt(s)], seeds (N,) ints (run i's noise comes from ``default_rng(seeds[i])`` only,
    so it does not depend on the other runs of its batch), dv_quantum [m/s] (0: none), gyro_sf (N,3) [1] and
    gyro_misalign (N,3) [rad] (default zero).
    """

    def __init__(self, accel_bias, accel_sf, misalign, gyro_bias, vrw: float, arw: float, seeds,
                 dv_quantum: float = 0.0, gyro_sf=None, gyro_misalign=None):
        from .errors import InputError
        self.seeds = [int(s) for s in seeds]
        self.n = len(self.seeds)

        def arr(name, a):
            a = np.zeros((self.n, 3)) if a is None else np.ascontiguousarray(np.asarray(a, float))
            if a.shape != (self.n, 3) or not np.all(np.isfinite(a)):
                raise InputError(f"imu.{name}", f"shape {a.shape}", f"finite ({self.n}, 3)")
            return a
        self.ab, self.sf, self.mis, self.gb = (arr(k, a) for k, a in (("accel_bias", accel_bias), ("accel_sf", accel_sf),
                                                                      ("misalign", misalign), ("gyro_bias", gyro_bias)))
        self.gsf, self.gmis = arr("gyro_sf", gyro_sf), arr("gyro_misalign", gyro_misalign)
        self.vrw, self.arw = float(vrw), float(arw)
        for k, v in (("velocity_random_walk", self.vrw), ("angle_random_walk", self.arw)):
            if not (v >= 0.0 and math.isfinite(v)):
                raise InputError(f"sensors.imu.{k}", v, ">= 0")
        self.quantum = float(dv_quantum)
        if not (self.quantum >= 0.0 and math.isfinite(self.quantum)):
            raise InputError("sensors.imu.velocity_quantum", self.quantum, "a pulse weight >= 0 m/s")

    def reset(self, n: int, seed=None) -> None:
        if n != self.n:
            raise ValueError(f"PlatformIMU built for {self.n} runs, reset for {n}")
        self.rngs = [np.random.default_rng(s) for s in self.seeds]
        self._j = _BLOCK
        self.walk = np.zeros((n, 3))
        self.carry = np.zeros((n, 3))
        self._noisy = self.vrw > 0 or self.arw > 0
        self._noblk = np.zeros((n, 1, 6))
        self._blk = self._noblk

    def refill(self) -> None:
        """Draw the next block of per-frame noise (``_BLOCK`` frames x 6 per run, each run from its own
        generator) when the current one is used up."""
        if self._j >= _BLOCK:
            blk = np.empty((self.n, _BLOCK, 6))
            for j, g in enumerate(self.rngs):     # drawn into the block's rows: the same numbers, no stacking
                g.standard_normal(out=blk[j])
            self._blk = blk
            self._j = 0

    def compiled_form(self) -> tuple:
        """The arrays of ``platform_measure`` (for a compiled executive; state arrays are updated in place):
        (mis, gb, walk, ab, sf, gsf, gmis, carry, (vrw, arw, quantum, noisy))."""
        return (self.mis, self.gb, self.walk, self.ab, self.sf, self.gsf, self.gmis, self.carry,
                np.array([self.vrw, self.arw, self.quantum, 1.0 if self._noisy else 0.0]))

    def measure(self, truth: FrameTruth) -> Measurements:
        dt = truth.dt_frame
        n = self.n
        q = np.empty((n, 4))
        dv = np.empty((n, 3))
        dth = np.empty((n, 3))
        if self._noisy:
            self.refill()
            j = self._j
            self._j += 1
        else:
            j = 0
        blk = self._blk if self._noisy else self._noblk
        platform_measure(np.ascontiguousarray(truth.q_BI), np.ascontiguousarray(truth.dv_sensed_I),
                         np.ascontiguousarray(truth.dtheta_B), float(truth.t), float(dt), *self.compiled_form(),
                         blk, j, q, dv, dth)
        return Measurements(truth.t, dt, q, dv, dth, truth.delta_actual.copy(), truth.engine_on.copy())


@njit(cache=True, nogil=True)
def platform_measure(q, dv, dth, t, dt, mis, gb, walk, ab, sf, gsf, gmis, carry, par, blk, j, q_out, dv_out,
                     dth_out):
    """One frame of ``PlatformIMU`` for N runs: the random walks from noise row j of blk (N, B, 6) (par[3] set:
    velocity noise vrw sqrt(dt), angle walk arw sqrt(dt)), the platform errors (``_platform_frame``), the
    velocity noise added, and the optional pulse quantisation with remainder carry (par[2] > 0; the same rule as
    ``quantize_with_carry``). par = (vrw, arw, quantum, noisy); walk and carry are updated in place."""
    n = q.shape[0]
    noisy = par[3] != 0.0
    if noisy:
        ca = par[1] * math.sqrt(dt)
        for i in range(n):
            for c in range(3):
                walk[i, c] += blk[i, j, 3 + c] * ca
    _platform_frame(q, dv, dth, t, dt, mis, gb, walk, ab, sf, gsf, gmis, gb, q_out, dv_out, dth_out)
    if noisy:
        cv = par[0] * math.sqrt(dt)
        for i in range(n):
            for c in range(3):
                dv_out[i, c] += blk[i, j, c] * cv
    quantum = par[2]
    if quantum > 0.0:
        for i in range(n):
            for c in range(3):
                tot = dv_out[i, c] + carry[i, c]
                out = quantum * np.rint(tot / quantum)
                carry[i, c] = tot - out
                dv_out[i, c] = out
