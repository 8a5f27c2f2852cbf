"""The progress display changes nothing: a run with the progress bar (and the kernel announcement before the
first run of a process, which compiles or loads the kernel without stepping) gives the same result, bit for
bit, as one without."""
from __future__ import annotations

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from dem_builders import case_dict  # noqa: E402

from milltwin.dem import simulate  # noqa: E402
from milltwin.dem.case import MillCase  # noqa: E402


def test_progress_does_not_change_the_run(capsys):
    d = case_dict(**{"numerics.settle_s": 0.05, "numerics.spin_up_revolutions": 0.1,
                     "numerics.measure_revolutions": 0.1})
    case = MillCase.from_dict(d)
    a = simulate(case, progress=True)
    b = simulate(case, progress=False)
    assert a.net_power_W == b.net_power_W and a.toe_angle_deg == b.toe_angle_deg
    err = capsys.readouterr().err
    assert "kernels" not in err or "kernels ready" in err      # announced once per process, if at all
