"""ROS2 bag folders beyond rosbags: metadata.yaml counts, sqlite3 salvage, dangling rows.

rosbags reads healthy folders; when it refuses one (a corrupt sqlite page, a damaged
metadata.yaml), the sqlite3 storage files are read here directly, row block by row block, so a
damaged page loses only the rows on it. Whatever the path, the message counts metadata.yaml
states are compared with what was read, and a shortfall is an issue.
"""

from __future__ import annotations

import shutil
import sqlite3
import tempfile
from collections.abc import Sequence
from pathlib import Path
from typing import Any, Final
from urllib.parse import quote

from logtool.errors import CorruptLogError, ImportIssue
from logtool.io.ros_log import RawTopic
from logtool.io.ros_msgs import Typesdict

BLOCK: Final = 4096  # rows per query while salvaging; a failing block is split in halves
MAX_FAILED_QUERIES: Final = 400  # then failing blocks are lost whole
SQLITE_MAGIC: Final = b'SQLite format 3\x00'


def read_metadata(folder: Path) -> tuple[dict[str, Any] | None, list[ImportIssue]]:
    """metadata.yaml's rosbag2_bagfile_information, or None with an issue if unreadable."""
    from ruamel.yaml import YAML  # rosbags' own YAML library
    from ruamel.yaml.error import YAMLError

    path = folder / 'metadata.yaml'
    try:
        doc = YAML(typ='safe').load(path.read_text(encoding='utf-8'))
        info = doc['rosbag2_bagfile_information']
        if not isinstance(info, dict):
            raise TypeError(type(info).__name__)
    except (OSError, UnicodeDecodeError, YAMLError, KeyError, TypeError, ValueError) as err:
        why = str(err).splitlines()[0] if str(err) else type(err).__name__
        return None, [ImportIssue('corrupt', f'metadata.yaml is unreadable ({why}); the '
                                  'storage files in the folder were read without it')]
    return info, []


def storage_files(folder: Path, meta: dict[str, Any] | None) -> list[Path]:
    """The bag's storage files: those metadata.yaml names (that exist), else every .db3/.mcap."""
    named = meta.get('relative_file_paths') if meta else None
    if isinstance(named, list):
        files = [folder / str(n) for n in named if (folder / str(n)).is_file()]
        if files:
            return files
    return sorted(p for p in folder.iterdir() if p.suffix in {'.db3', '.mcap'} and p.is_file())


def stated_counts(meta: dict[str, Any] | None) -> tuple[dict[str, int], list[ImportIssue]]:
    """Per-topic message counts metadata.yaml states (only those that are counts)."""
    out: dict[str, int] = {}
    bad = 0
    entries = meta.get('topics_with_message_count') if meta else None
    for entry in entries if isinstance(entries, list) else ():
        try:
            name = entry['topic_metadata']['name']
            count = entry['message_count']
        except (KeyError, TypeError):
            bad += 1
            continue
        if isinstance(count, bool) or not isinstance(count, int) or count < 0:
            bad += 1
            continue
        out[str(name)] = out.get(str(name), 0) + count
    issues = [ImportIssue('corrupt', f'{bad} topic entries of metadata.yaml have no valid '
                          'message_count (a non-negative integer); their counts are unchecked')
              ] if bad else []
    return out, issues


def shortfall(stated: dict[str, int], parts: Sequence[RawTopic]) -> list[ImportIssue]:
    """An issue per topic with fewer messages read than metadata.yaml states."""
    read: dict[str, int] = {}
    for part in parts:
        read[part.topic] = read.get(part.topic, 0) + len(part.times)
    issues = []
    for topic, want in stated.items():
        got = read.get(topic, 0)
        if got < want:
            issues.append(ImportIssue('corrupt', f'{got} of the {want} messages metadata.yaml '
                                      f'states were read ({want - got} lost)', topic=topic))
    return issues


def _connect(db: Path) -> sqlite3.Connection:
    return sqlite3.connect(f'file:{quote(str(db))}?mode=ro&immutable=1', uri=True)


def dangling_rows(db: Path) -> int:
    """Messages whose topic_id is not in the topics table (0 if the query fails)."""
    try:
        with _connect(db) as con:
            return int(con.execute('SELECT count(*) FROM messages WHERE topic_id NOT IN '
                                   '(SELECT id FROM topics)').fetchone()[0])
    except sqlite3.Error:
        return 0


def read_sqlite(db: Path) -> tuple[list[RawTopic], list[tuple[str, str, str]], list[ImportIssue]]:
    """Read a (possibly damaged) rosbag2 sqlite3 file directly.

    Returns:
        (topics, (msgtype, definition text, 'msg'|'idl') per stored definition, issues).

    Raises:
        CorruptLogError: the file is not a database or its topics table is unreadable.
    """
    short = _missing_bytes(db)
    if short:  # a cut file: sqlite rejects it unless its missing pages exist (zeros)
        with tempfile.TemporaryDirectory(prefix='logtool-') as tmp:
            padded = Path(tmp) / db.name
            shutil.copyfile(db, padded)
            with padded.open('r+b') as fh:
                fh.truncate(db.stat().st_size + short)
            parts, defs, issues = _read_sqlite(padded, db)
        issues.insert(0, ImportIssue('truncated', f'{db.name} is {short} bytes shorter than its '
                                     'header says (a cut file); its missing pages read as empty'))
        return parts, defs, issues
    return _read_sqlite(db, db)


def _missing_bytes(db: Path) -> int:
    """How many bytes shorter the file is than the page count in its header says."""
    with db.open('rb') as fh:
        head = fh.read(100)
    if len(head) < 100 or not head.startswith(SQLITE_MAGIC):
        return 0
    page = int.from_bytes(head[16:18], 'big')
    page = 65536 if page == 1 else page
    declared = int.from_bytes(head[28:32], 'big') * page
    return max(declared - db.stat().st_size, 0) if declared <= 1 << 34 else 0


def _read_sqlite(db: Path, label: Path
                 ) -> tuple[list[RawTopic], list[tuple[str, str, str]], list[ImportIssue]]:
    try:
        con = _connect(db)
        topics = con.execute('SELECT id, name, type, serialization_format FROM topics').fetchall()
    except sqlite3.Error as err:
        raise CorruptLogError(label, f'sqlite cannot read its topics table ({err})') from err
    issues: list[ImportIssue] = []
    with con:
        parts = {int(i): RawTopic(str(name), str(kind), cdr=True)
                 for i, name, kind, fmt in topics if fmt == 'cdr'}
        for _, name, _kind, fmt in topics:
            if fmt != 'cdr':
                issues.append(ImportIssue('skipped_topic', f'messages in {fmt!r} serialisation '
                                          'skipped (not CDR)', topic=str(name)))
        defs = _stored_definitions(con)
        lost, dangling = _salvage_rows(con, parts)
    if lost:
        issues.append(ImportIssue('corrupt', f'{label.name}: {lost} message ids of the messages '
                                  'table are unreadable (damaged pages); their messages are lost'))
    if dangling:
        issues.append(ImportIssue('corrupt', f'{label.name}: {dangling} messages whose topic id '
                                  'is not in the topics table were dropped'))
    return list(parts.values()), defs, issues


def _stored_definitions(con: sqlite3.Connection) -> list[tuple[str, str, str]]:
    try:
        rows = con.execute('SELECT topic_type, encoding, encoded_message_definition '
                           'FROM message_definitions').fetchall()
    except sqlite3.Error:
        return []  # older bags have no such table
    return [(str(t), str(text), 'idl' if enc == 'ros2idl' else 'msg') for t, enc, text in rows
            if isinstance(text, str) and text]


def _salvage_rows(con: sqlite3.Connection, parts: dict[int, RawTopic]) -> tuple[int, int]:
    """Read messages by id blocks, splitting failing blocks; (unreadable rows, dangling)."""
    try:
        lo, hi = con.execute('SELECT min(id), max(id) FROM messages').fetchone()
    except sqlite3.Error:
        lo, hi = None, None
    known = isinstance(lo, int) and isinstance(hi, int)
    start, stop = (lo, hi + 1) if known else (1, 1 << 40)
    dangling = empty = 0
    rows: list[tuple[int, int, object, object]] = []
    failed: list[int] = []  # ids whose rows could not be read
    budget = [MAX_FAILED_QUERIES]

    def block(a: int, b: int) -> None:
        """Rows of ids [a, b) into `rows`, halving the range where a page is damaged."""
        try:
            rows.extend(con.execute('SELECT id, topic_id, timestamp, data FROM messages '
                                    'WHERE id >= ? AND id < ?', (a, b)).fetchall())
        except sqlite3.Error:
            budget[0] -= 1
            if b - a == 1 or budget[0] <= 0:  # (a bounded number of failing queries)
                failed.extend(range(a, b))
                return
            mid = (a + b) // 2
            block(a, mid)
            block(mid, b)

    for a in range(start, stop, BLOCK):
        before = len(rows)
        block(a, min(a + BLOCK, stop))
        empty = empty + 1 if len(rows) == before else 0
        if not known and empty >= 16:  # past the end of a table whose extent is unknown
            break
    rows.sort(key=lambda r: r[0])
    last = rows[-1][0] if rows else 0
    lost = sum(1 for i in failed if known or i < last)  # (an unknown extent: up to the last row)
    for _, topic_id, stamp, data in rows:
        part = parts.get(topic_id)  # type: ignore[arg-type]
        if part is None:
            dangling += 1
        elif isinstance(stamp, int) and isinstance(data, bytes):
            part.times.append(stamp)
            part.raws.append(data)
    return lost, dangling


def is_sqlite(path: Path) -> bool:
    """True if the file starts with the sqlite3 magic."""
    try:
        with path.open('rb') as fh:
            return fh.read(16) == SQLITE_MAGIC
    except OSError:
        return False


__all__ = ['Typesdict', 'dangling_rows', 'is_sqlite', 'read_metadata', 'read_sqlite',
           'shortfall', 'stated_counts', 'storage_files']
