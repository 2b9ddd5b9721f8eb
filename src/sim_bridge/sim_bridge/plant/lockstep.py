"""Pure bookkeeping for the plant node: lockstep gate, real-time watchdog, run statistics.

No rclpy here: times are plain numbers (stamps in integer nanoseconds so that t_k + T is
exact; wall times in float seconds from a monotonic clock the caller reads). The node
feeds events in and acts on what these classes answer.
"""
from dataclasses import dataclass, field
import math

POLICIES = ('hold', 'stop')

# Verdicts of LockstepGate.offer
ACCEPTED = 'accepted'
STALE = 'stale'          # stamped before t_k: an answer to an old state, dropped
FUTURE = 'future'        # stamped after t_k: cannot answer a state not yet published
UNKNOWN = 'unknown'      # not one of the plant's robots


def _check_names(robots):
    """Robot names: a non-empty list of distinct non-empty strings."""
    if isinstance(robots, str) or not hasattr(robots, '__iter__'):
        raise ValueError(f'robots must be a list of names, got {robots!r}')
    names = list(robots)
    if not names:
        raise ValueError('robots must name at least one robot')
    for name in names:
        if not isinstance(name, str) or not name:
            raise ValueError(f'robot names must be non-empty strings, got {name!r}')
    duplicates = sorted({n for n in names if names.count(n) > 1})
    if duplicates:
        raise ValueError(f'robots must be distinct, duplicated: {duplicates}')
    return names


def _check_timeout(name, value, allow_zero=False):
    """A timeout [s]: a finite positive float (zero only where allowed)."""
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ValueError(f'{name} must be a number [s], got {value!r}')
    value = float(value)
    if not math.isfinite(value) or value < 0.0 or (value == 0.0 and not allow_zero):
        rule = '>= 0' if allow_zero else '> 0'
        raise ValueError(f'{name} must be finite and {rule} [s], got {value!r}')
    return value


def check_policy(policy):
    """The missing-command policy: 'hold' the last command or 'stop' (brake)."""
    if policy not in POLICIES:
        raise ValueError(f'missing_command_policy must be one of {POLICIES}, got {policy!r}')
    return policy


def period_to_ns(period_s):
    """Control period [s] -> integer nanoseconds; rejects periods not on the ns grid.

    Stamps are k * T_ns so that t_{k+1} - t_k == T exactly in every message.
    """
    period_s = _check_timeout('control_period', period_s)
    period_ns = round(period_s * 1e9)
    if period_ns < 1 or abs(period_ns - period_s * 1e9) > 1e-3:
        raise ValueError(f'control_period must be a whole number of nanoseconds, got {period_s!r}')
    return period_ns


@dataclass
class StepDecision:
    """What to apply for one step: a command per robot, or None meaning brake."""
    stamp_ns: int
    commands: dict
    late: list = field(default_factory=list)       # robots whose command did not come
    newly_late: list = field(default_factory=list)  # ... and were on time the step before
    resumed: list = field(default_factory=list)     # robots on time again after being late


class LockstepGate:
    """Which robots' commands for stamp t_k are in; what to apply when the wait ends.

    Protocol (docs/interfaces.md, Lockstep): the plant publishes the state for t_k and
    calls open(t_k, wall_now); commands arrive through offer(); as soon as ready() the
    plant calls decide() and steps. If timed_out(wall_now) first, decide() fills the late
    robots per the policy ('hold' the last applied command, 'stop' = None = brake).
    A command with the right stamp but unusable content is offered with command=None
    and reject=True: the robot has answered (waiting longer would not help), it keeps
    its last safe command.
    """

    def __init__(self, robots, timeout_s, policy='hold'):
        self._robots = _check_names(robots)
        self._timeout_s = _check_timeout('lockstep_timeout', timeout_s)
        self._policy = check_policy(policy)
        self._held = {name: None for name in self._robots}   # last applied command
        self._pending = {}
        self._late = set()
        self._stamp_ns = None
        self._opened_at = None

    @property
    def robots(self):
        return list(self._robots)

    @property
    def stamp_ns(self):
        """The stamp t_k the gate is waiting for (None before the first open)."""
        return self._stamp_ns

    @property
    def timeout_s(self):
        return self._timeout_s

    @timeout_s.setter
    def timeout_s(self, value):
        self._timeout_s = _check_timeout('lockstep_timeout', value)

    @property
    def policy(self):
        return self._policy

    @policy.setter
    def policy(self, value):
        self._policy = check_policy(value)

    def held(self, robot):
        """The command last applied to robot (None: braked / never commanded)."""
        return self._held[robot]

    def open(self, stamp_ns, wall_now):
        """Start waiting for the commands that answer the state stamped stamp_ns."""
        if not isinstance(stamp_ns, int) or isinstance(stamp_ns, bool):
            raise ValueError(f'stamp_ns must be an int [ns], got {stamp_ns!r}')
        if self._stamp_ns is not None and stamp_ns <= self._stamp_ns:
            raise ValueError(f'stamp_ns must increase: {stamp_ns} after {self._stamp_ns}')
        self._stamp_ns = stamp_ns
        self._opened_at = float(wall_now)
        self._pending = {}

    def offer(self, robot, stamp_ns, command, reject=False):
        """Record robot's command stamped stamp_ns; returns a verdict string.

        reject=True: the message answered t_k but its content was refused; the robot
        counts as answered and keeps its held command.
        """
        if robot not in self._held:
            return UNKNOWN
        if self._stamp_ns is None or stamp_ns < self._stamp_ns:
            return STALE
        if stamp_ns > self._stamp_ns:
            return FUTURE
        if reject:
            self._pending.setdefault(robot, self._held[robot])
        else:
            self._pending[robot] = command   # a repeat for the same stamp replaces
        return ACCEPTED

    def missing(self):
        """Robots whose command for t_k has not arrived, in configured order."""
        return [name for name in self._robots if name not in self._pending]

    def ready(self):
        return self._stamp_ns is not None and not self.missing()

    def deadline(self):
        """Wall time [s] at which the wait for t_k ends."""
        return None if self._opened_at is None else self._opened_at + self._timeout_s

    def timed_out(self, wall_now):
        return self._opened_at is not None and wall_now >= self.deadline()

    def decide(self):
        """The commands to apply for this step (call when ready() or timed_out())."""
        if self._stamp_ns is None:
            raise RuntimeError('decide() before open()')
        late = self.missing()
        commands = {}
        for name in self._robots:
            if name in self._pending:
                commands[name] = self._pending[name]
            elif self._policy == 'hold':
                commands[name] = self._held[name]
            else:
                commands[name] = None
        newly_late = [name for name in late if name not in self._late]
        resumed = [name for name in self._robots if name in self._late and name not in late]
        self._late = set(late)
        self._held.update(commands)
        decision = StepDecision(self._stamp_ns, commands, late, newly_late, resumed)
        self._pending = {}
        self._opened_at = None
        return decision


class CommandWatchdog:
    """Real-time mode: brake a robot whose commands stop for longer than timeout_s.

    A robot that has never sent a command is braked, but not reported as tripped: its
    commands have not stopped, they have not started (the node says so once at start).
    """

    def __init__(self, robots, timeout_s):
        self._robots = _check_names(robots)
        self._timeout_s = _check_timeout('command_timeout', timeout_s)
        self._last = {name: None for name in self._robots}
        self._heard = {name: False for name in self._robots}
        self._tripped = {name: False for name in self._robots}

    @property
    def timeout_s(self):
        return self._timeout_s

    @timeout_s.setter
    def timeout_s(self, value):
        self._timeout_s = _check_timeout('command_timeout', value)

    def note_command(self, robot, wall_now):
        """A valid command arrived; returns True if this ends a tripped episode."""
        if robot not in self._last:
            raise ValueError(f'unknown robot {robot!r}, expected one of {self._robots}')
        self._last[robot] = float(wall_now)
        self._heard[robot] = True
        resumed = self._tripped[robot]
        self._tripped[robot] = False
        return resumed

    def check(self, wall_now):
        """Robots that trip now (each reported once per episode)."""
        tripped = []
        for name in self._robots:
            last = self._last[name]
            if not self._heard[name] or self._tripped[name]:
                continue
            if wall_now - last > self._timeout_s:
                self._tripped[name] = True
                tripped.append(name)
        return tripped

    def braked(self, robot):
        """True if the robot must be braked: never heard from, or tripped."""
        return self._tripped[robot] or not self._heard[robot]


class RunStats:
    """Progress figures: sim time, steps, real-time factor, steps per wall second."""

    def __init__(self, period_ns, wall_start):
        self._period_ns = int(period_ns)
        self._wall_start = float(wall_start)
        self.steps = 0

    def count_step(self):
        self.steps += 1

    def sim_time_s(self):
        return self.steps * self._period_ns * 1e-9

    def summary(self, wall_now):
        wall = max(float(wall_now) - self._wall_start, 1e-9)
        sim = self.sim_time_s()
        return {
            'sim_time_s': sim,
            'steps': self.steps,
            'wall_s': wall,
            'real_time_factor': sim / wall,
            'steps_per_s': self.steps / wall,
        }

    def format(self, wall_now):
        s = self.summary(wall_now)
        return (f"sim time {s['sim_time_s']:.3f} s, {s['steps']} steps, "
                f"real-time factor {s['real_time_factor']:.2f}, "
                f"{s['steps_per_s']:.1f} steps/s")
