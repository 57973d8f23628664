"""What-if flights and observers on what was applied (issue 14): simulated truth and the sample."""

from __future__ import annotations

import numpy as np
import pytest

from logtool.control.px4_rate import Px4RateParams
from logtool.io import open_log
from logtool.replay.inputs import ReplayInputs
from logtool.replay.observers import unexplained_torque
from logtool.replay.plant import RatePlant
from logtool.replay.whatif import MODEL_STACKS, fly, what_if
from tests.conftest import REPO

PLANT = RatePlant(np.array([250.0, 230.0, 20.0]), np.array([0.012, 0.012, 0.012]),
                  np.array([0.04, 0.04, 0.05]))
PX4 = Px4RateParams.from_parameters({
    'MC_ROLLRATE_P': 0.15, 'MC_ROLLRATE_I': 0.2, 'MC_ROLLRATE_D': 0.003, 'MC_ROLLRATE_K': 1.0,
    'MC_PITCHRATE_P': 0.15, 'MC_PITCHRATE_I': 0.2, 'MC_PITCHRATE_D': 0.003,
    'MC_PITCHRATE_K': 1.0, 'MC_YAWRATE_P': 0.2, 'MC_YAWRATE_I': 0.1, 'MC_YAWRATE_K': 1.0,
    'IMU_DGYRO_CUTOFF': 30.0})
D_STEP = np.array([6.0, -4.0, 0.8])   # injected disturbance [rad/s^2] from T_ON
T_ON = 4.0


def _flight(stack: str, d: np.ndarray, n: int = 3000, dt: float = 0.004,
            seed: int = 0) -> tuple[ReplayInputs, np.ndarray, np.ndarray, np.ndarray]:
    t = np.arange(n) * dt
    rng = np.random.default_rng(seed)
    sp = 0.4 * np.sign(np.sin(2 * np.pi * 0.4 * t))[:, None] * np.array([1.0, -0.7, 0.5])
    sp = sp + 0.05 * rng.standard_normal((n, 3))
    inputs = ReplayInputs(t, {'rate_setpoint': sp, 'gyro': np.zeros((n, 3))}, {}, {}, 'px4')
    dist = (t >= T_ON)[:, None] * d + 0.5 * rng.standard_normal((n, 3)) * np.abs(d) / 10
    known = (t >= T_ON)[:, None] * d / PLANT.b    # MC-LADRC's w0: the step, as a model knows it
    omega, _, u_app, _ = fly(stack, inputs, PLANT, dist, known,
                             PX4 if stack == 'px4' else None, mixer=False)
    return inputs, omega, u_app, dist


def test_open_loop_observers_recover_injected_torque_within_10_percent() -> None:
    inputs, omega, u_app, _ = _flight('px4', D_STEP)
    est = unexplained_torque(inputs.t, omega, u_app, PLANT)
    steady = (inputs.t > T_ON + 3.0)
    for j in range(3):
        for series in (est.accel, est.accel_leso):
            got = float(np.mean(series[steady, j]))
            assert abs(got - D_STEP[j]) <= 0.10 * abs(D_STEP[j]), (j, got, D_STEP[j])
        before = float(np.mean(est.accel[(inputs.t > 1.0) & (inputs.t < T_ON), j]))
        assert abs(before) <= 0.10 * abs(D_STEP[j])
    # equivalent command = accel / b [normalised torque]
    np.testing.assert_allclose(est.command * PLANT.b, est.accel, rtol=1e-12)


def test_the_tuning_fit_recovers_the_what_if_plant() -> None:
    """The one rate-loop fit (logtool.tuning.fit, what the what-if flights fly through
    tuning_model) on a PX4 flight of the what-if kernel: b within 15 %, delay + lag 20 ms."""
    from logtool.tuning.fit import fit_axis

    inputs, omega, u_app, _ = _flight('px4', np.zeros(3), n=6000)
    ok = np.ones(len(inputs.t) - 1, bool)
    for j in range(3):
        fit = fit_axis(inputs.t, omega[:, j], u_app[:, j], ok)
        assert fit is not None
        assert fit.b == pytest.approx(PLANT.b[j], rel=0.15), j
        assert abs(fit.delay_s + fit.tau_s - PLANT.lag[j]) < 0.02, j


def test_stacks_differ_from_each_other_with_disturbance() -> None:
    runs = {s: _flight(s, D_STEP)[1] for s in ('px4', *MODEL_STACKS)}
    names = list(runs)
    for i, a in enumerate(names):
        assert np.all(np.isfinite(runs[a])) and np.max(np.abs(runs[a])) < 5.0, a
        for b in names[i + 1:]:
            assert not np.allclose(runs[a], runs[b], atol=1e-6), (a, b)


def test_what_if_on_the_sample() -> None:
    w = what_if(open_log(REPO / 'fixtures' / 'sample.ulg'))
    rows = dict(w.rows())
    assert set(MODEL_STACKS) <= set(rows)
    assert any('autopilot controller not flown' in n for n in w.notes)  # no MC_* gains logged
    keys = {'rms_error', 'max_error', 'effort_rms', 'saturation_s'}
    vals = {}
    for name, m in rows.items():
        for axis in ('roll', 'pitch', 'yaw'):
            assert keys <= set(m[axis]), (name, axis)
            assert m[axis]['rms_error'] is not None and m[axis]['rms_error'] > 0
        vals[name] = tuple(m[a]['rms_error'] for a in ('roll', 'pitch', 'yaw'))
    assert len(set(vals.values())) == len(vals), vals   # every row differs
    # MC-LADRC's w0 (the known, slow disturbance) makes it differ from LADRC
    assert not np.allclose(w.flights['ladrc'].omega, w.flights['mc-ladrc'].omega)


@pytest.mark.parametrize('stack', MODEL_STACKS)
def test_model_stacks_track_a_square_wave(stack: str) -> None:
    inputs, omega, _, _ = _flight(stack, np.zeros(3))
    sp = inputs['rate_setpoint']
    late = inputs.t > 2.0
    err = np.sqrt(np.mean((sp[late] - omega[late]) ** 2, axis=0))
    assert np.all(err < 0.9 * np.sqrt(np.mean(sp[late] ** 2, axis=0))), err


def _step_flight(tmp_path) -> tuple[object, np.ndarray, np.ndarray]:
    from logtool.airframe import load_airframe
    from logtool.sim import Disturbances, SimConfig, save_flight, simulate

    frame = load_airframe(REPO / 'fixtures' / 'airframes' / 'fx450.toml')
    step = np.array([0.05, -0.04, 0.02])
    cfg = SimConfig(manoeuvre='identification', duration=30.0, seed=1,
                    disturbances=Disturbances(step_torque=tuple(step), step_time=15.0))
    path = tmp_path / 'step.ulg'
    save_flight(simulate(frame, cfg), path)
    inertia = np.array([frame.J_xx, frame.J_yy, frame.J_zz])
    return what_if(open_log(path), inertia=inertia), step, inertia


def _step_errors(w: object, step: np.ndarray, inertia: np.ndarray) -> list[tuple]:
    d = w.disturbance
    after = (d.t > 20.0) & (d.t < 29.5)
    before = (d.t > 5.0) & (d.t < 14.5)
    return [(series[after].mean(axis=0), series[before].mean(axis=0))
            for series in (d.torque, d.accel_leso * inertia)]


def test_observers_recover_a_torque_step_on_a_simulated_flight(tmp_path) -> None:
    """6-DOF simulator (logtool.sim), FX450, torque step [N m] at 15 s, written as a ULog:
    the open-loop CFO and LESO on the logged rates and torque setpoint, with the tuning rate
    model's b, give it back within 10 % on roll and pitch (steady, 20-29.5 s), and ~0 before;
    the what-if rows all differ. Yaw: the next test."""
    w, step, inertia = _step_flight(tmp_path)
    for got, pre in _step_errors(w, step, inertia):
        assert np.all(np.abs(got - step)[:2] <= 0.10 * np.abs(step)[:2]), (got, step)
        assert np.all(np.abs(pre)[:2] <= 0.10 * np.abs(step)[:2])
    rms = {k: tuple(m[a]['rms_error'] for a in ('roll', 'pitch', 'yaw')) for k, m in w.rows()}
    assert len(set(rms.values())) == len(rms), rms


def test_observers_recover_the_yaw_torque_step_on_a_simulated_flight(tmp_path) -> None:
    """Yaw of the same flight: the tuning model's yaw b within 10 % of the airframe's (8 c_M
    w_h C_r / J_zz = 20.0 rad/s^2 per unit) and its delay within 5 ms of the half controller
    tick (no motor delay), so the CFO and LESO give the yaw step back within 10 %. (The fit
    picks the rate domain here: the FX450's yaw acceleration is small against its 0.004 rad/s
    gyro noise fed back through the controller, which biased the equation error to b 11.)"""
    w, step, inertia = _step_flight(tmp_path)
    assert w.plant.reasons[2] is None
    assert w.plant.b[2] == pytest.approx(20.0, rel=0.10)         # the tuning model's yaw
    assert w.plant.delay[2] == pytest.approx(0.002, abs=0.005)
    for got, pre in _step_errors(w, step, inertia):
        assert abs(got[2] - step[2]) <= 0.10 * abs(step[2]), (got, step)
        assert abs(pre[2]) <= 0.10 * abs(step[2])


def test_cli_closed_loop_on_the_identified_plant_of_the_sample() -> None:
    from typer.testing import CliRunner

    from logtool.cli import app

    runner = CliRunner()
    sample = str(REPO / 'fixtures' / 'sample.ulg')
    r = runner.invoke(app, ['replay', sample, '-c', 'px4', '--mode', 'closed'])
    assert r.exit_code == 1 and 'not flown' in r.output     # the sample logs no MC_* gains
    r = runner.invoke(app, ['replay', sample, '-c', 'indi', '--mode', 'closed', '--json'])
    assert r.exit_code == 0, r.output
    import json

    data = json.loads(r.stdout)
    assert data['units']['rms_error'] == 'rad/s' and set(data['as_flown']) == set(data['axes'])
    assert all(m['fidelity_r2'] is not None for m in data['axes'].values())


@pytest.mark.fixture_logs
def test_a_diverging_flight_on_the_model_has_null_metrics_and_a_note() -> None:
    # ArduPilot SITL motor failure: the autopilot flown on its own model runs away on yaw
    import warnings

    from tests.conftest import fixture_log

    with warnings.catch_warnings():
        warnings.simplefilter('ignore')
        log = open_log(fixture_log('rrc_sitl_quadx_motorfail_m1.bin'))
    w = what_if(log, ['autopilot'])
    for name, flight in w.flights.items():
        for axis, m in flight.metrics.items():
            if m['rms_error'] is not None:
                assert m['max_error'] < 35.0, (name, axis)
    diverged = [n for n in w.notes if 'diverged' in n]
    assert all('metrics are null' in n for n in diverged)


@pytest.mark.fixture_logs
def test_what_if_flies_the_tuning_model() -> None:
    """One rate-loop plant: the what-if plant is the tuning model's (computed once per log)."""
    import warnings

    from logtool.tuning.plan import tuning_model
    from tests.conftest import fixture_log

    with warnings.catch_warnings():
        warnings.simplefilter('ignore')
        log = open_log(fixture_log('auterion_quadrotor_local.ulg'))
    w = what_if(log, ['autopilot'])
    model = tuning_model(log)
    assert tuning_model(log) is model
    for j, axis in enumerate(('roll', 'pitch')):
        assert w.plant.b[j] == model.axes[axis].b
        assert w.plant.delay[j] == model.axes[axis].delay_s
    assert w.plant.reasons[2] is not None                  # yaw below the model's floor
    assert w.flights['px4'].metrics['yaw']['rate_r2'] is None


@pytest.mark.fixture_logs
@pytest.mark.parametrize('name', ['auterion_quadrotor_local.ulg', 'fsyrh_log_61_2024-2-6.ulg'])
def test_autopilot_on_the_model_reproduces_the_rates_of_modern_px4_logs(name: str) -> None:
    """PX4's own controller with the log's gains, flown on the identified plant with the
    reconstructed disturbance: R^2 >= 0.8 on roll and pitch against the rates (measured
    auterion 0.92 / 0.93; fsyrh 0.92 / 0.94 on the rates rebuilt without the aliasing of its
    47 Hz rate log, logtool.tuning.alias, which the notes say)."""
    import warnings

    from tests.conftest import fixture_log

    with warnings.catch_warnings():
        warnings.simplefilter('ignore')
        log = open_log(fixture_log(name))
    w = what_if(log, ['autopilot'])
    for axis in ('roll', 'pitch'):
        assert w.flights['px4'].metrics[axis]['rate_r2'] >= 0.8, axis
    rebuilt = any('rebuilt without the aliasing' in n for n in w.notes)
    assert rebuilt == name.startswith('fsyrh')


def test_what_if_flies_on_the_command_the_model_was_fitted_on() -> None:
    """auterion_esc_status logs its torque command at 9.6 Hz; the rate-loop model is fitted on
    the command PX4's law rebuilt at 31 Hz (logtool.tuning.slow_command), and the what-if
    flights reconstruct their disturbance from that same command (logtool.tuning.data.rebuilt):
    PX4 on the model measured 0.98 / 0.99 on roll / pitch (0.78 / 0.89 from the 9.6 Hz
    snapshots interpolated)."""
    import warnings

    from tests.conftest import fixture_log

    with warnings.catch_warnings():
        warnings.simplefilter('ignore')
        log = open_log(fixture_log('auterion_esc_status_log.ulg'))
    w = what_if(log, ['autopilot'])
    assert any('rebuilt by the rate law' in n for n in w.notes)
    for axis in ('roll', 'pitch'):
        assert w.flights['px4'].metrics[axis]['rate_r2'] >= 0.9, axis
