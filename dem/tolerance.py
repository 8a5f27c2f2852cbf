"""Run time against error: pick the fastest numerical settings for a requested tolerance.

The table behind the choice is measured, not modelled: ``benchmarks/dem_tolerance.py`` runs a reference
case (``lab_ball_mill_305_phi20`` with a seeded random packing and the reference settings) and, one
parameter at a time, the cheaper settings below, and writes for each the CPU time and the relative error
against the reference in net power, total wear rate and the toe and shoulder angles (an angle's error is
its change divided by the reference charge's angular extent, shoulder - toe). The table is stored next to
this module (``tolerance_table.json``).

Parameters (``SETTINGS``):
  time_step_factor     the time step at f x the reference's fraction of the stability limit (the
                       reference ran at dt = 0.084 of 2 / omega_max), so that it carries over to cases
                       whose own step sits elsewhere below their limit (never below the case's own step)
  skin_factor          neighbour skin = f x the smallest diameter (an exact setting: speed only)
  slice_length_factor  slice length x f with the particle counts x f (random packings only; >= 2.5 d_max)
  measure_revolutions  measured revolutions
  coarse_grain_ratio   seed 004's coarse graining (:mod:`dem.coarse_grain`; random packings only)
  stiffness_factor     Young's moduli (Hertz) or kn (linear) x f; an explicit time step follows the
                       contact frequency (x f^-0.4 for Hertz, x f^-0.5 for linear)

Choosing (``choose``): every combination of one measured value per parameter is scored by the product of
the measured speed-ups; its error in each quantity is bounded by the sum of the measured errors of its
parts (errors of independent settings add at most linearly; the bound is what is checked, not the
combination itself). The fastest combination whose bounds are all within the tolerance wins. Tolerances
below the smallest or above the largest tier the table was measured for are refused (InputError): there
is no data to say what they cost.
"""
from __future__ import annotations

import itertools
import json
import math
from dataclasses import dataclass, replace
from pathlib import Path

from milltwin.millbase.errors import InputError

from .case import MillCase

TABLE_PATH = Path(__file__).with_name("tolerance_table.json")
QUANTITIES = ("power", "wear", "toe", "shoulder")
SETTINGS = ("time_step_factor", "skin_factor", "slice_length_factor", "measure_revolutions",
            "coarse_grain_ratio", "stiffness_factor")


@dataclass(frozen=True)
class Choice:
    tolerance: float
    settings: dict            # parameter -> value (only the ones changed)
    speedup: float            # product of the measured speed-ups
    error_bound: dict         # quantity -> bound on the relative error

    def describe(self) -> str:
        s = ", ".join(f"{k} = {v:g}" for k, v in self.settings.items()) or "the case's own settings"
        e = ", ".join(f"{q} {100 * v:.1f} %" for q, v in self.error_bound.items())
        return f"tolerance {self.tolerance:g}: {s}; measured speed-up {self.speedup:.2f} x; error bounds {e}"


def load_table(path=TABLE_PATH) -> dict:
    p = Path(path)
    if not p.exists():
        raise InputError("--tolerance", str(p), "needs the measured table: run benchmarks/dem_tolerance.py")
    return json.loads(p.read_text())


def applicable(case: MillCase, parameter: str, value=None) -> bool:
    """Whether a setting can be applied to this case: slice length and coarse grain need a random packing
    and a slice that still holds 2.5 of the largest (coarse) diameters."""
    if parameter in ("slice_length_factor", "coarse_grain_ratio"):
        if case.initial_positions is not None:
            return False
        dmax = max(c.diameter_max_m for c in case.charge)
        if value is not None and parameter == "slice_length_factor":
            return case.slice_length_m * value >= 2.5 * dmax
        if value is not None:
            return case.slice_length_m >= 2.5 * dmax * value
    return True


def choose(tolerance: float, case: MillCase | None = None, table: dict | None = None) -> Choice:
    """Fastest measured settings whose error bounds in power, wear, toe and shoulder are <= tolerance."""
    table = table or load_table()
    tiers = table["tiers"]
    if not isinstance(tolerance, (int, float)) or not math.isfinite(tolerance):
        raise InputError("--tolerance", tolerance, "must be a number")
    if not min(tiers) - 1e-12 <= tolerance <= max(tiers) + 1e-12:
        raise InputError("--tolerance", tolerance,
                         f"must be within the measured range [{min(tiers):g}, {max(tiers):g}] "
                         "(relative error; no data outside it)")
    options = {}
    for row in table["rows"]:
        p = row["parameter"]
        if case is not None and not applicable(case, p, row["value"]):
            continue
        options.setdefault(p, []).append(row)
    names = sorted(options)
    cands = []
    for combo in itertools.product(*[[None] + options[p] for p in names]):
        rows = [r for r in combo if r is not None]
        err = {q: sum(r["errors"][q] for r in rows) for q in QUANTITIES}
        if any(v > tolerance for v in err.values()):
            continue
        cands.append((math.prod(r["speedup"] for r in rows), len(rows), rows, err))
    cands.sort(key=lambda c: (-c[0], c[1]))
    for speed, _, rows, err in cands:
        choice = Choice(float(tolerance), {r["parameter"]: r["value"] for r in rows}, speed, err)
        if case is None or not rows:
            return choice
        try:                                  # e.g. a step the case's own stability limit refuses
            apply(case, choice.settings, table)
        except InputError:
            continue
        return choice
    return Choice(float(tolerance), {}, 1.0, {q: 0.0 for q in QUANTITIES})


def apply(case: MillCase, settings: dict, table: dict | None = None) -> MillCase:
    """The case with the given settings (see ``SETTINGS``); unknown names are refused. ``table`` gives
    the reference's step as a fraction of its stability limit (for ``time_step_factor``)."""
    from .coarse_grain import coarse_grain
    from .simulation import choose_time_step

    for k in settings:
        if k not in SETTINGS:
            raise InputError("tolerance setting", k, f"must be one of {', '.join(SETTINGS)}")
    num = case.numerics
    s = dict(settings)
    f_k = float(s.get("stiffness_factor", 1.0))
    if f_k != 1.0:
        if case.contact_law == "hertz_mindlin":
            mats = {k: replace(m, youngs_modulus_Pa=m.youngs_modulus_Pa * f_k) for k, m in case.materials.items()}
            case = replace(case, materials=mats)
            dt_scale = f_k ** -0.4
        else:
            case = replace(case, normal_stiffness_N_m=case.normal_stiffness_N_m * f_k)
            dt_scale = f_k ** -0.5
        if num.time_step_s is not None:
            num = replace(num, time_step_s=num.time_step_s * dt_scale)
    f_l = float(s.get("slice_length_factor", 1.0))
    if f_l != 1.0:
        if case.initial_positions is not None:
            raise InputError("slice_length_factor", f_l, "needs a random packing (the case has a start file)")
        length = case.slice_length_m * f_l
        dmax = max(c.diameter_max_m for c in case.charge)
        if length < 2.5 * dmax:
            raise InputError("slice_length_factor", f_l, f"gives {length:.3g} m, shorter than 2.5 x {dmax} m")
        charge = [replace(c, count=max(1, int(round(c.count * f_l)))) for c in case.charge]
        case = replace(case, slice_length_m=length, charge=charge)
    if "measure_revolutions" in s:
        num = replace(num, measure_revolutions=float(s["measure_revolutions"]))
    if "skin_factor" in s:
        dmin = min(c.diameter_min_m for c in case.charge)
        num = replace(num, neighbour_skin_m=float(s["skin_factor"]) * dmin)
    case = replace(case, numerics=num)
    l = float(s.get("coarse_grain_ratio", 1.0))
    if l != 1.0:
        # tolerance_table.json was measured with seed 004's kept stiffness: the same rule here, until the
        # table is re-measured on the scaled default of dem.coarse_grain
        case = coarse_grain(case, l, stiffness="kept")
    f_t = float(s.get("time_step_factor", 1.0))
    if f_t != 1.0:
        ts = choose_time_step(case)
        ratio = (table or load_table()).get("reference", {}).get("dt_over_limit") if table is not False else None
        # never a smaller step than the case's own (a case already nearer its limit keeps its step)
        dt = max(ts.dt_s, f_t * ratio * ts.stability_limit_s) if ratio else f_t * ts.dt_s
        case = replace(case, numerics=replace(case.numerics, time_step_s=dt))
        choose_time_step(case)               # refuses a step above the stability limit
    return case


def for_tolerance(case: MillCase, tolerance: float) -> tuple[MillCase, Choice]:
    """The fastest measured settings for ``tolerance`` applied to ``case``; spectra are not recorded."""
    c = choose(tolerance, case)
    out = apply(case, c.settings)
    return replace(out, spectra=replace(out.spectra, record=False)), c
