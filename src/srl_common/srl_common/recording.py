"""Crash-safe MCAP recording, and the recovery of a killed recording (no rclpy).

rosbags' MCAP writer (0.11.9, ``rosbags.rosbag2.storage_mcap.McapWriter``) keeps the open
chunk in memory until it exceeds 1 MiB (a fixed size, no option) and writes the summary,
the footer and ``metadata.yaml`` only when the bag is closed. A recorder killed with
SIGKILL (power loss, the OOM killer) loses that open chunk and leaves a file that the
seeking readers refuse. ``RecordingWriter`` bounds the loss: it closes the open chunk and
writes it through to the disk (``os.fsync``) when its oldest message is ``flush_interval_s``
old (monotonic clock, checked at every write and at every ``poll``) or when it holds
``chunk_size`` bytes, so a crash loses at most the messages of the last chunk.

``recover_bag`` reads what is intact of such a file: the top-level MCAP records whose full
length is on disk (an interrupted chunk is dropped whole, never cut into part messages),
parsed by mcap's own stream reader, then writes their messages into a new, complete bag
with ``metadata.yaml`` and the QoS profiles each channel recorded
(``srl_common.atomic_files.write_directory_atomically``: the output appears whole or not at all).
"""

from __future__ import annotations

import io
import os
import struct
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from rosbags.interfaces import Qos
from rosbags.rosbag2.metadata import parse_qos
from rosbags.rosbag2.storage_mcap import McapWriter
from rosbags.typesys.store import Typestore

from srl_common.atomic_files import write_directory_atomically
from srl_common.bag_types import open_bag_writer, srl_typestore
from srl_common.bags import BagError, SessionBag

#: rosbags closes a chunk once it holds more than this many bytes (hard-coded in its writer).
ROSBAGS_CHUNK_BYTES = 2**20
#: Default bound of the data a crash may lose: chunks are flushed at least this often.
FLUSH_INTERVAL_S = 0.5
MCAP_MAGIC = b'\x89MCAP0\r\n'
_OPCODE_CHUNK = 0x06
_RECORD_HEADER = struct.Struct('<BQ')  # opcode, content length


class RecordingWriter:
    """A new MCAP bag written so that a crash loses at most its last chunk.

    ``add_connection`` and ``write`` are rosbags ``Writer``'s; ``poll()`` (called by the
    recorder's loop) flushes a chunk that has grown old while no message arrived; ``close()``
    writes the summary and ``metadata.yaml`` as usual. ``flushes`` counts chunks written through.
    """

    def __init__(self, path: Path | str, flush_interval_s: float = FLUSH_INTERVAL_S,
                 chunk_size: int = ROSBAGS_CHUNK_BYTES, clock: Callable[[], float] = time.monotonic) -> None:
        self.check_bounds(flush_interval_s, chunk_size)
        self.path = Path(path)
        self.flush_interval_s, self.chunk_size, self.clock = float(flush_interval_s), int(chunk_size), clock
        self.flushes = 0
        self._writer = open_bag_writer(self.path)
        self._writer.open()
        storage = self._writer.storage
        # The flush reaches into rosbags' MCAP writer (pinned in requirements.txt): fail loudly
        # on a version whose writer is built differently rather than record without the bound.
        if not (isinstance(storage, McapWriter) and all(
                hasattr(storage, name) for name in ('chunk', 'chunks', 'close_chunk', 'bio'))):
            self._writer.abort()
            raise RuntimeError('this rosbags MCAP writer cannot be flushed chunk by chunk: '
                               'install the rosbags version of requirements.txt')
        self._storage: Any = storage
        self._closed_chunks = 0
        self._oldest_unflushed: float | None = None
        storage.bio.flush()  # the magic and header: a crash before the first chunk leaves an MCAP start

    @staticmethod
    def check_bounds(flush_interval_s: float, chunk_size: int) -> None:
        """``BagError`` unless the interval is positive (inf: by size only) and the size in (0, 1 MiB]."""
        if not flush_interval_s > 0.0:
            raise BagError(f'flush interval {flush_interval_s} s must be positive')
        if not 0 < chunk_size <= ROSBAGS_CHUNK_BYTES:
            raise BagError(f'chunk size {chunk_size} B must be in (0, {ROSBAGS_CHUNK_BYTES}] '
                           '(rosbags closes a chunk at 1 MiB anyway)')

    def add_connection(self, topic: str, msgtype: str, typestore: Typestore,
                       offered_qos_profiles: Sequence[Qos] = ()) -> Any:
        """A new connection; ``offered_qos_profiles`` are its publishers' (rosbag2 metadata)."""
        return self._writer.add_connection(topic, msgtype, typestore=typestore,
                                           offered_qos_profiles=list(offered_qos_profiles))

    def write(self, connection: Any, time_ns: int, data: bytes | memoryview) -> None:
        self._writer.write(connection, time_ns, data)
        if self._oldest_unflushed is None:
            self._oldest_unflushed = self.clock()
        storage = self._storage
        if storage.chunk.bio.tell() >= self.chunk_size or len(storage.chunks) != self._closed_chunks:
            self.flush()  # full, or rosbags closed one at 1 MiB: write it through now
        else:
            self.poll()

    def poll(self) -> None:
        """Flush the open chunk if its oldest message waited ``flush_interval_s``."""
        oldest = self._oldest_unflushed
        if oldest is not None and self.clock() - oldest >= self.flush_interval_s:
            self.flush()

    def flush(self) -> None:
        """Close the open chunk (if it holds messages) and write everything through to the disk."""
        storage = self._storage
        if storage.chunk.msgs:
            storage.close_chunk()
        self._closed_chunks = len(storage.chunks)
        storage.bio.flush()
        os.fsync(storage.bio.fileno())
        self._oldest_unflushed = None
        self.flushes += 1

    def close(self) -> None:
        self._writer.close()

    def abort(self) -> None:
        self._writer.abort()


@dataclass
class RecoveryResult:
    output: Path
    counts: dict[str, int] = field(default_factory=dict)  # messages per topic
    chunks: int = 0  # intact chunks read
    dropped_bytes: int = 0  # the damaged tail left out

    @property
    def messages(self) -> int:
        return sum(self.counts.values())


def mcap_file(bag: Path) -> Path:
    """The ``.mcap`` file of a bag directory (or the file itself)."""
    if bag.is_file():
        if bag.suffix != '.mcap':
            raise BagError(f'{bag}: not an MCAP file (only MCAP recordings can be recovered)')
        return bag
    if not bag.is_dir():
        raise BagError(f'{bag}: no such bag (give the bag directory or its .mcap file)')
    files = sorted(bag.glob('*.mcap'))
    if len(files) != 1:
        found = ', '.join(f.name for f in files) or 'none'
        raise BagError(f'{bag}: expected one .mcap file in the bag directory, found {found}')
    return files[0]


def intact_prefix(data: bytes) -> tuple[int, int]:
    """``(end, chunks)``: the byte length of the leading whole top-level MCAP records of
    ``data`` (magic included) and how many of them are chunks. A record counts only when its
    full declared length is present, so an interrupted chunk is left out whole."""
    if len(data) < len(MCAP_MAGIC) and MCAP_MAGIC.startswith(data):
        return 0, 0  # killed before even the magic reached the disk
    if not data.startswith(MCAP_MAGIC):
        raise BagError('not an MCAP file (no MCAP magic at the start)')
    end = offset = len(MCAP_MAGIC)
    chunks = 0
    while offset + _RECORD_HEADER.size <= len(data):
        opcode, length = _RECORD_HEADER.unpack_from(data, offset)
        if opcode == 0 or offset + _RECORD_HEADER.size + length > len(data):
            break
        offset += _RECORD_HEADER.size + length
        end = offset
        chunks += opcode == _OPCODE_CHUNK
    return end, chunks


RawMessages = list[tuple[str, str, int, bytes]]


def read_intact(path: Path) -> tuple[RawMessages, int, int]:
    """``(messages, chunks, dropped bytes)`` of an MCAP file cut short: ``(topic, msgtype,
    log time ns, CDR bytes)`` of every message in its whole records, in file order."""
    return read_intact_recording(path)[:3]


def read_intact_recording(path: Path) -> tuple[RawMessages, int, int, dict[str, list[Qos]]]:
    """``read_intact`` and, per topic, the offered QoS profiles its channel recorded."""
    from mcap.exceptions import EndOfFile, McapError
    from mcap.records import Channel, Footer, Message, Schema
    from mcap.stream_reader import StreamReader

    data = path.read_bytes()
    try:
        end, chunks = intact_prefix(data)
    except BagError as error:
        raise BagError(f'{path}: {error}') from None
    if end == 0:
        return [], 0, len(data), {}
    schemas: dict[int, str] = {}
    channels: dict[int, tuple[str, str]] = {}
    offered: dict[str, list[Qos]] = {}
    messages = []
    reader = StreamReader(io.BytesIO(data[:end]), skip_magic=False, validate_crcs=True)
    try:
        for record in reader.records:
            if isinstance(record, Schema):
                schemas[record.id] = record.name
            elif isinstance(record, Channel):
                channels[record.id] = (record.topic, schemas.get(record.schema_id, ''))
                offered[record.topic] = _channel_qos(record.metadata)
            elif isinstance(record, Message) and record.channel_id in channels:
                topic, msgtype = channels[record.channel_id]
                messages.append((topic, msgtype, record.log_time, bytes(record.data)))
            elif isinstance(record, Footer):
                break
    except EndOfFile:
        pass  # the end of the intact records: no footer, as expected of a killed recording
    except (McapError, ValueError, struct.error) as error:
        raise BagError(f'{path}: an intact-looking record does not parse ({type(error).__name__}: '
                       f'{error}); the file is damaged before its tail') from None
    return messages, chunks, len(data) - end, offered


def _channel_qos(metadata: dict[str, str]) -> list[Qos]:
    """The offered QoS a rosbag2 MCAP channel stores (its ``offered_qos_profiles`` YAML)."""
    try:
        return parse_qos(metadata.get('offered_qos_profiles', ''))
    except Exception:  # a foreign or damaged entry: recover the messages, without the QoS
        return []


def recover_bag(source: Path | str, output: Path | str, typestore: Typestore | None = None) -> RecoveryResult:
    """Write a complete bag at ``output`` holding every intact message of the recording at
    ``source`` (a bag directory or its ``.mcap``). ``BagError`` when there is nothing to save."""
    source, output = Path(source), Path(output)
    typestore = typestore or srl_typestore()
    if output.exists():
        raise BagError(f'{output} exists: choose another output or remove it')
    messages, chunks, dropped, offered = read_intact_recording(mcap_file(source))
    if not messages:
        raise BagError(f'{source}: no intact message (the recording was killed before its first chunk '
                       'reached the disk): nothing to recover')
    unknown = sorted({msgtype for _, msgtype, _, _ in messages if msgtype not in typestore.fielddefs})
    if unknown:
        raise BagError(f'{source}: unknown message type {", ".join(unknown)}: only ROS 2 Jazzy common '
                       'interfaces and srl_interfaces are known')
    result = RecoveryResult(output, chunks=chunks, dropped_bytes=dropped)

    def build(path: Path) -> None:
        connections: dict[str, Any] = {}
        with open_bag_writer(path) as writer:
            for topic, msgtype, time_ns, data in messages:
                if topic not in connections:  # with the QoS its publishers offered when recorded
                    connections[topic] = writer.add_connection(topic, msgtype, typestore=typestore,
                                                               offered_qos_profiles=offered.get(topic, []))
                writer.write(connections[topic], time_ns, data)
                result.counts[topic] = result.counts.get(topic, 0) + 1

    write_directory_atomically(output, build)
    with SessionBag(output, typestore=typestore):
        pass  # the recovered bag opens with the project's reader (metadata and index)
    return result
