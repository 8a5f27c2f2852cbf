"""The surrogate table of a vertical stirred mill: DEM points over agitator speed x media filling x the
screw liner's worn state (seed 001's Vertimill).

A tumbling mill's table comes from :mod:`dem.sweep` (speed as a fraction of critical, the liner as a 2D
profile worn by :mod:`dem.campaign`). A vertical mill has no critical speed and its wearing liner is the
screw, a closed mesh worn by :mod:`dem.mesh_campaign`: each point runs the campaign's worn flight of one
step at one speed and filling (``benchmarks/vertimill_grid.py`` makes them), and this module puts the
points on the table's grid:

* ``speed_fraction_rated`` = agitator speed / the case's ``[speed] rated_rpm``;
* ``filling_fraction`` = media bed volume / chamber volume, as the case's charge;
* ``liner_state`` w = the screw flight's worn volume fraction at the campaign step (the trim of parts
  thinner than the DEM resolves counted as worn, :func:`dem.remesh.level_set_worn_mesh`);

with the net power (and its standard error from the DEM's block statistics) and the flight's Archard wear
rate as outputs. The wearable liner is the whole flight (w = 1: the flight gone); the mill facts are the
chamber's (:class:`millbase.mill.MillDescription`, ``rated_speed_rad_s`` in place of a critical speed).
"""
from __future__ import annotations

import math

import numpy as np

from milltwin.millbase import table_schema as schema
from milltwin.millbase.errors import InputError
from milltwin.millbase.mill import MillDescription

from .case import MillCase

POINT_KEYS = ("rpm", "filling_fraction", "worn_fraction", "net_power_W", "net_power_se_W", "flight_wear_m3_s")
"""What each DEM point must give (``benchmarks/vertimill_grid.py``'s records)."""
STATE_DECIMALS = 6     # worn fractions equal to this many decimals are one campaign state


def vertical_mill_meta(case: MillCase, flight: str = "screw_flight") -> dict:
    """The mill facts of a vertical ``case`` as table meta: the chamber, the rated agitator speed and the
    screw flight ``flight`` as the wearable liner (its enclosed volume x its material's density)."""
    if case.mill_type != "vertical":
        raise InputError("case", case.name, "must be a vertical stirred mill (mill.type = \"vertical\")")
    if not case.rated_speed_rad_s:
        raise InputError("speed.rated_rpm", None, f"case {case.name}: a vertical mill's table needs the agitator's "
                         "rated speed (its speed axis is a fraction of it)")
    meshes = {m.name: m for m in case.meshes}
    if flight not in meshes:
        raise InputError("flight", flight, f"must name one of the case's meshes {sorted(meshes)}")
    fl = meshes[flight]
    rho = case.materials[fl.material].density_kg_m3
    mass = rho * fl.enclosed_volume_m3()
    mill = MillDescription(case.inside_diameter_m, case.full_length_m, math.nan, mass, mass, rho, case.name,
                           case.charge_bulk_density_kg_m3(), rated_speed_rad_s=case.rated_speed_rad_s)
    return {**mill.meta(), "case_hash": case.hash(), "wear_model": case.wear.models[0],
            **({"archard_k_m3_per_J": case.archard_k_m3_per_J} if case.archard_k_m3_per_J else {})}


def vertical_mill_table(case: MillCase, points: list, *, flight: str = "screw_flight", method: str = "pchip",
                        provenance: dict | None = None):
    """The table of ``points`` (dicts with :data:`POINT_KEYS`, one per speed x filling x campaign state,
    every combination present) for the vertical ``case`` (module docstring). ``method``: the table's
    interpolation ("pchip": no overshoot between the few DEM nodes of each axis)."""
    from .surrogate import mill_table

    meta = vertical_mill_meta(case, flight)
    if not points:
        raise InputError("points", 0, "need DEM points over speed x filling x liner state")
    for i, p in enumerate(points):
        miss = [k for k in POINT_KEYS if k not in p or not np.isfinite(float(p[k]))]
        if miss:
            raise InputError(f"points[{i}]", sorted(p), f"lacks finite {miss}")
    rated_rpm = case.rated_speed_rad_s * 60.0 / (2.0 * math.pi)
    key = lambda p: (round(float(p["rpm"]) / rated_rpm, 9), round(float(p["filling_fraction"]), 9),   # noqa: E731
                     round(float(p["worn_fraction"]), STATE_DECIMALS))
    by = {}
    for p in points:
        k = key(p)
        if k in by:
            raise InputError("points", {"rpm": p["rpm"], "filling_fraction": p["filling_fraction"],
                                        "worn_fraction": p["worn_fraction"]}, "must be given once each")
        by[k] = p
    # (the nodes: each rounded key's exact value, so that a point's own coordinates lie on the table)
    exact = [{}, {}, {}]
    for p in points:
        for a, v in enumerate((float(p["rpm"]) / rated_rpm, float(p["filling_fraction"]), float(p["worn_fraction"]))):
            exact[a].setdefault(key(p)[a], v)
    axes = {name: np.array([exact[a][k] for k in sorted(exact[a])], float)
            for a, name in enumerate(schema.VERTICAL_AXES)}
    nodes = [sorted(exact[a]) for a in range(3)]
    for name, x in axes.items():
        if len(x) < 2:
            raise InputError(f"axes.{name}", x.tolist(), "needs points at two values at least")
    shape = tuple(len(x) for x in axes.values())
    grid = [tuple(float(v) for v in g) for g in np.array(np.meshgrid(*nodes, indexing="ij")).reshape(3, -1).T]
    missing = [g for g in grid if g not in by]
    if missing:
        raise InputError("points", f"{len(missing)} of {len(grid)} grid nodes missing",
                         f"every speed x filling x state must have a DEM point; missing (s, J, w): {missing[:6]}")
    pts = [by[g] for g in grid]
    values = {schema.NET_POWER: np.array([p["net_power_W"] for p in pts], float).reshape(shape),
              schema.WEAR_RATE: np.array([p["flight_wear_m3_s"] for p in pts], float).reshape(shape)}
    errors = {schema.NET_POWER: np.array([p["net_power_se_W"] for p in pts], float).reshape(shape)}
    prov = {"kind": "vertical mill table (dem.vertical_table)", "case": case.name, "case_hash": case.hash(),
            "wearable_liner": f"the {flight} mesh", "rated_rpm": rated_rpm,
            "points": [{k: p[k] for k in p if isinstance(p[k], (int, float, str))} for p in pts],
            **(provenance or {})}
    return mill_table(axes, values, errors, meta, prov, method)
