"""Damage inside the log: lost sync, corrupt records, time jumps, logging gaps and dropouts.

A file that ends inside its last record is what every logger leaves at power-off: it is not
damage and gives no finding. Logger dropouts (PX4 writes how many ms it lost) are damage when
they add up to a second or more; shorter ones are noted as info. A few stray time stamps the
importer left out are info; gaps in a MAVLink .tlog are radio-link dropouts, not log damage.
"""

from __future__ import annotations

import re

from logtool.analysis.context import Flight
from logtool.analysis.findings import Finding, span

DAMAGE_KINDS = ('corrupt', 'decode', 'time_jump')
DROPOUT_WORTH_S = 1.0
_MS = re.compile(r'(\d+(?:\.\d+)?)\s*ms')
_SAMPLES = re.compile(r'(\d+)\s+samples?')
FEW_JUMP_SAMPLES = 20   # stray time stamps the importer left out: info, not damage


def log_damaged(fl: Flight) -> list[Finding]:
    """log_damaged findings from the importer's issues and the phases' logging gaps."""
    issues = fl.log.issues
    bad = [i for i in issues if i.kind in DAMAGE_KINDS]
    first, end = _channel_span(fl)
    gaps = tuple(g for g in getattr(fl.phases, 'gaps', ())   # inside the log, not its ends
                 if g[0] > first + 0.1 and g[1] < end - 0.1)
    drops = [i for i in issues if i.kind == 'dropout']
    lost_s = sum(float(m.group(1)) for i in drops if (m := _MS.search(i.detail))) / 1000.0
    findings = []
    if s_format(fl) == 'tlog' and gaps:
        # a .tlog is what the ground station received over the radio: a gap is a link dropout
        findings.append(Finding(
            'log_damaged', 'info', 'The telemetry link dropped out (radio gaps in the .tlog, '
            'not damage on the vehicle\'s log)', '; '.join(
                f'no telemetry from {a:.1f} s to {b:.1f} s' for a, b in gaps[:3])
            + (f'; and {len(gaps) - 3} more' if len(gaps) > 3 else ''),
            span(gaps[0][0], gaps[-1][1]), confidence=0.9, section='summary'))
        gaps = ()
    if bad or gaps:
        parts = [str(i) for i in bad[:3]]
        parts += [f'no data from {a:.1f} s to {b:.1f} s' for a, b in gaps[:3]]
        more = len(bad) + len(gaps) - len(parts)
        times = [i.t for i in bad if i.t is not None] + [g[0] for g in gaps]
        lone_jump = not gaps and all(i.kind == 'time_jump' for i in bad) and \
            sum(_samples(i.detail) for i in bad) <= FEW_JUMP_SAMPLES
        findings.append(Finding(
            'log_damaged', 'info' if lone_jump else 'worth_a_look',
            'A few samples with bad time stamps were left out (not damage to the flight '
            'data)' if lone_jump else
            'The log is damaged inside: check the logger and the SD card',
            '; '.join(parts) + (f'; and {more} more' if more > 0 else ''),
            span(min(times), max(times)) if times else None, confidence=0.9, section='summary'))
    if drops:
        findings.append(Finding(
            'log_damaged', 'worth_a_look' if lost_s >= DROPOUT_WORTH_S else 'info',
            'The logger dropped data' + (': use a faster SD card or a lighter logging profile'
                                         if lost_s >= DROPOUT_WORTH_S else ''),
            f'{len(drops)} logger dropouts, {1000 * lost_s:.0f} ms of data lost',
            None, confidence=0.9, section='summary'))
    return findings


def _samples(detail: str) -> int:
    """How many samples a time_jump issue left out (1 when it does not say)."""
    m = _SAMPLES.search(detail)
    return int(m.group(1)) if m else 1


def s_format(fl: Flight) -> str:
    """The log's reader format name ('tlog', 'ulog', ...)."""
    return str(getattr(fl.log.source, 'format', '') or '')


def _channel_span(fl: Flight) -> tuple[float, float]:
    """First and last sample time [s] of the canonical channels (the gaps' reference)."""
    spans = [(float(f.index[0]), float(f.index[-1])) for _, f in fl.log.channels.items() if len(f)]
    if not spans:
        return 0.0, fl.log.duration
    return min(a for a, _ in spans), max(b for _, b in spans)
