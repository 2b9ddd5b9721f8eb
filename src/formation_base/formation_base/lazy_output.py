"""LazyOutput: a topic only bags and tools read, built once someone listens.

A node's diagnostics stream (the inner loop's ``cm_state``: 20 KeyValues a period) costs
more to build and publish than the node's own control work, and in a run without a bag
or a tool nobody reads it. A LazyOutput takes what the message is built from (a snapshot
of immutable values) and builds and publishes the message only once the publisher has a
matched subscriber. Until then it keeps the last ``depth`` snapshots, the depth of the
publisher's transient-local history, and the first subscriber to match gets them, in
order, before the next message: what DDS's history would have given it. From that moment
on every message is built and published, as a plain publisher would, even if the
subscriber leaves again, so DDS's own history stays continuous for later joiners.

The check is the publisher's matched count, which includes the subscribers of this
process (each has its DDS reader, formation_base.in_process), so a message goes out by
whatever way the publisher uses.
"""
from __future__ import annotations

from collections import deque
from typing import Any, Callable, Deque


class LazyOutput:
    """``publish(snapshot)`` in place of ``publisher.publish(build(snapshot))``."""

    def __init__(self, publisher, build: Callable[[Any], Any], depth: int):
        if depth < 1:
            raise ValueError(f'depth must be at least 1, got {depth}')
        self._publisher = publisher
        self._build = build
        self._pending: Deque[Any] = deque(maxlen=depth)
        self.heard = False      # True once a subscriber matched: every message goes out

    def publish(self, snapshot: Any) -> None:
        if not self.heard:
            if self._publisher.get_subscription_count() == 0:
                self._pending.append(snapshot)
                return
            self.heard = True
            while self._pending:            # the history a late joiner would have got
                self._publisher.publish(self._build(self._pending.popleft()))
        self._publisher.publish(self._build(snapshot))

    @property
    def pending(self) -> int:
        """How many snapshots wait for a first subscriber."""
        return len(self._pending)
