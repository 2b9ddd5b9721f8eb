"""Stamps as exact integer nanoseconds, and pairing inputs by stamp.

Lockstep rests on stamps: t_k = k T exactly, every node answers the inputs stamped t_k
with one output stamped t_k. Integer nanoseconds keep t_{k+1} - t_k == T to the bit.
"""
from __future__ import annotations

import math
from typing import Any, Dict, Optional, Sequence

from builtin_interfaces.msg import Time as TimeMsg

NS_PER_S = 1_000_000_000


def stamp_to_ns(stamp: TimeMsg) -> int:
    """Exact stamp in integer nanoseconds (no float rounding)."""
    return int(stamp.sec) * NS_PER_S + int(stamp.nanosec)


def ns_to_stamp(ns: int) -> TimeMsg:
    sec, nanosec = divmod(int(ns), NS_PER_S)
    return TimeMsg(sec=sec, nanosec=nanosec)


def period_to_ns(period_s: float, name: str = 'control_period') -> int:
    """A period [s] as integer nanoseconds; refuses periods off the nanosecond grid."""
    if isinstance(period_s, bool) or not isinstance(period_s, (int, float)):
        raise ValueError(f'{name} must be a number [s], got {period_s!r}')
    period_s = float(period_s)
    if not math.isfinite(period_s) or period_s <= 0.0 \
            or round(period_s * 1e9) < 1 or abs(round(period_s * 1e9) - period_s * 1e9) > 1e-3:
        raise ValueError(f'{name} must be finite, > 0 and a whole number of nanoseconds '
                         f'[s], got {period_s!r}')
    period_ns = round(period_s * 1e9)
    return period_ns


class StampPairer:
    """Matches messages of several inputs by header stamp.

    ``add(input, stamp_ns, msg)`` returns a dict {input: msg} once every input has a
    message with that stamp, exactly once per stamp; stamps at or before the last
    completed one are ignored (duplicates, re-publications, late arrivals), and partial
    sets older than a completed stamp are dropped.
    """

    MAX_PENDING = 100   # an input that stopped must not make this grow without bound

    def __init__(self, inputs: Sequence[str]):
        self._inputs = tuple(inputs)
        self._pending: Dict[int, Dict[str, Any]] = {}
        self.last_completed_ns: Optional[int] = None

    def add(self, name: str, stamp_ns: int, msg: Any) -> Optional[Dict[str, Any]]:
        if name not in self._inputs:
            raise KeyError(f'unknown input {name!r}; inputs are {self._inputs}')
        if self.last_completed_ns is not None and stamp_ns <= self.last_completed_ns:
            return None
        slot = self._pending.setdefault(stamp_ns, {})
        slot[name] = msg
        if len(slot) < len(self._inputs):
            if len(self._pending) > self.MAX_PENDING:
                del self._pending[min(self._pending)]
            return None
        self.last_completed_ns = stamp_ns
        for old in [s for s in self._pending if s <= stamp_ns]:
            del self._pending[old]
        return slot

    def reset(self) -> None:
        self._pending.clear()
        self.last_completed_ns = None


class LastAnswer:
    """The messages a node published for the stamp it answered last, to send again.

    A node answers each stamp once. When an input arrives again with that same stamp,
    its answer was lost somewhere down the chain (a link whose discovery match completed
    just after the message went out): the plant, waiting, publishes its state again, and
    each node that had answered sends the very same messages again, so the repeat travels
    down to the node that missed it; nodes that had the answer ignore it. Older stamps
    get nothing.
    """

    def __init__(self):
        self.stamp_ns: Optional[int] = None
        self._sent: tuple = ()

    def publish(self, stamp_ns: int, *sent) -> None:
        """Publish ``(publisher, message)`` pairs as the answer to ``stamp_ns``."""
        self.stamp_ns = stamp_ns
        self._sent = sent
        for publisher, message in sent:
            publisher.publish(message)

    def publish_also(self, publisher, message, stamp_ns: Optional[int] = None) -> None:
        """Publish one more message as part of the last answer: what only bags and tools
        read, built after the chain's own output is on its way. With ``stamp_ns`` (the
        answer it belongs to), a message built after a later answer went out is published
        but not sent again with that later answer."""
        if stamp_ns is None or stamp_ns == self.stamp_ns:
            self._sent += ((publisher, message),)
        publisher.publish(message)

    def resend(self, stamp_ns: int) -> bool:
        """Publish the last answer again if ``stamp_ns`` is its stamp; True if so."""
        if self.stamp_ns is None or stamp_ns != self.stamp_ns:
            return False
        for publisher, message in self._sent:
            publisher.publish(message)
        return True
