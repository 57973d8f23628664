"""Fuzzing in the suite: mutated logs of every format through `logtool info`, each in a forked
child under a memory cap (RLIMIT_AS 4 GiB) and a timeout, so a hang or a huge allocation fails
the test instead of the machine.

- test_hypothesis_mutation: hypothesis draws the format, the mutation (truncation, byte flips,
  zeroed / duplicated / shuffled / inserted blocks, format-specific huge fields) and its seed.
- test_seeded_corpus_slice: a fixed slice of bench/fuzz_corpus.py's corpus (the full run,
  >= 1500 mutations plus `report` on >= 100 accepted variants, is `python bench/fuzz_corpus.py`).

Outcomes allowed: accepted (exit 0, valid JSON, duration within 2x of the undamaged log's unless
an issue says the time stamps were damaged) or one clear error line (exit 2; exit 1 where a
later stage, e.g. the report, refuses what the import accepted).
"""

from __future__ import annotations

import random
import sys
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from tests.conftest import REPO
from tests.logtool.io.fuzzlib import OPS, mutate, run_limited

sys.path.insert(0, str(REPO / 'bench'))
import fuzz_corpus as corpus

TARGETS = {t.label: t for t in corpus.targets()}
TIMEOUT_S = 60.0  # per mutated log, in the child (a clean log takes < 2 s)
ALLOWED = ('ok', 'error', 'exit1')  # accepted, or one clear error line (exit 2, or 1)


@pytest.fixture(scope='module')
def base_durations() -> dict[str, float]:
    return corpus.warm(list(TARGETS.values()))


def _run(label: str, op: str, seed: int, tmp: Path, base: dict[str, float]) -> tuple[str, dict]:
    target = TARGETS[label]
    _, data = mutate(target.source.read_bytes(), target.kind, random.Random(seed), op)
    path = corpus.place(target, data, tmp)
    outcome, text = run_limited(lambda: corpus.info_case(path), timeout_s=TIMEOUT_S,
                                mem_bytes=corpus.MEM_BYTES)
    return corpus.classify(outcome, text, base[label])


@pytest.mark.fixture_logs
@settings(max_examples=30, deadline=None, derandomize=True,
          suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow])
@given(label=st.sampled_from(sorted(TARGETS) or ['(none)']), op=st.sampled_from(OPS),
       seed=st.integers(0, 2**32 - 1))
def test_hypothesis_mutation(tmp_path_factory, base_durations, label: str, op: str,
                             seed: int) -> None:
    if label not in TARGETS:
        pytest.skip('no fixture logs')
    result, detail = _run(label, op, seed, tmp_path_factory.mktemp('fuzz'), base_durations)
    assert result in ALLOWED, (label, op, seed, detail)


@pytest.mark.fixture_logs
def test_seeded_corpus_slice() -> None:
    """Two mutations per format and one `report`, as the full corpus runs them."""
    if not TARGETS:
        pytest.skip('no fixture logs')
    result = corpus.run(per_format=2, n_report=1, seed=15, formats=None, keep=None, quiet=True)
    bad = [f for f in result['info_failures'] + result['report_failures']
           if f['outcome'] not in ALLOWED]
    assert not bad, bad
    assert sum(sum(v.values()) for v in result['info'].values()) == 2 * len(TARGETS)


def test_child_limits_catch_a_huge_allocation_and_a_hang() -> None:
    """The harness itself: a 2 GiB allocation under a 1 GiB cap, and a sleep past the timeout."""
    import time

    import numpy as np

    status = Path('/proc/self/status').read_text()
    in_use = 1024 * int(next(ln.split()[1] for ln in status.splitlines()
                             if ln.startswith('VmSize')))
    cap = in_use + (1 << 30)  # the cap counts the address space the child inherits
    outcome, _ = run_limited(lambda: str(np.ones(1 << 28).sum()), timeout_s=30, mem_bytes=cap)
    assert outcome == 'memory'
    outcome, _ = run_limited(lambda: str(time.sleep(5)), timeout_s=0.5, mem_bytes=cap)
    assert outcome == 'timeout'
