"""Tests of ``xsarm-twist kinematics``: outputs, JSON keys, one-line errors, limit warnings."""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import xsarm_twist
from xsarm_twist.cli import SUBCOMMANDS, main

REPO = Path(xsarm_twist.__file__).resolve().parent.parent


def run_cli(capsys, *argv):
    try:
        code = main(list(argv))
    except SystemExit as exc:  # argparse exits on usage errors
        code = exc.code
    out, err = capsys.readouterr()
    return code, out, err


def test_home_json_reports_the_interbotix_home_pose(capsys):
    code, out, err = run_cli(capsys, "kinematics", "--q", "0", "0", "0", "0", "--json")
    assert code == 0 and err == ""
    r = json.loads(out)
    for key in ("T_base_ee", "J_space", "J_body", "V_space", "V_body", "p_dot", "manipulability", "frames", "units"):
        assert key in r
    assert np.allclose(np.array(r["T_base_ee"])[:3, 3], [0.248575, 0.0, 0.1931], atol=1e-12)
    assert np.array(r["T_base_ee"]).shape == (4, 4)
    assert np.array(r["J_space"]).shape == (6, 4) and np.array(r["J_body"]).shape == (6, 4)
    assert r["J_space"][2][0] == 1.0  # rows ω then v: the waist column is (0, 0, 1, 0, 0, 0)
    assert r["frames"]["base"] == "px100/base_link" and r["frames"]["ee"] == "px100/ee_gripper_link"
    assert r["units"]["q"] == "rad" and "m/s" in r["units"]["p_dot"]
    assert r["manipulability"]["straight_arm_distance"] == pytest.approx(math.atan2(0.1, 0.035), abs=1e-12)


def test_twists_and_p_dot_in_json(capsys):
    code, out, _ = run_cli(capsys, "kinematics", "--q", "0.3", "-0.2", "0.5", "0.1", "--qdot", "0.5", "0", "0", "0", "--json")
    r = json.loads(out)
    p = np.array(r["T_base_ee"])[:3, 3]
    assert code == 0
    assert np.allclose(r["V_space"], [0, 0, 0.5, 0, 0, 0], atol=1e-15)  # waist only
    assert np.allclose(r["p_dot"], np.cross([0, 0, 0.5], p), atol=1e-15)  # ṗ = v_s + ω × p ≠ v_s


def test_table_output_names_frames_and_units(capsys):
    code, out, err = run_cli(capsys, "kinematics", "--q", "0", "-1.88", "1.5", "0.8", "--qdot", "0", "0.2", "0", "0")
    assert code == 0 and err == ""
    for text in ("px100/ee_gripper_link in px100/base_link", "J_space", "J_body", "V_space", "V_body", "p_dot", "[m/s]", "yoshikawa"):
        assert text in out


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["--q", "0", "0", "0"], "--q needs 4 values (waist shoulder elbow wrist_angle) [rad], got 3"),
        (["--q", "0", "0", "0", "0", "0"], "--q needs 4 values (waist shoulder elbow wrist_angle) [rad], got 5"),
        (["--q", "0", "zero", "0", "0"], "argument --q: 'zero' is not a number"),
        (["--q", "0", "nan", "0", "0"], "argument --q: 'nan' is not a finite number"),
        (["--q", "0", "-inf", "0", "0"], "argument --q: '-inf' is not a finite number"),
        (["--q", "0", "0", "0", "0", "--qdot", "1"], "--qdot needs 4 values (waist shoulder elbow wrist_angle) [rad/s], got 1"),
        ([], "the following arguments are required: --q"),
    ],
)
def test_bad_arguments_give_one_line_and_status_2(capsys, argv, message):
    code, out, err = run_cli(capsys, "kinematics", *argv)
    assert code == 2 and out == ""
    assert err == f"xsarm-twist kinematics: error: {message}\n"


def test_negative_values_in_any_notation_are_values_not_options(capsys):
    code, out, _ = run_cli(capsys, "kinematics", "--q", "-1e-3", "-.5", "-0.25", "0", "--json")
    assert code == 0 and json.loads(out)["q"] == [-0.001, -0.5, -0.25, 0.0]


def test_outside_limits_warns_and_still_computes(capsys):
    code, out, err = run_cli(capsys, "kinematics", "--q", "0", "0", "-2.5", "0", "--json")
    assert code == 0
    assert err == "xsarm-twist kinematics: warning: elbow = -2.5 rad is below its lower limit -2.11185 rad; computed anyway\n"
    assert json.loads(out)["limit_violations"][0]["joint"] == "elbow"


def test_module_entry_point_and_no_ros_imports():
    """``python -m xsarm_twist.cli`` works, and the kinematics command never imports rclpy."""
    probe = (
        "import sys, runpy; sys.argv = ['xsarm-twist', 'kinematics', '--q', '0', '0', '0', '0', '--json'];"
        "sys.modules['rclpy'] = None\n"  # any `import rclpy` now raises ImportError
        "try:\n    runpy.run_module('xsarm_twist.cli', run_name='__main__')\n"
        "except SystemExit as e:\n    assert not e.code, e.code\n"
    )
    env = dict(os.environ, PYTHONPATH=str(REPO) + os.pathsep + os.environ.get("PYTHONPATH", ""))
    proc = subprocess.run([sys.executable, "-c", probe], cwd=REPO, env=env, capture_output=True, text=True, timeout=60)
    assert proc.returncode == 0, proc.stderr
    assert json.loads(proc.stdout)["translation"] == pytest.approx([0.248575, 0.0, 0.1931], abs=1e-12)


def test_help_lists_subcommands(capsys):
    code, out, _ = run_cli(capsys, "--help")
    assert code == 0 and all(name in out for name in SUBCOMMANDS)
    assert run_cli(capsys)[0] == 2  # no subcommand: help on stderr, status 2
