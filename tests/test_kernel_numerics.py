"""The kernel's fast elementary functions and table rows equal the library functions to round-off.

They replace math.exp / math.cos / math.sin on the hot path (flightsim/kernel.py): a wrong coefficient would shift
every trajectory, so they are compared with the library over and beyond their polynomial ranges.
"""

import math

import numpy as np
import pytest

from flightsim import frames as F
from flightsim import kernel as K
from flightsim.atmosphere import US76
from flightsim.constants import WGS84_A, WGS84_F
from flightsim.sim import _pack_atmosphere


def test_exp_small_equals_exp():
    z = np.concatenate([np.linspace(-0.012, 0.012, 4001), [-0.5, 0.3, 2.0]])   # both branches
    got = np.array([K._exp_small.py_func(v) for v in z])
    assert np.max(np.abs(got / np.exp(z) - 1.0)) < 4e-16


def test_cos_sin_small_equal_cos_sin():
    d = np.concatenate([np.linspace(-0.55, 0.55, 4001), [-1.0, 0.7, 3.0]])   # both branches
    cs = np.array([K._cos_sin_small.py_func(v) for v in d])
    assert np.max(np.abs(cs[:, 0] - np.cos(d))) < 4e-16
    assert np.max(np.abs(cs[:, 1] - np.sin(d))) < 4e-16


def test_packed_atmosphere_rows_reproduce_the_log_table():
    atm = US76()
    atm_s, tab = _pack_atmosphere(atm)
    t = atm.table()
    assert tab.shape == (t.T.size, 6) and tab.flags.c_contiguous      # a row per node
    assert np.array_equal(tab[:, 0], t.T) and np.array_equal(tab[:, 1], t.a)
    assert np.array_equal(tab[:, 2], t.p) and np.array_equal(tab[:, 4], t.rho)
    lp = np.log(t.p)
    assert np.allclose(tab[:-1, 3], np.diff(lp), rtol=0, atol=1e-15) and tab[-1, 3] == 0.0
    # the kernel's p_i exp(fr dlp) equals exp(ln p_i + fr dlp) of log-linear interpolation
    i, fr = 4000, 0.37
    p_kernel = tab[i, 2] * K._exp_small.py_func(fr * tab[i, 3])
    assert p_kernel == pytest.approx(math.exp(lp[i] + fr * (lp[i + 1] - lp[i])), rel=1e-15)


@pytest.mark.parametrize("z", [6356752.314245, -6356752.314245, 6356752.314245 + 4.0e5])
def test_geodetic_at_the_pole(z):
    sl, cl, slon, clon, h = F.geodetic_from_ecef_s(0.0, 0.0, z, WGS84_A, WGS84_F)
    assert sl == pytest.approx(math.copysign(1.0, z), abs=1e-15) and abs(cl) < 1e-15
    assert h == pytest.approx(abs(z) - WGS84_A * (1.0 - WGS84_F), abs=1e-6)


def test_geodetic_against_the_forward_formula_to_a_micrometre():
    """Bowring + one refinement, as unnormalised vectors: 9e-9 m measured from -5 km to 1,000 km."""
    e2 = WGS84_F * (2.0 - WGS84_F)
    worst = 0.0
    for lat in np.radians(np.linspace(-89.9, 89.9, 181)):
        for h in (-5000.0, 0.0, 1.0e4, 1.0e5, 4.0e5, 1.0e6):
            N = WGS84_A / math.sqrt(1.0 - e2 * math.sin(lat) ** 2)
            p, z = (N + h) * math.cos(lat), (N * (1.0 - e2) + h) * math.sin(lat)
            sl, cl, _, _, hh = F.geodetic_from_ecef_s(p * 0.8, p * 0.6, z, WGS84_A, WGS84_F)
            worst = max(worst, abs(hh - h), abs(math.atan2(sl, cl) - lat) * WGS84_A)
    assert worst < 1e-7
