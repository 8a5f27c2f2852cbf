"""Single-contact checks of the engine against analytic and reference-ODE values.

Each run uses gravity 0 (gravity would add g * t_c ~ 1 % to the rebound speed) and a time step of about
1/400 of the contact, so the step count resolves the duration to 0.25 %.
"""
import math

import numpy as np
import pytest

from milltwin.dem.contact import (beta_damping_factor, effective_youngs_Pa, hertz_contact_time_s,
                         hertz_damped_contact_time_s, hertz_restitution_for_factor, linear_contact_time_s)

E, NU, RHO, D = 1e8, 0.28, 7800.0, 0.01
R = 0.5 * D
M = RHO * math.pi / 6 * D ** 3
YSTAR = effective_youngs_Pa(E, NU, E, NU)
KN = 1e5


@pytest.mark.parametrize("e", [0.3, 0.5, 0.9])
def test_tsuji_factor_gives_exact_hertz_restitution(e):
    # reference: the dimensionless damped Hertz impact solved by scipy to rtol 1e-11; the engine's
    # damping formula (LIGGGHTS') should give e exactly when the normal force is not clipped
    assert hertz_restitution_for_factor(beta_damping_factor(e)) == pytest.approx(e, abs=1e-6)


def test_dimensionless_hertz_matches_elastic_formula():
    # Johnson's 2.868 (m*^2/(R* Y*^2 v))^(1/5) vs the ODE: same physics, 4 significant digits of 2.868
    assert hertz_damped_contact_time_s(M, R, YSTAR, 1.3, 1.0) == pytest.approx(
        hertz_contact_time_s(M, R, YSTAR, 1.3), rel=2e-4)


def _impact(builders, law, e, speed, target):
    case = builders.one_body_case(law=law, restitution=e, E=E, kn=KN)
    mstar = M if target == "wall" else 0.5 * M
    rstar = R if target == "wall" else 0.5 * R
    if law == "hertz_mindlin":
        t_ref = hertz_damped_contact_time_s(mstar, rstar, YSTAR, speed, e)
    else:
        t_ref = linear_contact_time_s(mstar, KN, e)
    dt = t_ref / 400
    gap = 2e-4
    if target == "wall":
        pos = [(0.0, -0.5 + R + gap, 0.02)]
        vel = [(0.0, -speed, 0.0)]
    else:
        pos = [(-R - gap / 2, 0.0, 0.02), (R + gap / 2, 0.0, 0.02)]
        vel = [(0.5 * speed, 0.0, 0.0), (-0.5 * speed, 0.0, 0.0)]
    sim = builders.make_sim(case, pos, vel, dt=dt)
    n = int((gap / speed + 1.5 * t_ref) / dt)
    samples = sim.run(n, 0.0, sample_every=1)
    contacts = samples[:, 6] if target == "wall" else samples[:, 5]
    duration = contacts.sum() * dt
    if target == "wall":
        e_meas = sim.vel[0, 1] / speed
    else:
        e_meas = (sim.vel[1, 0] - sim.vel[0, 0]) / speed
    return e_meas, duration, t_ref


@pytest.mark.parametrize("law", ["hertz_mindlin", "linear"])
@pytest.mark.parametrize("target", ["wall", "sphere"])
@pytest.mark.parametrize("speed", [0.3, 1.0, 3.0])
def test_normal_impact_restitution_and_duration(builders, law, target, speed):
    e = 0.5
    e_meas, duration, t_ref = _impact(builders, law, e, speed, target)
    # the required bounds are 2 % (restitution) and 5 % (duration); the step resolves the contact to 0.25 % and
    # velocity Verlet's half-step velocity in the dashpot shifts e by ~0.2 %, so 1 % holds with margin
    # (theory: analytic for linear, the damped Hertz ODE for Hertz)
    assert e_meas == pytest.approx(e, rel=0.01)
    assert duration == pytest.approx(t_ref, rel=0.01)


def test_elastic_hertz_duration_follows_johnson(builders):
    for speed in (0.3, 3.0):
        _, duration, _ = _impact(builders, "hertz_mindlin", 1.0, speed, "wall")
        assert duration == pytest.approx(hertz_contact_time_s(M, R, YSTAR, speed), rel=0.05)


def _slope_profile(builders, theta):
    t = math.tan(theta)
    return builders.polygon_profile([(-0.5, 0.2), (0.5, 0.2 - t), (0.5, 0.6), (-0.5, 0.6)])


def test_sliding_down_an_incline_at_the_coulomb_limit(builders):
    # mu below 2/7 tan(theta): the sphere slides, a = g (sin theta - mu cos theta) (spin does not matter)
    theta, mu, g = math.radians(30.0), 0.1, 9.81
    case = builders.one_body_case(mu=mu, restitution=0.5, profile=_slope_profile(builders, theta))
    x0 = -0.3
    ys = 0.2 - (x0 + 0.5) * math.tan(theta)
    n = np.array([math.sin(theta), math.cos(theta)])
    p = np.array([x0, ys]) + (R - 1e-6) * n
    sim = builders.make_sim(case, [(p[0], p[1], 0.02)], [(0, 0, 0)], gravity=g)
    down = np.array([math.cos(theta), -math.sin(theta), 0.0])
    sim.run(int(0.05 / sim.dt), 0.0)                 # contact settles (damped bounce)
    v1, t1 = sim.vel[0] @ down, sim.time_s
    sim.run(int(0.20 / sim.dt), 0.0)
    v2, t2 = sim.vel[0] @ down, sim.time_s
    a = (v2 - v1) / (t2 - t1)
    # required: within 1 %
    assert a == pytest.approx(g * (math.sin(theta) - mu * math.cos(theta)), rel=0.01)


def test_rolling_resistance_deceleration(builders):
    # a sphere rolling without slip on a flat face with constant rolling torque mu_r R |Fn| decelerates at
    # a = mu_r g / (1 + I/(m R^2)) = 5/7 mu_r g
    mu_r, g, v0 = 0.05, 9.81, 0.5
    case = builders.one_body_case(mu=0.5, mu_r=mu_r)
    sim = builders.make_sim(case, [(-0.3, -0.5 + R - 1e-6, 0.02)], [(v0, 0, 0)],
                            omg=[(0, 0, -v0 / R)], gravity=g)
    sim.run(int(0.05 / sim.dt), 0.0)
    v1, t1 = sim.vel[0, 0], sim.time_s
    sim.run(int(0.40 / sim.dt), 0.0)
    v2, t2 = sim.vel[0, 0], sim.time_s
    a = (v1 - v2) / (t2 - t1)
    # 2 %: the rolling torque acts about the contact at lever r - delta, delta/r ~ 1e-3, plus the
    # tangential spring's small oscillation
    assert a == pytest.approx(5.0 / 7.0 * mu_r * g, rel=0.02)
    assert sim.omg[0, 2] == pytest.approx(-sim.vel[0, 0] / R, rel=0.01)    # still rolling, not sliding


def test_a_sliver_of_liner_pushes_from_its_front_face_only(builders):
    # A worn liner can leave a sliver thinner than a particle's overlap. A face only acts on particles whose
    # centre is on its free side: the sliver's back face (its plane 0.98 r behind this particle's centre)
    # must not add a contact with delta ~2 r pushing the particle through the sliver. Expected: exactly the
    # static Hertz force of the front face, F = 4/3 Y* sqrt(R) delta^1.5 along -x (no velocity: no damping).
    w, delta = 2e-5, 1e-4
    prof = builders.polygon_profile([(-0.5, -0.5), (-w / 2, -0.5), (-w / 2, -0.4), (w / 2, -0.4), (w / 2, -0.5),
                                     (0.5, -0.5), (0.5, 0.5), (-0.5, 0.5)])
    case = builders.one_body_case(profile=prof)
    sim = builders.make_sim(case, [(-w / 2 - (R - delta), -0.45, 0.02)], [(0, 0, 0)])
    sim.initial_forces()
    F = 4.0 / 3.0 * YSTAR * math.sqrt(R) * delta ** 1.5
    assert sim.force[0, 0] == pytest.approx(-F, rel=1e-9)
    assert abs(sim.force[0, 1]) < 1e-12 * F
