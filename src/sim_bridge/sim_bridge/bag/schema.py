"""ros2msg schema text of a message type, built from the installed .msg files.

Format (rosbag2_storage_mcap, Jazzy): the type's .msg text; then, depth first, for every
nested type not yet written (each message's dependencies in sorted 'pkg/Type' order): a
newline, a line of 80 '=', a line 'MSG: pkg/Type', and that type's .msg text.
"""
import json
import os
import re

from ament_index_python.packages import PackageNotFoundError, get_package_share_directory

from sim_bridge.bag.errors import UnknownMessageTypeError

SEPARATOR = '=' * 80
PRIMITIVE_TYPES = frozenset({
    'bool', 'byte', 'char', 'float32', 'float64', 'int8', 'uint8', 'int16', 'uint16',
    'int32', 'uint32', 'int64', 'uint64', 'string', 'wstring', 'time', 'duration'})
_TYPE_NAME = re.compile(r'^([A-Za-z][A-Za-z0-9_]*)/(?:msg/)?([A-Za-z][A-Za-z0-9_]*)$')


def split_type_name(type_name):
    """'pkg/msg/Type' or 'pkg/Type' -> ('pkg', 'Type'); raises on anything else."""
    if not isinstance(type_name, str):
        raise UnknownMessageTypeError(
            f'message type must be a str like "pkg/msg/Type", got {type_name!r}')
    match = _TYPE_NAME.match(type_name)
    if not match:
        raise UnknownMessageTypeError(
            f'message type {type_name!r} is not of the form "pkg/msg/Type"')
    return match.group(1), match.group(2)


def msg_file_path(type_name):
    """Path of the installed .msg file of a type (found through the ament index)."""
    package, name = split_type_name(type_name)
    try:
        share = get_package_share_directory(package)
    except (PackageNotFoundError, ValueError) as exc:
        raise UnknownMessageTypeError(
            f'unknown message type {type_name!r}: package {package!r} is not installed '
            f'(AMENT_PREFIX_PATH={os.environ.get("AMENT_PREFIX_PATH", "")!r})') from exc
    path = os.path.join(share, 'msg', name + '.msg')
    if not os.path.isfile(path):
        raise UnknownMessageTypeError(
            f'unknown message type {type_name!r}: no definition {path}')
    return path


def msg_text(type_name):
    """The .msg file text of a type, as installed."""
    with open(msg_file_path(type_name), encoding='utf-8') as handle:
        return handle.read()


def field_dependencies(text, package):
    """Sorted set of 'pkg/Type' names of the non-primitive field types in a .msg text."""
    deps = set()
    for line in text.splitlines():
        line = line.split('#', 1)[0].strip()
        if not line:
            continue
        field_type = line.split()[0]
        field_type = field_type.split('[', 1)[0].split('<=', 1)[0]
        if field_type in PRIMITIVE_TYPES:
            continue
        if '/' not in field_type:
            field_type = f'{package}/{field_type}'
        dep_package, dep_name = split_type_name(field_type)
        deps.add(f'{dep_package}/{dep_name}')
    return sorted(deps)


def schema_text(type_name):
    """Full ros2msg schema text of a type, nested definitions included (rosbag2's order)."""
    seen = set()

    def append(name):
        package, _ = split_type_name(name)
        text = msg_text(name)
        result = text
        for dep in field_dependencies(text, package):
            if dep not in seen:
                seen.add(dep)
                result += f'\n{SEPARATOR}\nMSG: {dep}\n' + append(dep)
        return result

    return append(type_name)


def schema_name(type_name):
    """Canonical 'pkg/msg/Type' name used for schemas and topic types."""
    package, name = split_type_name(type_name)
    return f'{package}/msg/{name}'


def type_hash(type_name):
    """RIHS01 type hash of a type, read from the .json the rosidl generators install.

    Returns '' when the .json is missing (rosbag2 tolerates an empty hash).
    """
    path = msg_file_path(type_name)[:-len('.msg')] + '.json'
    if not os.path.isfile(path):
        return ''
    with open(path, encoding='utf-8') as handle:
        hashes = json.load(handle).get('type_hashes', [])
    wanted = schema_name(type_name)
    for entry in hashes:
        if entry.get('type_name') == wanted:
            return entry.get('hash_string', '')
    return ''
