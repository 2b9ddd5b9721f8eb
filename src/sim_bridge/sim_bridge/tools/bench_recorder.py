"""Recorder throughput benchmark (not a test): highest message rate recorded with zero loss.

usage: python -m sim_bridge.tools.bench_recorder [--seconds S] [--rates R ...] [--types float64 odom]
For each message type and target rate a publisher process sends S*R messages on one
topic as fast as scheduled; a recorder process records them; the bag is counted.
"""
import argparse
import os
import signal
import subprocess
import sys
import tempfile
import time


def _publish(count, rate, kind):
    import rclpy
    from nav_msgs.msg import Odometry
    from rclpy.duration import Duration
    from rclpy.qos import QoSProfile
    from std_msgs.msg import Float64
    rclpy.init()
    node = rclpy.create_node('bench_publisher')
    msg_type = Float64 if kind == 'float64' else Odometry
    pub = node.create_publisher(msg_type, '/bench', QoSProfile(depth=1000))
    while pub.get_subscription_count() == 0:
        time.sleep(0.05)
    time.sleep(0.3)
    msg = msg_type()
    start = time.monotonic()
    for i in range(count):
        due = start + i / rate
        delay = due - time.monotonic()
        if delay > 0:
            time.sleep(delay)
        if kind == 'float64':
            msg.data = float(i)
        else:
            msg.pose.pose.position.x = float(i)
        pub.publish(msg)
    elapsed = time.monotonic() - start
    pub.wait_for_all_acked(Duration(seconds=10))
    print(f'PUBLISHED {count} {elapsed:.6f}', flush=True)
    rclpy.shutdown()


def run_case(kind, rate, seconds, workdir):
    """-> (published, recorded, achieved publish rate [msg/s])."""
    from sim_bridge.bag.reader import open_bag
    out = os.path.join(workdir, f'{kind}_{rate}')
    count = int(rate * seconds)
    rec = subprocess.Popen([sys.executable, '-m', 'sim_bridge.bag_nodes.recorder', '--ros-args',
                            '-p', f'output:={out}', '-p', "topics:=['/bench']",
                            '-p', 'queue_depth:=10000', '-p', 'compression:=zstd'],
                           stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        pub = subprocess.run([sys.executable, '-m', 'sim_bridge.tools.bench_recorder', '--publish',
                              str(count), str(rate), kind], capture_output=True, text=True,
                             timeout=seconds * 20 + 60)
        line = [x for x in pub.stdout.splitlines() if x.startswith('PUBLISHED')][0]
        elapsed = float(line.split()[2])
        rec.send_signal(signal.SIGINT)
        rec.wait(timeout=60)
    finally:
        if rec.poll() is None:
            rec.kill()
            rec.wait()
    recorded = open_bag(out).message_count
    return count, recorded, count / elapsed


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--publish', nargs=3, help=argparse.SUPPRESS)
    parser.add_argument('--seconds', type=float, default=3.0)
    parser.add_argument('--rates', type=float, nargs='+', default=[1000, 2000, 5000, 10000])
    parser.add_argument('--types', nargs='+', default=['float64', 'odom'])
    args = parser.parse_args(argv)
    if args.publish:
        _publish(int(args.publish[0]), float(args.publish[1]), args.publish[2])
        return 0
    print(f'{"type":8} {"target/s":>9} {"achieved/s":>11} {"published":>10} '
          f'{"recorded":>9} {"lost":>6}')
    with tempfile.TemporaryDirectory() as workdir:
        for kind in args.types:
            best = 0.0
            for rate in args.rates:
                published, recorded, achieved = run_case(kind, rate, args.seconds, workdir)
                lost = published - recorded
                print(f'{kind:8} {rate:9.0f} {achieved:11.0f} {published:10d} {recorded:9d} '
                      f'{lost:6d}', flush=True)
                if lost == 0:
                    best = max(best, achieved)
            print(f'{kind}: highest achieved rate with zero loss: {best:.0f} msg/s', flush=True)
    return 0


if __name__ == '__main__':
    sys.exit(main())
