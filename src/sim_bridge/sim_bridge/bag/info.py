"""``ros2 bag info``-like summary of a bag directory or .mcap file.

usage: python -m sim_bridge.bag.info BAG [--allow-truncated] [--recover NEW_BAG_DIR]
"""
import argparse
import os
import sys
import time

from sim_bridge.bag.errors import BagError
from sim_bridge.bag.reader import open_bag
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


def main(argv=None):
    parser = argparse.ArgumentParser(description='Summarize a rosbag2 MCAP bag.')
    parser.add_argument('bag', help='bag directory or .mcap file')
    parser.add_argument('--allow-truncated', action='store_true',
                        help='summarize what is readable in a file cut short')
    parser.add_argument('--recover', metavar='NEW_BAG_DIR',
                        help='copy every readable message into a new, complete bag')
    args = parser.parse_args(argv)
    try:
        if args.recover:
            info = recover_bag(args.bag, args.recover)
            print(f'recovered {info["message_count"]} messages into {args.recover}')
            args.bag, args.allow_truncated = args.recover, False
        reader = open_bag(args.bag, allow_truncated=args.allow_truncated)
    except BagError as exc:
        print(f'bag_info: {exc}', file=sys.stderr)
        return 1
    print(format_info(reader))
    return 0


if __name__ == '__main__':
    sys.exit(main())
