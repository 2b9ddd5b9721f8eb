"""One finished run of a study -> its metrics and the traces its figures draw."""
from __future__ import annotations

from pathlib import Path
from typing import Dict, Optional, Sequence

import numpy as np

from sim_bridge.analysis.bagread import BagSeries, read_bag
from sim_bridge.analysis.run_metrics import run_metrics
from sim_bridge.study.spec import RunPlan, StudySpec

TRACE_STEP_S = 0.1     # [s] the traces' common time grid
AXES = ('speed', 'steering')


def _on_grid(t_grid, t, values) -> np.ndarray:
    """``values`` at the grid times (linear), NaN outside the samples."""
    ok = np.isfinite(values)
    if ok.sum() < 2:
        return np.full(len(t_grid), np.nan)
    return np.interp(t_grid, t[ok], values[ok], left=np.nan, right=np.nan)


def run_traces(series: BagSeries, followers: Optional[Sequence[str]] = None) -> Dict[str, np.ndarray]:
    """Per follower the position error norm [m] and |theta_e| [rad], per robot and axis
    the relative error of the identified g0 against the plant's truth, on a 0.1 s grid."""
    robots = series.robots
    end = max(float(np.nanmax(d['t'])) for kinds in robots.values() for d in kinds.values()
              if len(d['t']))
    grid = np.arange(0.0, end + 1e-9, TRACE_STEP_S)
    traces = {'t': grid}
    names = followers or [r for r in robots if series.has(r, 'formation_error')]
    for robot in names:
        if not series.has(robot, 'formation_error'):
            continue
        e = robots[robot]['formation_error']
        traces[f'{robot}.position_error_m'] = _on_grid(grid, e['t'], np.hypot(e['x_e'], e['y_e']))
        traces[f'{robot}.angle_error_rad'] = _on_grid(grid, e['t'], np.abs(e['theta_e']))
    for robot in robots:
        for axis in AXES:
            cm, truth = f'cm_{axis}', f'truth_{axis}'
            if not (series.has(robot, cm) and series.has(robot, truth)):
                continue
            g0 = _on_grid(grid, robots[robot][cm]['t'], robots[robot][cm]['g0'])
            true = _on_grid(grid, robots[robot][truth]['t'], robots[robot][truth]['g0'])
            with np.errstate(invalid='ignore', divide='ignore'):
                traces[f'{robot}.{axis}.g0_rel_error'] = np.abs(g0 - true) / np.abs(true)
    return traces


def evaluate_run(spec: StudySpec, plan: RunPlan, where: Path, traces: Path) -> dict:
    """The study runner's evaluation: read the run's bag (in ``where``), write its traces
    to ``traces`` (float32: figures need no more, and the results stay small enough to
    commit), return its metrics (run_metrics' flat dict)."""
    series = read_bag(where / 'bag')
    followers = list(spec.followers) or None
    # t = 0 counts as an event: the first seconds of identification are not judged
    metrics = run_metrics(series, followers=followers, event_times=[0.0])
    np.savez_compressed(traces, **{k: v.astype(np.float32)
                                   for k, v in run_traces(series, followers).items()})
    return {'metrics': metrics, 'switch_times': list(series.switch_times)}
