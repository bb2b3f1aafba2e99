"""Minimum-propellant ascent of a project vehicle (``flightsim.vehicle.VehicleModel``) by direct collocation: the
true optimum of the translational model the predictive simulation (``gnc.planning.predictive``) flies, with the
steering free instead of parameterised.

Model (the predictive model's pitch-plane equations, term by term):

* state ``x = [X, Z, VX, VZ, m]``: planar inertial position and velocity [m, m/s] in the predictive kernel's frame
  (Earth centre at the origin, Z up and X downrange at the launch site at t = 0) and the mass [kg];
* gravitation ``-mu r / |r|^3`` relieved by ``u^2 / |r|^2 r`` (the Earth-rotation velocity across the pitch plane,
  ``u = omega R cos(lat) cos(Az)``, is kept by the vehicle), atmosphere rotating with the in-plane Earth rate
  ``omega cos(lat) sin(Az)``, the wind profile's component along the launch azimuth (tailwind positive) along the
  local horizontal;
* controls ``u = [theta, delta]``: the inertial angle of the body x axis from X [rad] and the common nozzle deflection
  of every running engine group about its installed cant [rad]. The moment balance of the predictive model (thrust
  moment about the moving centre of mass + aerodynamic moment = 0: trimmed flight, no pitch acceleration) is a path
  equality, the gimbal range a bound, so the thrust direction (cant + deflection) follows from the attitude as in
  the predictive model;
* engine groups: thrust ``n T_vac - p(h) n A_exit``, constant mass flow; mass properties (centre of mass) of the
  attached elements from their tables at the propellant left at time t (constant flows: propellant is a function
  of time);
* aerodynamics: axial and normal force from CA, CN, xcp on (Mach, angle of attack) of the configuration in use,
  CD on Mach, the angle of attack ``alpha = atan2(w_b, u_b)`` of the air-relative velocity (nose above the
  velocity positive, as ``gnc.planning.predictive``);
* events: one phase per jettison. An element flagged ``jettison_on_depletion`` ends a phase at its depletion time
  (fixed by its propellant and flow); the declared :class:`~gnc.planning.ocp.core.Linkage` drops its dry mass
  (``jump={"m": -dry}``) and the next phase uses its ``aero_config_after_jettison``;
* the vertical rise: the thrust resultant along the local vertical until the altitude ``h_tower_m``;
* path constraints: ``|qbar alpha| <= Qalpha_lim`` (from the tower to ``qalpha_until_s``; ``None``: the whole
  flight), ``|alpha| <= alpha_max`` until ``alpha_max_until_s``;
* target: an orbit of perigee radius ``rp`` and apogee radius ``ra`` entered at perigee
  (:func:`gnc.planning.ocp.orbits.apsides` on the 3-D state ``r = (X, 0, Z)``, ``v = (VX, u, VZ)``, plus
  ``|r| = rp``); objective: the largest final mass.

Tables are the vehicle's own, so the NLP is twice differentiable: the piecewise-linear tables (aerodynamics on
Mach and angle of attack, wind) are CasADi B-splines with the ``smooth_linear`` algorithm on the tables' own
breakpoints (exactly linear except within ``SMOOTH_FRAC / 2`` of an interval from a breakpoint, where the corner is
rounded); the atmosphere's log-linear table (sampled every 250 m) and the centre of mass of the attached elements
(sampled every 0.5 s) are cubic B-splines. The atmosphere above its table top (where the predictive model sets
the density to zero) continues with ln rho and ln p falling 1 per km. ``tests/test_ocp_vehicle_ascent.py`` flies
the predictive model's recorded controls through these equations and lands on the predictive model's state.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import casadi as ca
import numpy as np

from flightsim.errors import InputError, check_positive, check_range

from .core import Linkage, Phase, Problem, Solution, solve_adaptive
from .orbits import apsides

STATE_NAMES = ("X", "Z", "VX", "VZ", "m")
SMOOTH_FRAC = 0.1       # piecewise-linear tables: corners rounded over this fraction of the adjacent intervals
CONTROL_NAMES = ("theta", "delta")


def _spline1(name, x, y):
    return ca.interpolant(name, "bspline", [np.asarray(x, float)], np.asarray(y, float))

@dataclass
class PhaseInfo:
    """One collocation phase: name, time span [s] (end None: free), attached elements, aero configuration."""
    name: str
    t0: float
    t1: float | None
    attached: tuple
    aero: int
    rise: bool = False


class VehicleAscent:
    """Builder of the minimum-propellant ascent problem of a project vehicle (module docstring).

    vehicle: flightsim.vehicle.VehicleModel; mu [m^3/s^2], radius_m (sphere), omega_rad_s; lat_rad, azimuth_rad
    (launch site and pitch plane); atmosphere: object with ``table(dh)`` (flightsim.atmosphere); wind: None or a
    flightsim.wind model with ``table()`` (its scale applied); rp_m, ra_m: target perigee/apogee radii [m];
    h_tower_m: end of the vertical rise [m]; qalpha_limit_Pa_rad; qalpha_until_s: the Q-alpha limit applies until
    this time (None: the whole flight); alpha_max_rad and alpha_max_until_s (None: no angle-of-attack bound);
    extra_breaks_s: further phase boundaries at fixed times (e.g. the predictive model's PEG engagement);
    intervals: mesh intervals per second of phase (rounded, at least 3); degree: LGR degree.
    """

    def __init__(self, vehicle, *, mu, radius_m, omega_rad_s, lat_rad, azimuth_rad, atmosphere, wind=None,
                 rp_m, ra_m, h_tower_m, qalpha_limit_Pa_rad, qalpha_until_s=None, alpha_max_rad=None,
                 alpha_max_until_s=None, extra_breaks_s=(), intervals_per_s=0.12, degree=4):
        self.vehicle = vehicle
        self.mu = check_positive("mu", mu)
        self.R = check_positive("radius_m", radius_m)
        self.omega = float(omega_rad_s)
        self.lat, self.az = float(lat_rad), float(azimuth_rad)
        self.omn = self.omega * math.cos(self.lat) * math.sin(self.az)
        self.u_cross = self.omega * self.R * math.cos(self.lat) * math.cos(self.az)
        if not (self.R < rp_m <= ra_m):
            raise InputError("rp_m, ra_m", (rp_m, ra_m), "radius < rp <= ra")
        self.rp, self.ra = float(rp_m), float(ra_m)
        self.h_tower = check_range("h_tower_m", h_tower_m, 1.0, 5000.0)
        self.qa_lim = check_positive("qalpha_limit_Pa_rad", qalpha_limit_Pa_rad)
        self.qa_until = None if qalpha_until_s is None else float(qalpha_until_s)
        self.a_max = None if alpha_max_rad is None else check_range("alpha_max_rad", alpha_max_rad, 0.0, math.pi)
        self.a_max_until = None if alpha_max_until_s is None else float(alpha_max_until_s)
        self.intervals_per_s = check_positive("intervals_per_s", intervals_per_s)
        self.degree = int(degree)
        self._build_tables(atmosphere, wind)
        self._build_schedule(extra_breaks_s)

    # ------------------------------------------------------------------ data from the vehicle and environment
    def _build_tables(self, atmosphere, wind):
        veh = self.vehicle
        # atmosphere: the predictive model's log-linear table in x = h / (1 + h / r0), sampled on geometric h
        tab = atmosphere.table(50.0)
        r0inv = 0.0 if math.isinf(tab.r0_m) else 1.0 / tab.r0_m
        xg = tab.h0_m + tab.dh_m * np.arange(tab.n)
        h_top = tab.x_top_m / (1.0 - tab.x_top_m * r0inv)
        h_bot = xg[0] / (1.0 - xg[0] * r0inv)
        h = np.arange(math.ceil(h_bot / 250.0) * 250.0, h_top, 250.0)
        x = h / (1.0 + h * r0inv)
        lp = np.interp(x, xg, np.log(tab.p))
        lr = np.interp(x, xg, np.log(tab.rho))
        a = np.interp(x, xg, tab.a)
        he = h[-1] + np.arange(1, 101) * 2e3           # above the table: ln p, ln rho fall 1 per km
        h = np.concatenate([h, he])
        lp = np.concatenate([lp, lp[-1] - (he - he[0] + 2e3) / 1e3])
        lr = np.concatenate([lr, lr[-1] - (he - he[0] + 2e3) / 1e3])
        a = np.concatenate([a, np.full(he.size, a[-1])])
        self.h_table_top_m = float(h_top)
        self._h_range = (float(h[0]), float(h[-1]))     # B-splines are zero outside their grid: clamp to it
        self._lnp, self._lnrho, self._a = _spline1("lnp", h, lp), _spline1("lnrho", h, lr), _spline1("a", h, a)
        # wind along the launch azimuth (tailwind positive), zero above the profile, constant below it
        if wind is None:
            self._wind = None
        else:
            wt = wind.table()
            tail = wt.north_m_s * math.cos(self.az) + wt.east_m_s * math.sin(self.az)
            wa = np.asarray(wt.alt_m, float)
            # the profile's breakpoints, zero one breakpoint spacing above its top (predictive: zero above it)
            hw = np.concatenate([wa, [wa[-1] + 1e3, wa[-1] + 1e5]])
            vw = np.concatenate([tail, [0.0, 0.0]])
            self._wind = ca.interpolant("wind", "bspline", [hw], vw, {"algorithm": "smooth_linear",
                                                                        "smooth_linear_frac": SMOOTH_FRAC})
            self._wind_range = (float(hw[0]), float(hw[-1]))
        # engine groups
        gs = veh.engine_groups
        if not gs:
            raise InputError(f"vehicle '{veh.name}'.engine_groups", 0, ">= 1 engine group")
        self.groups = [dict(el=g.element, T=g.n_engines * g.thrust_vac_N, mdot=g.n_engines * g.mdot_kg_s,
                            A=g.n_engines * g.exit_area_m2, x=float(g.position_m[0]), z=float(g.position_m[2]),
                            cant=float(g.cant_pitch_rad), lim=float(g.gimbal_limit_rad)) for g in gs]
        self.gimbal_lim = min(g["lim"] for g in self.groups)
        # aerodynamic configurations: signed angle of attack (CA, xcp even, CN odd), on the tables' own
        # breakpoints, linear with smoothed corners (CasADi 'smooth_linear' B-spline)
        self._aero = []
        sl = {"algorithm": "smooth_linear", "smooth_linear_frac": SMOOTH_FRAC}
        for cfg in veh.aero_configs:
            al = np.asarray(cfg.alpha_rad, float)
            if al[0] != 0.0:
                raise InputError(f"aero '{cfg.name}'.alpha", float(al[0]), "a table starting at 0 deg")
            mg = np.asarray(cfg.mach, float)
            a_s = np.concatenate([-al[:0:-1], al])
            sgn = np.sign(a_s)[None, :]

            def mirror(T, odd=False):
                T = np.asarray(T, float)
                M = np.concatenate([T[:, :0:-1], T], axis=1)
                return M * sgn if odd else M
            grid = [mg, a_s]
            CD = np.asarray(cfg.CD, float)
            self._aero.append(dict(
                S=cfg.S_ref_m2, mach_hi=float(mg[-1]), alpha_hi=float(al[-1]),
                CA=ca.interpolant(f"CA_{cfg.name}", "bspline", grid, mirror(cfg.CA).ravel("F"), sl),
                CN=ca.interpolant(f"CN_{cfg.name}", "bspline", grid, mirror(cfg.CN, True).ravel("F"), sl),
                XC=ca.interpolant(f"XC_{cfg.name}", "bspline", grid, mirror(cfg.xcp_m).ravel("F"), sl),
                CD=ca.interpolant(f"CD_{cfg.name}", "bspline", [mg], CD, sl) if np.any(CD != 0.0) else None))

    def _build_schedule(self, extra_breaks):
        veh = self.vehicle
        els = veh.elements
        nE = len(els)
        self.prop0 = np.array([e.prop_initial_kg for e in els])
        self.mdot_e = np.zeros(nE)
        for g in self.groups:
            self.mdot_e[g["el"]] += g["mdot"]
        with np.errstate(divide="ignore"):
            self.t_dep = np.where(self.mdot_e > 0, self.prop0 / np.where(self.mdot_e > 0, self.mdot_e, 1.0), np.inf)
        self.m0 = float(sum(np.interp(self.prop0[e], els[e].prop_kg, els[e].props[:, 0]) for e in range(nE)))
        # jettison events in time order
        att = [True] * nE
        aero = 0
        events = sorted((self.t_dep[e], e) for e in range(nE) if els[e].jettison_on_depletion and
                        math.isfinite(self.t_dep[e]))
        breaks = sorted([(float(t), None) for t in extra_breaks] + [(float(t), e) for t, e in events])
        t_burnout = max(self.t_dep[e] for e in range(nE) if math.isfinite(self.t_dep[e]) and
                        not els[e].jettison_on_depletion) if any(
            math.isfinite(self.t_dep[e]) and not els[e].jettison_on_depletion for e in range(nE)) else math.inf
        self.t_burnout = float(t_burnout)
        phases = [PhaseInfo("rise", 0.0, None, tuple(att), aero, rise=True)]
        t = 0.0
        self.drops = []                    # (phase name ending at the drop, element index, element name, dry kg)
        for tb, e in breaks:
            name = f"to_{els[e].name}_jettison" if e is not None else f"to_{tb:g}s"
            phases.append(PhaseInfo(name, t, tb, tuple(att), aero))
            if e is not None:
                self.drops.append((name, e, els[e].name, float(np.interp(0.0, els[e].prop_kg, els[e].props[:, 0]))))
                att[e] = False
                if els[e].aero_config_after_jettison >= 0:
                    aero = int(els[e].aero_config_after_jettison)
            t = tb
        phases.append(PhaseInfo("to_orbit", t, None, tuple(att), aero))
        self.phases_info = phases
        # centre-of-mass tables on time per attached set (propellant as a function of time)
        self._cg = {}
        for p in phases:
            key = p.attached
            if key in self._cg:
                continue
            tt = np.arange(0.0, min(self.t_burnout, 5000.0) + 20.0, 0.5)
            m = np.zeros_like(tt)
            sx = np.zeros_like(tt)
            sz = np.zeros_like(tt)
            for e in range(nE):
                if not key[e]:
                    continue
                pe = np.clip(self.prop0[e] - self.mdot_e[e] * tt, 0.0, None)
                m += np.interp(pe, els[e].prop_kg, els[e].props[:, 0])
                sx += np.interp(pe, els[e].prop_kg, els[e].props[:, 1])
                sz += np.interp(pe, els[e].prop_kg, els[e].props[:, 3])
            self._cg[key] = (_spline1("cx", tt, sx / m), _spline1("cz", tt, sz / m), (float(tt[0]), float(tt[-1])))

    # ------------------------------------------------------------------ the model
    def _terms(self, x, u, t, info: PhaseInfo):
        """Dictionary of the model's quantities (CasADi SX or numbers)."""
        X, Z, VX, VZ, m = x[0], x[1], x[2], x[3], x[4]
        th, dl = u[0], u[1]
        r = ca.sqrt(X * X + Z * Z)
        h = r - self.R
        ux, uz = X / r, Z / r
        ex, ez = uz, -ux
        k = -self.mu / r ** 3 + self.u_cross ** 2 / r ** 2
        VXr, VZr = VX - self.omn * Z, VZ + self.omn * X
        # every table argument clamped to its grid (CasADi's B-splines return 0 outside it)
        hc = ca.fmin(ca.fmax(h, self._h_range[0]), self._h_range[1])
        wt = self._wind(ca.fmin(ca.fmax(h, self._wind_range[0]), self._wind_range[1])) \
            if self._wind is not None else 0.0
        vaX, vaZ = VXr - wt * ex, VZr - wt * ez
        Va2 = vaX * vaX + vaZ * vaZ + 1e-6
        Va = ca.sqrt(Va2)
        rho = ca.exp(self._lnrho(hc))
        p_a = ca.exp(self._lnp(hc))
        qbar = 0.5 * rho * Va2
        mach = Va / self._a(hc)
        bxX, bxZ = ca.cos(th), ca.sin(th)
        bzX, bzZ = bxZ, -bxX
        ub = vaX * bxX + vaZ * bxZ
        wb = vaX * bzX + vaZ * bzZ
        alpha = ca.atan2(wb, ub + 1e-3)     # regular at rest on the pad (Va = 0); bias < 1e-5 rad above 10 m/s
        ae = self._aero[info.aero]
        mc = ca.fmin(mach, ae["mach_hi"])
        arg = ca.vertcat(mc, ca.fmin(ca.fmax(alpha, -ae["alpha_hi"]), ae["alpha_hi"]))
        CA, CN, xcp = ae["CA"](arg), ae["CN"](arg), ae["XC"](arg)
        qS = qbar * ae["S"]
        Fxa, Fza = -qS * CA, -qS * CN
        if ae["CD"] is not None:
            CD = ae["CD"](mc)
            Fxa, Fza = Fxa - qS * CD * ub / Va, Fza - qS * CD * wb / Va
        cxf, czf, (t_lo, t_hi) = self._cg[info.attached]
        tc = ca.fmin(ca.fmax(t, t_lo), t_hi)
        cx, cz = cxf(tc), czf(tc)
        Ma = (-cz) * Fxa - (xcp - cx) * Fza
        Fxt = Fzt = Mt = 0.0
        mdot = 0.0
        Ttot = 0.0
        for g in self.groups:
            if not info.attached[g["el"]]:
                continue
            Tg = ca.fmax(g["T"] - p_a * g["A"], 0.0)
            c = g["cant"] + dl
            Fxt += Tg * ca.cos(c)
            Fzt += Tg * ca.sin(c)
            Mt += Tg * ((g["z"] - cz) * ca.cos(c) - (g["x"] - cx) * ca.sin(c))
            mdot += g["mdot"]
            Ttot += g["T"]
        Fx, Fz = Fxa + Fxt, Fza + Fzt
        aX = (Fx * bxX + Fz * bzX) / m + k * X
        aZ = (Fx * bxZ + Fz * bzZ) / m + k * Z
        tX, tZ = Fxt * bxX + Fzt * bzX, Fxt * bxZ + Fzt * bzZ
        return dict(xdot=ca.vertcat(VX, VZ, aX, aZ, -mdot), h=h, qbar=qbar, alpha=alpha, mach=mach,
                    moment=Mt + Ma, Tref=Ttot, thrust_horiz=tX * ex + tZ * ez, thrust_vert=tX * ux + tZ * uz,
                    phi=ca.atan2(X, Z), gamma_air=ca.atan2(vaX * ux + vaZ * uz, vaX * ex + vaZ * ez))

    def dynamics(self, info):
        return lambda x, u, t, w, c: self._terms(x, u, t, info)["xdot"]

    def _path(self, info, fixed):
        def path(x, u, t, w, c):
            d = self._terms(x, u, t, info)
            out = [(d["moment"] / (d["Tref"] * 10.0), 0.0, 0.0)]
            if fixed:
                out.append((u[0] - self.fixed_attitude(t), 0.0, 0.0))
            elif info.rise:
                out.append((d["thrust_horiz"] / d["Tref"], 0.0, 0.0))
            if not info.rise and not fixed:        # a given attitude: the limits were the design's to meet
                if self.qa_until is None or info.t0 < self.qa_until - 1e-9:
                    out.append((d["qbar"] * d["alpha"] / self.qa_lim, -1.0, 1.0))
                if self.a_max is not None and (self.a_max_until is None or info.t0 < self.a_max_until - 1e-9):
                    out.append((d["alpha"] / self.a_max, -1.0, 1.0))
            return out
        return path

    # ------------------------------------------------------------------ the problem
    fixed_attitude = None
    fixed_until = -math.inf

    def problem(self, guess=None, fixed_attitude=None, fixed_until_s=None) -> Problem:
        """The collocation problem. guess: optional callable ``guess(t) -> (x (5, n), u (2, n))`` on absolute
        times (e.g. a predictive-model trajectory). fixed_attitude / fixed_until_s: a CasADi function of t [s]
        the body attitude theta must follow in every phase ending by fixed_until_s (the vertical-rise constraint
        is then replaced by it): the parameterised steering flown in the same model."""
        self.fixed_attitude = fixed_attitude
        self.fixed_until = -math.inf if fixed_until_s is None else float(fixed_until_s)
        xs = [1e6, 1e6, 1e3, 1e3, 1e6]
        big = 10.0 * self.R
        phases = []
        t_rise_guess = 8.0
        for k, info in enumerate(self.phases_info):
            if info.rise:
                dur, dg = (1.0, 60.0), t_rise_guess
            elif info.t1 is not None:
                span = info.t1 - (info.t0 if k > 1 else t_rise_guess)
                dur, dg = (0.0, info.t1), span
            else:
                dur, dg = (1.0, self.t_burnout - info.t0), max(self.t_burnout - info.t0 - 20.0, 10.0)
            n_int = max(3, int(round(dg * self.intervals_per_s)))
            if info.rise:
                n_int = 3
            x0 = None
            if k == 0:
                x0 = [0.0, self.R, self.omn * self.R, 0.0, self.m0]
            fin = []
            if info.rise:
                fin.append(lambda x, w, c: [((ca.sqrt(x[0] ** 2 + x[1] ** 2) - self.R) / self.h_tower - 1.0,
                                             0.0, 0.0)])
            if k == len(self.phases_info) - 1:
                fin.append(self._orbit_constraint)
            fixed = self.fixed_attitude is not None and (info.rise or (info.t1 is not None and
                                                                       info.t1 <= self.fixed_until + 1e-9))
            path = self._path(info, fixed)
            ph = Phase(info.name, 5, 2, self.dynamics(info), dur, n_intervals=n_int, degree=self.degree,
                       x_lb=[-big, -big, -2e4, -2e4, 1.0], x_ub=[big, big, 2e4, 2e4, self.m0 * 1.01],
                       u_lb=[-math.pi, -self.gimbal_lim], u_ub=[1.5 * math.pi, self.gimbal_lim],
                       x_scale=xs, u_scale=[1.0, 0.1], duration_scale=100.0, path=path,
                       x0_lb=x0, x0_ub=x0, final=fin, duration_guess=dg,
                       state_names=STATE_NAMES, control_names=CONTROL_NAMES)
            if guess is not None:
                ph.guess = self._phase_guess(guess, k)
            phases.append(ph)
        links = []
        for k in range(len(phases) - 1):
            jump = {}
            for name, e, ename, dry in self.drops:
                if name == phases[k].name:
                    jump["m"] = -dry
            links.append(Linkage(phases[k].name, phases[k + 1].name, jump=jump))
        breaks = [(k, info.t1) for k, info in enumerate(self.phases_info) if info.t1 is not None]

        def events(B, w, c):
            return [((B[k]["tf"] - tb) / 100.0, 0.0, 0.0) for k, tb in breaks]
        return Problem(phases, objective=lambda B, w, c: -B[-1]["xf"][4] / 1e5, events=events, linkages=links)

    def _orbit_constraint(self, x, w, c):
        r = ca.vertcat(x[0], 0.0, x[1])
        v = ca.vertcat(x[2], self.u_cross, x[3])
        out = apsides(r, v, self.mu, self.rp, self.ra)
        out.append((ca.sqrt(x[0] ** 2 + x[1] ** 2) / self.rp - 1.0, 0.0, 0.0))
        return out

    def _phase_guess(self, guess, k):
        def g(s, k=k):
            t0, t1 = self._guess_span[k]
            return guess(t0 + np.asarray(s, float) * (t1 - t0))
        return g

    def set_guess_spans(self, spans):
        """Phase time spans [(t0, t1), ...] of the guess trajectory (used by Phase.guess)."""
        self._guess_span = list(spans)
        return self

    # ------------------------------------------------------------------ solving and results
    def solve(self, problem: Problem, method="lgr", tol=1e-6, ipopt_options=None, max_iterations=5):
        opts = {"tol": 1e-9, "max_iter": 3000}
        opts.update(ipopt_options or {})
        return solve_adaptive(problem, method=method, tol=tol, ipopt_options=opts, max_iterations=max_iterations)

    def histories(self, sol: Solution, problem: Problem, n_per_phase=200) -> dict:
        """Time histories (SI, rad) of a solution, on a fine grid: t, altitude, speed, theta (local pitch),
        alpha, qbar, Q-alpha, nozzle deflection, mass, phase index."""
        out = {k: [] for k in ("t_s", "alt_m", "v_inertial_m_s", "theta_local_rad", "alpha_rad", "qbar_Pa",
                               "qalpha_Pa_rad", "delta_rad", "mass_kg", "gamma_air_rad", "mach", "phase")}
        xs, us, ts = ca.SX.sym("x", 5), ca.SX.sym("u", 2), ca.SX.sym("t")
        for k, (info, res) in enumerate(zip(self.phases_info, sol.phases)):
            d = self._terms(xs, us, ts, info)
            F = ca.Function("h", [xs, us, ts], [d["h"], d["qbar"], d["alpha"], d["phi"], d["gamma_air"], d["mach"]])
            tq = np.linspace(res.t[0], res.t[-1], n_per_phase)
            X = res.state_at(tq)
            U = res.control_at(tq)
            for j, t in enumerate(tq):
                h, q, a, phi, ga, mach = (float(v) for v in F(X[:, j], U[:, j], t))
                out["t_s"].append(t)
                out["alt_m"].append(h)
                out["v_inertial_m_s"].append(math.hypot(X[2, j], X[3, j]))
                out["theta_local_rad"].append(U[0, j] + phi)
                out["alpha_rad"].append(a)
                out["qbar_Pa"].append(q)
                out["qalpha_Pa_rad"].append(q * a)
                out["delta_rad"].append(U[1, j])
                out["mass_kg"].append(X[4, j])
                out["gamma_air_rad"].append(ga)
                out["mach"].append(mach)
                out["phase"].append(k)
        return {k: np.asarray(v) for k, v in out.items()}

    def node_extremes(self, sol: Solution) -> dict:
        """Largest |Q-alpha| [Pa rad] and |alpha| at the collocation nodes of the constrained phases."""
        xs, us, ts = ca.SX.sym("x", 5), ca.SX.sym("u", 2), ca.SX.sym("t")
        qa = 0.0
        for info, res in zip(self.phases_info, sol.phases):
            if info.rise or not (self.qa_until is None or info.t0 < self.qa_until - 1e-9):
                continue
            d = self._terms(xs, us, ts, info)
            F = ca.Function("q", [xs, us, ts], [d["qbar"] * d["alpha"]])
            nc = res.u.shape[1] if sol.method == "hs" else res.u.shape[1] - 1
            for j in range(nc):
                qa = max(qa, abs(float(F(res.x[:, j], res.u[:, j], res.t[j]))))
        return dict(max_node_qalpha_Pa_rad=qa)

    def orbit_of(self, x) -> dict:
        """Perigee and apogee altitudes [m] and flight-path angle [rad] of a final state (3-D embedding)."""
        r = np.array([x[0], 0.0, x[1]])
        v = np.array([x[2], self.u_cross, x[3]])
        rn, vn = np.linalg.norm(r), np.linalg.norm(v)
        eps = 0.5 * vn ** 2 - self.mu / rn
        a = -self.mu / (2 * eps)
        hv = np.cross(r, v)
        e = math.sqrt(max(0.0, 1 + 2 * eps * (hv @ hv) / self.mu ** 2))
        return dict(perigee_alt_m=a * (1 - e) - self.R, apogee_alt_m=a * (1 + e) - self.R,
                    radius_alt_m=rn - self.R, flight_path_rad=math.asin(float(r @ v) / (rn * vn)))
