"""A recorder killed with SIGKILL, then ``srl recover``: every flushed chunk comes back.

The recorder is a real ``python -m srl_bringup record`` process fed over DDS. Which messages
reached the disk is read from the killed file by mcap's own stream reader (an independent
MCAP implementation), chunk by whole chunk; the recovered bag must hold exactly those, in
order, and no project tool could open the killed one.
"""

import io
import signal
import subprocess
import sys
import time

import pytest
from mcap.records import Chunk
from mcap.stream_reader import StreamReader, breakup_chunk
from rclpy.duration import Duration
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from std_msgs.msg import Int64

from srl_bringup.__main__ import main as umbrella_main
from srl_common.bag_types import srl_typestore
from srl_common.bags import BagError, SessionBag, write_bag
from srl_common.recording import read_intact

INT64 = 'std_msgs/msg/Int64'
BATCH = 300


def whole_chunk_messages(path) -> int:
    """Messages in the whole chunks of an MCAP file, by mcap's StreamReader."""
    count = 0
    try:
        for record in StreamReader(io.BytesIO(path.read_bytes()), emit_chunks=True).records:
            if isinstance(record, Chunk):
                if len(record.data) != record.uncompressed_size:
                    break  # the chunk the kill cut short
                count += sum(type(r).__name__ == 'Message' for r in breakup_chunk(record))
    except Exception:  # the end of what the killed recorder wrote
        pass
    return count


def on_disk(path) -> int:
    return len(read_intact(path)[0]) if path.is_file() else 0


@pytest.mark.graph
def test_a_recorder_killed_with_sigkill_is_recovered_but_for_its_last_chunk(ros_node, tmp_path, capsys):
    killed = tmp_path / 'killed'
    recorder = subprocess.Popen(
        [sys.executable, '-m', 'srl_bringup', 'record', str(killed), '/counter', '--types',
         f'/counter:={INT64}', '--reliable', '--flush-interval', '0.2'],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        publisher = ros_node.node.create_publisher(Int64, '/counter', QoSProfile(
            depth=2 * BATCH, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.VOLATILE))
        assert ros_node.wait_for_subscriber('/counter', timeout=60)
        # Matched by this publisher (not only seen in the graph): nothing volatile is sent before.
        assert ros_node.spin_until(lambda: publisher.get_subscription_count() > 0, timeout=60)
        for k in range(BATCH):
            publisher.publish(Int64(data=k))
        assert publisher.wait_for_all_acked(Duration(seconds=60.0))
        # The first batch reaches the disk while the recorder runs on, with no new message to
        # push it out: the periodic flush (a failure, not a latency, if it never comes).
        mcap = killed / 'killed.mcap'
        deadline = time.monotonic() + 60.0
        while on_disk(mcap) < BATCH and time.monotonic() < deadline:
            time.sleep(0.05)
        assert on_disk(mcap) == BATCH
        for k in range(BATCH, 2 * BATCH):
            publisher.publish(Int64(data=k))
        assert publisher.wait_for_all_acked(Duration(seconds=60.0))
    finally:
        recorder.send_signal(signal.SIGKILL)
        recorder.communicate(timeout=60)
    assert recorder.returncode == -signal.SIGKILL
    assert not (killed / 'metadata.yaml').exists()
    with pytest.raises(BagError):
        SessionBag(killed)
    flushed = whole_chunk_messages(killed / 'killed.mcap')
    assert BATCH <= flushed <= 2 * BATCH

    recovered = tmp_path / 'recovered'
    assert umbrella_main(['recover', str(killed), str(recovered)]) == 0
    out = capsys.readouterr().out
    assert out.startswith(f'recover: {flushed} messages from ') and str(recovered) in out
    store = srl_typestore()
    with SessionBag(recovered, typestore=store) as bag:
        values = [msg.data for _, _, msg in bag.messages()]
    assert values == list(range(flushed))  # every whole chunk, in order; only the last one lost


def test_recover_leaves_a_complete_bag_alone_and_refuses_what_is_no_recording(tmp_path, capsys):
    store = srl_typestore()
    complete = tmp_path / 'complete'
    write_bag(complete, [('/counter', INT64, 5, store.types[INT64](data=1))], store)
    assert umbrella_main(['recover', str(complete)]) == 0
    assert 'is complete (1 messages' in capsys.readouterr().out
    assert not (tmp_path / 'complete_recovered').exists()
    (tmp_path / 'notes').mkdir()
    assert umbrella_main(['recover', str(tmp_path / 'notes')]) == 1
    err = capsys.readouterr().err.strip()
    assert err == f'recover: {tmp_path / "notes"}: expected one .mcap file in the bag directory, found none'
