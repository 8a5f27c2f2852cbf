"""Wear accumulated by the engine on liner segments against closed forms for one contact."""
import math

import numpy as np
import pytest
from scipy.integrate import quad

from milltwin.dem.case import WearSettings
from milltwin.dem.simulation import wear_rates_m3_s

D = 0.01
R = D / 2
M = 7800.0 * math.pi / 6 * D ** 3


def test_archard_sliding_sphere(builders):
    # a sphere launched without spin slides on a flat face until it rolls: the slip speed u = v + omega R
    # falls at 3.5 mu g, so the shear work until rolling is mu m g u0^2 / (7 mu g) = m u0^2 / 7 and
    # Archard's volume K m u0^2 / 7; rolling afterwards adds (almost) nothing
    from dataclasses import replace

    mu, v0, g, k = 0.3, 1.0, 9.81, 3e-6
    case = builders.one_body_case(mu=mu, restitution=0.5)
    case = replace(case, wear=WearSettings(models=("archard",), archard_k_m3_per_J=k))
    sim = builders.make_sim(case, [(-0.3, -0.5 + R - 2e-6, 0.02)], [(v0, 0, 0)], gravity=g, dt=2e-6)
    sim.run(int(0.02 / sim.dt), 0.0)            # contact settles: no slip yet, v0 kept (frictional start)
    sim.reset_accumulators()
    v_start = sim.vel[0, 0] - sim.omg[0, 2] * -R    # slip velocity at the contact: v + omega_z R
    sim.run(int(0.15 / sim.dt), 0.0)
    assert abs(sim.vel[0, 0] + sim.omg[0, 2] * R) < 1e-3 * v0      # rolling now
    expected = M * v_start ** 2 / 7.0
    worn = wear_rates_m3_s(case, sim.seg_shear_work, sim.seg_finnie)["archard"].sum()
    # 1 %: the required bound; the tangential spring's elastic energy is the only difference
    assert worn == pytest.approx(k * expected, rel=0.01)


@pytest.mark.parametrize("angle_deg", [10.0, 15.0, 30.0])
def test_finnie_single_oblique_impact(builders, angle_deg):
    # frictionless elastic impact: the tangential speed stays, the normal speed falls to zero during the
    # approach while |F| = m |dvn/dt|, so the seed 000 eq. 7 integral becomes
    # 2 c / (p phi K) m * int_0^vn0 u f(atan(u / vt)) du  (f from eq. 6)
    from dataclasses import replace

    v, K, c, phi, hv = 2.0, 2.0, 0.5, 2.0, 500.0
    a = math.radians(angle_deg)
    case = builders.one_body_case(mu=0.0, restitution=1.0)
    case = replace(case, wear=WearSettings(models=("finnie",), liner_hardness_HV=hv, finnie_c=c, finnie_phi=phi,
                                           finnie_force_ratio=K))
    sim = builders.make_sim(case, [(-0.3, -0.5 + R + 1e-4, 0.02)], [(v * math.cos(a), -v * math.sin(a), 0)],
                            dt=1e-6)
    sim.run(int(1.5e-3 / sim.dt), 0.0)

    def f(al):
        return math.sin(2 * al) - 6.0 / K * math.sin(al) ** 2 if math.tan(al) <= K / 6 else K / 6 * math.cos(al) ** 2

    vt, vn0 = v * math.cos(a), v * math.sin(a)
    integral = M * quad(lambda u: u * f(math.atan(u / vt)), 0.0, vn0, limit=200)[0]
    p = 1.5 * hv * 9.80665e6
    expected = 2 * c / (p * phi * K) * integral
    worn = wear_rates_m3_s(case, sim.seg_shear_work, sim.seg_finnie)["finnie"].sum()
    assert sim.vel[0, 1] > 0                                          # it bounced
    # 1 %: the required bound; the step (1e-6 s, ~600 per contact) resolves the approach to better than 0.5 %
    assert worn == pytest.approx(expected, rel=0.01)


def test_wear_by_angle_sums_to_the_segment_total(builders):
    # the same shear work, binned by where the contact is in the lab frame instead of by segment
    from milltwin.dem.case import MillCase
    from milltwin.dem.simulation import simulate

    d = builders.case_dict(**{"numerics.spin_up_revolutions": 0.3, "numerics.measure_revolutions": 0.3})
    d["wear"] = {"models": ["archard", "finnie"], "archard_k_m3_per_J": 3e-6, "liner_hardness_HV": 500.0}
    r = simulate(MillCase.from_dict(d))
    for model in ("archard", "finnie"):
        by_angle = np.sum(r.wear_by_angle[f"wear_{model}_m3_s"])
        assert by_angle == pytest.approx(r.wear_by_model[model]["total_m3_s"], rel=1e-9)
    # the charge rests on the rising side: most wear is below the horizontal, rising side (0..90 deg)
    a = r.wear_by_angle["angle_deg"]
    w = r.wear_by_angle["wear_archard_m3_s"]
    assert w[(a > -90) & (a < 90)].sum() > 0.8 * w.sum()
