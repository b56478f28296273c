"""Stribeck regimes: classification by contact share, and the placing of the band edges."""

import math

import numpy as np
import pytest

from skirt_ros.study import stribeck


def test_regimes_follow_the_contact_share_of_the_load():
    share = stribeck.contact_share([0.0, 0.5, 5.0, 95.0, 3.0], [100.0, 100.0, 100.0, 100.0, 0.0])
    np.testing.assert_array_equal(share, [0.0, 0.005, 0.05, 0.95, 0.0])
    assert list(stribeck.classify(share)) == ['hydrodynamic', 'hydrodynamic', 'mixed',
                                              'boundary', 'hydrodynamic']


def test_separable_regimes_get_edges_between_their_neighbouring_points():
    s = [1e-5, 2e-5, 1e-4, 3e-4, 1e-3, 2e-3]
    regimes = ['boundary', 'boundary', 'mixed', 'mixed', 'hydrodynamic', 'hydrodynamic']
    edges = stribeck.band_edges(s, regimes)
    assert edges['boundary_mixed'] == pytest.approx(math.sqrt(2e-5 * 1e-4))
    assert edges['mixed_hydrodynamic'] == pytest.approx(math.sqrt(3e-4 * 1e-3))
    assert edges['misclassified_steps'] == 0
    bands = stribeck.bands(edges, 1e-6, 1e-2)
    assert [b[0] for b in bands] == list(stribeck.REGIMES)
    assert bands[0][1] == 1e-6 and bands[-1][2] == 1e-2
    assert bands[0][2] == bands[1][1] and bands[1][2] == bands[2][1]


def test_overlap_places_the_edge_where_fewest_steps_are_on_the_wrong_side():
    # One boundary step sits among the mixed ones: the edge stays below the mixed group
    # and that one step is counted as misclassified.
    s = [1e-5, 2e-5, 3e-5, 1e-4, 2e-4, 2.5e-4, 3e-4]
    regimes = ['boundary'] * 3 + ['mixed', 'mixed', 'boundary', 'mixed']
    t, errors = stribeck.threshold(s, [r != 'boundary' for r in regimes])
    assert t == pytest.approx(math.sqrt(3e-5 * 1e-4)) and errors == 1
    edges = stribeck.band_edges(s, regimes)
    assert edges['boundary_mixed'] == t and edges['misclassified_steps'] == 1
    assert list(stribeck.band_of(s, edges)) == ['boundary'] * 3 + ['mixed'] * 4


def test_missing_regimes_have_no_band():
    s = [1e-6, 1e-5, 1e-4]
    edges = stribeck.band_edges(s, ['mixed', 'hydrodynamic', 'hydrodynamic'])
    assert edges['boundary_mixed'] == 0.0
    assert [b[0] for b in stribeck.bands(edges, 1e-7, 1e-3)] == ['mixed', 'hydrodynamic']
    edges = stribeck.band_edges(s, ['mixed'] * 3)
    assert (edges['boundary_mixed'], edges['mixed_hydrodynamic']) == (0.0, math.inf)
    assert stribeck.bands(edges, 1e-7, 1e-3) == [('mixed', 1e-7, 1e-3)]


def test_only_positive_finite_points_are_plotted():
    keep = stribeck.plottable([0.0, 1e-5, math.inf, 2e-5], [0.1, 0.1, 0.1, 0.0])
    assert list(keep) == [False, True, False, False]
