"""Every node parameter checked at the door (issue 19, point 5): one line, exit status 2.

Bad ROS parameters, params files and motor/mode configs, as a user gives them to ``xsarm-twist``
(real processes: the parameters reach the nodes through rclpy), and hostile values that used to be
accepted (``rate_hz`` 1e9 or 1e-9, ``stamp_jitter_s`` 1e9, a group listing a joint twice, an unknown
joint under ``singles:``). Each process is bounded by an address-space limit (``RLIMIT_AS``) and a
timeout; none may print a traceback.
"""

from __future__ import annotations

import os
import resource
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
CONFIG = ROOT / "config"

pytestmark = pytest.mark.timeout(300)


def _limited():
    resource.setrlimit(resource.RLIMIT_AS, (4 * 2**30, 4 * 2**30))


def _cli(*argv, timeout=60):
    env = dict(os.environ, ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")
    proc = subprocess.run([sys.executable, "-m", "xsarm_twist.cli", *map(str, argv)], capture_output=True, text=True,
                          timeout=timeout, env=env, preexec_fn=_limited, start_new_session=True)
    return proc.returncode, proc.stdout, proc.stderr


def _cases(tmp: Path):
    params = tmp / "params.yaml"
    params.write_text("/**:\n  ros__parameters:\n    robot_name: 5\n")
    twice = tmp / "twice.yaml"
    twice.write_text((CONFIG / "px100.yaml").read_text().replace(
        "arm: [waist, shoulder, elbow, wrist_angle]", "arm: [waist, waist, shoulder, elbow, wrist_angle]"))
    singles = tmp / "singles.yaml"
    singles.write_text((CONFIG / "modes_velocity.yaml").read_text() + "\nsingles:\n  nose:\n    operating_mode: pwm\n")
    sim = ["sim", "--duration", "5"]
    return [
        ("'initial_positions' must be a list of numbers", [*sim, "--ros-args", "-p", "initial_positions:=[a, b]"]),
        ("'initial_positions' must have 5 values", [*sim, "--ros-args", "-p", "initial_positions:=[1.0, 2.0]"]),
        ("'initial_positions[0]' must be finite", [*sim, "--ros-args", "-p", "initial_positions:=[9.0, 0.0, 0.0, 0.0]"]),
        ("'profile' must be one of", [*sim, "--ros-args", "-p", "profile:=fast"]),
        ("'command_timeout_s' must be finite", [*sim, "--ros-args", "-p", "command_timeout_s:=-1"]),
        ("'robot_description': not well-formed XML", [*sim, "--ros-args", "-p", "robot_description:=<robot"]),
        ("'rate_hz' must be a number", [*sim, "--ros-args", "-p", "rate_hz:=fast"]),
        ("'rate_hz' must be finite and in", [*sim, "--ros-args", "-p", "rate_hz:=1e9"]),
        ("'rate_hz' must be finite and in", [*sim, "--ros-args", "-p", "rate_hz:=1e-9"]),
        ("'stamp_jitter_s' must be finite and in", [*sim, "--ros-args", "-p", "stamp_jitter_s:=1e9"]),
        ("'robot_name' must be a string", [*sim, "--ros-args", "--params-file", params]),
        ("'robot_name' must be a string", ["monitor", "--ros-args", "--params-file", params]),
        ("'estimator' must be one of", ["monitor", "--ros-args", "-p", "estimator:=best"]),
        ("robot_name must be at most 64 characters", [*sim, "--robot", "r" * 10_000]),
        ("robot_name must be at most 64 characters", ["monitor", "--robot", "r" * 10_000]),
        ("is listed twice", [*sim, "--motor-config", twice]),
        ("singles.nose: no such joint", [*sim, "--mode-config", singles]),
    ]


def test_every_bad_parameter_is_one_line_and_exit_2(tmp_path):
    failures = []
    for expected, argv in _cases(tmp_path):
        code, out, err = _cli(*argv)
        lines = err.strip().splitlines()
        ok = code == 2 and len(lines) == 1 and expected in lines[0] and "Traceback" not in err + out
        if not ok:
            failures.append(f"{argv[:3]}...: exit {code}, stderr {err[-300:]!r}")
        else:
            assert len(lines[0]) < 500, lines[0]  # a 10 000-character name is not echoed
    assert not failures, "\n".join(failures)
