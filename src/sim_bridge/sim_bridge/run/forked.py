"""Start a node's process as a fork of the launcher instead of a fresh Python.

Every process of a launch imports rclpy, numpy and the message classes before it can
build a node: about 0.25 s of CPU each, which on two cores is most of a 10-robot
launch's start-up (31 processes one per node). A child forked from the launcher
*before the launcher joins ROS* has all of that imported already; it then runs its
module as ``python -m MODULE ARGS`` would (``__main__``, ``sys.argv``, its own
environment, log, session and exit code) and builds its own ROS context, so it is the
same node in a process of its own. Its command line (``ps``, ``pgrep -f``) reads as
that of ``python -m MODULE ARGS`` (the ``setproctitle`` library sets it).

Only the launcher's first start of each process forks (its ROS context does not exist
yet: a process with DDS threads must not be forked); a restart after a crash executes
Python afresh, as does every start where ``fork`` or ``setproctitle`` is not available
or ``FORMATION_SPAWN=exec`` is set (docs/design.md, Start-up).
"""
from __future__ import annotations

import atexit
import importlib
import os
import runpy
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path
from typing import Dict, List, Optional

try:
    import setproctitle as _proctitle
except ImportError:          # optional: without it every process is a fresh Python
    _proctitle = None

SPAWN_ENV = 'FORMATION_SPAWN'
SPAWN_MODES = ('fork', 'exec')


def spawn_mode(env: Optional[Dict[str, str]] = None) -> str:
    """'fork' (the default where os.fork exists) or 'exec', from FORMATION_SPAWN."""
    value = (env if env is not None else os.environ).get(SPAWN_ENV, 'fork').strip().lower()
    if value not in SPAWN_MODES:
        raise ValueError(f'{SPAWN_ENV}={value!r}: expected one of {", ".join(SPAWN_MODES)}')
    return value if hasattr(os, 'fork') else 'exec'


def may_fork(env: Optional[Dict[str, str]] = None) -> bool:
    """Whether this process may start its children as forks now: FORMATION_SPAWN (in
    ``env``, else this process's environment) chooses fork, setproctitle is there
    (``ps`` and ``pgrep -f`` must find the nodes by their commands), and this process
    has not joined ROS and runs no thread but its main one (a fork copies only the
    calling thread: a lock another thread held would stay locked in the child)."""
    import rclpy                      # already imported by every caller; not at import
    return (spawn_mode(env) == 'fork' and _proctitle is not None and not rclpy.ok()
            and threading.active_count() == 1 and not _named_native_threads())


def _named_native_threads() -> List[str]:
    """Native threads that a library named (Fast DDS: ``dds.*``; its shared-memory
    watchdog outlives a ROS session's shutdown), which a fork would leave the child
    believing it has; the threads of numpy's BLAS keep the process's name. Unknown
    (no /proc) counts as named."""
    try:
        own = Path('/proc/self/comm').read_text().strip()
        names = [(task / 'comm').read_text().strip()
                 for task in Path('/proc/self/task').iterdir()]
    except OSError:
        return ['?']
    return [name for name in names if name != own]


# Interfaces every rclpy node uses as it builds itself: its parameter services and
# /parameter_events, /rosout, its type description service, /clock.
NODE_INTERFACES = ('rcl_interfaces.msg', 'rcl_interfaces.srv', 'rosgraph_msgs.msg',
                   'type_description_interfaces.srv', 'service_msgs.msg')


def load_type_support() -> int:
    """Load the C type support of every message and service class this process has
    imported, and of those every node needs (NODE_INTERFACES); returns how many classes.

    rclpy loads a type's support only when an entity of that type is first made, and
    that pulls in rosidl_generator_py and its parser (lark, em): 0.05-0.07 s of CPU that
    each node process would spend on its own. Done once before the forks, the children
    find it loaded (a type the launcher has not imported a child still loads itself)."""
    for name in NODE_INTERFACES:
        importlib.import_module(name)
    count = 0
    for name, module in list(sys.modules.items()):
        if module is None or not name.endswith(('.msg', '.srv')):
            continue
        for value in list(vars(module).values()):
            if isinstance(value, type) and hasattr(value, '__import_type_support__'):
                value.__import_type_support__()
                count += 1
    return count


def forkable(argv: List[str]) -> bool:
    """Whether ``argv`` is ``python -m MODULE ...`` with this interpreter (what a fork of
    this process can run)."""
    return len(argv) >= 3 and argv[0] == sys.executable and argv[1] == '-m'


class ForkedProcess:
    """The part of subprocess.Popen the launcher's supervisor uses, for a forked child."""

    def __init__(self, pid: int, args: List[str]):
        self.pid = pid
        self.args = args
        self.returncode: Optional[int] = None

    def poll(self) -> Optional[int]:
        if self.returncode is None:
            pid, status = os.waitpid(self.pid, os.WNOHANG)
            if pid:
                self.returncode = os.waitstatus_to_exitcode(status)
        return self.returncode

    def send_signal(self, sig: int) -> None:
        if self.poll() is None:
            os.kill(self.pid, sig)

    def kill(self) -> None:
        self.send_signal(signal.SIGKILL)

    def wait(self, timeout: Optional[float] = None) -> int:
        deadline = None if timeout is None else time.monotonic() + timeout
        while self.poll() is None:
            if deadline is not None and time.monotonic() > deadline:
                raise subprocess.TimeoutExpired(self.args, timeout)
            time.sleep(0.01)
        return self.returncode


def fork_module(argv: List[str], env: Dict[str, str], log_fd: int) -> ForkedProcess:
    """Fork; the child runs ``argv`` (``python -m MODULE ARGS``, see forkable) in a new
    session with ``env``, stdin from /dev/null and stdout and stderr to ``log_fd``, and
    exits with the module's exit code. Call it only while this process has no ROS
    context and no threads of its own."""
    if not forkable(argv):
        raise ValueError(f'not python -m MODULE: {argv[:3]}')
    sys.stdout.flush()            # nothing of the launcher's output goes to the child
    sys.stderr.flush()
    pid = os.fork()
    if pid:
        return ForkedProcess(pid, argv)
    code = 1
    try:
        code = _run_child(argv[2], argv[3:], env, log_fd)
    except BaseException:             # noqa: B902 - whatever happens, never return
        import traceback
        traceback.print_exc()
    finally:
        try:
            sys.stdout.flush()
            sys.stderr.flush()
        finally:
            os._exit(code)


def _run_child(module: str, args: List[str], env: Dict[str, str], log_fd: int) -> int:
    """In the forked child: become ``python -m module args``; its exit code."""
    os.setsid()
    devnull = os.open(os.devnull, os.O_RDONLY)
    os.dup2(devnull, 0)
    os.dup2(log_fd, 1)
    os.dup2(log_fd, 2)
    os.close(devnull)
    # Python's own streams on them, as a fresh interpreter has (the launcher's may have
    # been replaced, e.g. under pytest)
    sys.stdin = sys.__stdin__ = open(0, closefd=False)
    sys.stdout = sys.__stdout__ = open(1, 'w', buffering=1, closefd=False)
    sys.stderr = sys.__stderr__ = open(2, 'w', buffering=1, errors='backslashreplace',
                                       closefd=False)
    signal.signal(signal.SIGINT, signal.default_int_handler)   # the launcher's are not ours
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    if _proctitle is not None:        # first: it moves the environment out of its way
        _proctitle.setproctitle(' '.join([sys.executable, '-m', module] + args))
    os.environ.clear()
    os.environ.update(env)
    atexit._clear()                   # the launcher's exit handlers are not the child's
    sys.argv = [module] + args
    # As python -m: the module runs as __main__ only (runpy warns if the launcher had
    # imported it, as it does formation_base.container; an import gets a copy of its own)
    sys.modules.pop(module, None)
    try:
        runpy.run_module(module, run_name='__main__', alter_sys=True)
        code = 0
    except SystemExit as exc:
        code = _exit_code(exc.code)
    atexit._run_exitfuncs()
    return code


def _exit_code(value) -> int:
    """As the interpreter turns ``sys.exit(value)`` into an exit status."""
    if value is None:
        return 0
    if isinstance(value, int):
        return value & 0xFF
    print(value, file=sys.stderr)
    return 1
