"""Read rosbag2's sqlite3 storage (``.db3``, ROS 2 Humble's default) as MCAP records (no ROS).

A ``ros2 bag record`` on Humble without ``-s mcap`` writes a bag folder with ``metadata.yaml`` and
``<name>_0.db3``: an SQLite database with a ``topics`` table (id, name, type,
serialization_format, offered_qos_profiles) and a ``messages`` table (topic_id, timestamp [ns],
data: the CDR bytes as received). Humble's database holds no message definitions; Iron and later
add a ``message_definitions`` table. :func:`sqlite_records` turns such a file into the records an
MCAP file of the same messages holds — a header, one schema per type (the ``ros2msg`` text from
the database's ``message_definitions`` when it has them, else from the ROS 2 Humble type store of
``rosbags``), one channel per topic, and the messages with ``log_time`` = the row's timestamp, in
the order rosbag2 plays them (timestamp, then row id) — so that
:mod:`xsarm_twist.analysis.recording` decodes both storages with the same code and gets the same
numbers from the same messages.

The database is opened read-only and immutable (no lock, no ``-wal``/``-shm`` file is created in
the bag folder). A message larger than ``max_message_bytes`` is skipped with a warning; the
whole read stops past ``max_total_bytes``.
"""

from __future__ import annotations

import sqlite3
from collections.abc import Iterator
from pathlib import Path

from mcap.records import Channel, Footer, Header, Message, Schema

from xsarm_twist.analysis.schemas import definition_text

__all__ = ["SQLITE_MAGIC", "SqliteBagError", "is_sqlite", "sqlite_records"]

SQLITE_MAGIC = b"SQLite format 3\x00"


class SqliteBagError(ValueError):
    """A ``.db3`` file that is not a rosbag2 sqlite3 storage file; the message names the file."""


def is_sqlite(path: str | Path) -> bool:
    """True if the file starts as an SQLite 3 database does."""
    try:
        with open(path, "rb") as f:
            return f.read(len(SQLITE_MAGIC)) == SQLITE_MAGIC
    except OSError:
        return False


def _connect(path: Path) -> sqlite3.Connection:
    uri = f"{path.resolve().as_uri()}?mode=ro&immutable=1"
    try:
        db = sqlite3.connect(uri, uri=True)
        tables = {row[0] for row in db.execute("SELECT name FROM sqlite_master WHERE type = 'table'")}
    except sqlite3.Error as exc:
        raise SqliteBagError(f"{path}: not a readable SQLite database ({exc})") from None
    missing = {"topics", "messages"} - tables
    if missing:
        db.close()
        raise SqliteBagError(f"{path}: not rosbag2 sqlite3 storage (no {', '.join(sorted(missing))} table)")
    return db


def _definitions(db: sqlite3.Connection) -> dict[str, str]:
    """``{type: ros2msg text}`` from an Iron+ database's ``message_definitions`` table, if it has one."""
    try:
        rows = db.execute("SELECT topic_type, encoding, encoded_message_definition FROM message_definitions").fetchall()
    except sqlite3.Error:  # Humble: no such table
        return {}
    return {str(t): str(text) for t, encoding, text in rows if encoding == "ros2msg" and text}


def _humble_definition(type_name: str) -> str:
    """The ``ros2msg`` text of a type from rosbags' ROS 2 Humble type store ("" if it has none)."""
    try:
        from rosbags.typesys import Stores, get_typestore
    except ImportError:  # pragma: no cover - rosbags is a runtime requirement
        return ""
    global _TYPESTORE
    if _TYPESTORE is None:
        _TYPESTORE = get_typestore(Stores.ROS2_HUMBLE)
    try:
        text, _ = _TYPESTORE.generate_msgdef(type_name, ros_version=2)
    except Exception:  # a type the store does not know (interbotix_xs_msgs): no schema
        return ""
    return text


_TYPESTORE = None


def sqlite_records(path: str | Path, warnings: list[str], *, max_message_bytes: int,
                   max_total_bytes: int) -> Iterator:
    """Yield the MCAP records of a rosbag2 sqlite3 storage file: header, schemas, channels, messages, footer.

    Args:
        path: The ``.db3`` file.
        warnings: Gets one line per skipped message (at most three, then a count).
        max_message_bytes: Larger messages are skipped [bytes].
        max_total_bytes: Reading stops with an error past this many message bytes [bytes].

    Raises:
        SqliteBagError: Not an SQLite database, not rosbag2's tables, or too large.
    """
    path = Path(path)
    db = _connect(path)
    try:
        yield Header(profile="ros2", library="rosbag2 sqlite3 storage")
        stored = _definitions(db)
        topics = db.execute("SELECT id, name, type, serialization_format FROM topics ORDER BY id").fetchall()
        schema_ids: dict[str, int] = {}
        for topic_id, name, type_name, fmt in topics:
            type_name = str(type_name)
            if type_name not in schema_ids:
                text = stored.get(type_name) or _humble_definition(type_name) or definition_text(type_name)
                schema_ids[type_name] = len(schema_ids) + 1 if text else 0
                if text:
                    yield Schema(id=schema_ids[type_name], name=type_name, encoding="ros2msg",
                                 data=text.encode("utf-8"))
            yield Channel(id=int(topic_id), topic=str(name), message_encoding=str(fmt or "cdr"),
                          schema_id=schema_ids[type_name], metadata={})
        total = 0
        skipped = 0
        rows = db.execute("SELECT topic_id, timestamp, length(data), "
                          f"CASE WHEN length(data) <= {int(max_message_bytes)} THEN data END "
                          "FROM messages ORDER BY timestamp, id")
        for topic_id, stamp, size, data in rows:
            if data is None:
                skipped += 1
                if skipped <= 3:
                    warnings.append(f"{path}: a message of {size} bytes at {stamp} ns is larger than "
                                    f"{max_message_bytes} bytes and was skipped")
                continue
            total += len(data)
            if total > max_total_bytes:
                raise SqliteBagError(f"{path}: the messages hold more than {max_total_bytes} bytes; reading stopped")
            yield Message(channel_id=int(topic_id), sequence=0, log_time=int(stamp), publish_time=int(stamp),
                          data=bytes(data))
        if skipped > 3:
            warnings.append(f"{path}: {skipped} messages in all were too large and skipped")
        yield Footer(summary_start=0, summary_offset_start=0, summary_crc=0)
    except sqlite3.Error as exc:
        raise SqliteBagError(f"{path}: damaged sqlite3 storage ({exc})") from None
    finally:
        db.close()
