"""The land kernel with Patir-Cheng flow factors, against cases with an independent answer."""

import numpy as np
import pytest
from scipy.integrate import cumulative_trapezoid

from skirt_ros.core import flow_factors as ff
from skirt_ros.core import land_kernel
from skirt_ros.core.config import SimConfig
from skirt_ros.core.pressure_model import CylinderPressureModel
from skirt_ros.core.runner import run_cycles
from skirt_ros.core.simulation import Simulation

SIGMA_M = 0.5e-6
MU_PA_S = 0.01


def _solve(h, r_hist, u, storage_per_s, ds, dc, dirichlet_c, flow):
    """Both-land kernel solve from scratch on lands of h's shape (n_s, n_lands * n_c)."""
    n_lands = dirichlet_c.shape[0]
    n_s, n_c = h.shape[0], h.shape[1] // n_lands
    g = np.zeros((1,) + h.shape)
    cav = np.zeros((n_lands, n_s, n_c), dtype=bool)
    status, p, theta, dp, _ = land_kernel.solve_lands(
        h, g, r_hist, MU_PA_S, u, storage_per_s, 1.0, ds, dc, dirichlet_c, cav, None, None,
        flow)
    assert status == land_kernel.OK
    return p, theta, cav


def test_none_is_the_smooth_kernel_bit_for_bit():
    """flow_factors none (the default array) and no array give the same numbers."""
    rng = np.random.default_rng(3)
    h = 2e-6 + 1e-6 * rng.random((12, 14))
    r_hist = h * (0.7 + 0.5 * rng.random(h.shape))
    dirichlet = np.array([[False, True], [True, False]])
    args = (h, r_hist, 4.0, 1e4, 1e-3, 2e-3, dirichlet)
    p0, th0, cav0 = _solve(*args, None)
    p1, th1, cav1 = _solve(*args, ff.NO_FLOW_FACTORS)
    assert cav0.any()
    np.testing.assert_array_equal(p0, p1)
    np.testing.assert_array_equal(th0, th1)


@pytest.mark.parametrize('gamma', [1.0 / 9.0, 0.5, 1.0, 3.0, 9.0])
def test_uniform_film_squeeze_equals_the_smooth_one_on_a_stretched_grid(gamma):
    """
    Uniform H makes phi_x, phi_y uniform: x' = x / sqrt(phi_x), y' = y / sqrt(phi_y).

    The squeeze film (u = 0, a closing gap) with flow factors on spacings (ds, dc) is
    then the smooth one on (ds / sqrt(phi_x), dc / sqrt(phi_y)): every conductance
    and storage term divides by sqrt(phi_x phi_y), so the pressures are equal.
    """
    h_m = 1.2e-6                        # H = 2.4
    h = np.full((11, 16), h_m)
    r_hist = 1.1 * h                    # more oil than room: positive pressure everywhere
    dirichlet = np.array([[False, True], [True, False]])
    ds, dc = 2e-3, 3e-3
    flow = ff.kernel_flow_factors('patir_cheng', SIGMA_M, gamma, 0.0)
    phi_x = ff.pressure_flow_factor(h_m / SIGMA_M, gamma)
    phi_y = ff.pressure_flow_factor(h_m / SIGMA_M, 1.0 / gamma)
    assert abs(phi_x - 1.0) > 0.05      # the factors matter here
    p_ff, _, cav = _solve(h, r_hist, 0.0, 1e3, ds, dc, dirichlet, flow)
    p_ref, _, _ = _solve(h, r_hist, 0.0, 1e3, ds / np.sqrt(phi_x), dc / np.sqrt(phi_y),
                         dirichlet, None)
    assert not cav.any() and p_ref.max() > 0.0
    np.testing.assert_allclose(p_ff, p_ref, rtol=1e-10, atol=1e-10 * p_ref.max())


def _slider_reference(x, h, u, flow):
    """
    p(x) of the 1-D average Reynolds equation, p(0) = p(B) = 0, by quadrature.

    q = -phi_x h^3/(12 mu) p' + (u/2)(h + sigma phi_s) is constant, so
    p' = 12 mu ((u/2)(h + sigma phi_s) - q) / (phi_x h^3), with q from p(B) = 0.
    """
    fine = np.linspace(x[0], x[-1], 20001)
    hf = np.interp(fine, x, h)
    phi = np.array([ff.along_factor(v, flow) for v in hf])
    film = hf + np.array([ff.shear_film(v, flow)[0] for v in hf])
    a = 12.0 * MU_PA_S / (phi * hf ** 3)
    q = np.trapezoid(a * 0.5 * u * film, fine) / np.trapezoid(a, fine)
    p = cumulative_trapezoid(a * (0.5 * u * film - q), fine, initial=0.0)
    return np.interp(x, fine, p)


@pytest.mark.parametrize('gamma, skirt_share', [(1.0 / 3.0, 1.0), (3.0, 0.0), (1.0, 0.5)])
def test_inclined_slider_converges_to_the_average_reynolds_closed_form(gamma, skirt_share):
    """
    An inclined slider (h from 4 sigma to 2 sigma) with flow factors and shear flow.

    The kernel's error against the quadrature falls at second order with the grid
    (the smooth scheme's order), and is below 0.2 % of p_max on 81 nodes.
    """
    flow = ff.kernel_flow_factors('patir_cheng', SIGMA_M, gamma, skirt_share)
    length_m, u = 0.02, 5.0
    errors = []
    for n_s in (21, 41, 81):
        x = np.linspace(0.0, length_m, n_s)
        h_line = 4.0 * SIGMA_M - 2.0 * SIGMA_M * x / length_m
        h = np.repeat(h_line[:, None], 3, axis=1)
        p, _, cav = _solve(h, h.copy(), u, 0.0, x[1], 1e-3, np.array([[False, False]]), flow)
        assert not cav.any()
        ref = _slider_reference(x, h_line, u, flow)
        np.testing.assert_allclose(p, np.repeat(p[:, :1], 3, axis=1), rtol=0,
                                   atol=1e-12 * p.max())   # no variation across the land
        errors.append(np.max(np.abs(p[:, 0] - ref)) / ref.max())
    orders = np.log2(np.array(errors[:-1]) / np.array(errors[1:]))
    assert np.all(orders > 1.8), (errors, orders)
    assert errors[-1] < 2e-3


def test_shear_flow_moves_the_slider_pressure_as_its_sign_says():
    """
    The shear flow's sign follows the slope of Phi_s, which falls with H above H = 1.

    In a wedge from 4 to 2 sigma Phi_s therefore rises along the slider. Carried by a
    rough liner (surface 1, the moving one) it opposes the wedge's change of flux (less
    pressure); a rough skirt's adds to it (more).
    """
    length_m, n_s = 0.02, 41
    x = np.linspace(0.0, length_m, n_s)
    h = np.repeat((4.0 * SIGMA_M - 2.0 * SIGMA_M * x / length_m)[:, None], 3, axis=1)
    peaks = {}
    for share in (0.0, 0.5, 1.0):
        flow = ff.kernel_flow_factors('patir_cheng', SIGMA_M, 1.0, share)
        p, _, _ = _solve(h, h.copy(), 5.0, 0.0, x[1], 1e-3, np.array([[False, False]]), flow)
        peaks[share] = p.max()
    assert peaks[1.0] > peaks[0.5] > peaks[0.0] > 0.0


def test_smooth_limit_of_a_tiny_roughness():
    """A roughness -> 0 (H in the thousands): the flow factors change the pressure by < 1e-4."""
    rng = np.random.default_rng(5)
    h = 2e-6 + 1e-6 * rng.random((12, 14))
    dirichlet = np.array([[False, True], [True, False]])
    args = (h, h * 0.9, 4.0, 1e4, 1e-3, 2e-3, dirichlet)
    p_ref, _, _ = _solve(*args, None)
    p_ff, _, _ = _solve(*args, ff.kernel_flow_factors('patir_cheng', 1e-10, 3.0, 1.0))
    np.testing.assert_allclose(p_ff, p_ref, rtol=0, atol=1e-4 * p_ref.max())


# A coarse mixed-lubrication design: Greenwood-Tripp contact, Patir-Cheng flow factors with
# shear flow (a rough skirt, gamma 1/9); benchmarks/solver_tolerances.py --mixed runs it too.
MIXED_CASE = {'grid.n_axial': 16, 'grid.n_circumferential': 6,
              'contact.model': 'greenwood_tripp', 'reynolds.flow_factors': 'patir_cheng',
              'reynolds.surface_pattern_gamma': 1.0 / 9.0,
              'reynolds.skirt_roughness_variance_ratio': 1.0}


def test_stepper_superposition_steps_agree_with_exact_solves_with_flow_factors():
    """
    A coarse cycle with flow factors and shear flow runs, superposition on or off.

    Newton steps from superposed fields (the exact tangent, with the flow factors'
    change with the film) move the cycle's figures by < 0.1 % (0.5 % the peak) as
    without factors, at the default Newton tolerance. Both MOFTs are then about 0.8 %
    under the one that tighter tolerances converge to (docs/RHEOLOGY.md,
    benchmarks/solver_tolerances.py --mixed).
    """
    flat = MIXED_CASE
    cycles = {}
    for superposition in (True, False):
        cfg = SimConfig.from_flat({**flat, 'solver.superposition_steps': superposition})
        sim = Simulation(cfg)
        pressure = CylinderPressureModel(cfg.engine, cfg.pressure_model)
        run = run_cycles(cfg, pressure, cycles=2, simulation=sim)
        assert run.failure_reason == ''
        cycles[superposition] = run.cycles[-1]
    for name, rel in (('fmep_pa', 1e-3), ('min_moft_m', 1e-3), ('mean_power_loss_w', 1e-3),
                      ('max_hydrodynamic_pressure_pa', 5e-3)):
        assert getattr(cycles[True], name) == pytest.approx(getattr(cycles[False], name),
                                                            rel=rel), name


def _mixed_cycle_moft_m(**solver):
    """Min MOFT of the superposition test's case (rigid skirt), second cycle, solver keys."""
    flat = {**MIXED_CASE, **{f'solver.{k}': v for k, v in solver.items()}}
    cfg = SimConfig.from_flat(flat)
    run = run_cycles(cfg, CylinderPressureModel(cfg.engine, cfg.pressure_model), cycles=2,
                     simulation=Simulation(cfg))
    assert run.failure_reason == ''
    return run.cycles[-1].min_moft_m


def test_exact_land_solves_converge_the_mixed_cases_film_as_the_tolerance_tightens():
    """
    Exact land solves: the min MOFT settles to 0.1 % from a Newton tolerance of 2e-5 down.

    At the default 1e-4 it is about 0.8 % under that (docs/RHEOLOGY.md, "The minimum film
    of this mixed case").
    """
    coarse, fine = (_mixed_cycle_moft_m(superposition_steps=False, eccentricity_tolerance=t)
                    for t in (2e-5, 1e-5))
    default = _mixed_cycle_moft_m(superposition_steps=False)
    assert fine == pytest.approx(coarse, rel=1e-3)
    assert 0.005 < (fine - default) / fine < 0.02


def test_superposition_steps_reach_the_converged_film_of_the_mixed_case():
    """
    At a tight Newton tolerance superposition steps give the exact solves' MOFT to 0.3 %.

    With the exact tangent they sit 0.2 % under it (docs/RHEOLOGY.md); with the frozen
    conductances of session 17 they sat 1.3 % under, at any tolerance.
    """
    exact = _mixed_cycle_moft_m(superposition_steps=False, eccentricity_tolerance=1e-5)
    superposed = _mixed_cycle_moft_m(eccentricity_tolerance=1e-5)
    assert superposed == pytest.approx(exact, rel=3e-3)


def test_films_right_hand_sides_carry_the_shear_flows_change_with_the_film():
    """
    Each film's right-hand side is the change of the cell's Couette + shear inflow with it.

    Written out: the face flux F = (u/2) w_c (h_f + sigma phi_s(h_f)) of films h + eps g,
    differenced centrally in eps (all nodes full, no storage): the kernel's superposition
    right-hand sides (land_kernel._film_rhs_block) to 1e-7.
    """
    rng = np.random.default_rng(11)
    n_s, n_c, n_x, u = 7, 4, 2, 5.0
    hh = 1.0e-6 + 1.0e-6 * rng.random((n_s, n_c))
    gt = 1e-7 * rng.standard_normal((n_s, n_c, n_x))
    w_s, w_c = np.full(n_s, 1e-3), np.full(n_c, 2e-3)
    flow = ff.kernel_flow_factors('patir_cheng', SIGMA_M, 1.0 / 3.0, 0.9)
    bb = np.empty((n_s - 2) * n_c * n_x)
    no_outflow = np.zeros((5, n_s, n_c))    # no pressure: the Couette and shear flow only
    land_kernel._film_rhs_block(gt, bb, u, 0.0, 1.0, w_s, w_c, 0, n_c, hh, flow,
                                np.ones((n_s, n_c)), no_outflow)

    def inflow(h):
        """Couette + shear flux into each interior cell: face i - 1 in, face i out."""
        hf = 0.5 * (h[1:] + h[:-1])
        film = hf + np.vectorize(lambda v: ff.shear_film(v, flow)[0])(hf)
        flux = 0.5 * u * w_c * film
        return flux[:-1] - flux[1:]

    eps = 1e-3
    for k in range(n_x):
        g = gt[:, :, k]
        expected = (inflow(hh + eps * g) - inflow(hh - eps * g)) / (2.0 * eps)
        np.testing.assert_allclose(bb.reshape(-1, n_x)[:, k], expected.ravel(), rtol=1e-7,
                                   atol=1e-7 * np.abs(expected).max())


def test_tangent_with_flow_factors_equals_central_differences():
    """
    The tangent d p / d x_j with phi_x, phi_y and the shear flow is the solutions' derivative.

    Two films on a cavitating two-land case: the kernel's tangent (conductances with
    their flow factors' change, the Couette and shear flow's) against central
    differences of the kernel's own solutions at the same sets, to 1e-6.
    """
    rng = np.random.default_rng(5)
    n_s, n_c = 12, 7
    y = np.linspace(0.0, 1.0, n_s)[:, None]
    h = 1.0e-6 + 2.0e-6 * (y - 0.4) ** 2 + 0.2e-6 * rng.random((n_s, 2 * n_c))
    r_hist = h * (0.7 + 0.5 * rng.random(h.shape))
    g = 1e-7 * np.stack([1.0 - y + 0.0 * h, y + 0.0 * h])
    dirichlet = np.array([[False, True], [True, False]])
    flow = ff.kernel_flow_factors('patir_cheng', SIGMA_M, 1.0 / 3.0, 0.9)
    args = (r_hist, MU_PA_S, 5.0, 1e4, 1.0, 1e-3, 2e-3, dirichlet)

    def solve(h_m, cav):
        status, p, _, dp, _ = land_kernel.solve_lands(h_m, g, *args, cav, None, None, flow)
        assert status == land_kernel.OK
        return p, dp

    cav = np.zeros((2, n_s, n_c), dtype=bool)
    p, dp = solve(h, cav)
    assert cav.any() and not cav.all() and p.max() > 0.0
    for j in range(g.shape[0]):
        eps = 1e-4 * h.min() / np.abs(g[j]).max()
        ends = []
        for sign in (1.0, -1.0):
            cav_j = cav.copy()
            ends.append(solve(h + sign * eps * g[j], cav_j)[0])
            np.testing.assert_array_equal(cav_j, cav)
        central = (ends[0] - ends[1]) / (2.0 * eps)
        np.testing.assert_allclose(dp[j], central, rtol=0, atol=1e-6 * np.abs(central).max())
