"""The workspace itself: four ament_python packages, importable, with their markers."""
import os
import xml.etree.ElementTree as ET

import pytest

PACKAGES = ['leader_planner', 'formation_kinematics', 'cm_dynamics', 'sim_bridge']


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
