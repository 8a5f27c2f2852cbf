"""The surrogate table contract: every axis, output and mill fact a milltwin table carries, with its unit
and meaning.

The DEM sweep (``dem.sweep``) and the analytic tables (``mpc.tables``, the tests' fixtures) write tables
through :func:`dem.surrogate.mill_table`, which accepts only the names declared here and takes their units
from here; every reader (``twin.tables``, ``mpc.plant``, ``twin.profiles``, ...) names outputs by the
constants of this module and checks a table once with :func:`check_table`.

Axes (in grid order, :data:`STANDARD_AXES`): ``speed_fraction_critical`` s [-] = mill speed / critical
speed; ``filling_fraction`` J [-] = charge bed volume (voids included) / mill internal volume;
``liner_state`` w [-] = fraction of the wearable liner volume lost (0 new). A vertical stirred mill has
no critical speed: its table's first axis is ``speed_fraction_rated``, the agitator's speed over its
rated speed (meta ``rated_speed_rad_s``; :data:`VERTICAL_AXES`), and its wearable liner is the screw's.
Outputs are for the full mill length, SI.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

from .errors import InputError


@dataclass(frozen=True)
class Quantity:
    """A named table quantity: its unit (``"1"`` for a ratio) and what it is."""
    name: str
    unit: str
    meaning: str


def _declare(*items) -> dict:
    return {q.name: q for q in items}


# ------------------------------------------------------------------------------------------- axes
SPEED = "speed_fraction_critical"
SPEED_RATED = "speed_fraction_rated"
FILLING = "filling_fraction"
LINER_STATE = "liner_state"
STANDARD_AXES = (SPEED, FILLING, LINER_STATE)
"""The axes of a tumbling mill's table, in grid order."""
VERTICAL_AXES = (SPEED_RATED, FILLING, LINER_STATE)
"""The axes of a vertical stirred mill's table, in grid order."""
SPEED_REFERENCE = {SPEED: ("critical_speed_rad_s", "critical"), SPEED_RATED: ("rated_speed_rad_s", "rated")}
"""Speed axis -> (the mill fact it is a fraction of, the word an operator reads: "% of critical")."""

AXES = _declare(
    Quantity(SPEED, "1", "mill speed / critical speed sqrt(2 g / D)"),
    Quantity(SPEED_RATED, "1", "agitator (screw) speed / its rated speed rated_speed_rad_s (a vertical stirred mill)"),
    Quantity(FILLING, "1", "charge bed volume (voids included) / mill internal volume; the ball loading where the "
             "meta has ore_in_bed_voids_kg_m3 (millbase.charge)"),
    Quantity(LINER_STATE, "1", "fraction of the wearable liner volume lost (0: new liner)"),
    Quantity("ball_fraction", "1", "ball share of the charge bed volume"),
    Quantity("ore_density_kg_m3", "kg/m^3", "solid density of the ore"),
)

# ------------------------------------------------------------------------------------------- outputs
LINER_REGIONS = ("shell", "lifter_leading_face", "lifter_top", "lifter_trailing_face")
"""Regions of the liner profile, in the order of the engine's region codes (0..3)."""
LIFTER_FACE_REGIONS = ("lifter_leading_face", "lifter_trailing_face")

PAIR_TYPES = ("ball_ball", "ball_rock", "rock_rock", "ball_liner", "rock_liner", "ball_mesh", "rock_mesh")
"""Collision pair types of the energy spectra (the engine's order; ``dem._kernels`` indexes its spectra by
it): particle pairs, particles on the liner polyline, particles on mesh walls."""
MESH_PAIR_TYPES = ("ball_mesh", "rock_mesh")
"""The pair types only a case with mesh walls has (a mill table of a case without them leaves them out)."""
SPECTRUM_COMPONENTS = ("normal", "shear", "total")

NET_POWER = "net_power_W"
TORQUE = "torque_N_m"
WEAR_RATE = "wear_volume_rate_m3_s"
USEFUL_POWER = "useful_power_W"
TOE_ANGLE = "toe_angle_deg"
SHOULDER_ANGLE = "shoulder_angle_deg"


def region_wear(region: str) -> str:
    """Name of the wear-rate output of liner region ``region`` (one of :data:`LINER_REGIONS`)."""
    if region not in LINER_REGIONS:
        raise InputError("liner region", region, f"must be one of {', '.join(LINER_REGIONS)}")
    return f"wear_{region}_m3_s"


def collision_power(pair: str, component: str) -> str:
    """Name of the collision-power output of pair type ``pair`` and spectrum component ``component``."""
    if pair not in PAIR_TYPES or component not in SPECTRUM_COMPONENTS:
        raise InputError("collision power", f"{pair}/{component}",
                         f"pair in {', '.join(PAIR_TYPES)}, component in {', '.join(SPECTRUM_COMPONENTS)}")
    return f"collision_power_{pair}_{component}_W"


REGION_WEAR = {r: region_wear(r) for r in LINER_REGIONS}
"""Liner region -> its wear-rate output name."""
WEAR_OUTPUTS = (WEAR_RATE, *REGION_WEAR.values())
"""Every wear-rate output (whole liner and per region) [m^3/s]."""

OUTPUTS = _declare(
    Quantity(NET_POWER, "W", "net (charge) power of the full mill length, mean over the measured window"),
    Quantity(TORQUE, "N m", "torque the drum needs to turn the charge, full mill length"),
    Quantity(WEAR_RATE, "m^3/s", "worn liner volume per second, whole liner of the full mill length"),
    Quantity(USEFUL_POWER, "W", "collision power above the nominal breakage energy (seed 003 eqs. 5-6)"),
    Quantity(TOE_ANGLE, "deg", "charge toe angle from the downward vertical, positive with the rotation"),
    Quantity(SHOULDER_ANGLE, "deg", "charge shoulder angle from the downward vertical, positive with the rotation"),
    *(Quantity(region_wear(r), "m^3/s", f"worn liner volume per second on the {r.replace('_', ' ')} region")
      for r in LINER_REGIONS),
    *(Quantity(collision_power(p, c), "W", f"{c} collision power of {p.replace('_', '-')} contacts")
      for p in PAIR_TYPES for c in SPECTRUM_COMPONENTS),
)

# ------------------------------------------------------------------------------------------- mill facts
META = _declare(
    Quantity("case_name", "", "name of the DEM case the table describes"),
    Quantity("case_hash", "", "hash of that case (dem.MillCase.hash)"),
    Quantity("source", "", "how an analytic table was made (absent on DEM tables)"),
    Quantity("inside_diameter_m", "m", "mill inside diameter over the new liner"),
    Quantity("full_length_m", "m", "effective grinding length of the mill"),
    Quantity("shell_length_m", "m", "shell length between the end walls"),
    Quantity("dem_slice_length_m", "m", "axial length of the simulated slice"),
    Quantity("critical_speed_rad_s", "rad/s", "critical speed sqrt(2 g / D)"),
    Quantity("rated_speed_rad_s", "rad/s", "rated agitator speed of a vertical stirred mill (its speed axis' 1)"),
    Quantity("mill_type", "", "tumbling or vertical (dem.MillCase.mill_type; absent: tumbling)"),
    Quantity("mill_internal_volume_m3", "m^3", "pi D^2 / 4 x full length"),
    Quantity("charge_density_kg_m3", "kg/m^3", "bulk density of the ball and rock charge (voids included)"),
    Quantity("bulk_porosity", "1", "void fraction of the charge bed"),
    Quantity("ore_in_bed_voids_kg_m3", "kg/m^3", "ore mass per m^3 of ball bed that the DEM's balls carried (the ore "
             "sits in the bed's voids; the filling axis is then the ball loading: millbase.charge)"),
    Quantity("charge_class_shares", "1", "bed volume share of each charge class"),
    Quantity("liner_density_kg_m3", "kg/m^3", "density of the liner steel"),
    Quantity("backing_radius_m", "m", "radius behind which the liner cannot wear"),
    Quantity("liner_mass_new_kg", "kg", "mass of the new liner"),
    Quantity("liner_wearable_mass_kg", "kg", "liner mass that wears away between new (w = 0) and w = 1"),
    Quantity("liner_wearable_fraction", "1", "wearable liner mass / new liner mass"),
    Quantity("mill_empty_mass_kg", "kg", "shell, ends, trunnions and ring gear (no liner, no charge)"),
    Quantity("lifter_count", "1", "number of lifters"),
    Quantity("lifter_height_new_m", "m", "height of a new lifter"),
    Quantity("wear_model", "", "the engine's primary wear model"),
    Quantity("archard_k_m3_per_J", "m^3/J", "Archard wear factor of the case"),
    Quantity("analytic_params", "", "parameters of an analytic table"),
)

REQUIRED_META = ("inside_diameter_m", "full_length_m", "critical_speed_rad_s", "liner_wearable_mass_kg",
                 "liner_density_kg_m3", "liner_mass_new_kg")
"""Mill facts every tumbling mill's table must carry (positive, finite), read by the twin and the
controller; a vertical mill's carries ``rated_speed_rad_s`` in place of the critical speed."""


def speed_axis(axes) -> str:
    """The speed axis among ``axes`` (names): :data:`SPEED` or :data:`SPEED_RATED`."""
    found = [a for a in axes if a in SPEED_REFERENCE]
    if len(found) != 1:
        raise InputError("table axes", list(axes), f"need exactly one speed axis of {list(SPEED_REFERENCE)}")
    return found[0]


def required_meta(axes) -> tuple:
    """The mill facts a table with these axes must carry (:data:`REQUIRED_META`, its speed reference)."""
    ref = SPEED_REFERENCE[speed_axis(axes)][0]
    return tuple(ref if k == "critical_speed_rad_s" else k for k in REQUIRED_META)


def unit(name: str) -> str:
    """Unit of a declared axis, output or mill fact; an undeclared name raises :class:`InputError`."""
    for group in (AXES, OUTPUTS, META):
        if name in group:
            return group[name].unit
    raise InputError("table name", name, "is not declared in millbase.table_schema")


def table_units(axes, outputs) -> dict:
    """The units record of a table with these axes and outputs (every name must be declared)."""
    return {**{k: unit(k) for k in outputs}, **{k: unit(k) for k in axes}}


def check_names(axes, outputs, meta) -> None:
    """Refuse axis, output or mill-fact names this schema does not declare (a writer's mistake)."""
    for kind, names, group in (("axes", axes, AXES), ("outputs", outputs, OUTPUTS), ("meta", meta, META)):
        bad = [n for n in names if n not in group]
        if bad:
            raise InputError(f"table {kind}", bad, "are not declared in millbase.table_schema")


def check_table(table, outputs=(NET_POWER, WEAR_RATE), field: str = "table", label: str = "table"):
    """Refuse a table that lacks the standard axes, the ``outputs`` a reader needs, or the mill facts.

    ``table`` is anything with ``axes`` (name -> nodes), ``outputs`` (names) and ``meta`` (mill facts);
    errors name ``field`` and ``label`` (the scenario field and the file).
    """
    missing = [o for o in outputs if o not in table.outputs]
    if missing:
        raise InputError(field, label, f"lacks outputs {missing} (has {list(table.outputs)})")
    if tuple(table.axes) not in (STANDARD_AXES, VERTICAL_AXES):
        raise InputError(field, label, f"has axes {list(table.axes)}; milltwin needs {list(STANDARD_AXES)} (a "
                         f"vertical stirred mill: {list(VERTICAL_AXES)})")
    need = required_meta(table.axes)
    miss = [k for k in need if k not in table.meta]
    if miss:
        raise InputError(field, label, f"lacks mill facts {miss} in its meta")
    for k in need:
        v = table.meta[k]
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) or v <= 0:
            raise InputError(field, label, f"has meta {k} = {v!r}; it must be a positive number")
    return table
