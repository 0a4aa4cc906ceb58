"""rmw_zenoh's wire names: data keys, liveliness tokens, QoS strings, gids and attachments.

Expected strings are the examples of rmw_zenoh's docs/design.md (demo_nodes_cpp talker/listener) or are
written out by hand from rmw_zenoh_cpp's source (liveliness_utils.cpp, qos.cpp, attachment_helpers.cpp,
zenoh-cpp's ext serializer), never computed with the functions under test.
"""

from __future__ import annotations

import struct
import sys

import pytest
import zenoh
import zenoh.ext

from doanet.common.extras import MissingExtra
from doanet.services.ros2 import ros_types as rt
from doanet.services.ros2.attachment import Attachment, decode_attachment, encode_attachment
from doanet.services.ros2.rmw import (
    BEST_EFFORT,
    KEEP_ALL,
    TRANSIENT_LOCAL,
    Endpoint,
    NodeName,
    Qos,
    dds_type_name,
    endpoint_token,
    entity_gid,
    node_token,
    parse_qos,
    parse_token,
    parse_topic_key,
    qos_string,
    topic_key,
)

STRING_HASH = "RIHS01_df668c740482bbd48fb39d76a70dfd4bd59db1288021743503259e948f6b1a18"
ZID = "aac3178e146ba6f1fc6e6a4085e77f21"


def test_type_hashes_are_the_jazzy_rihs01_hashes_rmw_zenoh_publishes() -> None:
    assert rt.type_hash("rcl_interfaces/msg/Log") == \
        "RIHS01_e28ce254ca8abc06abf92773b74602cdbf116ed34fbaf294fb9f81da9f318eac"
    assert rt.type_hash("std_msgs/msg/String") == STRING_HASH


def test_data_keys_strip_the_topic_slashes_and_mangle_the_type() -> None:
    assert topic_key(0, "/chatter", "std_msgs/msg/String", STRING_HASH) == \
        "0/chatter/std_msgs::msg::dds_::String_/RIHS01_df668c740482bbd48fb39d76a70dfd4bd59db1288021743503259e948f6b1a18"
    assert topic_key(0, "/robot1/chatter", "std_msgs/msg/String", STRING_HASH) == \
        "0/robot1/chatter/std_msgs::msg::dds_::String_/RIHS01_df668c740482bbd48fb39d76a70dfd4bd59db1288021743503259e948f6b1a18"
    key = topic_key(7, "/doanet/markers", rt.MARKER_ARRAY, "RIHS01_ab")
    assert key == "7/doanet/markers/visualization_msgs::msg::dds_::MarkerArray_/RIHS01_ab"
    parsed = parse_topic_key(key)
    assert (parsed.domain_id, parsed.topic, parsed.ros_type, parsed.type_hash) == \
        (7, "/doanet/markers", rt.MARKER_ARRAY, "RIHS01_ab")


@pytest.mark.parametrize("bad", ["chatter", "/", "/a//b", "/1abc", "/a b", "/a/"])
def test_topic_names_must_be_fully_qualified(bad: str) -> None:
    with pytest.raises(ValueError, match="topic name"):
        topic_key(0, bad, "std_msgs/msg/String", STRING_HASH)


@pytest.mark.parametrize("bad", ["0/chatter/std_msgs::msg::String_/RIHS01_x", "x/chatter/a::msg::dds_::B_/RIHS01_",
                                 "0/std_msgs::msg::dds_::String_/RIHS01_x", "0/chatter/a::msg::dds_::B_/abc"])
def test_malformed_data_keys_are_refused(bad: str) -> None:
    with pytest.raises(ValueError):
        parse_topic_key(bad)


def test_qos_fields_equal_to_rmw_zenohs_defaults_are_left_empty() -> None:
    assert qos_string(Qos(depth=7)) == "::,7:,:,:,,"  # the documented talker's publisher
    assert qos_string(Qos()) == "::,:,:,:,,"  # reliable, volatile, keep-last 42
    assert qos_string(Qos(BEST_EFFORT, TRANSIENT_LOCAL, KEEP_ALL, 1)) == "2:1:2,1:,:,:,,"
    assert parse_qos("2:1:2,1:,:,:,,") == Qos(BEST_EFFORT, TRANSIENT_LOCAL, KEEP_ALL, 1)
    assert parse_qos("::,100:,:,:,,") == Qos(depth=100)
    with pytest.raises(ValueError):
        parse_qos("::,:")


def test_tokens_are_those_of_the_design_documents_examples() -> None:
    listener = NodeName(2, "aac3178e146ba6f1fc6e6a4085e77f21", 0, "listener")
    assert node_token(listener) == "@ros2_lv/2/aac3178e146ba6f1fc6e6a4085e77f21/0/0/NN/%/%/listener"
    sub = Endpoint("MS", 10, "/chatter", "std_msgs/msg/String", STRING_HASH, Qos(depth=10))
    assert endpoint_token(listener, sub) == (
        "@ros2_lv/2/aac3178e146ba6f1fc6e6a4085e77f21/0/10/MS/%/%/listener/%chatter/std_msgs::msg::dds_::String_/"
        "RIHS01_df668c740482bbd48fb39d76a70dfd4bd59db1288021743503259e948f6b1a18/::,10:,:,:,,")
    talker = NodeName(2, "8b20917502ee955ac4476e0266340d5c", 0, "talker")
    pub = Endpoint("MP", 10, "/chatter", "std_msgs/msg/String", STRING_HASH, Qos(depth=7))
    assert endpoint_token(talker, pub) == (
        "@ros2_lv/2/8b20917502ee955ac4476e0266340d5c/0/10/MP/%/%/talker/%chatter/std_msgs::msg::dds_::String_/"
        "RIHS01_df668c740482bbd48fb39d76a70dfd4bd59db1288021743503259e948f6b1a18/::,7:,:,:,,")


def test_node_and_endpoint_tokens_match_rmw_zenohs_layout() -> None:
    node = NodeName(0, ZID, 0, "talker")
    assert node_token(node) == f"@ros2_lv/0/{ZID}/0/0/NN/%/%/talker"
    pub = Endpoint("MP", 11, "/chatter", "std_msgs/msg/String", STRING_HASH, Qos(depth=7))
    assert endpoint_token(node, pub) == \
        f"@ros2_lv/0/{ZID}/0/11/MP/%/%/talker/%chatter/std_msgs::msg::dds_::String_/{STRING_HASH}/::,7:,:,:,,"
    nested = NodeName(3, ZID, 2, "bridge", "/doanet")
    sub = Endpoint("MS", 5, "/doanet/odom", rt.ODOMETRY, "RIHS01_00", Qos(depth=10))
    token = endpoint_token(nested, sub)
    assert token == (f"@ros2_lv/3/{ZID}/2/5/MS/%/%doanet/bridge/%doanet%odom/nav_msgs::msg::dds_::Odometry_/"
                     "RIHS01_00/::,10:,:,:,,")
    assert parse_token(token) == (nested, sub)
    assert parse_token(node_token(node)) == (node, None)


@pytest.mark.parametrize("bad", ["@ros2_lv/0/z/0/0/XX/%/%/n", "ros2_lv/0/z/0/0/NN/%/%/n", "@ros2_lv/0/z/0/0/NN/%/%",
                                 "@ros2_lv/0/z/0/1/MP/%/%/n/%t/a::msg::dds_::B_/RIHS01_0"])
def test_malformed_tokens_are_refused(bad: str) -> None:
    with pytest.raises(ValueError, match="liveliness token"):
        parse_token(bad)


def test_type_names_need_package_kind_and_name() -> None:
    assert dds_type_name("tf2_msgs/msg/TFMessage") == "tf2_msgs::msg::dds_::TFMessage_"
    with pytest.raises(ValueError):
        dds_type_name("TFMessage")


def test_gid_is_the_xxh3_128_of_the_token_low_half_first() -> None:
    import xxhash

    token = f"@ros2_lv/0/{ZID}/0/0/NN/%/%/talker"
    digest = xxhash.xxh3_128(token.encode()).digest()  # canonical: big-endian high64 then low64
    assert entity_gid(token) == digest[8:][::-1] + digest[:8][::-1]
    assert len(entity_gid(token)) == 16 and entity_gid(token) != entity_gid(token + "x")


def test_attachment_is_what_zenohs_own_serializer_writes() -> None:
    gid = bytes(range(16))
    att = Attachment(42, 1_765_000_000_123_456_789, gid)
    data = encode_attachment(att)
    # zenoh's ext serializer (the one zenoh-cpp mirrors): int64, int64, then a sequence of 16 uint8
    expected = zenoh.ext.z_serialize((zenoh.ext.Int64(42), zenoh.ext.Int64(1_765_000_000_123_456_789),
                                      [zenoh.ext.UInt8(b) for b in gid])).to_bytes()
    assert data == expected
    assert data == struct.pack("<qq", 42, 1_765_000_000_123_456_789) + b"\x10" + gid
    assert decode_attachment(data) == att


@pytest.mark.parametrize("bad", [b"", b"\x00" * 32, b"\x00" * 16 + b"\x0f" + b"\x00" * 16])
def test_malformed_attachments_are_refused(bad: bytes) -> None:
    with pytest.raises(ValueError):
        decode_attachment(bad)


def test_a_missing_extra_is_named_with_the_command_that_installs_it(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setitem(sys.modules, "rosbags.typesys", None)  # as if rosbags were not installed
    rt.typestore.cache_clear()
    try:
        with pytest.raises(MissingExtra, match=r"rosbags.*'ros2' extra: pip install 'doanet\[ros2\]'"):
            rt.typestore()
    finally:
        rt.typestore.cache_clear()
