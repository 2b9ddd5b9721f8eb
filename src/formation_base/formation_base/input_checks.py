"""Checks of incoming messages, and a throttled log of what is refused (pure: no rclpy).

Every node checks each input before it pairs or answers it: frames, finite and plausible
values, joint names and array lengths, and a stamp that is neither older than the last
answered one nor far ahead of the node's clock. A check returns None or a ``Refusal``
(a bounded ``rule`` to throttle by, and a ``detail`` naming the field and the value).
Messages are read by duck typing (their fields), so these run without ROS.

Bounds are plausibility limits far beyond anything a robot of this stack does, not
actuator limits: they catch garbage (1e308, a bit flip), not a hard manoeuvre.
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass
from typing import Callable, Dict, Optional, Sequence, Tuple

from formation_base.interfaces import JOINT_NAMES

MAX_POSITION_M = 1e6        # |x|, |y|, |z| of a pose [m]
MAX_SPEED_M_S = 1e3         # |linear| of a twist [m/s]
MAX_RATE_RAD_S = 1e3        # |angular| of a twist [rad/s]
MAX_JOINT_VALUE = 1e9       # |entry| of a JointState array [rad, rad/s, N m]
QUATERNION_NORM_TOLERANCE = 1e-2   # | |q| - 1 | of an orientation
# How far ahead of a node's clock an input's stamp may be [ns]: the plant publishes /clock
# for t before the states stamped t, so a real input is at most one period (a /clock
# message still on its way) ahead; 1 s is the largest control period. A stamp beyond it
# is refused: answered, it would make the node ignore every real stamp up to it
# (formation_base.stamps.LastAnswer) and stall a lockstep run.
MAX_STAMP_LEAD_NS = 1_000_000_000
REFUSAL_LOG_PERIOD_S = 5.0  # at most one log line per (source, rule) this often [s wall]


@dataclass(frozen=True)
class Refusal:
    """Why an input is refused: ``rule`` is one of a few words (the throttling key),
    ``detail`` the sentence for the log (field and value)."""

    rule: str
    detail: str


def stamp_problem(stamp_ns: int, now_ns: int, last_ns: Optional[int],
                  max_lead_ns: int = MAX_STAMP_LEAD_NS) -> Optional[Refusal]:
    """A stamp [ns] older than the last answered one (``last_ns``; equal is a repeat,
    answered again) or more than ``max_lead_ns`` ahead of the node's clock ``now_ns``."""
    if last_ns is not None and stamp_ns < last_ns:
        return Refusal('stale stamp', f'stamp {stamp_ns * 1e-9:.9f} s is older than the last '
                                      f'answered one ({last_ns * 1e-9:.9f} s)')
    if stamp_ns > now_ns + max_lead_ns:
        return Refusal('future stamp', f'stamp {stamp_ns * 1e-9:.9f} s is more than '
                                       f'{max_lead_ns * 1e-9:g} s ahead of this node\'s clock '
                                       f'({now_ns * 1e-9:.9f} s)')
    return None


def _frame_problem(field: str, got: str, expected: str) -> Optional[Refusal]:
    if got != expected:
        return Refusal(field, f'{field} must be {expected!r}, got {got!r}')
    return None


def values_problem(values: Sequence[Tuple[str, float]], bound: float,
                   unit: str) -> Optional[Refusal]:
    """The first of (name, value) pairs that is not finite or beyond +-bound [unit]."""
    for name, value in values:
        if not math.isfinite(value):
            return Refusal('non-finite', f'{name} = {value!r} is not finite')
        if abs(value) > bound:
            return Refusal('out of range', f'{name} = {value!r} is beyond the plausible '
                                           f'+-{bound:g} {unit}')
    return None


def _vector(prefix: str, v) -> Tuple[Tuple[str, float], ...]:
    return ((f'{prefix}.x', v.x), (f'{prefix}.y', v.y), (f'{prefix}.z', v.z))


def odometry_problem(msg, frame_id: str, child_frame_id: str) -> Optional[Refusal]:
    """nav_msgs/Odometry: its frames, a finite plausible pose with a unit quaternion, a
    finite plausible twist (covariances are not read by any node and not checked)."""
    problem = (_frame_problem('header.frame_id', msg.header.frame_id, frame_id)
               or _frame_problem('child_frame_id', msg.child_frame_id, child_frame_id))
    if problem:
        return problem
    pose, twist = msg.pose.pose, msg.twist.twist
    q = pose.orientation
    quaternion = (('pose.orientation.x', q.x), ('pose.orientation.y', q.y),
                  ('pose.orientation.z', q.z), ('pose.orientation.w', q.w))
    problem = (values_problem(_vector('pose.position', pose.position), MAX_POSITION_M, 'm')
               or values_problem(quaternion, 2.0, '')
               or values_problem(_vector('twist.linear', twist.linear), MAX_SPEED_M_S, 'm/s')
               or values_problem(_vector('twist.angular', twist.angular), MAX_RATE_RAD_S,
                                  'rad/s'))
    if problem:
        return problem
    norm = math.sqrt(q.x * q.x + q.y * q.y + q.z * q.z + q.w * q.w)
    if abs(norm - 1.0) > QUATERNION_NORM_TOLERANCE:
        return Refusal('orientation', f'pose.orientation must be a unit quaternion, got norm '
                                      f'{norm!r}')
    return None


def twist_problem(twist) -> Optional[Refusal]:
    """geometry_msgs/Twist: every component finite and plausible."""
    return (values_problem(_vector('twist.linear', twist.linear), MAX_SPEED_M_S, 'm/s')
            or values_problem(_vector('twist.angular', twist.angular), MAX_RATE_RAD_S,
                               'rad/s'))


def twist_stamped_problem(msg, frame_id: str) -> Optional[Refusal]:
    """geometry_msgs/TwistStamped: its frame and a finite plausible twist."""
    return (_frame_problem('header.frame_id', msg.header.frame_id, frame_id)
            or twist_problem(msg.twist))


def robot_name_problem(name: str, robots: Sequence[str], publisher: str) -> Optional[Refusal]:
    """A formation_leader message of ``publisher``: one of ``robots``, not itself."""
    if name not in robots or name == publisher:
        return Refusal('robot name', f'data must name one of {list(robots)} other than '
                                     f'{publisher}, got {name[:40]!r}')
    return None


def joint_state_problem(msg, required: Sequence[str],
                        names: Sequence[str] = JOINT_NAMES) -> Optional[Refusal]:
    """sensor_msgs/JointState: exactly ``names`` (any order, no repeats); each of
    position, velocity, effort empty or one entry per name, those in ``required`` not
    empty; every entry finite and plausible."""
    got = list(msg.name)
    if sorted(got) != sorted(names):
        return Refusal('joint names', f'name must be {list(names)} (any order), got {got}')
    values = []
    for field in ('position', 'velocity', 'effort'):
        array = getattr(msg, field)
        if len(array) != len(got) and (field in required or len(array)):
            return Refusal('array length', f'{field} must have {len(got)} entries (one per '
                                           f'name), got {len(array)}')
        values += [(f'{field}[{got[i]}]', float(v)) for i, v in enumerate(array)]
    return values_problem(values, MAX_JOINT_VALUE, '')


class RefusalLog:
    """Logs refused inputs without flooding: the first refusal of each (source, rule) at
    once, then at most one line per (source, rule) every ``period_s`` of wall time, each
    with the count so far. ``emit(text)`` writes a line (a node's logger)."""

    def __init__(self, emit: Callable[[str], None], period_s: float = REFUSAL_LOG_PERIOD_S,
                 clock: Callable[[], float] = time.monotonic):
        self._emit = emit
        self._period_s = period_s
        self._clock = clock
        self.counts: Dict[Tuple[str, str], int] = {}
        self._logged_at: Dict[Tuple[str, str], float] = {}

    def refuse(self, source: str, refusal: Refusal) -> bool:
        """Count a refusal of an input from ``source`` (a topic, 'parameter <name>');
        True if it was logged now."""
        key = (source, refusal.rule)
        count = self.counts[key] = self.counts.get(key, 0) + 1
        now = self._clock()
        last = self._logged_at.get(key)
        if last is not None and now - last < self._period_s:
            return False
        self._logged_at[key] = now
        self._emit(f'refused {source}: {refusal.detail} [{refusal.rule}; {count} so far]')
        return True
