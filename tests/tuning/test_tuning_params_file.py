"""Parameter files: QGroundControl (PX4) and ArduPilot .parm round-trip through their parsers."""

from __future__ import annotations

import pytest

from logtool.tuning.params_file import (
    ParamFileError,
    parse_parm,
    parse_qgc,
    write_parm,
    write_qgc,
)
from logtool.tuning.recommend import Proposal

PROPOSALS = (Proposal('MC_ROLLRATE_P', 0.15, 0.12, 'largest P with 45 deg margin', 'roll'),
             Proposal('MC_ROLLRATE_I', 0.2, 0.2, 'no change'),
             Proposal('IMU_GYRO_NF0_FRQ', 0.0, 92.5, 'notch, 12 dB peak'),
             Proposal('INS_HNTCH_ENABLE', 0.0, 1.0, 'notch', integer=True))


def test_qgc_round_trip() -> None:
    text = write_qgc(PROPOSALS, source='flight.ulg')
    assert text.startswith('#')
    got = parse_qgc(text)
    assert got == {'MC_ROLLRATE_P': 0.12, 'IMU_GYRO_NF0_FRQ': 92.5, 'INS_HNTCH_ENABLE': 1}
    assert isinstance(got['INS_HNTCH_ENABLE'], int)
    line = next(x for x in text.splitlines() if '\tMC_ROLLRATE_P\t' in x)
    assert line.split('\t') == ['1', '1', 'MC_ROLLRATE_P', '0.12', '9']
    assert '# MC_ROLLRATE_P: current 0.15 -> 0.12' in text     # current value as a comment
    every = parse_qgc(write_qgc(PROPOSALS, source='x', only_changed=False))
    assert set(every) == {p.name for p in PROPOSALS}


def test_parm_round_trip() -> None:
    text = write_parm(PROPOSALS, source='flight.bin')
    assert parse_parm(text) == {'MC_ROLLRATE_P': 0.12, 'IMU_GYRO_NF0_FRQ': 92.5,
                                'INS_HNTCH_ENABLE': 1.0}
    assert 'MC_ROLLRATE_P,0.12' in text.splitlines()
    assert parse_parm('ATC_RAT_RLL_P, 0.1  # comment\n\n# x\nATC_RAT_RLL_I\t0.1\n') == \
        {'ATC_RAT_RLL_P': 0.1, 'ATC_RAT_RLL_I': 0.1}


@pytest.mark.parametrize('text', ['1\t1\tMC_ROLLRATE_P\t0.1\n', '1\t1\tX\tabc\t9\n'])
def test_qgc_rejects_bad_lines(text: str) -> None:
    with pytest.raises(ParamFileError):
        parse_qgc(text)


def test_parm_rejects_bad_lines() -> None:
    with pytest.raises(ParamFileError):
        parse_parm('ATC_RAT_RLL_P,0.1,3\n')
    with pytest.raises(ParamFileError):
        parse_parm('ATC_RAT_RLL_P,abc\n')
