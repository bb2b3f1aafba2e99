"""flightsim: the truth side of the toolkit.

The world (Earth, atmosphere, winds), the vehicle's physics (mass properties, propulsion, aerodynamics), the
fixed-step batched 6DOF executive and the sensor models. Nothing in this package imports ``gnc`` (flight
software) or ``matplotlib`` (plots); ``tests/test_layering.py`` enforces both rules.

SI units everywhere inside: m, kg, s, N, rad, Pa, K.
"""

__version__ = "0.1.0"

from flightsim import jitcache as _jitcache

NUMBA_CACHE = _jitcache.configure()   # compiled code keyed on all sources (flightsim/jitcache.py)
