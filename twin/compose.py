"""The composer: which models a scenario kind needs (the fidelity table below), and nothing else.

| scenario | horizon | models it needs | skipped |
|---|---|---|---|
| operator advisory | now | surrogates, steady-state optimiser | drive dynamics, DEM |
| closed-loop speed control | hours | NMPC, reduced drive, charge dynamics, surrogates | dq motor, DEM |
| drive transient (start-up, ramps) | seconds | VFD, dq motor, drive train | liner wear, DEM |
| maintenance planning | months | surrogates, liner life, calibration | drive, NMPC inner loop |
| plant tracking | the export's span | historian cleaning, EKF, surrogates, steady-state optimiser, liner state | NMPC, dq motor, DEM |

:data:`FIDELITY` is this table; :func:`compose` returns the models of a scenario with the controller
named as chosen (a closed loop with a baseline controller builds that baseline in the NMPC's place).
The runner (:mod:`twin.runner`) builds exactly the models listed (each kind's code path imports and
constructs only those) and ``summary.json`` records them under ``"models"``.
"""
from __future__ import annotations

from dataclasses import dataclass

FIDELITY = {
    "operator_advisory": {"horizon": "now", "built": ("surrogates", "steady-state optimiser"),
                          "skipped": ("drive dynamics", "DEM")},
    "closed_loop": {"horizon": "hours", "built": ("NMPC", "reduced drive", "charge dynamics", "surrogates"),
                    "skipped": ("dq motor", "DEM")},
    "drive_transient": {"horizon": "seconds", "built": ("VFD", "dq motor", "drive train"),
                        "skipped": ("liner wear", "DEM")},
    "maintenance_planning": {"horizon": "months", "built": ("surrogates", "liner life", "calibration"),
                             "skipped": ("drive", "NMPC inner loop")},
    "plant_tracking": {"horizon": "the export's span", "built": ("historian cleaning", "EKF", "surrogates",
                                                                  "steady-state optimiser", "liner state"),
                       "skipped": ("NMPC", "dq motor", "DEM")},
}

CONTROLLER_MODEL = {"nmpc": "NMPC", "fixed_speed": "fixed-speed baseline", "power_pi": "power PI baseline"}


@dataclass(frozen=True)
class Composition:
    kind: str
    built: tuple
    skipped: tuple
    horizon: str
    details: dict

    def as_dict(self) -> dict:
        return {"built": list(self.built), "skipped": list(self.skipped), "horizon": self.horizon,
                "details": self.details}


def compose(scenario) -> Composition:
    """The models of ``scenario`` (see the module docstring)."""
    f = FIDELITY[scenario.kind]
    built = list(f["built"])
    details = {}
    if scenario.kind == "closed_loop":
        built[0] = CONTROLLER_MODEL[scenario.controller.type]
        details["controller"] = scenario.controller.type
        details["estimator"] = scenario.controller.estimator
        details["drive"] = "drive FMU (fmpy), reduced" if scenario.drive.model == "fmu" else "Python reduced drive"
    if scenario.kind == "drive_transient":
        details["control"] = scenario.drive.control
        details["converter"] = scenario.transient.converter
    if scenario.kind == "maintenance_planning":
        details["calibration"] = ("fit to " + scenario.liner.measurements_csv.name if scenario.liner.measurements_csv
                                  else "prior scale factor (no measurements)")
        details["operating_history"] = scenario.operating_history.source
    if scenario.kind == "plant_tracking":
        details["historian"] = scenario.historian.path.name
        details["liner_readings"] = (scenario.liner.measurements_csv.name if scenario.liner.measurements_csv
                                     else "none (the wear surrogate alone)")
    return Composition(scenario.kind, tuple(built), tuple(f["skipped"]), f["horizon"], details)
