"""The controller's plant: mill speed through the reduced drive, ore holdup, ore hardness, liner state.

States ``x = (speed_rad_s, ore_holdup_kg, hardness)``; input ``u = speed setpoint [rad/s]``; parameters
``p = (liner_state, feed_kg_s)``. Every function is a ``casadi.Function`` (SX with calls to the table's
B-splines), usable by the NMPC, the EKF and the plant simulator.

Model (SI units; ``s = speed / critical speed``, ``V`` the mill's internal volume, ``w`` liner state):

* Speed through the reduced drive: the V/f drive tracks its setpoint within about a second (frequency
  ramp 2 Hz/s, slip compensation; :func:`drive_models.drive.vf_drive` with ``fidelity="reduced"``), which is
  a first-order lag ``d speed/dt = (u - speed) / tau_drive`` at the controller's time scale, integrated
  exactly over a sample with ``u`` held. The drive's ramp and torque/current limits are constraints
  (:class:`DriveLimits`).
* Charge: the ore holdup ``M_ore`` [kg] is read onto the table by :class:`millbase.charge.ChargeModel`
  (the reading the table's meta states): stacked above the ball bed, the table is read at the charge filling
  ``J = J_balls + M_ore / (rho_ore V)``; in the bed's voids (an overflow ball mill), at the ball loading
  ``J_balls`` with power and wear scaled by the charge mass ``k(M_ore)``. ``dM_ore/dt = F_eff - G``:
  - throughput (ground ore, [kg/s]) ``G = k P_useful(s, J, w) phi(M_ore) / (e_b H)`` with ``P_useful`` the
    surrogate's ``useful_power_W`` (collision power above the nominal breakage energy E_m, seed 003
    eqs. 5-6; the table's ``net_power_W`` when absent), ``e_b`` the useful specific grinding energy
    [J/kg] = ``specific_energy_kWh_t`` x 3600 at hardness 1, ``H`` the hardness (breakage-energy factor,
    E_m of the ore / E_m of the reference ore), and ``phi = M_ore / (M_ore + M_half)`` the first-order
    breakage kinetics at low holdup (Austin, Klimpel & Luckie, *Process Engineering of Size Reduction*,
    1984: rate proportional to the mass in the mill, saturating once the ore fills the collision zone);
  - effective feed ``F_eff = F sigma((M_trip - M_ore) / width)``: the feeder interlock cuts the feed when
    the holdup reaches ``feed_trip_holdup_kg`` (smooth logistic in the model, a hard switch in the
    simulator).
* Hardness: a random-walk disturbance (``dH/dt = 0`` in the model; the EKF's process noise moves it).
* Liner state w: slow parameter, ``dw/dt = wear_volume_rate / V_wearable`` (the simulator integrates it).

Outputs (:meth:`MillPlant.outputs`): mill (charge) power ``net_power_W`` (surrogate x k), motor torque
``T_m = P_net / (speed n eta_g)``, stator current ``I = sqrt(I_0^2 + (I_n^2 - I_0^2) (T_m / T_n)^2)``
(magnetizing and torque-producing parts in quadrature at constant flux; Bose 2002, sec. 8.3), electrical
power ``P_el = P_net / (eta_g eta_m)``, mill weight ``m_empty + m_liner,new - w m_liner,wearable + m_balls +
M_ore`` and throughput [kg/s].
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

import numpy as np

from milltwin.millbase import table_schema as schema
from milltwin.millbase.charge import ChargeModel
from milltwin.millbase.economics import CostModel, electrical_power_W, throughput_kg_s
from milltwin.millbase.errors import InputError
from milltwin.millbase.mill import MillDescription



def _pos(name, v, lo=0.0, hi=None, closed=False, unit=""):
    v = float(v)
    ok = math.isfinite(v) and (v >= lo if closed else v > lo) and (hi is None or v <= hi)
    if not ok:
        raise InputError(name, v, f"must be {'>=' if closed else '>'} {lo}{'' if hi is None else f' and <= {hi}'}"
                                  f"{' ' + unit if unit else ''}")
    return v


@dataclass(frozen=True)
class DriveLimits:
    """Hard limits of the drive and its reduced model at the controller's time scale.

    ================================ ====== ===========================================================
    Parameter                        Unit   Description
    ================================ ====== ===========================================================
    speed_min_fraction_critical      -      lowest mill speed / critical speed (default 0.60)
    speed_max_fraction_critical      -      highest mill speed / critical speed (default 0.90)
    ramp_rate_rad_s2                 rad/s² largest setpoint change per second (process ramp)
    max_motor_torque_N_m             N m    motor shaft torque limit
    max_stator_current_A             A      rms stator current limit
    max_electrical_power_W           W      drive input power limit
    gear_ratio                       -      motor speed / mill speed
    gear_efficiency                  -      gearbox efficiency eta_g
    motor_efficiency                 -      motor + converter efficiency eta_m at the operating point
    rated_torque_N_m                 N m    motor rated torque T_n
    rated_current_A                  A      motor rated current I_n
    no_load_current_A                A      magnetizing current I_0
    drive_time_constant_s            s      tau_drive of the speed lag
    ================================ ====== ===========================================================
    """

    speed_min_fraction_critical: float = 0.60
    speed_max_fraction_critical: float = 0.90
    ramp_rate_rad_s2: float = 0.002
    max_motor_torque_N_m: float = 254.6e3
    max_stator_current_A: float = 447.0
    max_electrical_power_W: float = 4.145e6
    gear_ratio: float = 150.0 / 13.69
    gear_efficiency: float = 0.98
    motor_efficiency: float = 0.965
    rated_torque_N_m: float = 254.6e3
    rated_current_A: float = 447.0
    no_load_current_A: float = 120.0
    drive_time_constant_s: float = 1.0
    source: str = ""

    def __post_init__(self):
        lo = _pos("speed_min_fraction_critical", self.speed_min_fraction_critical, hi=1.2)
        _pos("speed_max_fraction_critical", self.speed_max_fraction_critical, lo=lo, hi=1.2)
        for name in ("ramp_rate_rad_s2", "max_motor_torque_N_m", "max_stator_current_A", "max_electrical_power_W",
                     "gear_ratio", "rated_torque_N_m", "rated_current_A", "drive_time_constant_s"):
            _pos(name, getattr(self, name))
        _pos("gear_efficiency", self.gear_efficiency, hi=1.0)
        _pos("motor_efficiency", self.motor_efficiency, hi=1.0)
        _pos("no_load_current_A", self.no_load_current_A, hi=self.rated_current_A)

    @classmethod
    def from_drive(cls, system=None, operating_point=None, **overrides) -> "DriveLimits":
        """Limits from a drive_models drive (default the seed-003 V/f drive): nameplate torque, current
        and power, gear, magnetizing current ``I_0 = V_ph / (w_e L_s)`` of the fitted motor, and the
        efficiency mill power / electrical power of the drive's equilibrium at ``operating_point`` =
        (mill speed [rad/s], filling [-]) (default: 75 % of the seed-003 mill's critical speed at 40 %
        filling) unless ``motor_efficiency`` is among the overrides."""
        from milltwin.drive_models.drive import equilibrium, seed003_vf_drive
        from milltwin.drive_models.motor import rated_operating_point

        system = seed003_vf_drive("reduced") if system is None else system
        m, d = system.params.motor, system.params.drivetrain
        op = rated_operating_point(m)
        if "motor_efficiency" in overrides:
            eta_m = overrides["motor_efficiency"]
        else:
            # the motor's part-load efficiency at a typical operating point, not the nameplate's, sets the
            # power the EKF reads
            if operating_point is None:
                from milltwin.millbase.empirical import critical_speed_rad_s
                from milltwin.drive_models.drivetrain import SEED003_MILL

                operating_point = (0.75 * float(critical_speed_rad_s(SEED003_MILL.inside_diameter_m(0.0))), 0.40)
            u_op = [float(operating_point[0]), float(operating_point[1])]
            y_op = dict(zip(system.outputs, system.output(0.0, equilibrium(system, u_op), u_op)))
            eta_m = y_op["mill_power_W"] / y_op["electrical_power_W"] / d.gear_efficiency
        I0 = m.rated_voltage_V / math.sqrt(3.0) / (m.rated_omega_e * m.Ls)
        kw = dict(max_motor_torque_N_m=m.rated_torque_N_m, max_stator_current_A=m.rated_current_A,
                  max_electrical_power_W=op["input_power_W"], gear_ratio=d.gear_ratio,
                  gear_efficiency=d.gear_efficiency, motor_efficiency=float(eta_m),
                  rated_torque_N_m=m.rated_torque_N_m, rated_current_A=op["stator_current_A"],
                  no_load_current_A=min(I0, 0.9 * op["stator_current_A"]),
                  source=f"drive_models {system.name}: {m.name} nameplate ({m.source[:60]}...)")
        kw.update(overrides)
        return cls(**kw)


@dataclass(frozen=True)
class OreSettings:
    """Ore, charge and feed.

    ============================ ====== ==============================================================
    Parameter                    Unit   Description
    ============================ ====== ==============================================================
    specific_energy_kWh_t        kWh/t  useful (above-breakage) energy per tonne ground at hardness 1
    ore_bulk_density_kg_m3       kg/m³  bulk density of the ore part of the charge (stacked reading)
    ball_filling_fraction        -      ball loading: ball bed volume / mill volume (constant)
    ore_half_saturation_kg       kg     holdup at which the grinding rate is half its saturated value
    feed_trip_holdup_kg          kg     holdup at which the feeder interlock stops the feed (None: at the
                                        table's filling axis top less 0.04 of the mill volume (stacked
                                        reading), or at 1.25 x the table's holdup (voids reading))
    feed_trip_width_kg           kg     smoothing width of the interlock in the model (None: 0.004 of
                                        the mill volume of ore at its bulk density, 0.004 of filling on
                                        the stacked reading)
    nominal_feed_t_h             t/h    the feed of the standard scenarios
    ============================ ====== ==============================================================
    """

    specific_energy_kWh_t: float = 3.0
    ore_bulk_density_kg_m3: float = 1900.0
    ball_filling_fraction: float = 0.30
    ore_half_saturation_kg: float = 10e3
    feed_trip_holdup_kg: float | None = None
    feed_trip_width_kg: float | None = None
    nominal_feed_t_h: float = 250.0

    def __post_init__(self):
        _pos("specific_energy_kWh_t", self.specific_energy_kWh_t, unit="kWh/t")
        _pos("ore_bulk_density_kg_m3", self.ore_bulk_density_kg_m3, unit="kg/m^3")
        _pos("ball_filling_fraction", self.ball_filling_fraction, closed=True, hi=0.6)
        _pos("ore_half_saturation_kg", self.ore_half_saturation_kg, closed=True, unit="kg")
        if self.feed_trip_holdup_kg is not None:
            _pos("feed_trip_holdup_kg", self.feed_trip_holdup_kg, unit="kg")
        if self.feed_trip_width_kg is not None:
            _pos("feed_trip_width_kg", self.feed_trip_width_kg, unit="kg")
        _pos("nominal_feed_t_h", self.nominal_feed_t_h, closed=True, unit="t/h")


@dataclass(frozen=True)
class EconomicSettings:
    """Operator-facing economics in plain units, and the soft holdup band.

    ============================ ================ ===================================================
    Parameter                    Unit             Description
    ============================ ================ ===================================================
    energy_price_per_MWh         currency/MWh     price of electrical energy at the drive input
    relining_cost                currency         cost of one relining (liners, labour, lost production)
    relining_liner_volume_m3     m³               liner steel volume worn away between relinings
                                                  (None: the table's wearable liner mass / density)
    ore_value_per_t              currency/t       value of one tonne of ore accepted and ground
    move_penalty_per_pct2        currency         move suppression per (1 % of critical speed)² change
    holdup_min_kg, holdup_max_kg kg               soft band of the ore holdup (None: no bound)
    holdup_penalty_per_h         currency/h       penalty per hour per tonne of holdup outside the band
                                                  (linear, exact penalty), plus the same per t²
    ============================ ================ ===================================================

    Per step the objective is ``dt (c_E P_el + c_w V_wear - v G) + r (du)^2 + soft`` with
    ``c_E = price / 3.6e9`` [currency/J], ``c_w = relining_cost / relining_volume`` [currency/m³] and
    ``v = value / 1000`` [currency/kg]; the terminal term ``- v M_ore(N)`` values ore still in the mill, so
    emptying the mill earns nothing and only feed lost at the interlock costs throughput value.
    """

    energy_price_per_MWh: float = 80.0
    relining_cost: float = 600_000.0
    relining_liner_volume_m3: float | None = None
    ore_value_per_t: float = 3.0
    move_penalty_per_pct2: float = 0.05
    holdup_min_kg: float | None = None
    holdup_max_kg: float | None = None
    holdup_penalty_per_h: float = 200.0

    def __post_init__(self):
        _pos("energy_price_per_MWh", self.energy_price_per_MWh, closed=True, unit="currency/MWh")
        _pos("relining_cost", self.relining_cost, closed=True, unit="currency")
        if self.relining_liner_volume_m3 is not None:
            _pos("relining_liner_volume_m3", self.relining_liner_volume_m3, unit="m^3")
        _pos("ore_value_per_t", self.ore_value_per_t, closed=True, unit="currency/t")
        _pos("move_penalty_per_pct2", self.move_penalty_per_pct2, closed=True, unit="currency")
        if self.holdup_min_kg is not None:
            _pos("holdup_min_kg", self.holdup_min_kg, closed=True, unit="kg")
        if self.holdup_max_kg is not None:
            _pos("holdup_max_kg", self.holdup_max_kg, lo=self.holdup_min_kg or 0.0, unit="kg")
        _pos("holdup_penalty_per_h", self.holdup_penalty_per_h, closed=True, unit="currency/h")

    def band_kg(self) -> tuple[float, float]:
        """(low, high) of the soft holdup band [kg]; 0 and infinity where not set."""
        return (self.holdup_min_kg or 0.0, math.inf if self.holdup_max_kg is None else self.holdup_max_kg)


def sx_interpolant(table, name: str, refine: int = 1, beyond: str = "clamp"):
    """An SX-compatible cubic B-spline interpolant of ``table``'s output ``name`` (casadi.Function
    ``(s, J, w) -> value``).

    ``table.casadi`` is an MX B-spline node, which SX expressions (fast NLPs, C code generation) cannot
    call; this samples the table's own spline (:meth:`evaluate`) on its nodes (or a grid ``refine`` times
    finer) and interpolates the samples with CasADi's SX-capable ``interpolant("bspline")``, which is the
    same not-a-knot cubic tensor spline as the table's default ``method="cubic"``: the two agree to
    rounding everywhere (tests/mpc check 1e-9 relative). For a ``pchip`` table use ``refine`` >= 2.
    CasADi's cubic B-spline needs at least four samples per axis; an axis with fewer nodes (DEM tables have
    2-3 on some) is sampled finer until it has four. That is exact to rounding for a cubic table: along an
    axis of n nodes its spline is one polynomial of degree min(3, n - 1), which the not-a-knot spline
    through the finer samples reproduces.

    ``beyond`` says what happens outside the axis box: ``"clamp"`` (inputs clamped into the box, like
    ``table.casadi``) or ``"linear"``: the first-order Taylor extension from the nearest box point,
    ``f(c) + grad f(c) . (x - c)`` with ``c`` the clamped input. The linear extension keeps the gradient
    continuous at the box edge, which an NLP needs when a bound (the speed band) sits on an axis end: with
    the clamp the gradient jumps there and IPOPT cycles around the kink instead of converging.
    """
    import casadi as ca

    if beyond not in ("clamp", "linear"):
        raise InputError("beyond", beyond, "must be 'clamp' or 'linear'")
    grids = []
    for k in schema.STANDARD_AXES:
        g = np.asarray(table.axes[k], float)
        r = max(int(refine), int(math.ceil(3 / (len(g) - 1))))        # at least 4 samples per axis
        fine = np.concatenate([np.linspace(a, b, r + 1)[:-1] for a, b in zip(g[:-1], g[1:])] + [g[-1:]])
        grids.append(fine)
    S, J, W = np.meshgrid(*grids, indexing="ij")
    vals = np.asarray(table.evaluate(name, S, J, W), float)
    f = ca.interpolant(f"{name}_sx", "bspline", [g.tolist() for g in grids], vals.ravel(order="F").tolist())
    x = [ca.SX.sym(k) for k in ("s", "J", "w")]
    clamped = ca.vertcat(*[ca.fmin(ca.fmax(xi, float(g[0])), float(g[-1])) for xi, g in zip(x, grids)])
    val = f(clamped)
    if beyond == "linear":
        c = ca.SX.sym("c", 3)
        df = ca.Function(f"{name}_grad", [c], [ca.jacobian(f(c), c)])
        val = val + ca.mtimes(df(clamped), ca.vertcat(*x) - clamped)
    return ca.Function(name, x, [val], ["speed_fraction_critical", "filling_fraction", "liner_state"], [name])


POLY_DEGREES = (8, 6, 3)
"""Chebyshev degrees in (speed, filling, liner state) of the controller's polynomial model."""


def poly_surrogate(table, name: str, degrees=POLY_DEGREES, speed_box=None, n_fit=(41, 35, 11)):
    """A tensor Chebyshev polynomial least-squares fit of ``table``'s output ``name``, as an SX function.

    The NLP evaluates its model (and first and second derivatives) hundreds of times per step; CasADi's
    B-spline nodes cost tens of microseconds per derivative evaluation there, a polynomial of a few hundred
    terms a fraction of a microsecond. The fit is made to the table's own spline (:meth:`evaluate`) on
    ``n_fit`` points over ``speed_box`` (default the table's speed axis; :class:`MillPlant` passes its speed
    band widened by 0.05) x the filling axis x the liner axis; its max and rms errors relative to the
    largest value are returned (``fit_error``) and reported by :attr:`MillPlant.fit_errors` (about 0.3 %
    max, 0.02 % rms on the analytic seed-003 table). Outside the box each axis's basis is extended
    linearly from the box edge (:func:`_cheb_basis`), so the model and its gradient stay continuous there.

    Returns
    -------
    (casadi.Function (s, J, w) -> value, dict(max_rel=..., rms_rel=...))
    """
    import casadi as ca
    from numpy.polynomial import chebyshev as C

    ax_s = table.axes[schema.SPEED]
    speed_box = (float(ax_s[0]), float(ax_s[-1])) if speed_box is None else tuple(map(float, speed_box))
    boxes = [speed_box, (float(table.axes[schema.FILLING][0]), float(table.axes[schema.FILLING][-1])),
             (float(table.axes[schema.LINER_STATE][0]), float(table.axes[schema.LINER_STATE][-1]))]
    grids = [np.linspace(a, b, n) for (a, b), n in zip(boxes, n_fit)]
    S, J, W = np.meshgrid(*grids, indexing="ij")
    V = np.asarray(table.evaluate(name, S, J, W, extrapolation="clamp"), float)

    def scaled(x, box):
        return (2.0 * x - (box[0] + box[1])) / (box[1] - box[0])

    # least squares on a tensor grid with a tensor basis separates: coef = (A_s^+ x A_J^+ x A_w^+) V
    A = [C.chebvander(scaled(g, b), d) for g, b, d in zip(grids, boxes, degrees)]
    Ap = [np.linalg.pinv(a) for a in A]
    coef = np.einsum("ia,jb,kc,abc->ijk", Ap[0], Ap[1], Ap[2], V, optimize=True)
    err = np.einsum("ai,bj,ck,ijk->abc", A[0], A[1], A[2], coef, optimize=True) - V
    vmax = float(np.max(np.abs(V))) or 1.0
    fit = {"max_rel": float(np.max(np.abs(err)) / vmax), "rms_rel": float(np.sqrt(np.mean(err**2)) / vmax)}
    x = [ca.SX.sym(k) for k in ("s", "J", "w")]
    Ts = [_cheb_basis(xi, b, d) for xi, b, d in zip(x, boxes, degrees)]
    val = 0
    for k in range(degrees[2] + 1):
        val = val + Ts[2][k] * ca.mtimes(ca.mtimes(Ts[0].T, ca.DM(coef[:, :, k])), Ts[1])
    f = ca.Function(name, x, [val], ["speed_fraction_critical", "filling_fraction", "liner_state"], [name])
    fit.update(coef=coef, boxes=boxes, degrees=tuple(degrees))
    return f, fit


def _cheb_basis(x, box, n):
    """Chebyshev polynomials T_0..T_n of ``x`` scaled from ``box`` to [-1, 1], extended linearly outside:
    ``T_k(c) + T_k'(c) (t - c)`` with ``c`` the scaled input clamped to [-1, 1] (``T_k' = k U_{k-1}``, by the
    recurrence ``T'_{k+1} = 2 T_k + 2 t T'_k - T'_{k-1}``). Inside the box this is the plain basis; at the edge
    value and slope are continuous, so a bound placed on the box edge adds no kink to an NLP."""
    import casadi as ca

    t = (2.0 * x - (box[0] + box[1])) / (box[1] - box[0])
    c = ca.fmin(ca.fmax(t, -1.0), 1.0)
    T, dT = [1.0 + 0.0 * c, c], [0.0 * c, 1.0 + 0.0 * c]
    while len(T) < n + 1:
        T.append(2.0 * c * T[-1] - T[-2])
        dT.append(2.0 * T[-2] + 2.0 * c * dT[-1] - dT[-2])
    return ca.vertcat(*[Tk + dTk * (t - c) for Tk, dTk in zip(T[: n + 1], dT[: n + 1])])


@dataclass
class MillPlant:
    """CasADi plant built from a surrogate table, drive limits and ore/feed settings.

    Parameters
    ----------
    table : SurrogateTable  Needs ``net_power_W`` and ``wear_volume_rate_m3_s``; ``useful_power_W`` if present.
    limits : DriveLimits  Drive limits (default :meth:`DriveLimits.from_drive`).
    ore : OreSettings  Ore, charge and feed.
    economics : EconomicSettings  Prices and the soft holdup band.
    rk4_substeps : int  RK4 steps per sample for the holdup.
    model : str  "poly" (default): Chebyshev fits of the table (:func:`poly_surrogate`, fast NLPs);
        "spline": the table's own cubic spline (:func:`sx_interpolant`; exact, slower derivatives).
    grinding_power : str  The table output that grinds: "auto" (``useful_power_W`` when the table has it,
        else ``net_power_W``), "useful_power_W" or "net_power_W" (Bond-type specific energy).

    Attributes
    ----------
    mill : MillDescription  The table's mill (:class:`millbase.mill.MillDescription`).
    critical_speed_rad_s, volume_m3, liner_wearable_volume_m3 : from ``mill``.
    f_out : casadi.Function ``(x, u, p) -> y`` with the outputs of :data:`OUTPUTS`.
    """

    table: object
    limits: DriveLimits = None
    ore: OreSettings = field(default_factory=OreSettings)
    economics: EconomicSettings = field(default_factory=EconomicSettings)
    rk4_substeps: int = 1
    model: str = "poly"
    grinding_power: str = "auto"

    STATES = ("speed_rad_s", "ore_holdup_kg", "hardness")
    PARAMS = ("liner_state", "feed_kg_s")
    OUTPUTS = ("power_W", "net_power_W", "motor_torque_N_m", "stator_current_A", "mill_weight_kg",
               "throughput_kg_s", "wear_volume_rate_m3_s", "speed_rad_s")

    def __post_init__(self):
        import casadi as ca

        if self.limits is None:
            self.limits = DriveLimits.from_drive()
        t = self.table
        schema.check_table(t, (schema.NET_POWER, schema.WEAR_RATE), "table", str(t.meta.get("case_name", "table")))
        self.mill = mill = MillDescription.from_meta(t.meta)
        self.critical_speed_rad_s = mill.critical_speed_rad_s
        self.volume_m3 = mill.volume_m3
        self.liner_wearable_volume_m3 = mill.wearable_volume_m3
        if self.grinding_power == "auto":
            self.useful_output = schema.USEFUL_POWER if schema.USEFUL_POWER in t.outputs else schema.NET_POWER
        elif self.grinding_power in (schema.USEFUL_POWER, schema.NET_POWER) and self.grinding_power in t.outputs:
            self.useful_output = self.grinding_power
        else:
            raise InputError("grinding_power", self.grinding_power,
                             f"must be 'auto' or a power output of the table ({', '.join(t.outputs)})")
        ax = t.axes
        self.speed_axis = (float(ax[schema.SPEED][0]), float(ax[schema.SPEED][-1]))
        self.filling_axis = (float(ax[schema.FILLING][0]), float(ax[schema.FILLING][-1]))
        lim = self.limits
        if lim.speed_min_fraction_critical < self.speed_axis[0] or lim.speed_max_fraction_critical > self.speed_axis[1]:
            raise InputError("limits.speed band", (lim.speed_min_fraction_critical, lim.speed_max_fraction_critical),
                             f"must lie inside the table's speed axis {self.speed_axis}")
        o = self.ore
        self.charge = charge = ChargeModel.from_table(t.meta, o.ball_filling_fraction, self.volume_m3,
                                                      o.ore_bulk_density_kg_m3)
        if charge.reading == "voids" and not (self.filling_axis[0] <= o.ball_filling_fraction <= self.filling_axis[1]):
            raise InputError("ore.ball_filling_fraction", o.ball_filling_fraction,
                             f"must lie on the table's ball-loading axis {self.filling_axis} (its ore sits in the "
                             "bed's voids)")
        balls = charge.ball_mass_kg          # a table without the charge density: steel at the bed's porosity
        self.ball_mass_kg = balls
        self.fixed_mass_kg = mill.mill_empty_mass_kg + mill.liner_mass_new_kg + balls
        if o.feed_trip_holdup_kg is not None:
            trip = o.feed_trip_holdup_kg
        elif charge.reading == "voids":
            trip = 1.25 * charge.table_holdup_kg
        else:
            trip = max(self.filling_axis[1] - 0.04 - o.ball_filling_fraction, 0.01) * o.ore_bulk_density_kg_m3 \
                * self.volume_m3
        self.feed_trip_holdup_kg = float(trip)
        self.feed_trip_width_kg = float(o.feed_trip_width_kg or 0.004 * o.ore_bulk_density_kg_m3 * self.volume_m3)
        # the holdup's scale in the controller's NLP (its variables are of order 1): 0.1 of the mill volume of
        # ore at its bulk density
        self.holdup_scale_kg = 0.1 * o.ore_bulk_density_kg_m3 * self.volume_m3
        self.fit_errors = {}
        if self.model == "poly":
            box = (max(self.speed_axis[0], lim.speed_min_fraction_critical - 0.05),
                   min(self.speed_axis[1], lim.speed_max_fraction_critical + 0.05))
            (self._fP, eP), (self._fU, eU), (self._fW, eW) = (
                poly_surrogate(t, n, speed_box=box) for n in (schema.NET_POWER, self.useful_output, schema.WEAR_RATE))
            self._poly = (eP, eU, eW)
            self.fit_errors = {n: {k: e[k] for k in ("max_rel", "rms_rel")}
                               for n, e in zip((schema.NET_POWER, self.useful_output, schema.WEAR_RATE), self._poly)}
        elif self.model == "spline":
            self._fP = sx_interpolant(t, schema.NET_POWER, beyond="linear")
            self._fU = sx_interpolant(t, self.useful_output, beyond="linear")
            self._fW = sx_interpolant(t, schema.WEAR_RATE, beyond="linear")
        else:
            raise InputError("model", self.model, "must be 'poly' or 'spline'")
        SX = ca.SX
        x, u, p = SX.sym("x", 3), SX.sym("u"), SX.sym("p", 2)
        y = self.outputs_expr(x[1], x[2], x[0], p)
        self.f_out = ca.Function("mill_outputs", [x, u, p], [ca.vertcat(*y)], ["x", "u", "p"], ["y"])
        # steady outputs at speed = u (what the constraints bound)
        ys = self.outputs_expr(x[1], x[2], u, p)
        self.f_out_at_u = ca.Function("mill_outputs_at_u", [x, u, p], [ca.vertcat(*ys)], ["x", "u", "p"], ["y"])
        self.f_ode = ca.Function("mill_ode", [x, u, p], [self.ode_expr(x, u, p)], ["x", "u", "p"], ["dx"])
        dt = SX.sym("dt")
        self.f_step = ca.Function("mill_step", [x, u, p, dt], [self.step_expr(x, u, p, dt)],
                                  ["x", "u", "p", "dt"], ["x_next"])

    # ------------------------------------------------------------------ pieces (SX expressions; public: the NLP and benchmarks build on them)
    def context(self, w):
        """What depends on the liner state only (a parameter over the horizon): for the polynomial model the
        Chebyshev coefficients contracted over w, shared by every evaluation in one expression graph."""
        import casadi as ca

        if self.model != "poly":
            return ("spline", w)
        mats = []
        for e in self._poly:
            Tw = _cheb_basis(w, e["boxes"][2], e["degrees"][2])
            C = e["coef"]
            mats.append(sum(Tw[k] * ca.DM(C[:, :, k]) for k in range(C.shape[2])))
        return ("poly", w, mats, self._poly[0]["boxes"], self._poly[0]["degrees"])

    def context_vector(self, w):
        """:meth:`context` as one column: the three contracted coefficient matrices stacked column-major
        (polynomial model), or ``w`` itself (spline model). With :meth:`context_from_vector` a stage
        function can take the context as an input, computed once per horizon instead of once per stage."""
        import casadi as ca

        ctx = self.context(w)
        if ctx[0] == "spline":
            return w
        return ca.vertcat(*[ca.vec(m) for m in ctx[2]])

    def context_from_vector(self, c):
        """The context tuple of :meth:`context` from a :meth:`context_vector` column ``c``."""
        import casadi as ca

        if self.model != "poly":
            return ("spline", c[0])
        mats, o = [], 0
        for e in self._poly:
            a, b = e["coef"].shape[:2]
            mats.append(ca.reshape(c[o:o + a * b], a, b))
            o += a * b
        return ("poly", None, mats, self._poly[0]["boxes"], self._poly[0]["degrees"])

    def surrogate(self, s, J, ctx, which=(0, 1, 2)):
        """(net power [W], useful power [W], wear rate [m^3/s]) of the table at speed fraction s and its filling
        coordinate J (subset ``which``); :meth:`charge_outputs` reads it for a holdup."""
        import casadi as ca

        fns = (self._fP, self._fU, self._fW)
        if ctx[0] == "spline":
            return [fns[i](s, J, ctx[1]) for i in which]
        _, w, mats, boxes, deg = ctx
        Ts = _cheb_basis(s, boxes[0], deg[0])
        TJ = _cheb_basis(J, boxes[1], deg[1])
        return [ca.mtimes(ca.mtimes(Ts.T, mats[i]), TJ) for i in which]

    def charge_outputs(self, s, M, ctx, which=(0, 1, 2)):
        """:meth:`surrogate` for ore holdup M [kg]: the table read at the charge model's filling coordinate,
        scaled by its power factor (:class:`millbase.charge.ChargeModel`)."""
        import casadi as ca

        ch = self.charge
        vals = self.surrogate(s, ch.table_filling(M), ctx, which)
        if ch.reading == "stacked":
            return vals
        k = ch.power_factor(M)
        return [k * v for v in vals]

    def net_power_expr(self, s, M, w):
        """Net power [W] at speed fraction s, holdup M [kg] and liner state w (CasADi SX; the table read
        through the charge model): the load the drives see."""
        return self.charge_outputs(s, M, self.context(w), (0,))[0]

    def through_charge(self, f):
        """A table function ``f(s, J, w)`` (CasADi or numbers) as a function of the holdup:
        ``(s, M, w) -> k(M) f(s, J(M), w)`` with the charge model's filling coordinate and power factor."""
        ch = self.charge
        return lambda s, M, w: ch.power_factor(M) * f(s, ch.table_filling(M), w)

    def table_filling(self, M):
        """The table's filling coordinate [-] at holdup M [kg] (numbers)."""
        return float(self.charge.table_filling(float(M)))

    def throughput_kg_s(self, speed, M, H, ctx, useful=None):
        """Ore ground [kg/s] (:func:`millbase.economics.throughput_kg_s`, with the holdup kinetics)."""
        if useful is None:
            useful = self.charge_outputs(speed / self.critical_speed_rad_s, M, ctx, (1,))[0]
        return throughput_kg_s(useful, self.ore.specific_energy_kWh_t, H, M, self.ore.ore_half_saturation_kg)

    def effective_feed_kg_s(self, feed, M):
        import casadi as ca

        return feed / (1.0 + ca.exp((M - self.feed_trip_holdup_kg) / self.feed_trip_width_kg))

    def outputs_expr(self, M, H, speed, p, ctx=None, only_power=False):
        """The outputs of :data:`OUTPUTS` as CasADi SX expressions at holdup M [kg], hardness H, speed [rad/s]
        and parameters p = (w, F); ``ctx`` a shared :meth:`context`; ``only_power``: (electrical power,
        motor torque) only. The NLP of :class:`mpc.NMPC` builds its stages from this and :meth:`step_expr`."""
        import casadi as ca

        lim = self.limits
        w = p[0]
        ctx = self.context(w) if ctx is None else ctx
        s = speed / self.critical_speed_rad_s
        if only_power:
            P = self.charge_outputs(s, M, ctx, (0,))[0]
            T_m = P / (ca.fmax(speed, 1e-3) * lim.gear_ratio * lim.gear_efficiency)
            return electrical_power_W(P, lim.gear_efficiency * lim.motor_efficiency), T_m
        P, U, Wr = self.charge_outputs(s, M, ctx)
        T_m = P / (ca.fmax(speed, 1e-3) * lim.gear_ratio * lim.gear_efficiency)
        I0, In = lim.no_load_current_A, lim.rated_current_A
        I = ca.sqrt(I0 * I0 + (In * In - I0 * I0) * (T_m / lim.rated_torque_N_m) ** 2)
        P_el = electrical_power_W(P, lim.gear_efficiency * lim.motor_efficiency)
        weight = (self.fixed_mass_kg - w * self.mill.liner_wearable_mass_kg + M)
        return [P_el, P, T_m, I, weight, self.throughput_kg_s(speed, M, H, ctx, U), Wr, speed]

    def ode_expr(self, x, u, p):
        """dx/dt of the states x = (speed, holdup, hardness) at setpoint u and parameters p (SX)."""
        import casadi as ca

        speed, M, H = x[0], x[1], x[2]
        w, F = p[0], p[1]
        dspeed = (u - speed) / self.limits.drive_time_constant_s
        G = self.throughput_kg_s(speed, M, H, self.context(w))
        return ca.vertcat(dspeed, self.effective_feed_kg_s(F, M) - G, 0.0)

    def step_expr(self, x, u, p, dt, ctx=None):
        """One sample: exact speed lag with u held, RK4 on the holdup with the exact speed at each stage."""
        import casadi as ca

        tau = self.limits.drive_time_constant_s
        n = self.rk4_substeps
        h = dt / n
        ctx = self.context(p[0]) if ctx is None else ctx
        w0 = x[0]
        M, H = x[1], x[2]

        def speed_at(t):
            return u + (w0 - u) * ca.exp(-t / tau)

        def dM(t, M_):
            return self.effective_feed_kg_s(p[1], M_) - self.throughput_kg_s(speed_at(t), M_, H, ctx)

        for i in range(n):
            t0 = i * h
            k1 = dM(t0, M)
            k2 = dM(t0 + h / 2, M + h / 2 * k1)
            k3 = dM(t0 + h / 2, M + h / 2 * k2)
            k4 = dM(t0 + h, M + h * k3)
            M = M + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        return ca.vertcat(speed_at(dt), M, H)

    # ------------------------------------------------------------------ numeric helpers
    def outputs(self, x, u=None, p=(0.0, 0.0)) -> dict:
        """Outputs at state ``x`` (speed from the state) as a dict of floats."""
        y = np.asarray(self.f_out(np.asarray(x, float), 0.0 if u is None else u, np.asarray(p, float))).ravel()
        return dict(zip(self.OUTPUTS, y.tolist()))

    def speed_bounds_rad_s(self) -> tuple[float, float]:
        lim = self.limits
        wc = self.critical_speed_rad_s
        return lim.speed_min_fraction_critical * wc, lim.speed_max_fraction_critical * wc

    def steady_holdup(self, speed_rad_s, hardness, liner_state, feed_kg_s) -> float:
        """Holdup [kg] where the grinding rate equals the feed at a constant speed (bisection), or NaN."""
        lo, hi = 1e-6 * self.holdup_scale_kg, 10.0 * self.holdup_scale_kg
        f = lambda M: float(self.f_ode([speed_rad_s, M, hardness], speed_rad_s, [liner_state, feed_kg_s])[1])
        if f(lo) < 0 or f(hi) > 0:
            return float("nan")
        for _ in range(60):
            m = 0.5 * (lo + hi)
            lo, hi = (m, hi) if f(m) > 0 else (lo, m)
        return 0.5 * (lo + hi)

    def with_table(self, table) -> "MillPlant":
        """The same plant on another table (e.g. a perturbed one for the simulator)."""
        return MillPlant(table, self.limits, self.ore, self.economics, self.rk4_substeps, self.model,
                         self.grinding_power)

    def with_limits(self, **changes) -> "MillPlant":
        return MillPlant(self.table, replace(self.limits, **changes), self.ore, self.economics, self.rk4_substeps,
                         self.model, self.grinding_power)

    def cost_model(self) -> CostModel:
        """The economic settings as the shared cost model (:class:`millbase.economics.CostModel`); the liner
        worn between relinings is ``relining_liner_volume_m3``, else the table's wearable liner volume."""
        e = self.economics
        vol = e.relining_liner_volume_m3 or self.liner_wearable_volume_m3
        return CostModel(e.energy_price_per_MWh / 3.6e9, e.relining_cost / vol, e.ore_value_per_t / 1000.0)

    def cost_rates(self):
        """(c_E [currency/J], c_w [currency/m^3], v [currency/kg]) of :meth:`cost_model`."""
        m = self.cost_model()
        return m.energy_price_per_J, m.liner_cost_per_m3, m.ore_value_per_kg


def seed003_plant(table=None, **kw) -> MillPlant:
    """The analytic seed-003 plant (:func:`mpc.tables.analytic_mill_table`) behind the seed-003 drive."""
    from .tables import analytic_mill_table

    return MillPlant(analytic_mill_table() if table is None else table, **kw)
