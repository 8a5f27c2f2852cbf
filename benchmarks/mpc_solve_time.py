"""NMPC solve time per step at horizons 10, 20, 40 for each solver option, against the same OCP in
do-mpc measured in the same run (results: mpc_solve_time.md).

Closed loop on the controller's own model (plant = ``MillPlant.f_step``, no noise; the analytic seed-003
plant with the standard soft holdup band, ``mpc_8h.standard_plant``) from an off-optimum state (80 % of
critical, the ore holdup at charge filling 0.42, 30.2 t) with a hardness step (1.0 -> 1.2) after 10 steps
and a feed step (250 -> 280 t/h) after 25; 40 steps of 30 s per configuration. Timed: the wall time of the whole ``make_step`` call (our NMPC: build the
guess, solve, filter; do-mpc: its ``make_step``). The first (cold) step is included in the max and
excluded from median and p95.

The do-mpc problem is the same OCP: discrete model = ``MillPlant.step_expr`` (the same exact speed lag and
RK4 step) on the same scaled states (the holdup M in units of the plant's ``holdup_scale_kg``), an extra
state holding the previous input for the ramp constraint, the same stage cost (energy, wear, throughput
value at (U_k, M_k)), terminal holdup value, move penalty as do-mpc's rterm, torque and power constraints at
(U_k, M_k) and (U_k, M_{k+1}), the holdup band as do-mpc soft constraints on M_{k+1} in tonnes (linear
penalty per tonne; ours adds a quadratic part, inactive here since the band is not violated), IPOPT with
the same tolerances. do-mpc needs ``pip install do-mpc`` (the ``bench`` extra); it is not needed by the tests.

    python benchmarks/mpc_solve_time.py [--quick] [--codegen]
"""
from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent))
sys.path.insert(0, str(HERE))
import _machine as machine  # noqa: E402

from milltwin.mpc import NMPC, NMPCSettings, analytic_mill_table  # noqa: E402
from mpc_8h import standard_plant  # noqa: E402

DT = 30.0


def disturbance(k):
    return (1.2 if k >= 10 else 1.0), (280.0 if k >= 25 else 250.0) / 3.6


def initial_state(plant):
    """(speed [rad/s], ore holdup [kg], hardness) at the start: 80 % of critical, the holdup at charge filling
    0.42."""
    return np.array([0.80 * plant.critical_speed_rad_s, plant.charge.holdup_at_filling(0.42), 1.0])


def run_ours(plant, settings, steps):
    t0 = time.perf_counter()
    c = NMPC(plant, settings)
    build = time.perf_counter() - t0
    x = initial_state(plant)
    times, its, us, fails, primary = [], [], [], 0, 0
    for k in range(steps):
        H, F = disturbance(k)
        x[2] = H
        t = time.perf_counter()
        u = c.make_step({"speed_rad_s": x[0], "ore_holdup_kg": x[1], "hardness": H, "liner_state": 0.2,
                         "feed_kg_s": F})
        times.append(time.perf_counter() - t)
        its.append(c.last_solve.iterations)
        fails += not c.last_solve.success
        primary += c.last_solve.primary_failed
        us.append(u)
        x = np.asarray(plant.f_step(x, u, [0.2, F], DT)).ravel()
    return np.array(times), np.array(its), np.array(us), (fails, primary), build


def build_do_mpc(plant, N, tol):
    import casadi as ca
    import do_mpc

    pl = plant
    wc = pl.critical_speed_rad_s
    lim, econ = pl.limits, pl.economics
    c_E, c_w, v = pl.cost_rates()
    Ms = pl.holdup_scale_kg
    model = do_mpc.model.Model("discrete", "SX")
    s = model.set_variable("_x", "s")
    m = model.set_variable("_x", "m")            # ore holdup / holdup scale
    H = model.set_variable("_x", "H")
    u_last = model.set_variable("_x", "u_last")
    U = model.set_variable("_u", "U")
    w = model.set_variable("_tvp", "w")
    F = model.set_variable("_tvp", "F")
    p = ca.vertcat(w, F)
    ctx = pl.context(w)
    xn = pl.step_expr(ca.vertcat(s * wc, m * Ms, H), U * wc, p, DT, ctx)
    model.set_rhs("s", xn[0] / wc)
    model.set_rhs("m", xn[1] / Ms)
    model.set_rhs("H", xn[2])
    model.set_rhs("u_last", U)
    y0 = pl.outputs_expr(m * Ms, H, U * wc, p, ctx)
    P1, T1 = pl.outputs_expr(xn[1], H, U * wc, p, ctx, only_power=True)
    idx = pl.OUTPUTS
    scale = 1.0 / (c_E * lim.max_electrical_power_W * DT)
    stage = DT * (c_E * y0[idx.index("power_W")] + c_w * y0[idx.index("wear_volume_rate_m3_s")]
                  - v * y0[idx.index("throughput_kg_s")])
    import math

    from milltwin.mpc.nmpc import NMPCSettings as _S

    margin = _S().constraint_margin
    T_I = lim.rated_torque_N_m * math.sqrt((lim.max_stator_current_A**2 - lim.no_load_current_A**2)
                                           / (lim.rated_current_A**2 - lim.no_load_current_A**2))
    T_lim = min(lim.max_motor_torque_N_m, T_I) * (1 - margin)
    P_lim = lim.max_electrical_power_W * (1 - margin)
    ramp = lim.ramp_rate_rad_s2 * DT / wc
    model.set_expression("stage", stage * scale)
    model.set_expression("terminal", -v * Ms * m * scale)
    model.set_expression("T0", y0[idx.index("motor_torque_N_m")] / T_lim)
    model.set_expression("P0", y0[idx.index("power_W")] / P_lim)
    model.set_expression("T1", T1 / T_lim)
    model.set_expression("P1", P1 / P_lim)
    model.set_expression("du", U - u_last)
    model.set_expression("M_next_t", xn[1] / 1000.0)      # holdup at k + 1 [t]
    model.setup()
    mpc = do_mpc.controller.MPC(model)
    mpc.settings.n_horizon = N
    mpc.settings.t_step = DT
    mpc.settings.store_full_solution = False
    mpc.settings.nlpsol_opts = {"ipopt.print_level": 0, "print_time": 0, "ipopt.sb": "yes", "ipopt.tol": tol,
                                "ipopt.acceptable_tol": max(10 * tol, 1e-5), "ipopt.constr_viol_tol": 1e-8,
                                "ipopt.mu_strategy": "adaptive"}
    aux = model.aux
    mpc.set_objective(lterm=aux["stage"], mterm=aux["terminal"])
    mpc.set_rterm(U=econ.move_penalty_per_pct2 * 1e4 * scale)
    mpc.bounds["lower", "_u", "U"] = lim.speed_min_fraction_critical
    mpc.bounds["upper", "_u", "U"] = lim.speed_max_fraction_critical
    for name in ("T0", "P0", "T1", "P1"):
        mpc.set_nl_cons(name, aux[name], ub=1.0)
    mpc.set_nl_cons("ramp_up", aux["du"], ub=ramp)
    mpc.set_nl_cons("ramp_dn", -aux["du"], ub=ramp)
    pen = econ.holdup_penalty_per_h / 3600.0 * DT * scale         # per tonne outside the band
    band_lo, band_hi = econ.band_kg()
    if math.isfinite(band_hi):
        mpc.set_nl_cons("M_hi", aux["M_next_t"], ub=band_hi / 1000.0, soft_constraint=True, penalty_term_cons=pen)
    if band_lo > 0.0:
        mpc.set_nl_cons("M_lo", -aux["M_next_t"], ub=-band_lo / 1000.0, soft_constraint=True, penalty_term_cons=pen)
    tvp = mpc.get_tvp_template()
    state = {"w": 0.2, "F": 250 / 3.6}

    def tvp_fun(t_now):
        for k in range(N + 1):
            tvp["_tvp", k, "w"] = state["w"]
            tvp["_tvp", k, "F"] = state["F"]
        return tvp

    mpc.set_tvp_fun(tvp_fun)
    mpc.setup()
    return mpc, state


def run_do_mpc(plant, N, steps, tol):
    t0 = time.perf_counter()
    mpc, state = build_do_mpc(plant, N, tol)
    build = time.perf_counter() - t0
    wc = plant.critical_speed_rad_s
    Ms = plant.holdup_scale_kg
    x = initial_state(plant)
    u_prev = min(max(x[0], plant.speed_bounds_rad_s()[0]), plant.speed_bounds_rad_s()[1]) / wc
    first = True
    times, us = [], []
    for k in range(steps):
        H, F = disturbance(k)
        x[2] = H
        state["F"] = F
        x0 = np.array([x[0] / wc, x[1] / Ms, H, u_prev]).reshape(-1, 1)
        if first:
            mpc.x0 = x0
            mpc.u0 = np.array([[u_prev]])
            mpc.set_initial_guess()
            first = False
        t = time.perf_counter()
        u = float(mpc.make_step(x0)[0, 0]) * wc
        times.append(time.perf_counter() - t)
        us.append(u)
        u_prev = u / wc
        x = np.asarray(plant.f_step(x, u, [0.2, F], DT)).ravel()
    return np.array(times), np.array(us), build


def stats_ms(t):
    rest = t[1:] if t.size > 1 else t
    return 1e3 * np.median(rest), 1e3 * np.percentile(rest, 95), 1e3 * np.max(t)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="horizon 10 only, 15 steps")
    ap.add_argument("--codegen", action="store_true", help="also the gcc-compiled options (~16 s of gcc per problem, cache cleared first)")
    ap.add_argument("--out", default=str(HERE / "mpc_solve_time.md"))
    a = ap.parse_args(argv)
    import os

    import tempfile

    os.environ["MILLTWIN_CACHE"] = tempfile.mkdtemp(prefix="milltwin_bench_")   # build s includes the compile
    load0 = os.getloadavg()
    plant = standard_plant(analytic_mill_table())
    horizons = (10,) if a.quick else (10, 20, 40)
    steps = 15 if a.quick else 40
    tol = 1e-6
    options = [("ipopt", dict(solver="ipopt")), ("sqp + qpOASES", dict(solver="sqp", qp_solver="qpoases")),
               ("sqp + QRQP", dict(solver="sqp", qp_solver="qrqp"))]
    if a.codegen:
        options += [("sqp + qpOASES + gcc", dict(solver="sqp", qp_solver="qpoases", codegen=True)),
                    ("sqp + qpOASES + gcc, real-time iteration",
                     dict(solver="sqp", qp_solver="qpoases", codegen=True, real_time_iteration=True)),
                    ("sqp + qpOASES (dense) + gcc, real-time iteration",
                     dict(solver="sqp", qp_solver="qpoases", codegen=True, real_time_iteration=True, qp_sparse=False)),
                    ("ipopt + gcc", dict(solver="ipopt", codegen=True))]
    rows = []
    for N in horizons:
        t_do, u_do, b_do = run_do_mpc(plant, N, steps, tol)
        med_do, p95_do, max_do = stats_ms(t_do)
        rows.append((N, "do-mpc (IPOPT, same OCP)", med_do, p95_do, max_do, float("nan"), 0, b_do, 1.0, 0.0))
        for name, kw in options:
            t, its, us, fails, build = run_ours(plant, NMPCSettings(horizon=N, tol=tol, **kw), steps)
            med, p95, mx = stats_ms(t)
            dev = float(np.max(np.abs(us - u_do)) / plant.critical_speed_rad_s)
            rows.append((N, name, med, p95, mx, float(np.median(its[1:])), fails, build, med_do / med, dev))
            print(rows[-1], flush=True)
            write(a, rows, steps, load0)


def write(a, rows, steps, load0):
    import os

    load1 = os.getloadavg()
    lines = ["# NMPC solve time per step", "",
             f"`python benchmarks/mpc_solve_time.py{' --quick' if a.quick else ''}{' --codegen' if a.codegen else ''}`"
             f" — {machine.description()}; load average "
             f"{load0[0]:.2f} at start, {load1[0]:.2f} at end. {steps} closed-loop steps of 30 s per row "
             "(hardness and feed steps), the controller's own model as plant. Times: wall time of one "
             "`make_step` [ms]; median and p95 without the first (cold) step, max with it. Tables: ANALYTIC "
             "seed-003 table (not DEM).", "",
             "| horizon | solver | median ms | p95 ms | max ms | median iterations | failures (primary solver / after rescue) | build s | "
             "do-mpc median / this median | max setpoint difference to do-mpc [fraction of critical] |",
             "|---|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        lines.append(f"| {r[0]} | {r[1]} | {r[2]:.1f} | {r[3]:.1f} | {r[4]:.1f} | "
                     f"{'' if r[5] != r[5] else f'{r[5]:.0f}'} | {r[6] if isinstance(r[6], int) else f'{r[6][1]} / {r[6][0]}'} | {r[7]:.1f} | {r[8]:.1f} | "
                     f"{'' if r[1].startswith('do-mpc') else f'{r[9]:.1e}'} |")
    lines.append("")
    Path(a.out).write_text("\n".join(lines))


if __name__ == "__main__":
    main()
