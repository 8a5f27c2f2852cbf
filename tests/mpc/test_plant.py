"""The controller's plant: its surrogate evaluations, mass balance of the ore holdup, speed lag, weight, and
input checks."""
import math

import numpy as np
import pytest

from milltwin.millbase.errors import InputError
from milltwin.mpc import DriveLimits, EconomicSettings, MillPlant, NMPCSettings, OreSettings
from milltwin.mpc.plant import sx_interpolant


def test_sx_interpolant_is_the_tables_spline(table):
    # CasADi's bspline interpolant and the table's not-a-knot cubic are the same spline through the same
    # nodes: agreement to rounding (1e-9 relative) at random off-node points, not only at the nodes
    rng = np.random.default_rng(3)
    s, J, w = rng.uniform(0.5, 1.0, 300), rng.uniform(0.2, 0.54, 300), rng.uniform(0, 1, 300)
    for name in ("net_power_W", "useful_power_W", "wear_volume_rate_m3_s"):
        f = sx_interpolant(table, name)
        a = table.evaluate(name, s, J, w)
        b = np.asarray(f.map(300)(s, J, w)).ravel()
        assert np.max(np.abs(a - b)) <= 1e-9 * np.max(np.abs(a)), name


def test_polynomial_model_fit_errors(plant):
    # the NLP's Chebyshev model: the analytic table is smooth, so the (8, 6, 3) fit is within 0.5 % of the
    # largest value everywhere in the fit box and 0.05 % rms (measured 0.19-0.45 % / 0.007-0.017 %)
    for name, e in plant.fit_errors.items():
        assert e["max_rel"] < 5e-3, name
        assert e["rms_rel"] < 5e-4, name


def test_speed_lag_is_exact_and_mass_balance_holds(plant):
    wc = plant.critical_speed_rad_s
    M40 = plant.charge.holdup_at_filling(0.40)      # the holdup at charge filling 0.40: 25.2 t
    x0 = np.array([0.70 * wc, M40, 1.1])
    u, F, dt = 0.78 * wc, 70.0, 30.0
    x1 = np.asarray(plant.f_step(x0, u, [0.2, F], dt)).ravel()
    tau = plant.limits.drive_time_constant_s
    # first-order lag with u held: speed(dt) = u + (speed0 - u) exp(-dt / tau), exactly
    assert x1[0] == pytest.approx(u + (x0[0] - u) * math.exp(-dt / tau), rel=1e-12)
    assert x1[2] == x0[2]          # hardness: random walk, no drift in the model
    # ore mass balance: dM = (F - G) dt over a 1 s step; F - G is a small difference of large flows and G
    # itself drifts by ~3e-5 per second as the holdup changes, so the bound is 1e-4 of the flow G dt
    h = 1.0
    x = np.array([u, M40, 1.1])
    xn = np.asarray(plant.f_step(x, u, [0.2, F], h)).ravel()
    G = plant.outputs(x, None, [0.2, F])["throughput_kg_s"]
    dM = float(xn[1] - x[1])
    F_eff = float(plant.effective_feed_kg_s(F, M40))
    assert abs(dM - (F_eff - G) * h) < 1e-4 * G * h


def test_weight_includes_liner_mass_that_falls_with_wear(plant, table):
    x = [1.4, plant.charge.holdup_at_filling(0.40), 1.0]
    w0 = plant.outputs(x, None, [0.0, 0.0])["mill_weight_kg"]
    w1 = plant.outputs(x, None, [1.0, 0.0])["mill_weight_kg"]
    # weight = empty + liner_mass_new - w liner_wearable + balls + ore: exactly the wearable mass apart
    assert w0 - w1 == pytest.approx(table.meta["liner_wearable_mass_kg"], rel=1e-12)
    assert w0 > table.meta["liner_mass_new_kg"] + plant.ball_mass_kg
    # and the ore holdup counts in it kilogram for kilogram
    x2 = [1.4, x[1] + 1000.0, 1.0]
    assert plant.outputs(x2, None, [0.0, 0.0])["mill_weight_kg"] - w0 == pytest.approx(1000.0, rel=1e-9)


def test_steady_holdup_balances_feed(plant):
    wc = plant.critical_speed_rad_s
    F = 250 / 3.6
    M = plant.steady_holdup(0.75 * wc, 1.0, 0.0, F)
    # between the holdups at charge fillings 0.3 and 0.5 (0 and 50.3 t)
    assert plant.charge.holdup_at_filling(0.3) < M < plant.charge.holdup_at_filling(0.5)
    dM = float(plant.f_ode([0.75 * wc, M, 1.0], 0.75 * wc, [0.0, F])[1])
    # a balance to 1e-9 of filling per second: 1e-9 x 1900 kg/m^3 x V = 2.5e-4 kg/s
    assert abs(dM) < 1e-9 * plant.ore.ore_bulk_density_kg_m3 * plant.volume_m3


def test_feeder_interlock_defaults(plant):
    # on the analytic table (filling axis 0.20-0.54, stacked reading) the feeder trips at the holdup of
    # charge filling 0.50 (the axis top less 0.04: 50.3 t), smoothed in the model over 0.004 of filling of
    # ore (1.0 t); half the feed passes at the trip
    kg = plant.ore.ore_bulk_density_kg_m3 * plant.volume_m3
    assert plant.feed_trip_holdup_kg == pytest.approx(plant.charge.holdup_at_filling(0.50), rel=1e-12)
    assert plant.feed_trip_width_kg == pytest.approx(0.004 * kg, rel=1e-12)
    assert float(plant.effective_feed_kg_s(70.0, plant.feed_trip_holdup_kg)) == pytest.approx(35.0, rel=1e-12)


def test_bad_settings_raise_input_error(table):
    with pytest.raises(InputError):
        DriveLimits(speed_min_fraction_critical=0.9, speed_max_fraction_critical=0.6)
    with pytest.raises(InputError):
        OreSettings(specific_energy_kWh_t=-1)
    with pytest.raises(InputError):
        NMPCSettings(horizon=0)
    with pytest.raises(InputError):
        NMPCSettings(solver="snopt")
    with pytest.raises(InputError):
        MillPlant(table, DriveLimits(speed_min_fraction_critical=0.4))   # outside the table's speed axis
    with pytest.raises(InputError):
        OreSettings(feed_trip_holdup_kg=-1.0)
    with pytest.raises(InputError):
        EconomicSettings(holdup_min_kg=40e3, holdup_max_kg=10e3)        # an empty band


@pytest.mark.parametrize("model", ["poly", "spline"])
def test_model_continues_along_its_tangent_beyond_the_fit_box(table, model):
    # A speed bound on the edge of the model's box must not put a kink into the NLP (IPOPT then cycles at a
    # solution on the bound): beyond the box the model is its first-order Taylor extension from the edge,
    # so value and gradient are continuous there. The edge is 0.55 for the polynomial (band 0.60 - 0.05)
    # and the table's axis end 0.50 for the spline. (_fP is the table's function of its own filling
    # coordinate, read here at charge filling 0.38.)
    import casadi as ca

    pl = MillPlant(table, model=model)
    edge = pl._poly[0]["boxes"][0][0] if model == "poly" else float(table.axes["speed_fraction_critical"][0])
    s = ca.SX.sym("s")
    f = ca.Function("f", [s], [pl._fP(s, 0.38, 0.2)])
    g = ca.Function("g", [s], [ca.jacobian(pl._fP(s, 0.38, 0.2), s)])
    f_e, g_e = float(f(edge)), float(g(edge + 1e-9))
    assert abs(g_e) > 1e5                                     # power rises with speed: a real slope, W per unit s
    # one-sided AD slopes 1e-9 either side of the edge agree to the second-derivative term (f'' 2e-9 ~ 1e-8 rel)
    assert float(g(edge - 1e-9)) == pytest.approx(g_e, rel=1e-6)
    # and 0.03 beyond it the model is the tangent line, to rounding
    assert float(f(edge - 0.03)) == pytest.approx(f_e - 0.03 * g_e, rel=1e-9)
    # inside the box it is the plain model: the spline equals the table there
    if model == "spline":
        assert float(f(0.7)) == pytest.approx(float(table.evaluate("net_power_W", 0.7, 0.38, 0.2)), rel=1e-9)


def test_the_charge_can_be_given_as_a_filling_on_a_stacked_table(plant):
    """The controller, the EKF and the simulator take a charge filling where a caller has one (a stacked
    table: J = J_B + M / (rho V)), read as the same holdup; the closed-loop frame reports the table's
    filling beside the holdup."""
    from milltwin.mpc import EKF, MillSimulator, NMPC, NMPCSettings

    M = plant.charge.holdup_at_filling(0.40)
    ekf = EKF(plant, filling0=0.40)
    assert ekf.estimate["ore_holdup_kg"] == pytest.approx(M, rel=1e-12)
    assert ekf.estimate["filling_fraction"] == pytest.approx(0.40, rel=1e-12)
    sim = MillSimulator(plant, filling_fraction=0.40)
    assert sim.state["ore_holdup_kg"] == pytest.approx(M, rel=1e-12)
    c1 = NMPC(plant, NMPCSettings(horizon=5))
    c2 = NMPC(plant, NMPCSettings(horizon=5))
    wc = plant.critical_speed_rad_s
    u1 = c1.make_step({"speed_rad_s": 0.75 * wc, "filling_fraction": 0.40, "hardness": 1.0, "liner_state": 0.1})
    u2 = c2.make_step({"speed_rad_s": 0.75 * wc, "ore_holdup_kg": M, "hardness": 1.0, "liner_state": 0.1})
    assert u1 == u2
