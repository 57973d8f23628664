"""Detectors against simulated ground truth: each injected fault (logtool.sim.faults) on 5 seeds
with random airframes is found with the right motor, and the same flights without the fault
raise none of these findings.

The simulator writes no land detector, so the flights' phases are their truth (in the air from
start to end, hover segments from the model's own hover test). A faulty flight whose simulated
mixer saturated on more than 20 % of its ticks was not controllable: its truth is a crash, and at
least 4 of the 5 seeds must be controllable and show the fault itself.
"""

from __future__ import annotations

import dataclasses
import warnings
from collections.abc import Callable

import numpy as np
import pytest

from logtool import LogImportWarning, open_log
from logtool.airframe import Airframe, load_airframe
from logtool.analysis import FlightAnalysis, analyse
from logtool.model.phase_physics import hover_segments
from logtool.model.phases import FlightPhases
from logtool.sim import SimConfig, save_flight, simulate
from logtool.sim.faults import Faults, MotorFailure, RotorLoss
from logtool.sim.random_frames import random_airframe
from logtool.sim.realism import Realism
from logtool.sim.sensors import SensorConfig
from tests.conftest import REPO

AIRFRAMES = ('fx200', 'fx310', 'fx350', 'fx450', 'sunqi002')
SEEDS = (1, 2, 3, 4, 5)
FAULT_CODES = {'weak_rotor', 'motor_failure', 'thrust_loss', 'crash', 'loss_of_control',
               'cg_offset', 'yaw_trim', 'vibration', 'power', 'saturation'}
DEFICIT_TOL = 0.03   # weak_rotor's thrust-deficit estimate, absolute (10 % -> 7..13 %)
UNCONTROLLABLE = 0.2  # a flight whose mixer saturated this share of ticks lost control: crash
MIN_FOUND = 4        # of 5 seeds: the fault itself, with the right motor/axis


def _airframe(rng: np.random.Generator) -> Airframe:
    """A fixture airframe with its mass varied +-10 %, or a random quad X (every other draw)."""
    if rng.uniform() < 0.5:
        return random_airframe(int(rng.integers(1_000_000)))
    frame = load_airframe(REPO / 'fixtures' / 'airframes' / f'{rng.choice(AIRFRAMES)}.toml')
    return dataclasses.replace(frame, mass=frame.mass * float(rng.uniform(0.9, 1.1)))


def _fly(tmp, frame: Airframe, seed: int, faults: Faults, *, duration: float = 30.0,
         capacity_mah: float = 5000.0) -> tuple[FlightAnalysis, float]:
    """The analysis of one simulated flight and the share of ticks its mixer saturated."""
    config = SimConfig(manoeuvre='hover', duration=duration, seed=seed, faults=faults,
                       realism=Realism(ground=True),
                       sensors=SensorConfig(capacity_mah=capacity_mah))
    result = simulate(frame, config)
    path, _ = save_flight(result, tmp / f'{seed}_{id(faults)}.ulg', groundtruth=False)
    with warnings.catch_warnings():
        warnings.simplefilter('ignore', LogImportWarning)
        log = open_log(path)
    air = ((0.0, log.duration),)
    phases = FlightPhases(armed=air, in_air=air, hover=hover_segments(log, air), source='truth')
    return (analyse(log, airframe=frame, identify=False, replay=False, phases=phases),
            result.saturation_fraction)


def _rotor_loss(rng, frame) -> tuple[Faults, dict]:
    m = int(rng.integers(1, frame.n_rotors + 1))
    return Faults(rotor_loss=(RotorLoss(m, 0.10),)), {'code': 'weak_rotor', 'motor': m}


def _failure(mode: str) -> Callable:
    def make(rng, frame) -> tuple[Faults, dict]:
        m = int(rng.integers(1, frame.n_rotors + 1))
        return Faults(motor_failure=(MotorFailure(m, 15.0, mode=mode),)), \
            {'code': 'motor_failure', 'motor': m, 't': 15.0}
    return make


def _cg(rng, frame) -> tuple[Faults, dict]:
    axis = int(rng.integers(0, 2))
    offset = [0.0, 0.0, 0.0]
    offset[axis] = float(rng.choice([-1, 1]) * rng.uniform(0.010, 0.015)) * \
        frame.arm_length / 0.225
    return Faults(cg_offset=tuple(offset)), {'code': 'cg_offset',
                                             'axis': ('pitch', 'roll')[axis]}


def _vibration(rng, frame) -> tuple[Faults, dict]:
    return Faults(vibration_g=float(rng.uniform(3.0, 5.0)), accel_range_g=4.0), \
        {'code': 'vibration'}


def _sag(rng, frame) -> tuple[Faults, dict]:
    return Faults(battery_sag=True), {'code': 'power'}


CASES: dict[str, Callable] = {'rotor_loss_10pc': _rotor_loss, 'motor_failure_output':
                              _failure('output'), 'motor_failure_motor': _failure('motor'),
                              'cg_offset': _cg, 'vibration': _vibration, 'battery_sag': _sag}
LONG = {'battery_sag'}   # 60 s on a small pack: the voltage falls 5 %, the cells stay > 3.8 V


@pytest.fixture(scope='module')
def study(tmp_path_factory) -> dict[str, list[tuple[dict, FlightAnalysis, FlightAnalysis]]]:
    tmp = tmp_path_factory.mktemp('faults')
    out: dict[str, list] = {}
    for name, make in CASES.items():
        for seed in SEEDS:
            rng = np.random.default_rng(1000 * seed + len(name))
            frame = _airframe(rng)
            faults, truth = make(rng, frame)
            kw = {'duration': 60.0, 'capacity_mah': 1200.0} if name in LONG else {}
            faulty, saturated = _fly(tmp, frame, seed, faults, **kw)
            clean, _ = _fly(tmp, frame, seed, Faults(), **kw)
            if 'motor_failure' not in name and saturated > UNCONTROLLABLE:
                truth = {'code': 'crash'}   # the simulated vehicle could not hold this fault
            out.setdefault(name, []).append((truth, faulty, clean))
    return out


def _hits(truth: dict, a: FlightAnalysis) -> list:
    return [f for f in a.findings if f.code == truth['code'] and f.severity != 'info'
            and all(getattr(f, k) == v for k, v in truth.items() if k in {'motor', 'axis'})]


@pytest.mark.slow
@pytest.mark.parametrize('name', sorted(CASES))
def test_fault_found_with_the_right_motor(study, name: str) -> None:
    found = 0
    for truth, faulty, _ in study[name]:
        hits = _hits(truth, faulty)
        assert hits, (truth, faulty.findings)   # the fault, or the crash it caused
        if 't' in truth:
            assert hits[0].t[0] == pytest.approx(truth['t'], abs=0.3)
        found += truth['code'] != 'crash'
    assert found >= MIN_FOUND


@pytest.mark.slow
@pytest.mark.parametrize('name', sorted(CASES))
def test_no_finding_on_the_same_flight_without_the_fault(study, name: str) -> None:
    for _, _, clean in study[name]:
        alarms = [f for f in clean.findings if f.code in FAULT_CODES and f.severity != 'info']
        assert alarms == []


@pytest.mark.slow
def test_weak_rotor_estimates_a_10_percent_deficit(study) -> None:
    for truth, faulty, _ in study['rotor_loss_10pc']:
        if truth['code'] != 'weak_rotor':
            continue
        f = _hits(truth, faulty)[0]
        assert f.title.startswith(f'Rotor {truth["motor"]} is weak')
        deficit = float(f.title.split('about ')[1].split(' %')[0]) / 100
        assert deficit == pytest.approx(0.10, abs=DEFICIT_TOL)


LOSS_TOL = 0.05   # a 30 % loss sized within +-5 points, with or without the airframe file


@pytest.mark.parametrize('with_file', [True, False])
@pytest.mark.parametrize(('name', 'motor', 'onset'), [('fx450', 2, 10.0), ('fx200', 3, None),
                                                      ('sunqi002', 4, 8.0)])
def test_weak_rotor_30_percent_with_and_without_the_airframe_file(
        tmp_path, name: str, motor: int, onset: float | None, with_file: bool) -> None:
    """`simulate --fault rotor_loss:mM:30%[@T]` (20 s hover, seed 1): 30 % within LOSS_TOL from
    the motor map of the file, and without it from the assumed affine speed map (w_b/C_r 0.2;
    these frames have 0.11-0.26), whose stated range contains the truth. Before: 37 % on fx450
    without the file (thrust taken ~ command^2). A mid-flight loss: the change-point in the
    rotor's share gives the onset within 0.5 s and the deficit from the hover after it."""
    frame = load_airframe(REPO / 'fixtures' / 'airframes' / f'{name}.toml')
    loss = RotorLoss(motor, 0.30) if onset is None else RotorLoss(motor, 0.30, onset)
    config = SimConfig(manoeuvre='hover', duration=20.0, seed=1, faults=Faults(rotor_loss=(loss,)))
    path, _ = save_flight(simulate(frame, config), tmp_path / 'f.ulg', groundtruth=False)
    with warnings.catch_warnings():
        warnings.simplefilter('ignore', LogImportWarning)
        log = open_log(path)
    a = analyse(log, airframe=frame if with_file else None, identify=False, replay=False)
    weak = [f for f in a.findings if f.code == 'weak_rotor']
    assert [f.motor for f in weak] == [motor], a.findings
    deficit = float(weak[0].title.split('about ')[1].split(' %')[0]) / 100
    assert deficit == pytest.approx(0.30, abs=LOSS_TOL)
    if with_file:
        assert 'motor map' in weak[0].evidence
    else:
        assert 'w_b/C_r assumed' in weak[0].evidence
        lo, hi = (float(v) / 100 for v in
                  weak[0].evidence.split(' % over its uncertainty')[0].split('(')[-1].split('-'))
        assert lo <= 0.30 <= hi
    if onset is not None:
        assert weak[0].t[0] == pytest.approx(onset, abs=0.5)
        assert f'from {weak[0].t[0]:.1f} s' in weak[0].title


# --- thrust_loss: one side beyond its headroom -----------------------------------------------
# PX4 quad-X order of the fixture and random airframes: 1 front-right, 2 rear-left, 3 front-left,
# 4 rear-right. Two rotors on one side losing thrust (damaged propellers) need more than their
# ceiling when the loss exceeds the hover headroom: at a heavy load (30 % added mass, 30 % loss)
# the side sags over a second; at the nominal load a 60 % loss flips the vehicle within 0.3 s.
THRUST_LOSS_AT = 15.0
ONSET_TOL = 0.3   # the side reaches its ceiling within this of the damage [s]


def _side_loss(tmp, frame: Airframe, motors: tuple[int, ...], fraction: float,
               added: float) -> FlightAnalysis:
    faults = Faults(rotor_loss=tuple(RotorLoss(m, fraction, THRUST_LOSS_AT) for m in motors),
                    added_mass=added * frame.mass)
    config = SimConfig(manoeuvre='hover', duration=25.0, seed=1, faults=faults,
                       realism=Realism(ground=True))
    path, _ = save_flight(simulate(frame, config), tmp / 'f.ulg', groundtruth=False)
    with warnings.catch_warnings():
        warnings.simplefilter('ignore', LogImportWarning)
        log = open_log(path)
    return analyse(log, airframe=frame, identify=False, replay=False)


def _frame(name: str) -> Airframe:
    if name.startswith('random-'):
        return random_airframe(int(name.split('-')[1]))
    return load_airframe(REPO / 'fixtures' / 'airframes' / f'{name}.toml')


@pytest.mark.parametrize(('name', 'motors', 'fraction', 'added', 'axis'), [
    ('fx450', (1, 3), 0.30, 0.30, 'pitch'),      # front pair, heavy: a slow sag
    ('fx450', (2, 3), 0.30, 0.30, 'roll'),       # left pair
    ('fx350', (2, 3), 0.60, 0.0, 'roll'),        # nominal load, 60 %: flips in 0.3 s
    ('random-8', (2, 4), 0.60, 0.0, 'pitch'),    # rear pair
])
def test_thrust_loss_on_one_side_beyond_the_headroom(tmp_path, name: str, motors: tuple,
                                                     fraction: float, added: float,
                                                     axis: str) -> None:
    a = _side_loss(tmp_path, _frame(name), motors, fraction, added)
    loss = [f for f in a.findings if f.code == 'thrust_loss']
    assert len(loss) == 1, a.findings
    names = ', '.join(str(m) for m in motors)
    assert f'motors {names} at their real ceiling' in loss[0].evidence
    assert loss[0].axis == axis and loss[0].severity == 'critical'
    assert loss[0].t[0] == pytest.approx(THRUST_LOSS_AT, abs=ONSET_TOL)
    assert 'motor_failure' not in a.codes()     # two rotors lost thrust, no motor stopped
    crash = next(f for f in a.findings if f.code == 'crash')
    assert crash.evidence.startswith('first thrust loss')


@pytest.mark.parametrize('name', ['fx450', 'fx350', 'random-8'])
def test_no_thrust_loss_on_the_same_heavy_flight_without_damage(tmp_path, name: str) -> None:
    a = _side_loss(tmp_path, _frame(name), (), 0.0, 0.30)
    assert not [f for f in a.findings if f.severity == 'critical'], a.findings


@pytest.mark.parametrize('seed', [1, 2, 3])
def test_one_rotor_beyond_its_ceiling_with_esc_telemetry_is_thrust_loss(tmp_path,
                                                                         seed: int) -> None:
    """`random_fault('thrust_loss')`: one rotor loses 70-85 % from mid-flight (its hover speed
    1.1-1.3x its top speed) on a random quad; it sits at its ceiling and the vehicle is lost,
    while its ESC telemetry shows it spinning: thrust_loss naming it within ONSET_TOL of the
    damage (was motor_failure: no motor stopped), then crash."""
    from logtool.sim import random_fault

    frame = random_airframe(seed)
    kw = random_fault('thrust_loss', seed, frame, duration=20.0)
    result = simulate(frame, SimConfig(manoeuvre='hover', duration=20.0, seed=seed, **kw))
    loss = result.config.faults.rotor_loss[0]
    path, _ = save_flight(result, tmp_path / 'f.ulg', groundtruth=False)
    with warnings.catch_warnings():
        warnings.simplefilter('ignore', LogImportWarning)
        log = open_log(path)
    a = analyse(log, airframe=frame, identify=False, replay=False)
    lost = [f for f in a.findings if f.code == 'thrust_loss']
    assert [f.motor for f in lost] == [loss.motor], a.findings
    assert lost[0].t[0] == pytest.approx(loss.t, abs=ONSET_TOL)
    assert 'its propeller, not its motor' in lost[0].evidence
    assert 'motor_failure' not in a.codes() and 'crash' in a.codes()
