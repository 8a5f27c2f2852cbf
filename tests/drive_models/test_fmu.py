"""FMU export (native C and pythonfmu) and simulation (fmpy) against the Python model; the CLI command."""
import argparse
import math
import zipfile
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("pythonfmu")
pytest.importorskip("fmpy")

from milltwin.millbase.errors import InputError
from milltwin.drive_models.cli import add_cli
from milltwin.drive_models.fmu import export_fmu, python_reference, simulate_fmu

RPM = 2 * math.pi / 60


@pytest.fixture(scope="module")
def fmu(tmp_path_factory):
    """The native FMU (compiled C), the default export."""
    return export_fmu(tmp_path_factory.mktemp("fmu") / "drive.fmu")


@pytest.fixture(scope="module")
def py_fmu(tmp_path_factory):
    """The pythonfmu FMU (Python slave)."""
    return export_fmu(tmp_path_factory.mktemp("pyfmu") / "drive.fmu", native=False)


@pytest.fixture(params=["native", "python"])
def any_fmu(request, fmu, py_fmu):
    return fmu if request.param == "native" else py_fmu


def _profile():
    # speed-change profile: 12.74 rpm, step to 13.69 rpm at 0.5 s, back down to 13.12 rpm at 2.5 s
    t = np.round(np.arange(0.0, 4.0 + 1e-9, 0.01), 10)
    sp = np.where(t < 0.5, 12.74, np.where(t < 2.5, 13.69, 13.12)) * RPM
    return t, sp


@pytest.mark.parametrize("fidelity", [1, 0])
def test_fmu_matches_python_model(any_fmu, fidelity):
    t, sp = _profile()
    res = simulate_fmu(any_fmu, t, sp, fidelity=fidelity, initial_mill_speed_rad_s=12.74 * RPM)
    y, names = python_reference(t, sp, fidelity=fidelity, initial_mill_speed_rad_s=12.74 * RPM)
    assert res.dtype.names[0] == "time"
    np.testing.assert_allclose(res["time"], t, atol=1e-12)
    for k, name in enumerate(names):
        scale = max(np.max(np.abs(y[:, k])), 1e-30)
        # 1e-6 relative to the signal's range is the required bound. The pythonfmu FMU runs the same code
        # with the same held inputs and RK4 substeps (measured: bit-identical); the native one the same
        # equations as CasADi-generated C and its equilibrium by Newton in C (measured: 8e-14)
        assert np.max(np.abs(res[name] - y[:, k])) / scale < 1e-6, name
    # the profile did change the speed
    assert res["mill_speed_rad_s"][250] / RPM == pytest.approx(13.69, rel=2e-3)


def test_fmu_cosimulation_agrees_with_adaptive_solver():
    """The FMU's fixed 1 ms RK4 stepping against LSODA at rtol 1e-9 on the same profile."""
    from milltwin.drive_models.drive import equilibrium, seed003_vf_drive
    from milltwin.drive_models.system import simulate

    t, sp = _profile()
    y, names = python_reference(t, sp, initial_mill_speed_rad_s=12.74 * RPM)
    sys_ = seed003_vf_drive()
    x0 = equilibrium(sys_, [12.74 * RPM, 0.42])
    u = lambda tt: np.array([sp[min(int(np.floor(tt / 0.01 + 1e-9)), len(sp) - 1)], 0.42])
    ref = simulate(sys_, (0, t[-1]), x0, u, t_eval=t, rtol=1e-9, max_step=0.01)
    k = names.index("mill_speed_rad_s")
    # RK4 at 1 ms is 4th order on a system whose fastest mode is ~30 ms: speed within 1e-6 relative
    assert np.max(np.abs(ref["mill_speed_rad_s"] - y[:, k])) / np.max(y[:, k]) < 1e-6


def test_python_fmu_is_self_contained(py_fmu):
    names = zipfile.ZipFile(py_fmu).namelist()
    assert "modelDescription.xml" in names
    for f in ("resources/milltwin/__init__.py", "resources/milltwin/drive_models/drive.py",
              "resources/milltwin/drive_models/motor.py", "resources/milltwin/millbase/errors.py",
              "resources/milltwin/millbase/empirical.py", "resources/milltwin/millbase/__init__.py",
              "binaries/linux64/MillDrive.so"):
        assert f in names
    assert not any(n.startswith("resources/milltwin/dem/") for n in names)   # the drive ships without the DEM package
    xml = zipfile.ZipFile(py_fmu).read("modelDescription.xml").decode()
    assert 'fmiVersion="2.0"' in xml and "CoSimulation" in xml


def test_native_fmu_is_compiled_c_with_its_sources(fmu, tmp_path):
    """The native FMU: a shared library that needs only the C runtime (no Python, numpy or scipy on the
    importing machine), and the sources an importer on another platform compiles: listed in the model
    description's SourceFiles and in a buildDescription.xml that FMPy validates against the FMI 3.0 schema."""
    import shutil
    import subprocess

    import fmpy
    from fmpy.model_description import read_build_description

    z = zipfile.ZipFile(fmu)
    names = z.namelist()
    lib = f"binaries/{fmpy.platform}/milltwin_drive.so"
    for f in ("modelDescription.xml", lib, "sources/fmi2_drive.c", "sources/drive_equations.c",
              "sources/drive_equations.h", "sources/drive_model.h", "sources/buildDescription.xml"):
        assert f in names, f
    assert not any(n.startswith("resources/") for n in names)
    md = fmpy.read_model_description(str(fmu))
    assert md.coSimulation.modelIdentifier == "milltwin_drive"
    assert md.buildConfigurations[0].sourceFileSets[0].sourceFiles == ["fmi2_drive.c", "drive_equations.c"]
    z.extractall(tmp_path)
    (bc,) = read_build_description(str(tmp_path), validate=True)
    assert bc.modelIdentifier == "milltwin_drive"
    readelf = shutil.which("readelf")
    assert readelf, "readelf (binutils, which the C compiler brings) is needed to read the library's dependencies"
    dyn = subprocess.run([readelf, "-d", str(tmp_path / lib)], capture_output=True, text=True, check=True).stdout
    needed = {line.split("[")[1].split("]")[0] for line in dyn.splitlines() if "(NEEDED)" in line}
    assert needed <= {"libm.so.6", "libc.so.6"}, needed
    assert not any("python" in n.lower() for n in needed)


def test_source_only_fmu_compiles_with_fmpy(fmu, tmp_path):
    """The source FMU path: fmpy compiles the shipped sources (CMake and the system C compiler) into the
    platform binary, and the FMU built that way gives the exported binary's trajectory (the same C, another
    optimisation level: 1e-9 of each signal's range)."""
    import fmpy
    from fmpy.build import build_platform_binary

    src = export_fmu(tmp_path / "src.fmu", source_only=True)
    assert not any(n.startswith("binaries/") for n in zipfile.ZipFile(src).namelist())
    unzipdir = tmp_path / "src"
    zipfile.ZipFile(src).extractall(unzipdir)
    build_platform_binary(unzipdir)
    assert (unzipdir / "binaries" / fmpy.platform / "milltwin_drive.so").is_file()
    t, sp = _profile()
    a = simulate_fmu(unzipdir, t, sp, fidelity=1, initial_mill_speed_rad_s=12.74 * RPM)
    b = simulate_fmu(fmu, t, sp, fidelity=1, initial_mill_speed_rad_s=12.74 * RPM)
    for name in ("mill_speed_rad_s", "electrical_power_W", "stator_current_A"):
        assert np.max(np.abs(a[name] - b[name])) / np.max(np.abs(b[name])) < 1e-9, name


def test_fmu_model_description_is_fmi_compliant(any_fmu):
    """fmpy's validation (FMI 2.0 schema and rules) finds nothing: ModelStructure lists the initial unknowns,
    every physical variable has its SI unit from UnitDefinitions, every variable a description, and the
    built-in load is a boolean parameter, not a sentinel torque."""
    import fmpy
    from fmpy.validation import validate_fmu

    assert validate_fmu(str(any_fmu)) == []
    md = fmpy.read_model_description(str(any_fmu))
    v = {x.name: x for x in md.modelVariables}
    assert {u.name for u in md.unitDefinitions} >= {"rad/s", "N.m", "W", "A", "Hz", "V", "s"}
    assert v["electrical_power_W"].unit == "W" and v["mill_speed_rad_s"].unit == "rad/s"
    assert v["load_torque_N_m"].unit == "N.m" and v["stator_current_A"].unit == "A"
    assert all(x.description for x in md.modelVariables)
    assert v["builtin_load"].type == "Boolean" and v["builtin_load"].causality == "parameter"
    assert float(md.defaultExperiment.stopTime) > 0
    # every output is listed in ModelStructure's Outputs and InitialUnknowns (FMI 2.0 sec. 2.2.8)
    outs = [i + 1 for i, x in enumerate(md.modelVariables) if x.causality == "output"]
    assert len(outs) == 13
    assert sorted(md.modelVariables.index(u.variable) + 1 for u in md.outputs) == outs
    assert sorted(md.modelVariables.index(u.variable) + 1 for u in md.initialUnknowns) == outs


def test_fmu_torque_input_replaces_the_builtin_load(any_fmu):
    """With builtin_load false the FMU's mill torque is the input torque; with it true, the Morrell load."""
    import fmpy

    t = np.round(np.arange(0.0, 1.0 + 1e-9, 0.1), 10)
    sig = np.zeros(t.size, dtype=[("time", float), ("mill_speed_setpoint_rad_s", float), ("filling_fraction", float),
                                   ("load_torque_N_m", float)])
    sig["time"], sig["mill_speed_setpoint_rad_s"], sig["filling_fraction"], sig["load_torque_N_m"] = t, 13.69 * RPM, 0.42, 1.5e6
    out = {}
    for builtin in (True, False):
        r = fmpy.simulate_fmu(str(any_fmu), start_time=0.0, stop_time=1.0, output_interval=0.1, input=sig,
                              start_values={"builtin_load": builtin, "fidelity": 0, "substep_s": 0.01,
                                            "initial_mill_speed_rad_s": 13.69 * RPM}, fmi_type="CoSimulation")
        out[builtin] = float(r["mill_torque_N_m"][-1])
    assert out[False] == pytest.approx(1.5e6, rel=1e-3)       # the input torque (tanh regularisation ~1e-9 here)
    assert abs(out[True] - 1.5e6) > 0.1 * 1.5e6               # the Morrell load of 0.42 filling is another torque


def _parser():
    p = argparse.ArgumentParser(prog="milltwin")
    sub = p.add_subparsers(dest="command", required=True)
    add_cli(sub)
    return p


def test_cli_export_fmu(tmp_path, capsys):
    out = tmp_path / "drive.fmu"
    args = _parser().parse_args(["drive", "export-fmu", "--out", str(out)])
    assert args.func(args) == 0
    assert out.is_file() and zipfile.is_zipfile(out)
    assert "wrote" in capsys.readouterr().out


def test_cli_bad_input_names_the_field(tmp_path):
    args = _parser().parse_args(["drive", "export-fmu", "--out", str(tmp_path / "drive.zip")])
    with pytest.raises(InputError) as e:
        args.func(args)
    assert e.value.field == "--out"
    args = _parser().parse_args(["drive", "simulate", "--to-rpm", "40"])
    with pytest.raises(InputError) as e:
        args.func(args)
    assert e.value.field == "--to-rpm"


def test_cli_simulate(capsys):
    args = _parser().parse_args(["drive", "simulate", "--fidelity", "reduced", "--duration", "3"])
    assert args.func(args) == 0
    assert "vf_reduced" in capsys.readouterr().out


def test_python_fmu_runs_in_a_fresh_interpreter_from_its_own_resources(tmp_path):
    # the pythonfmu FMU must carry what it imports: run it where the repository is not importable
    import os
    import subprocess
    import sys

    from milltwin.drive_models.fmu import export_fmu

    fmu = export_fmu(tmp_path / "drive.fmu", native=False)
    code = ("import sys, fmpy;"
            f"r = fmpy.simulate_fmu(r'{fmu}', stop_time=1.0, output_interval=0.5);"
            "print(sys.modules['milltwin.drive_models'].__file__); print(r['mill_speed_rad_s'][-1])")
    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
    p = subprocess.run([sys.executable, "-c", code], cwd=tmp_path, env=env, capture_output=True, text=True,
                       timeout=3600)   # a hang guard only: far beyond a loaded machine
    assert p.returncode == 0, p.stderr[-2000:]
    used, speed = p.stdout.strip().splitlines()[-2:]
    # the FMU put its resources first on sys.path: its bundled copy is used, even where milltwin is installed
    assert used.replace("\\", "/").endswith("/resources/milltwin/drive_models/__init__.py")
    assert float(speed) > 0


@pytest.mark.parametrize("kind", ["native", "python"])
def test_any_scenarios_drive_exports_and_matches_its_python_model(tmp_path, capsys, kind):
    """`milltwin drive export-fmu --scenario` exports the drive the scenario describes (here the seed 004 SAG
    mill's assumed nameplate motor, its gear and Morrell load), not the seed-003 one. The FMU runs that
    drive's own equations: its trajectories equal drive_models.system.cosimulate on the same system to 1e-6
    of each signal's range (the same code, inputs and RK4 substeps), and fmpy validates it."""
    from fmpy.validation import validate_fmu

    from milltwin.dem import MillCase
    from milltwin.drive_models.drive import equilibrium
    from milltwin.drive_models.system import cosimulate
    from milltwin.twin.cli import main
    from milltwin.twin.drive_transient import build_drive
    from milltwin.twin.scenario import Scenario

    scen = Path(__file__).resolve().parents[2] / "scenarios" / "sag_9480x4880_speed_ramp.toml"
    out = tmp_path / "sag.fmu"
    assert main(["drive", "export-fmu", "--scenario", str(scen), "--out", str(out)]
                + (["--python"] if kind == "python" else [])) == 0
    assert validate_fmu(str(out)) == []
    sc = Scenario.from_toml(scen)
    system, _ = build_drive(sc, MillCase.from_toml(sc.mill.case_path), "dq")
    case = MillCase.from_toml(sc.mill.case_path)
    w0 = case.speed_rad_s
    J = 0.35
    t = np.round(np.arange(0.0, 2.0 + 1e-9, 0.01), 10)
    sp = np.where(t < 0.5, w0, 1.03 * w0)
    res = simulate_fmu(out, t, sp, fidelity=1, initial_mill_speed_rad_s=w0, initial_filling_fraction=J)
    x0 = equilibrium(system, [w0, J])
    y = cosimulate(system, x0, t, np.column_stack([sp, np.full_like(t, J)]), 10)
    compared = [name for name in system.outputs if name in res.dtype.names]
    assert {"mill_speed_rad_s", "electrical_power_W", "stator_current_A", "mill_power_W"} <= set(compared)
    for k, name in enumerate(system.outputs):
        if name in compared:
            scale = max(np.max(np.abs(y[:, k])), 1e-30)
            assert np.max(np.abs(res[name] - y[:, k])) / scale < 1e-6, name
    # the step was followed: 1.5 s after it the V/f drive (2 Hz/s ramp, slip compensation) holds the new speed
    # to within its slip-compensation error, well under 0.5 %
    assert res["mill_speed_rad_s"][-1] == pytest.approx(1.03 * w0, rel=5e-3)
    import zipfile as _z

    # the pythonfmu FMU carries the drive's parameters; the native one its compiled equations
    if kind == "python":
        assert "resources/drive_params.pkl" in _z.ZipFile(out).namelist()
    else:
        assert "sources/drive_equations.c" in _z.ZipFile(out).namelist()


def test_vector_controlled_drive_exports_natively(tmp_path):
    """A field-oriented drive (10 states, its own equilibrium stage) as a native FMU: the dq motor only (the
    FMU says so), its trajectory equal to the Python drive's cosimulation to 1e-6 of each signal's range."""
    import fmpy

    from milltwin.drive_models.drive import equilibrium, foc_drive
    from milltwin.drive_models.drivetrain import seed003_drivetrain, seed003_load
    from milltwin.drive_models.motor import motor
    from milltwin.drive_models.system import cosimulate

    m = motor("seed003_main_drive")
    system = foc_drive(m, seed003_drivetrain(), seed003_load())
    out = export_fmu(tmp_path / "foc.fmu", system=system)
    v = {x.name: x for x in fmpy.read_model_description(str(out)).modelVariables}
    assert "only one" in v["fidelity"].description
    t, sp = _profile()
    t, sp = t[:201], sp[:201]
    res = simulate_fmu(out, t, sp, fidelity=1, initial_mill_speed_rad_s=12.74 * RPM)
    y = cosimulate(system, equilibrium(system, [12.74 * RPM, 0.42]), t, np.column_stack([sp, np.full_like(t, 0.42)]), 10)
    for k, name in enumerate(system.outputs):
        scale = max(np.max(np.abs(y[:, k])), 1e-30)
        assert np.max(np.abs(res[name] - y[:, k])) / scale < 1e-6, name
    # the reduced motor is refused at initialisation, not silently replaced
    with pytest.raises(Exception):
        simulate_fmu(out, t[:11], sp[:11], fidelity=0, initial_mill_speed_rad_s=12.74 * RPM)


def test_cli_export_from_a_nameplate(tmp_path, capsys):
    """`--nameplate` fits the motor to a nameplate TOML and exports it on the seed-003 mill; a wrong field is
    one InputError naming it."""
    np_file = tmp_path / "motor.toml"
    # a low-speed 4 MW motor like seed 003's (4000 kW, 6 kV, 447 A, 150 rpm class), fitted, not the named one
    np_file.write_text("[nameplate]\nrated_power_W = 4.0e6\nrated_voltage_V = 6000.0\nrated_current_A = 447.0\n"
                       "rated_speed_rpm = 148.5\nrated_frequency_Hz = 50.0\npole_pairs = 20\nefficiency = 0.97\n"
                       "rotor_inertia_kg_m2 = 16000.0\n")
    out = tmp_path / "np.fmu"
    args = _parser().parse_args(["drive", "export-fmu", "--nameplate", str(np_file), "--out", str(out)])
    assert args.func(args) == 0
    assert "nameplate" in capsys.readouterr().out
    res = simulate_fmu(out, np.arange(0.0, 1.0 + 1e-9, 0.1), np.full(11, 12.74 * RPM), fidelity=1,
                       initial_mill_speed_rad_s=12.74 * RPM)
    # held at its equilibrium: V/f with slip compensation holds the set speed to within its residual slip
    # (3.8e-4 on the seed-003 motor at this load), so 1e-3
    assert res["mill_speed_rad_s"][-1] == pytest.approx(12.74 * RPM, rel=1e-3)
    np_file.write_text("[nameplate]\nrated_power_W = 4.0e6\nrated_volts = 4160.0\n")
    with pytest.raises(InputError) as e:
        args.func(args)
    assert e.value.field == "nameplate.rated_volts"
    args = _parser().parse_args(["drive", "export-fmu", "--nameplate", str(np_file), "--motor", "x",
                                 "--out", str(out)])
    with pytest.raises(InputError) as e:
        args.func(args)
    assert e.value.field in ("--motor", "--nameplate")


def test_native_and_python_fmus_give_the_same_closed_loop(tmp_path, py_fmu):
    """The README's closed loop (economic NMPC, EKF, the seed-003 drive FMU loaded by the mill's table), run
    with the native FMU it exports itself and with the pythonfmu FMU: every physical time series agrees to
    1e-6 of its range (the required bound; the drives' outputs differ by ~1e-13, and the controller's solve
    is continuous in them)."""
    import pandas as pd

    from milltwin.twin.runner import run
    from milltwin.twin.scenario import Scenario

    scen = Path(__file__).resolve().parents[2] / "scenarios" / "mshts_5500x6500_closed_loop_fmu.toml"
    short = {"horizon.duration_h": 0.05, "disturbances.hardness_steps": [[0.02, 1.15]],
             "controller.max_time_s": 3600.0}          # iteration-limited, not time-limited: reproducible
    frames = {}
    for kind, extra in (("native", {}), ("python", {"drive.fmu": str(py_fmu)})):
        res = run(Scenario.from_toml(scen, {**short, **extra}), tmp_path / kind)
        assert res.summary["results"]["drive"] == f"drive FMU (fmpy, {'native' if kind == 'native' else 'Python slave'})"
        frames[kind] = pd.read_csv(tmp_path / kind / "timeseries.csv")
    a, b = frames["native"], frames["python"]
    cols = [c for c in b.columns if b[c].dtype.kind == "f" and "solve_time" not in c]
    assert "electrical_power_W" in cols or any("power" in c for c in cols)
    for c in cols:
        x, y = a[c].to_numpy(), b[c].to_numpy()
        assert np.array_equal(np.isnan(x), np.isnan(y)), c          # the same samples are undefined (NaN)
        ok = ~np.isnan(y)
        if ok.any():
            scale = max(float(np.max(np.abs(y[ok]))), 1e-30)
            assert float(np.max(np.abs(x[ok] - y[ok]))) / scale < 1e-6, c


def test_native_library_is_compiled_once_and_a_damaged_cache_is_not_used(tmp_path, monkeypatch):
    """The compiled library is kept under the hash of its sources: a second export of the same drive copies
    it (the same bytes), and a cached library whose checksum no longer matches is compiled again."""
    monkeypatch.setenv("MILLTWIN_CACHE_DIR", str(tmp_path / "cache"))
    from milltwin.drive_models.native_fmu import cache_dir

    a = export_fmu(tmp_path / "a.fmu")
    (lib,) = cache_dir().glob("*.so")
    lib_a = next(n for n in zipfile.ZipFile(a).namelist() if n.startswith("binaries/"))
    b = export_fmu(tmp_path / "b.fmu")
    assert zipfile.ZipFile(a).read(lib_a) == zipfile.ZipFile(b).read(lib_a) == lib.read_bytes()
    lib.write_bytes(b"not a library")
    c = export_fmu(tmp_path / "c.fmu")
    assert zipfile.ZipFile(c).read(lib_a) == zipfile.ZipFile(a).read(lib_a)
    t, sp = _profile()
    r = simulate_fmu(c, t[:101], sp[:101], fidelity=0, initial_mill_speed_rad_s=12.74 * RPM)
    y, names = python_reference(t[:101], sp[:101], fidelity=0, initial_mill_speed_rad_s=12.74 * RPM)
    k = names.index("mill_speed_rad_s")
    assert np.max(np.abs(r["mill_speed_rad_s"] - y[:, k])) / np.max(y[:, k]) < 1e-6     # the recompiled one runs


def test_fmi3_fmu_is_compliant_and_gives_the_fmi2_numbers(fmu, tmp_path):
    """FMI 3.0: the same drive behind the FMI 3.0 interface (the same C core). fmpy validates it, its
    trajectories equal the FMI 2.0 FMU's bit for bit at both fidelities, and its source-only form compiles
    with FMPy from its buildDescription.xml (the FMI 3.0 way) to the same numbers."""
    import fmpy
    from fmpy.build import build_platform_binary
    from fmpy.validation import validate_fmu

    f3 = export_fmu(tmp_path / "drive3.fmu", fmi_version=3)
    assert validate_fmu(str(f3)) == []
    md = fmpy.read_model_description(str(f3))
    assert md.fmiVersion == "3.0" and md.coSimulation.modelIdentifier == "milltwin_drive"
    v = {x.name: x for x in md.modelVariables}
    assert v["electrical_power_W"].unit == "W" and v["builtin_load"].type == "Boolean"
    assert len({x.valueReference for x in md.modelVariables}) == len(md.modelVariables)   # unique across types
    t, sp = _profile()
    for fid in (1, 0):
        a = simulate_fmu(f3, t, sp, fidelity=fid, initial_mill_speed_rad_s=12.74 * RPM)
        b = simulate_fmu(fmu, t, sp, fidelity=fid, initial_mill_speed_rad_s=12.74 * RPM)
        for name in b.dtype.names:
            assert np.array_equal(a[name], b[name]), (fid, name)
    src = export_fmu(tmp_path / "src3.fmu", fmi_version=3, source_only=True)
    unzipdir = tmp_path / "src3"
    zipfile.ZipFile(src).extractall(unzipdir)
    build_platform_binary(unzipdir)
    assert (unzipdir / "binaries" / fmpy.platform_tuple / "milltwin_drive.so").is_file()
    c = simulate_fmu(unzipdir, t, sp, fidelity=1, initial_mill_speed_rad_s=12.74 * RPM)
    b = simulate_fmu(fmu, t, sp, fidelity=1, initial_mill_speed_rad_s=12.74 * RPM)
    for k in ("mill_speed_rad_s", "electrical_power_W"):      # the same C, another optimisation level
        assert np.max(np.abs(c[k] - b[k])) / np.max(np.abs(b[k])) < 1e-9, k
    with pytest.raises(InputError) as e:
        export_fmu(tmp_path / "py3.fmu", native=False, fmi_version=3)
    assert e.value.field == "--fmi-version"


def test_a_broken_compiler_is_one_error_and_the_closed_loop_falls_back(tmp_path, monkeypatch):
    """A C compiler that fails is one InputError naming it (the CLI: one line, exit 2), and the closed loop
    then runs on the pythonfmu FMU and says so in its summary."""
    from milltwin.twin.runner import run
    from milltwin.twin.scenario import Scenario

    monkeypatch.setenv("CC", "/bin/false")
    monkeypatch.setenv("MILLTWIN_CACHE_DIR", str(tmp_path / "cache"))
    with pytest.raises(InputError) as e:
        export_fmu(tmp_path / "x.fmu")
    assert e.value.field == "C compiler" and e.value.value == "/bin/false"
    scen = Path(__file__).resolve().parents[2] / "scenarios" / "mshts_5500x6500_closed_loop_fmu.toml"
    sc = Scenario.from_toml(scen, {"horizon.duration_h": 0.02, "disturbances.hardness_steps": [[0.01, 1.15]]})
    r = run(sc, tmp_path / "run")
    assert r.summary["results"]["drive"] == "drive FMU (fmpy, Python slave)"
