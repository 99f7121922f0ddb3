"""The twist of the arm at any instant: exact from its joint truth, or our best estimate (no ROS).

:class:`JointTruth`: the simulator's joint truth is a sampled trajectory ``(t_i, q_i, q̇_i)``.
Between two samples ``q(t)`` is the cubic Hermite interpolant of the end values and slopes: exact for
the simulator's motion, which is a chain of constant-acceleration pieces (a quadratic is reproduced
exactly), except inside the one interval where a piece begins. ``V_world(t) = Ad(T_world_base)
J_s(q(t)) q̇(t)``.

:class:`TfTwistReference`: a recording made elsewhere has no truth; the reference is then the
``log_midpoint`` estimate of the recorded TF poses, ``log(T_(i+1) T_i⁻¹)/Δt`` stamped at each
interval's middle (second order there), linearly interpolated between those instants.
"""

from __future__ import annotations

import numpy as np

from xsarm_twist.core.kinematics import fk_and_jacobian_space
from xsarm_twist.core.lie import adjoint
from xsarm_twist.core.model import RobotModel

__all__ = ["JointTruth", "TfTwistReference"]


class JointTruth:
    """Interpolated joint truth and the exact twist it implies.

    Args:
        t_ns: Sample instants [ns], strictly increasing, shape (M,), M ≥ 2.
        q: Positions [rad], shape (M, n).
        qdot: Velocities [rad/s], shape (M, n).
        model: The arm's model (joint order of q).
        T_world_base: Pose of the base in world, shape (4, 4).
    """

    def __init__(self, t_ns, q, qdot, model: RobotModel, T_world_base=None):
        t_ns = np.asarray(t_ns, dtype=np.int64)
        q = np.asarray(q, dtype=float)
        qdot = np.asarray(qdot, dtype=float)
        if t_ns.ndim != 1 or t_ns.shape[0] < 2:
            raise ValueError(f"t_ns must have shape (M,) with M >= 2, got {t_ns.shape}")
        if q.shape != (t_ns.shape[0], model.n) or qdot.shape != q.shape:
            raise ValueError(f"q and qdot must have shape ({t_ns.shape[0]}, {model.n}), got {q.shape} and {qdot.shape}")
        if np.any(np.diff(t_ns) <= 0):
            raise ValueError("t_ns must be strictly increasing")
        self.t0 = int(t_ns[0])
        self.t = (t_ns - self.t0) * 1e-9
        self.q = q
        self.qdot = qdot
        self.model = model
        self.Ad_wb = adjoint(np.eye(4) if T_world_base is None else np.asarray(T_world_base, dtype=float))

    @property
    def start_ns(self) -> int:
        return self.t0

    @property
    def end_ns(self) -> int:
        return self.t0 + int(round(self.t[-1] * 1e9))

    def state(self, t_ns) -> tuple[np.ndarray, np.ndarray]:
        """(q, q̇) at instants ``t_ns`` [ns] (clamped to the sampled span), shapes (..., n)."""
        t = (np.asarray(t_ns, dtype=np.int64) - self.t0) * 1e-9
        shape = t.shape
        t = np.clip(t.reshape(-1), self.t[0], self.t[-1])
        i = np.clip(np.searchsorted(self.t, t, side="right") - 1, 0, self.t.shape[0] - 2)
        h = (self.t[i + 1] - self.t[i])[:, None]
        s = ((t - self.t[i])[:, None]) / h
        q0, q1 = self.q[i], self.q[i + 1]
        m0, m1 = self.qdot[i] * h, self.qdot[i + 1] * h
        s2, s3 = s * s, s * s * s
        q = (2 * s3 - 3 * s2 + 1) * q0 + (s3 - 2 * s2 + s) * m0 + (-2 * s3 + 3 * s2) * q1 + (s3 - s2) * m1
        dq = ((6 * s2 - 6 * s) * q0 + (3 * s2 - 4 * s + 1) * m0 + (-6 * s2 + 6 * s) * q1 + (3 * s2 - 2 * s) * m1) / h
        n = self.model.n
        return q.reshape(shape + (n,)), dq.reshape(shape + (n,))

    def twist(self, t_ns) -> np.ndarray:
        """The exact spatial twist (ω [rad/s], v [m/s]) in world at instants ``t_ns``, shape (..., 6)."""
        q, dq = self.state(t_ns)
        _, J = fk_and_jacobian_space(self.model, q.reshape(-1, self.model.n))
        V = np.einsum("kij,kj->ki", J, dq.reshape(-1, self.model.n))
        V = V @ self.Ad_wb.T
        return V.reshape(q.shape[:-1] + (6,))

    def speed(self) -> np.ndarray:
        """max_i |q̇_i| at every sample [rad/s], shape (M,)."""
        return np.max(np.abs(self.qdot), axis=1)


class TfTwistReference:
    """The ``log_midpoint`` twist of recorded TF poses, interpolated (see the module docstring).

    Args:
        stamp_ns: Pose stamps [ns], strictly increasing, shape (N,), N ≥ 2.
        T_world_ee: Poses, shape (N, 4, 4).
    """

    def __init__(self, stamp_ns, T_world_ee):
        from xsarm_twist.core.estimators import log_pairs

        stamp_ns = np.asarray(stamp_ns, dtype=np.int64)
        T = np.asarray(T_world_ee, dtype=float)
        if stamp_ns.ndim != 1 or stamp_ns.shape[0] < 2 or T.shape != (stamp_ns.shape[0], 4, 4):
            raise ValueError(f"need N >= 2 stamps (N,) and poses (N, 4, 4), got {stamp_ns.shape} and {T.shape}")
        dt = np.diff(stamp_ns) * 1e-9
        if np.any(dt <= 0):
            raise ValueError("stamp_ns must be strictly increasing")
        self.t0 = int(stamp_ns[0])
        self.t_mid = ((stamp_ns[:-1] + stamp_ns[1:]) // 2 - self.t0) * 1e-9
        self.V = log_pairs(T[:-1], T[1:]) / dt[:, None]

    def twist(self, t_ns) -> np.ndarray:
        """The reference twist (ω [rad/s], v [m/s]) in world at instants ``t_ns``, shape (..., 6)."""
        t = (np.asarray(t_ns, dtype=np.int64) - self.t0) * 1e-9
        flat = t.reshape(-1)
        out = np.stack([np.interp(flat, self.t_mid, self.V[:, j]) for j in range(6)], axis=-1)
        return out.reshape(t.shape + (6,))
