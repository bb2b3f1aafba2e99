"""Typed messages between the blocks of the flight software (numba records, one per run).

A block reads the messages of the blocks before it and fills its own; fields are read by name (``nav.alt``,
``cmd.theta_cmd``), never by position. Each message is a structured dtype, so the same record is a numba Record
inside compiled code and a ``numpy.void`` (a view into its array) in Python. ``new(dtype, n)`` makes a batch.

Per-group fields have the fixed length ``G_MAX`` (a compiled record has a fixed size); the first G entries are
used (``gnc.fsw.atmospheric_phases`` refuses vehicles with more groups).

Units SI; vectors ``_I`` inertial (ECI), ``_N`` local north-east-down, ``_B`` body.
"""

from __future__ import annotations

import numpy as np

G_MAX = 12
"""Largest number of engine groups, and of actuators (gimbals), a compiled flight software handles."""


def _dt(fields):
    return np.dtype(fields, align=True)


NAV = _dt([
    ("r_I", "f8", (3,)), ("v_I", "f8", (3,)),           # navigated inertial state [m, m/s]
    ("dv_I", "f8", (3,)),                              # sensed velocity increment of the frame, ECI [m/s]
    ("C_BI", "f8", (3, 3)), ("C_BN", "f8", (3, 3)),    # attitude (v_B = C v_I) and body from NED
    ("v_N", "f8", (3,)),                               # Earth-relative velocity in NED [m/s]
    ("dv_N", "f8", (3,)),                              # sensed increment of the frame in NED [m/s]
    ("dphi_B", "f8", (3,)),                            # body rotation over the frame [rad]
    ("alt", "f8"), ("h_rise", "f8"),                   # altitude above the ellipsoid, above the pad [m]
    ("theta", "f8"),                                   # pitch attitude in the launch plane [rad]
])
"""Navigated state (block ``navigation``)."""

ONBOARD = _dt([
    ("m", "f8"), ("cg", "f8", (3,)), ("J", "f8", (3,)),       # scheduled mass [kg], centre of mass [m], inertia
    ("cfg", "i8"),                                            # aerodynamic configuration index
    ("p_amb", "f8"), ("rho", "f8"), ("a_snd", "f8"),          # onboard atmosphere at the navigated altitude
    ("n_groups", "i8"), ("n_act", "i8"),                      # engine groups, actuators (gimbals)
    ("thrust", "f8", (G_MAX,)),                               # thrust per actuator [N] (0 if not running)
    ("dx", "f8", (G_MAX,)), ("dz", "f8", (G_MAX,)),           # its mount point minus centre of mass [m]
    ("cant", "f8", (G_MAX,)),                                 # installed pitch cant [rad]
    ("dy", "f8", (G_MAX,)),                                   # mount point minus centre of mass, y [m]
    ("act_g", "i8", (G_MAX,)),                                # engine group of each actuator
    ("F_thr", "f8", (3,)), ("M_thr", "f8", (3,)),             # modelled thrust force, moment (body) [N, N m]
    ("eps_T", "f8"),                                          # angle of the trimmed resultant towards +z_B [rad]
    ("separated", "b1"), ("t_sep", "f8"),                     # booster separation detected, its time [s]
    ("sep_event", "b1"),                                      # detected in this frame
    ("Jxz", "f8"),                                            # scheduled product of inertia J_xz [kg m^2]
    ("trim_ok", "b1"), ("trim_d", "f8"), ("trim_b", "f8"),    # pitch_trim_s of these lines, set: (delta, b_y)
    ("k_damp", "f8", (3,)),                                   # rate damping: M_k = k_damp[k] rho V w_k [N m]
])
"""Onboard model at the navigated state (block ``onboard``). trim_ok, trim_d, trim_b: the trim of this frame's
thrust lines (``gnc.control.attitude.pitch_trim_s`` of thrust, dx, dz, cant, n_act), which the control block reads
instead of solving it again; a block that fills the message without it leaves trim_ok False (a block that changes
the lines after the project's onboard block must set it False)."""

AIR = _dt([
    ("F_aero", "f8", (3,)),                     # estimated aerodynamic force, body [N]
    ("alpha_att", "f8"),                        # attitude (no-wind) angle of attack [rad]
    ("alpha_in", "f8"),                         # blended aerodynamic / attitude angle of attack [rad]
    ("mach", "f8"), ("weight", "f8"),           # Mach; weight of the aerodynamic solution in [0, 1]
    ("wind_raw", "f8", (3,)),                   # this frame's wind solution (blended), NED [m/s]
])
"""Air data (block ``air_data``)."""

EST = _dt([
    ("alpha_hat", "f8"), ("q_hat", "f8"),       # estimated angle of attack [rad], dynamic pressure [Pa]
    ("w_hat", "f8", (3,)),                      # estimated body rate [rad/s]
    ("wind", "f8", (3,)),                       # estimated wind, NED [m/s]
    ("u_acc_N", "f8", (3,)),                    # filtered acceleration direction, NED (not unit)
    ("acc_valid", "b1"),                        # the direction filter has been initialised
    ("acc_pitch", "f8"),                        # its elevation in the launch plane [rad]
    ("e_acc", "f8"),                            # pitch (body y) error towards the stored profile [rad]
    ("gamma", "f8"),                            # Earth-relative flight-path angle in the launch plane [rad]
    ("theta_T", "f8"),                          # pitch attitude of the trimmed thrust axis (theta - eps_T) [rad]
    ("M_aero", "f8", (3,)),                     # estimated aerodynamic moment about the centre of mass, body [N m]
])
"""Estimates (block ``estimators``)."""

CMD = _dt([
    ("phase", "f8"),                            # 1 rise, 2 kick, 3 steer, 4 exoatmospheric
    ("theta_cmd", "f8"),                        # commanded pitch attitude of the thrust axis [rad]
    ("e_pitch", "f8"),                          # pitch error handed to the attitude loop [rad]
    ("w_ff", "f8"),                             # pitch-rate feed-forward [rad/s]
    ("a_ff", "f8"),                             # pitch angular-acceleration feed-forward [rad/s^2]
    ("alpha_lim", "f8"), ("load_relief", "b1"),
    ("steer_dir", "b1"),                        # True: point the thrust along u_I (phase 4), else attitude
    ("u_I", "f8", (3,)),                        # commanded thrust direction, ECI unit vector
    ("engine_on", "b1"),                        # False: cut every engine
    ("cutoff_time", "f8"),                      # precise cutoff time inside the coming frame [s] (NaN: none)
    ("stop", "b1"),                             # end the trajectory
    ("yaw_relief", "b1"),                       # phase 3: the yaw error is the sideslip relief's (below)
    ("beta_hat", "f8"), ("beta_lim", "f8"),     # estimated sideslip and its relief limit [rad]
    ("yr_rate", "f8"), ("yr_acc", "f8"),        # rate [rad/s], acceleration [rad/s^2] and size [rad] limits
    ("yr_max", "f8"),                           # of the sideslip relief's yaw offset
    ("yr_lead", "f8"), ("yr_tau", "f8"),        # its lead time [s] and rate-filter time constant [s]
    ("yr_follow", "f8"),                        # weight of the velocity-following yaw before PEG [0, 1]
    ("beta_vf", "f8"),                          # the sideslip it follows [rad] (held wind estimate)
    ("vf_wind", "f8", (3,)), ("vf_held", "b1"), # that held wind estimate [m/s, NED] and whether it is held
])
"""Guidance command (guidance blocks; phase 4 may be a user's block)."""

EVENTS = _dt([("kick", "b1"), ("steer", "b1"), ("exo", "b1"), ("load_relief", "b1")])
"""Mode switches of this frame (declared in ``gnc.fsw.atmospheric_phases.PHASE_EVENTS``)."""


def new(dtype: np.dtype, n: int) -> np.ndarray:
    """(n,) zeroed records of a message dtype."""
    return np.zeros(n, dtype)


def record(dtype: np.dtype) -> np.record:
    """One zeroed record with attribute access in Python (``r.alt``), a view of its own (1,) array; compiled
    blocks accept it and write into it."""
    return np.zeros(1, dtype).view(np.recarray)[0]
