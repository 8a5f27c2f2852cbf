"""milltwin.dem — the DEM wear engine of a rotating mill slice.

Top level: ``MillCase.from_toml(path)`` reads and validates a case; ``simulate(case)`` runs it and
returns a ``DemResult``. Beneath: ``Simulation`` (reusable state and buffers), ``dem.liner`` (profiles),
``dem.contact`` (contact-law parameters and time step); the empirical reference models (Morrell,
Hogg–Fuerstenau) are :mod:`millbase.empirical`.

The names below load on first use (PEP 562): ``import dem`` or ``import dem.surrogate`` loads no numba
kernel; the engine's kernels (``dem._kernels``) load when ``Simulation`` or ``simulate`` is first reached.
"""
from __future__ import annotations

import importlib

_LAZY = {
    "MillCase": "milltwin.dem.case",
    "DemResult": "milltwin.dem.result",
    "Simulation": "milltwin.dem.simulation",
    "choose_time_step": "milltwin.dem.simulation",
    "simulate": "milltwin.dem.simulation",
    "InputError": "milltwin.millbase.errors",
    "SimulationError": "milltwin.millbase.errors",
}

__all__ = ["MillCase", "Simulation", "simulate", "choose_time_step", "DemResult", "InputError", "SimulationError"]


def __getattr__(name):
    module = _LAZY.get(name)
    if module is None:
        raise AttributeError(f"module 'milltwin.dem' has no attribute {name!r}")
    value = getattr(importlib.import_module(module), name)
    globals()[name] = value
    return value


def __dir__():
    return sorted(set(globals()) | set(_LAZY))
