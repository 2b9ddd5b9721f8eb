"""Real time: how fast and how reliably each robot's chain answers the plant's states.

Measured by the plant itself, so nothing outside the run has to listen to the chains (a
listener in another process would make a composed process send every message it hears
through DDS: formation_base.in_process). A state goes out to a robot (its odom), the
robot's chain answers with a command stamped like that state; the *latency* is the wall
time from the plant handing the state over to the plant's command callback running with
the answer. An answer is *late* when it did not come before the robot's next state went
out (that state's step used the robot's previous command). A *late tick* is a step more
than LATE_TICK_PERIODS control periods after the one before (the plant overran). *Missed
periods* are the whole control periods of the window in which the plant made no step
(the wall time covers more periods than there were steps): delays that build up over
several steps make the timer skip a period although no gap reaches LATE_TICK_PERIODS.

The figures count from the first state sent after every robot has answered once: the
start-up (nodes starting, discovery) is left out. Pure: wall times are given in [ns].
"""
from __future__ import annotations

from typing import Dict, Iterable, Optional

import numpy as np

from sim_bridge.plant.lockstep import LATE_TICK_PERIODS

EVERY_ROBOT_ANSWERED = 'real time: every robot has answered'   # the plant's log line
BIN_MS = 0.05                # [ms] latency histogram resolution
MAX_BINNED_MS = 500.0        # [ms] longer latencies share the last bin (the max is exact)
KEPT_STATES = 8              # states per robot whose send time is kept for late answers


class AnswerTiming:
    """Latency [ms] and late answers per robot, late ticks and the real-time factor."""

    def __init__(self, robots: Iterable[str], period_ns: int):
        self.robots = tuple(robots)
        if not self.robots:
            raise ValueError('AnswerTiming needs at least one robot')
        if period_ns <= 0:
            raise ValueError(f'period_ns must be > 0, got {period_ns}')
        self._period_ns = int(period_ns)
        self._heard = set()
        self._sent: Dict[str, Dict[int, int]] = {r: {} for r in self.robots}  # stamp -> wall
        self._answered: Dict[str, bool] = {r: True for r in self.robots}   # the latest state
        self._histogram = np.zeros(int(MAX_BINNED_MS / BIN_MS) + 1, dtype=np.int64)
        self.answers = 0
        self.late_answers = 0       # states whose answer was not in before the next state
        self.states = 0             # states sent (per robot) while counting
        self.ticks = 0
        self.late_ticks = 0
        self.max_latency_ms = 0.0
        self._first: Optional[tuple] = None     # (stamp [ns], wall [ns]) of the first step
        self._last: Optional[tuple] = None

    @property
    def counting(self) -> bool:
        """True from the first state sent after every robot answered."""
        return self._first is not None

    @property
    def every_robot_answered(self) -> bool:
        """True once every robot has answered a state (every chain is connected)."""
        return len(self._heard) == len(self.robots)

    def states_sent(self, stamp_ns: int, sent_wall_ns: Dict[str, int]) -> None:
        """One step's states went out: robot -> the wall time its state was handed over."""
        if not self.counting and not self.every_robot_answered:
            return
        wall = min(sent_wall_ns.values())
        if self._last is not None:
            self.ticks += 1
            if wall - self._last[1] > LATE_TICK_PERIODS * self._period_ns:
                self.late_ticks += 1
        else:
            self._first = (int(stamp_ns), wall)
        self._last = (int(stamp_ns), wall)
        for robot, sent in sent_wall_ns.items():
            if not self._answered[robot]:
                self.late_answers += 1
            self._answered[robot] = False
            self.states += 1
            kept = self._sent[robot]
            kept[int(stamp_ns)] = int(sent)
            if len(kept) > KEPT_STATES:
                del kept[min(kept)]

    def answer_received(self, robot: str, stamp_ns: int, wall_ns: int) -> None:
        """A valid command from robot answering the state stamped stamp_ns arrived."""
        if robot not in self._sent:
            raise ValueError(f'unknown robot {robot!r}, expected one of {self.robots}')
        self._heard.add(robot)
        sent = self._sent[robot].pop(int(stamp_ns), None)
        if sent is None:            # before counting began, a repeat, or too old
            return
        if self._last is not None and int(stamp_ns) == self._last[0]:
            self._answered[robot] = True
        latency_ms = (int(wall_ns) - sent) * 1e-6
        self.answers += 1
        self.max_latency_ms = max(self.max_latency_ms, latency_ms)
        self._histogram[min(int(max(latency_ms, 0.0) / BIN_MS),
                            len(self._histogram) - 1)] += 1

    def latency_percentile_ms(self, q: float) -> float:
        """The q-th percentile [ms] of the latencies (to BIN_MS; NaN before any)."""
        if not self.answers:
            return float('nan')
        rank = int(np.searchsorted(np.cumsum(self._histogram), q / 100.0 * self.answers))
        return min((rank + 0.5) * BIN_MS, self.max_latency_ms)

    def figures(self) -> dict:
        """Everything counted so far ({} before counting began): window_s [s wall],
        real_time_factor, ticks, late_ticks, missed_periods, states, answers, late_answers,
        latency_median_ms, latency_p99_ms, latency_max_ms."""
        if self._first is None:
            return {}
        wall_ns = self._last[1] - self._first[1]
        wall_s = wall_ns * 1e-9
        sim_s = (self._last[0] - self._first[0]) * 1e-9
        return {'window_s': wall_s,
                'real_time_factor': sim_s / wall_s if wall_s > 0 else float('nan'),
                'ticks': self.ticks, 'late_ticks': self.late_ticks,
                'missed_periods': max(0, wall_ns // self._period_ns - self.ticks),
                'states': self.states, 'answers': self.answers,
                'late_answers': self.late_answers,
                'latency_median_ms': self.latency_percentile_ms(50.0),
                'latency_p99_ms': self.latency_percentile_ms(99.0),
                'latency_max_ms': self.max_latency_ms}

    def format(self) -> str:
        """One line for the plant's log; '' before counting began."""
        f = self.figures()
        if not f:
            return ''
        return (f"answers over {f['window_s']:.1f} s since every robot answered: "
                f"odom->command median {f['latency_median_ms']:.2f} ms, p99 "
                f"{f['latency_p99_ms']:.2f} ms, max {f['latency_max_ms']:.1f} ms; "
                f"{f['late_answers']} of {f['states']} late; {f['late_ticks']} late ticks "
                f"of {f['ticks']}; {f['missed_periods']} periods missed; real-time factor "
                f"{f['real_time_factor']:.3f}")
