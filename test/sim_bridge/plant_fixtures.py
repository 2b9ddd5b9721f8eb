"""Helpers for the plant node's integration tests: the plant as a real process, and a
test-side rclpy node that answers its states with commands (or does not)."""
import math
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import yaml

import rclpy
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from geometry_msgs.msg import TwistStamped
from nav_msgs.msg import Odometry
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState

from sim_bridge.plant import conversions as conv

STATE_QOS = QoSProfile(reliability=ReliabilityPolicy.RELIABLE, history=HistoryPolicy.KEEP_LAST,
                       depth=10, durability=DurabilityPolicy.VOLATILE)
CLOCK_QOS = QoSProfile(reliability=ReliabilityPolicy.RELIABLE, history=HistoryPolicy.KEEP_LAST,
                       depth=10)
T_NS = 25_000_000


class PlantProcess:
    """`python -m sim_bridge.plant.node` with a params file written from a dict."""

    def __init__(self, tmp_path, params, extra=()):
        self.params_path = Path(tmp_path) / 'plant_params.yaml'
        self.params_path.write_text(yaml.safe_dump({'plant': {'ros__parameters': params}}))
        self.log_path = Path(tmp_path) / 'plant.log'
        self.extra = list(extra)
        self.proc = None

    def start(self):
        self._log = open(self.log_path, 'w')
        cmd = [sys.executable, '-m', 'sim_bridge.plant.node', '--ros-args',
               '--params-file', str(self.params_path)] + self.extra
        self.proc = subprocess.Popen(cmd, stdout=self._log, stderr=subprocess.STDOUT,
                                     env=dict(os.environ))
        return self

    def log(self):
        return self.log_path.read_text() if self.log_path.exists() else ''

    def wait(self, timeout):
        """Exit code, or None if still running after timeout [s]."""
        try:
            return self.proc.wait(timeout=timeout)
        except subprocess.TimeoutExpired:
            return None

    def stop(self, sig=signal.SIGINT, timeout=10.0):
        """Send sig; returns the exit code (kills and fails loudly if it does not exit)."""
        if self.proc.poll() is None:
            self.proc.send_signal(sig)
        code = self.wait(timeout)
        if code is None:
            self.proc.kill()
            self.proc.wait(5)
            raise AssertionError(f'plant ignored {sig!r} for {timeout} s:\n{self.log()}')
        return code

    def close(self):
        if self.proc is not None and self.proc.poll() is None:
            self.proc.kill()
            self.proc.wait(5)
        if getattr(self, '_log', None):
            self._log.close()

    def __enter__(self):
        return self.start()

    def __exit__(self, *exc):
        self.close()


def run_plant_to_exit(tmp_path, params, extra=(), timeout=20.0):
    """Start the plant, wait for it to exit on its own; (exit code, log)."""
    plant = PlantProcess(tmp_path, params, extra)
    with plant:
        code = plant.wait(timeout)
        assert code is not None, f'plant did not exit within {timeout} s:\n{plant.log()}'
    return code, plant.log()


def odom_record(msg):
    """Every number of an Odometry message, as a tuple of floats (bit-exact comparison)."""
    p, q = msg.pose.pose.position, msg.pose.pose.orientation
    t = msg.twist.twist
    return (conv.time_to_ns(msg.header.stamp), p.x, p.y, p.z, q.x, q.y, q.z, q.w,
            t.linear.x, t.linear.y, t.linear.z, t.angular.x, t.angular.y, t.angular.z)


class PlantClient:
    """Test-side node: command publishers, /clock and state subscribers, and an optional
    responder answering every odom stamped t_k with a command stamped t_k."""

    def __init__(self, robots):
        self.context = Context()
        rclpy.init(context=self.context)
        self.node = Node('plant_test_client', context=self.context)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self.robots = dict(robots)          # name -> actuator
        self.clock_ns = []
        self.odom = {name: [] for name in self.robots}
        self.joints = {name: [] for name in self.robots}
        self.responder = None               # fn(robot, stamp_ns, odom) -> command or None
        self.pub = {}
        self.node.create_subscription(Clock, '/clock',
                                      lambda m: self.clock_ns.append(conv.time_to_ns(m.clock)),
                                      CLOCK_QOS)
        for name, actuator in self.robots.items():
            self.node.create_subscription(Odometry, f'/{name}/odom',
                                          lambda m, n=name: self._on_odom(n, m), STATE_QOS)
            self.node.create_subscription(JointState, f'/{name}/joint_states',
                                          lambda m, n=name: self.joints[n].append(m), STATE_QOS)
            self.pub[name] = self.publisher(name, actuator)

    def publisher(self, robot, actuator):
        if actuator == 'effort':
            return self.node.create_publisher(JointState, f'/{robot}/cmd_effort', STATE_QOS)
        return self.node.create_publisher(TwistStamped, f'/{robot}/cmd_drive', STATE_QOS)

    def _on_odom(self, robot, msg):
        self.odom[robot].append(msg)
        if self.responder is not None:
            stamp_ns = conv.time_to_ns(msg.header.stamp)
            command = self.responder(robot, stamp_ns, msg)
            if command is not None:
                self.send(robot, stamp_ns, *command)

    def send(self, robot, stamp_ns, a, b, names=None, extra=()):
        """Command stamped stamp_ns: effort (drive, steering) or drive (speed, angle)."""
        if self.robots.get(robot, 'effort') == 'effort':
            msg = JointState()
            msg.name = list(conv.JOINT_NAMES) if names is None else list(names)
            msg.effort = [float(a), float(b)] + [float(x) for x in extra]
        else:
            msg = TwistStamped()
            msg.twist.linear.x = float(a)
            msg.twist.angular.z = float(b)
        msg.header.stamp = conv.ns_to_time(stamp_ns)
        self.pub[robot].publish(msg)

    def spin_for(self, seconds):
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            self.executor.spin_once(timeout_sec=min(0.05, max(end - time.monotonic(), 0.0)))

    def spin_until(self, predicate, timeout):
        """Spin until predicate() is true; returns whether it became true in time."""
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            if predicate():
                return True
            self.executor.spin_once(timeout_sec=0.05)
        return predicate()

    def wait_for_plant(self, timeout=20.0):
        """Until the plant's first state (t_0) is in for every robot."""
        return self.spin_until(lambda: all(self.odom[n] for n in self.robots), timeout)

    def last_stamp(self, robot):
        return conv.time_to_ns(self.odom[robot][-1].header.stamp) if self.odom[robot] else None

    def close(self):
        self.executor.shutdown()
        self.node.destroy_node()
        rclpy.shutdown(context=self.context)


def speed(odom):
    return odom.twist.twist.linear.x


def finite_state(odom):
    return all(math.isfinite(v) for v in odom_record(odom)[1:])
