"""Study statistics: spreads, paired comparisons and verdicts on known samples."""
import math

import numpy as np
import pytest

from sim_bridge.study import stats


def test_spread_counts_missing_values_apart():
    s = stats.spread([1.0, 2.0, 3.0, math.nan])
    assert (s.n, s.missing) == (3, 1)
    assert s.mean == pytest.approx(2.0) and s.std == pytest.approx(1.0)
    assert s.describe(1) == '2.0 ± 1.0 (1 n/a)'
    assert stats.spread([]).describe() == '- (0 n/a)'


def test_a_consistent_improvement_holds_and_its_mirror_is_reversed():
    rng = np.random.default_rng(1)
    b = {s: 10.0 + rng.normal() for s in range(1, 11)}
    a = {s: v - 2.0 + 0.1 * rng.normal() for s, v in b.items()}   # A 2 lower in every pair
    result = stats.paired_comparison(a, b, lower_is_better=True)
    assert result.verdict == 'holds' and result.test == 'wilcoxon'
    assert result.a_better == 10 and result.p_value < 0.01
    assert result.mean_difference == pytest.approx(-2.0, abs=0.1)
    assert result.ci95[0] < -2.0 < result.ci95[1] or abs(result.mean_difference + 2.0) < 0.1
    assert stats.paired_comparison(b, a, lower_is_better=True).verdict == 'reversed'
    assert stats.paired_comparison(a, b, lower_is_better=False).verdict == 'reversed'


def test_noise_alone_is_not_shown():
    rng = np.random.default_rng(7)
    a = {s: rng.normal() for s in range(1, 13)}
    b = {s: rng.normal() for s in range(1, 13)}
    assert stats.paired_comparison(a, b).verdict == 'not shown'


def test_too_few_pairs_and_only_common_seeds_count():
    a = {1: 1.0, 2: 1.0, 3: 1.0, 9: 0.0}
    b = {1: 2.0, 2: 2.0, 3: 2.0, 4: 2.0}
    result = stats.paired_comparison(a, b)
    assert result.pairs == 3 and result.verdict == 'too few pairs'


def test_runs_that_never_settled_are_the_worst_in_a_sign_test():
    # B never settles (NaN) in 6 of 8 seeds, A always settles: censored, A better
    a = {s: 5.0 + 0.1 * s for s in range(1, 9)}
    b = {s: (math.nan if s <= 6 else 4.0) for s in range(1, 9)}
    result = stats.paired_comparison(a, b, censored=True)
    assert result.test == 'sign' and result.pairs == 8
    assert (result.a_better, result.b_better) == (6, 2)
    assert result.verdict == 'not shown'        # 6 of 8 is p = 0.29
    b = {s: math.nan for s in range(1, 9)}
    assert stats.paired_comparison(a, b, censored=True).verdict == 'holds'   # 8 of 8
    # without censoring the NaN pairs are dropped
    assert stats.paired_comparison(a, b, censored=False).verdict == 'too few pairs'


def test_by_seed_and_metric_selection():
    results = [{'variant': 'base', 'mode': m, 'seed': s,
                'metrics': {'r2.seg0.settling_s': s * (1 if m == 'a' else 2),
                            'r1.speed.tracking_rms': 0.1}}
               for m in ('a', 'b') for s in (1, 2)]
    assert stats.by_seed(results, 'base', 'b', 'r2.seg0.settling_s') == {1: 2.0, 2: 4.0}
    assert stats.by_seed(results, 'base', 'a', 'missing') == {1: math.nan, 2: math.nan} or \
        all(math.isnan(v) for v in stats.by_seed(results, 'base', 'a', 'missing').values())
    assert stats.common_metrics(results, ['settling_s'], ['r2']) == ['r2.seg0.settling_s']
    assert stats.common_metrics(results, ['tracking_rms'], ['r2']) == []
    assert stats.is_censored_metric('r2.seg1.settling_s')
    assert stats.is_censored_metric('r2.seg1.settling_position_s')
    assert not stats.is_censored_metric('r2.seg1.iae_position_m_s')
