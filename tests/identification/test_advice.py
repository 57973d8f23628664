"""`identify` says what fed each estimate and how to fly for what is missing (issue 13 item 7)."""

from __future__ import annotations

import json

from identification import identify_airframe
from identification.advice import how_to_fly
from identification.estimate import estimated, not_identifiable
from identification.outputs import markdown_table
from tests.identification.id_synthetic import FX450, synthetic_flight


def test_hover_only_names_the_manoeuvres_that_are_missing() -> None:
    result = identify_airframe(synthetic_flight(FX450, duration=30.0, seed=2, hover_only=True),
                               FX450.airframe())
    doc = json.loads(json.dumps(result.to_json()))
    actions = {p: a['action'] for a in doc['how_to_fly'] for p in a['parameters']}
    assert 'roll doublets' in actions['J_xx'] and 'pitch doublets' in actions['J_yy']
    assert 'yaw doublets' in actions['c_M_over_J_zz']
    assert 'fast forward flight' in actions['C_d_x']
    assert 'vertical climbs' in actions['C_r']
    used = {r['parameter']: r for r in doc['data_used']}
    assert 'c_T' in used and used['c_T']['segments'] and used['c_T']['n_samples'] > 100
    text = markdown_table(result.airframe, result.parameters, result.derived)
    assert 'How to fly to identify what is missing:' in text and 'Data used:' in text


def test_advice_groups_parameters_and_asks_for_rpm_or_the_file() -> None:
    params = {'J_xx': not_identifiable('J_xx', 'roll axis not excited enough'),
              'C_r': not_identifiable('C_r', 'the log has no rotor-speed (RPM) telemetry'),
              'c_M': not_identifiable('c_M', 'yaw dynamics determine only c_M/J_zz; give J_zz '
                                      'in the airframe file to get c_M'),
              'w_b': not_identifiable('w_b', 'motor commands logged at 50 Hz are snapshots of '
                                      'a 250 Hz loop'),
              'c_T': estimated('c_T', 1e-5, 1e-7)}
    got = {p: a['action'] for a in how_to_fly(params) for p in a['parameters']}
    assert set(got) == {'J_xx', 'C_r', 'c_M', 'w_b'}
    assert 'RPM' in got['C_r'] and 'J_zz' in got['c_M'] and 'roll' in got['J_xx']
    assert '120 Hz' in got['w_b']   # a slow command log is fixed by logging, not by flying
