"""milltwin: a digital twin and control toolkit for tumbling grinding mills.

The installed distribution is one package, ``milltwin``, with the subpackages

* ``milltwin.millbase`` — errors, constants, the TOML reader, the mill, charge and economic models, the
  table schema (no numba);
* ``milltwin.dem`` — the DEM engine, cases, liners, wear, campaigns, sweeps, surrogate tables;
* ``milltwin.drive_models`` — VFD, induction motor, drive train, FMU export;
* ``milltwin.mpc`` — the plant from a table, NMPC, EKF, baselines, closed loop;
* ``milltwin.twin`` — scenarios, advisory, liner life, plant tracking, reports, the ``milltwin`` CLI.

In the source repository these are its top-level folders (``dem/``, ``mpc/``, ...): ``pip install`` maps
them under ``milltwin`` (``[tool.setuptools] package-dir`` in ``pyproject.toml``), so that the installed
names never clash with other distributions' ``dem`` or ``mpc``. Run from a checkout without installing,
this package's search path also covers the repository root, so the same imports work there.
"""
import os as _os

_here = _os.path.dirname(_os.path.abspath(__file__))
if not _os.path.isdir(_os.path.join(_here, "millbase")):
    # a source checkout: the subpackages are the repository's top-level folders beside this one
    __path__.append(_os.path.dirname(_here))
