"""Open-loop replay on the shared real logs: PX4 fidelity, other stacks, errors, CLI."""

from __future__ import annotations

import importlib.util
import json
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from typer.testing import CliRunner

from logtool.cli import app
from logtool.errors import LogtoolError
from logtool.io import open_log
from logtool.replay import ReplayConfigError, ReplayInputError, run_open_loop
from tests.conftest import fixture_log

# PX4 v1.12+ logs that carry vehicle_torque_setpoint, xyz_derivative and rate_ctrl_status.
PX4_LOGS = ['auterion_quadrotor_local.ulg', 'fsyrh_log_61_2024-2-6.ulg',
            'pyulog_sample_px4_events.ulg']
pytestmark = pytest.mark.filterwarnings('ignore::logtool.errors.LogImportWarning')


@pytest.fixture(scope='module')
def quad() -> object:
    return open_log(fixture_log('auterion_quadrotor_local.ulg'))


@pytest.mark.fixture_logs
@pytest.mark.parametrize('name', PX4_LOGS)
def test_px4_replay_reproduces_logged_torque(name: str) -> None:
    log = open_log(fixture_log(name))
    res = run_open_loop(log, 'px4')
    m = res.metrics()
    assert set(m) == {'roll', 'pitch', 'yaw'}
    for axis in ('roll', 'pitch'):
        assert m[axis]['fidelity_r2'] >= 0.95, (axis, m)
        assert m[axis]['fidelity_nrmse'] < 0.03
    assert m['yaw']['fidelity_r2'] >= 0.85
    own = run_open_loop(log, 'px4', {'integrator': 'replay'}).metrics()
    for axis in ('roll', 'pitch', 'yaw'):
        assert own[axis]['fidelity_r2'] >= 0.8, (axis, own)


@pytest.mark.fixture_logs
@pytest.mark.parametrize('name', ['pyulog_sample.ulg',
                                  'toopazo_firefly_octocoax_log_78_2019-5-30.ulg'])
def test_legacy_px4_replay_from_250hz_gyro(name: str) -> None:
    """2016 (control_state era) and v1.7-based logs: the law runs on the 250 Hz gyro."""
    res = run_open_loop(open_log(fixture_log(name)), 'px4')
    assert 'PX4 generation legacy' in res.notes
    for axis, m in res.metrics().items():
        assert m['fidelity_r2'] >= 0.95, (axis, m)     # 0.997/0.997/0.997, 0.966/0.973/0.997


@pytest.mark.fixture_logs
def test_px4_113_derivative_from_vehicle_angular_acceleration() -> None:
    """v1.13 SITL: the D term's input is its own topic; R^2 1.00/1.00/1.00 (0.46/0.51/1.00
    with the derivative formed from the 125 Hz gyro)."""
    res = run_open_loop(open_log(fixture_log(
        'pyulog_sample_logging_tagged_and_default_params.ulg')), 'px4')
    assert 'rate derivative from vehicle_angular_acceleration' in res.notes
    for axis, m in res.metrics().items():
        assert m['fidelity_r2'] >= 0.99, (axis, m)


@pytest.mark.fixture_logs
def test_px4_19_hardware_replays_on_the_rates_rate_ctrl_status_logged() -> None:
    """v1.9 hardware (auterion_esc_status_log): rate_ctrl_status logs the rates the loop ran on
    at 28 Hz (the canonical gyro, faster than sensor_combined's 8.6 Hz): replayed on them
    without a filter, R^2 0.76 / 0.97 / 0.88 against actuator_controls_0 at its own samples."""
    res = run_open_loop(open_log(fixture_log('auterion_esc_status_log.ulg')), 'px4')
    m = res.metrics()
    assert any(n.startswith('rates from rate_ctrl_status') for n in res.notes)
    assert m['roll']['fidelity_r2'] >= 0.7 and m['pitch']['fidelity_r2'] >= 0.9, m
    assert m['yaw']['fidelity_r2'] >= 0.8, m


@pytest.mark.fixture_logs
def test_px4_19_hardware_gyro_logged_at_10hz() -> None:
    """The same log with only sensor_combined as the gyro: 8.6 Hz unfiltered integrals,
    vibration-dominated, for a ~300 Hz loop that read a 20 Hz-filtered gyro: the error above
    0.5 Hz gets the loop's in-phase gain (~0): R^2 0.07/0.79/0.59 (was -7.4/0.24/-1.4 with the
    law on the raw samples)."""
    log = open_log(fixture_log('auterion_esc_status_log.ulg'))
    res = run_open_loop(log.with_channels(gyro=log.channel('gyro_raw')), 'px4')
    m = res.metrics()
    assert any('below twice IMU_GYRO_CUTOFF' in n for n in res.notes)
    assert m['roll']['fidelity_r2'] >= 0.0 and m['pitch']['fidelity_r2'] >= 0.7, m
    assert m['yaw']['fidelity_r2'] >= 0.5, m


@pytest.mark.fixture_logs
def test_px4_17_sitl_replay_at_the_output_samples_and_its_ceiling() -> None:
    """v1.7.3 SITL (stifael): actuator_controls_0 at 9.8 Hz compared at its own input samples
    (R^2 0.08/0.20/0.51; -0.54/-0.63/-0.70 against the output interpolated onto the 200 Hz
    gyro clock). The loop ran on 400 Hz raw gyro samples the log averages (1.6 per logged
    value): the D term of their noise caps roll/pitch at ~0.10/0.44."""
    res = run_open_loop(open_log(fixture_log('stifael_14_19_29.ulg')), 'px4')
    m = res.metrics()
    assert any('at its own' in n and 'input samples' in n for n in res.notes)
    assert all(v['fidelity_r2'] >= 0.0 for v in m.values()), m
    assert m['yaw']['fidelity_r2'] >= 0.45, m
    ceiling = res.extra['fidelity_ceiling']
    assert ceiling['loop_hz'] == pytest.approx(400.0, rel=0.02)
    for axis in ('roll', 'pitch'):
        c = ceiling['axes'][axis]['r2_ceiling']
        assert c < 0.6 and m[axis]['fidelity_r2'] <= c + 0.02, (axis, c, m)
    assert ceiling['axes']['yaw']['r2_ceiling'] is None           # no D on yaw


@pytest.mark.fixture_logs
def test_px4_replay_with_other_gains_changes_output(quad: object) -> None:
    base = run_open_loop(quad, 'px4')
    hot = run_open_loop(quad, 'px4', {'MC_ROLLRATE_P': 0.3})
    np.testing.assert_allclose(hot.states['p_x'], 2 * base.states['p_x'], rtol=1e-5)
    assert hot.metrics()['roll']['fidelity_r2'] < base.metrics()['roll']['fidelity_r2']
    np.testing.assert_allclose(hot.outputs['torque_y'], base.outputs['torque_y'])


@pytest.mark.fixture_logs
def test_replay_result_frame_is_on_the_log_time_base(quad: object) -> None:
    res = run_open_loop(quad, 'px4')
    frame = res.to_frame()
    assert frame.index.name == 't' and frame.index.is_monotonic_increasing
    gyro_t = quad.channel('gyro').index.to_numpy()
    assert np.isin(frame.index.to_numpy(), gyro_t).all()
    assert {'torque_x', 'i_y', 'error_roll', 'logged_torque_x'} <= set(frame.columns)


@pytest.mark.fixture_logs
@pytest.mark.parametrize('stack', ['mcc', 'ladrc', 'mc-ladrc', 'indi', 'pid'])
def test_other_stacks_run_and_give_observer_estimates(quad: object, stack: str) -> None:
    res = run_open_loop(quad, stack)
    frame = res.to_frame()
    assert len(frame) > 1000 and np.isfinite(frame.to_numpy(dtype=float)).all()
    m = res.metrics()
    assert all(v['fidelity_r2'] is None for v in m.values())   # nothing logged to compare
    if stack in ('mcc', 'ladrc', 'mc-ladrc'):
        assert {'f_hat_roll', 'f_hat_pitch', 'f_hat_yaw'} <= set(frame.columns)
    if stack == 'mcc':
        assert 'yr_dot_hat_roll' in frame.columns and 'vr_dot_hat_yaw' in frame.columns
    if stack == 'indi':   # the multirotor law with the identified b, not the vane law
        assert {'u_roll', 'base_roll', 'wdot_s_yaw'} <= set(frame.columns)
        assert 'identified b' in ' '.join(res.notes)
        vanes = run_open_loop(quad, 'indi', {'fan_speed': 800.0}).to_frame()
        assert vanes['alpha'].between(0, 1).all()
    assert any('as_flown' in n for n in res.notes)


@pytest.mark.fixture_logs
def test_mcc_hod_derivative_follows_the_setpoint_slope(quad: object) -> None:
    res = run_open_loop(quad, 'mcc')
    sp = quad.channel('euler_setpoint')['roll']
    frame = res.to_frame()
    y_r = np.interp(frame.index, sp.index, sp.to_numpy())
    slope = np.gradient(y_r, frame.index)
    hod = frame['yr_dot_hat_roll'].to_numpy()
    # the HOD (a_h = 10 1/s) lags the raw slope by a few 20-ms samples
    best = max(np.corrcoef(hod[lag:], slope[:len(slope) - lag])[0, 1] for lag in range(6))
    assert best > 0.75
    assert np.sqrt(np.mean((frame['yr_hat_roll'] - y_r) ** 2)) < 0.05 * np.ptp(y_r)


@pytest.mark.fixture_logs
def test_missing_channel_and_bad_controller_are_logtool_errors() -> None:
    log = open_log(fixture_log('auterion_corrupt_actuator_armed_wrong_size.ulg'))
    with pytest.raises(ReplayInputError, match='rate_setpoint'):
        run_open_loop(log, 'px4')
    with pytest.raises(ReplayConfigError):
        run_open_loop(log, 'nope')
    assert issubclass(ReplayInputError, LogtoolError)


@pytest.mark.fixture_logs
def test_ardupilot_stack_rejects_a_px4_log(quad: object) -> None:
    with pytest.raises(ReplayConfigError, match='ATC_RAT_RLL_P'):
        run_open_loop(quad, 'ardupilot')


def _dataflash(name: str) -> object:
    if importlib.util.find_spec('logtool.io.dataflash') is None:
        pytest.skip('ArduPilot DataFlash importer (logtool/io/dataflash.py) not written yet')
    from logtool.io.dataflash import DataflashReader  # imported late: written in parallel

    return DataflashReader().read(fixture_log(name))


@pytest.mark.fixture_logs
def test_ardupilot_replay_on_dataflash_with_logged_pid_terms() -> None:
    """Copter 4.7 SITL log with PIDR/PIDP/PIDY: roll and pitch RATE.ROut/POut reproduced."""
    log = _dataflash('danigitman_uavsysid_00000001.BIN')
    res = run_open_loop(log, 'ardupilot')
    m = res.metrics()
    assert 'integrator taken from PIDR/PIDP/PIDY.I' in res.notes
    for axis in ('roll', 'pitch', 'yaw'):
        assert m[axis]['fidelity_r2'] >= 0.99, (axis, m)
    own = run_open_loop(log, 'ardupilot', {'integrator': 'replay'}).metrics()
    assert all(v['fidelity_r2'] >= 0.95 for v in own.values()), own


@pytest.mark.fixture_logs
def test_ardupilot_34_replay_from_rate_message() -> None:
    """Copter 3.4 hardware log (legacy FILT parameter, no PID messages): RATE.R/P/Y as input."""
    res = run_open_loop(_dataflash('beastayyg_ap344_pixhawk_log_0036_mechanical_failure.bin'),
                        'ardupilot')
    assert any('RATE.R/P/Y' in n for n in res.notes)
    for axis, m in res.metrics().items():
        assert m['fidelity_r2'] >= 0.9, (axis, m)


@pytest.mark.fixture_logs
def test_ardupilot_hardware_hover_without_pid_messages() -> None:
    """Copter 4.1 hardware hover, RATE at 9.8 Hz for a 400 Hz loop, no PIDR/PIDP: the pure
    replay (aliased-D gain 0.30 from the loop's filters, integrator from the attitude
    increments) reaches R^2 0.82/0.84 on roll/pitch (0.63/0.77 with the asymptotic gain and
    the sampled-error integrator); with the integrator and aliased-D gain estimated from the
    output (one-step-ahead Kalman prediction) 0.88/0.90."""
    res = run_open_loop(_dataflash('rrc_hw_quad_goodprop_hover1.BIN'), 'ardupilot')
    m = res.metrics()
    assert any('aliased vibration' in n for n in res.notes)
    assert any('attitude increments' in n for n in res.notes)
    assert any('in-air phases' in n for n in res.notes)
    assert m['roll']['fidelity_r2'] >= 0.8 and m['pitch']['fidelity_r2'] >= 0.8, m
    assert m['yaw']['fidelity_r2'] >= 0.93, m
    est = res.extra['fidelity_estimated']['axes']
    assert est['roll']['r2'] >= 0.85 and est['pitch']['r2'] >= 0.87, est
    for axis in ('roll', 'pitch'):
        lo, hi = est[axis]['aliased_gain_range']
        assert lo < est[axis]['aliased_gain'] < hi                # physically possible gain
        assert est[axis]['r2'] > m[axis]['fidelity_r2']
    assert 'aliased_gain' not in est['yaw']                        # FLTE 2.5 Hz, no D: plain
    assert not any('not modelled' in n for n in res.notes)          # SMAX, PDMX, ... all 0
    smax = run_open_loop(_dataflash('rrc_hw_quad_goodprop_hover1.BIN'), 'ardupilot',
                         {'ATC_RAT_RLL_SMAX': 50.0})
    assert any('not modelled' in n and 'ATC_RAT_RLL_SMAX' in n for n in smax.notes)


@pytest.mark.fixture_logs
def test_ardupilot_mixer_limits_on_the_motor_failure_log() -> None:
    """Copter 4.2 SITL motor-1 failure: the mixer saturates; with the recomputed limit flags
    freezing the integrator the pure replay gives roll/pitch/yaw R^2 0.88/0.98/0.78 (0.54/0.98/
    0.58 with the integrator never frozen)."""
    res = run_open_loop(_dataflash('rrc_sitl_quadx_motorfail_m1.bin'), 'ardupilot')
    m = res.metrics()
    note = next(n for n in res.notes if n.startswith('mixer limit flags recomputed'))
    assert 'yaw 0/0/0' not in note
    assert m['roll']['fidelity_r2'] >= 0.85 and m['pitch']['fidelity_r2'] >= 0.95, m
    assert m['yaw']['fidelity_r2'] >= 0.7, m


runner = CliRunner()


@pytest.mark.fixture_logs
def test_cli_replay_json_and_parquet(tmp_path: Path) -> None:
    path = fixture_log('auterion_quadrotor_local.ulg')
    out = tmp_path / 'r.parquet'
    result = runner.invoke(app, ['replay', str(path), '--controller', 'px4', '--json',
                                 '-o', str(out)])
    assert result.exit_code == 0, result.output
    data = json.loads(result.stdout)
    assert data['controller'] == 'px4' and data['mode'] == 'open'
    assert set(data['axes']) == {'roll', 'pitch', 'yaw'}
    for m in data['axes'].values():
        assert set(m) == {'rms_error', 'max_error', 'fidelity_r2', 'fidelity_nrmse'}
    assert pd.read_parquet(out).index.name == 't'
    # the replayed controller's own tracking [rad/s] and the logged one
    assert data['units']['rms_error'] == 'rad/s'
    assert set(data['as_flown']) == {'roll', 'pitch', 'yaw'}
    for axis, m in data['as_flown'].items():
        assert m['rms_error'] != data['axes'][axis]['rms_error']


@pytest.mark.fixture_logs
def test_cli_px4_closed_loop_on_the_identified_plant() -> None:
    """The autopilot's own controller on the model identified from the log reproduces the
    logged rates (R^2 >= 0.8 on roll and pitch; modern PX4 hardware log)."""
    path = fixture_log('auterion_quadrotor_local.ulg')
    r = runner.invoke(app, ['replay', str(path), '-c', 'px4', '--mode', 'closed', '--json'])
    assert r.exit_code == 0, r.output
    data = json.loads(r.stdout)
    assert data['mode'] == 'closed' and 'as_flown' in data and 'plant' in data
    for axis in ('roll', 'pitch'):
        assert data['axes'][axis]['fidelity_r2'] >= 0.8, data['axes']


@pytest.mark.fixture_logs
def test_cli_replay_errors(tmp_path: Path) -> None:
    path = fixture_log('auterion_quadrotor_local.ulg')
    bad = tmp_path / 'g.toml'
    bad.write_text('not = [toml')
    r = runner.invoke(app, ['replay', str(path), '-c', 'mcc', '--gains', str(bad)])
    assert r.exit_code == 1 and 'gains TOML' in r.output
    r = runner.invoke(app, ['replay', str(path), '-c', 'bogus'])
    assert r.exit_code == 2
    r = runner.invoke(app, ['replay', str(path), '-c', 'ardupilot', '--mode', 'closed'])
    assert r.exit_code == 1 and 'not flown' in r.output    # a PX4 log has no ATC_RAT_* gains
    gains = tmp_path / 'ok.toml'
    gains.write_text('airframe = "FX200"\n')
    r = runner.invoke(app, ['replay', str(path), '-c', 'mcc', '--gains', str(gains), '--json'])
    assert r.exit_code == 0, r.output
