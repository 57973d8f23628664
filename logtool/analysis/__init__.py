"""Per-flight analysis as data: flight phases, detectors with evidence, identification, replays.

`analyse(log)` returns a FlightAnalysis; the report renders it and compare/fleet aggregate it.
Finding codes and their rules: README "Finding codes" and logtool.analysis.findings.CODES.
"""

from logtool.analysis.analysis import FlightAnalysis, analyse
from logtool.analysis.findings import CODES, SEVERITIES, Finding

__all__ = ['CODES', 'SEVERITIES', 'Finding', 'FlightAnalysis', 'analyse']
