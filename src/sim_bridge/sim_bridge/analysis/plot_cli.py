"""plot_bag: paper-style figures and formation-error metrics from one or more bags.

usage: python -m sim_bridge.analysis.plot_cli BAG [BAG2 ...] --out DIR [--labels cm,pid]
       [--switch-times 60 | --scenario config/sim1_circle/scenario.yaml] [--leader r1]
       [--wheelbase 1.9] [--wheel-radius 0.4]
       python -m sim_bridge.analysis.plot_cli BAG --animate out.gif|out.mp4|frame.png
       [--speed 4] [--fps 15] [--size 800x600] [--frame-at T] [--force]

Writes DIR/paths.png, position_error.png, angle_error.png, inner_loop.png,
cm_parameters.png, load_mass.png (each only if some bag has its data), metrics.csv and
metrics.md (per bag, follower and formation segment: final, peak, RMS position/angle
error and convergence time, from formation_kinematics.metrics). With --animate, a top
view of the run (analysis.animate): a GIF or MP4, or one frame as PNG. Exit code 2 with
one line naming the file when a bag is missing, truncated, corrupt (the bag layer's
BagError) or has nothing to animate, the scenario file cannot be read, or the animation
cannot be written (exists without --force, .mp4 without ffmpeg).
"""
from __future__ import annotations

import argparse
import csv
import dataclasses
import math
import sys
import time
from pathlib import Path
from typing import List, Optional

import yaml
from formation_base.parameters import ConfigError
from formation_kinematics.metrics import (FormationMetrics, summarize_formation_errors,
                                          to_markdown_table)

from sim_bridge.analysis import animation, figures
from sim_bridge.analysis.bagread import merge_switch_times, read_bag, read_terrain
from sim_bridge.bag.errors import BagError

FIGURES = ('paths', 'position_error', 'angle_error', 'inner_loop', 'cm_parameters',
           'load_mass')


def _float_list(text: str) -> List[float]:
    try:
        return [float(v) for v in text.split(',') if v.strip()]
    except ValueError:
        raise argparse.ArgumentTypeError(f'must be comma-separated numbers, got {text!r}')


def _positive(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        value = math.nan
    if not (value > 0 and math.isfinite(value)):
        raise argparse.ArgumentTypeError(f'must be a number > 0, got {text!r}')
    return value


def _size(text: str):
    try:
        return animation.parse_size(text)
    except ValueError as error:
        raise argparse.ArgumentTypeError(str(error))


def parse_args(argv):
    parser = argparse.ArgumentParser(prog='plot_bag', description=__doc__.split('\n')[0])
    parser.add_argument('bags', nargs='+', help='bag directories or .mcap files')
    parser.add_argument('--out', help='output directory of the figures (created); '
                        'required unless --animate')
    parser.add_argument('--labels', help='comma-separated label per bag (default: bag names)')
    parser.add_argument('--switch-times', type=_float_list, default=None,
                        help='formation switch times [s], comma-separated, e.g. 60 (default: '
                        'the events of --scenario, else /parameter_events in the bags)')
    parser.add_argument('--scenario', help='scenario.yaml whose events give the switch times')
    parser.add_argument('--leader', default='r1',
                        help='the formation leader (not a follower in error plots/metrics)')
    parser.add_argument('--wheelbase', type=float, default=1.9, help='l [m]')
    parser.add_argument('--wheel-radius', type=float, default=0.4, help='[m]')
    parser.add_argument('--settle-bound', type=float, default=0.2,
                        help='position error bound for convergence [m]')
    parser.add_argument('--settle-bound-angle', type=float, default=0.035,
                        help='angle error bound for convergence [rad]')
    group = parser.add_argument_group('animation')
    group.add_argument('--animate', metavar='FILE',
                       help='write a top-view animation of the (one) bag: .gif, .mp4 '
                       '(needs ffmpeg) or .png (one frame, at --frame-at)')
    group.add_argument('--speed', type=_positive, default=animation.DEFAULT_SPEED,
                       help='simulated seconds per second of video (default %(default)g)')
    group.add_argument('--fps', type=_positive, default=animation.DEFAULT_FPS,
                       help='frames per second of video (default %(default)g)')
    group.add_argument('--size', type=_size, default=None, metavar='WxH',
                       help='video size in pixels (default 800x600)')
    group.add_argument('--frame-at', type=float, default=None, metavar='T',
                       help='simulation time [s] of the .png frame (default: the end)')
    group.add_argument('--force', action='store_true',
                       help='overwrite an existing animation file')
    args = parser.parse_args(argv)
    if args.out is None and args.animate is None:
        parser.error('give --out DIR (figures) and/or --animate FILE')
    if args.animate is not None and len(args.bags) != 1:
        parser.error(f'--animate takes one bag, got {len(args.bags)}')
    labels = args.labels.split(',') if args.labels else [Path(b).name for b in args.bags]
    if len(labels) != len(args.bags):
        parser.error(f'--labels has {len(labels)} labels for {len(args.bags)} bags')
    args.labels = labels
    if args.switch_times is not None and sorted(args.switch_times) != args.switch_times:
        parser.error(f'--switch-times must be increasing, got {args.switch_times}')
    return args


def scenario_switch_times(path) -> List[float]:
    """Times [s] of the events of a scenario file (scenario.events[*].time); events at
    the same time (one per follower) count once."""
    try:
        with open(path) as stream:
            document = yaml.safe_load(stream) or {}
        events = (document.get('scenario') or {}).get('events') or []
        return merge_switch_times(float(event['time']) for event in events)
    except (OSError, yaml.YAMLError, AttributeError, KeyError, TypeError, ValueError) as error:
        raise ConfigError('--scenario', f'{path}: cannot read the scenario events '
                                        f'({error})') from error


def resolve_switch_times(args, bags) -> List[float]:
    """--switch-times, else the scenario's events, else the bags' /parameter_events."""
    if args.switch_times is not None:
        return args.switch_times
    if args.scenario:
        return scenario_switch_times(args.scenario)
    return merge_switch_times([t for _, bag in bags for t in bag.switch_times])


def metrics_rows(bags, followers, args):
    """(csv rows, {'label robot': [FormationMetrics]}) for every follower of every bag."""
    rows, tables = [], {}
    for (label, bag), bag_path in zip(bags, args.bags):
        for robot in followers:
            if not bag.has(robot, 'formation_error'):
                continue
            e = bag.robots[robot]['formation_error']
            result = summarize_formation_errors(
                e['t'], e['x_e'], e['y_e'], e['theta_e'], switch_times=args.switch_times,
                settle_bound_m=args.settle_bound, settle_bound_rad=args.settle_bound_angle)
            tables[f'{label} {robot}'] = result
            for m in result:
                rows.append({'bag': bag_path, 'label': label, 'robot': robot,
                             **dataclasses.asdict(m)})
    return rows, tables


def _report_progress(done: int, total: int, elapsed_s: float) -> None:
    """frame i/N, %, elapsed on stderr: every frame on a terminal, else every 10 %."""
    line = f'plot_bag: animate: {animation.progress_line(done, total, elapsed_s)}'
    if sys.stderr.isatty():
        print(f'\r{line}', end='\n' if done == total else '', file=sys.stderr, flush=True)
    elif done == total or done == 1 or (10 * done) // total != (10 * (done - 1)) // total:
        print(line, file=sys.stderr, flush=True)


def animate_bag(args) -> int:
    """--animate: one bag to a GIF/MP4/PNG; 2 with one line on any bad input."""
    from sim_bridge.analysis import animate   # matplotlib figures only when asked

    out = Path(args.animate)
    problem = animate.output_problem(out, args.force)
    if problem:
        print(f'plot_bag: {problem}', file=sys.stderr)
        return 2
    try:
        series = read_bag(args.bags[0])
        for warning in series.warnings:
            print(f'plot_bag: warning: {warning}', file=sys.stderr)
        terrain = read_terrain(args.bags[0])
        out.parent.mkdir(parents=True, exist_ok=True)
        started = time.monotonic()
        frames = animate.render(series, terrain, out, speed=args.speed, fps=args.fps,
                                size=args.size or animate.DEFAULT_SIZE,
                                frame_at=args.frame_at, progress=_report_progress)
    except (BagError, animate.AnimationError) as error:
        print(f'plot_bag: {error}', file=sys.stderr)
        return 2
    except OSError as error:
        print(f'plot_bag: cannot write {out}: {error}', file=sys.stderr)
        return 2
    print(f'animation: {out} ({frames} frame{"s" if frames != 1 else ""}, '
          f'{time.monotonic() - started:.1f} s)')
    return 0


def main(argv: Optional[List[str]] = None) -> int:
    args = parse_args(sys.argv[1:] if argv is None else argv)
    if args.animate is not None:
        status = animate_bag(args)
        if status or args.out is None:
            return status
    try:
        bags = [(label, read_bag(path)) for label, path in zip(args.labels, args.bags)]
        for _, bag in bags:
            for warning in bag.warnings:
                print(f'plot_bag: warning: {warning}', file=sys.stderr)
        args.switch_times = resolve_switch_times(args, bags)
    except (BagError, ConfigError) as error:
        print(f'plot_bag: {error}', file=sys.stderr)
        return 2
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    followers = figures._robots_with(bags, 'formation_error', exclude=[args.leader])
    made = {
        'paths': figures.formation_paths(bags, out / 'paths.png'),
        'position_error': figures.position_errors(bags, followers, args.switch_times,
                                                  out / 'position_error.png'),
        'angle_error': figures.angle_errors(bags, followers, args.switch_times,
                                            out / 'angle_error.png'),
        'inner_loop': figures.inner_loop_tracking(bags, args.wheelbase, args.wheel_radius,
                                                  out / 'inner_loop.png'),
        'cm_parameters': figures.identified_parameters(bags, out / 'cm_parameters.png'),
        'load_mass': figures.load_masses(bags, out / 'load_mass.png'),
    }
    for name in FIGURES:
        print(f'{name}: {made[name] if made[name] else "skipped (no data in any bag)"}')
    rows, tables = metrics_rows(bags, followers, args)
    fields = ['bag', 'label', 'robot'] + [f.name for f in dataclasses.fields(FormationMetrics)]
    with open(out / 'metrics.csv', 'w', newline='') as stream:
        writer = csv.DictWriter(stream, fieldnames=fields)
        writer.writeheader()
        writer.writerows(rows)
    switches = ', '.join(f'{t:g}' for t in args.switch_times) or 'none'
    sources = ', '.join(f'{label} = {path}' for label, path in zip(args.labels, args.bags))
    text = (f'# Formation errors\n\nBags: {sources}. Formation switches at t = {switches} s.'
            '\n\n')
    text += to_markdown_table(tables) if tables else 'No follower formation_error in the bags.\n'
    (out / 'metrics.md').write_text(text)
    print(f'metrics: {out / "metrics.csv"}, {out / "metrics.md"} ({len(rows)} rows)')
    return 0


if __name__ == '__main__':
    sys.exit(main())
