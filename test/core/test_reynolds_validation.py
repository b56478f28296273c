"""
Validation of the public Reynolds entry points (issue 3, items 3 and 4).

Every reference value below is derived in this file from a closed-form
solution or a published one; no solver output is hard-coded. Tolerances and
resolutions are stated with each case.

Conventions used throughout: x is the sliding direction, the surface at
``u`` drags the oil in +x, the other surface is fixed. Loads and contents are
integrated with the trapezoid rule on the nodes (boundary nodes carry half
cells), the quadrature that matches the finite-volume grid.

Derivations (dimensionless X = x/B, H = h/h_out, P = p h_out^2/(mu U B)):

* Inclined slider, H = 1 + K (1 - X): the once-integrated Reynolds equation
  dP/dX = 6 (H - H*)/H^3 with P(0) = P(1) = 0 gives H* = 2 (1 + K)/(2 + K),
  W = 6/K^2 (ln(1 + K) - 2K/(2 + K)) and P_max = P(H*) = 3 (H* - 1)^2/(K H*).
  For K = 1: W = 0.158883, P_max = 1/4 exactly, at X = 2/3.
  Shear on the moving surface (Couette-Poiseuille profile): its drag, which
  opposes its motion, is integral of tau = mu U/h + (h/2) dp/dx; integrating
  the second term by parts, F_moving = ln(1 + K)/K + K W/2 = 0.772589. On the
  fixed surface tau = mu U/h - (h/2) dp/dx, F_fixed = ln(1 + K)/K - K W/2 =
  0.613706, pulled in +x.
* Squeeze strip: d/dx(h^3/(12 mu) dp/dx) = dh/dt, p = 0 at both ends:
  p = 6 mu (-dh/dt) x (B - x)/h^3, W' = mu B^3 (-dh/dt)/h^3.
* Rectangular plate a x b, p = 0 on the rim: the Poisson problem
  lap p = -S, S = 12 mu (-dh/dt)/h^3, has the series solution
  W = S a^3 b/12 (1 - 192 a/(pi^5 b) sum_{n odd} tanh(n pi b/(2a))/n^5).
  The disk of the issue (W = 3 pi mu R^4 (-dh/dt)/(2 h^3)) is not tested:
  the API imposes pressures only on the four edges of the grid, and faking a
  circular rim (a huge clearance outside it) would make the result depend on
  how the solver interpolates h to faces and carries an O(dx) staircase
  error, so it could not be held to a stated tolerance. The plate checks the
  same 2-D squeeze physics with an exact reference.
* Short (Ocvirk) bearing: p = 3 mu U (-dh/dx) (L^2/4 - y^2)/h^3 with
  h = c (1 + eps cos theta), U = omega R. Over the positive half (0, pi):
  W_t = pi mu U L^3 eps/(4 c^2 (1 - eps^2)^1.5),
  W_r = mu U L^3 eps^2/(c^2 (1 - eps^2)^2), whose magnitude is the issue's
  formula. Over the full film (no cavitation) W_r = 0, W_t doubles.
* Almqvist et al. 2014 pocketed pad (incompressible JFO): the reading
  consistent with all four published numbers is a film of h1 = 1 um on the
  lands and h2 = 10 um in total in the pocket on [2, 5] mm. The inlet land
  is full with a linear pressure from 100 kPa to p_cav, so
  q = u h1/2 + h1^3 (100 kPa - p_cav)/(12 mu 2 mm) = 5.00208e-7 m^2/s;
  the cavity carries q = u h2 fill/2, fill = 0.100042 (an 11 um pocket
  would give 0.0910); the outlet land carries the same q, p_max = 475.0 kPa
  at 5 mm; in the refilled part of the pocket dp/dx = 12 mu (u h2/2 - q)/h2^3,
  so the cavity ends at 5 mm - (p_max - p_cav)/(dp/dx) = 4.2129 mm.
"""

import math

import numpy as np
import pytest
from scipy.integrate import simpson

from skirt_ros.core import reynolds


def _trapezoid(values, dx):
    """Integrate node values with the trapezoid rule along the last axis."""
    return np.trapezoid(values, dx=dx, axis=-1)


def _area_weights(nx, ny, dx, dy, periodic_x=False):
    """Return (ny, nx) finite-volume cell areas (half cells on open boundaries)."""
    wx = np.full(nx, dx)
    if not periodic_x:
        wx[0] = wx[-1] = 0.5 * dx
    if ny == 1:
        wy = np.ones(1)
    else:
        wy = np.full(ny, dy)
        wy[0] = wy[-1] = 0.5 * dy
    return np.outer(wy, wx)


def _assert_complementarity(res, p_cav, p_scale):
    """
    Assert p >= p_cav, 0 <= fill <= 1 and (p - p_cav)(1 - fill) = 0.

    Tolerances: pressures to 1e-6 of the pressure scale of the case, fill to
    1e-9 of its range; the product to 1e-6 of p_scale.
    """
    p = np.asarray(res.p)
    fill = np.asarray(res.fill)
    assert np.all(np.isfinite(p)) and np.all(np.isfinite(fill))
    assert p.min() >= p_cav - 1e-6 * p_scale
    assert fill.min() >= -1e-9
    assert fill.max() <= 1.0 + 1e-9
    assert np.max(np.abs((p - p_cav) * (1.0 - fill))) <= 1e-6 * p_scale


def _cavity(res, tol=1e-6):
    """Return the mask of nodes whose gap is not full of oil."""
    return np.asarray(res.fill) < 1.0 - tol


# --------------------------------------------------------------------------
# 1. Infinite inclined slider, K = 1
# --------------------------------------------------------------------------

SLIDER_B = 0.01            # pad length [m]
SLIDER_H_OUT = 10e-6       # outlet film [m]
SLIDER_K = 1.0
SLIDER_MU = 0.05           # [Pa s]
SLIDER_U = 2.0             # [m/s]
SLIDER_W = 6.0 / SLIDER_K ** 2 * (math.log(1 + SLIDER_K) - 2 * SLIDER_K / (2 + SLIDER_K))
SLIDER_H_STAR = 2 * (1 + SLIDER_K) / (2 + SLIDER_K)
SLIDER_PMAX = 3 * (SLIDER_H_STAR - 1) ** 2 / (SLIDER_K * SLIDER_H_STAR)
SLIDER_X_PMAX = 1 - (SLIDER_H_STAR - 1) / SLIDER_K
SLIDER_F_MOVING = math.log(1 + SLIDER_K) / SLIDER_K + SLIDER_K * SLIDER_W / 2
SLIDER_F_FIXED = math.log(1 + SLIDER_K) / SLIDER_K - SLIDER_K * SLIDER_W / 2


def _slider_film(n_cells, ny=1):
    """Return (x, h) of the K = 1 slider, converging in +x, on n_cells + 1 nodes."""
    x = np.linspace(0.0, SLIDER_B, n_cells + 1)
    h = SLIDER_H_OUT * (1 + SLIDER_K * (1 - x / SLIDER_B))
    return x, np.tile(h, (ny, 1))


def _solve_slider(n_cells, u=SLIDER_U, p_amb=0.0, cavitation=True, ny=1):
    """Solve the slider with the ambient pressure p_amb at both ends."""
    x, h = _slider_film(n_cells, ny)
    dx = x[1] - x[0]
    res = reynolds.solve_steady(h, dx, dx, SLIDER_MU, u, p_x0=p_amb, p_x1=p_amb,
                                p_cav=0.0, cavitation=cavitation)
    return x, h, res


def _slider_scale(u=SLIDER_U):
    """Return the pressure scale mu U B/h_out^2 [Pa]."""
    return SLIDER_MU * abs(u) * SLIDER_B / SLIDER_H_OUT ** 2


@pytest.mark.parametrize('cavitation', [False, True])
def test_inclined_slider_load_matches_analytic(cavitation):
    """W' h_out^2/(mu U B^2) = 0.158883 within 0.5 % at 240 cells (no cavity forms)."""
    x, h, res = _solve_slider(240, cavitation=cavitation)
    w_bar = _trapezoid(res.p[0], x[1] - x[0]) / (_slider_scale() * SLIDER_B)
    assert SLIDER_W == pytest.approx(0.158883, abs=5e-7)
    assert w_bar == pytest.approx(SLIDER_W, rel=5e-3)
    assert np.all(res.fill == pytest.approx(1.0, abs=1e-9))


@pytest.mark.parametrize('cavitation', [False, True])
def test_inclined_slider_peak_pressure_matches_analytic(cavitation):
    """p_max h_out^2/(mu U B) = 1/4 within 0.5 %, at x/B = 2/3 within one cell (240 cells)."""
    x, h, res = _solve_slider(240, cavitation=cavitation)
    p = res.p[0]
    assert SLIDER_PMAX == pytest.approx(0.25, rel=1e-12)
    assert p.max() / _slider_scale() == pytest.approx(SLIDER_PMAX, rel=5e-3)
    assert abs(x[np.argmax(p)] / SLIDER_B - SLIDER_X_PMAX) <= 1.0 / 240 + 1e-12


def test_inclined_slider_friction_on_both_surfaces_matches_analytic():
    """
    Drag on the moving surface 0.772589 and on the fixed one 0.613706, within 0.5 %.

    tau_moving = mu U/h + (h/2) dp/dx opposes the motion (force -F_moving in
    +x); tau_fixed = mu U/h - (h/2) dp/dx pulls the fixed surface along +x.
    dp/dx by second-order differences on the 240-cell solution.
    """
    x, h, res = _solve_slider(240)
    dx = x[1] - x[0]
    p = res.p[0]
    h = h[0]
    dpdx = np.gradient(p, dx, edge_order=2)
    scale = SLIDER_MU * SLIDER_U * SLIDER_B / SLIDER_H_OUT
    f_moving = _trapezoid(SLIDER_MU * SLIDER_U / h + 0.5 * h * dpdx, dx) / scale
    f_fixed = _trapezoid(SLIDER_MU * SLIDER_U / h - 0.5 * h * dpdx, dx) / scale
    assert SLIDER_F_MOVING == pytest.approx(0.772589, abs=5e-7)
    assert f_moving == pytest.approx(SLIDER_F_MOVING, rel=5e-3)
    assert f_fixed == pytest.approx(SLIDER_F_FIXED, rel=5e-3)


def test_inclined_slider_load_converges_at_second_order():
    """Load errors at 30, 60, 120 cells fall with observed order 2 +/- 0.2."""
    errors = []
    for n_cells in (30, 60, 120):
        x, h, res = _solve_slider(n_cells, cavitation=False)
        w_bar = _trapezoid(res.p[0], x[1] - x[0]) / (_slider_scale() * SLIDER_B)
        errors.append(abs(w_bar - SLIDER_W) / SLIDER_W)
    orders = [math.log2(errors[0] / errors[1]), math.log2(errors[1] / errors[2])]
    assert errors[0] < 5e-2
    for order in orders:
        assert order == pytest.approx(2.0, abs=0.2)


def test_inclined_slider_rows_with_zero_gradient_sides_equal_the_1d_solution():
    """Five rows with p_y0 = p_y1 = None reproduce the 1-D pressure to 1e-9 of its scale."""
    x, h1, res1 = _solve_slider(120)
    x, h5, res5 = _solve_slider(120, ny=5)
    assert res5.p.shape == (5, x.size)
    assert np.max(np.abs(res5.p - res1.p[0])) <= 1e-9 * _slider_scale()
    assert np.allclose(res5.flux_x, res1.flux_x, rtol=1e-9, atol=0.0)


# --------------------------------------------------------------------------
# 2. Parallel squeeze films through the transient path
# --------------------------------------------------------------------------

SQUEEZE_MU = 0.02
SQUEEZE_H = 5e-6
SQUEEZE_DH = -0.05e-6      # h - h_old over one step (approach)
SQUEEZE_DT = 1e-3


@pytest.mark.parametrize('cavitation', [False, True])
def test_squeeze_strip_transient_load_matches_analytic(cavitation):
    """
    Strip of width B: W' = mu B^3 (-dh/dt)/h^3 within 1e-6; p parabolic within 1e-6.

    dh/dt = (h - h_old)/dt of the backward-Euler step; the three-point scheme
    is exact for the parabola, Simpson's rule integrates it exactly.
    """
    b = 0.01
    x = np.linspace(0.0, b, 101)
    dx = x[1] - x[0]
    h = np.full((1, x.size), SQUEEZE_H)
    h_old = h - SQUEEZE_DH
    dhdt = SQUEEZE_DH / SQUEEZE_DT
    res = reynolds.solve_transient(h, h_old, np.ones_like(h), SQUEEZE_DT, dx, dx, SQUEEZE_MU,
                                   0.0, p_x0=0.0, p_x1=0.0, cavitation=cavitation)
    p_exact = 6 * SQUEEZE_MU * (-dhdt) * x * (b - x) / SQUEEZE_H ** 3
    w_exact = SQUEEZE_MU * b ** 3 * (-dhdt) / SQUEEZE_H ** 3
    assert np.max(np.abs(res.p[0] - p_exact)) <= 1e-6 * p_exact.max()
    assert simpson(res.p[0], x=x) == pytest.approx(w_exact, rel=1e-6)
    # inside, q(x) = -dh/dt (x - B/2) exactly (the scheme is exact for the parabola)
    q_exact = -dhdt * (x - b / 2)
    assert np.allclose(res.flux_x[1:-1], q_exact[1:-1], rtol=0.0, atol=1e-6 * q_exact.max())


def test_squeeze_strip_boundary_flux_is_the_squeezed_volume_rate():
    """
    Squeeze strip: flux_x at the end nodes is the flux through x = 0 and x = B.

    All the oil squeezed out of the strip, -dh/dt B, leaves through its two
    ends, half each way: flux_x[-1] = -flux_x[0] = -dh/dt B/2 within 1e-6.
    The end nodes own half cells whose content also shrinks, so the flux at
    the end node differs from the flux through the first face by
    dx/2 dh/dt (1 % of it here at 100 cells).
    """
    b = 0.01
    x = np.linspace(0.0, b, 101)
    dx = x[1] - x[0]
    h = np.full((1, x.size), SQUEEZE_H)
    h_old = h - SQUEEZE_DH
    dhdt = SQUEEZE_DH / SQUEEZE_DT
    res = reynolds.solve_transient(h, h_old, np.ones_like(h), SQUEEZE_DT, dx, dx, SQUEEZE_MU,
                                   0.0, p_x0=0.0, p_x1=0.0)
    assert res.flux_x[-1] == pytest.approx(-dhdt * b / 2, rel=1e-6)
    assert res.flux_x[0] == pytest.approx(dhdt * b / 2, rel=1e-6)


def _plate_series_load(a, b, source, n_terms=200):
    """Return the load of lap p = -source on the a x b rectangle with p = 0 on the rim."""
    n = np.arange(1, 2 * n_terms, 2, dtype=float)
    series = np.sum(np.tanh(n * math.pi * b / (2 * a)) / n ** 5)
    return source * a ** 3 * b / 12 * (1 - 192 * a / (math.pi ** 5 * b) * series)


def test_squeeze_rectangular_plate_transient_load_matches_series():
    """Plate 30 mm (x) by 10 mm (y), 120 x 40 cells, p = 0 on the rim: W within 0.5 %."""
    a, b = 0.01, 0.03
    x = np.linspace(0.0, b, 121)
    y = np.linspace(0.0, a, 41)
    dx, dy = x[1] - x[0], y[1] - y[0]
    h = np.full((y.size, x.size), SQUEEZE_H)
    h_old = h - SQUEEZE_DH
    dhdt = SQUEEZE_DH / SQUEEZE_DT
    res = reynolds.solve_transient(h, h_old, np.ones_like(h), SQUEEZE_DT, dx, dy, SQUEEZE_MU,
                                   0.0, p_x0=0.0, p_x1=0.0, p_y0=0.0, p_y1=0.0)
    w_num = _trapezoid(_trapezoid(res.p, dx), dy)
    source = 12 * SQUEEZE_MU * (-dhdt) / SQUEEZE_H ** 3
    w_exact = _plate_series_load(a, b, source)
    # a is the short side (y); the 3:1 plate carries ~20 % less than a strip
    assert w_exact < 0.85 * source * a ** 3 * b / 12
    assert w_num == pytest.approx(w_exact, rel=5e-3)
    assert np.all(res.fill == pytest.approx(1.0, abs=1e-9))


def test_separating_strip_with_ends_at_cavitation_pressure_keeps_its_oil():
    """
    Separation with p = p_cav at both ends and u = 0: p = p_cav, fill h = fill_old h_old.

    No pressure gradient can draw oil in, so every interior node keeps its
    content (to 1e-9 relative) and the flux at interior nodes vanishes (to
    1e-9 of h dx/dt). The boundary nodes are flooded half cells whose content
    grows with h, so what flux_x reports there is left to the solver.
    """
    x = np.linspace(0.0, 0.01, 101)
    dx = x[1] - x[0]
    h_old = np.full((1, x.size), SQUEEZE_H)
    h = h_old * 1.25
    res = reynolds.solve_transient(h, h_old, np.ones_like(h), SQUEEZE_DT, dx, dx, SQUEEZE_MU,
                                   0.0, p_x0=0.0, p_x1=0.0, p_cav=0.0)
    _assert_complementarity(res, 0.0, 1e3)
    assert np.max(np.abs(res.p)) <= 1e-6
    assert np.allclose(res.fill[0, 1:-1] * h[0, 1:-1], h_old[0, 1:-1], rtol=1e-9, atol=0.0)
    assert np.max(np.abs(res.flux_x[1:-1])) <= 1e-9 * SQUEEZE_H * dx / SQUEEZE_DT


# --------------------------------------------------------------------------
# 3. Short-bearing (Ocvirk) limit of a journal bearing
# --------------------------------------------------------------------------

JB_R = 0.02
JB_C = 20e-6
JB_EPS = 0.6
JB_MU = 0.02
JB_OMEGA = 200.0
JB_NX = 241
JB_NY = 21


def _ocvirk_components(l_bearing):
    """Return (W_t, W_r) of the half-Sommerfeld short bearing [N]."""
    u = JB_OMEGA * JB_R
    e2 = 1 - JB_EPS ** 2
    w_t = math.pi * JB_MU * u * l_bearing ** 3 * JB_EPS / (4 * JB_C ** 2 * e2 ** 1.5)
    w_r = JB_MU * u * l_bearing ** 3 * JB_EPS ** 2 / (JB_C ** 2 * e2 ** 2)
    return w_t, w_r


def _journal_load(l_over_d, periodic_x, cavitation):
    """Solve the journal bearing; return (load vector (Fc, Fs) [N], result, grid)."""
    l_bearing = l_over_d * 2 * JB_R
    if periodic_x:
        theta = np.arange(JB_NX) * 2 * math.pi / JB_NX
    else:
        theta = np.linspace(0.0, 2 * math.pi, JB_NX)
    y = np.linspace(-l_bearing / 2, l_bearing / 2, JB_NY)
    dx = (theta[1] - theta[0]) * JB_R
    dy = y[1] - y[0]
    h = np.tile(JB_C * (1 + JB_EPS * np.cos(theta)), (JB_NY, 1))
    res = reynolds.solve_steady(h, dx, dy, JB_MU, JB_OMEGA * JB_R, p_x0=0.0, p_x1=0.0,
                                p_y0=0.0, p_y1=0.0, periodic_x=periodic_x, p_cav=0.0,
                                cavitation=cavitation)
    weights = _area_weights(JB_NX, JB_NY, dx, dy, periodic_x)
    f_c = np.sum(res.p * np.cos(theta) * weights)
    f_s = np.sum(res.p * np.sin(theta) * weights)
    return np.array([f_c, f_s]), res, l_bearing


def test_short_bearing_limit_full_film_periodic():
    """
    Periodic x, no cavitation: W/W_Ocvirk,full -> 1 monotonically as L/D -> 0.

    Full Sommerfeld: the load is purely tangential (|F_c| < 1e-6 |F_s|) and
    twice the half-Sommerfeld W_t. L/D = 1/4, 1/8, 1/16 on 240 x 20 cells;
    the ratio must rise towards 1 and be within 1.5 % of it at L/D = 1/16.
    """
    ratios = []
    for l_over_d in (1 / 4, 1 / 8, 1 / 16):
        load, res, l_bearing = _journal_load(l_over_d, periodic_x=True, cavitation=False)
        w_t, _ = _ocvirk_components(l_bearing)
        assert abs(load[0]) <= 1e-6 * abs(load[1])
        ratios.append(abs(load[1]) / (2 * w_t))
    assert ratios[0] < ratios[1] < ratios[2] <= 1.0 + 5e-3
    assert ratios[2] == pytest.approx(1.0, abs=1.5e-2)


def test_short_bearing_limit_half_sommerfeld_with_groove_and_cavitation():
    """
    Cavitation on, flooded axial groove at theta = 0: W/W_Ocvirk -> 1 as L/D -> 0.

    A mass-conserving solver needs an oil supply to reach the half-Sommerfeld
    limit: with periodic x and p = p_cav at the bearing ends nothing can flow
    into the cavity, so the oil lost from the sides in the pressure zone is
    never replaced. The groove (x ends at p = 0 = p_cav, inflow flooded) is
    that supply. W = |(F_c, F_s)| against the issue's formula at L/D = 1/4,
    1/8, 1/16 (240 x 20 cells): monotone towards 1, within 2 % at 1/16, and
    the attitude of the load within 2 degrees of atan(W_t/W_r).
    """
    ratios = []
    for l_over_d in (1 / 4, 1 / 8, 1 / 16):
        load, res, l_bearing = _journal_load(l_over_d, periodic_x=False, cavitation=True)
        w_t, w_r = _ocvirk_components(l_bearing)
        w_issue = (JB_MU * JB_OMEGA * JB_R * l_bearing ** 3 / (4 * JB_C ** 2) * JB_EPS
                   / (1 - JB_EPS ** 2) ** 2
                   * math.sqrt(math.pi ** 2 * (1 - JB_EPS ** 2) + 16 * JB_EPS ** 2))
        assert math.hypot(w_t, w_r) == pytest.approx(w_issue, rel=1e-12)
        _assert_complementarity(res, 0.0, res.p.max())
        assert _cavity(res).any()
        ratios.append(np.hypot(*load) / w_issue)
        if l_over_d == 1 / 16:
            attitude = math.degrees(math.atan2(abs(load[1]), abs(load[0])))
            assert attitude == pytest.approx(math.degrees(math.atan2(w_t, w_r)), abs=2.0)
    assert ratios[0] < ratios[1] < ratios[2] <= 1.0 + 5e-3
    assert ratios[2] == pytest.approx(1.0, abs=2e-2)


# --------------------------------------------------------------------------
# 4. Almqvist et al. 2014 pocketed pad (incompressible JFO)
# --------------------------------------------------------------------------

POCKET_L = 20e-3
POCKET_A, POCKET_B = 2e-3, 5e-3
POCKET_H1, POCKET_H2 = 1e-6, 10e-6
POCKET_U = 1.0
POCKET_MU = 0.01
POCKET_P_CAV = 50e3
POCKET_P_AMB = 100e3


def _pocket_analytic():
    """Return the JFO solution (q, fill, p_max, cavity end) of the pocketed pad."""
    g1 = POCKET_H1 ** 3 / (12 * POCKET_MU)
    q = POCKET_U * POCKET_H1 / 2 + g1 * (POCKET_P_AMB - POCKET_P_CAV) / POCKET_A
    fill = 2 * q / (POCKET_U * POCKET_H2)
    p_max = POCKET_P_AMB + (q - POCKET_U * POCKET_H1 / 2) / g1 * (POCKET_L - POCKET_B)
    dpdx = (POCKET_U * POCKET_H2 / 2 - q) * 12 * POCKET_MU / POCKET_H2 ** 3
    x_end = POCKET_B - (p_max - POCKET_P_CAV) / dpdx
    return q, fill, p_max, x_end


def _pocket_film(nx):
    """Return (x, h) of the pad: h2 at nodes strictly inside (a, b), h1 elsewhere."""
    x = np.linspace(0.0, POCKET_L, nx)
    inside = (x > POCKET_A + 1e-12) & (x < POCKET_B - 1e-12)
    return x, np.where(inside, POCKET_H2, POCKET_H1)[None, :]


def _solve_pocket(nx=1001):
    x, h = _pocket_film(nx)
    res = reynolds.solve_steady(h, x[1] - x[0], x[1] - x[0], POCKET_MU, POCKET_U,
                                p_x0=POCKET_P_AMB, p_x1=POCKET_P_AMB, p_cav=POCKET_P_CAV)
    return x, h, res


def test_pocketed_pad_matches_almqvist_2014():
    """
    Almqvist et al. 2014 pocket at dx = 0.02 mm (1001 nodes).

    Published: cavity 2.000-4.213 mm, fill 0.10004, p_max 475.0 kPa at 5 mm,
    flux 5.0021e-7 m^2/s. Cavity ends within 2 dx; p_max within 0.5 % and its
    position within 2 dx; fill in the cavity within 1e-4 relative; flux within
    1e-5 relative (that is 2.4 % of its Poiseuille part, 2.1e-10 m^2/s).
    """
    q, fill, p_max, x_end = _pocket_analytic()
    # the reading of the geometry reproduces the published numbers
    assert q == pytest.approx(5.0021e-7, abs=0.5e-11)
    assert fill == pytest.approx(0.10004, abs=0.5e-5)
    assert p_max == pytest.approx(475.0e3, abs=50.0)
    assert x_end == pytest.approx(4.213e-3, abs=0.5e-6)

    x, h, res = _solve_pocket()
    dx = x[1] - x[0]
    p = res.p[0]
    cavity = _cavity(res)[0]
    assert cavity.any()
    cav_x = x[cavity]
    assert cav_x.min() == pytest.approx(POCKET_A, abs=2 * dx)
    assert cav_x.max() == pytest.approx(x_end, abs=2 * dx)
    assert np.all(cavity[(x > POCKET_A + 2 * dx) & (x < x_end - 2 * dx)])
    core = (x > POCKET_A + 3 * dx) & (x < x_end - 3 * dx)
    assert np.allclose(res.fill[0, core], fill, rtol=1e-4, atol=0.0)
    assert p.max() == pytest.approx(p_max, rel=5e-3)
    assert x[np.argmax(p)] == pytest.approx(POCKET_B, abs=2 * dx)
    assert np.allclose(res.flux_x, q, rtol=1e-5, atol=0.0)
    _assert_complementarity(res, POCKET_P_CAV, p_max)


# --------------------------------------------------------------------------
# 5. Mass conservation across rupture and reformation
# --------------------------------------------------------------------------

def test_steady_flux_is_constant_across_rupture_and_reformation_1d():
    """Pocketed pad: flux_x varies along x by less than 1e-6 of its mean."""
    x, h, res = _solve_pocket()
    q = np.asarray(res.flux_x)
    assert q.shape == (x.size,)
    assert _cavity(res).any() and not _cavity(res)[0, -1]
    assert np.ptp(q) <= 1e-6 * abs(q.mean())


def test_steady_flux_is_constant_across_rupture_and_reformation_2d():
    """
    Rectangular pocket in a 20 x 10 mm pad, zero-gradient sides: mean flux_x constant.

    No oil leaves through the sides, so the y-averaged flux is the same at
    every x to 1e-6 relative, although the pocket cavitates and refills.
    """
    nx, ny = 201, 21
    x = np.linspace(0.0, 0.02, nx)
    y = np.linspace(0.0, 0.01, ny)
    in_x = (x > 5e-3 + 1e-12) & (x < 10e-3 - 1e-12)
    in_y = (y > 3e-3 + 1e-12) & (y < 7e-3 - 1e-12)
    h = np.where(np.outer(in_y, in_x), POCKET_H2, POCKET_H1)
    res = reynolds.solve_steady(h, x[1] - x[0], y[1] - y[0], POCKET_MU, POCKET_U,
                                p_x0=POCKET_P_AMB, p_x1=POCKET_P_AMB, p_cav=POCKET_P_CAV)
    _assert_complementarity(res, POCKET_P_CAV, res.p.max())
    cavity = _cavity(res)
    assert cavity.any()
    assert not cavity[:, x > 10e-3].any()
    q = np.asarray(res.flux_x)
    assert q.shape == (nx,)
    assert np.ptp(q) <= 1e-6 * abs(q.mean())


TR_L = 20e-3
TR_NX = 401
TR_P_AMB = 100e3
TR_P_CAV = 0.0


def _content(fill, h, dx):
    """Return the oil volume per unit width, sum(fill h cell) with half end cells."""
    return float(np.sum(fill * h * _area_weights(h.shape[1], 1, dx, 1.0)))


def _balance_error(res, h, h_old, fill_old, dt, dx):
    """Return (content change, dt * net inflow) of one backward-Euler step."""
    change = _content(res.fill, h, dx) - _content(fill_old, h_old, dx)
    inflow = dt * (res.flux_x[0] - res.flux_x[-1])
    return change, inflow, dt * max(abs(res.flux_x[0]), abs(res.flux_x[-1]))


def _opening_pocket(depth):
    """Return h of a 1 um pad with a pocket of the given extra depth on 5-15 mm."""
    x = np.linspace(0.0, TR_L, TR_NX)
    inside = (x > 5e-3 + 1e-12) & (x < 15e-3 - 1e-12)
    return np.where(inside, POCKET_H1 + depth, POCKET_H1)[None, :]


def _moving_pocket(step, dx):
    """
    Return h of a 1 um pad whose surface, moving at +x, carries a 9 um pocket.

    The pocket spans 3 mm, starts at 4 mm, and moves one node per step.
    """
    x = np.linspace(0.0, TR_L, TR_NX)
    start = 4e-3 + step * dx
    inside = (x > start + 1e-12) & (x < start + 3e-3 - 1e-12)
    return np.where(inside, POCKET_H1 + 9e-6, POCKET_H1)[None, :]


@pytest.mark.parametrize('u', [0.0, 1.0])
def test_transient_content_change_equals_boundary_inflow_opening_pocket(u):
    """
    A pocket deepening from 2 to 2.2 um in 0.1 s cavitates; one step balances to 1e-6.

    Change of sum(fill h cell) = dt (flux_x[0] - flux_x[-1]) within 1e-6 of
    the larger of the change and dt times the boundary throughput.
    """
    dx = TR_L / (TR_NX - 1)
    h_old = _opening_pocket(2e-6)
    start = reynolds.solve_steady(h_old, dx, dx, POCKET_MU, u, p_x0=TR_P_AMB, p_x1=TR_P_AMB,
                                  p_cav=TR_P_CAV)
    h = _opening_pocket(2.2e-6)
    dt = 0.1
    res = reynolds.solve_transient(h, h_old, start.fill, dt, dx, dx, POCKET_MU, u,
                                   p_x0=TR_P_AMB, p_x1=TR_P_AMB, p_cav=TR_P_CAV)
    _assert_complementarity(res, TR_P_CAV, TR_P_AMB)
    assert _cavity(res).any()
    change, inflow, throughput = _balance_error(res, h, h_old, start.fill, dt, dx)
    assert inflow > 0.0
    assert abs(change - inflow) <= 1e-6 * max(abs(change), throughput)


def test_transient_content_balance_holds_over_several_steps():
    """
    A pocket on the moving surface, 12 steps of dt = dx/u, then 8 steps closing.

    Each step and the whole run balance the oil content against the
    boundary fluxes to 1e-6 relative; the cavity changes size on the way.
    """
    dx = TR_L / (TR_NX - 1)
    u = 1.0
    dt = dx / u
    h_old = _moving_pocket(0, dx)
    state = reynolds.solve_steady(h_old, dx, dx, POCKET_MU, u, p_x0=TR_P_AMB, p_x1=TR_P_AMB,
                                  p_cav=TR_P_CAV)
    fill_old = state.fill
    content_0 = _content(fill_old, h_old, dx)
    total_inflow = 0.0
    cavity_sizes = [int(_cavity(state).sum())]
    films = [_moving_pocket(step, dx) for step in range(1, 13)]
    closing = films[-1]
    for k in range(1, 9):
        closing = POCKET_H1 + (closing - POCKET_H1) * 0.7
        films.append(closing)
    for h in films:
        res = reynolds.solve_transient(h, h_old, fill_old, dt, dx, dx, POCKET_MU, u,
                                       p_x0=TR_P_AMB, p_x1=TR_P_AMB, p_cav=TR_P_CAV)
        _assert_complementarity(res, TR_P_CAV, max(TR_P_AMB, res.p.max()))
        change, inflow, throughput = _balance_error(res, h, h_old, fill_old, dt, dx)
        assert abs(change - inflow) <= 1e-6 * max(abs(change), throughput)
        total_inflow += inflow
        cavity_sizes.append(int(_cavity(res).sum()))
        h_old, fill_old = h, res.fill
    total_change = _content(fill_old, h_old, dx) - content_0
    scale = max(abs(total_change), dt * u * POCKET_H1 / 2 * len(films))
    assert abs(total_change - total_inflow) <= 1e-6 * scale
    assert max(cavity_sizes) > 0
    assert len(set(cavity_sizes)) > 2


# --------------------------------------------------------------------------
# 6. Sign of U
# --------------------------------------------------------------------------

SIGN_P_AMB = 100e3


def test_film_converging_in_drag_direction_builds_positive_pressure():
    """With u > 0 over a film converging in +x: p - p_amb >= 0, peak 1/4 within 0.5 %."""
    x, h, res = _solve_slider(240, u=SLIDER_U, p_amb=SIGN_P_AMB)
    rise = res.p[0] - SIGN_P_AMB
    assert rise.min() >= -1e-9 * _slider_scale()
    assert rise.max() / _slider_scale() == pytest.approx(SLIDER_PMAX, rel=5e-3)


def test_reversed_sliding_without_cavitation_negates_the_pressure():
    """Cavitation off: p(-u) - p_amb = -(p(u) - p_amb) to 1e-9 of the pressure scale."""
    x, h, fwd = _solve_slider(240, u=SLIDER_U, p_amb=SIGN_P_AMB, cavitation=False)
    x, h, rev = _solve_slider(240, u=-SLIDER_U, p_amb=SIGN_P_AMB, cavitation=False)
    assert rev.p.min() < 0.0
    assert np.max(np.abs((rev.p - SIGN_P_AMB) + (fwd.p - SIGN_P_AMB))) \
        <= 1e-9 * _slider_scale()


def test_reversed_sliding_with_cavitation_forms_a_cavity_above_p_cav():
    """Cavitation on, u < 0 (film diverging in the drag direction): a cavity, p >= p_cav."""
    x, h, rev = _solve_slider(240, u=-SLIDER_U, p_amb=SIGN_P_AMB, cavitation=True)
    _assert_complementarity(rev, 0.0, _slider_scale())
    assert _cavity(rev).sum() > 10
    assert rev.p.max() <= SIGN_P_AMB * (1 + 1e-9)
    assert np.ptp(rev.flux_x) <= 1e-6 * abs(rev.flux_x).max()
    assert np.all(rev.flux_x < 0.0)


def test_reversed_sliding_with_ends_at_p_cav_transports_the_inlet_film():
    """
    With u < 0, p = p_cav at both ends: all cavitated, fill = h(B)/h(x) within 1 %.

    The flooded inlet is the last column; with no pressure gradient the
    Couette flux u h fill/2 is constant, so fill h carries the inlet film
    (240 cells). The outlet node (first column) is a boundary node, its fill is not checked.
    """
    x, h, rev = _solve_slider(240, u=-SLIDER_U, p_amb=0.0, cavitation=True)
    _assert_complementarity(rev, 0.0, _slider_scale())
    assert np.max(np.abs(rev.p)) <= 1e-6 * _slider_scale()
    expected = SLIDER_H_OUT / h[0]
    assert np.allclose(rev.fill[0, 1:], expected[1:], rtol=1e-2, atol=0.0)
    assert rev.flux_x.mean() == pytest.approx(-SLIDER_U * SLIDER_H_OUT / 2, rel=1e-2)
