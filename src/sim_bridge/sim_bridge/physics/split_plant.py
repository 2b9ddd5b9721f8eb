"""The robots of one world stepped in several PyBullet worlds, in several processes.

Why: PyBullet holds Python's GIL while it steps, so one world runs on one core, and in
lockstep every node waits while the plant steps: the other core sits idle for the
physics, the longest part of a period. ``SplitPlantSim`` has the ``PlantSim`` API the
plant node uses; it keeps the first group of robots in a ``PlantSim`` of its own
process and gives each other group to a worker process with a ``PlantSim`` of the same
world (the whole terrain, walls and patches) holding only that group's robots. A step
sends the group's commands to every worker, steps its own world meanwhile, then takes
the workers' states. With ``ahead`` the first robots each have a world of their own in
one worker, and each starts its period as soon as its command is final (``dispatch``),
while the plant's process computes the other robots' commands (the plant's
physics_ahead).

What it changes: robots meet only through contacts, so a robot moves as it would with
the others in one world, except that robots of different worlds cannot touch: they pass
through each other. ``close_pairs`` names the pairs of robots in different worlds whose
outlines are within TOUCH_MARGIN_M of each other after the last step (the plant node
warns about them). Robots that stay apart moved bit for bit as in the shared world in
every run we compared (sim 2's world, r3 apart: 2000 periods; six robots: 600), but that
is not guaranteed: with each robot alone in a world of its own, one differed in the ninth
decimal after 398 periods (a world solves its bodies' contacts together) (docs/design.md,
Physics workers).
"""
from __future__ import annotations

import math
import signal
import socket
import subprocess
import sys
from multiprocessing.connection import Connection
from typing import Dict, List, Sequence, Tuple

from .plant_sim import (ClosedOnExit, PlantSim, RobotSpec, checked_plant_arguments,
                        drive_command, effort_command)

# How long the plant waits for a worker to build its world [s] (a heightfield and up to
# ten robots take about a second on the 2-core machines of bench/).
WORKER_START_TIMEOUT_S = 60.0
# How long the plant waits for a worker's answer to a step or a query [s]: a step takes
# milliseconds, so a worker silent this long hangs (stopped, deadlocked); it is ended and
# the plant's step fails instead of waiting for ever. As the lockstep's stall_timeout.
WORKER_ANSWER_TIMEOUT_S = 30.0


def split_into_groups(names: Sequence[str], groups: int) -> List[List[str]]:
    """``names`` in ``groups`` contiguous groups of nearly equal size, the larger first."""
    if isinstance(groups, bool) or not isinstance(groups, int) or groups < 1:
        raise ValueError(f'groups must be a positive integer, got {groups!r}')
    names = list(names)
    groups = min(groups, len(names))
    size, extra = divmod(len(names), groups)
    out, start = [], 0
    for g in range(groups):
        end = start + size + (1 if g < extra else 0)
        out.append(names[start:end])
        start = end
    return out


def suggested_ahead(robots: int) -> int:
    """How many robots to step ahead (the plant's physics_ahead) in a lockstep run of
    ``robots`` hosted in one process: about seven in ten, and one at least left in the
    plant's world. The worker steps a robot while the plant's process computes the
    commands of the robots after it, then the plant steps the rest itself while the worker
    finishes; measured best with 7 of 10 robots (against 5, 6, 8, 9, 10) and 1 of 2 on
    flat ground (docs/design.md, Physics workers)."""
    if isinstance(robots, bool) or not isinstance(robots, int) or robots < 2:
        raise ValueError(f'robots to step ahead need at least 2 robots, got {robots!r}')
    return max(1, min(robots - 1, round(0.7 * robots)))


# Robots of different worlds closer than this [m] are named in close_pairs: a robot moves
# a few centimetres a period, so a warning comes well before they could touch.
TOUCH_MARGIN_M = 0.5


def footprint_m(spec: RobotSpec) -> Tuple[float, float, float]:
    """(rear end, front end, half width) [m] of the robot's outline seen from above, in its
    body frame from the rear-axle centre: the chassis box (its centre half a wheelbase
    ahead) and the wheels, whichever reaches further."""
    prm = spec.params
    centre = 0.5 * prm.wheelbase_m
    rear = min(centre - 0.5 * prm.chassis_length_m, -prm.wheel_radius_m)
    front = max(centre + 0.5 * prm.chassis_length_m, prm.wheelbase_m + prm.wheel_radius_m)
    half_width = 0.5 * max(prm.chassis_width_m, prm.track_m + prm.wheel_width_m)
    return rear, front, half_width


def outline_corners(pose: Tuple[float, float, float],
                    footprint: Tuple[float, float, float]) -> List[Tuple[float, float]]:
    """The four corners [m] of a footprint at pose (x [m], y [m], yaw [rad]) of its rear axle."""
    x, y, yaw = pose
    rear, front, half = footprint
    c, s = math.cos(yaw), math.sin(yaw)
    return [(x + c * fx - s * fy, y + s * fx + c * fy)
            for fx, fy in ((rear, -half), (front, -half), (front, half), (rear, half))]


def outlines_closer_than(a: List[Tuple[float, float]], b: List[Tuple[float, float]],
                         margin_m: float) -> bool:
    """False when an axis of either rectangle separates their projections by margin_m
    or more (then they are at least that far apart); True otherwise."""
    for corners in (a, b):
        for i in range(2):
            (x0, y0), (x1, y1) = corners[i], corners[i + 1]
            length = math.hypot(x1 - x0, y1 - y0)
            ux, uy = (x1 - x0) / length, (y1 - y0) / length
            pa = [ux * x + uy * y for x, y in a]
            pb = [ux * x + uy * y for x, y in b]
            if min(pb) - max(pa) >= margin_m or min(pa) - max(pb) >= margin_m:
                return False
    return True


def pairs_that_could_touch(poses: Dict[str, Tuple[float, float, float]],
                           footprints: Dict[str, Tuple[float, float, float]],
                           group_of: Dict[str, int],
                           margin_m: float = TOUCH_MARGIN_M) -> List[Tuple[str, str]]:
    """Pairs (a, b) of robots in different groups whose outlines, at their poses (x, y, yaw
    of the rear axle), are not shown to be margin_m [m] or more apart."""
    names = list(poses)
    # No outline reaches further from its rear axle than this [m]: pairs farther apart
    # than the two reaches and the margin need no closer look (ten robots: 45 pairs).
    reach = {n: max(math.hypot(end, footprints[n][2]) for end in footprints[n][:2])
             for n in names}
    pairs = []
    for i, a in enumerate(names):
        for b in names[i + 1:]:
            if group_of[a] == group_of[b]:
                continue
            (xa, ya, _), (xb, yb, _) = poses[a], poses[b]
            if math.hypot(xa - xb, ya - yb) >= reach[a] + reach[b] + margin_m:
                continue
            if outlines_closer_than(outline_corners(poses[a], footprints[a]),
                                    outline_corners(poses[b], footprints[b]), margin_m):
                pairs.append((a, b))
    return pairs


def _serve(conn) -> None:
    """A worker: one or more PlantSims (worlds), each stepped on request over ``conn``.

    The first message is (world, [[RobotSpec] of each world], control_period,
    physics_substeps); the worker answers ('ready', {name: (drive gains, state)}) once its
    worlds are built, or ('refused', text) if PlantSim refused one. Requests: ('step',
    index, [(method, name, args), ...]) applies the commands to world ``index``, steps it
    and answers ('states', {name: RobotState}) of its robots; ('snapshot', name) answers
    ('snapshot', pose_snapshot); ('close',) ends it, as does the plant's end of the
    socket closing. Any other failure is answered ('error', text) and ends the worker."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)     # the plant decides when it stops
    sims: List[PlantSim] = []
    try:
        world, worlds, control_period, physics_substeps = conn.recv()
        for specs in worlds:
            sims.append(PlantSim(world, specs, control_period=control_period,
                                 physics_substeps=physics_substeps))
    except ValueError as err:                          # the configuration, as PlantSim's
        conn.send(('refused', str(err)))
        _close_all(sims)
        return
    except Exception as err:                           # noqa: BLE001 - told to the plant
        conn.send(('error', f'{type(err).__name__}: {err}'))
        _close_all(sims)
        return
    sim_of = {n: sim for sim in sims for n in sim.robot_names}
    try:
        conn.send(('ready', {n: (sim.drive_gains(n), sim.state(n)) for n, sim in sim_of.items()}))
        while True:
            try:
                request = conn.recv()
            except (EOFError, OSError):
                return                                # the plant is gone
            kind = request[0]
            if kind == 'step':
                sim = sims[request[1]]
                for method, name, args in request[2]:
                    getattr(sim, method)(name, *args)
                sim.step()
                conn.send(('states', {n: sim.state(n) for n in sim.robot_names}))
            elif kind == 'snapshot':
                conn.send(('snapshot', sim_of[request[1]].pose_snapshot(request[1])))
            else:
                return
    except Exception as err:                           # noqa: BLE001 - told to the plant
        try:
            conn.send(('error', f'{type(err).__name__}: {err}'))
        except OSError:
            pass
    finally:
        _close_all(sims)


def _close_all(sims) -> None:
    for sim in sims:
        sim.close()


class _Worker:
    """One worker process (``python -m sim_bridge.physics.split_plant``) and the plant's
    end of the socket it is given: a fresh interpreter, not a fork of the plant's process
    (its DDS threads) nor a re-import of the plant's main module."""

    def __init__(self, world, worlds: List[List[RobotSpec]], control_period, physics_substeps):
        self.names = [s.name for specs in worlds for s in specs]
        self.world_of = {s.name: i for i, specs in enumerate(worlds) for s in specs}
        ours, theirs = socket.socketpair()
        self.process = subprocess.Popen(
            [sys.executable, '-m', 'sim_bridge.physics.split_plant', str(theirs.fileno())],
            pass_fds=(theirs.fileno(),), stdin=subprocess.DEVNULL)
        theirs.close()
        self.conn = Connection(ours.detach())
        self.conn.send((world, worlds, control_period, physics_substeps))
        self.pending: Dict[int, List[tuple]] = {i: [] for i in range(len(worlds))}
        self.in_flight = 0        # steps sent whose states have not been taken yet

    def send_step(self, index: int) -> None:
        """Step world ``index`` with the commands given since its last step."""
        try:
            self.conn.send(('step', index, self.pending[index]))
        except OSError:
            self.answer('states', 1.0)  # raises: the worker is gone
        self.pending[index] = []
        self.in_flight += 1

    def answer(self, expected: str, timeout_s: float):
        """The worker's next answer of kind ``expected``; ValueError if its PlantSim refused
        the configuration, RuntimeError if it failed, died or gave no answer within
        ``timeout_s`` (then it is killed: a hung worker must not outlive the plant)."""
        if not self.conn.poll(timeout_s):
            self.process.kill()
            self.process.wait(5.0)
            raise RuntimeError(f'the physics worker of {", ".join(self.names)} (pid '
                               f'{self.process.pid}) did not answer within {timeout_s:g} s; '
                               f'it was stopped')
        try:
            kind, value = self.conn.recv()
        except (EOFError, OSError):
            try:
                code = self.process.wait(1.0)
            except subprocess.TimeoutExpired:
                code = None
            raise RuntimeError(f'the physics worker of {", ".join(self.names)} died '
                               f'(exit code {code})') from None
        if kind == 'refused':
            raise ValueError(value)
        if kind == 'error':
            raise RuntimeError(f'the physics worker of {", ".join(self.names)} failed: {value}')
        if kind != expected:
            raise RuntimeError(f'the physics worker of {", ".join(self.names)} answered '
                               f'{kind!r}, expected {expected!r}')
        return value

    def close(self) -> None:
        try:
            self.conn.send(('close',))
        except OSError:
            pass
        self.conn.close()
        try:
            self.process.wait(5.0)
        except subprocess.TimeoutExpired:
            self.process.kill()
            self.process.wait(1.0)


class SplitPlantSim(ClosedOnExit):
    """``PlantSim``'s stepping API over several worlds (module docstring): ``workers`` + 1
    worlds, the first in this process, the others in worker processes; or, ``ahead`` > 0,
    the first ``ahead`` robots each in a world of its own in one worker process and the
    others in this process's world. A robot stepped ahead starts its period as soon as its
    command is final (``dispatch``): its physics runs on another core while this process
    computes the other robots' commands."""

    def __init__(self, world, robots: list, control_period: float = 0.025,
                 physics_substeps: int = 6, gui: bool = False, workers: int = 1,
                 answer_timeout_s: float = WORKER_ANSWER_TIMEOUT_S, ahead: int = 0):
        if gui:
            raise ValueError('physics workers cannot draw in PyBullet\'s window: the GUI '
                             'plant steps one world (set physics_workers to 0)')
        period, robots = checked_plant_arguments(world, robots, control_period,
                                                 physics_substeps)
        if isinstance(workers, bool) or not isinstance(workers, int) or workers < 1:
            raise ValueError(f'workers must be a positive integer, got {workers!r}')
        if (isinstance(answer_timeout_s, bool) or not isinstance(answer_timeout_s, (int, float))
                or not (0 < answer_timeout_s < math.inf)):
            raise ValueError(f'answer_timeout_s must be a positive number of seconds, '
                             f'got {answer_timeout_s!r}')
        if isinstance(ahead, bool) or not isinstance(ahead, int) or not 0 <= ahead <= len(robots):
            raise ValueError(f'ahead must be an integer from 0 to the {len(robots)} robots, '
                             f'got {ahead!r}')
        self._open = False          # True once every world is built, False again at close
        self._answer_timeout_s = float(answer_timeout_s)
        names = [s.name for s in robots]
        if ahead:
            if workers != 1:
                raise ValueError(f'the robots stepped ahead share one worker process: '
                                 f'workers must be 1, got {workers}')
            local_names = names[ahead:]
            worlds_of_workers = [[[n] for n in names[:ahead]]]
        else:
            if workers >= len(robots):
                raise ValueError(f'{workers} physics worker(s) need more than {workers} robots '
                                 f'(got {len(robots)}): every world needs a robot')
            groups = split_into_groups(names, workers + 1)
            local_names = groups[0]
            worlds_of_workers = [[g] for g in groups[1:]]
        self.ahead = names[:ahead]
        self._specs = {s.name: s for s in robots}
        self.robot_names = names
        worlds = [local_names] if local_names else []
        worlds += [w for ws in worlds_of_workers for w in ws]
        self._group_of = {n: i for i, w in enumerate(worlds) for n in w}
        self._workers: List[_Worker] = []
        self._local = None
        self._steps = 0
        try:
            # The workers build their worlds while this process builds its own.
            for ws in worlds_of_workers:
                self._workers.append(_Worker(world, [[self._specs[n] for n in w] for w in ws],
                                             period, physics_substeps))
            if local_names:
                self._local = PlantSim(world, [self._specs[n] for n in local_names],
                                       control_period=period,
                                       physics_substeps=physics_substeps)
            self._remote: Dict[str, _Worker] = {}
            self._gains, self._states = {}, {}
            for worker in self._workers:
                for name, (gains, state) in worker.answer('ready', WORKER_START_TIMEOUT_S).items():
                    self._remote[name] = worker
                    self._gains[name], self._states[name] = gains, state
        except BaseException:
            self.close()
            raise
        self._open = True
        self.world = world
        self.control_period = period
        self.physics_substeps = int(physics_substeps)
        self.physics_dt = period / self.physics_substeps
        self.begun: set = set()     # robots ahead whose period has begun (dispatch)
        self._footprints = {n: footprint_m(s) for n, s in self._specs.items()}
        self._read_local_states()
        self.close_pairs: List[Tuple[str, str]] = self._pairs_that_could_touch()

    @property
    def worlds(self) -> int:
        """How many PyBullet worlds simulate the robots."""
        return len(set(self._group_of.values()))

    def _spec(self, name) -> RobotSpec:
        spec = self._specs.get(name) if isinstance(name, str) else None
        if spec is None:
            raise ValueError(f'unknown robot {name!r}; robots are {self.robot_names}')
        return spec

    def _require_open(self) -> None:
        if not self._open:
            raise ValueError('SplitPlantSim is closed')

    # ---- commands: the local world's at once, a worker's sent with its world's step ----
    def set_effort(self, name: str, drive_torque: float, steering_torque: float) -> None:
        self._require_open()
        args = effort_command(self._spec(name), drive_torque, steering_torque)
        self._command('set_effort', name, args)

    def set_drive(self, name: str, speed: float, steering_angle: float) -> None:
        self._require_open()
        args = drive_command(self._spec(name), speed, steering_angle)
        self._command('set_drive', name, args)

    def brake(self, name: str) -> None:
        self._require_open()
        self._spec(name)
        self._command('brake', name, ())

    def _command(self, method: str, name: str, args: tuple) -> None:
        if name in self.begun:
            raise ValueError(f'{name}\'s period has begun (dispatch): its command for it '
                             f'cannot change')
        worker = self._remote.get(name)
        if worker is None:
            getattr(self._local, method)(name, *args)
        else:
            worker.pending[worker.world_of[name]].append((method, name, args))

    # ---- stepping --------------------------------------------------------------------
    @property
    def time(self) -> float:
        """Simulation time [s] of the current state (every world's)."""
        return self._steps * self.control_period

    def dispatch(self, name: str) -> None:
        """``name``'s command for this period is final: a robot stepped ahead steps now, in
        its worker, while this process goes on (the next ``step`` takes its state); any
        other robot shares its world with others and steps in ``step``."""
        self._require_open()
        self._spec(name)
        if name in self.ahead and name not in self.begun:
            worker = self._remote[name]
            worker.send_step(worker.world_of[name])
            self.begun.add(name)

    def step(self) -> None:
        """One control period in every world, the workers' in parallel with this one's."""
        self._require_open()
        if self.ahead:
            for name in self.ahead:
                self.dispatch(name)
        else:
            for worker in self._workers:
                worker.send_step(0)
        if self._local is not None:
            self._local.step()
        for worker in self._workers:
            while worker.in_flight:
                self._states.update(worker.answer('states', self._answer_timeout_s))
                worker.in_flight -= 1
        self.begun.clear()
        self._steps += 1
        self._read_local_states()
        self.close_pairs = self._pairs_that_could_touch()

    def _read_local_states(self) -> None:
        if self._local is not None:
            for name in self._local.robot_names:
                self._states[name] = self._local.state(name)

    def _pairs_that_could_touch(self) -> List[Tuple[str, str]]:
        poses = {n: (self._states[n].x, self._states[n].y, self._states[n].yaw)
                 for n in self.robot_names}
        return pairs_that_could_touch(poses, self._footprints, self._group_of)

    # ---- queries ---------------------------------------------------------------------
    def state(self, name: str):
        """State of robot ``name`` at ``self.time``, read once per step from its world
        (so a command given since shows in the next step's state, not in this one)."""
        self._require_open()
        self._spec(name)
        return self._states[name]

    def drive_gains(self, name: str):
        self._spec(name)
        return self._gains[name] if name in self._remote else self._local.drive_gains(name)

    def pose_snapshot(self, name: str) -> tuple:
        self._require_open()
        self._spec(name)
        worker = self._remote.get(name)
        if worker is None:
            return self._local.pose_snapshot(name)
        worker.conn.send(('snapshot', name))
        return worker.answer('snapshot', self._answer_timeout_s)

    def close(self) -> None:
        """Stop the workers and close this world; idempotent."""
        self._open = False
        for worker in self._workers:
            worker.close()
        self._workers = []
        if self._local is not None:
            self._local.close()
            self._local = None


def main(argv=None) -> int:
    """A physics worker's process: ``python -m sim_bridge.physics.split_plant FD``, FD the
    socket its SplitPlantSim gave it."""
    argv = sys.argv[1:] if argv is None else argv
    if len(argv) != 1 or not argv[0].isdigit():
        print('usage: python -m sim_bridge.physics.split_plant FD (started by SplitPlantSim)',
              file=sys.stderr)
        return 2
    _serve(Connection(int(argv[0])))
    return 0


if __name__ == '__main__':
    sys.exit(main())
