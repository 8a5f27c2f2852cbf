"""Threads change only the summation order of the force kernel."""
import numba
import numpy as np
import pytest

from milltwin import dem


@pytest.mark.skipif(numba.config.NUMBA_NUM_THREADS < 2,
                    reason="needs two numba threads (NUMBA_NUM_THREADS is below 2 here)")
def test_two_threads_follow_one_thread(builders):
    case = dem.MillCase.from_dict(builders.case_dict())
    pos = {}
    for nt in (1, 2):
        s = dem.Simulation(case, threads=nt)
        s.run(3000, 0.0)
        s.run(1000, case.speed_rad_s)
        pos[nt] = s.pos.copy()
    # rounding differences (1e-16 relative) grow through the contacts of a dense granular flow; after
    # 4000 steps they stay below 1e-8 m (1e-6 of a diameter); a race or a lost contact would be ~mm
    assert np.abs(pos[1] - pos[2]).max() < 1e-8
