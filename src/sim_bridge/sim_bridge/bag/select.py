"""Which topics to record or play, and topic remapping (pure functions, no rclpy)."""
import re


def compile_regex(name, pattern):
    """'' -> None; otherwise a compiled regex, or ValueError naming the parameter."""
    if not isinstance(pattern, str):
        raise ValueError(f'{name} must be a string regex, got {pattern!r}')
    if not pattern:
        return None
    try:
        return re.compile(pattern)
    except re.error as exc:
        raise ValueError(f'{name} {pattern!r} is not a valid regular expression: {exc}') from exc


def is_hidden(topic):
    """ROS hidden names: any token starting with '_'."""
    return any(token.startswith('_') for token in topic.split('/'))


def topic_selected(topic, topics=(), include=None, exclude=None):
    """rosbag2's rule: listed topics and include-regex matches are recorded (all topics
    when neither is given, hidden ones only if listed), then exclude-regex matches drop."""
    if topic in topics:
        selected = True
    elif include is not None:
        selected = include.search(topic) is not None
    else:
        selected = not topics and not is_hidden(topic)
    if selected and exclude is not None and exclude.search(topic):
        return False
    return selected


def parse_remaps(rules):
    """['from:=to', ...] -> {from: to}; ValueError naming the bad rule."""
    remaps = {}
    for rule in rules:
        if not isinstance(rule, str) or rule.count(':=') != 1:
            raise ValueError(f'remap rule {rule!r} must have the form "/from:=/to"')
        source, target = rule.split(':=')
        for name in (source, target):
            if not re.fullmatch(r'/[A-Za-z0-9_/~{}]*', name) or '//' in name:
                raise ValueError(f'remap rule {rule!r}: {name!r} is not an absolute topic name')
        remaps[source] = target
    return remaps
