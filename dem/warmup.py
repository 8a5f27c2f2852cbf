"""Compile the DEM engine's kernels now, into numba's cache, instead of on a user's first run.

``pip install .`` runs this while it builds the wheel (``setup.py``'s ``build_py``), so the wheel carries
the compiled kernels (``__pycache__/*.nbi``, ``*.nbc`` beside the kernels' sources: numba's cache, valid
where the source is byte-identical, the numba version the same and the CPU of the same kind). Run by hand (``python -m milltwin.dem.warmup``) it fills the cache of an installed
package whose kernels were compiled elsewhere, or not at all.

What it runs: a 0.2 m drum with six lifters and 375 balls of 12 mm (the test suite's small mill), settled
for 0.01 s and turned for a few hundredths of a revolution, through :func:`dem.simulation.simulate`, the
path of ``milltwin dem run``, twice: as a periodic slice (the kernels as every case without mesh walls
calls them) and closed by flat end walls (the mesh-wall kernels, as every case with mesh walls calls
them: end walls, STL liners, the vertical mill's screw). Every kernel those runs reach is compiled.
"""
from __future__ import annotations

import sys
import time

WARMUP_CASE = {
    "name": "warmup_small_mill",
    "description": "0.2 m drum, six 15 mm lifters, 12 mm balls at 30 % filling: compiles the kernels",
    "mill": {"inside_diameter_m": 0.2, "slice_length_m": 0.06, "full_length_m": 0.06},
    "speed": {"fraction_critical": 0.6},
    "liner": {"material": "steel", "shell_segments": 120,
              "lifters": {"count": 6, "height_m": 0.015, "base_width_m": 0.012, "top_width_m": 0.012}},
    "charge": [{"name": "b", "kind": "ball", "material": "steel", "diameter_m": 0.012, "filling_fraction": 0.3}],
    "materials": {"steel": {"density_kg_m3": 7800.0, "youngs_modulus_Pa": 1e8, "poisson_ratio": 0.28}},
    "contact": {"law": "hertz_mindlin",
                "pair": [{"materials": ["steel", "steel"], "restitution": 0.5, "sliding_friction": 0.3}]},
    "numerics": {"settle_s": 0.01, "spin_up_revolutions": 0.02, "measure_revolutions": 0.02},
    "wear": {"archard_k_m3_per_J": 3e-6},
}


def warm_up(progress: bool = True) -> float:
    """Run the warm-up cases (compiling what is not cached yet); returns the wall time [s]."""
    import copy

    from .case import MillCase
    from .simulation import simulate

    closed = copy.deepcopy(WARMUP_CASE)
    closed["name"] = "warmup_small_mill_closed"
    closed["mill"]["end_walls"] = "flat"
    t0 = time.perf_counter()
    for k, (data, what) in enumerate(((WARMUP_CASE, "periodic slice"), (closed, "mesh walls"))):
        if progress:
            print(f"milltwin: compiling the DEM kernels, {k + 1}/2: {what} (numba; minutes, once) ...", flush=True)
        simulate(MillCase.from_dict(data), progress=False)
    dt = time.perf_counter() - t0
    if progress:
        print(f"milltwin: DEM kernels ready ({dt:.0f} s)", flush=True)
    return dt


def main() -> int:
    warm_up()
    return 0


if __name__ == "__main__":
    sys.exit(main())
