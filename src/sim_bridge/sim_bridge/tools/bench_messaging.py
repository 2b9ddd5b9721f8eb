"""The messaging floor of one lockstep step (a benchmark), all nodes in one process or
one process per node.

    python -m sim_bridge.tools.bench_messaging [--robots 2,10] [--seconds 10]
                                               [--hosting all,bus,robot,node]
                                               [--sched batch|normal]

The same node graph, topics, message types, QoS, fan-out and executor as a composed run
(``--compose all``), with every computation taken out: a stand-in plant publishes /clock
and each robot's joint_states, odom and load_mass (no physics) and steps as soon as every
robot's cmd_effort for the stamp is in; per robot, relays in place of the reference, the
kinematic controller and the inner loop pair their inputs by stamp and publish messages
of the sizes the real nodes publish (virtual_odom; cmd_vel and formation_error; cmd_effort
and a cm_state of two statuses of nine values), on simulation time like the real nodes.
The steps per second it reaches is the ceiling of a composed run before physics and
control: what rclpy costs to publish, deliver and take these messages in Python. Its
start-up (from starting the stand-ins' processes, or building them in this one, until
every chain is connected) is the floor of a launch's: as many processes, started as a
launch starts them (forks of this one, sim_bridge.run.forked, or fresh Pythons) and
discovering each other, without the real nodes' set-up or the plant's world. Each row
runs in a Python of its own (``measure_apart``): a process forks only before it first
joins ROS.
Hostings: ``all`` every node in this process, through DDS; ``bus`` the same with the
in-process bus of a composed lockstep run (formation_base.in_process, what ``--compose
all`` uses); ``robot`` each robot's three relays in a process of their own, with the bus
(``--compose robot``); ``node`` every relay in a process of its own (the default ``--compose none``).
This process hosts the stand-in plant in each. Every process runs under the CPU
scheduling policy a lockstep launch would set (``batch``, unless started under another
than the usual one; run/scheduling.py) or the one ``--sched`` names.
"""
from __future__ import annotations

import argparse
import json
import os
import signal
import subprocess
import sys
import time
from typing import Dict, List, Optional

import rclpy
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import TwistStamped, Vector3Stamped
from nav_msgs.msg import Odometry
from formation_base import in_process
from formation_base.in_process import FormationNode
from sim_bridge.run import forked, scheduling
from sim_bridge.tools import machine
from rclpy.parameter import Parameter
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64

from formation_base.interfaces import CM_STATE_KEYS, JOINT_NAMES, WORLD_FRAME
from formation_base.node_main import executor_kind, make_executor, run_nodes
from formation_base.qos import CLOCK_QOS, OUTPUT_QOS, STATE_QOS
from formation_base.stamps import LastAnswer, StampPairer, ns_to_stamp, stamp_to_ns

PERIOD_NS = 25_000_000          # T = 0.025 s, as in the paper scenarios


class StandInPlant(FormationNode):
    """Publishes every robot's state per stamp; steps when all commands are in."""

    def __init__(self, robots: List[str]):
        super().__init__('plant')
        self.robots = robots
        self.steps = 0
        self._stamp_ns = 0
        self._waiting = set(robots)
        self._clock = self.create_publisher(Clock, '/clock', CLOCK_QOS)
        self._pubs = {r: (self.create_publisher(Odometry, f'/{r}/odom', OUTPUT_QOS),
                          self.create_publisher(JointState, f'/{r}/joint_states', OUTPUT_QOS),
                          self.create_publisher(Float64, f'/{r}/load_mass', OUTPUT_QOS))
                      for r in robots}
        for r in robots:
            self.create_subscription(JointState, f'/{r}/cmd_effort',
                                     lambda msg, r=r: self._on_command(r, msg), STATE_QOS)

    def publish_state(self) -> None:
        stamp = ns_to_stamp(self._stamp_ns)      # in the plant's order (its _publish_state)
        self._clock.publish(Clock(clock=stamp))
        for robot, (odom_pub, joint_pub, _) in self._pubs.items():
            odom = Odometry()
            odom.header.stamp = stamp
            odom.header.frame_id = WORLD_FRAME
            odom.child_frame_id = f'{robot}/base_link'
            odom.pose.pose.orientation.w = 1.0
            joints = JointState(name=list(JOINT_NAMES), position=[0.0, 0.0],
                                velocity=[0.0, 0.0], effort=[0.0, 0.0])
            joints.header.stamp = stamp
            joint_pub.publish(joints)
            odom_pub.publish(odom)
        for _, _, load_pub in self._pubs.values():
            load_pub.publish(Float64(data=2000.0))

    def _on_command(self, robot: str, msg: JointState) -> None:
        if stamp_to_ns(msg.header.stamp) != self._stamp_ns:
            return
        self._waiting.discard(robot)
        if not self._waiting:
            self.steps += 1
            self._stamp_ns += PERIOD_NS
            self._waiting = set(self.robots)
            self.publish_state()


class _Relay(FormationNode):
    """Pairs its inputs by stamp, answers each stamp once with ``answer(stamp)``."""

    def __init__(self, name: str, robot: str, inputs: Dict[str, tuple]):
        super().__init__(name, namespace=f'/{robot}',
                         parameter_overrides=[Parameter('use_sim_time', value=True)])
        self.pairer = StampPairer(tuple(inputs))
        self.last = LastAnswer()
        for key, (msg_type, topic) in inputs.items():
            self.create_subscription(msg_type, topic,
                                     lambda msg, k=key: self._on_input(k, msg), STATE_QOS)

    def _on_input(self, key, msg) -> None:
        stamp_ns = stamp_to_ns(msg.header.stamp)
        if self.last.resend(stamp_ns):
            return
        if self.pairer.add(key, stamp_ns, msg) is not None:
            self.last.publish(stamp_ns, *self.answer(msg.header.stamp))


class ReferenceRelay(_Relay):
    def __init__(self, robot: str, leader: str):
        super().__init__('reference', robot, {'odom': (Odometry, f'/{leader}/odom')})
        self.pub = self.create_publisher(Odometry, 'virtual_odom', OUTPUT_QOS)

    def answer(self, stamp):
        out = Odometry()
        out.header.stamp = stamp
        out.header.frame_id = WORLD_FRAME
        return [(self.pub, out)]


class KinematicRelay(_Relay):
    def __init__(self, robot: str):
        super().__init__('kinematic_controller', robot,
                         {'odom': (Odometry, 'odom'), 'virtual_odom': (Odometry, 'virtual_odom')})
        self.cmd = self.create_publisher(TwistStamped, 'cmd_vel', OUTPUT_QOS)
        self.err = self.create_publisher(Vector3Stamped, 'formation_error', OUTPUT_QOS)

    def answer(self, stamp):
        cmd, err = TwistStamped(), Vector3Stamped()
        cmd.header.stamp = err.header.stamp = stamp
        return [(self.cmd, cmd), (self.err, err)]


class InnerLoopRelay(_Relay):
    def __init__(self, robot: str):
        super().__init__('inner_loop', robot, {'cmd_vel': (TwistStamped, 'cmd_vel'),
                                               'joint_states': (JointState, 'joint_states'),
                                               'odom': (Odometry, 'odom')})
        self.robot = robot
        self.cmd = self.create_publisher(JointState, 'cmd_effort', OUTPUT_QOS)
        self.state = self.create_publisher(DiagnosticArray, 'cm_state', OUTPUT_QOS)

    def answer(self, stamp):
        cmd = JointState(name=list(JOINT_NAMES), effort=[0.0, 0.0])
        cmd.header.stamp = stamp
        state = DiagnosticArray()
        state.header.stamp = stamp
        for axis in ('speed', 'steering'):
            status = DiagnosticStatus(name=f'{self.robot}/{axis}', hardware_id=self.robot)
            status.values = [KeyValue(key=k, value=repr(0.123456789)) for k in CM_STATE_KEYS]
            state.status.append(status)
        return [(self.cmd, cmd), (self.state, state)]


# The stand-ins of one robot's chain (r1 leads, the others follow it).
RELAY_KINDS = {'reference': lambda r: ReferenceRelay(r, leader=r if r == 'r1' else 'r1'),
               'kinematic_controller': KinematicRelay, 'inner_loop': InnerLoopRelay}


def relays_of(robot: str) -> list:
    return [make(robot) for make in RELAY_KINDS.values()]


HOSTINGS = ('all', 'bus', 'robot', 'node')


def serve_relays(kind: str, robot: str) -> int:
    """One relay (``kind``), or a robot's three (``robot``), in this process until
    SIGTERM/SIGINT, as every node process runs: the children of hostings ``node`` and
    ``robot``."""
    kinds = list(RELAY_KINDS) if kind == 'robot' else [kind]
    # A robot's relays share the bus, as a --compose robot container's nodes do (it
    # begins at the first /clock after t = 0).
    return run_nodes([lambda k=k: RELAY_KINDS[k](robot) for k in kinds],
                     in_process=kind == 'robot')


def _spawn_relays(robots: List[str], hosting: str) -> list:
    """The relays' processes, started as a launch starts its nodes: forks of this process
    where it may fork (sim_bridge.run.forked: before it joins ROS), else fresh Pythons."""
    kinds = ['robot'] if hosting == 'robot' else list(RELAY_KINDS)
    fork = forked.may_fork()
    if fork:
        forked.load_type_support()         # as the launcher does before its forks
    children = []
    for robot in robots:
        for kind in kinds:
            argv = [sys.executable, '-m', 'sim_bridge.tools.bench_messaging', '--serve',
                    kind, robot]
            children.append(forked.fork_module(argv, dict(os.environ), sys.stderr.fileno())
                            if fork else subprocess.Popen(argv, stdin=subprocess.DEVNULL))
    return children


def _stop(children: list) -> None:
    for child in children:
        child.send_signal(signal.SIGTERM)
    for child in children:
        try:
            child.wait(timeout=10)
        except subprocess.TimeoutExpired:
            child.kill()
            child.wait()


def _chains_connected(plant: StandInPlant, robots: List[str]) -> bool:
    """Every robot's states reach its three relays, its chain's links have both ends
    and its command comes back."""
    followers = len(robots) - 1
    for robot, (odom, joints, _load) in plant._pubs.items():
        # its kinematic controller and inner loop; r1's also every reference
        readers = 2 + (1 + followers if robot == 'r1' else 0)
        if odom.get_subscription_count() < readers or joints.get_subscription_count() < 1:
            return False
        if plant.count_publishers(f'/{robot}/cmd_effort') < 1:
            return False
        for link in ('virtual_odom', 'cmd_vel'):      # inside the chain, as the launcher
            topic = f'/{robot}/{link}'
            if plant.count_publishers(topic) < 1 or plant.count_subscribers(topic) < 1:
                return False
    return True


def measure(n_robots: int, seconds: float, hosting: str = 'all') -> dict:
    """Steps per second of the stand-in graph for n_robots, hosted as ``hosting`` says
    (HOSTINGS, module docstring)."""
    if hosting not in HOSTINGS:
        raise ValueError(f'hosting must be one of {HOSTINGS}, got {hosting!r}')
    robots = [f'r{i}' for i in range(1, n_robots + 1)]
    started = time.monotonic()        # the start-up floor counts from here
    children = [] if hosting in ('all', 'bus') else _spawn_relays(robots, hosting)
    nodes, executor = [], None
    try:
        if hosting == 'bus':
            in_process.enable()
        rclpy.init()
        nodes.append(StandInPlant(robots))
        plant = nodes[0]
        if hosting in ('all', 'bus'):
            for robot in robots:
                nodes += relays_of(robot)
        executor = make_executor()
        for node in nodes:
            executor.add_node(node)
        settle = time.monotonic() + 2.0                  # discovery inside the process
        deadline = time.monotonic() + 120.0
        connected_s = None
        while connected_s is None or time.monotonic() < settle:
            executor.spin_once(timeout_sec=0.05)
            if connected_s is None and _chains_connected(plant, robots):
                connected_s = time.monotonic() - started
            if time.monotonic() > deadline:
                raise RuntimeError('the stand-in chains did not connect within 120 s')
        warm = time.monotonic() + (1.0 if not children else 3.0)
        in_process.start_direct_delivery()       # as the plant does at t = 0 (bus only)
        plant.publish_state()
        last_steps, last_change = plant.steps, time.monotonic()
        while time.monotonic() < warm or plant.steps == 0:
            executor.spin_once(timeout_sec=0.05)
            if plant.steps != last_steps:
                last_steps, last_change = plant.steps, time.monotonic()
            elif time.monotonic() - last_change > 0.5:
                # a link inside a chain that matched after its first message: the relays
                # answer a repeated stamp again (LastAnswer), so say it once more
                plant.publish_state()
                last_change = time.monotonic()
            if time.monotonic() > deadline:
                raise RuntimeError('the stand-in chains never answered')
        steps0, t0 = plant.steps, time.monotonic()
        while time.monotonic() - t0 < seconds:
            executor.spin_once(timeout_sec=0.05)
        steps, wall = plant.steps - steps0, time.monotonic() - t0
    finally:
        if executor is not None:
            executor.shutdown()
        for node in nodes:
            node.destroy_node()
        rclpy.try_shutdown()
        in_process.disable()
        _stop(children)
    rate = steps / wall
    return {'robots': n_robots, 'hosting': hosting, 'processes': 1 + len(children),
            'steps_per_s': rate, 'rtf': rate * PERIOD_NS * 1e-9,
            'ms_per_step': 1e3 / rate if rate else float('nan'), 'startup_s': connected_s}


def measure_apart(n_robots: int, seconds: float, hosting: str,
                  sched: Optional[str] = None) -> dict:
    """``measure`` in a Python of its own, under the scheduling policy a lockstep launch
    would set (or ``sched``): its ROS context, its bus and its policy leave this process
    untouched, and it may fork its relays (it has not joined ROS). A failure is
    ``{'error': its last line}``."""
    code = ('import json, sys; from sim_bridge.tools import bench_messaging as b; '
            'from sim_bridge.run import scheduling; '
            'p = scheduling.launch_policy(sys.argv[4] or None, realtime=False); '
            'p and scheduling.apply_policy(p); '
            'print(json.dumps(b.measure(int(sys.argv[1]), float(sys.argv[2]), sys.argv[3])))')
    out = subprocess.run([sys.executable, '-c', code, str(n_robots), repr(seconds), hosting,
                          sched or ''], capture_output=True, text=True, timeout=300 + seconds)
    if out.returncode != 0:
        return {'error': (out.stderr.strip().splitlines() or ['failed'])[-1]}
    return json.loads(out.stdout.strip().splitlines()[-1])


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    parser.add_argument('--robots', default='2,10', help='robot counts, comma-separated')
    parser.add_argument('--seconds', type=float, default=10.0, help='[s wall] per count')
    parser.add_argument('--hosting', default='all',
                        help='comma-separated: all, bus, robot, node (module docstring)')
    parser.add_argument('--sched', choices=scheduling.POLICIES,
                        help='CPU scheduling policy of every process (default: what a '
                        'lockstep launch would set, batch unless started under another '
                        'than the usual one)')
    parser.add_argument('--serve', nargs=2, metavar=('KIND', 'ROBOT'), help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if args.serve:
        return serve_relays(*args.serve)
    policy = scheduling.launch_policy(args.sched, realtime=False)   # as a lockstep launch
    problem = policy and scheduling.apply_policy(policy)   # the relays' processes inherit it
    if problem:
        print(problem, file=sys.stderr)
    hostings = args.hosting.split(',')
    if any(h not in HOSTINGS for h in hostings):
        parser.error(f'--hosting: comma-separated names of {", ".join(HOSTINGS)}, '
                     f'got {args.hosting!r}')
    print(f'{machine.describe(os.getloadavg())}, '
          f'executor {executor_kind()}, scheduling {scheduling.current_policy()}')
    print('| robots | hosting | processes | steps/s | real-time factor (T = 0.025 s) | ms per step '
          '| start-up [s] |')
    print('|---:|---|---:|---:|---:|---:|---:|')
    for n in (int(x) for x in args.robots.split(',')):
        for hosting in hostings:
            r = measure_apart(n, args.seconds, hosting, args.sched)
            if 'error' in r:
                print(f"| {n} | {hosting} | FAILED: {r['error']} |", flush=True)
                continue
            print(f"| {r['robots']} | {r['hosting']} | {r['processes']} | {r['steps_per_s']:.0f} | "
                  f"{r['rtf']:.1f} | {r['ms_per_step']:.2f} | {r['startup_s']:.2f} |", flush=True)
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
