"""sim_bridge.run.scheduling: lockstep launches run under SCHED_BATCH, real time as they
were started, and what the launcher sets is what its children get."""
import os
import subprocess
import sys

import pytest

from sim_bridge.run import scheduling

linux_only = pytest.mark.skipif(not hasattr(os, 'sched_setscheduler'),
                                reason='Linux scheduling policies')


def test_lockstep_is_batch_and_real_time_as_started(monkeypatch):
    monkeypatch.setattr(scheduling, 'current_policy', lambda pid=0: 'normal')
    assert scheduling.launch_policy(None, realtime=False) == 'batch'
    assert scheduling.launch_policy(None, realtime=True) is None
    assert scheduling.launch_policy('normal', realtime=False) == 'normal'
    assert scheduling.launch_policy('batch', realtime=True) == 'batch'


def test_a_launch_started_under_another_policy_keeps_it(monkeypatch):
    monkeypatch.setattr(scheduling, 'current_policy', lambda pid=0: 'fifo')   # chrt -f
    assert scheduling.launch_policy(None, realtime=False) is None
    assert scheduling.launch_policy('batch', realtime=False) == 'batch'   # unless asked


def test_an_unknown_policy_is_refused_naming_the_choices():
    with pytest.raises(ValueError, match='batch, normal'):
        scheduling.launch_policy('fifo', realtime=False)
    with pytest.raises(ValueError):
        scheduling.apply_policy('idle')


@linux_only
def test_the_policy_set_is_inherited_by_processes_started_afterwards():
    """In a process of its own (the policy would otherwise stay on this test's thread):
    batch, a child that reports batch, then back to normal, a child that reports normal."""
    code = '''
import subprocess, sys
from sim_bridge.run import scheduling
def child():
    return subprocess.run([sys.executable, '-c', 'from sim_bridge.run import scheduling; '
                           'print(scheduling.current_policy())'],
                          capture_output=True, text=True, check=True).stdout.strip()
out = []
for policy in ('batch', 'normal'):
    assert scheduling.apply_policy(policy) is None
    out += [scheduling.current_policy(), child()]
print(' '.join(out))
'''
    result = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True,
                            timeout=60)
    assert result.returncode == 0, result.stderr
    assert result.stdout.split() == ['batch', 'batch', 'normal', 'normal']


def test_a_refusal_is_reported_not_raised(monkeypatch):
    def refuse(*_args):
        raise PermissionError(1, 'Operation not permitted')
    monkeypatch.setattr(os, 'sched_setscheduler', refuse, raising=False)
    problem = scheduling.apply_policy('batch')
    assert problem is not None and 'refused' in problem and 'not permitted' in problem


def test_without_linux_policies_the_launch_goes_on(monkeypatch):
    monkeypatch.delattr(os, 'sched_setscheduler', raising=False)
    problem = scheduling.apply_policy('batch')
    assert problem is not None and 'left as it is' in problem
