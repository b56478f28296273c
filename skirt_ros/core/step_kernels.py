"""
Compiled arithmetic of one stepper trial: film, loads, their derivatives, shear sums.

Each is a few sums over the skirt nodes that numpy would spread over many
small calls; the stepper evaluates them several times per sub-step.
"""

from numba import njit
import numpy as np


@njit(cache=True, nogil=True, error_model='numpy')
def all_finite(a):
    """np.all(np.isfinite(a)) without its temporary array (the stepper asks per trial)."""
    for v in a.flat:
        if not np.isfinite(v):
            return False
    return True


@njit(cache=True, nogil=True, error_model='numpy')
def all_positive(a):
    """np.all(a > 0.0) without its temporary array."""
    for v in a.flat:
        if not v > 0.0:
            return False
    return True


@njit(cache=True, nogil=True, error_model='numpy')
def film_m(h_base, x, g):
    """Film h = h_base + sum_j x_j g_j [m]."""
    h = h_base.copy()
    n_s, n_c = h.shape
    for k in range(x.shape[0]):     # in place: no temporary array per film
        x_k = x[k]
        for i in range(n_s):
            for j in range(n_c):
                h[i, j] += x_k * g[k, i, j]
    return h


@njit(cache=True, nogil=True, error_model='numpy')
def film_change_ratio(delta, g, h):
    """
    Largest |sum_j delta_j g_j| / h over the nodes: the relative film change of a step.

    Infinite where h <= 0: relative to no gap, any change is too large.
    """
    n_s, n_c = h.shape
    ratio = 0.0
    for i in range(n_s):
        for j in range(n_c):
            dh = 0.0
            for k in range(delta.shape[0]):
                dh += delta[k] * g[k, i, j]
            if not h[i, j] > 0.0:
                if dh != 0.0:
                    return np.inf
                continue
            ratio = max(ratio, abs(dh) / h[i, j])
    return ratio


@njit(cache=True, nogil=True, error_model='numpy')
def pressure_loads(p, p_c, w_force, w_moment):
    """Lateral force [N] and moment [N m] of the normal pressure p + p_c on the skirt."""
    force, moment = 0.0, 0.0
    n_s, n_c = p.shape
    for i in range(n_s):
        for j in range(n_c):
            total = p[i, j] + p_c[i, j]
            force += w_force[i, j] * total
            moment += w_moment[i, j] * total
    return force, moment


@njit(cache=True, nogil=True, error_model='numpy')
def load_derivatives(dp, dpc_dh, g, w_force, w_moment):
    """d(force, moment)/d x_j of the pressure loads: film part dp_j plus contact dP_c/dh g_j."""
    n_x = g.shape[0]
    n_s, n_c = dpc_dh.shape
    out = np.zeros((2, n_x))
    # Two films at a time in local sums: four independent chains (each film's sums keep
    # the order of one film at a time, so the result is the same to the last bit).
    for k in range(0, n_x - 1, 2):
        f0, m0, f1, m1 = 0.0, 0.0, 0.0, 0.0
        for i in range(n_s):
            for j in range(n_c):
                d0 = dp[k, i, j] + dpc_dh[i, j] * g[k, i, j]
                d1 = dp[k + 1, i, j] + dpc_dh[i, j] * g[k + 1, i, j]
                f0 += w_force[i, j] * d0
                m0 += w_moment[i, j] * d0
                f1 += w_force[i, j] * d1
                m1 += w_moment[i, j] * d1
        out[0, k], out[1, k], out[0, k + 1], out[1, k + 1] = f0, m0, f1, m1
    if n_x % 2:
        k = n_x - 1
        f0, m0 = 0.0, 0.0
        for i in range(n_s):
            for j in range(n_c):
                d0 = dp[k, i, j] + dpc_dh[i, j] * g[k, i, j]
                f0 += w_force[i, j] * d0
                m0 += w_moment[i, j] * d0
        out[0, k], out[1, k] = f0, m0
    return out


@njit(cache=True, nogil=True, error_model='numpy')
def shear_sums(p, theta, h, p_c, mu_pa_s, u_liner, contact_shear_per_pa, wf_force, wf_moment,
               dy):
    """
    Film and contact friction force and their moment from the shear on the skirt.

    Film shear on the skirt, +y: mu u theta / h - (h / 2) dp/dy (the Couette part
    scaled by the fill fraction, mu_pa_s the node's viscosity); contact shear:
    contact_shear_per_pa * P_c.
    dp/dy is its mean over each node's cell (half cells at the two ends): central inside,
    first-order one-sided at the ends, as friction.axial_pressure_gradient_pa_m.
    Returns (film force, contact force, total moment).
    """
    n_s, n_c = p.shape
    f_h, f_c, m_f = 0.0, 0.0, 0.0
    for i in range(n_s):
        for j in range(n_c):
            if i == 0:
                dp_dy = (p[1, j] - p[0, j]) / dy
            elif i == n_s - 1:
                dp_dy = (p[i, j] - p[i - 1, j]) / dy
            else:
                dp_dy = (p[i + 1, j] - p[i - 1, j]) / (2.0 * dy)
            tau_h = mu_pa_s[i, j] * u_liner / h[i, j] * theta[i, j] - 0.5 * h[i, j] * dp_dy
            tau_c = contact_shear_per_pa * p_c[i, j]
            f_h += wf_force[i, j] * tau_h
            f_c += wf_force[i, j] * tau_c
            m_f += wf_moment[i, j] * (tau_h + tau_c)
    return f_h, f_c, m_f


@njit(cache=True, nogil=True, error_model='numpy')
def field_summary(h, p, p_c, theta, node_area_m2):
    """
    One pass over a step's fields for its scalar results.

    Returns (contact load, normal load, cavitated area) over the nodes given
    (one side of the thrust plane; the caller doubles them) and (min h, max p,
    max p_c).
    """
    contact, normal, cavitated = 0.0, 0.0, 0.0
    h_min, p_max, pc_max = np.inf, -np.inf, -np.inf
    n_s, n_c = h.shape
    for i in range(n_s):
        for j in range(n_c):
            a = node_area_m2[i, j]
            contact += p_c[i, j] * a
            normal += (p[i, j] + p_c[i, j]) * a
            if theta[i, j] < 1.0:
                cavitated += a
            h_min = min(h_min, h[i, j])
            p_max = max(p_max, p[i, j])
            pc_max = max(pc_max, p_c[i, j])
    return contact, normal, cavitated, h_min, p_max, pc_max
