"""The fast subset of benchmarks/sweep_designs.py: the issue 14 reproducers, coarse grid."""

import importlib.util
from pathlib import Path

SWEEP = Path(__file__).resolve().parents[2] / 'benchmarks' / 'sweep_designs.py'


def load_sweep():
    """Import benchmarks/sweep_designs.py (benchmarks/ is not a package)."""
    spec = importlib.util.spec_from_file_location('sweep_designs', SWEEP)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_quick_sweep_has_no_traceback_and_no_unphysical_result():
    """Every case of the quick subset ends periodic, each step checked independently."""
    report = load_sweep().sweep(quick=True, cycles=6)
    assert report['n_cases'] == 3
    assert report['counts'] == {'periodic': 3}, [
        (c['name'], c['outcome'], c.get('reason')) for c in report['cases']]
    for case in report['cases']:
        assert case['failed_steps'] == 0 and case['min_moft_m'] > 0 and case['fmep_pa'] > 0


def test_the_independent_check_catches_a_runaway_state():
    """The sweep's own check flags the runaway figures of issue 14 as not physical."""
    from skirt_ros.core.config import SimConfig
    from skirt_ros.core.results import StepResult
    import numpy as np
    sweep = load_sweep()
    cfg = SimConfig.from_flat({})
    ok = StepResult(moft_m=2e-6, film_thickness_m=np.full((2, 2), 2e-6),
                    hydrodynamic_pressure_pa=np.zeros((2, 2)),
                    elastic_deformation_m=np.zeros((2, 2)))
    profile = np.zeros(2)
    assert sweep.physical_problem(ok, cfg, profile) == ''
    ok.moft_m = -2.1e96
    assert 'film' in sweep.physical_problem(ok, cfg, profile)
    ok.moft_m, ok.eccentricity_bottom_m = 2e-6, 25e-6
    assert 'eccentricity' in sweep.physical_problem(ok, cfg, profile)
    ok.eccentricity_bottom_m, ok.power_loss_w = 0.0, float('nan')
    assert 'non-finite' in sweep.physical_problem(ok, cfg, profile)
