"""container: several nodes in one process, one executor, as a ROS 2 component container.

    python -m formation_base.container [--in-process] [--zeroed-allocations]
                                       --node NS MODULE:CLASS
                                       [--node NS MODULE:CLASS ...] [--ros-args ...]

Each ``--node`` builds ``CLASS(namespace=NS)`` from ``MODULE`` (e.g. ``--node /r2
cm_dynamics.inner_loop_node:InnerLoopNode``); the ``--ros-args`` apply to every node as
they would to a process of its own: params files (node-specific entries by full name,
``/**`` for all), ``-p`` (all nodes), logging. The nodes are the same classes as in one
process each, with their parameter services and topics; only the hosting differs, so
results in lockstep are the same (docs/design.md, Hosting). ``--in-process`` delivers
messages between the hosted nodes without DDS while no other process subscribes to them
(formation_base.in_process). ``--zeroed-allocations`` (the launcher passes it to a
container that hosts the recorder with the bus) runs the process with the glibc tunables
``glibc.malloc.perturb=255:glibc.malloc.tcache_count=0`` (it starts itself again with
them added to ``GLIBC_TUNABLES``): every allocation is then zeroed (the
thread cache would bypass that, so it is off), and so is the CDR alignment padding that
rclpy's ``serialize_message`` leaves uninitialised when the bus hands a raw
subscription (the recorder's) its bytes: the bytes a hosted recorder writes are the
same in every run. No cost was measurable on the quick scenario; other C libraries
ignore the variable (the fields are still identical, the padding is not).
Exit codes as formation_base.node_main.run_nodes; 2 also for a bad ``--node``.
"""
from __future__ import annotations

import argparse
import importlib
import os
import sys
from typing import Callable, List, Optional, Tuple

IN_PROCESS_FLAG = '--in-process'
ZEROED_FLAG = '--zeroed-allocations'
ZEROED_ALLOCATIONS_ENV = 'GLIBC_TUNABLES'
ZEROED_ALLOCATIONS = 'glibc.malloc.perturb=255:glibc.malloc.tcache_count=0'


def node_factory(namespace: str, target: str) -> Callable[[], object]:
    """A factory for ``MODULE:CLASS`` in ``namespace``; ValueError saying what is wrong."""
    module_name, _, class_name = target.partition(':')
    if not module_name or not class_name:
        raise ValueError(f'--node {namespace} {target}: expected MODULE:CLASS')
    if not namespace.startswith('/'):
        raise ValueError(f'--node {namespace} {target}: the namespace must start with /')
    try:
        cls = getattr(importlib.import_module(module_name), class_name)
    except (ImportError, AttributeError) as exc:
        raise ValueError(f'--node {namespace} {target}: {exc}') from None

    def build():
        return cls(namespace=namespace)
    build.label = f'{namespace.rstrip("/")}/{class_name}'
    return build


def parse_args(argv: List[str]) -> Tuple[List[Tuple[str, str]], bool]:
    """The (namespace, MODULE:CLASS) of each node, and whether --in-process is on."""
    parser = argparse.ArgumentParser(prog='container', description=__doc__.split('\n')[0])
    parser.add_argument('--node', nargs=2, action='append', required=True,
                        metavar=('NAMESPACE', 'MODULE:CLASS'), help='a node to host')
    parser.add_argument(IN_PROCESS_FLAG, action='store_true',
                        help='deliver between the hosted nodes without DDS while nobody '
                        'outside listens (formation_base.in_process)')
    parser.add_argument(ZEROED_FLAG, action='store_true',
                        help='run with glibc tunables that zero every allocation, so that '
                        'a hosted recorder writes the same bytes in every run')
    args = parser.parse_args(argv)
    return [tuple(n) for n in args.node], args.in_process


def main(argv: Optional[List[str]] = None) -> int:
    from rclpy.utilities import remove_ros_args        # here: after a restart, not before

    from formation_base.node_main import run_nodes
    argv = list(sys.argv if argv is None else argv)
    try:
        nodes, in_process = parse_args(remove_ros_args(argv)[1:])
        factories = [node_factory(ns, target) for ns, target in nodes]
    except ValueError as exc:
        print(f'container: {exc}', file=sys.stderr)
        return 2
    return run_nodes(factories, argv, in_process=in_process)


def restart_with_zeroed_allocations(argv: List[str]) -> None:
    """With --zeroed-allocations and without the tunables: execute this container again
    with them (same PID, same arguments); otherwise return."""
    own = argv[:argv.index('--ros-args')] if '--ros-args' in argv else argv
    tunables = os.environ.get(ZEROED_ALLOCATIONS_ENV, '')
    if ZEROED_FLAG in own and ZEROED_ALLOCATIONS not in tunables:
        os.execve(sys.executable, [sys.executable, '-m', 'formation_base.container'] + argv[1:],
                  {**os.environ, ZEROED_ALLOCATIONS_ENV: ':'.join(
                      t for t in (tunables, ZEROED_ALLOCATIONS) if t)})


if __name__ == '__main__':
    restart_with_zeroed_allocations(sys.argv)
    sys.exit(main())
