"""Jacobian columns as screws: they are the columns of J_s, their points lie on the joint axes
(taken from the URDF joint frames, not from the screw axes), and the joints' shares add up."""

from __future__ import annotations

import json

import numpy as np
import pytest

from tests.analysis.helpers import run_cli
from xsarm_twist.analysis.columns import jacobian_columns, joint_shares
from xsarm_twist.core.kinematics import fk_space, jacobian_space
from xsarm_twist.core.model import px100_model
from xsarm_twist.core.urdf import Urdf
from xsarm_twist.resources import data_path


@pytest.fixture(scope="module")
def model():
    return px100_model()


@pytest.fixture(scope="module")
def urdf():
    return Urdf.from_file(data_path("urdf", "px100.urdf"))


def _joint_axes(urdf, model, q):
    """Origin and unit axis (base coordinates) of each moving joint at q, by walking the URDF chain."""
    T = np.eye(4)
    out = {}
    for joint in urdf.chain(model.base_frame, model.ee_frame):
        T_joint = T @ joint.T_parent_joint  # the joint frame (its origin lies on the axis)
        if joint.type != "fixed":
            out[joint.name] = (T_joint[:3, 3].copy(), T_joint[:3, :3] @ joint.axis)
            T = T @ joint.transform(q[model.index_of(joint.name)])  # T_base_child = T_base_parent T_parent_child(q)
        else:
            T = T_joint
    return out


def _configs(model, n=25, seed=3):
    rng = np.random.default_rng(seed)
    return rng.uniform(model.lower, model.upper, size=(n, model.n))


def test_columns_are_the_jacobian_columns_and_zero_pitch_screws(model):
    for q in _configs(model):
        J = jacobian_space(model, q)
        cols = jacobian_columns(model, q)
        assert [c.joint for c in cols] == list(model.joint_names)
        for i, c in enumerate(cols):
            np.testing.assert_allclose(c.column, J[:, i], atol=1e-15)
            assert c.revolute and c.pitch == 0.0
            np.testing.assert_allclose(np.linalg.norm(c.axis), 1.0, atol=1e-12)
            # v = −ω̂ × q reproduces the column from the reported point (MR §3.3.2.2)
            np.testing.assert_allclose(-np.cross(c.axis, c.point), J[3:, i], atol=1e-12)


def test_points_lie_on_the_joint_axes_of_the_urdf(model, urdf):
    for q in _configs(model):
        axes = _joint_axes(urdf, model, q)
        p_ee = fk_space(model, q)[:3, 3]
        for c in jacobian_columns(model, q):
            origin, axis = axes[c.joint]
            assert abs(abs(axis @ c.axis) - 1.0) < 1e-12  # same line direction
            assert np.linalg.norm(np.cross(c.point - origin, axis)) < 1e-12  # the point is on that line
            assert abs(c.point @ c.axis) < 1e-12  # and it is the foot of the perpendicular from the origin
            # the tool speed per unit rate is the ee point's distance from the axis
            assert c.tool_speed == pytest.approx(np.linalg.norm(np.cross(axis, p_ee - origin)), abs=1e-12)


def test_meaning_sentences(model):
    cols = jacobian_columns(model, [0.0, 0.0, 0.0, 0.0])
    assert cols[0].meaning.startswith("waist: rotates the tool about the vertical axis through the base origin;")
    assert "0.2486 m/s" in cols[0].meaning  # home: the tool point is 0.248575 m from the waist axis
    assert "(0.0000, 0.0000, 0.0931) m" in cols[1].meaning


def test_shares_add_up_to_the_twist(model):
    rng = np.random.default_rng(8)
    for q in _configs(model, 15, seed=9):
        qdot = rng.uniform(-1.0, 1.0, model.n)
        V, p_dot, shares = joint_shares(model, q, qdot)
        np.testing.assert_allclose(V, jacobian_space(model, q) @ qdot, atol=1e-15)
        np.testing.assert_allclose(sum(s.twist for s in shares), V, atol=1e-15)
        np.testing.assert_allclose(sum(s.tool_velocity for s in shares), p_dot, atol=1e-15)
        for part in ("share_angular", "share_linear", "share_tool"):
            assert sum(getattr(s, part) for s in shares) == pytest.approx(100.0, abs=1e-9)


def test_share_of_a_still_part_is_none(model):
    _, _, shares = joint_shares(model, [0, 0, 0, 0], [0, 0.5, -0.5, 0])  # ω cancels
    assert all(s.share_angular is None for s in shares)
    assert sum(s.share_tool for s in shares) == pytest.approx(100.0)


def test_columns_command(capsys):
    code, out, err = run_cli(capsys, "columns", "--q", 0.1, -0.5, 0.3, 0.2, "--qdot", 0.3, 0.5, -0.4, 0.1, "--json")
    assert code == 0 and err == ""
    r = json.loads(out)
    J = jacobian_space(px100_model(), [0.1, -0.5, 0.3, 0.2])
    np.testing.assert_allclose(np.array([c["column"] for c in r["columns"]]).T, J, atol=1e-15)
    np.testing.assert_allclose(np.sum([s["twist"] for s in r["shares"]], axis=0), r["V_space"], atol=1e-15)
    assert all(c["pitch"] == 0.0 and len(c["point"]) == 3 for c in r["columns"])
    code, out, _ = run_cli(capsys, "columns", "--q", 0, 0, 0, 0)
    assert code == 0 and "waist: rotates the tool about the vertical axis" in out and "of |w|" not in out
    code, out, _ = run_cli(capsys, "columns", "--q", 0, 0, 0, 0, "--qdot", 1, 0, 0, 0)
    assert code == 0 and "+100.0%" in out
    code, _, err = run_cli(capsys, "columns", "--q", 0, 0, 0)
    assert code == 2 and "needs 4 values" in err and err.count("\n") == 1


# ------------------------------------------------------------------ resolved rate (--twist)


def test_resolve_twist_shares_add_up_to_the_achieved_task_velocity(model):
    from xsarm_twist.analysis.columns import resolve_twist
    from xsarm_twist.core.resolved_rate import task_jacobian

    rng = np.random.default_rng(12)
    for q in _configs(model, 15, seed=13):
        xdot = np.append(rng.uniform(-0.03, 0.03, 3), rng.uniform(-0.3, 0.3))
        for frame in ("world", "ee"):
            r = resolve_twist(model, q, xdot, frame)
            J = task_jacobian(model, q, frame)
            np.testing.assert_array_equal(r.J_task, J)
            np.testing.assert_allclose(sum(s.contribution for s in r.shares), r.solution.task_velocity_achieved,
                                       atol=1e-15)
            assert sum(s.share_point for s in r.shares) == pytest.approx(100.0, abs=1e-9)
            assert sum(s.share_pitch for s in r.shares) == pytest.approx(100.0, abs=1e-9)
            if r.solution.damping == 0.0:  # the exact inverse: np.linalg.solve is the oracle
                np.testing.assert_allclose([s.qdot for s in r.shares], np.linalg.solve(J, xdot), rtol=1e-9, atol=1e-12)


def test_columns_twist_command(capsys, model):
    from xsarm_twist.core.kinematics import elbow_singular_angle, fk_space
    from xsarm_twist.core.resolved_rate import task_jacobian

    q = [0.0, -0.6, 0.6, 0.6]
    code, out, err = run_cli(capsys, "columns", "--q", *q, "--twist", 0, 0.02, 0, 0, "--json")
    assert code == 0 and err == ""
    r = json.loads(out)["resolve"]
    np.testing.assert_allclose(r["qdot"], np.linalg.solve(task_jacobian(model, q), [0, 0.02, 0, 0]), atol=1e-12)
    np.testing.assert_allclose(r["achieved"], [0, 0.02, 0, 0], atol=1e-12)
    assert r["damping"] == 0.0 and r["frame"] == "world"
    # the chosen q̇ is also split into the twist shares of the columns view
    np.testing.assert_allclose(json.loads(out)["qdot"], r["qdot"], atol=0)
    # only the waist turns: 0.02 m/s over the point's 0.1662 m from the waist axis
    assert r["shares"][0]["share_point"] == pytest.approx(100.0)
    assert r["qdot"][0] == pytest.approx(0.02 / fk_space(model, q)[0, 3], rel=1e-12)

    # ee frame: along the gripper's x axis = along R_world_ee[:, 0] in world
    code, out, _ = run_cli(capsys, "columns", "--q", *q, "--twist", 0.02, 0, 0, 0, "--frame", "ee", "--json")
    r_ee = json.loads(out)["resolve"]
    R = fk_space(model, q)[:3, :3]
    np.testing.assert_allclose(task_jacobian(model, q) @ r_ee["qdot"], np.append(0.02 * R[:, 0], 0.0), atol=1e-12)

    # near the straight arm: damped, and the residual says what was given up
    q_s = [0.0, 0.3, elbow_singular_angle(model) + 0.03, 0.2]
    code, out, _ = run_cli(capsys, "columns", "--q", *q_s, "--twist", 0.02, 0, 0, 0, "--frame", "ee")
    assert code == 0 and "damping lambda = " in out and "near a singularity" in out
    code, out, _ = run_cli(capsys, "columns", "--q", *q, "--twist", 0, 0.02, 0, 0)
    assert code == 0 and "no damping" in out and "Resolved rate at q" in out and "+100.0%" in out

    code, _, err = run_cli(capsys, "columns", "--q", *q, "--twist", 0, 0.02, 0)
    assert code == 2 and "--twist" in err
    code, _, err = run_cli(capsys, "columns", "--q", *q, "--twist", 0, 0.02, 0, 0, "--qdot", 0, 0, 0, 0)
    assert code == 2 and "not allowed with argument" in err
    code, _, err = run_cli(capsys, "columns", "--q", *q, "--twist", 0, 0.02, 0, 0, "--frame", "base")
    assert code == 2 and "invalid choice: 'base'" in err


def test_columns_into_a_closed_pipe_ends_quietly():
    """`xsarm-twist columns | head -1`: no BrokenPipeError traceback, exit status 0.

    The reading end is closed before the command writes anything, so its first write meets a
    closed pipe whatever the output's size (what head does once it has its lines).
    """
    import os
    import subprocess
    import sys

    read_end, write_end = os.pipe()
    os.close(read_end)
    try:
        proc = subprocess.run([sys.executable, "-m", "xsarm_twist.cli", "columns", "--q", "0", "0.1", "0.2", "0.3",
                               "--qdot", "0.1", "0.2", "0.3", "0.4"], stdout=write_end, stderr=subprocess.PIPE,
                              timeout=60)
    finally:
        os.close(write_end)
    err = proc.stderr.decode()
    assert proc.returncode == 0, err
    assert "Traceback" not in err and "BrokenPipe" not in err
