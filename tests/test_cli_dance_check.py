"""``xsarm-twist dance FILE --check``: the node's own pre-flight check, without ROS (issue 9)."""

from __future__ import annotations

import subprocess
import sys

import pytest

from xsarm_twist.cli import main


def _dance(tmp_path, velocity, duration):
    p = tmp_path / "d.yaml"
    p.write_text("joints: [waist, shoulder, elbow, wrist_angle]\nsegments:\n"
                 f"  - {{name: go, duration: {duration}, velocity: {velocity}}}\n")
    return str(p)


def test_check_accepts_the_handout(capsys):
    assert main(["dance", "--check"]) == 0
    assert "safe from the sleep pose" in capsys.readouterr().out


def test_check_refuses_a_dance_through_the_straight_arm_as_the_node_does(tmp_path, capsys):
    # From the sleep pose (elbow 1.5 rad) to 0.0001 rad short of the straight arm (-1.2341 rad).
    path = _dance(tmp_path, "[0, 0, -1.0, 0]", 2.7340)
    assert main(["dance", path, "--check"]) == 2
    err = capsys.readouterr().err
    assert "closer to the singularity than the threshold 0.15" in err


def test_check_sees_a_spike_that_a_1_hz_tick_holds_for_a_second(tmp_path, capsys):
    p = tmp_path / "spike.yaml"
    p.write_text("joints: [waist, shoulder, elbow, wrist_angle]\nrate_hz: 1\nsegments:\n"
                 "  - {duration: 1.0, velocity: [0, 0, 0, 0]}\n"
                 "  - {duration: 0.01, velocity: [3.0, 0, 0, 0]}\n"
                 "  - {duration: 2.0, velocity: [0, 0, 0, 0]}\n")
    assert main(["dance", str(p), "--check"]) == 0  # 3 rad of waist from 0: inside its limits
    p.write_text(p.read_text().replace("[3.0, 0, 0, 0]", "[0, 0, 0, 3.0]"))
    assert main(["dance", str(p), "--check"]) == 2  # the wrist would pass its upper limit
    assert "wrist_angle would go above" in capsys.readouterr().err


@pytest.mark.parametrize("margin", ["nan", "-1", "inf"])
def test_bad_margins_are_one_line_errors_with_exit_2(margin):
    r = subprocess.run([sys.executable, "-m", "xsarm_twist.cli", "dance", "--check", "--margin", margin],
                       capture_output=True, text=True, timeout=60)
    assert r.returncode == 2
    assert "Traceback" not in r.stderr and "argument --margin" in r.stderr and r.stderr.count("\n") == 1


#: Runs the CLI in a Python where rclpy and every ROS message package cannot be imported.
WITHOUT_ROS = (
    "import sys\n"
    "class Block:\n"
    "    def find_spec(self, name, path=None, target=None):\n"
    "        top = name.split('.')[0]\n"
    "        if top == 'rclpy' or top.endswith('_msgs') or top.startswith('rosidl'):\n"
    "            raise ImportError(f'{name} blocked: no ROS here')\n"
    "sys.meta_path.insert(0, Block())\n"
    "from xsarm_twist.cli import main\n"
    "sys.exit(main(sys.argv[1:]))\n"
)


@pytest.mark.parametrize("argv", [["dance", "--check"], ["dance", "--check", "--robot", "arm1"]])
def test_check_needs_no_ros(argv):
    """``dance --check`` is documented as needing no ROS: with rclpy blocked it still answers."""
    r = subprocess.run([sys.executable, "-c", WITHOUT_ROS, *argv], capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    assert "safe from the sleep pose" in r.stdout


def test_the_block_really_blocks_ros():
    r = subprocess.run([sys.executable, "-c", WITHOUT_ROS.replace("from xsarm_twist.cli import main\n",
                                                                  "import rclpy\n")],
                       capture_output=True, text=True, timeout=60)
    assert r.returncode != 0 and "blocked: no ROS here" in r.stderr
