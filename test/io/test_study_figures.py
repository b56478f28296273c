"""The study's figures drawn on a StudyPool's workers equal those drawn in this process."""

import json
from xml.etree import ElementTree

import numpy as np

from skirt_ros.study import plots
from skirt_ros.study.execute import StudyPool

DESCRIPTION = '{http://purl.org/dc/elements/1.1/}description'


def _curves():
    """Two made-up oils over a cycle: every series a crank-angle figure draws."""
    phi = np.arange(0.0, 720.0, 5.0)
    curves = []
    for k, label in enumerate(('SAE-20', 'SAE-50')):
        wave = 1.0 + 0.5 * np.sin(np.radians(phi) * (k + 1))
        series = {name: wave * (k + 1) for names in plots.CRANK_ANGLE_FIGURES.values()
                  for name in names}
        series['crank_angle_deg'] = phi
        curves.append((label, series))
    return curves


def _queue(out):
    """Queue two crank-angle figures into out; return the jobs and the files they write."""
    jobs = plots.FigureJobs()
    files = []
    for stem in ('moft', 'eccentricities'):
        files += jobs.add(plots.crank_angle_figure,
                          (plots.CRANK_ANGLE_FIGURES[stem], _curves(), 'made-up'),
                          out / f'{stem}.png')
    return jobs, files


def _svg_description(path):
    """Return the figure description an SVG carries."""
    root = ElementTree.parse(path).getroot()
    return json.loads(root.find(f'.//{DESCRIPTION}').text)


def test_figures_on_pool_workers_equal_those_drawn_here(tmp_path):
    here, there = tmp_path / 'here', tmp_path / 'pool'
    here.mkdir()
    there.mkdir()
    jobs, files_here = _queue(here)
    assert not any(f.exists() for f in files_here)   # queued, not drawn yet
    jobs.run()
    pool = StudyPool(2)
    try:
        jobs, files_there = _queue(there)
        jobs.run(pool)
    finally:
        pool.close()
    assert [f.name for f in files_here] == [f.name for f in files_there]
    assert len(files_here) == 4
    for a, b in zip(files_here, files_there):
        if a.suffix == '.png':
            # Agg draws the same pixels and the same description in any process.
            assert a.read_bytes() == b.read_bytes()
        else:
            assert _svg_description(a) == _svg_description(b)
            assert _svg_description(a)['axes'][0]['lines'] == ['SAE-20', 'SAE-50']
