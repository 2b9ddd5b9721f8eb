"""Pure bookkeeping for the plant node: lockstep gate, run phase, real-time watchdog, run
statistics.

No rclpy here: times are plain numbers (stamps in integer nanoseconds so that t_k + T is
exact; wall times in float seconds from a monotonic clock the caller reads). The node
feeds events in and acts on what these classes answer.
"""
from dataclasses import dataclass, field
import math


POLICIES = ('wait', 'hold', 'stop')
DEFAULT_POLICY = 'wait'
DEFAULT_STALL_TIMEOUT_S = 30.0
EXIT_STALLED = 3           # the plant's exit code when a run stalls (a robot did not answer)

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


class LockstepStall(RuntimeError):
    """The wait policy was asked to step without every robot's command."""


def check_policy(policy):
    """The missing-command policy: 'wait' for every command (the default), or step
    without a late robot's command after lockstep_timeout: 'hold' its last command or
    'stop' (brake) it."""
    if policy not in POLICIES:
        raise ValueError(f'missing_command_policy must be one of {POLICIES}, got {policy!r}')
    return policy


def check_stall_timeout(value):
    """The stall limit [s of wall time]: finite and > 0."""
    return _check_timeout('stall_timeout', value)


MAX_REAL_TIME_FACTOR = 1000.0   # the plant's max_real_time_factor, and --max-rtf, at most


def format_stamp(stamp_ns):
    """Stamp [ns] -> exact decimal seconds, e.g. 1250000000 -> '1.25', 0 -> '0'."""
    sec, frac = divmod(int(stamp_ns), 1_000_000_000)
    text = f'{sec}.{frac:09d}'.rstrip('0').rstrip('.')
    return text


def parse_stamp(text):
    """Inverse of format_stamp: exact decimal seconds -> integer nanoseconds."""
    text = text.strip()
    sec, _, frac = text.partition('.')
    if not sec.isdigit() or (frac and not frac.isdigit()) or len(frac) > 9:
        raise ValueError(f'not a stamp in seconds: {text!r}')
    return int(sec) * 1_000_000_000 + int((frac or '0').ljust(9, '0'))


@dataclass
class StepDecision:
    """What to apply for one step: a command per robot, or None meaning brake."""
    stamp_ns: int
    commands: dict
    late: list = field(default_factory=list)       # robots whose command did not come
    newly_late: list = field(default_factory=list)  # ... and were on time the step before
    resumed: list = field(default_factory=list)     # robots on time again after being late


@dataclass(frozen=True)
class Stall:
    """The plant waited stall_timeout for the commands answering stamp_ns; robots did
    not answer."""
    stamp_ns: int
    robots: tuple
    waited_s: float

    def describe(self):
        t = format_stamp(self.stamp_ns)
        return (f'no command stamped {t} s from {", ".join(self.robots)} after '
                f'{self.waited_s:.1f} s of wall time')


class LockstepGate:
    """Which robots' commands for stamp t_k are in; what to apply when the wait ends.

    Protocol (docs/interfaces.md, Lockstep): the plant publishes the state for t_k and
    calls open(t_k, wall_now); commands arrive through offer(); as soon as ready() the
    plant calls decide() and steps.

    Policy 'wait' (the default): the plant never steps without every command; if
    stalled(wall_now) (stall_timeout passed with a robot missing) the run ends, stall()
    names the missing robots, and decide() refuses to step (LockstepStall).
    Policies 'hold' / 'stop': if timed_out(wall_now) (lockstep_timeout passed), decide()
    fills the late robots ('hold' the last applied command, 'stop' = None = brake) and
    the step is recorded in late_steps.

    A command with the right stamp but unusable content is offered with command=None
    and reject=True: the robot has answered (waiting longer would not help), it keeps
    its last safe command.
    """

    def __init__(self, robots, timeout_s, policy=DEFAULT_POLICY,
                 stall_timeout_s=DEFAULT_STALL_TIMEOUT_S):
        self._robots = _check_names(robots)
        self._timeout_s = _check_timeout('lockstep_timeout', timeout_s)
        self._stall_s = check_stall_timeout(stall_timeout_s)
        self._policy = check_policy(policy)
        self._held = {name: None for name in self._robots}   # last applied command
        self._pending = {}
        self._late = set()
        self._stamp_ns = None
        self._opened_at = None
        self.late_steps = []     # [(stamp_ns, (late robots, ...))], every late step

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
    def stall_timeout_s(self):
        return self._stall_s

    @stall_timeout_s.setter
    def stall_timeout_s(self, value):
        self._stall_s = check_stall_timeout(value)

    @property
    def policy(self):
        return self._policy

    @policy.setter
    def policy(self, value):
        self._policy = check_policy(value)

    @property
    def waits(self):
        """True if the gate never steps without every command (policy 'wait')."""
        return self._policy == 'wait'

    @property
    def is_open(self):
        return self._opened_at is not None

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
        """Every command for t_k is in (and the gate is waiting: between decide() and
        the next open() nothing is ready, so a repeated command cannot step twice)."""
        return self._opened_at is not None and not self.missing()

    def waited_s(self, wall_now):
        """Wall time [s] since the current wait began (0 when not waiting)."""
        return 0.0 if self._opened_at is None else max(0.0, wall_now - self._opened_at)

    def deadline(self):
        """Wall time [s] at which the wait for t_k ends: lockstep_timeout ('hold',
        'stop': apply the policy) or stall_timeout ('wait': the run has stalled)."""
        if self._opened_at is None:
            return None
        return self._opened_at + (self._stall_s if self.waits else self._timeout_s)

    def timed_out(self, wall_now):
        """'hold' / 'stop' only: lockstep_timeout has passed, step with the policy."""
        return (not self.waits and self._opened_at is not None
                and wall_now >= self.deadline())

    def stalled(self, wall_now):
        """'wait' only: a robot is missing and stall_timeout has passed."""
        return (self.waits and self._opened_at is not None and bool(self.missing())
                and wall_now >= self.deadline())

    def stall(self, wall_now):
        """The Stall (stamp, missing robots, wait) of the current wait."""
        return Stall(self._stamp_ns, tuple(self.missing()), self.waited_s(wall_now))

    def decide(self):
        """The commands to apply for this step (call when ready() or timed_out()).

        With the 'wait' policy a missing robot is never filled in: LockstepStall.
        """
        if self._stamp_ns is None:
            raise RuntimeError('decide() before open()')
        late = self.missing()
        if late and self.waits:
            raise LockstepStall(f'policy wait: no command stamped '
                                f'{format_stamp(self._stamp_ns)} s from {late}; not stepping')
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
        if late:
            self.late_steps.append((self._stamp_ns, tuple(late)))
        decision = StepDecision(self._stamp_ns, commands, late, newly_late, resumed)
        self._pending = {}
        self._opened_at = None
        return decision

    def close(self):
        """Stop waiting without stepping (the run ends)."""
        self._pending = {}
        self._opened_at = None


OUTCOMES = ('running', 'completed', 'stalled', 'interrupted')
MAX_LISTED_STAMPS = 1000


@dataclass
class RunReport:
    """Whether a run was fully lockstep: every step had every robot's command.

    The plant publishes it (docs/interfaces.md, /plant/run_report) as key/value strings
    (to_key_values); the launcher reads it back (from_key_values) for its summary.
    """
    mode: str                     # 'lockstep' or 'realtime'
    policy: str
    steps: int
    late_steps: list              # [(stamp_ns, (robots, ...))]
    outcome: str = 'running'
    stall: Stall = None
    robots: tuple = ()
    late_total: int = None        # read back from a truncated list: the real count
    timing: dict = None           # RunStats figures: sim_time_s, wall_s (stepping), startup_s

    @property
    def late_step_count(self):
        return len(self.late_steps) if self.late_total is None else self.late_total

    @property
    def fully_lockstep(self):
        return self.mode == 'lockstep' and self.late_step_count == 0

    def late_count(self, robot):
        return sum(1 for _stamp, late in self.late_steps if robot in late)

    def describe(self):
        """One line for logs and summaries."""
        if self.mode != 'lockstep':
            text = 'not lockstep (real time: the plant stepped on the wall clock)'
        elif self.fully_lockstep:
            text = (f'fully lockstep: each of the {self.steps} steps had every robot\'s '
                    f'command')
        else:
            stamps = ', '.join(format_stamp(s) for s, _ in self.late_steps[:10])
            more = (f' and {self.late_step_count - 10} more'
                    if self.late_step_count > 10 else '')
            per_robot = ', '.join(f'{r} {self.late_count(r)}' for r in self.robots
                                  if self.late_count(r))
            text = (f'NOT fully lockstep: {self.late_step_count} of {self.steps} steps '
                    f'without every command (policy {self.policy!r}; late: {per_robot}) '
                    f'at t = {stamps}{more} s')
        if self.stall is not None:
            text += f'; stalled: {self.stall.describe()}'
        return text

    def to_key_values(self):
        """[(key, value)] strings, stamps exact (decimal seconds)."""
        listed = self.late_steps[:MAX_LISTED_STAMPS]
        kv = [('outcome', self.outcome), ('mode', self.mode), ('policy', self.policy),
              ('fully_lockstep', 'true' if self.fully_lockstep else 'false'),
              ('steps', str(self.steps)),
              ('late_steps', str(self.late_step_count)),
              ('late_stamps', ','.join(format_stamp(s) for s, _ in listed)),
              ('late_stamps_truncated', 'true' if len(listed) < len(self.late_steps)
               else 'false'),
              ('late_robots', ';'.join('+'.join(late) for _, late in listed)),
              ('robots', ','.join(self.robots))]
        for robot in self.robots:
            kv.append((f'late.{robot}', str(self.late_count(robot))))
        for key, value in (self.timing or {}).items():
            kv.append((f'timing.{key}', f'{value:.6g}'))
        if self.stall is not None:
            kv += [('stall_stamp', format_stamp(self.stall.stamp_ns)),
                   ('stall_robots', ','.join(self.stall.robots)),
                   ('stall_waited_s', f'{self.stall.waited_s:.3f}')]
        return kv

    @classmethod
    def from_key_values(cls, pairs):
        """The report of to_key_values (late steps as listed there)."""
        d = dict(pairs)
        stamps = [parse_stamp(t) for t in d.get('late_stamps', '').split(',') if t]
        late = [tuple(x for x in r.split('+') if x)
                for r in d.get('late_robots', '').split(';')] if stamps else []
        stall = None
        if d.get('stall_stamp'):
            stall = Stall(parse_stamp(d['stall_stamp']),
                          tuple(x for x in d.get('stall_robots', '').split(',') if x),
                          float(d.get('stall_waited_s', 'nan')))
        timing = {k[len('timing.'):]: float(v) for k, v in d.items()
                  if k.startswith('timing.')}
        return cls(mode=d.get('mode', ''), policy=d.get('policy', ''),
                   steps=int(d.get('steps', '0')), late_steps=list(zip(stamps, late)),
                   outcome=d.get('outcome', ''), stall=stall,
                   robots=tuple(x for x in d.get('robots', '').split(',') if x),
                   late_total=int(d.get('late_steps', str(len(stamps)))),
                   timing=timing or None)


# Phases of RunPhase
STARTING = 'starting'        # lockstep: before t = 0 goes out (waiting for the nodes)
PAUSED = 'paused'            # a state held back until /plant/resume (or pause_timeout)
STEPPING = 'stepping'        # states out, commands in, physics stepped
FINAL_WAIT = 'final_wait'    # lockstep: duration reached, waiting for the last answers
FINISHED = 'finished'        # the run has ended, with an outcome


class PhaseError(RuntimeError):
    """A run-phase transition that cannot happen (a bug in the caller, not in the run)."""


class RunPhase:
    """Where the plant's run is, and how it ended.

    starting -> stepping (lockstep start-up done; real time: at once), or starting ->
    paused (start_paused); paused <-> stepping (pause_at, /plant/resume); stepping ->
    final_wait (lockstep: duration reached); stepping or final_wait -> finished
    ('completed' or 'stalled'); any phase but finished -> finished ('interrupted', a
    signal). Any other transition raises PhaseError, so the node cannot, say, step
    while paused or end a run twice.
    """

    _ENDS_FROM = {'completed': (STEPPING, FINAL_WAIT), 'stalled': (STEPPING, FINAL_WAIT),
                  'interrupted': (STARTING, PAUSED, STEPPING, FINAL_WAIT)}

    def __init__(self):
        self._phase = STARTING
        self._paused_since = None
        self._outcome = 'running'
        self._stall = None

    @property
    def phase(self):
        return self._phase

    @property
    def is_paused(self):
        return self._phase == PAUSED

    @property
    def in_final_wait(self):
        return self._phase == FINAL_WAIT

    @property
    def finished(self):
        return self._phase == FINISHED

    @property
    def paused_since(self):
        """Wall time [s] at which the current pause began (None when not paused)."""
        return self._paused_since

    @property
    def outcome(self):
        """'running' until finished, then 'completed', 'stalled' or 'interrupted'."""
        return self._outcome

    @property
    def stall(self):
        """The Stall that ended the run (None unless the outcome is 'stalled')."""
        return self._stall

    def _move(self, action, allowed, to):
        if self._phase not in allowed:
            raise PhaseError(f'{action}: impossible while {self._phase} '
                             f'(only from {", ".join(allowed)})')
        self._phase = to

    def start_stepping(self):
        """The first state goes out without a pause."""
        self._move('start stepping', (STARTING,), STEPPING)

    def pause(self, wall_now):
        """Hold the current state back (before t = 0, or at a pause_at time)."""
        self._move('pause', (STARTING, STEPPING), PAUSED)
        self._paused_since = float(wall_now)

    def resume(self):
        """The held state goes out; stepping goes on."""
        self._move('resume', (PAUSED,), STEPPING)
        self._paused_since = None

    def begin_final_wait(self):
        """Duration reached in lockstep: wait for the answers to the last state."""
        self._move('final wait', (STEPPING,), FINAL_WAIT)

    def finish(self, outcome, stall=None):
        """End the run: 'completed', 'stalled' (with its Stall) or 'interrupted'."""
        if outcome not in self._ENDS_FROM:
            raise PhaseError(f'finish: unknown outcome {outcome!r}, expected one of '
                             f'{tuple(self._ENDS_FROM)}')
        if (stall is not None) != (outcome == 'stalled'):
            raise PhaseError(f'finish: a stall goes with the outcome \'stalled\' only '
                             f'(got outcome {outcome!r}, stall {stall!r})')
        self._move(f'finish ({outcome})', self._ENDS_FROM[outcome], FINISHED)
        self._paused_since = None
        self._outcome = outcome
        self._stall = stall


class CommandWatchdog:
    """Real-time mode: brake a robot whose commands stop for longer than timeout_s.

    Times are seconds on one clock of the caller's choosing; the plant uses simulation
    time: the stamp of the state a command answers against the stamp of the state just
    published. A plant that itself falls behind the wall clock (a loaded machine) then
    does not brake robots whose chains answered every state it sent.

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


# Real time: a step tick later than this many control periods after the previous one
# is counted late (timer jitter stays well below half a period).
LATE_TICK_PERIODS = 1.5


class RunStats:
    """Progress figures: sim time, steps, real-time factor, steps per wall second.

    The wall time counts from ``start()``: the plant's first state going out (start-up,
    the nodes coming up and connecting, is counted apart, see ``startup_s``).
    """

    def __init__(self, period_ns, created_wall):
        self._period_ns = int(period_ns)
        self._created = float(created_wall)
        self._wall_start = None
        self.steps = 0
        self.ticks = 0                # real time: timer ticks noted (note_tick)
        self.late_ticks = 0           # ... that came > LATE_TICK_PERIODS after the previous
        self.max_tick_gap_s = 0.0     # [s wall] longest gap between two ticks
        self._last_tick = None

    def start(self, wall_now):
        """Stepping begins (the first state goes out); later calls change nothing."""
        if self._wall_start is None:
            self._wall_start = float(wall_now)

    @property
    def startup_s(self):
        """Wall time [s] from the plant's creation to its first state (None before)."""
        return None if self._wall_start is None else self._wall_start - self._created

    def count_step(self):
        self.steps += 1

    def note_tick(self, wall_now):
        """Real time: a step timer tick at wall_now [s]. A tick more than
        LATE_TICK_PERIODS control periods after the previous one is late: the plant
        overran a period (its own stepping or a busy machine), the robots got their
        state late and the simulation fell behind the wall clock."""
        now = float(wall_now)
        if self._last_tick is not None:
            gap = now - self._last_tick
            self.max_tick_gap_s = max(self.max_tick_gap_s, gap)
            if gap > LATE_TICK_PERIODS * self._period_ns * 1e-9:
                self.late_ticks += 1
        self._last_tick = now
        self.ticks += 1

    def tick_figures(self):
        """{'late_ticks', 'max_tick_gap_s'} once ticks were noted (real time), else {}."""
        if not self.ticks:
            return {}
        return {'late_ticks': self.late_ticks, 'max_tick_gap_s': self.max_tick_gap_s}

    def sim_time_s(self):
        return self.steps * self._period_ns * 1e-9

    def summary(self, wall_now):
        start = float(wall_now) if self._wall_start is None else self._wall_start
        wall = max(float(wall_now) - start, 1e-9)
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
        late = (f', {self.late_ticks} late ticks of {self.ticks} (longest gap '
                f'{self.max_tick_gap_s * 1e3:.0f} ms)' if self.ticks else '')
        return (f"sim time {s['sim_time_s']:.3f} s, {s['steps']} steps, "
                f"real-time factor {s['real_time_factor']:.2f}, "
                f"{s['steps_per_s']:.1f} steps/s{late}")
