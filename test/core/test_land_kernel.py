"""
The compiled land solve equals the Python Reynolds path (Problem, ActiveSet, SetSystem).

Its tangent (the solution's derivative per unit of each film, for superposition and
the Newton's Jacobian) equals central differences of the Python path's solutions.
"""

import numpy as np
import pytest

from skirt_ros.core import land_kernel
from skirt_ros.core.config import SimConfig
from skirt_ros.core.reynolds import Problem, solve_problem
from skirt_ros.core.rheology import film_viscosity, film_viscosity_slope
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


def _python_fields(sim, h, mu, u, r_hist, s, a0, sets=None):
    """Solve the lands' p, theta and sets the Python way (reynolds.solve_problem, from sets)."""
    p, theta = np.zeros(h.shape), np.ones(h.shape)
    found = []
    mu = np.broadcast_to(mu, h.shape)
    for k, (rgrid, sl) in enumerate(zip(sim.lands, sim.grid.land_slices)):
        prob = Problem(rgrid, h[:, sl], mu[:, sl], u, r_hist_m=r_hist[:, sl], storage_per_s=s,
                       a0=a0)
        start = None if sets is None else sets[k].copy()
        p[:, sl], theta[:, sl], cav, _, converged = solve_problem(prob, start)
        assert converged
        found.append(cav)
    return p, theta, np.array(found)


def _python_lands(sim, h, g, r_hist, mu, u, s, a0, viscosity=None):
    """
    Solve the lands the Python way; the tangent dp / dx_j by central differences.

    Each film g_j moves h by +- eps g_j with eps 1e-5 of the thinnest film over g_j's
    largest value; the sets stay those of h (asserted). viscosity(h): a viscosity that
    follows the film (shear thinning), else mu.
    """
    mu_of = viscosity if viscosity is not None else (lambda _: mu)
    p, theta, sets = _python_fields(sim, h, mu_of(h), u, r_hist, s, a0)
    dp = np.zeros(g.shape)
    for j, gj in enumerate(g):
        eps = 1e-5 * np.min(h) / np.max(np.abs(gj))
        ends = []
        for sign in (1.0, -1.0):
            h_j = h + sign * eps * gj
            p_j, _, sets_j = _python_fields(sim, h_j, mu_of(h_j), u, r_hist, s, a0, sets)
            np.testing.assert_array_equal(sets_j, sets)
            ends.append(p_j)
        dp[j] = (ends[0] - ends[1]) / (2.0 * eps)
    return p, theta, dp, sets


def _kernel_lands(sim, h, g, r_hist, mu, u, s, a0, cav):
    """Solve both lands with the compiled kernel from scratch (no guess); cav is updated."""
    return land_kernel.solve_lands(h, g, r_hist, mu, u, s, a0, sim.grid.axial_spacing_m,
                                   sim.grid.circumferential_spacing_m, sim.land_dirichlet_c,
                                   cav, None, None)


@pytest.mark.parametrize('u_m_s', [7.5, -4.0, 0.0])
@pytest.mark.parametrize('e_frac', [(0.7, -0.5), (-0.9, 0.95)])
def test_kernel_equals_python_path(u_m_s, e_frac):
    """Pressure, fill and cavitated sets agree to rounding on both lands, d p / d x to 1e-7."""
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
    np.testing.assert_allclose(dp, dp_ref, rtol=0, atol=1e-7 * np.max(np.abs(dp_ref)))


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
    np.testing.assert_allclose(dp, dp_ref, rtol=0, atol=1e-7 * np.max(np.abs(dp_ref)))


def test_tangent_follows_a_shear_thinning_viscosity():
    """With mu(h) of a Cross multigrade, d p / d x (kernel, given d mu / d h) is still exact."""
    sim, h, g, r_hist, _, u, s, a0 = _case(7.5, (-0.9, 0.95))
    film = SimConfig.from_flat({
        'oil.name': 'custom', 'oil.density_kg_m3': 850.0,
        'oil.kinematic_viscosity_40c_cst': 62.0, 'oil.kinematic_viscosity_100c_cst': 10.5,
        'oil.hths_viscosity_150c_mpa_s': 3.1}).oil.film
    mu_0 = float(film.vogel.viscosity_pa_s(110.0))
    no_pressure = np.zeros(h.shape)

    def viscosity(h_m):
        out = np.empty(h_m.shape)
        film_viscosity(mu_0, u, h_m, no_pressure, film.rheology, out)
        return out

    mu, dmu = np.empty(h.shape), np.empty(h.shape)
    film_viscosity_slope(mu_0, u, h, no_pressure, film.rheology, mu, dmu)
    assert np.max(mu) / np.min(mu) > 1.05       # the viscosity does follow the film here
    p_ref, _, dp_ref, sets_ref = _python_lands(sim, h, g, r_hist, None, u, s, a0, viscosity)
    cav = np.zeros(sets_ref.shape, dtype=bool)
    status, p, _, dp, _ = land_kernel.solve_lands(
        h, g, r_hist, mu, u, s, a0, sim.grid.axial_spacing_m,
        sim.grid.circumferential_spacing_m, sim.land_dirichlet_c, cav, None, None, dmu=dmu)
    dp_frozen = _kernel_lands(sim, h, g, r_hist, mu, u, s, a0, cav.copy())[3]
    assert status == land_kernel.OK
    np.testing.assert_array_equal(cav, sets_ref)
    np.testing.assert_allclose(p, p_ref, rtol=0, atol=1e-10 * np.max(np.abs(p_ref)))
    np.testing.assert_allclose(dp, dp_ref, rtol=0, atol=1e-7 * np.max(np.abs(dp_ref)))
    # Without d mu / d h the tangent misses the thinning's part.
    assert np.max(np.abs(dp_frozen - dp_ref)) > 1e-3 * np.max(np.abs(dp_ref))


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


@pytest.mark.parametrize('n_rhs', [2, 3, 11])  # 2: one sweep for both; 3: column by column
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
        if n_rhs < land_kernel.BLOCK_MIN_RHS:   # the same updates in the same order
            np.testing.assert_array_equal(x[:, r], col)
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
                                   atol=1e-7 * np.max(np.abs(dp_ref[k])))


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
