"""The parallel neighbour build: the exact half list of pairs within the cut-off, the same for any number
of threads, with the contact history carried over by pair."""
import numba
import numpy as np
import pytest

from milltwin.dem import _kernels as K


def brute_pairs(pos, radius, length, skin):
    n = len(pos)
    d = pos[:, None, :] - pos[None, :, :]
    d[..., 2] -= length * np.round(d[..., 2] / length)          # minimum image along z
    r = np.sqrt((d ** 2).sum(-1))
    cut = radius[:, None] + radius[None, :] + skin
    i, j = np.nonzero((r < cut) & (np.arange(n)[:, None] < np.arange(n)[None, :]))
    return set(zip(i.tolist(), j.tolist()))


def build(pos, radius, length, skin, old=None, threads=1, cols=3, serial=False, blocks=None, cap=None):
    n = len(pos)
    cell = 2 * radius.max() + skin
    box_half = 0.2
    ncxy = max(1, int(2 * box_half / cell))
    ncz = max(1, int(length / cell))
    cc = np.zeros((ncxy, ncxy, ncz), np.int32)
    cap = cap or 40 * n
    old_start, old_j, old_h = old if old is not None else (np.zeros(n + 1, np.int64), np.zeros(cap, np.int32),
                                                           np.zeros((cap, cols)))
    new = (np.zeros(n + 1, np.int64), np.zeros(cap, np.int32), np.zeros((cap, cols)))
    numba.set_num_threads(threads)
    k = K.build_neighbours(pos, radius, length, box_half, skin, cell, old_start, old_j, old_h, *new,
                           np.zeros((n, 3), np.int32), cc, np.zeros_like(cc), np.zeros(n, np.int32),
                           blocks if blocks is not None else (1 if serial else 0))
    numba.set_num_threads(1)
    return k, new


@pytest.mark.parametrize("length", [0.05, 0.02])        # 0.02 m: two cells along z (no double counting)
def test_half_list_is_exact_and_thread_independent(length):
    rng = np.random.default_rng(3)
    n = 600
    pos = np.column_stack((rng.uniform(-0.15, 0.15, n), rng.uniform(-0.15, 0.15, n), rng.uniform(0, length, n)))
    radius = rng.uniform(0.002, 0.005, n)
    skin = 0.001
    k1, (s1, j1, _) = build(pos, radius, length, skin, threads=1)
    want = brute_pairs(pos, radius, length, skin)
    got = {(i, int(j1[p])) for i in range(n) for p in range(s1[i], s1[i + 1])}
    assert k1 == len(want) and got == want
    # rows sorted by j (the history merge relies on it)
    assert all(np.all(np.diff(j1[s1[i]:s1[i + 1]]) > 0) for i in range(n))
    if numba.config.NUMBA_NUM_THREADS >= 2:
        k2, (s2, j2, _) = build(pos, radius, length, skin, threads=2)
        assert k2 == k1 and np.array_equal(s1, s2) and np.array_equal(j1[:k1], j2[:k1])
    # the one-pass serial build gives the same list
    ks, (ss, js, _) = build(pos, radius, length, skin, serial=True)
    assert ks == k1 and np.array_equal(s1, ss) and np.array_equal(j1[:k1], js[:k1])
    # and so does the one-pass build in blocks, also when the blocks' moves overlap their sources (a
    # buffer barely larger than the list) and when a block overflows its share (the two passes then)
    for blocks in (2, 3):
        for cap in (None, int(k1 * 1.05), int(k1 * 1.05) // blocks * blocks + blocks):
            kb, (sb, jb, _) = build(pos, radius, length, skin, threads=min(blocks, numba.config.NUMBA_NUM_THREADS),
                                    blocks=blocks, cap=cap)
            assert kb == k1 and np.array_equal(s1, sb) and np.array_equal(j1[:k1], jb[:k1]), (blocks, cap)


def test_history_follows_the_pair_and_a_small_list_is_reported():
    rng = np.random.default_rng(5)
    n = 300
    length = 0.05
    pos = np.column_stack((rng.uniform(-0.1, 0.1, n), rng.uniform(-0.1, 0.1, n), rng.uniform(0, length, n)))
    radius = np.full(n, 0.006)
    k, (s, j, h) = build(pos, radius, length, 0.001)
    # tag every pair's history with a code of (i, j), move the particles a little, rebuild
    for i in range(n):
        for p in range(s[i], s[i + 1]):
            h[p, :] = (i, j[p], i * 1000 + j[p])
    pos2 = pos + rng.normal(0, 2e-4, pos.shape)
    pos2[:, 2] %= length
    k2, (s2, j2, h2) = build(pos2, radius, length, 0.001, old=(s, j, h))
    old = {(i, int(j[p])) for i in range(n) for p in range(s[i], s[i + 1])}
    for i in range(n):
        for p in range(s2[i], s2[i + 1]):
            if (i, j2[p]) in old:
                assert tuple(h2[p]) == (i, j2[p], i * 1000 + j2[p])
            else:
                assert not h2[p].any()
    # a list too small: the number needed comes back negative
    cap = k2 // 2
    for blocks in (0, 1, 2):
        kk = K.build_neighbours(pos2, radius, length, 0.2, 0.001, 0.013, s, j, h, np.zeros(n + 1, np.int64),
                                np.zeros(cap, np.int32), np.zeros((cap, 3)), np.zeros((n, 3), np.int32),
                                np.zeros((30, 30, 3), np.int32), np.zeros((30, 30, 3), np.int32),
                                np.zeros(n, np.int32), blocks)
        assert kk == -k2
    # the serial build carries the history over exactly as the parallel one
    k3, (s3, j3, h3) = build(pos2, radius, length, 0.001, old=(s, j, h), serial=True)
    assert k3 == k2 and np.array_equal(s3, s2) and np.array_equal(j3[:k2], j2[:k2]) and np.array_equal(h3[:k2], h2[:k2])
