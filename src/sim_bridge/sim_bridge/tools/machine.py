"""What a benchmark ran on: the processor and how much of the CPU time the host took.

Why: the same bench on the same kind of 2-core machine has run 2 robots' physics alone
at 11× in one hour and 31× in another. A rate means something only next to the
processor it ran on and the share of time the hypervisor gave to others (*steal*, from
/proc/stat): every bench names the processor, and the system bench the steal over its
run (Linux; elsewhere they read as unknown).
"""
from __future__ import annotations

import os
import platform
from pathlib import Path
from typing import Optional, Sequence

CPUINFO = Path('/proc/cpuinfo')
PROC_STAT = Path('/proc/stat')


def cpu_model(cpuinfo_text: Optional[str] = None) -> str:
    """The processor's model name and clock (the first CPU's), e.g. 'AMD EPYC, 2596 MHz'."""
    if cpuinfo_text is None:
        try:
            cpuinfo_text = CPUINFO.read_text()
        except OSError:
            return platform.processor() or 'unknown processor'
    fields = {}
    for line in cpuinfo_text.splitlines():
        if not line.strip():
            break                      # the first CPU's block ends here
        key, _, value = line.partition(':')
        fields.setdefault(key.strip(), value.strip())
    model = fields.get('model name') or platform.processor() or 'unknown processor'
    try:
        return f'{model}, {float(fields["cpu MHz"]):.0f} MHz'
    except (KeyError, ValueError):
        return model


def cpu_times(stat_text: Optional[str] = None) -> Optional[Sequence[int]]:
    """The machine's aggregate CPU times [jiffies] from /proc/stat's first line (user,
    nice, system, idle, iowait, irq, softirq, steal, ...), None where there is none."""
    if stat_text is None:
        try:
            stat_text = PROC_STAT.read_text()
        except OSError:
            return None
    first = stat_text.splitlines()[0].split() if stat_text.strip() else []
    if len(first) < 9 or first[0] != 'cpu':
        return None
    try:
        return [int(v) for v in first[1:]]
    except ValueError:
        return None


def steal_share(start: Optional[Sequence[int]], end: Optional[Sequence[int]]) -> Optional[float]:
    """The share of CPU time between two ``cpu_times`` readings that the hypervisor gave
    to other machines (steal; guest time, counted within user, is left out of the
    total), None if either reading is missing or no time passed."""
    if start is None or end is None:
        return None
    deltas = [b - a for a, b in zip(start[:8], end[:8])]
    total = sum(deltas)
    return deltas[7] / total if total > 0 else None


def describe(load_start=None) -> str:
    """One sentence of the machine: host, OS, Python, processor, CPUs (and the load
    average given)."""
    text = (f'{platform.node()}, {platform.platform()}, Python {platform.python_version()}, '
            f'{cpu_model()}, {os.cpu_count()} CPUs')
    if load_start is not None:
        text += f', load average {load_start[0]:.2f} {load_start[1]:.2f} {load_start[2]:.2f}'
    return text


def steal_text(share: Optional[float]) -> str:
    """How much the host took, for a bench header."""
    if share is None:
        return 'CPU time stolen by the host: unknown (no /proc/stat)'
    return f'CPU time stolen by the host {100.0 * share:.1f} % (/proc/stat steal)'
