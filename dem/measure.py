"""Measurements on DEM samples: block-averaged means, charge toe and shoulder angles."""
from __future__ import annotations

import math

import numpy as np


def block_mean_se(series, n_blocks=10):
    """Mean and its standard error from block averaging (Flyvbjerg & Petersen 1989).

    The series is cut into ``n_blocks`` equal blocks (fewer when it is short); the standard error is the
    standard deviation of the block means over sqrt(number of blocks). Blocks should be longer than the
    correlation time: with 10 blocks over a measured revolution each block is a tenth of a turn.
    """
    x = np.asarray(series, np.float64)
    if x.size == 0:
        return math.nan, math.nan
    nb = int(min(n_blocks, x.size))
    if nb < 2:
        return float(x.mean()), math.nan
    m = x.size // nb
    blocks = x[: nb * m].reshape(nb, m).mean(axis=1)
    return float(x.mean()), float(blocks.std(ddof=1) / math.sqrt(nb))


def toe_shoulder_deg(angle_hist, threshold=0.5):
    """Toe and shoulder angles [deg] of the charge from the time-averaged occupation of the outer annulus.

    ``angle_hist`` counts particles per angular bin over [-180, 180) deg, measured counter-clockwise
    from the downward vertical (the drum turns counter-clockwise, so the rising side is positive). The
    charge is the contiguous run of bins around the densest bin whose occupation (3-bin circular mean) is
    at least ``threshold`` of the peak; the shoulder is its end on the rising side, the toe its end on the
    other, each interpolated linearly at the threshold crossing. Returns (toe, shoulder); (-180, 180)
    when the charge fills the whole circle (centrifuged: it reaches all the way round); NaN only when the
    annulus is empty.
    """
    h = np.asarray(angle_hist, np.float64)
    nb = h.size
    if h.sum() <= 0:
        return math.nan, math.nan
    s = (np.roll(h, 1) + h + np.roll(h, -1)) / 3.0
    peak = int(np.argmax(s))
    level = threshold * s[peak]
    if np.all(s >= level):
        return -180.0, 180.0
    width = 360.0 / nb
    centre = lambda k: -180.0 + (k + 0.5) * width

    def walk(step):
        k = peak
        for _ in range(nb):
            nxt = (k + step) % nb
            if s[nxt] < level:
                frac = (s[k] - level) / (s[k] - s[nxt]) if s[k] != s[nxt] else 0.5
                # angle of bin k unwrapped relative to the peak
                off = ((k - peak) % nb) if step > 0 else -((peak - k) % nb)
                return centre(peak) + (off + step * frac) * width
            k = nxt
        return math.nan

    shoulder = walk(+1)
    toe = walk(-1)
    wrap = lambda a: (a + 180.0) % 360.0 - 180.0
    return wrap(toe), wrap(shoulder)
