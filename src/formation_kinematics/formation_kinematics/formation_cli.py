"""Switch formations on a running system through the standard parameter services.

    set_formation r2 --rho 5 --phi-deg -90          # one follower
    set_formation r3 --leader r2                    # change whom r3 follows
    set_formation --formation column                # a named formation, every follower
    set_formation --formation column --file my_formations.yaml

Each follower is changed atomically (``/<robot>/virtual_robot/set_parameters_atomically``):
either all of its new values are taken or none. Prints what changed; exits 1 with the
node's reason when a change is refused, 2 when a node does not answer or the input is bad.
Works against any running system on the same ROS domain; ``ros2 param set`` works too.
"""
from __future__ import annotations

import argparse
import math
import os
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Dict, List, Optional

import yaml

FORMATION_KEYS = ('leader', 'rho', 'phi')


class FormationError(ValueError):
    """A formation description is malformed: the message names the file and field."""


@dataclass
class SwitchResult:
    robot: str
    ok: bool
    reason: str
    before: Dict[str, object]
    after: Dict[str, object]

    def describe(self) -> str:
        def fmt(key, value):
            if key == 'phi' and isinstance(value, float):
                return f'phi={math.degrees(value):.1f}deg'
            if isinstance(value, float):
                return f'{key}={value:g}'
            return f'{key}={value}'
        changes = ', '.join(f'{fmt(k, self.before.get(k))} -> {fmt(k, v)}'
                            for k, v in self.after.items())
        if self.ok:
            return f'{self.robot}: {changes}'
        return f'{self.robot}: REFUSED ({self.reason}); unchanged. Asked: {changes}'


def normalize_formation_entry(entry: dict, where: str) -> Dict[str, object]:
    """{'leader', 'rho' [m], 'phi' [rad]} from a mapping that may give ``phi_deg``."""
    if not isinstance(entry, dict):
        raise FormationError(f'{where}: expected a mapping of leader/rho/phi, got {entry!r}')
    out: Dict[str, object] = {}
    for key, value in entry.items():
        if key == 'phi_deg':
            key, value = 'phi', _number(value, f'{where}.phi_deg') * math.pi / 180.0
        elif key in ('rho', 'phi'):
            value = _number(value, f'{where}.{key}')
        elif key == 'leader':
            if not isinstance(value, str) or not value:
                raise FormationError(f'{where}.leader: expected a robot name, got {value!r}')
        else:
            raise FormationError(f'{where}: unknown key {key!r} (use leader, rho, phi, '
                                 f'phi_deg)')
        if key in out:
            raise FormationError(f'{where}: phi given twice (phi and phi_deg)')
        out[key] = value
    if not out:
        raise FormationError(f'{where}: nothing to change')
    return out


def _number(value, where: str) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) \
            or not math.isfinite(value):
        raise FormationError(f'{where}: expected a finite number, got {value!r}')
    return float(value)


def load_named_formations(path: Path) -> Dict[str, Dict[str, Dict[str, object]]]:
    """Named formations: ``{name: {robot: {leader, rho, phi|phi_deg}}}`` from a YAML file."""
    try:
        data = yaml.safe_load(Path(path).read_text())
    except FileNotFoundError:
        raise FormationError(f'{path}: no such file') from None
    except yaml.YAMLError as exc:
        raise FormationError(f'{path}: not valid YAML: {exc}') from None
    if not isinstance(data, dict) or 'formations' not in data \
            or not isinstance(data['formations'], dict):
        raise FormationError(f'{path}: expected a top-level mapping "formations:"')
    out = {}
    for name, robots in data['formations'].items():
        if not isinstance(robots, dict) or not robots:
            raise FormationError(f'{path}: formations.{name}: expected robot entries')
        out[name] = {robot: normalize_formation_entry(entry, f'{path}: formations.{name}.{robot}')
                     for robot, entry in robots.items()}
    return out


def _parameter_value(value):
    from rcl_interfaces.msg import ParameterType, ParameterValue
    if isinstance(value, str):
        return ParameterValue(type=ParameterType.PARAMETER_STRING, string_value=value)
    return ParameterValue(type=ParameterType.PARAMETER_DOUBLE, double_value=float(value))


def _from_parameter_value(pv):
    from rcl_interfaces.msg import ParameterType
    if pv.type == ParameterType.PARAMETER_STRING:
        return pv.string_value
    if pv.type == ParameterType.PARAMETER_DOUBLE:
        return pv.double_value
    if pv.type == ParameterType.PARAMETER_INTEGER:
        return float(pv.integer_value)
    return None


class FormationClient:
    """Parameter-service client for the followers' ``virtual_robot`` nodes.

    Uses the node it is given; ``switch`` blocks (spinning that node, with ``executor``
    if the node has one of its own, else rclpy's global one) up to ``timeout``.
    """

    def __init__(self, node, timeout: float = 5.0, executor=None):
        self.node = node
        self.timeout = timeout
        self.executor = executor
        self._clients = {}

    def _client(self, robot: str, kind: str):
        from rcl_interfaces.srv import GetParameters, SetParametersAtomically
        key = (robot, kind)
        if key not in self._clients:
            srv_type = GetParameters if kind == 'get' else SetParametersAtomically
            name = f'/{robot}/virtual_robot/' + ('get_parameters' if kind == 'get'
                                                 else 'set_parameters_atomically')
            self._clients[key] = self.node.create_client(srv_type, name)
        return self._clients[key]

    def _call(self, robot: str, kind: str, request):
        import rclpy
        client = self._client(robot, kind)
        if not client.wait_for_service(timeout_sec=self.timeout):
            raise TimeoutError(f'/{robot}/virtual_robot is not running (no {client.srv_name} '
                               f'service within {self.timeout:g} s)')
        future = client.call_async(request)
        if self.executor is not None:
            self.executor.spin_until_future_complete(future, timeout_sec=self.timeout)
        else:
            rclpy.spin_until_future_complete(self.node, future, timeout_sec=self.timeout)
        if not future.done():
            raise TimeoutError(f'{client.srv_name} did not answer within {self.timeout:g} s')
        return future.result()

    def get(self, robot: str) -> Dict[str, object]:
        from rcl_interfaces.srv import GetParameters
        response = self._call(robot, 'get', GetParameters.Request(names=list(FORMATION_KEYS)))
        return {k: _from_parameter_value(v) for k, v in zip(FORMATION_KEYS, response.values)}

    def switch(self, robot: str, changes: Dict[str, object]) -> SwitchResult:
        from rcl_interfaces.msg import Parameter as ParameterMsg
        from rcl_interfaces.srv import SetParametersAtomically
        before = self.get(robot)
        request = SetParametersAtomically.Request(parameters=[
            ParameterMsg(name=k, value=_parameter_value(v)) for k, v in changes.items()])
        result = self._call(robot, 'set', request).result
        return SwitchResult(robot, result.successful, result.reason, before, dict(changes))


def parse_args(argv: Optional[List[str]]) -> argparse.Namespace:
    parser = argparse.ArgumentParser(prog='set_formation', description=__doc__.split('\n')[0])
    parser.add_argument('robot', nargs='?', help='follower to change, e.g. r2')
    parser.add_argument('--leader', help='robot to follow')
    parser.add_argument('--rho', type=float, help='distance to the leader [m]')
    parser.add_argument('--phi', type=float, help='bearing from the leader [rad]')
    parser.add_argument('--phi-deg', type=float, help='bearing from the leader [deg]')
    parser.add_argument('--formation', help='apply this named formation to every follower')
    parser.add_argument('--file', type=Path, help='named formations (default: '
                        'config/formations.yaml of the repository)')
    parser.add_argument('--timeout', type=float, default=5.0, help='per call [s]')
    return parser.parse_args(argv)


def default_formations_file() -> Path:
    """config/formations.yaml of the checkout (scripts/env.sh sets REPO_ROOT), else of cwd."""
    return Path(os.environ.get('REPO_ROOT', '.')) / 'config' / 'formations.yaml'


def requested_changes(args: argparse.Namespace) -> Dict[str, Dict[str, object]]:
    if args.formation:
        if args.robot or args.rho is not None or args.phi is not None \
                or args.phi_deg is not None or args.leader:
            raise FormationError('give either --formation NAME or ROBOT with --rho/--phi/'
                                 '--leader, not both')
        path = args.file or default_formations_file()
        formations = load_named_formations(path)
        if args.formation not in formations:
            raise FormationError(f"{path}: no formation named {args.formation!r} "
                                 f"(known: {', '.join(sorted(formations))})")
        return formations[args.formation]
    if not args.robot:
        raise FormationError('name a follower (e.g. r2) or give --formation NAME')
    entry = {}
    if args.leader:
        entry['leader'] = args.leader
    if args.rho is not None:
        entry['rho'] = args.rho
    if args.phi is not None:
        entry['phi'] = args.phi
    if args.phi_deg is not None:
        entry['phi_deg'] = args.phi_deg
    return {args.robot: normalize_formation_entry(entry, 'command line')}


def main(argv: Optional[List[str]] = None) -> int:
    args = parse_args(argv)
    try:
        plan = requested_changes(args)
    except FormationError as exc:
        print(f'set_formation: {exc}', file=sys.stderr)
        return 2
    import rclpy
    rclpy.init()
    node = rclpy.create_node('set_formation_cli')
    client = FormationClient(node, timeout=args.timeout)
    code = 0
    try:
        for robot, changes in plan.items():
            try:
                result = client.switch(robot, changes)
            except TimeoutError as exc:
                print(f'set_formation: {robot}: {exc}', file=sys.stderr)
                code = 2
                continue
            print(result.describe(), file=sys.stdout if result.ok else sys.stderr)
            if not result.ok:
                code = max(code, 1)
    except KeyboardInterrupt:
        code = 130
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
    return code


if __name__ == '__main__':
    sys.exit(main())
