"""Documented ranges of the parameters `logtool tune` proposes (one table, with its source).

Checked against the parameter metadata in the autopilots' sources (December 2026):
- PX4: `@min`/`@max` of src/modules/mc_rate_control/mc_rate_control_params.c (MC_*RATE_*),
  mc_att_control_params.c (MC_ROLL_P, MC_PITCH_P, MC_YAW_P),
  sensors/vehicle_angular_velocity/imu_gyro_parameters.c (IMU_GYRO_CUTOFF, IMU_DGYRO_CUTOFF,
  notch frequency 0-1000 Hz, bandwidth 0-100 Hz), mc_pos_control (MPC_THR_HOVER 0.1-0.8),
  lib/mixer_module/motor_params.c (THR_MDL_FAC 0-1).
- ArduPilot: `@Range` of AC_AttitudeControl_Multi.cpp (ATC_RAT_*), AC_AttitudeControl.cpp
  (ATC_ANG_*), AP_InertialSensor.cpp (INS_GYRO_FILTER), Filter/HarmonicNotchFilter.cpp
  (INS_HNTCH_*), AP_MotorsMulticopter.cpp (MOT_THST_HOVER, MOT_THST_EXPO).
Where firmware versions document different ranges, the intersection is kept, so a proposal inside
it is inside every version's range: PX4 MC_PITCHRATE_D has a 0.01 maximum only on roll in recent
versions (kept for both); ArduPilot INS_GYRO_FILTER is 0-127 Hz before 4.x and 0-256 Hz after
(0-127 kept); ATC_ANG_YAW_P is 3-6 in older and 3-12 in newer Copter (3-6 kept); MOT_THST_HOVER
is documented 0.2-0.8 and clamped to 0.125-0.6875 by the code (0.2-0.6875 kept).
None = no documented bound.
"""

from __future__ import annotations

from typing import Final

PX4_SOURCE: Final = 'PX4 parameter reference (docs.px4.io), parameter metadata min/max'
AP_SOURCE: Final = 'ArduPilot Copter parameter list (ardupilot.org), @Range'

# name -> (min, max, unit, source)
RANGES: Final[dict[str, tuple[float | None, float | None, str, str]]] = {}


def _add(names: list[str], lo: float | None, hi: float | None, unit: str, src: str) -> None:
    for n in names:
        RANGES[n] = (lo, hi, unit, src)


_add(['MC_ROLLRATE_P'], 0.01, 0.5, '1', PX4_SOURCE)
_add(['MC_PITCHRATE_P'], 0.01, 0.6, '1', PX4_SOURCE)
for _ax in ('ROLL', 'PITCH'):
    _add([f'MC_{_ax}RATE_I'], 0.0, None, '1/s', PX4_SOURCE)
    _add([f'MC_{_ax}RATE_D'], 0.0, 0.01, 's', PX4_SOURCE)
    _add([f'MC_{_ax}RATE_FF'], 0.0, None, '1', PX4_SOURCE)
    _add([f'MC_{_ax}RATE_K'], 0.01, 5.0, '1', PX4_SOURCE)
    _add([f'MC_{_ax}_P'], 0.0, 12.0, '1/s', PX4_SOURCE)
_add(['MC_YAWRATE_P'], 0.0, 0.6, '1', PX4_SOURCE)
_add(['MC_YAWRATE_I', 'MC_YAWRATE_D', 'MC_YAWRATE_FF'], 0.0, None, '-', PX4_SOURCE)
_add(['MC_YAWRATE_K'], 0.01, 5.0, '1', PX4_SOURCE)
_add(['MC_YAW_P'], 0.0, 5.0, '1/s', PX4_SOURCE)
_add(['IMU_GYRO_CUTOFF', 'IMU_DGYRO_CUTOFF', 'IMU_GYRO_NF0_FRQ', 'IMU_GYRO_NF1_FRQ'], 0.0,
     1000.0, 'Hz', PX4_SOURCE)
_add(['IMU_GYRO_NF0_BW', 'IMU_GYRO_NF1_BW'], 0.0, 100.0, 'Hz', PX4_SOURCE)
_add(['MPC_THR_HOVER'], 0.1, 0.8, '1', PX4_SOURCE)
_add(['THR_MDL_FAC'], 0.0, 1.0, '1', PX4_SOURCE)
for _ax in ('RLL', 'PIT'):
    _add([f'ATC_RAT_{_ax}_P'], 0.01, 0.5, '1', AP_SOURCE)
    _add([f'ATC_RAT_{_ax}_I'], 0.01, 2.0, '1', AP_SOURCE)
    _add([f'ATC_RAT_{_ax}_D'], 0.0, 0.05, '1', AP_SOURCE)
    _add([f'ATC_RAT_{_ax}_FF'], 0.0, 0.5, '1', AP_SOURCE)
    _add([f'ATC_RAT_{_ax}_FLTT', f'ATC_RAT_{_ax}_FLTD'], 5.0, 100.0, 'Hz', AP_SOURCE)
    _add([f'ATC_RAT_{_ax}_FLTE'], 0.0, 100.0, 'Hz', AP_SOURCE)
    _add([f'ATC_ANG_{_ax}_P'], 3.0, 12.0, '1/s', AP_SOURCE)
_add(['ATC_RAT_YAW_P'], 0.10, 2.50, '1', AP_SOURCE)
_add(['ATC_RAT_YAW_I'], 0.010, 1.0, '1', AP_SOURCE)
_add(['ATC_RAT_YAW_D'], 0.0, 0.02, '1', AP_SOURCE)
_add(['ATC_RAT_YAW_FF'], 0.0, 0.5, '1', AP_SOURCE)
_add(['ATC_RAT_YAW_FLTT'], 1.0, 50.0, 'Hz', AP_SOURCE)
_add(['ATC_RAT_YAW_FLTD'], 5.0, 50.0, 'Hz', AP_SOURCE)
_add(['ATC_RAT_YAW_FLTE'], 0.0, 20.0, 'Hz', AP_SOURCE)
_add(['ATC_ANG_YAW_P'], 3.0, 6.0, '1/s', AP_SOURCE)
_add(['INS_GYRO_FILTER'], 0.0, 127.0, 'Hz', AP_SOURCE)
_add(['INS_HNTCH_ENABLE'], 0.0, 1.0, '-', AP_SOURCE)
_add(['INS_HNTCH_FREQ'], 10.0, 495.0, 'Hz', AP_SOURCE)
_add(['INS_HNTCH_BW'], 5.0, 250.0, 'Hz', AP_SOURCE)
_add(['MOT_THST_HOVER'], 0.2, 0.6875, '1', AP_SOURCE)
_add(['MOT_THST_EXPO'], 0.25, 0.8, '1', AP_SOURCE)


def clip(name: str, value: float) -> tuple[float, bool]:
    """Value clipped to the documented range of `name`, and whether it was clipped.

    Raises:
        KeyError: `name` has no range in the table (never propose such a parameter).
    """
    lo, hi, _, _ = RANGES[name]
    v = value
    if lo is not None:
        v = max(v, lo)
    if hi is not None:
        v = min(v, hi)
    return v, v != value


def table() -> list[tuple[str, float | None, float | None, str, str]]:
    """Rows (name, min, max, unit, source), sorted by name."""
    return [(n, *RANGES[n]) for n in sorted(RANGES)]
