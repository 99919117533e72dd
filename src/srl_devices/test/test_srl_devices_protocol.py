"""Frame protocol: encode/decode round trips, CRC failures, partial frames and garbage between
frames (hypothesis), and each message type's payload round trip."""

import struct

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from srl_devices.messages import (
    MAX_EVENTS,
    MAX_PAIRS,
    FingerCommand,
    FingerState,
    HapticCommand,
    HapticState,
    Pulse,
    ViproCommand,
    ViproState,
    XraCommand,
    XraState,
    decode_message,
)
from srl_devices.protocol import (
    MAX_PAYLOAD,
    START,
    Frame,
    FrameDecoder,
    FrameError,
    crc16,
    encode_frame,
)

frames = st.builds(Frame, st.integers(0, 255), st.binary(max_size=MAX_PAYLOAD))
f32 = st.floats(width=32, allow_nan=False)
u8, u16 = st.integers(0, 255), st.integers(0, 65535)
pulses = st.builds(Pulse, st.integers(0, 1), u8, u16, u16)
messages = st.one_of(
    st.builds(FingerCommand, u8, f32), st.builds(FingerState, u8, f32, f32, f32),
    st.builds(XraCommand, u8, f32, f32), st.builds(XraState, u8, f32, f32),
    st.builds(ViproCommand, u8, u16, st.integers(0, MAX_PAIRS).flatmap(
        lambda n: st.tuples(*[u16] * (2 * n)))),
    st.builds(ViproState, u8, st.integers(0, MAX_PAIRS).flatmap(lambda n: st.tuples(*[u16] * (2 * n)))),
    st.builds(HapticCommand, u8, f32, u8, u8, st.lists(pulses, max_size=MAX_EVENTS).map(tuple)),
    st.builds(HapticState, u8, f32, u8))


def bitwise_crc16_ccitt_false(data: bytes) -> int:
    """The CRC written out from its definition (PROTOCOL.md): polynomial 0x1021, initial value
    0xFFFF, MSB first, no reflection, no final xor; one shift per bit."""
    crc = 0xFFFF
    for byte in data:
        crc ^= byte << 8
        for _ in range(8):
            crc = ((crc << 1) ^ 0x1021) & 0xFFFF if crc & 0x8000 else (crc << 1) & 0xFFFF
    return crc


def test_crc_check_value_is_that_of_crc16_ccitt_false():
    # The catalogue check value of CRC-16/CCITT-FALSE (CRC of ASCII "123456789").
    assert crc16(b'123456789') == bitwise_crc16_ccitt_false(b'123456789') == 0x29B1
    assert crc16(b'') == 0xFFFF  # nothing fed: the initial value


@settings(max_examples=300, deadline=None)
@given(st.binary(max_size=3 * MAX_PAYLOAD))
def test_crc_equals_the_bitwise_reference(data):
    assert crc16(data) == bitwise_crc16_ccitt_false(data)
    # every kind of buffer the decoder hands it
    assert crc16(bytearray(data)) == crc16(memoryview(data)) == crc16(data)


def test_documented_example_frame():
    frame = FingerCommand(0, 0.5).frame()
    assert frame[:9] == bytes.fromhex('A5 05 01 01 00 00 00 00 3F')
    assert int.from_bytes(frame[9:], 'little') == crc16(frame[1:9])


@settings(max_examples=200, deadline=None)
@given(st.lists(frames, max_size=8))
def test_round_trip_of_any_frames(sent):
    decoder = FrameDecoder()
    assert decoder.feed(b''.join(encode_frame(f.type, f.payload) for f in sent)) == sent
    assert decoder.counters.crc_errors == decoder.counters.malformed == 0


@settings(max_examples=200, deadline=None)
@given(messages)
def test_round_trip_of_every_message_type(msg):
    (frame,) = FrameDecoder().feed(msg.frame())
    assert decode_message(frame) == msg


@settings(max_examples=200, deadline=None)
@given(st.lists(frames, min_size=1, max_size=6), st.data())
def test_partial_frames_split_anywhere(sent, data):
    stream = b''.join(encode_frame(f.type, f.payload) for f in sent)
    cuts = sorted(data.draw(st.lists(st.integers(0, len(stream)), max_size=10)))
    decoder, received = FrameDecoder(), []
    for start, end in zip([0, *cuts], [*cuts, len(stream)], strict=True):
        received += decoder.feed(stream[start:end])
    assert received == sent


@settings(max_examples=200, deadline=None)
@given(st.lists(st.tuples(st.binary(max_size=40), frames), min_size=1, max_size=6), st.binary(max_size=40))
def test_garbage_between_frames_is_skipped(pieces, tail):
    """Garbage without a start byte never hides a frame; the decoder finds every frame after it."""
    clean = [g.replace(bytes([START]), b'') for g, _ in pieces]
    stream = b''.join(g + encode_frame(f.type, f.payload) for g, (_, f) in zip(clean, pieces, strict=True))
    decoder = FrameDecoder()
    assert decoder.feed(stream + tail.replace(bytes([START]), b'')) == [f for _, f in pieces]
    assert decoder.counters.garbage_bytes == sum(map(len, clean)) + len(tail.replace(bytes([START]), b''))


@settings(max_examples=200, deadline=None)
@given(st.lists(frames, min_size=2, max_size=6), st.binary(max_size=60), st.data())
def test_resynchronises_after_arbitrary_garbage_with_start_bytes(sent, garbage, data):
    """Garbage may contain start bytes and fake headers whose length reaches into the real
    frames: each fake start fails its CRC, only its start byte is dropped, and every real
    frame is still found (a fake frame would need a matching CRC-16)."""
    stream = garbage + b''.join(encode_frame(f.type, f.payload) for f in sent)
    decoder = FrameDecoder()
    received = decoder.feed(stream + b'\x00' * (MAX_PAYLOAD + 6))
    assert received[-len(sent):] == sent


@settings(max_examples=300, deadline=None)
@given(frames, st.data())
def test_a_corrupted_byte_fails_the_crc_and_the_frame_is_dropped(frame, data):
    corrupted = bytearray(encode_frame(frame.type, frame.payload))
    index = data.draw(st.integers(1, len(corrupted) - 1))
    corrupted[index] ^= data.draw(st.integers(1, 255))
    good = encode_frame(0x7F, b'next')
    decoder = FrameDecoder()
    received = decoder.feed(bytes(corrupted) + good + b'\x00' * 70)
    assert frame not in received
    assert received[-1] == Frame(0x7F, b'next')
    counters = decoder.counters
    assert counters.crc_errors + counters.malformed >= 1


def test_wrong_version_and_oversized_length_are_malformed():
    body = bytes([2, 2, 0x01, 1, 2])  # version 2
    wrong_version = bytes([START]) + body + crc16(body).to_bytes(2, 'little')
    oversize = bytes([START, MAX_PAYLOAD + 1, 1, 1])
    decoder = FrameDecoder()
    assert decoder.feed(wrong_version + oversize + FingerCommand(0, 1.0).frame()) == \
        [Frame(0x01, FingerCommand(0, 1.0).payload())]
    assert decoder.counters.malformed == 2


def test_payload_of_the_wrong_size_or_unknown_type_is_refused():
    with pytest.raises(FrameError, match='expected 5'):
        decode_message(Frame(FingerCommand.TYPE, b'\x00' * 4))
    with pytest.raises(FrameError, match='unknown message type 0x7f'):
        decode_message(Frame(0x7F, b''))
    with pytest.raises(FrameError, match='does not hold'):
        decode_message(Frame(ViproCommand.TYPE, struct.pack('<BHB', 0, 1000, 2) + b'\x00' * 4))
    with pytest.raises(FrameError, match='exceeds'):
        encode_frame(1, b'\x00' * (MAX_PAYLOAD + 1))


def test_float_fields_travel_as_float32():
    (frame,) = FrameDecoder().feed(XraCommand(0, 0.1, 0.2).frame())
    msg = decode_message(frame)
    assert msg.rotation_target == float(np.float32(0.1)) and msg.extension_target == float(np.float32(0.2))
