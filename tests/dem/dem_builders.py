"""Shared builders for DEM tests: small cases from a dict, custom liner polygons, one-contact setups."""
from __future__ import annotations

import copy
from dataclasses import replace

import numpy as np
import pytest

from milltwin.dem.case import MillCase
from milltwin.dem.liner import LinerProfile
from milltwin.dem.simulation import Simulation, TimeStep, choose_time_step

BASE = {
    "name": "test",
    "mill": {"inside_diameter_m": 0.2, "slice_length_m": 0.06, "full_length_m": 0.06},
    "speed": {"fraction_critical": 0.6},
    "liner": {"material": "steel", "shell_segments": 120,
              "lifters": {"count": 6, "height_m": 0.015, "base_width_m": 0.012, "top_width_m": 0.012}},
    "charge": [{"name": "b", "kind": "ball", "material": "steel", "diameter_m": 0.012, "filling_fraction": 0.3}],
    "materials": {"steel": {"density_kg_m3": 7800.0, "youngs_modulus_Pa": 1e8, "poisson_ratio": 0.28}},
    "contact": {"law": "hertz_mindlin",
                "pair": [{"materials": ["steel", "steel"], "restitution": 0.5, "sliding_friction": 0.3}]},
    "numerics": {"settle_s": 0.2, "spin_up_revolutions": 1.0, "measure_revolutions": 1.0},
}


def case_dict(**changes):
    """A deep copy of BASE with dotted-path changes, e.g. case_dict(**{"speed.fraction_critical": 0.4})."""
    d = copy.deepcopy(BASE)
    for path, value in changes.items():
        keys = path.split(".")
        t = d
        for k in keys[:-1]:
            t = t[int(k)] if isinstance(t, list) else t[k]
        if value is None:
            t.pop(keys[-1], None)
        else:
            t[keys[-1]] = value
    return d


def polygon_profile(nodes) -> LinerProfile:
    nodes = np.ascontiguousarray(nodes, np.float64)
    m = len(nodes)
    return LinerProfile(nodes, np.zeros(m, np.int8), np.full(m, -1, np.int32))


def one_body_case(law="hertz_mindlin", restitution=0.5, mu=0.0, mu_r=0.0, E=1e8, kn=1e5, profile=None,
                  diameter=0.01):
    """A case for single-contact checks: a 1 m wide square box (or ``profile``), no lifters."""
    d = case_dict(**{"mill.inside_diameter_m": 3.0, "mill.slice_length_m": 0.05, "mill.full_length_m": 0.05,
                     "liner.lifters": {"count": 0, "height_m": 0.0}, "liner.shell_segments": 24,
                     "materials.steel.youngs_modulus_Pa": E, "contact.law": law,
                     "contact.pair": [{"materials": ["steel", "steel"], "restitution": restitution,
                                       "sliding_friction": mu, "rolling_friction": mu_r}],
                     "charge": [{"name": "b", "kind": "ball", "material": "steel", "diameter_m": diameter,
                                 "count": 1}]})
    if law == "linear":
        d["contact"]["normal_stiffness_N_m"] = kn
    case = MillCase.from_dict(d)
    if profile is None:
        profile = polygon_profile([(-0.5, -0.5), (0.5, -0.5), (0.5, 0.5), (-0.5, 0.5)])
    return replace(case, profile=profile)


def make_sim(case, pos, vel, omg=None, dt=None, gravity=0.0, diameters=None):
    pos = np.atleast_2d(np.asarray(pos, float))
    n = len(pos)
    diam = np.full(n, case.charge[0].diameter_min_m) if diameters is None else np.asarray(diameters, float)
    ts = choose_time_step(case)
    if dt is not None:
        ts = TimeStep(dt, ts.stability_limit_s, ts.rayleigh_time_s, ts.fastest_contact_rad_s, ts.impact_speed_m_s, False)
    sim = Simulation(case, positions_m=pos, diameters_m=diam, classes=np.zeros(n, np.int32),
                     velocities_m_s=np.atleast_2d(np.asarray(vel, float)), time_step=ts, gravity_m_s2=gravity)
    if omg is not None:
        sim.omg[:] = np.atleast_2d(np.asarray(omg, float))
    return sim


