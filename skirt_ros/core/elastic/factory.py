"""
Choose the compliance operator from the elastic.* configuration keys.

`make_compliance(grid, pin_to_skirt_top_m=..., **asdict(config.elastic))`: off ->
rigid; matrix_path -> imported matrix; else our FE model (cached); rank > 0
truncates to that many eigenpairs.
"""

from .fe_skirt import build_fe_compliance
from .matrix_io import load_compliance
from .operators import LowRankCompliance, RigidCompliance


def make_compliance(grid, enabled=False, youngs_modulus_pa=7.0e10, poisson_ratio=0.33,
                    wall_thickness_m=0.004, matrix_path='', rank=0, cache_dir='',
                    pin_to_skirt_top_m=0.0125, **fe_options):
    """Return the operator with deformation_m(nodal_force_n) that the config asks for."""
    if not enabled:
        return RigidCompliance()
    if matrix_path:
        dense = load_compliance(matrix_path, grid)
    else:
        dense = build_fe_compliance(grid, youngs_modulus_pa, poisson_ratio, wall_thickness_m,
                                    pin_to_skirt_top_m=pin_to_skirt_top_m,
                                    cache_dir=cache_dir or None, **fe_options)
    if int(rank) < 0:
        raise ValueError(f'elastic.rank = {rank}: must be >= 0 (0 = dense)')
    if int(rank) == 0:
        return dense
    return LowRankCompliance.from_dense(dense, rank=int(rank))
