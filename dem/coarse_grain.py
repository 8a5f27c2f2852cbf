"""Coarse-grained DEM cases (seed 004; Sakai & Koshizuka 2009).

A coarse-grain ratio l >= 1 replaces every group of about l^3 original particles by one particle of l
times the diameter, of the same material (same density, so the charge mass and the filling stay the
same). Following seed 004 (Sec. 2.2 and Sec. 3.1):

- contact laws: for the linear law the spring stiffness is multiplied by l by default (``stiffness=
  "scaled"``), kn_cg = l kn_o and kt_cg = l kt_o, the exact scaling of a linear contact at the same density
  (Feng & Owen 2014, Comput. Part. Mech. 1, 159-168: forces scale as l^2, lengths as l). It keeps the overlap
  a fraction of the radius, for an impact (delta / r = v sqrt(m* / k) / r, m* ~ l^3) and under the bed's
  weight (delta / r = F / (k r), F ~ l^2), and lets the collision time and a stable step grow as l.
  ``stiffness="kept"`` is seed 004's own recipe (Sec. 3.1, kt_cg = kt_o): the same k on l^3 the mass makes
  impact overlaps sqrt(l) and static ones l times larger against the radius (the seed 004 mill at l = 3
  with kn = 2.8e6 N/m stopped at half a radius). For Hertz–Mindlin the material moduli are kept (the
  stiffness then grows with sqrt(R* delta) ~ l, the same similarity). Restitution and friction are kept
  (seed 004 recalibrates them; a case can do that itself);
- wear: the shear-impact-energy model divides by l, W_cg = E_shear,cg / (4 l p) (seed 004 eq. 7), through
  ``wear.coarse_grain_ratio``; the ``shear_impact`` model is added to the recorded wear models;
- time step: an automatic step grows with the particles (as l with the scaled stiffness, l^1.5 with the
  kept one); an explicit time step is kept, as seed 004 did before its time-step study.

The slice must stay at least 2.5 of the largest coarse diameters long (the engine's minimum): a slice too
short for the ratio is refused rather than silently lengthened (which would change the charge per slice).
"""
from __future__ import annotations

import math
from dataclasses import replace

from milltwin.millbase.errors import InputError

from .case import MillCase

MIN_SLICE_DIAMETERS = 2.5
STIFFNESS_RULES = ("scaled", "kept")


def max_coarse_grain_ratio(case: MillCase) -> float:
    """Largest ratio l for which the case's slice still holds 2.5 of the largest coarse diameters."""
    dmax = max(c.diameter_max_m for c in case.charge)
    return case.slice_length_m / (MIN_SLICE_DIAMETERS * dmax)


def coarse_grain(case: MillCase, ratio: float, stiffness: str = "scaled") -> MillCase:
    """The case with coarse-grain ratio ``ratio`` (l >= 1): diameters x l, counts / l^3 (rounded, at least
    one per class), wear divided by l (seed 004 eq. 7).

    stiffness : "scaled" (default) multiplies a linear law's kn (and so kt) by l; "kept" keeps them (seed
                004's recipe). Moduli of the Hertz–Mindlin law are kept either way (module docstring).
    """
    if not (isinstance(ratio, (int, float)) and math.isfinite(ratio) and ratio >= 1.0):
        raise InputError("coarse_grain_ratio", ratio, "must be a number >= 1")
    if stiffness not in STIFFNESS_RULES:
        raise InputError("stiffness", stiffness, f"one of {STIFFNESS_RULES}")
    if case.initial_positions is not None:
        raise InputError("initial.positions_csv", case.case_path or "given",
                         "coarse graining needs a seeded random packing (a start file fixes the particles)")
    lmax = max_coarse_grain_ratio(case)
    if ratio > lmax * (1.0 + 1e-9):
        raise InputError("coarse_grain_ratio", ratio,
                         f"must be <= {lmax:.3g} for this slice ({case.slice_length_m} m must hold "
                         f"{MIN_SLICE_DIAMETERS} of the largest coarse diameters)")
    l = float(ratio)
    charge = [replace(c, name=c.name, diameter_min_m=c.diameter_min_m * l, diameter_max_m=c.diameter_max_m * l,
                      count=max(1, int(round(c.count / l ** 3)))) for c in case.charge]
    models = tuple(case.wear.models)
    if "shear_impact" not in models and case.wear.liner_hardness_HV:
        models = models + ("shear_impact",)
    wear = replace(case.wear, coarse_grain_ratio=l, models=models)
    kn = case.normal_stiffness_N_m
    if kn is not None and stiffness == "scaled":
        kn = kn * l                       # kt = ratio x kn follows
    return replace(case, name=f"{case.name}_cg{l:g}", charge=charge, wear=wear, normal_stiffness_N_m=kn)
