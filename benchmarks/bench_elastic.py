"""
Cost of the elastic skirt: building C, and one h_e = C F dense vs low-rank.

Prints JSON with the numbers and the command line that produced them. The
grid, geometry and material come from config/skirt.yaml (default 30 x 40 nodes).
Usage: python benchmarks/bench_elastic.py [--rel-error 1e-3] [--repeats 200]
"""

import argparse
import json
from pathlib import Path
import platform
import shlex
import sys
import tempfile
import time

import numpy as np
from skirt_ros.core.elastic import build_fe_compliance, LowRankCompliance
from skirt_ros.core.geometry import SkirtGrid
from skirt_ros.io.config_file import load_params
from threadpoolctl import threadpool_limits

REPO = Path(__file__).resolve().parents[1]


def median_call_s(fn, arg, repeats):
    """Return the median wall time of fn(arg) over repeats calls."""
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        fn(arg)
        times.append(time.perf_counter() - start)
    return float(np.median(times))


def film_like_force_n(grid):
    """Return nodal forces of a pressure bump on the thrust land (a typical film load)."""
    y = grid.axial_position_m[:, None] / grid.skirt_length_m
    th = grid.theta_rad[None, :] / grid.skirt_angle_rad
    p_pa = 5e6 * np.exp(-((y - 0.7) / 0.2) ** 2 - (th / 0.5) ** 2)
    return p_pa * grid.node_area_m2


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[1])
    parser.add_argument('--config', default=str(REPO / 'config' / 'skirt.yaml'))
    parser.add_argument('--rel-error', type=float, nargs='+', default=[1e-2, 1e-3])
    parser.add_argument('--repeats', type=int, default=200)
    args = parser.parse_args()
    p = load_params(args.config)
    grid = SkirtGrid(p['grid.n_axial'], p['grid.n_circumferential'], p['piston.skirt_length_m'],
                     p['piston.skirt_angle_deg'],
                     0.5 * p['engine.bore_m'] - p['piston.radial_clearance_m'])
    material = {'youngs_modulus_pa': p['elastic.youngs_modulus_pa'],
                'poisson_ratio': p['elastic.poisson_ratio'],
                'wall_thickness_m': p['elastic.wall_thickness_m'],
                'pin_to_skirt_top_m': p['piston.pin_to_skirt_top_m']}
    with threadpool_limits(limits=1), tempfile.TemporaryDirectory() as cache_dir:
        start, cpu = time.perf_counter(), time.process_time()
        dense = build_fe_compliance(grid, cache_dir=cache_dir, **material)
        build_s, build_cpu_s = time.perf_counter() - start, time.process_time() - cpu
        start = time.perf_counter()
        build_fe_compliance(grid, cache_dir=cache_dir, **material)
        cache_hit_s = time.perf_counter() - start
        force = film_like_force_n(grid)
        h_dense = dense.deformation_m(force)
        dense_s = median_call_s(dense.deformation_m, force, args.repeats)
        low_rank = []
        for rel_error in args.rel_error:
            start = time.perf_counter()
            low = LowRankCompliance.from_dense(dense, rel_error=rel_error)
            truncate_s = time.perf_counter() - start
            h_low = low.deformation_m(force)
            low_rank.append({
                'rel_error_bound': rel_error,
                'rank': low.rank,
                'rel_error_2norm': float(f'{low.relative_error:.3e}'),
                'rel_error_on_film_load': float(
                    f'{np.linalg.norm(h_low - h_dense) / np.linalg.norm(h_dense):.3e}'),
                'truncation_s': round(truncate_s, 3),
                'deformation_us': round(
                    1e6 * median_call_s(low.deformation_m, force, args.repeats), 1),
            })
    eig = np.linalg.eigvalsh(dense.matrix)
    print(json.dumps({
        'command': 'python ' + ' '.join(shlex.quote(a) for a in sys.argv),
        'machine': f'{platform.machine()} {platform.python_version()} numpy {np.__version__}',
        'blas_threads': 1,
        'grid_nodes': [grid.n_axial, grid.theta_rad.size],
        'n_nodes': int(grid.theta_rad.size * grid.n_axial),
        'build_compliance_s': round(build_s, 2),
        'build_compliance_cpu_s': round(build_cpu_s, 2),
        'cache_hit_s': round(cache_hit_s, 3),
        'deformation_dense_us': round(1e6 * dense_s, 1),
        'low_rank': low_rank,
        'max_deformation_film_load_um': round(1e6 * float(h_dense.max()), 2),
        'compliance_diagonal_m_per_n': [float(f'{np.diag(dense.matrix).min():.3e}'),
                                        float(f'{np.diag(dense.matrix).max():.3e}')],
        'condition_number': float(f'{eig[-1] / eig[0]:.3e}'),
    }, indent=1))


if __name__ == '__main__':
    main()
