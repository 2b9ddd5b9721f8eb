"""A study's report: ``report.md`` (tables of mean ± std per mode, the verdict of every
claim) and its figures (box plots, error traces with a ±1 sigma band, sweeps, the
identification error over time), from the finished runs' results and traces."""
from __future__ import annotations

import datetime
import json
import math
import os
import platform
import warnings
from pathlib import Path
from typing import List, Optional, Sequence

import matplotlib
matplotlib.use('Agg')
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from sim_bridge.study import stats  # noqa: E402
from sim_bridge.study.runner import result_path, traces_path  # noqa: E402
from sim_bridge.study.spec import StudySpec  # noqa: E402

REPORT = 'report.md'
# Metric families in the tables (key suffixes of sim_bridge.analysis.run_metrics), with
# how they are written.
TABLE_METRICS = (
    ('settling_s', 'settling time, position and angle [s]', 1),
    ('settling_position_s', 'settling time of the position error [s]', 1),
    ('iae_position_m_s', 'IAE of the position error [m s]', 2),
    ('ise_position_m2_s', 'ISE of the position error [m² s]', 2),
    ('peak_position_m', 'peak position error [m]', 2),
    ('iae_angle_rad_s', 'IAE of the angle error [rad s]', 3),
    ('tracking_rms', 'inner-loop tracking RMS', 4),
    ('effort', 'control effort ∫|u| dt', 3),
    ('chattering_tv_per_s', 'chattering: total variation of u per s', 3),
    ('chattering_sign_changes_per_s', 'chattering: sign changes of u per s', 2),
    ('saturation_fraction', 'share of periods with u at its limit', 2),
    ('g0_median_rel_error', 'ĝ0 median relative error (3 s after events left out)', 3),
)
SWEEP_METRICS = ('settling_s', 'iae_position_m_s', 'tracking_rms', 'g0_median_rel_error')


def load_results(spec: StudySpec, out: Path) -> List[dict]:
    """The results of the finished runs of the study as it is now (fingerprints match)."""
    results = []
    for plan in spec.runs():
        path = result_path(out, plan)
        try:
            result = json.loads(path.read_text())
        except (OSError, ValueError):
            continue
        if result.get('fingerprint') == spec.fingerprint(plan):
            results.append(result)
    return results


def _metric_label(key: str) -> str:
    for suffix, label, _ in TABLE_METRICS:
        if key.endswith(suffix):
            return key[: -len(suffix)].rstrip('.') + ': ' + label
    return key


def _digits(key: str) -> int:
    return next((d for suffix, _, d in TABLE_METRICS if key.endswith(suffix)), 3)


def cell_table(spec: StudySpec, results: Sequence[dict], variant: str) -> List[str]:
    """Markdown rows: one metric per row, one mode per column, mean ± std (n/a counted)."""
    keys = stats.common_metrics([r for r in results if r['variant'] == variant],
                                [s for s, _, _ in TABLE_METRICS], spec.followers or None)
    keys = [k for k in keys if '.run.' not in k]      # the segments add up to the run
    lines = ['| metric | ' + ' | '.join(f'`{m}`' for m in spec.modes) + ' |',
             '|---|' + '---:|' * len(spec.modes)]
    for key in keys:
        cells = [stats.spread(list(stats.by_seed(results, variant, m, key).values()))
                 for m in spec.modes]
        if all(c.n == 0 and c.missing == 0 for c in cells):
            continue
        lines.append(f'| {_metric_label(key)} | '
                     + ' | '.join(c.describe(_digits(key)) for c in cells) + ' |')
    return lines


def claim_rows(spec: StudySpec, results: Sequence[dict]) -> List[str]:
    """Markdown rows of the claims table, one per claim and variant (from verdicts)."""
    lines = ['| claim | variant | metric | A | B | A (mean ± std) | B (mean ± std) | verdict |',
             '|---|---|---|---|---|---:|---:|---|']
    for v in verdicts(spec, results):
        d = _digits(v['metric'])
        lines.append(f"| {v['claim']} | {v['variant']} | `{v['metric']}` | `{v['a']}` | "
                     f"`{v['b']}` | {v['a_spread'].describe(d)} | {v['b_spread'].describe(d)} | "
                     f"**{v['paired'].verdict}** ({v['paired'].describe()}) |")
    return lines


def verdicts(spec: StudySpec, results: Sequence[dict]) -> List[dict]:
    """Every claim's paired comparison per variant, for other tools (the README)."""
    out = []
    for claim in spec.claims:
        for variant in spec.variants:
            if claim.variants and variant.name not in claim.variants:
                continue
            a = stats.by_seed(results, variant.name, claim.better, claim.metric)
            b = stats.by_seed(results, variant.name, claim.than, claim.metric)
            paired = stats.paired_comparison(a, b, claim.lower_is_better,
                                             censored=stats.is_censored_metric(claim.metric))
            out.append({'claim': claim.name, 'variant': variant.title, 'metric': claim.metric,
                        'a': claim.better, 'b': claim.than,
                        'a_spread': stats.spread(list(a.values())),
                        'b_spread': stats.spread(list(b.values())), 'paired': paired})
    return out


# ------------------------------------------------------------------------- figures

def _save(fig, path: Path) -> Path:
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def box_plot(spec: StudySpec, results, key: str, path: Path) -> Optional[Path]:
    """One box per (variant, mode) of ``key`` over the seeds; never-settled runs noted."""
    groups, labels = [], []
    for variant in spec.variants:
        for mode in spec.modes:
            values = np.array(list(stats.by_seed(results, variant.name, mode, key).values()))
            if len(values):
                groups.append(values[np.isfinite(values)])
                missing = int(np.sum(~np.isfinite(values)))
                name = mode if len(spec.variants) == 1 else f'{variant.name}\n{mode}'
                labels.append(name + (f'\n({missing} n/a)' if missing else ''))
    if not groups or all(len(g) == 0 for g in groups):
        return None
    fig, ax = plt.subplots(figsize=(max(5.0, 1.3 * len(groups)), 4))
    ax.boxplot(groups, showmeans=True)
    ax.set_xticks(range(1, len(labels) + 1), labels, fontsize=8)
    for i, g in enumerate(groups, start=1):
        ax.plot(np.full(len(g), i) + np.linspace(-0.08, 0.08, len(g)), g, '.', alpha=0.5,
                color='k')
    ax.set_title(_metric_label(key), fontsize=10)
    ax.grid(True, alpha=0.3)
    return _save(fig, path)


def _traces(spec: StudySpec, out: Path, variant: str, mode: str) -> List[dict]:
    found = []
    for plan in spec.runs():
        if plan.variant.name == variant and plan.mode == mode:
            try:
                with np.load(traces_path(out, plan)) as data:
                    found.append({k: data[k] for k in data.files})
            except OSError:
                continue
    return found


def _band(ax, traces, key, color, label):
    runs = [t for t in traces if key in t]
    if not runs:
        return False
    n = min(len(t['t']) for t in runs)
    t = runs[0]['t'][:n]
    values = np.vstack([r[key][:n] for r in runs])
    with np.errstate(invalid='ignore'):
        mean = np.nanmean(values, axis=0)
        std = np.nanstd(values, axis=0)
    ax.plot(t, mean, color=color, label=f'{label} (n = {len(runs)})')
    ax.fill_between(t, mean - std, mean + std, color=color, alpha=0.2)
    return True


def error_traces(spec: StudySpec, out: Path, variant: str, followers, path: Path,
                 what: str = 'position_error_m', ylabel: str = 'position error [m]'):
    """Per follower: each mode's mean over seeds with a ±1 sigma band."""
    if not followers:
        return None
    fig, axes = plt.subplots(len(followers), 1, figsize=(9, 3 * len(followers)), squeeze=False)
    drawn = False
    for ax, robot in zip(axes[:, 0], followers):
        for i, mode in enumerate(spec.modes):
            drawn |= _band(ax, _traces(spec, out, variant, mode), f'{robot}.{what}', f'C{i}',
                           mode)
        ax.set_ylabel(f'{robot} {ylabel}')
        ax.set_xlabel('t [s]')
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=8)
    axes[0, 0].set_title(f'{spec.name}: {variant}, mean ± 1 σ over seeds')
    if not drawn:
        plt.close(fig)
        return None
    return _save(fig, path)


def identification_traces(spec: StudySpec, out: Path, variant: str, robots, path: Path):
    """|ĝ0 − g0| / g0 over time per robot and axis, median over seeds per mode."""
    keys = [(r, a) for r in robots for a in ('speed', 'steering')]
    fig, axes = plt.subplots(len(keys), 1, figsize=(9, 2.6 * len(keys)), squeeze=False)
    drawn = False
    for ax, (robot, axis) in zip(axes[:, 0], keys):
        for i, mode in enumerate(spec.modes):
            runs = [t for t in _traces(spec, out, variant, mode)
                    if f'{robot}.{axis}.g0_rel_error' in t]
            if not runs:
                continue
            n = min(len(t['t']) for t in runs)
            values = np.vstack([t[f'{robot}.{axis}.g0_rel_error'][:n] for t in runs])
            if not np.isfinite(values).any():      # a PID identifies nothing
                continue
            with np.errstate(invalid='ignore'), warnings.catch_warnings():
                warnings.simplefilter('ignore', RuntimeWarning)    # all-NaN instants
                med = np.nanmedian(values, axis=0)
            ax.plot(runs[0]['t'][:n], 100.0 * med, color=f'C{i}', label=f'{mode} (median of {len(runs)})')
            drawn = True
        ax.axhline(10.0, color='k', linestyle=':', linewidth=1, label='10 %')
        ax.set_ylabel(f'{robot} {axis}\n|ĝ0 − g0| / g0 [%]')
        ax.set_ylim(0.0, 60.0)           # [%]; larger errors run off the top
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=8)
    axes[-1, 0].set_xlabel('t [s]')
    if not drawn:
        plt.close(fig)
        return None
    return _save(fig, path)


def sweep_plot(spec: StudySpec, results, key: str, path: Path) -> Optional[Path]:
    """``key`` against the variants' x, mean ± std per mode (a sweep study)."""
    variants = [v for v in spec.variants if v.x is not None]
    if len(variants) < 2:
        return None
    fig, ax = plt.subplots(figsize=(7, 4))
    for i, mode in enumerate(spec.modes):
        xs, means, stds = [], [], []
        for v in variants:
            s = stats.spread(list(stats.by_seed(results, v.name, mode, key).values()))
            if s.n:
                xs.append(v.x)
                means.append(s.mean)
                stds.append(0.0 if math.isnan(s.std) else s.std)
        if xs:
            order = np.argsort(xs)
            ax.errorbar(np.array(xs)[order], np.array(means)[order], yerr=np.array(stds)[order],
                        marker='o', capsize=3, color=f'C{i}', label=mode)
    ax.set_xlabel(spec.x_label or 'x')
    ax.set_title(_metric_label(key), fontsize=10)
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8)
    return _save(fig, path)


# -------------------------------------------------------------------------- report

def _machine() -> str:
    try:
        load = ' '.join(f'{x:.2f}' for x in os.getloadavg())
    except OSError:
        load = 'n/a'
    return (f'{platform.node() or "host"}, {platform.platform()}, Python '
            f'{platform.python_version()}, {os.cpu_count()} CPUs, load average {load}')


def write_report(spec: StudySpec, out: Path, wall_s: Optional[float] = None,
                 runs_failed: int = 0) -> Path:
    """report.md and the figures in ``out``; the path of report.md. With no results here
    an existing report is left as it is (it came from results this checkout lacks)."""
    out = Path(out)
    results = load_results(spec, out)
    if not results and (out / 'report.md').is_file():
        return out / 'report.md'

    followers = list(spec.followers) or sorted(
        {k.split('.')[0] for r in results for k in r['metrics'] if '.seg' in k})
    robots = sorted({k.split('.')[0] for r in results for k in r['metrics']})
    lines = [f'# Study `{spec.name}`', '', spec.description, '',
             f'Generated {datetime.datetime.now().strftime("%Y-%m-%d %H:%M")} by '
             f'`scripts/study.sh {spec.name}` from {len(results)} finished runs of '
             f'{len(spec.runs())} ({spec.seeds} seeds × {len(spec.modes)} modes × '
             f'{len(spec.variants)} variants){f"; {runs_failed} failed" if runs_failed else ""}.',
             f'Scenario `{spec.scenario}`, {spec.duration or "its"} s simulated, lockstep, '
             f'hosting `--compose {spec.compose}`. Machine: {_machine()}.']
    commits = sorted({str(r.get('commit', 'unknown')) for r in results})
    lines.append(f'Code of the runs: {", ".join(commits)} (per run in its result.json).')
    run_wall = sum(float(r.get('wall_s', 0.0)) for r in results)
    lines.append(f'Wall time: the finished runs took {run_wall / 60.0:.1f} min in all (launch '
                 'to evaluated bag, each)' + (f'; the last invocation of the study '
                 f'{wall_s / 60.0:.1f} min.' if wall_s is not None else '.'))
    noise = ', '.join(f'{k} = {v:g}' for k, v in spec.noise.items()) or 'none'
    lines += ['', f'Per run, the plant\'s seeded uncertainty (`noise.seed` = the seed): {noise}'
              + ('; the rough terrain is drawn from the seed too.' if spec.terrain_seed else '.'),
              'Runs of one seed share noise, load and start across modes: comparisons are '
              'paired by seed (Wilcoxon signed-rank test, or the sign test where some runs '
              f'never settled), significance level {stats.ALPHA}.', '']
    if spec.claims:
        lines += ['## Claims', ''] + claim_rows(spec, results) + ['']
    figures = []
    figure_keys = [k for k in stats.common_metrics(
        results, ('settling_s', 'settling_position_s', 'iae_position_m_s'), followers)
        if '.run.' not in k]
    for key in figure_keys:
        figures.append(box_plot(spec, results, key, out / f'box_{key.replace(".", "_")}.png'))
    for key in stats.common_metrics(results, SWEEP_METRICS, None):
        figures.append(sweep_plot(spec, results, key, out / f'sweep_{key.replace(".", "_")}.png'))
    shown_variants = spec.variants if len(spec.variants) <= 3 else \
        (spec.variants[0], spec.variants[len(spec.variants) // 2], spec.variants[-1])
    for variant in shown_variants:
        figures.append(error_traces(spec, out, variant.name, followers,
                                    out / f'errors_{variant.name}.png'))
        figures.append(identification_traces(spec, out, variant.name, robots,
                                             out / f'identification_{variant.name}.png'))
    for variant in spec.variants:
        lines += [f'## {variant.title}: mean ± std over seeds', ''] + \
            cell_table(spec, results, variant.name) + ['']
    shown = [f for f in figures if f is not None]
    if shown:
        lines += ['## Figures', ''] + [f'![{f.stem}]({f.name})' for f in shown] + ['']
    path = out / REPORT
    path.write_text('\n'.join(lines) + '\n')
    return path
