"""The compiled land solve equals the Python Reynolds path (Problem, ActiveSet, SetSystem)."""

import numpy as np
import pytest

from skirt_ros.core import land_kernel
from skirt_ros.core.config import SimConfig
from skirt_ros.core.reynolds import Problem, SetSystem, solve_problem
from skirt_ros.core.simulation import Simulation


def _case(u_m_s, e_frac, n_axial=14, n_circ=9):
    """Film, films per unit rate and history of a skirt with both lands partly cavitated."""
    cfg = SimConfig.from_flat({'grid.n_axial': n_axial, 'grid.n_circumferential': n_circ})
    sim = Simulation(cfg)
    c = cfg.piston.radial_clearance_m
    h = sim._film(np.array(e_frac) * c)
    dt = 1e-4
    # An oil content below the film on part of the skirt makes cavities form and close;
    # above it elsewhere, the film is squeezed and carries pressure (BDF2: a0 = 1.5).
    rng = np.random.default_rng(7)
    a0 = 1.5
    r_hist = a0 * h * (0.8 + 0.4 * rng.random(h.shape))
    g = sim.dh_de * dt
    return sim, h, g, r_hist, 2.6e-3, u_m_s, 1.0 / dt, a0


def _python_lands(sim, h, g, r_hist, mu, u, s, a0):
    """Solve the lands the Python way: reynolds.solve_problem, SetSystem.film_rhs."""
    p, theta = np.zeros(h.shape), np.ones(h.shape)
    dp = np.zeros(g.shape)
    sets = []
    mu = np.broadcast_to(mu, h.shape)
    for rgrid, sl in zip(sim.lands, sim.grid.land_slices):
        prob = Problem(rgrid, h[:, sl], mu[:, sl], u, r_hist_m=r_hist[:, sl], storage_per_s=s,
                       a0=a0)
        p_l, th_l, cav, _, converged = solve_problem(prob)
        assert converged
        system = SetSystem(prob, cav)
        z = system.factors.solve(np.stack([system.film_rhs(gj[:, sl]) for gj in g]))
        p[:, sl], theta[:, sl] = p_l, th_l
        dp[:, :, sl] = z * (prob.p_scale * system.active)
        sets.append(cav)
    return p, theta, dp, np.array(sets)


def _kernel_lands(sim, h, g, r_hist, mu, u, s, a0, cav):
    """Solve both lands with the compiled kernel from scratch (no guess); cav is updated."""
    return land_kernel.solve_lands(h, g, r_hist, mu, u, s, a0, sim.grid.axial_spacing_m,
                                   sim.grid.circumferential_spacing_m, sim.land_dirichlet_c,
                                   cav, None, None)


@pytest.mark.parametrize('u_m_s', [7.5, -4.0, 0.0])
@pytest.mark.parametrize('e_frac', [(0.7, -0.5), (-0.9, 0.95)])
def test_kernel_equals_python_path(u_m_s, e_frac):
    """Pressure, fill, cavitated sets and d p / d x agree to rounding on both lands."""
    sim, h, g, r_hist, mu, u, s, a0 = _case(u_m_s, e_frac)
    p_ref, th_ref, dp_ref, sets_ref = _python_lands(sim, h, g, r_hist, mu, u, s, a0)
    cav = np.zeros(sets_ref.shape, dtype=bool)
    status, p, theta, dp, linear = _kernel_lands(sim, h, g, r_hist, mu, u, s, a0, cav)
    assert status == land_kernel.OK
    assert sets_ref.any() and not sets_ref.all()    # the case does cavitate
    assert np.max(p_ref) > 1e5                      # and carries pressure
    np.testing.assert_array_equal(linear[2], sets_ref)
    np.testing.assert_array_equal(cav, sets_ref)
    scale = np.max(np.abs(p_ref))
    np.testing.assert_allclose(p, p_ref, rtol=0, atol=1e-10 * scale)
    np.testing.assert_allclose(theta, th_ref, rtol=0, atol=1e-10)
    np.testing.assert_allclose(dp, dp_ref, rtol=0, atol=1e-9 * np.max(np.abs(dp_ref)))


@pytest.mark.parametrize('u_m_s', [7.5, -4.0])
def test_kernel_equals_python_path_for_a_viscosity_per_node(u_m_s):
    """A viscosity varying 20-fold over the nodes: the kernel's faces are reynolds.py's."""
    sim, h, g, r_hist, mu, u, s, a0 = _case(u_m_s, (-0.9, 0.95))
    rng = np.random.default_rng(11)
    mu_field = mu * np.exp(rng.uniform(-1.5, 1.5, h.shape))
    p_ref, th_ref, dp_ref, sets_ref = _python_lands(sim, h, g, r_hist, mu_field, u, s, a0)
    p_uniform = _python_lands(sim, h, g, r_hist, mu, u, s, a0)[0]
    assert np.max(p_uniform) > 0.0 and sets_ref.any() and not sets_ref.all()
    assert np.max(np.abs(p_ref - p_uniform)) > 0.1 * np.max(p_uniform)   # it matters
    cav = np.zeros(sets_ref.shape, dtype=bool)
    status, p, theta, dp, _ = _kernel_lands(sim, h, g, r_hist, mu_field, u, s, a0, cav)
    assert status == land_kernel.OK
    np.testing.assert_array_equal(cav, sets_ref)
    np.testing.assert_allclose(p, p_ref, rtol=0, atol=1e-10 * np.max(np.abs(p_ref)))
    np.testing.assert_allclose(theta, th_ref, rtol=0, atol=1e-10)
    np.testing.assert_allclose(dp, dp_ref, rtol=0, atol=1e-9 * np.max(np.abs(dp_ref)))


def test_set_guess_by_superposition_reaches_the_same_solution():
    """Started from a nearby solve moved by dx, the kernel ends on the exact solution at h."""
    sim, h, g, r_hist, mu, u, s, a0 = _case(6.0, (0.6, -0.4))
    dims = (sim.grid.axial_spacing_m, sim.grid.circumferential_spacing_m, sim.land_dirichlet_c)
    cav = np.zeros((2,) + (h.shape[0], h.shape[1] // 2), dtype=bool)
    x0 = np.array([0.0, 0.0])
    _, _, _, _, guess = land_kernel.solve_lands(h, g, r_hist, mu, u, s, a0, *dims, cav, None,
                                                None)
    dx = np.array([0.05, -0.08])     # rates [m/s]: the film moves by g . dx
    h1 = h + np.tensordot(x0 + dx, g, axes=1)
    p_ref, th_ref, _, sets_ref = _python_lands(sim, h1, g, r_hist, mu, u, s, a0)
    status, p, theta, _, _ = land_kernel.solve_lands(h1, g, r_hist, mu, u, s, a0, *dims, cav,
                                                     guess, dx)
    assert status == land_kernel.OK
    np.testing.assert_array_equal(cav, sets_ref)
    np.testing.assert_allclose(p, p_ref, rtol=0, atol=1e-10 * np.max(np.abs(p_ref)))
    np.testing.assert_allclose(theta, th_ref, rtol=0, atol=1e-10)


@pytest.mark.parametrize('bw', [5, 9, 13])    # compiled for constant 5 and 9; 13 generic
def test_band_lu_without_pivoting_solves_a_column_dominant_system(bw):
    """The no-pivot band LU reproduces a dense solve of a random column-dominant band matrix."""
    rng = np.random.default_rng(3)
    n = 60
    a = np.zeros((n, n))
    for k in range(-bw, bw + 1):
        a += np.diag(rng.normal(size=n - abs(k)), k)
    a += np.diag(np.abs(a).sum(axis=0) + 0.1)     # column diagonally dominant
    ab = np.zeros((n, 2 * bw + 1))
    for m in range(n):
        for j in range(max(0, m - bw), min(n, m + bw + 1)):
            ab[m, j - m + bw] = a[m, j]
    b = rng.normal(size=n)
    x = b.copy()
    assert land_kernel._factor(ab, bw)
    land_kernel._solve(ab, bw, x)
    np.testing.assert_allclose(x, np.linalg.solve(a, b), rtol=1e-12, atol=1e-12)


@pytest.mark.parametrize('n_rhs', [2, 11])     # 2: solved column by column
@pytest.mark.parametrize('bw', [5, 7, 13])    # compiled for constant 5 and 7; 13 generic
def test_block_solve_equals_one_solve_per_column(bw, n_rhs):
    """The multi-right-hand-side band solve gives each column's single solve, and A X = B."""
    rng = np.random.default_rng(5)
    n = 40
    a = np.zeros((n, n))
    for k in range(-bw, bw + 1):
        a += np.diag(rng.normal(size=n - abs(k)), k)
    a += np.diag(np.abs(a).sum(axis=0) + 0.1)
    ab = np.zeros((n, 2 * bw + 1))
    for m in range(n):
        for j in range(max(0, m - bw), min(n, m + bw + 1)):
            ab[m, j - m + bw] = a[m, j]
    assert land_kernel._factor(ab, bw)
    b = rng.normal(size=(n, n_rhs))
    x = b.copy()
    land_kernel._solve_block(ab, bw, x, np.empty(n))
    for r in range(n_rhs):
        col = b[:, r].copy()
        land_kernel._solve(ab, bw, col)
        np.testing.assert_allclose(x[:, r], col, rtol=1e-14, atol=1e-14 * np.max(np.abs(col)))
    np.testing.assert_allclose(a @ x, b, rtol=0, atol=1e-10 * np.max(np.abs(b)))


def test_kernel_equals_python_path_with_elastic_films():
    """With 2 rates and 12 mode-like films (the elastic step), every d p / d x_j agrees."""
    sim, h, g_rates, r_hist, mu, u, s, a0 = _case(5.0, (0.6, -0.7))
    rng = np.random.default_rng(11)
    modes = 1e-6 * rng.normal(size=(12,) + h.shape)     # films per unit amplitude, smooth
    modes = 0.5 * (modes + np.roll(modes, 1, axis=1))   # enough for the check
    g = np.concatenate([g_rates, modes])
    p_ref, th_ref, dp_ref, sets_ref = _python_lands(sim, h, g, r_hist, mu, u, s, a0)
    cav = np.zeros(sets_ref.shape, dtype=bool)
    status, p, theta, dp, linear = _kernel_lands(sim, h, g, r_hist, mu, u, s, a0, cav)
    assert status == land_kernel.OK
    assert sets_ref.any() and not sets_ref.all()
    np.testing.assert_array_equal(cav, sets_ref)
    np.testing.assert_allclose(p, p_ref, rtol=0, atol=1e-10 * np.max(np.abs(p_ref)))
    for k in range(g.shape[0]):
        np.testing.assert_allclose(dp[k], dp_ref[k], rtol=0,
                                   atol=1e-9 * np.max(np.abs(dp_ref[k])))


@pytest.mark.parametrize('mu', [0.0, np.inf, np.nan])
def test_a_degenerate_viscosity_gives_a_status_not_an_exception(mu):
    # The kernels use numba's numpy error model (no zero-division check per division):
    # no viscosity gives infinite conductances, which the LU's pivot check turns into
    # SINGULAR; the stepper then counts a failed start instead of catching an exception.
    sim, h, g, r_hist, _, u, s, a0 = _case(7.5, (0.7, -0.5))
    n_lands = len(sim.lands)
    cav = np.zeros((n_lands, h.shape[0], h.shape[1] // n_lands), dtype=bool)
    status, p, _, _, _ = _kernel_lands(sim, h, g, r_hist, mu, u, s, a0, cav)
    assert status == land_kernel.SINGULAR and p is None
