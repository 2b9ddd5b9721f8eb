"""FormationTransition: the smooth formation switch both smooth virtual robots share."""
import math

import pytest

from formation_kinematics.transition import FormationTransition


def test_a_switch_waits_for_start_then_glides_within_its_rates():
    formation = FormationTransition(5.0, 0.0, max_rho_rate=1.0, max_phi_rate=0.5)
    formation.switch_to(8.0, -math.pi / 2)
    assert formation.in_transition(0.0) and formation.target == (8.0, -math.pi / 2)
    assert formation.rho(1.0) == 5.0                      # nothing moves before start
    formation.start(1.0, first=False)
    times = [1.0 + 0.01 * k for k in range(2000)]
    rho = [formation.rho(t) for t in times]
    phi = [formation.phi(t) for t in times]
    rates = [(b - a) / 0.01 for a, b in zip(rho, rho[1:])]
    phi_rates = [(b - a) / 0.01 for a, b in zip(phi, phi[1:])]
    assert max(abs(r) for r in rates) <= 1.0 + 1e-6
    assert max(abs(r) for r in phi_rates) <= 0.5 + 1e-6
    assert rho[-1] == pytest.approx(8.0) and phi[-1] == pytest.approx(-math.pi / 2)
    assert not formation.in_transition(times[-1])


def test_the_first_switch_is_a_jump_and_phi_takes_the_short_way():
    formation = FormationTransition(5.0, 0.0, 1.0, 0.5)
    formation.switch_to(6.0, 1.0)
    formation.start(0.0, first=True)                      # nothing has moved yet
    assert (formation.rho(0.0), formation.phi(0.0)) == (6.0, 1.0)
    formation = FormationTransition(5.0, math.radians(170.0), 1.0, 0.5)
    formation.switch_to(5.0, math.radians(-170.0))
    formation.start(0.0, first=False)
    (_, _, _), (phi, phi_rate, _) = formation.state(1.0)
    assert phi_rate > 0.0 and phi > math.radians(170.0)     # through 180 deg, not 0


def test_complete_ends_a_pending_or_running_switch_at_its_target():
    formation = FormationTransition(5.0, 0.0, 1.0, 0.5)
    formation.switch_to(9.0, 0.5)
    formation.start(0.0, first=False)
    assert formation.in_transition(0.5)
    formation.complete()
    assert not formation.in_transition(0.5)
    assert (formation.rho(0.5), formation.phi(0.5)) == (9.0, 0.5)
    formation.switch_to(4.0, 0.0)
    formation.complete()                                  # pending: completed too
    assert formation.state(0.0) == ((4.0, 0.0, 0.0), (0.0, 0.0, 0.0))
