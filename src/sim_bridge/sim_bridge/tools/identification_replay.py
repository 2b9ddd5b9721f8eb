"""Replay the inner loop's identification on recorded runs, with other settings.

usage: python -m sim_bridge.tools.identification_replay BAG [BAG ...] [--axis speed]
           [--mode torque] [--variants default,forgetting_0.995,...] [--robots r2]

For each bag (recorded with /<robot>/cm_state and /<robot>/model_truth) and robot, the
measured x and applied input of every period are fed to a fresh
``CharacteristicModelIdentifier`` built like the inner loop's, with one setting changed
per variant; its g0 is compared with the plant's truth (median relative error outside
3 s after t = 0 and each formation switch). The variant ``default`` is compared with the
recorded online estimate (printed as a check: 0 on some runs, up to 2 % on others,
not explained yet). This compares identifier settings on the
same data in seconds; the closed loop (the estimate shapes u) is then checked by a study.
"""
from __future__ import annotations

import argparse
import math
import sys
from typing import Dict, List

import numpy as np

from cm_dynamics import defaults
from cm_dynamics.axis_controller import identifier_from_config
from sim_bridge.analysis.bagread import read_bag
from sim_bridge.analysis.run_metrics import median_outside_events, truth_at

EXCLUDE_S = 3.0


def _known_structure(config):
    """Speed axis, torque: the plant is an integrator (f1 = 1, f2 = 0 exactly); only g0
    (and the bias) is identified."""
    return {**config, 'f1_bounds': (1.0 - 1e-12, 1.0 + 1e-12), 'f2_bounds': (-1e-12, 1e-12),
            'f1_init': 1.0, 'f2_init': 0.0}


VARIANTS = {
    'default': lambda c: c,
    'forgetting_0.99': lambda c: {**c, 'forgetting_factor': 0.99},
    'forgetting_0.995': lambda c: {**c, 'forgetting_factor': 0.995},
    'forgetting_0.999': lambda c: {**c, 'forgetting_factor': 0.999},
    'dead_zone_x10': lambda c: {**c, 'dead_zone': 10.0 * c['dead_zone']},
    'dead_zone_x100': lambda c: {**c, 'dead_zone': 100.0 * c['dead_zone']},
    'known_structure': _known_structure,
    'known_structure_0.995': lambda c: {**_known_structure(c), 'forgetting_factor': 0.995},
    'levels': lambda c: {**c, 'with_bias': False},
    'levels_0.995': lambda c: {**c, 'with_bias': False, 'forgetting_factor': 0.995},
    'levels_0.999': lambda c: {**c, 'with_bias': False, 'forgetting_factor': 0.999},
    'prefilter_0.5': lambda c: {**c, 'prefilter_cutoff_hz': 0.5},
    'freeze_when_saturated': lambda c: {**c, 'freeze_when_saturated': True},
    'prefilter_0.5_freeze': lambda c: {**c, 'prefilter_cutoff_hz': 0.5,
                                       'freeze_when_saturated': True},
}


def saturated_periods(cm_row: Dict[str, np.ndarray], config) -> np.ndarray:
    """Whether each period's u was clipped: cm_state's ``saturated`` where the bag has it,
    else u at the config's limits (bags recorded before that key)."""
    flags = np.asarray(cm_row.get('saturated', np.full(len(cm_row['u']), np.nan)), float)
    if np.isfinite(flags).all():
        return flags > 0.5
    u = np.asarray(cm_row['u'], dtype=float)
    tolerance = 1e-9 * max(abs(config['u_min']), abs(config['u_max']))
    return (u <= config['u_min'] + tolerance) | (u >= config['u_max'] - tolerance)


def replay(cm_row: Dict[str, np.ndarray], config, compensation: bool) -> np.ndarray:
    """g0 after each period's update, as the inner loop computes it (axis_controller:
    with ``freeze_when_saturated`` no update while u(k-1) or u(k-2) was clipped)."""
    identifier = identifier_from_config(config)
    x, u, ref = cm_row['measured'], cm_row['u'], cm_row['reference']
    w = u + ref if compensation else u          # the input the identifier regresses
    frozen = saturated_periods(cm_row, config) if config.get('freeze_when_saturated') \
        else np.zeros(len(x), dtype=bool)
    g0 = np.empty(len(x))
    for k in range(len(x)):
        if k >= 2 and not (frozen[k - 1] or frozen[k - 2]):
            identifier.update(x[k], x[k - 1], x[k - 2], w[k - 1], w[k - 2])
        g0[k] = identifier.estimate.g0
    return g0


def median_error(t, g0, truth_row, events) -> float:
    true = truth_at(t, truth_row['t'], truth_row['g0'])
    with np.errstate(invalid='ignore', divide='ignore'):
        rel = np.abs(g0 - true) / np.abs(true)
    return median_outside_events(t, rel, events, EXCLUDE_S)


def main(argv: List[str] = None) -> int:
    parser = argparse.ArgumentParser(prog='identification_replay',
                                     description=__doc__.split('\n')[0])
    parser.add_argument('bags', nargs='+')
    parser.add_argument('--axis', choices=('speed', 'steering'), default='speed')
    parser.add_argument('--mode', choices=defaults.MODES, default='torque')
    parser.add_argument('--robots', default='', help='comma-separated (default: every one)')
    parser.add_argument('--variants', default=','.join(VARIANTS))
    opts = parser.parse_args(argv)
    variants = [v for v in opts.variants.split(',') if v]
    unknown = sorted(set(variants) - set(VARIANTS))
    if unknown:
        print(f'identification_replay: unknown variant(s) {unknown}; known: {sorted(VARIANTS)}',
              file=sys.stderr)
        return 2
    base = defaults.default_axis_config(opts.mode, opts.axis)
    rows = {v: [] for v in variants}
    online = []
    for bag in opts.bags:
        series = read_bag(bag)
        events = [0.0] + list(series.switch_times)
        for robot, kinds in series.robots.items():
            if opts.robots and robot not in opts.robots.split(','):
                continue
            cm, truth = kinds.get(f'cm_{opts.axis}'), kinds.get(f'truth_{opts.axis}')
            if cm is None or truth is None or not np.isfinite(cm['g0']).any():
                continue
            t = cm['t']
            online.append(median_error(t, cm['g0'], truth, events))
            for v in variants:
                g0 = replay(cm, VARIANTS[v](base), opts.mode == 'compensation')
                if v == 'default':
                    gap = float(np.nanmax(np.abs(g0 - cm['g0']) / np.abs(cm['g0'])))
                    print(f'{bag} {robot}: default replay vs the online estimate: max relative '
                          f'difference {gap:.2e}')
                rows[v].append(median_error(t, g0, truth, events))
    if not online:
        print('identification_replay: no robot with cm_state and model_truth on that axis',
              file=sys.stderr)
        return 1
    print(f'\n{opts.axis} axis, {opts.mode} mode: median relative error of g0 over '
          f'{len(online)} robot-runs (median of the runs, [min, max])')
    print(f'  online (recorded)      {100 * np.median(online):6.1f} %  '
          f'[{100 * min(online):.1f}, {100 * max(online):.1f}]')
    for v in variants:
        e = [x for x in rows[v] if not math.isnan(x)]
        if e:
            print(f'  {v:22s} {100 * np.median(e):6.1f} %  [{100 * min(e):.1f}, {100 * max(e):.1f}]')
    return 0


if __name__ == '__main__':
    sys.exit(main())
