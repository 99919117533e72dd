"""Crash-safe recording and the offline command check: what they cost.

* ``RecordingWriter`` (a chunk written through to the disk, fsync included, every 0.5 s of
  recording) against rosbags' plain MCAP writer, on the heaviest stream of the graph: HD-EMG
  blocks of 192 channels x 32 samples at 64 Hz (2048 Hz), with 3 x 1 kHz joint states beside
  them; time per second of recording (median of repeats) and the ratio.
* ``srl_common.offline.check_command`` on a 2-DoF ``SrlCommand``: time per command, against a
  100 Hz command stream offline at 200x real time (50 us per command).
* ``recover_bag`` of the killed recording: seconds per MB.
"""

from __future__ import annotations

import shutil
import tempfile
from pathlib import Path

import numpy as np
from stats import summary, time_calls

from srl_common.bag_types import open_bag_writer, srl_typestore
from srl_common.bags import MessageFactory
from srl_common.commands import CommandOutput
from srl_common.conversions import MODE_VELOCITY
from srl_common.offline import check_command
from srl_common.recording import RecordingWriter, recover_bag

SECONDS = 3
REPEATS = 3


class Clock:
    now = 0.0

    def __call__(self) -> float:
        return self.now


def stream(store):
    """One second of (topic, msgtype, ns, CDR): 64 EMG blocks and 3 x 1000 joint states."""
    make = MessageFactory(store)
    block = store.types['srl_interfaces/msg/SampleBlock'](
        header=make.header(0), sample_rate=2048.0, channel_count=192, sample_count=32, sequence=0,
        channel_names=[], data=np.random.default_rng(0).normal(size=192 * 32))
    joints = store.types['sensor_msgs/msg/JointState'](
        header=make.header(0), name=[f'j{i}' for i in range(7)], position=np.zeros(7), velocity=np.zeros(7),
        effort=np.zeros(7))
    block_cdr = bytes(store.serialize_cdr(block, block.__msgtype__))
    joint_cdr = bytes(store.serialize_cdr(joints, joints.__msgtype__))
    out = [('/emg/raw', block.__msgtype__, k * 15_625_000, block_cdr) for k in range(64)]
    out += [(f'/robot{r}/joint_states', joints.__msgtype__, k * 1_000_000 + r, joint_cdr)
            for k in range(1000) for r in range(3)]
    return sorted(out, key=lambda m: m[2])


def record(path: Path, messages, crash_safe: bool, store) -> None:
    clock = Clock()
    writer = RecordingWriter(path, clock=clock) if crash_safe else open_bag_writer(path)
    if not crash_safe:
        writer.open()
    connections = {}
    for second in range(SECONDS):
        for topic, msgtype, ns, data in messages:
            if topic not in connections:
                connections[topic] = (writer.add_connection(topic, msgtype, store) if crash_safe else
                                      writer.add_connection(topic, msgtype, typestore=store))
            clock.now = second + ns * 1e-9
            writer.write(connections[topic], second * 1_000_000_000 + ns, data)
    writer.close()


def main() -> None:
    store = srl_typestore()
    messages = stream(store)
    mb_per_s = sum(len(m[3]) for m in messages) / 1e6
    root = Path(tempfile.mkdtemp(prefix='srl_recording_bench.'))
    try:
        figures = {}
        for crash_safe in (False, True):
            runs = []
            for k in range(REPEATS):
                path = root / f'bag_{crash_safe}_{k}'
                runs.append(time_calls(lambda p=path, c=crash_safe: record(p, messages, c, store), 1, 0)[0])
            figures[crash_safe] = np.array(runs) / SECONDS
            print(summary(f'{"RecordingWriter" if crash_safe else "rosbags Writer"}: 1 s of '
                          f'{len(messages)} msgs ({mb_per_s:.1f} MB)', figures[crash_safe], 1.0))
        print(f'   crash-safe / plain: {np.median(figures[True]) / np.median(figures[False]):.2f}')

        make = MessageFactory(store)
        command = make.command(CommandOutput.make(0, 'emg', ['dof1', 'dof2'], [MODE_VELOCITY] * 2,
                                                  [0.3, -0.2], True))

        class Core:
            name = 'emg'

        print(summary('check_command (2-DoF SrlCommand)',
                      time_calls(lambda: check_command(Core, '/srl/command', 0, command), 2000), 50e-6))

        killed = root / 'killed'
        shutil.copytree(root / 'bag_True_0', killed)
        (killed / 'metadata.yaml').unlink()
        mcap = next(killed.glob('*.mcap'))
        size_mb = mcap.stat().st_size / 1e6
        seconds = time_calls(lambda: (shutil.rmtree(root / 'out', ignore_errors=True),
                                      recover_bag(killed, root / 'out', store)), 2, 0)
        print(f'recover_bag: {size_mb:.1f} MB in median {np.median(seconds):.2f} s '
              f'({np.median(seconds) / size_mb * 1e3:.1f} ms/MB)')
    finally:
        shutil.rmtree(root, ignore_errors=True)


if __name__ == '__main__':
    main()
