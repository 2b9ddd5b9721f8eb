"""Per-robot time series from a rosbag2 MCAP bag (a bag directory or a single .mcap).

Reads with the ``mcap`` reader and the ``mcap_ros2`` decoder directly, only the topics
the figures use. Times are header stamps [s] where the message has a header, else the
log time. Every series is sorted by time. Formation switches are read from
``/parameter_events`` when the bag has it (a virtual_robot's rho/phi/leader changing).
"""
from __future__ import annotations

import math
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Dict, List, Optional

import numpy as np
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory

from formation_base.messages import yaw_from_quaternion

TOPIC = re.compile(r'^/([A-Za-z0-9_]+)/(odom|virtual_odom|formation_error|cmd_vel|cmd_drive|'
                   r'joint_states|cm_state|load_mass)$')
CM_KEYS = ('reference', 'measured', 'e', 's', 'u', 'f1', 'f2', 'g0')
PARAMETER_EVENTS = '/parameter_events'
FORMATION_PARAMETERS = ('rho', 'phi', 'leader')
SWITCH_MERGE_S = 0.5   # followers switched within this window count as one switch [s]


class BagError(RuntimeError):
    """A bag cannot be read; the message names the file."""


@dataclass
class BagSeries:
    """Time series of one bag: ``robots[robot][kind]`` is a dict of equal-length arrays
    with key 't' [s]; kinds are the topic names without the robot prefix, and
    'cm_speed' / 'cm_steering' for the two cm_state axes."""

    path: Path
    robots: Dict[str, Dict[str, Dict[str, np.ndarray]]] = field(default_factory=dict)
    switch_times: List[float] = field(default_factory=list)

    def has(self, robot: str, kind: str) -> bool:
        return kind in self.robots.get(robot, {}) and len(self.robots[robot][kind]['t']) > 0


def mcap_files(path) -> List[Path]:
    """The .mcap files of a bag directory (sorted) or the single file given."""
    path = Path(path)
    if not path.exists():
        raise BagError(f'{path}: no such file or directory')
    if path.is_dir():
        files = sorted(path.glob('*.mcap'))
        if not files:
            raise BagError(f'{path}: bag directory has no .mcap file')
        return files
    return [path]


def _stamp_s(header) -> float:
    return int(header.stamp.sec) + int(header.stamp.nanosec) * 1e-9


def _row(kind: str, msg, log_time_ns: int, robot: str) -> Dict[str, Dict[str, float]]:
    """{series name: {column: value}} for one message."""
    if kind in ('odom', 'virtual_odom'):
        p, tw = msg.pose.pose, msg.twist.twist
        return {kind: {'t': _stamp_s(msg.header), 'x': p.position.x, 'y': p.position.y,
                       'theta': yaw_from_quaternion(p.orientation), 'v': tw.linear.x, 'omega': tw.angular.z}}
    if kind == 'formation_error':
        v = msg.vector
        return {kind: {'t': _stamp_s(msg.header), 'x_e': v.x, 'y_e': v.y, 'theta_e': v.z}}
    if kind in ('cmd_vel', 'cmd_drive'):
        tw = msg.twist
        return {kind: {'t': _stamp_s(msg.header), 'v': tw.linear.x, 'z': tw.angular.z}}
    if kind == 'joint_states':
        names = list(msg.name)
        pos, vel = list(msg.position), list(msg.velocity)
        row = {'t': _stamp_s(msg.header), 'wheel_speed': math.nan, 'steering': math.nan}
        if 'rear_wheel' in names and names.index('rear_wheel') < len(vel):
            row['wheel_speed'] = vel[names.index('rear_wheel')]
        if 'steering' in names and names.index('steering') < len(pos):
            row['steering'] = pos[names.index('steering')]
        return {kind: row}
    if kind == 'load_mass':
        return {kind: {'t': log_time_ns * 1e-9, 'mass': msg.data}}
    if kind == 'cm_state':
        rows = {}
        for status in msg.status:
            axis = status.name.split('/')[-1]
            if axis not in ('speed', 'steering'):
                continue
            values = {kv.key: kv.value for kv in status.values}
            row = {'t': _stamp_s(msg.header)}
            for key in CM_KEYS:
                try:
                    row[key] = float(values.get(key, 'nan'))
                except ValueError:
                    row[key] = math.nan
            rows[f'cm_{axis}'] = row
        return rows
    return {}


def formation_switch_time(event) -> Optional[float]:
    """Stamp [s] of a rcl_interfaces/ParameterEvent that changed a virtual_robot's
    formation (rho, phi or leader), else None."""
    if not event.node.endswith('/virtual_robot'):
        return None
    if not any(p.name in FORMATION_PARAMETERS for p in event.changed_parameters):
        return None
    return int(event.stamp.sec) + int(event.stamp.nanosec) * 1e-9


def merge_switch_times(times) -> List[float]:
    """Sorted switch times, those within SWITCH_MERGE_S of the previous one dropped."""
    merged: List[float] = []
    for t in sorted(times):
        if not merged or t - merged[-1] > SWITCH_MERGE_S:
            merged.append(t)
    return merged


def read_bag(path) -> BagSeries:
    """All plotted series of a bag; BagError naming the file if it cannot be read."""
    files = mcap_files(path)
    collected: Dict[str, Dict[str, List[dict]]] = {}
    switches: List[float] = []
    for file in files:
        try:
            with open(file, 'rb') as stream:
                reader = make_reader(stream, decoder_factories=[DecoderFactory()])
                summary = reader.get_summary()
                if summary is not None:
                    topics = [c.topic for c in summary.channels.values()
                              if TOPIC.match(c.topic) or c.topic == PARAMETER_EVENTS]
                    if not topics:
                        continue
                else:
                    topics = None
                for _, channel, message, decoded in reader.iter_decoded_messages(
                        topics=topics, log_time_order=False):   # sorted below by stamp
                    if channel.topic == PARAMETER_EVENTS:
                        switch = formation_switch_time(decoded)
                        if switch is not None:
                            switches.append(switch)
                        continue
                    match = TOPIC.match(channel.topic)
                    if not match:
                        continue
                    robot, kind = match.groups()
                    for name, row in _row(kind, decoded, message.log_time, robot).items():
                        collected.setdefault(robot, {}).setdefault(name, []).append(row)
        except Exception as error:  # the mcap readers raise many types on a bad file
            raise BagError(f'{file}: not a readable MCAP bag ({type(error).__name__}: '
                           f'{error})') from error
    series = BagSeries(Path(path), switch_times=merge_switch_times(switches))
    for robot, kinds in sorted(collected.items()):
        series.robots[robot] = {}
        for name, rows in kinds.items():
            rows.sort(key=lambda r: r['t'])
            series.robots[robot][name] = {k: np.array([r[k] for r in rows], dtype=float)
                                          for k in rows[0]}
    if not series.robots:
        raise BagError(f'{Path(path)}: no /<robot>/odom, formation_error, ... topics in the bag')
    return series
