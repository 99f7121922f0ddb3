"""rosbag2 bag folders: the ``metadata.yaml`` that ``ros2 bag`` writes beside its storage files.

A rosbag2 bag is a folder, not a file: ``ros2 bag info DIR`` and ``ros2 bag play DIR`` read
``DIR/metadata.yaml`` first and open the storage files it lists. :func:`write_bag_metadata` makes
the folder of a finished MCAP file such a bag: it reads the file's summary (statistics, channels,
schemas) and writes ``metadata.yaml`` in rosbag2's format version 5 (what ROS 2 Humble writes and
every later distribution still reads): storage ``mcap``, the file's path relative to the folder,
start [ns since the epoch], duration [ns], message counts per topic with the topic's type,
serialization format and the ``offered_qos_profiles`` string the channel carries, no rosbag2-level
compression (MCAP chunk compression is internal to the file), and the per-file ``files`` list.

:func:`read_bag_metadata` reads such a file back (ours or one ``ros2 bag record -s mcap`` wrote)
and :func:`resolve_recordings` turns the command line's inputs — bag folders, ``.mcap`` files, or
several of either — into the list of MCAP files to read.

No ROS here: the MCAP summary is read with the ``mcap`` package and YAML with PyYAML.
"""

from __future__ import annotations

import os
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path

import yaml

from xsarm_twist.core.safe_yaml import YamlError, load_yaml

__all__ = [
    "METADATA_FILE",
    "BAG_VERSION",
    "BagError",
    "bag_metadata",
    "write_bag_metadata",
    "read_bag_metadata",
    "resolve_recordings",
    "RecordingInput",
]

METADATA_FILE = "metadata.yaml"
"""Name of the metadata file in a rosbag2 bag folder."""
BAG_VERSION = 5
"""rosbag2 metadata format version written (Humble's; Jazzy and Kilted read it too)."""


class BagError(ValueError):
    """A bag folder or MCAP file that cannot be used; the message names the path."""


def _summary(mcap_path: Path):
    from mcap.exceptions import McapError
    from mcap.reader import make_reader

    try:
        with open(mcap_path, "rb") as f:
            summary = make_reader(f).get_summary()
    except (McapError, OSError, ValueError, EOFError) as exc:
        raise BagError(f"{mcap_path}: cannot read the MCAP summary ({exc})") from None
    if summary is None or summary.statistics is None:
        raise BagError(f"{mcap_path}: the MCAP file has no summary statistics (was it finished?)")
    return summary


def bag_metadata(mcap_path: str | Path, folder: str | Path | None = None) -> dict:
    """Return the ``rosbag2_bagfile_information`` dict for one finished MCAP file.

    Args:
        mcap_path: The ``.mcap`` file (ros2 profile: schemas named ``pkg/msg/Type``, channels with
            message encoding ``cdr``).
        folder: The bag folder the paths are relative to (default: the file's folder).

    Returns:
        ``{"rosbag2_bagfile_information": {...}}``, times in [ns] (start since the Unix epoch).

    Raises:
        BagError: The file cannot be read or has no summary.
    """
    mcap_path = Path(mcap_path)
    folder = Path(folder) if folder is not None else mcap_path.parent
    summary = _summary(mcap_path)
    stats = summary.statistics
    counts = stats.channel_message_counts or {}
    start = int(stats.message_start_time) if stats.message_count else 0
    duration = int(stats.message_end_time - stats.message_start_time) if stats.message_count else 0
    topics = []
    for cid, channel in sorted(summary.channels.items()):
        schema = summary.schemas.get(channel.schema_id)
        topics.append({
            "topic_metadata": {
                "name": channel.topic,
                "type": schema.name if schema is not None else "",
                "serialization_format": channel.message_encoding or "cdr",
                "offered_qos_profiles": channel.metadata.get("offered_qos_profiles", ""),
            },
            "message_count": int(counts.get(cid, 0)),
        })
    rel = Path(os.path.relpath(mcap_path.resolve(), folder.resolve())).as_posix()
    return {"rosbag2_bagfile_information": {
        "version": BAG_VERSION,
        "storage_identifier": "mcap",
        "duration": {"nanoseconds": duration},
        "starting_time": {"nanoseconds_since_epoch": start},
        "message_count": int(stats.message_count),
        "topics_with_message_count": topics,
        "compression_format": "",
        "compression_mode": "",
        "relative_file_paths": [rel],
        "files": [{
            "path": rel,
            "starting_time": {"nanoseconds_since_epoch": start},
            "duration": {"nanoseconds": duration},
            "message_count": int(stats.message_count),
        }],
    }}


def write_bag_metadata(mcap_path: str | Path) -> Path | None:
    """Write ``metadata.yaml`` beside a finished MCAP file, making its folder a rosbag2 bag.

    A folder that holds other ``.mcap`` files too is left alone (a bag folder lists all its
    storage files, and these belong to other runs): then nothing is written and None returned.

    Args:
        mcap_path: The ``.mcap`` file.

    Returns:
        The path of ``metadata.yaml``, or None when the folder is shared with other MCAP files.

    Raises:
        BagError: The file cannot be read or has no summary.
        OSError: The metadata file cannot be written.
    """
    mcap_path = Path(mcap_path)
    others = [f for f in mcap_path.parent.glob("*.mcap") if f.resolve() != mcap_path.resolve()]
    if others:
        return None
    info = bag_metadata(mcap_path)
    path = mcap_path.parent / METADATA_FILE
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(yaml.safe_dump(info, sort_keys=False, allow_unicode=True, width=1000), encoding="utf-8")
    os.replace(tmp, path)
    return path


def read_bag_metadata(folder: str | Path) -> dict:
    """Read ``folder/metadata.yaml``; return its ``rosbag2_bagfile_information`` dict.

    Raises:
        BagError: No metadata file, not YAML, or not rosbag2 metadata.
    """
    path = Path(folder) / METADATA_FILE
    if not path.is_file():
        raise BagError(f"{folder}: not a rosbag2 bag folder (no {METADATA_FILE})")
    try:
        data = load_yaml(path.read_text(encoding="utf-8"))  # bounded: a bag folder is an outside input
    except (YamlError, UnicodeDecodeError) as exc:
        raise BagError(f"{path}: not valid YAML ({exc})") from None
    info = data.get("rosbag2_bagfile_information") if isinstance(data, dict) else None
    if not isinstance(info, dict):
        raise BagError(f"{path}: no rosbag2_bagfile_information mapping")
    return info


@dataclass(frozen=True)
class RecordingInput:
    """One storage file to analyse (MCAP, or sqlite3 from a bag folder), and the bag folder it came from
    (None for a bare file)."""

    mcap: Path
    bag: Path | None = None
    label: str = ""
    """Short name of the run: the bag folder's name (plus the file's for a split bag), else the file's."""


#: Most storage files one bag folder may list (ros2 bag splits a long recording into files).
MAX_BAG_FILES = 1000
#: Longest storage file path accepted in ``relative_file_paths`` [characters].
MAX_BAG_PATH_CHARS = 4096


def _relative_paths(folder: Path, rels) -> list[str]:
    """``relative_file_paths`` checked: a list of distinct relative paths inside the folder.

    Raises:
        BagError: Not a list, an entry that is not a non-empty string, an absolute path or one with
            ``..``, a duplicate, or more than :data:`MAX_BAG_FILES` entries; one line naming it.
    """
    where = f"{folder}: {METADATA_FILE}: relative_file_paths"
    if rels is None:
        return []
    if not isinstance(rels, list):
        raise BagError(f"{where} must be a list of file names, got {type(rels).__name__}")
    if len(rels) > MAX_BAG_FILES:
        raise BagError(f"{where} lists {len(rels)} files, more than the {MAX_BAG_FILES} accepted (MAX_BAG_FILES)")
    seen: set[str] = set()
    for i, rel in enumerate(rels):
        if not isinstance(rel, str) or not rel:
            raise BagError(f"{where}[{i}] must be a non-empty file name, got {type(rel).__name__} {str(rel)[:40]!r}")
        if len(rel) > MAX_BAG_PATH_CHARS or "\0" in rel:
            raise BagError(f"{where}[{i}] is not a file name ({len(rel)} characters)")
        pure = Path(rel)
        if pure.is_absolute() or ".." in pure.parts:
            raise BagError(f"{where}[{i}] {rel[:80]!r} leaves the bag folder (an absolute path or '..'): refused")
        key = pure.as_posix()
        if key in seen:
            raise BagError(f"{where}[{i}] {rel[:80]!r} is listed twice")
        seen.add(key)
    return rels


def _storage_file(folder: Path, rel: str) -> Path:
    """The storage file ``rel`` of a bag folder: as listed, else by its name in the folder (a bag
    folder that was renamed lists ``old_name/file.mcap``); never outside the folder (symlinks
    resolved).

    Raises:
        BagError: The file resolves outside the folder.
    """
    path = folder / rel
    if not path.exists():
        path = folder / Path(rel).name
    inside = folder.resolve()
    if path.exists() and inside not in path.resolve().parents:
        raise BagError(f"{folder}: {METADATA_FILE} lists {rel[:80]!r}, which resolves outside the bag folder: refused")
    return path


#: rosbag2 storage identifiers that can be analysed, and their files' suffix.
STORAGE_SUFFIXES = {"mcap": ".mcap", "sqlite3": ".db3"}


def _bag_files(folder: Path) -> list[Path]:
    if (folder / METADATA_FILE).is_file():
        info = read_bag_metadata(folder)
        storage = info.get("storage_identifier")
        if storage not in STORAGE_SUFFIXES:
            raise BagError(f"{folder}: storage {storage!r}; only 'mcap' and 'sqlite3' bags can be analysed "
                           "(convert with: ros2 bag convert)")
        if str(info.get("compression_mode") or "").lower() not in ("", "none") or info.get("compression_format"):
            raise BagError(f"{folder}: compressed with {info.get('compression_format')!r} "
                           f"({info.get('compression_mode')} mode); decompress it first (ros2 bag convert)")
        files = [_storage_file(folder, r) for r in _relative_paths(folder, info.get("relative_file_paths"))]
        missing = [str(f) for f in files if not f.is_file()]
        if missing:
            raise BagError(f"{folder}: {METADATA_FILE} lists files that do not exist: {', '.join(missing)}")
        if not files:
            raise BagError(f"{folder}: {METADATA_FILE} lists no storage files")
        return files
    files = sorted(folder.glob("*.mcap"))
    if not files:
        hint = (f" ({', '.join(p.name for p in sorted(folder.glob('*.db3')))}: sqlite3 storage needs its "
                f"{METADATA_FILE})") if any(folder.glob("*.db3")) else ""
        raise BagError(f"{folder}: neither a rosbag2 bag folder ({METADATA_FILE}) nor a folder with .mcap files"
                       + hint)
    return files


def resolve_recordings(paths: Sequence[str | Path] | Iterable[str | Path]) -> list[RecordingInput]:
    """Turn inputs (bag folders, ``.mcap`` files, several of either) into storage files to read.

    A bag folder contributes the storage files its ``metadata.yaml`` lists (a bag split into
    several files gives one input per file; MCAP or sqlite3 storage, not rosbag2-compressed); a
    folder without metadata, its ``*.mcap`` files. A bare ``.db3`` file is refused with the name
    of its folder: sqlite3 storage is analysed as the bag folder that holds it.

    Raises:
        BagError: A path does not exist, or a folder holds no MCAP storage.
    """
    out: list[RecordingInput] = []
    for p in paths:
        p = Path(p)
        if p.is_dir():
            files = _bag_files(p)
            name = p.resolve().name
            out.extend(RecordingInput(f, p, name if len(files) == 1 else f"{name}/{f.name}") for f in files)
        elif p.is_file() and p.suffix == ".db3":
            raise BagError(f"{p}: a rosbag2 sqlite3 storage file; give its bag folder instead: {p.parent}")
        elif p.is_file():
            bag = p.parent if (p.parent / METADATA_FILE).is_file() else None
            out.append(RecordingInput(p, bag, bag.resolve().name if bag is not None else p.name))
        else:
            raise BagError(f"{p}: no such file or folder")
    if not out:
        raise BagError("no recordings given")
    return out
