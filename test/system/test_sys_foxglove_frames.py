"""One recorded quick run with --foxglove: a WebSocket client sees the advertised channels
and decodes /r2/formation_error to the bag's values (by stamp); the bag's frames are
REP 105's (one fixed frame `map`, child frames `<robot>/base_link`, docs/interfaces.md)."""
import asyncio
import json
import os
import socket
import subprocess
import sys
import time

import pytest

pytestmark = [pytest.mark.integration, pytest.mark.slow]

TOPIC = '/r2/formation_error'
TYPE = 'geometry_msgs/msg/Vector3Stamped'
RUN_LIMIT_S = 300.0          # [s wall] a bound against a hang, never an expectation


def _free_port():
    with socket.socket() as s:
        s.bind(('127.0.0.1', 0))
        return s.getsockname()[1]


def _other_local_address():
    """A non-loopback address of this computer, if it has one (no packet is sent)."""
    try:
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
            s.connect(('10.255.255.255', 1))
            address = s.getsockname()[0]
    except OSError:
        return None
    return None if address.startswith('127.') else address


async def _client(port, launcher):
    """Connect (retrying while the launcher runs), subscribe to TOPIC once advertised,
    collect every frame until the server goes away."""
    import websockets
    from sim_bridge.foxglove.bridge import SUBPROTOCOL, parse_server_binary
    deadline = time.monotonic() + RUN_LIMIT_S
    ws = None
    while ws is None:
        if launcher.poll() is not None or time.monotonic() > deadline:
            return None
        try:
            ws = await websockets.connect(f'ws://127.0.0.1:{port}', subprotocols=[SUBPROTOCOL],
                                          max_size=None, open_timeout=5)
        except (OSError, asyncio.TimeoutError, websockets.InvalidHandshake):
            await asyncio.sleep(0.1)
    out = {'subprotocol': ws.subprotocol, 'server_info': None, 'channels': {},
           'messages': [], 'times': []}
    sub_id = 7

    async def subscribe(channel_id):
        await ws.send(json.dumps({'op': 'subscribe', 'subscriptions': [
            {'id': sub_id, 'channelId': channel_id}]}))
    try:
        while time.monotonic() < deadline:
            try:
                frame = await asyncio.wait_for(ws.recv(), timeout=1.0)
            except asyncio.TimeoutError:
                if launcher.poll() is not None:
                    break
                continue
            if isinstance(frame, str):
                msg = json.loads(frame)
                if msg['op'] == 'serverInfo':
                    out['server_info'] = msg
                elif msg['op'] == 'advertise':
                    for ch in msg['channels']:
                        out['channels'][ch['topic']] = ch
                        if ch['topic'] == TOPIC:
                            await subscribe(ch['id'])
                elif msg['op'] == 'status' and TOPIC in out['channels'] and \
                        msg.get('message') == f'Unknown channel ID: {out["channels"][TOPIC]["id"]}':
                    # foxglove-sdk 0.30.3 can advertise a new channel a moment before it
                    # accepts subscriptions to it (seen in 2 of 6 runs, the subscription
                    # sent on the advertisement): a client asks again, as an app would
                    await asyncio.sleep(0.1)
                    await subscribe(out['channels'][TOPIC]['id'])
                continue
            kind, fields = parse_server_binary(frame)
            if kind == 'message' and fields[0] == sub_id:
                out['messages'].append(fields[1:])
            elif kind == 'time':
                out['times'].append(fields[0])
    except websockets.ConnectionClosed:
        pass
    finally:
        await ws.close()
    return out


@pytest.fixture(scope='module')
def foxglove_run(repo_root, tmp_path_factory):
    run_dir = tmp_path_factory.mktemp('foxglove') / 'run'
    port = _free_port()
    log = open(run_dir.parent / 'launch.log', 'w')
    launcher = subprocess.Popen(
        [sys.executable, '-m', 'sim_bridge.run.launcher', 'quick', '--duration', '10',
         '--max-rtf', '2',      # 5 s of wall time at least: the client joins a running run
         '--foxglove', str(port), '--run-dir', str(run_dir), '--no-plots', '--quiet'],
        cwd=repo_root, stdout=log, stderr=subprocess.STDOUT,
        env={**os.environ, 'REPO_ROOT': str(repo_root)})
    other = _other_local_address()
    try:
        seen = asyncio.run(_client(port, launcher))
        # Bounded by the launcher's own limits; this only guards against a hang.
        code = launcher.wait(timeout=RUN_LIMIT_S)
    finally:
        if launcher.poll() is None:
            launcher.kill()
        log.close()
    text = (run_dir.parent / 'launch.log').read_text()
    assert code == 0, text[-3000:]
    assert seen is not None, 'never connected to the Foxglove server: ' + text[-2000:]
    return run_dir, seen, port, other


def test_foxglove_client_decodes_what_the_bag_recorded(foxglove_run):
    from rclpy.serialization import deserialize_message
    from geometry_msgs.msg import Vector3Stamped
    from sim_bridge.bag.reader import open_bag
    from sim_bridge.bag.schema import schema_text
    run_dir, seen, _port, _other = foxglove_run
    assert seen['subprotocol'] == 'foxglove.sdk.v1'
    assert 'time' in seen['server_info']['capabilities']
    for topic in ('/clock', '/r1/odom', '/r2/odom', '/r2/virtual_odom', '/plant/markers',
                  TOPIC, '/r2/cm_state'):
        assert topic in seen['channels'], sorted(seen['channels'])
    channel = seen['channels'][TOPIC]
    assert (channel['encoding'], channel['schemaName'], channel['schemaEncoding']) == \
        ('cdr', TYPE, 'ros2msg')
    assert channel['schema'] == schema_text(TYPE)        # the bag writer's schema text

    bag = {}
    for m in open_bag(run_dir / 'bag').messages(TOPIC):
        msg = deserialize_message(m.data, Vector3Stamped)
        stamp = msg.header.stamp.sec * 10**9 + msg.header.stamp.nanosec
        bag[stamp] = (m.data, (msg.vector.x, msg.vector.y, msg.vector.z))
    assert len(bag) == 401                              # 10 s at T = 0.025 s
    received = {}
    for log_time, payload in seen['messages']:
        msg = deserialize_message(payload, Vector3Stamped)
        stamp = msg.header.stamp.sec * 10**9 + msg.header.stamp.nanosec
        received[stamp] = (log_time, payload, (msg.vector.x, msg.vector.y, msg.vector.z))
        assert msg.header.frame_id == 'r2/base_link'
    # The client connects while the run goes on: it sees a part of it, which must be
    # the bag's, value for value and byte for byte.
    assert len(received) >= 20, len(received)
    for stamp, (log_time, payload, values) in sorted(received.items()):
        assert stamp in bag, stamp
        assert values == bag[stamp][1], (stamp, values, bag[stamp][1])
        assert payload == bag[stamp][0]
        assert abs(log_time - stamp) <= 10**9          # sim time, not the wall clock
    assert seen['times'] and max(seen['times']) <= 10 * 10**9 + 10**9
    print('foxglove vs bag (stamp [s]: x_e, y_e, theta_e):')
    for stamp in sorted(received)[::max(1, len(received) // 5)]:
        print(f'  {stamp / 1e9:.3f}: ws {received[stamp][2]} bag {bag[stamp][1]}')


def test_foxglove_server_is_loopback_only_by_default(foxglove_run):
    run_dir, _seen, port, other = foxglove_run
    log = (run_dir / 'logs' / 'foxglove_bridge.log').read_text()
    assert f'serving Foxglove WebSocket on ws://127.0.0.1:{port}' in log
    if other is None:
        pytest.skip('this computer has no non-loopback address to try')
    with socket.socket() as s:
        s.settimeout(2.0)
        assert s.connect_ex((other, port)) != 0     # nothing listens there


def test_bag_frames_follow_rep_105(foxglove_run):
    """One fixed frame (map) for every pose, path and marker; each robot's body frame
    <robot>/base_link as odometry's child and as the frame of its commands and errors."""
    from sim_bridge.bag.reader import decode, open_bag
    run_dir = foxglove_run[0]
    frames = {}
    for m in open_bag(run_dir / 'bag').messages():
        if m.type_name in ('nav_msgs/msg/Odometry', 'geometry_msgs/msg/Vector3Stamped',
                           'geometry_msgs/msg/TwistStamped'):
            msg = decode(m.type_name, m.data)
            frames.setdefault(m.topic, set()).add(
                (msg.header.frame_id, getattr(msg, 'child_frame_id', None)))
        elif m.type_name == 'visualization_msgs/msg/MarkerArray':
            msg = decode(m.type_name, m.data)
            frames.setdefault(m.topic, set()).update(
                (mk.header.frame_id, None) for mk in msg.markers)
    expected = {'/plant/markers': {('map', None)}}
    for r in ('r1', 'r2'):
        expected.update({
            f'/{r}/odom': {('map', f'{r}/base_link')},
            f'/{r}/virtual_odom': {('map', f'{r}/virtual')},
            f'/{r}/formation_error': {(f'{r}/base_link', None)},
            f'/{r}/cmd_vel': {(f'{r}/base_link', None)}})
    assert frames == expected
