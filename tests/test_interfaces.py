"""Our interface definitions have exactly the fields of Interbotix's and tf2's, as docs/xs-sdk-contract.md states them."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
CONTRACT = ROOT / "docs" / "xs-sdk-contract.md"

# The published field table, as (type, name) in order; services as (request, response).
EXPECTED_MSGS = {
    "interbotix_xs_msgs/JointGroupCommand": [("string", "name"), ("float32[]", "cmd")],
    "interbotix_xs_msgs/JointSingleCommand": [("string", "name"), ("float32", "cmd")],
    "interbotix_xs_msgs/JointTrajectoryCommand": [
        ("string", "cmd_type"), ("string", "name"), ("trajectory_msgs/JointTrajectory", "traj")],
    "tf2_msgs/TFMessage": [("geometry_msgs/TransformStamped[]", "transforms")],
}
EXPECTED_SRVS = {
    "OperatingModes": ([("string", "cmd_type"), ("string", "name"), ("string", "mode"), ("string", "profile_type"),
                        ("int32", "profile_velocity"), ("int32", "profile_acceleration")], []),
    "RobotInfo": ([("string", "cmd_type"), ("string", "name")],
                  [("string", "mode"), ("string", "profile_type"), ("string[]", "joint_names"),
                   ("int16[]", "joint_ids"), ("float32[]", "joint_lower_limits"), ("float32[]", "joint_upper_limits"),
                   ("float32[]", "joint_velocity_limits"), ("float32[]", "joint_sleep_positions"),
                   ("int16[]", "joint_state_indices"), ("int16", "num_joints"), ("string[]", "name")]),
    "TorqueEnable": ([("string", "cmd_type"), ("string", "name"), ("bool", "enable")], []),
    "Reboot": ([("string", "cmd_type"), ("string", "name"), ("bool", "enable"), ("bool", "smart_reboot")], []),
    "RegisterValues": ([("string", "cmd_type"), ("string", "name"), ("string", "reg"), ("int32", "value")],
                       [("int32[]", "values")]),
    "MotorGains": ([("string", "cmd_type"), ("string", "name")]
                   + [("int32", n) for n in ("kp_pos", "ki_pos", "kd_pos", "k1", "k2", "kp_vel", "ki_vel")], []),
}


def parse_fields(text: str) -> list[tuple[str, str]]:
    fields = []
    for line in text.splitlines():
        line = line.split("#", 1)[0].strip()
        if line:
            typ, name = line.split()[:2]
            fields.append((typ, name))
    return fields


@pytest.mark.parametrize("full", sorted(EXPECTED_MSGS))
def test_message_fields(full):
    pkg, name = full.split("/")
    text = (ROOT / "interfaces" / pkg / "msg" / f"{name}.msg").read_text()
    assert parse_fields(text) == EXPECTED_MSGS[full]


@pytest.mark.parametrize("name", sorted(EXPECTED_SRVS))
def test_service_fields(name):
    text = (ROOT / "interfaces" / "interbotix_xs_msgs" / "srv" / f"{name}.srv").read_text()
    request, response = text.split("---")
    assert (parse_fields(request), parse_fields(response)) == EXPECTED_SRVS[name]


def test_every_definition_is_covered_and_colcon_ignores_the_folder():
    msgs = {f"{p.parent.parent.name}/{p.stem}" for p in (ROOT / "interfaces").glob("*/msg/*.msg")}
    srvs = {p.stem for p in (ROOT / "interfaces").glob("*/srv/*.srv")}
    assert msgs == set(EXPECTED_MSGS)
    assert srvs == set(EXPECTED_SRVS)
    assert (ROOT / "interfaces" / "COLCON_IGNORE").exists()


def test_table_matches_the_contract_doc():
    """The table above and the project's own contract document say the same."""
    facts = CONTRACT.read_text()
    for name, (req, resp) in EXPECTED_SRVS.items():
        line = next(ln for ln in facts.splitlines() if ln.startswith(f"- **{name}**"))
        for _, field in req + resp:
            assert re.search(rf"\b{field}\b", line), f"{name}.{field} not in the facts line: {line}"
    for full, fields in EXPECTED_MSGS.items():
        if full.startswith("tf2_msgs"):
            continue
        line = next(ln for ln in facts.splitlines() if ln.startswith(f"- **{full.split('/')[1]}**"))
        for typ, field in fields:
            assert f"`{typ} {field}`" in line, f"{full}: `{typ} {field}` not in: {line}"


def test_generated_python_types_carry_the_fields():
    from interbotix_xs_msgs.msg import JointGroupCommand
    from interbotix_xs_msgs.srv import RobotInfo
    from tf2_msgs.msg import TFMessage

    assert JointGroupCommand.get_fields_and_field_types() == {"name": "string", "cmd": "sequence<float>"}
    assert list(RobotInfo.Response.get_fields_and_field_types())[-1] == "name"
    assert TFMessage.get_fields_and_field_types() == {"transforms": "sequence<geometry_msgs/TransformStamped>"}
