"""NMPC: convergence to a known optimum, hard limits (also after injected solver failures), warm start.

States are (speed [rad/s], ore holdup [kg], hardness); the holdups are given as those at charge fillings of the
default charge (``plant.charge.holdup_at_filling``: ore stacked above the 0.30 ball bed at 1900 kg/m^3, so
0.01 of filling is 2.515 t in the seed-003 mill).
"""
import numpy as np
import pytest

from milltwin.dem.surrogate import SurrogateTable
from milltwin.millbase.errors import InputError
from milltwin.mpc import MillPlant, NMPC, NMPCSettings, OreSettings
from milltwin.mpc.tables import seed003_mill_facts
from mpc_cases import band_economics, kg_per_filling

FEED = 250 / 3.6            # kg/s
E_B = 3.0 * 3600.0          # useful specific energy [J/kg] at hardness 1
S_STAR = 0.72               # speed fraction of critical at which the grinding rate equals the feed
A = FEED * E_B / S_STAR     # useful power per unit speed fraction [W]
P0 = 2.5e6                  # net power at 75 % of critical [W]


# The SQP counts a solve over max_time_s (wall time) as a failure, and IPOPT stops at it (CPU time):
# a verdict that would depend on the machine's load. The tests give a budget load cannot reach, so
# they judge iterations and results only.
NO_TIME_LIMIT_S = 3600.0


def _analytic_plant(**limit_changes):
    """Power rising linearly with speed, useful power a s, constant wear, none of them depending on the charge.

    Stage cost = energy (rising in s) + constant wear; the ore value cancels against the terminal holdup value
    (feed fixed). Below s* the holdup rises without bound (grinding rate a s / e_b < feed), above s* the
    controller pays energy for nothing: with a holdup penalty far above the energy saving the only steady
    optimum is s = s* with the holdup at the top of the band. Linear functions are reproduced exactly by
    the table's cubic spline and by the Chebyshev model, so the optimum is known to solver tolerance.
    The band is the holdup at charge fillings 0.30-0.42 (0-30.2 t), its penalty 1e5 currency/h per 0.01 of
    filling (39,800 per tonne).
    """
    ax = {"speed_fraction_critical": np.linspace(0.5, 1.0, 11), "filling_fraction": np.linspace(0.2, 0.54, 8),
          "liner_state": np.linspace(0, 1, 4)}
    fns = {"net_power_W": lambda s, J, w: P0 * s / 0.75 + 0 * J + 0 * w,
           "useful_power_W": lambda s, J, w: A * s + 0 * J + 0 * w,
           "wear_volume_rate_m3_s": lambda s, J, w: 1e-7 + 0 * s + 0 * J + 0 * w}
    t = SurrogateTable.from_function(ax, fns, meta=seed003_mill_facts())
    econ = band_economics(t, (0.30, 0.42), 1e5)
    pl = MillPlant(t, ore=OreSettings(ore_half_saturation_kg=0.0), economics=econ)
    return pl.with_limits(**limit_changes) if limit_changes else pl


def _closed_loop(pl, c, x, steps, dt=30.0):
    us = []
    for _ in range(steps):
        u = c.make_step({"speed_rad_s": x[0], "ore_holdup_kg": x[1], "hardness": x[2], "liner_state": 0.0,
                         "feed_kg_s": FEED})
        assert c.filter.ok(u, c._checked_prev, x[1], x[2], 0.0)
        us.append(u)
        x = np.asarray(pl.f_step(x, u, [0.0, FEED], dt)).ravel()
    return np.array(us), x


@pytest.fixture(autouse=True)
def _track_prev(monkeypatch):
    """Record the previous setpoint before each step so that the ramp can be checked against it."""
    orig = NMPC.make_step

    def wrapped(self, x):
        self._checked_prev = self.u_prev if self.u_prev is not None else min(max(x["speed_rad_s"], self.filter.lo),
                                                                             self.filter.hi)
        return orig(self, x)

    monkeypatch.setattr(NMPC, "make_step", wrapped)


@pytest.fixture(scope="module")
def analytic():
    return _analytic_plant()


@pytest.mark.parametrize("solver", ["ipopt", "sqp"])
def test_converges_to_the_analytic_optimum(analytic, solver):
    pl = analytic
    wc = pl.critical_speed_rad_s
    c = NMPC(pl, NMPCSettings(max_time_s=NO_TIME_LIMIT_S, horizon=15, solver=solver))
    ch = pl.charge
    us, x = _closed_loop(pl, c, np.array([0.65 * wc, ch.holdup_at_filling(0.40), 1.0]), 50)
    # within 0.1 % of critical of s* (solver tolerance 1e-6 on a problem whose optimum is exact in the model)
    assert us[-1] / wc == pytest.approx(S_STAR, abs=1e-3)
    assert np.all(np.abs(us[-5:] / wc - S_STAR) < 1e-3)
    # the holdup settled at the top of its band (the soft limit is the active one): within 0.002 of filling,
    # 0.50 t, of the holdup at filling 0.42
    assert x[1] == pytest.approx(ch.holdup_at_filling(0.42), abs=2e-3 * kg_per_filling(pl.table))


def test_hard_power_limit_wins_over_the_soft_holdup_band(analytic):
    pl0 = analytic
    wc = pl0.critical_speed_rad_s
    ch = pl0.charge
    s_lim = 0.70
    P_lim = pl0.outputs([s_lim * wc, ch.holdup_at_filling(0.40), 1.0])["power_W"]
    pl = pl0.with_limits(max_electrical_power_W=P_lim)
    c = NMPC(pl, NMPCSettings(max_time_s=NO_TIME_LIMIT_S, horizon=10))
    us, x = _closed_loop(pl, c, np.array([0.65 * wc, ch.holdup_at_filling(0.418), 1.0]), 25)
    assert np.all(us / wc <= s_lim + 1e-9)                 # hard: never above the power-limited speed
    # power is linear in speed, so the NLP sits at its backed-off limit s_lim (1 - margin)
    assert us[-1] / wc == pytest.approx(s_lim * (1 - c.settings.constraint_margin), abs=1e-3)
    # the soft band gave way: below s* the holdup grows ~2.5e-4 of filling (0.63 t) per step, past the
    # holdup at filling 0.421 (0.75 t above the band's top)
    assert x[1] > ch.holdup_at_filling(0.421)


def test_shifted_warm_start_needs_fewer_iterations(plant):
    wc = plant.critical_speed_rad_s
    F = 250 / 3.6
    warm = NMPC(plant, NMPCSettings(max_time_s=NO_TIME_LIMIT_S, horizon=20, warm_start=True))
    cold = NMPC(plant, NMPCSettings(max_time_s=NO_TIME_LIMIT_S, horizon=20, warm_start=False))
    x = np.array([0.80 * wc, plant.charge.holdup_at_filling(0.42), 1.1])
    it_w, it_c = [], []
    for k in range(8):
        st = {"speed_rad_s": x[0], "ore_holdup_kg": x[1], "hardness": x[2], "liner_state": 0.0, "feed_kg_s": F}
        u = warm.make_step(st)
        cold.u_prev = warm._checked_prev          # same problem for both: same previous setpoint
        cold.make_step(st)
        if k > 0:
            assert warm.last_solve.warm and not cold.last_solve.warm
            it_w.append(warm.last_solve.iterations)
            it_c.append(cold.last_solve.iterations)
        assert warm.last_solve.success and cold.last_solve.success
        x = np.asarray(plant.f_step(x, u, [0.0, F], 30.0)).ravel()
    # measured: warm 2-3 iterations, cold 5-7 (IPOPT, horizon 20)
    assert sum(it_w) < 0.7 * sum(it_c)
    assert max(it_w) <= min(it_c)


def test_fallback_shifted_plan_then_hold_and_limits_hold(plant):
    wc = plant.critical_speed_rad_s
    N = 5
    c = NMPC(plant, NMPCSettings(max_time_s=NO_TIME_LIMIT_S, horizon=N), failure_injector=lambda k: k >= 2)
    x = np.array([0.62 * wc, plant.charge.holdup_at_filling(0.45), 1.3])
    F = 280 / 3.6
    kinds, us, plans = [], [], []
    for k in range(10):
        u = c.make_step({"speed_rad_s": x[0], "ore_holdup_kg": x[1], "hardness": x[2], "liner_state": 0.3,
                         "feed_kg_s": F})
        assert c.filter.ok(u, c._checked_prev, x[1], x[2], 0.3)
        kinds.append(c.last_solve.fallback)
        us.append(u)
        plans.append(None if c.plan_rad_s is None else c.plan_rad_s.copy())
        x = np.asarray(plant.f_step(x, u, [0.3, F], 30.0)).ravel()
    assert kinds[:2] == ["", ""]
    assert kinds[2:2 + N - 1] == ["shifted_plan"] * (N - 1)      # the rest of the last good plan
    assert kinds[2 + N - 1:] == ["hold"] * (10 - (2 + N - 1))     # then hold the previous setpoint
    plan = plans[1]
    for j in range(1, N):
        assert us[1 + j] == pytest.approx(plan[j], abs=1e-9) or c.filter.max_step > 0   # filtered plan move
    held = us[2 + N - 1:]
    assert np.allclose(held, held[0])


def test_limits_hold_at_every_step_with_random_failures_and_extreme_states(plant):
    wc = plant.critical_speed_rad_s
    rng = np.random.default_rng(11)
    tight = plant.with_limits(max_electrical_power_W=2.5e6, max_stator_current_A=300.0)
    c = NMPC(tight, NMPCSettings(max_time_s=NO_TIME_LIMIT_S, horizon=10, max_iter=15), failure_injector=lambda k: rng.random() < 0.3)
    # holdups at charge fillings 0.53 (above the interlock's trip), 0.25 (below the ball bed: no ore) and 0.48
    M = tight.charge.holdup_at_filling
    for x0 in ([0.50 * wc, M(0.53), 1.5], [0.95 * wc, M(0.25), 0.6], [0.75 * wc, M(0.48), 1.0]):
        c.reset()
        x = np.array(x0)
        for _ in range(15):
            u = c.make_step({"speed_rad_s": x[0], "ore_holdup_kg": x[1], "hardness": x[2], "liner_state": 0.8,
                             "feed_kg_s": 300 / 3.6})
            r = c.filter.ratios(u, x[1], x[2], 0.8)
            assert c.filter.ok(u, c._checked_prev, x[1], x[2], 0.8) or c.last_solve.limits_infeasible, r
            assert np.isfinite(u)
            x = np.asarray(tight.f_step(x, u, [0.8, 300 / 3.6], 30.0)).ravel()


def test_sqp_and_ipopt_agree(plant):
    wc = plant.critical_speed_rad_s
    st = {"speed_rad_s": 0.74 * wc, "ore_holdup_kg": plant.charge.holdup_at_filling(0.41), "hardness": 1.05,
          "liner_state": 0.1, "feed_kg_s": 260 / 3.6}
    u_i = NMPC(plant, NMPCSettings(max_time_s=NO_TIME_LIMIT_S, horizon=20, solver="ipopt", tol=1e-8)).make_step(st)
    # SQP on its own (no IPOPT rescue): with the exact, indefinite Hessian qpOASES broke down at horizon 20 at
    # every step; the shooting-gap penalty keeps each QP convex (NMPC._build)
    sqp = NMPC(plant, NMPCSettings(max_time_s=NO_TIME_LIMIT_S, horizon=20, solver="sqp", tol=1e-8, rescue_with_ipopt=False))
    u_s = sqp.make_step(st)
    assert sqp.last_solve.success and not sqp.last_solve.primary_failed, sqp.last_solve
    assert u_s == pytest.approx(u_i, abs=1e-5 * wc)


def _lagrangian_hessian_min_eig(ctl, st):
    """Smallest eigenvalue of the Hessian of the Lagrangian of ctl's NLP at its optimum for state st."""
    import casadi as ca

    nlp = ctl._sqp_args[2]
    wc = ctl.wc
    # the NLP's parameters: s0, M0 / holdup scale, H0, w, F, u_prev / critical speed
    p = np.array([st["speed_rad_s"] / wc, st["ore_holdup_kg"] / ctl.holdup_scale_kg, st["hardness"],
                  st["liner_state"], st["feed_kg_s"], st["speed_rad_s"] / wc])
    s = ca.nlpsol("ref", "ipopt", nlp, {"print_time": False, "ipopt": {"print_level": 0, "tol": 1e-10, "sb": "yes"}})
    z0, _, _ = ctl._initial_guess(p[0], p[1], p[2], p[5], False)
    sol = s(x0=np.clip(z0, ctl.lbx, ctl.ubx), p=p, lbx=ctl.lbx, ubx=ctl.ubx, lbg=ctl.lbg, ubg=ctl.ubg)
    assert s.stats()["success"]
    lam = ca.SX.sym("lam", nlp["g"].shape[0])
    H = ca.Function("H", [nlp["x"], nlp["p"], lam],
                    [ca.hessian(nlp["f"] + ca.dot(lam, nlp["g"]), nlp["x"])[0]])(sol["x"], p, sol["lam_g"])
    return float(np.linalg.eigvalsh(np.array(H))[0])


def test_gap_penalty_makes_the_sqp_hessian_positive_definite(plant, monkeypatch):
    """At a stress-test state (the holdup at charge filling 0.4832, 46.0 t, above its band; hardness 1.2) the
    Lagrangian's Hessian is indefinite: the holdup dynamics' curvature at stage 1 is about -5 in the scaled
    objective per (scaled holdup)^2, the NLP's holdup being in units of the plant's holdup scale, 0.1 of the
    mill volume of ore or 0.1 of filling (-500 per unit of filling^2), and the smallest eigenvalue, along the
    hardness, is about -20. With the shooting-gap penalty mu |dyn|^2 / 2 (mu = SQP_GAP_PENALTY) it is
    positive definite (measured 0.5), as Finsler's lemma says for mu above that curvature. Margin: the
    smallest eigenvalue must be > 0 with the penalty and < -1 without it (-100 per unit of filling^2 on the
    holdup; so the test fails if either the problem or the convexification changes)."""
    import milltwin.mpc.nmpc as nm

    wc = plant.critical_speed_rad_s
    st = {"speed_rad_s": 0.7095 * wc, "ore_holdup_kg": plant.charge.holdup_at_filling(0.4832), "hardness": 1.198,
          "liner_state": 0.0114, "feed_kg_s": 49.1}
    with_penalty = _lagrangian_hessian_min_eig(NMPC(plant, NMPCSettings(max_time_s=NO_TIME_LIMIT_S, horizon=20, solver="sqp")), st)
    monkeypatch.setattr(nm, "SQP_GAP_PENALTY", 0.0)
    without = _lagrangian_hessian_min_eig(NMPC(plant, NMPCSettings(max_time_s=NO_TIME_LIMIT_S, horizon=20, solver="sqp")), st)
    assert without < -1.0, without
    assert with_penalty > 0.0, with_penalty


def test_sqp_alone_solves_a_stressed_transient(plant):
    """From an extreme start (speed 0.93 of critical, outside the 0.60-0.90 band; the holdup at charge filling
    0.50, 50.3 t, above its band and at the feeder's trip; hard ore) the SQP alone, without the IPOPT rescue,
    solves every step of a 10-minute closed loop with the EKF. With CasADi's diagonal regularisation it ran
    out of 100 iterations on such transients (9.7 % of the stress test's steps); exact-Hessian steps need 3-9."""
    from milltwin.mpc import EKF, Disturbances, MillSimulator, ReducedDrive, run_closed_loop
    from milltwin.mpc.sim import truth_plant

    wc = plant.critical_speed_rad_s
    ctl = NMPC(plant, NMPCSettings(max_time_s=NO_TIME_LIMIT_S, horizon=20, solver="sqp", rescue_with_ipopt=False))
    sim = MillSimulator(plant, drive=ReducedDrive(truth_plant(plant)), speed_rad_s=0.93 * wc,
                        ore_holdup_kg=plant.charge.holdup_at_filling(0.50), hardness=1.3, liner_state=0.4)
    ekf = EKF(plant)
    ekf.reset(holdup0_kg=plant.charge.holdup_at_filling(0.40), hardness0=1.0)
    rng = np.random.default_rng(100003)
    k = run_closed_loop(ctl, sim, ekf, Disturbances.random(rng, 600.0), 600.0, 30.0, seed=3).kpis
    assert k["primary_solver_failures"] == 0 and k["fallbacks"] == 0 and k["hard_limit_violations"] == 0, k


@pytest.mark.skipif(__import__("shutil").which("gcc") is None, reason="needs gcc")
def test_compiled_nlp_equals_the_interpreted_one_and_is_cached(plant, tmp_path, monkeypatch):
    # codegen: the same NLP as C (one mapped stage), compiled once per problem and reused from the cache
    monkeypatch.setenv("MILLTWIN_CACHE", str(tmp_path))
    wc = plant.critical_speed_rad_s
    st = {"speed_rad_s": 0.74 * wc, "ore_holdup_kg": plant.charge.holdup_at_filling(0.41), "hardness": 1.05,
          "liner_state": 0.1, "feed_kg_s": 260 / 3.6}
    u_i = NMPC(plant, NMPCSettings(max_time_s=NO_TIME_LIMIT_S, horizon=6, tol=1e-8)).make_step(st)
    c1 = NMPC(plant, NMPCSettings(max_time_s=NO_TIME_LIMIT_S, horizon=6, tol=1e-8, codegen=True))
    lib = c1.compiled_library
    mtime = __import__("os").stat(lib).st_mtime_ns
    u_c = c1.make_step(st)
    assert c1.last_solve.success
    # the same problem to the solver tolerance: tol 1e-8 on a setpoint of order 1 (fraction of critical)
    assert u_c == pytest.approx(u_i, abs=1e-6 * wc)
    c2 = NMPC(plant, NMPCSettings(max_time_s=NO_TIME_LIMIT_S, horizon=6, tol=1e-8, codegen=True))
    assert c2.compiled_library == lib and __import__("os").stat(lib).st_mtime_ns == mtime   # not recompiled
    assert len(list(tmp_path.rglob("*.so"))) == 1


def test_stage_wise_hessian_equals_casadis(plant):
    """The SQP's Lagrangian Hessian assembled from the stages' own Hessians (NMPC._stage_hessian, compiled
    with codegen) equals CasADi's Hessian of the whole Lagrangian, gap penalty included, at random primal and
    dual points: both are exact second derivatives of the same sum, so they differ by round-off only (the
    sums in another order: 1e-10 of the largest entry)."""
    import casadi as ca

    from milltwin.mpc.nmpc import SQP_GAP_PENALTY

    N = 6
    c = NMPC(plant, NMPCSettings(horizon=N, solver="sqp"))              # interpreted: CasADi's own Hessian
    theirs = c._solver_cold.get_function("nlp_hess_l")
    ours = NMPC._stage_hessian(c._stage_fn, N, c._context_fn, SQP_GAP_PENALTY)
    assert ours.sparsity_out(0).is_symmetric()
    rng = np.random.default_rng(3)
    base = np.concatenate([np.tile([0.75, 0.8, 1.0], N), 0.75 * np.ones(N), 0.01 * np.ones(N)])
    for lam_f in (1.0, 0.3):
        z = np.clip(base + 0.03 * rng.standard_normal(5 * N), c.lbx, c.ubx)
        p = np.array([0.76, 0.8, 1.1, 0.2, 70.0, 0.75])
        lam_g = rng.standard_normal(c.ng)
        a = ca.DM(theirs(z, p, lam_f, lam_g)).full()
        b = ca.DM(ours(z, p, lam_f, lam_g)).full()
        assert np.abs(a - b).max() <= 1e-10 * np.abs(a).max()


@pytest.mark.skipif(__import__("shutil").which("gcc") is None, reason="needs gcc")
def test_compiled_sqp_equals_the_interpreted_one(plant, tmp_path, monkeypatch):
    # codegen with the stage-wise Hessian in the library: the same SQP iterates as CasADi's own Hessian,
    # so the same setpoint to the solver's tolerance (1e-8 on a setpoint of order 1)
    monkeypatch.setenv("MILLTWIN_CACHE", str(tmp_path))
    wc = plant.critical_speed_rad_s
    st = {"speed_rad_s": 0.74 * wc, "ore_holdup_kg": plant.charge.holdup_at_filling(0.41), "hardness": 1.05,
          "liner_state": 0.1, "feed_kg_s": 260 / 3.6}
    kw = dict(max_time_s=NO_TIME_LIMIT_S, horizon=6, tol=1e-8, solver="sqp", rescue_with_ipopt=False)
    interp, comp = NMPC(plant, NMPCSettings(**kw)), NMPC(plant, NMPCSettings(codegen=True, **kw))
    u_i, u_c = interp.make_step(st), comp.make_step(st)
    assert interp.last_solve.success and comp.last_solve.success
    assert u_c == pytest.approx(u_i, abs=1e-6 * wc)
    assert comp.last_solve.iterations == interp.last_solve.iterations


def test_real_time_iterations_track_the_converged_sqp(plant):
    """Real-time iteration (one SQP iteration per step from the shifted previous solution, Diehl et al.
    2005): every step is an answer (no fallback), holds the hard limits (the filter checks each setpoint, see
    _track_prev), takes one iteration after the first, and follows the converged SQP's setpoints through a
    hardness step to within 1 % of critical speed (measured 0.6-0.9 %, benchmarks/mpc_rti.md) and to 1e-3 of
    it once the loop is steady."""
    wc = plant.critical_speed_rad_s
    F = 250 / 3.6
    kw = dict(max_time_s=NO_TIME_LIMIT_S, horizon=20, solver="sqp", rescue_with_ipopt=False)
    full, rti = NMPC(plant, NMPCSettings(**kw)), NMPC(plant, NMPCSettings(real_time_iteration=True, **kw))
    x = np.array([0.80 * wc, plant.charge.holdup_at_filling(0.42), 1.0])
    diffs = []
    for k in range(24):
        H = 1.2 if k >= 8 else 1.0
        st = {"speed_rad_s": x[0], "ore_holdup_kg": x[1], "hardness": H, "liner_state": 0.0, "feed_kg_s": F}
        u = rti.make_step(st)
        full.u_prev = rti._checked_prev              # the same problem for both
        u_full = full.make_step(st)
        s = rti.last_solve
        assert s.success and not s.fallback, s
        if k > 0:
            assert s.iterations == 1
        diffs.append(abs(u - u_full) / wc)
        x = np.asarray(plant.f_step(x, u, [0.0, F], 30.0)).ravel()
    assert max(diffs) < 1e-2
    assert max(diffs[-4:]) < 1e-3
    with pytest.raises(InputError) as e:
        NMPCSettings(real_time_iteration=True, solver="ipopt")
    assert e.value.field == "real_time_iteration"


def test_sparse_and_dense_qpoases_give_the_same_setpoints(plant):
    """qpOASES on sparse or dense matrices solves the same strictly convex QP (the gap penalty makes it
    convex, docs/mpc.md), whose minimiser is unique: the same setpoints through a hardness step, converged and
    with real-time iterations. 1e-9 of critical speed bounds the round-off of two factorisations of the same
    QP carried through 12 steps, far below the SQP's tolerance (1e-6); measured 2e-16
    (benchmarks/mpc_qp_sparse.md)."""
    wc = plant.critical_speed_rad_s
    F = 250 / 3.6
    for rti in (False, True):
        kw = dict(max_time_s=NO_TIME_LIMIT_S, horizon=10, solver="sqp", rescue_with_ipopt=False, real_time_iteration=rti)
        sparse, dense = NMPC(plant, NMPCSettings(qp_sparse=True, **kw)), NMPC(plant, NMPCSettings(qp_sparse=False, **kw))
        x = np.array([0.80 * wc, plant.charge.holdup_at_filling(0.42), 1.0])
        for k in range(12):
            st = {"speed_rad_s": x[0], "ore_holdup_kg": x[1], "hardness": 1.2 if k >= 4 else 1.0, "liner_state": 0.0,
                  "feed_kg_s": F}
            u_s, u_d = sparse.make_step(st), dense.make_step(st)
            assert sparse.last_solve.success and dense.last_solve.success
            assert u_s == pytest.approx(u_d, abs=1e-9 * wc)
            x = np.asarray(plant.f_step(x, u_s, [0.0, F], 30.0)).ravel()
