"""Real time: Python's cyclic garbage collector held off while the plant steps.

Why (measured; docs/design.md, Real time): hosted
together, the in-process bus keeps the last messages of every transient-local topic for
late joiners (formation_base.in_process). Each step then allocates new messages and frees
the oldest, which left the young generation long before, so CPython's trigger (the count
of allocations minus deallocations) barely moves while the young generation fills: 10
robots all in one held about 40 000 young objects when a collection finally came, every
5.5 s, and it took 8-15 ms inside a 25 ms period, the longest step of each stretch.

While the plant steps in real time the collector is off, after one full collection and
``gc.freeze()`` (what start-up built is never looked at again). Reference counting still
frees every object that is not in a reference cycle, and stepping makes none that outlive
a step (measured: 0 found in 1200 collections over 30 s of 10 robots all in one). When
the run ends the collector is on again and one full collection runs; the plant logs what
it found, so a change that starts leaking cycles shows in every real-time run's log.
"""
from __future__ import annotations

import gc
import time
from typing import Optional


class CollectorHold:
    """gc off from ``hold()`` to ``release()``; the collector's own state restored."""

    def __init__(self):
        self.held = False
        self._was_enabled = False
        self._since = 0.0       # [s monotonic] when the hold began

    def hold(self) -> None:
        """Collect start-up's garbage, freeze what is left and turn automatic collection
        off (idempotent): what release() finds is what was made while held."""
        if self.held:
            return
        self._was_enabled = gc.isenabled()
        gc.collect()
        gc.freeze()
        gc.disable()
        self.held = True
        self._since = time.monotonic()

    def release(self) -> Optional[str]:
        """Collection as it was, one full collection now; a line saying what it found
        (None if nothing was held)."""
        if not self.held:
            return None
        self.held = False
        held_s = time.monotonic() - self._since
        gc.unfreeze()
        if self._was_enabled:
            gc.enable()
        start = time.perf_counter()
        found = gc.collect()
        took_ms = (time.perf_counter() - start) * 1e3
        return (f'garbage collector held off for {held_s:.1f} s of stepping; the full '
                f'collection after it found {found} unreachable objects ({took_ms:.0f} ms)')
