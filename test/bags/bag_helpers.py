"""Helpers for the bag tests: bag builders and argv of real node processes."""
import signal
import sys
from pathlib import Path

from rclpy.serialization import serialize_message

HERE = Path(__file__).resolve().parent
PUBLISHER = HERE / 'publisher_proc.py'
RELIABLE = {
    'history': 'keep_last', 'depth': 10, 'reliability': 'reliable', 'durability': 'volatile',
    'deadline': {'sec': 0, 'nsec': 0}, 'lifespan': {'sec': 0, 'nsec': 0},
    'liveliness': 'automatic', 'liveliness_lease_duration': {'sec': 0, 'nsec': 0},
    'avoid_ros_namespace_conventions': False}


def float_msgs(n):
    from std_msgs.msg import Float64
    return [serialize_message(Float64(data=float(i))) for i in range(n)]


def odom_msg(i):
    """The Odometry publisher_proc.py sends as message i."""
    import publisher_proc
    return publisher_proc.make('odom', i)


def recorder_argv(output, *params):
    argv = [sys.executable, '-m', 'sim_bridge.bag_nodes.recorder', '--ros-args',
            '-p', f'output:={output}']
    for p in params:
        argv += ['-p', p]
    return argv


def player_argv(bag, *params):
    argv = [sys.executable, '-m', 'sim_bridge.bag_nodes.player', '--ros-args', '-p', f'bag:={bag}']
    for p in params:
        argv += ['-p', p]
    return argv


def publisher_argv(count, rate, *specs):
    return [sys.executable, str(PUBLISHER), str(count), str(rate), *specs]


def stop(proc, sig=signal.SIGINT, timeout=20):
    """Send sig, wait, return the exit code."""
    proc.send_signal(sig)
    return proc.wait(timeout=timeout)


def log_text(proc):
    return Path(proc.log_path).read_text()
