"""FMI 2.0 co-simulation export of the mill drive and FMU simulation (fmpy).

* :func:`export_fmu` builds the native FMU by default (:mod:`drive_models.native_fmu`: the drive's equations
  as compiled C, sources included; no Python on the importing machine). With ``native=False`` it packs
  :mod:`drive_models._fmu_slave` with copies of the ``drive_models`` and ``millbase`` packages (the drive
  imports nothing else of milltwin) as pythonfmu resources; pythonfmu's slave puts the resources folder on
  ``sys.path`` so that FMU runs wherever Python 3 with numpy and scipy runs (kept as the reference the native
  FMU is measured against).
* :func:`simulate_fmu` runs an FMU with fmpy (``fmpy.simulate_fmu``) with a tabulated input signal and
  returns fmpy's structured array (first field ``time``).
* :func:`python_reference` runs the same drive in Python exactly as the FMU steps it
  (:func:`drive_models.system.cosimulate`), for comparison.

Sources: FMI 2.0 standard (Modelica Association, 2014), co-simulation interface; pythonfmu
(Hatledal et al., "Enabling Python driven co-simulation models with PythonFMU", ECMS 2020); FMPy.
"""
from __future__ import annotations

import shutil
import tempfile
from pathlib import Path

import numpy as np

from milltwin.millbase.errors import InputError

HERE = Path(__file__).resolve().parent
SLAVE_MODULE = "milltwin_drive_fmu"


def check_fmu_path(out) -> Path:
    """The FMU file to write: a name ending in ``.fmu`` in a folder that exists (else an InputError on --out)."""
    out = Path(out)
    if out.suffix != ".fmu":
        raise InputError("--out", str(out), "must be a file name ending in .fmu")
    if out.parent and not out.parent.exists():
        raise InputError("--out", str(out), "its directory does not exist")
    return out


DRIVE_FILE = "drive_params.pkl"
"""The exported drive's parameters in the FMU's resources (absent: the seed-003 drive)."""


def export_fmu(out: str | Path = "drive.fmu", system=None, *, native: bool = True, liner_wear_state: float = 0.0,
               source_only: bool = False, fmi_version: int = 2) -> Path:
    """Build the drive FMU (FMI 2.0 co-simulation) and return its path.

    Parameters
    ----------
    out : str or Path  Destination file (must end in ``.fmu``).
    system : IOSystem or None  The drive to export (a ``drive_models`` V/f or field-oriented drive, e.g. from
        :func:`twin.drive_transient.build_drive` or a nameplate), at either fidelity. None: the seed-003 main
        drive.
    native : bool  True: compiled C (:func:`drive_models.native_fmu.export_native_fmu`), the drive's
        parameters and the seed-003 liner state fixed at export; False: the pythonfmu slave, which builds
        the drive from its parameters (in the FMU's resources) and takes the liner state as a parameter.
    liner_wear_state : float  The seed-003 drive's liner state, native FMU only [-].
    source_only : bool  Native FMU without a binary: the importer compiles its sources.
    fmi_version : int  2 or 3 (FMI 3.0: the native FMU only).
    """
    if native:
        from .native_fmu import export_native_fmu

        return export_native_fmu(out, system, liner_wear_state=liner_wear_state, source_only=source_only,
                                 fmi_version=fmi_version)
    if fmi_version != 2:
        raise InputError("--fmi-version", fmi_version, "the pythonfmu FMU is FMI 2.0 only (leave out --python for FMI 3.0)")
    out = check_fmu_path(out)
    try:
        from pythonfmu import FmuBuilder
    except ImportError as exc:  # pragma: no cover - dependency missing
        raise InputError("pythonfmu", "not installed", "pip install 'pythonfmu>=0.6.5' to export FMUs") from exc
    from milltwin import millbase

    base_dir = Path(millbase.__file__).resolve().parent
    with tempfile.TemporaryDirectory(prefix="milltwin_fmu_") as tmp:
        tmp = Path(tmp)
        script = tmp / f"{SLAVE_MODULE}.py"
        shutil.copy2(HERE / "_fmu_slave.py", script)
        # resources/milltwin/{drive_models, millbase}: the installed package's layout, nothing of dem
        ns = tmp / "project" / "milltwin"
        pkg = ns / "drive_models"
        pkg.mkdir(parents=True)
        (ns / "__init__.py").write_text('"""The mill drive and its base package, packed into the FMU\'s resources."""\n')
        for f in HERE.glob("*.py"):
            if f.name != "_fmu_slave.py":
                shutil.copy2(f, pkg / f.name)
        base = ns / "millbase"
        base.mkdir()
        for f in base_dir.glob("*.py"):
            shutil.copy2(f, base / f.name)
        files = [ns]
        if system is not None:
            import pickle

            from .drive import DriveParams

            P = system.params
            if not isinstance(P, DriveParams):
                raise InputError("drive", type(P).__name__, "is not a drive_models drive (DriveParams)")
            blob = tmp / DRIVE_FILE
            try:
                blob.write_bytes(pickle.dumps({"motor": P.motor, "drivetrain": P.drivetrain, "load": P.load,
                                               "control": P.control, "converter": P.converter,
                                               "name": system.name}))
            except (pickle.PicklingError, AttributeError, TypeError) as exc:
                raise InputError("drive.load", type(P.load.power).__name__,
                                 f"cannot be exported (its load must be a Morrell load, not a function: {exc})") from None
            files.append(blob)
        built = FmuBuilder.build_FMU(script, dest=tmp, project_files=files)
        complete_model_description(built)
        shutil.move(str(built), out)
    return out


# SI units of the variables, from the unit their name ends with (FMI 2.0 sec. 2.2.2: UnitDefinitions with
# the exponents of the SI base units and a factor)
_UNITS = {
    "rad/s": {"s": "-1", "rad": "1"}, "N.m": {"kg": "1", "m": "2", "s": "-2"}, "A": {"A": "1"},
    "W": {"kg": "1", "m": "2", "s": "-3"}, "Hz": {"s": "-1"}, "V": {"kg": "1", "m": "2", "s": "-3", "A": "-1"},
    "s": {"s": "1"}, "Hz/s": {"s": "-2"}, "1": {},
}
_SUFFIX_UNITS = (("_rad_s", "rad/s"), ("_N_m", "N.m"), ("_Hz_s", "Hz/s"), ("_Hz", "Hz"), ("_A", "A"), ("_W", "W"),
                 ("_V", "V"), ("_s", "s"), ("_fraction", "1"), ("_state", "1"))
DEFAULT_EXPERIMENT = {"startTime": "0", "stopTime": "60", "stepSize": "0.1"}
"""A minute of a speed step in 0.1 s communication steps: the drive's electrical transients are resolved."""


def unit_of(name: str) -> str | None:
    """The SI unit a variable's name states by its suffix (None: not a physical quantity)."""
    for suffix, unit in _SUFFIX_UNITS:
        if name.endswith(suffix):
            return unit
    return None


def complete_model_description(fmu_path) -> None:
    """Add what FMI 2.0 asks of the modelDescription.xml that pythonfmu writes: UnitDefinitions and a unit on
    every Real with a physical unit, a DefaultExperiment, and ModelStructure/InitialUnknowns (the outputs,
    which are calculated at initialisation). The archive is rewritten in place."""
    import xml.etree.ElementTree as ET
    import zipfile

    fmu_path = Path(fmu_path)
    with zipfile.ZipFile(fmu_path) as z:
        entries = {i.filename: z.read(i.filename) for i in z.infolist()}
    root = ET.fromstring(entries["modelDescription.xml"])
    used = set()
    for sv in root.iter("ScalarVariable"):
        real = sv.find("Real")
        u = unit_of(sv.get("name", ""))
        if real is not None and u is not None:
            real.set("unit", u)
            used.add(u)
    units = ET.Element("UnitDefinitions")
    for u in sorted(used):
        e = ET.SubElement(units, "Unit", name=u)
        ET.SubElement(e, "BaseUnit", _UNITS[u])
    kids = list(root)
    at = next(i for i, k in enumerate(kids) if k.tag not in ("ModelExchange", "CoSimulation"))
    root.insert(at, units)
    kids = list(root)
    at = next(i for i, k in enumerate(kids) if k.tag == "ModelVariables")
    root.insert(at, ET.Element("DefaultExperiment", DEFAULT_EXPERIMENT))
    ms = root.find("ModelStructure")
    outs = ms.find("Outputs")
    if ms.find("InitialUnknowns") is None and outs is not None:
        init = ET.Element("InitialUnknowns")
        for u in outs:
            ET.SubElement(init, "Unknown", index=u.get("index"))
        ms.insert(list(ms).index(outs) + 1, init)
    entries["modelDescription.xml"] = ET.tostring(root, encoding="UTF-8", xml_declaration=True)
    tmp = fmu_path.with_suffix(".fmu.part")
    with zipfile.ZipFile(tmp, "w", zipfile.ZIP_DEFLATED) as z:
        for name, data in entries.items():
            z.writestr(name, data)
    tmp.replace(fmu_path)


def simulate_fmu(fmu_path, t_comm, setpoint_rad_s, filling=None, *, fidelity: int = 1, substep_s: float = 1e-3,
                 initial_mill_speed_rad_s: float | None = None, initial_filling_fraction: float = 0.42):
    """Run the drive FMU with fmpy on communication points ``t_comm`` [s] and inputs held between them.

    Parameters
    ----------
    fmu_path : path  The FMU.
    t_comm : array (n+1,)  Equally spaced communication points starting at 0 [s].
    setpoint_rad_s : array (n+1,)  Mill speed setpoint at the points [rad/s].
    filling : array (n+1,) or None  Filling fraction; default the initial filling.

    Returns
    -------
    numpy structured array  Fields ``time`` and the FMU's outputs at the communication points.
    """
    import fmpy

    t_comm = np.asarray(t_comm, dtype=float)
    dt = float(t_comm[1] - t_comm[0])
    if not np.allclose(np.diff(t_comm), dt) or t_comm[0] != 0.0:
        raise InputError("t_comm", "not equally spaced from 0", "communication points must be 0, h, 2h, ...")
    filling = np.full_like(t_comm, initial_filling_fraction) if filling is None else np.asarray(filling, float)
    sig = np.zeros(t_comm.size, dtype=[("time", float), ("mill_speed_setpoint_rad_s", float),
                                      ("filling_fraction", float), ("load_torque_N_m", float)])
    # the built-in load: the torque input is not read (zero)
    sig["time"], sig["mill_speed_setpoint_rad_s"], sig["filling_fraction"] = t_comm, setpoint_rad_s, filling
    w0 = float(setpoint_rad_s[0]) if initial_mill_speed_rad_s is None else initial_mill_speed_rad_s
    start = {"fidelity": int(fidelity), "substep_s": substep_s, "initial_mill_speed_rad_s": w0,
             "initial_filling_fraction": initial_filling_fraction,
             "mill_speed_setpoint_rad_s": float(setpoint_rad_s[0]), "filling_fraction": float(filling[0])}
    # fmpy samples a structured input at each communication point with a zero-order hold when the
    # signal is given as steps; each step value is repeated at its end time to make the hold explicit
    return fmpy.simulate_fmu(str(fmu_path), start_time=0.0, stop_time=float(t_comm[-1]), step_size=dt,
                             output_interval=dt, input=_zoh(sig), start_values=start, fmi_type="CoSimulation")


def _zoh(sig):
    """Duplicate each sample at the next time so that interpolation reproduces a zero-order hold."""
    n = sig.size
    out = np.zeros(2 * n - 1, dtype=sig.dtype)
    out[0::2] = sig
    out[1::2] = sig[:-1]
    out["time"][1::2] = sig["time"][1:]
    return out


def python_reference(t_comm, setpoint_rad_s, filling=None, *, fidelity: int = 1, substep_s: float = 1e-3,
                     initial_mill_speed_rad_s: float | None = None, initial_filling_fraction: float = 0.42):
    """The FMU's computation done in Python: outputs (n+1, noutputs) and the output names."""
    from .drive import equilibrium, seed003_vf_drive
    from .system import cosimulate

    t_comm = np.asarray(t_comm, dtype=float)
    filling = np.full_like(t_comm, initial_filling_fraction) if filling is None else np.asarray(filling, float)
    sys_ = seed003_vf_drive("dq" if fidelity == 1 else "reduced")
    w0 = float(setpoint_rad_s[0]) if initial_mill_speed_rad_s is None else initial_mill_speed_rad_s
    x0 = equilibrium(sys_, [w0, initial_filling_fraction])
    n = max(1, int(round((t_comm[1] - t_comm[0]) / substep_s)))
    y = cosimulate(sys_, x0, t_comm, np.column_stack([setpoint_rad_s, filling]), n)
    return y, sys_.outputs
