"""Every bad command-line value: one line on stderr, exit status 2, no traceback, nothing started.

The cases are the issue's: values that used to raise a traceback (``--margin nan``, output paths
that are files, directories or under /proc, config files of the wrong kind) or that were accepted
silently (negative, NaN and huge rates and durations). They run in-process through
``xsarm_twist.cli.main`` (argparse rejects them before any node starts), and a few as real
subprocesses, as a user would.
"""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

from xsarm_twist.cli import build_parser, main

ROOT = Path(__file__).resolve().parents[1]
CONFIG = ROOT / "config"

pytestmark = pytest.mark.timeout(120)


def _run(capsys, argv) -> tuple[int, str, str]:
    try:
        code = main([str(a) for a in argv])
    except SystemExit as exc:
        code = exc.code
    out, err = capsys.readouterr()
    return code, out, err


def _bad_cases(tmp: Path) -> list[tuple[str, list]]:
    a_file = tmp / "a_file.txt"
    a_file.write_text("x\n")
    recording = tmp / "run.mcap"
    recording.write_bytes(b"")
    return [
        # tracebacks before
        ("--margin", ["dance", "--check", "--margin", "nan"]),
        ("--margin", ["dance", "--check", "--margin", "-1"]),
        ("--margin", ["dance", "--check", "--margin", "inf"]),
        ("--out", ["record", "--out", tmp]),
        ("--out", ["record", "--out", "/proc/xsarm_twist_test/run"]),
        ("--out", ["record", "--out", tmp / "bag" / "run.mcap"]),  # the bag is a folder
        ("--out", ["analyze", recording, "--out", a_file]),
        ("--out", ["demo", "--out", a_file]),
        ("--out", ["singularities", "--out", "/proc/xsarm_twist_test"]),
        ("--motor-config", ["sim", "--motor-config", CONFIG / "modes_velocity.yaml"]),
        ("--mode-config", ["sim", "--mode-config", CONFIG / "px100.yaml"]),
        ("--mode-config", ["sim", "--mode-config", a_file]),
        # accepted silently before
        ("--rate", ["sim", "--rate", "-1"]),
        ("--rate", ["sim", "--rate", "nan"]),
        ("--rate", ["sim", "--rate", "1e12"]),
        ("--tf-rate", ["sim", "--tf-rate", "-1"]),
        ("--duration", ["sim", "--duration", "nan"]),
        ("--duration", ["sim", "--duration", "-1"]),
        ("--rate", ["demo", "--rate", "1e9"]),
        ("--rate", ["demo", "--rate", "nan"]),
        ("--rate", ["demo", "--rate", "-5"]),
        ("--tf-rate", ["demo", "--tf-rate", "nan"]),
        ("--tf-rate", ["demo", "--tf-rate", "-1"]),
        ("--duration", ["sweep", "--duration", "1e9"]),
        ("--duration", ["record", "--duration", "inf"]),
        ("--robot", ["monitor", "--robot", "a-b"]),
        ("--robot", ["record", "--robot", "9x"]),
        ("--robot", ["dance", "--robot", "a b"]),
        ("--grid", ["singularities", "--grid", "1"]),
        # wrong input files
        ("argument RUN", ["analyze", tmp / "missing.mcap"]),
        ("--dance", ["demo", "--dance", tmp / "missing.yaml"]),
        ("--dance", ["singularities", "--no-plot", "--dance", tmp / "missing.yaml"]),
    ]


def test_every_bad_value_is_one_line_and_exit_2(capsys, tmp_path):
    cases = _bad_cases(tmp_path)
    before = sorted(tmp_path.rglob("*"))
    for option, argv in cases:
        code, out, err = _run(capsys, argv)
        label = " ".join(map(str, argv))
        assert code == 2, (label, code, err)
        assert "Traceback" not in err and out == "", label
        assert err.count("\n") == 1 and err.endswith("\n"), (label, err)
        assert err.startswith(f"xsarm-twist {argv[0]}: error: "), (label, err)
        assert option in err, (label, err)
    assert sorted(tmp_path.rglob("*")) == before  # a refused command leaves nothing behind


def test_nothing_is_created_by_a_refused_command(capsys, tmp_path):
    target = tmp_path / "new" / "dir"
    code, _, _ = _run(capsys, ["demo", "--out", target, "--rate", "nan"])
    assert code == 2 and not (tmp_path / "new").exists()
    code, _, _ = _run(capsys, ["record", "--out", tmp_path / "r", "--duration", "-1"])
    assert code == 2 and not (tmp_path / "r").exists()


def test_good_values_still_parse(tmp_path):
    parser = build_parser()
    a = parser.parse_args(["sim", "--rate", "100", "--tf-rate", "20", "--duration", "5"])
    assert (a.rate, a.tf_rate, a.duration) == (100.0, 20.0, 5.0)
    a = parser.parse_args(["demo", "--rate", "1000", "--out", str(tmp_path / "not" / "yet")])
    assert a.rate == 1000.0 and not (tmp_path / "not").exists()  # checked, not created
    a = parser.parse_args(["dance", "--check", "--margin", "0"])
    assert a.margin == 0.0
    empty = tmp_path / "empty"
    empty.mkdir()
    a = parser.parse_args(["record", "--out", str(empty), "--duration", "0.5"])
    assert a.duration == 0.5 and not any(empty.iterdir())  # an empty folder may become the bag
    a = parser.parse_args(["record", "--out", str(tmp_path / "sub" / "new")])
    assert not (tmp_path / "sub").exists()  # checked, not created
    a = parser.parse_args(["sweep", "--duration", "60"])
    assert a.duration == 60.0


def test_wrong_config_file_names_file_and_key(capsys):
    code, _, err = _run(capsys, ["sim", "--motor-config", CONFIG / "modes_velocity.yaml"])
    assert code == 2 and "modes_velocity.yaml: port: required key is missing" in err
    code, _, err = _run(capsys, ["sim", "--mode-config", CONFIG / "px100.yaml"])
    assert code == 2 and "px100.yaml: joint_order: unknown key" in err


def test_bad_dance_file_for_demo_is_one_line_before_any_node(capsys, tmp_path):
    bad = tmp_path / "bad.yaml"
    bad.write_text("joints: [waist]\nsegments: [{until: 1, velocity: [sqrt(t - 5)]}]\n")
    code, out, err = _run(capsys, ["demo", "--fast", "--dance", bad, "--out", tmp_path / "out"])
    assert code == 2 and out == "" and err.count("\n") == 1, err
    assert err.startswith(f"xsarm-twist demo: error: argument --dance: {bad}: segment 0")
    assert not (tmp_path / "out").exists()


def test_bad_dance_file_for_singularities_is_exit_2(capsys, tmp_path):
    bomb = tmp_path / "bomb.yaml"
    bomb.write_text("a: &a [1,1,1,1,1,1,1,1,1,1]\n" + "".join(
        f"{chr(98 + k)}: &{chr(98 + k)} [" + ",".join([f"*{chr(97 + k)}"] * 10) + "]\n" for k in range(8)))
    code, _, err = _run(capsys, ["singularities", "--no-plot", "--dance", bomb])
    assert code == 2 and err.count("\n") == 1 and "nodes" in err


@pytest.mark.parametrize("argv", [
    ["sim", "--rate", "nan"],
    ["dance", "--check", "--margin", "-1"],
    ["record", "--out", "/proc/xsarm_twist_test"],
])
def test_as_a_user_runs_it(argv, tmp_path):
    env = {**os.environ, "PYTHONPATH": str(ROOT), "ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST"}
    proc = subprocess.run([sys.executable, "-m", "xsarm_twist.cli", *argv], capture_output=True, text=True,
                          timeout=60, env=env, cwd=tmp_path)
    assert proc.returncode == 2, proc.stderr
    assert proc.stdout == "" and "Traceback" not in proc.stderr
    assert proc.stderr.count("\n") == 1 and proc.stderr.startswith(f"xsarm-twist {argv[0]}: error: argument ")
