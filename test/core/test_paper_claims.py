"""
Kellaci et al. (2010): Table 3's trends and the text's claims, on a coarse grid.

The claim checks of study/claims.py are first proven on made-up series whose
answer is known by hand; then the three oils run on a coarse grid with the default
model (elastic skirt on) and every claim that docs/PAPER.md reports as holding is
asserted. The claims it reports as not holding are strict xfails: if a change makes
one hold, the test fails and the document must be updated.
"""

import numpy as np
import pytest

from skirt_ros.core.pressure_model import CylinderPressureModel
from skirt_ros.core.runner import run_cycles
from skirt_ros.io.config_file import load_sim_config
from skirt_ros.study import claims
from skirt_ros.study.table3 import PAPER_TABLE3
from skirt_ros.study.table3 import side_by_side

OILS = ('SAE-20', 'SAE-30', 'SAE-50')
# Coarse but the same trends as the default grid (docs/PAPER.md, "Tests").
COARSE = ('grid.n_axial=16', 'grid.n_circumferential=6')
CYCLES = 4


def test_trends_are_strictly_monotone_checks():
    rising = {'SAE-20': {'min_moft_m': 1.0, 'max_hydrodynamic_pressure_pa': 3.0,
                         'mean_power_loss_w': 1.0},
              'SAE-30': {'min_moft_m': 2.0, 'max_hydrodynamic_pressure_pa': 2.0,
                         'mean_power_loss_w': 2.0},
              'SAE-50': {'min_moft_m': 3.0, 'max_hydrodynamic_pressure_pa': 1.0,
                         'mean_power_loss_w': 2.0}}
    assert [c.holds for c in claims.trend_claims(rising)] == [True, True, False]


def test_contact_share_is_the_contact_part_of_the_friction_work():
    phi = np.arange(0.0, 720.0, 5.0)
    speed = np.where(phi < 360.0, 2.0, -1.0)
    contact = np.where((phi >= 360.0) & (phi <= 400.0), 3.0, 0.0)
    series = {'crank_angle_deg': phi, 'piston_speed_m_s': speed,
              'contact_friction_force_n': contact, 'friction_force_n': contact + 1.0}
    # work: contact 9 steps x 3 N x 1 m/s; total 72 x 1 x 2 + 72 x 1 x 1 + 27
    assert claims.contact_share(series) == pytest.approx(27.0 / (144.0 + 72.0 + 27.0))
    assert claims.contact_share(series, (400.0, 700.0)) == pytest.approx(3.0 / 243.0)


def test_cavitated_share_counts_the_nodes_of_one_land():
    fill = np.ones((1, 4, 6))
    fill[0, :2, :3] = 0.5   # two rows of the thrust land
    fill[0, 3, 5] = 0.99    # one node of the anti-thrust land
    fields = {'fill_fraction': fill}
    assert claims.cavitated_share(fields, 0, 'thrust') == pytest.approx(6 / 12)
    assert claims.cavitated_share(fields, 0, 'anti-thrust') == pytest.approx(1 / 12)


def test_side_by_side_is_the_relative_error_to_table_3():
    ours = {oil: {k: 1.2 * v for k, v in figures.items()} for oil, figures in
            PAPER_TABLE3.items()}
    rows = side_by_side(ours)
    assert len(rows) == 9
    assert all(r['relative_error'] == pytest.approx(0.2) and r['within_goal'] for r in rows)


@pytest.fixture(scope='module')
def runs():
    """Run the three oils: default model (elastic), coarse grid, CYCLES cycles each."""
    out = {}
    for oil in OILS:
        config = load_sim_config(None, list(COARSE) + [f'oil.name={oil}'])
        assert config.elastic.enabled
        result = run_cycles(config, CylinderPressureModel(config.engine, config.pressure_model),
                            cycles=CYCLES)
        steps = result.last_cycle
        series = {name: np.array([getattr(s, name) for s in steps]) for name in (
            'crank_angle_deg', 'moft_m', 'max_hydrodynamic_pressure_pa', 'contact_load_n',
            'viscosity_pa_s', 'piston_speed_m_s', 'friction_force_n',
            'contact_friction_force_n')}
        fields = {'crank_angle_deg': series['crank_angle_deg'],
                  'fill_fraction': np.stack([s.fill_fraction for s in steps])}
        out[oil] = {'summary': vars(result.cycles[-1]), 'series': series, 'fields': fields,
                    'wave_height_m': config.contact.wave_height_m}
    return out


def _summaries(runs):
    return {oil: r['summary'] for oil, r in runs.items()}


def test_moft_rises_and_power_loss_rises_with_viscosity(runs):
    """Table 3's MOFT and power-loss trends (docs/PAPER.md: they hold on every grid)."""
    moft, _, power = claims.trend_claims(_summaries(runs))
    assert moft.holds, moft.ours
    assert power.holds, power.ours


def test_viscosity_varies_about_two_times_between_tdc_and_bdc(runs):
    claim = claims.viscosity_ratio_claim({o: r['series'] for o, r in runs.items()})
    assert claim.holds, claim.ours


def test_contact_is_mainly_at_360_to_400_deg(runs):
    for claim in claims.contact_claims({o: r['series'] for o, r in runs.items()},
                                       runs['SAE-30']['wave_height_m']):
        assert claim.holds, claim.ours


def test_cavitation_is_anti_thrust_at_345_and_thrust_at_560_deg(runs):
    for claim in claims.cavitation_side_claims({o: r['fields'] for o, r in runs.items()}):
        assert claim.holds, claim.ours


def test_cavitated_zone_shrinks_from_sae20_to_sae30(runs):
    claim = claims.cavitation_viscosity_claim({o: r['fields'] for o, r in runs.items()})
    assert claim.holds, claim.ours


NOT_REPRODUCED = ('docs/PAPER.md: the peak pressures of the three oils lie within a few % '
                  'of each other; on this coarse grid SAE-20 peaks below SAE-30')


@pytest.mark.xfail(strict=True, reason=NOT_REPRODUCED)
def test_max_pressure_falls_with_viscosity(runs):
    claim = claims.trend_claims(_summaries(runs))[1]
    assert claim.holds, claim.ours


@pytest.mark.xfail(strict=True, reason=NOT_REPRODUCED)
def test_sae50_to_sae20_raises_the_max_pressure_by_about_half(runs):
    claim = claims.sae50_to_sae20_claims(_summaries(runs))[2]
    assert claim.holds, claim.ours
