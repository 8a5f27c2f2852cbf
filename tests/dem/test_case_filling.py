"""MillCase.with_filling: the charge rescaled to a bulk filling, each class keeping its share."""
from __future__ import annotations

import math
from pathlib import Path

import pytest

from milltwin.dem import MillCase
from milltwin.millbase.errors import InputError
from milltwin.millbase.constants import BULK_POROSITY

CASES = Path(__file__).resolve().parents[2] / "scenarios" / "cases"


def test_with_filling_keeps_each_class_share_and_the_bulk_volume():
    case = MillCase.from_toml(CASES / "sag_10370x5190_slice.toml")
    before = case.charge_fillings()
    new = case.with_filling(0.30)
    after = new.charge_fillings()
    # 1e-12: the rescaling f * J / total is exact but for floating-point rounding
    assert sum(after) == pytest.approx(0.30, rel=1e-12)
    for b, a in zip(before, after):                     # shares of the total unchanged
        assert a / 0.30 == pytest.approx(b / sum(before), rel=1e-12)
    # the particle counts fill that bulk volume (porosity 0.4) to the rounding of one particle per class
    vol = math.pi * new.radius_m ** 2 * new.slice_length_m * (1 - BULK_POROSITY)
    for c, f in zip(new.charge, after):
        assert abs(c.count * c.mean_volume_m3() - f * vol) <= 0.5 * c.mean_volume_m3() + 1e-12
    assert new.initial_positions is None


@pytest.mark.parametrize("bad", [0.0, 1.0, -0.1, float("nan")])
def test_with_filling_refuses_a_filling_outside_0_1(bad):
    case = MillCase.from_toml(CASES / "lab_ball_mill_305.toml")
    with pytest.raises(InputError, match="filling_fraction"):
        case.with_filling(bad)
