"""
The solver process on a CPU of its own (node parameter solver_cpu), the node on the others.

Beside the node and the engine the solver process costs more per step than alone, since
the three share the cores (docs/SOLVER.md, session 19): a bench PC keeps a real-time job
off the cores of the rest. Linux only (os.sched_setaffinity); -1 leaves it to the OS.
"""

import os

NO_CPU = -1


def check_solver_cpu(cpu, solver_process):
    """
    Return the node's CPUs besides solver_cpu (None for NO_CPU), or raise ValueError.

    The CPU must be one this process may use, and one must be left for the node.
    """
    if cpu == NO_CPU:
        return None
    if not solver_process:
        raise ValueError(f'solver_cpu = {cpu}: needs solver_process = true (without it '
                         'the solver runs in a thread of the node, on the same CPUs)')
    if not hasattr(os, 'sched_setaffinity'):
        raise ValueError(f'solver_cpu = {cpu}: pinning needs Linux (os.sched_setaffinity); '
                         'use -1')
    allowed = sorted(os.sched_getaffinity(0))
    if cpu not in allowed:
        raise ValueError(f'solver_cpu = {cpu}: must be -1 or one of the CPUs this node may '
                         f'use ({", ".join(map(str, allowed))})')
    others = [c for c in allowed if c != cpu]
    if not others:
        raise ValueError(f'solver_cpu = {cpu}: the node may use no other CPU, so it would '
                         'share it with the solver; use -1')
    return others


def pin_process(cpus):
    """Pin every thread of this process to cpus (a set of CPU numbers)."""
    # sched_setaffinity(0) sets the calling thread only; threads made later inherit it.
    # The threads already running (DDS, executor) are set one by one.
    for tid in os.listdir('/proc/self/task'):
        try:
            os.sched_setaffinity(int(tid), cpus)
        except (ProcessLookupError, FileNotFoundError):
            pass        # the thread ended meanwhile
