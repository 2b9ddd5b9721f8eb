"""What a benchmark says of its machine (sim_bridge.tools.machine)."""
import pytest

from sim_bridge.tools import machine

CPUINFO = """processor\t: 0
vendor_id\t: AuthenticAMD
model name\t: AMD EPYC 7B13
cpu MHz\t\t: 2596.096

processor\t: 1
model name\t: Another CPU
cpu MHz\t\t: 1000.0
"""


def test_cpu_model_is_the_first_cpus_name_and_clock():
    assert machine.cpu_model(CPUINFO) == 'AMD EPYC 7B13, 2596 MHz'


def test_cpu_model_without_a_clock_is_the_name_alone():
    assert machine.cpu_model('model name\t: Some ARM core\n') == 'Some ARM core'


def stat(user, steal, idle):
    return f'cpu  {user} 0 10 {idle} 0 0 0 {steal} 0 0\ncpu0 1 2 3 4 5 6 7 8 9 10\n'


def test_steal_share_is_the_stolen_part_of_all_time_between_two_readings():
    start = machine.cpu_times(stat(100, 5, 1000))
    end = machine.cpu_times(stat(150, 30, 1025))
    assert start[7] == 5
    # deltas: user 50, steal 25, idle 25 -> a quarter stolen
    assert machine.steal_share(start, end) == pytest.approx(0.25)
    assert machine.steal_text(0.25) == 'CPU time stolen by the host 25.0 % (/proc/stat steal)'


@pytest.mark.parametrize('text', ['', 'intr 1 2 3\n', 'cpu 1 2 three 4 5 6 7 8\n', 'cpu 1 2\n'])
def test_unreadable_stat_gives_no_times(text):
    assert machine.cpu_times(text) is None


def test_steal_share_is_unknown_without_both_readings_or_elapsed_time():
    times = machine.cpu_times(stat(1, 1, 1))
    assert machine.steal_share(None, times) is None
    assert machine.steal_share(times, times) is None
    assert 'unknown' in machine.steal_text(None)


def test_describe_names_the_processor_and_the_load():
    text = machine.describe((0.5, 1.25, 2.0))
    assert 'CPUs' in text and text.endswith('load average 0.50 1.25 2.00')
