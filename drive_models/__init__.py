"""milltwin.drive_models — VFD, induction motor, drive train and mill load (one dynamics convention).

Every component is ``f(t, x, u, params) -> dx`` with named states, inputs and outputs in SI units
(:class:`~drive_models.system.IOSystem`), usable with scipy (:func:`~drive_models.system.simulate`), a
fixed-step loop, CasADi (:meth:`~drive_models.system.IOSystem.to_casadi`) and python-control.

* :mod:`.motor` — 5th-order dq induction motor, equivalent circuit, nameplate fit, named motors.
* :mod:`.vfd` — V/f and rotor-flux-oriented control, averaged and switching converters.
* :mod:`.drivetrain` — mill inertia from geometry and liner wear, gearbox, load from a power callable
  (Morrell fallback).
* :mod:`.drive` — assembled drives (``vf_drive``, ``foc_drive``, ``seed003_vf_drive``) and ``equilibrium``.
* :mod:`.fmu` — FMI 2.0 co-simulation export and simulation (fmpy); :mod:`.native_fmu` the native FMU
  (the drive's equations as CasADi-generated C behind ``native/fmi2_drive.c``), the default; the pythonfmu
  FMU (a Python slave) on request.
"""
from .drive import equilibrium, foc_drive, seed003_vf_drive, vf_drive
from .motor import InductionMotorParams, Nameplate, fit_nameplate, motor
from .system import IOSystem, SimResult, simulate, simulate_fixed_step

__all__ = ["IOSystem", "SimResult", "simulate", "simulate_fixed_step", "InductionMotorParams", "Nameplate",
           "fit_nameplate", "motor", "vf_drive", "foc_drive", "seed003_vf_drive", "equilibrium"]
