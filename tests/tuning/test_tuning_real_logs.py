"""Rate-loop model, closed-loop validation and `logtool tune` on the shared real logs."""

from __future__ import annotations

import json
import warnings

import numpy as np
import pytest
from typer.testing import CliRunner

from logtool.cli import app
from logtool.errors import LogImportWarning
from logtool.io import open_log
from logtool.tuning.filters import gyro_filters
from logtool.tuning.params_file import parse_parm, parse_qgc
from logtool.tuning.plan import TuningPlan, tuning_plan
from logtool.tuning.ranges import RANGES
from logtool.tuning.validate import highlighted_notes
from tests.conftest import fixture_log, fixture_logs

MODERN_PX4 = ('auterion_quadrotor_local.ulg', 'fsyrh_log_61_2024-2-6.ulg')


def _open(name: str):
    with warnings.catch_warnings():
        warnings.simplefilter('ignore', LogImportWarning)
        return open_log(fixture_log(name))


@pytest.mark.parametrize('name', MODERN_PX4)
def test_modern_px4_rate_model_identified(name: str) -> None:
    log = _open(name)
    plan = tuning_plan(log)
    assert plan.model is not None
    for axis in ('roll', 'pitch'):
        a = plan.model.axes[axis]
        assert a.identifiable, a.reason
        assert 30.0 < a.b < 2000.0 and a.b_se < 0.3 * a.b           # rad/s^2 per unit
        assert 0.0 <= a.delay_s < 0.06 and a.delay_se is not None   # s
        assert 'vehicle_torque_setpoint' in a.source and 'flight phases' in a.source
        r2 = plan.validation['axes'][axis]['r2']
        assert r2 is not None and np.isfinite(r2)                   # reported either way
    json.dumps(plan.to_dict(), allow_nan=True)


@pytest.mark.parametrize('name', MODERN_PX4)
def test_hover_command_matches_px4s_own_estimate(name: str) -> None:
    """The identified hover command against PX4's hover_thrust_estimate (5 %)."""
    log = _open(name)
    th = tuning_plan(log).model.thrust
    own = float(np.nanmedian(log.topics['hover_thrust_estimate']['hover_thrust']))
    assert th.identifiable and th.hover_command == pytest.approx(own, rel=0.05)


def test_closed_loop_validation_auterion() -> None:
    """Autopilot's controller on the identified plant: R^2 >= 0.8 on roll and pitch."""
    plan = tuning_plan(_open('auterion_quadrotor_local.ulg'))
    axes = plan.validation['axes']
    assert axes['roll']['r2'] >= 0.8 and axes['pitch']['r2'] >= 0.8
    assert axes['pitch']['r2_setpoint_only'] >= 0.7    # without the slow disturbance too
    assert plan.validation['passed']
    # the 50 Hz rate log is the raw gyro's below 19 Hz (measured 0.7 / 0.8 % aliased): the
    # logged signals are used as they are
    assert axes['roll']['aliased_share'] < 0.05 and axes['pitch']['aliased_share'] < 0.05
    assert axes['roll']['r2_logged_rates'] is None


def test_closed_loop_validation_fsyrh() -> None:
    """fsyrh logs its rates at 47 Hz; its 200 Hz raw gyro has 80 / 59 % (roll / pitch) of its
    variance at 50-100 Hz, which the 40 Hz IMU_GYRO_CUTOFF passes in part, so 40 / 28 % of the
    logged rates' variance is that vibration folded in by their sampling (the logged torque
    setpoint is aliased the same way). The rates and the command are rebuilt from the raw gyro
    (logtool.tuning.alias); on them the model validates (measured 0.83 / 0.90; against the
    aliased logged rates 0.52 / 0.70, which no rate-loop model can reach 0.8 on)."""
    plan = tuning_plan(_open('fsyrh_log_61_2024-2-6.ulg'))
    axes = plan.validation['axes']
    assert axes['roll']['r2'] >= 0.8 and axes['pitch']['r2'] >= 0.8
    assert plan.validation['passed']
    assert axes['roll']['aliased_share'] > 0.3 and axes['pitch']['aliased_share'] > 0.2
    for ax in ('roll', 'pitch'):
        assert axes[ax]['r2_logged_rates'] < axes[ax]['r2'] - 0.1
        assert 'raw gyro' in plan.model.axes[ax].source
    assert any('rebuilt without the aliasing' in n for n in plan.validation['notes'])


@pytest.mark.parametrize(('name', 'floor'), [('auterion_quadrotor_local.ulg', (0.85, 0.9)),
                                             ('fsyrh_log_61_2024-2-6.ulg', (0.7, 0.8))])
def test_setpoint_response_of_the_model(name: str, floor: tuple[float, float]) -> None:
    """The model's setpoint-to-rate response against the logged one (Welch H1, 4 s windows,
    weighted by the setpoint spectrum): the part of the rates the setpoint drives. Measured
    auterion 0.91 / 0.96, fsyrh 0.74 / 0.85 (roll / pitch; fsyrh 0.81 / 0.91 with 8 s)."""
    axes = tuning_plan(_open(name)).validation['axes']
    for axis, lo in zip(('roll', 'pitch'), floor, strict=True):
        got = axes[axis]['r2_setpoint_response']
        assert got is not None and got >= lo, (axis, got)
        assert got >= axes[axis]['r2_setpoint_only'] - 0.05        # disturbance left out


def test_fsyrh_says_how_much_the_setpoint_explains() -> None:
    plan = tuning_plan(_open('fsyrh_log_61_2024-2-6.ulg'))
    for axis in ('roll', 'pitch'):
        share = plan.validation['axes'][axis]['setpoint_coherent_share']
        assert share is not None and 0.0 < share < 0.9
    rules = [p.rule for p in plan.recommendation.proposals
             if p.name in ('MC_ROLLRATE_P', 'MC_PITCHRATE_P')]
    assert len(rules) == 2 and all('margin' in r for r in rules)


def _check_file(log, names: dict[str, float]) -> None:
    assert names
    for name, value in names.items():
        assert name in log.parameters, name                       # the log's own list
        lo, hi, _, _ = RANGES[name]
        assert (lo is None or value >= lo) and (hi is None or value <= hi), (name, value)
        cur = float(log.parameters[name])
        if cur > 0 and name not in ('INS_HNTCH_ENABLE',):
            assert cur / 2.0 - 1e-9 <= value <= cur * 2.0 + 1e-9      # factor 2 per flight


def test_tune_px4_params_file_loads(tmp_path) -> None:
    path = fixture_log('auterion_quadrotor_local.ulg')
    out = tmp_path / 'next.params'
    res = CliRunner().invoke(app, ['tune', str(path), '-o', str(out)])
    assert res.exit_code == 0, res.output
    _check_file(_open('auterion_quadrotor_local.ulg'), parse_qgc(out.read_text()))
    res = CliRunner().invoke(app, ['tune', str(path), '--json'])
    assert res.exit_code == 0
    data = json.loads(res.output)
    assert data['model']['axes']['roll']['identifiable'] is True
    assert {'proposals', 'predicted', 'rules'} <= set(data['recommendation'])


def test_tune_ardupilot_parm_file_loads(tmp_path) -> None:
    name = 'beastayyg_ap344_pixhawk_log_0036_mechanical_failure.bin'
    path = fixture_log(name)
    out = tmp_path / 'next.parm'
    res = CliRunner().invoke(app, ['tune', str(path), '-o', str(out)])
    assert res.exit_code == 0, res.output
    _check_file(_open(name), parse_parm(out.read_text()))
    wrong = CliRunner().invoke(app, ['tune', str(path), '-o', str(tmp_path / 'x.params')])
    assert wrong.exit_code == 1 and 'ardupilot' in wrong.output
    bad = CliRunner().invoke(app, ['tune', str(path), '-o', str(tmp_path / 'x.txt')])
    assert bad.exit_code == 2



def test_tune_current_value_is_the_one_in_force_in_flight() -> None:
    """"current" and the validated controller use one set: the values in force during the
    flight window (12.1-81.7 s). ArduPilot saved its learned MOT_THST_HOVER 0.346305 at
    t = 84.5 s, after landing (a later PARM record): current stays 0.426499 and a note says
    so."""
    log = _open('rrc_hw_quad_goodprop_hover1.BIN')
    assert log.parameters['MOT_THST_HOVER'] == pytest.approx(0.426499, abs=1e-6)  # first value
    assert log.final_parameters['MOT_THST_HOVER'] == pytest.approx(0.346305, abs=1e-6)
    rec = tuning_plan(log).recommendation
    assert rec is not None
    hover = {p.name: p for p in rec.proposals}['MOT_THST_HOVER']
    assert hover.current == pytest.approx(0.426499, abs=1e-6)
    assert any('MOT_THST_HOVER changed to 0.346305 at 84.5 s, after the flight window' in n
               for n in rec.notes)
    assert any('in force during the flight window' in n
               for n in tuning_plan(log).validation['notes'])
    model = tuning_plan(log).model
    assert model is not None and model.rate_hz < 12  # gyro logged at 10 Hz
    reason = model.axes['roll'].reason or ''
    assert 'fit band 2-4.9 Hz' in reason  # the band used: 2 Hz high-pass up to Nyquist
    assert model.to_dict()['rules']['fit_band_hz'] == pytest.approx(
        [min(2.0, 0.2 * model.rate_hz), 0.5 * model.rate_hz])

@pytest.mark.parametrize('name', fixture_logs('.ulg', '.bin', '.px4log', '.tlog'))
def test_noise_section_states_active_filters(name: str, monkeypatch: pytest.MonkeyPatch) -> None:
    """Every shared log whose parameters enable gyro filters gets them stated."""
    from reports.sections import noise

    log = _open(name)
    active = gyro_filters(log.parameters, str(log.source.autopilot or '').lower())
    if not active:
        pytest.skip('no gyro filter parameters in this log')
    monkeypatch.setattr('logtool.tuning.plan.tuning_plan',
                        lambda log, peaks=None: TuningPlan(None, None, None, 'skipped'))
    section, _ = noise.build(log)
    if section.missing:
        pytest.skip(section.missing)
    text = ' '.join(section.paragraphs)
    assert 'Active gyro filters' in text
    for f in active:
        assert f.text in text
    assert section.data['active_filters']


def test_a_plant_on_which_the_flown_controller_is_unstable_is_named() -> None:
    """pyulog_sample_px4_events (SITL, 11 s of hover, rate std < 0.01 rad/s): the pitch plant
    fitted (b 283 +- 65 rad/s^2, delay 16 ms) makes the as-flown loop unstable (measured phase
    margin -24 deg, gain margin -0.6 dB) though the vehicle flew; the validation says so and
    proposes nothing on pitch. auterion's loop as flown: margins 52 deg / 5-6 dB, no note."""
    plan = tuning_plan(_open('pyulog_sample_px4_events.ulg'))
    pitch = plan.validation['axes']['pitch']['as_flown_margins']
    assert pitch['phase_margin_deg'] < 0
    assert any('unstable on the identified plant on pitch' in n for n in plan.validation['notes'])
    assert all(not p.changed for p in plan.recommendation.proposals if 'PITCHRATE' in p.name)
    good = tuning_plan(_open('auterion_quadrotor_local.ulg')).validation
    assert good['axes']['roll']['as_flown_margins']['phase_margin_deg'] > 45
    assert not any('unstable' in n for n in good['notes'])


def test_a_raw_gyro_that_covers_part_of_the_flight_is_not_rebuilt_from() -> None:
    """fsyrh with its raw gyro cut at 30 s (of 2-77 s in the air) and a 1 s hole: the rates
    are not rebuilt (interpolating 47 s would invent them), the data say why, and the share is
    measured where the raw gyro is."""
    log = _open('fsyrh_log_61_2024-2-6.ulg')
    raw = log.channel('gyro_raw')
    raw = raw[raw.index < 30.0].copy()
    raw.iloc[100:300] = np.nan
    plan = tuning_plan(log.with_channels(gyro_raw=raw))
    data = plan.model.data
    assert data.logged_gyro is None
    assert 'not rebuilt: the raw gyro covers 37%' in data.rates_source
    assert data.aliased_share[0] is not None and data.aliased_share[0] > 0.3


def test_motors_at_their_limits_are_held_and_not_scored() -> None:
    """px4plot_sample ends in a tip-over: from 58 s a motor is at its limit 29-100 % of the
    time while the flight phases still say in air until 66 s. The validation's loop follows
    the logged rates there and scores only the modelled samples (in air, no motor at a limit),
    as the fit does: R^2 -293 / -624 (the reconstructed disturbance of the tip-over flown as
    torque) -> measured 0.24 / 0.01."""
    val = tuning_plan(_open('px4plot_sample.px4log')).validation
    for axis in ('roll', 'pitch'):
        assert val['axes'][axis]['r2'] > -0.5, axis
        assert not val['axes'][axis]['diverged']


@pytest.mark.parametrize(('name', 'rate'), [('auterion_esc_status_log.ulg', 28.0),
                                            ('toopazo_firefly_octocoax_log_78_2019-5-30.ulg',
                                             200.0)])
def test_a_command_logged_at_10_hz_is_rebuilt_where_the_rate_law_reproduces_it(
        name: str, rate: float) -> None:
    """PX4 v1.7-1.9 hardware logged actuator_controls_0 at ~10 Hz, too slow for a rate-loop fit
    (auterion_esc_status fit R^2 0.00 / 0.01 on it, not identified), but the rates the loop
    ran on faster: rate_ctrl_status at 28 Hz (auterion), sensor_combined at 250 Hz (toopazo).
    PX4's rate law replayed on them reproduces the snapshots (measured R^2 0.76 / 0.97 and
    0.97 / 0.97) and rebuilds the command on the rates' clock (logtool.tuning.slow_command):
    identified on roll and pitch, closed-loop validation measured 0.97 / 0.98 and 0.93 / 0.96
    (toopazo 0.85 / 0.84 on the 10 Hz snapshots)."""
    plan = tuning_plan(_open(name))
    assert plan.model is not None and plan.model.rate_hz > rate
    for axis in ('roll', 'pitch'):
        a = plan.model.axes[axis]
        assert a.identifiable, a.reason
        assert 'replayed on the rates' in a.source and 'reproduces at R^2' in a.source
        assert plan.validation['axes'][axis]['r2'] >= 0.8
    assert any(n.startswith('signals rebuilt') for n in highlighted_notes(plan.validation))


def test_a_10_hz_command_the_rate_law_cannot_reproduce_is_not_rebuilt() -> None:
    """stifael (PX4 v1.7 SITL): the loop ran on 400 Hz raw gyro samples that sensor_combined
    averages, so the replay reproduces the 10 Hz snapshots at R^2 0.07 / 0.20, under the raw
    samples' D-noise ceiling 0.10 / 0.44: the command stays the logged one, and the reason
    says so."""
    plan = tuning_plan(_open('stifael_14_19_29.ulg'))
    src = plan.model.data.command_source
    assert 'not rebuilt faster' in src and 'caps it at' in src
    assert plan.model.rate_hz < 12


@pytest.mark.parametrize('name', fixture_logs('.ulg', '.bin', '.px4log', '.tlog'))
def test_proposed_rate_gains_meet_the_stated_margins_as_they_would_be_flown(name: str) -> None:
    """Where the rule says the design met the margins, the predicted figures of the values
    proposed (after the factor, range and zero-stays-zero rules) meet them too. toopazo flies
    with D = 0: the design used to count on D/P = the 77 ms lag, then kept D at zero, and
    proposed P x2 at a predicted phase margin of 30 deg; judged as flown it is P 0.18 -> 0.146
    at 45 deg."""
    plan = tuning_plan(_open(name))
    rec = plan.recommendation
    if rec is None:
        pytest.skip(plan.error or 'no recommendation')
    for axis, fig in rec.predicted.items():
        rules = [p.rule for p in rec.proposals if p.axis == axis and p.changed
                 and p.name.endswith(('RATE_P', '_RLL_P', '_PIT_P', '_YAW_P'))]
        if not rules or not rules[0].startswith('largest P'):
            continue
        new = fig['proposed']
        assert new is not None and new.phase_margin_deg >= 44.5, (axis, new)
        assert new.gain_margin_db is None or new.gain_margin_db >= 5.9, (axis, new)
