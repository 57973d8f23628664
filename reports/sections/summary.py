"""Flight summary: what the log is, when it flew, the flight-mode timeline, the autopilot's
messages and data quality."""

from __future__ import annotations

import numpy as np

from logtool._params import param_int
from logtool.model import FlightLog, median_rate, severity_rank
from reports.airborne import missing_channels, scope, shade
from reports.figures import COLORS, figure, to_svg
from reports.model import Figure, Finding, Section, Table

# Canonical channels whose rate limits what the rest of the report can resolve.
KEY_CHANNELS = ('gyro', 'gyro_raw', 'accel', 'attitude', 'rate_setpoint', 'torque_setpoint',
                'motor',
                'rotor_speed', 'velocity', 'position')
GAP_FACTOR = 5.0  # a sample gap longer than 5 median periods counts as a dropout
WARNING_RANK = severity_rank('warning')
MAX_MESSAGES = 60  # rows of the messages table (warnings and above always come first)


def channel_quality(log: FlightLog, name: str) -> dict[str, object]:
    """Rate [Hz], longest gap [s], the number of gaps of a canonical channel, and the share of
    each column's samples that are not finite (NaN where the autopilot flagged the estimate
    not valid, or the source has no value), for the columns that have any."""
    frame = log.channel(name)
    t = frame.index.to_numpy()
    dt = np.diff(t)
    rate = median_rate(t)
    values = frame.to_numpy(dtype=np.float64)
    bad = (~np.isfinite(values)).mean(axis=0) if len(values) else np.zeros(values.shape[1])
    invalid = {str(c): float(b) for c, b in zip(frame.columns, bad, strict=True) if b > 0}
    if len(dt) == 0:
        return {'rate_hz': rate, 'max_gap_s': float('nan'), 'gaps': 0, 'samples': len(t),
                'not_finite': invalid}
    gaps = int(np.sum(dt > GAP_FACTOR / rate)) if np.isfinite(rate) else 0
    return {'rate_hz': rate, 'max_gap_s': float(dt.max()), 'gaps': gaps, 'samples': len(t),
            'not_finite': invalid}


def _not_finite_text(shares: dict[str, float]) -> str:
    """'x, y 100 %; z 2 %' from column -> share of samples not finite; '-' for none."""
    groups: dict[str, list[str]] = {}
    for col, share in shares.items():
        groups.setdefault(f'{100 * share:.0f} %' if share >= 0.005 else '< 1 %', []).append(col)
    return '; '.join(f'{", ".join(cols)} {pct}' for pct, cols in groups.items()) or '-'


def build(log: FlightLog) -> tuple[Section, list[Finding]]:
    """Build the flight-summary section."""
    src = log.source
    findings: list[Finding] = []
    facts = [
        ('format', src.format), ('autopilot', src.autopilot or 'unknown'),
        ('vehicle', src.vehicle or 'unknown'),
        ('hardware / SITL', 'SITL' if src.sitl else (src.hardware or 'hardware')
         if src.sitl is False else 'unknown'),
        ('software', src.software or 'unknown'), ('duration', f'{log.duration:.1f} s'),
        *_flight_facts(log),
        ('topics', str(len(log.topics))), ('parameters', str(len(log.parameters))),
        ('truncated', 'yes' if log.truncated else 'no'),
    ]
    rows = []
    quality = {}
    for name in KEY_CHANNELS:
        if not log.has(name):
            rows.append((name, 'absent', '-', '-', '-'))
            continue
        q = channel_quality(log, name)
        quality[name] = q
        rows.append((name, f'{q["rate_hz"]:.1f}', str(q['gaps']), f'{q["max_gap_s"]:.3f}',
                     _not_finite_text(q['not_finite'])))
    where = scope(log)
    paragraphs = [_flight_sentence(log) if where.usable and not where.whole_log else where.note]
    if (mapping := missing_channels(log, '')):
        paragraphs.append(mapping[0].upper() + mapping[1:] + '.')
    dropouts = [i for i in log.issues if i.kind == 'dropout']
    damage = [i for i in log.issues if i.kind in {'truncated', 'corrupt', 'decode'}]
    if damage:
        paragraphs.append('Damage: ' + '; '.join(str(i) for i in damage))
        findings.append(Finding(2, 'Check the logger and SD card: the log is damaged',
                                '; '.join(str(i) for i in damage[:2]), 'summary'))
    if dropouts:
        lost = sum(float(i.detail.split()[0]) for i in dropouts if i.detail.split()[0].isdigit())
        paragraphs.append(f'{len(dropouts)} logger dropouts, {lost:.0f} ms of data lost.')
    gyro_rate = max((quality[n]['rate_hz'] for n in ('gyro', 'gyro_raw') if n in quality),
                    default=float('nan'))
    if np.isfinite(gyro_rate) and gyro_rate < 200:
        findings.append(Finding(
            1, 'Log the gyro faster (high-rate logging profile) for noise and step analysis',
            f'gyro logged at {gyro_rate:.0f} Hz: spectra end at {gyro_rate / 2:.0f} Hz'
            + logging_advice(log), 'summary'))
    figures = []
    spans = mode_spans(log)
    if spans or log.phases.armed:
        figures.append(Figure(_mode_timeline(log, spans), 'Flight-mode timeline; armed time '
                              'shaded orange, in-air time green.'))
    if spans:
        paragraphs.append('Modes: ' + ', '.join(f'{m} {a:.1f}-{b:.1f} s' for m, a, b in spans))
    tables = [Table(('item', 'value'), tuple(facts))]
    messages = message_rows(log)
    if messages:
        shown = len(messages[:MAX_MESSAGES])
        tables.append(Table(('t [s]', 'severity', 'source', 'message'), tuple(messages[:shown]),
                            f"The autopilot's messages, warnings and above first ({shown} of "
                            f'{len(log.messages)}).'))
    tables.append(Table(('channel', 'rate [Hz]', 'gaps', 'longest gap [s]', 'not valid'),
                        tuple(rows), 'Data quality of the channels the analysis uses; "not '
                        'valid": the share of samples without a value, where the autopilot '
                        'flagged its estimate not valid or the source has none.'))
    ph = log.phases
    flight = {**ph.summary(), 'armed': [list(s) for s in ph.armed], 'takeoffs': list(ph.takeoffs),
              'landings': list(ph.landings), 'hover_s': round(sum(b - a for a, b in ph.hover), 3),
              'source': ph.source, 'known': ph.known,
              'gaps': [list(g) for g in ph.gaps]}
    severities = log.messages['severity'].value_counts().to_dict() if len(log.messages) else {}
    return Section(
        key='summary', title='Flight summary', paragraphs=tuple(paragraphs),
        tables=tuple(tables), figures=tuple(figures),
        data={'facts': dict(facts), 'channels': quality, 'flight': flight,
              'modes': [{'mode': m, 't0': a, 't1': b} for m, a, b in spans],
              'messages': {'count': len(log.messages),
                           'by_severity': {str(k): int(v) for k, v in severities.items()}},
              'issues': [str(i) for i in log.issues]}), findings


def _flight_sentence(log: FlightLog) -> str:
    ph = log.phases
    edges = [f'take-off at {t:.1f} s' for t in ph.takeoffs[:3]]
    edges += [f'landing at {t:.1f} s' for t in ph.landings[:3]]
    gaps = f'; {len(ph.gaps)} logging gap(s) excluded' if ph.gaps else ''
    return (f'In the air {ph.in_air_s:.1f} s of the {log.duration:.1f} s log'
            + (f' ({", ".join(edges)})' if edges else '') + f'{gaps}. Signals: {ph.source}.')


def _flight_facts(log: FlightLog) -> list[tuple[str, str]]:
    ph = log.phases
    if not ph.known:
        return [('in the air', 'not determinable')]
    return [('armed', f'{ph.armed_s:.1f} s'), ('in the air', f'{ph.in_air_s:.1f} s'),
            ('take-offs / landings', f'{len(ph.takeoffs)} / {len(ph.landings)}')]


def mode_spans(log: FlightLog) -> list[tuple[str, float, float]]:
    """Flight modes as (name, start [s], end [s]), repeated entries collapsed into one span."""
    if not log.has('mode'):
        return []
    modes = log.channel('mode')
    names = [str(m) for m in modes['mode']]
    starts = modes.index.to_numpy()
    end = max(log.duration, float(starts[-1]))
    spans: list[tuple[str, float, float]] = []
    for i, (name, t0) in enumerate(zip(names, starts, strict=True)):
        t1 = float(starts[i + 1]) if i + 1 < len(starts) else end
        if spans and spans[-1][0] == name:
            spans[-1] = (name, spans[-1][1], t1)
        else:
            spans.append((name, float(t0), t1))
    return spans


def message_rows(log: FlightLog) -> list[tuple[str, str, str, str]]:
    """The log's messages as table rows: warnings and above first, each group in time order."""
    msgs = log.messages
    if not len(msgs):
        return []
    rank = np.array([severity_rank(str(s)) for s in msgs['severity']])
    order = np.lexsort((msgs.index.to_numpy(), rank > WARNING_RANK))
    return [(f'{msgs.index[i]:.2f}', str(msgs['severity'].iloc[i]), str(msgs['source'].iloc[i]),
             str(msgs['text'].iloc[i])) for i in order]


def _mode_timeline(log: FlightLog, spans: list[tuple[str, float, float]]) -> str:
    names = list(dict.fromkeys(m for m, _, _ in spans))
    with figure(height=1.6) as (fig, axes):
        ax = axes[0]
        shade(ax, log, armed=True)
        for m, s, e in spans:
            ax.barh(0, e - s, left=s, height=0.5, color=COLORS[names.index(m) % len(COLORS)],
                    label=m)
        ax.set_xlim(0.0, max(log.duration, 1e-3))
        ax.legend(loc='outside right')
        ax.set_yticks([])
        ax.set_xlabel('time [s]')
        return to_svg(fig)


def logging_advice(log: FlightLog) -> str:
    """'; ' + the autopilot's own logging bits for the rate loop and the raw gyro that this log
    did not set (with the value it had); '' for other sources or where they are all set. PX4:
    SDLOG_PROFILE bits 4 (high rate) and 8 (raw gyro FIFO); ArduCopter: LOG_BITMASK bits 0
    (ATTITUDE_FAST) and 12 (PID), and the batch sampler INS_LOG_BAT_MASK or raw IMU logging
    INS_RAW_LOG_OPT."""
    ap = str(log.source.autopilot or '').lower()

    def value(name: str) -> int | None:
        return param_int(log.parameters, name)

    def unset(name: str, bits: tuple[tuple[int, str], ...]) -> list[str]:
        have = value(name)
        return [f'{name} bit {b} (+{1 << b}, {what})' for b, what in bits
                if have is None or not have & (1 << b)]

    if ap == 'px4':
        todo = unset('SDLOG_PROFILE', ((4, 'high rate: rates, setpoints, actuators'),
                                       (8, 'the raw gyro FIFO, for filter tuning')))
        now = value('SDLOG_PROFILE')
    elif ap == 'ardupilot':
        todo = unset('LOG_BITMASK', ((0, 'ATTITUDE_FAST: RATE and ATT at the loop rate'),
                                     (12, 'PID: PIDR/PIDP/PIDY')))
        if not value('INS_LOG_BAT_MASK') and not value('INS_RAW_LOG_OPT'):
            todo.append('INS_LOG_BAT_MASK = 1 (batch sampler) or INS_RAW_LOG_OPT (every gyro '
                        'sample), for filter tuning')
        now = value('LOG_BITMASK')
    else:
        return ''
    if not todo:
        return ''
    name = 'SDLOG_PROFILE' if ap == 'px4' else 'LOG_BITMASK'
    return (f'; set {"; ".join(todo)} (this log: {name} = '
            f'{"not logged" if now is None else now})')
