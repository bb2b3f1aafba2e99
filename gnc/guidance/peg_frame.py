"""PEG inside a fixed-rate, batched flight-software frame.

The flight software runs every ``dt_frame`` seconds (0.1 s for the A.L.S.); PEG's predictor-corrector runs at a
divider of it (``frames_per_update``, 10 = 1 Hz). :class:`PegFrameDriver` does the bookkeeping a frame loop
needs, with integer frame counters per run (no floating-point rate drift):

* each run is updated on its own schedule counted from its first active frame (runs enter PEG at different
  times, e.g. when their dynamic pressure falls below a threshold); the first active frame is a cold start;
* the IMU's sensed velocity increments of each frame are accumulated between updates and handed to PEG;
* in the terminal phase (steering frozen) PEG is updated every frame, which refines the cut-off time;
* between updates the thrust direction comes from the stored linear-tangent law, taken at mid-frame because
  the command is held over the frame;
* ``cutoff_now`` is latched True from the frame in which the cut-off falls (``t_cutoff <= t + dt_frame``); the
  executive should shut the engines down at ``t_cutoff`` inside that frame when it can (at several g, 0.1 s of
  late cut-off is metres per second of over-speed).

PEG commands a thrust direction only (two degrees of freedom); roll is not PEG's: the attitude block commands it
explicitly (``gnc.control.attitude.attitude_errors_s``: the body y axis held horizontal about the commanded
thrust axis), and the per-engine gimbals hold it by differential deflection (``allocate_s``).

Units SI, vectors inertial (ECI).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from flightsim.errors import InputError, check_positive, check_range
from gnc.guidance import peg_kernel as _k
from gnc.guidance.peg import PEG

__all__ = ["FrameSteering", "PegFrameDriver"]


@dataclass(frozen=True)
class FrameSteering:
    """Per-frame guidance output (leading dimension N).

    u_I (N,3) unit thrust direction to hold over this frame (inertial); cutoff_now (N,) bool, latched: the
    engines are to be cut in this frame at t_cutoff; t_cutoff (N,) [s] absolute predicted cut-off time; t_go (N,)
    [s]; status (N,) int8 PegStatus codes; updated (N,) bool, a PEG update ran for the row in this frame.
    ``PegFrameDriver.peg.output()`` gives the full PegOutput of the latest updates.
    """

    u_I: np.ndarray
    cutoff_now: np.ndarray
    t_cutoff: np.ndarray
    t_go: np.ndarray
    status: np.ndarray
    updated: np.ndarray


class PegFrameDriver:
    """Run a :class:`PEG` at ``frames_per_update`` x ``dt_frame`` inside a frame loop (see the module text).

    hold: 'mid' (default) returns the steering law at mid-frame, t + dt_frame/2, because the command is held
    over the frame: evaluating it at the frame start lags the turning law by half a frame, which in the frozen
    terminal phase (no guidance correction) costs a * omega * dt/2 * t_freeze of velocity, up to about 0.6 m/s
    on a fast-turning insertion; 'start' evaluates it at t.

    Arguments: peg the PEG instance (its targets and burn phases); frames_per_update PEG cycles every this many
    frames; dt_frame the frame [s]; hold 'mid' or 'start'.
    """

    def __init__(self, peg: PEG, frames_per_update: int = 10, dt_frame: float = 0.1, hold: str = "mid"):
        if not isinstance(peg, PEG):
            raise InputError("peg", peg, "a gnc.guidance.peg.PEG")
        self.peg = peg
        self.frames_per_update = int(check_range("frames_per_update", frames_per_update, 1, 10_000))
        self.dt_frame = check_positive("dt_frame", dt_frame)
        if hold not in ("mid", "start"):
            raise InputError("hold", hold, "'mid' or 'start'")
        self.hold = hold
        self._t_hold = 0.5 * self.dt_frame if hold == "mid" else 0.0
        self.reset(1)

    def reset(self, n: int = 1, t0: float = 0.0, **peg_reset) -> None:
        """Forget everything for n runs; ``peg_reset`` goes to ``PEG.reset`` (target=, phases=)."""
        self.peg.reset(n, t0, **peg_reset)
        self.n = self.peg.n
        self._count = np.full(self.n, -1, dtype=np.int64)     # frames since activation (-1: never active)
        self._dv_acc = np.zeros((self.n, 3))
        self._cut = np.zeros(self.n, dtype=bool)
        self._updated = np.zeros(self.n, dtype=bool)

    def step(self, t: float, r_I, v_I, mass, active=None, dv_sensed_I=None, a_sensed=None) -> FrameSteering:
        """One flight-software frame at time t [s].

        r_I, v_I (N,3) navigated state [m, m/s]; mass (N,) [kg]; active (N,) bool, runs flying on PEG in this
        frame (default all); dv_sensed_I (N,3) the IMU's sensed velocity increment over the last frame [m/s]
        (optional, see ``PEG.update``); a_sensed (N,) sensed thrust acceleration [m/s^2] (optional).
        Rows with non-finite inputs are not updated (status FAILED, last steering law kept).
        """
        n = self.n
        peg = self.peg
        r, v, m, act, asens, dvs, use_dvs = peg._inputs(r_I, v_I, mass, active, a_sensed, dv_sensed_I)
        u = np.empty((n, 3))
        _k.frame_batch(float(t), self.dt_frame, self._t_hold, self.frames_per_update, r, v, m, asens, dvs, use_dvs, act,
                       self._count, self._dv_acc, self._cut, self._updated, peg._tgt, peg._ph, peg._st,
                       peg._cfg, u)
        st = peg._st
        return FrameSteering(u_I=u, cutoff_now=self._cut.copy(), t_cutoff=st[:, _k.S_TCUT].copy(),
                             t_go=st[:, _k.S_TGO].copy(), status=st[:, _k.S_STATUS].astype(np.int8),
                             updated=self._updated.copy())
