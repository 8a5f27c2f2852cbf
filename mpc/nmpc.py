"""Economic NMPC of mill speed: multiple shooting, IPOPT or SQP (qpOASES / OSQP / QRQP), optional C code
generation (CasADi JIT through the system gcc), shifted warm start, budgets, fallback, hard-limit filter.

Optimal control problem (stage k = 0..N-1, sample dt; normalised speeds ``s = speed / speed_critical``)::

    min  sum_k [ dt (c_E P_el(U_k, M_k) + c_w Wdot(U_k, M_k) - v G(U_k, M_k, H_k))
                 + r (100 (U_k - U_{k-1}))^2 + dt (rho_1 E_k + rho_2 E_k^2) ] - v M_N
    s.t. X_0 = x_hat,  X_{k+1} = step(X_k, U_k; w, F)                     (plant.f_step)
         s_min <= U_k <= s_max,   |U_k - U_{k-1}| <= ramp dt / speed_c  (U_{-1}: last applied setpoint)
         T_m(U_k, M) <= T_lim (1 - m),  P_el(U_k, M) <= P_lim (1 - m)   for M = M_k and M_{k+1}
         M_k - E_k <= M_max,  M_k + E_k >= M_min,  E_k >= 0              (soft holdup band, E in t)

``M`` is the ore holdup [kg] (the plant's state; inside the NLP it is scaled by the plant's
``holdup_scale_kg`` so that every variable is of order one).

``T_lim`` is the lower of the torque limit and the torque at which the stator current reaches its limit
(current rises monotonically with torque); ``m`` is a small back-off (``constraint_margin``) so that a
solution converged to the solver's tolerance is inside the exact limits the filter checks. Prices
``c_E, c_w, v`` come from :class:`mpc.plant.EconomicSettings` through the shared cost model
(:class:`millbase.economics.CostModel`, :meth:`mpc.plant.MillPlant.cost_model`); ``rho_1 = rho_2`` = its holdup penalty
[currency/h per t]; ``r`` its move penalty [currency per (1 % of critical)^2].

Every setpoint leaves :meth:`NMPC.make_step` through :class:`HardLimitFilter`: inside the speed band, within
the ramp of the previous setpoint, and with the model's torque, current and power at the present holdup
estimate within their limits (the feasible speed nearest the candidate; if no admissible speed is
feasible, the one that violates least, flagged). When the solver fails (status, budget), the controller
applies the next move of the last successful plan (shifted plan), and once that is used up, holds the
previous setpoint.
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass
from typing import Callable, Mapping

import numpy as np

from milltwin.millbase.errors import InputError

SOLVERS = ("ipopt", "sqp")
QP_SOLVERS = ("qpoases", "osqp", "qrqp")
# weight of the shooting-gap penalty that convexifies the SQP's QPs (see NMPC._build); in the units of the
# scaled objective (one step at full power costs ~1) per (fraction of critical, scaled holdup, hardness)^2
SQP_GAP_PENALTY = 1.0e4


def codegen_cache_dir():
    """Where compiled NLPs are kept: ``$MILLTWIN_CACHE/nmpc`` (default ``~/.cache/milltwin/nmpc``)."""
    import os
    from pathlib import Path

    root = os.environ.get("MILLTWIN_CACHE") or os.path.join(os.path.expanduser("~"), ".cache", "milltwin")
    d = Path(root) / "nmpc"
    d.mkdir(parents=True, exist_ok=True)
    return d


@dataclass(frozen=True)
class NMPCSettings:
    """Settings of :class:`NMPC`.

    ======================= ====== ===================================================================
    Parameter               Unit   Description
    ======================= ====== ===================================================================
    horizon                 -      prediction steps N
    sample_time_s           s      sample time dt
    solver                  -      "ipopt" (interior point) or "sqp" (CasADi sqpmethod + a QP solver)
    qp_solver               -      "qpoases", "osqp" or "qrqp" (for solver="sqp")
    qp_sparse               -      qpOASES on sparse matrices (its SQProblem with sparse H and A) instead of
                                   dense: the same iterates; with real-time iterations at N = 20 p95 2.8
                                   against 4.9 ms (benchmarks/mpc_solve_time.md), converged no clear
                                   difference (benchmarks/mpc_qp_sparse.md)
    codegen                 -      compile the NLP's functions to C with gcc -O1, cached on disk
                                   (:func:`codegen_cache_dir`; seconds the first time, then none)
    max_iter                -      iteration budget per step
    max_time_s              s      time budget per step (IPOPT max_cpu_time; for SQP checked afterwards:
                                   a solve over budget counts as failed and the fallback is used)
    tol                     -      optimality tolerance
    warm_start              -      start from the shifted previous solution (primal and dual)
    constraint_margin       -      back-off of torque, current and power limits inside the NLP
    filter_grid             -      candidate speeds the hard-limit filter tries across its window
    rescue_with_ipopt       -      solver="sqp": when SQP fails, solve the same step once more with IPOPT
                                   from a cold start before falling back (and rebuild the SQP solver,
                                   whose QP solver may keep a broken active set)
    real_time_iteration     -      solver="sqp": one SQP iteration per step from the shifted previous
                                   solution, its iterate used (real-time iteration, Diehl, Bock and
                                   Schloeder, SIAM J. Control Optim. 43(5), 2005); the first step and
                                   any step after a fallback still iterate to convergence
    ======================= ====== ===================================================================
    """

    horizon: int = 20
    sample_time_s: float = 30.0
    solver: str = "ipopt"
    qp_solver: str = "qpoases"
    qp_sparse: bool = True
    codegen: bool = False
    max_iter: int = 100
    max_time_s: float = 1.0
    tol: float = 1e-6
    warm_start: bool = True
    constraint_margin: float = 0.002
    filter_grid: int = 201
    rescue_with_ipopt: bool = True
    real_time_iteration: bool = False

    def __post_init__(self):
        if not (isinstance(self.horizon, (int, np.integer)) and 1 <= self.horizon <= 500):
            raise InputError("horizon", self.horizon, "must be an integer in [1, 500]")
        if not (math.isfinite(self.sample_time_s) and self.sample_time_s > 0):
            raise InputError("sample_time_s", self.sample_time_s, "must be > 0 s")
        if self.solver not in SOLVERS:
            raise InputError("solver", self.solver, f"must be one of {SOLVERS}")
        if self.qp_solver not in QP_SOLVERS:
            raise InputError("qp_solver", self.qp_solver, f"must be one of {QP_SOLVERS}")
        if not (isinstance(self.max_iter, (int, np.integer)) and self.max_iter >= 1):
            raise InputError("max_iter", self.max_iter, "must be an integer >= 1")
        if not self.max_time_s > 0:
            raise InputError("max_time_s", self.max_time_s, "must be > 0 s")
        if not 0 < self.tol < 1:
            raise InputError("tol", self.tol, "must be in (0, 1)")
        if not 0 <= self.constraint_margin < 0.2:
            raise InputError("constraint_margin", self.constraint_margin, "must be in [0, 0.2)")
        if self.filter_grid < 3:
            raise InputError("filter_grid", self.filter_grid, "must be >= 3")
        if self.real_time_iteration and self.solver != "sqp":
            raise InputError("real_time_iteration", True, "needs solver = \"sqp\"")


@dataclass
class SolveStats:
    """What the last :meth:`NMPC.make_step` did."""

    iterations: int = 0
    time_s: float = 0.0
    status: str = ""
    success: bool = False
    fallback: str = ""           # "", "shifted_plan" or "hold"
    primary_failed: bool = False  # the configured solver failed (then rescued, or the fallback was used)
    rescued: bool = False         # solved by the IPOPT rescue
    warm: bool = False
    filter_moved: bool = False   # the hard-limit filter changed the candidate
    limits_infeasible: bool = False


def _state_of(x, defaults, plant=None) -> dict:
    """The controller's state from ``x``: a mapping (missing keys keep ``defaults``) or (speed, holdup,
    hardness). A mapping may give the charge as ``filling_fraction`` instead of ``ore_holdup_kg`` on a table
    whose ore is stacked above the ball bed (read as the holdup through the plant's charge model)."""
    if isinstance(x, Mapping):
        d = dict(defaults)
        d.update({k: float(v) for k, v in x.items() if k in ("speed_rad_s", "ore_holdup_kg", "hardness",
                                                            "liner_state", "feed_kg_s", "power_W")})
        if "filling_fraction" in x and "ore_holdup_kg" not in x:
            if plant is None:
                raise InputError("x.filling_fraction", x["filling_fraction"], "give the ore holdup (ore_holdup_kg)")
            d["ore_holdup_kg"] = holdup_of_filling(plant, x["filling_fraction"], "x.filling_fraction")
        return d
    a = np.asarray(x, dtype=float).ravel()
    if a.size != 3:
        raise InputError("x", a.tolist(), "must be a mapping or (speed_rad_s, ore_holdup_kg, hardness)")
    d = dict(defaults)
    d.update(speed_rad_s=a[0], ore_holdup_kg=a[1], hardness=a[2])
    return d


def holdup_of_filling(plant, filling_fraction, field: str) -> float:
    """The holdup [kg] at a charge filling on a stacked table (:meth:`millbase.charge.ChargeModel.holdup_at_filling`);
    refused on a table whose ore sits in the voids, where the filling does not give the holdup."""
    if plant.charge.reading == "voids":
        raise InputError(field, filling_fraction, "does not give the holdup on a table whose ore sits in the ball "
                                                  "bed's voids: give ore_holdup_kg")
    return float(plant.charge.holdup_at_filling(float(filling_fraction)))


class HardLimitFilter:
    """Projects a speed setpoint onto the hard limits (speed band, ramp, torque, current, power).

    Parameters
    ----------
    plant : MillPlant
    sample_time_s : float  The controller's sample time (ramp per step = ramp rate x dt).
    n_grid : int  Speeds tried across the admissible window when the candidate is infeasible.
    """

    def __init__(self, plant, sample_time_s: float, n_grid: int = 201):
        import casadi as ca

        self.plant = plant
        self.dt = float(sample_time_s)
        lim = plant.limits
        self.lo, self.hi = plant.speed_bounds_rad_s()
        self.max_step = lim.ramp_rate_rad_s2 * self.dt
        self.n_grid = int(n_grid)
        x, u, p = ca.SX.sym("x", 3), ca.SX.sym("u"), ca.SX.sym("p", 2)
        y = plant.f_out_at_u(x, u, p)
        idx = plant.OUTPUTS
        ratios = ca.vertcat(y[idx.index("motor_torque_N_m")] / lim.max_motor_torque_N_m,
                            y[idx.index("stator_current_A")] / lim.max_stator_current_A,
                            y[idx.index("power_W")] / lim.max_electrical_power_W)
        f = ca.Function("limit_ratios", [x, u, p], [ratios])
        self._ratio = f
        self._ratio_map = f.map(self.n_grid)

    def window(self, u_prev: float) -> tuple[float, float]:
        """Admissible setpoints this step: the speed band intersected with the ramp around ``u_prev``."""
        return max(self.lo, u_prev - self.max_step), min(self.hi, u_prev + self.max_step)

    def ratios(self, u, M, H, w, F=0.0) -> np.ndarray:
        """(torque, current, power) / limit at setpoint u [rad/s] and holdup M [kg] (model, steady speed)."""
        return np.asarray(self._ratio([0.0, M, H], u, [w, F])).ravel()

    def ok(self, u, u_prev, M, H, w, tol=1e-9) -> bool:
        a, b = self.window(u_prev)
        return a - tol <= u <= b + tol and bool(np.all(self.ratios(u, M, H, w) <= 1.0 + tol))

    def project(self, u, u_prev, M, H, w) -> tuple[float, bool, bool]:
        """(setpoint, moved, infeasible): the feasible setpoint nearest ``u``."""
        a, b = self.window(u_prev)
        u_c = float(min(max(u, a), b)) if math.isfinite(u) else float(min(max(u_prev, a), b))
        moved = not abs(u_c - u) <= 1e-9 * max(1.0, abs(u))     # below the solver's tolerance is not a move
        if np.all(self.ratios(u_c, M, H, w) <= 1.0):
            return u_c, moved, False
        grid = np.linspace(a, b, self.n_grid)
        X = np.tile(np.array([[0.0], [M], [H]]), (1, self.n_grid))
        P = np.tile(np.array([[w], [0.0]]), (1, self.n_grid))
        R = np.asarray(self._ratio_map(X, grid[None, :], P))
        worst = R.max(axis=0)
        feas = np.flatnonzero(worst <= 1.0)
        if feas.size:
            k = feas[np.argmin(np.abs(grid[feas] - u_c))]
            return float(grid[k]), True, False
        return float(grid[int(np.argmin(worst))]), True, True


class NMPC:
    """Economic NMPC of mill speed.

    Parameters
    ----------
    plant : MillPlant  The controller's model.
    settings : NMPCSettings
    failure_injector : callable or None  ``f(step_index) -> bool``; True makes that step's solve count as
        failed (tests of the fallback).

    ``make_step(x) -> u``: ``x`` a mapping with ``speed_rad_s``, ``ore_holdup_kg``, ``hardness``,
    ``liner_state`` and ``feed_kg_s`` (the estimate; missing keys keep their last values), or an array
    ``(speed, holdup, hardness)``; returns the speed setpoint [rad/s]. ``last_solve`` holds a
    :class:`SolveStats`; ``plan_rad_s`` the last successful plan.
    """

    def __init__(self, plant, settings: NMPCSettings | None = None, failure_injector: Callable | None = None):
        self.plant = plant
        self.settings = settings or NMPCSettings()
        self.failure_injector = failure_injector
        self.filter = HardLimitFilter(plant, self.settings.sample_time_s, self.settings.filter_grid)
        self._defaults = {"speed_rad_s": float("nan"), "ore_holdup_kg": plant.holdup_scale_kg, "hardness": 1.0,
                          "liner_state": 0.0,
                          "feed_kg_s": plant.ore.nominal_feed_t_h / 3.6}
        self._build()
        self.reset()

    # ------------------------------------------------------------------ problem
    def _build(self):
        import casadi as ca

        S, pl = self.settings, self.plant
        N, dt = S.horizon, S.sample_time_s
        lim = pl.limits
        wc = pl.critical_speed_rad_s
        self.wc = wc
        cm = pl.cost_model()
        c_E, v = cm.energy_price_per_J, cm.ore_value_per_kg
        econ = pl.economics
        T_I = lim.rated_torque_N_m * math.sqrt((lim.max_stator_current_A**2 - lim.no_load_current_A**2)
                                               / (lim.rated_current_A**2 - lim.no_load_current_A**2))
        T_lim = min(lim.max_motor_torque_N_m, T_I) * (1.0 - S.constraint_margin)
        P_lim = lim.max_electrical_power_W * (1.0 - S.constraint_margin)
        scale = 1.0 / (c_E * lim.max_electrical_power_W * dt + 1e-30) if c_E > 0 else 1.0 / (1e-3 * dt)
        self._cost_scale = scale
        idx = pl.OUTPUTS
        iP, iT, iG, iW = idx.index("power_W"), idx.index("motor_torque_N_m"), idx.index("throughput_kg_s"), \
            idx.index("wear_volume_rate_m3_s")
        rho = econ.holdup_penalty_per_h / 3600.0 * dt
        Ms = pl.holdup_scale_kg
        self.holdup_scale_kg = Ms
        et = Ms / 1000.0             # tonnes per unit of the scaled slack
        r = econ.move_penalty_per_pct2
        # one stage k -> k + 1 as an SX function of (X_k, X_{k+1}, U_k, U_{k-1}, E_k, (w, F), context), the
        # context being the surrogate's liner-state part (plant.context_vector), computed once per horizon
        SX = ca.SX
        xk, xk1, uk, prev, ek, pw = SX.sym("xk", 3), SX.sym("xk1", 3), SX.sym("uk"), SX.sym("u_prev"), \
            SX.sym("ek"), SX.sym("p", 2)
        cv = SX.sym("ctx", pl.context_vector(SX.sym("w")).shape[0])
        ctx = pl.context_from_vector(cv)
        xn = pl.step_expr(ca.vertcat(xk[0] * wc, xk[1] * Ms, xk[2]), uk * wc, pw, dt, ctx)
        y0 = pl.outputs_expr(xk[1] * Ms, xk[2], uk * wc, pw, ctx)
        P1, T1 = pl.outputs_expr(xk1[1] * Ms, xk1[2], uk * wc, pw, ctx, only_power=True)
        cost_k = (dt * (cm.cost_rate(y0[iP], y0[iW]) - v * y0[iG]) + r * (100.0 * (uk - prev)) ** 2
                  + rho * (et * ek + (et * ek) ** 2))
        stage = ca.Function("nmpc_stage", [xk, xk1, uk, prev, ek, pw, cv],
                            [ca.vertcat(xk1[0] - xn[0] / wc, xk1[1] - xn[1] / Ms, xk1[2] - xn[2]), uk - prev,
                             ca.vertcat(y0[iT] / T_lim, y0[iP] / P_lim, T1 / T_lim, P1 / P_lim),
                             ca.vertcat(xk1[1] - ek, xk1[1] + ek), cost_k * scale])
        # Without code generation the horizon is one SX graph (the stage inlined N times: the fastest to
        # interpret). With code generation it is an MX graph mapping the stage over the horizon: CasADi then
        # differentiates and generates C for one stage only (a few hundred kB instead of ~16 MB at N = 20,
        # seconds of gcc instead of minutes), and the compiled map loop runs as fast as the inlined graph.
        M = ca.MX if S.codegen else ca.SX
        # the states of stages 1..N; stage 0 is the measured state itself (a parameter, not a variable with
        # an equality): a variable there put its curvature (-500 on the stage-0 charge state) into the Hessian
        # although it can never move, and the SQP's QPs became indefinite there
        X = M.sym("X", 3, N)         # (s, M / Ms, H)
        U = M.sym("U", 1, N)         # s setpoints
        E = M.sym("E", 1, N)         # holdup slack / Ms, stages 1..N
        P = M.sym("P", 6)            # s0, M0 / Ms, H0, w, F, u_prev (s)
        ctx_w_fn = ca.Function("nmpc_context", [pw], [pl.context_vector(pw[0])])
        ctx_w = ctx_w_fn(P[3:5])
        prevs = ca.horzcat(P[5], U[:, :N - 1])
        Xf = ca.horzcat(P[0:3], X)   # stages 0..N
        if S.codegen:
            dyn, ramp, out, soft, cost = stage.map(N)(Xf[:, :N], X, U, prevs, E, ca.repmat(P[3:5], 1, N),
                                                      ca.repmat(ctx_w, 1, N))
        else:
            cols = [stage(Xf[:, k], X[:, k], U[k], prevs[k], E[k], P[3:5], ctx_w) for k in range(N)]
            dyn, ramp, out, soft, cost = (ca.horzcat(*[c[i] for c in cols]) for i in range(5))
        J_obj = ca.sum2(cost) - scale * v * Ms * X[1, N - 1]      # ore still in the mill keeps its value
        g = ca.vertcat(ca.vec(dyn), ca.vec(ramp), ca.vec(out), ca.vec(soft))
        z = ca.vertcat(ca.vec(X), ca.vec(U), ca.vec(E))
        if S.solver == "sqp":
            # the Lagrangian is not convex (the holdup dynamics' curvature times its multiplier reaches -550 at
            # stage 1, against a reduced Hessian of 26-790 on the dynamics' null space), and qpOASES stops on
            # an indefinite QP.
            # An exact penalty of the shooting gaps, (mu / 2) |dyn|^2, is zero with its gradient at every
            # feasible point, so the solution and its multipliers are unchanged, and it adds mu A'A (A the
            # dynamics' Jacobian) to the Hessian: for mu above the negative curvature the QP is convex on the
            # whole space (Finsler's lemma) and the SQP keeps exact-Hessian steps (2 iterations median warm)
            J_obj = J_obj + 0.5 * SQP_GAP_PENALTY * ca.sumsqr(ca.vec(dyn))
        nlp = {"x": z, "p": P, "f": J_obj, "g": g}
        self._stage_fn, self._context_fn = stage, ctx_w_fn
        # compiled, the stage-wise Hessian replaces CasADi's (uncompiled, in CasADi's virtual machine, it is
        # no faster than CasADi's own)
        hess = (self._stage_hessian(stage, N, ctx_w_fn, SQP_GAP_PENALTY) if S.solver == "sqp" and S.codegen
                else None)
        self._blocks = {"X": (0, 3 * N, 3), "U": (3 * N, N, 1), "E": (4 * N, N, 1)}
        ng_dyn, ng_ramp, ng_out, ng_soft = 3 * N, N, 4 * N, 2 * N
        self._gblocks = [(ng_dyn, 3), (ng_ramp, 1), (ng_out, 4), (ng_soft, 2)]
        inf = np.inf
        ramp = lim.ramp_rate_rad_s2 * dt / wc
        band_lo, band_hi = econ.band_kg()
        self.lbg = np.concatenate([np.zeros(ng_dyn), -ramp * np.ones(ng_ramp), -inf * np.ones(ng_out),
                                   np.tile([-inf, band_lo / Ms], N)])
        self.ubg = np.concatenate([np.zeros(ng_dyn), ramp * np.ones(ng_ramp), np.ones(ng_out),
                                   np.tile([band_hi / Ms, inf], N)])
        s_lo, s_hi = lim.speed_min_fraction_critical, lim.speed_max_fraction_critical
        Xlb = np.tile([0.0, 0.0, 0.05], N)
        Xub = np.tile([1.5, 100.0, 20.0], N)     # holdup up to 10 mill volumes of ore: no bound in practice
        self.lbx = np.concatenate([Xlb, s_lo * np.ones(N), np.zeros(N)])
        self.ubx = np.concatenate([Xub, s_hi * np.ones(N), inf * np.ones(N)])
        self.nz = z.shape[0]
        self.ng = g.shape[0]
        if S.solver == "ipopt":
            base = dict(print_time=False, error_on_fail=False)
            ip = {"print_level": 0, "max_iter": int(S.max_iter), "max_cpu_time": float(S.max_time_s), "tol": S.tol,
                  "acceptable_tol": max(10 * S.tol, 1e-5), "acceptable_iter": 5, "sb": "yes",
                  "constr_viol_tol": 1e-8, "mu_strategy": "adaptive"}
            src = self._compiled(nlp, "ipopt") if S.codegen else nlp
            self._solver_cold = ca.nlpsol("nmpc_cold", "ipopt", src, dict(base, ipopt=ip))
            # warm: the shifted solution is close to the new one, so start the barrier small and lower it
            # monotonically (adaptive mu restarts the barrier search: p95 20 ms -> 15 ms at N = 20, compiled)
            warm = dict(ip, warm_start_init_point="yes", warm_start_bound_push=1e-6, warm_start_mult_bound_push=1e-6,
                        warm_start_slack_bound_push=1e-6, mu_init=1e-6, mu_strategy="monotone")
            self._solver_warm = ca.nlpsol("nmpc_warm", "ipopt", src, dict(base, ipopt=warm))
        else:
            # qpOASES hot-starts each QP from the last one's working set (CasADi's interface); on sparse
            # matrices (6 % of the entries at N = 20) the one QP of a real-time iteration costs less
            qp_opts = {"qpoases": {"printLevel": "none", "error_on_fail": False, "sparse": bool(S.qp_sparse)},
                       "osqp": {"error_on_fail": False, "warm_start_primal": True,
                                "osqp": {"verbose": False, "eps_abs": 1e-7, "eps_rel": 1e-7, "max_iter": 4000}},
                       "qrqp": {"print_iter": False, "print_header": False, "error_on_fail": False}}[S.qp_solver]
            # exact Lagrangian Hessian, convex through the gap penalty above. CasADi's convexify_strategy
            # "regularize" instead adds a Gershgorin bound of the most negative curvature to the whole
            # diagonal: every step shrinks, the SQP converges linearly and ran out of 100 iterations on
            # 9.7 % of the stress test's steps
            sq = dict(qpsol=S.qp_solver, qpsol_options=qp_opts, max_iter=int(S.max_iter), tol_pr=S.tol,
                      tol_du=S.tol, print_header=False, print_iteration=False, print_time=False, print_status=False,
                      error_on_fail=False, hessian_approximation="exact", min_step_size=1e-12,
                      convexify_strategy="none")
            # the library holds the stage-wise Hessian as its nlp_hess_l (the solver loading it must not be
            # given the uncompiled one again)
            self._sqp_args = ("nmpc_sqp", "sqpmethod",
                              self._compiled(nlp, "sqpmethod", sq, hess_lag=hess) if S.codegen else nlp, sq)
            self._build_sqp()
            if S.rescue_with_ipopt:
                ip = {"print_level": 0, "max_iter": max(int(S.max_iter), 50), "max_cpu_time": float(S.max_time_s),
                      "tol": S.tol, "acceptable_tol": max(10 * S.tol, 1e-5), "sb": "yes", "constr_viol_tol": 1e-8,
                      "mu_strategy": "adaptive"}
                self._rescue = ca.nlpsol("nmpc_rescue", "ipopt", self._compiled(nlp, "ipopt") if S.codegen else nlp,
                                         dict(print_time=False, error_on_fail=False, ipopt=ip))

    @staticmethod
    def _stage_hessian(stage, N: int, context, gap_penalty: float):
        """The Hessian of the NLP's Lagrangian assembled from the stages' own Hessians.

        The Lagrangian is a sum over the stages (the objective's terminal term is linear): stage k's part,
        ``lam_f (cost_k + gap_penalty / 2 |dyn_k|^2) + lam_k' (dyn_k, ramp_k, out_k, soft_k)``, depends on
        the nine values (X_{k-1}, X_k, U_k, U_{k-1}, E_k), and its 9 x 9 Hessian is one symbolic (SX)
        expression, evaluated for all stages by one mapped call and scattered into the NLP's sparse Hessian
        by a constant matrix (stage 0's X_{-1} and U_{-1} are parameters: their rows are dropped). It equals
        CasADi's own Hessian of the whole Lagrangian (tested), which colours the horizon's Hessian and
        differentiates the mapped stage once per colour: compiled, 1.7 ms against 0.19 ms per evaluation at
        N = 20 (benchmarks/mpc_stage_hessian.md).
        Returns the function ``nlp_hess_l(x, p, lam_f, lam_g) -> hess_gamma_x_x`` for ``hess_lag``."""
        import casadi as ca

        SX, MX = ca.SX, ca.MX
        ins = [SX.sym(stage.name_in(i), stage.sparsity_in(i)) for i in range(stage.n_in())]
        xk, xk1, uk, prev, ek = ins[:5]
        dyn, ramp, out, soft, cost = stage(*ins)
        lam_f, lam_k = SX.sym("lam_f"), SX.sym("lam_k", 10)
        lag = lam_f * (cost + 0.5 * gap_penalty * ca.sumsqr(dyn)) + ca.dot(lam_k, ca.vertcat(dyn, ramp, out, soft))
        v = ca.vertcat(xk, xk1, uk, prev, ek)
        hk = ca.hessian(lag, v)[0]
        sp_k = hk.sparsity()
        rows, cols = sp_k.get_triplet()
        hess_k = ca.Function("nmpc_stage_hessian", [*ins, lam_f, lam_k], [ca.vertcat(*hk.nonzeros())])
        # where each of the nine local values sits in z = (vec(X), U, E); -1: a parameter at stage 0
        def place(k):
            return ([3 * (k - 1) + i if k else -1 for i in range(3)] + [3 * k + i for i in range(3)]
                    + [3 * N + k, 3 * N + k - 1 if k else -1, 4 * N + k])
        nz_k = len(rows)
        trip = [(gi, gj, k * nz_k + q) for k in range(N) for q, (i, j) in enumerate(zip(rows, cols))
                for gi, gj in [(place(k)[i], place(k)[j])] if gi >= 0 and gj >= 0]
        nzv = 4 * N + N
        target = ca.Sparsity.triplet(nzv, nzv, [t[0] for t in trip], [t[1] for t in trip])
        # the position of each triplet's entry among the target's nonzeros (column-major)
        lookup = ca.DM(target, np.arange(target.nnz(), dtype=float))
        pos = [int(lookup[t[0], t[1]]) for t in trip]
        scatter = ca.DM(ca.Sparsity.triplet(target.nnz(), N * nz_k, pos, [t[2] for t in trip]), 1.0)
        z, p, lf, lg = MX.sym("x", nzv), MX.sym("p", 6), MX.sym("lam_f"), MX.sym("lam_g", 10 * N)
        X, U, E = ca.reshape(z[:3 * N], 3, N), z[3 * N:4 * N].T, z[4 * N:].T
        lam = ca.vertcat(ca.reshape(lg[:3 * N], 3, N), lg[3 * N:4 * N].T, ca.reshape(lg[4 * N:8 * N], 4, N),
                         ca.reshape(lg[8 * N:], 2, N))
        Xf = ca.horzcat(p[0:3], X)
        prevs = ca.horzcat(p[5], U[:, :N - 1])
        blocks = hess_k.map(N)(Xf[:, :N], X, U, prevs, E, p[3:5], context(p[3:5]), lf, lam)
        H = ca.sparsity_cast(ca.mtimes(scatter, ca.vec(blocks)), target)
        return ca.Function("nlp_hess_l", [z, p, lf, lg], [H], ["x", "p", "lam_f", "lam_g"], ["hess_gamma_x_x"])

    def _compiled(self, nlp, plugin, opts=None, hess_lag=None) -> str:
        """The NLP's functions (objective, constraints and the derivatives ``plugin`` needs) as C, compiled
        by gcc -O1 into a shared library cached by the SHA-256 of the source (:func:`codegen_cache_dir`):
        the cold and warm solvers share one library, and an unchanged problem is not compiled again.
        ``hess_lag``: a Hessian of the Lagrangian to compile into the library as its ``nlp_hess_l`` instead
        of CasADi's (which the solver then does not generate)."""
        import casadi as ca
        import hashlib
        import os
        import shutil
        import subprocess
        import tempfile

        gcc = shutil.which("gcc")
        if gcc is None:
            raise InputError("codegen", True, "needs gcc on PATH to compile the NLP (or codegen = false)")
        extra = {"hess_lag": hess_lag} if hess_lag is not None else {}
        proto = ca.nlpsol("nmpc_proto", plugin, nlp, dict(opts or {}, error_on_fail=False, **extra)
                          if plugin != "ipopt" else {"print_time": False, **extra})
        cache = codegen_cache_dir()
        with tempfile.TemporaryDirectory() as tmp:
            c_file = os.path.join(tmp, "nmpc_nlp.c")
            cwd = os.getcwd()
            try:
                os.chdir(tmp)
                proto.generate_dependencies("nmpc_nlp.c")
                if hess_lag is not None:
                    hess_lag.generate("nmpc_hess.c")
            finally:
                os.chdir(cwd)
            sources = [c_file] + ([os.path.join(tmp, "nmpc_hess.c")] if hess_lag is not None else [])
            text = b"".join(open(f, "rb").read() for f in sources)
            key = hashlib.sha256(text + b"gcc -O1 " + plugin.encode()).hexdigest()[:20]
            lib = cache / f"nmpc_{key}.so"
            if not lib.is_file():
                part = os.path.join(tmp, "nmpc_nlp.so")
                subprocess.run([gcc, "-O1", "-fPIC", "-shared", *sources, "-o", part, "-lm"], check=True)
                shutil.move(part, str(lib) + f".{os.getpid()}.part")
                os.replace(str(lib) + f".{os.getpid()}.part", lib)     # atomic: parallel builds see all or nothing
        self.compiled_library = str(lib)
        return str(lib)

    # ------------------------------------------------------------------ state
    def reset(self):
        """Forget the warm start, the plan and the previous setpoint."""
        self._z = None
        self._lam_x = None
        self._lam_g = None
        self.plan_rad_s = None
        self._plan_index = 0
        self.u_prev = None
        self.step_index = 0
        self.last_solve = SolveStats()
        self._state = dict(self._defaults)

    def set_parameters(self, **kw):
        """Set defaults for ``liner_state``, ``feed_kg_s``, ... used when make_step's ``x`` lacks them."""
        for k, v in kw.items():
            if k not in self._defaults:
                raise InputError(k, v, f"must be one of {sorted(self._defaults)}")
            self._defaults[k] = float(v)

    def _shift(self, vec, blocks):
        out = []
        for n, width in blocks:
            b = vec[:n]
            vec = vec[n:]
            if width and n >= 2 * width:
                b = np.concatenate([b[width:], b[-width:]])
            out.append(b)
        return np.concatenate(out)

    def _initial_guess(self, s0, m0, H0, u_prev_s, warm):
        N = self.settings.horizon
        if warm and self._z is not None:
            X, nU = self._blocks["X"], self._blocks["U"]
            z = self._z
            Xs = z[X[0]:X[0] + X[1]].reshape(N, 3)
            Us = z[nU[0]:nU[0] + nU[1]]
            Es = z[self._blocks["E"][0]:]
            Xs = np.vstack([Xs[1:], Xs[-1:]])
            Us = np.concatenate([Us[1:], Us[-1:]])
            Es = np.concatenate([Es[1:], Es[-1:]])
            z0 = np.concatenate([Xs.ravel(), Us, Es])
            lam_x = self._shift(self._lam_x, [(3 * N, 3), (N, 1), (N, 1)])
            lam_g = self._shift(self._lam_g, self._gblocks)
            return z0, lam_x, lam_g
        z0 = np.concatenate([np.tile([u_prev_s, m0, H0], N), u_prev_s * np.ones(N), np.zeros(N)])
        return z0, np.zeros(self.nz), np.zeros(self.ng)

    # ------------------------------------------------------------------ step
    def _build_sqp(self):
        """The SQP solvers: converging from a cold start; warm, the same, or one iteration per step
        (``real_time_iteration``)."""
        import casadi as ca

        name, plugin, src, sq = self._sqp_args
        self._solver_cold = ca.nlpsol(name, plugin, src, sq)
        self._solver_warm = (ca.nlpsol(name + "_rti", plugin, src, dict(sq, max_iter=1))
                             if self.settings.real_time_iteration else self._solver_cold)

    def make_step(self, x) -> float:
        S = self.settings
        st = _state_of(x, self._state, self.plant)
        self._state = st
        speed, M0, H, w, F = (st["speed_rad_s"], st["ore_holdup_kg"], st["hardness"], st["liner_state"],
                              st["feed_kg_s"])
        m0 = M0 / self.holdup_scale_kg         # the NLP's scaled holdup
        for name, val in (("speed_rad_s", speed), ("ore_holdup_kg", M0), ("hardness", H)):
            if not math.isfinite(val):
                raise InputError(f"x.{name}", val, "must be finite")
        lo, hi = self.filter.lo, self.filter.hi
        if self.u_prev is None:
            self.u_prev = min(max(speed, lo), hi)
        wc = self.wc
        stats = SolveStats()
        warm = S.warm_start and self._z is not None
        z0, lx0, lg0 = self._initial_guess(speed / wc, m0, H, self.u_prev / wc, warm)
        z0 = np.clip(z0, self.lbx, self.ubx)
        p = np.array([speed / wc, m0, H, w, F, self.u_prev / wc])
        solver = self._solver_warm if warm else self._solver_cold
        t0 = time.perf_counter()
        sol = solver(x0=z0, p=p, lbx=self.lbx, ubx=self.ubx, lbg=self.lbg, ubg=self.ubg, lam_x0=lx0, lam_g0=lg0)
        stats.time_s = time.perf_counter() - t0
        st_s = solver.stats()
        stats.iterations = int(st_s.get("iter_count", 0))
        stats.status = str(st_s.get("return_status", ""))
        stats.primary_failed = False
        stats.warm = warm
        z = np.asarray(sol["x"]).ravel()
        ok = bool(st_s.get("success", False)) or stats.status in ("Solve_Succeeded", "Solved_To_Acceptable_Level")
        if S.real_time_iteration and warm and stats.status == "Maximum_Iterations_Exceeded":
            ok = True                            # the one iteration of a real-time step is its answer
        ok = ok and np.all(np.isfinite(z))
        if ok and S.solver == "sqp" and stats.time_s > S.max_time_s:
            ok, stats.status = False, f"over time budget ({stats.time_s:.3g} s)"
        injected = self.failure_injector is not None and self.failure_injector(self.step_index)
        if not ok and not injected and S.solver == "sqp" and S.rescue_with_ipopt:
            stats.primary_failed = True
            if S.qp_solver == "qpoases":        # fresh QP solver state (qpOASES can keep a broken one)
                self._build_sqp()
            z0c, lx0c, lg0c = self._initial_guess(speed / wc, m0, H, self.u_prev / wc, False)
            t1 = time.perf_counter()
            sol = self._rescue(x0=np.clip(z0c, self.lbx, self.ubx), p=p, lbx=self.lbx, ubx=self.ubx, lbg=self.lbg,
                               ubg=self.ubg)
            stats.time_s += time.perf_counter() - t1
            rs = self._rescue.stats()
            stats.iterations += int(rs.get("iter_count", 0))
            stats.status = f"sqp: {stats.status}; ipopt: {rs.get('return_status', '')}"
            z = np.asarray(sol["x"]).ravel()
            ok = bool(rs.get("success", False)) and bool(np.all(np.isfinite(z)))
            stats.rescued = ok
        if injected:
            ok, stats.status, stats.primary_failed = False, "injected failure", True
        stats.success = ok
        Ub = self._blocks["U"]
        if ok:
            self._z = z
            self._lam_x = np.asarray(sol["lam_x"]).ravel()
            self._lam_g = np.asarray(sol["lam_g"]).ravel()
            self.plan_rad_s = z[Ub[0]:Ub[0] + Ub[1]] * wc
            self._plan_index = 0
            u = float(self.plan_rad_s[0])
        else:
            if self.plan_rad_s is not None and self._plan_index + 1 < len(self.plan_rad_s):
                self._plan_index += 1
                u = float(self.plan_rad_s[self._plan_index])
                stats.fallback = "shifted_plan"
            else:
                u = self.u_prev
                stats.fallback = "hold"
            # keep the shifted plan as the next warm start when one exists
            if self._z is not None and not ok:
                self._z = None
        u, moved, infeasible = self.filter.project(u, self.u_prev, M0, H, w)
        stats.filter_moved, stats.limits_infeasible = moved, infeasible
        self.u_prev = u
        self.step_index += 1
        self.last_solve = stats
        return u
