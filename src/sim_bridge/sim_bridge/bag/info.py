"""``ros2 bag info``-like summary of a bag directory or .mcap file.

usage: python -m sim_bridge.bag.info BAG [--recover NEW_BAG_DIR]

A damaged bag never gives a traceback: a bag cut short (recorder killed) is summarized as
far as it is readable, with the truncation reported and the recovery command; a
metadata.yaml that is missing or disagrees with the .mcap files is reported and the files
are summarized; anything else (corrupt chunk, not a bag, no such path) is one error line
naming the file, and exit code 1.
"""
import argparse
import os
import sys
import time

from sim_bridge.bag.errors import BagError
from sim_bridge.bag.reader import open_bag, recovery_hint
from sim_bridge.bag.recover import recover_bag


def human_size(num_bytes):
    """Bytes -> '12.3 KiB' style."""
    size = float(num_bytes)
    for unit in ('B', 'KiB', 'MiB', 'GiB'):
        if size < 1024 or unit == 'GiB':
            return f'{size:.1f} {unit}' if unit != 'B' else f'{num_bytes} B'
        size /= 1024
    return f'{size:.1f} GiB'


def _stamp(ns):
    seconds = ns / 1e9
    text = time.strftime('%b %d %Y %H:%M:%S', time.gmtime(seconds))
    return f'{text}.{int(ns % 1_000_000_000) // 1_000_000:03d} UTC ({seconds:.9f})'


def format_info(reader):
    """The info text of an open BagReader."""
    distro = (reader.rosbag2_metadata or {}).get('ros_distro', '')
    lines = [
        f'Files:             {", ".join(os.path.basename(f.path) for f in reader.files)}',
        f'Bag size:          {human_size(reader.size_bytes)}',
        'Storage id:        mcap',
        f'ROS Distro:        {distro or "(unknown)"}',
        f'Duration:          {reader.duration_ns / 1e9:.9f}s',
        f'Start:             {_stamp(reader.start_ns)}',
        f'End:               {_stamp(reader.end_ns)}',
        f'Messages:          {reader.message_count}',
    ]
    if not reader.complete:
        lines.append('Complete:          NO (truncated; '
                     + '; '.join(f.truncation for f in reader.files if f.truncation) + ')')
    topics = sorted(reader.topics.values(), key=lambda t: t.name)
    width = max((len(t.name) for t in topics), default=0)
    for i, t in enumerate(topics):
        head = 'Topic information: ' if i == 0 else ' ' * 19
        lines.append(f'{head}Topic: {t.name:<{width}} | Type: {t.type} | Count: {t.count} | '
                     f'Serialization Format: cdr')
    if not topics:
        lines.append('Topic information: (none)')
    return '\n'.join(lines)


def _report(reader, prefix='bag_info'):
    """Warning lines (stderr) for what was read around: metadata.yaml, truncation."""
    lines = [f'{prefix}: warning: {w}' for w in reader.warnings]
    for path, text in reader.damage:
        lines.append(f'{prefix}: warning: {path}: {text}')
    if not reader.complete:
        lines.append(f'{prefix}: the {reader.message_count} messages before the damage are '
                     f'summarized above; {recovery_hint(reader.path)}')
    return lines


def main(argv=None):
    parser = argparse.ArgumentParser(description='Summarize a rosbag2 MCAP bag.')
    parser.add_argument('bag', help='bag directory or .mcap file')
    parser.add_argument('--allow-truncated', action='store_true',
                        help='(the default now: a bag cut short is summarized as far as it '
                        'is readable)')
    parser.add_argument('--recover', metavar='NEW_BAG_DIR',
                        help='copy every readable message into a new, complete bag')
    args = parser.parse_args(argv)
    try:
        if args.recover:
            info = recover_bag(args.bag, args.recover)
            print(f'recovered {info["message_count"]} messages into {args.recover}')
            for path, text in info['skipped']:
                print(f'skipped: {path}: {text}')
            args.bag = args.recover
        reader = open_bag(args.bag, allow_truncated=True)
    except (BagError, ValueError, OSError) as exc:
        print(f'bag_info: {exc}', file=sys.stderr)
        return 1
    print(format_info(reader))
    for line in _report(reader):
        print(line, file=sys.stderr)
    return 0


if __name__ == '__main__':
    sys.exit(main())
