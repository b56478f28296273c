"""The elastic skirt inside the step: rigid limit, lower peak pressure, modal balance."""

from collections import namedtuple

import numpy as np
import pytest

from skirt_ros.core import guards, land_kernel, newton_kernel
from skirt_ros.core.config import SimConfig
from skirt_ros.core.elastic import build_fe_compliance, DenseCompliance
from skirt_ros.core.pressure_model import CylinderPressureModel
from skirt_ros.core.simulation import Simulation
from skirt_ros.core.step_kernels import load_derivatives

FLAT = {'grid.n_axial': 12, 'grid.n_circumferential': 8, 'solver.substeps': 1,
        'solver.firing_window_deg': []}
# What newton_kernel._load_jacobian reads of a sub-step's Case.
ModalCase = namedtuple('ModalCase', ['load_weights'])


@pytest.fixture(scope='module')
def fe_compliance(tmp_path_factory):
    """Compute the FE compliance of the default skirt on the coarse test grid once."""
    cfg = SimConfig.from_flat(FLAT)
    grid = Simulation(cfg).grid
    el = cfg.elastic
    return build_fe_compliance(grid, el.youngs_modulus_pa, el.poisson_ratio,
                               el.wall_thickness_m,
                               pin_to_skirt_top_m=cfg.piston.pin_to_skirt_top_m,
                               cache_dir=str(tmp_path_factory.mktemp('compliance')))


def run_through_firing(compliance, **extra):
    """Step 250 to 450 deg (through firing TDC); return the step results."""
    cfg = SimConfig.from_flat({**FLAT, **extra})
    sim = Simulation(cfg, compliance=compliance)
    pressure = CylinderPressureModel(cfg.engine, cfg.pressure_model)
    return [sim.step(phi, float(pressure.pressure_pa(phi)), 1000.0)
            for phi in np.arange(250.0, 455.0, 5.0)]


@pytest.fixture(scope='module')
def rigid_steps():
    """Run the rigid skirt once for the comparisons."""
    return run_through_firing(None)


def test_stiff_skirt_reproduces_the_rigid_solver(fe_compliance):
    """E -> infinity (compliance x 1e-6): eccentricities and pressures of the rigid skirt."""
    tight = {'solver.eccentricity_tolerance': 1e-5}   # 0.2 nm: compare the physics only
    stiff = DenseCompliance(fe_compliance.matrix * 1e-6)
    for r, s in zip(run_through_firing(None, **tight), run_through_firing(stiff, **tight)):
        assert s.converged
        assert np.max(np.abs(s.elastic_deformation_m)) < 1e-3 * 20.5e-6
        assert s.eccentricity_top_m == pytest.approx(r.eccentricity_top_m, abs=5e-9)
        assert s.eccentricity_bottom_m == pytest.approx(r.eccentricity_bottom_m, abs=5e-9)
        assert s.max_hydrodynamic_pressure_pa == pytest.approx(
            r.max_hydrodynamic_pressure_pa, rel=2e-2, abs=1e3)


def test_elastic_skirt_lowers_the_peak_pressure(fe_compliance, rigid_steps):
    """The default aluminium skirt gives way: its peak film pressure is below the rigid one."""
    elastic = run_through_firing(fe_compliance)
    peak_rigid = max(r.max_hydrodynamic_pressure_pa for r in rigid_steps)
    peak_elastic = max(r.max_hydrodynamic_pressure_pa for r in elastic)
    assert peak_elastic < 0.9 * peak_rigid
    assert max(np.max(r.elastic_deformation_m) for r in elastic) > 1e-6


def test_deformation_is_the_compliance_of_the_final_pressures(fe_compliance):
    """The published h_e equals C F(p + p_c) within the modal truncation (1 %) of C."""
    cfg = SimConfig.from_flat(FLAT)
    sim = Simulation(cfg, compliance=fe_compliance)
    pressure = CylinderPressureModel(cfg.engine, cfg.pressure_model)
    for phi in np.arange(300.0, 345.0, 5.0):
        r = sim.step(phi, float(pressure.pressure_pa(phi)), 1000.0)
    force = (r.hydrodynamic_pressure_pa + r.contact_pressure_pa) * sim.grid.node_area_m2
    direct = fe_compliance.deformation_m(force)
    err = np.max(np.abs(r.elastic_deformation_m - direct)) / np.max(np.abs(direct))
    assert r.converged
    assert err < 0.05


def test_load_jacobian_over_the_loaded_nodes_equals_the_sum_over_every_node(fe_compliance):
    """The step's Jacobian rows of force, moment and modal forces: the same as over all nodes."""
    cfg = SimConfig.from_flat(FLAT)
    sim = Simulation(cfg, compliance=fe_compliance)
    pressure = CylinderPressureModel(cfg.engine, cfg.pressure_model)
    for phi in np.arange(300.0, 375.0, 5.0):   # into firing: film pressure and contact
        r = sim.step(phi, float(pressure.pressure_pa(phi)), 1000.0)
    modes, _ = sim._modes()
    skirt = sim._skirt
    h = sim._film(sim._state.e_m)
    films = np.ascontiguousarray(np.concatenate([sim.dh_de * 1e-4, modes]))
    cavitated = sim._state.cavitated.copy()
    status, _, _, dp, (z, scales, solved) = land_kernel.solve_lands(
        h, films, sim._state.content_m, np.full(h.shape, r.viscosity_pa_s), 5.0, 1.2e3, 1.5,
        skirt.axial_spacing_m, skirt.circumferential_spacing_m, skirt.dirichlet_c, cavitated,
        None, None, flow=skirt.flow_factors)
    _, dpc_dh = newton_kernel._contact(h, skirt)
    weights = newton_kernel.modal_weights(modes, skirt.node_area_m2)
    by_land = np.empty(solved.shape + (films.shape[0],))
    land_kernel.films_by_land(films, 0, films.shape[0], by_land)
    case = ModalCase(newton_kernel.load_weights(skirt.w_force, skirt.w_moment, weights))
    # Its Python source (py_func): a compiled call with this test's ModalCase would write a
    # signature naming test.core into numba's cache index of the package.
    got = newton_kernel._load_jacobian.py_func(z, scales, dpc_dh, by_land, solved, case, skirt)
    every_node = (dp + dpc_dh * films).reshape(films.shape[0], -1)
    want = np.vstack([load_derivatives(dp, dpc_dh, films, skirt.w_force, skirt.w_moment),
                      weights @ every_node.T])
    assert status == land_kernel.OK
    assert solved.any() and np.any(dpc_dh != 0.0)   # cavitated nodes skipped, contact kept
    assert got.shape == (2 + modes.shape[0], films.shape[0])
    assert np.max(np.abs(got - want)) <= 1e-12 * np.max(np.abs(want))


def test_gap_limits_of_the_kernels_openings_equal_those_of_the_deformation(fe_compliance):
    """The guards' gap limits from the kernel's row maxima equal those of the published field."""
    cfg = SimConfig.from_flat(FLAT)
    sim = Simulation(cfg, compliance=fe_compliance)
    pressure = CylinderPressureModel(cfg.engine, cfg.pressure_model)
    min_film = guards.min_film_m(cfg.contact)
    for phi in np.arange(300.0, 400.0, 5.0):   # through firing: the skirt deforms
        r = sim.step(phi, float(pressure.pressure_pa(phi)), 1000.0)
        field = r.elastic_deformation_m
        assert sim._good.openings_m == (field[0].max(), field[-1].max())
        assert guards.gap_limits_m(cfg.piston.radial_clearance_m, sim.profile_m,
                                   sim._good.openings_m, min_film) == \
            guards.eccentricity_limits_m(cfg.piston.radial_clearance_m, sim.profile_m, field,
                                         min_film)
    assert np.abs(field).max() > 1e-6
