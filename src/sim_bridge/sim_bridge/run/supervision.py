"""What the launcher does when a process dies (pure: no rclpy, testable without ROS).

Two policies, per run (``--supervision``, or the scenario's ``supervision:`` field):

- ``fail``: the first death ends the run with an error (the default in lockstep: a run
  with a restarted node is no longer the experiment it set out to be);
- ``respawn``: as ROS 2 launch's ``respawn=True`` with ``respawn_delay``: the process is
  started again after ``delay_s``, with the parameters its nodes had when it died (the
  formation in force, not the file's), at most ``limit`` times per process; the run goes
  on. The default in real time.

Not every process can come back: the plant owns the world (its robots, their load, the
simulated time), so its death always ends the run; the recorder's bag cannot be
reopened, so its death is reported and the run goes on unrecorded (the damaged bag is
recoverable with ``scripts/bag_info.sh BAG --recover NEW``).
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Dict, Iterable, List, Optional, Tuple

POLICIES = ('fail', 'respawn')
DEFAULT_RESPAWN_DELAY_S = 1.0     # [s wall] as ROS 2 launch's respawn_delay
DEFAULT_RESPAWN_LIMIT = 3         # restarts per process per run


class SupervisionError(ValueError):
    """An unusable supervision setting; the message names it."""


@dataclass(frozen=True)
class SupervisionPolicy:
    policy: str = 'fail'
    delay_s: float = DEFAULT_RESPAWN_DELAY_S     # [s wall] from the death to the restart
    limit: int = DEFAULT_RESPAWN_LIMIT            # restarts per process

    def __post_init__(self):
        if self.policy not in POLICIES:
            raise SupervisionError(f'supervision policy must be one of {", ".join(POLICIES)}, '
                                   f'got {self.policy!r}')
        delay = self.delay_s
        if isinstance(delay, bool) or not isinstance(delay, (int, float)) \
                or not math.isfinite(delay) or not 0.0 <= delay <= 60.0:
            raise SupervisionError(f'respawn delay must be a number in [0, 60] s, got {delay!r}')
        if isinstance(self.limit, bool) or not isinstance(self.limit, int) \
                or not 0 <= self.limit <= 100:
            raise SupervisionError(f'respawn limit must be an integer in [0, 100], '
                                   f'got {self.limit!r}')

    @property
    def respawns(self) -> bool:
        return self.policy == 'respawn'

    def describe(self) -> str:
        if not self.respawns:
            return 'fail (a death ends the run)'
        return f'respawn (after {self.delay_s:g} s, at most {self.limit} times per process)'


def policy_from_mapping(raw, where: str) -> SupervisionPolicy:
    """The scenario's ``supervision: {policy, respawn_delay, respawn_limit}``."""
    if not isinstance(raw, dict):
        raise SupervisionError(f'{where}: expected a mapping {{policy, respawn_delay, '
                               f'respawn_limit}}, got {raw!r}')
    known = {'policy', 'respawn_delay', 'respawn_limit'}
    unknown = set(raw) - known
    if unknown:
        raise SupervisionError(f'{where}: unknown field(s) {sorted(unknown)} '
                               f'(known: {sorted(known)})')
    try:
        return SupervisionPolicy(raw.get('policy', 'fail'),
                                 raw.get('respawn_delay', DEFAULT_RESPAWN_DELAY_S),
                                 raw.get('respawn_limit', DEFAULT_RESPAWN_LIMIT))
    except SupervisionError as exc:
        raise SupervisionError(f'{where}: {exc}') from None


# What happens to a process that died (Decision.action)
END_RUN = 'end run'            # a failure: the run stops
RESPAWN = 'respawn'            # started again at Decision.at_s
CARRY_ON = 'carry on'          # reported, the run goes on without it (the recorder)


@dataclass(frozen=True)
class Decision:
    action: str
    reason: str
    at_s: float = 0.0          # [s wall, the caller's clock] RESPAWN: when to start it again
    restart: int = 0           # RESPAWN: which restart this is (1 = the first)


@dataclass
class DeathRecord:
    """One death of a process, and what followed (for the summary and /diagnostics)."""
    process: str
    exit_code: int
    died_wall_s: float                      # [s wall] since the launch
    died_sim_s: Optional[float]             # [s] the last simulation time seen
    decision: Decision
    restarted_wall_s: Optional[float] = None
    restarted_sim_s: Optional[float] = None

    def describe(self) -> str:
        t = '?' if self.died_sim_s is None else f'{self.died_sim_s:.2f}'
        text = f'{self.process} died (exit code {self.exit_code}) at t = {t} s: '
        if self.decision.action == RESPAWN:
            if self.restarted_wall_s is None:
                return text + f'to be restarted ({self.decision.reason})'
            rt = '?' if self.restarted_sim_s is None else f'{self.restarted_sim_s:.2f}'
            return text + (f'restarted ({self.decision.restart} of its restarts) at t = {rt} s, '
                           f'{self.restarted_wall_s - self.died_wall_s:.2f} s of wall time later')
        return text + self.decision.reason


class RespawnBook:
    """Decides, per death, whether a process comes back, and keeps the record."""

    def __init__(self, policy: SupervisionPolicy, plant_host: str,
                 unrecoverable: Iterable[str] = (), carry_on: Iterable[str] = ()):
        self.policy = policy
        self.plant_host = plant_host
        self._carry_on = set(carry_on)
        self._unrecoverable = set(unrecoverable) | {plant_host}
        self.restarts: Dict[str, int] = {}
        self.records: List[DeathRecord] = []

    def decide(self, process: str, exit_code: int, now_s: float,
               sim_s: Optional[float]) -> DeathRecord:
        """Record the death of ``process`` (at wall time now_s) and what to do about it."""
        decision = self._decide(process)
        if decision.action == RESPAWN:
            self.restarts[process] = decision.restart
            decision = Decision(RESPAWN, decision.reason, at_s=now_s + self.policy.delay_s,
                                restart=decision.restart)
        record = DeathRecord(process, exit_code, now_s, sim_s, decision)
        self.records.append(record)
        return record

    def _decide(self, process: str) -> Decision:
        if process == self.plant_host:
            return Decision(END_RUN, 'the plant owns the simulation; the run cannot go on '
                            'without it')
        if process in self._carry_on:
            return Decision(CARRY_ON, 'the run goes on unrecorded from here; recover what '
                            'was written with scripts/bag_info.sh BAG --recover NEW')
        if process in self._unrecoverable:
            return Decision(END_RUN, 'it cannot be restarted')
        if not self.policy.respawns:
            return Decision(END_RUN, 'supervision policy fail')
        done = self.restarts.get(process, 0)
        if done >= self.policy.limit:
            return Decision(END_RUN, f'respawn limit reached ({self.policy.limit} restarts)')
        return Decision(RESPAWN, f'restart {done + 1} of at most {self.policy.limit}, after '
                        f'{self.policy.delay_s:g} s', restart=done + 1)

    def due(self, now_s: float) -> List[DeathRecord]:
        """Deaths whose restart is due now and has not happened yet."""
        return [r for r in self.records if r.decision.action == RESPAWN
                and r.restarted_wall_s is None and now_s >= r.decision.at_s]

    def waiting(self) -> List[str]:
        """Processes dead and waiting for their restart."""
        return [r.process for r in self.records if r.decision.action == RESPAWN
                and r.restarted_wall_s is None]

    def handled(self) -> set:
        """Processes whose current death is dealt with (waiting, or carried on without)."""
        return set(self.waiting()) | {r.process for r in self.records
                                      if r.decision.action == CARRY_ON}


class ParameterMemory:
    """The parameters the nodes changed at run time (from /parameter_events), so that a
    restarted node starts with the values in force when it died, not the file's.

    Only changes are kept: the values a node declared at start come from the same files
    the restart reads."""

    def __init__(self):
        self.changed: Dict[str, Dict[str, object]] = {}

    def note(self, node: str, changes: Iterable[Tuple[str, object]]) -> None:
        """node: the fully qualified name (``/r2/virtual_robot``)."""
        values = self.changed.setdefault('/' + node.strip('/'), {})
        for name, value in changes:
            if value is not None:
                values[name] = value

    def params_file(self, nodes: Iterable[str]) -> Dict[str, dict]:
        """A ROS 2 params file (as a mapping) with the changed parameters of ``nodes``;
        read after the run's own files, its node-specific entries win."""
        out = {}
        for node in nodes:
            key = '/' + node.strip('/')
            if self.changed.get(key):
                out[key] = {'ros__parameters': dict(self.changed[key])}
        return out


def teardown_was_cut(log_text: str) -> bool:
    """True if a process's log ends with the report of formation_base.node_main's
    teardown watchdog (faulthandler: ``Timeout (0:00:03)!`` and the stacks; exit code 1):
    its ROS teardown hung in DDS after its work was done."""
    return any(line.startswith('Timeout (') and line.rstrip().endswith(')!')
               for line in log_text.splitlines()[-200:])
