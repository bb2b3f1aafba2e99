"""Issue 17.1: the predictive objective is smooth in the design parameters (events located inside a step), the
predictive model flies the flight software's own angle-of-attack law, the preconditioned conjugate gradient
converges on the gradient, and the like-for-like design model agrees with the 6DOF on the on-orbit mass."""

import math

import numpy as np
import pytest

from flightsim.constants import DEG, PSF_DEG
from gnc.guidance import atmospheric as ga
from gnc.planning import predictive as P
from gnc.planning.design import DesignProblem, design_trajectory
from gnc.planning.optimizer import hessian_preconditioner, minimize_cg

# The unbounded optimum of the like-for-like design model (`flightsim design --wind-scale 0.6 --qalpha-limit 2750
# --q-end-max 1e5`, i.e. without the mission's Q_end bound) with the calibrated mass budget (issue 20), PEG engaged by
# the mission's rule (separation + 5 s), the flight software's thrust-offset trim in phases 1-2, at the mission's
# designed launch azimuth (186.2 deg), the flight software's alpha cap around booster separation, the mission's
# flight performance reserve (its fixed point, 0 lb: the vehicle file's payload, vehicles.loader.
# load_vehicle_for_mission), the blends of the flight software's default law (the tracking set: 4 s kick end, 10 s
# separation-cap entry), the phase-3 attitude rate and acceleration in the moment balance (pitch damping, the blend's
# J theta'') and phase 4 about the geocentre (session 9), PEG's last update at t_go >= 1 s with the cut-off speed's
# residual in the mass (session 10), the phase-3 law's own acceleration J theta'' in the balance with the session-12
# located events (the atmosphere's top, the alpha law on the RK step's branch; build_model's default since session
# 12): 159,597 kg, alpha_2 on the flight software's 15 deg cap (reached from test_design_converges_on_the_gradient's
# start: 8 iterations, gradient 4.46e5 -> 42; session 10's model without the law's acceleration: 84.280 / 9.617 /
# 15.0 deg, 159,596 kg, the same ridge, flat along its length; the model without the session-9 terms: 85.143 / 9.078 /
# 15.0 deg, 159,512 kg; session 8 with the payload 3,000 lb lighter: 84.823 / 9.300 / 15.0 deg, 159,457 kg)
X_OPT = np.array([85.28190568, 8.8468572, 15.0]) * DEG


@pytest.fixture(scope="module")
def thesis_problem():
    from runs.commands.design import build_model
    return DesignProblem(build_model(wind_scale=0.6), "bucket", 2750 * PSF_DEG, t_kick_s=8.0)


@pytest.fixture(scope="module")
def lfl_problem():
    from runs.commands.design import build_model
    return DesignProblem(build_model(wind_scale=0.6, like_for_like=True), "bucket", 2750 * PSF_DEG, t_kick_s=8.0)


def _third_differences(problem, j, h_deg=5e-4, n=41):
    X = np.tile(X_OPT, (n, 1))
    X[:, j] += (np.arange(n) - n // 2) * h_deg * DEG
    return np.diff(-problem.evaluate(X).on_orbit_mass_kg, 3)


@pytest.mark.parametrize("j", [0, 1])
def test_objective_has_no_step_quantisation(thesis_problem, j):
    # Third differences of F at 5e-4 deg steps: a smooth F gives F''' h^3 (~1e-6 kg here); a switch or kink moved
    # by whole integration steps gives jumps of 0.1-1 kg in F (the Q-alpha switch before issue 17.1: max |d3F|
    # 0.029 kg in theta_f, 0.054 kg in alpha_1, and the unlocated clip ends up to 1.3 kg in F over 0.1 deg). With
    # every event located the rest is the O(dt^2) error of linear table nodes crossed inside 1-s steps: measured
    # max 0.0071 / 0.014 kg (PEG at 120 s), 0.0182 / 0.0182 kg at session 10's optimum (PEG at 143.2 s, the separation
    # window's 1 deg cap in the model); session 12 (the law's acceleration, the atmosphere's top and the alpha law's
    # branch located) 0.0004 / 0.0007 kg at this optimum, up to 0.017 kg elsewhere (test_command_objective_is_smooth_
    # at_its_design); 0.02 kg is the bound.
    d3 = _third_differences(thesis_problem, j)
    assert np.max(np.abs(d3)) < 0.02


def test_objective_is_smooth_where_cut_off_crosses_a_peg_update(lfl_problem):
    # Phase 4 updates PEG every 1 s and cuts off at the time its last update predicts. Along this scan of theta_f
    # (1e-3 deg steps at a lofted bounded design, 89.32-89.36 / 6.16 / 6.27 deg) the cut-off moves 96 ms and crosses an
    # update time once (asserted; session 12 moved the scan 0.045 deg down in theta_f, where the model with the law's
    # acceleration crosses one: at session 10's 89.3846 it no longer does). Before session 10 an update was made there
    # with t_go -> 0, which steered the thrust far off the velocity for the last milliseconds, and the final speed was
    # whatever that last prediction left: second differences of the mass up to 3.4 kg (the bounded design's optimizer
    # stopped on "no decrease" at |g| 3.9e3). Now the last update has t_go >= the update period and the mass is
    # corrected for the speed left to the target (predictive.py): measured (session 12) second differences -0.027 kg
    # (the smooth curvature along theta_f) with deviations from their median up to 0.0045 kg, at the crossing (before
    # session 12's located events 0.008 kg here: the jumps where an RK stage crossed the atmosphere's top). Bounds:
    # |d2| 0.05 kg, deviation 0.01 kg (the linear table nodes' O(dt^2) noise, test_command_objective_is_smooth...)
    n = 41
    X = np.tile(np.array([89.3396, 6.1597, 6.2652]) * DEG, (n, 1))
    X[:, 0] += (np.arange(n) - n // 2) * 1e-3 * DEG
    r = lfl_problem.evaluate(X)
    assert np.all(r.status == 0)
    k = np.floor(r.t_final_s - lfl_problem.model.t_peg_s + 1e-9)
    assert np.count_nonzero(np.diff(k)) == 1               # the scan crosses one update time
    d2 = np.diff(r.on_orbit_mass_kg, 2)
    assert np.max(np.abs(d2)) < 0.05
    assert np.max(np.abs(d2 - np.median(d2))) < 0.01
    # the correction: an inserted run's v_residual is the speed left to the target, centimetres per second
    assert np.all(np.abs(r.v_residual_m_s) < 0.1)


def test_events_fall_on_step_boundaries(thesis_problem):
    # the limiting switch (Q = QA/alpha_1) and maximum Q (dQ/dt = 0) are each at the end of a step: Q-alpha at the
    # recorded step start right after the switch equals the limit to the solver tolerance (1e-11 relative)
    r = thesis_problem.evaluate(X_OPT[None], record=True)
    tr = r.trajectory(0)
    k = int(np.argmax(tr["limiting_started"] > 0.5))
    q_switch = thesis_problem.qalpha_limit_Pa_rad / X_OPT[1]
    assert tr["qbar_Pa"][k] == pytest.approx(q_switch, rel=1e-9)
    # the switch time is a smooth function of alpha_1 (not a multiple of the 1-s step after the kick)
    t0 = tr["t_s"][np.flatnonzero(tr["phase"] == 3)[0]]
    assert abs((tr["t_s"][k] - t0) - round(tr["t_s"][k] - t0)) > 1e-3


def test_bucket_law_is_the_flight_softwares(thesis_problem):
    # alpha_2 < alpha_1: after Q-alpha limiting begins the flight software (ga.alpha_primary_s, the one source)
    # keeps asking for alpha_1 (so the limit flies) until Q has passed its maximum, then alpha_2
    # (the law as steps, gnc.guidance.atmospheric.STEP_LAW: the kick end and the separation cap entered at once; the
    # blends of the default law are checked in tests/test_predictive.py and tests/test_atmospheric_guidance.py)
    from runs.commands.design import build_model
    step = DesignProblem(build_model(wind_scale=0.6, tracking=False), "bucket", 2750 * PSF_DEG, t_kick_s=8.0)
    x = np.array([84.0, 10.5, 3.0]) * DEG
    tr = step.evaluate(x[None], record=True).trajectory(0)
    k3 = np.flatnonzero(tr["phase"] == 3)
    q = tr["qbar_Pa"][k3]
    a = tr["alpha_rad"][k3]
    alim = np.minimum(step.qalpha_limit_Pa_rad / q, 30 * DEG)
    # the flight software's cap around booster separation (1 deg from 8 s before the nominal separation to PEG
    # engagement 5 s after it), as gnc.guidance.atmospheric applies it to alpha_lim
    m = step.model
    t3 = tr["t_s"][k3]
    assert m.sep_window_s == pytest.approx((138.152 - 8.0, 138.152 + 5.0), abs=1e-3)
    win = (t3 >= m.sep_window_s[0] - 1e-9) & (t3 < m.sep_window_s[1] - 1e-9)
    assert win.sum() >= 12
    alim = np.where(win, np.minimum(alim, m.alpha_sep_rad), alim)
    lim = tr["limiting_started"][k3] > 0.5
    kmax = int(np.argmax(q))
    before = lim & (np.arange(k3.size) < kmax)
    after = np.arange(k3.size) > kmax + 1
    assert before.sum() > 5 and after.sum() > 5
    np.testing.assert_allclose(a[before], alim[before], rtol=1e-9)
    np.testing.assert_allclose(a[after], np.minimum(3.0 * DEG, alim[after]), rtol=1e-9)
    # the shared law itself
    assert ga.alpha_primary_s(1, 0.2, 0.1, 0.15, True, False) == 0.2
    assert ga.alpha_primary_s(1, 0.2, 0.1, 0.15, True, True) == 0.1
    assert ga.alpha_primary_s(2, -0.2, 0.1, 0.15, False, False) == -0.15


def test_kick_law_is_the_flight_softwares():
    # the predictive kick uses ga.kick_attitude_s / kick_rate_s / kick_accel_s; the acceleration is the derivative
    # of the rate (central difference, error h^2 w''' / 6 ~ 1e-12 rad/s^2 at h = 1e-4 s)
    T, th0, thf = 30.0, math.pi / 2, 84 * DEG
    for t in (0.0, 3.3, 15.0, 27.1, 30.0):
        h = 1e-4
        num = (ga.kick_rate_s(t + h, T, th0, thf) - ga.kick_rate_s(t - h, T, th0, thf)) / (2 * h)
        if 0 < t < T:
            assert ga.kick_accel_s(t, T, th0, thf) == pytest.approx(num, abs=1e-10)
    assert ga.kick_accel_s(-1.0, T, th0, thf) == 0.0


def test_flight_path_penalty(lfl_problem):
    # the designed trajectory never tilts back past the vertical (no penalty); the shape the unconstrained
    # like-for-like design ran to (theta_f 87.8, alpha_1 10.8, alpha_2 0: flight path 90 -> 155 deg in the
    # predictive model, ground impact in the 6DOF) is penalised far below it
    r = lfl_problem.evaluate(np.array([X_OPT, [87.774 * DEG, 10.801 * DEG, 0.0]]))
    assert r.flight_path_excess[0] == 0.0
    assert r.flight_path_excess[1] > 1.0
    F = lfl_problem.objective(np.array([X_OPT, [87.774 * DEG, 10.801 * DEG, 0.0]]))
    assert F[1] > F[0] + 1e6


def test_preconditioner_on_a_quadratic():
    # exact for a quadratic (central second differences); the preconditioned CG then reaches the optimum of a
    # condition-1e6 quadratic in one or two iterations
    A = np.array([[1e6, 999.0, 0.0], [999.0, 1.0, 0.0], [0.0, 0.0, 3.0]])
    xs = np.array([0.3, -2.0, 0.1])                 # inside the box
    b = A @ xs

    def f(X):
        X = np.atleast_2d(X)
        return 0.5 * np.einsum("ij,jk,ik->i", X, A, X) - X @ b
    lo, hi = np.full(3, -10.0), np.full(3, 10.0)
    M, H = hessian_preconditioner(f, np.zeros(3), lo, hi, np.full(3, 1e-3))
    np.testing.assert_allclose(H, A, rtol=1e-6, atol=1e-6)
    r = minimize_cg(f, np.zeros(3), lo, hi, precondition=M, difference="central", gtol=1e-5, ftol=0, xtol=0)
    assert r.status == 0 and r.iterations <= 2
    np.testing.assert_allclose(r.x, xs, atol=1e-6)


def test_design_converges_on_the_gradient(lfl_problem):
    # issue 17.1 acceptance: the CG stops on convergence with the gradient reduced >= 1e3 from its start
    # from the start point of `flightsim design` (84 / 9.5 / 8 deg, DesignProblem's default)
    res = design_trajectory(lfl_problem, x0=np.array([84.0, 9.5, 8.0]) * DEG)
    opt = res.optimizer
    assert opt.status == 0, opt.message
    assert opt.log[-1].grad_norm <= 1e-3 * opt.grad_norm_start
    assert res.status == 0


def test_site_radius_is_the_sixdof_sites():
    # geocentric radius of the launch site on WGS-84 at 34.63 deg geodetic latitude: the 6DOF's initial |r|
    # (measured 6,371,270.31 m, runs.wiring.ascent initial state); the formula is exact for the ellipsoid
    from runs.commands.design import site_geocentric_radius
    from flightsim.earth import Earth
    e = Earth.wgs84()
    lat = 34.63 * DEG
    # geocentric latitude route: r = a b / sqrt((b cos psi)^2 + (a sin psi)^2), tan psi = (1 - f)^2 tan lat
    a, b = e.a, e.a * (1 - e.f)
    psi = math.atan((1 - e.f) ** 2 * math.tan(lat))
    r = a * b / math.hypot(b * math.cos(psi), a * math.sin(psi))
    assert site_geocentric_radius(lat) == pytest.approx(r, abs=1e-6)
    assert site_geocentric_radius(lat) == pytest.approx(6_371_270.31, abs=0.05)


def test_like_for_like_prediction_matches_the_sixdof(lfl_problem):
    # issue 17.1 / 20 acceptance: the design model of `flightsim design` within 0.2 % of the 6DOF flying the design
    # from lift-off. Measured in session 9 at the optimum with the 3,000 lb reserve (84.92 / 9.09 / 15.0 deg):
    # 159,542 kg predicted, 159,475 kg flown, -0.04 %; session 12 at this X_OPT: 159,597 kg predicted, 159,491 kg
    # flown (+0.066 %; session 10's X_OPT 84.28 / 9.62 / 15.0 on session 12's model: 159,557 against 159,535 kg). The error budget behind the 0.2 % bound: what the model
    # leaves out is the 6DOF's attitude-tracking lag in the kick-end blend (the loop's frame hold and actuator lag,
    # e_pitch up to -0.05 deg at 18-19 s; model restarts put it at ~0.2 % on the lofted default shape 89.43 / 6.26 /
    # 5.96 deg, whose near-vertical path amplifies it, and below 0.1 % on this one) and the raw alpha estimate's
    # 0.009 deg bias (< 0.05 %); the rest agrees to 0.03 % (restarts after 60 s). Before session 9: -0.57 % (phase-3
    # damping and blend acceleration missing in the model's balance, the rate estimate 0.03 deg/s off); -1.36 %
    # before the tracking set.
    from gnc.planning.design import _designed
    from runs.wiring.ascent import fly_design
    pr = lfl_problem.evaluate(X_OPT[None], record=True)
    traj = _designed(lfl_problem, X_OPT, pr)
    m6, note = fly_design(traj, wind_scale=0.6)
    assert m6 is not None and math.isfinite(m6), note
    assert abs(traj.on_orbit_mass_kg - m6) / m6 < 2e-3


def test_q_end_bound(lfl_problem):
    # the dynamic pressure at the end of phase 3 is the recorded Q at PEG engagement (same state, so the same Q to
    # round-off) in the model without its phase-4 move to the geocentre (the first phase-4 record is then in the
    # phases 1-3 frame; with the move, taken after Q_end, phases 1-3 and Q_end are the same, and the record's
    # altitude is the geocentric one, 0.3 km higher 100 km downrange), and the bound adds w (Q_end - bound)^2 above
    # it and nothing below
    import dataclasses
    from runs.commands.design import build_model
    r = lfl_problem.evaluate(X_OPT[None], record=True)
    nomove = dataclasses.replace(lfl_problem, model=build_model(wind_scale=0.6, like_for_like=True,
                                                               geocentre_offset_rad=0.0))
    r0 = nomove.evaluate(X_OPT[None], record=True)
    tr = r0.trajectory(0)
    k4 = int(np.argmax(tr["phase"] == 4))
    assert r.q_end_Pa[0] == pytest.approx(r0.q_end_Pa[0], rel=1e-12)
    assert r0.q_end_Pa[0] == pytest.approx(tr["qbar_Pa"][k4], rel=1e-12)
    assert 0.95e3 < r.q_end_Pa[0] < 1.2e3          # the unbounded optimum ends phase 3 (PEG at 143.2 s) at 0.99 kPa
    bounded = dataclasses.replace(lfl_problem, q_end_max_Pa=900.0)
    F0, F1 = lfl_problem.objective(X_OPT[None])[0], bounded.objective(X_OPT[None])[0]
    assert F1 - F0 == pytest.approx(1e-2 * (r.q_end_Pa[0] - 900.0) ** 2, rel=1e-12)
    loose = dataclasses.replace(lfl_problem, q_end_max_Pa=1e4)
    assert loose.objective(X_OPT[None])[0] == F0
    # the bound on a dispersed case (q_end_model: thrust -2 %): the same penalty on that model's Q_end; the
    # low-thrust vehicle reaches PEG engagement (separation + 5 s, same clock) lower and faster: higher Q
    disp = lfl_problem.model.with_thrust_scale(0.98)
    rd = disp.run(lfl_problem.rows(X_OPT[None]))
    assert rd.q_end_Pa[0] > 2.0 * r.q_end_Pa[0]
    robust = dataclasses.replace(lfl_problem, q_end_max_Pa=900.0, q_end_model=disp)
    F2 = robust.objective(X_OPT[None])[0]
    pen = 1e-2 * (rd.q_end_Pa[0] - 900.0) ** 2 + (1e7 if rd.status[0] in (3, 4) else 0.0)
    assert F2 - F0 == pytest.approx(pen, rel=1e-12)


# The mission file's default shape (vehicles/als/mission.toml [guidance], tagged DESIGNED): session 10's optimum of
# `flightsim design --wind-scale 0.6 --qalpha-limit 2750` (with the mission's Q_end bound), kept in session 12 (see
# X_CMD)
X_BOUNDED = np.array([89.39854, 6.40546, 4.06940]) * DEG
# The optimum of that command on session 12's model (the law's acceleration on, the located events): measured
# 89.39350 / 6.37114 / 4.09781 deg, 157,291 kg predicted, converged on the projected gradient (2.66e5 -> 6.8, 70
# iterations); the 6DOF flying it 157,280 kg (-0.01 %; 157,175 kg before session 12's pitch trim on the rate damping).
# 0.005 / 0.034 / 0.028 deg from X_BOUNDED, which stays the default: flown in the 6DOF (with the trim), X_CMD carries
# +399 kg in the design wind, +153 kg in 1.0 x Van69 and +428 kg with thrust +2 %, but -580 kg with thrust -2 % (the
# flyability case the Q_end bound stands for), whose PEG engagement Q rises from 1.62 to 1.93 kPa; a change of the
# flown default wants the Monte Carlo pair re-measured (README, trajectory design)
X_CMD = np.array([89.39350, 6.37114, 4.09781]) * DEG


def test_mission_default_shape_trades_mass_for_a_low_engagement_q(lfl_problem):
    # the bounded design: the optimum of `flightsim design --wind-scale 0.6 --qalpha-limit 2750` with the mission's
    # bound on Q at the end of phase 3 (PEG engagement) for the vehicle with thrust -2 % (design_q_end_max 30 psf =
    # 1,436 Pa, design_q_end_thrust_scale 0.98): X_CMD, and the mission file's default X_BOUNDED (session 10's). With
    # session 9's 60 psf bound the optimum on session 10's model was 89.382 / 6.160 / 6.308 deg (158,544 kg), whose
    # thrust -2 % flight in the full headwind engages PEG at 5.8 kPa and runs dry (README, trajectory design). Against
    # the unbounded optimum X_OPT (whose flatter path reaches PEG engagement at high Q with thrust -2 %) the bounded
    # design gives up mass for a lofted path: measured (session 12) Q_end with thrust -2 % 1,528 Pa at X_CMD (on the
    # bound; the quadratic penalty leaves it 92 Pa above) and 1,339 Pa at X_BOUNDED, against X_OPT's 20.3 kPa (whose
    # core then runs dry before insertion in the model), and nominally 373 / 335 Pa against 994 Pa, for 1.4 / 1.7 % of
    # the on-orbit mass (157,292 / 156,891 against 159,597 kg)
    from vehicles.loader import load_mission
    mis = load_mission("als")
    X = np.array([X_CMD, X_OPT, X_BOUNDED])
    r = lfl_problem.evaluate(X)
    # the lofted designs touch the flight-path bound (Earth-relative path past 90 deg, DesignProblem's penalty):
    # measured 1.9 / 2.8 kg of penalty against the 1.4-1.7 % of mass traded; X_OPT none
    assert np.all(r.status == 0) and r.flight_path_excess[1] == 0.0
    assert np.all(lfl_problem.flight_path_weight * r.flight_path_excess[[0, 2]] < 5.0)
    rd = lfl_problem.model.with_thrust_scale(mis.design_q_end_thrust_scale).run(lfl_problem.rows(X))
    # the optimum's bound holds to the penalty's give (w = 1e-2 per Pa^2 against dm/dQ_end ~ 1.9 kg/Pa: 92 Pa
    # measured at this bound, 25 Pa at 60 psf; 100 Pa allowed); the default lies below it
    assert 0.0 < rd.q_end_Pa[0] - mis.design_q_end_max_Pa < 100.0
    assert rd.q_end_Pa[2] < mis.design_q_end_max_Pa
    assert rd.q_end_Pa[1] > 2.0 * rd.q_end_Pa[0]
    assert r.q_end_Pa[0] < 0.7 * r.q_end_Pa[1]
    assert 0.98 * r.on_orbit_mass_kg[1] < r.on_orbit_mass_kg[0] < r.on_orbit_mass_kg[1]
    # the default gives up mass against the command's optimum (401 kg measured; the objective 317 kg, the Q_end
    # penalty of X_CMD's 92 Pa over the bound taken off)
    assert r.on_orbit_mass_kg[2] < r.on_orbit_mass_kg[0]
    F = lfl_problem.objective(X[[0, 2]])
    assert F[0] < F[1]


def test_command_design_agrees_with_the_sixdof():
    # issue 17.1's acceptance for the command users run (`flightsim design --wind-scale 0.6 --qalpha-limit 2750`, the
    # mission's Q_end bound): its design X_CMD predicted within 0.2 % of the 6DOF flying it from lift-off. Measured
    # (session 12): 157,291 kg predicted, 157,280 kg flown (+0.007 %; +0.074 % before session 12's pitch trim on the
    # rate damping); the mission's default X_BOUNDED 156,891 against 156,879 kg (+0.008 %; +0.083 % before the trim). History: session 10's model predicted X_BOUNDED 0.28 % above the 6DOF (157,205 kg):
    # perfect control of theta = gamma_air + alpha_cmd needs the law's own acceleration J theta'' (the gravity turn's
    # -0.014 to -0.018 deg/s^2 at 20-25 s, the Q-alpha limit's transients), which the 6DOF's loop flies and the
    # model's balance left out outside the kick-end blend (PredictiveModel(phase3_accel=True), session 11: 156,858 kg,
    # -0.064 %, then not the default: its design stopped on 'no decrease'). Session 12 made it the default with the
    # events that made its objective kink located: 156,891 kg (the law's acceleration no longer read across the
    # Q-alpha clip's start in the second after it, where a Taylor-extrapolated state fell on the other branch: a
    # 0.18 deg gimbal spike at 44.9 s). Error budget of what the model still leaves out (session 11): the 6DOF's
    # attitude lag in the kick-end blend (e_pitch to -0.047 deg at 19 s; the blend flown 0.08 s late moves the model
    # by 0.08 %), the alpha estimate's 0.013 deg residual at 20-60 s, < 0.03 % after 60 s: below 0.15 %, so the
    # acceptance's 0.2 % is the bound.
    from gnc.planning.design import _designed
    from runs.commands.design import build_model, design_problem
    from runs.wiring.ascent import fly_design
    from vehicles.loader import load_mission
    mis = load_mission("als")
    model = build_model("als", mis, 0.6, like_for_like=True)
    assert model.phase3_accel                            # the default of the design command's model
    problem = design_problem(model, mis, "bucket", 2750 * PSF_DEG, mis.design_q_end_max_Pa,
                             mis.design_q_end_thrust_scale)
    pr = problem.evaluate(X_CMD[None], record=True)
    traj = _designed(problem, X_CMD, pr)
    m6, note = fly_design(traj, wind_scale=0.6)
    assert m6 is not None and math.isfinite(m6), note
    assert abs(traj.on_orbit_mass_kg - m6) / m6 < 2e-3


def test_command_objective_is_smooth_at_its_design():
    # the objective `flightsim design --wind-scale 0.6 --qalpha-limit 2750` minimises (the Q_end bound on the thrust
    # -2 % model included), 201 points at 2e-4 deg along theta_f and alpha_1 about session 11's --law-accel stop point
    # (89.3987 / 6.3678 / 4.0680 deg): third differences measured (session 12) 0.009 / 0.017 kg. Before session 12
    # (the law's acceleration on, nothing else changed): 0.44 / 2.9 kg, the kinks that stopped that design on 'no
    # decrease' after 62 iterations: the atmosphere's top crossed by an RK stage (a jump of 4e-3 kg for 1e-13 deg), the
    # alpha command's rate differenced 1e-3 s ahead across the located start of the Q-alpha clip (a kink of 7e3
    # kg/deg in alpha_1), and the RK stages of the step before that start switching the law's branch on their own
    # predicted Q (the located start jumped 8e-5 s, the objective 3.2 kg, between theta_f 1e-5 deg apart). Bound 0.03
    # kg: the linear table nodes' O(dt^2) noise (test_objective_has_no_step_quantisation)
    from runs.commands.design import build_model, design_problem
    from vehicles.loader import load_mission
    mis = load_mission("als")
    p = design_problem(build_model("als", mis, 0.6, like_for_like=True), mis, "bucket", 2750 * PSF_DEG,
                       mis.design_q_end_max_Pa, mis.design_q_end_thrust_scale)
    x0 = np.array([89.3987, 6.3678, 4.0680]) * DEG
    n = 201
    for j in (0, 1):
        X = np.tile(x0, (n, 1))
        X[:, j] += (np.arange(n) - n // 2) * 2e-4 * DEG
        assert np.max(np.abs(np.diff(p.objective(X), 3))) < 0.03


def test_atmosphere_top_is_a_located_event(lfl_problem):
    # pressure and density step to zero at the atmosphere table's top (85.95 km, the 1962 option's 282,000 ft): phase
    # 4 ends a step where the trajectory crosses it (the quadratic crossing time; measured 0.6 mm below the top) and
    # the next step ends on the uncut 1-s grid from PEG engagement, so PEG's update times do not move
    m = lfl_problem.model
    atm_s = m._atm[0]
    h_top = atm_s[2] / (1.0 - atm_s[2] * atm_s[4])
    assert h_top == pytest.approx(282000 * 0.3048, abs=1.0)
    tr = lfl_problem.evaluate(X_OPT[None], record=True).trajectory(0)
    h, t, ph = tr["alt_m"], tr["t_s"], tr["phase"]
    k = int(np.argmin(np.abs(h - h_top)))
    assert ph[k] == 4 and abs(h[k] - h_top) < 0.01
    grid = lambda tt: abs((tt - m.t_peg_s) - round(tt - m.t_peg_s))      # noqa: E731
    assert grid(t[k]) > 1e-3                              # the crossing: off the grid
    assert grid(t[k - 1]) < 1e-9 and grid(t[k + 1]) < 1e-9
