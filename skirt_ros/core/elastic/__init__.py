"""
Elastic skirt: compliance operators, our FE model of the skirt, external matrices.

`op.deformation_m(nodal_force_n)` gives the radial deformation h_e (m, positive
away from the liner) of every film node for nodal forces in N (positive
pushing the skirt inward), for any of the operators below.
"""

from .factory import make_compliance
from .fe_skirt import build_fe_compliance, fe_compliance_matrix, film_node_coordinates
from .matrix_io import load_compliance, MatrixImportError, save_csv, save_npz
from .operators import DenseCompliance, LowRankCompliance, RigidCompliance

__all__ = [
    'DenseCompliance',
    'LowRankCompliance',
    'MatrixImportError',
    'RigidCompliance',
    'build_fe_compliance',
    'fe_compliance_matrix',
    'film_node_coordinates',
    'load_compliance',
    'make_compliance',
    'save_csv',
    'save_npz',
]
