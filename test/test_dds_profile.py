"""config/fastdds_discovery.xml: scripts/env.sh points Fast DDS at it unless the user has a
profile of their own, and it holds the discovery timings docs/design.md gives."""
import os
import subprocess
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
PROFILE = REPO / 'config' / 'fastdds_discovery.xml'
NS = {'f': 'http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles'}


def _profile_after_env_sh(**env):
    base = {k: v for k, v in os.environ.items()
            if k not in ('FASTRTPS_DEFAULT_PROFILES_FILE', 'FASTDDS_DEFAULT_PROFILES_FILE')}
    result = subprocess.run(
        ['bash', '-c', 'source scripts/env.sh && echo "${FASTRTPS_DEFAULT_PROFILES_FILE:-}"'],
        cwd=REPO, env={**base, **env}, capture_output=True, text=True, timeout=60)
    assert result.returncode == 0, result.stderr
    return result.stdout.strip()


def test_env_sh_sets_the_profile_only_when_none_is_set():
    assert Path(_profile_after_env_sh()) == PROFILE
    assert _profile_after_env_sh(FASTRTPS_DEFAULT_PROFILES_FILE='/mine.xml') == '/mine.xml'
    assert _profile_after_env_sh(FASTDDS_DEFAULT_PROFILES_FILE='/mine.xml') == ''


def _seconds(duration):
    return float(duration.findtext('f:sec', '0', NS)) + \
        float(duration.findtext('f:nanosec', '0', NS)) * 1e-9


def test_profile_is_the_default_participant_with_its_announcements():
    root = ET.parse(PROFILE).getroot()
    participants = root.findall('f:participant', NS)
    assert len(participants) == 1 and participants[0].get('is_default_profile') == 'true'
    config = participants[0].find('f:rtps/f:builtin/f:discovery_config', NS)
    # once a second: their cost grows with the square of the processes, a restarted
    # node waits for the next one
    assert _seconds(config.find('f:leaseAnnouncement', NS)) == 1.0
    initial = config.find('f:initialAnnouncements', NS)
    assert int(initial.findtext('f:count', namespaces=NS)) == 30     # 3 s of a launch
    assert _seconds(initial.find('f:period', NS)) == 0.1
    # nothing else: the transports, QoS and lease duration stay Fast DDS' defaults
    assert [c.tag.split('}')[1] for c in config] == ['leaseAnnouncement', 'initialAnnouncements']


def _participant_output(profile: Path) -> str:
    """What Fast DDS prints (its log goes to stdout) while a node is made with
    ``profile`` as its default."""
    env = {**os.environ, 'FASTRTPS_DEFAULT_PROFILES_FILE': str(profile)}
    env.pop('FASTDDS_DEFAULT_PROFILES_FILE', None)
    code = "import rclpy; rclpy.init(); rclpy.create_node('profile_check').destroy_node(); " \
           "rclpy.shutdown()"
    result = subprocess.run([sys.executable, '-c', code], env=env, capture_output=True,
                            text=True, timeout=60)
    assert result.returncode == 0, result.stderr
    return result.stdout + result.stderr


def test_fast_dds_reads_the_profile_without_complaint(tmp_path):
    assert 'XMLPARSER' not in _participant_output(PROFILE)
    broken = tmp_path / 'broken.xml'     # the check can fail: a misspelt element
    broken.write_text(PROFILE.read_text().replace('initialAnnouncements', 'initialAnnouncement'))
    assert 'XMLPARSER' in _participant_output(broken)
