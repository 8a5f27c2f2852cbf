"""Random start packing: the coarse-grained seed 004 SAG mill fits the slices its top size allows, and no
two particles (periodic along the axis) or a particle and the liner overlap."""
import re
from pathlib import Path

import numpy as np
import pytest

from milltwin.dem.case import MillCase
from milltwin.dem.coarse_grain import coarse_grain
from milltwin.dem.packing import _clearance_m, random_packing

CASE = Path(__file__).resolve().parents[2] / "scenarios" / "cases" / "sag_9480x4880_slice.toml"


def sag_case(tmp_path, slice_length_m):
    text = re.sub(r"slice_length_m = 0\.45 ", f"slice_length_m = {slice_length_m} ", CASE.read_text())
    path = tmp_path / "sag.toml"
    path.write_text(text)
    return MillCase.from_toml(path)


@pytest.mark.parametrize("slice_length_m", [1.35, 2.0])
def test_coarse_grained_sag_mill_packs_in_short_slices(tmp_path, slice_length_m):
    # l = 3 makes 375 mm balls and rocks up to 525 mm; 1.35 m is just over the 2.5 top sizes the engine
    # needs. The charge fills 35 % of the drum, so it fits; grouping the 375 mm balls with the 525 mm rocks
    # on one lattice (members down to 0.7 of the largest) refused both slices.
    case = coarse_grain(sag_case(tmp_path, slice_length_m), 3.0)
    pos, diam, _ = random_packing(case, np.random.default_rng(1))
    assert len(diam) == sum(c.count for c in case.charge)
    assert np.all((pos[:, 2] >= 0.0) & (pos[:, 2] < slice_length_m))
    # no overlap: every pair (with the periodic images along z) at least the sum of the radii apart
    from scipy.spatial import cKDTree

    box = 4.0 * case.radius_m                     # x, y shifted into a box too large to wrap
    shifted = pos + np.array([0.5 * box, 0.5 * box, 0.0])
    tree = cKDTree(shifted, boxsize=[box, box, slice_length_m])
    i, j = tree.query_pairs(diam.max(), output_type="ndarray").T
    dz = np.abs(pos[i, 2] - pos[j, 2])
    dz = np.minimum(dz, slice_length_m - dz)
    dist = np.sqrt(((pos[i, :2] - pos[j, :2]) ** 2).sum(axis=1) + dz ** 2)
    assert np.all(dist >= 0.5 * (diam[i] + diam[j]))
    assert np.all(_clearance_m(pos[:, :2], case.profile) >= 0.5 * diam)
