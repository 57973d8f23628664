"""`python -m logtool.cli`: the same as the `logtool` console script."""

from logtool.cli import main

main()
