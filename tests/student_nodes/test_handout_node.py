"""A student's node in the handout's shape runs unchanged against ``xsarm-twist sim``.

``handout_node.py`` is a separate process, as a student would run it (``python handout_node.py``),
importing tf2_ros, interbotix_xs_msgs and the rest from the venv. Against the simulator in real
time, and against ``sim --fast`` with ``use_sim_time:=true``, it must dance the arm, publish
``/end_eff_vel`` and ``/vel_err`` with a small error, and stop the arm when it is interrupted
mid-dance (the hardware profile keeps the last velocity goal forever, so a node that did not send
zeros would leave the waist turning).
"""

from __future__ import annotations

import contextlib
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from geometry_msgs.msg import Twist
from sensor_msgs.msg import JointState

from ..ros.helpers import Probe, cli, process, ros_context, spinning_nodes

NODE = Path(__file__).with_name("handout_node.py")

#: Relative RMS error |J q_dot - V_tf| / |V_tf| allowed. The servos report velocities in 0.229 rpm
#: (0.024 rad/s) steps, against the dance's joint speeds of about 0.5 rad/s, and the node differences
#: poses 50-120 ms apart: a clean node stays near 2-3 % (measured); the handout's own blanks give 40 %.
REL_ERROR_LIMIT = 0.10
#: A joint at rest reports at most one velocity step (0.024 rad/s).
AT_REST_RAD_S = 0.03


def stamp_s(msg) -> float:
    return msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9


def wait_for(predicate, wall_s: float, what: str, proc=None) -> None:
    deadline = time.monotonic() + wall_s
    while time.monotonic() < deadline:
        if predicate():
            return
        if proc is not None and proc.poll() is not None:
            pytest.fail(f"{what}: the node exited early with status {proc.returncode}")
        time.sleep(0.05)
    pytest.fail(f"timed out after {wall_s:g} s waiting for {what}")


@contextlib.contextmanager
def student_node(args: list[str], log_path: Path):
    """The handout node in a process group of its own, its output in a file; killed by pid at the end."""
    with log_path.open("w") as log:
        proc = subprocess.Popen([sys.executable, str(NODE), *args], stdout=log, stderr=subprocess.STDOUT,
                                start_new_session=True, env=dict(os.environ))
        try:
            yield proc
        finally:
            if proc.poll() is None:
                with contextlib.suppress(ProcessLookupError):
                    os.killpg(proc.pid, signal.SIGKILL)
                proc.wait(timeout=10)


def twist_rows(msgs) -> np.ndarray:
    return np.array([[m.angular.x, m.angular.y, m.angular.z, m.linear.x, m.linear.y, m.linear.z] for m in msgs])


def relative_rms(err: np.ndarray, ref: np.ndarray) -> float:
    return float(np.sqrt((err ** 2).sum(1).mean()) / np.sqrt((ref ** 2).sum(1).mean()))


def run_handout_node(tmp_path: Path, fast: bool) -> None:
    sim_args = ["sim", "--fast"] if fast else ["sim"]
    node_args = ["--ros-args", "-p", "use_sim_time:=true"] if fast else []
    with ros_context() as ctx, process(cli(*sim_args)) as sim:
        probe = Probe("handout_probe", context=ctx)
        probe.watch(JointState, "/px100/joint_states", qos=100)
        probe.watch(Twist, "/end_eff_vel", qos=100)
        probe.watch(Twist, "/vel_err", qos=100)
        js = probe.received["/px100/joint_states"]
        with spinning_nodes(ctx, [probe]):
            wait_for(lambda: len(js) > 0, 60, "the simulator's joint states")
            start = {n: p for n, p in zip(js[-1].name, js[-1].position)}
            with student_node(node_args, tmp_path / "node.log") as node:
                # the dance phase: the waist turns at 0.3 rad/s from 3 s after the node's first transform
                def waist_speed() -> float:
                    m = js[-1]
                    return abs(m.velocity[m.name.index("waist")]) if m.velocity else 0.0

                wait_for(lambda: waist_speed() > 0.2, 90, "the dance (waist turning)", node)
                t_dance = stamp_s(js[-1])
                # (the probe discovers the node over DDS in wall time, the fast clock runs ahead of it)
                wait_for(lambda: stamp_s(js[-1]) > t_dance + 1.5 and len(probe.received["/vel_err"]) >= 20
                         and len(probe.received["/end_eff_vel"]) >= 20,
                         60, "1.5 s of dance and 20 messages on /end_eff_vel and /vel_err", node)
                assert waist_speed() > 0.2, "the dance (7 s) ended before the probe had heard 20 messages of each"
                twists = list(probe.received["/end_eff_vel"])
                errors = list(probe.received["/vel_err"])
                moved = {n: p for n, p in zip(js[-1].name, js[-1].position)}
                # interrupted mid-dance, as Ctrl-C would
                os.killpg(node.pid, signal.SIGINT)
                node.wait(timeout=20)
                assert node.returncode == 0, (tmp_path / "node.log").read_text()[-2000:]
            t_stop = stamp_s(js[-1])
            wait_for(lambda: stamp_s(js[-1]) > t_stop + 1.0, 30, "1 s of joint states after the node ended")
            after = js[-1]
        assert sim.poll() is None, "the simulator died"

    # it danced the arm: the stretch raised the shoulder (1 rad/s for 1 s, less the 0.3 s ramp; on the
    # fast clock the node's commands reach the arm late by a varying amount, so the stretch can be
    # shorter), the dance turned the waist
    assert abs(moved["shoulder"] - start["shoulder"]) > 0.2
    assert abs(moved["waist"] - start["waist"]) > 0.3
    # and published both twists, the measured one clearly moving
    assert len(twists) >= 20 and len(errors) >= 20, (len(twists), len(errors))
    V = twist_rows(twists)
    E = twist_rows(errors)
    assert np.abs(V[:, :3]).max() > 0.2 and np.abs(V[:, 3:]).max() > 0.02
    assert np.isfinite(E).all()
    rel_w = relative_rms(E[:, :3], V[:, :3])
    rel_v = relative_rms(E[:, 3:], V[:, 3:])
    assert rel_w < REL_ERROR_LIMIT and rel_v < REL_ERROR_LIMIT, (rel_w, rel_v)
    # it left the arm at rest: zeros were sent before it ended
    speeds = dict(zip(after.name, np.abs(after.velocity)))
    assert max(speeds[j] for j in ("waist", "shoulder", "elbow", "wrist_angle")) < AT_REST_RAD_S, speeds


@pytest.mark.timeout(240)
def test_handout_node_against_the_simulator_in_real_time(tmp_path):
    run_handout_node(tmp_path, fast=False)


@pytest.mark.timeout(240)
def test_handout_node_against_the_fast_simulator_on_sim_time(tmp_path):
    run_handout_node(tmp_path, fast=True)
