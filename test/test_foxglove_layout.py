"""config/foxglove_layout.json names only topics the system publishes and fields their
messages have (so the shipped layout cannot rot silently), and lays out every panel."""
import json
import re
from pathlib import Path

from formation_base import interfaces as itf

LAYOUT = Path(__file__).resolve().parents[1] / 'config' / 'foxglove_layout.json'
TYPES = {itf.ODOM: 'nav_msgs/msg/Odometry', itf.VIRTUAL_ODOM: 'nav_msgs/msg/Odometry',
         itf.CMD_VEL: 'geometry_msgs/msg/TwistStamped', itf.JOINT_STATES: 'sensor_msgs/msg/JointState',
         itf.FORMATION_ERROR: 'geometry_msgs/msg/Vector3Stamped',
         itf.PLANT_MARKERS: 'visualization_msgs/msg/MarkerArray'}


def _message(topic):
    import importlib
    name = topic if topic.startswith('/plant') else topic.split('/', 2)[2]
    assert name in TYPES, f'{topic}: not a topic of this system ({sorted(TYPES)})'
    package, _msg, cls = TYPES[name].split('/')
    return getattr(importlib.import_module(f'{package}.msg'), cls)()


def _panel_ids(node):
    if isinstance(node, str):
        return [node]
    return _panel_ids(node['first']) + _panel_ids(node['second'])


def test_layout_names_real_topics_and_fields():
    layout = json.loads(LAYOUT.read_text())
    panels = layout['configById']
    assert sorted(_panel_ids(layout['layout'])) == sorted(panels)
    three_d = panels['3D!formation']
    assert three_d['followTf'] == itf.WORLD_FRAME
    assert {'/plant/markers', '/r1/odom', '/r2/odom'} <= set(three_d['topics'])
    for topic in three_d['topics']:
        _message(topic)
    paths = [p['value'] for pid, cfg in panels.items() if pid.startswith('Plot!')
             for p in cfg['paths']]
    assert '/r2/formation_error.vector.x' in paths
    for path in paths:
        topic, fields = path.split('.', 1)
        value = _message(topic)
        for field in fields.split('.'):
            name, index = re.match(r'^([a-z_]+)(?:\[(\d+)\])?$', field).groups()
            value = getattr(value, name)          # AttributeError: no such field
            if index is not None:
                assert hasattr(value, '__len__'), f'{path}: {name} is not an array'
        assert isinstance(value, float) or hasattr(value, '__len__'), f'{path}: not a number'
