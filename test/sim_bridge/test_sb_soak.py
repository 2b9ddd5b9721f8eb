"""The soak run's memory figures (sim_bridge.tools.soak, pure parts)."""
import math

from sim_bridge.tools.soak import GROWTH_BOUND_MIB, growth_rows, memory_verdict


def test_growth_is_measured_from_the_first_sample_after_the_warm_up():
    samples = {'plant': [(0.0, 50.0), (60.0, 100.0), (120.0, 110.0), (1920.0, 112.0)],
               'recorder': [(0.0, 40.0), (130.0, float('nan')), (200.0, 41.0)]}
    rows = growth_rows(samples, warm_up_s=100.0)
    assert rows == [('plant', 110.0, 112.0, 2.0, 2.0 / 1800.0 * 3600.0)]   # recorder: 1 sample


def test_the_verdict_holds_the_growth_to_the_bound():
    assert memory_verdict(0.0, 120.0).endswith(': within')
    assert memory_verdict(GROWTH_BOUND_MIB + 0.1, 120.0).endswith(': EXCEEDED')


def test_a_run_within_its_warm_up_has_no_verdict_and_says_why():
    text = memory_verdict(math.nan, 120.0)
    assert text.startswith('not measured') and '120 s warm-up' in text
    assert 'EXCEEDED' not in text and 'within' not in text
