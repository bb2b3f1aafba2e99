"""gnc: flight software (navigation, guidance, control) and trajectory planning.

Flight software sees only sensor outputs and its own estimates, never the truth state. It may import
``flightsim`` for constants, frames and models it carries on board (gravity, atmosphere, vehicle tables) but
never the executive's truth state. SI units inside.
"""

import flightsim  # noqa: F401,E402  (first: it points numba's cache at the current sources, flightsim/jitcache.py)
