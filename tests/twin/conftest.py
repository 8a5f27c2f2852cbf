"""Fixtures of the twin's tests: analytic surrogate tables of a case's own mill (not DEM results).

``analytic_table(case)`` builds a surrogate table whose mill facts are the case's own mill description
(:func:`dem.sweep.mill_meta`: inside diameter, full length, charge density, the liner's wearable mass from
the profile's wearable area against the backing radius of :func:`dem.campaign.default_backing_radius_m`;
the new liner here 1 / 0.6 of that) and whose outputs are
physically shaped: Morrell's (1996) net power at the case's charge density times (1 - 0.15 w) (power falls
as the liner wears, seed 001), a Gaussian share of it above breakage energy (useful power), and a whole-liner
wear rate proportional to net power x (s / 0.75)^2 x (1 + 0.3 w), scaled so that a new liner lasts
``liner_life_h`` at s = 0.75 and the reference filling; per-region rates 30 / 30 / 20 / 20 % (shell /
lifter leading faces / lifter tops / lifter trailing faces); 1-sigma errors 5 % of the wear rate and 2 %
of the power. The table is written by :func:`dem.surrogate.mill_table_from_function`, the same writer
and names (:mod:`millbase.table_schema`) as the DEM sweep's tables.
"""
from __future__ import annotations

from pathlib import Path

import warnings

import numpy as np
import pytest

REPO = Path(__file__).resolve().parents[2]
SCENARIOS = REPO / "scenarios"
REGION_SHARES = {"shell": 0.3, "lifter_leading_face": 0.3, "lifter_top": 0.2, "lifter_trailing_face": 0.2}
"""Share of the whole-liner wear rate on each liner region in the analytic test tables."""


def analytic_twin_table(case, *, liner_life_h=8000.0, speeds=None, fillings=None, liner_states=None, wear_error=0.05,
                    reference_filling=None):
    from milltwin.dem.surrogate import mill_table_from_function
    from milltwin.dem.sweep import mill_meta
    from milltwin.millbase import table_schema as schema
    from milltwin.millbase.empirical import morrell_net_power_W
    from milltwin.millbase.mill import MillDescription

    # the case's own mill, described as the DEM sweep describes it; here a new liner of which 60 % is
    # wearable, so that the worn mass fraction differs from the liner state
    meta = mill_meta(case)
    meta.update(liner_mass_new_kg=meta["liner_wearable_mass_kg"] / 0.6,
                source="ANALYTIC test table (tests/twin/conftest.py)")
    mill = MillDescription.from_meta(meta)
    rho, J_case = mill.charge_density_kg_m3, sum(case.charge_fillings())
    D, L = mill.inside_diameter_m, mill.full_length_m
    J_ref = reference_filling if reference_filling is not None else J_case

    def power(s, J, w):
        with np.errstate(invalid="ignore"):
            return np.asarray(morrell_net_power_W(D, L, J, s, rho), float) * (1.0 - 0.15 * w)

    P_ref = float(power(np.array(0.75), np.array(J_ref), np.array(0.0)))
    k = mill.wearable_volume_m3 / (liner_life_h * 3600.0) / P_ref

    def wear(s, J, w):
        return k * power(s, J, w) * (s / 0.75) ** 2 * (1.0 + 0.3 * w)

    axes = {"speed_fraction_critical": np.linspace(0.55, 0.90, 8) if speeds is None else speeds,
            "filling_fraction": np.linspace(0.25, 0.45, 5) if fillings is None else fillings,
            "liner_state": np.linspace(0.0, 0.6, 7) if liner_states is None else liner_states}
    fns = {schema.NET_POWER: power, schema.WEAR_RATE: wear,
           schema.USEFUL_POWER: lambda s, J, w: power(s, J, w) * 0.5 * np.exp(-((s - 0.72 - 0.05 * w) / 0.2) ** 2),
           **{schema.region_wear(r): (lambda s, J, w, f=f: f * wear(s, J, w)) for r, f in REGION_SHARES.items()}}
    errors = {schema.WEAR_RATE: lambda s, J, w: wear_error * wear(s, J, w),
              schema.NET_POWER: lambda s, J, w: 0.02 * power(s, J, w)}
    return mill_table_from_function(axes, fns, meta, errors=errors)


@pytest.fixture(scope="session")
def analytic_table():
    return analytic_twin_table


@pytest.fixture(scope="session")
def table_file(tmp_path_factory):
    """``table_file(case_path, **kw)`` -> path of a saved analytic table of that case (cached per call)."""
    from milltwin.dem import MillCase

    cache = {}

    def make(case_path, sweep=None, **kw):
        """``sweep``: a surrogate sweep file whose axes the stand-in copies (the real table's grid)."""
        if sweep is not None and Path(sweep).is_file():
            import tomllib

            ax = tomllib.loads(Path(sweep).read_text())["axes"]
            kw = dict(kw, speeds=tuple(ax["speed_fraction_critical"]), fillings=tuple(ax["filling_fraction"]),
                      liner_states=tuple(ax["liner_state"]))
        key = (str(case_path), tuple(sorted(kw.items())))
        if key not in cache:
            case = MillCase.from_toml(case_path)
            p = tmp_path_factory.mktemp("tables") / f"{case.name}.npz"
            analytic_twin_table(case, **{k: (np.asarray(v) if isinstance(v, tuple) else v) for k, v in kw.items()}).save(p)
            cache[key] = p
        return cache[key]

    return make


# horizons shortened for the tests (the CLI's --set overrides)
SHORT = {
    "maintenance_planning": {"horizon.duration_h": 2500.0, "horizon.liner_time_step_h": 168.0,
                             "horizon.profile_steps": 3},
    # the NMPC's per-step budget (max_time_s, default 1 s of solver time) is one load could reach:
    # raised out of reach, so that the verdicts below count failures and iterations, not seconds
    "closed_loop": {"horizon.duration_h": 0.1, "disturbances.hardness_steps": [[0.05, 1.15]],
                    "controller.max_time_s": 3600.0},
    "drive_transient": {},          # seconds of simulated time: run as shipped (a few s of wall time)
    "operator_advisory": {},
    "plant_tracking": {},           # the shipped week (about half a minute)
}


@pytest.fixture(scope="session")
def shipped_runs(tmp_path_factory, table_file, request):
    """Run every shipped scenario once (short horizons); returns {file name: (summary, out dir, stand_in)}."""
    from milltwin.twin.runner import run
    from milltwin.twin.scenario import Scenario

    done = {}

    def get(name):
        if name in done:
            return done[name]
        path = SCENARIOS / name
        import tomllib

        raw = tomllib.loads(path.read_text())
        kind = raw["kind"]
        ov = dict(SHORT[kind])
        stand_in = False
        table = raw.get("mill", {}).get("table")
        if table is not None and not (SCENARIOS / table).is_file():
            sweep = SCENARIOS / table.replace(".npz", ".sweep.toml")
            ov["mill.table"] = str(table_file(SCENARIOS / raw["mill"]["case"], sweep))
            stand_in = True
            warnings.warn(f"{name}: table {table} not shipped yet; ran on an analytic stand-in of the same mill")
        sc = Scenario.from_toml(path, overrides=ov)
        out = tmp_path_factory.mktemp(path.stem)
        res = run(sc, out)
        done[name] = (res.summary, out, stand_in)
        return done[name]

    return get


