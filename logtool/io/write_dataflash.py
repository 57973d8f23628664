"""Write log streams as an ArduPilot DataFlash .bin file (ArduCopter 4.x message formats).

Messages are `A3 95 <type> <body>`; FMT records (type 128) define IMU, GYR, RATE, ATT, RCOU,
ESC, BAT, CTUN, XKF1, MODE, PARM, MSG, VIBE, EV with ArduPilot's names, format codes and FMTU
unit/multiplier strings (copied from a 4.2 SITL log). Format codes c/C/e/E carry value x 100
as integers, as ArduPilot writes them; pymavlink divides them back. Input streams:
logtool/sim/streams.py (SI).
Quad-X output order: ArduCopter's (1 front-right CCW, 2 rear-left CCW, 3 front-left CW,
4 rear-right CW), the same as PX4's.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Final

import numpy as np

from logtool.airframe import Airframe

HEAD: Final = b'\xa3\x95'
T0_US: Final = 20_000_000
_CODES: Final = {'Q': '<u8', 'q': '<i8', 'B': 'u1', 'b': 'i1', 'H': '<u2', 'h': '<i2', 'I': '<u4',
                 'i': '<i4', 'f': '<f4', 'd': '<f8', 'n': 'S4', 'N': 'S16', 'Z': 'S64',
                 'c': '<i2', 'C': '<u2', 'e': '<i4', 'E': '<u4', 'L': '<i4', 'M': 'u1'}
_SCALE: Final = {'c': 100.0, 'C': 100.0, 'e': 100.0, 'E': 100.0, 'L': 1e7}
DEG: Final = 180.0 / math.pi
RPM_PER_RAD_S: Final = 60.0 / (2.0 * math.pi)
# ArduCopter mode numbers for the PX4 nav_states the simulator uses
EV_ARMED, EV_DISARMED, EV_LAND_COMPLETE, EV_NOT_LANDED = 10, 11, 18, 28  # AP_Logger LogEvent
NAV_TO_COPTER_MODE: Final = {2: 16, 3: 3, 1: 2, 0: 0, 10: 1, 14: 4}  # POSHOLD, AUTO, ALT_HOLD ...
Streams = Mapping[str, Mapping[str, np.ndarray]]


@dataclass(frozen=True, slots=True)
class DfSpec:
    """One DataFlash message type: id, name, format codes, columns, FMTU units and multipliers."""

    type_id: int
    name: str
    fmt: str
    columns: str
    units: str
    mults: str

    @property
    def dtype(self) -> np.dtype:
        """Return the packed body dtype."""
        return np.dtype([(c, _CODES[f]) for c, f in zip(self.columns.split(','), self.fmt,
                                                        strict=True)])


SPECS: Final = {s.name: s for s in (
    DfSpec(128, 'FMT', 'BBnNZ', 'Type,Length,Name,Format,Columns', '-----', '-----'),
    DfSpec(177, 'FMTU', 'QBNN', 'TimeUS,FmtType,UnitIds,MultIds', 's---', 'F---'),
    DfSpec(178, 'UNIT', 'QbZ', 'TimeUS,Id,Label', 's--', 'F--'),
    DfSpec(179, 'MULT', 'Qbd', 'TimeUS,Id,Mult', 's--', 'F--'),
    DfSpec(64, 'PARM', 'QNf', 'TimeUS,Name,Value', 's--', 'F--'),
    DfSpec(91, 'MSG', 'QZ', 'TimeUS,Message', 's-', 'F-'),
    DfSpec(127, 'MODE', 'QMBB', 'TimeUS,Mode,ModeNum,Rsn', 's---', 'F---'),
    DfSpec(162, 'IMU', 'QBffffffIIfBBHH',
           'TimeUS,I,GyrX,GyrY,GyrZ,AccX,AccY,AccZ,EG,EA,T,GH,AH,GHz,AHz',
           's#EEEooo--O--zz', 'F-000000-----00'),
    DfSpec(165, 'GYR', 'QBQfff', 'TimeUS,I,SampleUS,GyrX,GyrY,GyrZ', 's#sEEE', 'F-F000'),
    DfSpec(103, 'RATE', 'Qffffffffffff', 'TimeUS,RDes,R,ROut,PDes,P,POut,YDes,Y,YOut,ADes,A,AOut',
           'skk-kk-kk-oo-', 'F?????????BB-'),
    DfSpec(100, 'ATT', 'QccccCCCCB',
           'TimeUS,DesRoll,Roll,DesPitch,Pitch,DesYaw,Yaw,ErrRP,ErrYaw,AEKF',
           'sddddhhdh-', 'FBBBBBBBB-'),
    DfSpec(94, 'RCOU', 'QHHHHHHHHHHHHHH', 'TimeUS,' + ','.join(f'C{i}' for i in range(1, 15)),
           'sYYYYYYYYYYYYYY', 'F--------------'),
    DfSpec(113, 'ESC', 'QBeeffcfcf', 'TimeUS,Instance,RPM,RawRPM,Volt,Curr,Temp,CTot,MotTemp,Err',
           's#qqvAOaO%', 'F-BB--BCB-'),
    DfSpec(114, 'BAT', 'QBfffffcfB',
           'TimeUS,Instance,Volt,VoltR,Curr,CurrTot,EnrgTot,Temp,Res,RemPct',
           's#vvAaXOw%', 'F-000C0?00'),
    DfSpec(1, 'CTUN', 'Qffffffefffhh',
           'TimeUS,ThI,ABst,ThO,ThH,DAlt,Alt,BAlt,DSAlt,SAlt,TAlt,DCRt,CRt',
           's----mmmmmmnn', 'F----00B000BB'),
    DfSpec(105, 'EV', 'QB', 'TimeUS,Id', 's-', 'F-'),
    DfSpec(104, 'VIBE', 'QBfffI', 'TimeUS,IMU,VibeX,VibeY,VibeZ,Clip', 's#ooo-', 'F-000-'),
    DfSpec(150, 'POS', 'QLLfff', 'TimeUS,Lat,Lng,Alt,RelHomeAlt,RelOriginAlt', 'sDUmmm',
           'FGG000'),
    DfSpec(76, 'XKF1', 'QBccCfffffffccce',
           'TimeUS,C,Roll,Pitch,Yaw,VN,VE,VD,dPD,PN,PE,PD,GX,GY,GZ,OH',
           's#ddhnnnnmmmkkkm', 'F-BBB0000000BBBB'),
)}
_UNITS: Final = {'-': '', '#': 'instance', 's': 's', 'E': 'rad/s', 'o': 'm/s/s', 'O': 'degC',
                 'z': 'Hz', 'k': 'deg/s', 'd': 'deg', 'h': 'degheading', 'Y': 'us', 'q': 'rpm',
                 'v': 'V', 'A': 'A', 'a': 'Ah', '%': '%', 'X': 'W.h', 'w': 'Ohm', 'm': 'm',
                 'n': 'm/s', 'D': 'deglatitude', 'U': 'deglongitude'}
_MULTS: Final = {'-': 0.0, '?': 1.0, '0': 1.0, 'B': 0.01, 'C': 0.001, 'F': 1e-6, 'G': 1e-7}


def _block(spec: DfSpec, values: Mapping[str, np.ndarray | float | bytes], n: int,
           ) -> np.ndarray:
    """Return the complete messages of one type as a byte matrix (n, 3 + body length)."""
    body = spec.dtype
    full = np.dtype([('h0', 'u1'), ('h1', 'u1'), ('type', 'u1'), ('b', body)])
    rec = np.zeros(n, dtype=full)
    rec['h0'], rec['h1'], rec['type'] = HEAD[0], HEAD[1], spec.type_id
    for col, code in zip(spec.columns.split(','), spec.fmt, strict=True):
        if col not in values:
            continue
        v = values[col]
        if code in 'nNZ':
            rec['b'][col] = v
        elif code in _SCALE:
            rec['b'][col] = np.round(np.asarray(v, dtype=np.float64) * _SCALE[code])
        else:
            rec['b'][col] = v
    return rec.view(np.uint8).reshape(n, full.itemsize)


def _us(t: np.ndarray) -> np.ndarray:
    return T0_US + np.round(np.asarray(t) * 1e6).astype(np.int64)


def _resample(t: np.ndarray, src: Mapping[str, np.ndarray], col: str) -> np.ndarray:
    return np.interp(t, src['t'], src[col])


def df_messages(streams: Streams, *, n_motors: int, parameters: Mapping[str, float],
                texts: list[tuple[float, str]] = (),
                ) -> tuple[int, list[tuple[np.ndarray, np.ndarray]]]:
    """Return the number of header parts and (TimeUS, byte matrix) per message type.

    The header parts (FMT, UNIT, MULT, FMTU, PARM) come first and are written in that order.
    """
    out: list[tuple[np.ndarray, np.ndarray]] = []
    used = [s for s in SPECS.values() if s.name != 'FMT']
    if 'gyro_raw' in streams:   # raw IMU logging of the primary gyro, before the filters
        parameters = {**parameters, 'INS_RAW_LOG_OPT': 1.0}

    def add(name: str, t: np.ndarray, values: dict) -> None:
        ts = _us(t)
        out.append((ts, _block(SPECS[name], {'TimeUS': ts, **values}, len(ts))))

    fmt = SPECS['FMT']
    specs = [fmt, *used]
    out.append((np.zeros(len(specs), dtype=np.int64), _block(fmt, {
        'Type': np.array([s.type_id for s in specs]),
        'Length': np.array([3 + s.dtype.itemsize for s in specs]),
        'Name': np.array([s.name.encode() for s in specs]),
        'Format': np.array([s.fmt.encode() for s in specs]),
        'Columns': np.array([s.columns.encode() for s in specs])}, len(specs))))
    add('UNIT', np.zeros(len(_UNITS)), {'Id': np.array([ord(k) for k in _UNITS]),
                                        'Label': np.array([v.encode() for v in _UNITS.values()])})
    add('MULT', np.zeros(len(_MULTS)), {'Id': np.array([ord(k) for k in _MULTS]),
                                        'Mult': np.array(list(_MULTS.values()))})
    add('FMTU', np.zeros(len(used)), {'FmtType': np.array([s.type_id for s in used]),
                                      'UnitIds': np.array([s.units.encode() for s in used]),
                                      'MultIds': np.array([s.mults.encode() for s in used])})
    names = list(parameters)
    add('PARM', np.zeros(len(names)), {'Name': np.array([k.encode() for k in names]),
                                       'Value': np.array([float(parameters[k]) for k in names])})
    n_head = len(out)
    if texts:
        add('MSG', np.array([t for t, _ in texts]),
            {'Message': np.array([m.encode()[:64] for _, m in texts])})
    if 'imu' in streams:
        s = streams['imu']
        rate = 1.0 / float(np.median(np.diff(s['t'])))
        add('IMU', s['t'], {'I': 0, 'GyrX': s['gyro_x'], 'GyrY': s['gyro_y'], 'GyrZ': s['gyro_z'],
                            'AccX': s['accel_x'], 'AccY': s['accel_y'], 'AccZ': s['accel_z'],
                            'T': 25.0, 'GH': 1, 'AH': 1, 'GHz': round(rate), 'AHz': round(rate)})
    if 'gyro_raw' in streams:   # every sample on SampleUS, written in bursts of ten (TimeUS)
        s = streams['gyro_raw']
        t = np.asarray(s['t'], dtype=np.float64)
        burst = np.minimum((np.arange(len(t)) // 10) * 10 + 9, len(t) - 1)
        add('GYR', t[burst], {'I': 0, 'SampleUS': _us(t), 'GyrX': s['gyro_x'],
                              'GyrY': s['gyro_y'], 'GyrZ': s['gyro_z']})
    if 'landed' in streams:  # ArduCopter events: armed at the start, land detector changes
        s = streams['landed']
        flying = np.asarray(s['landed']) == 0
        ids = np.where(flying, EV_NOT_LANDED, EV_LAND_COMPLETE)
        keep = np.r_[True, flying[1:] != flying[:-1]]
        armed = streams.get('armed', {'t': np.zeros(1), 'armed': np.ones(1)})
        arm_ids = np.where(np.asarray(armed['armed']) > 0, EV_ARMED, EV_DISARMED)
        t_ev = np.r_[armed['t'], s['t'][keep]]
        order = np.argsort(t_ev, kind='stable')
        add('EV', t_ev[order], {'Id': np.r_[arm_ids, ids[keep]][order]})
    if 'vibration' in streams:  # ArduPilot VIBE: levels [m/s^2], cumulative clip count
        s = streams['vibration']
        add('VIBE', s['t'], {'IMU': 0, 'VibeX': s['vibe_x'], 'VibeY': s['vibe_y'],
                             'VibeZ': s['vibe_z'], 'Clip': np.round(s['clip'])})
    if 'rates_setpoint' in streams and 'angular_velocity' in streams:
        s, g = streams['rates_setpoint'], streams['angular_velocity']
        tq = streams.get('torque_setpoint', {'t': s['t'], 'x': 0 * s['t'], 'y': 0 * s['t'],
                                             'z': 0 * s['t']})
        vals = {'AOut': s['thrust']}
        for ax, (des, act, o) in zip('xyz', (('RDes', 'R', 'ROut'), ('PDes', 'P', 'POut'),
                                             ('YDes', 'Y', 'YOut')), strict=True):
            vals[des] = s[ax] * DEG
            vals[act] = _resample(s['t'], g, ax) * DEG
            vals[o] = _resample(s['t'], tq, ax)
        if 'local_position' in streams and 'trajectory_setpoint' in streams:
            lp, sp = streams['local_position'], streams['trajectory_setpoint']
            # vertical acceleration, up positive [cm/s^2] (FMTU mult B), from the NED velocities
            vals['A'] = -np.gradient(_resample(s['t'], lp, 'vz'), s['t']) * 100.0
            vals['ADes'] = -np.gradient(_resample(s['t'], sp, 'vz'), s['t']) * 100.0
        add('RATE', s['t'], vals)
    if 'attitude' in streams and 'attitude_setpoint' in streams:
        a, sp = streams['attitude'], streams['attitude_setpoint']
        q = np.column_stack([a[c] for c in 'wxyz'])
        roll = np.arctan2(2 * (q[:, 0] * q[:, 1] + q[:, 2] * q[:, 3]),
                          1 - 2 * (q[:, 1] ** 2 + q[:, 2] ** 2))
        pitch = np.arcsin(np.clip(2 * (q[:, 0] * q[:, 2] - q[:, 3] * q[:, 1]), -1, 1))
        yaw = np.arctan2(2 * (q[:, 0] * q[:, 3] + q[:, 1] * q[:, 2]),
                         1 - 2 * (q[:, 2] ** 2 + q[:, 3] ** 2))
        des = {k: _resample(a['t'], sp, k) for k in ('roll', 'pitch')}
        des_yaw = np.interp(a['t'], sp['t'], np.unwrap(sp['yaw']))
        add('ATT', a['t'], {'DesRoll': des['roll'] * DEG, 'Roll': roll * DEG,
                            'DesPitch': des['pitch'] * DEG, 'Pitch': pitch * DEG,
                            'DesYaw': (des_yaw * DEG) % 360.0, 'Yaw': (yaw * DEG) % 360.0,
                            'AEKF': 3})
        if 'local_position' in streams:
            lp = streams['local_position']
            vals = {c: _resample(a['t'], lp, k) for c, k in
                    (('VN', 'vx'), ('VE', 'vy'), ('VD', 'vz'), ('PN', 'x'), ('PE', 'y'),
                     ('PD', 'z'))}
            add('XKF1', a['t'], {'C': 0, 'Roll': roll * DEG, 'Pitch': pitch * DEG,
                                 'Yaw': (yaw * DEG) % 360.0, 'dPD': vals['VD'], **vals})
    if 'global_position' in streams:  # ArduPilot POS at the EKF rate, deg and m
        gp = streams['global_position']
        add('POS', gp['t'], {'Lat': np.degrees(gp['lat']), 'Lng': np.degrees(gp['lon']),
                             'Alt': gp['alt'], 'RelHomeAlt': gp['alt'] - gp['alt'][0],
                             'RelOriginAlt': gp['alt'] - gp['alt'][0]})
    motors = [f'm{i + 1}' for i in range(n_motors)]
    pwm_min = float(parameters.get('MOT_PWM_MIN', 1000))
    pwm_max = float(parameters.get('MOT_PWM_MAX', 2000))
    if 'motors' in streams:
        s = streams['motors']
        add('RCOU', s['t'], {f'C{i + 1}': np.round(pwm_min + (pwm_max - pwm_min) * s[m])
                             for i, m in enumerate(motors)})
    if 'rotor_speed' in streams:
        s = streams['rotor_speed']
        for i, m in enumerate(motors):
            rpm = s[m] * RPM_PER_RAD_S
            add('ESC', s['t'], {'Instance': i, 'RPM': rpm, 'RawRPM': rpm})
    if 'battery' in streams:
        s = streams['battery']
        energy = np.cumsum(s['voltage'] * s['current'] * np.gradient(s['t'])) / 3600.0
        add('BAT', s['t'], {'Instance': 0, 'Volt': s['voltage'], 'VoltR': s['voltage'],
                            'Curr': s['current'], 'CurrTot': s['discharged_mah'],
                            'EnrgTot': energy, 'Temp': 25.0,
                            'RemPct': np.round(100 * s['remaining'])})
    if 'local_position' in streams and 'trajectory_setpoint' in streams:
        lp, sp = streams['local_position'], streams['trajectory_setpoint']
        thr = streams.get('rates_setpoint')
        th = _resample(sp['t'], thr, 'thrust') if thr is not None else 0 * sp['t']
        alt = -_resample(sp['t'], lp, 'z')
        hover = float(parameters.get('MOT_THST_HOVER', 0))
        add('CTUN', sp['t'], {'ThI': th, 'ThO': th, 'ThH': hover,
                              'DAlt': -sp['z'], 'Alt': alt, 'BAlt': alt, 'DSAlt': -sp['z'],
                              'SAlt': alt, 'DCRt': np.round(-sp['vz'] * 100),
                              'CRt': np.round(-_resample(sp['t'], lp, 'vz') * 100)})
    if 'mode' in streams:
        s = streams['mode']
        nums = np.array([NAV_TO_COPTER_MODE.get(int(v), 0) for v in s['nav_state']])
        add('MODE', s['t'], {'Mode': nums, 'ModeNum': nums, 'Rsn': 1})
    return n_head, out


def ardupilot_parameters(frame: Airframe, *, hover_throttle: float | None = None,
                         loop_rate_hz: float = 400.0) -> dict[str, float]:
    """Return ArduCopter parameters: FRAME_CLASS/TYPE, MOT_PWM_MIN/MAX, SERVOn_FUNCTION."""
    params = {'FRAME_CLASS': 1.0 if frame.n_rotors == 4 else 2.0, 'FRAME_TYPE': 1.0,
              'MOT_PWM_MIN': 1000.0, 'MOT_PWM_MAX': 2000.0, 'SCHED_LOOP_RATE': loop_rate_hz}
    for i in range(frame.n_rotors):
        params[f'SERVO{i + 1}_FUNCTION'] = 33.0 + i
    if hover_throttle is not None:
        params['MOT_THST_HOVER'] = float(hover_throttle)
    return params


def write_dataflash(path: Path | str, streams: Streams, *, n_motors: int,
                    parameters: Mapping[str, float], texts: list[tuple[float, str]] = ()) -> Path:
    """Write the streams as a DataFlash .bin log and return its path."""
    path = Path(path)
    n_head, parts = df_messages(streams, n_motors=n_motors, parameters=parameters,
                                texts=list(texts))
    head = [b.tobytes() for _, b in parts[:n_head]]
    data = parts[n_head:]
    ts = np.concatenate([t for t, _ in data])
    which = np.concatenate([np.full(len(t), i) for i, (t, _) in enumerate(data)])
    sizes = np.concatenate([np.full(len(t), b.shape[1]) for t, b in data])
    order = np.lexsort((which, ts))
    offsets = np.empty(len(order), dtype=np.int64)
    offsets[order] = np.concatenate([[0], np.cumsum(sizes[order])[:-1]])
    body = np.empty(int(sizes.sum()), dtype=np.uint8)
    for i, (_, block) in enumerate(data):
        body[offsets[which == i][:, None] + np.arange(block.shape[1])] = block
    path.write_bytes(b''.join(head) + body.tobytes())
    return path
