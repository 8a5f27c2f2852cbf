"""The package layers (docs/architecture.md): each package imports only those below it, the drive and the
controller never import the DEM engine, and the bottom layer loads no numba.

    millbase < dem < drive_models < mpc < twin

(installed as milltwin.millbase < milltwin.dem < ...; module names below are read without the prefix)

Static part: every import statement of every module (top level and inside functions) is read with ``ast``.
Run-time part: fresh interpreters import a package and report which modules ``sys.modules`` holds.
"""
from __future__ import annotations

import ast
import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
LAYERS = ("millbase", "dem", "drive_models", "mpc", "twin")
# the only parts of dem a package above it but outside the engine's users may import: the table container
DEM_ALLOWED = {"drive_models": (), "mpc": ("dem.surrogate",)}
ENGINE = ("dem._kernels", "dem.simulation")


def _short(mod: str) -> str:
    """``milltwin.dem.surrogate`` -> ``dem.surrogate``: the layer is the name after the namespace."""
    return mod[len("milltwin."):] if mod.startswith("milltwin.") else mod


def _raw_imports(path: Path):
    """(absolute module name as written, line) of every absolute import in the file."""
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            for a in node.names:
                yield a.name, node.lineno
        elif isinstance(node, ast.ImportFrom) and not node.level:
            yield node.module, node.lineno


def _imports(path: Path):
    """(absolute module name without the milltwin prefix, line) of every import in the file; relative
    imports resolved."""
    pkg = ".".join(path.relative_to(REPO).with_suffix("").parts[:-1])
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            for a in node.names:
                yield _short(a.name), node.lineno
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = pkg.split(".")[: len(pkg.split(".")) - (node.level - 1)]
                mod = ".".join(base + ([node.module] if node.module else []))
            else:
                mod = node.module
            mod = _short(mod)
            if mod == "milltwin":                # "from milltwin import dem" names a layer
                for a in node.names:
                    yield a.name, node.lineno
                continue
            yield mod, node.lineno
            for a in node.names:                 # "from milltwin.dem import simulation" names a submodule
                yield f"{mod}.{a.name}", node.lineno


def _project_imports():
    for layer in LAYERS:
        for path in sorted((REPO / layer).rglob("*.py")):
            for mod, line in _imports(path):
                top = mod.split(".")[0]
                if top in LAYERS:
                    yield layer, path.relative_to(REPO), line, mod


def test_no_layer_imports_a_higher_one():
    bad = [f"{p}:{line} ({layer}) imports {mod}" for layer, p, line, mod in _project_imports()
           if LAYERS.index(mod.split(".")[0]) > LAYERS.index(layer)]
    assert not bad, "\n".join(bad)


def test_drive_and_controller_use_no_dem_beyond_the_table():
    bad = []
    for layer, p, line, mod in _project_imports():
        if layer in DEM_ALLOWED and mod.split(".")[0] == "dem":
            allowed = DEM_ALLOWED[layer]
            if not any(mod == a or mod.startswith(a + ".") for a in allowed):
                bad.append(f"{p}:{line} ({layer}) imports {mod}")
    assert not bad, "\n".join(bad)


def test_the_scan_sees_imports():
    """Not vacuous: the scan finds the known imports (mpc reads the table container, twin imports mpc)."""
    found = {(layer, mod) for layer, _, _, mod in _project_imports()}
    assert ("mpc", "dem.surrogate") in found and ("twin", "mpc") in found
    assert ("dem", "millbase.errors") in found and ("drive_models", "millbase.errors") in found


def test_every_project_import_goes_through_the_namespace():
    """No module of the packages, the tests or the benchmarks imports ``dem``, ``mpc``, ... by its bare name:
    installed, only ``milltwin.*`` exists, and a bare import in the checkout would load a second copy."""
    bare = []
    for folder in (*LAYERS, "tests", "benchmarks", "milltwin"):
        for path in sorted((REPO / folder).rglob("*.py")):
            for mod, line in _raw_imports(path):
                if mod and mod.split(".")[0] in LAYERS:
                    bare.append(f"{path.relative_to(REPO)}:{line} imports {mod}")
    assert not bare, "\n".join(bare)


def test_installed_names_live_under_milltwin():
    """pyproject maps each top-level folder under the one package milltwin (no top-level dem or mpc)."""
    import tomllib

    cfg = tomllib.loads((REPO / "pyproject.toml").read_text())["tool"]["setuptools"]
    assert cfg["package-dir"] == {"milltwin": "milltwin", **{f"milltwin.{p}": p for p in LAYERS}}
    assert sorted(cfg["packages"]) == sorted(["milltwin", *(f"milltwin.{p}" for p in LAYERS)])
    assert all(p.startswith("milltwin.") for p in cfg.get("package-data", {}))


def _loaded_after(statement: str) -> set:
    code = f"import json, sys\n{statement}\nprint(json.dumps(sorted(sys.modules)))"
    out = subprocess.run([sys.executable, "-c", code], cwd=REPO, capture_output=True, text=True, timeout=300,
                         check=True)
    raw = json.loads(out.stdout.strip().splitlines()[-1])
    bare = [m for m in raw if m.split(".")[0] in LAYERS]
    assert not bare, f"bare project modules loaded (a second copy beside milltwin.*): {bare}"
    return {_short(m) for m in raw}


def _project(mods):
    return sorted(m for m in mods if m.split(".")[0] in LAYERS)


def test_bottom_layer_loads_no_numba_and_nothing_above():
    mods = _loaded_after("import milltwin.millbase.errors, milltwin.millbase.toml_reader, milltwin.millbase.constants, "
                         "milltwin.millbase.table_schema, milltwin.millbase.economics, milltwin.millbase.mill, "
                         "milltwin.millbase.empirical")
    assert "numba" not in mods and "casadi" not in mods
    assert all(m.split(".")[0] == "millbase" for m in _project(mods)), _project(mods)


@pytest.mark.parametrize("statement", ["from milltwin.dem import InputError", "from milltwin.dem.case import MillCase",
                                       "import milltwin.dem"])
def test_errors_and_case_of_dem_load_no_numba(statement):
    """The errors as the engine's package gives them, and the case reader, load no numba kernel."""
    mods = _loaded_after(statement)
    assert "numba" not in mods, _project(mods)


@pytest.mark.parametrize("statement", ["import milltwin.drive_models", "import milltwin.drive_models.fmu"])
def test_drive_loads_no_dem(statement):
    mods = _loaded_after(statement)
    assert not any(m.split(".")[0] == "dem" for m in mods), _project(mods)
    assert "numba" not in mods


@pytest.mark.parametrize("statement", ["import milltwin.mpc", "import milltwin.twin.cli",
                                       "import milltwin.twin.runner"])
def test_controller_and_twin_load_no_engine_kernels(statement):
    """``import mpc`` (and the twin's entry points) load no DEM engine module; the table's own B-spline
    kernel (dem.surrogate) is not the engine."""
    mods = _loaded_after(statement)
    assert not any(m in mods for m in ENGINE), _project(mods)


def test_engine_loads_when_a_simulation_is_reached():
    mods = _loaded_after("from milltwin import dem\ndem.Simulation")
    assert "dem._kernels" in mods


def test_the_wheel_holds_one_top_level_package_and_its_compiled_kernels(tmp_path):
    """The built wheel (what `pip install .` installs) holds milltwin/ and its metadata only, with the data
    files the packages read (the tolerance table, the report templates, the native FMU's C interface), and
    numba's cache of the DEM kernels, compiled while the wheel was built (setup.py, milltwin.dem.warmup):
    a DEM run from the unpacked wheel, at another path, loads every kernel it needs from that cache and
    compiles none (numba's cache counts hits and misses per kernel)."""
    import zipfile

    import shutil

    src = tmp_path / "src"                 # built from a copy: the build leaves build/ and egg-info behind
    src.mkdir()
    for f in ("pyproject.toml", "README.md", "setup.py"):
        shutil.copy2(REPO / f, src / f)
    for d in ("milltwin", *LAYERS):
        shutil.copytree(REPO / d, src / d, ignore=shutil.ignore_patterns("__pycache__"))
    env = {k: v for k, v in os.environ.items() if k not in ("NUMBA_CACHE_DIR", "MILLTWIN_NO_KERNEL_BUILD")}
    subprocess.run([sys.executable, "-m", "pip", "wheel", "--no-deps", "--no-build-isolation", "-q", "-w",
                    str(tmp_path / "dist"), str(src)], check=True, capture_output=True, timeout=3600, env=env)
    (wheel,) = (tmp_path / "dist").glob("milltwin-*.whl")
    names = zipfile.ZipFile(wheel).namelist()
    tops = {n.split("/")[0] for n in names}
    assert {t for t in tops if not t.endswith(".dist-info")} == {"milltwin"}, tops
    for f in ("milltwin/__init__.py", "milltwin/dem/_kernels.py", "milltwin/dem/tolerance_table.json",
              "milltwin/twin/cli.py", "milltwin/drive_models/native/fmi2_drive.c",
              "milltwin/drive_models/native/fmi3_drive.c", "milltwin/drive_models/native/drive_core.h", "milltwin/mpc/nmpc.py",
              "milltwin/millbase/errors.py"):
        assert f in names, f
    assert any(n.startswith("milltwin/twin/templates/") and n.endswith(".j2") for n in names)
    entry = next(n for n in names if n.endswith("entry_points.txt"))
    assert "milltwin = milltwin.twin.cli:main" in zipfile.ZipFile(wheel).read(entry).decode()
    cached = [n for n in names if n.startswith("milltwin/dem/__pycache__/")]
    assert any("_kernels.run_steps-" in n and n.endswith(".nbi") for n in cached), cached
    assert not [n for n in names if n.endswith(".pyc")]          # numba's cache only
    site = tmp_path / "site"
    zipfile.ZipFile(wheel).extractall(site)
    probe = ("import sys; sys.path.insert(0, sys.argv[1]); from milltwin.dem import warmup; warmup.warm_up(False); "
             "import milltwin.dem._kernels as K; "
             "d = [f for n, m in list(sys.modules.items()) if n.startswith('milltwin') for f in vars(m).values() "
             "if hasattr(f, 'stats') and hasattr(f, 'py_func')]; "
             "print(K.__file__); print(sum(sum(f.stats.cache_hits.values()) for f in d)); "
             "print(sum(sum(f.stats.cache_misses.values()) for f in d))")
    out = subprocess.run([sys.executable, "-c", probe, str(site)], check=True, capture_output=True, text=True,
                         timeout=600, env=env, cwd=tmp_path).stdout.split()
    assert out[0].startswith(str(site)), out
    assert int(out[1]) > 0 and int(out[2]) == 0, out
