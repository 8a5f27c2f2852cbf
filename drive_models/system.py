"""One dynamics convention for every drive component, and the tools that integrate it.

Every component and every assembled drive is an :class:`IOSystem` in the shape of python-control's
``NonlinearIOSystem``: an update function ``f(t, x, u, params) -> dx`` and an output function
``h(t, x, u, params) -> y`` with named ``states``, ``inputs`` and ``outputs`` in SI units. The same
object plugs into

* :func:`simulate` — scipy ``solve_ivp`` (LSODA by default; any of its methods),
* :func:`simulate_fixed_step` — a fixed-step loop (explicit Euler, classic RK4, or linearly implicit
  "semi-implicit" Euler) as used by the twin's loop and inside the FMU,
* :meth:`IOSystem.to_casadi` — a ``casadi.Function`` of the same right-hand side (the controller's plant),
* :meth:`IOSystem.to_control` — a python-control ``nlsys``.

Sources: the IO-system shape follows python-control (Fuller et al., "The Python Control Systems
Library", IEEE CDC 2021); RK4 and the linearly implicit Euler method are textbook (Hairer & Wanner,
"Solving Ordinary Differential Equations II", sec. IV.9).
"""
from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Any, Callable, Sequence

import numpy as np

from milltwin.millbase.errors import InputError


@dataclass
class IOSystem:
    """A named nonlinear input/output system ``dx = f(t, x, u, params)``, ``y = h(t, x, u, params)``.

    Parameters
    ----------
    name : str  Name of the system.
    states : sequence of str  State names, with units in the name where a reader could doubt them.
    inputs : sequence of str  Input names.
    outputs : sequence of str  Output names.
    updfcn : callable  ``f(t, x, u, params) -> dx`` [state units / s].
    outfcn : callable  ``h(t, x, u, params) -> y``.
    params : object  The parameter object passed to both functions unless another is given.
    """

    name: str
    states: tuple
    inputs: tuple
    outputs: tuple
    updfcn: Callable
    outfcn: Callable
    params: Any = None
    description: str = ""

    def __post_init__(self):
        self.states = tuple(self.states)
        self.inputs = tuple(self.inputs)
        self.outputs = tuple(self.outputs)

    @property
    def nstates(self) -> int:
        return len(self.states)

    @property
    def ninputs(self) -> int:
        return len(self.inputs)

    def dynamics(self, t, x, u, params=None):
        """``f(t, x, u, params)`` with this system's parameters by default [state units / s]."""
        return self.updfcn(t, x, u, self.params if params is None else params)

    def output(self, t, x, u, params=None):
        """``h(t, x, u, params)`` with this system's parameters by default."""
        return self.outfcn(t, x, u, self.params if params is None else params)

    def to_casadi(self, params=None, symbol: str = "SX"):
        """``(f, h)`` as ``casadi.Function`` objects of ``(x, u)`` (time-invariant systems).

        ``params`` must be CasADi-compatible: in particular a load power callable must accept
        symbols (e.g. :class:`drive_models.drivetrain.TabulatedPower` with its CasADi interpolant).
        """
        import casadi as ca

        sym = getattr(ca, symbol)
        x = sym.sym("x", self.nstates)
        u = sym.sym("u", self.ninputs)
        p = self.params if params is None else params
        dx = self.updfcn(0.0, x, u, p)
        y = self.outfcn(0.0, x, u, p)
        f = ca.Function(f"{self.name}_f", [x, u], [dx], ["x", "u"], ["dx"])
        h = ca.Function(f"{self.name}_h", [x, u], [y], ["x", "u"], ["y"])
        return f, h

    def to_control(self, params=None):
        """This system as a python-control ``NonlinearIOSystem`` (``control.nlsys``)."""
        import control

        p = self.params if params is None else params
        return control.nlsys(
            lambda t, x, u, _params: self.updfcn(t, x, u, p),
            lambda t, x, u, _params: self.outfcn(t, x, u, p),
            inputs=list(self.inputs), outputs=list(self.outputs), states=list(self.states), name=self.name,
        )


@dataclass
class SimResult:
    """Time series of one simulation: first field is time, then states, inputs and outputs by name.

    Attributes
    ----------
    t : ndarray (nt,)  Time [s].
    x : ndarray (nstates, nt)  States.
    u : ndarray (ninputs, nt)  Inputs.
    y : ndarray (noutputs, nt)  Outputs.
    wall_s : float  Wall-clock time of the integration [s].
    nfev : int  Right-hand-side evaluations.
    """

    system: IOSystem
    t: np.ndarray
    x: np.ndarray
    u: np.ndarray
    y: np.ndarray
    wall_s: float
    nfev: int
    method: str
    info: dict = field(default_factory=dict)

    def __getitem__(self, name: str) -> np.ndarray:
        s = self.system
        if name == "t" or name == "time_s":
            return self.t
        if name in s.states:
            return self.x[s.states.index(name)]
        if name in s.outputs:
            return self.y[s.outputs.index(name)]
        if name in s.inputs:
            return self.u[s.inputs.index(name)]
        raise KeyError(name)

    @property
    def real_time_factor(self) -> float:
        """Simulated time / wall time [-] (> 1: faster than real time)."""
        return float((self.t[-1] - self.t[0]) / self.wall_s) if self.wall_s > 0 else float("inf")

    def final_state(self) -> np.ndarray:
        return self.x[:, -1].copy()


def _as_input_fn(u, ninputs: int) -> Callable:
    if callable(u):
        return u
    const = np.asarray(u, dtype=float).reshape(ninputs)
    return lambda t: const


def _outputs(system, params, t, x, u_fn):
    return np.array([np.asarray(system.outfcn(ti, x[:, i], u_fn(ti), params), dtype=float)
                     for i, ti in enumerate(t)]).T


def simulate(system: IOSystem, t_span, x0, u, *, t_eval=None, method: str = "LSODA", rtol: float = 1e-6,
             atol=None, max_step: float = np.inf, first_step=None, params=None) -> SimResult:
    """Integrate ``system`` with scipy ``solve_ivp``.

    Parameters
    ----------
    system : IOSystem  The system.
    t_span : (float, float)  Start and end time [s].
    x0 : array (nstates,)  Initial state.
    u : callable ``u(t) -> array (ninputs,)`` or array  Inputs (a constant array is held).
    t_eval : array or None  Output times [s]; default 1001 points over t_span.
    method : str  solve_ivp method: "LSODA" (default), "Radau", "BDF", "RK45", "DOP853".
    rtol : float  Relative tolerance [-].
    atol : float or array or None  Absolute tolerance [state units]; default 1e-6 x a state scale taken
        from x0 and the system's ``atol_scale`` attribute of the parameters when present.
    max_step : float  Largest step [s].
    params : object or None  Parameters; default the system's.
    """
    from scipy.integrate import solve_ivp

    p = system.params if params is None else params
    u_fn = _as_input_fn(u, system.ninputs)
    x0 = np.asarray(x0, dtype=float)
    if x0.shape != (system.nstates,):
        raise InputError("x0", x0.shape, f"must have {system.nstates} entries ({', '.join(system.states)})")
    if t_eval is None:
        t_eval = np.linspace(t_span[0], t_span[1], 1001)
    if atol is None:
        scale = getattr(p, "state_scale", None)
        scale = np.asarray(scale(system.states) if callable(scale) else np.maximum(np.abs(x0), 1.0))
        atol = rtol * scale
    f = system.updfcn
    kw = {} if first_step is None else {"first_step": first_step}
    t0 = time.perf_counter()
    sol = solve_ivp(lambda t, x: f(t, x, u_fn(t), p), t_span, x0, method=method, t_eval=t_eval, rtol=rtol,
                    atol=atol, max_step=max_step, **kw)
    wall = time.perf_counter() - t0
    if not sol.success:
        from milltwin.millbase.errors import SimulationError

        raise SimulationError(f"{system.name}: solve_ivp({method}) failed: {sol.message}")
    uu = np.array([np.asarray(u_fn(ti), dtype=float) for ti in sol.t]).T
    y = _outputs(system, p, sol.t, sol.y, u_fn)
    return SimResult(system, sol.t, sol.y, uu, y, wall, int(sol.nfev), method, {"njev": int(sol.njev)})


def rk4_step(f, t, x, u, params, h):
    """One classic Runge–Kutta step of ``dx = f(t, x, u, params)`` with the input ``u`` held [s]."""
    k1 = f(t, x, u, params)
    k2 = f(t + 0.5 * h, x + 0.5 * h * k1, u, params)
    k3 = f(t + 0.5 * h, x + 0.5 * h * k2, u, params)
    k4 = f(t + h, x + h * k3, u, params)
    return x + (h / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4)


def euler_step(f, t, x, u, params, h):
    """One explicit Euler step [s]."""
    return x + h * f(t, x, u, params)


def semi_implicit_step(f, t, x, u, params, h, eps: float = 1e-7):
    """One linearly implicit (Rosenbrock–Euler) step ``x + h (I - h J)^-1 f(x)``, J by forward differences.

    L-stable for linear problems, first order; the Jacobian costs ``nstates`` extra evaluations.
    """
    f0 = f(t, x, u, params)
    n = x.size
    J = np.empty((n, n))
    for j in range(n):
        dxj = eps * max(1.0, abs(x[j]))
        xp = x.copy()
        xp[j] += dxj
        J[:, j] = (f(t, xp, u, params) - f0) / dxj
    return x + np.linalg.solve(np.eye(n) - h * J, h * f0)


_STEPPERS = {"rk4": (rk4_step, 4), "euler": (euler_step, 1), "semi_implicit": (semi_implicit_step, None)}


def simulate_fixed_step(system: IOSystem, t_end: float, dt: float, x0, u, *, scheme: str = "rk4",
                        hold_input: bool = False, record_every: int = 1, params=None) -> SimResult:
    """Fixed-step integration from t = 0 to ``t_end``.

    Parameters
    ----------
    system : IOSystem  The system.
    t_end : float  End time [s], > 0.
    dt : float  Step [s], > 0.
    x0 : array (nstates,)  Initial state.
    u : callable or array  Inputs; evaluated at each stage time, or once per step with ``hold_input``.
    scheme : str  "rk4" (default), "euler" or "semi_implicit".
    hold_input : bool  Hold the input over each step (zero-order hold, as a co-simulation master does).
    record_every : int  Keep every n-th step in the result.
    params : object or None  Parameters; default the system's.
    """
    if scheme not in _STEPPERS:
        raise InputError("scheme", scheme, f"must be one of {sorted(_STEPPERS)}")
    if not dt > 0:
        raise InputError("dt", dt, "must be > 0 s")
    p = system.params if params is None else params
    u_fn = _as_input_fn(u, system.ninputs)
    step = _STEPPERS[scheme][0]
    f = system.updfcn
    n = int(round(t_end / dt))
    x = np.asarray(x0, dtype=float).copy()
    ts, xs = [0.0], [x.copy()]
    t0 = time.perf_counter()
    ok = True
    if hold_input or scheme == "semi_implicit":
        for k in range(n):
            t = k * dt
            x = step(f, t, x, np.asarray(u_fn(t), dtype=float), p, dt)
            if (k + 1) % record_every == 0:
                if not np.all(np.isfinite(x)):
                    ok = False
                    break
                ts.append((k + 1) * dt)
                xs.append(x.copy())
    else:
        # stage-time inputs: wrap f so that u follows t inside the step
        def fu(t, x_, _u, p_):
            return f(t, x_, u_fn(t), p_)

        for k in range(n):
            t = k * dt
            x = step(fu, t, x, None, p, dt)
            if (k + 1) % record_every == 0:
                if not np.all(np.isfinite(x)) or np.max(np.abs(x)) > 1e12:
                    ok = False
                    break
                ts.append((k + 1) * dt)
                xs.append(x.copy())
    wall = time.perf_counter() - t0
    t_arr = np.array(ts)
    x_arr = np.array(xs).T
    evals = _STEPPERS[scheme][1] or (system.nstates + 1)
    if not ok or not np.all(np.isfinite(x_arr)):
        return SimResult(system, t_arr, x_arr, np.empty((system.ninputs, 0)), np.empty((0, 0)), wall,
                         evals * n, f"fixed-{scheme}", {"stable": False, "dt_s": dt})
    uu = np.array([np.asarray(u_fn(ti), dtype=float) for ti in t_arr]).T
    y = _outputs(system, p, t_arr, x_arr, u_fn)
    return SimResult(system, t_arr, x_arr, uu, y, wall, evals * n, f"fixed-{scheme}", {"stable": True, "dt_s": dt})


def cosimulate(system: IOSystem, x0, t_comm: Sequence[float], u_comm: np.ndarray, substeps: int,
               params=None) -> np.ndarray:
    """What a co-simulation master sees: inputs held over each communication step, RK4 substeps inside.

    This is exactly the stepping of the exported FMU (:mod:`drive_models.fmu`).

    Parameters
    ----------
    t_comm : sequence (n+1,)  Communication points [s].
    u_comm : array (n+1, ninputs)  Inputs at those points (held over the following step).
    substeps : int  RK4 substeps per communication step.

    Returns
    -------
    ndarray (n+1, noutputs)  Outputs at the communication points.
    """
    p = system.params if params is None else params
    x = np.asarray(x0, dtype=float).copy()
    ys = [np.asarray(system.outfcn(t_comm[0], x, u_comm[0], p), dtype=float)]
    for k in range(len(t_comm) - 1):
        x = advance(system, x, t_comm[k], t_comm[k + 1] - t_comm[k], u_comm[k], substeps, p)
        ys.append(np.asarray(system.outfcn(t_comm[k + 1], x, u_comm[k + 1], p), dtype=float))
    return np.array(ys)


def advance(system: IOSystem, x, t: float, h: float, u, substeps: int, params=None):
    """Advance the state over one communication step [s] with ``substeps`` RK4 steps, input held."""
    p = system.params if params is None else params
    u = np.asarray(u, dtype=float)
    dt = h / substeps
    for j in range(substeps):
        x = rk4_step(system.updfcn, t + j * dt, x, u, p, dt)
    return x
