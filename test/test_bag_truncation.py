# SPDX-License-Identifier: Apache-2.0
"""A recorded bag cut at any byte reads up to its last whole chunk, with the cut-short warning.

A killed recorder, a full disk or a partial copy can end a file anywhere. The recorded file is
walked record by record as the MCAP specification lays it out (magic; opcode, uint64 length and
content per record; magic), independently of the reader, and cut at more than 200 offsets
spread over the whole file and inside every kind of record it holds. Reading sequentially, a file
cut at byte c must give exactly the first n messages of the whole file, where n counts the
messages of the chunks that end at or before c (from the MessageIndex records after each chunk).
"""
import struct
import warnings

import numpy as np
import pytest

from friction_servo_ros.recording.bag import MAGIC, BagCutShort, mcap_file, read_raw

from test_recording import record

# one worker for the module: its tests share the runs of a module fixture
pytestmark = [pytest.mark.ros, pytest.mark.xdist_group("test_bag_truncation")]

OPCODES = {0x01: "Header", 0x02: "Footer", 0x03: "Schema", 0x04: "Channel", 0x05: "Message",
           0x06: "Chunk", 0x07: "MessageIndex", 0x08: "ChunkIndex", 0x09: "Attachment",
           0x0A: "AttachmentIndex", 0x0B: "Statistics", 0x0C: "Metadata", 0x0D: "MetadataIndex",
           0x0E: "SummaryOffset", 0x0F: "DataEnd"}


def walk(data: bytes) -> list[tuple[int, int, str]]:
    """(start, end, kind) of every record of an intact MCAP file."""
    assert data[:len(MAGIC)] == MAGIC and data[-len(MAGIC):] == MAGIC
    found, offset = [], len(MAGIC)
    while offset < len(data) - len(MAGIC):
        opcode, length = struct.unpack_from("<BQ", data, offset)
        found.append((offset, offset + 9 + length, OPCODES[opcode]))
        offset += 9 + length
    assert offset == len(data) - len(MAGIC)
    return found


def indexed_messages(data: bytes, start: int) -> int:
    """Count the messages a MessageIndex record lists.

    The record is a channel id (uint16), then a byte-length-prefixed array of (log_time,
    offset) uint64 pairs.
    """
    (array_bytes,) = struct.unpack_from("<I", data, start + 9 + 2)
    return array_bytes // 16


def whole_chunk_messages(data: bytes, records) -> list[tuple[int, int]]:
    """(end of chunk, messages in all chunks up to and including it)."""
    ends, total = [], 0
    for start, end, kind in records:
        if kind == "Chunk":
            ends.append([end, total])
        elif kind == "MessageIndex":
            total += indexed_messages(data, start)
            ends[-1][1] = total
        elif kind == "Message":
            raise AssertionError("the recorder writes every message into a chunk")
    return [tuple(e) for e in ends]


def cut_offsets(size: int, records) -> list[int]:
    """Evenly over the file, and at the edges and middle of the first and last record of a kind."""
    offsets = set(np.linspace(0, size - 1, 200).astype(int).tolist()) | set(range(len(MAGIC) + 10))
    by_kind: dict[str, list] = {}
    for record_ in records:
        by_kind.setdefault(record_[2], []).append(record_)
    for kind_records in by_kind.values():
        for start, end, _ in (kind_records[0], kind_records[-1]):
            offsets |= {start, start + 1, start + 9, (start + end) // 2, end - 1}
    offsets |= {size - len(MAGIC), size - 1}
    return sorted(o for o in offsets if 0 <= o < size)


# session, not module: under xdist a worker can run another module's test between two of
# these, which ends a module fixture and makes its runs again (it did, twice a run)
@pytest.fixture(scope="session")
def recorded(tmp_path_factory):
    """One recorded run: the recorder node, with the loop, as experiment records it."""
    bag, codes, _, _ = record(tmp_path_factory.mktemp("truncation"), 0.6)
    assert codes == [0, 0, 0, 0]
    return mcap_file(bag).read_bytes()


def test_a_bag_cut_at_any_byte_reads_its_whole_chunks_and_warns(recorded, tmp_path):
    data = recorded
    records = walk(data)
    kinds = {kind for _, _, kind in records}
    assert kinds >= {"Header", "Chunk", "MessageIndex", "DataEnd", "Schema", "Channel",
                     "Statistics", "ChunkIndex", "SummaryOffset", "Footer"}
    chunks = whole_chunk_messages(data, records)
    assert len(chunks) >= 3, "the run is long enough for several chunks"
    full = read_raw_quietly(tmp_path / "whole.mcap", data)[0]
    assert len(full) == chunks[-1][1]
    offsets = cut_offsets(len(data), records)
    assert len(offsets) >= 200
    for offset in offsets:
        messages, cut_warnings = read_raw_quietly(tmp_path / "cut.mcap", data[:offset])
        expected = max([n for end, n in chunks if end <= offset], default=0)
        kind = next((k for s, e, k in records if s <= offset < e), "magic")
        assert messages == full[:expected], f"cut at byte {offset} (inside {kind})"
        assert len(cut_warnings) == 1 and f"at byte {offset}" in cut_warnings[0], (offset, kind)


def test_a_whole_bag_reads_without_the_warning(recorded, tmp_path):
    messages, cut_warnings = read_raw_quietly(tmp_path / "whole.mcap", recorded)
    assert messages and cut_warnings == []


def read_raw_quietly(path, data: bytes):
    """Return (the messages read from ``data`` written to ``path``, the BagCutShort warnings)."""
    path.write_bytes(data)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        messages = read_raw(path)
    assert all(issubclass(w.category, BagCutShort) for w in caught), [
        str(w.message) for w in caught
    ]
    return messages, [str(w.message) for w in caught]
