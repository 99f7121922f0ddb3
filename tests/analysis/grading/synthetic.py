"""A synthetic session, written independently of the grader: an arm, its streams and a buggy node.

The arm follows a handout-like dance of velocity commands through a 300 ms linear ramp per change
(the time profile of the handout's mode file), integrated at 1 kHz; joint states at 100 Hz, TF
pose samples at 15 Hz (every seventh joint state), each received a little after its stamp. The node
ticks at 10 Hz like the handout's timer and computes its two outputs per tick the way a student
writes them, one sample at a time, with the product of exponentials written out by hand and scipy's
quaternions (nothing from ``xsarm_twist.analysis.grading``): the planted pitfalls
switch parts of that computation.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.spatial.transform import Rotation

from xsarm_twist.analysis.grading.inputs import Commands, GradeInputs, JointSamples, PoseSamples, pair_outputs
from xsarm_twist.core.model import px100_model

NAMES = ("waist", "shoulder", "elbow", "wrist_angle", "gripper", "left_finger", "right_finger")
T0_NS = 1_700_000_000_000_000_000


def _hat(w):
    return np.array([[0, -w[2], w[1]], [w[2], 0, -w[0]], [-w[1], w[0], 0]])


def _exp_screw(S, theta):
    """e^[S]θ for a unit revolute screw S = (ω, v), written out (MR eq. 3.88)."""
    w, v = S[:3], S[3:]
    W = _hat(w)
    R = np.eye(3) + math.sin(theta) * W + (1 - math.cos(theta)) * W @ W
    G = np.eye(3) * theta + (1 - math.cos(theta)) * W + (theta - math.sin(theta)) * W @ W
    T = np.eye(4)
    T[:3, :3] = R
    T[:3, 3] = G @ v
    return T


def _ad(T):
    R, p = T[:3, :3], T[:3, 3]
    A = np.zeros((6, 6))
    A[:3, :3] = R
    A[3:, 3:] = R
    A[3:, :3] = _hat(p) @ R
    return A


def geometry(shoulder_height=False, units_mm=False):
    """Screw axes and M written out by hand (heights in m): the URDF's, or the course's 0.08945 m shoulder."""
    h = 0.08945 if shoulder_height else 0.0931
    S = np.array([[0, 0, 1, 0, 0, 0],
                  [0, 1, 0, -h, 0, 0],
                  [0, 1, 0, -(h + 0.1), 0, 0.035],
                  [0, 1, 0, -(h + 0.1), 0, 0.135]], dtype=float).T
    M = np.eye(4)
    M[:3, 3] = [0.248575, 0.0, h + 0.1]
    if units_mm:
        S[3:] *= 1000
        M[:3, 3] *= 1000
    return S, M


def fk_jac(q, S, M, previous_only=False):
    E = [_exp_screw(S[:, i], q[i]) for i in range(4)]
    J = np.zeros((6, 4))
    P = np.eye(4)
    for i in range(4):
        A = P if not previous_only else (E[i - 1] if i > 0 else np.eye(4))
        J[:, i] = _ad(A) @ S[:, i]
        P = P @ E[i]
    return P @ M, J


def dance_command(t):
    """The node's dance [rad/s] at t [s] after its start (handout-like, a little gentler)."""
    if t <= 1.0:
        return np.array([0.0, 0.6, -0.6, 0.0])
    if t <= 2.0:
        return np.zeros(4)
    if t <= 7.0:
        return np.array([0.3, 0.2 * math.sin(2 * math.pi * 0.4 * (t - 2)), 0.5 * math.sin(2 * math.pi * 0.5 * (t - 2)),
                         -0.3 * math.sin(2 * math.pi * 0.3 * (t - 2))])
    return np.zeros(4)


def session(planted_gt=frozenset(), planted_j=frozenset(), seed=0, duration=8.5, index_cols=(0, 2, 3, 4),
            stuck=False):
    """Simulate the arm and a node with the planted pitfalls; return its GradeInputs.

    ``joint_state_mapping`` reads the joint states by ``index_cols``, or with ``stuck`` never
    receives any (a misspelled topic: q and the measured q̇ stay at the handout's zeros).
    """
    rng = np.random.default_rng(seed)
    model = px100_model()
    dt = 0.001
    n_steps = int(duration / dt) + 1
    q = np.array([0.0, -1.1, 1.0, 0.5])
    qd = np.zeros(4)
    goal = np.zeros(4)
    ramp_from, ramp_t0 = np.zeros(4), 0.0
    truth_t, truth_q, truth_qd = [], [], []
    js_rows, tf_rows, cmd_rows, gt_rows, err_rows = [], [], [], [], []
    tick_phase = 0.031 + 0.02 * rng.random()
    next_tick = tick_phase
    node_start = None
    T_old, stamp_old = None, None
    first = True
    js_count = 0
    S_true, M_true = geometry()
    S_node, M_node = geometry("shoulder_height" in planted_j, "units_mm" in planted_j)
    for step in range(n_steps):
        t = step * dt
        # arm: velocity follows the goal through a 0.3 s linear ramp per change
        a = min(1.0, (t - ramp_t0) / 0.3)
        qd = ramp_from + (goal - ramp_from) * a
        truth_t.append(t)
        truth_q.append(q.copy())
        truth_qd.append(qd.copy())
        if step % 10 == 0:  # a joint state every 10 ms, received 1 ms later
            js_count += 1
            pos = np.concatenate([q, [0.0, 0.02, -0.02]])
            vel = np.concatenate([qd, [0.0, 0.0, 0.0]])
            js_rows.append((t, t + 0.001, pos, vel))
            if js_count % 7 == 1:  # TF at 15 Hz, received 1.5 ms after its stamp
                T, _ = fk_jac(q, S_true, M_true)
                tf_rows.append((t, t + 0.0015, T))
        if t >= next_tick - 1e-12:
            c = next_tick
            next_tick += 0.1
            if node_start is None:
                node_start = c
            tfs = [r for r in tf_rows[-2:] if r[1] <= c]
            jss = [r for r in js_rows[-2:] if r[1] <= c]
            if tfs and jss:
                stamp, _, T = tfs[-1]
                # the node's own quaternion round trip: ROS order (x, y, z, w)
                x, y, z, w = Rotation.from_matrix(T[:3, :3]).as_quat()
                if "quaternion_order" in planted_gt:
                    w, x, y, z = x, y, z, w  # the scalar-first formula fed (x, y, z, w)
                R = Rotation.from_quat([x, y, z, w]).as_matrix()
                Tn = np.eye(4)
                Tn[:3, :3] = R
                Tn[:3, 3] = T[:3, 3]
                publish = True
                if T_old is None:
                    if "first_sample" in planted_gt:
                        T_prev, dts = np.eye(4), 0.1
                    else:
                        publish = False
                else:
                    T_prev = T_old
                    dts = 0.1 if "fixed_dt" in planted_gt else stamp - stamp_old
                if publish and dts <= 0:
                    publish = False
                u = dance_command(c - node_start)
                cmd_rows.append((c + 0.0003, u.copy()))
                if publish:
                    D = (Tn - T_prev) / dts
                    if "body_twist" in planted_gt:
                        W = np.linalg.inv(Tn) @ D
                    else:
                        W = D @ np.linalg.inv(Tn)
                    gt = np.array([W[2, 1], W[0, 2], W[1, 0], W[0, 3], W[1, 3], W[2, 3]])
                    if "point_velocity" in planted_gt:
                        gt[3:] = (Tn[:3, 3] - T_prev[:3, 3]) / dts
                    if "rows_swapped" in planted_gt:
                        gt = np.concatenate([gt[3:], gt[:3]])
                    _, _, pos, vel = jss[-1]
                    if "joint_state_mapping" in planted_j and stuck:
                        qq, qv = np.zeros(4), np.zeros(4)
                    elif "joint_state_mapping" in planted_j:
                        qq, qv = pos[list(index_cols)], vel[list(index_cols)]
                    else:
                        qq, qv = pos[:4], vel[:4]
                    qdot = u if "commanded_qdot" in planted_j else qv
                    Tq, J = fk_jac(qq, S_node, M_node, previous_only="previous_joint_only" in planted_j)
                    V = J @ qdot
                    if "body_twist" in planted_j:
                        V = _ad(np.linalg.inv(Tq)) @ V
                    elif "point_velocity" in planted_j:
                        V = np.concatenate([V[:3], V[3:] + np.cross(V[:3], Tq[:3, 3])])
                    if "rows_swapped" in planted_j:
                        V = np.concatenate([V[3:], V[:3]])
                    gt_rows.append((c + 0.0002, gt))
                    err_rows.append((c + 0.0004, gt - V))
                T_old, stamp_old = Tn, stamp
                first = False
            # commands take effect when the arm receives them (0.3 ms later)
        # the arm applies the newest command received
        if cmd_rows and cmd_rows[-1][0] <= t and not np.array_equal(cmd_rows[-1][1], goal):
            ramp_from, ramp_t0 = qd.copy(), t
            goal = cmd_rows[-1][1].copy()
        q = q + qd * dt  # exact enough at 1 kHz for a ramped velocity (the truth carries the same q)
    del first

    def ns(x):
        return np.array([T0_NS + int(round(v * 1e9)) for v in x], dtype=np.int64)

    poses = PoseSamples(ns([r[1] for r in tf_rows]), ns([r[0] for r in tf_rows]), np.array([r[2] for r in tf_rows]))
    joints = JointSamples(ns([r[1] for r in js_rows]), ns([r[0] for r in js_rows]), NAMES,
                          np.array([r[2] for r in js_rows]), np.array([r[3] for r in js_rows]))
    commands = Commands(ns([r[0] for r in cmd_rows]), np.array([r[1] for r in cmd_rows]).reshape(-1, 4))
    outputs = pair_outputs(ns([r[0] for r in gt_rows]), np.array([r[1] for r in gt_rows]),
                           ns([r[0] for r in err_rows]), np.array([r[1] for r in err_rows]))
    tq = np.array(truth_q)
    tqd = np.array(truth_qd)
    inputs = GradeInputs(poses, joints, commands, outputs, ns(truth_t), tq, tqd, "simulator",
                         np.asarray(model.T_world_base, dtype=float), 1_000_000)
    return inputs
