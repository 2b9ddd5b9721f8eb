"""The ``main()`` of every node: signals, executor, exit codes, written once.

``run_node(factory)`` builds the node, spins it until Ctrl-C, SIGTERM, external shutdown
or the node saying it is done, and returns the process exit code; ``run_nodes(factories)``
does the same for several nodes hosted in one process with one executor (a container, as
ROS 2's component containers host components: formation_base.container). Exit codes:

- 0: a clean stop (a signal, also one that arrives while the node is being built, or
  the node finished its job);
- 2: a node's configuration is invalid (ConfigError, or one of ``config_errors``),
  logged as one readable line;
- else the first non-zero ``exit_code`` attribute a node sets.

Optional hooks a node may define: ``finished`` (property; True ends the spin),
``on_stop(reason)`` (called once after spinning, e.g. to log a summary or drain queues
and close a file), ``run_in_foreground(stop_event)`` (a job that runs in the main thread
while the executor spins in a helper thread, e.g. the bag player; one node per process
only), ``close()`` (release resources; called before ``destroy_node``),
``exit_limit_s`` (a node whose work is done when its spin ends, such as the plant: the
wall time [s] its whole way out, on_stop and close included, may take before the
teardown watchdog below cuts it; without it only the ROS teardown is bounded).

The executor is ``rclpy.experimental.EventsExecutor`` where this rclpy has it: it reacts
to each event instead of rebuilding a wait set of every entity (subscriptions, timers,
each node's parameter services) at every wake-up, ~5x less overhead per message in one
process (docs/design.md, Performance). ``FORMATION_EXECUTOR=single`` selects the
``SingleThreadedExecutor`` instead (for comparison; results are the same). The bag
player keeps the ``SingleThreadedExecutor`` (``run_node(..., executor='single')``): it
publishes from a second thread. So does the recorder in real time, where its raw
callbacks take the message info (the publisher's source timestamp), which the
EventsExecutor of these wheels does not pass (the call fails with a SystemError); under
sim time it needs none and runs on the default. ``executor`` may be a function of the
nodes (built before the executor) that returns the kind.
"""
from __future__ import annotations

import faulthandler
import os
import signal
import sys
import threading
from typing import Any, Callable, List, Optional, Sequence, Tuple, Type

import rclpy
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.signals import SignalHandlerOptions

from formation_base import in_process as in_process_bus
from formation_base.parameters import ConfigError

SPIN_PERIOD_S = 0.1   # how often the spin loop looks at the stop flag [s wall]
TEARDOWN_LIMIT_S = 3.0   # [s wall] after the spin, for the nodes to close (see _tear_down)
EXECUTOR_ENV = 'FORMATION_EXECUTOR'
EXECUTORS = ('events', 'single')
IN_PROCESS_ENV = 'FORMATION_IN_PROCESS'


def executor_kind(kind: Optional[str] = None) -> str:
    """'events' (the default, where available) or 'single': ``kind`` if given, else
    FORMATION_EXECUTOR."""
    kind = kind or os.environ.get(EXECUTOR_ENV, 'events') or 'events'
    if kind not in EXECUTORS:
        raise ConfigError(EXECUTOR_ENV, f'must be one of {EXECUTORS}, got {kind!r}')
    if kind == 'events':
        try:
            from rclpy.experimental import EventsExecutor  # noqa: F401
        except ImportError:       # an rclpy without it: the classic executor
            return 'single'
    return kind


def make_executor(context=None, kind: Optional[str] = None):
    """The executor every node process uses (one place to change it)."""
    if executor_kind(kind) == 'events':
        from rclpy.experimental import EventsExecutor
        return EventsExecutor(context=context)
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


def _any_finished(nodes) -> bool:
    return any(getattr(node, 'finished', False) for node in nodes)


def _spin(executor, nodes, stop: threading.Event) -> None:
    while not stop.is_set() and not _any_finished(nodes) and rclpy.ok():
        executor.spin_once(timeout_sec=SPIN_PERIOD_S)


def _spin_in_background(executor, node, stop: threading.Event) -> None:
    def spin():
        try:
            _spin(executor, [node], stop)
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
             config_errors: Tuple[Type[BaseException], ...] = (),
             executor: Optional[str] = None) -> int:
    """Run one node in this process until it is stopped; return the exit code."""
    return run_nodes([node_factory], args, config_errors, executor)


def run_nodes(node_factories: Sequence[Callable[[], Any]], args: Optional[List[str]] = None,
              config_errors: Tuple[Type[BaseException], ...] = (),
              executor: Optional[str] = None, in_process: bool = False) -> int:
    """Run nodes in this process with one executor until stopped; the exit code.

    The spin ends on a signal, an external shutdown, or when a node that can finish
    (the plant: its duration is reached) says it is done; then every node stops.
    ``in_process``: the nodes deliver to each other without DDS (formation_base.in_process;
    ``FORMATION_IN_PROCESS=off`` turns it off, for comparison)."""
    rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    if in_process and os.environ.get(IN_PROCESS_ENV, 'on').strip().lower() != 'off':
        in_process_bus.enable()
    stop = _StopFlag()
    stop.install()
    logger = rclpy.logging.get_logger('main')
    nodes: List[Any] = []
    kind = executor          # the executor's kind ('events', 'single' or None: the default,
    executor = None          # or a function of the nodes that says which)
    code = 0
    try:
        for factory in node_factories:
            logger = rclpy.logging.get_logger(getattr(factory, 'label', 'main'))
            node = factory()
            nodes.append(node)
            logger = node.get_logger()
        if in_process_bus.current() is not None and not any(
                getattr(n, 'starts_direct_delivery', False) for n in nodes):
            in_process_bus.start_on_clock()     # no plant here to say when the run begins
        executor = make_executor(kind=kind(nodes) if callable(kind) else kind)
        for node in nodes:
            executor.add_node(node)
        foreground = [n for n in nodes if hasattr(n, 'run_in_foreground')]
        if foreground:
            if len(nodes) > 1:
                raise ValueError('a node with run_in_foreground must have its own process')
            _spin_in_background(executor, foreground[0], stop.event)
        else:
            _spin(executor, nodes, stop.event)
        reason = f'signal {stop.signal_name}' if stop.signal_name else 'done'
        if in_process_bus.current() is not None:
            in_process_bus.flush()
            logger.info(in_process_bus.current().summary())
        _guard_the_way_out(nodes)
        for node in nodes:
            if hasattr(node, 'on_stop'):
                node.on_stop(reason)
        code = next((int(c) for c in (getattr(n, 'exit_code', 0) or 0 for n in nodes) if c),
                    0)
    except (ConfigError,) + tuple(config_errors) as exc:
        logger.error(f'invalid configuration: {exc}')
        code = 2
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        _tear_down(executor, nodes, code)
        stop.restore()
        in_process_bus.disable()
    return code


def _guard_the_way_out(nodes) -> None:
    """Arm the teardown watchdog for on_stop and close too, if every node bounds its way
    out (``exit_limit_s``); _tear_down re-arms it with its own limit."""
    limits = [getattr(node, 'exit_limit_s', None) for node in nodes]
    guard = _fault_stream()
    if guard is not None and limits and all(limit is not None for limit in limits):
        faulthandler.dump_traceback_later(max(limits), exit=True, file=guard)


def _tear_down(executor, nodes, code: int) -> None:
    """Close the nodes and leave ROS, within TEARDOWN_LIMIT_S.

    The nodes leave the executor before it shuts down and before their entities are
    destroyed: destroying a subscription the EventsExecutor still holds can wait for
    ever. Even so, under load FastDDS sometimes never returns from deleting a reader or
    writer (seen at the end of 10-robot runs, 1 or 2 processes in 31, waiting in
    ResourceEvent::unregister_timer with the GIL held, so no Python thread can act).
    faulthandler's watchdog is a C thread: past the limit it writes every thread's stack
    to stderr (the log) under a line ``Timeout (0:00:03)!`` and exits with code 1. The
    node's work is done by then (on_stop and close ran first: a bag's last bytes are
    written), and no supervisor needs SIGKILL; the launcher reports such an exit as a
    cut-short teardown (sim_bridge.run.supervision.teardown_was_cut), not as a failure
    of the run."""
    for node in reversed(nodes):      # the nodes' own work first (a bag's last bytes)
        if hasattr(node, 'close'):
            node.close()
    sys.stdout.flush()
    sys.stderr.flush()
    guard = _fault_stream()
    if guard is not None:
        faulthandler.dump_traceback_later(TEARDOWN_LIMIT_S, exit=True, file=guard)
    try:
        if executor is not None:
            for node in nodes:
                executor.remove_node(node)
            executor.shutdown()
        for node in reversed(nodes):
            node.destroy_node()
        rclpy.try_shutdown()
    finally:
        if guard is not None:
            faulthandler.cancel_dump_traceback_later()


def _fault_stream():
    """Where the teardown watchdog writes: stderr, or the process's original stderr when
    stderr is replaced by something without a file descriptor (a test capturing output
    in the same process); None if there is none (no watchdog then)."""
    for stream in (sys.stderr, sys.__stderr__):
        try:
            stream.fileno()
            return stream
        except (AttributeError, OSError, ValueError):
            continue
    return None

