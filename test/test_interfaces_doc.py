"""docs/interfaces.md against the code: topics and types, who publishes and reads them,
QoS, cm_state keys, shared defaults and the parameters of every node.

The unit tests read the facts of formation_base (interfaces, qos); the integration tests
construct each node in this process (rclpy initialised for that node only), read what it
declares, publishes and subscribes, and destroy it. The plant runs on a stand-in for the
physics.
"""
import contextlib
import math
import re
from pathlib import Path
from types import SimpleNamespace

import pytest

from formation_base import interfaces as itf
from formation_base import qos

DOC = Path(__file__).resolve().parents[1] / 'docs' / 'interfaces.md'
ROBOT = 'ri'                     # the doc's placeholder robot
RCLPY_PARAMETERS = {'use_sim_time', 'start_type_description_service'}
RCLPY_TOPICS = {'/parameter_events', '/rosout'}
GRAPH_NODES = ('plant', 'leader_planner', 'virtual_robot', 'kinematic_controller',
               'inner_loop')
# What the code states outside formation_base.interfaces.TOPIC_TYPES.
EXTRA_TOPICS = {'/plant/run_report': 'diagnostic_msgs/msg/DiagnosticArray'}
SERVICES = {itf.PLANT_RESUME: 'std_srvs/srv/Trigger'}


# ---------------------------------------------------------------- reading the doc
def _split_row(line):
    cells, cell, ticks = [], '', False
    for ch in line.strip().strip('|'):
        if ch == '`':
            ticks = not ticks
        if ch == '|' and not ticks:
            cells.append(cell.strip())
            cell = ''
        else:
            cell += ch
    cells.append(cell.strip())
    return cells


def doc_tables():
    """Every table of the doc as (header, [row dict])."""
    tables, lines = [], DOC.read_text().splitlines()
    i = 0
    while i < len(lines):
        if (lines[i].startswith('|') and i + 1 < len(lines)
                and re.match(r'^\|[-| ]+\|$', lines[i + 1].strip())):
            header = _split_row(lines[i])
            rows = []
            i += 2
            while i < len(lines) and lines[i].startswith('|'):
                cells = _split_row(lines[i])
                assert len(cells) == len(header), f'bad table row: {lines[i]}'
                rows.append(dict(zip(header, cells)))
                i += 1
            tables.append((header, rows))
        else:
            i += 1
    return tables


def doc_table(first_column):
    found = [rows for header, rows in doc_tables() if header[0] == first_column]
    assert len(found) == 1, f'docs/interfaces.md: one table starting with {first_column!r}'
    return found[0]


def ticks(cell):
    return re.findall(r'`([^`]+)`', cell)


def only_tick(cell):
    names = ticks(cell)
    assert len(names) == 1, cell
    return names[0]


def full_type(name):
    """'nav_msgs/Odometry' -> 'nav_msgs/msg/Odometry' (idem srv)."""
    pkg, _, rest = name.partition('/')
    return name if '/' in rest else f'{pkg}/msg/{rest}'


def code_name(doc_topic):
    """'/ri/odom' -> 'odom' (relative, as in interfaces), absolute names as they are."""
    prefix = f'/{ROBOT}/'
    return doc_topic[len(prefix):] if doc_topic.startswith(prefix) else doc_topic


def node_names(cell):
    """The graph nodes a 'published by' / 'read by' cell names."""
    return {n for n in GRAPH_NODES if re.search(rf'\b{n}\b', cell)}


def doc_topics():
    return {code_name(only_tick(r['topic'])): r for r in doc_table('topic')}


# ---------------------------------------------------------------- topics and types
def test_every_topic_of_the_code_is_documented_with_its_type_and_no_other():
    documented = {name: full_type(row['type']) for name, row in doc_topics().items()}
    code = {**itf.TOPIC_TYPES, **EXTRA_TOPICS}
    assert documented == code


def test_the_services_are_documented_with_their_type():
    documented = {only_tick(r['service']): 'std_srvs/srv/' + r['type'].split('/')[-1]
                  for r in doc_table('service')}
    assert documented == SERVICES
    assert all(r['type'].startswith('std_srvs/') for r in doc_table('service'))


def _graph_endpoints():
    """Relative topic -> (publishing nodes, reading nodes) by the node graph."""
    pubs, subs = {}, {}
    commands = tuple(itf.COMMAND_TOPIC_FOR_ACTUATOR.values())
    nodes = list(itf.REFERENCE_NODES.values()) + list(itf.CONTROLLER_NODES)
    for node in nodes:
        for name in node.publishes:
            for topic in (commands if name == itf.COMMAND else (name,)):
                pubs.setdefault(topic, set()).add(node.name)
        for name in node.subscribes:
            topic = {itf.LEADER_ODOM: itf.ODOM,
                     itf.LEADER_VIRTUAL_ODOM: itf.VIRTUAL_ODOM}.get(name, name)
            subs.setdefault(topic, set()).add(node.name)
    for topic in itf.PLANT_PUBLISHES:
        pubs.setdefault(topic, set()).add('plant')
    for topic in itf.PLANT_SUBSCRIBES:
        subs.setdefault(topic, set()).add('plant')
    return pubs, subs


def test_publishers_and_readers_are_those_of_the_node_graph():
    pubs, subs = _graph_endpoints()
    rows = doc_topics()
    for topic in set(pubs) | set(subs):
        assert topic in rows, topic
        assert node_names(rows[topic]['published by']) == pubs.get(topic, set()), topic
        # peers' formation_leader is not part of the chain's graph (checked on the nodes)
        if topic != itf.FORMATION_LEADER:
            assert node_names(rows[topic]['read by']) == subs.get(topic, set()), topic


# ---------------------------------------------------------------- QoS
QOS_PROFILES = {'state (subscriptions)': qos.STATE_QOS, 'state (publishers)': qos.OUTPUT_QOS,
                'latched': qos.LATCHED_QOS, 'clock': qos.CLOCK_QOS,
                'markers': qos.MARKER_QOS, 'diagnostics': qos.DIAGNOSTICS_QOS}


def doc_qos():
    """Profile name -> (reliability, depth, durability) as the doc states them."""
    out = {}
    for row in doc_table('profile'):
        depth = re.fullmatch(r'keep-last (\d+)', row['history depth'])
        assert depth, row['history depth']
        out[row['profile']] = (row['reliability'].replace(' ', '_'), int(depth.group(1)),
                               row['durability'].replace('-', '_'))
    return out


def profile_facts(profile):
    return (profile.reliability.name.lower(), profile.depth, profile.durability.name.lower())


def test_qos_table_states_the_profiles_of_formation_base_qos():
    assert doc_qos() == {name: profile_facts(p) for name, p in QOS_PROFILES.items()}
    assert qos.STATE_QOS.depth == qos.SUBSCRIPTION_DEPTH
    assert qos.OUTPUT_QOS.depth == qos.OUTPUT_DEPTH


def test_every_topic_names_a_documented_profile():
    for name, row in doc_topics().items():
        kind = row['QoS']
        assert kind in ('state', 'latched', 'clock', 'markers', 'diagnostics'), (name, kind)


# ---------------------------------------------------------------- cm_state
def doc_cm_state():
    """Inner-loop mode -> (keys, 'mode' value cell)."""
    out = {}
    for row in doc_table('inner-loop mode'):
        keys = tuple(k.strip() for k in only_tick(row['keys']).split(','))
        for mode in ticks(row['inner-loop mode']):
            out[mode] = (keys, row['`mode` value'])
    return out


def test_cm_state_keys_per_mode_are_those_of_interfaces():
    documented = {mode: keys for mode, (keys, _) in doc_cm_state().items()}
    expected = {mode: itf.PASSTHROUGH_STATE_KEYS if mode == 'passthrough'
                else itf.CM_STATE_KEYS for mode in itf.INNER_LOOP_MODES}
    assert documented == expected


# ---------------------------------------------------------------- the run report
def test_run_report_keys_are_those_the_plant_sends():
    from sim_bridge.plant import lockstep
    documented = set()
    for row in doc_table('key'):
        documented |= set(ticks(row['key']))
    stall = lockstep.Stall(stamp_ns=25_000_000, robots=('r2',), waited_s=30.0)
    from sim_bridge.plant.answer_timing import AnswerTiming
    answers = AnswerTiming(['r1'], 25_000_000)      # a real-time plant's, once counting
    answers.answer_received('r1', 0, 0)
    answers.states_sent(0, {'r1': 0})
    timing = {key: 1.0 for key in ('startup_s', 'sim_time_s', 'wall_s', 'real_time_factor',
                                   'late_ticks', 'max_tick_gap_s')}
    timing.update({f'answers.{key}': 1.0 for key in answers.figures()})
    report = lockstep.RunReport(mode='lockstep', policy='wait', steps=1,
                                late_steps=[(0, ('r2',))], outcome='stalled', stall=stall,
                                robots=('r1', 'r2'), timing=timing)
    sent = {re.sub(r'^late\.r[12]$', 'late.<robot>', key)
            for key, _ in report.to_key_values()}
    assert documented == sent


# ---------------------------------------------------------------- parameters (doc side)
def doc_parameters():
    """Node -> (module, [parameter names or patterns])."""
    out = {}
    for row in doc_table('node'):
        names = [t for t in ticks(row['parameters'])
                 if '/' not in t and not t.endswith('.yaml')]
        out[row['node']] = (only_tick(row['module']), names)
    return out


def test_modules_of_the_chain_nodes_are_those_of_the_node_graph():
    documented = doc_parameters()
    for role in itf.ROLES:
        for node in itf.chain_nodes(role):
            assert documented[node.name][0] == node.module


def doc_defaults():
    """Parameter -> (default as a number, [nodes declaring it])."""
    out = {}
    for row in doc_table('quantity'):
        number = re.match(r'[0-9.]+', row['default'])
        nodes = [n.strip() for n in row['declared by'].split(',')]
        out[only_tick(row['parameter'])] = (float(number.group(0)), nodes)
    return out


# ---------------------------------------------------------------- the nodes in-process
class StandInPlant:
    """The PlantSim API without physics (the plant's interfaces do not depend on it)."""

    def __init__(self, world, robots, control_period, physics_substeps):
        self.names = [r.name for r in robots]

    def state(self, name):
        return SimpleNamespace(x=0.0, y=0.0, z=0.0, roll=0.0, pitch=0.0, yaw=0.0, v=0.0,
                               yaw_rate=0.0, lateral_speed=0.0, wheel_angle=0.0,
                               wheel_speed=0.0, steering_angle=0.0, steering_rate=0.0,
                               drive_torque=0.0, steering_torque=0.0, load_mass=2000.0)

    def close(self):
        pass


@contextlib.contextmanager
def in_process(factory, *ros_args):
    """rclpy initialised with ``ros_args`` for one node built by ``factory()``."""
    import rclpy
    rclpy.init(args=['test_interfaces_doc', '--ros-args', *ros_args])
    node = None
    try:
        node = factory()
        yield node
    finally:
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()


def _plant():
    from rclpy.parameter import Parameter
    from sim_bridge.plant.node import PlantNode
    return PlantNode(plant_factory=StandInPlant,
                     parameter_overrides=[Parameter('robots', value=['r1', 'r2'])])


def _chain_node(module):
    import importlib
    classes = {'leader_planner.planner_node': 'LeaderPlannerNode',
               'formation_kinematics.virtual_robot_node': 'VirtualRobotNode',
               'formation_kinematics.kinematic_controller_node': 'KinematicControllerNode',
               'cm_dynamics.inner_loop_node': 'InnerLoopNode'}
    return getattr(importlib.import_module(module), classes[module])


@pytest.fixture(scope='module')
def facts(tmp_path_factory):
    """What each node declares, publishes and reads, with the QoS of each endpoint.

    node -> list of configurations, each {'params': {name: value}, 'pubs': [(topic,
    profile)], 'subs': [(topic, profile)], 'services': {name: type}}.
    """
    def read(node):
        return {'params': {n: p.value for n, p in node.get_parameters_by_prefix('').items()},
                'pubs': [(p.topic_name, p.qos_profile) for p in node.publishers
                         if p.topic_name not in RCLPY_TOPICS],
                'subs': [(s.topic_name, s.qos_profile) for s in node.subscriptions],
                'services': {s.srv_name: s.srv_type for s in node.services}}

    out = {}
    ns = ['-r', '__ns:=/r2']
    with in_process(_plant) as node:
        out['plant'] = [read(node)]
        node.close()
    for role, node_spec in itf.REFERENCE_NODES.items():
        with in_process(_chain_node(node_spec.module), *ns) as node:
            out[node_spec.name] = [read(node)]
    # a follower of a follower (a chain): it reads its leader's reference too
    with in_process(_chain_node('formation_kinematics.virtual_robot_node'), *ns,
                    '-p', 'followers:=[r1, r2]') as node:
        out['virtual_robot'].append(read(node))
    with in_process(_chain_node('formation_kinematics.kinematic_controller_node'), *ns) as n:
        out['kinematic_controller'] = [read(n)]
    out['inner_loop'] = []
    for mode in itf.INNER_LOOP_MODES:
        with in_process(_chain_node('cm_dynamics.inner_loop_node'), *ns,
                        '-p', f'mode:={mode}') as node:
            facts = read(node)
            facts['mode'] = mode
            facts['cm_state'] = _one_cm_state(node)
            out['inner_loop'].append(facts)
    bag = tmp_path_factory.mktemp('doc_bags')
    from sim_bridge.bag.writer import BagWriter
    with BagWriter(bag / 'in') as writer:
        writer.add_topic('/t', 'std_msgs/msg/Float64')
    from sim_bridge.bag_nodes.player import PlayerNode
    from sim_bridge.bag_nodes.recorder import RecorderNode
    with in_process(RecorderNode, '-p', f'output:={bag / "out"}') as node:
        out['recorder'] = [read(node)]
        node.writer.close()
    with in_process(PlayerNode, '-p', f'bag:={bag / "in"}') as node:
        out['player'] = [read(node)]
    return out


def _one_cm_state(node):
    """Run one step of an inner loop in-process: its cm_state message."""
    from builtin_interfaces.msg import Time
    from geometry_msgs.msg import TwistStamped
    sent = []
    node.state_pub.publish = sent.append
    node.state_pub.get_subscription_count = lambda: 1    # someone listens: it is built
    cmd = TwistStamped()
    cmd.twist.linear.x, cmd.twist.angular.z = 2.0, 0.1
    node._step(cmd, Time(sec=0), 0, 1.5, 0.02)
    node._step(cmd, Time(sec=0, nanosec=25_000_000), 25_000_000, 1.6, 0.03)
    assert len(sent) == 2
    return sent[-1]


def declared(configurations):
    return set().union(*(set(c['params']) for c in configurations)) - RCLPY_PARAMETERS


def _pattern(name):
    name = name.replace('<ri>', 'r[12]')
    return re.compile(re.sub(r'<[a-z]+>', r'[^.]+', name.replace('.', r'\.')) + '$')


@pytest.mark.integration
def test_every_documented_parameter_exists_on_its_node_and_the_lists_are_complete(facts):
    for node, (_module, names) in doc_parameters().items():
        assert node in facts, f'docs/interfaces.md lists an unknown node {node!r}'
        have = declared(facts[node])
        patterns = [_pattern(n) for n in names]
        for name, pattern in zip(names, patterns):
            assert any(pattern.match(p) for p in have), f'{node}: {name} is not declared'
        if node != 'plant':      # the plant's row is a selection
            undocumented = sorted(p for p in have if not any(x.match(p) for x in patterns))
            assert not undocumented, f'{node} declares undocumented {undocumented}'


@pytest.mark.integration
def test_the_inner_loops_axis_parameters_exist_in_every_mode_but_passthrough(facts):
    for config in facts['inner_loop']:
        axis = {p for p in config['params'] if p.startswith(('speed.', 'steering.'))}
        assert bool(axis) == (config['mode'] != 'passthrough'), config['mode']


@pytest.mark.integration
def test_shared_defaults_are_declared_with_the_documented_value(facts):
    for name, (default, nodes) in doc_defaults().items():
        for node in nodes:
            for config in facts[node]:
                assert config['params'][name] == pytest.approx(default), (node, name)
        for node in set(GRAPH_NODES) - set(nodes):
            assert all(name not in c['params'] for c in facts[node]), \
                f'{node} declares {name} but docs/interfaces.md does not say so'


def _relative(topic):
    m = re.fullmatch(r'/r[12]/(.+)', topic)
    return m.group(1) if m else topic


@pytest.mark.integration
def test_the_nodes_publish_and_read_the_documented_topics_with_the_documented_qos(facts):
    rows = doc_topics()
    profiles = {name: profile_facts(p) for name, p in QOS_PROFILES.items()}
    pubs, subs = {}, {}
    for node in GRAPH_NODES:
        for config in facts[node]:
            for kind, found in (('pubs', pubs), ('subs', subs)):
                for topic, profile in config[kind]:
                    name = _relative(topic)
                    assert name in rows, f'{node} uses {topic}, not documented'
                    found.setdefault(name, set()).add(node)
                    qos_kind = rows[name]['QoS']
                    if qos_kind == 'state':
                        qos_kind += ' (publishers)' if kind == 'pubs' else ' (subscriptions)'
                    assert profile_facts(profile) == profiles[qos_kind], (node, topic, kind)
    for name, row in rows.items():
        assert node_names(row['published by']) == pubs.get(name, set()), name
        assert node_names(row['read by']) == subs.get(name, set()), name


@pytest.mark.integration
def test_the_plant_offers_the_documented_services(facts):
    rclpy_services = ('rcl_interfaces', 'type_description_interfaces')
    offered = {name: kind.__module__.split('.')[0] + '/srv/' + kind.__name__
               for name, kind in facts['plant'][0]['services'].items()
               if not kind.__module__.startswith(rclpy_services)}
    assert offered == SERVICES


@pytest.mark.integration
def test_cm_state_sends_the_documented_keys_in_every_mode(facts):
    documented = doc_cm_state()
    for config in facts['inner_loop']:
        mode = config['mode']
        keys, mode_value = documented[mode]
        msg = config['cm_state']
        assert [s.name for s in msg.status] == [f'r2/{a}' for a in itf.AXES]
        for status in msg.status:
            values = {kv.key: kv.value for kv in status.values}
            assert tuple(kv.key for kv in status.values) == keys, mode
            assert status.hardware_id == 'r2'
            if mode == 'pid':
                assert all(math.isnan(float(values[k])) for k in ('f1', 'f2', 'g0'))
            if mode == 'passthrough':
                assert float(values['u']) == 0.0
            # the 'mode' value: the doc's pattern, <law> = the default law
            patterns = [p.replace('<law>', 'practical') for p in ticks(mode_value)]
            assert values['mode'] in patterns, (mode, values['mode'], patterns)
