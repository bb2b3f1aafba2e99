"""Bounded Polak-Ribiere conjugate gradient against analytic optima and scipy."""

import numpy as np
import pytest
from scipy.optimize import minimize

from flightsim.errors import InputError
from gnc.planning.optimizer import GR, _eta_max, _parabola_min, minimize_cg


def rosen_batch(X):
    X = np.atleast_2d(X)
    return 100.0 * (X[:, 1] - X[:, 0] ** 2) ** 2 + (1.0 - X[:, 0]) ** 2


def rosen_grad(x):
    return np.array([-400.0 * x[0] * (x[1] - x[0] ** 2) - 2.0 * (1.0 - x[0]), 200.0 * (x[1] - x[0] ** 2)])


def test_golden_constants():
    # eq. 5.27: Gr = (3 - sqrt 5)/2, expansion factor 2 - Gr = golden ratio
    assert GR == pytest.approx(0.3819660112501051, abs=1e-15)
    assert 2 - GR == pytest.approx((1 + 5 ** 0.5) / 2, abs=1e-15)


def test_parabola_vertex_exact():
    f = lambda t: 3.0 * (t - 0.7) ** 2 + 2.0
    assert _parabola_min(0.0, f(0.0), 0.5, f(0.5), 2.0, f(2.0)) == pytest.approx(0.7, abs=1e-12)
    assert _parabola_min(0.0, -f(0.0), 0.5, -f(0.5), 2.0, -f(2.0)) is None   # a maximum


def test_eta_max_first_bound_hit():
    x = np.array([0.0, 0.5])
    p = np.array([1.0, -1.0])
    assert _eta_max(x, p, np.array([-1, 0.0]), np.array([2.0, 1])) == pytest.approx(0.5)


@pytest.mark.parametrize("x0", [[-1.2, 1.0], [2.0, -1.5]])
def test_rosenbrock_analytic_gradient(x0):
    r = minimize_cg(rosen_batch, x0, scale=[1, 1], jac=rosen_grad, gtol=1e-10, ftol=0, xtol=0, max_iter=2000)
    assert r.status == 0, r.message
    np.testing.assert_allclose(r.x, [1.0, 1.0], atol=1e-6)


def test_rosenbrock_central_differences_batched():
    calls = []

    def f(X):
        calls.append(X.shape[0])
        return rosen_batch(X)

    r = minimize_cg(f, [-1.2, 1.0], scale=[1, 1], difference="central", step=1e-5, gtol=1e-8,
                    ftol=0, xtol=0, max_iter=2000)
    np.testing.assert_allclose(r.x, [1.0, 1.0], atol=1e-6)
    assert 5 in calls                      # gradients are one batched call of 2n+1 sets
    assert r.function_evaluations == sum(calls)


def test_bounded_quadratic_active_bound_forward_differences():
    # F = (x0 - 3)^2 + 10 (x1 + 1)^2 + (x0 - 3)(x1 + 1) + (x2 - 0.2)^2 on [0,2] x [-5,5] x [0,1]
    # unconstrained minimum (3, -1, 0.2) violates x0 <= 2. KKT with x0 = 2: dF/dx1 = 20 (x1+1) + (x0-3) = 0
    # -> x1 = -1 + 1/20 = -0.95, x2 = 0.2, and dF/dx0 = 2(x0-3) + (x1+1) = -2 + 0.05 < 0 (bound active).
    def f(X):
        a, b, c = X[:, 0] - 3, X[:, 1] + 1, X[:, 2] - 0.2
        return a * a + 10 * b * b + a * b + c * c

    calls = []

    def fb(X):
        assert np.all(X >= [0, -5, 0]) and np.all(X <= [2, 5, 1]), "evaluated outside the bounds"
        calls.append(X.shape[0])
        return f(X)

    r = minimize_cg(fb, [0.5, 3.0, 0.9], [0, -5, 0], [2, 5, 1], step=1e-9, gtol=1e-9, ftol=0, xtol=0)
    np.testing.assert_allclose(r.x, [2.0, -0.95, 0.2], atol=1e-6)
    assert r.x[0] == 2.0
    assert 4 in calls                      # forward-difference gradient = one call of n+1 sets
    assert 0 in r.log[-1].active


def test_never_outside_bounds_random():
    rng = np.random.default_rng(7)
    for _ in range(20):
        n = 3
        c = rng.normal(0, 3, n)
        M = rng.normal(size=(n, n))
        A = M @ M.T + 0.1 * np.eye(n)
        lo, hi = -np.ones(n), np.ones(n)

        def f(X):
            assert np.all(X >= lo) and np.all(X <= hi)
            D = X - c
            return np.einsum("ni,ij,nj->n", D, A, D)

        r = minimize_cg(f, rng.uniform(-1, 1, n), lo, hi, step=1e-8, gtol=1e-7, max_iter=500)
        assert np.all(r.x >= lo) and np.all(r.x <= hi)
        ref = minimize(lambda x: f(x[None])[0], np.zeros(n), method="L-BFGS-B", bounds=list(zip(lo, hi)),
                       options=dict(ftol=1e-15, gtol=1e-12))
        assert r.f <= ref.fun + 1e-6 * (1 + abs(ref.fun))


def test_iteration_log_and_result():
    r = minimize_cg(rosen_batch, [-1.2, 1.0], scale=[1, 1], jac=rosen_grad, gtol=1e-8, max_iter=500)
    assert r.iterations == len(r.log) > 5
    fs = [rec.f for rec in r.log]
    assert all(b < a for a, b in zip(fs, fs[1:]))       # monotone decrease
    assert "it" in r.log_table().splitlines()[0]
    assert r.success and r.message
    # the final gradient norm is the projected gradient at the returned point, not the last log line's
    g = rosen_grad(r.x)
    assert r.grad_norm_final == pytest.approx(np.max(np.abs(g)), rel=1e-12, abs=1e-300)
    assert r.grad_norm_final <= 1e-8 < r.grad_norm_start


def test_final_gradient_norm_is_the_returned_points_when_no_step_is_accepted():
    # started at the minimum: no iteration, no log line; the final norm is the gradient there (0), and a restart
    # that replaces grad_norm_start (gnc.planning.design) cannot make it read as the original start's
    r = minimize_cg(rosen_batch, [1.0, 1.0], scale=[1, 1], jac=rosen_grad, gtol=1e-8)
    assert r.log == () and r.grad_norm_final == 0.0 == r.grad_norm_start
    x0 = [0.5, 0.5]
    r = minimize_cg(rosen_batch, x0, scale=[1, 1], jac=rosen_grad, gtol=1e-8, max_iter=1)
    assert r.grad_norm_final == pytest.approx(np.max(np.abs(rosen_grad(r.x))), rel=1e-12)
    assert r.grad_norm_start == pytest.approx(np.max(np.abs(rosen_grad(np.array(x0)))), rel=1e-12)


def test_bad_input():
    with pytest.raises(InputError):
        minimize_cg(rosen_batch, [0, 0], [1, 1], [0, 0])
    with pytest.raises(InputError):
        minimize_cg(rosen_batch, [0, np.nan])
    with pytest.raises(InputError):
        minimize_cg(rosen_batch, [0, 0], difference="backward")


def test_a_crawling_start_stops_on_the_stall_rule(monkeypatch):
    """Status 4 after STALL_ITERATIONS accepted steps below the difference step that gain less than f_noise: a
    bowl with ripples of 1e-6 (below f_noise = 1e-5) near its centre, where each accepted step is a crawl against
    the noise. With the rule the start stops there within a few iterations of the stall count; without it (count
    never reached) the same start crawls to max_iter (status 3), so the rule is what stops it."""
    from gnc.planning import optimizer as O

    def f(X):
        X = np.atleast_2d(X)
        return 0.5 * np.sum(X ** 2, axis=1) + 1e-6 * np.sin(7e3 * X[:, 0]) * np.cos(5e3 * X[:, 1])

    kw = dict(f_noise=1e-5, gtol=0.0, ftol=0.0, xtol=0.0, max_iter=500)
    r = minimize_cg(f, [0.3, 0.2], [-1, -1], [1, 1], **kw)
    assert r.status == 4 and r.iterations <= O.STALL_ITERATIONS + 5, (r.status, r.iterations)
    assert np.max(np.abs(r.x)) < 0.01          # at the bowl's centre, to the ripples' resolution
    monkeypatch.setattr(O, "STALL_ITERATIONS", 10 ** 9)
    r2 = minimize_cg(f, [0.3, 0.2], [-1, -1], [1, 1], **kw)
    assert r2.status == 3 and r2.iterations == 500
