"""The plant node in lockstep: it waits for commands, steps exactly one period per command
set; with policy wait it never steps without every command and ends the run, naming the
robot, when one stops answering for stall_timeout; with hold/stop it steps without it and
reports the run as not fully lockstep."""
import time

import pytest
from diagnostic_msgs.msg import DiagnosticArray
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy, qos_profile_sensor_data
from visualization_msgs.msg import MarkerArray

from sim_bridge.plant import lockstep as ls

from plant_fixtures import PlantClient, PlantProcess, T_NS, finite_state, odom_record, speed

pytestmark = pytest.mark.integration


def base_params(robots, **over):
    params = {'robots': list(robots), 'startup_timeout': 10.0, 'progress_period': 0.0,
              'marker_period': 0.0, 'world': {'settle_time': 0.1}}
    for index, (name, actuator) in enumerate(robots.items()):
        params[name] = {'actuator': actuator, 'initial_pose': [0.0, -6.0 * index, 0.0]}
    params.update(over)
    return params


REPORT_QOS = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                        durability=DurabilityPolicy.TRANSIENT_LOCAL)


def listen_for_report(client):
    """The plant's /plant/run_report messages, as RunReports (appended as they come)."""
    reports = []
    client.node.create_subscription(
        DiagnosticArray, '/plant/run_report',
        lambda m: reports.append(ls.RunReport.from_key_values(
            [(kv.key, kv.value) for kv in m.status[0].values])), REPORT_QOS)
    return reports


@pytest.fixture
def client_factory():
    clients = []

    def make(robots):
        clients.append(PlantClient(robots))
        return clients[-1]
    yield make
    for c in clients:
        c.close()


def test_waits_for_commands_then_steps_exactly_one_period_per_command(tmp_path, client_factory):
    robots = {'r1': 'effort'}
    client = client_factory(robots)
    markers = []
    client.node.create_subscription(MarkerArray, '/plant/markers', markers.append,
                                    qos_profile_sensor_data)
    params = base_params(robots, lockstep_timeout=60.0, marker_period=0.25)
    with PlantProcess(tmp_path, params) as plant:
        assert client.wait_for_plant(), plant.log()
        assert client.last_stamp('r1') == 0
        # No command: the plant must not advance.
        client.spin_for(1.5)
        assert set(client.clock_ns) == {0}
        assert [client.last_stamp('r1')] == [0] and len(client.odom['r1']) == 1
        # Future-stamped and stale commands do not count either.
        client.send('r1', T_NS, 100.0, 0.0)
        client.spin_for(0.5)
        assert len(client.odom['r1']) == 1
        # One correctly stamped command -> exactly one step of exactly T.
        for k in range(20):
            n = len(client.odom['r1'])
            client.send('r1', k * T_NS, 2000.0, 0.0)
            assert client.spin_until(lambda: len(client.odom['r1']) > n, 10.0), plant.log()
            client.spin_for(0.02)
            assert len(client.odom['r1']) == n + 1          # one state per command set
            assert client.last_stamp('r1') == (k + 1) * T_NS
        client.send('r1', 5 * T_NS, 2000.0, 0.0)            # stale: ignored
        client.spin_for(0.3)
        assert client.last_stamp('r1') == 20 * T_NS
        stamps = [s for s in client.clock_ns]
        assert stamps == [k * T_NS for k in range(21)]
        joint_stamps = [j.header.stamp for j in client.joints['r1']]
        assert [(s.sec, s.nanosec) for s in joint_stamps][-1] == (0, 500_000_000)
        # The drive torque moved the robot forward.
        assert 0.05 < speed(client.odom['r1'][-1]) < 5.0
        assert all(finite_state(m) for m in client.odom['r1'])
        # Markers every 0.25 s of sim time (steps 0, 10, 20; best effort: allow a loss).
        marker_stamps = {(m.markers[0].header.stamp.sec, m.markers[0].header.stamp.nanosec)
                         for m in markers}
        assert {(0, 250_000_000), (0, 500_000_000)} & marker_stamps, marker_stamps
        assert marker_stamps <= {(0, 0), (0, 250_000_000), (0, 500_000_000)}
        body = markers[-1].markers[0]
        assert body.type == body.CUBE and body.header.frame_id == 'map'
        assert body.pose.position.x == pytest.approx(client.odom['r1'][-1].pose.pose.position.x
                                                     + 0.95, abs=0.05)
        assert plant.stop() == 0


def test_late_robot_is_named_and_the_plant_keeps_stepping(tmp_path, client_factory):
    robots = {'r1': 'effort', 'r2': 'drive'}
    client = client_factory(robots)
    params = base_params(robots, lockstep_timeout=0.5, missing_command_policy='stop')
    reports = listen_for_report(client)
    answering = {'r1', 'r2'}
    client.responder = lambda robot, stamp, odom: (0.0, 0.0) if robot in answering else None
    with PlantProcess(tmp_path, params) as plant:
        assert client.wait_for_plant(), plant.log()
        assert client.spin_until(lambda: client.last_stamp('r2') >= 40 * T_NS, 15.0), plant.log()
        assert 'late' not in plant.log()
        answering.discard('r2')
        k = client.last_stamp('r1') // T_NS
        # Still stepping, one step per lockstep_timeout, with r2 braked.
        assert client.spin_until(lambda: client.last_stamp('r1') >= (k + 5) * T_NS, 10.0), \
            plant.log()
        log = plant.log()
        late_lines = [line for line in log.splitlines() if 'lockstep: no command' in line]
        assert late_lines and "['r2']" in late_lines[0] and 'r1' not in late_lines[0], log
        assert "'stop'" in late_lines[0]
        answering.add('r2')
        k = client.last_stamp('r1') // T_NS
        assert client.spin_until(lambda: client.last_stamp('r1') >= (k + 20) * T_NS, 10.0)
        assert "commands from ['r2'] back on time" in plant.log()
        assert plant.stop() == 0
        summary = [line for line in plant.log().splitlines() if 'shutting down' in line]
        assert 'r1: 0 late, 0 refused' in summary[0] and 'r2: 0 late' not in summary[0]
        assert 'NOT fully lockstep' in summary[0] and "policy 'stop'" in summary[0]
        # The run report (latched, sent before the plant exits) lists every late step.
        assert client.spin_until(lambda: reports, 10.0)
        report = reports[-1]
        assert report.outcome == 'interrupted' and not report.fully_lockstep
        assert report.late_step_count >= 3 and report.late_count('r1') == 0
        assert all(late == ('r2',) for _stamp, late in report.late_steps)


def test_wait_policy_does_not_step_without_a_silent_robot_and_stalls_naming_it(
        tmp_path, client_factory):
    robots = {'r1': 'effort', 'r2': 'drive'}
    client = client_factory(robots)
    reports = listen_for_report(client)
    params = base_params(robots, lockstep_timeout=0.3, stall_timeout=3.0)
    answering = {'r1', 'r2'}
    client.responder = lambda robot, stamp, odom: (0.0, 0.0) if robot in answering else None
    with PlantProcess(tmp_path, params) as plant:
        assert client.wait_for_plant(), plant.log()
        assert client.spin_until(lambda: client.last_stamp('r2') >= 40 * T_NS, 15.0), plant.log()
        answering.discard('r2')
        code = None
        deadline = time.monotonic() + 60.0
        while code is None and time.monotonic() < deadline:
            client.spin_for(0.1)
            code = plant.proc.poll()
        assert code == 3, plant.log()
        log = plant.log()
        k = client.last_stamp('r1')
        # It never stepped past the state r2 did not answer.
        assert client.last_stamp('r2') == k and client.clock_ns[-1] == k
        t = ls.format_stamp(k)
        assert f"lockstep: waiting" in log and f"stamped {t} s from ['r2']" in log, log
        assert (f'lockstep stalled: no command stamped {t} s from r2 after 3.' in log
                and 'nothing on /r2/cmd_drive' in log and 'exit code 3' in log), log
        assert 'late' not in log.replace('0 late', ''), log
        assert client.spin_until(lambda: reports, 10.0)
        report = reports[-1]
        assert report.outcome == 'stalled' and report.fully_lockstep
        assert report.stall.robots == ('r2',) and report.stall.stamp_ns == k
        assert report.stall.waited_s >= 3.0


def test_wait_policy_rides_out_a_silence_shorter_than_the_stall_limit(tmp_path, client_factory):
    robots = {'r1': 'effort', 'r2': 'effort'}
    client = client_factory(robots)
    reports = listen_for_report(client)
    params = base_params(robots, lockstep_timeout=0.3, stall_timeout=30.0, duration=2.0)
    held_back = []

    def responder(robot, stamp, odom):
        if robot == 'r2' and stamp == 30 * T_NS:
            held_back.append(stamp)       # answered later, from the test loop
            return None
        return (500.0, 0.0)
    client.responder = responder
    with PlantProcess(tmp_path, params) as plant:
        assert client.wait_for_plant(), plant.log()
        assert client.spin_until(lambda: held_back, 15.0), plant.log()
        client.spin_for(1.5)                 # r2 silent for longer than lockstep_timeout
        assert client.last_stamp('r1') == 30 * T_NS
        client.send('r2', 30 * T_NS, 500.0, 0.0)
        assert client.spin_until(lambda: plant.proc.poll() is not None, 60.0), plant.log()
        assert plant.wait(5.0) == 0, plant.log()
        client.spin_until(lambda: reports, 10.0)
    log = plant.log()
    assert "stamped 0.75 s from ['r2']" in log and 'every command stamped 0.75 s is in' in log
    for robot in robots:
        stamps = [m.header.stamp.sec * 10**9 + m.header.stamp.nanosec
                  for m in client.odom[robot]]
        # Every state once, in order; the waited-for one may come again (for a reader
        # that matched late), and only that one, with the same content.
        assert sorted(set(stamps)) == [k * T_NS for k in range(81)] == \
            [s for i, s in enumerate(stamps) if i == 0 or s != stamps[i - 1]]
        repeats = [m for m in client.odom[robot] if m.header.stamp.sec * 10**9
                   + m.header.stamp.nanosec == 30 * T_NS]
        assert all(odom_record(m) == odom_record(repeats[0]) for m in repeats)
        assert len(stamps) - 81 == len(repeats) - 1
    assert reports and reports[-1].outcome == 'completed' and reports[-1].fully_lockstep
    assert 'published again' in log
    assert "fully lockstep: each of the 80 steps had every robot's command" in log
