"""rosbag2-compatible MCAP bags, written with the ``mcap`` library (no rosbag2 on PyPI).

A bag is a folder: ``metadata.yaml`` (rosbag2 version 9) beside ``<name>_0.mcap`` with profile
``ros2``; one schema per type (encoding ``ros2msg``: the .msg text followed, for every nested
type, by a line of 80 ``=``, ``MSG: pkg/Type`` and its text — what rosbag2 writes), ``cdr``
messages, channel metadata ``offered_qos_profiles`` and ``topic_type_hash`` (RIHS01, from
``share/<pkg>/msg/<Type>.json``). Chunked and zstd-compressed.

Crash safety: the writer holds the bytes of the chunk being built and writes them to the file each time a
chunk completes, so every completed chunk is on disk; ``metadata.yaml`` is rewritten at the same moments.
After a SIGKILL the messages of every completed chunk read back with a non-seeking reader (``read_messages``
here does that), and ``mcap recover`` rebuilds the summary.

A full disk (ENOSPC, or EFBIG past a file-size limit) while writing: the bytes of the chunk that did not fit
are dropped, the file is cut back to its last complete chunk and sealed there (a DataEnd record and a footer
without a summary: 50 bytes, which the cut made room for; rosbags and ``mcap`` read such a file by scanning),
``metadata.yaml`` says what the sealed file holds, and :class:`BagFull` says where it stopped. Nothing is
written after that. No ``metadata.yaml.tmp`` is left behind.
"""

from __future__ import annotations

import json
import os
import pathlib
import re
import shutil
import struct
from collections.abc import Iterator
from dataclasses import dataclass, field

import yaml

__all__ = ["message_definition", "type_hash", "stamp_kind", "get_message", "BagWriter", "BagFull",
           "read_messages", "read_metadata", "message_counts", "repair", "DEFAULT_QOS"]

MAGIC = b"\x89MCAP0\r\n"
# a DataEnd record (opcode 0x0F, no CRC) and a Footer (opcode 0x02) with no summary, then the closing magic
SEAL = (struct.pack("<BQI", 0x0F, 4, 0) + struct.pack("<BQQQI", 0x02, 20, 0, 0, 0) + MAGIC)


class BagFull(OSError):
    """The disk (or a file-size limit) stopped the recording; the bag was sealed at its last complete chunk."""


class _ChunkFile:
    """The stream ``mcap``'s writer writes to: bytes held until :meth:`flush` writes them to the file (the
    writer flushes at each completed chunk); a failed flush leaves the file as far as it got, and
    :meth:`seal_at` cuts it back and closes it valid."""

    def __init__(self, path: pathlib.Path, new: bool = True) -> None:
        self.path = path
        self.fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o644) if new else os.open(path, os.O_WRONLY)
        self.pending = bytearray()
        self.on_disk = 0  # bytes of the file known written

    def write(self, data) -> int:
        self.pending += data
        return len(data)

    def tell(self) -> int:
        return self.on_disk + len(self.pending)

    def flush(self) -> None:
        view = memoryview(self.pending)
        done = 0
        try:
            while done < len(view):
                done += os.write(self.fd, view[done:])
        finally:
            self.on_disk += done
            del view
            del self.pending[:done]

    def seal_at(self, size: int) -> None:
        """The file cut to ``size`` bytes (a complete chunk's end) and closed with :data:`SEAL` (OSError if even
        that does not fit)."""
        self.pending.clear()
        os.ftruncate(self.fd, size)
        self.on_disk = size
        os.lseek(self.fd, size, os.SEEK_SET)
        if os.write(self.fd, SEAL) != len(SEAL):
            os.ftruncate(self.fd, size)
            raise OSError(28, "no room for the seal")
        self.on_disk += len(SEAL)

    def close(self) -> None:
        if self.fd >= 0:
            os.close(self.fd)
            self.fd = -1

PRIMITIVES = {"bool", "byte", "char", "float32", "float64", "int8", "uint8", "int16", "uint16", "int32", "uint32",
              "int64", "uint64", "string", "wstring"}


def _share(pkg: str) -> pathlib.Path:
    from ament_index_python.packages import get_package_share_directory

    return pathlib.Path(get_package_share_directory(pkg))


def _msg_text(pkg: str, name: str) -> str:
    return (_share(pkg) / "msg" / f"{name}.msg").read_text()


def _deps(pkg: str, text: str) -> list[tuple[str, str]]:
    """The non-primitive field types of a .msg text, as (package, Type)."""
    out = []
    for raw in text.splitlines():
        parts = raw.split("#", 1)[0].split()
        if len(parts) < 2 or "=" in parts[1] or (len(parts) > 2 and parts[2].startswith("=")):
            continue  # blank, comment or constant
        base = re.sub(r"\[.*\]$", "", parts[0])
        base = re.sub(r"<=\d+", "", base)
        if base in PRIMITIVES:
            continue
        if base == "Header":
            out.append(("std_msgs", "Header"))
        elif "/" in base:
            out.append((base.split("/")[0], base.split("/")[-1]))
        else:
            out.append((pkg, base))
    return out


def message_definition(type_name: str) -> str:
    """The ros2msg schema text of ``pkg/msg/Type`` with every nested definition appended."""
    pkg, _, name = type_name.split("/")
    main = _msg_text(pkg, name)
    seen: list[tuple[str, str]] = []
    stack = _deps(pkg, main)
    while stack:
        dep = stack.pop(0)
        if dep in seen:
            continue
        seen.append(dep)
        stack.extend(_deps(dep[0], _msg_text(*dep)))
    parts = [main.rstrip("\n")]
    for p, n in seen:
        parts.append("=" * 80 + f"\nMSG: {p}/{n}\n" + _msg_text(p, n).rstrip("\n"))
    return "\n".join(parts) + "\n"


def type_hash(type_name: str) -> str:
    """RIHS01 hash of ``pkg/msg/Type`` from its type description file."""
    pkg, _, name = type_name.split("/")
    data = json.loads((_share(pkg) / "msg" / f"{name}.json").read_text())
    for entry in data.get("type_hashes", []):
        if entry.get("type_name") == type_name:
            return entry["hash_string"]
    raise KeyError(f"no type hash for {type_name}")


def stamp_kind(type_name: str) -> str:
    """What the type's first field stamps: ``'clock'`` (rosgraph_msgs/Clock: the time base itself),
    ``'header'`` (a std_msgs/Header: the time of the data), ``'time'`` (another builtin_interfaces/Time first,
    such as a ParameterEvent's, which its node may take from another clock than the data's), ``''`` (none)."""
    if type_name.replace("/msg/", "/") == "rosgraph_msgs/Clock":
        return "clock"
    for raw in message_definition(type_name).splitlines():
        parts = raw.split("#", 1)[0].split()
        if len(parts) >= 2:
            if parts[0] in ("std_msgs/Header", "Header"):
                return "header"
            return "time" if parts[0] == "builtin_interfaces/Time" else ""
    return ""


def get_message(type_name: str):
    """The Python class of ``pkg/msg/Type``."""
    import importlib

    pkg, _, name = type_name.split("/")
    return getattr(importlib.import_module(f"{pkg}.msg"), name)


_INF = {"sec": 9223372036, "nsec": 854775807}
DEFAULT_QOS = [{"history": 1, "depth": 1000, "reliability": 1, "durability": 2, "deadline": _INF, "lifespan": _INF,
                "liveliness": 1, "liveliness_lease_duration": _INF, "avoid_ros_namespace_conventions": False}]


@dataclass
class _Topic:
    name: str
    type: str
    channel_id: int
    qos: list
    count: int = 0


@dataclass
class BagWriter:
    """Write a rosbag2 (version 9) MCAP bag folder; ``close()`` finalises it."""

    folder: pathlib.Path
    chunk_size: int = 256 * 1024
    compression: str = "zstd"
    topics: dict[str, _Topic] = field(default_factory=dict)

    def __post_init__(self) -> None:
        from mcap.writer import CompressionType, Writer

        self.folder = pathlib.Path(self.folder)
        if self.folder.exists() and any(self.folder.iterdir()):
            raise FileExistsError(f"bag folder {self.folder} exists and is not empty")
        self.folder.mkdir(parents=True, exist_ok=True)
        self.file_name = f"{self.folder.name}_0.mcap"
        self._stream = _ChunkFile(self.folder / self.file_name)
        comp = {"zstd": CompressionType.ZSTD, "lz4": CompressionType.LZ4,
                "none": CompressionType.NONE}[self.compression]
        self._writer = Writer(self._stream, chunk_size=self.chunk_size, compression=comp)
        self._writer.start(profile="ros2", library="hic")
        self._schemas: dict[str, int] = {}
        self._first: int | None = None
        self._last: int = 0
        self._written_bytes = 0
        self._closed = False
        self.full: BagFull | None = None  # the disk stopped it: the bag is sealed, nothing more is written
        self._stream.flush()  # the magic and the header: a file that can always be sealed
        self._newest = 0  # [ns] the log time of the newest message handed in
        self._sealable = [(self._stream.on_disk, {}, None, 0, 0)]  # (file size, counts, first, last, newest)
        self.write_metadata()

    def add_topic(self, name: str, type_name: str, qos: list | None = None) -> None:
        if name in self.topics:
            return
        if type_name not in self._schemas:
            self._schemas[type_name] = self._writer.register_schema(
                name=type_name, encoding="ros2msg", data=message_definition(type_name).encode())
        qos = qos or DEFAULT_QOS
        cid = self._writer.register_channel(
            topic=name, message_encoding="cdr", schema_id=self._schemas[type_name],
            metadata={"offered_qos_profiles": yaml.safe_dump(qos, sort_keys=False),
                      "topic_type_hash": type_hash(type_name)})
        self.topics[name] = _Topic(name, type_name, cid, qos)

    def write(self, topic: str, data: bytes, log_time_ns: int, publish_time_ns: int | None = None) -> None:
        """Add one message; BagFull once the disk stopped the recording (then and after: nothing written)."""
        if self.full is not None:
            raise self.full
        t = self.topics[topic]
        self._writer.add_message(channel_id=t.channel_id, log_time=log_time_ns, data=data,
                                 publish_time=log_time_ns if publish_time_ns is None else publish_time_ns,
                                 sequence=t.count)
        t.count += 1
        if self._first is None:
            self._first = log_time_ns
        self._last = max(self._last, log_time_ns)
        self._newest = log_time_ns
        pos = self._stream.tell()
        if pos != self._written_bytes:  # a chunk was completed: put it on disk, keep metadata current
            self._written_bytes = pos
            self._commit()

    def _commit(self) -> None:
        """The completed chunk to the file (a full disk: :meth:`_seal`, BagFull)."""
        try:
            self._stream.flush()
        except OSError as exc:
            self._seal(exc)
            raise self.full from None
        self._sealable.append((self._stream.on_disk, {n: t.count for n, t in self.topics.items()},
                               self._first, self._last, self._newest))
        del self._sealable[1:-2]  # the header's end and the last two chunk ends are enough to fall back to
        self.write_metadata()

    def _seal(self, exc: OSError) -> None:
        """Cut the file back to its last complete chunk that leaves room for the seal; say so in metadata.yaml."""
        counts, first, last, newest = {}, None, 0, 0
        for point in reversed(self._sealable):
            try:
                self._stream.seal_at(point[0])
            except OSError:
                continue
            _size, counts, first, last, newest = point
            break
        self._stream.close()
        self._closed = True
        for name, t in self.topics.items():
            t.count = counts.get(name, 0)
        self._first, self._last = first, last
        self.write_metadata()
        free = shutil.disk_usage(self.folder).free
        n = sum(counts.values())
        until = f"the message logged at {newest * 1e-9:.3f} s" if n else "its start"
        self.full = BagFull(exc.errno, f"recording stopped: {self.folder}: {exc.strerror or exc} "
                                       f"({free / 1e6:.1f} MB free there): {n} messages written, up to {until}; "
                                       f"the bag is sealed there and reads")

    def add_metadata(self, name: str, data: dict[str, str]) -> None:
        """An MCAP metadata record (e.g. a node's parameters)."""
        self._writer.add_metadata(name, data)

    def write_metadata(self) -> None:
        start = self._first or 0
        duration = max(self._last - start, 0)
        total = sum(t.count for t in self.topics.values())
        info = {"rosbag2_bagfile_information": {
            "version": 9,
            "storage_identifier": "mcap",
            "duration": {"nanoseconds": duration},
            "starting_time": {"nanoseconds_since_epoch": start},
            "message_count": total,
            "topics_with_message_count": [
                {"topic_metadata": {"name": t.name, "type": t.type, "serialization_format": "cdr",
                                    "offered_qos_profiles": t.qos, "type_description_hash": type_hash(t.type)},
                 "message_count": t.count} for t in self.topics.values()],
            "compression_format": "",
            "compression_mode": "",
            "relative_file_paths": [self.file_name],
            "files": [{"path": self.file_name, "starting_time": {"nanoseconds_since_epoch": start},
                       "duration": {"nanoseconds": duration}, "message_count": total}],
            "custom_data": {},
            "ros_distro": "jazzy",
        }}
        tmp = self.folder / "metadata.yaml.tmp"
        try:
            tmp.write_text(yaml.safe_dump(info, sort_keys=False))
            tmp.replace(self.folder / "metadata.yaml")
        except OSError:  # a full disk: the last metadata.yaml that fitted stays; no .tmp left behind
            tmp.unlink(missing_ok=True)

    def close(self) -> None:
        if self._closed:
            return
        self._writer.finish()
        try:
            self._stream.flush()
        except OSError as exc:  # the summary did not fit: sealed at the last chunk (which reads by scanning)
            self._seal(exc)
            return
        self._closed = True
        self._stream.close()
        self.write_metadata()


FOOTER_OPCODE, DATA_END_OPCODE = 0x02, 0x0F


def _complete_prefix(path: pathlib.Path) -> tuple[int, bool]:
    """(the end of the last complete record before any footer, whether the file already ends with a footer and
    its magic). MCAP framing: the magic, then records of opcode (1 byte), length (uint64) and that many bytes."""
    size = path.stat().st_size
    with open(path, "rb") as f:
        if f.read(len(MAGIC)) != MAGIC:
            raise ValueError(f"{path} is not an MCAP file (no magic at its start)")
        end = len(MAGIC)
        while True:
            head = f.read(9)
            if len(head) < 9:
                return end, False
            opcode, length = struct.unpack("<BQ", head)
            if opcode in (FOOTER_OPCODE, DATA_END_OPCODE):
                f.seek(size - len(MAGIC))
                return end, opcode == DATA_END_OPCODE and f.read(len(MAGIC)) == MAGIC
            if end + 9 + length > size:
                return end, False
            f.seek(length, 1)
            end += 9 + length


def repair(bag: pathlib.Path) -> tuple[int, int | None]:
    """A bag cut by a crash (the recorder killed, the machine down) made readable by every reader: the file cut
    to its last complete record and sealed (as :class:`BagWriter` does on a full disk), metadata.yaml rewritten
    from what it holds. Returns (messages, bytes cut off its end); a bag that ends properly is left as it is
    (None cut)."""
    bag = pathlib.Path(bag)
    path = _mcap_path(bag)
    end, sealed = _complete_prefix(path)
    cut = None
    if not sealed:
        cut = path.stat().st_size - end
        sf = _ChunkFile(path, new=False)
        try:
            sf.seal_at(end)
        finally:
            sf.close()
    counts: dict[str, int] = {}
    for topic, _ty, _log_time, _m in read_messages(bag, decode=False):
        counts[topic] = counts.get(topic, 0) + 1
    if bag.is_dir() and not sealed:
        meta = bag / "metadata.yaml"
        info = yaml.safe_load(meta.read_text()) if meta.exists() else None
        if info:
            b = info["rosbag2_bagfile_information"]
            for entry in b.get("topics_with_message_count", []):
                entry["message_count"] = counts.get(entry["topic_metadata"]["name"], 0)
            b["message_count"] = sum(counts.values())
            for f in b.get("files", []):
                f["message_count"] = b["message_count"]
            meta.write_text(yaml.safe_dump(info, sort_keys=False))
    return sum(counts.values()), cut


def message_counts(bag: pathlib.Path) -> dict[str, int]:
    """Each topic's message count as the bag's ``metadata.yaml`` gives it (rewritten at every completed chunk
    and at the seal); {} without a readable one."""
    meta = pathlib.Path(bag) / "metadata.yaml"
    try:
        info = yaml.safe_load(meta.read_text())["rosbag2_bagfile_information"]
        return {t["topic_metadata"]["name"]: int(t["message_count"]) for t in info["topics_with_message_count"]}
    except (OSError, KeyError, TypeError, ValueError, yaml.YAMLError):
        return {}


def read_metadata(bag: pathlib.Path) -> dict[str, dict[str, str]]:
    """The MCAP metadata records of a bag (name -> key/value), read by streaming."""
    from mcap.exceptions import McapError
    from mcap.records import Metadata
    from mcap.stream_reader import StreamReader

    out: dict[str, dict[str, str]] = {}
    with open(_mcap_path(bag), "rb") as f:
        try:
            for rec in StreamReader(f, skip_magic=False, emit_chunks=False, validate_crcs=True).records:
                if isinstance(rec, Metadata):
                    out[rec.name] = dict(rec.metadata)
        except (McapError, EOFError, ValueError):
            pass
    return out


def _mcap_path(bag: pathlib.Path) -> pathlib.Path:
    bag = pathlib.Path(bag)
    if bag.suffix == ".mcap":
        return bag
    files = sorted(bag.glob("*.mcap"))
    if not files:
        raise FileNotFoundError(f"no .mcap file in {bag}")
    return files[0]


def read_messages(bag: pathlib.Path, topics: list[str] | None = None,
                  decode: bool = True) -> Iterator[tuple[str, str, int, object]]:
    """(topic, type, log_time_ns, decoded message) of a bag folder or .mcap file, in file order.

    A single streaming pass over the records (CRCs validated), no summary needed: the prefix of
    a crashed recording reads too, up to the last complete chunk.
    """
    from mcap.exceptions import McapError
    from mcap.records import Channel, Message, Schema
    from mcap.stream_reader import StreamReader
    from mcap_ros2.decoder import DecoderFactory

    path = _mcap_path(bag)
    factory = DecoderFactory()
    schemas: dict[int, Schema] = {}
    channels: dict[int, Channel] = {}
    decoders: dict[int, object] = {}
    with open(path, "rb") as f:
        records = StreamReader(f, skip_magic=False, emit_chunks=False, validate_crcs=True).records
        while True:
            try:
                rec = next(records)
            except StopIteration:
                return
            except (McapError, EOFError, ValueError):  # a truncated tail: stop at the last whole record
                return
            if isinstance(rec, Schema):
                schemas[rec.id] = rec
            elif isinstance(rec, Channel):
                channels[rec.id] = rec
            elif isinstance(rec, Message):
                ch = channels[rec.channel_id]
                if topics is not None and ch.topic not in topics:
                    continue
                if not decode:
                    yield ch.topic, schemas[ch.schema_id].name, rec.log_time, rec.data
                    continue
                if rec.channel_id not in decoders:
                    decoders[rec.channel_id] = factory.decoder_for(ch.message_encoding, schemas[ch.schema_id])
                yield ch.topic, schemas[ch.schema_id].name, rec.log_time, decoders[rec.channel_id](rec.data)
