"""Energy conservation: no damping, no friction, drum at rest -> kinetic + gravitational + elastic constant."""
import numpy as np

from milltwin.dem.case import MillCase


def test_energy_drift_below_0p1_percent_over_1e5_steps(builders):
    d = builders.case_dict(**{
        "contact.pair": [{"materials": ["steel", "steel"], "restitution": 1.0, "sliding_friction": 0.0}],
        "charge": [{"name": "b", "kind": "ball", "material": "steel", "diameter_m": 0.012, "count": 150}],
    })
    case = MillCase.from_dict(d)
    from milltwin.dem.simulation import Simulation

    sim = Simulation(case)
    # potential energy measured from the drum bottom, so the reference is the energy the charge holds
    floor = sim.mass.sum() * sim.gravity * case.radius_m
    assert sim.coord.max() == 0                               # the start lattice has no contacts
    ref = float(np.sum(sim.mass * sim.gravity * sim.pos[:, 1])) + floor
    s = sim.run(100_000, 0.0, sample_every=500)
    total = s[:, 7] + s[:, 8] + s[:, 9] + floor
    drift = np.abs(total - ref).max() / ref
    # the charge falls from its start lattice and bounces elastically for 1e5 steps (many thousand
    # collisions); velocity Verlet keeps the energy error bounded: the required bound is < 0.1 %
    assert s[:, 6].max() > 0 and s[:, 5].max() > 0           # it really collided with liner and itself
    assert drift < 1e-3
