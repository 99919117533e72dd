"""Crash-safe recording (``RecordingWriter``) and recovery (``recover_bag``), no ROS graph.

A crash is simulated by copying the bag's file while the writer is still open: the copy is
what a SIGKILL or a power cut leaves (everything flushed, no summary, no metadata.yaml). The
copies are checked with mcap's own stream reader (an independent MCAP implementation) and
the recovered bags with mcap_ros2's decoder and the project's reader.
"""

import io
import shutil
import struct

import pytest
from mcap.reader import make_reader
from mcap.records import Chunk
from mcap.stream_reader import StreamReader, breakup_chunk
from mcap_ros2.decoder import DecoderFactory

from srl_common.bag_types import srl_typestore
from srl_common.bags import BagError, SessionBag
from srl_common.recording import RecordingWriter, intact_prefix, read_intact, recover_bag

STORE = srl_typestore()
INT64 = 'std_msgs/msg/Int64'
STRING = 'std_msgs/msg/String'


class FakeClock:
    def __init__(self) -> None:
        self.now = 0.0

    def __call__(self) -> float:
        return self.now


def cdr_int(value: int) -> bytes:
    return bytes(STORE.serialize_cdr(STORE.types[INT64](data=value), INT64))


def cdr_text(text: str) -> bytes:
    return bytes(STORE.serialize_cdr(STORE.types[STRING](data=text), STRING))


def crash_copy(writer: RecordingWriter, target) -> object:
    """What a crash leaves now: the bag directory as it is on disk."""
    shutil.copytree(writer.path, target)
    return target


def independent_chunks(path) -> list[list[int]]:
    """Per whole chunk of an MCAP file, its messages' log times, read by mcap's StreamReader
    (records read one by one; a cut-off chunk fails and ends the list)."""
    chunks = []
    reader = StreamReader(io.BytesIO(path.read_bytes()), emit_chunks=True)
    try:
        for record in reader.records:
            if isinstance(record, Chunk):
                if len(record.data) != record.uncompressed_size:
                    break  # cut off: the stream reader returns the short data as it found it
                chunks.append([r.log_time for r in breakup_chunk(record) if hasattr(r, 'log_time')])
    except Exception:  # any failure is the end of the readable part
        pass
    return chunks


def test_the_open_chunk_reaches_the_disk_after_the_flush_interval_and_not_before(tmp_path):
    clock = FakeClock()
    writer = RecordingWriter(tmp_path / 'bag', flush_interval_s=0.5, clock=clock)
    counter = writer.add_connection('/counter', INT64, STORE)
    for k in range(10):
        clock.now = 0.05 * k  # 0 .. 0.45 s: younger than the interval
        writer.write(counter, 1_000 + k, cdr_int(k))
    before = crash_copy(writer, tmp_path / 'crash0')
    assert read_intact(before / 'bag.mcap')[0] == []  # rosbags alone: all in memory
    clock.now = 0.5
    writer.poll()
    after = crash_copy(writer, tmp_path / 'crash1')
    messages, chunks, dropped = read_intact(after / 'bag.mcap')
    assert [m[2] for m in messages] == [1_000 + k for k in range(10)] and chunks == 1 and dropped == 0
    assert independent_chunks(after / 'bag.mcap') == [[1_000 + k for k in range(10)]]
    writer.close()
    with SessionBag(tmp_path / 'bag') as bag:  # closing still gives the normal, indexed bag
        assert [t for _, t, _ in bag.raw_messages()] == [1_000 + k for k in range(10)]


def test_a_full_chunk_is_written_through_at_once(tmp_path):
    clock = FakeClock()  # never advances: only the size closes chunks
    writer = RecordingWriter(tmp_path / 'bag', flush_interval_s=60.0, chunk_size=4096, clock=clock)
    text = writer.add_connection('/text', STRING, STORE)
    payload = 'x' * 1000
    for k in range(40):
        writer.write(text, k, cdr_text(f'{k:04d}{payload}'))
    crash = crash_copy(writer, tmp_path / 'crash')
    messages, chunks, _ = read_intact(crash / 'bag.mcap')
    on_disk = independent_chunks(crash / 'bag.mcap')
    # About 4 messages of ~1 kB per 4 kB chunk; the open chunk (the rest) is all a crash loses.
    assert chunks == len(on_disk) == writer.flushes >= 8
    assert [m[2] for m in messages] == [t for chunk in on_disk for t in chunk] == list(range(len(messages)))
    assert 40 - len(messages) <= 4
    writer.close()


def test_a_file_cut_inside_a_chunk_keeps_the_whole_chunks_only(tmp_path):
    clock = FakeClock()
    writer = RecordingWriter(tmp_path / 'bag', flush_interval_s=0.1, clock=clock)
    counter = writer.add_connection('/counter', INT64, STORE)
    for k in range(30):
        clock.now = 0.01 * k
        writer.write(counter, k, cdr_int(k))  # a chunk every 0.1 s: messages 0-10, 11-20, 21-29
    writer.flush()
    crash = crash_copy(writer, tmp_path / 'crash')
    writer.close()
    path = crash / 'bag.mcap'
    whole = independent_chunks(path)
    assert len(whole) == 3
    data = path.read_bytes()
    end, chunks = intact_prefix(data)
    assert (end, chunks) == (len(data), 3)
    starts, offset = [], 8  # top-level records after the magic: opcode (1 B), length (8 B), content
    while offset < len(data):
        opcode, length = struct.unpack_from('<BQ', data, offset)
        starts.append((opcode, offset, length))
        offset += 9 + length
    _, last_start, last_length = [r for r in starts if r[0] == 0x06][-1]
    path.write_bytes(data[: last_start + last_length // 2])  # half of the last chunk on disk
    messages, chunks, dropped = read_intact(path)
    # The last chunk is dropped whole, never cut into part messages.
    assert [m[2] for m in messages] == whole[0] + whole[1] and chunks == 2 and dropped > 0


def test_recovery_writes_a_complete_bag_that_independent_readers_decode(tmp_path):
    clock = FakeClock()
    writer = RecordingWriter(tmp_path / 'bag', flush_interval_s=0.2, clock=clock)
    counter = writer.add_connection('/counter', INT64, STORE)
    text = writer.add_connection('/text', STRING, STORE)
    for k in range(50):
        clock.now = 0.01 * k
        writer.write(counter, 10 * k, cdr_int(k))
        writer.write(text, 10 * k + 5, cdr_text(f'message {k}'))
    crash = crash_copy(writer, tmp_path / 'killed')
    writer.abort()
    assert not (crash / 'metadata.yaml').exists()
    with pytest.raises(BagError):
        SessionBag(crash)  # what the issue found: no project tool opens it
    flushed = [t for chunk in independent_chunks(crash / 'bag.mcap') for t in chunk]
    result = recover_bag(crash, tmp_path / 'recovered')
    assert (tmp_path / 'recovered' / 'metadata.yaml').is_file()
    assert result.messages == len(flushed) >= 80  # 0.49 s of 0.2 s chunks: 2 flushed, 1 in memory
    with SessionBag(tmp_path / 'recovered') as bag:
        assert sorted(t for _, t, _ in bag.raw_messages()) == sorted(flushed)
        assert {t.name: t.count for t in bag.topics} == result.counts
    with open(tmp_path / 'recovered' / 'recovered.mcap', 'rb') as stream:
        reader = make_reader(stream, decoder_factories=[DecoderFactory()])
        decoded = [(channel.topic, msg.data) for _, channel, _, msg in reader.iter_decoded_messages()]
    counters = [value for topic, value in decoded if topic == '/counter']
    texts = [value for topic, value in decoded if topic == '/text']
    assert counters == list(range(len(counters)))
    assert texts == [f'message {k}' for k in range(len(texts))] and len(counters) - len(texts) in (0, 1)
    assert not [p for p in tmp_path.iterdir() if p.name.startswith('.')]  # no staging left behind


def test_recovery_refuses_what_it_cannot_recover(tmp_path):
    with pytest.raises(BagError, match='no such bag'):
        recover_bag(tmp_path / 'none', tmp_path / 'out')
    clock = FakeClock()
    writer = RecordingWriter(tmp_path / 'bag', clock=clock)
    counter = writer.add_connection('/counter', INT64, STORE)
    writer.write(counter, 1, cdr_int(1))
    crash = crash_copy(writer, tmp_path / 'early')
    writer.abort()
    with pytest.raises(BagError, match='nothing to recover'):
        recover_bag(crash, tmp_path / 'out')
    (tmp_path / 'text').mkdir()
    (tmp_path / 'text' / 'text.mcap').write_text('not mcap')
    with pytest.raises(BagError, match='not an MCAP file'):
        recover_bag(tmp_path / 'text', tmp_path / 'out')
    (tmp_path / 'out').mkdir()
    with pytest.raises(BagError, match='exists'):
        recover_bag(crash, tmp_path / 'out')
    assert not (tmp_path / 'out' / 'metadata.yaml').exists()


@pytest.mark.parametrize(('interval', 'size'), [(0.0, 1024), (float('nan'), 1024), (0.5, 0), (0.5, 2**21)])
def test_bounds_outside_what_the_writer_can_honour_are_refused(tmp_path, interval, size):
    with pytest.raises(BagError):
        RecordingWriter(tmp_path / 'bag', flush_interval_s=interval, chunk_size=size)
    assert not (tmp_path / 'bag').exists()
