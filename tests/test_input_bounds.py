"""Issue 19, point 5, the small doors: a URDF of 30 000 links in linear time, ``1e-9`` in a dance
file read as a number, control characters from a dance never reaching the terminal raw, and the
headline ratio only between errors above the numerical floor.

Time is the process's CPU time (``resource``), memory Python's allocation peak (``tracemalloc``).
"""

from __future__ import annotations

import resource
import tracemalloc

import pytest

from xsarm_twist.analysis.evaluate import NUMERICAL_FLOOR, improvement
from xsarm_twist.cli import main
from xsarm_twist.core.dance import parse_dance_text
from xsarm_twist.core.urdf import Urdf

pytestmark = pytest.mark.timeout(120)


def _cpu_s() -> float:
    r = resource.getrusage(resource.RUSAGE_SELF)
    return r.ru_utime + r.ru_stime


def _chain_urdf(n: int) -> str:
    links = "".join(f'<link name="l{i}"/>' for i in range(n + 1))
    joints = "".join(f'<joint name="j{i}" type="fixed"><parent link="l{i}"/><child link="l{i + 1}"/></joint>'
                     for i in range(n))
    return f'<robot name="long">{links}{joints}</robot>'


def _parse_cost(n: int) -> tuple[float, int]:
    xml = _chain_urdf(n)
    tracemalloc.start()
    cpu = _cpu_s()
    try:
        urdf = Urdf.from_string(xml)
        _, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    assert len(urdf.links) == n + 1 and urdf.root == "l0"
    return _cpu_s() - cpu, peak


def test_a_30000_link_urdf_is_read_in_linear_time_and_memory():
    """Issue 19: 7.9 s, quadratic (a list searched for each new link)."""
    small_cpu, small_peak = _parse_cost(3000)
    big_cpu, big_peak = _parse_cost(30_000)
    # ten times the links: about ten times the cost (quadratic would be a hundred)
    assert big_cpu < 30 * max(small_cpu, 0.01) and big_cpu < 10.0
    assert big_peak < 30 * small_peak and big_peak < 256 * 2**20


@pytest.mark.parametrize("text, value", [("1e-9", 1e-9), ("2E3", 2000.0), ("-.5e-3", -5e-4), ("1.0e-9", 1e-9)])
def test_an_exponent_without_a_dot_is_a_number_in_a_dance(text, value):
    """YAML 1.1 reads 1e-9 as a string; a dance that writes it was refused as 'not a number'."""
    d = parse_dance_text(f"joints: [waist]\nsegments:\n  - {{duration: 1.0, velocity: [{text}]}}\n")
    from xsarm_twist.core.dance.player import DancePlayer

    assert DancePlayer(d).command(0, [0.0]).qdot[0] == pytest.approx(value, rel=1e-15)


def test_control_characters_in_a_dance_never_reach_the_terminal_raw(tmp_path, capsys):
    dance = tmp_path / "evil.yaml"
    dance.write_text('name: "evil\\e]0;pwned\\a\\0 \\e[2J"\njoints: [waist, shoulder, elbow, wrist_angle]\n'
                     'segments:\n  - {name: "s\\e[31mred\\x9b", duration: 1.0, velocity: [9.0, 0, 0, 0]}\n')
    code = main(["dance", "--check", str(dance)])
    out, err = capsys.readouterr()
    assert code in (1, 2)  # refused: 9 rad/s is above the limit; the name is in the message
    text = out + err
    assert "evil" in text and "\\x1b" in text
    assert not any(ord(c) < 0x20 and c not in "\n\t" or 0x7f <= ord(c) < 0xa0 for c in text)


def test_the_headline_ratio_needs_both_errors_above_the_numerical_floor():
    """Issue 19: a waist-only dance printed '64014328678468× (ω) and 0× (v) more accurate'."""
    assert improvement(0.42, 0.0004) == pytest.approx(1050.0)
    assert improvement(0.42, 6.6e-15) is None and improvement(0.0, 0.1) is None
    assert improvement(float("nan"), 0.1) is None and improvement(NUMERICAL_FLOOR / 2, 0.1) is None


def test_a_300_kb_segment_name_is_refused_in_one_short_line():
    """Issue 19: a legal dance with a 300 KB segment name made `demo --fast` take 91 s."""
    from xsarm_twist.core.dance.model import DanceError
    from xsarm_twist.core.dance.parsing import MAX_NAME_CHARS

    cpu = _cpu_s()
    with pytest.raises(DanceError, match="MAX_NAME_CHARS") as err:
        parse_dance_text("joints: [waist]\nsegments:\n  - {name: " + "wave " * 60_000 + ", duration: 1.0, "
                         "velocity: [0.1]}\n", "long.yaml")
    assert len(str(err.value)) < 300 and _cpu_s() - cpu < 5.0
    assert parse_dance_text(f"name: {'n' * MAX_NAME_CHARS}\njoints: [waist]\nsegments:\n"
                            "  - {duration: 1.0, velocity: [0.1]}\n").name == "n" * MAX_NAME_CHARS


def test_node_warnings_escape_control_characters_from_topics():
    """A TF frame id with ESC, quoted in the monitor's 'TF ignored' warning, is logged escaped."""
    from xsarm_twist.ros.node_utils import Throttle

    logged = []

    class _Node:
        def get_logger(self):
            return type("L", (), {"warning": staticmethod(logged.append)})()

    Throttle(_Node()).warn("tf", "TF ignored: evil\x1b]0;x\x07 -> px100/base_link\x00")
    assert logged == ["TF ignored: evil\\x1b]0;x\\x07 -> px100/base_link\\x00"]
