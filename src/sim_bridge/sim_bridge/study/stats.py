"""Statistics of a study: mean and spread per cell, paired comparisons over seeds.

Runs of the same seed in two modes share their noise, load and start (the plant's
noise.seed), so a claim "A gives a lower metric than B" is tested on the paired
differences d_s = A_s - B_s:

- the Wilcoxon signed-rank test (two-sided, scipy.stats.wilcoxon; exact for small n),
  with the mean difference and its 95 % t interval; or, when some runs never settled
  (their settling time is NaN, i.e. longer than the segment: censored), the sign test
  (a binomial test of how often A beat B), which needs only the order of each pair;
- verdict: 'holds' (p < ALPHA, A better), 'reversed' (p < ALPHA, B better), 'not shown'
  (p >= ALPHA), 'too few pairs' (fewer than MIN_PAIRS usable pairs).
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Dict, Mapping, Optional, Sequence

import numpy as np
from scipy import stats as sps

ALPHA = 0.05
MIN_PAIRS = 5


@dataclass(frozen=True)
class Spread:
    """A metric over the seeds of one cell: NaN values (never settled, no data) are
    counted apart, not averaged."""

    n: int            # finite values
    missing: int      # NaN values
    mean: float
    std: float        # sample standard deviation (ddof 1); NaN for n < 2
    median: float

    def describe(self, digits: int = 2) -> str:
        if self.n == 0:
            return f'- ({self.missing} n/a)'
        if abs(self.mean) >= 100.0:
            digits = 0                  # large values: 3 or more significant digits anyway
        text = f'{self.mean:.{digits}f} ± {self.std:.{digits}f}' if self.n > 1 \
            else f'{self.mean:.{digits}f}'
        return text + (f' ({self.missing} n/a)' if self.missing else '')


def spread(values: Sequence[float]) -> Spread:
    v = np.asarray([x for x in values], dtype=float)
    ok = v[np.isfinite(v)]
    return Spread(n=len(ok), missing=int(len(v) - len(ok)),
                  mean=float(np.mean(ok)) if len(ok) else math.nan,
                  std=float(np.std(ok, ddof=1)) if len(ok) > 1 else math.nan,
                  median=float(np.median(ok)) if len(ok) else math.nan)


@dataclass(frozen=True)
class Paired:
    """A paired comparison of A against B over the seeds both have."""

    pairs: int            # seeds in both
    a_better: int         # pairs where A was better
    b_better: int
    mean_difference: float   # mean of A - B over pairs with both finite
    ci95: tuple              # its 95 % t interval
    p_value: float
    test: str                # 'wilcoxon' or 'sign'
    verdict: str

    def describe(self) -> str:
        lo, hi = self.ci95
        if self.verdict == 'too few pairs':
            return f'too few pairs ({self.pairs})'
        return (f'{self.verdict}: A better in {self.a_better} of {self.pairs} pairs, '
                f'mean A − B = {self.mean_difference:.3g} [{lo:.3g}, {hi:.3g}], '
                f'{self.test} p = {self.p_value:.2g}')


def _order(a: float, b: float, lower_is_better: bool) -> int:
    """+1 if A is better, -1 if B is, 0 for a tie; NaN (censored: never settled) is worst."""
    if math.isnan(a) and math.isnan(b):
        return 0
    if math.isnan(a):
        return -1
    if math.isnan(b):
        return 1
    if a == b:
        return 0
    return 1 if (a < b) == lower_is_better else -1


def paired_comparison(a: Mapping[int, float], b: Mapping[int, float],
                      lower_is_better: bool = True, censored: bool = False) -> Paired:
    """A against B, paired by seed. ``censored``: NaN means "worse than any value" (a
    settling time beyond the segment), so such pairs still count, in the sign test."""
    seeds = sorted(set(a) & set(b))
    pairs = [(float(a[s]), float(b[s])) for s in seeds]
    if not censored:
        pairs = [(x, y) for x, y in pairs if math.isfinite(x) and math.isfinite(y)]
    orders = [_order(x, y, lower_is_better) for x, y in pairs]
    a_better, b_better = orders.count(1), orders.count(-1)
    finite = np.array([x - y for x, y in pairs if math.isfinite(x) and math.isfinite(y)])
    mean = float(np.mean(finite)) if len(finite) else math.nan
    if len(finite) > 1:
        half = float(sps.t.ppf(0.975, len(finite) - 1) * np.std(finite, ddof=1)
                     / math.sqrt(len(finite)))
        ci = (mean - half, mean + half)
    else:
        ci = (math.nan, math.nan)
    if len(pairs) < MIN_PAIRS:
        return Paired(len(pairs), a_better, b_better, mean, ci, math.nan, '-', 'too few pairs')
    any_censored = any(not (math.isfinite(x) and math.isfinite(y)) for x, y in pairs)
    if any_censored or not np.any(finite != 0.0):
        test = 'sign'
        decided = a_better + b_better
        p = float(sps.binomtest(a_better, decided, 0.5).pvalue) if decided else 1.0
    else:
        test = 'wilcoxon'
        p = float(sps.wilcoxon(finite).pvalue)
    if p >= ALPHA:
        verdict = 'not shown'
    else:
        verdict = 'holds' if a_better > b_better else 'reversed'
    return Paired(len(pairs), a_better, b_better, mean, ci, p, test, verdict)


def by_seed(results: Sequence[dict], variant: str, mode: str, metric: str) -> Dict[int, float]:
    """{seed: value of ``metric``} of the finished runs of one cell (NaN if missing)."""
    out = {}
    for r in results:
        if r['variant'] == variant and r['mode'] == mode:
            value = r['metrics'].get(metric)
            out[int(r['seed'])] = math.nan if value is None else float(value)
    return out


def is_censored_metric(metric: str) -> bool:
    """Settling times (settling_s, settling_position_s, settling_angle_s) are NaN when the
    error never settled within the segment: censored, not missing."""
    return metric.rsplit('.', 1)[-1].startswith('settling')


def common_metrics(results: Sequence[dict], suffixes: Sequence[str],
                   followers: Optional[Sequence[str]] = None) -> list:
    """The metric keys of the runs that end with one of ``suffixes`` (and belong to the
    followers, if given), in a stable order."""
    keys = sorted({k for r in results for k in r['metrics']})
    chosen = [k for k in keys if any(k.endswith(s) for s in suffixes)]
    if followers:
        chosen = [k for k in chosen if k.split('.')[0] in followers]
    return chosen
