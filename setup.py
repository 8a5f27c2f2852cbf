"""Build step beyond pyproject.toml: the wheel carries the DEM kernels compiled.

``build_py`` copies the packages into the build folder as usual, then runs ``milltwin.dem.warmup`` from
there, so that numba's cache of the kernels (``milltwin/dem/__pycache__/*.nbi, *.nbc``) lands in the wheel
and a first ``milltwin dem run`` after ``pip install .`` does not wait for numba (about 100 s for a
polyline case on a 2-core machine, more for one with mesh walls; benchmarks/first_run.md). The cache is valid where numba finds the same source, numba version
and kind of CPU, as on the machine that installs from source; elsewhere numba compiles on first use, as
without it. A build that cannot compile (numba missing, a failure) warns and goes on. Editable installs
and ``MILLTWIN_NO_KERNEL_BUILD=1`` skip it.
"""
import os
import subprocess
import sys

from setuptools import setup
from setuptools.command.build_py import build_py


class BuildPyWithKernels(build_py):
    def run(self):
        super().run()
        if getattr(self, "editable_mode", False) or os.environ.get("MILLTWIN_NO_KERNEL_BUILD") == "1":
            return
        env = dict(os.environ)
        env.pop("NUMBA_CACHE_DIR", None)          # the cache must land beside the sources, in the wheel
        env["PYTHONDONTWRITEBYTECODE"] = "1"     # numba's cache only, no .pyc of the build
        paths = [os.path.abspath(self.build_lib)] + ([env["PYTHONPATH"]] if env.get("PYTHONPATH") else [])
        env["PYTHONPATH"] = os.pathsep.join(paths)
        try:
            subprocess.run([sys.executable, "-m", "milltwin.dem.warmup"], env=env, check=True, timeout=3600,
                           cwd=os.path.abspath(self.build_lib))
        except (OSError, subprocess.SubprocessError) as exc:
            self.warn(f"the DEM kernels were not compiled into the wheel ({exc}); numba compiles them on first use")


setup(cmdclass={"build_py": BuildPyWithKernels})
