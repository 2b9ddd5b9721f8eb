"""The Linux CPU scheduling policy of a launch's processes (``--sched``).

A lockstep run is a throughput job: the plant steps, then every robot's chain passes one
message after another to the next process, and nothing waits on a person. Under Linux'
default policy (``SCHED_OTHER``) a process woken by a message may preempt the one that
sent it: the plant loses its core in the middle of publishing the states, a node in the
middle of its answer, and each comes back to cold caches. ``SCHED_BATCH`` (sched(7):
"for batch style execution ... without interactivity causing extra preemptions between
the workload's tasks") lets the running process finish its turn; the woken one takes a
free core or the next turn. It needs no privileges and changes nothing a run computes:
lockstep results are the same to the last bit (docs/design.md, Scheduling policy).

Real time keeps the policy the launch was started with (the usual one unless someone
chose otherwise): there a state must be answered within its period, and a woken node
should run at once. A lockstep launch started under another policy than the usual one
(``chrt -f``, say) keeps it too; ``--sched`` sets one either way.

The policy is set on the launcher's own thread before it starts anything; the threads it
starts and the processes it forks inherit it.
"""
import os
from typing import Optional

POLICIES = ('batch', 'normal')   # what --sched accepts


def check_policy(policy: str) -> str:
    """``policy`` if --sched accepts it, else ValueError naming the choices."""
    if policy not in POLICIES:
        raise ValueError(f'scheduling policy {policy!r}: expected one of {", ".join(POLICIES)}')
    return policy


def launch_policy(requested: Optional[str], realtime: bool) -> Optional[str]:
    """The policy a launch sets: the one asked for; else batch in lockstep, if the
    launcher runs under the usual policy (one started under another, ``chrt -f`` say,
    was started so on purpose and keeps it); else None (real time: as started)."""
    if requested is not None:
        return check_policy(requested)
    if not realtime and current_policy() == 'normal':
        return 'batch'
    return None


def apply_policy(policy: str) -> Optional[str]:
    """Set the calling thread's policy (inherited by what it starts afterwards).

    Returns None, or why the policy could not be set (not Linux, refused): the run then
    goes on under the policy it had, which changes its speed, not its results.
    """
    check_policy(policy)
    if not hasattr(os, 'sched_setscheduler'):
        return f'--sched {policy}: this system has no Linux scheduling policies; left as it is'
    number = os.SCHED_BATCH if policy == 'batch' else os.SCHED_OTHER
    try:
        os.sched_setscheduler(0, number, os.sched_param(0))
    except OSError as exc:
        return f'--sched {policy}: the system refused it ({exc.strerror}); left as it is'
    return None


def current_policy(pid: int = 0) -> str:
    """The policy of process ``pid`` (0: this thread): batch, normal, fifo, rr, idle, or
    unknown (not Linux, or unreadable)."""
    names = {getattr(os, f'SCHED_{k}', None): v for k, v in (
        ('BATCH', 'batch'), ('OTHER', 'normal'), ('FIFO', 'fifo'), ('RR', 'rr'),
        ('IDLE', 'idle'))}
    try:
        return names.get(os.sched_getscheduler(pid), 'unknown')
    except (AttributeError, OSError):
        return 'unknown'
