"""Flight summary: what the log is, the flight-mode timeline and data quality."""

from __future__ import annotations

import numpy as np

from logtool.model import FlightLog, median_rate
from reports.figures import COLORS, figure, to_svg
from reports.model import Figure, Finding, Section, Table

# Canonical channels whose rate limits what the rest of the report can resolve.
KEY_CHANNELS = ('gyro', 'gyro_raw', 'accel', 'attitude', 'rate_setpoint', 'torque_setpoint',
                'motor',
                'rotor_speed', 'velocity', 'position')
GAP_FACTOR = 5.0  # a sample gap longer than 5 median periods counts as a dropout


def channel_quality(log: FlightLog, name: str) -> dict[str, float]:
    """Rate [Hz], longest gap [s] and the number of gaps of a canonical channel."""
    t = log.channel(name).index.to_numpy()
    dt = np.diff(t)
    rate = median_rate(t)
    if len(dt) == 0:
        return {'rate_hz': rate, 'max_gap_s': float('nan'), 'gaps': 0, 'samples': len(t)}
    gaps = int(np.sum(dt > GAP_FACTOR / rate)) if np.isfinite(rate) else 0
    return {'rate_hz': rate, 'max_gap_s': float(dt.max()), 'gaps': gaps, 'samples': len(t)}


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
        ('topics', str(len(log.topics))), ('parameters', str(len(log.parameters))),
        ('truncated', 'yes' if log.truncated else 'no'),
    ]
    rows = []
    quality = {}
    for name in KEY_CHANNELS:
        if not log.has(name):
            rows.append((name, 'absent', '-', '-'))
            continue
        q = channel_quality(log, name)
        quality[name] = q
        rows.append((name, f'{q["rate_hz"]:.1f}', str(q['gaps']), f'{q["max_gap_s"]:.3f}'))
    paragraphs = []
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
            f'gyro logged at {gyro_rate:.0f} Hz: spectra end at {gyro_rate / 2:.0f} Hz', 'summary'))
    figures = []
    if log.has('mode'):
        figures.append(Figure(_mode_timeline(log), 'Flight-mode timeline.'))
        modes = log.channel('mode')
        paragraphs.append('Modes: ' + ', '.join(
            f'{m} ({t:.1f} s)' for t, m in zip(modes.index, modes['mode'], strict=True)))
    return Section(
        key='summary', title='Flight summary', paragraphs=tuple(paragraphs),
        tables=(Table(('item', 'value'), tuple(facts)),
                Table(('channel', 'rate [Hz]', 'gaps', 'longest gap [s]'), tuple(rows),
                      'Data quality of the channels the analysis uses.')),
        figures=tuple(figures),
        data={'facts': dict(facts), 'channels': quality,
              'issues': [str(i) for i in log.issues]}), findings


def _mode_timeline(log: FlightLog) -> str:
    modes = log.channel('mode')
    starts = modes.index.to_numpy()
    ends = np.r_[starts[1:], max(log.duration, starts[-1])]
    names = list(dict.fromkeys(modes['mode']))
    with figure(height=1.6) as (fig, axes):
        ax = axes[0][0]
        for s, e, m in zip(starts, ends, modes['mode'], strict=True):
            ax.barh(0, e - s, left=s, color=COLORS[names.index(m) % len(COLORS)], label=m)
        handles, labels = ax.get_legend_handles_labels()
        unique = dict(zip(labels, handles, strict=True))
        ax.legend(unique.values(), unique.keys(), loc='center left', bbox_to_anchor=(1.01, 0.5))
        ax.set_yticks([])
        ax.set_xlabel('time [s]')
        return to_svg(fig)
