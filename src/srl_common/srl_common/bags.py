"""Reading and writing session bags with clear errors (no rclpy import at module load).

Every tool opens bags here, so a corrupt, truncated or foreign bag, or a bag without a
requested topic, ends in one ``BagError`` that says what is wrong and what to do, never a
traceback from deep inside the reader. MCAP and sqlite3 bags are read (rosbags), with the
srl_interfaces typestore. A bag's connections keep the QoS profiles its publishers offered
(``offered_qos``), and ``write_bag`` stores them as rosbag2 does.
"""

from __future__ import annotations

import contextlib
import heapq
import struct
import tempfile
from collections.abc import Callable, Iterable, Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from rosbags.interfaces import Qos
from rosbags.rosbag2 import Reader, Writer
from rosbags.rosbag2.enums import CompressionMode
from rosbags.rosbag2.storage_mcap import McapWriter
from rosbags.typesys.store import Typestore

from srl_common.atomic_files import write_directory_atomically
from srl_common.bag_types import open_bag_writer, srl_typestore
from srl_common.commands import CommandOutput, fill_command_message
from srl_common.fast_encode import SRL_COMMAND, CommandSerializer


class BagError(RuntimeError):
    """A bag that cannot be used; the message names the bag, the problem and the fix."""


@dataclass(frozen=True)
class BagTopic:
    name: str
    msgtype: str
    count: int


class SessionBag:
    """An open rosbag2 bag: its topics, and its messages in log-time order.

    Use as a context manager. ``topics`` selects topics (all when empty); a selected topic
    that is absent raises ``BagError``, and so does a message type the typestore does not know.
    """

    def __init__(
        self, path: Path | str, topics: Sequence[str] = (), typestore: Typestore | None = None
    ) -> None:
        self.path = Path(path)
        self.typestore = typestore or srl_typestore()
        if not self.path.exists():
            raise BagError(f'{self.path}: no such bag (give the bag directory or its .mcap/.db3 file)')
        try:
            self._reader = Reader(self.path)
            self._reader.open()
        except Exception as error:  # rosbags raises many kinds for damaged files
            raise BagError(
                f'{self.path}: not a readable rosbag2 bag ({_describe(error)}); '
                'it may be corrupt or truncated: record it again'
            ) from None
        by_topic = {c.topic: c for c in self._reader.connections}
        missing = [t for t in topics if t not in by_topic]
        if missing:
            self.close()
            raise BagError(
                f'{self.path}: no topic {", ".join(missing)} in this bag; it has '
                f'{", ".join(sorted(by_topic)) or "no topics"}'
            )
        self.connections = [by_topic[t] for t in topics] if topics else list(self._reader.connections)
        unknown = sorted({c.msgtype for c in self.connections if c.msgtype not in self.typestore.fielddefs})
        if unknown:
            self.close()
            raise BagError(
                f'{self.path}: unknown message type {", ".join(unknown)} (a foreign bag?); '
                'only ROS 2 Jazzy common interfaces and srl_interfaces are known'
            )

    def __enter__(self) -> SessionBag:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def close(self) -> None:
        # Closing a damaged bag must not hide the first error.
        with contextlib.suppress(Exception):
            self._reader.close()

    @property
    def topics(self) -> list[BagTopic]:
        counts: dict[str, int] = {}
        for c in self.connections:
            counts[c.topic] = counts.get(c.topic, 0) + c.msgcount
        return [BagTopic(c.topic, c.msgtype, counts[c.topic]) for c in self.connections]

    @property
    def offered_qos(self) -> dict[str, list[Qos]]:
        """topic -> the QoS profiles its recorded publishers offered (``[]``: none recorded)."""
        offered: dict[str, list[Qos]] = {}
        for c in self.connections:
            offered.setdefault(c.topic, []).extend(getattr(c.ext, 'offered_qos_profiles', None) or [])
        return offered

    @property
    def start_ns(self) -> int:
        return self._reader.start_time

    @property
    def end_ns(self) -> int:
        return self._reader.end_time

    def raw_messages(self) -> Iterator[tuple[Any, int, bytes]]:
        """``(connection, log time ns, CDR bytes)`` in log-time order."""
        try:
            yield from self._reader.messages(connections=self.connections)
        except BagError:
            raise
        except Exception as error:
            raise BagError(
                f'{self.path}: reading failed part-way ({_describe(error)}); the bag is '
                'corrupt or truncated: record it again'
            ) from None

    def select(self, topics: Sequence[str]) -> SessionBag:
        """Narrow the open bag to ``topics`` (those it has), e.g. after looking at ``topics``."""
        wanted = set(topics)
        self.connections = [c for c in self.connections if c.topic in wanted]
        return self

    def decode(self, connection: Any, data: bytes) -> Any:
        """The message of one raw record; ``BagError`` when it does not decode."""
        try:
            return self.typestore.deserialize_cdr(data, connection.msgtype)
        except Exception as error:
            raise BagError(
                f'{self.path}: a {connection.msgtype} message on {connection.topic} '
                f'does not decode ({_describe(error)}); the bag is corrupt'
            ) from None

    def messages(self) -> Iterator[tuple[str, int, Any]]:
        """``(topic, log time ns, message)`` in log-time order, deserialised."""
        for connection, time_ns, data in self.raw_messages():
            yield connection.topic, time_ns, self.decode(connection, data)

    def messages_and_records(self, decoded: set[str] | frozenset[str]
                             ) -> Iterator[tuple[str, int, Any, tuple[str, bytes]]]:
        """``(topic, log time ns, message, (msgtype, CDR bytes))`` in log-time order: only the
        ``decoded`` topics are deserialised (the others' message is None), and every record
        keeps its bytes, so a copy of it is written without serialising it again."""
        for connection, time_ns, data in self.raw_messages():
            topic = connection.topic
            msg = self.decode(connection, data) if topic in decoded else None
            yield topic, time_ns, msg, (connection.msgtype, data)


class MergedBags:
    """Several open ``SessionBag`` s read as one: topics of all, messages merged in log-time
    order. The bags share one time base (the generators start every session at the same
    epoch), so one ``/clock`` serves them all. A topic in two bags must have one type."""

    def __init__(self, bags: Sequence[SessionBag]) -> None:
        if not bags:
            raise BagError('no bag given')
        self.bags = list(bags)
        types: dict[str, tuple[str, Path]] = {}
        for bag in self.bags:
            for topic in bag.topics:
                seen = types.setdefault(topic.name, (topic.msgtype, bag.path))
                if seen[0] != topic.msgtype:
                    raise BagError(
                        f'{topic.name} is {seen[0]} in {seen[1]} but {topic.msgtype} in {bag.path}: '
                        'play the bags separately or leave the topic out with --topics'
                    )

    @property
    def path(self) -> str:
        return ' + '.join(str(bag.path) for bag in self.bags)

    @property
    def topics(self) -> list[BagTopic]:
        merged: dict[str, BagTopic] = {}
        for bag in self.bags:
            for t in bag.topics:
                before = merged.get(t.name)
                merged[t.name] = BagTopic(t.name, t.msgtype, t.count + (before.count if before else 0))
        return list(merged.values())

    @property
    def offered_qos(self) -> dict[str, list[Qos]]:
        offered: dict[str, list[Qos]] = {}
        for bag in self.bags:
            for topic, profiles in bag.offered_qos.items():
                offered.setdefault(topic, []).extend(profiles)
        return offered

    @property
    def start_ns(self) -> int:
        return min(bag.start_ns for bag in self.bags)

    @property
    def end_ns(self) -> int:
        return max(bag.end_ns for bag in self.bags)

    def raw_messages(self) -> Iterator[tuple[Any, int, bytes]]:
        """``(connection, log time ns, CDR bytes)`` of every bag, in log-time order."""
        return heapq.merge(*(bag.raw_messages() for bag in self.bags), key=lambda item: item[1])


def _describe(error: BaseException) -> str:
    text = str(error).strip().splitlines()
    return f'{type(error).__name__}: {text[0]}' if text else type(error).__name__


#: The files a rosbag2 bag directory holds (anything else is the user's: never deleted).
BAG_FILE_SUFFIXES = ('.mcap', '.db3', '.db3-shm', '.db3-wal', '.zstd')


def is_bag_directory(path: Path) -> bool:
    """Whether ``path`` is a directory holding only a bag's files (or nothing)."""
    return path.is_dir() and all(
        entry.is_file() and (entry.name == 'metadata.yaml' or entry.name.endswith(BAG_FILE_SUFFIXES))
        for entry in path.iterdir())


def check_output_path(path: Path | str, overwrite: bool = False) -> Path:
    """Refuse, before any work is done, an output bag path that cannot be written: an existing
    bag (unless ``overwrite``), an existing file or non-bag directory (never replaced), a path
    under a file, a directory where no entry can be created. Raises ``BagError``."""
    path = Path(path)
    if path.exists() or path.is_symlink():
        if not is_bag_directory(path):
            kind = 'a directory that is not a bag' if path.is_dir() else 'a file'
            raise BagError(f'{path} exists and is {kind}: refusing to replace it; choose a new output path')
        if not overwrite:
            raise BagError(f'{path} exists: choose another output or remove it '
                           '(or replace it with --overwrite)')
    parent = path.parent
    while not parent.exists() and parent != parent.parent:
        parent = parent.parent
    if not parent.is_dir():
        raise BagError(f'{path}: {parent} is a file, not a directory: choose an output path in a directory')
    try:
        Path(tempfile.mkdtemp(dir=parent, prefix='.srl-write-probe.')).rmdir()
    except OSError as error:
        raise BagError(f'{path}: cannot write in {parent} ({error.strerror}): choose a writable output '
                       'directory') from None
    return path


#: ``topic -> offered QoS profiles`` for a new bag's connections (``[]``: none known).
OfferedQos = Callable[[str], Sequence[Qos]]


def write_bag(
    path: Path | str,
    messages: Iterable[tuple[str, str, int, Any]],
    typestore: Typestore | None = None,
    overwrite: bool = False,
    offered_qos: OfferedQos | None = None,
) -> dict[str, int]:
    """Write ``(topic, msgtype, log time ns, message or CDR bytes)`` into a new MCAP bag.

    Each topic's connection stores ``offered_qos(topic)`` as its publishers' offered QoS
    profiles, as ``ros2 bag record`` stores what it discovered; by default the QoS the topic
    has live in this graph (``srl_common.qos.live_offered_qos``, imported here on first use:
    it needs rclpy's QoS types). Returns the message count per topic. The path is checked first
    (``check_output_path``); an existing bag is replaced only with ``overwrite``. The bag is
    built beside its path and renamed into place, so a failed or killed write leaves no half
    bag (``srl_common.atomic_files.write_directory_atomically``).
    """
    path = check_output_path(path, overwrite)
    typestore = typestore or srl_typestore()
    if offered_qos is None:
        from srl_common.qos import live_offered_qos as offered_qos
    counts: dict[str, int] = {}

    def build(directory: Path) -> None:
        connections: dict[str, Any] = {}
        with open_bag_writer(directory) as writer:
            write = McapMessageWriter.for_writer(writer)
            serialize_command = CommandSerializer()
            for topic, msgtype, time_ns, msg in messages:
                connection = connections.get(topic)
                if connection is None:
                    connection = writer.add_connection(topic, msgtype, typestore=typestore,
                                                       offered_qos_profiles=list(offered_qos(topic)))
                    connections[topic] = connection
                if isinstance(msg, (bytes, bytearray, memoryview)):
                    data = msg
                else:
                    # Commands (one per input message offline) by the byte-equal fast path.
                    data = serialize_command(msg) if msgtype == SRL_COMMAND else None
                    if data is None:
                        data = typestore.serialize_cdr(msg, msgtype)
                write(connection, time_ns, bytes(data))
                counts[topic] = counts.get(topic, 0) + 1

    try:
        write_directory_atomically(path, build, replace=overwrite)
    except OSError as error:
        raise BagError(f'{path}: writing the bag failed ({_describe(error)}): '
                       'check the disk and the path') from None
    return counts


#: An MCAP message record's head: opcode 0x05, record length, channel id, sequence, log and
#: publish time (little-endian, as rosbags' ``McapWriter.write`` writes them one by one).
_MESSAGE_RECORD = struct.Struct('<BQHIQQ')
_MESSAGE_FIELDS = 2 + 4 + 8 + 8


class McapMessageWriter:
    """``Writer.write`` for rosbags' uncompressed MCAP writer (rosbags 0.11.9), with its
    bookkeeping and the record written in one piece: the same bytes and state
    (``test_fast_encode``: bags written both ways are byte-equal).

    ``for_writer`` gives this for an uncompressed MCAP writer and rosbags' own ``write`` for
    anything else. Connections must be the writer's own (``add_connection``)."""

    def __init__(self, writer: Writer) -> None:
        self.writer, self.storage = writer, writer.storage

    @classmethod
    def for_writer(cls, writer: Writer) -> Callable[[Any, int, bytes], None]:
        if writer.compression_mode == CompressionMode.NONE and type(writer.storage) is McapWriter:
            return cls(writer)
        return writer.write

    def __call__(self, connection: Any, timestamp: int, data: bytes) -> None:
        writer, storage = self.writer, self.storage
        # McapWriter.write
        storage.message_start_time = min(timestamp, storage.message_start_time)
        storage.message_end_time = max(timestamp, storage.message_end_time)
        storage.channel_stats[connection.id] += 1
        chunk = storage.chunk
        chunk.message_start_time = min(timestamp, chunk.message_start_time)
        chunk.message_end_time = max(timestamp, chunk.message_end_time)
        bio = chunk.bio
        chunk.msgs[connection.id].append((timestamp, bio.tell()))
        bio.write(_MESSAGE_RECORD.pack(0x05, _MESSAGE_FIELDS + len(data), connection.id, 0, timestamp,
                                       timestamp))
        bio.write(data)
        if bio.tell() > 2**20:
            storage.close_chunk()
        # Writer.write's bookkeeping after the storage's write
        writer.counts[connection.id] += 1
        writer.min_timestamp = min(timestamp, writer.min_timestamp)
        writer.max_timestamp = max(timestamp, writer.max_timestamp)


class MessageFactory:
    """Builds rosbags messages of the typestore (headers stamped in ns)."""

    def __init__(self, typestore: Typestore) -> None:
        self.types = t = typestore.types
        # The classes ``command`` builds (looked up once; None in a store without srl_interfaces).
        self._command, self._header = t.get('srl_interfaces/msg/SrlCommand'), t['std_msgs/msg/Header']
        self._time, self._point = t['builtin_interfaces/msg/Time'], t['geometry_msgs/msg/Point']

    def time(self, time_ns: int) -> Any:
        sec, nanosec = divmod(int(time_ns), 1_000_000_000)
        return self.types['builtin_interfaces/msg/Time'](sec=sec, nanosec=nanosec)

    def header(self, time_ns: int, frame_id: str = '') -> Any:
        return self.types['std_msgs/msg/Header'](stamp=self.time(time_ns), frame_id=frame_id)

    def command(self, command: CommandOutput) -> Any:
        """A rosbags ``SrlCommand`` holding ``command`` (what the live node publishes for it):
        the fields ``fill_command_message(..., numpy_sequences=True)`` writes, built at once
        (one construction per message: an offline run builds one per input)."""
        sec, nanosec = divmod(int(command.stamp_ns), 1_000_000_000)
        target = command.target
        point = self._point
        return self._command(
            header=self._header(stamp=self._time(sec=sec, nanosec=nanosec), frame_id=command.frame_id),
            source=command.source, dof_names=list(command.dof_names),
            dof_modes=np.array(command.dof_modes, dtype=np.uint8),
            values=np.array(command.values, dtype=np.float64), valid=command.valid,
            confidence=np.float32(command.confidence), has_target=target is not None,
            target_id=command.target_id,
            target=point(x=0.0, y=0.0, z=0.0) if target is None else point(
                x=float(target[0]), y=float(target[1]), z=float(target[2])))

    def command_by_filling(self, command: CommandOutput) -> Any:
        """``command`` the long way: an empty message filled by ``fill_command_message``, as the
        live node fills its message (``test_fast_encode`` holds ``command`` to it)."""
        t = self.types
        msg = t['srl_interfaces/msg/SrlCommand'](
            header=self.header(0), source='', dof_names=[], dof_modes=np.empty(0, np.uint8),
            values=np.empty(0), valid=False, confidence=np.float32(0.0), has_target=False, target_id='',
            target=t['geometry_msgs/msg/Point'](x=0.0, y=0.0, z=0.0))
        return fill_command_message(msg, command, numpy_sequences=True)
