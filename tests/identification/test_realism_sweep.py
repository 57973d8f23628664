"""Slow sweep (run by hand): 8 random airframes per format (ULog, DataFlash) with rotor inertia,
thrust curve, c_T spread, motor delay, 1 kHz IMU and wind with gusts (logtool.sim.random_*).

Measured (|error| median / p90 / max): c_M/J_zz identified 16/16, 0.57 / 3.05 / 5.55 %, within
3 % in 14/16 (was 0.70 / 4.51 / 7.99 %, 13/16, before the RPM-to-IMU delay came from the
rigid-body regressions and the angular acceleration was sampled at the RPM times); J_r/J_zz
1.09 / 3.39 / 3.97 % (0.22 / 0.56 / 0.72 % before: the RPM-time sampling makes the angular
acceleration noisier); J_xx 0.18 / 0.51 / 0.71 %; J_yy 0.26 / 0.78 / 0.96 %. The wider sweep
with vibration and 50-250 Hz logging, both formats, 20 + 20 airframes, is bench/sweep_identify.py.
"""

from __future__ import annotations

import tempfile
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from identification import identify_airframe
from logtool import open_log
from logtool.airframe import Airframe
from logtool.sim import SensorConfig, SimConfig, save_flight, simulate
from logtool.sim.random_frames import random_airframe, random_realism, random_wind

SLOW_LOG_CASES = [('.ulg', s) for s in range(301, 307)] + [('.bin', s) for s in range(401, 407)]
CASES = [('.ulg', s) for s in range(101, 109)] + [('.bin', s) for s in range(201, 209)]


def yaw_errors(suffix: str, seed: int) -> dict[str, float | None]:
    """Fly one random airframe with realism and wind; return relative errors per parameter."""
    fr = random_airframe(seed)
    cfg = SimConfig(manoeuvre='identification', duration=60.0, seed=seed,
                    sensors=SensorConfig(esc_rate_hz=100.0), realism=random_realism(seed),
                    disturbances=random_wind(seed))
    with tempfile.TemporaryDirectory() as d:
        path, _ = save_flight(simulate(fr, cfg), Path(d) / f'f{suffix}', groundtruth=False)
        res = identify_airframe(open_log(path), Airframe(fr.name, fr.mass, fr.rotors,
                                                         J_zz=fr.J_zz))
    truth = {'c_M_over_J_zz': fr.c_M / fr.J_zz, 'J_r_over_J_zz': fr.J_r / fr.J_zz,
             'J_xx': fr.J_xx, 'J_yy': fr.J_yy}
    p = res.parameters
    return {k: (p[k].value / v - 1 if p[k].identifiable else None) for k, v in truth.items()}


@pytest.mark.slow
def test_realism_sweep() -> None:
    rows = [yaw_errors(suffix, seed) for suffix, seed in CASES]
    for name, within, share, worst in (('c_M_over_J_zz', 0.03, 0.75, 0.10),
                                       ('J_r_over_J_zz', 0.05, 0.9, 0.05),
                                       ('J_xx', 0.05, 0.9, 0.05), ('J_yy', 0.05, 0.9, 0.05)):
        errs = [r[name] for r in rows]
        assert all(e is not None for e in errs), f'{name} not identified in every case'
        a = np.abs(np.array(errs))
        assert np.mean(a <= within) >= share and a.max() <= worst, f'{name}: {np.round(a, 4)}'


def motor_map_fit(suffix: str, seed: int, *, log_rate_hz: float = 50.0,
                  thr_mdl_fac: float | None = None,
                  manoeuvre: str = 'identification') -> dict[str, Any]:
    """Motor commands logged at `log_rate_hz` (snapshots of the 250 Hz loop), RPM at 100 Hz,
    realism and wind on (the drawn thrust curve, or `thr_mdl_fac`): (relative error,
    error / stderr) of C_r and w_b, None where not identified, C_r's extra and segments."""
    fr = random_airframe(seed)
    realism = random_realism(seed)
    if thr_mdl_fac is not None:
        realism = replace(realism, thr_mdl_fac=thr_mdl_fac)
    duration = 66.0 if manoeuvre == 'identification_takeoff' else 60.0
    cfg = SimConfig(manoeuvre=manoeuvre, duration=duration, seed=seed,
                    log_rate_hz=log_rate_hz, sensors=SensorConfig(esc_rate_hz=100.0),
                    realism=realism, disturbances=random_wind(seed))
    with tempfile.TemporaryDirectory() as d:
        path, _ = save_flight(simulate(fr, cfg), Path(d) / f'f{suffix}', groundtruth=False)
        p = identify_airframe(open_log(path), Airframe(fr.name, fr.mass, fr.rotors,
                                                       J_zz=fr.J_zz)).parameters
    out: dict[str, Any] = {'extra': p['C_r'].extra, 'segments': p['C_r'].segments}
    for k in ('C_r', 'w_b'):
        true = getattr(fr, k)
        out[k] = ((p[k].value / true - 1, (p[k].value - true) / p[k].stderr)
                  if p[k].identifiable else None)
    return out


def motor_map_errors(suffix: str, seed: int) -> dict[str, tuple[float, float] | None]:
    """motor_map_fit's C_r and w_b rows at 50 Hz command logs and the drawn thrust curve."""
    got = motor_map_fit(suffix, seed)
    return {k: got[k] for k in ('C_r', 'w_b')}


@pytest.mark.slow
def test_motor_map_from_50_hz_command_logs() -> None:
    """Window-integral motor map (identification.motor_integral). Measured on these 12:
    C_r identified 12/12, within 1 % in 10/12 (max 2.8 %); w_b identified 10/12, 0.1-8 % off
    (the thrust-curve factor trades off against it; on 2 of them the bend is not significant
    and the affine map is given, its stderr covering the bend).
    With the cluster-robust (CR2) stderr, |z| <= 2.0 on 19 of the 22 rows; DataFlash 401 and
    403 have C_r / w_b at 2.9 / 3.0 and 2.0 / 3.1: their thrust-curve factor is 3 stderrs
    off (0.575 +- 0.007 against 0.552; 0.711 +- 0.004 against 0.724), a bias of these 60 s
    flights at 50 Hz that the residuals do not show (2 s or 4 s blocks alike). With the block
    bootstrap it replaced |z| was <= 1.5 here, but 3-7x too wide on the 80-airframe sweep.
    Before the curve-slope scaling and the bend test: within 1 % in 9/12 (max 4.5 %),
    |z| <= 2.1; w_b 7/12, 2-11 % off."""
    rows = [motor_map_errors(suffix, seed) for suffix, seed in SLOW_LOG_CASES]
    c_r = [r['C_r'] for r in rows]
    assert all(c is not None for c in c_r), 'C_r not identified from a 50 Hz command log'
    err = np.abs([c[0] for c in c_r])  # type: ignore[index]
    assert np.mean(err <= 0.01) >= 0.7 and err.max() <= 0.05, np.round(err, 4)
    z = [abs(v[1]) for r in rows for v in r.values() if v is not None]
    assert max(z) <= 3.5 and np.mean(np.array(z) <= 2.0) >= 0.8, np.round(z, 2)


AFFINE_CASES = [('.ulg', 1014), ('.ulg', 1005), ('.bin', 2006), ('.bin', 2013)]


@pytest.mark.slow
def test_affine_motor_from_command_snapshots_is_not_bent() -> None:
    """An affine motor (thrust-curve factor 1) with the commands logged at 100 Hz, snapshots
    of the 250 Hz loop: the window-integral map finds no significant bend and gives the affine
    map. Before each window was scaled by the curve's slope (motor_integral._sums), the sampling
    noise favoured f = 0.88-0.90 on these cases (bench/sweep_identify.py --thr-mdl-fac 1) and
    C_r came out 3-5 % high; measured now: within 0.05 %."""
    for suffix, seed in AFFINE_CASES:
        got = motor_map_fit(suffix, seed, log_rate_hz=100.0, thr_mdl_fac=1.0)
        assert got['extra']['motor_map_model'] == 'affine', (suffix, seed, got['extra'])
        err, z = got['C_r']
        assert abs(err) <= 0.005 and abs(z) <= 3.0, (suffix, seed, got)
        if got['w_b'] is not None:
            assert abs(got['w_b'][0]) <= 0.01 and abs(got['w_b'][1]) <= 3.0, (suffix, seed, got)


# (suffix, seed, thrust-curve factor, the bend is told from affine; None: either)
BENT_CASES = [('.ulg', 1010, 0.94, True), ('.ulg', 1002, 0.94, True),
              ('.bin', 2012, 0.93, True), ('.bin', 2008, 0.98, True),
              ('.ulg', 1002, 0.97, None), ('.bin', 2003, 0.99, False)]


@pytest.mark.slow
def test_motor_map_uses_the_armed_idle_on_the_ground() -> None:
    """Thrust curves just short of affine (f 0.93-0.99), commands logged at 100 Hz, flown as a
    real identification flight (3 s armed idle on the ground, a climb, the sequence): the map
    takes the idle and the take-off (segment 'armed+rpm' from 1 s after arming). Where it tells
    the bend (4 of these 6), C_r lands within 0.3 % and w_b within 1.5 %; started in the air the
    same four had C_r 0.3-2.7 % off, w_b identified on one (1.5 % off), two taken for affine
    (measured December 2026). Since the simulated idle is steady (every output at the idle
    command, then the take-off slew, as the autopilots hold it) its RPM sits on one 10 rpm
    step: .bin 2008 (f 0.98) has w_b -1.4 % at z -0.85 and C_r +0.20 %, the others within
    0.44 % and 0.07 %. Where it does not (f 0.99: C_r 0.5 %, w_b 4.4 % off) the stated
    errors still cover it. f 0.97 sits at the test's edge: with the bootstrap's inflation the
    bend was not told (C_r 1.3 %, w_b 8.5 % off); with the cluster-robust one it is (f 0.977 +-
    0.004, C_r -0.25 %, w_b +1.8 %, |z| 1.5)."""
    for suffix, seed, f, told in BENT_CASES:
        got = motor_map_fit(suffix, seed, log_rate_hz=100.0, thr_mdl_fac=f,
                            manoeuvre='identification_takeoff')
        assert got['segments'] and got['segments'][0].startswith('armed+rpm 1.'), got['segments']
        bent = got['extra']['motor_map_model'] == 'thrust_curve'
        assert told is None or bent == told, (suffix, seed, got)
        for k, tol in (('C_r', 0.003), ('w_b', 0.015)):
            assert got[k] is not None, (suffix, seed, k)
            err, z = got[k]
            assert abs(z) <= 3.0 and (abs(err) <= tol or not told), (suffix, seed, k, got)


def test_yaw_from_50_hz_esc_telemetry_is_fitted_between_the_samples() -> None:
    """ESC rotor speeds at 50 Hz (samples 20 ms apart, about the motor lag), motor commands at
    100 Hz, realism and wind on: c_M/J_zz comes from the yaw equation between the RPM samples
    (torque._yaw_between_samples) and lands within 1.5 % on 4 random airframes; the grid fit
    was 3-7 % off on such cases of bench/sweep_identify.py (.ulg 1009, 1016, 1018)."""
    for seed in (1009, 1016, 1018, 1010):
        fr = random_airframe(seed)
        cfg = SimConfig(manoeuvre='identification', duration=60.0, seed=seed,
                        log_rate_hz=100.0,
                        sensors=SensorConfig(imu_rate_hz=250.0, esc_rate_hz=50.0),
                        realism=random_realism(seed), disturbances=random_wind(seed))
        with tempfile.TemporaryDirectory() as d:
            path, _ = save_flight(simulate(fr, cfg), Path(d) / 'f.ulg', groundtruth=False)
            res = identify_airframe(open_log(path), Airframe(fr.name, fr.mass, fr.rotors,
                                                             J_zz=fr.J_zz))
        est = res.parameters['c_M_over_J_zz']
        assert est.identifiable, f'{seed}: {est.reason}'
        assert 'between the RPM samples' in (est.note or ''), est.note
        err = est.value / (fr.c_M / fr.J_zz) - 1
        assert abs(err) <= 0.015, f'{seed}: {err:+.2%}'
        assert abs(err) <= 3 * est.stderr / est.value, f'{seed}: {err:+.2%} vs {est.stderr:.3g}'


@pytest.mark.slow
def test_drag_from_the_navigation_velocity_when_vibration_aliases() -> None:
    """Blade-pass vibration of 1.5 g on a 1 kHz IMU logged at 250 Hz by picking samples (the
    alias sweeps through the drag band), wind with gusts and turbulence: the accelerometer
    cannot tell drag from the wind; the navigation velocity's derivative can, so C_d_x comes
    from it, within 15 % and 3 stated errors (measured: 8.5 % and 0.2 % off). c_T, from
    whichever specific force states the smaller error, lands within 1 % of the rotors' mean.
    The simulator's navigation velocity is the truth plus white noise: a real navigation
    filter's carries some of the IMU's errors, so these are the best case."""
    from identification.drag import _fit_drag
    from identification.segments import masks
    from identification.signals import build_signals
    from logtool.sim.faults import Faults
    for suffix, seed in (('.ulg', 1002), ('.bin', 2000)):
        fr = random_airframe(seed)
        cfg = SimConfig(manoeuvre='identification_takeoff', duration=66.0, seed=seed,
                        log_rate_hz=125.0, sensors=SensorConfig(imu_rate_hz=250.0),
                        realism=random_realism(seed), disturbances=random_wind(seed),
                        faults=Faults(vibration_g=1.5))
        result = simulate(fr, cfg)
        with tempfile.TemporaryDirectory() as d:
            path, _ = save_flight(result, Path(d) / f'f{suffix}', groundtruth=False)
            log = open_log(path)
            res = identify_airframe(log, Airframe(fr.name, fr.mass, fr.rotors, J_zz=fr.J_zz))
        c_t = res.parameters['c_T']
        true_c_t = result.truth['c_T_trimmed_hover']
        assert abs(c_t.value / true_c_t - 1) <= 0.01 and abs(c_t.value - true_c_t) <= 3 * \
            c_t.stderr, (c_t.value / true_c_t - 1, c_t.extra)
        est = res.parameters['C_d_x']
        assert est.identifiable, est.reason
        assert est.extra['specific_force_source'] == "the navigation velocity's derivative"
        assert abs(est.value / fr.C_d_x - 1) <= 0.15, est.value / fr.C_d_x - 1
        assert abs(est.value - fr.C_d_x) <= 3 * est.stderr
        sig = build_signals(log, 4)
        m = masks(sig, log.phases.armed, log.phases.in_air)
        acc = _fit_drag(sig, m.in_air & m.rpm, fr.mass, res.parameters['c_T'], np.ones(4),
                        np.nan_to_num(sig.accel), 'the accelerometer')['C_d_x']
        assert not acc.identifiable or acc.stderr > est.stderr


@pytest.mark.parametrize(('suffix', 'seed'), [('.ulg', 1003), ('.bin', 2000)])
def test_sideways_drag_from_the_fast_east_leg(suffix: str, seed: int) -> None:
    """The identification sequence's last leg flies east at 6 m/s, as fast as the north leg:
    with only the 4 m/s east leg (a 66 s flight) C_d_y is not separable from the wind in
    these two cases; with the fast leg (79 s) it is within 15 % and 3 stated errors
    (wind, gust, turbulence and 1 g aliased vibration on)."""
    from logtool.sim.faults import Faults
    fr = random_airframe(seed)
    got = {}
    for duration in (66.0, 79.0):
        cfg = SimConfig(manoeuvre='identification_takeoff', duration=duration, seed=seed,
                        log_rate_hz=125.0, sensors=SensorConfig(imu_rate_hz=250.0),
                        realism=random_realism(seed), disturbances=random_wind(seed),
                        faults=Faults(vibration_g=1.0))
        with tempfile.TemporaryDirectory() as d:
            path, _ = save_flight(simulate(fr, cfg), Path(d) / f'f{suffix}', groundtruth=False)
            res = identify_airframe(open_log(path), Airframe(fr.name, fr.mass, fr.rotors,
                                                             J_zz=fr.J_zz))
        got[duration] = res.parameters['C_d_y']
    assert not got[66.0].identifiable, got[66.0].value
    est = got[79.0]
    assert est.identifiable, est.reason
    assert abs(est.value / fr.C_d_y - 1) <= 0.15, est.value / fr.C_d_y - 1
    assert abs(est.value - fr.C_d_y) <= 3 * est.stderr


def test_blade_pass_folded_by_a_slow_accelerometer_is_no_pole_count_error() -> None:
    """Accelerometer at 125 Hz (picked from a 1 kHz IMU) beside a 250 Hz gyro log, rotor line
    85 Hz: the 170 Hz blade pass folds to ~45 Hz, 0.51x the rotor line. The check reads the
    accelerometer's own rate, which cannot show an 85 Hz line (pole_count_unchecked), and the
    RPM-based values stay (the check had read the gyro's 250 Hz and blocked them all)."""
    from identification.segments import masks
    from identification.signals import build_signals
    from identification.telemetry import pole_count
    from logtool.sim.faults import Faults
    seed = 1019
    fr = random_airframe(seed)
    cfg = SimConfig(manoeuvre='identification_takeoff', duration=40.0, seed=seed,
                    log_rate_hz=250.0, sensors=SensorConfig(imu_rate_hz=125.0, esc_rate_hz=100.0),
                    realism=random_realism(seed), disturbances=random_wind(seed),
                    faults=Faults(vibration_g=1.5))
    with tempfile.TemporaryDirectory() as d:
        path, _ = save_flight(simulate(fr, cfg), Path(d) / 'f.ulg', groundtruth=False)
        log = open_log(path)
        sig = build_signals(log, 4)
        finding = pole_count(sig, masks(sig, log.phases.armed, log.phases.in_air).hover)
        assert finding is not None and finding.code == 'pole_count_unchecked', finding
        res = identify_airframe(log, Airframe(fr.name, fr.mass, fr.rotors, J_zz=fr.J_zz))
    assert res.parameters['c_T'].identifiable, res.parameters['c_T'].reason


@pytest.mark.slow
def test_motor_lag_from_50_hz_command_snapshots() -> None:
    """Sweep airframe .bin 2000 logs its motor commands at 50 Hz (snapshots of the 250 Hz loop):
    the output-error fit reads their sampling error as input and lengthens T_m to smooth it
    (+5.4 % there); T_m comes from the window-integral fit, measured +0.07 %."""
    import sys

    from tests.conftest import REPO

    sys.path.insert(0, str(REPO / 'bench'))
    from sweep_identify import run_case

    row = run_case('.bin', 2000)['rows']['T_m']
    assert row['identified'] and abs(row['error']) <= 0.01 and abs(row['z']) <= 3.0, row


def test_frozen_runs_are_readings_held_at_one_value() -> None:
    """A reading repeated for >= FROZEN_S is held (a quantised speed standing still); a reading
    that changes every sample, or repeats only briefly, is not."""
    from identification.motor_integral import FROZEN_S, frozen_runs

    t = np.arange(0.0, 2.0, 0.01)
    w = np.column_stack([np.where(t < 0.5, 345.575, 345.575 + 100.0 * (t - 0.5)),
                         np.round(300.0 + 10.0 * np.sin(7.0 * t), 3)])
    w[100:105, 1] = w[100, 1]              # held for 40 ms only
    got = frozen_runs(t, w)
    assert got[:, 0].sum() == np.count_nonzero(t < 0.5) + 1 and not got[:, 1].any()
    assert FROZEN_S > 0.05


@pytest.mark.slow
@pytest.mark.parametrize(('suffix', 'seed'), [('.ulg', 1000), ('.bin', 2039)])
def test_a_held_rpm_reading_at_the_idle_is_in_the_motor_map_error(suffix, seed,
                                                                     monkeypatch) -> None:
    """At the armed idle every rotor holds one command, so its ESC RPM (10 rpm steps) sits on
    one step and the idle's mean speed is off by up to half a step whatever the number of
    samples. The idle is the map's lowest command, so w_b follows it. Measured on these two
    (40 s, commands at 250 Hz): w_b -0.26 / -0.74 % off; without the held-reading term the
    stated errors gave z -4.1 / -5.2 (C_r 2.9 / 8.3), with it -0.95 / -1.45 (C_r 0.8 / 1.1);
    on .bin 2039 the output-error map (complete log) is given, its stderr widened by the
    difference to the window fit's."""
    import identification.motor_integral as mi

    fr = random_airframe(seed)
    cfg = SimConfig(manoeuvre='identification_takeoff', duration=40.0, seed=seed,
                    log_rate_hz=250.0, sensors=SensorConfig(esc_rate_hz=100.0),
                    realism=random_realism(seed), disturbances=random_wind(seed))
    owner = Airframe(fr.name, fr.mass, fr.rotors, J_zz=fr.J_zz)
    with tempfile.TemporaryDirectory() as d:
        path, _ = save_flight(simulate(fr, cfg), Path(d) / f'f{suffix}', groundtruth=False)

        def z_of() -> dict[str, float]:
            p = identify_airframe(open_log(path), owner).parameters
            notes.append((p['w_b'].extra.get('motor_map_method'), p['w_b'].note or ''))
            return {k: (p[k].value - getattr(fr, k)) / p[k].stderr for k in ('C_r', 'w_b')}

        notes: list[tuple[str, str]] = []
        honest = z_of()
        method, note = notes[0]   # the window-integral map says what its stderr holds
        assert method != 'window_integral' or 'held one value (telemetry steps of 10 rpm' in note
        monkeypatch.setattr(mi, '_quantisation_se', lambda *a, **k: (0, 0.0, np.zeros(4)))
        without = z_of()
    assert abs(honest['C_r']) <= 2.0 and abs(honest['w_b']) <= 2.0, honest
    assert max(abs(without['C_r']), abs(without['w_b'])) > 3.0, without


@pytest.mark.slow
def test_a_gust_inside_a_wind_piece_is_in_the_drag_error() -> None:
    """Sweep airframes .ulg 1005 and 1007: a 1.1-1.7 m/s gust against the 6 m/s north leg
    raises the airspeed for 2-3 s inside one 30 s wind piece, and C_d_x comes out +24 / +13 %
    (measured). With 30 s pieces alone that stood at z 4.9 / 2.8; with the change against
    15 s pieces in the error, z 2.8 / 1.4."""
    import sys

    from tests.conftest import REPO

    sys.path.insert(0, str(REPO / 'bench'))
    from sweep_identify import run_case

    for seed, worst in ((1005, 3.0), (1007, 2.0)):
        row = run_case('.ulg', seed)['rows']['C_d_x']
        assert row['identified'] and 0.1 < row['error'] < 0.3, (seed, row)
        assert abs(row['z']) <= worst, (seed, row)
