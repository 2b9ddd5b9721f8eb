"""The ``main()`` of every node: signals, executor, exit codes, written once.

``run_node(factory)`` builds the node, spins it until Ctrl-C, SIGTERM, external shutdown
or the node saying it is done, and returns the process exit code:

- 0: a clean stop (a signal, also one that arrives while the node is being built, or
  the node finished its job);
- 2: the node's configuration is invalid (ConfigError, or one of ``config_errors``),
  logged as one readable line;
- the node's ``exit_code`` attribute, if it sets one.

Optional hooks a node may define: ``finished`` (property; True ends the spin),
``on_stop(reason)`` (called once after spinning, e.g. to log a summary or drain queues
and close a file), ``run_in_foreground(stop_event)`` (a job that runs in the main thread
while the executor spins in a helper thread, e.g. the bag player), ``close()`` (release
resources; called before ``destroy_node``).
"""
from __future__ import annotations

import signal
import threading
from typing import Any, Callable, List, Optional, Tuple, Type

import rclpy
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.signals import SignalHandlerOptions

from formation_base.parameters import ConfigError

SPIN_PERIOD_S = 0.1   # how often the spin loop looks at the stop flag [s wall]


def make_executor(context=None):
    """The executor every node process uses (one place to change it)."""
    return SingleThreadedExecutor(context=context)


class _StopFlag:
    """SIGINT/SIGTERM set a flag (the spin loop notices within SPIN_PERIOD_S)."""

    def __init__(self):
        self.event = threading.Event()
        self.signal_name: Optional[str] = None
        self._previous = {}

    def install(self):
        for sig in (signal.SIGINT, signal.SIGTERM):
            self._previous[sig] = signal.signal(sig, self._handler)

    def _handler(self, signum, _frame):
        self.signal_name = signal.Signals(signum).name
        self.event.set()

    def restore(self):
        for sig, handler in self._previous.items():
            signal.signal(sig, handler)


def _spin(executor, node, stop: threading.Event) -> None:
    while not stop.is_set() and not getattr(node, 'finished', False) and rclpy.ok():
        executor.spin_once(timeout_sec=SPIN_PERIOD_S)


def _spin_in_background(executor, node, stop: threading.Event) -> None:
    def spin():
        try:
            _spin(executor, node, stop)
        except ExternalShutdownException:
            pass
        stop.set()

    spinner = threading.Thread(target=spin, daemon=True)
    spinner.start()
    try:
        node.run_in_foreground(stop)
    finally:
        stop.set()
        spinner.join(timeout=2.0)


def run_node(node_factory: Callable[[], Any], args: Optional[List[str]] = None,
             config_errors: Tuple[Type[BaseException], ...] = ()) -> int:
    """Run one node in this process until it is stopped; return the exit code."""
    rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    stop = _StopFlag()
    stop.install()
    logger = rclpy.logging.get_logger('main')
    node = None
    code = 0
    try:
        node = node_factory()
        logger = node.get_logger()
        executor = make_executor()
        executor.add_node(node)
        if hasattr(node, 'run_in_foreground'):
            _spin_in_background(executor, node, stop.event)
        else:
            _spin(executor, node, stop.event)
        if hasattr(node, 'on_stop'):
            node.on_stop(f'signal {stop.signal_name}' if stop.signal_name else 'done')
        code = int(getattr(node, 'exit_code', 0) or 0)
    except (ConfigError,) + tuple(config_errors) as exc:
        logger.error(f'invalid configuration: {exc}')
        code = 2
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        if node is not None:
            if hasattr(node, 'close'):
                node.close()
            node.destroy_node()
        rclpy.try_shutdown()
        stop.restore()
    return code
