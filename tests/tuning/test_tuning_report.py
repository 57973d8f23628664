"""The report's Controller settings section shows the tune table and the seed controllers."""

from __future__ import annotations

import warnings

from logtool.errors import LogImportWarning
from logtool.io import open_log
from logtool.tuning.plan import tuning_plan
from reports.sections import controller
from tests.conftest import fixture_log


def test_controller_section_shows_the_tune_table() -> None:
    with warnings.catch_warnings():
        warnings.simplefilter('ignore', LogImportWarning)
        log = open_log(fixture_log('auterion_quadrotor_local.ulg'))
    section = controller.build(log)
    assert section.missing is None
    plan = tuning_plan(log)
    table = next(t for t in section.tables if t.columns[:3] == ('parameter', 'current',
                                                                  'proposed'))
    assert [r[0] for r in table.rows] == [p.name for p in plan.recommendation.proposals]
    seeds = section.data['seed_controllers']
    assert set(seeds) >= {'roll', 'pitch'}
    for axis, s in seeds.items():
        a = plan.model.axes[axis]
        assert s['b'] == a.b and s['delay_s'] == a.delay_s       # the model numbers they used
        assert 0 < s['w_att'] < s['w_c'] and s['ladrc_w_o'] <= s['w_c']
    assert any('Design rules' in p for p in section.paragraphs)
