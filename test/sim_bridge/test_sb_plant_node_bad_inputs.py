"""Bad input changes nothing: refused commands, refused parameter changes, and a refused
configuration at start-up (non-zero exit naming the parameter)."""
import math

import pytest
from rcl_interfaces.msg import Parameter as ParameterMsg, ParameterType, ParameterValue
from rcl_interfaces.srv import SetParameters
from sensor_msgs.msg import JointState

from plant_fixtures import (PlantClient, PlantProcess, T_NS, finite_state, run_plant_to_exit,
                            speed)
from sim_bridge.plant import conversions as conv

pytestmark = pytest.mark.integration


def test_bad_commands_are_refused_and_the_robots_stay_sane(tmp_path):
    robots = {'r1': 'effort', 'r2': 'drive'}
    params = {'robots': list(robots), 'lockstep_timeout': 5.0, 'progress_period': 0.0,
              'marker_period': 0.0, 'world': {'settle_time': 0.1},
              'r1': {'actuator': 'effort', 'initial_pose': [0.0, 0.0, 0.0]},
              'r2': {'actuator': 'drive', 'initial_pose': [0.0, -8.0, 0.0]}}
    client = PlantClient(robots)
    # Commands for a robot the plant does not have, and on the wrong actuator's topic.
    stray = client.publisher('r9', 'effort')
    wrong_kind = client.publisher('r2', 'effort')
    good = {'r1': (0.0, 0.0), 'r2': (0.0, 0.0)}
    bad_r1 = [
        dict(a=math.nan, b=0.0), dict(a=0.0, b=math.inf), dict(a=-math.inf, b=0.0),
        dict(a=1e9, b=0.0),                                          # beyond plausibility
        dict(a=4000.0, b=0.0, extra=(1.0,)),                         # three efforts
        dict(a=4000.0, b=0.0, names=['rear_wheel']),                 # one name
        dict(a=4000.0, b=0.0, names=['left', 'right']),              # wrong names
        dict(a=4000.0, b=0.0, names=[]),                             # no names
    ]
    bad_r2 = [dict(a=math.nan, b=0.0), dict(a=1.0, b=math.inf), dict(a=1e6, b=0.0),
              dict(a=1.0, b=3.0)]                                    # 3 rad steering
    try:
        with PlantProcess(tmp_path, params) as plant:
            assert client.wait_for_plant(), plant.log()
            for k in range(len(bad_r1)):
                stamp = client.last_stamp('r1')
                assert stamp == k * T_NS
                # Noise first: none of these may count as r1's or r2's answer.
                msg = JointState(name=list(conv.JOINT_NAMES), effort=[4000.0, 400.0])
                msg.header.stamp = conv.ns_to_time(stamp)
                stray.publish(msg)
                wrong_kind.publish(msg)
                client.send('r1', stamp, **bad_r1[k])
                client.send('r2', stamp, **bad_r2[k % len(bad_r2)])
                # A refused command is no answer: the plant keeps waiting for the step
                # (nothing changes) until good commands come.
                assert not client.spin_until(lambda: client.last_stamp('r1') > stamp, 0.5)
                client.send('r1', stamp, *good['r1'])
                client.send('r2', stamp, *good['r2'])
                assert client.spin_until(lambda: client.last_stamp('r1') > stamp, 3.0), \
                    plant.log()
            # Then 40 good (zero) commands: the robots must be sane and at rest.
            client.responder = lambda robot, stamp, odom: good[robot]
            n = len(client.odom['r1'])
            client.send('r1', client.last_stamp('r1'), 0.0, 0.0)
            client.send('r2', client.last_stamp('r2'), 0.0, 0.0)
            assert client.spin_until(lambda: len(client.odom['r1']) > n + 40, 15.0)
            for robot in robots:
                assert all(finite_state(m) for m in client.odom[robot])
                assert max(abs(speed(m)) for m in client.odom[robot]) < 0.05
                assert max(abs(m.pose.pose.position.x) for m in client.odom[robot]) < 0.2
            assert all(j.position[1] == pytest.approx(0.0, abs=0.02) for j in client.joints['r2'])
            log = plant.log()
            for text in ('r1: drive torque = nan is not finite', 'r1: steering torque = inf',
                         'r1: drive torque = 1000000000.0 is outside',
                         'r1: cmd_effort effort must have 2 entries, got 3',
                         "r1: cmd_effort name must be ['rear_wheel', 'steering']",
                         'r2: speed = nan is not finite', 'r2: steering angle = 3.0 is outside',
                         "not taken as r1's answer",
                         'r2 is a drive robot: its cmd_effort is refused'):
                assert text in log, f'{text!r} not in log:\n{log}'
            assert 'r9' not in log
            assert plant.stop() == 0
            assert 'r1: 0 late, 8 refused' in plant.log() and 'r2: 0 late, 8 refused' in plant.log()
    finally:
        client.close()


def _set_params(client, params, timeout=5.0):
    cli = client.node.create_client(SetParameters, '/plant/set_parameters')
    assert cli.wait_for_service(timeout_sec=timeout)
    request = SetParameters.Request()
    for name, ptype, field, value in params:
        pv = ParameterValue(type=ptype)
        setattr(pv, field, value)
        request.parameters.append(ParameterMsg(name=name, value=pv))
    future = cli.call_async(request)
    assert client.spin_until(future.done, timeout)
    return future.result().results


def test_parameter_changes_at_run_time(tmp_path):
    robots = {'r1': 'effort'}
    params = {'robots': ['r1'], 'lockstep_timeout': 30.0, 'progress_period': 0.0,
              'marker_period': 0.0, 'world': {'settle_time': 0.1}}
    client = PlantClient(robots)
    D, S, A = ParameterType.PARAMETER_DOUBLE, ParameterType.PARAMETER_STRING, \
        ParameterType.PARAMETER_STRING_ARRAY
    try:
        with PlantProcess(tmp_path, params) as plant:
            assert client.wait_for_plant(), plant.log()
            results = _set_params(client, [
                ('robots', A, 'string_array_value', ['r1', 'r2']),
                ('control_period', D, 'double_value', 0.01),
                ('lockstep_timeout', D, 'double_value', -1.0),
                ('missing_command_policy', S, 'string_value', 'coast'),
                ('stall_timeout', D, 'double_value', 0.0),
                ('lockstep_timeout', D, 'double_value', 0.2),
                ('stall_timeout', D, 'double_value', 600.0),
                ('missing_command_policy', S, 'string_value', 'hold'),
            ])
            reasons = [r.reason for r in results]
            assert [r.successful for r in results] == [False] * 5 + [True] * 3, reasons
            assert 'read-only parameter: robots' in reasons[0]
            assert 'read-only parameter: control_period' in reasons[1]
            assert 'lockstep_timeout' in reasons[2]
            assert 'missing_command_policy' in reasons[3] and 'hold' in reasons[3]
            assert 'stall_timeout' in reasons[4] and '0.1' in reasons[4]     # its range
            # The accepted policy and timeout are in force: without commands the plant
            # (policy wait until now: waiting) steps every 0.2 s, holding.
            assert client.spin_until(lambda: client.last_stamp('r1') >= 3 * T_NS, 5.0), \
                plant.log()
            assert "lockstep: no command stamped 0.000 s from ['r1'] within 0.2 s" in plant.log()
            assert plant.stop() == 0
    finally:
        client.close()


@pytest.mark.parametrize('args, names', [
    (['-p', 'control_period:=-0.025'], 'control_period'),
    (['-p', 'control_period:=fast'], 'control_period: must be a number'),
    # integers where doubles are declared (what people type) are those doubles
    (['-p', 'lockstep_timeout:=2', '-p', 'r1.initial_pose:=[0, 0, 0]'], None),
    (['-p', 'r1.actuator:=jet'], 'r1.actuator: must be one of effort, drive'),
    (['-p', 'robots:=[r1, r1]'], "robots: must be distinct, duplicated: ['r1']"),
    (['-p', 'world.terrain:=moon'], 'world.terrain'),
    (['-p', 'r1.initial_pose:=[0.0, 1.0]'], 'r1.initial_pose: must have 3 elements'),
    (['-p', 'r1.load.schedule:=piecewise', '-p', 'r1.load.times:=[0.0, 0.0]',
      '-p', 'r1.load.masses:=[1.0, 2.0]'],
     'r1.load.times: (piecewise schedule) load.times_s must be strictly'),
    (['-p', 'r2.load.schedule:=ramp', '-p', 'r2.load.rate:=-5.0'], None),
    (['-p', 'world.rough.resolution:=0.0'], 'world.rough.resolution'),
])
def test_bad_configuration_fails_fast_naming_the_parameter(tmp_path, args, names):
    params = {'robots': ['r1', 'r2'], 'startup_timeout': 0.5, 'duration': 0.05,
              'missing_command_policy': 'hold', 'lockstep_timeout': 0.2,
              'progress_period': 0.0, 'world': {'settle_time': 0.0}}
    code, log = run_plant_to_exit(tmp_path, params, args, timeout=20.0)
    if names is None:         # a valid (if odd) configuration: runs and exits 0
        assert code == 0, log
        return
    assert code != 0, log
    assert 'invalid configuration' in log and names in log, log
