"""Compare two flights of a vehicle: what changed, which motor, with uncertainty.

`compare(a, b)` (also `logtool.compare`) returns the changes as a DataFrame;
`compare_logs(a, b)` the full Comparison (changes, parameter diff, side-by-side numbers).
"""

from logtool.comparison.api import compare, compare_logs
from logtool.comparison.change import Change
from logtool.comparison.core import Comparison

__all__ = ['Change', 'Comparison', 'compare', 'compare_logs']
