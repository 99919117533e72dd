"""Bags: every srl_interfaces type through an MCAP rosbag written with rosbags, read back with
rosbags and with mcap-ros2-support (an independent reader that only trusts the schemas the
file embeds)."""

import yaml
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
from rclpy.serialization import deserialize_message, serialize_message
from rosbags.rosbag2 import Reader

import srl_interfaces.msg
from srl_common.bag_types import interface_msg_dir, open_bag_writer, srl_message_types, srl_typestore
from srl_common.testing import fill_message, message_to_dict

MSG_NAMES = sorted(path.stem for path in interface_msg_dir().glob('*.msg'))
TYPESTORE = srl_typestore()


def filled(name: str, seed: int):
    return fill_message(getattr(srl_interfaces.msg, name), seed=seed)


def test_typestore_knows_every_message():
    assert srl_message_types(TYPESTORE) == [f'srl_interfaces/msg/{n}' for n in MSG_NAMES]


def test_typestore_definitions_match_the_generated_messages():
    # rclpy's CDR decoded by rosbags, and rosbags' CDR decoded by rclpy, give the original
    # fields: the typestore's field list, types and order are those of the built interfaces.
    # (Bytes are not compared: CDR padding is unspecified and rclpy leaves it uninitialised.)
    for seed, name in enumerate(MSG_NAMES):
        original = filled(name, seed)
        msgtype = f'srl_interfaces/msg/{name}'
        decoded = TYPESTORE.deserialize_cdr(serialize_message(original), msgtype)
        assert message_to_dict(decoded) == message_to_dict(original), name
        encoded = bytes(TYPESTORE.serialize_cdr(decoded, msgtype))
        assert deserialize_message(encoded, type(original)) == original, name


def test_mcap_bag_round_trip_with_two_readers(tmp_path):
    bag = tmp_path / 'all_types'
    expected = {}
    with open_bag_writer(bag) as writer:
        for seed, name in enumerate(MSG_NAMES):
            msgtype = f'srl_interfaces/msg/{name}'
            topic = f'/test/{name}'
            connection = writer.add_connection(topic, msgtype, typestore=TYPESTORE)
            original = filled(name, seed)
            expected[topic] = message_to_dict(original)
            message = TYPESTORE.deserialize_cdr(serialize_message(original), msgtype)
            writer.write(connection, 1_000_000_000 + seed, TYPESTORE.serialize_cdr(message, msgtype))

    metadata = yaml.safe_load((bag / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    assert metadata['storage_identifier'] == 'mcap'
    assert metadata['message_count'] == len(MSG_NAMES)

    with Reader(bag) as reader:
        seen = {connection.topic: message_to_dict(TYPESTORE.deserialize_cdr(data, connection.msgtype))
                for connection, _, data in reader.messages()}
    assert seen == expected

    (mcap_file,) = bag.glob('*.mcap')
    with open(mcap_file, 'rb') as stream:
        reader = make_reader(stream, decoder_factories=[DecoderFactory()])
        independent = {channel.topic: message_to_dict(decoded)
                       for _, channel, _, decoded in reader.iter_decoded_messages()}
    assert independent.keys() == expected.keys()
    for topic, fields in expected.items():
        assert independent[topic] == fields, topic
