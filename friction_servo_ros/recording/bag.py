# SPDX-License-Identifier: Apache-2.0
"""rosbag2-layout bags in MCAP: a directory with ``<name>_0.mcap`` and ``metadata.yaml``.

Written with the ``mcap`` library: profile ``ros2``, one ``ros2msg`` schema per type holding the
full definition text with its dependencies (as rosbag2 writes it), ``cdr`` channels carrying
``offered_qos_profiles`` metadata, and messages as the exact serialized bytes received. Chunks
are small and flushed, so a recorder that is killed leaves a file readable up to its last
chunk. No ROS client library here: the definitions come from the installed ``.msg`` files.
"""
from __future__ import annotations

from contextlib import contextmanager
from dataclasses import dataclass, field
import os
from pathlib import Path
import re
import sys
import warnings

from mcap.exceptions import EndOfFile, McapError
from mcap.reader import NonSeekingReader
from mcap.well_known import MessageEncoding, SchemaEncoding
from mcap.writer import CompressionType, Writer
import yaml

CHUNK_SIZE = 64 * 1024          # bytes: what a SIGKILL can lose at most
MAGIC = b"\x89MCAP0\r\n"
SEPARATOR = "=" * 80
_BUILTIN = {"bool", "byte", "char", "float32", "float64", "int8", "uint8", "int16", "uint16",
            "int32", "uint32", "int64", "uint64", "string", "wstring"}


class BagError(ValueError):
    """A bag that cannot be written or read, with the reason."""


class BagCutShort(UserWarning):
    """A bag file that ends before its footer (a killed recorder, a full disk, a partial copy).

    What was read is every message of its whole chunks.
    """


def _msg_file(type_name: str) -> Path:
    """``<prefix>/share/<pkg>/msg/<Type>.msg`` on AMENT_PREFIX_PATH, or in this Python's prefix."""
    package, _, name = type_name.partition("/msg/")
    prefixes = [p for p in os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep) if p]
    for prefix in prefixes + [sys.prefix]:
        candidate = Path(prefix) / "share" / package / "msg" / f"{name}.msg"
        if candidate.is_file():
            return candidate
    raise BagError(f"no definition of {type_name} on AMENT_PREFIX_PATH or in {sys.prefix}")


def _dependencies(text: str, package: str) -> list[str]:
    found = []
    for line in text.splitlines():
        line = line.split("#", 1)[0].strip()
        if not line or "=" in line.split()[0]:
            continue
        field_type = re.sub(r"(\[.*\]|<=\d+)$", "", line.split()[0])
        field_type = re.sub(r"<=\d+", "", field_type)
        if field_type in _BUILTIN or "=" in line.split(maxsplit=1)[-1].split()[0]:
            continue
        if "/" not in field_type:
            field_type = f"{package}/{field_type}"
        pkg, _, name = field_type.partition("/")
        found.append(f"{pkg}/msg/{name}")
    return found


def message_definition(type_name: str) -> str:
    """Return the definition of ``pkg/msg/Type`` as rosbag2 stores it in MCAP schemas."""
    def text_of(name):
        return _msg_file(name).read_text()
    root = text_of(type_name)
    parts, seen = [root.rstrip("\n")], {type_name}
    queue = _dependencies(root, type_name.split("/")[0])
    while queue:
        dep = queue.pop(0)
        if dep in seen:
            continue
        seen.add(dep)
        text = text_of(dep)
        parts.append(f"{SEPARATOR}\nMSG: {dep.replace('/msg/', '/')}\n{text.rstrip(chr(10))}")
        queue.extend(_dependencies(text, dep.split("/")[0]))
    return "\n".join(parts) + "\n"


@dataclass
class _Topic:
    type: str
    channel: int
    count: int = 0
    qos: str = ""


@dataclass
class BagWriter:
    """Writes one bag directory; ``close()`` finishes the MCAP and writes metadata.yaml."""

    directory: Path
    topics: dict = field(default_factory=dict)

    def __post_init__(self):
        self.directory = Path(self.directory)
        if self.directory.exists() and any(self.directory.iterdir()):
            raise BagError(f"bag directory {self.directory} exists and is not empty")
        try:
            self.directory.mkdir(parents=True, exist_ok=True)
            self.file_name = f"{self.directory.name}_0.mcap"
            self._stream = open(self.directory / self.file_name, "wb")
        except OSError as error:
            raise BagError(f"cannot write a bag in {self.directory}: {error.strerror}") from error
        self._writer = Writer(
            self._stream, chunk_size=CHUNK_SIZE, compression=CompressionType.ZSTD
        )
        self._writer.start(profile="ros2", library="friction_servo_ros")
        self._schemas: dict[str, int] = {}
        self.start_ns = self.end_ns = None
        self.closed = False

    @contextmanager
    def _disk(self):
        """Turn a failed write (a full disk, a quota, a vanished mount) into a BagError.

        The BagError gives the reason; the file stays readable up to its last complete chunk.
        """
        try:
            yield
        except OSError as error:
            raise BagError(f"cannot write to {self.directory}: {error.strerror}") from error

    def add_topic(self, topic: str, type_name: str, offered_qos_profiles: str = "") -> None:
        if topic in self.topics:
            return
        with self._disk():
            if type_name not in self._schemas:
                self._schemas[type_name] = self._writer.register_schema(
                    type_name, SchemaEncoding.ROS2,
                    message_definition(type_name).encode())
            channel = self._writer.register_channel(
                topic, MessageEncoding.CDR, self._schemas[type_name],
                {"offered_qos_profiles": offered_qos_profiles})
        self.topics[topic] = _Topic(type_name, channel, qos=offered_qos_profiles)

    def write(self, topic: str, data: bytes, log_time_ns: int, publish_time_ns: int | None = None):
        entry = self.topics[topic]
        with self._disk():
            self._writer.add_message(entry.channel, log_time=log_time_ns, data=data,
                                     publish_time=publish_time_ns or log_time_ns,
                                     sequence=entry.count)
        entry.count += 1
        self.start_ns = log_time_ns if self.start_ns is None else min(self.start_ns, log_time_ns)
        self.end_ns = log_time_ns if self.end_ns is None else max(self.end_ns, log_time_ns)

    def flush(self) -> None:
        with self._disk():
            self._stream.flush()
            os.fsync(self._stream.fileno())

    def close(self) -> None:
        """Finish the MCAP and write metadata.yaml.

        When the disk fails here, the bag is left as a killed recorder leaves it (no
        metadata.yaml) and BagError says why.
        """
        if self.closed:
            return
        self.closed = True
        try:
            with self._disk():
                self._writer.finish()
                self._stream.close()
                (self.directory / "metadata.yaml").write_text(
                    yaml.safe_dump(self.metadata(), sort_keys=False))
        finally:
            if not self._stream.closed:
                self._close_quietly()

    def _close_quietly(self) -> None:
        try:
            self._stream.close()  # flushes what is buffered, which fails again on a full disk
        except OSError:
            pass

    def metadata(self) -> dict:
        start, end = self.start_ns or 0, self.end_ns or 0
        count = sum(t.count for t in self.topics.values())
        return {"rosbag2_bagfile_information": {
            "version": 9,
            "storage_identifier": "mcap",
            "duration": {"nanoseconds": end - start},
            "starting_time": {"nanoseconds_since_epoch": start},
            "message_count": count,
            "topics_with_message_count": [
                {"topic_metadata": {"name": name, "type": t.type, "serialization_format": "cdr",
                                    "offered_qos_profiles": t.qos, "type_description_hash": ""},
                 "message_count": t.count} for name, t in self.topics.items()],
            "compression_format": "",
            "compression_mode": "",
            "relative_file_paths": [self.file_name],
            "files": [{"path": self.file_name, "starting_time": {"nanoseconds_since_epoch": start},
                       "duration": {"nanoseconds": end - start}, "message_count": count}],
            "custom_data": {},
            "ros_distro": "kilted",
        }}


def mcap_file(path) -> Path:
    """Return the MCAP file of a bag directory, or the file itself."""
    path = Path(path)
    if path.is_dir():
        files = sorted(path.glob("*.mcap"))
        if not files:
            raise BagError(f"{path} holds no .mcap file")
        return files[0]
    if not path.is_file():
        raise BagError(f"no bag at {path}")
    return path


def is_closed(path) -> bool:
    """Whether the bag was closed by its recorder (footer written, metadata.yaml beside it)."""
    file = mcap_file(path)
    return (file.parent / "metadata.yaml").is_file()


class _WholeReads:
    """A bag file for mcap's stream reader, whose every read is whole or the end of the file.

    The reader takes a short read for data and fails on it in ways that depend on the byte the
    file was cut at (struct.error inside a MessageIndex, a failed decompression inside a chunk);
    here a read that would run past the end is the end of the file, wherever it falls.
    """

    def __init__(self, stream, size: int):
        self._stream, self.size, self.position = stream, size, 0

    def read(self, length: int = -1) -> bytes:
        if length < 0:
            length = self.size - self.position
        if length > self.size - self.position:
            raise EndOfFile()
        data = self._stream.read(length)
        self.position += len(data)
        return data


def _records(path, topics=None, decoder_factories=()):
    """Yield (schema, channel, message) in file order.

    A file cut short, at any byte, ends at its last whole chunk with a BagCutShort warning; a
    file that is not MCAP raises BagError.
    """
    file = mcap_file(path)
    with open(file, "rb") as stream:
        if not MAGIC.startswith(stream.read(len(MAGIC))):
            raise BagError(f"{file} is not an MCAP file")
        stream.seek(0)
        whole = _WholeReads(stream, file.stat().st_size)
        reader = NonSeekingReader(whole, record_size_limit=None,
                                  decoder_factories=list(decoder_factories))
        try:
            yield from reader.iter_messages(topics=topics, log_time_order=False)
        except EndOfFile:
            warnings.warn(
                BagCutShort(
                    f"{file} is cut short: it ends inside a record, at byte "
                    f"{whole.size}; read up to its last whole chunk"
                ),
                stacklevel=2,
            )
        except McapError as error:
            raise BagError(f"{file} is damaged: {error}") from error


def read_messages(path, topics=None):
    """Yield the decoded messages ``(topic, log_time_ns, message)`` in file order.

    Reads sequentially, so a file cut short (a killed recorder) yields everything up to its last
    complete chunk, warns with BagCutShort and stops; a file that is not MCAP raises BagError.
    """
    from mcap_ros2.decoder import DecoderFactory
    decoders = DecoderFactory()
    cache = {}
    for schema, channel, message in _records(path, topics, [decoders]):
        if channel.id not in cache:
            cache[channel.id] = decoders.decoder_for(channel.message_encoding, schema)
        yield channel.topic, message.log_time, cache[channel.id](message.data)


def read_raw(path, topics=None) -> list:
    """``(topic, type, log_time_ns, cdr bytes)`` of every message, in file order."""
    return [(channel.topic, schema.name, message.log_time, bytes(message.data))
            for schema, channel, message in _records(path, topics)]
