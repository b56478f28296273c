"""solver_cpu: a CPU this node may use, with one left for the node; pinning a whole process."""

import os
import threading

import pytest

from skirt_ros.cpu_affinity import check_solver_cpu, NO_CPU, pin_process


def test_no_cpu_leaves_the_node_alone():
    assert check_solver_cpu(NO_CPU, solver_process=True) is None


def test_a_cpu_gives_the_node_the_others():
    allowed = sorted(os.sched_getaffinity(0))
    if len(allowed) < 2:
        pytest.skip('needs two CPUs')
    assert check_solver_cpu(allowed[-1], solver_process=True) == allowed[:-1]


@pytest.mark.parametrize('cpu', [4095, None])
def test_a_cpu_the_node_may_not_use_is_refused_with_the_ones_it_may(cpu):
    allowed = sorted(os.sched_getaffinity(0))
    cpu = max(allowed) + 1 if cpu is None else cpu
    with pytest.raises(ValueError, match=r'solver_cpu = \d+: must be -1 or one of the CPUs '
                                         r'this node may use \(' + ', '.join(map(str, allowed))):
        check_solver_cpu(cpu, solver_process=True)


def test_a_cpu_needs_the_solver_process():
    with pytest.raises(ValueError, match='needs solver_process = true'):
        check_solver_cpu(min(os.sched_getaffinity(0)), solver_process=False)


def test_pin_process_moves_threads_already_running():
    # In a child process, so this test's own process keeps its CPUs.
    allowed = sorted(os.sched_getaffinity(0))
    read, write = os.pipe()
    pid = os.fork()
    if pid == 0:    # child: a thread started before the pin must end up on the CPU too
        ok = False
        try:
            seen = []
            started, pinned = threading.Event(), threading.Event()

            def worker():
                started.set()
                pinned.wait(5.0)
                seen.append(os.sched_getaffinity(0))

            thread = threading.Thread(target=worker)
            thread.start()
            started.wait(5.0)
            pin_process({allowed[0]})
            pinned.set()
            thread.join(5.0)
            ok = seen == [{allowed[0]}] and os.sched_getaffinity(0) == {allowed[0]}
        finally:
            os.write(write, b'1' if ok else b'0')
            os._exit(0)
    os.close(write)
    answer = os.read(read, 1)
    os.waitpid(pid, 0)
    assert answer == b'1'
