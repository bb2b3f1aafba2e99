"""The re-planner's pieces for a built ascent (``replan_parts``): the library half of ``flightsim replan``
(``runs.commands.replan``), also used by the Monte Carlo's re-planning flights (``runs.wiring.mc_ascent``)."""

from __future__ import annotations

import numpy as np


def replan_parts(b, pad_fraction=0.0015, baseline_kg=None, tracking=True):
    """The re-planner's pieces for a built ascent ``b`` (``runs.wiring.ascent.build``): the predictive model in the
    design wind, the steering shape of the stored profile, the fuel pad (eq. 6.1-6.3: m_f,TDinit predicted for
    the pre-launch plan, baseline ``(1 - pad_fraction) m_f,TDinit`` unless given, t_winds where the design wind
    vanishes on the predicted trajectory). tracking: the model flies the blends of the flight software's default law
    (False: its former step law, ``gnc.guidance.atmospheric.STEP_LAW``). Returns (model, steering, pad, h_calm_m)."""
    from flightsim.constants import DEG
    from gnc.planning.replan import FuelPad, SteeringShape
    from runs.wiring.design import build_model
    # the re-plan's prediction keeps PEG engagement at the mission's peg_start (120 s, as before issue 20 made
    # Mission.peg_start_time the rule of `flightsim design` and the 6DOF): the re-planning stories of
    # tests/test_replan.py were found with it (h20 -> h17 note)
    model = build_model(b.vehicle, b.mission, b.design_scale, t_peg_s=b.mission.peg_start_s, tracking=tracking)
    sh = b.shape
    steering = SteeringShape(sh["theta_f_deg"] * DEG, sh["alpha1_deg"] * DEG, sh["alpha2_deg"] * DEG,
                             t_kick_s=b.t_kick)
    pr = model.run(steering.rows([b.qa_lim]), record=True)
    if pr.status[0] != 0:
        raise RuntimeError(f"the pre-launch plan is not inserted by the predictive simulation (status "
                           f"{pr.status[0]})")
    m_design = float(pr.on_orbit_mass_kg[0])
    h = pr.trajectory(0)
    wt = b.w_design.table()
    spd = np.hypot(wt.north_m_s, wt.east_m_s)
    h_calm = float(wt.alt_m[np.flatnonzero(spd > 1e-6)[-1] + 1]) if np.any(spd > 1e-6) else 0.0
    t_winds = float(np.interp(h_calm, h["alt_m"][h["phase"] >= 2], h["t_s"][h["phase"] >= 2]))
    base = m_design * (1.0 - pad_fraction) if baseline_kg is None else float(baseline_kg)
    return model, steering, FuelPad(m_design, base, t_winds), h_calm


def structure_limit_Pa_rad(vehicle="als"):
    """The structure's limit load as a Q-alpha [Pa rad]: the vehicle file's ``[structure] qalpha_design_limit`` (the
    A.L.S.: 2,750 psf-deg, under a 1.4 factor of safety to the 3,850 psf-deg capability); None when the file states
    none. vehicle: a name or path (``vehicles.loader``). The ceiling of the re-planned limit (``ReplanConfig.
    qa_ceiling``): a re-plan does not plan a flight into the factor of safety the gusts need."""
    from vehicles.loader import load_structure
    return load_structure(vehicle).qalpha_design_limit_Pa_rad

