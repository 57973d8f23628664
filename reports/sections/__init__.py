"""Report sections, one module per section; each has build(log) -> (Section, [Finding])."""
