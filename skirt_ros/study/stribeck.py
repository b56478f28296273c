"""
Lubrication regimes of the Stribeck study, and where their bands lie on the Stribeck axis.

Each step is classified by the share of the skirt's normal load that the waviness
contact carries, psi = contact_load_n / normal_load_n: hydrodynamic below 1 %,
boundary above 90 %, mixed in between. The bands on the Stribeck axis are then
placed where they separate those classes best: each edge is the Stribeck number
that misclassifies the fewest steps of all oils (a one-dimensional threshold,
placed at the geometric mean of the two neighbouring points).
"""

import math

import numpy as np

REGIMES = ('boundary', 'mixed', 'hydrodynamic')
HYDRODYNAMIC_MAX_SHARE = 0.01
BOUNDARY_MIN_SHARE = 0.9


def contact_share(contact_load_n, normal_load_n):
    """Return psi = contact load / normal load per step (0 where the skirt is unloaded)."""
    contact = np.asarray(contact_load_n, dtype=float)
    normal = np.asarray(normal_load_n, dtype=float)
    share = np.zeros_like(normal)
    loaded = normal > 0.0
    share[loaded] = contact[loaded] / normal[loaded]
    return share


def classify(share):
    """Return the regime name of every step from its contact share psi."""
    share = np.asarray(share, dtype=float)
    names = np.full(share.shape, 'mixed', dtype=object)
    names[share < HYDRODYNAMIC_MAX_SHARE] = 'hydrodynamic'
    names[share > BOUNDARY_MIN_SHARE] = 'boundary'
    return names


def plottable(stribeck_number, friction_coefficient):
    """Return the mask of steps that have a place on a log Stribeck plot (0 < both < inf)."""
    s = np.asarray(stribeck_number, dtype=float)
    f = np.asarray(friction_coefficient, dtype=float)
    return np.isfinite(s) & np.isfinite(f) & (s > 0.0) & (f > 0.0)


def threshold(values, is_upper):
    """
    Return (t, errors): the t that best splits values into below (False) and above (True).

    errors counts the points on the wrong side. t = 0 when every point is best taken as
    above, inf when every point is best taken as below; otherwise t is the geometric
    mean of the two points beside the cut (the middle cut of equally good ones).
    """
    values = np.asarray(values, dtype=float)
    is_upper = np.asarray(is_upper, dtype=bool)
    order = np.argsort(values, kind='stable')
    v, up = values[order], is_upper[order]
    # errors[k]: cut before sorted point k (k = 0 .. n); lower points at or after the
    # cut plus upper points before it.
    lower_after = np.concatenate([np.cumsum((~up)[::-1])[::-1], [0]])
    upper_before = np.concatenate([[0], np.cumsum(up)])
    errors = lower_after + upper_before
    best = np.flatnonzero(errors == errors.min())
    k = int(best[len(best) // 2])
    if k == 0:
        return 0.0, int(errors[k])
    if k == v.size:
        return math.inf, int(errors[k])
    return math.sqrt(v[k - 1] * v[k]), int(errors[k])


def band_of(stribeck_number, edges):
    """Return the regime band each Stribeck number falls in (edges of band_edges)."""
    s = np.asarray(stribeck_number, dtype=float)
    names = np.full(s.shape, 'mixed', dtype=object)
    names[s < edges['boundary_mixed']] = 'boundary'
    names[s >= edges['mixed_hydrodynamic']] = 'hydrodynamic'
    return names


def band_edges(stribeck_number, regimes):
    """
    Return the edges {'boundary_mixed', 'mixed_hydrodynamic'} and 'misclassified_steps'.

    An edge of 0 or inf means the band below or above it is empty; misclassified_steps
    counts the steps whose band is not their own regime.
    """
    s = np.asarray(stribeck_number, dtype=float)
    regimes = np.asarray(regimes, dtype=object)
    low, _ = threshold(s, regimes != 'boundary')
    high, _ = threshold(s, regimes == 'hydrodynamic')
    edges = {'boundary_mixed': low, 'mixed_hydrodynamic': max(high, low)}
    edges['misclassified_steps'] = int(np.sum(band_of(s, edges) != regimes))
    return edges


def bands(edges, x_min, x_max):
    """Return [(regime, left, right)] of the non-empty bands between x_min and x_max."""
    cuts = [x_min, edges['boundary_mixed'], edges['mixed_hydrodynamic'], x_max]
    cuts = [min(max(c, x_min), x_max) for c in cuts]
    return [(name, left, right) for name, left, right in zip(REGIMES, cuts, cuts[1:])
            if right > left]
