"""A run split over computers (--part): which processes each part starts, which options
go together, when discovery cannot reach the other computers, and where a stall report
sends the reader for a node that runs elsewhere."""
from pathlib import Path

import pytest

from sim_bridge.run import launcher
from sim_bridge.run.scenario import Scenario

REPO = Path(__file__).resolve().parents[2]


def _opts(tmp_path, part='all', part_robots=None, compose='none', record=True):
    sc = Scenario(name='t', path=tmp_path / 'scenario.yaml', params_file=tmp_path / 'p.yaml',
                  duration=5.0, mode='pid',
                  robots={'r1': 'leader', 'r2': 'follower', 'r3': 'follower'})
    return launcher.RunOptions(scenario=sc, mode='pid', duration=5.0, realtime=False,
                               run_dir=tmp_path, record_dir=tmp_path / 'bag' if record else None,
                               compose=compose, part=part, part_robots=part_robots)


def _names(opts):
    return [s.name for s in launcher.part_specs(opts, launcher.build_process_specs(opts))]


def test_the_plant_part_starts_the_plant_and_the_recorder_only(tmp_path):
    assert _names(_opts(tmp_path, 'plant')) == ['recorder', 'plant']
    assert _names(_opts(tmp_path, 'plant', record=False)) == ['plant']
    assert _names(_opts(tmp_path, 'plant', compose='robot')) == ['recorder', 'plant']


def test_the_robots_part_starts_every_chain_or_the_robots_chosen(tmp_path):
    chain = {'r1': ['r1/leader_planner', 'r1/kinematic_controller', 'r1/inner_loop']}
    for r in ('r2', 'r3'):
        chain[r] = [f'{r}/virtual_robot', f'{r}/kinematic_controller', f'{r}/inner_loop']
    assert _names(_opts(tmp_path, 'robots')) == chain['r1'] + chain['r2'] + chain['r3']
    assert _names(_opts(tmp_path, 'robots', part_robots=('r1', 'r3'))) == \
        chain['r1'] + chain['r3']
    assert _names(_opts(tmp_path, 'robots', ('r2',), compose='robot')) == ['r2']


def test_the_parts_together_are_the_whole_run(tmp_path):
    for compose in ('none', 'robot'):
        whole = _names(_opts(tmp_path, compose=compose))
        split = (_names(_opts(tmp_path, 'plant', compose=compose))
                 + _names(_opts(tmp_path, 'robots', ('r1',), compose=compose))
                 + _names(_opts(tmp_path, 'robots', ('r2', 'r3'), compose=compose)))
        assert sorted(split) == sorted(whole)


def test_every_part_writes_the_same_launch_overrides(tmp_path):
    params = tmp_path / 'p.yaml'
    params.write_text('/**:\n  ros__parameters: {control_period: 0.025}\n')
    overrides = [launcher.launch_overrides(_opts(tmp_path, part, robots))
                 for part, robots in (('all', None), ('plant', None), ('robots', ('r2',)))]
    assert overrides[0] == overrides[1] == overrides[2]


def _make(tmp_path, monkeypatch, *args):
    monkeypatch.setenv('REPO_ROOT', str(REPO))
    return launcher.make_options(launcher.parse_args(
        ['quick', '--run-dir', str(tmp_path / 'run'), *args]))


def test_part_options_are_parsed_and_checked(tmp_path, monkeypatch):
    opts = _make(tmp_path, monkeypatch)
    assert (opts.part, opts.part_robots) == ('all', None) and opts.record_dir is not None
    opts = _make(tmp_path, monkeypatch, '--part', 'robots', '--robots', 'r2, r1')
    assert opts.part_robots == ('r1', 'r2')          # in the scenario's order
    assert opts.record_dir is None                   # the plant's part records
    assert _make(tmp_path, monkeypatch, '--part', 'plant').record_dir is not None
    with pytest.raises(launcher.ScenarioError, match='unknown: r9'):
        _make(tmp_path, monkeypatch, '--part', 'robots', '--robots', 'r2,r9')
    with pytest.raises(launcher.ScenarioError, match='--robots goes with --part robots'):
        _make(tmp_path, monkeypatch, '--part', 'plant', '--robots', 'r2')
    with pytest.raises(launcher.ScenarioError, match='--compose none or robot'):
        _make(tmp_path, monkeypatch, '--part', 'robots', '--compose', 'all')


@pytest.mark.parametrize('env, warns', [
    ({}, True),                                           # the launcher's default: LOCALHOST
    ({'ROS_AUTOMATIC_DISCOVERY_RANGE': 'LOCALHOST'}, True),
    ({'ROS_AUTOMATIC_DISCOVERY_RANGE': 'localhost', 'ROS_STATIC_PEERS': '10.0.0.2'}, False),
    ({'ROS_AUTOMATIC_DISCOVERY_RANGE': 'OFF', 'ROS_STATIC_PEERS': '10.0.0.2'}, True),
    ({'ROS_AUTOMATIC_DISCOVERY_RANGE': 'SUBNET'}, False),
    ({'ROS_AUTOMATIC_DISCOVERY_RANGE': 'SYSTEM_DEFAULT'}, False),
])
def test_a_split_run_warns_when_discovery_cannot_leave_this_computer(env, warns):
    assert (launcher.split_discovery_warning('robots', env) is not None) == warns
    assert launcher.split_discovery_warning('all', env) is None


def test_a_node_of_another_computer_is_not_tailed_but_said_to_run_elsewhere(tmp_path):
    from sim_bridge.run.monitor import node_log_text
    supervisor = launcher.Supervisor(tmp_path)
    supervisor.start(launcher.ProcessSpec('plant', ['echo', 'one\ntwo']), env={})
    supervisor.procs['plant'].wait()
    supervisor.stop_all()
    assert supervisor.runs_here('plant') and not supervisor.runs_here('r2/inner_loop')
    assert node_log_text(supervisor, 'plant') == \
        f'last lines of {tmp_path / "plant.log"}:\n    one\n    two'
    assert node_log_text(supervisor, 'r2/inner_loop') == \
        'r2/inner_loop runs on another computer (--part robots): see its log there'


def _in_process(opts):
    return {s.name: launcher.IN_PROCESS_FLAG in s.argv
            for s in launcher.build_process_specs(opts) if s.name not in ('plant', 'recorder')}


def test_containers_get_the_in_process_bus_unless_a_real_time_run_records(tmp_path):
    for compose, names in (('robot', ['r1', 'r2', 'r3']), ('all', ['all'])):
        for realtime, record, bus in ((False, True, True), (False, False, True),
                                      (True, False, True), (True, True, False)):
            opts = _opts(tmp_path, compose=compose, record=record)
            opts.realtime = realtime
            assert _in_process(opts) == {n: bus for n in names}, (compose, realtime, record)
    assert not any(_in_process(_opts(tmp_path)).values())      # one process per node


def test_only_a_container_hosting_the_recorder_with_the_bus_zeroes_its_allocations(tmp_path):
    # the bus hands the recorder rclpy-serialized bytes, whose padding glibc's tunables
    # zero (formation_base.container); no other container takes raw bytes from the bus
    def zeroed(compose, record, realtime=False):
        opts = _opts(tmp_path, compose=compose, record=record)
        opts.realtime = realtime
        return sorted(s.name for s in launcher.build_process_specs(opts)
                      if launcher.ZEROED_FLAG in s.argv)
    assert zeroed('all', record=True) == ['all']
    assert zeroed('all', record=False) == []
    assert zeroed('all', record=True, realtime=True) == []      # recorder apart, no bus
    assert zeroed('robot', record=True) == [] and zeroed('none', record=True) == []


def test_a_restarted_container_comes_back_without_the_bus(tmp_path, monkeypatch):
    opts = _opts(tmp_path, compose='robot', record=False)
    spec = next(s for s in launcher.build_process_specs(opts) if s.name == 'r2')
    supervisor = launcher.Supervisor(tmp_path)
    started = []
    monkeypatch.setattr(supervisor, '_popen', lambda name, argv: started.append(argv))
    supervisor.start(spec, {})
    supervisor.procs['r2'] = type('Dead', (), {'returncode': -9})()
    supervisor.restart('r2', tmp_path / 'kept.yaml')
    first, again = started
    assert launcher.IN_PROCESS_FLAG in first and launcher.IN_PROCESS_FLAG not in again
    assert again == [a for a in first if a != launcher.IN_PROCESS_FLAG] + [
        '--params-file', str(tmp_path / 'kept.yaml')]
