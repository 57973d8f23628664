"""The vectorised DataFlash header walk equals the sequential one it replaced (pymavlink's
DFReader_binary semantics), message by message, on every shared DataFlash-framed log and on
damaged variants of them."""

from __future__ import annotations

import random

import numpy as np
import pytest

from logtool.io import dataflash_scan
from logtool.io.ardupilot import FMT_TYPE, FORMAT_DTYPES
from logtool.io.dataflash_scan import walk
from tests.conftest import fixture_log, fixture_logs
from tests.logtool.io.fuzzlib import OPS, mutate

LOGS = fixture_logs('.bin', '.px4log')
_SIZES = {ord(c): np.dtype(base).itemsize * max(count, 1)
          for c, (base, count) in FORMAT_DTYPES.items()}


def sequential_walk(data: bytes) -> tuple[list[int], list[int], int, int, int, int, int, int]:
    """The walk as logtool ran it before (a numba kernel, here plain Python): header by header,
    a byte skipped where no known header starts (then on to the next 0xA3), an FMT with an
    unknown format character dropped (3 bytes skipped), a bad length stepped over by 3 bytes
    where 528 bytes remain, and a message cut short ending the walk.

    Returns (positions, types, count, end, status, skipped, regions, first skipped byte)."""
    n = len(data)
    length = [0] * 256
    good = [False] * 256
    length[FMT_TYPE], good[FMT_TYPE] = 89, True
    pos = m = skipped = regions = status = 0
    first_skip = -1
    in_gap = False
    out_pos: list[int] = []
    out_type: list[int] = []
    while n - pos >= 3:
        t = data[pos + 2]
        if data[pos] == 0xA3 and data[pos + 1] == 0x95 and length[t] > 0:
            size = length[t]
            if n - pos < size:
                status = 1
                break
            if not good[t]:
                if n - pos - 3 < 528:
                    status = 2
                    break
                pos += 3
                skipped += 3
                continue
            if t == FMT_TYPE:
                body, valid = 0, True
                for c in data[pos + 9:pos + 25]:
                    if c == 0:
                        break
                    if c not in _SIZES:
                        valid = False
                        break
                    body += _SIZES[c]
                if not valid:
                    pos += 3
                    skipped += 3
                    continue
                ftype, flen = data[pos + 3], data[pos + 4]
                if ftype != FMT_TYPE:
                    length[ftype] = flen if flen >= 3 else 0
                    good[ftype] = body == flen - 3
            out_pos.append(pos)
            out_type.append(t)
            m += 1
            pos += size
            in_gap = False
        else:
            if not in_gap:
                regions += 1
                in_gap = True
                if first_skip < 0:
                    first_skip = pos
            nxt = data.find(b'\xa3', pos + 1, n - 2)
            nxt = n - 2 if nxt < 0 else nxt
            skipped += nxt - pos
            pos = nxt
    return out_pos, out_type, m, pos, status, skipped, regions, first_skip


def assert_same_walk(data: bytes, label: object) -> None:
    got = walk(np.frombuffer(data, dtype=np.uint8))
    ref = sequential_walk(data)
    assert tuple(got[2:]) == tuple(ref[2:]), label
    np.testing.assert_array_equal(got[0], np.array(ref[0], dtype=np.int64), err_msg=str(label))
    np.testing.assert_array_equal(got[1], np.array(ref[1], dtype=np.uint8), err_msg=str(label))


def _headers(data: bytes, rng: random.Random) -> bytes:
    """Fake headers written over random places: FMT candidates inside message bodies."""
    out = bytearray(data)
    for _ in range(rng.randint(1, 20)):
        at = rng.randrange(max(len(out) - 100, 1))
        out[at:at + 3] = rng.choice([b'\xa3\x95\x80', b'\xa3\x95' + bytes([rng.randrange(256)])])
    return bytes(out)


def _fake_fmts(data: bytes, rng: random.Random, count: int) -> bytes:
    """Readable FMT records (random type and length) written over random places."""
    out = bytearray(data)
    for _ in range(count):
        at = rng.randrange(max(len(out) - 100, 1))
        out[at:at + 25] = (b'\xa3\x95\x80' + bytes([rng.randrange(256), rng.randrange(3, 200)])
                           + b'ABCD' + bytes(16))
    return bytes(out)


@pytest.mark.fixture_logs
@pytest.mark.parametrize('name', LOGS or ['(no shared DataFlash logs)'])
def test_walk_equals_the_sequential_walk_on_shared_and_damaged_logs(name: str) -> None:
    data = fixture_log(name).read_bytes()
    assert_same_walk(data, name)
    assert_same_walk(data * 2, (name, 'twice over'))  # every type defined twice
    kind = 'px4log' if name.endswith('.px4log') else 'dataflash'
    for seed in range(3):
        rng = random.Random(seed)
        for op in OPS:
            assert_same_walk(mutate(data, kind, rng, op)[1], (name, op, seed))
        assert_same_walk(_headers(data, rng), (name, 'headers', seed))
        assert_same_walk(_fake_fmts(data, rng, 10 ** (seed + 1)), (name, 'fake FMTs', seed))
        assert_same_walk(data[:rng.randrange(len(data))], (name, 'cut', seed))


def test_walk_equals_the_sequential_walk_on_small_and_random_inputs() -> None:
    fmt = b'\xa3\x95\x80' + bytes([0x80, 89]) + b'FMT\0' + b'BBnNZ'.ljust(16, b'\0')
    for blob in (b'', b'\xa3', b'\xa3\x95', b'\xa3\x95\x80', b'\xa3\x95\x80' + bytes(86),
                 bytes(5), b'\xa3\x95\x80' + b'\x00\xff' * 40, fmt.ljust(89, b'\0') * 3):
        assert_same_walk(blob, blob[:12])
    # bodies that hold headers: a second chain beside the walk that never rejoins it
    pair = b'\xa3\x95\x80' + bytes([5, 6]) + b'PAIR' + b'BBB'.ljust(16, b'\0') + bytes(64)
    assert_same_walk(fmt.ljust(89, b'\0') + pair + b'\xa3\x95\x05' * 200, 'parallel chain')
    rng = random.Random(1)
    alphabet = [0xA3, 0x95, 0x80, 0, 3, 89, ord('B'), ord('f'), *range(256)]
    for i in range(300):
        blob = bytes(rng.choice(alphabet) for _ in range(rng.randrange(1, 600)))
        assert_same_walk(blob, ('random', i))


@pytest.mark.fixture_logs
def test_walk_in_small_windows_is_the_same(monkeypatch: pytest.MonkeyPatch) -> None:
    """Walked a few hundred header pairs at a time (window boundaries everywhere)."""
    data = fixture_log(LOGS[0]).read_bytes() if LOGS else b''
    monkeypatch.setattr(dataflash_scan, '_WINDOW', 300)
    monkeypatch.setattr(dataflash_scan, '_RETRY_WINDOW', 7)
    rng = random.Random(5)
    for label, variant in (('as shared', data), ('headers', _headers(data, rng)),
                           ('fake FMTs', _fake_fmts(data, rng, 50))):
        assert_same_walk(variant, (LOGS[0], label))


def _random_log(rng: random.Random) -> bytes:
    """FMT records (some with bad lengths or unknown format characters), messages whose
    bodies hold header bytes, garbage and fake FMTs, maybe cut."""
    codes = 'BbHhIifQqnNZa'

    def fmt(t: int, length: int, form: str) -> bytes:
        return (b'\xa3\x95\x80' + bytes([t, length]) + b'NAME' + form.encode().ljust(16, b'\0')
                + bytes(64))

    def noise(k: int) -> bytes:
        return bytes(rng.choice([0xA3, 0x95, 0x80, 0, rng.randrange(256)]) for _ in range(k))

    out, lengths = bytearray(fmt(FMT_TYPE, 89, 'BBnNZ')), {}
    for _ in range(rng.randrange(1, 120)):
        r = rng.random()
        if r < 0.1 or not lengths:
            t = rng.randrange(256)
            form = ''.join(rng.choice(codes) for _ in range(rng.randrange(5)))
            body = sum(_SIZES[ord(c)] for c in form)
            length = min(body + 3 if rng.random() < 0.9 else rng.randrange(40), 255)
            out += fmt(t, length, form)
            lengths[t] = length
        elif r < 0.8:
            t = rng.choice(list(lengths))
            out += b'\xa3\x95' + bytes([t]) + noise(max(lengths[t] - 3, 0))
        elif r < 0.9:
            out += noise(rng.randrange(1, 30))
        else:
            out += fmt(rng.randrange(256), rng.randrange(60),
                       ''.join(rng.choice(codes + 'xyz') for _ in range(rng.randrange(4))))
    return bytes(out[:rng.randrange(len(out))] if rng.random() < 0.5 else out)


def test_walk_equals_the_sequential_walk_on_random_logs(monkeypatch: pytest.MonkeyPatch) -> None:
    for case in range(600):
        rng = random.Random(case)
        window, retry = ((5, 2), (50, 3), (1 << 18, 1 << 12))[case % 3]  # window edges
        monkeypatch.setattr(dataflash_scan, '_WINDOW', window)
        monkeypatch.setattr(dataflash_scan, '_RETRY_WINDOW', retry)
        assert_same_walk(_random_log(rng), ('random log', case))
