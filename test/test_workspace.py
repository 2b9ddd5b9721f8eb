"""The workspace itself: five ament_python packages, importable, with their markers."""
import os
import xml.etree.ElementTree as ET

import pytest

PACKAGES = ['formation_base', 'leader_planner', 'formation_kinematics', 'cm_dynamics', 'sim_bridge']


@pytest.mark.parametrize('name', PACKAGES)
def test_package_is_ament_python(repo_root, name):
    pkg = repo_root / 'src' / name
    root = ET.parse(pkg / 'package.xml').getroot()
    assert root.get('format') == '3'
    assert root.findtext('name') == name
    assert root.find('export/build_type').text == 'ament_python'
    assert (pkg / 'resource' / name).is_file()
    assert (pkg / 'setup.cfg').read_text().count(f'$base/lib/{name}') == 2
    __import__(name)


def test_domain_id_is_isolated(ros_domain_id):
    assert 1 <= ros_domain_id <= 101
    assert os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] == 'LOCALHOST'


def test_colcon_builds_the_workspace(repo_root, tmp_path):
    """`colcon build` of src/, as in a ROS 2 install: five packages, every node's script."""
    import shutil
    import subprocess
    import sys
    colcon = shutil.which('colcon') or os.path.join(os.path.dirname(sys.executable), 'colcon')
    result = subprocess.run([colcon, 'build', '--base-paths', str(repo_root / 'src'),
                             '--build-base', str(tmp_path / 'build'),
                             '--install-base', str(tmp_path / 'install')],
                            cwd=tmp_path, capture_output=True, text=True, timeout=300)
    assert result.returncode == 0, result.stdout[-2000:] + result.stderr[-2000:]
    assert 'Summary: 5 packages finished' in result.stdout
    scripts = {
        'formation_kinematics': ['virtual_robot', 'kinematic_controller'],
        'cm_dynamics': ['inner_loop'],
        'leader_planner': ['leader_planner'],
        'sim_bridge': ['plant', 'recorder', 'player'],
    }
    for pkg, names in scripts.items():
        install = tmp_path / 'install' / pkg
        assert (install / 'share' / 'ament_index' / 'resource_index' / 'packages' / pkg).is_file()
        assert (install / 'share' / pkg / 'package.xml').is_file()
        for name in names:
            assert (install / 'lib' / pkg / name).is_file(), (pkg, name)
