"""Bags as a regression tool: replay a recorded run's plant topics into fresh controllers.

A short lockstep run of the quick scenario is recorded (pid and cm_dynamics). Fresh
leader_planner / virtual_robot, kinematic_controller and inner_loop nodes, started with the
run's parameters (config/quick/params.yaml, then the run's launch_overrides.yaml), are fed
the plant's recorded /clock, /ri/odom and /ri/joint_states bytes step by step
(sim_bridge.run.replay: the inputs of t_k, then wait for every node's answer to t_k).
Their /ri/cmd_vel, /ri/cmd_effort and /ri/formation_error must equal the recorded ones:
the same stamps, one answer per stamp, every field to the last bit. And the check must be
able to fail: an inner loop with a changed gain (given in a params file, since a
node-specific params-file entry beats ``-p``) must be reported as a mismatch, on its own
commands only.

Byte identity: the serialized CDR of most answers is byte-identical too, but not always:
the serializer leaves alignment padding (after a string or byte field) uninitialized, so
e.g. cm_state's bytes after its empty frame_id and after each status ``level`` differ from
run to run while every field is identical. The assertion is therefore field by field with
floats compared by their IEEE bits (a zero tolerance), bytes being counted, not required.
"""
import os
import struct
import subprocess
import sys
import warnings

import pytest

from sim_bridge.bag import decode
from sim_bridge.run.replay import (RecordedRun, Step, _classify_gaps, compare,
                                   load_recorded_run, recording_gaps, replay)

pytestmark = [pytest.mark.integration, pytest.mark.slow, pytest.mark.timeout(300)]

ROBOTS = ('r1', 'r2')
MODES = ('pid', 'cm_dynamics')
DURATION = 4.0                        # [s] of simulation: 161 steps at T = 0.025 s
STEPS = int(round(DURATION / 0.025)) + 1
COMMANDS = ('cmd_vel', 'cmd_effort', 'formation_error')
# A changed inner-loop gain of r2 per mode (defaults: pid steering kp = 900,
# cm_dynamics steering q = 10).
CHANGED_GAIN = {'pid': {'steering.kp': 1000.0}, 'cm_dynamics': {'steering.q': 12.0}}


def _skipped_steps(run_dir):
    """Steps the recorded controllers did not answer, as recording_gaps' notes."""
    run = load_recorded_run(run_dir / 'bag', list(ROBOTS))
    return [n for n in recording_gaps(run) if 'skipped' in n] if run.skipped else []


@pytest.fixture(scope='module', params=MODES)
def recorded(request, tmp_path_factory, repo_root):
    """(mode, run dir) of a recorded 4 s lockstep run of the quick scenario.

    A run whose controllers skipped a step is no reference (see recording_gaps: it
    cannot be reproduced step for step). The launch start is not free of that race
    (t = 0 can be published before every link between the nodes has matched; the plant
    then logs 'no command stamped 0.000 s'), so such a run is recorded again, with a
    warning that keeps the race visible. So is a run the launcher failed. Messages the
    recorder lost are tolerated: the replay does not compare those stamps.
    """
    mode = request.param
    problems = []
    for attempt in range(1, 4):
        run_dir = tmp_path_factory.mktemp(f'run-{mode}') / 'run'
        result = subprocess.run(
            [sys.executable, '-m', 'sim_bridge.run.launcher', 'quick', '--duration', str(DURATION),
             '--mode', mode, '--run-dir', str(run_dir), '--no-plots', '--quiet'],
            cwd=repo_root, env=dict(os.environ, REPO_ROOT=str(repo_root)),
            capture_output=True, text=True, timeout=150)
        if result.returncode != 0:
            # Seen under load: the plant completed, but the launcher's monitor had not yet
            # heard the last /clock when it saw the plant exit, and called it a failure.
            problem = (f'launcher exit code {result.returncode}: '
                       + ' | '.join(line for line in result.stdout.splitlines()
                                    if 'ERROR' in line or 'outcome' in line or
                                    'simulated' in line)[:1500])
        else:
            problem = _skipped_steps(run_dir)
            if not problem:
                return mode, run_dir
        problems.append(problem)
        warnings.warn(f'recording {attempt} ({mode}) is no reference, recording again: '
                      f'{problem}')
    pytest.fail(f'3 recordings of {mode} in a row were no reference: {problems}')


def _floats(type_name, msg):
    """The float payload of a command message (compared by bits below)."""
    if type_name.endswith('TwistStamped'):
        return [msg.twist.linear.x, msg.twist.linear.y, msg.twist.linear.z,
                msg.twist.angular.x, msg.twist.angular.y, msg.twist.angular.z]
    if type_name.endswith('Vector3Stamped'):
        return [msg.vector.x, msg.vector.y, msg.vector.z]
    return list(msg.position) + list(msg.velocity) + list(msg.effort)   # JointState


def _bits(values):
    return [struct.pack('<d', v) for v in values]


def test_replay_reproduces_recorded_commands(recorded, repo_root, tmp_path):
    mode, run_dir = recorded
    bag = run_dir / 'bag'
    # The recording itself: one message per step on every plant and command topic.
    run = load_recorded_run(bag, list(ROBOTS))
    assert len(run.steps) == STEPS
    assert run.followers_in_bag == ['r2']

    report = replay(bag, robots=list(ROBOTS),
                    params_files=[repo_root / 'config' / 'quick' / 'params.yaml'],
                    log_dir=tmp_path / 'replay', step_timeout=10.0)
    text = report.format()
    print(text)
    assert report.params_files[-1] == str(run_dir / 'launch_overrides.yaml')
    assert report.ok, text
    assert report.steps == STEPS
    # Only a restart before step 0 is allowed (an answer lost while discovery finished
    # connecting two nodes); no step of the replay itself went unanswered.
    assert report.restarts <= 2
    assert len(report.notes) == report.restarts, report.notes

    # An independent check of the raw material (not relying on replay's own compare).
    for robot in ROBOTS:
        for name in COMMANDS:
            topic = f'/{robot}/{name}'
            rec, rep = report.recorded[topic], report.produced[topic]
            type_name = report.types[topic]
            stamps = [s.stamp_ns for s in run.steps]
            assert sorted(rep) == stamps, topic          # one answer to every step
            # The plant does not wait for the answers to its last state (t = 4 s) and the
            # run is stopped: the bag may lack them; and a recorder under load may lose a
            # message (the chain's other answers of that step prove it was answered).
            # Every other step's answer is recorded.
            lost = run.dropped.get(topic, set())
            assert sorted(set(rec) | lost) in (stamps, stamps[:-1]), topic
            assert not run.skipped.get(topic)
            assert report.topics[topic].unrecorded == len(stamps) - len(rec)
            assert len(rec) >= len(stamps) - 5, (topic, len(rec))
            same_bytes = 0
            for stamp in rec:
                # A node answers a repeated state again with the very same message (the
                # plant, or the harness, re-sends a step whose answer is slow): copies
                # at one stamp must all be equal, field by field to the bit.
                for copies in (rec[stamp], rep[stamp]):
                    first = _bits(_floats(type_name, decode(type_name, copies[0])))
                    assert all(_bits(_floats(type_name, decode(type_name, c))) == first
                               for c in copies), (topic, stamp, len(copies))
                a, b = decode(type_name, rec[stamp][0]), decode(type_name, rep[stamp][0])
                assert a.header.stamp == b.header.stamp, (topic, stamp)
                assert a.header.stamp.sec * 10**9 + a.header.stamp.nanosec == stamp
                assert a.header.frame_id == b.header.frame_id, (topic, stamp)
                assert _bits(_floats(type_name, a)) == _bits(_floats(type_name, b)), (
                    topic, stamp, _floats(type_name, a), _floats(type_name, b))
                if type_name.endswith('JointState'):
                    assert list(a.name) == list(b.name) == ['rear_wheel', 'steering']
                same_bytes += rec[stamp][0] == rep[stamp][0]
            print(f'{topic}: {len(rec)} recorded answers equal to the bit, {same_bytes} '
                  f'byte-identical')
    # The chain moved: the commands are not trivially constant.
    efforts = {tuple(decode('sensor_msgs/msg/JointState', v[0]).effort)
               for v in report.recorded['/r2/cmd_effort'].values()}
    assert len(efforts) > STEPS // 2


def test_replay_detects_a_changed_inner_loop_gain(recorded, repo_root, tmp_path):
    mode, run_dir = recorded
    changed = tmp_path / 'changed_gain.yaml'
    entries = ''.join(f'    {k}: {v!r}\n' for k, v in CHANGED_GAIN[mode].items())
    changed.write_text(f'/r2/inner_loop:\n  ros__parameters:\n{entries}')
    report = replay(run_dir / 'bag', robots=list(ROBOTS),
                    params_files=[repo_root / 'config' / 'quick' / 'params.yaml', changed],
                    until_s=1.0, log_dir=tmp_path / 'replay')
    text = report.format(max_report=3)
    print(text)
    assert report.params_files[-1] == str(changed)
    assert not report.ok
    assert 'MISMATCH' in text and '/r2/cmd_effort' in text
    differing = {m.topic for m in report.mismatches}
    # Open loop: the changed gain alters r2's inner-loop answers and nothing upstream.
    assert differing == {'/r2/cmd_effort', '/r2/cm_state'}, differing
    assert all(m.kind == 'different' for m in report.mismatches)
    assert report.topics['/r2/cmd_effort'].mismatches >= 30   # of 41 steps in 1 s
    first = min(m.stamp_ns for m in report.mismatches if m.topic == '/r2/cmd_effort')
    assert first <= 250_000_000, first
    assert any('effort[' in line for m in report.mismatches for line in m.details)
    for name in ('cmd_vel', 'formation_error', 'virtual_odom'):
        assert report.topics[f'/r2/{name}'].mismatches == 0


@pytest.mark.parametrize('recorded', ['pid'], indirect=True)   # once, on the pid run
def test_replay_check_script_exit_codes(recorded, repo_root, tmp_path):
    _mode, run_dir = recorded
    script = str(repo_root / 'scripts' / 'replay_check.sh')
    env = dict(os.environ)
    mismatch = subprocess.run(
        [script, str(run_dir / 'bag'), '--scenario', 'quick', '--until', '0.5',
         '--set', 'r2/inner_loop:steering.ki=3500.0', '--log-dir', str(tmp_path / 'cli'),
         '--quiet'], capture_output=True, text=True, timeout=120, env=env)
    assert mismatch.returncode == 1, mismatch.stdout + mismatch.stderr
    assert 'MISMATCH' in mismatch.stdout and '/r2/cmd_effort' in mismatch.stdout
    assert 'r2/inner_loop' in (tmp_path / 'cli' / 'replay_overrides.yaml').read_text()
    unknown = subprocess.run([script, str(run_dir / 'bag'), '--scenario', 'quick',
                              '--robots', 'r9'], capture_output=True, text=True,
                             timeout=60, env=env)
    assert unknown.returncode == 2 and 'r9' in unknown.stderr, unknown.stderr
    no_params = subprocess.run([script, str(run_dir / 'bag')], capture_output=True,
                               text=True, timeout=60, env=env)
    assert no_params.returncode == 2 and '--scenario' in no_params.stderr, no_params.stderr


def test_gaps_in_a_recording_are_told_apart():
    """Pure: a lost message (the chain answered) vs a skipped step (nobody answered)."""
    steps = [Step(k * 25_000_000) for k in range(5)]
    t = [s.stamp_ns for s in steps]
    topics = ['/r1/virtual_odom', '/r1/cmd_vel', '/r1/formation_error', '/r1/cmd_effort',
              '/r1/cm_state']
    have = {topic: set(t) for topic in topics}
    for topic in ('/r1/cmd_vel', '/r1/formation_error', '/r1/cmd_effort', '/r1/cm_state'):
        have[topic].discard(t[0])                   # t0: only the reference answered
    have['/r1/virtual_odom'].discard(t[2])          # t2: the recorder lost one message
    have['/r1/cmd_effort'].discard(t[4])            # t4: the run ended before it
    run = RecordedRun(steps, {}, {topic: {s: [b''] for s in have[topic]} for topic in topics},
                      [], ['r1'], [])
    _classify_gaps(run, have)
    assert run.dropped == {'/r1/virtual_odom': {t[2]}}
    assert run.skipped == {topic: {t[0]} for topic in topics[1:]}
    notes = recording_gaps(run)
    assert len(notes) == 2 and 'skipped' in notes[0] and '0.000' in notes[0]
    assert 'lost' in notes[1] and '/r1/virtual_odom at t = 0.050 s' in notes[1]


def test_equal_repeated_answers_count_once_and_different_ones_do_not():
    """Pure: a node answers a repeated state again with the same message; the comparison
    counts such repeats once, on either side, but two different answers at one stamp are
    a mismatch."""
    from geometry_msgs.msg import TwistStamped
    from rclpy.serialization import serialize_message

    def cmd(v):
        msg = TwistStamped()
        msg.header.stamp.nanosec = 25_000_000
        msg.twist.linear.x = v
        return serialize_message(msg)
    topic, stamp = '/r1/cmd_vel', 25_000_000
    types = {topic: 'geometry_msgs/msg/TwistStamped'}

    def run_with(recorded):
        return RecordedRun([Step(stamp)], types, {topic: {stamp: recorded}}, [], ['r1'], [])
    results, mismatches = compare(run_with([cmd(1.0), cmd(1.0)]), {topic: {stamp: [cmd(1.0)]}})
    assert mismatches == [] and results[topic].identical == 1
    results, mismatches = compare(run_with([cmd(1.0)]), {topic: {stamp: [cmd(1.0)] * 3}})
    assert mismatches == [] and results[topic].identical == 1
    _, mismatches = compare(run_with([cmd(1.0)]), {topic: {stamp: [cmd(1.0), cmd(2.0)]}})
    assert [m.kind for m in mismatches] == ['count']
