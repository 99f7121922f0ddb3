"""Message definitions in MCAP's ros2msg encoding, checked against the .msg files and two parsers."""

from __future__ import annotations

import re
import sys
from pathlib import Path

import pytest
from mcap_ros2._dynamic import generate_dynamic
from rosbags.typesys import get_types_from_msg
from sensor_msgs.msg import JointState
from tf2_msgs.msg import TFMessage

from xsarm_twist.ros import msgdefs
from xsarm_twist.ros.msgdefs import MessageDefinitionError, message_definition, type_name_of

SHARE = Path(sys.prefix) / "share"


def sections(text: str) -> list[tuple[str, str]]:
    """Split a definition into (name, text) by its separator lines, as a reader would."""
    parts = re.split(r"^={80}\n", text, flags=re.MULTILINE)
    out = [("", parts[0])]
    for part in parts[1:]:
        header, body = part.split("\n", 1)
        assert header.startswith("MSG: ")
        out.append((header[len("MSG: "):], body))
    return out


@pytest.fixture(autouse=True)
def fresh_cache():
    msgdefs.clear_cache()
    yield
    msgdefs.clear_cache()


def test_joint_state_has_its_header_and_time_sections():
    text = message_definition("sensor_msgs/msg/JointState")
    parts = sections(text)
    assert [name for name, _ in parts] == ["", "std_msgs/Header", "builtin_interfaces/Time"]
    # every section is the .msg file as installed, comments included
    assert parts[0][1] == (SHARE / "sensor_msgs/msg/JointState.msg").read_text()
    assert parts[1][1] == (SHARE / "std_msgs/msg/Header.msg").read_text()
    assert parts[2][1] == (SHARE / "builtin_interfaces/msg/Time.msg").read_text()
    assert message_definition("sensor_msgs/JointState") == text


def test_tf_message_nests_depth_first_each_type_once():
    text = message_definition("tf2_msgs/msg/TFMessage")
    names = [name for name, _ in sections(text)]
    assert names == ["", "geometry_msgs/TransformStamped", "std_msgs/Header", "builtin_interfaces/Time",
                     "geometry_msgs/Transform", "geometry_msgs/Vector3", "geometry_msgs/Quaternion"]


@pytest.mark.parametrize("type_name", ["tf2_msgs/msg/TFMessage", "sensor_msgs/msg/JointState",
                                       "interbotix_xs_msgs/msg/JointGroupCommand", "std_msgs/msg/Float64MultiArray",
                                       "geometry_msgs/msg/TwistStamped"])
def test_independent_parsers_accept_the_definitions(type_name):
    text = message_definition(type_name)
    types = get_types_from_msg(text, type_name)  # rosbags
    assert type_name in types
    if type_name == "tf2_msgs/msg/TFMessage":
        assert {"geometry_msgs/msg/TransformStamped", "geometry_msgs/msg/Transform",
                "geometry_msgs/msg/Vector3", "geometry_msgs/msg/Quaternion"} <= set(types)
        fields = dict((name, desc) for name, desc in types["geometry_msgs/msg/Transform"][1])
        assert set(fields) == {"translation", "rotation"}
    assert type_name in generate_dynamic(type_name, text)  # mcap_ros2, as Foxglove-style readers do


def _write_package(root: Path, package: str, files: dict[str, str]) -> None:
    msg = root / "share" / package / "msg"
    msg.mkdir(parents=True)
    for name, text in files.items():
        (msg / f"{name}.msg").write_text(text)


def test_field_forms_resolve_and_text_is_kept(tmp_path, monkeypatch):
    thing = (
        "# a comment that names geometry_msgs/Pose, which is not a field\n"
        "int32 LIMIT=5  # a constant\n"
        "string GREETING=\"hi # not a comment\"\n"
        "string<=10 name\n"
        "Header header\n"
        "Part[3] parts\n"
        "demo_msgs/Part[<=4] more\n"
        "geometry_msgs/msg/Point[] points\n"
        "uint8[] data\n"
        "builtin_interfaces/Duration timeout\n"
    )
    _write_package(tmp_path, "demo_msgs", {"Thing": thing, "Part": "float64 x 0.5\n"})
    monkeypatch.setenv("AMENT_PREFIX_PATH", str(tmp_path))
    text = message_definition("demo_msgs/msg/Thing")
    parts = sections(text)
    assert parts[0][1] == thing
    assert [n for n, _ in parts[1:]] == ["std_msgs/Header", "builtin_interfaces/Time", "demo_msgs/Part",
                                         "geometry_msgs/Point", "builtin_interfaces/Duration"]
    assert get_types_from_msg(text, "demo_msgs/msg/Thing")["demo_msgs/msg/Thing"]


def test_ament_prefix_path_comes_before_sys_prefix(tmp_path, monkeypatch):
    _write_package(tmp_path, "std_msgs", {"String": "string data  # overridden\n"})
    monkeypatch.setenv("AMENT_PREFIX_PATH", str(tmp_path))
    assert message_definition("std_msgs/msg/String") == "string data  # overridden\n"
    assert msgdefs.search_dirs() == [tmp_path / "share", SHARE]


def test_unknown_type_names_it_and_the_places_searched(tmp_path, monkeypatch):
    monkeypatch.setenv("AMENT_PREFIX_PATH", str(tmp_path))
    with pytest.raises(MessageDefinitionError) as info:
        message_definition("nope_msgs/msg/Missing")
    msg = str(info.value)
    assert "nope_msgs/msg/Missing" in msg
    assert str(tmp_path / "share/nope_msgs/msg/Missing.msg") in msg
    assert str(SHARE / "nope_msgs/msg/Missing.msg") in msg


def test_missing_nested_type_names_the_user(tmp_path, monkeypatch):
    _write_package(tmp_path, "demo_msgs", {"Outer": "Inner inner\n"})
    monkeypatch.setenv("AMENT_PREFIX_PATH", str(tmp_path))
    with pytest.raises(MessageDefinitionError, match=r"demo_msgs/msg/Outer uses demo_msgs/Inner, but no definition"):
        message_definition("demo_msgs/msg/Outer")


@pytest.mark.parametrize("bad", ["JointState", "sensor_msgs/srv/JointState", "a/b/c/d", "sensor msgs/JointState"])
def test_malformed_type_names_are_rejected(bad):
    with pytest.raises(MessageDefinitionError, match="is not of the form"):
        message_definition(bad)


def test_type_name_of_classes_and_instances():
    assert type_name_of(JointState) == "sensor_msgs/msg/JointState"
    assert type_name_of(TFMessage()) == "tf2_msgs/msg/TFMessage"
    with pytest.raises(MessageDefinitionError, match="not a generated ROS 2 message class"):
        type_name_of(dict)
