"""
Compile the numba kernels once and leave them in numba's on-disk cache.

The first call of a kernel compiles it (about two minutes for the coupled
Newton on this machine); `make setup` and a colcon build (setup.py's install
command) run this module so that no node, test or demo pays for it, and two
processes never compile the same kernel at once.
Usage: python -m skirt_ros.core.compile_kernels [--require-under DIR]
"""

import argparse
import os
import sys
import time

from skirt_ros.core.config import SimConfig
from skirt_ros.core.simulation import Simulation

KERNEL_MODULES = ('contact', 'dynamics', 'flow_factors', 'kinematics', 'land_kernel',
                  'newton_kernel', 'rheology', 'step_kernels', 'stepper_state', 'substep_kernel')


def load_kernels():
    """
    Run two coarse steps, so every kernel is compiled or loaded from the cache.

    Both contact models pass the same argument types (a model code and arrays),
    so one run compiles the kernels for both. Returns the seconds it took:
    about 1 s from the cache, minutes without it.
    """
    from skirt_ros.core.rheology import roelands_factor
    from skirt_ros.core.stepper_state import copy_state, state_views_kernel
    t0 = time.perf_counter()
    sim = Simulation(SimConfig.from_flat({'grid.n_axial': 6, 'grid.n_circumferential': 4}))
    sim.step(0.0, 1e5, 1000.0)
    sim.step(5.0, 1e5, 1000.0)
    roelands_factor(0.01, 1e6, 1e-8)   # called from Python only, not by the steps above
    # Called from Python only after a failed step (Simulation), and by tests.
    copy_state(sim._state, sim._saved)
    state_views_kernel(*sim._state.buffers, *sim._state.content_m.shape,
                       sim._state.cavitated.shape[0],
                       sim._state.amplitudes_m.shape[0])
    return time.perf_counter() - t0


def kernels_cached():
    """
    Return whether numba's on-disk cache holds every cached kernel of the core.

    True: loading takes about a second; False: at least one kernel compiles
    (minutes); None: numba's cache could not be inspected (its layout is private).
    A stale entry (the source changed since) counts as missing, as numba treats it.
    """
    import importlib

    try:
        from numba.core.registry import CPUDispatcher
        for name in KERNEL_MODULES:
            module = importlib.import_module(f'skirt_ros.core.{name}')
            for obj in vars(module).values():
                cache = getattr(obj, '_cache', None) if isinstance(obj, CPUDispatcher) else None
                if cache is not None and hasattr(cache, '_cache_file') and \
                        not cache._cache_file._load_index():
                    return False
    except Exception:  # noqa: B902 numba's private cache API may change under us
        return None
    return True


def main(argv=None):
    """Compile (or load) the kernels and say how long it took."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[1])
    parser.add_argument('--require-under', metavar='DIR',
                        help='fail unless the skirt_ros imported is the one under DIR '
                             '(so an install compiles its own copy)')
    args = parser.parse_args(argv)
    if args.require_under:
        here = os.path.realpath(__file__)
        if not here.startswith(os.path.realpath(args.require_under) + os.sep):
            print(f'skirt_ros: compile_kernels imported {here}, not the copy under '
                  f'{args.require_under}', file=sys.stderr)
            return 1
    print(f'skirt_ros: numba kernels ready in {load_kernels():.1f} s')
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
