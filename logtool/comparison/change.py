"""One difference between two flights, in the stable JSON form of `logtool compare --json`."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from logtool.analysis.analysis import clean


@dataclass(frozen=True)
class Change:
    """One difference between the flights (the stable JSON form of a change)."""

    code: str
    severity: str
    title: str
    evidence: str
    quantity: str
    baseline: float | None
    other: float | None
    delta: float | None
    delta_ci: tuple[float, float] | None = None
    motor: int | None = None
    score: float = 0.0   # ranking: |delta| / its uncertainty

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready: code, severity, title, evidence, motor, quantity, baseline, other, delta,
        delta_ci."""
        return clean({'code': self.code, 'severity': self.severity, 'title': self.title,
                      'evidence': self.evidence, 'motor': self.motor, 'quantity': self.quantity,
                      'baseline': self.baseline, 'other': self.other, 'delta': self.delta,
                      'delta_ci': list(self.delta_ci) if self.delta_ci is not None else None})


def pct(x: float) -> float:
    """Fraction to percent."""
    return 100.0 * float(x)


def ci_pct(ci: tuple[float, float]) -> tuple[float, float]:
    """Interval of fractions to percent."""
    return (pct(ci[0]), pct(ci[1]))


def excludes_zero(ci: tuple[float, float]) -> bool:
    """True when a finite interval lies wholly above or below zero."""
    return bool(np.isfinite(ci[0]) and np.isfinite(ci[1]) and (ci[0] > 0 or ci[1] < 0))


def ranking(delta: float, ci: tuple[float, float]) -> float:
    """|delta| over the interval's half width: how many uncertainties the change is."""
    half = max((ci[1] - ci[0]) / 2, 1e-9)
    return abs(delta) / half
