"""Import rules that keep the layers apart (read from the source, nothing imported).

- The math (formation_kinematics, cm_dynamics, leader_planner modules other than nodes and
  CLIs), the pure part of formation_base, sim_bridge.physics, sim_bridge.bag and
  sim_bridge.analysis.run_metrics never import rclpy at module level: they are usable and
  testable without ROS.
- sim_bridge.physics and sim_bridge.bag never import node, orchestration or tool code
  (sim_bridge.plant, .bag_nodes, .run, .tools, .analysis).
- formation_base imports no other package of this repository.
"""
import ast
from pathlib import Path

import pytest

SRC = Path(__file__).resolve().parents[1] / 'src'
ROS_MODULES = {'node_main', 'container', 'in_process', 'ros_parameters', 'qos', 'messages',
               'stamps'}
NODE_SUFFIXES = ('_node.py', '_cli.py')


def imports(path: Path, module_level_only: bool):
    tree = ast.parse(path.read_text())
    nodes = tree.body if module_level_only else list(ast.walk(tree))
    for node in nodes:
        if isinstance(node, ast.Import):
            yield from (alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            yield node.module


def modules(package_dir: Path):
    return sorted(p for p in package_dir.rglob('*.py'))


def pure_modules():
    out = []
    for pkg in ('formation_kinematics', 'cm_dynamics', 'leader_planner'):
        out += [p for p in modules(SRC / pkg / pkg) if not p.name.endswith(NODE_SUFFIXES)]
    out += [p for p in modules(SRC / 'formation_base' / 'formation_base')
            if p.stem not in ROS_MODULES]
    out += modules(SRC / 'sim_bridge' / 'sim_bridge' / 'physics')
    out += modules(SRC / 'sim_bridge' / 'sim_bridge' / 'bag')
    out += [SRC / 'sim_bridge' / 'sim_bridge' / 'analysis' / 'run_metrics.py']   # a study's math
    out.append(SRC / 'sim_bridge' / 'sim_bridge' / 'foxglove' / 'bridge.py')
    return out


@pytest.mark.parametrize('path', pure_modules(), ids=lambda p: str(p.relative_to(SRC)))
def test_pure_modules_do_not_import_rclpy(path):
    bad = [m for m in imports(path, module_level_only=True) if m.split('.')[0] == 'rclpy']
    assert not bad, f'{path} imports {bad} at module level'


@pytest.mark.parametrize('layer', ['physics', 'bag'])
def test_physics_and_bag_format_stay_below_nodes_and_runs(layer):
    upper = ('sim_bridge.plant', 'sim_bridge.bag_nodes', 'sim_bridge.run', 'sim_bridge.tools',
             'sim_bridge.analysis')
    for path in modules(SRC / 'sim_bridge' / 'sim_bridge' / layer):
        bad = [m for m in imports(path, module_level_only=False)
               if m.startswith(upper)]
        assert not bad, f'{path} imports {bad}'


def test_formation_base_depends_on_no_other_package_of_the_repo():
    ours = {p.name for p in SRC.iterdir() if p.is_dir()} - {'formation_base'}
    for path in modules(SRC / 'formation_base' / 'formation_base'):
        bad = [m for m in imports(path, module_level_only=False) if m.split('.')[0] in ours]
        assert not bad, f'{path} imports {bad}'


def test_every_package_declares_the_packages_it_imports():
    ours = {p.name for p in SRC.iterdir() if (p / 'package.xml').is_file()}
    for pkg in ours:
        used = {m.split('.')[0] for path in modules(SRC / pkg / pkg)
                for m in imports(path, module_level_only=False)} & (ours - {pkg})
        xml = (SRC / pkg / 'package.xml').read_text()
        missing = [u for u in sorted(used) if f'<exec_depend>{u}</exec_depend>' not in xml]
        assert not missing, f'{pkg}/package.xml does not declare {missing}'
