"""Operator advisory (twin.advisory): the recommendation is the cost minimum over the band, a power
limit binds when it should; table resampling for mpc is exact."""
from __future__ import annotations

import math

import numpy as np
import pytest

from milltwin.dem.surrogate import SurrogateTable
from milltwin.twin.advisory import advise
from milltwin.twin.tables import Economics, MillFacts

FACTS = MillFacts(5.0, 6.0, math.sqrt(9.81 / 2.5), 3.0e4, 1.6e4, 7800.0, "test")
ECON = Economics(0.08, 2e5, 0.25, 0.95, 6.0, 1.0, "useful_power_W")
AXES = {"speed_fraction_critical": np.linspace(0.55, 0.90, 8), "filling_fraction": np.linspace(0.25, 0.45, 5),
        "liner_state": np.linspace(0.0, 0.6, 4)}


def _table():
    P = lambda s, J, w: 2e6 * J / 0.35 * np.sin(np.pi * s / 1.9) * (1 - 0.15 * w)
    return SurrogateTable.from_function(AXES, {
        "net_power_W": P,
        "useful_power_W": lambda s, J, w: P(s, J, w) * 0.5 * np.exp(-((s - 0.72) / 0.2) ** 2),
        "wear_volume_rate_m3_s": lambda s, J, w: 2e-9 * P(s, J, w) / 1e6 * (s / 0.75) ** 2})


def test_recommendation_is_the_cost_minimum():
    """The recommended speed agrees with the minimum of the cost per tonne on a 2001-point grid to within
    one grid spacing (the optimiser's tolerance is far finer than that)."""
    t = _table()
    a = advise(t, FACTS, ECON, filling_fraction=0.35, liner_state=0.1, band=(0.6, 0.85), candidates=11)
    from milltwin.twin.tables import operating_point

    s = np.linspace(0.6, 0.85, 2001)
    c = operating_point(t, FACTS, ECON, s, 0.35, 0.1)["cost_per_t"]
    assert a.speed_fraction_critical == pytest.approx(s[np.argmin(c)], abs=2 * (s[1] - s[0]))
    assert a.binding == "optimum" and a.reason.startswith("Run at")
    assert len(a.candidates) == 11 and {"net_power_W", "useful_power_W", "wear_volume_rate_m3_s",
                                        "cost_per_t"} <= set(a.candidates.columns)


def test_power_limit_binds():
    """With the limit below the unconstrained optimum's power, the advice sits on the limit (within 0.5 %)
    and says so."""
    t = _table()
    free = advise(t, FACTS, ECON, filling_fraction=0.35, liner_state=0.1, band=(0.6, 0.85))
    limit = 0.97 * free.point["net_power_W"]
    a = advise(t, FACTS, ECON, filling_fraction=0.35, liner_state=0.1, band=(0.6, 0.85), max_power_W=limit)
    assert a.point["net_power_W"] <= limit * (1 + 1e-9)
    assert a.point["net_power_W"] == pytest.approx(limit, rel=5e-3)
    assert a.binding == "power_limit" and "limit" in a.reason


def test_sx_interpolant_of_a_table_with_few_nodes_is_exact():
    """A cubic table with 2 and 3 nodes on some axes: the controller's SX spline (which needs >= 4 samples
    per axis and resamples the table's own spline to get them) evaluates the same to 1e-9 relative at
    random points (along each axis the spline is one polynomial, which the finer spline reproduces)."""
    from milltwin.mpc.plant import sx_interpolant

    axes = {"speed_fraction_critical": np.array([0.65, 0.75, 0.85]), "filling_fraction": np.array([0.45, 0.65]),
            "liner_state": np.array([0.0, 0.3])}
    t = SurrogateTable.from_function(axes, {"net_power_W": lambda s, J, w: 1e6 * np.exp(s) * (1 + J) * (1 - w ** 2),
                                            "wear_volume_rate_m3_s": lambda s, J, w: 1e-8 * s ** 3 + 0 * J + 0 * w})
    rng = np.random.default_rng(1)
    p = [rng.uniform(a[0], a[-1], 200) for a in axes.values()]
    for n in t.outputs:
        f = sx_interpolant(t, n)
        np.testing.assert_allclose(np.asarray(f.map(200)(*p)).ravel(), t.evaluate(n, *p), rtol=1e-9)


def test_cost_per_tonne_error_is_propagated_from_the_tables_errors():
    """Net power grinds (Bond-type): cost/t = E + L with E independent of the power, L proportional to W / P.
    A table stating 10 % on the wear rate and 4 % on the power gives the cost per tonne a 1-sigma error of
    L sqrt(0.10^2 + 0.04^2) to first order; with a 20 % scale-factor error on top, L sqrt(0.1^2 + 0.04^2 +
    0.2^2). The test evaluates the advisory's error against that formula at the recommended speed."""
    import dataclasses

    P = lambda s, J, w: 2e6 * J / 0.35 * np.sin(np.pi * s / 1.9) * (1 - 0.15 * w)
    W = lambda s, J, w: 2e-9 * P(s, J, w) / 1e6 * (s / 0.75) ** 2
    t = SurrogateTable.from_function(AXES, {"net_power_W": P, "wear_volume_rate_m3_s": W},
                                     errors={"net_power_W": lambda s, J, w: 0.04 * P(s, J, w),
                                             "wear_volume_rate_m3_s": lambda s, J, w: 0.10 * W(s, J, w)})
    econ = dataclasses.replace(ECON, grinding_power="net_power_W")
    for k_sd, expect in ((0.0, math.hypot(0.10, 0.04)), (0.2, math.sqrt(0.1 ** 2 + 0.04 ** 2 + 0.2 ** 2))):
        a = advise(t, FACTS, econ, filling_fraction=0.35, liner_state=0.1, band=(0.6, 0.85),
                   wear_scale_factor_rel_sd=k_sd)
        from milltwin.twin.tables import operating_point

        p = operating_point(t, FACTS, econ, a.speed_fraction_critical, 0.35, 0.1)
        L = float(p["liner_cost_rate_per_s"] / (p["throughput_kg_s"] / 1000.0))
        # the table's error is interpolated linearly between nodes and its value by the spline: 1e-3 relative
        assert a.point["cost_per_t_se"] == pytest.approx(L * expect, rel=1e-3)
    assert "cannot be told apart" in a.reason or "no other candidate" in a.reason
