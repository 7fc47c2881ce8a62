"""Opening ROS 2 bags with rosbags, with one-line errors, and finding the bags of a folder.

A bag is a rosbag2 directory (``metadata.yaml`` plus ``.mcap`` or ``.db3`` storage files,
metadata versions up to 9) or a single ``.mcap`` / ``.db3`` storage file. Every failure to open
or read one raises :class:`~shoulder_ros.bag.errors.BagReadError` naming the bag.
"""

from __future__ import annotations

import contextlib
from dataclasses import dataclass, field
from pathlib import Path

from .errors import BagReadError, TopicError

__all__ = ["BagInfo", "TopicSummary", "open_bag", "bag_info", "read_messages", "is_bag", "find_bags",
           "connections_of", "STORAGE_SUFFIXES"]

STORAGE_SUFFIXES = {".mcap": "mcap", ".db3": "sqlite3"}


@dataclass(frozen=True)
class TopicSummary:
    name: str
    msgtype: str
    count: int


@dataclass(frozen=True)
class BagInfo:
    """What a bag holds (from its metadata and storage index)."""

    path: Path
    storage: str  # mcap or sqlite3
    version: int | None  # rosbag2 metadata version; None for a bare storage file
    message_count: int
    start_ns: int  # log time of the first message (0 for an empty bag)
    end_ns: int  # log time of the last message (0 for an empty bag)
    topics: tuple = field(default_factory=tuple)  # TopicSummary, sorted by name

    @property
    def duration_s(self) -> float:
        return max(self.end_ns - self.start_ns, 0) * 1e-9

    def topic(self, name: str) -> TopicSummary | None:
        return next((t for t in self.topics if t.name == name), None)

    def lines(self) -> list[str]:
        out = [f"bag:       {self.path}",
               f"storage:   {self.storage}" + (f" (metadata version {self.version})" if self.version else ""),
               f"messages:  {self.message_count}",
               f"duration:  {self.duration_s:.3f} s"]
        if self.message_count:
            out.append(f"start:     {self.start_ns / 1e9:.9f} s (log time)")
            out.append(f"end:       {self.end_ns / 1e9:.9f} s (log time)")
        out.append(f"topics:    {len(self.topics)}")
        width = max((len(t.name) for t in self.topics), default=0)
        out += [f"  {t.name:<{width}}  {t.msgtype}  {t.count} msgs" for t in self.topics]
        return out


def is_bag(path: Path) -> bool:
    """A rosbag2 directory or a storage file of a known kind."""
    path = Path(path)
    if path.is_dir():
        return (path / "metadata.yaml").is_file()
    return path.is_file() and path.suffix in STORAGE_SUFFIXES


def find_bags(path: Path) -> list[Path]:
    """The bags directly inside a folder that is not itself a bag (sorted by name)."""
    path = Path(path)
    return sorted(p for p in path.iterdir() if not p.name.startswith(".") and is_bag(p))


def _storage_of(path: Path) -> tuple[str, int | None]:
    if path.is_file():
        return STORAGE_SUFFIXES.get(path.suffix, path.suffix), None
    try:
        import yaml

        meta = yaml.safe_load((path / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
        return str(meta.get("storage_identifier", "")), int(meta.get("version"))
    except Exception:  # noqa: BLE001 - the reader reports a broken metadata file precisely
        return "", None


def open_bag(path) -> object:
    """An opened :class:`rosbags.rosbag2.Reader`; raises :class:`BagReadError` naming the bag."""
    from rosbags.rosbag2 import Reader

    path = Path(path)
    if not path.exists():
        raise BagReadError(f"bag {path} does not exist")
    if path.is_dir() and not (path / "metadata.yaml").is_file():
        raise BagReadError(f"{path} is not a ROS 2 bag: no metadata.yaml in it")
    if path.is_file() and path.suffix not in STORAGE_SUFFIXES:
        raise BagReadError(f"{path} is not a ROS 2 bag: expected a bag folder or a .mcap or .db3 file")
    try:
        reader = Reader(path)
        reader.open()
    except PermissionError as err:
        raise BagReadError(f"cannot read bag {path}: permission denied ({err.filename or path})") from err
    except Exception as err:  # noqa: BLE001 - rosbags raises several kinds for broken files
        raise BagReadError(f"bag {path} is unreadable (corrupt or truncated?): {_describe(err)}") from err
    return reader


def _describe(err: BaseException) -> str:
    text = str(err).strip().rstrip(".") or type(err).__name__
    return " ".join(text.split())  # one line


def bag_info(path) -> BagInfo:
    """Summary of a bag: storage, version, counts, time span, topics."""
    path = Path(path)
    reader = open_bag(path)
    try:
        topics = tuple(TopicSummary(name, info.msgtype or "(several types)", int(info.msgcount))
                       for name, info in sorted(reader.topics.items()))
        count = int(reader.message_count)
        start = int(reader.start_time) if count else 0
        end = max(int(reader.end_time) - 1, start) if count else 0
    finally:
        with contextlib.suppress(Exception):
            reader.close()
    storage, version = _storage_of(path)
    return BagInfo(path=path, storage=storage, version=version, message_count=count, start_ns=start,
                   end_ns=end, topics=topics)


def connections_of(reader, topic: str, msgtype: str | None = None, *, required: bool = True, path=None):
    """The reader's connections of ``topic``; checks the type when ``msgtype`` is given.

    Raises :class:`TopicError` when the topic is absent (if ``required``) or of another type.
    """
    conns = [c for c in reader.connections if c.topic == topic]
    where = f" in bag {path}" if path is not None else ""
    if not conns:
        if required:
            available = ", ".join(sorted({c.topic for c in reader.connections})) or "none"
            raise TopicError(f"topic {topic} not found{where}; topics in the bag: {available}")
        return []
    if msgtype is not None:
        wrong = sorted({c.msgtype for c in conns if c.msgtype != msgtype})
        if wrong:
            raise TopicError(f"topic {topic}{where} has type {', '.join(wrong)}, expected {msgtype}")
    return conns


def read_messages(reader, connections=(), start=None, stop=None, path=None):
    """Yield (connection, log time [ns], raw CDR bytes) in log-time order.

    A storage file that turns out to be corrupt while reading raises :class:`BagReadError`.
    """
    where = path if path is not None else getattr(reader, "path", "")
    it = reader.messages(connections=connections, start=start, stop=stop)
    while True:
        try:
            item = next(it)
        except StopIteration:
            return
        except Exception as err:  # noqa: BLE001 - rosbags raises several kinds for broken files
            raise BagReadError(f"bag {where} is corrupt: {_describe(err)}") from err
        yield item
