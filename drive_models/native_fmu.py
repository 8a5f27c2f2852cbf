"""A native FMI 2.0 co-simulation FMU of a mill drive: compiled C, no Python on the importing machine.

The drive's own right-hand side and outputs (:mod:`drive_models.drive`, written once against the math shim
of :mod:`drive_models._math`) are evaluated on CasADi symbols and code-generated to C: one classic RK4
step, the outputs, and the stages of the equilibrium search (:func:`drive_models.drive.equilibrium_stages`:
the same residuals scipy solves in Python, here with their Jacobians for Newton). A hand-written FMI 2.0
interface (``native/fmi2_drive.c``) steps them exactly as :func:`drive_models.system.advance` does: inputs
held over the communication step, ``round(h / substep_s)`` RK4 substeps.

The FMU carries

* ``binaries/<platform>/milltwin_drive.so``, compiled here with the system C compiler (``$CC`` or ``cc``),
* ``sources/`` (the C files, listed in ``modelDescription.xml``'s ``SourceFiles`` and in a
  ``buildDescription.xml``), so an importer on another platform compiles it (FMPy does, with CMake),
* ``modelDescription.xml`` with units, descriptions, a ``DefaultExperiment`` and the complete
  ``ModelStructure``.

Loads: the built-in load is the drive's own power function (the seed-003 drive: its Morrell load), which
must accept CasADi symbols (:class:`drive_models.drivetrain.TabulatedPower`); ``builtin_load = false`` uses
the ``load_torque_N_m`` input instead. The drive's other parameters (motor, drive train, control, the
liner state of the seed-003 mill) are fixed at export.

Sources: FMI 2.0.4 standard (Modelica Association), co-simulation; CasADi code generation (Andersson et al.,
"CasADi: a software framework for nonlinear optimization and optimal control", Math. Prog. Comp. 2019).
"""
from __future__ import annotations

import hashlib
import os
import shutil
import subprocess
import tempfile
import uuid
import xml.etree.ElementTree as ET
import zipfile
from dataclasses import replace
from pathlib import Path

from milltwin.millbase.errors import InputError

HERE = Path(__file__).resolve().parent
NATIVE = HERE / "native"
C_CORE = NATIVE / "drive_core.h"       # the stepping and the equilibrium, shared by both interfaces
C_INTERFACES = {2: NATIVE / "fmi2_drive.c", 3: NATIVE / "fmi3_drive.c"}
MODEL_IDENTIFIER = "milltwin_drive"
EQUATIONS = "drive_equations"          # the CasADi-generated C file's stem
FIDELITIES = {1: "dq", 0: "reduced"}
GENERATION_TOOL = "milltwin drive_models.native_fmu"
"""The ``generationTool`` of a native FMU's model description (how an importer tells it from the pythonfmu one)."""

# Real variables in value-reference order (the C interface's MT_VR_* follow this order); None: the drive's
# start speed (:func:`_start_speed`)
REAL_PARAMETERS = (
    ("substep_s", 1e-3, "RK4 substep [s]"),
    ("initial_mill_speed_rad_s", None, "initial steady mill speed [rad/s]"),
    ("initial_filling_fraction", 0.42, "initial filling [-] (the built-in load's)"),
)
REAL_INPUTS = (
    ("mill_speed_setpoint_rad_s", None, "mill speed setpoint [rad/s]"),
    ("filling_fraction", 0.42, "charge filling [-] (read by the built-in load)"),
    ("load_torque_N_m", 0.0, "charge torque at the mill [N m], held over the step (when builtin_load is false)"),
)


def _c_compiler():
    return os.environ.get("CC") or shutil.which("cc") or shutil.which("gcc") or shutil.which("clang")


def _platform():
    """FMI 2.0 platform folder and shared-library suffix of this machine."""
    import fmpy

    return fmpy.platform, {"linux64": ".so", "linux32": ".so", "darwin64": ".dylib"}.get(fmpy.platform, ".dll")


def _platform_tuple():
    """FMI 3.0 platform tuple of this machine (``x86_64-linux``)."""
    import fmpy

    return fmpy.platform_tuple


def _models(system, liner_wear_state, ramp_rate_Hz_s):
    """The drive at each fidelity the FMU offers: {1: dq system, 0: reduced system or None}."""
    from .drive import DriveParams, seed003_vf_drive, vf_drive
    from .vfd import VfControl

    if system is None:
        return {1: seed003_vf_drive("dq", liner_wear_state=liner_wear_state, ramp_rate_Hz_s=ramp_rate_Hz_s),
                0: seed003_vf_drive("reduced", liner_wear_state=liner_wear_state, ramp_rate_Hz_s=ramp_rate_Hz_s)}
    P = system.params
    if not isinstance(P, DriveParams):
        raise InputError("drive", type(P).__name__, "is not a drive_models drive (DriveParams)")
    if not isinstance(P.control, VfControl):
        return {1: system, 0: None}                     # field-oriented control runs on the dq motor
    dq = vf_drive(P.motor, P.drivetrain, P.load, control=P.control, converter=P.converter, fidelity="dq")
    red = None
    if P.converter.kind == "averaged":
        red = vf_drive(P.motor, P.drivetrain, P.load, control=P.control, converter=P.converter, fidelity="reduced")
    return {1: dq, 0: red}


def _functions(system, tag: str):
    """CasADi functions of one drive model (the C interface's mt_model), with the load switch p."""
    import casadi as ca

    from ._math import ns, unpack
    from .drive import equilibrium_stages
    from .drivetrain import MillLoad

    P = system.params
    p = ca.SX.sym("p", 2)                              # (built-in load 1/0, load torque [N m])
    builtin = P.load.power
    power = lambda speed, filling: p[0] * builtin(speed, filling) + (1.0 - p[0]) * p[1] * speed
    sym = replace(system, params=replace(P, load=MillLoad(power, P.load.standstill_speed_rad_s)))
    nx = sym.nstates
    x, u = ca.SX.sym("x", nx), ca.SX.sym("u", 2)
    t, dt = ca.SX.sym("t"), ca.SX.sym("dt")
    try:
        f = ca.Function("f", [t, x, u, p], [sym.updfcn(t, x, u, sym.params)])
        y = sym.outfcn(t, x, u, sym.params)
    except Exception as exc:   # a load power written for floats only
        raise InputError("drive.load", type(builtin).__name__,
                         f"cannot be compiled to C: its power must accept CasADi symbols "
                         f"(a drive_models.drivetrain.TabulatedPower or MorrellPower) ({exc})") from None
    k1 = f(t, x, u, p)
    k2 = f(t + 0.5 * dt, x + 0.5 * dt * k1, u, p)
    k3 = f(t + 0.5 * dt, x + 0.5 * dt * k2, u, p)
    k4 = f(t + dt, x + dt * k3, u, p)
    step = x + (dt / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
    funs = {"step": ca.Function(f"{tag}_step", [x, u, p, t, dt], [step]),
            "out": ca.Function(f"{tag}_out", [x, u, p, t], [y])}
    M = ns(x)
    stages, embed = equilibrium_stages(sym)
    prev = ca.SX.sym("zprev", 0)
    us = [u[0], u[1]]
    info = []
    for k, (names, guess, residual) in enumerate(stages):
        z = ca.SX.sym("z", len(names))
        g = ca.vertcat(*guess(us, unpack(prev, prev.shape[0]) if k else None, M))
        r = ca.vertcat(*residual(unpack(z), us, M))
        funs[f"guess{k}"] = ca.Function(f"{tag}_guess{k}", [u, p, prev], [g])
        funs[f"res{k}"] = ca.Function(f"{tag}_res{k}", [z, u, p], [r, ca.densify(ca.jacobian(r, z))])
        info.append((names, P.state_scale(names)))
        prev = z
    funs["embed"] = ca.Function(f"{tag}_embed", [prev, u, p], [ca.vertcat(*embed(unpack(prev), us, M))])
    return funs, nx, info


def _c_array(values) -> str:
    return "{" + ", ".join(repr(float(v)) for v in values) + "}"


def generate_sources(dest, system=None, *, liner_wear_state: float = 0.0, ramp_rate_Hz_s: float = 2.0,
                     fmi_version: int = 2) -> dict:
    """Write the FMU's C sources into ``dest`` and return what the model description needs:
    ``{"guid", "fidelities", "reals", "constants", "description"}``."""
    import casadi as ca

    from .drive import DRIVE_OUTPUTS

    dest = Path(dest)
    dest.mkdir(parents=True, exist_ok=True)
    models = _models(system, liner_wear_state, ramp_rate_Hz_s)
    cg = ca.CodeGenerator(f"{EQUATIONS}.c", {"with_header": True})
    entries, typs = [], []
    for fid in (0, 1):
        s = models[fid]
        if s is None:
            entries.append("    {0}")
            continue
        tag = f"mt{fid}"
        funs, nx, info = _functions(s, tag)
        for fn in funs.values():
            cg.add(fn)
        fn = lambda key: f"{{{tag}_{key}, {tag}_{key}_work}}" if key in funs else "{0, 0}"
        ks = range(len(info))
        for k, (_names, typ) in enumerate(info):
            typs.append(f"static const double {tag}_typ{k}[] = {_c_array(typ)};")
        pad = lambda items: ", ".join(list(items) + ["{0, 0}"] * (2 - len(info)))
        entries.append(
            f'    {{"{FIDELITIES[fid]}", {nx}, {fn("step")}, {fn("out")}, {fn("embed")}, {len(info)}, '
            f'{{{", ".join(str(len(n)) for n, _ in info)}{", 0" * (2 - len(info))}}}, '
            f'{{{pad(fn(f"guess{k}") for k in ks)}}}, {{{pad(fn(f"res{k}") for k in ks)}}}, '
            f'{{{", ".join(f"{tag}_typ{k}" for k in ks)}{", 0" * (2 - len(info))}}}}}')
    cg.generate(str(dest) + os.sep)
    from .drive import DRIVE_OUTPUT_DESCRIPTIONS

    w0 = _start_speed(models[1])
    reals = [(n, w0 if v is None else v, kind, d)
             for group, kind in ((REAL_PARAMETERS, "parameter"), (REAL_INPUTS, "input")) for n, v, d in group]
    reals += [(n, 0.0, "output", DRIVE_OUTPUT_DESCRIPTIONS[n]) for n in DRIVE_OUTPUTS]
    constants = []
    if system is None:
        constants = [("liner_wear_state", float(liner_wear_state), "liner wear state w [-] of the seed-003 mill "
                                                                   "(fixed at export)"),
                     ("ramp_rate_Hz_s", float(ramp_rate_Hz_s), "V/f frequency ramp [Hz/s] (fixed at export)")]
    reals += [(n, v, "constant", d) for n, v, d in constants]
    interface = C_INTERFACES[fmi_version]
    for f in (interface, C_CORE):
        shutil.copy2(f, dest / f.name)
    body = (dest / f"{EQUATIONS}.c").read_bytes() + interface.read_bytes() + C_CORE.read_bytes() + repr(reals).encode()
    guid = "{" + str(uuid.UUID(hashlib.sha256(body).hexdigest()[:32])) + "}"
    n_par, n_in = len(REAL_PARAMETERS), len(REAL_INPUTS)
    header = [
        "/* The exported drive's models and variables (written by drive_models.native_fmu). */",
        f'#include "{EQUATIONS}.h"',
        f'#define MT_GUID "{guid}"',
        f"#define MT_N_REAL {len(reals)}",
        "#define MT_VR_SUBSTEP 0", "#define MT_VR_W0 1", "#define MT_VR_J0 2",
        f"#define MT_VR_WSET {n_par}", f"#define MT_VR_FILL {n_par + 1}", f"#define MT_VR_TLOAD {n_par + 2}",
        f"#define MT_VR_OUT0 {n_par + n_in}",
        "#define MT_VR_FIDELITY 0", "#define MT_VR_BUILTIN 0",
        "#define MT_FIDELITY_START 1", "#define MT_BUILTIN_START 1",
        f"static const double MT_REAL_START[MT_N_REAL] = {_c_array(v for _, v, _, _ in reals)};",
        *typs,
        "/* indexed by fidelity: 0 reduced motor, 1 dq motor; nx 0 where the drive has no such model */",
        "static const mt_model MT_MODELS[2] = {", ",\n".join(entries), "};", "",
    ]
    (dest / "drive_model.h").write_text("\n".join(header))
    name = "seed-003 main drive" if system is None else system.name
    return {"guid": guid, "fmi_version": fmi_version, "sources": [interface.name, f"{EQUATIONS}.c"], "fidelities": [f for f in (1, 0) if models[f] is not None], "reals": reals,
            "description": f"Mill main drive ({name}: converter + induction motor + drive train + load), SI units; "
                           f"native C from drive_models (CasADi {ca.__version__} code generation)"}


def _start_speed(system) -> float:
    """Where the FMU starts by default [rad/s]: the seed-003 drive at :data:`SEED003_START_SPEED_RAD_S`,
    another drive at its rated motor speed through its gear."""
    from .drivetrain import SEED003_START_SPEED_RAD_S

    d, m = system.params.drivetrain, system.params.motor
    return SEED003_START_SPEED_RAD_S if d.name == "seed003_geared" else float(m.rated_speed_rad_s / d.gear_ratio)


def cache_dir() -> Path:
    """Where compiled drive libraries are kept between exports: ``$MILLTWIN_CACHE_DIR``, else
    ``$XDG_CACHE_HOME/milltwin``, else ``~/.cache/milltwin`` (a subfolder ``fmu``)."""
    base = os.environ.get("MILLTWIN_CACHE_DIR") or os.path.join(
        os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache"), "milltwin")
    return Path(base) / "fmu"


def compile_binary(sources, out_dir) -> Path:
    """Compile the FMU's sources into ``out_dir/milltwin_drive<suffix>`` with the system C compiler.

    The library is kept in :func:`cache_dir` under the hash of its sources, compiler and flags, so that
    exporting the same drive again (every closed-loop run does) copies it instead of compiling (about 2 s)."""
    import fmpy

    cc = _c_compiler()
    if cc is None:
        raise InputError("C compiler", "none found", "install gcc or clang (or set $CC), or export the source-only "
                                                     "FMU (--source-only) for the importer to compile")
    plat, suffix = _platform()
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    lib = out_dir / f"{MODEL_IDENTIFIER}{suffix}"
    headers = Path(fmpy.__file__).resolve().parent / "c-code"
    srcs = sorted(Path(sources).glob("*.c"))
    flags = ["-O2", "-std=c99", "-shared", "-fPIC"]
    h = hashlib.sha256(" ".join([cc, *flags, plat]).encode())
    for f in sorted(Path(sources).iterdir()):
        h.update(f.name.encode() + b"\0" + f.read_bytes())
    cached = cache_dir() / f"{h.hexdigest()[:24]}{suffix}"
    digest = cached.with_name(cached.name + ".sha256")
    if cached.is_file() and digest.is_file():
        data = cached.read_bytes()
        if hashlib.sha256(data).hexdigest() == digest.read_text().strip():    # else damaged: compile again
            lib.write_bytes(data)
            return lib
    cmd = [cc, *flags, f"-I{sources}", f"-I{headers}", *map(str, srcs), "-o", str(lib), "-lm"]
    p = subprocess.run(cmd, capture_output=True, text=True)
    if p.returncode != 0:
        first = next((ln for ln in p.stderr.splitlines() if "error" in ln.lower()), p.stderr.strip()[:200])
        raise InputError("C compiler", cc, f"could not compile the drive FMU ({first.strip()}); fix the compiler "
                                           f"(or set $CC), or export the source-only FMU (--source-only)")
    try:   # keep it for the next export; a cache that cannot be written is only slower
        cached.parent.mkdir(parents=True, exist_ok=True)
        data = lib.read_bytes()
        for target, blob in ((cached, data), (digest, hashlib.sha256(data).hexdigest().encode())):
            part = target.with_name(f"{target.name}.{os.getpid()}.part")
            part.write_bytes(blob)
            part.replace(target)
    except OSError:
        pass
    return lib


VARIABLE_KINDS = {"parameter": ("parameter", "fixed", "exact"), "input": ("input", "continuous", None),
                  "constant": ("local", "constant", "exact"), "output": ("output", "continuous", "calculated")}
"""(causality, variability, initial) of each kind of Real variable, in both FMI versions."""


def _units_logs_experiment(root, meta) -> None:
    """UnitDefinitions (the SI unit each variable's name states), LogCategories and DefaultExperiment, as
    FMI 2.0 and 3.0 both write them."""
    from . import fmu as _fmu

    units = sorted({u for n, *_ in meta["reals"] if (u := _fmu.unit_of(n)) is not None} | {"s"})
    ud = ET.SubElement(root, "UnitDefinitions")
    for u in units:
        ET.SubElement(ET.SubElement(ud, "Unit", name=u), "BaseUnit", _fmu._UNITS[u])
    lc = ET.SubElement(root, "LogCategories")
    ET.SubElement(lc, "Category", name="logStatusError", description="errors: bad input, no equilibrium, a failed step")
    ET.SubElement(root, "DefaultExperiment", _fmu.DEFAULT_EXPERIMENT)


def model_description(meta: dict) -> bytes:
    """The FMI 2.0 modelDescription.xml of a native drive FMU."""
    from datetime import datetime, timezone

    from . import fmu as _fmu

    root = ET.Element("fmiModelDescription", {
        "fmiVersion": "2.0", "modelName": MODEL_IDENTIFIER, "guid": meta["guid"], "description": meta["description"],
        "author": "milltwin", "generationTool": GENERATION_TOOL,
        "generationDateAndTime": datetime.now(timezone.utc).strftime("%Y-%m-%dT%H:%M:%SZ"),
        "variableNamingConvention": "flat", "numberOfEventIndicators": "0"})
    cs = ET.SubElement(root, "CoSimulation", {
        "modelIdentifier": MODEL_IDENTIFIER, "needsExecutionTool": "false",
        "canHandleVariableCommunicationStepSize": "true", "canInterpolateInputs": "false",
        "maxOutputDerivativeOrder": "0", "canRunAsynchronuously": "false", "canBeInstantiatedOnlyOncePerProcess": "false",
        "canNotUseMemoryManagementFunctions": "true", "canGetAndSetFMUstate": "false", "canSerializeFMUstate": "false",
        "providesDirectionalDerivative": "false"})
    files = ET.SubElement(cs, "SourceFiles")
    for f in meta["sources"]:
        ET.SubElement(files, "File", name=f)
    _units_logs_experiment(root, meta)
    mv = ET.SubElement(root, "ModelVariables")
    outputs = []

    def var(name, vr, causality, variability, description, initial=None):
        a = {"name": name, "valueReference": str(vr), "causality": causality, "variability": variability,
             "description": description}
        if initial:
            a["initial"] = initial
        return ET.SubElement(mv, "ScalarVariable", a)

    index = 0
    for vr, (name, start, kind, desc) in enumerate(meta["reals"]):
        index += 1
        unit = _fmu.unit_of(name)
        attrs = {} if unit is None else {"unit": unit}
        sv = var(name, vr, *VARIABLE_KINDS[kind][:2], desc, VARIABLE_KINDS[kind][2])
        if kind == "output":
            outputs.append(index)
        if kind != "output":
            attrs["start"] = repr(float(start))
        ET.SubElement(sv, "Real", attrs)
    fids = meta["fidelities"]
    fdesc = "1: 5th-order dq motor" + (", 0: reduced (steady-state) motor" if 0 in fids else " (the only one: "
                                                                                             "vector control)")
    ET.SubElement(var("fidelity", 0, "parameter", "fixed", fdesc, "exact"), "Integer", start="1")
    ET.SubElement(var("builtin_load", 0, "parameter", "fixed", "true: the drive's built-in load of the filling; "
                                                               "false: the load_torque_N_m input", "exact"),
                  "Boolean", start="true")
    ms = ET.SubElement(root, "ModelStructure")
    for tag in ("Outputs", "InitialUnknowns"):
        e = ET.SubElement(ms, tag)
        for i in outputs:
            ET.SubElement(e, "Unknown", index=str(i))
    ET.indent(root)
    return ET.tostring(root, encoding="UTF-8", xml_declaration=True)


def model_description3(meta: dict) -> bytes:
    """The FMI 3.0 modelDescription.xml of a native drive FMU: the same variables as the FMI 2.0 one, value
    references unique across types (the Float64 variables, then ``fidelity``, ``builtin_load`` and the
    independent ``time``)."""
    from datetime import datetime, timezone

    from . import fmu as _fmu

    root = ET.Element("fmiModelDescription", {
        "fmiVersion": "3.0", "modelName": MODEL_IDENTIFIER, "instantiationToken": meta["guid"],
        "description": meta["description"], "author": "milltwin", "generationTool": GENERATION_TOOL,
        "generationDateAndTime": datetime.now(timezone.utc).strftime("%Y-%m-%dT%H:%M:%SZ"),
        "variableNamingConvention": "flat"})
    ET.SubElement(root, "CoSimulation", {
        "modelIdentifier": MODEL_IDENTIFIER, "needsExecutionTool": "false",
        "canBeInstantiatedOnlyOncePerProcess": "false", "canGetAndSetFMUState": "false",
        "canSerializeFMUState": "false", "providesDirectionalDerivatives": "false",
        "providesAdjointDerivatives": "false", "canHandleVariableCommunicationStepSize": "true",
        "maxOutputDerivativeOrder": "0", "providesIntermediateUpdate": "false", "hasEventMode": "false"})
    _units_logs_experiment(root, meta)
    mv = ET.SubElement(root, "ModelVariables")
    n = len(meta["reals"])
    ET.SubElement(mv, "Float64", {"name": "time", "valueReference": str(n + 2), "causality": "independent",
                                  "variability": "continuous", "unit": "s", "description": "simulation time"})
    outputs = []
    for vr, (name, start, kind, desc) in enumerate(meta["reals"]):
        causality, variability, initial = VARIABLE_KINDS[kind]
        a = {"name": name, "valueReference": str(vr), "causality": causality, "variability": variability,
             "description": desc}
        if initial:
            a["initial"] = initial
        unit = _fmu.unit_of(name)
        if unit is not None:
            a["unit"] = unit
        if kind != "output":
            a["start"] = repr(float(start))
        else:
            outputs.append(vr)
        ET.SubElement(mv, "Float64", a)
    fids = meta["fidelities"]
    fdesc = "1: 5th-order dq motor" + (", 0: reduced (steady-state) motor" if 0 in fids else " (the only one: "
                                                                                             "vector control)")
    ET.SubElement(mv, "Int32", {"name": "fidelity", "valueReference": str(n), "causality": "parameter",
                                "variability": "fixed", "initial": "exact", "start": "1", "description": fdesc})
    ET.SubElement(mv, "Boolean", {"name": "builtin_load", "valueReference": str(n + 1), "causality": "parameter",
                                  "variability": "fixed", "initial": "exact", "start": "true",
                                  "description": "true: the drive's built-in load of the filling; false: the "
                                                 "load_torque_N_m input"})
    ms = ET.SubElement(root, "ModelStructure")
    for tag in ("Output", "InitialUnknown"):
        for vr in outputs:
            ET.SubElement(ms, tag, valueReference=str(vr))
    ET.indent(root)
    return ET.tostring(root, encoding="UTF-8", xml_declaration=True)


def build_description(sources) -> bytes:
    """``sources/buildDescription.xml`` (the FMI 3.0 build description; FMI 2.0.4 source FMUs may carry it too)."""
    root = ET.Element("fmiBuildDescription", fmiVersion="3.0")
    bc = ET.SubElement(root, "BuildConfiguration", modelIdentifier=MODEL_IDENTIFIER)
    sfs = ET.SubElement(bc, "SourceFileSet", language="C99")
    for f in sources:
        ET.SubElement(sfs, "SourceFile", name=f)
    ET.SubElement(bc, "Library", name="m", description="the C math library")
    ET.indent(root)
    return ET.tostring(root, encoding="UTF-8", xml_declaration=True)


def export_native_fmu(out="drive.fmu", system=None, *, liner_wear_state: float = 0.0, ramp_rate_Hz_s: float = 2.0,
                      source_only: bool = False, fmi_version: int = 2) -> Path:
    """Build the native drive FMU (FMI 2.0 or 3.0 co-simulation) and return its path.

    Parameters
    ----------
    out : path  Destination (``.fmu``); written whole or not at all.
    system : IOSystem or None  A ``drive_models`` drive (V/f or field-oriented, averaged or switching
        converter) whose load power accepts CasADi symbols; None: the seed-003 main drive.
    liner_wear_state, ramp_rate_Hz_s : float  The seed-003 drive's liner state [-] and V/f ramp [Hz/s],
        fixed at export (constants of the FMU).
    source_only : bool  Ship the C sources without a binary (the importer compiles them).
    fmi_version : int  2 (FMI 2.0) or 3 (FMI 3.0): the same drive, stepping and numbers.
    """
    from .fmu import check_fmu_path

    out = check_fmu_path(out)
    if fmi_version not in (2, 3):
        raise InputError("--fmi-version", fmi_version, "must be 2 or 3")
    if not 0.0 <= liner_wear_state <= 1.0:
        raise InputError("--liner-wear-state", liner_wear_state, "must be in [0, 1]")
    with tempfile.TemporaryDirectory(prefix="milltwin_native_fmu_") as tmp:
        tmp = Path(tmp)
        src = tmp / "sources"
        meta = generate_sources(src, system, liner_wear_state=liner_wear_state, ramp_rate_Hz_s=ramp_rate_Hz_s,
                                fmi_version=fmi_version)
        plat = _platform()[0] if fmi_version == 2 else _platform_tuple()
        md = model_description(meta) if fmi_version == 2 else model_description3(meta)
        files = {"modelDescription.xml": md, "sources/buildDescription.xml": build_description(meta["sources"])}
        for f in sorted(src.iterdir()):
            files[f"sources/{f.name}"] = f.read_bytes()
        if not source_only:
            lib = compile_binary(src, tmp / "bin")
            files[f"binaries/{plat}/{lib.name}"] = lib.read_bytes()
        part = out.with_name(out.name + ".part")
        with zipfile.ZipFile(part, "w", zipfile.ZIP_DEFLATED) as z:
            for name, data in files.items():
                z.writestr(name, data)
        part.replace(out)
    return out

