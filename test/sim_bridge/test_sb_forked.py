"""A node's process started as a fork of the launcher (sim_bridge.run.forked) runs its
module as ``python -m`` would: __main__, argv, environment, log, session, exit code."""
import os
import subprocess
import sys
import textwrap
import time

import pytest

from sim_bridge.run import forked

CHILD = textwrap.dedent('''
    import os, sys, time

    def main():
        print('name', __name__)
        print('argv', sys.argv[1:])
        print('env', os.environ.get('FORKED_TEST'), os.environ.get('FORKED_TEST_PARENT'))
        print('session leader', os.getsid(0) == os.getpid())
        print('stdin', repr(sys.stdin.read()))
        print('cmdline', open('/proc/self/cmdline', 'rb').read().split(b'\\0')[0].decode())
        if 'crash' in sys.argv:
            raise RuntimeError('the module failed')
        if 'wait' in sys.argv:
            time.sleep(30)
        sys.exit(int(sys.argv[1]))

    if __name__ == '__main__':
        main()
''')


@pytest.fixture
def module(tmp_path, monkeypatch):
    """A module ``forked_pkg.child`` importable here and so in a fork of this process."""
    (tmp_path / 'forked_pkg').mkdir()
    (tmp_path / 'forked_pkg' / '__init__.py').write_text('')
    (tmp_path / 'forked_pkg' / 'child.py').write_text(CHILD)
    monkeypatch.syspath_prepend(str(tmp_path))
    monkeypatch.setenv('FORKED_TEST_PARENT', 'the launcher')
    yield [sys.executable, '-m', 'forked_pkg.child']
    for name in ('forked_pkg.child', 'forked_pkg'):
        sys.modules.pop(name, None)


def _run(argv, tmp_path, env):
    log_path = tmp_path / 'child.log'
    with open(log_path, 'w') as log:
        child = forked.fork_module(argv, env, log.fileno())
        code = child.wait(timeout=30)
    return code, log_path.read_text(), child


def test_the_child_runs_the_module_as_main_with_its_arguments_environment_and_exit_code(
        module, tmp_path):
    code, log, child = _run(module + ['7', '--ros-args', '-r', '__ns:=/r2'], tmp_path,
                            env={'FORKED_TEST': 'yes', 'PATH': os.environ['PATH']})
    assert code == 7 and child.returncode == 7 and child.poll() == 7
    assert 'name __main__\n' in log
    assert "argv ['7', '--ros-args', '-r', '__ns:=/r2']\n" in log
    assert 'env yes None\n' in log                 # its own environment, not the launcher's
    assert 'session leader True\n' in log          # a session of its own, as start_new_session
    assert "stdin ''\n" in log                      # /dev/null
    if forked._proctitle is not None:               # ps and pgrep -f see the node's command
        assert (f'cmdline {sys.executable} -m forked_pkg.child 7 --ros-args -r __ns:=/r2\n'
                in log), log


def test_a_module_this_process_imported_runs_as_main_without_a_warning(module, tmp_path):
    # as the launcher imports formation_base.container; outside pytest, which records
    # warnings instead of printing them
    code = textwrap.dedent(f'''
        import os, sys
        sys.path.insert(0, {str(tmp_path)!r})
        import forked_pkg.child
        from sim_bridge.run import forked
        with open({str(tmp_path / 'child.log')!r}, 'w') as log:
            child = forked.fork_module([sys.executable, '-m', 'forked_pkg.child', '4'],
                                       dict(os.environ), log.fileno())
        print(child.wait(timeout=30))
    ''')
    out = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True,
                         timeout=60)
    assert out.stdout.split() == ['4'], out.stderr
    log = (tmp_path / 'child.log').read_text()
    assert 'name __main__' in log and 'Warning' not in log, log


def test_type_support_of_every_imported_interface_loads_before_the_forks():
    # in a process of its own, which has made no entity of these types yet; a fork
    # copies what is loaded
    code = textwrap.dedent('''
        import sys
        from geometry_msgs.msg import AccelStamped
        from sim_bridge.run import forked
        from rcl_interfaces.srv import GetParameters
        loaded = lambda cls: type(cls)._TYPE_SUPPORT is not None
        print(loaded(AccelStamped), 'rosidl_generator_py' in sys.modules)
        print(forked.load_type_support() > 0)
        print(loaded(AccelStamped), loaded(GetParameters.Request), 'lark' in sys.modules)
    ''')
    out = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True,
                         timeout=60)
    assert out.returncode == 0, out.stderr
    assert out.stdout.split() == ['False', 'False', 'True', 'True', 'True', 'True']


def test_a_failing_module_exits_1_with_its_traceback_in_the_log(module, tmp_path):
    code, log, _ = _run(module + ['0', 'crash'], tmp_path, env={})
    assert code == 1
    assert 'RuntimeError: the module failed' in log


def test_a_forked_child_is_stopped_by_a_signal_to_its_process_group(module, tmp_path):
    with open(tmp_path / 'child.log', 'w') as log:
        child = forked.fork_module(module + ['0', 'wait'], {}, log.fileno())
    time.sleep(0.5)
    assert child.poll() is None
    with pytest.raises(subprocess.TimeoutExpired):
        child.wait(timeout=0.1)
    os.killpg(child.pid, 15)                       # as the supervisor stops a process
    assert child.wait(timeout=10) == -15


def test_only_python_dash_m_can_be_forked():
    assert forked.forkable([sys.executable, '-m', 'sim_bridge.plant.node', '--ros-args'])
    assert not forked.forkable(['/usr/bin/env', '-m', 'x'])
    assert not forked.forkable([sys.executable, 'script.py'])
    with pytest.raises(ValueError, match='python -m MODULE'):
        forked.fork_module([sys.executable, 'script.py'], {}, 1)


def test_the_spawn_mode_comes_from_the_environment():
    assert forked.spawn_mode({}) == 'fork'
    assert forked.spawn_mode({'FORMATION_SPAWN': ' Exec '}) == 'exec'
    with pytest.raises(ValueError, match='FORMATION_SPAWN'):
        forked.spawn_mode({'FORMATION_SPAWN': 'vfork'})


def test_a_process_with_threads_or_a_ros_context_does_not_fork():
    # in a process of its own: this one may have either already
    code = textwrap.dedent('''
        import os, threading, rclpy
        from sim_bridge.run import forked
        print(forked.may_fork(), forked.may_fork({'FORMATION_SPAWN': 'exec'}))
        stop = threading.Event()
        helper = threading.Thread(target=stop.wait)
        helper.start()
        print(forked.may_fork())
        stop.set()
        helper.join()
        rclpy.init()
        print(forked.may_fork())
        rclpy.shutdown()
        print(forked.may_fork())
    ''')
    env = {k: v for k, v in os.environ.items() if k != 'FORMATION_SPAWN'}
    out = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True,
                         timeout=60, env=env)
    assert out.returncode == 0, out.stderr
    assert out.stdout.split() == ['True', 'False', 'False', 'False', 'True']


def test_a_bad_spawn_mode_stops_the_launch_before_anything_starts(tmp_path, monkeypatch,
                                                                   capsys):
    from sim_bridge.run import launcher
    monkeypatch.setenv('FORMATION_SPAWN', 'vfork')
    assert launcher.main(['quick', '--run-dir', str(tmp_path / 'run')]) == 2
    assert 'FORMATION_SPAWN' in capsys.readouterr().err
    assert not (tmp_path / 'run').exists()
