"""The numpy-only DataFlash reader gives exactly what the pandas/numba one gave before it
(tests/logtool/io/dataflash_legacy.py): topics, channels, messages, parameters, issues, metadata
and the `info` summary, field by field with dtypes, on every shared .bin and on damaged
variants of them (fuzzlib's mutations and cuts)."""

from __future__ import annotations

import random
import warnings
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from logtool.errors import LogImportWarning, LogReadError
from logtool.io.dataflash import DataflashReader
from logtool.model import FlightLog
from tests.conftest import fixture_log, fixture_logs
from tests.logtool.io import dataflash_legacy
from tests.logtool.io.fuzzlib import OPS, mutate

BINS = fixture_logs('.bin')


def _read(reader, path: Path) -> FlightLog | str:
    with warnings.catch_warnings():
        warnings.simplefilter('ignore', LogImportWarning)
        with np.errstate(all='ignore'):
            try:
                return reader(path)
            except LogReadError as err:
                return f'{type(err).__name__}: {err}'


def assert_frames_equal(new: pd.DataFrame, old: pd.DataFrame, what: str) -> None:
    assert list(new.columns) == list(old.columns), what
    assert list(new.dtypes) == list(old.dtypes), what
    assert new.index.name == old.index.name and new.index.dtype == old.index.dtype, what
    np.testing.assert_array_equal(new.index.to_numpy(), old.index.to_numpy(), err_msg=what)
    for col in new.columns:
        a, b = new[col].to_numpy(), old[col].to_numpy()
        if a.dtype == object:
            assert len(a) == len(b) and all(
                type(x) is type(y) and (x == y or (x != x and y != y))  # NaN == NaN here
                for x, y in zip(a.tolist(), b.tolist(), strict=True)), f'{what}.{col}'
        else:
            np.testing.assert_array_equal(a, b, err_msg=f'{what}.{col}')  # NaN at the same rows


def assert_logs_equal(new: FlightLog | str, old: FlightLog | str, label: object) -> None:
    if isinstance(old, str) or isinstance(new, str):
        assert new == old, label
        return
    assert new.summary() == old.summary(), label  # first: before any frame is built
    assert new.source == old.source, label
    assert dict(new.parameters) == dict(old.parameters), label
    assert new.issues == old.issues, label
    assert list(new.topics) == list(old.topics), label
    for key in old.topics:
        assert_frames_equal(new.topics[key], old.topics[key], f'{label} topic {key}')
    assert list(new.channels) == list(old.channels), label
    for name in old.channels:
        assert_frames_equal(new.channels[name], old.channels[name], f'{label} channel {name}')
    assert_frames_equal(new.messages, old.messages, f'{label} messages')
    assert list(new.metadata) == list(old.metadata), label
    for key in old.metadata:
        a, b = new.metadata[key], old.metadata[key]
        if isinstance(b, pd.DataFrame):
            assert_frames_equal(a, b, f'{label} metadata {key}')
        elif key == 'time_outliers':  # a dict built from a set union: its order is arbitrary
            assert dict(sorted(a.items())) == dict(sorted(b.items())), label
        else:
            assert a == b, f'{label} metadata {key}'
    assert list(new.topics) == list(old.topics), label  # still in the order of their types


def _variants(data: bytes) -> list[tuple[object, bytes]]:
    out: list[tuple[object, bytes]] = [('as shared', data)]
    for seed in range(2):
        rng = random.Random(seed)
        out += [((op, seed), mutate(data, 'dataflash', rng, op)[1]) for op in OPS]
        out.append((('cut', seed), data[:rng.randrange(len(data))]))
    return out


@pytest.mark.fixture_logs
@pytest.mark.parametrize('name', BINS or ['(no shared .bin logs)'])
def test_reader_equals_the_pandas_reader_on_shared_and_damaged_logs(name: str,
                                                                     tmp_path: Path) -> None:
    data = fixture_log(name).read_bytes()
    for label, variant in _variants(data):
        path = tmp_path / name
        path.write_bytes(variant)
        assert_logs_equal(_read(DataflashReader().read, path),
                          _read(dataflash_legacy.read, path), (name, label))
