"""Pre-launch (and in-flight) trajectory design: maximise the predicted on-orbit mass (thesis ch. 3.6, 5, 6).

Trajectory shapes (phases 1-3; phase 4 is PEG):

* ``"bucket"`` (the thesis' "old" profile, Figure 3.8): parameters ``x = [theta_f, alpha_1, alpha_2]`` [rad] at a
  given Q-alpha limit: kick to ``theta_f``, constant ``alpha_1`` until the Q-alpha limit binds, Q-alpha limiting,
  then constant ``alpha_2``;
* ``"new_alpha"`` (the thesis' "new alpha profile", ch. 6.3): ``x = [theta_f, alpha_max]``: after the kick the
  angle of attack is steered to the Q-alpha limit ``min(Qalpha_lim / Q, alpha_max)``.

Objective ``F(x) = -m_f`` (eq. 5.1) [kg], evaluated in batches by :class:`gnc.planning.predictive.PredictiveModel`;
minimised by :func:`gnc.planning.optimizer.minimize_cg` inside the bounds (the thesis' eq. 5.35-5.37 are lost in
the OCR except ``theta_f <= 90 deg``; the defaults here are stated in ``DEFAULT_BOUNDS``). Because the feasible
set of this asymmetric vehicle is narrow in ``alpha_1`` (too little and the trajectory dives, too much and it
lofts), the design starts from the best point of a coarse batched grid (one compiled call) unless ``x0`` is given.

The designed trajectory is returned as a :class:`DesignedTrajectory`: the shape parameters (what
``gnc.guidance.atmospheric.AtmosphericGuidanceConfig`` takes, see ``to_guidance_config``) plus the predicted time
histories (attitude, angle of attack, acceleration direction for the 'accel' flight mode). JSON round trip.
"""

from __future__ import annotations

import json
import math
import time
from dataclasses import asdict, dataclass, field, replace

import numpy as np

from flightsim.constants import DEG
from flightsim.errors import InputError, check_positive, check_range

from .optimizer import OptimizeResult, hessian_preconditioner, minimize_cg
from .predictive import PlanarState, PredictiveModel, PredictiveResult, profile_rows

SHAPES = ("bucket", "new_alpha")
PARAM_NAMES = {"bucket": ("theta_f_rad", "alpha1_rad", "alpha2_rad"), "new_alpha": ("theta_f_rad", "alpha_max_rad")}
# bounds [rad] (eq. 5.28 with the thesis' theta_f <= 90 deg; the rest chosen to contain the thesis' optima with
# margin and to stay inside the aerodynamic tables)
DEFAULT_BOUNDS = {"bucket": (np.array([80.0, 0.0, 0.0]) * DEG, np.array([90.0, 30.0, 30.0]) * DEG),
                  "new_alpha": (np.array([80.0, 1.0]) * DEG, np.array([90.0, 30.0]) * DEG)}
DEFAULT_GRID = {"bucket": (np.array([81.0, 84.0, 87.0, 90.0]), np.arange(3.0, 22.01, 0.5), np.array([8.0, 14.0])),
                "new_alpha": (np.array([81.0, 84.0, 87.0, 90.0]), np.arange(2.0, 30.01, 0.5))}


@dataclass(frozen=True)
class DesignProblem:
    """What is designed: shape, Q-alpha limit [Pa rad], kick duration [s] and alpha cap [rad] (bucket; None: the
    flight software's own cap ``AtmosphericGuidanceConfig.alpha_max``, 15 deg, the one source: the 6DOF flies the
    design with it, and the default upper bounds of alpha_1 and alpha_2 stop there, where the objective would
    turn flat), bounds (n,) [rad], optional start state for a partial-boost (in-flight) design.

    t_kick_s: None (the thesis): solved for every parameter set so that the pitch-over ends at alpha_1
    (``gnc.planning.predictive.profile_rows`` with t_kick_s <= 0; ``t_kick_guess_s`` is the search's first guess);
    a number (default 8 s): that fixed duration.

    flight_path_weight [kg / (rad^2 s)]: flyability constraint, a penalty ``w * E`` added to the objective with E
    the integral over phase 3 of the squared excess of the Earth-relative flight-path angle over the model's
    ``gamma_max_rad`` (90 deg: the trajectory must not tilt back past the vertical; near there the predictive
    model and the 6DOF fall to opposite sides, a design the 6DOF cannot fly). 1e7: one degree of excess held for
    one second costs 3 t, far more than any mass gained; zero for every trajectory that respects the bound, so the
    optimum of a feasible design is unchanged. 0 switches it off.

    q_end_max_Pa [Pa] (None: no bound): flyability in stronger winds, a bound on the dynamic pressure at the end
    of phase 3 (PEG engagement) in the design wind, as the penalty ``q_end_weight (Q_end - bound)^2`` [kg/Pa^2]
    above it (1e-2: 1 kPa over costs 10 t). The unconstrained 60 % optimum ends phase 3 at 9.0 kPa and flown
    in the 100 % headwind the load relief flattens it into a dive (Q 268 kPa at 158 s); shapes ending at
    6.3 kPa or less reach orbit there.

    q_end_model (None: the design model): the predictive model on which that bound is evaluated, e.g. the design
    model with a thrust dispersion (``PredictiveModel.with_thrust_scale(0.98)``): the bound then holds in the
    dispersed case, the one that limits flyability (a low-thrust vehicle reaches booster separation and PEG
    engagement lower and faster). A shape whose dispersed case ends in ground impact or a non-finite state
    (predictive status 3 or 4) is penalised by a further ``flight_path_weight`` kg."""
    model: PredictiveModel
    shape: str = "bucket"
    qalpha_limit_Pa_rad: float = 2750.0 * DEG * 47.88025898033584
    t_kick_s: float | None = 8.0
    t_kick_guess_s: float = 30.0
    alpha_max_rad: float | None = None
    lower: np.ndarray | None = None
    upper: np.ndarray | None = None
    state: PlanarState | None = None
    flight_path_weight: float = 1e7
    q_end_max_Pa: float | None = None
    q_end_weight: float = 1e-2
    q_end_model: PredictiveModel | None = None

    def __post_init__(self):
        if self.shape not in SHAPES:
            raise InputError("shape", self.shape, "'bucket' or 'new_alpha'")
        check_positive("qalpha_limit_Pa_rad", self.qalpha_limit_Pa_rad)
        if self.t_kick_s is not None:
            check_range("t_kick_s", self.t_kick_s, 0.5, 60.0)
        check_range("t_kick_guess_s", self.t_kick_guess_s, 0.5, 60.0)
        if self.alpha_max_rad is None:
            from gnc.guidance.atmospheric import AtmosphericGuidanceConfig
            object.__setattr__(self, "alpha_max_rad", AtmosphericGuidanceConfig().alpha_max)
        check_range("alpha_max_rad", self.alpha_max_rad, 0.0, 30 * DEG, lo_open=True)
        lo, hi = DEFAULT_BOUNDS[self.shape]
        if self.shape == "bucket":
            hi = hi.copy()
            hi[1:] = np.minimum(hi[1:], self.alpha_max_rad)
        lo = lo if self.lower is None else np.asarray(self.lower, float).reshape(lo.shape)
        hi = hi if self.upper is None else np.asarray(self.upper, float).reshape(hi.shape)
        if np.any(lo > hi):
            raise InputError("bounds", (lo.tolist(), hi.tolist()), "lower <= upper")
        object.__setattr__(self, "lower", lo)
        object.__setattr__(self, "upper", hi)

    @property
    def names(self) -> tuple:
        return PARAM_NAMES[self.shape]

    def rows(self, X) -> np.ndarray:
        """Kernel parameter rows (N, 7) for design vectors X (N, n) [rad]."""
        X = np.atleast_2d(np.asarray(X, float))
        tk = -self.t_kick_guess_s if self.t_kick_s is None else self.t_kick_s
        if self.shape == "bucket":
            return profile_rows(X[:, 0], X[:, 1], X[:, 2], self.qalpha_limit_Pa_rad, t_kick_s=tk,
                                shape="bucket", alpha_max_rad=self.alpha_max_rad)
        return profile_rows(X[:, 0], 1.0, 0.0, self.qalpha_limit_Pa_rad, t_kick_s=tk,
                            shape="new_alpha", alpha_max_rad=X[:, 1])

    def evaluate(self, X, record: bool = False) -> PredictiveResult:
        return self.model.run(self.rows(X), self.state, record=record)

    def objective(self, X) -> np.ndarray:
        """Batch objective F = -m_f [kg] (eq. 5.1) plus the flyability penalty (``flight_path_weight``)."""
        r = self.evaluate(X)
        F = -r.on_orbit_mass_kg + self.flight_path_weight * r.flight_path_excess
        if self.q_end_max_Pa is not None:
            if self.q_end_model is None:
                q_end = r.q_end_Pa
            else:
                rd = self.q_end_model.run(self.rows(X), self.state)
                q_end = rd.q_end_Pa
                F = F + self.flight_path_weight * np.isin(rd.status, (3, 4))
            F = F + self.q_end_weight * np.maximum(q_end - self.q_end_max_Pa, 0.0) ** 2
        return F


@dataclass(frozen=True)
class DesignedTrajectory:
    """The stored profile the 6DOF flight software flies, plus what the prediction says it will do.

    Shape parameters (SI, rad): shape, theta_f_rad, alpha1_rad, alpha2_rad, alpha_max_rad, qalpha_limit_Pa_rad,
    t_kick_s (the duration flown: solved by the design when it solves it), h_rise_m, t_end_s (PEG engagement),
    attitude_reference (phases 1-2: 'thrust' resultant or 'body' axis, as the predictive model flew them),
    peg_update_s (PEG cycle of the prediction). Prediction: on_orbit_mass_kg and time histories (t_s, theta_rad,
    alpha_rad, gamma_air_rad, qbar_Pa, accel_pitch_rad, alt_m, delta_rad) of the predictive simulation.
    """
    shape: str
    theta_f_rad: float
    alpha1_rad: float
    alpha2_rad: float
    alpha_max_rad: float
    qalpha_limit_Pa_rad: float
    t_kick_s: float
    h_rise_m: float
    t_end_s: float
    on_orbit_mass_kg: float
    history: dict = field(default_factory=dict)
    attitude_reference: str = "thrust"
    peg_update_s: float | None = None

    def to_guidance_config(self, **overrides):
        """``gnc.guidance.atmospheric.AtmosphericGuidanceConfig`` flying this design (phases 1-3)."""
        from gnc.guidance.atmospheric import AtmosphericGuidanceConfig
        kw = dict(h_rise_m=self.h_rise_m, theta_f=self.theta_f_rad, T_kick=self.t_kick_s, shape=self.shape,
                  alpha_1=self.alpha1_rad, alpha_2=self.alpha2_rad, qalpha_limit=self.qalpha_limit_Pa_rad,
                  alpha_max=self.alpha_max_rad, t_end_s=self.t_end_s)
        kw.update(overrides)
        return AtmosphericGuidanceConfig(**kw)

    def accel_profile(self):
        """The predicted phase-3 acceleration direction as ``AccelDirectionProfile`` (the 'accel' flight mode)."""
        from gnc.guidance.atmospheric import AccelDirectionProfile
        t = np.asarray(self.history["t_s"])
        p = np.asarray(self.history["accel_pitch_rad"])
        ph = np.asarray(self.history["phase"])
        k = ph == 3
        tt, ii = np.unique(t[k], return_index=True)
        return AccelDirectionProfile(tt, p[k][ii])

    def to_json(self) -> str:
        d = asdict(self)
        d["history"] = {k: np.asarray(v).tolist() for k, v in self.history.items()}
        return json.dumps(d, indent=1)

    @classmethod
    def from_json(cls, text: str) -> "DesignedTrajectory":
        d = json.loads(text)
        d["history"] = {k: np.asarray(v) for k, v in d.get("history", {}).items()}
        return cls(**d)


@dataclass(frozen=True)
class DesignResult:
    problem: DesignProblem
    x: np.ndarray
    on_orbit_mass_kg: float
    status: int                    # predictive status of the optimum (0 = inserted)
    optimizer: OptimizeResult
    x0: np.ndarray
    grid_evaluations: int
    wall_time_s: float
    trajectory: DesignedTrajectory

    @property
    def function_evaluations(self) -> int:
        """All parameter sets evaluated: the start grid plus the optimiser's."""
        return self.grid_evaluations + self.optimizer.function_evaluations

    def parameters_deg(self) -> dict:
        return {n.replace("_rad", "_deg"): float(np.degrees(v)) for n, v in zip(self.problem.names, self.x)}


def start_grid(problem: DesignProblem, n_starts: int = 1):
    """Best points of the coarse grid (one batched call): the best overall, then the best of each other value of
    the first parameter (theta_f), best first. Returns (starts (k, n), number of grid points)."""
    axes = [np.radians(a) for a in DEFAULT_GRID[problem.shape]]
    G = np.array(np.meshgrid(*axes, indexing="ij")).reshape(len(axes), -1).T
    G = np.clip(G, problem.lower, problem.upper)
    F = problem.objective(G)
    best = []
    for v in np.unique(G[:, 0]):
        k = np.flatnonzero(G[:, 0] == v)
        j = k[int(np.argmin(F[k]))]
        best.append((F[j], j))
    best.sort()
    starts = G[[j for _, j in best[:max(1, n_starts)]]].copy()
    if n_starts == 1:
        return starts[0], G.shape[0]
    return starts, G.shape[0]


def design_trajectory(problem: DesignProblem, x0=None, *, n_starts: int = 2, step: float = 1e-4,
                      gtol: float = 1e-3, ftol: float = 0.0, xtol: float = 0.0, max_iter: int = 200,
                      gtol_rel: float = 1e-4, difference: str = "central", precondition: bool = True,
                      f_noise: float = 0.01, callback=None) -> DesignResult:
    """Maximise the predicted on-orbit mass over the shape parameters (Polak-Ribiere CG, thesis ch. 5).

    x0: start [rad] (default: the best points of the coarse grid, one per theta_f value, ``n_starts`` of them;
    the best optimum is kept -- the objective is a narrow ridge that is flat along its length, so one start can
    stop short on it). step: relative difference step (scaled by the bound range of each parameter; 1e-4 with
    central differences: across the ridge (curvature 3.5e5 kg/deg^2 in theta_f / alpha_1) the thesis' forward 1e-3
    step has a truncation error of ~1e3 kg/deg, larger than the gradient near the optimum). gtol [kg per bound
    range], gtol_rel (stop when the gradient has fallen to gtol_rel times its start value, 1e-4: a 1e4 reduction),
    ftol (relative), xtol (fraction of the bound range): the optimiser's convergence tests (ftol and xtol off by
    default, so that the run stops on the gradient). precondition: the CG is preconditioned by the inverse of a
    difference Hessian at each start point (``optimizer.hessian_preconditioner``, one batched call). f_noise [kg]:
    the objective's noise level (table-node kinks inside integration steps: ~0.01 kg, 6e-8 relative), below which
    the line search follows the slope. ``iterations`` and ``function_evaluations`` count all starts.
    """
    t0 = time.perf_counter()
    ngrid = 0
    if x0 is None:
        starts, ngrid = start_grid(problem, n_starts)
        starts = np.atleast_2d(starts)
    else:
        starts = np.atleast_2d(np.asarray(x0, float))
    best = None
    iters = 0
    fev = 0
    for s in starts:
        s = np.clip(s, problem.lower, problem.upper)
        x_s = s
        g_start = None
        # a run that stalls (the preconditioner, a difference Hessian at its start, no longer fits where it got to,
        # e.g. on a constraint's boundary) or uses up its iterations crawling along the ridge (the same cause: a
        # start far from the optimum, where the ridge's direction differs) is restarted from where it stopped with
        # the Hessian re-estimated there; the gradient test stays relative to the gradient at the original start
        for restart in range(4 if precondition else 1):
            M = None
            if precondition:
                M, _H = hessian_preconditioner(problem.objective, x_s, problem.lower, problem.upper,
                                               step * (problem.upper - problem.lower))
                fev += 2 * s.size ** 2 + 1
            gt = gtol if g_start is None else max(gtol, gtol_rel * g_start)
            r = minimize_cg(problem.objective, x_s, problem.lower, problem.upper, step=step, gtol=gt, ftol=ftol,
                            xtol=xtol, max_iter=max_iter, difference=difference, precondition=M,
                            f_noise=f_noise, gtol_rel=gtol_rel if g_start is None else 0.0, callback=callback)
            iters += r.iterations
            fev += r.function_evaluations
            if g_start is None:
                g_start = r.grad_norm_start
            else:
                r = replace(r, grad_norm_start=g_start)
            x_s = r.x
            if r.status not in (3, 4):
                break
        if best is None or r.f < best[0].f:
            best = (r, s)
    res, x_start = best
    res = replace(res, iterations=iters, function_evaluations=fev)
    wall = time.perf_counter() - t0
    pr = problem.evaluate(res.x[None, :], record=True)
    traj = _designed(problem, res.x, pr)
    return DesignResult(problem, res.x, float(pr.on_orbit_mass_kg[0]), int(pr.status[0]), res, x_start, ngrid,
                        wall, traj)


def _designed(problem: DesignProblem, x, pr: PredictiveResult) -> DesignedTrajectory:
    h = pr.trajectory(0)
    keep = ("t_s", "theta_rad", "alpha_rad", "gamma_air_rad", "qbar_Pa", "accel_pitch_rad", "alt_m", "delta_rad",
            "phase", "mass_kg", "v_m_s", "gamma_rad", "downrange_m")
    m = problem.model
    if problem.shape == "bucket":
        th, a1, a2, amax = float(x[0]), float(x[1]), float(x[2]), problem.alpha_max_rad
    else:
        th, a1, a2, amax = float(x[0]), 1.0 * DEG, 0.0, float(x[1])
    return DesignedTrajectory(problem.shape, th, a1, a2, amax, float(problem.qalpha_limit_Pa_rad),
                              float(pr.t_kick_s[0]), float(m.h_tower_m), float(m.t_peg_s),
                              float(pr.on_orbit_mass_kg[0]), {k: h[k] for k in keep},
                              attitude_reference=m.attitude_reference, peg_update_s=float(m.peg_dt_s))
