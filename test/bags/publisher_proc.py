"""Test helper process: publishes numbered messages at a fixed rate, then exits 0.

usage: publisher_proc.py COUNT RATE_HZ TOPIC:TYPE [TOPIC:TYPE ...]
TYPE is 'float64' (std_msgs/Float64, data = i) or 'odom' (nav_msgs/Odometry,
pose.position.x = i, header.stamp = i ms, child_frame_id = 'c<i>').
Waits (up to 20 s) for a subscriber on every topic before the first message and for all
acknowledgements after the last.
"""
import sys
import time

import rclpy
from nav_msgs.msg import Odometry
from rclpy.qos import QoSProfile
from std_msgs.msg import Float64


def make(kind, i):
    if kind == 'float64':
        return Float64(data=float(i))
    msg = Odometry()
    msg.header.frame_id = 'map'
    msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(i, 1000)
    msg.header.stamp.nanosec *= 1_000_000
    msg.child_frame_id = f'c{i}'
    msg.pose.pose.position.x = float(i)
    msg.twist.twist.angular.z = -0.5 * i
    return msg


def main():
    count, rate = int(sys.argv[1]), float(sys.argv[2])
    specs = [a.split(':') for a in sys.argv[3:]]
    rclpy.init()
    node = rclpy.create_node('test_publisher')
    pubs = [(node.create_publisher(Float64 if k == 'float64' else Odometry, t,
                                   QoSProfile(depth=1000)), k) for t, k in specs]
    deadline = time.monotonic() + 20.0
    while any(p.get_subscription_count() == 0 for p, _ in pubs):
        if time.monotonic() > deadline:
            print('publisher_proc: no subscriber', file=sys.stderr)
            return 3
        time.sleep(0.05)
    time.sleep(0.2)
    start = time.monotonic()
    for i in range(count):
        due = start + i / rate
        delay = due - time.monotonic()
        if delay > 0:
            time.sleep(delay)
        for pub, kind in pubs:
            pub.publish(make(kind, i))
    for pub, _ in pubs:
        pub.wait_for_all_acked(rclpy.duration.Duration(seconds=10))
    node.destroy_node()
    rclpy.shutdown()
    return 0


if __name__ == '__main__':
    sys.exit(main())
