"""`skirt demo` end to end: both processes, every cycle whole, every input in the log."""

import os
import subprocess
import sys

from rosbags.highlevel import AnyReader

SMALL = ('--set', 'grid.n_axial=12', '--set', 'grid.n_circumferential=8')


def test_demo_at_real_time_solves_every_cycle_whole_and_logs_every_input(tmp_path):
    out = tmp_path / 'demo'
    cmd = [sys.executable, '-m', 'skirt_ros.cli.main', 'demo', '--cycles', '2',
           '--rate-factor', '1', '--no-rerun', '--out', str(out), *SMALL]
    for run in range(2):    # the second run keeps the first run's log as demo.1.mcap
        proc = subprocess.run(cmd, capture_output=True, text=True, timeout=300,
                              env=os.environ.copy(), stdin=subprocess.DEVNULL)
        assert proc.returncode == 0, proc.stdout + proc.stderr
        assert 'Traceback' not in proc.stderr
        rows = [line.split() for line in proc.stdout.splitlines()
                if line.split()[:1] in (['0'], ['1'])]
        assert [(r[0], r[1]) for r in rows] == [('0', '144'), ('1', '144')]
        assert 'partial' not in proc.stdout
        assert ('log: 1441 of 1441 crank-angle and 1441 of 1441 pressure samples'
                in proc.stdout)
    assert sorted(p.name for p in out.iterdir()) == ['demo.1.mcap', 'demo.mcap']
    for path in out.iterdir():       # counted again, by an independent reader
        with AnyReader([path]) as reader:
            counts = {c.topic: c.msgcount for c in reader.connections}
        assert counts['/engine/crank_angle'] == counts['/engine/cylinder_pressure'] == 1441
        assert counts['/skirt/cycle'] == 2 and counts['/skirt/state'] == 289
