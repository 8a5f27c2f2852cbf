"""The kernels' own approximations of library functions, against the library."""
import math

import numpy as np
from numba import njit

from milltwin.dem import _kernels as K


@njit(cache=False)
def _fast_all(y, x):
    out = np.empty(y.shape[0])
    for k in range(y.shape[0]):
        out[k] = K._atan2_fast(y[k], x[k])
    return out


def test_fast_atan2_is_within_its_stated_error_everywhere():
    # every direction on a grid 10x finer than the bound's own scale (the octant joints, the axes and the
    # points just off them included), at radii from 1e-6 m to 10 m: the bound does not depend on the
    # radius (the reduction takes a ratio), so 2.5e-7 rad must hold at each
    ang = np.concatenate([np.linspace(-math.pi, math.pi, 400001),
                          np.array([0.0, math.pi / 4, math.pi / 2, 3 * math.pi / 4, -math.pi / 4, -math.pi / 2])])
    ang = np.concatenate([ang, ang + 1e-12, ang - 1e-12])
    for r in (1e-6, 0.15, 10.0):
        y = r * np.sin(ang)
        x = r * np.cos(ang)
        got = _fast_all(y, x)
        ref = np.arctan2(y, x)
        d = np.abs(got - ref)
        d = np.minimum(d, 2 * math.pi - d)          # +pi and -pi are the same direction
        assert d.max() <= K.ATAN2_FAST_MAX_ERROR, (r, d.max())
    # the bound is not loose by orders of magnitude (else the margin it widens is mis-stated)
    assert d.max() > 0.1 * K.ATAN2_FAST_MAX_ERROR


def test_fast_atan2_range_and_origin():
    # on the axes t = 0, so the polynomial adds nothing: pi / 2 and pi come out to the rounding of those
    # constants (1e-15 is a few ulps of pi)
    got = _fast_all(np.array([0.0, 1.0, -1.0, 0.0, 0.0]), np.array([0.0, 0.0, 0.0, 1.0, -1.0]))
    assert got[0] == 0.0
    assert abs(got[1] - math.pi / 2) < 1e-15 and abs(got[2] + math.pi / 2) < 1e-15
    assert got[3] == 0.0 and abs(got[4] - math.pi) < 1e-15
