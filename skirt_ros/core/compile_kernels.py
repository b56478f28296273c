"""
Compile the numba kernels once and leave them in numba's on-disk cache.

The first call of a kernel compiles it (about two minutes for the coupled
Newton on this machine); `make setup` runs this module so that no node, test
or demo pays for it, and two processes never compile the same kernel at once.
Usage: python -m skirt_ros.core.compile_kernels
"""

import time

from skirt_ros.core.config import SimConfig
from skirt_ros.core.simulation import Simulation


def load_kernels():
    """
    Run two coarse steps, so every kernel is compiled or loaded from the cache.

    Both contact models pass the same argument types (a model code and arrays),
    so one run compiles the kernels for both. Returns the seconds it took:
    about 1 s from the cache, minutes without it.
    """
    t0 = time.perf_counter()
    sim = Simulation(SimConfig.from_flat({'grid.n_axial': 6, 'grid.n_circumferential': 4}))
    sim.step(0.0, 1e5, 1000.0)
    sim.step(5.0, 1e5, 1000.0)
    return time.perf_counter() - t0


def main():
    """Compile (or load) the kernels and say how long it took."""
    print(f'skirt_ros: numba kernels ready in {load_kernels():.1f} s')
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
