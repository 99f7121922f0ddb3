"""What a student's node saw and sent, as arrays: the inputs of every hypothesis (no ROS).

:class:`GradeInputs` holds, on the recorder's clock (log time, the instant each message reached
the recorder, which is the only clock an unstamped ``geometry_msgs/Twist`` has):

- the TF pose samples of ``world ← <robot>/ee_gripper_link`` (log time, stamp, 4×4 pose), one per
  ``/tf`` message that moved the chain: the poses a node's ``lookup_transform`` could return;
- the joint states as the driver published them (every column, by name), the node's ``q`` and ``q̇``;
- the arm-group commands the node sent (``/<robot>/commands/joint_group``, group ``arm``);
- the node's two outputs, ``/end_eff_vel`` and ``/vel_err``, paired message by message;
- the arm's joint truth: the simulator's own unquantised joint states when the recording has them
  (``xsarm-twist grade`` records them), else our best estimate from the joint states.

:func:`inputs_from_recording` builds it from an :class:`~xsarm_twist.analysis.recording.Recording`;
tests build it directly from synthetic arrays.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from xsarm_twist.core import contract
from xsarm_twist.core.model import RobotModel, px100_model
from xsarm_twist.core.tf_graph import TfGraph

__all__ = ["PoseSamples", "JointSamples", "Commands", "Outputs", "GradeInputs", "GradeError", "inputs_from_recording",
           "pair_outputs"]


class GradeError(ValueError):
    """A recording or a session that cannot be graded; the message says why in one sentence."""


def _check(name: str, a: np.ndarray, shape: tuple) -> np.ndarray:
    a = np.asarray(a)
    if a.ndim != len(shape) or any(s is not None and s != d for s, d in zip(shape, a.shape)):
        raise ValueError(f"{name} must have shape {tuple('N' if s is None else s for s in shape)}, got {a.shape}")
    return a


@dataclass(frozen=True)
class PoseSamples:
    """TF samples of ``world ← ee``, in log order with increasing stamps.

    Attributes:
        log_ns: Reception times [ns], shape (N,).
        stamp_ns: Header stamps [ns], shape (N,).
        T_world_ee: Poses [m], shape (N, 4, 4).
    """

    log_ns: np.ndarray
    stamp_ns: np.ndarray
    T_world_ee: np.ndarray

    def __post_init__(self):
        n = _check("log_ns", self.log_ns, (None,)).shape[0]
        _check("stamp_ns", self.stamp_ns, (n,))
        _check("T_world_ee", self.T_world_ee, (n, 4, 4))

    def __len__(self) -> int:
        return int(self.log_ns.shape[0])


@dataclass(frozen=True)
class JointSamples:
    """Joint states (every column, in the message's name order), in log order.

    Attributes:
        log_ns: Reception times [ns], shape (N,).
        stamp_ns: Header stamps [ns], shape (N,).
        names: Column names.
        position: [rad], shape (N, m).
        velocity: [rad/s], shape (N, m), or None when the messages carry none.
    """

    log_ns: np.ndarray
    stamp_ns: np.ndarray
    names: tuple[str, ...]
    position: np.ndarray
    velocity: np.ndarray | None

    def __post_init__(self):
        n = _check("log_ns", self.log_ns, (None,)).shape[0]
        _check("stamp_ns", self.stamp_ns, (n,))
        _check("position", self.position, (n, len(self.names)))
        if self.velocity is not None:
            _check("velocity", self.velocity, (n, len(self.names)))

    def __len__(self) -> int:
        return int(self.log_ns.shape[0])

    def columns(self, names) -> list[int]:
        """Column indices of ``names``; GradeError naming the missing ones."""
        missing = [n for n in names if n not in self.names]
        if missing:
            raise GradeError(f"the joint states lack joints {missing} (they have {list(self.names)})")
        return [self.names.index(n) for n in names]


@dataclass(frozen=True)
class Commands:
    """The arm-group velocity commands the node sent [rad/s], in log order (model joint order)."""

    log_ns: np.ndarray
    cmd: np.ndarray

    def __len__(self) -> int:
        return int(self.log_ns.shape[0])


@dataclass(frozen=True)
class Outputs:
    """The node's two outputs, paired: message k of ``/end_eff_vel`` with the ``/vel_err`` of its tick.

    Attributes:
        gt_log_ns: Reception times of ``/end_eff_vel`` [ns], shape (K,).
        gt: Its twists, (ω, v) as the message's (angular, linear), shape (K, 6).
        err_log_ns: Reception times of the paired ``/vel_err`` [ns], shape (K,) (the ``/end_eff_vel``
            time where it has none).
        err: Its twists, shape (K, 6); NaN where a tick has no ``/vel_err``.
    """

    gt_log_ns: np.ndarray
    gt: np.ndarray
    err_log_ns: np.ndarray
    err: np.ndarray

    def __len__(self) -> int:
        return int(self.gt_log_ns.shape[0])

    @property
    def jacobian(self) -> np.ndarray:
        """The node's Jacobian twist, ``/end_eff_vel − /vel_err`` (the handout's definition of the error)."""
        return self.gt - self.err


@dataclass(frozen=True)
class GradeInputs:
    """Everything a hypothesis is evaluated on (see the module docstring).

    Attributes:
        poses: TF samples of the watched chain.
        joints: The joint states as published.
        commands: The arm-group commands the node sent.
        outputs: The node's paired outputs.
        truth_ns: Instants of the joint truth [ns] (stamps on the joint states' clock), shape (M,).
        truth_q: Joint truth positions in the model's joint order [rad], shape (M, n).
        truth_qdot: Joint truth velocities [rad/s], shape (M, n).
        truth_source: ``simulator`` (its own unquantised state) or ``joint_states`` (estimated).
        T_world_base: Fixed pose of the base in world, shape (4, 4).
        clock_offset_ns: Log time minus stamp of the joint states (median) [ns]: maps stamps onto
            the log clock.
    """

    poses: PoseSamples
    joints: JointSamples
    commands: Commands
    outputs: Outputs
    truth_ns: np.ndarray
    truth_q: np.ndarray
    truth_qdot: np.ndarray
    truth_source: str
    T_world_base: np.ndarray
    clock_offset_ns: int = 0


def pair_outputs(gt_log: np.ndarray, gt: np.ndarray, err_log: np.ndarray, err: np.ndarray) -> Outputs:
    """Pair each ``/end_eff_vel`` with the ``/vel_err`` its node published in the same tick.

    A tick publishes the ground truth first and the error after it (the handout's order), so the
    error of tick k is the first one received at or after ground truth k and before ground truth
    k + 1; when none is (or the node publishes in the other order), the nearest one in time.
    """
    gt_log = np.asarray(gt_log, dtype=np.int64)
    err_log = np.asarray(err_log, dtype=np.int64)
    K = gt_log.shape[0]
    out_log = gt_log.copy()
    out = np.full((K, 6), np.nan)
    if err_log.shape[0]:
        nxt = np.append(gt_log[1:], np.iinfo(np.int64).max)
        j = np.searchsorted(err_log, gt_log, side="left")
        for k in range(K):
            i = j[k]
            if i < err_log.shape[0] and err_log[i] < nxt[k]:
                pick = i
            else:  # the nearest one
                cands = [c for c in (i - 1, i) if 0 <= c < err_log.shape[0]]
                pick = min(cands, key=lambda c: abs(int(err_log[c]) - int(gt_log[k])))
            out_log[k] = err_log[pick]
            out[k] = err[pick]
    return Outputs(gt_log, np.asarray(gt, dtype=float).reshape(K, 6), out_log, out)


def _ee_poses(rec, model: RobotModel) -> PoseSamples:
    ee = contract.ee_frame(rec.robot)
    graph = TfGraph()
    for _, items in rec.tf_static:
        graph.set_transforms(items, static=True, now_ns=max((it.stamp_ns for it in items), default=0))
    logs, stamps, poses = [], [], []
    for log, items in sorted(rec.tf, key=lambda e: e[0]):
        if not items:
            continue
        stamp = max(it.stamp_ns for it in items)
        graph.set_transforms(items, now_ns=stamp)
        try:
            T = graph.lookup(contract.WORLD_FRAME, ee, stamp)
        except Exception:  # another frame's message, or before the chain is complete
            continue
        if stamps and stamp <= stamps[-1]:
            continue
        logs.append(int(log))
        stamps.append(int(stamp))
        poses.append(T)
    if not poses:
        raise GradeError(f"no TF sample of {contract.WORLD_FRAME} <- {ee} in the recording (/tf and /tf_static)")
    return PoseSamples(np.array(logs, dtype=np.int64), np.array(stamps, dtype=np.int64), np.array(poses))


def _truth_from_joint_states(js: JointSamples, cols: list[int]):
    """Our best estimate of the arm's joint motion from its joint states: positions at their stamps,
    velocities by central differences of the positions over about 40 ms (shorter at the ends)."""
    t = js.stamp_ns.astype(np.int64)
    q = js.position[:, cols]
    keep = np.concatenate([[True], np.diff(t) > 0]) & np.all(np.isfinite(q), axis=1)
    t, q = t[keep], q[keep]
    if t.shape[0] < 2:
        raise GradeError(f"only {t.shape[0]} usable joint states: the arm's motion cannot be estimated")
    ts = (t - t[0]) * 1e-9
    # central differences over about 40 ms (two samples each side at 100 Hz): the positions of a real
    # arm come in 4096 ticks a turn, and one-sample differences of them are mostly quantisation
    med = float(np.median(np.diff(ts)))
    h = max(1, int(round(0.02 / med))) if med > 0 else 1
    qdot = np.empty_like(q)
    for i in range(q.shape[0]):
        a, b = max(0, i - h), min(q.shape[0] - 1, i + h)
        qdot[i] = (q[b] - q[a]) / (ts[b] - ts[a])
    return t, q, qdot


def inputs_from_recording(rec, model: RobotModel | None = None) -> GradeInputs:
    """The :class:`GradeInputs` of a recording (a bag of a student's session).

    Raises:
        GradeError: No TF samples of the chain, no joint states of the arm's joints, or no
            ``/end_eff_vel``; the message names what is missing.
    """
    model = model or px100_model()
    js_rec = rec.joint_states
    if len(js_rec) == 0:
        raise GradeError(f"no /{rec.robot}/joint_states in the recording")
    joints = JointSamples(js_rec.log_ns, js_rec.stamps_ns, tuple(js_rec.names), js_rec.position, js_rec.velocity)
    cols = joints.columns(model.joint_names)
    poses = _ee_poses(rec, model)
    n = model.n
    rows = [(log, cmd) for log, name, cmd in rec.joint_commands if name == contract.ARM_GROUP and len(cmd) == n]
    commands = Commands(np.array([r[0] for r in rows], dtype=np.int64),
                        np.array([r[1] for r in rows], dtype=float).reshape(len(rows), n))
    gt = rec.monitor.get("end_eff_vel")
    if gt is None or len(gt) == 0:
        raise GradeError("no /end_eff_vel messages in the recording")
    er = rec.monitor.get("vel_err")
    outputs = pair_outputs(gt.log_ns, gt.V, er.log_ns if er is not None else np.zeros(0, np.int64),
                           er.V if er is not None else np.zeros((0, 6)))
    truth = rec.joint_truth
    if truth is not None and len(truth) >= 2 and all(nm in truth.names for nm in model.joint_names) \
            and truth.velocity is not None:
        idx = [truth.names.index(nm) for nm in model.joint_names]
        t_ns, tq, tqd = truth.stamps_ns.astype(np.int64), truth.position[:, idx], truth.velocity[:, idx]
        keep = np.concatenate([[True], np.diff(t_ns) > 0])
        t_ns, tq, tqd = t_ns[keep], tq[keep], tqd[keep]
        source = "simulator"
    else:
        t_ns, tq, tqd = _truth_from_joint_states(joints, cols)
        source = "joint_states"
    offset = int(np.median(joints.log_ns - joints.stamp_ns))
    return GradeInputs(poses, joints, commands, outputs, t_ns, tq, tqd, source,
                       np.asarray(model.T_world_base, dtype=float), offset)
