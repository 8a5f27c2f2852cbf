"""The quick stability stress matrix (benchmarks/dem_stress.py --quick): every run completes with
bounded energy, overlaps under the limit and finite outputs, or stops with a SimulationError naming the
cause. A NaN anywhere, an unbounded energy or another exception fails it."""
import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "benchmarks"))


@pytest.mark.slow
def test_quick_stress_matrix_passes(capsys):
    import dem_stress

    assert dem_stress.main(["--quick"]) == 0
    out = capsys.readouterr().out
    assert "11 of 11 runs pass" in out


def test_centrifuged_charge_has_finite_angles():
    # the whole annulus occupied (a ring turning with the shell): the charge reaches all the way round
    import numpy as np

    from dem.measure import toe_shoulder_deg

    assert toe_shoulder_deg(np.ones(180)) == (-180.0, 180.0)
