"""Bounded Polak-Ribiere conjugate-gradient minimiser (thesis chapter 5).

The objective is given as a *batch* function ``fun(X) -> F`` with ``X`` of shape (N, n) and ``F`` of shape (N,):
every gradient is one call with the n+1 parameter sets ``[x, x + h_1 e_1, ..., x + h_n e_n]`` (forward differences,
eq. 5.41-5.44; ``h_j = step * scale_j``), which is what makes a vectorised predictive simulation pay off.

Algorithm (Figure 5.3):

* search direction ``p_0 = -g_0``, ``p_k = -g_k + beta_k p_{k-1}`` with the Polak-Ribiere
  ``beta_k = (g_k - g_{k-1})^T g_k / (g_{k-1}^T g_{k-1})`` (eq. 5.19-5.21), clipped at zero ("PR+") and reset to
  steepest descent every n iterations, when the direction is not a descent direction, or when the set of active
  bounds changes;
* bounds ``l_i <= x_i <= u_i`` (eq. 5.28): components held at a bound whose descent direction points outwards are
  frozen (projected gradient). Along ``p`` the largest admissible step ``eta_max`` is the smallest positive
  ``eta`` at which a component reaches its bound (eq. 5.29-5.32); the first trial step ``B`` is chosen so that the
  golden-ratio expansion ``C = (3 - Gr) B`` cannot leave the box (eq. 5.33-5.34), and every later trial is clipped to
  ``[0, eta_max]``. No point outside the bounds is ever evaluated or returned;
* line search: bracketing triplet ``A < B < C`` with ``F(B) < F(A)``, ``F(B) < F(C)`` (eq. 5.23-5.25) found by
  golden-ratio expansion ``C = B + (2 - Gr)(B - A)``, ``Gr = (3 - sqrt 5)/2`` (eq. 5.26-5.27) with a parabolic fit
  through the triplet; then refined by slope interpolation: the directional derivative ``DF(eta) = g^T p``
  (eq. 5.40) at the two ends of the interval that encloses the slope's sign change is interpolated linearly to zero
  (Figure 5.8), safeguarded by bisection. The gradient at the accepted point is the next ``g_{k+1}`` (eq. 5.39).

Convergence tests (any one stops the iteration, ``status`` says which):

1. ``max_j |g_j s_j| <= max(gtol, gtol_rel |g_0|)`` on the projected gradient scaled by the parameter scales ``s``
   (status 0);
2. ``2 |F_k - F_{k+1}| <= ftol (|F_k| + |F_{k+1}| + 1e-30)`` on two consecutive iterations (status 1);
3. ``max_j |x_{k+1,j} - x_{k,j}| / s_j <= xtol`` (status 2);
4. ``max_iter`` iterations or ``max_fev`` function evaluations (status 3, not converged);
5. the line search found no decrease along the conjugate direction, then along steepest descent, then along
   steepest descent from a central-difference gradient, or (with ``f_noise`` > 0) ``STALL_ITERATIONS`` accepted
   steps in a row were shorter than the difference step and gained less than ``f_noise`` (status 4: the point is
   optimal to the resolution of the difference gradient, or the objective is not smooth there).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import Callable

import numpy as np

from flightsim.errors import InputError, check_finite

GR = (3.0 - math.sqrt(5.0)) / 2.0     # 0.381966..., eq. 5.27
GOLD = 2.0 - GR                      # 1.618..., expansion factor of eq. 5.26

STALL_ITERATIONS = 10     # consecutive accepted steps below the difference step and the noise level: status 4

STATUS_MESSAGES = {
    0: "converged: projected gradient below gtol",
    1: "converged: relative change of F below ftol",
    2: "converged: step in x below xtol",
    3: "stopped: iteration or function-evaluation limit reached",
    4: "stopped: no decrease along the conjugate, steepest-descent and central-difference directions "
       "(optimal to the resolution of the difference gradient, or F not smooth here)",
}


@dataclass(frozen=True)
class IterationRecord:
    """One line of the iteration log."""
    iteration: int
    f: float
    x: tuple
    grad_norm: float          # scaled projected gradient, inf-norm
    step: float               # accepted eta along p
    line_evals: int           # parameter sets evaluated by this line search (incl. gradient sets)
    beta: float
    active: tuple             # indices of parameters held at a bound
    time_s: float


@dataclass(frozen=True)
class OptimizeResult:
    x: np.ndarray
    f: float
    grad: np.ndarray
    iterations: int
    function_evaluations: int     # parameter sets evaluated (a gradient counts n+1)
    batch_calls: int              # calls of the batch function
    status: int
    message: str
    log: tuple = field(default_factory=tuple)
    wall_time_s: float = 0.0
    grad_norm_start: float = float("nan")   # scaled projected gradient at the start point (inf-norm)
    grad_norm_final: float = float("nan")   # the same at the returned point x (also when no step was accepted)

    @property
    def success(self) -> bool:
        return self.status in (0, 1, 2)

    def log_table(self) -> str:
        lines = [f"{'it':>4} {'F':>16} {'|g|':>10} {'eta':>10} {'evals':>6} {'beta':>8}  x"]
        for r in self.log:
            xs = " ".join(f"{v:.6g}" for v in r.x)
            lines.append(f"{r.iteration:4d} {r.f:16.9g} {r.grad_norm:10.3g} {r.step:10.3g} "
                         f"{r.line_evals:6d} {r.beta:8.3g}  {xs}")
        return "\n".join(lines)


class _Counter:
    def __init__(self, fun, jac, lower, upper, h, central):
        self.fun, self.jac = fun, jac
        self.lower, self.upper, self.h, self.central = lower, upper, h, central
        self.nfev = 0
        self.ncall = 0

    def f(self, X):
        X = np.atleast_2d(X)
        self.nfev += X.shape[0]
        self.ncall += 1
        F = np.asarray(self.fun(X), float).reshape(-1)
        if F.shape[0] != X.shape[0]:
            raise InputError("objective output shape", F.shape, f"({X.shape[0]},) one value per parameter set")
        return F

    def fg(self, x):
        """F(x) and its gradient from one batched call (forward or central differences), or the user jac."""
        n = x.size
        if self.jac is not None:
            F = self.f(x[None, :])[0]
            return F, np.asarray(self.jac(x), float).reshape(n)
        h = self.h.copy()
        # step away from a bound the perturbation would cross (never evaluate outside the box)
        up = x + h > self.upper
        h[up] = -h[up]
        if self.central:
            X = np.vstack([x[None, :], x + np.diag(h), x - np.diag(h)])
            X = np.clip(X, self.lower, self.upper)
            F = self.f(X)
            hp = X[1:n + 1].diagonal() - x
            hm = X[n + 1:].diagonal() - x
            g = (F[1:n + 1] - F[n + 1:]) / (hp - hm)
            return F[0], g
        X = np.vstack([x[None, :], x + np.diag(h)])
        F = self.f(X)
        return F[0], (F[1:] - F[0]) / h


def _snap(x, lower, upper, scale):
    """Put components within 1e-9 difference steps of a bound exactly on it (rounding of x + eta p)."""
    tol = 1e-9 * scale
    x = np.where(np.abs(x - upper) <= tol, upper, x)
    return np.where(np.abs(x - lower) <= tol, lower, x)


def _projected(g, x, lower, upper, tol=0.0):
    """Gradient with components zeroed where x sits on a bound and -g points out of the box."""
    gp = g.copy()
    at_lo = (x <= lower + tol) & (g > 0)
    at_hi = (x >= upper - tol) & (g < 0)
    gp[at_lo | at_hi] = 0.0
    return gp, np.flatnonzero(at_lo | at_hi)


def _eta_max(x, p, lower, upper):
    """Largest eta >= 0 with lower <= x + eta p <= upper (eq. 5.29-5.32)."""
    with np.errstate(divide="ignore", invalid="ignore"):
        etas = np.concatenate([np.where(p < 0, (lower - x) / p, np.inf), np.where(p > 0, (upper - x) / p, np.inf)])
    etas = etas[np.isfinite(etas)]
    if etas.size == 0:
        return math.inf
    return max(float(etas.min()), 0.0)


def minimize_cg(fun: Callable[[np.ndarray], np.ndarray], x0, lower=None, upper=None, *,
                scale=None, step: float = 1e-3, difference: str = "forward", jac=None,
                gtol: float = 1e-6, ftol: float = 1e-10, xtol: float = 1e-9, max_iter: int = 200,
                max_fev: int = 100_000, line_slope_tol: float = 0.05, max_line_iter: int = 12,
                initial_step: float | None = None, precondition=None, f_noise: float = 0.0,
                gtol_rel: float = 0.0, callback=None) -> OptimizeResult:
    """Minimise ``fun`` inside the box ``[lower, upper]`` with a bounded Polak-Ribiere conjugate gradient.

    fun:        batch objective, ``fun(X) -> F``, X (N, n), F (N,).
    x0:         (n,) initial guess (clipped into the box).
    lower/upper:(n,) bounds (None or +-inf for none).
    scale:      (n,) typical size of each parameter; the difference step is ``step * scale`` (default: the bound
                range where finite, else ``max(|x0|, 1)``), and the gtol/xtol tests are scaled by it.
    step:       relative difference step (thesis eq. 5.44: 0.001).
    difference: 'forward' (n+1 sets per gradient, the thesis' choice) or 'central' (2n+1 sets).
    jac:        optional analytic gradient ``jac(x) -> (n,)`` (used for analytic test functions).
    line_slope_tol: the line search stops when ``|DF(eta)| <= line_slope_tol |DF(0)|``.
    initial_step: first trial ``eta`` of the first line search, in units of the scaled step (default 0.1 of the
                  scaled box, limited by eq. 5.34).
    precondition: optional (n, n) symmetric positive definite matrix M (an approximate inverse Hessian, e.g. from
                  ``hessian_preconditioner``): preconditioned Polak-Ribiere, ``p = -M g`` on the free components,
                  ``beta = (g_k - g_{k-1})^T M g_k / (g_{k-1}^T M g_{k-1})``. On a narrow curved ridge (the trajectory
                  objective: curvatures 0.5 to 3.5e5 kg/deg^2) the unpreconditioned directions zig-zag across it
                  with steps below the resolution of the difference gradient; with M the ridge becomes round.
    gtol_rel:     the gradient test also passes when the scaled projected gradient is below gtol_rel times its
                  value at the start point (a reduction by 1/gtol_rel).
    f_noise:      absolute noise level of F (>= 0; 0: exact). Close to the optimum the decrease along a good
                  direction falls below it, so a decrease cannot be seen in the values while the gradient (central
                  differences average the noise over 2h) is still meaningful. With f_noise > 0, when the values
                  give no bracket the line search looks for the zero of the directional derivative instead
                  (secant on DF, safeguarded by bisection), and a step is accepted if F rises by less than f_noise.
    callback:   called with each IterationRecord.
    """
    t_start = time.perf_counter()
    x = check_finite("x0", x0).astype(float).reshape(-1)
    n = x.size
    lower = np.full(n, -np.inf) if lower is None else np.asarray(lower, float).reshape(n)
    upper = np.full(n, np.inf) if upper is None else np.asarray(upper, float).reshape(n)
    if np.any(np.isnan(lower)) or np.any(np.isnan(upper)):
        raise InputError("bounds", "NaN", "numbers or +-inf")
    if np.any(lower > upper):
        j = int(np.argmax(lower > upper))
        raise InputError(f"lower[{j}]", float(lower[j]), f"<= upper[{j}] = {upper[j]:g}")
    if difference not in ("forward", "central"):
        raise InputError("difference", difference, "'forward' or 'central'")
    if not step > 0:
        raise InputError("step", step, "> 0")
    if scale is None:
        rng = upper - lower
        scale = np.where(np.isfinite(rng) & (rng > 0), rng, np.maximum(np.abs(x), 1.0))
    scale = np.asarray(scale, float).reshape(n)
    if np.any(scale <= 0):
        raise InputError("scale", scale.tolist(), "> 0 for every parameter")
    x = np.clip(x, lower, upper)
    ev = _Counter(fun, jac, lower, upper, step * scale, difference == "central")
    ev.scale = scale
    ev.rel_step = step if jac is None else 0.0

    Mpre = None
    if precondition is not None:
        Mpre = np.asarray(precondition, float).reshape(n, n)
        if not np.all(np.isfinite(Mpre)) or np.any(np.linalg.eigvalsh(0.5 * (Mpre + Mpre.T)) <= 0):
            raise InputError("precondition", "matrix", "a finite symmetric positive definite (n, n) matrix")
        Mpre = 0.5 * (Mpre + Mpre.T)

    def pre(v, act):
        """M v on the free components (components held at a bound stay zero)."""
        if Mpre is None:
            return v.copy()
        free = np.ones(n, bool)
        free[act] = False
        out = np.zeros(n)
        out[free] = Mpre[np.ix_(free, free)] @ v[free]
        return out

    fx, g = ev.fg(x)
    log: list[IterationRecord] = []
    gp, active = _projected(g, x, lower, upper)
    p = -pre(gp, active)
    g0_norm = float(np.max(np.abs(gp * scale))) if n else 0.0
    gtol = max(gtol, gtol_rel * g0_norm)
    g_prev = None
    beta = 0.0
    status = 3
    since_restart = 0
    small_df = 0
    stalled = 0
    failures = 0
    eta_guess = None
    it = 0
    for it in range(1, max_iter + 1):
        gnorm = float(np.max(np.abs(gp * scale))) if n else 0.0
        if gnorm <= gtol:
            status = 0
            it -= 1
            break
        if ev.nfev >= max_fev:
            status = 3
            it -= 1
            break
        dphi0 = float(g @ p)
        if not dphi0 < 0:                       # not a descent direction: restart
            p = -pre(gp, active)
            dphi0 = float(g @ p)
            since_restart = 0
        emax = _eta_max(x, p, lower, upper)
        # first trial step: previous accepted step, else a tenth of the scaled box along p
        pn = float(np.max(np.abs(p / scale)))
        if eta_guess is None:
            eta_guess = (initial_step if initial_step is not None else 0.1) / pn
        B0 = min(eta_guess, emax / (3.0 - GR)) if math.isfinite(emax) else eta_guess   # eq. 5.34
        eta, f_new, g_new, nls = _line_search(ev, x, p, fx, dphi0, B0, emax, lower, upper,
                                              line_slope_tol, max_line_iter, f_noise)
        if eta <= 0 or not f_new < fx + f_noise:
            failures += 1
            if failures >= 3:
                status = 4
                it -= 1
                break
            if failures == 2 or since_restart == 0:
                # no decrease along steepest descent either: near a sharp optimum the forward-difference
                # gradient is dominated by its O(h f'') error, so retry once with a central-difference gradient
                if jac is not None or ev.central:
                    status = 4
                    it -= 1
                    break
                ev.central = True
                fx, g = ev.fg(x)
                ev.central = False
                gp, active = _projected(g, x, lower, upper)
                failures = 2
            p = -pre(gp, active)   # retry with (projected, preconditioned) steepest descent
            since_restart = 0
            eta_guess = None
            continue
        failures = 0
        x_new = _snap(np.clip(x + eta * p, lower, upper), lower, upper, scale)
        dx = float(np.max(np.abs(x_new - x) / scale))
        df = abs(fx - f_new)
        x_old, fx_old = x, fx
        x, fx, g_prev, g = x_new, f_new, g, g_new
        eta_guess = eta * pn / max(float(np.max(np.abs(p / scale))), 1e-300)
        gp_new, active_new = _projected(g, x, lower, upper)
        # Polak-Ribiere (eq. 5.20) on the projected gradients, PR+ and restarts
        gpp, _ = _projected(g_prev, x, lower, upper)
        zn = pre(gp_new, active_new)
        den = float(gpp @ pre(gpp, active_new))
        beta = max(0.0, float((gp_new - gpp) @ zn) / den) if den > 0 else 0.0
        since_restart += 1
        if since_restart >= n or not np.array_equal(active_new, active):
            beta = 0.0
            since_restart = 0
        p_new = -zn + beta * p
        frozen = np.zeros(n, bool)
        frozen[active_new] = True
        p_new[frozen] = 0.0
        p, gp, active = p_new, gp_new, active_new
        rec = IterationRecord(it, float(fx), tuple(float(v) for v in x),
                              float(np.max(np.abs(gp * scale))) if n else 0.0, float(eta), nls, float(beta),
                              tuple(int(i) for i in active), time.perf_counter() - t_start)
        log.append(rec)
        if callback is not None:
            callback(rec)
        if float(np.max(np.abs(gp * scale))) <= gtol:
            status = 0
            break
        small_df = small_df + 1 if 2.0 * df <= ftol * (abs(fx_old) + abs(fx) + 1e-30) else 0
        if small_df >= 2:
            status = 1
            break
        # stalled: steps below the difference step that gain less than the noise level, STALL_ITERATIONS in a row
        # (a start crawling against its resolution, e.g. the bounded design's second start at theta_f 80.01 deg:
        # 190 iterations at |g| 760 with x unchanged in its 4th digit): no decrease the method can see (status 4)
        stalled = stalled + 1 if (f_noise > 0.0 and fx_old - fx <= f_noise and dx <= ev.rel_step) else 0
        if stalled >= STALL_ITERATIONS:
            status = 4
            break
        if dx <= xtol:
            status = 2
            break
        if ev.nfev >= max_fev:
            status = 3
            break
    else:
        status = 3
    assert np.all(x >= lower) and np.all(x <= upper)
    return OptimizeResult(x=x, f=float(fx), grad=g, iterations=max(it, 0), function_evaluations=ev.nfev,
                          batch_calls=ev.ncall, status=status, message=STATUS_MESSAGES[status], log=tuple(log),
                          wall_time_s=time.perf_counter() - t_start, grad_norm_start=g0_norm,
                          grad_norm_final=float(np.max(np.abs(gp * scale))) if n else 0.0)


def hessian_preconditioner(fun, x, lower, upper, h, rel_floor: float = 1e-6):
    """(M, H): M = an SPD approximate inverse of the Hessian H of the batch objective ``fun`` at x, from central
    second differences with steps h (n,) (one batched call of 2n^2 + 1 points, kept inside the bounds by stepping
    inwards), symmetrised; eigenvalues replaced by max(|lambda|, rel_floor max|lambda|) so that M is positive
    definite even where H is indefinite or its small eigenvalues are below the noise of the differences."""
    x = np.asarray(x, float).reshape(-1)
    n = x.size
    h = np.asarray(h, float).reshape(n).copy()
    h = np.where(x + h > upper, -h, h)
    h = np.where(x - h < lower, np.abs(h), h)
    E = np.eye(n)
    pts = [x]
    for i in range(n):
        for j in range(n):
            for si in (1.0, -1.0):
                for sj in (1.0, -1.0):
                    pts.append(x + si * h[i] * E[i] + sj * h[j] * E[j])
    P = np.clip(np.array(pts), lower, upper)
    F = np.asarray(fun(P), float).reshape(-1)
    H = np.zeros((n, n))
    k = 1
    for i in range(n):
        for j in range(n):
            fpp, fpm, fmp, fmm = F[k:k + 4]
            k += 4
            H[i, j] = (fpp - fpm - fmp + fmm) / (4.0 * h[i] * h[j])
    H = 0.5 * (H + H.T)
    w, V = np.linalg.eigh(H)
    wa = np.abs(w)
    wf = np.maximum(wa, rel_floor * max(float(wa.max()), 1e-300))
    return (V / wf) @ V.T, H


def _slope_search(ev, point, p, d0, B, emax, slope_tol, max_iter):
    """Zero of DF(eta) = g(x + eta p)^T p on [0, emax] from DF(0) = d0 < 0 (for objectives whose values are too
    noisy to bracket): expand from B until DF >= 0, then secant on DF safeguarded by bisection. Returns
    (eta, F, grad) of the point with the smallest |DF|."""
    lo, dlo = 0.0, d0
    hi = min(B, emax)
    fh, gh = ev.fg(point(hi))
    dhi = float(gh @ p)
    best = (abs(dhi), hi, fh, gh)
    for _ in range(30):
        if dhi >= 0 or hi >= emax:
            break
        lo, dlo = hi, dhi
        hi = min(emax, 2.0 * hi)
        fh, gh = ev.fg(point(hi))
        dhi = float(gh @ p)
        if abs(dhi) < best[0]:
            best = (abs(dhi), hi, fh, gh)
    if dhi < 0:
        return hi, fh, gh
    for _ in range(max_iter):
        if best[0] <= slope_tol * abs(d0):
            break
        w = hi - lo
        T = lo - dlo * w / (dhi - dlo) if dhi != dlo else 0.5 * (lo + hi)
        if not (lo + 0.05 * w < T < hi - 0.05 * w):
            T = 0.5 * (lo + hi)
        fT, gT = ev.fg(point(T))
        dT = float(gT @ p)
        if abs(dT) < best[0]:
            best = (abs(dT), T, fT, gT)
        if dT < 0:
            lo, dlo = T, dT
        else:
            hi, dhi = T, dT
    return best[1], best[2], best[3]


def _line_search(ev: _Counter, x, p, f0, d0, B, emax, lower, upper, slope_tol, max_iter, f_noise=0.0):
    """Minimise phi(eta) = F(x + eta p) on [0, emax]. Returns (eta, F, grad at eta, parameter sets used)."""
    n0 = ev.nfev
    B_first = B

    scale = ev.scale
    pscale = float(np.max(np.abs(p / scale)))

    def point(eta):
        return _snap(np.clip(x + eta * p, lower, upper), lower, upper, scale)

    def fval(eta):
        return float(ev.f(point(eta)[None, :])[0])

    # --- bracketing (eq. 5.23-5.27) ---
    A, fA = 0.0, f0
    fB = fval(B)
    shrink = 0
    while not fB < fA:                 # trial too long: contract towards A by the golden ratio
        C, fC = B, fB
        B = A + GR * (C - A)
        fB = fval(B)
        shrink += 1
        if shrink > 60 or B * pscale < 0.1 * ev.rel_step:
            if f_noise > 0:                        # values too noisy to bracket: follow the slope
                eb, fb, gb = _slope_search(ev, point, p, d0, B_first, emax, slope_tol, max_iter)
                return eb, fb, gb, ev.nfev - n0
            return 0.0, f0, None, ev.nfev - n0     # no decrease above the difference-gradient resolution
        if fB < fA:
            break
    else:
        C = None
    if C is None:                       # expand: C = B + (2 - Gr)(B - A), never beyond emax
        at_bound = False
        for _ in range(60):
            C = B + GOLD * (B - A)
            if C >= emax:
                C = emax
                at_bound = True
            fC = fval(C)
            if fC > fB:
                break
            # parabolic fit through (A, B, C); accept its minimum if it lies beyond C and inside the box
            U = _parabola_min(A, fA, B, fB, C, fC)
            A, fA, B, fB = B, fB, C, fC
            if at_bound:
                # F still decreasing at the bound: the minimum along p is on the bound
                fb, gb = ev.fg(point(emax))
                return emax, fb, gb, ev.nfev - n0
            if U is not None and B < U < min(emax, B + 10 * GOLD * (B - A)):
                fU = fval(U)
                if fU > fB:
                    C, fC = U, fU
                    break
                A, fA, B, fB = B, fB, U, fU
    # bracket A < B < C with fB < fA, fB < fC. First trial: the parabola through the triplet.
    U = _parabola_min(A, fA, B, fB, C, fC)
    if U is None or not A < U < C:
        U = B
    fU, gU = ev.fg(point(U))
    dU = float(gU @ p)
    best = (fU, U, gU)
    if fB < fU:
        fb2, gb2 = ev.fg(point(B))
        if fb2 < best[0]:
            best = (fb2, B, gb2)
    # slope-sign interval [lo, hi] with DF(lo) < 0 < DF(hi)
    lo, dlo = 0.0, d0
    hi, dhi = C, None
    if dU < 0:
        lo, dlo = U, dU
    else:
        hi, dhi = U, dU
    for _ in range(max_iter):
        fb, eb, gb = best
        db = float(gb @ p)
        if abs(db) <= slope_tol * abs(d0):
            break
        if dhi is None:
            fh, gh = ev.fg(point(hi))
            dhi = float(gh @ p)
            if fh < best[0]:
                best = (fh, hi, gh)
            if dhi <= 0:                 # slope still negative at C: move lo up, expand hi within the box
                lo, dlo = hi, dhi
                if hi >= emax:
                    break
                hi, dhi = min(emax, hi + GOLD * (hi - 0.0)), None
                continue
        # slope interpolation (Figure 5.8): zero of the line through (lo, dlo), (hi, dhi)
        w = hi - lo
        T = lo - dlo * w / (dhi - dlo) if dhi != dlo else 0.5 * (lo + hi)
        if not (lo + 0.05 * w < T < hi - 0.05 * w):
            T = 0.5 * (lo + hi)        # safeguard: bisection
        fT, gT = ev.fg(point(T))
        dT = float(gT @ p)
        if fT < best[0]:
            best = (fT, T, gT)
        if dT < 0:
            lo, dlo = T, dT
        else:
            hi, dhi = T, dT
        if (hi - lo) <= 1e-14 * max(1.0, hi) or (hi - lo) * pscale <= 0.1 * ev.rel_step:
            break                         # interval below the resolution of the difference gradient
    fb, eb, gb = best
    return eb, fb, gb, ev.nfev - n0


def _parabola_min(a, fa, b, fb, c, fc):
    """Abscissa of the vertex of the parabola through three points (None if degenerate or not a minimum)."""
    if not (a != b and b != c and a != c):
        return None
    num = (b - a) ** 2 * (fb - fc) - (b - c) ** 2 * (fb - fa)
    den = (b - a) * (fb - fc) - (b - c) * (fb - fa)
    dd = ((fc - fb) / (c - b) - (fb - fa) / (b - a)) / (c - a)   # second divided difference
    if den == 0 or not np.isfinite(den) or not dd > 0:
        return None
    return float(b - 0.5 * num / den)
