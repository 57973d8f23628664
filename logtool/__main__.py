"""`python -m logtool ARGS`: the same as the `logtool` console script."""

from logtool.cli import entry

entry()
