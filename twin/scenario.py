"""``Scenario``: what a user runs, read and validated from a TOML scenario file (docs/scenario_format.md).

Every value is checked here, before any model is built; a problem raises
:class:`millbase.errors.InputError` naming the field, the value and what is allowed (the CLI turns it into
one line and exit status 2). Nothing is clipped silently. All quantities are SI inside, except the few
that carry their unit in the name (``duration_h``, ``speed_rpm``, ``energy_price_per_kWh``).

Kinds (the fidelity table, :data:`twin.compose.FIDELITY` and docs/scenario_format.md): ``operator_advisory``, ``closed_loop``, ``drive_transient``,
``maintenance_planning``, ``plant_tracking`` (docs/plant_data.md). Each kind accepts only the tables it uses; an unknown table or key is an error.
"""
from __future__ import annotations

import copy
import math
from dataclasses import dataclass, field
from pathlib import Path

from milltwin.millbase.toml_reader import REQUIRED as _REQUIRED
from milltwin.millbase.toml_reader import TomlTable
from milltwin.millbase.errors import InputError

KINDS = ("operator_advisory", "closed_loop", "drive_transient", "maintenance_planning", "plant_tracking")

# tables each kind accepts (besides the top-level keys)
_TABLES = {
    "operator_advisory": {"mill", "liner", "ore", "operation", "economics", "store", "outputs"},
    "closed_loop": {"mill", "liner", "ore", "operation", "economics", "drive", "controller", "horizon",
                    "disturbances", "store", "outputs"},
    "drive_transient": {"mill", "drive", "transient", "horizon", "store", "outputs"},
    "maintenance_planning": {"mill", "liner", "ore", "operation", "economics", "operating_history", "horizon",
                             "store", "outputs"},
    "plant_tracking": {"mill", "liner", "ore", "operation", "economics", "drive", "historian", "tracker", "service",
                       "store", "outputs"},
}
_TOP_KEYS = {"kind", "name", "description", "source", "start"}


class _T(TomlTable):
    """A TOML table being read (dem.case's typed getters that name the field), plus a choice getter."""

    def choice(self, key, options, default=_REQUIRED):
        return self.get(key, "str", default, check=lambda s: s in options, allowed=f"must be one of {list(options)}")


def _pos(v):
    return v > 0


def _fraction_open(v):
    return 0.0 < v < 1.0


# ------------------------------------------------------------------------------------- sections
@dataclass(frozen=True)
class MillSpec:
    """Which mill: the DEM case (geometry, liner, charge) and the surrogate table built from it."""
    case_path: Path
    table_path: Path | None


@dataclass(frozen=True)
class ReliningThreshold:
    """When the liner is replaced: exactly one criterion (seed 003: 10-20 % worn mass)."""
    kind: str            # "worn_mass_fraction" | "lifter_height_m" | "liner_state"
    value: float


@dataclass(frozen=True)
class LinerSpec:
    """Liner state now and the wear scale factor (calibrated, or a prior with its relative uncertainty)."""
    state: float = 0.0                         # w now [-]
    wear_scale_factor: float = 1.0             # k: real wear rate / table wear rate [-]
    wear_scale_factor_rel_sd: float = 0.3      # 1-sigma relative uncertainty of the prior k [-]
    measurements_csv: Path | None = None
    relining: ReliningThreshold | None = None
    state_from_store: bool = False
    state_given: bool = False                  # liner.state was a number in the scenario (the state now)
    operating_h_at_start: float | None = None  # plant tracking: the liner's operating hours at the export's start
    measurement_std: float | None = None       # plant tracking: 1 sigma of a liner reading (its quantity's unit)


@dataclass(frozen=True)
class OreSpec:
    """Ore: specific grinding energy and hardness (throughput = grinding power / (E_sp x hardness)).

    ``charge`` (closed loop only): fields of :class:`mpc.OreSettings` given in the scenario (ore bulk
    density, ball filling, holdup half-saturation, feeder trip as a holdup or, on a stacked table, a
    filling (``twin.closed_loop.charge_inputs``), nominal feed)."""
    specific_energy_kWh_t: float
    hardness_factor: float = 1.0
    grinding_power: str = "auto"               # table output that does the grinding ("auto": useful if present)
    charge: dict = field(default_factory=dict)


@dataclass(frozen=True)
class OperationSpec:
    filling_fraction: float                    # the table's filling: charge filling, or ball loading (millbase.charge)
    speed_band_fraction_critical: tuple[float, float] | None   # a tumbling mill's band (None: a vertical mill)
    speed_fraction_critical: float | None = None      # current / scheduled speed (closed loop start)
    max_power_W: float | None = None
    objective: str = "min_cost_per_tonne"
    candidates: int = 9
    ore_holdup_kg: float | None = None                # closed loop: the holdup at the start [kg]
    speed_band_fraction_rated: tuple[float, float] | None = None   # a vertical stirred mill's (agitator) band

    @property
    def speed_axis(self) -> str:
        """The table speed axis the band is on (millbase.table_schema.SPEED_REFERENCE)."""
        return "speed_fraction_rated" if self.speed_band_fraction_rated is not None else "speed_fraction_critical"

    @property
    def speed_band(self) -> tuple[float, float]:
        """The speed band, fractions of the reference speed of :attr:`speed_axis`."""
        return self.speed_band_fraction_rated or self.speed_band_fraction_critical


@dataclass(frozen=True)
class EconomicsSpec:
    energy_price_per_kWh: float = 0.08
    reline_cost: float = 0.0                   # one relining: liners, labour and lost production [currency]
    drive_efficiency: float = 0.95             # mill shaft power / electrical power [-]
    currency: str = "USD"


@dataclass(frozen=True)
class HistorySegment:
    hours: float
    speed_fraction_critical: float
    filling_fraction: float
    availability: float = 1.0


@dataclass(frozen=True)
class OperatingHistorySpec:
    source: str                                # "schedule" | "csv" | "controller"
    schedule: tuple[HistorySegment, ...] = ()
    csv: Path | None = None
    repeat: bool = True


@dataclass(frozen=True)
class HorizonSpec:
    duration_s: float
    liner_time_step_h: float | None = None     # maintenance planning
    liner_scheme: str = "heun"
    sample_time_s: float | None = None         # closed loop: controller sample time
    drive_time_step_s: float | None = None     # drive transient / closed loop drive substep
    record_every_s: float | None = None
    profile_steps: int = 10                    # maintenance: worn profiles between w = 0 and the table's end


@dataclass(frozen=True)
class DriveSpec:
    model: str = "python"                      # "python" | "fmu"
    fidelity: str = "reduced"                  # "reduced" | "dq"
    control: str = "vf"                        # "vf" | "foc"
    motor: str | None = None                   # named set of drive_models.motor
    nameplate: dict | None = None              # or a nameplate table (drive_models.motor.Nameplate fields)
    gear_ratio: float | None = None
    gear_efficiency: float = 0.98
    gear_inertia_kg_m2: float = 0.0
    ramp_rate_Hz_s: float = 2.0
    mill_inertia: dict = field(default_factory=dict)    # drive_models.drivetrain.MillGeometry fields
    process_ramp_rad_s2: float | None = None   # closed loop: largest setpoint change per second [rad/s^2]
    drive_time_constant_s: float = 1.0         # closed loop: speed lag of the drive in the controller's model [s]
    fmu_path: Path | None = None               # closed loop with model = "fmu": an exported drive FMU (else built)
    fmu_substep_s: float = 0.05                # the FMU's internal RK4 step [s]


@dataclass(frozen=True)
class ControllerSpec:
    type: str = "nmpc"                         # "nmpc" | "fixed_speed" | "power_pi"
    estimator: str = "ekf"                     # "ekf" | "none"
    prediction_horizon_steps: int = 20
    power_setpoint_W: float | None = None      # power PI: electrical power to hold [W]
    pi_gain_rad_s_per_W: float | None = None
    pi_integral_time_s: float | None = None
    solver: str = "ipopt"
    max_time_s: float = 1.0                    # NMPC time budget per step [s]
    economics: dict = field(default_factory=dict)      # mpc.EconomicSettings fields given
    power_bias_rate_std_W: float = 0.0         # EKF: random-walk intensity of a power-model bias state (0: none)
    real_time_iteration: bool = False          # NMPC with solver "sqp": one SQP iteration per step


@dataclass(frozen=True)
class TransientSetpoint:
    """Mill speed setpoint from ``time_s`` on: exactly one of rad/s or fraction of critical speed."""
    time_s: float
    speed_rad_s: float | None = None
    fraction_critical: float | None = None

    def rad_s(self, critical_speed_rad_s: float) -> float:
        return self.speed_rad_s if self.speed_rad_s is not None else self.fraction_critical * critical_speed_rad_s


@dataclass(frozen=True)
class TransientSpec:
    setpoints: tuple[TransientSetpoint, ...]
    start: str = "equilibrium"                 # "equilibrium" | "standstill"
    filling_fraction: float | None = None
    converter: str = "averaged"


@dataclass(frozen=True)
class Scenario:
    """A validated scenario (SI units; paths resolved against the scenario file's folder)."""
    kind: str
    name: str
    mill: MillSpec
    description: str = ""
    source: str = ""
    liner: LinerSpec | None = None
    ore: OreSpec | None = None
    operation: OperationSpec | None = None
    economics: EconomicsSpec | None = None
    operating_history: OperatingHistorySpec | None = None
    horizon: HorizonSpec | None = None
    drive: DriveSpec | None = None
    controller: ControllerSpec | None = None
    disturbances: dict = field(default_factory=dict)
    transient: TransientSpec | None = None
    historian: "object" = None                 # plant tracking: twin.historian.HistorianSpec
    tracker: "object" = None                   # plant tracking: twin.tracking.TrackerSpec
    service: "object" = None                   # plant tracking, live: twin.service.ServiceSpec (milltwin serve)
    store_path: Path | None = None
    outputs_parquet: bool = False
    report_template: Path | None = None        # a site's jinja2 template for report.html (twin/templates)
    path: Path | None = None
    raw: dict = field(default_factory=dict)
    start: "datetime | None" = None            # calendar time of t = 0 (ISO 8601 with a time zone)

    # ----------------------------------------------------------------------------- reading
    @classmethod
    def from_toml(cls, path, overrides: dict | None = None) -> "Scenario":
        """Read ``path``; ``overrides`` maps dotted keys ("horizon.duration_h") to values applied first."""
        from milltwin.millbase.inputs import read_toml

        path = Path(path)
        data = read_toml(path, "scenario")
        if overrides:
            data = apply_overrides(data, overrides)
        return cls.from_dict(data, base_dir=path.parent, path=path)

    @classmethod
    def from_dict(cls, data, base_dir=".", path=None) -> "Scenario":
        base = Path(base_dir)
        top = _T(data, "")
        kind = top.choice("kind", KINDS)
        name = top.get("name", "str", allowed="a non-empty string", check=lambda s: s.strip() != "")
        description = top.get("description", "str", "")
        source = top.get("source", "str", "")
        start = parse_start(top)
        allowed_tables = _TABLES[kind]
        for key in data:
            if key in _TOP_KEYS:
                continue
            if key not in allowed_tables:
                raise InputError(key, "(table)" if isinstance(data[key], dict) else data[key],
                                 f"is not used by a {kind} scenario; allowed: {sorted(allowed_tables)}")
        needs_table = kind != "drive_transient"

        def resolve(p):
            q = Path(p)
            return q if q.is_absolute() else (base / q)

        m = top.sub("mill")
        case_path = resolve(m.get("case", "str", allowed="path of a DEM case file (TOML)"))
        if not case_path.is_file():
            raise InputError("mill.case", str(case_path), "file not found")
        if needs_table:
            table_path = resolve(m.get("table", "str", allowed="path of a surrogate table (.npz)"))
            if not table_path.is_file():
                raise InputError("mill.table", str(table_path),
                                 "file not found (build it with the surrogate sweep, or ship it under scenarios/tables/)")
        else:
            if m.has("table"):
                raise InputError("mill.table", m.data["table"], "a drive_transient scenario uses no surrogate table")
            table_path = None
        m.finish()
        mill = MillSpec(case_path, table_path)

        kw = dict(kind=kind, name=name, description=description, source=source, mill=mill, path=path,
                  raw=copy.deepcopy(data), start=start)

        if kind != "drive_transient":
            kw["liner"] = _liner(top.sub("liner"), kind, resolve)
            kw["ore"] = _ore(top.sub("ore"), kind)
            kw["operation"] = _operation(top.sub("operation"), kind)
            kw["economics"] = _economics(top.sub("economics", {}))
        if kind == "maintenance_planning":
            kw["operating_history"] = _history(top.sub("operating_history"), resolve)
        if kind in ("closed_loop", "maintenance_planning", "drive_transient"):
            kw["horizon"] = _horizon(top.sub("horizon"), kind)
        if kind in ("closed_loop", "drive_transient", "plant_tracking"):
            kw["drive"] = _drive(top.sub("drive"), kind, resolve)
        if kind == "plant_tracking":
            from .historian import parse_historian
            from .tracking import tracker_spec

            kw["historian"] = parse_historian(top.sub("historian"), resolve)
            kw["tracker"] = tracker_spec(top.sub("tracker", {}))
            if top.has("service"):
                from .service import parse_service

                kw["service"] = parse_service(top.sub("service"), resolve, kw["historian"].tags)
        if kind == "closed_loop":
            kw["controller"] = _controller(top.sub("controller", {}))
            kw["disturbances"] = _disturbances(top.sub("disturbances", {}), kw["horizon"].duration_s)
        if kind == "drive_transient":
            kw["transient"] = _transient(top.sub("transient"), kw["horizon"].duration_s)
        st = top.sub("store", {})
        if st.has("database"):
            kw["store_path"] = resolve(st.get("database", "str"))
        st.finish()
        o = top.sub("outputs", {})
        kw["outputs_parquet"] = o.get("parquet", "bool", False)
        if kw["outputs_parquet"]:
            try:
                import pyarrow  # noqa: F401
            except ImportError:
                raise InputError("outputs.parquet", True, "needs pyarrow: pip install 'milltwin[parquet]' (CSV is always "
                                                          "written)") from None
        if o.has("report_template"):
            tp = resolve(o.get("report_template", "str", allowed="path of a jinja2 report template"))
            if not tp.is_file():
                raise InputError("outputs.report_template", str(tp), "file not found (copy twin/templates/report.html.j2)")
            kw["report_template"] = tp
        o.finish()
        return cls(**kw)


def apply_overrides(data: dict, overrides: dict) -> dict:
    """A deep copy of ``data`` with dotted keys set (``{"horizon.duration_h": 0.1}``)."""
    data = copy.deepcopy(data)
    for key, value in overrides.items():
        parts = key.split(".")
        if not all(parts):
            raise InputError("--set", key, "must be a dotted key such as horizon.duration_h")
        d = data
        for p in parts[:-1]:
            nxt = d.setdefault(p, {})
            if not isinstance(nxt, dict):
                raise InputError("--set", key, f"{p} is not a table")
            d = nxt
        d[parts[-1]] = value
    return data


# ------------------------------------------------------------------------------------- sections
def _liner(t: _T, kind, resolve) -> LinerSpec:
    from_store = False
    if t.has("state") and t.data["state"] == "from_store":
        t.used.add("state")
        state, from_store = 0.0, True
    else:
        state = t.get("state", "float", 0.0, check=lambda v: 0.0 <= v < 1.0,
                      allowed="liner state w (fraction of wearable liner volume lost) in [0, 1), or \"from_store\"")
    k = t.get("wear_scale_factor", "float", 1.0, check=lambda v: 0 < v <= 1e6,
              allowed="must be in (0, 1e6] (real wear rate / the table's wear rate)")
    k_sd = t.get("wear_scale_factor_rel_sd", "float", 0.3, check=lambda v: 0.0 <= v < 1.0,
                 allowed="relative 1-sigma uncertainty of the prior scale factor, in [0, 1)")
    meas = t.get("measurements_csv", "str", None)
    if meas is not None:
        meas = resolve(meas)
        if not meas.is_file():
            raise InputError("liner.measurements_csv", str(meas), "file not found")
    relining = None
    r = t.sub("relining", None)
    if kind == "maintenance_planning" and r is None:
        raise InputError("liner.relining", None,
                         "is required: one of worn_mass_fraction (seed 003: 0.10-0.20), lifter_height_m, liner_state")
    if r is not None:
        keys = [k_ for k_ in ("worn_mass_fraction", "lifter_height_m", "liner_state") if r.has(k_)]
        if len(keys) != 1:
            raise InputError("liner.relining", sorted(r.data),
                             "give exactly one of worn_mass_fraction, lifter_height_m, liner_state")
        key = keys[0]
        if key == "lifter_height_m":
            v = r.get(key, "float", check=lambda v: v >= 0.0, allowed="must be >= 0 m")
        else:
            v = r.get(key, "float", check=_fraction_open, allowed="must be in (0, 1)")
        r.finish()
        relining = ReliningThreshold(key, v)
    op_h = m_sd = None
    if kind == "plant_tracking":
        op_h = t.get("operating_h_at_start", "float", None, check=lambda v: 0 <= v <= 2e5,
                     allowed="the liner's operating hours at the export's first time, in [0, 2e5] h")
        m_sd = t.get("measurement_std", "float", None, check=lambda v: v > 0,
                     allowed="1 sigma of one liner reading, > 0 in the reading's unit (kg or m^3)")
        if meas is not None and (op_h is None or m_sd is None):
            raise InputError("liner.operating_h_at_start" if op_h is None else "liner.measurement_std", None,
                             "is required with liner.measurements_csv (the readings are against the liner's hours)")
    t.finish()
    return LinerSpec(state, k, k_sd, meas, relining, from_store, t.has("state") and not from_store, op_h, m_sd)


_CHARGE_KEYS = ("ore_bulk_density_kg_m3", "ball_filling_fraction", "ore_half_saturation_kg", "feed_trip_filling",
                "feed_trip_holdup_kg", "nominal_feed_t_h")
# (low, high, unit) of each; the nominal feed is also held to the mill's capacity (twin.runner.check_inputs)
_CHARGE_LIMITS = {"ore_bulk_density_kg_m3": (500.0, 6000.0, " kg/m^3"), "ball_filling_fraction": (0.0, 0.6, ""),
                  "ore_half_saturation_kg": (0.0, 1e8, " kg"), "feed_trip_filling": (0.0, 0.9, ""),
                  "feed_trip_holdup_kg": (0.0, 1e8, " kg"),
                  "nominal_feed_t_h": (0.0, 1e5, " t/h")}


def parse_timestamp(value, field: str):
    """An ISO 8601 date-time with a time zone (``2027-01-01T06:00+03:00``, ``...Z``) as an aware datetime;
    a TOML date-time is taken as it is. One without a zone is refused: a plan's dates must not depend on the
    machine's zone."""
    from datetime import datetime

    if isinstance(value, datetime):
        d = value
    elif isinstance(value, str):
        try:
            d = datetime.fromisoformat(value.strip().replace("Z", "+00:00"))
        except ValueError:
            raise InputError(field, value, "must be an ISO 8601 date-time, e.g. 2027-01-01T06:00+00:00") from None
    else:
        raise InputError(field, value, "must be an ISO 8601 date-time with a time zone")
    if d.tzinfo is None or d.utcoffset() is None:
        raise InputError(field, value if isinstance(value, str) else d.isoformat(),
                         "needs a time zone (e.g. +00:00 or Z)")
    return d


def parse_start(top: _T):
    """The scenario's ``start`` (calendar time of t = 0), or None."""
    if not top.has("start"):
        return None
    top.used.add("start")
    return parse_timestamp(top.data["start"], "start")


def _ore(t: _T, kind) -> OreSpec:
    e = t.get("specific_energy_kWh_t", "float", check=lambda v: 0.01 <= v <= 1000,
              allowed="specific grinding energy in [0.01, 1000] kWh/t")
    h = t.get("hardness_factor", "float", 1.0, check=lambda v: 0.01 <= v <= 100,
              allowed="must be in [0.01, 100] (1 = the nominal ore)")
    g = t.choice("grinding_power", ("auto", "net_power_W", "useful_power_W"), "auto")
    charge = {}
    if kind in ("closed_loop", "plant_tracking"):
        for key in _CHARGE_KEYS:
            if t.has(key):
                lo, hi, unit = _CHARGE_LIMITS[key]
                charge[key] = t.get(key, "float", check=lambda v, lo=lo, hi=hi: lo <= v <= hi,
                                    allowed=f"must be in [{lo:g}, {hi:g}]{unit}")
        if "feed_trip_filling" in charge and "feed_trip_holdup_kg" in charge:
            raise InputError("ore.feed_trip_filling", charge["feed_trip_filling"],
                             "give the feeder trip once: feed_trip_filling or feed_trip_holdup_kg")
        if "feed_trip_filling" in charge and charge["feed_trip_filling"] <= charge.get("ball_filling_fraction", 0.30):
            raise InputError("ore.feed_trip_filling", charge["feed_trip_filling"],
                             f"must be above ore.ball_filling_fraction ({charge.get('ball_filling_fraction', 0.30):g})")
    t.finish()
    return OreSpec(e, h, g, charge)


def _band(t: _T, key):
    """A speed band: fractions of critical speed (below 1: a tumbling charge centrifuges at 1), or of a
    vertical mill's rated agitator speed (up to 1, the rated speed)."""
    rated = key.endswith("_rated")
    what = "rated agitator speed" if rated else "critical speed"
    v = t.get(key, "list", allowed=f"[low, high] fractions of {what}")
    ok = (len(v) == 2 and all(isinstance(x, (int, float)) and not isinstance(x, bool) for x in v))
    if not ok or not (0.0 < v[0] < v[1] and (v[1] <= 1.0 if rated else v[1] < 1.0)):
        raise InputError(t.name(key), v, f"must be [low, high] with 0 < low < high {'<=' if rated else '<'} 1 "
                         f"(fractions of {what})")
    return float(v[0]), float(v[1])


def _operation(t: _T, kind) -> OperationSpec:
    J = t.get("filling_fraction", "float", check=_fraction_open, allowed="charge filling in (0, 1)")
    if t.has("speed_band_fraction_rated"):
        if t.has("speed_band_fraction_critical"):
            raise InputError(t.name("speed_band_fraction_rated"), t.data["speed_band_fraction_rated"],
                             "give one speed band: speed_band_fraction_critical (a tumbling mill) or "
                             "speed_band_fraction_rated (a vertical stirred mill), not both")
        if kind != "operator_advisory":
            raise InputError(t.name("speed_band_fraction_rated"), t.data["speed_band_fraction_rated"],
                             f"a vertical stirred mill's band serves the operator advisory only; {kind} needs a "
                             "tumbling mill's speed_band_fraction_critical")
        # (no speed of its own beside it: a speed_fraction_critical there is refused by t.finish())
        band, rated, s = None, _band(t, "speed_band_fraction_rated"), None
    else:
        band, rated = _band(t, "speed_band_fraction_critical"), None
        s = t.get("speed_fraction_critical", "float", None, check=lambda v: band[0] <= v <= band[1],
                  allowed=f"must lie in the speed band {list(band)}")
    pmax = t.get("max_power_W", "float", None, check=lambda v: 0 < v <= 1e9, allowed="must be in (0, 1e9] W")
    obj = t.choice("objective", ("min_cost_per_tonne", "max_throughput"), "min_cost_per_tonne")
    n = t.get("candidates", "int", 9, check=lambda v: 3 <= v <= 201, allowed="must be in [3, 201]")
    M = None
    if kind in ("closed_loop", "plant_tracking"):
        M = t.get("ore_holdup_kg", "float", None, check=lambda v: 0 <= v <= 1e8, allowed="must be in [0, 1e8] kg")
    t.finish()
    if kind == "closed_loop" and s is None:
        raise InputError("operation.speed_fraction_critical", None, "is required for a closed loop (initial speed)")
    return OperationSpec(J, band, s, pmax, obj, n, M, rated)


def _economics(t: _T) -> EconomicsSpec:
    e = EconomicsSpec(
        t.get("energy_price_per_kWh", "float", 0.08, check=lambda v: 0 <= v <= 100, allowed="must be in [0, 100] per kWh"),
        t.get("reline_cost", "float", 0.0, check=lambda v: 0 <= v <= 1e10, allowed="must be in [0, 1e10]"),
        t.get("drive_efficiency", "float", 0.95, check=lambda v: 0.0 < v <= 1.0, allowed="must be in (0, 1]"),
        t.get("currency", "str", "USD"))
    t.finish()
    return e


def _history(t: _T, resolve) -> OperatingHistorySpec:
    src = t.choice("source", ("schedule", "csv", "controller"))
    repeat = t.get("repeat", "bool", True)
    sched, csv = (), None
    if src == "schedule":
        rows = t.get("schedule", "list", allowed="a list of {hours, speed_fraction_critical, filling_fraction, availability}")
        if not rows:
            raise InputError("operating_history.schedule", rows, "needs at least one segment")
        segs = []
        for i, row in enumerate(rows):
            r = _T(row, f"operating_history.schedule[{i}]")
            segs.append(HistorySegment(
                r.get("hours", "float", check=_pos, allowed="must be > 0 h"),
                r.get("speed_fraction_critical", "float", check=_fraction_open, allowed="must be in (0, 1)"),
                r.get("filling_fraction", "float", check=_fraction_open, allowed="must be in (0, 1)"),
                r.get("availability", "float", 1.0, check=lambda v: 0.0 <= v <= 1.0, allowed="must be in [0, 1]")))
            r.finish()
        sched = tuple(segs)
    else:
        csv = resolve(t.get("csv", "str", allowed="CSV of the operating history"))
        if not csv.is_file():
            raise InputError("operating_history.csv", str(csv), "file not found")
    t.finish()
    return OperatingHistorySpec(src, sched, csv, repeat)


def _horizon(t: _T, kind) -> HorizonSpec:
    if kind == "drive_transient":
        d = t.get("duration_s", "float", check=lambda v: 0 < v <= 3600, allowed="must be in (0, 3600] s")
        dt = t.get("drive_time_step_s", "float", 1e-3, check=lambda v: 0 < v <= 0.05, allowed="must be in (0, 0.05] s")
        rec = t.get("record_every_s", "float", 0.01, check=lambda v: dt <= v <= d,
                    allowed=f"must be in [drive_time_step_s = {dt:g}, duration_s = {d:g}] s")
        t.finish()
        return HorizonSpec(d, drive_time_step_s=dt, record_every_s=rec)
    if kind == "closed_loop":
        d = t.get("duration_h", "float", check=lambda v: 0 < v <= 1000, allowed="must be in (0, 1000] h")
        ts = t.get("sample_time_s", "float", 10.0, check=lambda v: 0 < v <= 3600, allowed="must be in (0, 3600] s")
        dt = t.get("drive_time_step_s", "float", None, check=lambda v: 0 < v <= ts,
                   allowed=f"must be in (0, sample_time_s = {ts}] s")
        t.finish()
        if ts > d * 3600.0:
            raise InputError("horizon.sample_time_s", ts, f"must not exceed the duration ({d * 3600.0:g} s)")
        return HorizonSpec(d * 3600.0, sample_time_s=ts, drive_time_step_s=dt)
    d = t.get("duration_h", "float", check=lambda v: 0 < v <= 2e5, allowed="must be in (0, 200000] h")
    dt = t.get("liner_time_step_h", "float", 24.0, check=lambda v: 0 < v <= d, allowed=f"must be in (0, duration_h = {d:g}] h")
    scheme = t.choice("liner_scheme", ("heun", "euler", "rk4"), "heun")
    n_prof = t.get("profile_steps", "int", 10, check=lambda v: 2 <= v <= 50, allowed="must be in [2, 50]")
    t.finish()
    return HorizonSpec(d * 3600.0, liner_time_step_h=dt, liner_scheme=scheme, profile_steps=n_prof)


def _drive(t: _T, kind, resolve) -> DriveSpec:
    model = t.choice("model", ("python", "fmu"), "python")
    fid_default = "dq" if kind == "drive_transient" else "reduced"
    fidelity = t.choice("fidelity", ("reduced", "dq"), fid_default)
    if kind == "drive_transient" and fidelity != "dq":
        raise InputError("drive.fidelity", fidelity, "a drive transient runs the dq motor ('dq')")
    if kind == "closed_loop" and fidelity != "reduced":
        raise InputError("drive.fidelity", fidelity,
                         "a closed loop over hours runs the reduced drive ('reduced'); use a drive_transient for the dq motor")
    if kind == "plant_tracking" and (fidelity != "reduced" or model != "python"):
        raise InputError("drive.fidelity" if fidelity != "reduced" else "drive.model", fidelity if fidelity != "reduced"
                         else model, "a plant tracker reads the drive's efficiency from the reduced Python drive")
    if kind == "drive_transient" and model != "python":
        raise InputError("drive.model", model, "a drive transient runs the Python drive ('python')")
    control = t.choice("control", ("vf", "foc"), "vf")
    motor = t.get("motor", "str", None)
    nameplate = _nameplate(t.sub("nameplate", None))
    if kind == "drive_transient" and (motor is None) == (nameplate is None):
        raise InputError("drive", "motor" if motor else "neither", "give exactly one of drive.motor / drive.nameplate")
    if motor is not None:
        from milltwin.drive_models.motor import MOTORS
        if motor not in MOTORS:
            raise InputError("drive.motor", motor, f"must be one of {sorted(MOTORS)}")
    gr = t.get("gear_ratio", "float", None, check=lambda v: 0 < v <= 1000, allowed="must be in (0, 1000]")
    ge = t.get("gear_efficiency", "float", 0.98, check=lambda v: 0 < v <= 1, allowed="must be in (0, 1]")
    gi = t.get("gear_inertia_kg_m2", "float", 0.0, check=lambda v: 0 <= v <= 1e9, allowed="must be in [0, 1e9] kg m^2")
    ramp = t.get("ramp_rate_Hz_s", "float", 2.0, check=lambda v: 0 < v <= 1000, allowed="must be in (0, 1000] Hz/s")
    mi = _mill_inertia(t.sub("mill_inertia", {}))
    pr = t.get("process_ramp_rad_s2", "float", None, check=lambda v: 0 < v <= 100, allowed="must be in (0, 100] rad/s^2")
    tau = t.get("drive_time_constant_s", "float", 1.0, check=lambda v: 0 < v <= 3600, allowed="must be in (0, 3600] s")
    fmu = t.get("fmu", "str", None)
    if fmu is not None:
        fmu = resolve(fmu)
        if not fmu.is_file():
            raise InputError("drive.fmu", str(fmu), "file not found (leave it out to export the drive FMU)")
        import zipfile

        try:
            with zipfile.ZipFile(fmu) as z:
                ok = "modelDescription.xml" in z.namelist() and z.testzip() is None
        except (zipfile.BadZipFile, OSError, EOFError, ValueError):
            ok = False
        if not ok:
            raise InputError("drive.fmu", str(fmu), "is not an FMU (a zip with modelDescription.xml); "
                             "leave it out to export the drive FMU")
    fsub = t.get("fmu_substep_s", "float", 0.05, check=lambda v: 0 < v <= 0.2,
                 allowed="must be in (0, 0.2] s (RK4 of the reduced drive: fastest time constant 0.1 s)")
    t.finish()
    if kind in ("closed_loop", "plant_tracking") and model == "python" and motor is None and nameplate is None:
        raise InputError("drive", "neither", "give drive.motor or drive.nameplate")
    return DriveSpec(model, fidelity, control, motor, nameplate, gr, ge, gi, ramp, mi, pr, tau, fmu, fsub)


def _nameplate(t: _T | None) -> dict | None:
    """A motor nameplate table (:func:`drive_models.motor.read_nameplate`; errors name
    ``drive.nameplate.<field>``)."""
    if t is None:
        return None
    from milltwin.drive_models.motor import read_nameplate

    return read_nameplate(t)


_MILL_INERTIA_KEYS = {"shell_thickness_m": (0.0, 1.0), "ends_mass_kg": (0.0, 1e7), "ends_radius_of_gyration_m": (0.0, 20.0),
                      "liner_wearable_fraction": (0.0, 1.0), "shell_density_kg_m3": (500.0, 2e4),
                      "liner_density_kg_m3": (500.0, 2e4), "length_m": (0.0, 100.0), "liner_thickness_m": (0.0, 1.0)}


def _mill_inertia(t: _T) -> dict:
    """``drive.mill_inertia``: geometry of the shell and ends (drive_models.drivetrain.MillGeometry fields)."""
    out = {}
    for k, (lo, hi) in _MILL_INERTIA_KEYS.items():
        if t.has(k):
            out[k] = t.get(k, "float", check=lambda v, lo=lo, hi=hi: lo <= v <= hi, allowed=f"must be in [{lo:g}, {hi:g}]")
    t.finish()
    return out


def _controller(t: _T) -> ControllerSpec:
    typ = t.choice("type", ("nmpc", "fixed_speed", "power_pi"), "nmpc")
    est = t.choice("estimator", ("ekf", "none"), "ekf")
    n = t.get("prediction_horizon_steps", "int", 20, check=lambda v: 2 <= v <= 500, allowed="must be in [2, 500]")
    psp = t.get("power_setpoint_W", "float", None, check=lambda v: 0 < v <= 1e9, allowed="must be in (0, 1e9] W")
    gain = t.get("pi_gain_rad_s_per_W", "float", None, check=lambda v: 0 < v <= 1, allowed="must be in (0, 1] rad/s per W")
    ti = t.get("pi_integral_time_s", "float", None, check=lambda v: 0 < v <= 1e5, allowed="must be in (0, 1e5] s")
    solver = t.choice("solver", ("ipopt", "sqp"), "ipopt")
    mt = t.get("max_time_s", "float", 1.0, check=lambda v: 0 < v <= 3600, allowed="must be in (0, 3600] s")
    pb = t.get("power_bias_rate_std_W", "float", 0.0, check=lambda v: 0 <= v <= 1e5,
               allowed="must be in [0, 1e5] W per sqrt(s) (0: no power-bias state in the EKF)")
    rti = t.get("real_time_iteration", "bool", False)
    if rti and solver != "sqp":
        raise InputError("controller.real_time_iteration", True, "needs controller.solver = \"sqp\"")
    econ = {}
    for key in ("ore_value_per_t", "move_penalty_per_pct2", "holdup_penalty_per_h"):
        if t.has(key):
            econ[key] = t.get(key, "float", check=lambda v: 0 <= v <= 1e9, allowed="must be in [0, 1e9]")
    if t.has("filling_band") and t.has("holdup_band_kg"):
        raise InputError("controller.filling_band", t.data["filling_band"], "give the soft band once: filling_band "
                                                                            "or holdup_band_kg")
    if t.has("filling_band"):
        v = t.get("filling_band", "list")
        if not (len(v) == 2 and all(isinstance(x, (int, float)) and not isinstance(x, bool) for x in v)
                and 0 <= v[0] < v[1] <= 1):
            raise InputError("controller.filling_band", v, "must be [low, high] with 0 <= low < high <= 1")
        econ["filling_band"] = (float(v[0]), float(v[1]))
    if t.has("holdup_band_kg"):
        v = t.get("holdup_band_kg", "list")
        if not (len(v) == 2 and all(isinstance(x, (int, float)) and not isinstance(x, bool) for x in v)
                and 0 <= v[0] < v[1] <= 1e8):
            raise InputError("controller.holdup_band_kg", v, "must be [low, high] with 0 <= low < high <= 1e8 kg")
        econ["holdup_band_kg"] = (float(v[0]), float(v[1]))
    t.finish()
    if typ == "power_pi" and psp is None:
        raise InputError("controller.power_setpoint_W", None, "is required for the power PI baseline")
    return ControllerSpec(typ, est, n, psp, gain, ti, solver, mt, econ, pb, rti)


def _disturbances(t: _T, duration_s) -> dict:
    out = {}
    for key, hi in (("power_noise_std_W", 1e8), ("weight_noise_std_kg", 1e7), ("speed_noise_std_rad_s", 1.0),
                    ("feed_noise_std_t_h", 1e4)):
        if t.has(key):
            out[key] = t.get(key, "float", check=lambda v, hi=hi: 0 <= v <= hi, allowed=f"must be in [0, {hi:g}]")
    out["seed"] = t.get("seed", "int", 0, check=lambda v: v >= 0, allowed="must be an integer >= 0")
    for key in ("hardness_steps", "feed_steps"):
        if not t.has(key):
            continue
        rows = t.get(key, "list")
        steps = []
        for i, row in enumerate(rows):
            if not (isinstance(row, list) and len(row) == 2 and all(isinstance(x, (int, float)) for x in row)):
                raise InputError(f"disturbances.{key}[{i}]", row, "must be [time_h, value]")
            th, v = float(row[0]), float(row[1])
            if not 0 <= th * 3600.0 <= duration_s:
                raise InputError(f"disturbances.{key}[{i}]", row, f"time must lie in [0, {duration_s / 3600.0:g}] h")
            if not math.isfinite(th) or not v >= 0 or (key == "hardness_steps" and not 0.01 <= v <= 100) or v > 1e5:
                raise InputError(f"disturbances.{key}[{i}]", row,
                                 "value must be a hardness in [0.01, 100] or a feed in [0, 1e5] t/h")
            steps.append((th * 3600.0, v))
        out[key] = sorted(steps)
    t.finish()
    return out


def _transient(t: _T, duration_s) -> TransientSpec:
    rows = t.get("setpoints", "list", allowed="a list of {time_s, speed_rpm | fraction_critical}")
    if not rows:
        raise InputError("transient.setpoints", rows, "needs at least one setpoint")
    start = t.choice("start", ("equilibrium", "standstill"), "equilibrium")
    J = t.get("filling_fraction", "float", None, check=_fraction_open, allowed="must be in (0, 1)")
    conv = t.choice("converter", ("averaged", "switching"), "averaged")
    t.finish()
    pts = []
    for i, row in enumerate(rows):
        r = _T(row, f"transient.setpoints[{i}]")
        ts = r.get("time_s", "float", check=lambda v: 0 <= v < duration_s, allowed=f"must be in [0, {duration_s:g}) s")
        if r.has("speed_rpm") == r.has("fraction_critical"):
            raise InputError(r.path, sorted(r.data), "give exactly one of speed_rpm / fraction_critical")
        if r.has("speed_rpm"):
            w = r.get("speed_rpm", "float", check=lambda v: 0 <= v <= 100, allowed="must be in [0, 100] rpm") * 2 * math.pi / 60
            pts.append(TransientSetpoint(ts, speed_rad_s=w))
        else:
            f = r.get("fraction_critical", "float", check=lambda v: 0 <= v < 1, allowed="must be in [0, 1)")
            pts.append(TransientSetpoint(ts, fraction_critical=f))
        r.finish()
    if any(b.time_s <= a.time_s for a, b in zip(pts, pts[1:])):
        raise InputError("transient.setpoints", [p.time_s for p in pts], "times must be strictly increasing")
    return TransientSpec(tuple(pts), start, J, conv)
