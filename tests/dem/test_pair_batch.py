"""The pair-contact batch of the force kernel: dashpot coefficients against the LIGGGHTS formulas, and the
vectorised batch against one contact at a time (the same arithmetic, so the same bits)."""
import math

import numpy as np
import pytest
from numba import njit

from milltwin.dem import _kernels as K

SQRT56 = math.sqrt(5.0 / 6.0)


@pytest.mark.parametrize("law", [K.LAW_HERTZ, K.LAW_LINEAR])
def test_damping_coefficients_give_the_dashpots_of_the_contact_laws(law):
    """gamma_n, gamma_t from the shared square root equal the laws' own formulas (module docstring of
    dem._kernels: LIGGGHTS' Hertz-Mindlin, 2 sqrt(5/6) c sqrt(S m*); linear, 2 c sqrt(k m*)) to rounding."""
    ystar = np.array([[1.1e11, 7.0e10], [7.0e10, 4.0e10]])
    gstar = np.array([[4.2e10, 2.6e10], [2.6e10, 1.5e10]])
    cdamp = np.array([[0.22, 0.31], [0.31, 0.45]])
    kn, kt = 1.0e6, 2.857e5
    coef = K.damping_coefficients(law, ystar, gstar, cdamp, kn, kt)
    rstar, mstar, delta = 2.5e-3, 1.7e-3, 3.0e-6
    for u in range(2):
        for v in range(2):
            got = K._normal_tangential(law, delta, rstar, mstar, ystar[u, v], gstar[u, v], kn, kt,
                                       coef[0, u, v], coef[1, u, v])
            if law == K.LAW_HERTZ:
                sq = math.sqrt(rstar * delta)
                sn, st = 2.0 * ystar[u, v] * sq, 8.0 * gstar[u, v] * sq
                want = (4.0 / 3.0 * ystar[u, v] * sq, 2.0 * SQRT56 * cdamp[u, v] * math.sqrt(sn * mstar), st,
                        2.0 * SQRT56 * cdamp[u, v] * math.sqrt(st * mstar))
            else:
                want = (kn, 2.0 * cdamp[u, v] * math.sqrt(kn * mstar), kt, 2.0 * cdamp[u, v] * math.sqrt(kt * mstar))
            # c sqrt(m* sq) against sqrt(S m*) regroups square roots and products: a few roundings of
            # 1.1e-16 each, so 1e-14 relative; a wrong coefficient (sqrt 2 or sqrt(5/6) lost) is 1e-1
            assert got == pytest.approx(want, rel=1e-14)


@njit(error_model="numpy")
def _one_at_a_time(m, g_in, g_out, law, kn_lin, kt_lin, dt):
    """The contact arithmetic as the kernel did it per contact before the batch (reference)."""
    R = K.G_ROW
    for c in range(m):
        dx, dy, dz = g_in[c], g_in[R + c], g_in[2 * R + c]
        ri, rj = g_in[3 * R + c], g_in[4 * R + c]
        rsum = ri + rj
        d = math.sqrt(dx * dx + dy * dy + dz * dz)
        delta = rsum - d
        inv = 1.0 / d
        nx, ny, nz = dx * inv, dy * inv, dz * inv
        ai = ri - 0.5 * delta
        aj = rj - 0.5 * delta
        wi = (g_in[10 * R + c], g_in[11 * R + c], g_in[12 * R + c])
        wj = (g_in[13 * R + c], g_in[14 * R + c], g_in[15 * R + c])
        cwx = -(ai * (wi[1] * nz - wi[2] * ny) + aj * (wj[1] * nz - wj[2] * ny))
        cwy = -(ai * (wi[2] * nx - wi[0] * nz) + aj * (wj[2] * nx - wj[0] * nz))
        cwz = -(ai * (wi[0] * ny - wi[1] * nx) + aj * (wj[0] * ny - wj[1] * nx))
        mi, mj = g_in[5 * R + c], g_in[6 * R + c]
        mur = g_in[24 * R + c]
        ii, ij = g_in[25 * R + c], g_in[26 * R + c]
        ieff = 0.0
        if mur > 0.0:
            ieff = ii * ij / (ii + ij)
        fn, fx, fy, fz, trx, try_, trz, e_c, p_sh, p_dm, ftv, h0, h1, h2 = K._contact(
            law, delta, nx, ny, nz, g_in[7 * R + c] + cwx, g_in[8 * R + c] + cwy, g_in[9 * R + c] + cwz,
            wi[0] - wj[0], wi[1] - wj[1], wi[2] - wj[2], ri * rj / rsum, mi * mj / (mi + mj),
            g_in[19 * R + c], g_in[20 * R + c], kn_lin, kt_lin, g_in[21 * R + c], g_in[22 * R + c],
            g_in[23 * R + c], mur, ieff, dt, g_in[16 * R + c], g_in[17 * R + c], g_in[18 * R + c])
        tx = ny * fz - nz * fy
        ty = nz * fx - nx * fz
        tz = nx * fy - ny * fx
        out = (fx, fy, fz, -ai * tx + trx, -ai * ty + try_, -ai * tz + trz, -aj * tx - trx, -aj * ty - try_,
               -aj * tz - trz, h0, h1, h2, p_dm, ftv, e_c, delta / min(ri, rj))
        for r in range(16):
            g_out[r * R + c] = out[r]


@pytest.mark.parametrize("law", [K.LAW_HERTZ, K.LAW_LINEAR])
def test_vectorised_batch_equals_one_contact_at_a_time(law):
    """Random touching pairs (sticking and sliding, with and without rolling resistance, fresh and
    loaded springs): the batch gives the reference's results bit for bit."""
    rng = np.random.default_rng(11)
    m = K.PAIR_RUN - 3
    R = K.G_ROW
    g = np.zeros(K.G_IN * R)
    rows = lambda r: slice(r * R, r * R + m)
    u = rng.normal(size=(3, m))
    u /= np.linalg.norm(u, axis=0)
    ri, rj = rng.uniform(0.004, 0.02, m), rng.uniform(0.004, 0.02, m)
    d = (ri + rj) * (1.0 - rng.uniform(1e-5, 2e-2, m))
    for k in range(3):
        g[rows(k)] = u[k] * d
    g[rows(3)], g[rows(4)] = ri, rj
    g[rows(5)], g[rows(6)] = 7800 * 4.19 * ri ** 3, 4500 * 4.19 * rj ** 3
    for k in range(7, 16):
        g[rows(k)] = rng.normal(scale=0.5 if k < 10 else 20.0, size=m)
    spring = rng.normal(scale=1e-5, size=(3, m)) * (rng.uniform(size=m) < 0.7)     # 30 % new contacts
    for k in range(3):
        g[rows(16 + k)] = spring[k]
    g[rows(19)], g[rows(20)] = 1.1e11, 4.2e10
    coef = K.damping_coefficients(law, np.array([[1.1e11]]), np.array([[4.2e10]]), np.array([[0.3]]), 1e6, 2.9e5)
    g[rows(21)], g[rows(22)] = coef[0, 0, 0], coef[1, 0, 0]
    g[rows(23)] = rng.choice([0.0, 0.3, 0.8], m)
    g[rows(24)] = rng.choice([0.0, 0.05], m)
    g[rows(25)], g[rows(26)] = 0.4 * g[rows(5)] * ri ** 2, 0.4 * g[rows(6)] * rj ** 2
    a, b = np.full(K.G_OUT * R, np.nan), np.full(K.G_OUT * R, np.nan)
    K._pair_batch(m, g, a, law, 1e6, 2.9e5, 2.4e-5, False, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
    _one_at_a_time(m, g, b, law, 1e6, 2.9e5, 2.4e-5)
    got, want = a.reshape(K.G_OUT, R)[:, :m], b.reshape(K.G_OUT, R)[:, :m]
    assert np.all(np.isfinite(want))
    assert np.array_equal(got, want)
    # and both slide where the Coulomb limit binds: |Ft| = mu |Fn| for some, below it for others
    fn = np.einsum("ij,ij->j", got[0:3], u)
    ft = np.linalg.norm(got[0:3] - fn * u, axis=0)
    mu = g[rows(23)]
    # a sliding contact's tangential force is scaled to mu |Fn| exactly but for a few roundings (1e-9 is far
    # above them); a sticking one lies below the limit by far more than that
    on = np.isclose(ft, mu * np.abs(fn), rtol=1e-9)
    assert on.any() and (~on).any()


def test_one_material_path_equals_the_table_path():
    """A charge of one material takes the pair loop's constant path (``ContactLaw.one_mat``); forced onto the
    per-contact table path, the same small mill gives the same trajectory bit for bit (the same numbers
    reach the same arithmetic)."""
    from dem_builders import BASE, MillCase, Simulation

    case = MillCase.from_dict(BASE)

    a, b = Simulation(case), Simulation(case)
    assert a.one_mat >= 0
    b.one_mat = -1
    for s in (a, b):
        s.run(4000, case.speed_rad_s)
    assert np.array_equal(a.pos, b.pos) and np.array_equal(a.omg, b.omg)
    # and the pair loop had work: the charge has settled into contact (in a settled charge each ball touches
    # about 4 others, so a contact count above n / 2 cannot come from a few stray collisions)
    assert a.state[K.S_PAIRS] > 0 and a.coord.sum() > a.n // 2
