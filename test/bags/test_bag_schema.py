"""Schema text equals the installed .msg definitions, nested ones included, in rosbag2's order."""
import re

import pytest

from sim_bridge.bag import schema
from sim_bridge.bag.errors import UnknownMessageTypeError

SEP = '\n' + '=' * 80 + '\n'


def test_odometry_schema_is_installed_msgs_depth_first_sorted():
    text = schema.schema_text('nav_msgs/msg/Odometry')
    order = ['geometry_msgs/PoseWithCovariance', 'geometry_msgs/Pose', 'geometry_msgs/Point',
             'geometry_msgs/Quaternion', 'geometry_msgs/TwistWithCovariance',
             'geometry_msgs/Twist', 'geometry_msgs/Vector3', 'std_msgs/Header',
             'builtin_interfaces/Time']
    expected = schema.msg_text('nav_msgs/msg/Odometry')
    for dep in order:
        with open(schema.msg_file_path(dep)) as handle:
            expected += SEP + f'MSG: {dep}\n' + handle.read()
    assert text == expected
    assert text.count('=' * 80) == len(order)


def test_flat_type_has_no_separator():
    with open(schema.msg_file_path('std_msgs/msg/Float64')) as handle:
        assert schema.schema_text('std_msgs/msg/Float64') == handle.read()


def test_field_dependencies_handles_arrays_bounds_constants_comments():
    text = ('# c: geometry_msgs/Point p\nuint8 A=1\nPoint[] pts\nstd_msgs/Header[<=3] hs\n'
            'string<=5 s\nint32[4] xs  # trailing std_msgs/Empty\n')
    assert schema.field_dependencies(text, 'geometry_msgs') == [
        'geometry_msgs/Point', 'std_msgs/Header']


PRIMITIVES = {'bool', 'byte', 'char', 'float32', 'float64', 'int8', 'uint8', 'int16',
              'uint16', 'int32', 'uint32', 'int64', 'uint64', 'string', 'wstring'}


@pytest.mark.parametrize('type_name', ['sensor_msgs/msg/JointState', 'nav_msgs/msg/Odometry',
                                       'diagnostic_msgs/msg/DiagnosticArray'])
def test_schema_is_self_contained_for_a_decoder(type_name):
    """What a decoder of the schema alone (Foxglove, a dynamic CDR decoder) needs: every nested type
    has its own 'MSG:' section, once. Parsed here independently of schema.py."""
    sections = schema.schema_text(type_name).split(SEP)
    defined = {}
    for section in sections[1:]:
        head, body = section.split('\n', 1)
        assert head.startswith('MSG: ') and head[5:] not in defined
        defined[head[5:]] = body
    bodies = [(type_name.split('/')[0], sections[0])] + [
        (name.split('/')[0], body) for name, body in defined.items()]
    for package, body in bodies:
        for line in body.splitlines():
            line = line.split('#', 1)[0].strip()
            if not line or re.match(r'^\S+\s+\w+\s*=', line):    # blank, comment, constant
                continue
            base = re.sub(r'(<=\d+)?(\[[^\]]*\])?$', '', line.split()[0])
            if base in PRIMITIVES:
                continue
            full = 'std_msgs/Header' if base == 'Header' else (
                base if '/' in base else f'{package}/{base}')
            assert full in defined, (type_name, line)


@pytest.mark.parametrize('type_name', ['std_msgs/msg/Float64', 'nav_msgs/msg/Odometry',
                                       'sensor_msgs/msg/JointState'])
def test_type_hash_matches_the_hash_rclpy_reports_on_the_graph(type_name):
    import rclpy
    from sim_bridge.bag.reader import message_class
    context = rclpy.Context()
    rclpy.init(context=context)
    try:
        node = rclpy.create_node('hash_probe', context=context)
        node.create_publisher(message_class(type_name), '/hash_probe', 1)
        info = node.get_publishers_info_by_topic('/hash_probe')[0]
        assert schema.type_hash(type_name) == str(info.topic_type_hash)
        assert schema.type_hash(type_name).startswith('RIHS01_')
        node.destroy_node()
    finally:
        rclpy.shutdown(context=context)


@pytest.mark.parametrize('bad', ['nope_msgs/msg/Thing', 'std_msgs/msg/NoSuchType', 'Float64',
                                 '', None, 3, 'a/b/c/d'])
def test_unknown_or_malformed_type_is_named_in_error(bad):
    with pytest.raises(UnknownMessageTypeError) as err:
        schema.schema_text(bad)
    assert repr(bad) in str(err.value) or str(bad) in str(err.value)
