"""Particle order: the spatial sort during runs, the list remap that keeps every contact, and the thread
blocks of the one-pass force kernel."""
import numpy as np
import pytest

from milltwin import dem
import milltwin.dem.simulation as S
from milltwin.dem import _kernels as K


def _turning(builders, steps=600, threads=1):
    case = dem.MillCase.from_dict(builders.case_dict())
    s = dem.Simulation(case, threads=threads)
    s.run(2500, 0.0)
    s.run(steps, case.speed_rad_s)
    return case, s


def test_remap_round_trip_is_exact(builders):
    """Re-ordering by a random permutation and back gives every array and the list bit for bit."""
    _case, s = _turning(builders)
    arrays = {f: getattr(s, f).copy() for f in S.PER_PARTICLE}
    k = int(s.nb_start[-1])
    lst = (s.nb_start.copy(), s.nb_j[:k].copy(), s.nb_hist[:k].copy())
    assert k > s.n and np.any(lst[2] != 0.0)          # a dense charge with live contact history
    s._reorder(np.random.default_rng(3).permutation(s.n))
    assert not np.array_equal(s.pos, arrays["pos"])
    s._restore_order()
    for f, a in arrays.items():
        assert np.array_equal(getattr(s, f), a), f
    assert np.array_equal(s.nb_start, lst[0])
    assert np.array_equal(s.nb_j[:k], lst[1])
    assert np.array_equal(s.nb_hist[:k], lst[2])


def test_remapped_list_is_a_valid_half_list(builders):
    """After a permutation every row holds j > i in increasing order, and each pair keeps its history,
    with the tangential spring reversed where the two particles swapped order (it is the row
    particle's spring relative to the other one)."""
    _case, s = _turning(builders)
    k = int(s.nb_start[-1])
    old = {}
    for i in range(s.n):
        for q in range(s.nb_start[i], s.nb_start[i + 1]):
            old[(i, int(s.nb_j[q]))] = s.nb_hist[q].copy()
    perm = np.random.default_rng(5).permutation(s.n)        # new slot -> old index
    s._reorder(perm)
    assert int(s.nb_start[-1]) == k
    for a in range(s.n):
        row = s.nb_j[s.nb_start[a]:s.nb_start[a + 1]]
        assert np.all(row > a) and np.all(np.diff(row) > 0)
        for q in range(s.nb_start[a], s.nb_start[a + 1]):
            i, j = int(perm[a]), int(perm[s.nb_j[q]])
            if (i, j) in old:
                assert np.array_equal(s.nb_hist[q], old[(i, j)])
            else:
                assert np.array_equal(s.nb_hist[q], -old[(j, i)])


def test_sorted_run_follows_unsorted_run(builders, monkeypatch):
    """Sorting the particles during a run (here every 200 steps) changes only the summation order: the
    bound of test_threads.py for two threads, 1e-8 m after 1000 turning steps. (Rounding differences
    grow through the contacts about tenfold per 250 steps, as they do between one and two threads;
    a lost contact or a reversed spring would be ~1e-4 m at once.)"""
    case = dem.MillCase.from_dict(builders.case_dict())
    pos = {}
    for sort in (False, True):
        monkeypatch.setattr(S, "SORT_MIN_STEPS", 100 if sort else 10 ** 9)
        monkeypatch.setattr(S, "SORT_EVERY_STEPS", 200)
        s = dem.Simulation(case, threads=1)
        s.run(2500, 0.0)
        if sort:
            perm = K.spatial_order(s.pos, s.box_half, s.cell_size, *s.cell_count.shape,
                                   np.zeros(s.cell_count.size + 1, np.int64))
            assert np.any(perm != np.arange(s.n))      # the sort does re-order this charge
        s.run(1000, case.speed_rad_s)
        assert np.array_equal(s._order, np.arange(s.n))  # back in the given order after the run
        pos[sort] = s.pos.copy()
    assert np.abs(pos[True] - pos[False]).max() < 1e-8


def test_run_leaves_the_callers_arrays_alone(builders):
    case = dem.MillCase.from_dict(builders.case_dict())
    s0 = dem.Simulation(case, threads=1)
    s0.run(1500, 0.0)
    pos, cls = s0.pos[::-1].copy(), s0.classes[::-1].copy()
    diam = 2.0 * s0.radius[::-1]
    s = dem.Simulation(case, positions_m=pos, diameters_m=diam, classes=cls, threads=1)
    s.run(500, case.speed_rad_s)
    assert np.array_equal(cls, s0.classes[::-1]) and np.array_equal(s.classes, cls)
    assert np.array_equal(pos, s0.pos[::-1])


@pytest.mark.parametrize("nt", [2, 3])
def test_plan_blocks_finds_every_particle_another_block_touches(builders, nt):
    _case, s = _turning(builders)
    bounds = np.zeros(nt + 1, np.int64)
    remote = np.zeros(s.n, np.int64)
    m = K.plan_blocks(s.nb_start, s.nb_j, s.wall_seg, bounds, remote)
    assert bounds[0] == 0 and bounds[-1] == s.n and np.all(np.diff(bounds) > 0)
    block = np.searchsorted(bounds, np.arange(s.n), side="right") - 1
    ii = np.repeat(np.arange(s.n), np.diff(s.nb_start))
    jj = s.nb_j[:s.nb_start[-1]]
    expect = np.unique(jj[block[ii] != block[jj]])
    assert m > 0 and np.array_equal(remote[:m], expect)
