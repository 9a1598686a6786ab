"""The rmw_zenoh wire of controller.ros2 against byte-level fixtures written from rmw_zenoh.

Sources (docs/ros2.md has the full list):

- data keys: rmw_zenoh_cpp ``src/detail/liveliness_utils.cpp`` (``TopicInfo``:
  ``<domain>/<strip_slashes(name)>/<type>/<hash>``) and ``src/detail/type_support_common.cpp``
  (``pkg::msg::dds_::Name_``), branch dev/1.0.0 (the zenoh 1.0 port released in jazzy 0.2.x
  and rolling); type hashes from ROS 2 Jazzy's message definitions.
- attachment: ``src/detail/attachment_helpers.cpp`` of ros2/rmw_zenoh after PR #601
  (CHANGELOG: jazzy 0.2.4, rolling 0.6.0): ``serialize(int64 seq)``, ``serialize(int64
  timestamp)``, ``serialize(std::array<uint8_t, 16> gid)``, zenoh-cpp writing the array's
  length first; before it (jazzy 0.2.0-0.2.3, dev/1.0.0): each value after its name.
- liveliness tokens: ``liveliness_utils.cpp`` (``Entity::Entity``, ``qos_to_keyexpr``,
  ``mangle_name``) and the two examples of rmw_zenoh's ``docs/design.md`` (jazzy, rolling).
"""

from __future__ import annotations

import struct
from pathlib import Path

import pytest

from controller.ros2 import attachment as att
from controller.ros2.keys import dds_type_name, fully_qualified, topic_key
from controller.ros2.liveliness import NodeIdentity, Qos, endpoint_token, gid, node_token
from controller.ros2.messages import JOINT_STATE, Ros2Messages

JOINT_STATE_HASH = "RIHS01_a13ee3a330e346c9d87b5aa18d24e11690752bd33a0350f11c5882bc9179260e"
ROOT = Path(__file__).resolve().parents[1]
STRING_HASH = "RIHS01_df668c740482bbd48fb39d76a70dfd4bd59db1288021743503259e948f6b1a18"


def test_data_keys_match_rmw_zenoh():
    assert Ros2Messages("jazzy").hashes[JOINT_STATE] == JOINT_STATE_HASH
    assert dds_type_name("sensor_msgs/msg/JointState") == "sensor_msgs::msg::dds_::JointState_"
    assert topic_key(0, "/joint_states", JOINT_STATE, JOINT_STATE_HASH) == (
        "0/joint_states/sensor_msgs::msg::dds_::JointState_/" + JOINT_STATE_HASH)
    # inner '/' stay in data keys (only tokens mangle them); one trailing '/' is stripped
    assert topic_key(42, "/forward_velocity_controller/commands/", "std_msgs/msg/Float64MultiArray",
                     "RIHS01_x") == ("42/forward_velocity_controller/commands/"
                                     "std_msgs::msg::dds_::Float64MultiArray_/RIHS01_x")
    assert fully_qualified("joint_states", "/arm") == "/arm/joint_states"
    assert fully_qualified("/joint_states", "/arm") == "/joint_states"


# seq 1, 2023-11-14T22:13:20.123456789Z, gid 00 01 .. 0f
SEQ, STAMP, GID = 1, 1_700_000_000_123_456_789, bytes(range(16))
POSITIONAL = bytes.fromhex("0100000000000000" "15cd853dfe9c9717" "10"
                           "000102030405060708090a0b0c0d0e0f")
KEYED = bytes.fromhex(
    "0f" + b"sequence_number".hex() + "0100000000000000"
    + "10" + b"source_timestamp".hex() + "15cd853dfe9c9717"
    + "0a" + b"source_gid".hex() + "10" + "000102030405060708090a0b0c0d0e0f")


@pytest.mark.parametrize(("layout", "fixture"), [("positional", POSITIONAL), ("keyed", KEYED)])
def test_attachment_bytes_match_the_fixture(layout, fixture):
    a = att.Attachment(SEQ, STAMP, GID)
    assert att.encode(a, layout) == fixture
    assert att.decode(fixture, layout) == a
    # 33 bytes: int64 LE, int64 LE, LEB128 length 16, the gid -- what the zenoh-ext
    # serializer writes for (int64, int64, a sequence of 16 bytes), as zenoh-cpp does
    assert len(POSITIONAL) == 33 and POSITIONAL == struct.pack("<qqB16s", SEQ, STAMP, 16, GID)
    from zenoh.ext import Int64, UInt8, z_serialize
    assert z_serialize((Int64(SEQ), Int64(STAMP), [UInt8(b) for b in GID])).to_bytes() == \
        POSITIONAL


@pytest.mark.parametrize("bad", [None, b"", POSITIONAL[:20], KEYED, b"\x00" * 8])
def test_attachment_that_is_not_one_is_refused(bad):
    with pytest.raises(att.AttachmentError):
        att.decode(bad, "positional")


def test_liveliness_tokens_match_design_md_examples():
    listener = NodeIdentity(domain_id=0, zid="aac3178e146ba6f1fc6e6a4085e77f21", node_id=0,
                            namespace="/", name="listener")
    assert node_token(listener) == "@ros2_lv/0/aac3178e146ba6f1fc6e6a4085e77f21/0/0/NN/%/%/listener"
    talker = NodeIdentity(domain_id=0, zid="8b20917502ee955ac4476e0266340d5c", node_id=0,
                          namespace="/", name="talker")
    assert endpoint_token(talker, 10, "MP", "/chatter", "std_msgs/msg/String", STRING_HASH,
                          Qos(depth=7)) == (
        "@ros2_lv/0/8b20917502ee955ac4476e0266340d5c/0/10/MP/%/%/talker/%chatter/"
        "std_msgs::msg::dds_::String_/" + STRING_HASH + "/::,7:,:,:,,")
    # qos_to_keyexpr: only what differs from rmw_zenoh's defaults (reliable, volatile, keep
    # last 42) is written; enums of rmw/types.h (best effort 2, transient local 1, keep all 2)
    assert Qos(depth=42).keyexpr() == "::,:,:,:,,"
    assert Qos(reliability=2, durability=1, history=2, depth=42).keyexpr() == "2:1:2,:,:,:,,"
    arm = NodeIdentity(domain_id=3, zid="ab", node_id=4, namespace="/robot/arm", name="redctl")
    assert node_token(arm) == "@ros2_lv/3/ab/4/4/NN/%/%robot%arm/redctl"


def test_gid_is_xxh3_128_of_the_token_low_half_first():
    token = "@ros2_lv/0/aac3178e146ba6f1fc6e6a4085e77f21/0/0/NN/%/%/listener"
    g = gid(token)
    assert len(g) == 16 and g != gid(token + "x")
    import xxhash  # the reference implementation of XXH3 (rmw_zenoh vendors a simplified one)
    digest = xxhash.xxh3_128_digest(token.encode())  # canonical: big-endian, high half first
    assert g == digest[8:][::-1] + digest[:8][::-1]


def test_node_ros2_options_from_yaml_with_paths(monkeypatch):
    import yaml

    from controller.config import load_config
    from controller.errors import ConfigError
    from controller.ros2.options import Ros2Options

    raw = yaml.safe_load((ROOT / "config" / "panda.yaml").read_text())
    raw["node"]["ros2"] = {"domain_id": 300, "distro": "humble", "joint_states": "bad topic",
                           "colour": 1}
    with pytest.raises(ConfigError) as err:
        load_config(raw, base_dir=ROOT / "config")
    where = {p.path for p in err.value.problems}
    assert where == {"node.ros2.domain_id", "node.ros2.distro", "node.ros2.joint_states",
                     "node.ros2.colour"}, where
    raw["node"]["ros2"] = True
    monkeypatch.setenv("ROS_DOMAIN_ID", "17")
    assert load_config(raw, base_dir=ROOT / "config").node.ros2 == Ros2Options(domain_id=17)
    raw["node"]["ros2"] = {"domain_id": 3, "command_joint_state": True}
    opts = load_config(raw, base_dir=ROOT / "config").node.ros2
    assert opts.domain_id == 3 and opts.command_joint_state and opts.node_name == "redctl"
    del raw["node"]["ros2"]
    assert load_config(raw, base_dir=ROOT / "config").node.ros2 is None
