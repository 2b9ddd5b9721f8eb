"""Per-robot time series from a rosbag2 MCAP bag (a bag directory or a single .mcap).

Reads through the project's bag reader (``sim_bridge.bag``: validated files, metadata.yaml
honoured, rclpy's deserializer), only the topics the figures use; a bad bag raises its
``BagError``. Times are header stamps [s] where the message has a header, else the
log time. Every series is sorted by time. Formation switches are read from
``/parameter_events`` when the bag has it (a virtual_robot's rho/phi/leader changing),
each follower's leader from ``/<robot>/formation_leader``. ``read_terrain`` gives the
terrain features (canyon walls, friction patches) of ``/plant/markers``.
"""
from __future__ import annotations

import math
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Dict, List, Optional, Tuple

import numpy as np
from visualization_msgs.msg import Marker

from formation_base.messages import yaw_from_quaternion
from sim_bridge.bag.errors import BagError, BagFormatError
from sim_bridge.bag.reader import decode, open_bag

TOPIC = re.compile(r'^/([A-Za-z0-9_]+)/(odom|virtual_odom|formation_error|cmd_vel|cmd_drive|'
                   r'joint_states|cm_state|load_mass|model_truth)$')
CM_KEYS = ('reference', 'measured', 'e', 's', 'u', 'f1', 'f2', 'g0', 'saturated')
TRUTH_KEYS = ('f1', 'f2', 'g0', 'g1')   # the plant's true characteristic model, per axis
LEADER_TOPIC = re.compile(r'^/([A-Za-z0-9_]+)/formation_leader$')
PARAMETER_EVENTS = '/parameter_events'
MARKERS = '/plant/markers'
FORMATION_PARAMETERS = ('rho', 'phi', 'leader')
SWITCH_MERGE_S = 0.5   # followers switched within this window count as one switch [s]


@dataclass
class BagSeries:
    """Time series of one bag: ``robots[robot][kind]`` is a dict of equal-length arrays
    with key 't' [s]; kinds are the topic names without the robot prefix, and
    'cm_speed' / 'cm_steering' for the two cm_state axes, 'truth_speed' /
    'truth_steering' for the two model_truth axes (the plant's true f1, f2, g0, g1)."""

    path: Path
    robots: Dict[str, Dict[str, Dict[str, np.ndarray]]] = field(default_factory=dict)
    switch_times: List[float] = field(default_factory=list)
    warnings: List[str] = field(default_factory=list)   # the reader's, e.g. metadata.yaml
    # per follower: [(log time [s], leader robot)], from /<robot>/formation_leader
    leaders: Dict[str, List[Tuple[float, str]]] = field(default_factory=dict)

    def has(self, robot: str, kind: str) -> bool:
        return kind in self.robots.get(robot, {}) and len(self.robots[robot][kind]['t']) > 0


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
        return _axis_rows(msg, 'cm', CM_KEYS)
    if kind == 'model_truth':
        return _axis_rows(msg, 'truth', TRUTH_KEYS)
    return {}


def _axis_rows(msg, prefix: str, keys) -> Dict[str, Dict[str, float]]:
    """{'<prefix>_speed': row, '<prefix>_steering': row} of a DiagnosticArray with one
    status per axis (name ending in /speed or /steering); a missing or unreadable value
    is NaN, so one bad key does not lose the row."""
    rows = {}
    for status in msg.status:
        axis = status.name.split('/')[-1]
        if axis not in ('speed', 'steering'):
            continue
        values = {kv.key: kv.value for kv in status.values}
        row = {'t': _stamp_s(msg.header)}
        for key in keys:
            try:
                row[key] = float(values.get(key, 'nan'))
            except ValueError:
                row[key] = math.nan
        rows[f'{prefix}_{axis}'] = row
    return rows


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


def _decoded(bag, message):
    try:
        return decode(message.type_name, message.data)
    except BagError:
        raise
    except Exception as error:  # noqa: BLE001 - rclpy raises several types on bad CDR
        raise BagFormatError(f'{bag.path}: cannot decode a {message.type_name} message on '
                             f'{message.topic} ({type(error).__name__}: {error})') from error


def read_bag(path) -> BagSeries:
    """All plotted series of a bag; BagError naming the file if it cannot be read."""
    bag = open_bag(path)
    topics = [t for t in bag.topics
              if TOPIC.match(t) or LEADER_TOPIC.match(t) or t == PARAMETER_EVENTS]
    collected: Dict[str, Dict[str, List[dict]]] = {}
    switches: List[float] = []
    leaders: Dict[str, List[Tuple[float, str]]] = {}
    for message in bag.messages(topics) if topics else ():   # sorted below by stamp
        decoded = _decoded(bag, message)
        if LEADER_TOPIC.match(message.topic):
            follower = LEADER_TOPIC.match(message.topic).group(1)
            leaders.setdefault(follower, []).append((message.log_time_ns * 1e-9, decoded.data))
            continue
        if message.topic == PARAMETER_EVENTS:
            switch = formation_switch_time(decoded)
            if switch is not None:
                switches.append(switch)
            continue
        robot, kind = TOPIC.match(message.topic).groups()
        for name, row in _row(kind, decoded, message.log_time_ns, robot).items():
            collected.setdefault(robot, {}).setdefault(name, []).append(row)
    series = BagSeries(Path(path), switch_times=merge_switch_times(switches),
                       warnings=list(bag.warnings),
                       leaders={r: sorted(v) for r, v in sorted(leaders.items())})
    for robot, kinds in sorted(collected.items()):
        series.robots[robot] = {}
        for name, rows in kinds.items():
            rows.sort(key=lambda r: r['t'])
            # A node sends its answer again, unchanged, for a repeated state: keep one.
            rows = [r for i, r in enumerate(rows) if i == 0 or r['t'] != rows[i - 1]['t']]
            series.robots[robot][name] = {k: np.array([r[k] for r in rows], dtype=float)
                                          for k in rows[0]}
    if not series.robots:
        raise BagError(f'{Path(path)}: no /<robot>/odom, formation_error, ... topics in the bag')
    return series


@dataclass(frozen=True)
class TerrainBox:
    """A terrain feature seen from above: a box [m] at (x, y) turned by yaw [rad], with its
    marker colour (r, g, b, a in 0..1)."""

    x: float
    y: float
    yaw: float
    length: float
    width: float
    rgba: Tuple[float, float, float, float]


def terrain_boxes(marker_array) -> List[TerrainBox]:
    """The terrain boxes of one visualization_msgs/MarkerArray of the plant: every added
    CUBE except the robot bodies (a body is the cube a TEXT_VIEW_FACING name label of the
    same namespace follows, as the plant publishes them)."""
    markers = [m for m in marker_array.markers if m.action == Marker.ADD]
    labelled = {(m.ns, m.id - 1) for m in markers if m.type == Marker.TEXT_VIEW_FACING}
    out = []
    for m in markers:
        if m.type != Marker.CUBE or (m.ns, m.id) in labelled:
            continue
        out.append(TerrainBox(m.pose.position.x, m.pose.position.y,
                              yaw_from_quaternion(m.pose.orientation), m.scale.x, m.scale.y,
                              (m.color.r, m.color.g, m.color.b, m.color.a)))
    return out


def read_terrain(path) -> List[TerrainBox]:
    """Terrain features of the bag's first /plant/markers message (they do not move);
    [] when the bag has no markers. BagError if the bag cannot be read."""
    bag = open_bag(path)
    if MARKERS not in bag.topics:
        return []
    for message in bag.messages([MARKERS]):
        return terrain_boxes(_decoded(bag, message))
    return []
